"""The command-line and API contract: every answer right or refused.

Every run of ``fem-band`` ends in exactly one of
(a) exit 0 with a complete result (``--json``: one JSON object on stdout, nothing else);
(b) exit 2 with one line on stderr naming the parameter and its allowed range or values;
(c) exit 3 with one readable line on stderr saying what did not converge (a
    ``--json`` result, if printed, says ``complete: false``);
never a traceback, never a garbage number marked complete. The defects of the
issue that opened this file each have a test below; the property-based tests
(hypothesis) generate arguments, valid and invalid, over every sub-command.

Budget: ``FEM_BAND_FUZZ_EXAMPLES`` examples per fuzz test (default 25, the FEM one a third of it; five
tests, ~10 s in all). Run longer, e.g.
``FEM_BAND_FUZZ_EXAMPLES=500 pytest tests/app/test_contract.py``.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import signal
import subprocess
import sys
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fem_band.app.cli.main import main
from fem_band.core.errors import InputError

EXAMPLES = int(os.environ.get("FEM_BAND_FUZZ_EXAMPLES", "25"))
FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)


def call(*argv: str) -> tuple[int, str, str]:
    """``main(argv)`` in process with stdout and stderr captured."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(argv))
    return code, out.getvalue(), err.getvalue()


def check_contract(argv: tuple[str, ...], code: int, out: str, err: str) -> dict[str, Any] | None:
    """Assert the contract for one run; returns the JSON object when there is one."""
    where = f"fem-band {' '.join(argv)}: exit {code}\nstdout: {out[-800:]}\nstderr: {err[-800:]}"
    assert "Traceback" not in err and "Traceback" not in out, where
    assert code in (0, 2, 3), where
    lines = [x for x in err.splitlines() if x.strip()]
    if code == 2:
        assert out == "", where
        assert len(lines) == 1 and lines[0].startswith("fem-band: error: "), where
        msg = lines[0]
        # names the parameter and what is allowed (argparse's own wording for options and choices)
        assert " = " in msg or "argument " in msg or "required" in msg or "unrecognized" in msg, where
        return None
    if code == 3:
        assert len(lines) == 1 and lines[0].startswith("fem-band: not converged: "), where
        assert len(lines[0]) > 40, where
    obj = None
    if "--json" in argv and out.strip():
        obj = json.loads(out)  # one valid JSON object and nothing else
        assert isinstance(obj, dict), where
        if "complete" in obj:
            assert obj["complete"] is (code == 0), where
        for ev in obj.get("eigenvalues", []):
            assert ev["real"] is not None and math.isfinite(ev["real"]), where
    elif code == 0 and "--json" in argv and "--help" not in argv and "-h" not in argv:
        raise AssertionError(f"no JSON: {where}")
    return obj


# --------------------------------------------------------------- the defects
def test_analytic_route_follows_the_leader_to_large_gaps() -> None:
    # was 7.12e-5 at n = 6144, complete; the leader is 3.442e-4 at n = 18776. Its K = n pi/H is
    # a property of (model, nu, e): the same at H = 1e5, 1e6 (n scales with H) to 1e-9.
    code, out, _ = call("eig", "--model", "A", "--nu", "0.5", "--H", "1e6", "--method", "analytic", "--json")
    big = json.loads(out)
    assert code == 0 and big["complete"]
    lead = big["eigenvalues"][0]
    assert lead["mode"] == 18776 and lead["real"] == pytest.approx(3.442e-4, rel=1e-3)
    small = json.loads(call("eig", "--model", "A", "--nu", "0.5", "--H", "1e5", "--method", "analytic", "--json")[1])
    k_big, k_small = lead["mode"] * math.pi / 1e6, small["eigenvalues"][0]["mode"] * math.pi / 1e5
    assert abs(k_big - k_small) <= math.pi / 1e5  # one mode spacing at the smaller gap
    assert lead["real"] == pytest.approx(small["eigenvalues"][0]["real"], rel=1e-6)


def test_analytic_route_is_complete_up_to_the_largest_gap() -> None:
    # the windowed search in K: at H = 1e12 the leader (n ~ 1.9e10) is the sup over K of the
    # growth rate, which H = 1e6 already approaches to (pi/H)^2 curvature: 2.2e-9 measured
    argv = ("eig", "--model", "A", "--nu", "0.5", "--H", "1e12", "--method", "analytic", "--json")
    code, out, err = call(*argv)
    obj = check_contract(argv, code, out, err)
    assert code == 0 and obj is not None and obj["complete"]
    lead = obj["eigenvalues"][0]
    assert lead["real"] == pytest.approx(3.441855159772e-4, rel=1e-8)
    assert lead["mode"] * math.pi / 1e12 == pytest.approx(18776 * math.pi / 1e6, rel=1e-4)


def test_analytic_route_is_complete_for_many_eigenvalues_at_the_largest_gap() -> None:
    """nev = 999 at H = 1e12 (in range) was exit 3, "the windows ... hold more than 262144
    modes": each zoom level keeps the samples above the nev-th value, which for large nev
    shrinks the windows only ~2x per level, and 8 levels were not enough. The first six
    of the 999 are the nev = 6 answer, bit for bit."""
    base = ("eig", "--model", "A", "--nu", "0.5", "--H", "1e12", "--method", "analytic", "--json")
    code, out, err = call(*base, "--nev", "999")
    assert code == 0, err
    many = json.loads(out)
    assert many["complete"] and len(many["eigenvalues"]) == 999
    six = json.loads(call(*base, "--nev", "6")[1])["eigenvalues"]
    assert many["eigenvalues"][:6] == six


def test_analytic_route_flags_what_it_cannot_search_and_huge_gaps_are_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    from fem_band.spectra import analytic

    # a search that stops at k/H = 1e-3 cannot reach the leader at k/H = 0.059: flagged, exit 3
    monkeypatch.setattr(analytic, "K_MAX", 1e-3)
    code, out, err = call("eig", "--model", "A", "--nu", "0.5", "--H", "1e7", "--method", "analytic", "--json")
    assert code == 3 and json.loads(out)["complete"] is False and "do not fall below" in err
    code, out, err = call("eig", "--model", "A", "--nu", "0.5", "--H", "1e300", "--method", "analytic")
    assert code == 2 and "H = 1e300" in err and "[1e-10, 1e+12]" in err


def test_windowed_search_finds_what_enumeration_finds() -> None:
    """Beyond N_DENSE modes only the K-windows are enumerated: the same six eigenvalues
    (bit for bit, same modes) as enumerating every n <= 2^18, for stationary (A, C) and
    travelling (Ad) leaders at H = 1e6."""
    from fem_band.physics.uniform import UniformState
    from fem_band.spectra import analytic

    for model, nu in (("A", 0.5), ("Ad", 0.1), ("C", 0.6)):
        s = UniformState(model, nu, 1e6, 0.9)
        a, b = analytic.spectrum(s, 6), analytic.spectrum(s, 6, nmax=analytic.N_MODES_MAX)
        assert a.complete and a.info["nmax"] > analytic.N_DENSE
        assert np.array_equal(a.values, b.values) and [m.n for m in a.modes] == [m.n for m in b.modes]


@pytest.mark.parametrize(
    "argv,name",
    [
        (["--param", "chi=losret", "--model", "E"], "chi"),
        (["--param", "c_mu=nan", "--model", "C"], "c_mu"),
        (["--param", "c_mu=-1", "--model", "C"], "c_mu"),
        (["--param", "name=x", "--model", "C"], "name"),
        (["--param", "pressure_global=maybe", "--model", "A"], "pressure_global"),
        (["--param", "c_mu", "--model", "C"], "param"),
        (["--param", "c_mu=1", "--param", "c_mu=2", "--model", "C"], "param"),
    ],
)
def test_bad_parameters_are_exit_2(argv: list[str], name: str) -> None:
    code, out, err = call("criterion", *argv)
    check_contract(tuple(argv), code, out, err)
    assert code == 2 and (f"{name} = " in err or f"param = {name!r}" in err), err


def test_pressure_global_false_is_model_a() -> None:
    a = json.loads(call("eig", "--model", "A", "--nu", "0.5", "--H", "50", "--method", "analytic", "--json")[1])
    b = call(
        "eig",
        "--model",
        "A",
        "--nu",
        "0.5",
        "--H",
        "50",
        "--method",
        "analytic",
        "--json",
        "--param",
        "pressure_global=false",
    )
    assert b[0] == 0 and json.loads(b[1])["eigenvalues"] == a["eigenvalues"]  # was 7.62e-3 (B^p)


@pytest.mark.parametrize("nu,H", [("1e-6", "50"), ("0.5", "1e-10")])
def test_chebyshev_never_reports_an_empty_spectrum_as_complete(nu: str, H: str) -> None:
    # the analytic route lists the n = 0 temperature mode above the accumulation point
    ref = json.loads(call("eig", "--model", "A", "--nu", nu, "--H", H, "--method", "analytic", "--json")[1])
    assert ref["complete"] and ref["eigenvalues"][0]["mode"] == 0
    argv = ("eig", "--model", "A", "--nu", nu, "--H", H, "--method", "chebyshev", "--json")
    code, out, err = call(*argv)
    obj = check_contract(argv, code, out, err)
    assert obj is not None
    if obj["complete"]:  # right: the same leading eigenvalue
        assert obj["eigenvalues"][0]["real"] == pytest.approx(ref["eigenvalues"][0]["real"], rel=1e-8)
    else:  # or flagged, saying which mode it missed
        assert code == 3 and "temperature mode" in err


@pytest.mark.parametrize(
    "argv,name",
    [
        (["--nu", "1e-300", "--H", "50", "--method", "analytic"], "nu"),
        (["--nu", "1e-30", "--H", "50", "--method", "analytic"], "nu"),
        (["--nu", "1e-30", "--H", "50", "--method", "chebyshev"], "nu"),
        (["--nu", "1e-30", "--H", "50", "--method", "fem"], "nu"),
        (["--nu", "0.5", "--H", "1e-300", "--method", "chebyshev"], "H"),
        (["--nu", "0.5", "--H", "50", "--method", "chebyshev", "--N", "401"], "N"),
        (["--nu", "0.5", "--H", "50", "--method", "chebyshev", "--N", "7"], "N"),
    ],
)
def test_extreme_inputs_are_refused_with_the_same_range_on_every_route(argv: list[str], name: str) -> None:
    full = ("eig", "--model", "A", *argv)
    code, out, err = call(*full)
    check_contract(full, code, out, err)
    assert code == 2 and (f"{name} = " in err or f"param = {name!r}" in err), err
    if name == "nu":
        assert "[1e-06, 0.9069)" in err


def test_abbreviated_options_are_not_accepted() -> None:
    code, out, err = call("branch", "--model", "C", "--nu", "0.5", "--H", "50")
    assert code == 2 and out == "" and "--Hmax" in err  # was silently --Hmax 50


def test_bench_bad_arguments_are_refused_before_any_work(tmp_path: Any) -> None:
    for argv in (["--repeats", "0"], ["--reuse", str(tmp_path / "missing")], ["--sections", "nope"]):
        code, out, err = call("bench", *argv, "--out", str(tmp_path / "b"))
        check_contract(("bench", *argv), code, out, err)
        assert code == 2
    assert not (tmp_path / "b").exists()


@pytest.mark.parametrize("mesh", ["../pyproject", "/etc/passwd", "wall12-x.y.z", "uniform0", "wall0", ""])
def test_bad_mesh_names_are_exit_2(mesh: str) -> None:
    argv = ("band", "--model", "A", "--nu", "0.5", "--H", "60", "--mesh", mesh)
    code, out, err = call(*argv)
    check_contract(argv, code, out, err)
    assert code == 2 and "mesh = " in err


def test_malformed_mesh_file_is_exit_2(tmp_path: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    from fem_band.banded import meshes

    (tmp_path / "broken.json").write_text("{not json")
    (tmp_path / "nocells.json").write_text('{"a": 0.5}')
    monkeypatch.setattr(meshes, "MESH_DIR", tmp_path)
    for name in ("broken", "nocells"):
        with pytest.raises(InputError, match=f"mesh = '{name}'"):
            meshes.mesh_nodes(name)


def test_branch_short_of_hmax_is_exit_3_with_its_real_extent() -> None:
    # model C, nu = 0.5: from H_1 = 24.6054 up to its fold at 24.7433 (located exactly),
    # back to 22.33 where nu_max -> nu_mu
    argv = ("branch", "--model", "C", "--nu", "0.5", "--Hmax", "30", "--json")
    code, out, err = call(*argv)
    obj = check_contract(argv, code, out, err)
    assert code == 3 and obj is not None and obj["stopped"] != "target"
    assert "fold(s) at H = 24.7433" in err and "22.3311" in err


def test_band_reaches_the_state_past_the_fold_and_says_where_the_branch_went(tmp_path: Any) -> None:
    base = ("band", "--model", "C", "--nu", "0.5", "--out", str(tmp_path / "p"))
    code, _, err = call(*base, "--H", "23")
    assert code == 2 and "--subcritical" in err and "H_1 = 24.6054" in err
    code, out, err = call(*base, "--H", "23", "--subcritical", "--json")
    assert code == 0, err
    # beta_d of the state below H_1, confirmed by the independent solve_bvp route (issue #13)
    assert json.loads(out)["beta_d"] == pytest.approx(0.2949297, abs=1e-7)
    code, out, err = call(*base, "--H", "30")
    assert code == 3 and out == "" and "fold(s) at H = 24.7433" in err and "last state at H = 22.3311" in err


def test_banded_api_validates_before_continuing(monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("dolfinx")
    from fem_band.banded.api import banded_branch, banded_state
    from fem_band.banded.continuation import Continuation
    from fem_band.banded.problem import BandedProblem

    def no_continuation(*args: Any, **kwargs: Any) -> Any:
        raise AssertionError("bad input reached the continuation")

    # refused up front: any continuation would fail the test (it had been a wall-clock bound of 5 s)
    monkeypatch.setattr(BandedProblem, "branch_from_bifurcation", no_continuation)
    monkeypatch.setattr(Continuation, "run", no_continuation)
    for kw in ({"H": float("nan")}, {"H": -1.0}, {"H": 60.0, "mode": 1.5}, {"H": 60.0, "sign": 0}):
        with pytest.raises(InputError):
            banded_state("A", 0.5, e=0.9, **kw)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="Hmax"):
        banded_branch("A", 0.5, float("inf"))
    with pytest.raises(InputError, match="degree"):
        banded_state("A", 0.5, 60.0, degree=11)


def test_spectrum_api_validates_nev() -> None:
    from fem_band.physics.uniform import UniformState
    from fem_band.spectra import analytic

    with pytest.raises(InputError, match="nev = 2.5"):
        analytic.spectrum(UniformState("A", 0.5, 50.0), nev=2.5)  # type: ignore[arg-type]  # was IndexError


def test_the_largest_n_cross_checks_below_it(monkeypatch: pytest.MonkeyPatch) -> None:
    # --N 400 (= N_MAX) was refused as "N = 408" by the dispatcher's cross-check, after its first solve
    from fem_band.physics.uniform import UniformState
    from fem_band.spectra import chebyshev

    monkeypatch.setattr(chebyshev, "N_MAX", 40)  # the same rule at a cheap size
    sp = chebyshev.spectrum(UniformState("A", 0.5, 50.0), 2, N=40, crosscheck=8)
    assert sp.info["crosscheck"]["N2"] == 32 and sp.complete


def test_cli_n_range_is_the_enforced_one() -> None:
    from fem_band.spectra import chebyshev

    lo = call(
        "eig", "--model", "A", "--nu", "0.5", "--H", "50", "--method", "chebyshev", "--N", str(chebyshev.N_MIN - 1)
    )
    hi = call(
        "eig", "--model", "A", "--nu", "0.5", "--H", "50", "--method", "chebyshev", "--N", str(chebyshev.N_MAX + 1)
    )
    assert lo[0] == hi[0] == 2 and f"[{chebyshev.N_MIN}, {chebyshev.N_MAX}]" in lo[2]


# ---------------------------------------------------------- real processes
ENV = {**os.environ, "PYTHONWARNINGS": "ignore", "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}


def run_until(phase: str, argv: list[str], env: dict[str, str] | None = None) -> subprocess.Popen[str]:
    """``fem-band argv`` in a real process, returned once it has announced ``phase``
    (:mod:`fem_band.core.progress`: a line on a pipe when the program gets there),
    so that a test acts at a moment of the program's own progress, not after a
    sleep: a loaded machine changes when, never what."""
    from fem_band.core.progress import PHASE_FD_ENV

    r, w = os.pipe()
    p = subprocess.Popen(
        [sys.executable, "-m", "fem_band", *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**ENV, **(env or {}), PHASE_FD_ENV: str(w)},
        pass_fds=(w,),
    )
    os.close(w)
    seen = []
    with os.fdopen(r) as phases:
        for line in phases:
            seen.append(line.strip())
            if seen[-1] == phase:
                return p
    out, err = p.communicate()
    raise AssertionError(f"ended (exit {p.returncode}) before phase {phase!r}; phases {seen}; stderr: {err[-600:]}")


BRANCH = ["branch", "--model", "A", "--nu", "0.5", "--Hmax", "300"]


@pytest.mark.parametrize(
    "phase",
    [
        "start",  # the command line is being imported
        "petsc-import",  # MPI, PETSc, SLEPc and dolfinx are being imported and initialised
        "petsc-ready",  # just after: the window in which PETSc's own handler used to own SIGINT
        "newton",  # inside a SNES callback (the interrupt arrives wrapped in a PETSc error)
        "continuation",  # between the steps of the continuation
    ],
)
def test_ctrl_c_is_one_line_and_status_130(phase: str) -> None:
    """Ctrl-C at any moment of a run: one line, status 130 (a fresh clone's CI once got
    status -2 and no line: the interrupt came while PETSc's handler owned SIGINT).
    SIGINT is sent when the process says it reached ``phase``; it lands at that
    moment or any later one, and each must give the same answer."""
    p = run_until(phase, BRANCH)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=600)  # a guard against a hang only
    assert p.returncode == 130 and err.strip() == "fem-band: interrupted", (p.returncode, err)


def test_petsc_leaves_every_signal_to_python() -> None:
    """After the PETSc stack is initialised, no signal is caught by PETSc: the ones
    this process catches are those Python and MPI catch before PETSc is loaded
    (PETSc's handlers for SIGINT, SIGPIPE, SIGTERM, ... made Ctrl-C and a closed
    pipe end in its crash report)."""
    pytest.importorskip("dolfinx")
    code = (
        "import sys\n"
        "def caught():\n"
        "    line = [x for x in open('/proc/self/status') if x.startswith('SigCgt')][0]\n"
        "    return int(line.split()[1], 16)\n"
        "import mpi4py.MPI\n"
        "before = caught()\n"
        "import fem_band.core.compat\n"
        "print(before, caught())\n"
    )
    if not os.path.exists("/proc/self/status"):
        pytest.skip("no /proc")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=ENV, timeout=600)
    before, after = (int(x) for x in r.stdout.split())
    pipe, term = 1 << (signal.SIGPIPE - 1), 1 << (signal.SIGTERM - 1)
    assert after == before and not after & (pipe | term), (hex(before), hex(after), r.stderr)


@pytest.mark.parametrize("json_", [False, True])
def test_a_closed_stdout_pipe_ends_quietly(json_: bool) -> None:
    """``fem-band eig ... | true``: the reader is gone before anything is written (a
    pipe whose read end is closed, so every write fails, whatever the timing).
    Status 0 and no word, as for any reader that stops reading (``| head -1``);
    with PETSc's signal handlers this was its "signal 13" report and status 15."""
    pytest.importorskip("dolfinx")
    r, w = os.pipe()
    os.close(r)
    argv = ["eig", "--model", "A", "--nu", "0.5", "--H", "50", "--nev", "2", *(["--json"] if json_ else [])]
    p = subprocess.run(
        [sys.executable, "-m", "fem_band", *argv], stdout=w, stderr=subprocess.PIPE, text=True, env=ENV, timeout=600
    )
    os.close(w)
    assert p.returncode == 0 and p.stderr == "", (p.returncode, p.stderr[-800:])


@pytest.mark.parametrize("where", ["--petsc", "PETSC_OPTIONS"])
def test_petsc_warnings_never_reach_json_stdout(where: str, tmp_path: Any) -> None:
    """A deprecated option (PETSc >= 3.25 warns about ``-ts_dt`` on stdout, from C):
    stdout is still exactly one JSON object, the warning goes to stderr."""
    pytest.importorskip("dolfinx")
    opt = "-fem_band_dyn_ts_dt 0.1"
    argv = ["evolve", "--model", "A", "--nu", "0.5", "--H", "50", "--t-end", "1", "--json", "--out", str(tmp_path)]
    env = {**ENV, "PETSC_OPTIONS": opt} if where == "PETSC_OPTIONS" else ENV
    argv += ["--petsc", opt] if where == "--petsc" else []
    r = subprocess.run([sys.executable, "-m", "fem_band", *argv], capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 0, r.stderr[-800:]
    obj = json.loads(r.stdout)  # the whole of stdout is one object
    assert isinstance(obj, dict) and obj["t_final"] == 1.0
    assert "DEPRECATION" not in r.stdout


@pytest.mark.parametrize("value", ["inf", "1e400", "-5", "0", "nan", "lots", "2.5", "1e16"])
def test_max_dofs_outside_its_range_is_one_line_exit_2(value: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """FEM_BAND_MAX_DOFS=inf or 1e400 raised OverflowError (a traceback)."""
    from fem_band.spectra.fem import resolution as R

    monkeypatch.setenv(R.MAX_DOFS_ENV, value)
    with pytest.raises(InputError) as exc:
        R.max_dofs()
    assert R.MAX_DOFS_ENV in str(exc.value) and "[1, 1e+15]" in str(exc.value)
    code, out, err = call("eig", "--model", "A", "--nu", "0.5", "--H", "50", "--nev", "1")
    assert code == 2 and out == "" and err.count("\n") == 1 and R.MAX_DOFS_ENV in err and "[1, 1e+15]" in err, err
    monkeypatch.setenv(R.MAX_DOFS_ENV, "4e6")
    assert R.max_dofs() == 4_000_000


PARAM_CASES = [
    (["pressure_global=1"], 0),
    (["pressure_global=true", "pressure_global=false"], 2),  # a key given twice
    (["nu_max=0.85"], 0),
    (["nu_max=0.85", "nu_max=0.8"], 2),
    (["pressure_global=2"], 2),
    (["bogus=1"], 2),
    (["junk"], 2),
    (["=3"], 2),
    (["c_mu=nan"], 2),
]


@pytest.mark.parametrize("params, verdict", PARAM_CASES)
def test_param_has_one_parser_on_every_command(params: list[str], verdict: int) -> None:
    """``--param`` gives the same verdict on eig, criterion and scene phase (scene
    phase had taken a duplicate key, last wins, and refused pressure_global=1)."""
    from fem_band.app.params import parse_params

    ps = [x for p in params for x in ("--param", p)]
    eig = call("eig", "--model", "A", "--nu", "0.5", "--H", "50", "--method", "analytic", "--nev", "1", *ps)
    crit = call("criterion", "--model", "A", *ps)
    # scene phase: the model and its parameters are resolved before anything is computed;
    # --list then stops the run (a verdict without rendering the scene)
    phase = call("scene", "phase", "--model", "A", *ps, "--list")
    for name, (code, _out, err) in (("eig", eig), ("criterion", crit), ("scene phase", phase)):
        assert code == verdict, (name, params, err)
        if verdict == 2:
            assert err.count("\n") == 1 and err.startswith("fem-band: error: ") and " = " in err, (name, err)
    messages = {r[2] for r in (eig, crit, phase)}
    assert len(messages) == 1, messages  # the same words (none for an accepted one)
    if verdict == 0:  # typed by the model's declaration, as the model holds them
        from fem_band.physics.models import get_model

        typed = dict(parse_params("A", params))
        model = get_model("A", **typed)
        assert all(getattr(model, k) == v for k, v in typed.items()) and not any(
            isinstance(v, str) for v in typed.values()
        )


def test_the_library_command_line_loads_no_benchmark() -> None:
    """fem_band.app's command line, built and run, never loads fem_band.bench: the
    launcher adds the bench command (the importlib edge app -> bench that no
    import-linter contract could see is gone; this checks what actually loads)."""
    code = (
        "import sys\n"
        "from fem_band.app.cli.main import build_parser, main\n"
        "build_parser()\n"
        "main(['models'])\n"
        "print('fem_band.bench' in sys.modules, 'fem_band.bench.cli' in sys.modules)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=ENV, timeout=600)
    assert r.returncode == 0 and r.stdout.splitlines()[-1] == "False False", (r.stdout[-300:], r.stderr[-300:])
    from fem_band.app.cli.main import build_parser
    from fem_band.launcher import main as launch

    with pytest.raises(SystemExit):
        build_parser().parse_args(["bench", "--quick"])  # not a command of the library alone
    assert launch(["bench", "--repeats", "0"]) == 2  # the front door has it (refused before any work)


def test_a_cheap_scene_keeps_the_contract(tmp_path: Any) -> None:
    argv = ("scene", "fig9", "--resolution", "coarse", "--method", "analytic", "--no-cache", "--quiet")
    code, out, err = call(*argv, "--out", str(tmp_path))
    check_contract(argv, code, out, err)
    assert code == 0 and (tmp_path / "fig9.json").is_file()


def test_json_in_a_real_process_is_one_object() -> None:
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "fem_band",
            "eig",
            "--model",
            "A",
            "--nu",
            "0.5",
            "--H",
            "1e-10",
            "--method",
            "chebyshev",
            "--json",
        ],
        capture_output=True,
        text=True,
        env=ENV,
        timeout=120,
    )
    check_contract(("eig", "--json"), r.returncode, r.stdout, r.stderr)
    assert r.returncode == 3


# --------------------------------------------------------------- the fuzz
NUS = ["0.5", "0.3", "0.05", "0.85", "1e-6", "1e-7", "0", "-0.1", "0.95", "1", "nan", "inf", "x", "1e-300"]
HS = ["50", "10", "1", "300", "1e4", "1e-10", "1e-11", "1e12", "2e12", "0", "-5", "nan", "1e300", "abc"]
ES = ["0.9", "0.5", "0.99", "0.999", "0", "1", "1.5", "nan"]
MODELS = ["A", "Ad", "A0", "B", "Bp", "Bk", "C", "Cd", "D", "E", "KM", "Losert", "A_q", "A_torquato", "nope"]
PARAMS = [
    "pressure_global=false",
    "pressure_global=true",
    "pressure_global=2",
    "chi=losret",
    "chi=torquato",
    "chi=losert",
    "c_mu=0.05",
    "c_mu=nan",
    "c_mu=-1",
    "viscosity_q=2.0",
    "viscosity_q=none",
    "nu_max=0.82",
    "nu_max=0",
    "name=x",
    "regime=dense",
    "=3",
    "junk",
]


def _opt(flag: str, values: list[str]) -> st.SearchStrategy[list[str]]:
    return st.one_of(st.just([]), st.sampled_from(values).map(lambda v: [flag, v]))


def _log_uniform(lo: float, hi: float) -> st.SearchStrategy[str]:
    """A number 10^x, x uniform in [log10 lo, log10 hi], as text."""
    return st.floats(math.log10(lo), math.log10(hi)).map(lambda x: repr(10.0**x))


def _model_args(nu: bool = True, H: bool = True) -> st.SearchStrategy[list[str]]:
    parts = [st.sampled_from(MODELS).map(lambda m: ["--model", m])]
    if nu:
        parts.append(st.one_of(st.sampled_from(NUS), _log_uniform(1e-7, 0.9)).map(lambda v: ["--nu", v]))
    if H:
        parts.append(st.one_of(st.sampled_from(HS), _log_uniform(1e-11, 1e4)).map(lambda v: ["--H", v]))
    parts.append(st.one_of(_opt("--e", ES), st.floats(0.0, 1.0).map(lambda v: ["--e", repr(v)])))
    parts.append(st.lists(st.sampled_from(PARAMS), max_size=2).map(lambda ps: [x for p in ps for x in ("--param", p)]))
    parts.append(st.sampled_from([[], ["--json"]]))
    return st.tuples(*parts).map(lambda xs: [a for x in xs for a in x])


def _check_eig(argv: tuple[str, ...], code: int, out: str, err: str) -> None:
    """The contract, and for a complete answer its numbers against independent truth:
    a Chebyshev or FEM leader against the analytical route (they share no code), an
    analytical leader against the k/H invariance (the modes of H are modes of 2H:
    k_n/H = k_2n/(2H), so the leader at 2H is at least the leader at H)."""
    obj = check_contract(argv, code, out, err)
    if obj is None or code != 0 or not obj["eigenvalues"] or obj["accumulation_point"] is not None:
        return
    from fem_band.app.cli.args import model_from_args
    from fem_band.physics.uniform import UniformState
    from fem_band.spectra import analytic

    ns = type("A", (), {"model": obj["model"], "param": [argv[i + 1] for i, a in enumerate(argv) if a == "--param"]})
    model = model_from_args(ns)  # type: ignore[arg-type]
    lead = complex(obj["eigenvalues"][0]["real"], obj["eigenvalues"][0]["imag"])
    if obj["method"] == "analytic":
        if 2 * obj["H"] <= 1e4:
            twice = analytic.spectrum(UniformState(model, obj["nu"], 2 * obj["H"], obj["e"]), 1)
            assert twice.growth_rate >= lead.real - 1e-12 * abs(lead), (argv, lead, twice.growth_rate)
        return
    ref = analytic.spectrum(UniformState(model, obj["nu"], obj["H"], obj["e"]), 1)
    if ref.modes and ref.accumulation is None:
        assert abs(lead - ref.modes[0].value) <= 1e-6 * abs(ref.modes[0].value), (argv, lead, ref.modes[0])


@FUZZ
@given(
    args=_model_args(),
    method=st.sampled_from(["analytic", "chebyshev"]),
    extra=st.one_of(
        st.just([]),
        st.sampled_from(["--nev", "--N"]).flatmap(
            lambda f: st.sampled_from(["1", "3", "6", "0", "2.5", "-1", "20", "1001", "24", "400", "401"]).map(
                lambda v: [f, v]
            )
        ),
    ),
)
def test_fuzz_eig_analytic_and_chebyshev(args: list[str], method: str, extra: list[str]) -> None:
    argv = ("eig", *args, "--method", method, *extra)
    _check_eig(argv, *call(*argv))


@settings(FUZZ, max_examples=max(5, EXAMPLES // 3))
@given(
    nu=st.sampled_from(["0.5", "0.2", "0.6", "1e-6", "0.01"]),
    H=st.sampled_from(["50", "10", "100", "1", "1e-10"]),
    model=st.sampled_from(["A", "Ad", "C", "Bp"]),
    res=st.sampled_from(
        [[], ["--cells", "2"], ["--cells", "1", "--degree", "2"], ["--degree", "4", "--cells", "3"], ["--degree", "11"]]
    ),
    json_=st.booleans(),
)
def test_fuzz_eig_fem(nu: str, H: str, model: str, res: list[str], json_: bool) -> None:
    argv = ("eig", "--model", model, "--nu", nu, "--H", H, "--nev", "2", *res, *(["--json"] if json_ else []))
    _check_eig(argv, *call(*argv))


def _in_range() -> st.SearchStrategy[tuple[str, str, str, str, str]]:
    """(model, nu, H, e, nev) inside the ranges the program declares: every
    registered model, NU_MIN <= nu < the model's nu_limit, H_MIN <= H <= H_MAX
    (log-uniform, edges included), 0 < e < 1, 1 <= nev < the CLI's 1000."""
    from fem_band.physics.models import NU_MIN, get_model, model_descriptions
    from fem_band.physics.uniform import H_MAX, H_MIN

    def nu_of(model: str, x: float) -> str:
        lim = get_model(model).nu_limit
        return repr(min(NU_MIN * (lim / NU_MIN) ** x, math.nextafter(lim, 0.0)))

    models = sorted(model_descriptions())
    nu = st.tuples(st.sampled_from(models), st.one_of(st.floats(0.0, 1.0), st.sampled_from([0.0, 1.0])))
    H = st.one_of(
        st.floats(math.log10(H_MIN), math.log10(H_MAX)).map(lambda x: 10.0**x), st.sampled_from([H_MIN, H_MAX])
    )
    e = st.floats(0.0, 1.0, exclude_min=True, exclude_max=True)
    nev = st.one_of(st.integers(1, 12), st.sampled_from([999]))
    return st.tuples(nu, H, e, nev).map(lambda t: (t[0][0], nu_of(*t[0]), repr(t[1]), repr(t[2]), str(t[3])))


@FUZZ
@given(point=_in_range())
def test_fuzz_in_range_inputs_on_the_analytic_route_are_answered(point: tuple[str, str, str, str, str]) -> None:
    """The oracle the contract fuzz lacked (it accepted 0, 2 or 3 for anything): an
    input inside every declared range, on the analytic route, exits 0 with a
    complete spectrum, and its leader passes the k/H invariance check."""
    model, nu, H, e, nev = point
    argv = ("eig", "--model", model, "--nu", nu, "--H", H, "--e", e, "--nev", nev, "--method", "analytic", "--json")
    code, out, err = call(*argv)
    _check_eig(argv, code, out, err)
    assert code == 0 and json.loads(out)["complete"], (argv, code, err)


@FUZZ
@given(args=_model_args(nu=False, H=False), which=st.sampled_from(["criterion", "models"]))
def test_fuzz_criterion_and_models(args: list[str], which: str) -> None:
    argv = ("criterion", *args) if which == "criterion" else ("models", *[a for a in args if a == "--json"])
    code, out, err = call(*argv)
    obj = check_contract(argv, code, out, err)
    if which == "criterion" and obj is not None:
        assert all(0 < r < obj["nu_limit"] for r in obj["nu_cr"])
        assert all(math.isfinite(b) for b in obj["beta_d_at_nu_cr"])


@FUZZ
@given(
    cmd=st.sampled_from(["band", "branch", "scene", "bench", "eig", "nope"]),
    junk=st.lists(
        st.sampled_from(
            [
                "--nu",
                "0.5",
                "--H",
                "-1",
                "--Hmax",
                "nan",
                "--mode",
                "0",
                "--mode",
                "1.5",
                "--sign",
                "2",
                "--mesh",
                "../x",
                "--mesh",
                "uniform0",
                "--degree",
                "1",
                "--model",
                "Q",
                "--repeats",
                "0",
                "--reuse",
                "/nonexistent",
                "--sections",
                "bogus",
                "--resolution",
                "huge",
                "--cells",
                "0",
                "--N",
                "3",
                "--method",
                "magic",
                "--bogus",
                "--Hm",
                "30",
                "--json",
                "--help",
            ]
        ),
        max_size=6,
    ),
)
def test_fuzz_bad_arguments_never_trace(cmd: str, junk: list[str]) -> None:
    """Arguments that cannot all be right: a usage line, exit 2 (or --help, exit 0) — never a traceback,
    never a computation (each run here ends before any solve)."""
    bad = (
        ["--H", "-1"]
        if cmd == "band"
        else ["--Hmax", "nan"]
        if cmd == "branch"
        else ["--repeats", "0"]
        if cmd == "bench"
        else []
    )
    base = {
        "band": ["--model", "A", "--nu", "0.5"],
        "branch": ["--model", "A", "--nu", "0.5"],
        "eig": ["--model", "A", "--nu", "-1", "--H", "50"],
    }
    argv = (cmd, *base.get(cmd, []), *junk, *bad)
    if cmd == "scene" and "--help" not in junk:
        argv = (cmd, "nosuchscene", *junk)
    code, out, err = call(*argv)
    if "--help" in junk and code == 0:
        assert "usage" in out and err == ""
        return
    check_contract(argv, code, out, err)
    assert code == 2, (argv, err)


@FUZZ
@given(
    nu=st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([0.5, 1e-6, 0.9068, 2.0, -1.0])),
    e=st.one_of(st.floats(-1, 2), st.just(0.9)),
    H=st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.just(50.0)),
    n=st.sampled_from([1, 2, 1.5, 0, -3, True]),
)
def test_fuzz_public_api(nu: float, e: float, H: float, n: Any) -> None:
    """The Python API: every public closed form and UniformState returns finite numbers or raises InputError."""
    from fem_band.physics.uniform import UniformState, accumulation_rate, beta_d, neutral_gap, thermal_mode_rate

    for label, f in (
        ("beta_d", lambda: beta_d("A", nu, e)),
        ("thermal_mode_rate", lambda: thermal_mode_rate("C", nu, e)),
        ("accumulation_rate", lambda: accumulation_rate("A", nu, e)),
        ("neutral_gap", lambda: neutral_gap("A", nu, e, n)),
        ("T0", lambda: UniformState("A", nu, H, e).T0),
    ):
        try:
            v = np.asarray(f(), dtype=float)
        except InputError as exc:
            assert "\n" not in str(exc) and " = " in str(exc)
            continue
        # NaN only from neutral_gap, meaning "this mode is stable at every gap"
        assert np.all(np.isfinite(v)) or (np.all(np.isnan(v)) and label == "neutral_gap"), (label, nu, e, H, n, v)


def test_petsc_failures_are_said_in_words() -> None:
    # the FEM's exit-3 line at nu = 1e-30 was "<cyfunction EPS.solve at 0x...> returned a result with an exception set"
    from fem_band.app.cli.main import readable
    from fem_band.core.errors import ConvergenceError

    exc = ConvergenceError(
        "SLEPc/PETSc failed at shift 1.0e-01 (model A): "
        "<cyfunction EPS.solve at 0x7f9214b6c3b0> returned a result with an exception set"
    )
    assert readable(exc) == "SLEPc/PETSc failed at shift 1.0e-01 (model A): PETSc error in EPS.solve (no result)"
    assert readable(InputError("two\nlines")) == "two lines"


MPIEXEC = os.path.join(os.path.dirname(sys.executable), "mpiexec")


@pytest.mark.skipif(not os.path.exists(MPIEXEC), reason="no mpiexec beside the interpreter")
def test_mpiexec_prints_one_json_object_from_rank_0() -> None:
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    argv = ["eig", "--model", "A", "--nu", "0.5", "--H", "50", "--method", "analytic", "--json"]
    r = subprocess.run(
        [MPIEXEC, "-n", "2", sys.executable, "-m", "fem_band", *argv],
        capture_output=True,
        text=True,
        env={**ENV, "PYTHONPATH": root},  # inherited by the ranks (MPICH and Open MPI alike)
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    obj = json.loads(r.stdout)  # one object, not one per rank
    assert obj["complete"] and obj["eigenvalues"][0]["mode"] == 1
    r = subprocess.run(
        [MPIEXEC, "-n", "2", sys.executable, "-m", "fem_band", *argv[:-1], "--nev", "0"],
        capture_output=True,
        text=True,
        env={**ENV, "PYTHONPATH": root},
        timeout=600,
    )
    # one line from fem-band (rank 0); Open MPI's launcher adds its own report of
    # a non-zero exit status after it, MPICH's does not
    ours = [ln for ln in r.stderr.splitlines() if ln.startswith("fem-band")]
    assert r.returncode == 2 and r.stdout == "" and len(ours) == 1, r.stderr
    assert r.stderr.startswith(ours[0]), r.stderr


_AGREE = """
import os, sys
from fem_band.app.cli.ranks import agree, launcher_rank
d, rank = sys.argv[1], launcher_rank()
if rank == 0:  # rank 0 writes its answer first, however late it comes
    with open(os.path.join(d, "answer"), "w") as fh:
        fh.write("rank 0's answer")
status = agree(5 if rank == 0 else 7)
with open(os.path.join(d, f"rank{rank}"), "w") as fh:  # what each rank saw when it was let go
    fh.write(f"{status} {os.path.exists(os.path.join(d, 'answer'))}")
"""


@pytest.mark.skipif(not os.path.exists(MPIEXEC), reason="no mpiexec beside the interpreter")
def test_every_rank_ends_with_rank_0s_status_after_rank_0_has_written(tmp_path: Any) -> None:
    """Under a launcher, no rank gets past the end of the command before rank 0 has
    written, and all end with rank 0's status (Open MPI ended the job at rank 1's
    exit 2 before rank 0 printed its line: empty stdout, no fem-band line)."""
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    r = subprocess.run(
        [MPIEXEC, "-n", "2", sys.executable, "-c", _AGREE, str(tmp_path)],
        capture_output=True,
        text=True,
        env={**ENV, "PYTHONPATH": root},
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    seen = {f"rank{k}": (tmp_path / f"rank{k}").read_text() for k in range(2)}
    assert seen == {"rank0": "5 True", "rank1": "5 True"}, seen


def test_interrupt_inside_a_petsc_callback_is_status_130(monkeypatch: Any, tmp_path: Any) -> None:
    """Ctrl-C while SNES runs a Python callback reaches the command line wrapped in a
    PETSc error (seen under load in the real-process test above): still one line, 130."""
    pytest.importorskip("dolfinx")
    import inspect

    from fem_band.banded import steady

    real = steady.SteadySolver.jacobian

    def interrupted(self: Any, *args: Any, **kwargs: Any) -> Any:
        if any(f.function == "_jac" for f in inspect.stack()[1:3]):  # called back by SNES (SnesNewton._jac)
            raise KeyboardInterrupt
        return real(self, *args, **kwargs)

    monkeypatch.setattr(steady.SteadySolver, "jacobian", interrupted)
    code, out, err = call("band", "--model", "A", "--nu", "0.5", "--H", "50", "--out", str(tmp_path / "p"))
    assert code == 130 and out == "" and err.strip() == "fem-band: interrupted", err

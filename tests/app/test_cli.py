"""The command line: JSON contract, tables, and one-line errors with exit status 2."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from typing import Any

import pytest

ENV = {**os.environ, "PYTHONWARNINGS": "ignore"}


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "fem_band", *args], capture_output=True, text=True, env=ENV, timeout=300
    )


def test_eig_json_contract() -> None:
    pytest.importorskip("dolfinx")
    r = run("eig", "--model", "A", "--nu", "0.5", "--H", "50", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["model"] == "A" and out["nu"] == 0.5 and out["H"] == 50 and out["e"] == 0.9
    assert out["method"] == "fem" and len(out["eigenvalues"]) == 6
    ev = out["eigenvalues"]
    assert set(ev[0]) == {"real", "imag", "mode", "kind"}
    assert [x["real"] for x in ev] == sorted((x["real"] for x in ev), reverse=True)
    assert ev[0]["mode"] == 1 and ev[0]["kind"] == "stationary" and ev[0]["real"] > 0
    assert ev[4]["kind"] == "travelling" and ev[4]["imag"] == -ev[5]["imag"]


@pytest.mark.parametrize("method", ["analytic", "chebyshev"])
def test_eig_methods_agree_through_the_cli(method: str) -> None:
    pytest.importorskip("dolfinx")
    a = json.loads(run("eig", "--model", "Ad", "--nu", "0.1", "--H", "100", "--json").stdout)
    b = json.loads(run("eig", "--model", "Ad", "--nu", "0.1", "--H", "100", "--method", method, "--json").stdout)
    assert b["method"] == method
    for x, y in zip(a["eigenvalues"], b["eigenvalues"], strict=True):
        assert abs(complex(x["real"], x["imag"]) - complex(y["real"], y["imag"])) <= 1e-8 * abs(
            complex(y["real"], y["imag"])
        )
        assert x["mode"] == y["mode"] and x["kind"] == y["kind"] == "travelling"


def test_eig_table_is_readable() -> None:
    pytest.importorskip("dolfinx")
    r = run("eig", "--model", "A", "--nu", "0.5", "--H", "50")
    assert r.returncode == 0
    assert "growth rate" in r.stdout and "UNSTABLE" in r.stdout and "H_1 = 37.2060" in r.stdout


def test_criterion_json() -> None:
    r = run("criterion", "--model", "A", "--json")
    out = json.loads(r.stdout)
    assert r.returncode == 0 and out["model"] == "A" and out["e"] == 0.9
    assert len(out["nu_cr"]) == 1 and abs(out["nu_cr"][0] - 0.31733) < 1e-4
    out = json.loads(run("criterion", "--model", "Ad", "--json").stdout)
    assert out["nu_cr"] == []


@pytest.mark.parametrize(
    "args,param",
    [
        (["eig", "--model", "Nope", "--nu", "0.5", "--H", "50"], "model"),
        (["eig", "--model", "A", "--nu", "0.95", "--H", "50"], "nu"),
        (["eig", "--model", "A", "--nu", "0", "--H", "50"], "nu"),
        (["eig", "--model", "C", "--nu", "0.71", "--H", "50"], "nu"),
        (["eig", "--model", "A", "--nu", "0.5", "--H", "0"], "H"),
        (["eig", "--model", "A", "--nu", "0.5", "--H", "-2"], "H"),
        (["eig", "--model", "A", "--nu", "0.5", "--H", "50", "--e", "1"], "e"),
        (["eig", "--model", "A", "--nu", "0.5", "--H", "50", "--e", "0"], "e"),
        (["eig", "--model", "A", "--nu", "half", "--H", "50"], "nu"),
        (["eig", "--model", "A", "--nu", "0.5", "--H", "nan"], "H"),
        (["eig", "--model", "A", "--nu", "0.5", "--H", "50", "--nev", "0"], "nev"),
        (["criterion", "--model", "A", "--e", "1.5"], "e"),
        (["criterion", "--model", "Zzz"], "model"),
    ],
)
def test_bad_input_is_one_line_exit_2(args: list[str], param: str) -> None:
    r = run(*args)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr
    assert f"{param} = " in lines[0] or f"{param} =" in lines[0], lines[0]
    assert r.stdout == ""


EIG = ["eig", "--model", "A", "--nu", "0.5", "--H", "50"]


@pytest.mark.parametrize(
    "argv,expect",
    [
        # negative numbers with an exponent, or -inf, reach the range check (argparse took them for options)
        ([*EIG, "--kx", "-1e9"], "kx = -1e9 is outside the allowed range [0, inf)"),
        ([*EIG[:-1], "-2.5E1"], "argument --H: H = -2.5E1 is outside the allowed range [1e-10, 1e+12]"),
        ([*EIG[:-1], "-inf"], "argument --H: H = -inf is not a finite number in the allowed range [1e-10, 1e+12]"),
        # a gap names the range the library checks: not (0, inf), which let 1e13 through to a second wording
        ([*EIG[:-1], "1e13"], "argument --H: H = 1e13 is outside the allowed range [1e-10, 1e+12]"),
        ([*EIG[:-1], "inf"], "argument --H: H = inf is not a finite number in the allowed range [1e-10, 1e+12]"),
        (
            ["branch", "--model", "A", "--nu", "0.5", "--Hmax", "2e12"],
            "Hmax = 2e12 is outside the allowed range (0, 1e+12]",
        ),
        (
            ["evolve", "--model", "A", "--nu", "0.5", "--H", "50", "--amplitude", "-1e-3"],
            "amplitude = -1e-3 is outside the allowed range (0, inf)",
        ),
        # an integer option given a float says the range too
        ([*EIG, "--nev", "1e10"], "nev = '1e10' is not an integer in the allowed range [1, 1000)"),
        ([*EIG[:-2], "--nu", "half", "--H", "50"], "nu = 'half' is not a number in the allowed range (0, 1)"),
    ],
)
def test_number_errors_name_the_allowed_range(argv: list[str], expect: str, capsys: pytest.CaptureFixture) -> None:
    from fem_band.app.cli.main import main

    assert main(argv) == 2
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert out == "" and len(lines) == 1 and expect in lines[0], lines


#: modules, and functions of modules, that take a resolved Model and never resolve one
INNER_MODULES = ("physics/transport.py", "banded/steady.py")
INNER_FUNCTIONS = ("bagnold_coefficients", "model_stresses", "power_law_stresses", "bagnold_terms", "index_terms")


@pytest.mark.parametrize(
    "argv",
    [
        ["criterion", "--model", "A", "--loose-hess", "--json"],
        [*EIG, "--method", "analytic", "--json"],
        [*EIG, "--method", "chebyshev", "--json"],
        ["eig", "--model", "A", "--nu", "0.5", "--H", "5", "--method", "fem", "--json"],
    ],
    ids=["criterion", "analytic", "chebyshev", "fem"],
)
def test_the_model_is_resolved_once_at_the_edge(argv: list[str], monkeypatch: pytest.MonkeyPatch, capsys) -> None:
    """A command turns its --model name into a Model once (args.model_from_args) and
    passes the Model inward: get_model sees a name exactly once, and the inner layers
    (the transport laws, the Loose-Hess helpers, the steady solver) never call it."""
    import traceback

    import fem_band.physics.models as M
    from fem_band.app.cli.main import main

    real, calls = M.get_model, []

    def counting(name: object, /, **params: object) -> object:
        frame = traceback.extract_stack(limit=2)[0]
        calls.append((frame.filename.replace(os.sep, "/"), frame.name, isinstance(name, str)))
        return real(name, **params)  # type: ignore[arg-type]

    counting.__wrapped__ = real  # type: ignore[attr-defined]

    def bound() -> list[Any]:  # fem_band modules that bound the name (a wrapper left by an earlier run too)
        return [
            m
            for m in list(sys.modules.values())
            if getattr(m, "__name__", "").startswith("fem_band")
            and getattr(getattr(m, "get_model", None), "__wrapped__", getattr(m, "get_model", None)) is real
        ]

    monkeypatch.setattr(M, "get_model", counting)
    for mod in bound():
        monkeypatch.setattr(mod, "get_model", counting)
    try:
        assert main(argv) == 0
    finally:
        for mod in bound():  # modules first imported during the run bound the wrapper: unbind it
            if mod is not M:
                mod.get_model = real
    capsys.readouterr()
    assert sum(named for _, _, named in calls) == 1, calls
    inner = [(f, fn) for f, fn, _ in calls if f.endswith(INNER_MODULES) or fn in INNER_FUNCTIONS]
    assert inner == [], inner


def test_unused_petsc_option_is_said_on_stderr_not_stdout() -> None:
    """PETSc lists options nothing used on stdout at exit; with --json stdout
    must stay one JSON object, and the misspelt option is still reported."""
    pytest.importorskip("dolfinx")
    env = dict(os.environ, PETSC_OPTIONS="-fem_band_eps_tolx 1e-12 -fem_band_eps_tol 1e-13")
    out = subprocess.run(
        [sys.executable, "-m", "fem_band", "eig", "--model", "A", "--nu", "0.5", "--H", "50", "--nev", "2", "--json"],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["complete"] is True
    from fem_band.core.compat import PETSc

    if hasattr(PETSc.Options(), "used"):  # petsc4py can tell which options were read
        assert out.stderr.strip() == "fem-band: warning: PETSc options set but not used: -fem_band_eps_tolx"


def test_missing_factor_package_is_exit_2_one_line() -> None:
    """A -pc_factor_mat_solver_type the PETSc build lacks, under a prefix whose solver has no
    check of its own (here the Hopf expansion's q20 solve): exit 2 and one line naming the
    option, not a PETSc traceback (exit 1)."""
    pytest.importorskip("dolfinx")
    env = {**ENV, "PETSC_OPTIONS": "-fem_band_landau_hopf_q20_pc_factor_mat_solver_type nosuchpkg"}
    r = subprocess.run(
        [sys.executable, "-m", "fem_band", "landau", "--model", "Ad", "--nu", "0.1", "--H", "9.4", "--json"],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and r.stdout == "", r.stderr
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert "fem_band_landau_hopf_q20_pc_factor_mat_solver_type = nosuchpkg" in lines[0], lines[0]


@pytest.mark.parametrize("command", ["evolve", "evolve2d"])
def test_petsc_option_without_a_value_after_a_space_is_the_value(command: str) -> None:
    """``--petsc -opt`` was read as the unknown option "-opt" (exit 2, "expected one
    argument"); only ``--petsc=-opt`` worked. Both spellings give the same value, and a
    negative number after another option is still that option's value."""
    from fem_band.app.cli.main import build_parser

    parser = build_parser()
    base = [command, "--model", "A", "--nu", "0.5", "--H", "50", *(["--kx", "1"] if command == "evolve2d" else [])]
    spaced = parser.parse_args([*base, "--petsc", "-fem_band_dyn_ts_monitor"])
    joined = parser.parse_args([*base, "--petsc=-fem_band_dyn_ts_monitor"])
    assert spaced.petsc == joined.petsc == "-fem_band_dyn_ts_monitor"
    both = parser.parse_args([*base, "--petsc", "-a 1 -b", "--t-end", "2"])
    assert both.petsc == "-a 1 -b" and both.t_end == 2.0

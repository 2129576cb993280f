"""The 2D flow periodic in x (fem_band.dynamics2d): x-invariant data against the 1D
flow, the linear phase of a k_x mode against the k_x eigen-solver, mass, x-shift
equivariance, the size guard and the command line."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("dolfinx")

from fem_band.core.compat import PETSc  # noqa: E402
from fem_band.core.errors import InputError  # noqa: E402
from fem_band.dynamics.initial import perturbation, uniform_spectrum  # noqa: E402
from fem_band.dynamics.integrator import Integrator, Settings  # noqa: E402
from fem_band.dynamics.problem import FlowProblem  # noqa: E402
from fem_band.dynamics2d import api  # noqa: E402
from fem_band.dynamics2d.api import evolve2d  # noqa: E402
from fem_band.dynamics2d.problem import FlowProblem2D  # noqa: E402


def options(**values: Any) -> None:
    opts = PETSc.Options(api.PREFIX)
    for k, v in values.items():
        opts.setValue(k, v)


def clear(*keys: str) -> None:
    opts = PETSc.Options(api.PREFIX)
    for k in keys:
        opts.delValue(k)


def test_x_invariant_data_reproduces_the_1d_flow() -> None:
    """The 1D mode-1 perturbation of uniform A (ν 0.5, H 50), extended constantly in x:
    the 2D run is the 1D run on the same y nodes and degree (the tensor-product space
    contains the 1D one and the x-terms vanish on it), to the solver tolerance; measured
    20 fixed steps."""
    p1 = FlowProblem("A", 0.5, 50, 0.9, mesh="uniform4", degree=3)
    mode = uniform_spectrum(p1, 4).modes[0]
    x1 = perturbation(p1, mode, 1e-3)
    s = Settings(t_end=10.0, tol=1e-8, dt0=0.5)
    for prefix in ("t_2d_ref_", "t_2d_inv_"):  # the same fixed steps for both
        PETSc.Options(prefix).setValue("ts_adapt_type", "none")
    tr1 = Integrator(p1, s, prefix="t_2d_ref_").run(x1)
    pb = FlowProblem2D("A", 0.5, 50, 0.9, Lx=2.0, nx=3, y_mesh="uniform4", degree=3)
    x2 = pb.from_profiles({n: p1.field(x1, i) for n, i in (("nu", 0), ("u", 1), ("v", 2), ("theta", 3))})
    tr2 = Integrator(pb, s, prefix="t_2d_inv_").run(x2)  # type: ignore[arg-type]
    assert tr2.steps == tr1.steps == 20
    moved = max(np.abs(tr1.X[-1] - tr1.X[0]).max(), 1e-300)
    for i in range(4):
        y, f1 = p1.field(tr1.X[-1], i)
        f2 = tr2.X[-1][pb.sub[i][1]]
        assert np.abs(f2 - np.interp(pb.xy[i][1], y, f1)).max() <= 1e-8 * moved


def test_mass_is_conserved_to_rounding_from_x_dependent_noise() -> None:
    """BDF2 (the default): ∫ν kept to rounding (measured 1.6e-15) while ν varies in x."""
    r = evolve2d(
        "A",
        0.5,
        50,
        Lx=3.0,
        nx=3,
        y_mesh="uniform3",
        degree=2,
        init="noise:3",
        amplitude=1e-2,
        settings=Settings(t_end=2.0, tol=1e-8),
    )
    s = r.summary
    nu = r.trajectory.X[-1][r.problem.nu_dofs()]
    assert nu.max() - nu.min() > 1e-3  # a real 2D state
    assert s["mass_error"] <= 1e-13
    assert s["final_state"] == "undetermined" and s["complete"] is False


def growth(nx: int) -> tuple[float, float, dict[str, Any]]:
    options(ts_bdf_order=4)
    try:
        r = evolve2d(
            "A",
            0.5,
            150,
            Lx=2 * math.pi,
            nx=nx,
            y_mesh="uniform4",
            degree=3,
            init="mode2d:1",
            amplitude=1e-6,
            settings=Settings(t_end=30.0, tol=1e-10),
        )
    finally:
        clear("ts_bdf_order")
    s = r.summary
    return s["growth_rate_measured"], s["growth_rate_linear"], s


def test_linear_growth_of_a_kx_mode_matches_the_kx_solver_under_refinement() -> None:
    """Uniform A, ν 0.5, H 150, k_x = 1 (L_x = 2π): the real leading mode (ω = 0.01247 on
    these y nodes, the k_x solver on the same y nodes and degree). From the projected start
    (the 2D operator's eigenvector) the measured rate is the 2D eigenvalue (to 1e-9 here), whose
    error converges in N_x at order 2(p − 1) = 4 (ν is in Q2): relative error 3.216e-3 (N_x 3),
    1.009e-3 (4) over t ≤ 30, i.e. order 4.0 (the 2D eigenvalue alone: 1.9e-4, 5.5e-5 at N_x 6, 8,
    orders 4.1, 4.4). From the interpolated start (the last stop) it measured 6.4e-3 and 1.2e-3:
    the start's other eigenvectors, not the x-discretisation, had set the N_x 3 value."""
    g3, lin, s3 = growth(3)
    g4, lin4, s = growth(4)
    assert lin4 == lin and lin > 0
    for g, ss in ((g3, s3), (g4, s)):
        assert abs(g / ss["growth_rate_discrete"] - 1) <= 1e-6  # the time stepper's share
    e3, e4 = abs(g3 / lin - 1), abs(g4 / lin - 1)
    order = math.log(e3 / e4) / math.log(4 / 3)
    assert 3.5 <= order <= 5.0, (e3, e4, order)  # 2(p − 1) = 4 expected
    assert e4 <= 1.1e-3
    assert s["dominant_kx"] == pytest.approx(1.0)


def test_a_shift_of_the_initial_data_shifts_the_solution() -> None:
    """A mode2d start shifted by one cell (L_x/N_x) in x ends shifted by one cell: the
    mesh is invariant under that shift, so to the solver tolerance."""
    nx, Lx, k = 3, 2 * math.pi, 1.0
    runs = []
    for phase in (0.0, -k * Lx / nx):  # Re(X̂ e^{ik(x − φ/k)}): state 1 at x is state 0 at x + L_x/N_x
        runs.append(
            evolve2d(
                "A",
                0.5,
                150,
                Lx=Lx,
                nx=nx,
                y_mesh="uniform3",
                degree=2,
                init="mode2d:1",
                amplitude=1e-2,
                phase=phase,
                settings=Settings(t_end=5.0, tol=1e-9),
            )
        )
    pb = runs[0].problem
    X0, X1 = runs[0].trajectory.X[-1], runs[1].trajectory.X[-1]
    pert = np.abs(X0 - runs[0].x_base).max()
    h = Lx / nx
    for i in range(4):
        xs, ys = pb.xy[i]
        dofs = pb.sub[i][1]
        key = {(wrap(a, Lx), round(float(b), 9)): d for a, b, d in zip(xs, ys, dofs)}
        shifted = np.array([key[(wrap(a + h, Lx), round(float(b), 9))] for a, b in zip(xs, ys)])
        # measured 1.4e-12 (θ), 7e-14 (ν)
        assert np.abs(X0[shifted] - X1[dofs]).max() <= 1e-9 * pert


def wrap(x: float, L: float) -> float:
    v = round(float(np.mod(x, L)), 9)
    return 0.0 if math.isclose(v, L) else v


def test_size_guard_refuses_before_anything_is_built(monkeypatch: pytest.MonkeyPatch) -> None:
    import fem_band.dynamics2d.problem as problem

    def boom(*a: Any, **k: Any) -> None:
        raise AssertionError("built")

    monkeypatch.setenv("FEM_BAND_MAX_DOFS", "1000")
    monkeypatch.setattr(problem, "PeriodicStrip", boom)
    with pytest.raises(InputError, match="unknowns exceed the allowed range"):
        evolve2d("A", 0.5, 50, Lx=4.0, nx=16, y_mesh="uniform8", degree=4)
    with pytest.raises(InputError, match="kx"):
        evolve2d("A", 0.5, 50, Lx=4.0, nx=4, y_mesh="uniform2", degree=2, init="mode2d:1")
    with pytest.raises(InputError, match="init"):
        evolve2d("A", 0.5, 50, Lx=4.0, nx=4, y_mesh="uniform2", degree=2, init="mode:1")
    # a harmonic the strip's cell-edge grid cannot see (m = 4 > N_x/2 = 1): once accepted, then the
    # k_x solver failed (exit 3) or the run's dominant_kx could not name it
    with pytest.raises(InputError, match=r"kx = 4 is outside the allowed range for 3 cells along x: \|kx\| <= 1 \*"):
        evolve2d("A", 0.5, 50, Lx=2 * math.pi, nx=3, y_mesh="uniform2", degree=2, init="mode2d:4")
    # L_x beyond what the prism's coordinates resolve: refused by name (once NaN inside the build)
    for Lx in (1e300, 1e-300, 2e7, 5e-4):
        with pytest.raises(InputError, match=r"Lx = .* outside the allowed range \[0.001, 1e\+07\]"):
            evolve2d("A", 0.5, 50, Lx=Lx, nx=4, y_mesh="uniform2", degree=2)
    # the 2D count at the requested degree, not the 1D mesh guard's (which named degree 6)
    for y_mesh in ("uniform300000", "wall300000"):
        with pytest.raises(InputError, match="cells = 4 300000 at degree 2: 15600028 unknowns"):
            evolve2d("A", 0.5, 50, Lx=4.0, nx=4, y_mesh=y_mesh, degree=2)


def test_an_unstable_base_with_a_small_perturbation_is_not_steady() -> None:
    """Uniform A, H 150, k_x = 1 grows at 0.0125: a 1e-9 mode moves at ~1e-11 < steady-tol,
    and was called steady after 3 steps (t = 4e-4). The guard: the strip's largest growth rate."""
    r = evolve2d(
        "A",
        0.5,
        150,
        Lx=2 * math.pi,
        nx=3,
        y_mesh="uniform4",
        degree=3,
        init="mode2d:1",
        amplitude=1e-9,
        settings=Settings(t_end=1.0),
    )
    s = r.summary
    assert s["final_state"] != "steady" and s["t_final"] == pytest.approx(1.0, rel=1e-12), s["reason"]
    # the guard's rate is the k_x = 1 mode's (the strip's harmonics m = 0, 1 at N_x 3: k_x 0 is stable)
    assert s["growth_rate_linear_strip"] == pytest.approx(s["growth_rate_linear"], rel=1e-12)
    assert s["growth_rate_linear_strip"] == pytest.approx(0.0124694, rel=1e-4)


def cli(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    e = dict(os.environ)
    e.update(env or {})
    return subprocess.run([sys.executable, "-m", "fem_band", "evolve2d", *args], capture_output=True, text=True, env=e)


@pytest.mark.parametrize(
    ("args", "word"),
    [
        (["--Lx", "-1"], "Lx"),
        (["--Lx", "1e300"], "Lx"),
        (["--kx", "1e300"], "kx"),
        (["--kx", "1e-300"], "kx"),
        (["--Lx", "3", "--out", sys.executable], "out = "),  # a file: once a traceback after the run
        (["--Lx", "3", "--out", os.path.join(sys.executable, "sub")], "out = "),
        (["--Lx", "3", "--base", f"file:{__file__}"], "base = file:"),  # once named "init"
        (["--Lx", "3", "--cells", "2", "4"], "cells"),
        (["--Lx", "3", "--init", "mode2d:1.3"], "kx"),
        (["--Lx", "3", "--base", "bogus"], "base"),
        (["--Lx", "3", "--base", "band:0"], "base = "),
        (["--Lx", "3", "--base", "band:2:2"], "base = "),
        (["--Lx", "3", "--base", "band:3"], "base = band:3:1: H = 50"),  # H 50 is below H_3: the band solver's own line
        (["--Lx", "3", "--cells", "400", "400"], "unknowns"),
        (["--Lx", "3", "--checkpoint-every", "5"], "checkpoint-every"),  # needs --out
        (["--Lx", "3", "--init", "state:"], "init"),
    ],
)
def test_cli_bad_input_is_one_line_and_exit_2(args: list[str], word: str) -> None:
    r = cli("--model", "A", "--nu", "0.5", "--H", "50", *args)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and word in lines[0] and "Traceback" not in r.stderr


def test_cli_json_and_files(tmp_path: Path) -> None:
    out = tmp_path / "run"
    r = cli(
        "--model",
        "A",
        "--nu",
        "0.5",
        "--H",
        "150",
        "--kx",
        "1",
        "--cells",
        "3",
        "2",
        "--degree",
        "2",
        "--init",
        "mode2d:1",
        "--t-end",
        "0.3",
        "--json",
        "--out",
        str(out),
    )
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    for key in (
        "final_state",
        "t_final",
        "dominant_kx",
        "growth_rate_measured",
        "growth_rate_linear",
        "mass_error",
        "nu_min",
        "nu_max",
        "steps",
        "beta_d_walls",
        "time_per_step",
        "unknowns_per_second",
        "complete",
    ):
        assert key in s
    assert s["t_final"] == pytest.approx(0.3) and s["mass_error"] <= 1e-13
    assert (out / "series.xdmf").is_file() and (out / "series.h5").is_file() and (out / "nu_00.png").is_file()
    assert (out / "nu.gif").is_file() and s["files"]["animation"].endswith("nu.gif")
    assert "series.h5" in (out / "series.xdmf").read_text()
    assert not [p for p in out.iterdir() if p.name.startswith(".")]


MPIEXEC = os.path.join(os.path.dirname(sys.executable), "mpiexec")


@pytest.mark.skipif(not os.path.exists(MPIEXEC), reason="no mpiexec beside the interpreter")
def test_mpiexec_2_matches_the_serial_run() -> None:
    """The mesh really distributed (rank 0 holds half of the 12 cells) and the numbers the
    same to solver tolerance (measured to t = 5 through the API: final states 6e-14 apart, the same steps)."""
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    argv = [
        "evolve2d",
        "--model",
        "A",
        "--nu",
        "0.5",
        "--H",
        "150",
        "--kx",
        "1",
        "--cells",
        "4",
        "3",
        "--degree",
        "2",
        "--init",
        "mode2d:1",
        "--amplitude",
        "1e-2",
        "--t-end",
        "2",
        "--tol",
        "1e-9",
        "--json",
    ]
    env = {**os.environ, "PYTHONPATH": root}
    out = []
    for launch in ([], [MPIEXEC, "-n", "2"]):
        r = subprocess.run([*launch, sys.executable, "-m", "fem_band", *argv], capture_output=True, text=True, env=env)
        assert r.returncode == 0, r.stderr
        out.append(json.loads(r.stdout))
    serial, par = out
    assert serial["ranks"] == 1 and par["ranks"] == 2
    assert 0 < par["cells_on_rank0"] < 12 == serial["cells_on_rank0"]
    assert par["steps"] == serial["steps"]
    for key in ("nu_max", "nu_min", "beta_d_walls"):
        assert par[key] == pytest.approx(serial[key], rel=1e-10, abs=1e-13), key
    # t <= 2 is too short a linear phase for a rate: both say so, in the same words
    assert par["growth_rate_measured"] is None and par["growth_rate_why_none"] == serial["growth_rate_why_none"]
    assert par["mass_error"] <= 1e-13


def test_base_from_a_band_csv_is_extended_constantly_in_x(tmp_path: Path) -> None:
    """A band CSV (columns y, nu, T, u, u_y) as the base: here uniform shear written as a
    profile, which must come back as the exact uniform vector at every x."""
    from fem_band.dynamics2d.initial import base_state, line_problem

    pb = FlowProblem2D("A", 0.5, 50, 0.9, Lx=2.0, nx=3, y_mesh="uniform3", degree=2)
    y = np.linspace(-0.5, 0.5, 41)
    T0 = pb.uniform.T0
    csv = tmp_path / "band.csv"
    np.savetxt(csv, np.column_stack([y, 0.5 + 0 * y, T0 + 0 * y, y, 1 + 0 * y]), delimiter=",")
    x = base_state(pb, line_problem(pb), f"file:{csv}")
    assert np.abs(x - pb.uniform_vector()).max() <= 1e-12
    with pytest.raises(InputError, match="no such file"):
        base_state(pb, line_problem(pb), f"file:{tmp_path / 'missing.csv'}")


def test_classification_travelling_and_not_moving() -> None:
    """A state translated at a known speed is ``travelling`` with that speed; a state that
    does not move along x but is not steady is ``undetermined`` (it was once reported as
    travelling at speed 2e-18: fem-band evolve2d ν 0.05 H 20 k_x 0.3 to t 3000)."""
    from fem_band.dynamics2d.analysis import classify

    pb = FlowProblem2D("A", 0.5, 50, 0.9, Lx=4.0, nx=8, y_mesh="uniform2", degree=2)
    t = np.linspace(0.0, 30.0, 31)
    c = 0.01
    X = np.array([pb.uniform_vector() for _ in t])
    xs, ys = pb.xy[0]
    for j, tj in enumerate(t):
        X[j, pb.nu_dofs()] += 1e-2 * np.cos(2 * np.pi * (xs - c * tj) / pb.Lx) * np.cos(np.pi * (ys + 0.5))
    v = classify(pb, t, X, "t_end", "t reached t_end", 1e-6)
    assert v.final_state == "travelling" and v.speed == pytest.approx(c, rel=1e-9)
    still = np.array([X[0] for _ in t])
    w = classify(pb, t, still, "t_end", "t reached t_end", 1e-6)
    assert w.final_state == "undetermined" and not w.complete and "not moving" in w.reason


def test_ctrl_c_inside_the_time_stepping_is_one_line_and_status_130() -> None:
    """SIGINT when the process says it is inside a TS Jacobian callback (the phase
    ``time-step`` of fem_band.core.progress; no sleep): one line, status 130."""
    import signal

    from fem_band.core.progress import PHASE_FD_ENV

    r, w = os.pipe()
    args = ["--model", "A", "--nu", "0.5", "--H", "50", "--Lx", "6", "--cells", "3", "2", "--degree", "2"]
    p = subprocess.Popen(
        [sys.executable, "-m", "fem_band", "evolve2d", *args, "--t-end", "1e6", "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, PHASE_FD_ENV: str(w)},
        pass_fds=(w,),
    )
    os.close(w)
    seen: list[str] = []
    with os.fdopen(r) as phases:
        for line in phases:
            seen.append(line.strip())
            if seen[-1] == "time-step":
                break
    assert seen[-1:] == ["time-step"], (seen, p.communicate())
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=600)  # a guard against a hang only
    assert p.returncode == 130 and err.strip() == "fem-band: interrupted" and out == "", (p.returncode, err, out)


def discrete_value(nx: int, degree: int, y_mesh: str = "uniform4") -> tuple[complex, complex, float]:
    """(ω₂, ω, cosine): the 2D operator's eigenvalue nearest the k_x mode (the projection of the
    mode2d start, initial.discrete_mode) and the k_x solver's ω, uniform A ν 0.5 H 50, k_x 0.25."""
    from fem_band.dynamics2d.initial import discrete_mode, kx_mode, kx_solver, mode_basis

    k = 0.25
    pb = FlowProblem2D("A", 0.5, 50, 0.9, Lx=2 * math.pi / k, nx=nx, y_mesh=y_mesh, degree=degree)
    xb = pb.uniform_vector()
    mode = kx_mode(pb, xb, k, 1, kx_solver(pb, xb))
    dm = discrete_mode(pb, xb, mode, mode_basis(pb, xb, mode, k))
    return dm.value, complex(mode.value), dm.cosine


def test_the_2d_eigenvalue_of_a_travelling_kx_pair_converges_at_order_2p() -> None:
    """H 50, k_x 0.25: the leading pair ω = −0.0079225 ± 0.10579i (uniform4, Q4) decays 13 times
    slower than it turns, so the relative error of its decay rate is ~13× that of ω. Q4 (ν in
    Q3): the 2D operator's decay rate converges to the k_x solver's at order ≈ 9 in N_x
    (measured 1.6e-4, 3.8e-6, 2.7e-7 at N_x 4, 6, 8; Q3 is pre-asymptotic there: 3.9e-3,
    1.5e-3, 6.5e-4, 4.0e-5 at N_x 4, 6, 8, 12 — the ~order 2.4 the last stop measured — and
    tends to order 2(p − 1) = 4 only beyond)."""
    errs = []
    for nx in (4, 6, 8):
        w2, w, cos = discrete_value(nx, 4)
        assert cos > 0.99
        errs.append(abs(w2.real / w.real - 1))
        assert abs(w2.imag / w.imag - 1) <= errs[-1]  # the frequency converges faster (relative)
    orders = [math.log(errs[i] / errs[i + 1]) / math.log(b / a) for i, (a, b) in enumerate([(4, 6), (6, 8)])]
    assert min(orders) >= 7.0, (errs, orders)  # at least 2(p − 1) = 6 expected; measured 9.2, 9.2
    assert errs[1] <= 1e-5 and errs[2] <= 1e-6


def test_decay_rate_of_the_h50_travelling_pair_meets_1e_4_from_the_projected_start() -> None:
    """Uniform A ν 0.5, H 50, k_x 0.25 (L_x 8π), y = uniform3, Q4, N_x 5, BDF4, tol 1e-10, t ≤ 40,
    from the projected mode2d start: the measured decay rate is the 2D operator's (to the time
    stepper's 6.0e-6) and within 1e-4 of the k_x solver's (measured 2.7e-5; the 2D operator's
    own 2.1e-5, N_x 4: 1.6e-4, order ≈ 9). The frequency agrees to 6.5e-7.
    Finer runs (docs/dynamics2d.md): uniform4, t ≤ 150, N_x 4, 6, 8: 1.7e-4, 1.3e-5, 9.2e-6."""
    options(ts_bdf_order=4)
    try:
        r = evolve2d(
            "A",
            0.5,
            50,
            Lx=8 * math.pi,
            nx=5,
            y_mesh="uniform3",
            degree=4,
            init="mode2d:0.25",
            amplitude=1e-6,
            settings=Settings(t_end=40.0, tol=1e-10),
        )
    finally:
        clear("ts_bdf_order")
    s = r.summary
    g, w, w2 = s["growth_rate_measured"], s["growth_rate_linear"], s["growth_rate_discrete"]
    assert w < 0 and s["frequency_linear"] != 0  # a decaying travelling pair
    assert abs(g / w2 - 1) <= 2e-5  # time stepping and fit
    assert abs(w2 / w - 1) <= 5e-5  # the x-discretisation at N_x 5
    assert abs(g / w - 1) <= 1e-4
    assert abs(s["frequency_measured"] / s["frequency_linear"] - 1) <= 1e-5
    assert s["projection_cosine"] > 0.9999


def test_y_mode_adds_the_1d_leading_mode_extended_in_x() -> None:
    """``y_mode``: the base's leading k_x = 0 mode (the k_x solver at k = 0) added to the start
    is the 1D evolve's mode-1 perturbation (the 1D eigen-solver of the time-stepping problem,
    another code path) extended constantly in x, sign convention included; uniform A ν 0.5
    H 50 (mode 1 leads, 3.38e-4), y = uniform8, Q4. No time stepping beyond one step."""
    p1 = FlowProblem("A", 0.5, 50, 0.9, mesh="uniform8", degree=4)
    mode = uniform_spectrum(p1, 4).modes[0]
    assert mode.n == 1
    a = 1e-3
    x1 = perturbation(p1, mode, a)
    r = evolve2d(
        "A", 0.5, 50, Lx=2.0, nx=3, y_mesh="uniform8", degree=4, init="none", y_mode=a,
        settings=Settings(t_end=1e-3, max_steps=1),
    )  # fmt: skip
    pb, x0 = r.problem, r.trajectory.X[0]
    assert r.summary["y_mode_n"] == 1 and r.summary["y_mode_growth_rate"] == pytest.approx(mode.value.real, rel=1e-8)
    for name, i in (("nu", 0), ("u", 1), ("v", 2)):
        xs, ys = pb.xy[i]
        y1, f1 = p1.field(x1, i)
        want = np.interp(ys, y1, f1 - p1.field(p1.uniform_vector(), i)[1])
        got = x0[pb.sub[i][1]] - r.x_base[pb.sub[i][1]]
        scale = np.abs(want).max() if name != "v" else a
        # the same discrete eigenvector from two eigen-solvers: agreement to their tolerances
        assert np.abs(got - want).max() <= 1e-7 * scale, name
    with pytest.raises(InputError, match="y_mode"):
        evolve2d("A", 0.5, 50, Lx=2.0, nx=3, y_mesh="uniform4", degree=3, y_mode=-1.0)


def test_the_banded_a_h50_long_wave_meets_1e_4_on_the_2d_operator() -> None:
    """The banded A state (ν̄ 0.5, H 50, mode 1; the band relaxed to the discrete steady state by
    the 1D flow on y = uniform8, Q4) and its unstable travelling long wave at k_x 0.004
    (L_x = 1570.8): the 2D operator's eigenvalue nearest the k_x solver's mode (the projection of a
    mode2d start; the measured rate of a run from it is that eigenvalue to the time stepper's share)
    against the k_x solver on the same y nodes. Measured (docs/dynamics2d.md): growth 3.2e-6, 9.5e-7,
    frequency 1.5e-5, 5.1e-7 relative at N_x 4, 6 (k h 1.57, 1.05). Q3 on these y nodes stops at a
    3.7e-4 floor in the growth rate (a y-discretisation difference between the two problems: it falls
    to 1.1e-5 on uniform16, and Q4's 1.1e-6 floor to 1e-9); the last stop's 8.8e-4 (Q3, N_x 4, the 2D
    operator 5.4e-4) was mostly that floor."""
    from fem_band.banded.api import banded_state
    from fem_band.dynamics2d.initial import discrete_mode, kx_mode, kx_solver, mode_basis

    st, _ = banded_state("A", 0.5, 50, mode=1, stability=False)
    prof = st.profile()
    p1 = FlowProblem("A", 0.5, 50, 0.9, mesh="uniform8", degree=4)
    y = prof["y"]
    x1 = p1.set_fields(p1.uniform_vector(), {"nu": (y, prof["nu"]), "u": (y, prof["u"]), "T": (y, prof["T"])})
    x1[p1.nu_dofs()] += 0.5 - p1.mass(x1)
    tr = Integrator(p1, Settings(t_end=1e7, tol=1e-8, steady_tol=1e-11)).run(x1)
    assert tr.reason == "steady" and p1.snapshot(tr.x_end).beta_d == pytest.approx(0.26719856, rel=1e-7)
    k, errs = 0.004, []
    for nx in (4, 6):
        pb = FlowProblem2D("A", 0.5, 50, 0.9, Lx=2 * math.pi / k, nx=nx, y_mesh="uniform8", degree=4)
        xb = pb.from_profiles({n: p1.field(tr.x_end, i) for i, n in enumerate(("nu", "u", "v", "theta"))})
        mode = kx_mode(pb, xb, k, 1, kx_solver(pb, xb))
        w = complex(mode.value)
        assert w.real == pytest.approx(9.887e-5, rel=1e-3) and w.imag == pytest.approx(1.8112e-3, rel=1e-3)
        w2 = discrete_mode(pb, xb, mode, mode_basis(pb, xb, mode, k)).value
        errs.append((abs(w2.real / w.real - 1), abs(w2.imag / w.imag - 1)))
    for growth, frequency in errs:
        assert growth <= 1e-4 and frequency <= 1e-4, errs
    assert errs[1][0] < 0.5 * errs[0][0] and errs[1][1] < 0.1 * errs[0][1], errs  # falling with N_x


def test_y_mode_refuses_a_leading_mode_without_a_density_part() -> None:
    """Dilute uniform A (ν 0.05, H 20) is y-stable and its leading k_x = 0 mode (−0.326) is
    thermal: max |ν'| ~ 4e-15 of max |θ'|. Normalised to max |ν'| = 1 it was rounding noise
    blown up to θ' ~ 1e14, and the run failed as if it had not converged (exit 3) instead of
    naming the input; y_mode now refuses it (InputError, exit 2), before any time step."""
    with pytest.raises(InputError, match="y_mode: the leading k_x = 0 mode .* has no density part"):
        evolve2d(
            "A", 0.05, 20, Lx=20.94, nx=3, y_mesh="uniform4", degree=3, init="none", y_mode=1e-3,
            settings=Settings(t_end=1e-3, max_steps=1),
        )  # fmt: skip


def test_the_x_fluxes_by_parts_are_the_strong_form_with_its_edge_jumps() -> None:
    """The residual integrates c_k f_k,xx by parts along the periodic x (module docstring of
    problem.py). A second route sharing only physics.forms.residual: the strong-x form with the
    cell-wise f_xx plus the line measure of f_x's jumps on the edges x = const,
    −∫_E {c_k}[[∂x f_k n_x]] (the distributional f_xx). At a nonlinear x-dependent state (every
    field modulated, O(0.05)) with the full 3p+2 rule along x too they agree to quadrature
    rounding (measured 3.7e-12 relative; a dropped or mis-signed term is O(1e-2) or more); the
    default 2p+1 rule along x changes the residual by its quadrature error (measured 3.1e-6)
    and keeps the mass rows' sum d/dt ∫ν to rounding (measured 3e-18)."""
    import ufl

    from fem_band.core.compat import dolfinx
    from fem_band.physics.forms import XDerivatives, residual

    p, kw = 3, {"Lx": 3.0, "nx": 6, "y_mesh": "uniform4", "degree": 3}
    full = FlowProblem2D("A", 0.5, 50, 0.9, **kw, x_quadrature_degree=3 * p + 2)
    default = FlowProblem2D("A", 0.5, 50, 0.9, **kw)
    k = 2 * math.pi / full.Lx
    x = full.uniform_vector()
    for i, a in ((0, 0.05), (1, 0.03), (2, 0.02), (3, 0.04)):
        xs, ys = full.xy[i]
        x[full.sub[i][1]] += a * np.cos(k * xs + 0.3 * i) * np.cos(math.pi * ys)
    x[full.wall_dofs] = full.wall_values
    xdot = 1e-3 * np.sin(np.arange(x.size))
    F = full.residual(x, xdot)
    S, qd = full.strip, 3 * p + 2
    U, Ud = full.U, full.Udot
    nu, u, v, th = (U[i] for i in range(4))
    T = ufl.exp(th)
    W = ufl.TestFunction(full.V)
    first = (S.dx(nu), S.dx(u), S.dx(v), S.dx(T))
    second = tuple(ufl.variable(S.dx(f)) for f in first[1:])
    strong = residual(
        full.model, (nu, u, v, T), (Ud[0], Ud[1], Ud[2], T * Ud[3]), [W[i] for i in range(4)],
        full.H, full.e, qd, x=XDerivatives(first, (0, *second)),
    )  # fmt: skip
    integrand = sum(itg.integrand() for itg in strong.integrals())
    nx = S.n_x()
    jumps = sum(
        -ufl.avg(ufl.diff(integrand, s)) * (S.dx(f)("+") * nx("+") + S.dx(f)("-") * nx("-"))
        for s, f in zip(second, (u, v, T))
    )
    U.x.array[:], Ud.x.array[:] = x, xdot
    G = dolfinx.fem.assemble_vector(dolfinx.fem.form(strong + jumps * S.dS_across_x({"quadrature_degree": qd})))
    G = G.array.copy()
    G[full.wall_dofs] = F[full.wall_dofs]
    scale = np.abs(F).max()
    assert np.abs(F - G).max() <= 1e-10 * scale
    Fd = default.residual(x, xdot)
    assert 0 < np.abs(Fd - F).max() <= 1e-5 * scale
    m = default.nu_dofs()
    assert abs(Fd[m].sum() - default.mass(xdot) * default.Lx) <= 1e-15

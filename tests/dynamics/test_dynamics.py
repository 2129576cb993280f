"""The nonlinear initial-value problem (fem_band.dynamics): linear phase against the
eigen-solver, end state against the steady solver's branch, invariants, order, bad input."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from functools import cache
from typing import Any

import numpy as np
import pytest

from fem_band.core.compat import PETSc
from fem_band.core.errors import InputError
from fem_band.dynamics.analysis import LinearWindow, ModalProjector
from fem_band.dynamics.api import evolve
from fem_band.dynamics.initial import parse_init, perturbation, uniform_spectrum
from fem_band.dynamics.integrator import Integrator, Settings
from fem_band.dynamics.problem import FlowProblem


def options(prefix: str, **values: Any) -> str:
    """Set PETSc options under a prefix of the test's own (the database is global)."""
    opts = PETSc.Options(prefix)
    for k, v in values.items():
        opts.setValue(k, v)
    return prefix


def linear_phase(model: str, nu: float, H: float, n: int, t_end: float, tol: float) -> tuple[complex, Any, Any]:
    """From uniform shear + 1e-6 × eigenvector of mode n, BDF4: (eigenvalue, fit, trajectory)."""
    pb = FlowProblem(model, nu, H, 0.9)
    spec = uniform_spectrum(pb, 6)
    mode = next(m for m in spec.modes if m.n == n)
    x0 = perturbation(pb, mode, 1e-6)
    prefix = options(f"t_lin_{model}_", ts_bdf_order=4)
    project, window = ModalProjector(pb, mode), LinearWindow()

    def observe(t: float, x: np.ndarray) -> tuple[float]:
        window.offer(t, complex(project(x)[0]), float(np.max(np.abs(x[pb.nu_dofs()] - pb.nu_bar))))
        return ()

    tr = Integrator(pb, Settings(t_end=t_end, tol=tol), prefix=prefix).run(x0, observe=observe)
    return mode.value, window.fit(), tr


def test_linear_phase_stationary_mode_A() -> None:
    """Model A, ν̄ 0.5, H 50: the measured growth rate is the eigen-solver's to ≤ 1e-5
    relative (measured 1.7e-9 with the error control relative to the perturbation;
    4.2e-6 before), mass to ≤ 1e-12 (measured 5e-14)."""
    w, fit, tr = linear_phase("A", 0.5, 50.0, 1, 2000.0, 1e-12)
    assert w.imag == 0.0 and w.real > 0
    assert tr.reason == "t_end"
    assert abs(fit.growth_rate - w.real) <= 1e-5 * abs(w.real)
    assert np.max(np.abs(tr.mass - tr.mass[0])) <= 1e-12 * tr.mass[0]


def test_linear_phase_travelling_mode_Ad() -> None:
    """Model Ad, ν 0.1, H 100 (leading mode n = 5 travelling): growth rate and frequency
    to ≤ 1e-5 relative (measured 3.4e-6, 5.4e-7)."""
    w, fit, tr = linear_phase("Ad", 0.1, 100.0, 5, 100.0, 1e-14)
    assert abs(w.imag) > 10 * abs(w.real) > 0
    assert abs(fit.growth_rate - w.real) <= 1e-5 * abs(w.real)
    assert abs(abs(fit.frequency) - abs(w.imag)) <= 1e-5 * abs(w.imag)
    assert np.sign(fit.frequency) == np.sign(w.imag)


@cache
def end_state_A() -> Any:
    return evolve("A", 0.5, 50.0, 0.9, init="mode:1", amplitude=1e-3, settings=Settings(t_end=1e6))


def test_end_state_A_is_the_steady_banded_state() -> None:
    """Model A, ν̄ 0.5, H 50 from mode 1: steady, polished onto the n = 1 branch of the steady
    solver (continued from its bifurcation point by banded.api.banded_state: a second
    route to the same state): β_d, ν_min, ν_max to ≤ 1e-8 relative after polishing;
    before, to within the steady tolerance over the slowest decay rate (a bound on the
    distance left to the steady state). Mass to ≤ 1e-12 over the whole run."""
    run = end_state_A()
    s = run.summary.as_dict()
    assert s["final_state"] == "steady" and s["polished"] and s["mode_final"] == 1
    ref = next(b for b in s["branches"] if b["distance"] is not None and b["distance"] <= 1e-8)
    assert ref["sign"] == 1  # the mode-1 eigenvector's sign picks the member of the pair
    lam = abs(s["leading_eigenvalue_final"]["real"])
    bound = s["steady_tol"] / lam
    u = s["unpolished"]
    for key, name in (("beta_d_final", "beta_d"), ("nu_min", "nu_min"), ("nu_max", "nu_max")):
        assert abs(s[key] - ref[name]) <= 1e-8 * abs(ref[name]), key
        assert abs(u[name] - ref[name]) <= bound * abs(ref[name]), name
    assert s["beta_d_final"] < s["beta_d_uniform"]
    assert s["stable_final"] is True and s["leading_eigenvalue_final"]["real"] < 0
    assert s["mass_error"] <= 1e-12
    assert abs(s["growth_rate_measured"] - s["growth_rate_linear"]) <= 1e-3 * s["growth_rate_linear"]


def test_uniform_state_is_steady_for_1e6() -> None:
    """Model A at ν̄ 0.2 (< ν_cr, stable): uniform shear stays uniform to rounding for
    1e6 time units while the steps grow to dt_max."""
    pb = FlowProblem("A", 0.2, 50.0, 0.9)
    x0 = pb.uniform_vector()
    tr = Integrator(pb, Settings(t_end=1e6, steady_tol=1e-300)).run(x0)
    assert tr.reason == "t_end" and tr.t[-1] == pytest.approx(1e6, rel=1e-12)
    assert np.max(np.abs(tr.x_end - x0)) <= 1e-12
    assert np.max(np.abs(tr.mass - tr.mass[0])) <= 1e-13 * tr.mass[0]
    assert tr.steps < 200


def test_code_defaults_live_only_during_a_run_and_a_users_value_wins() -> None:
    """The integrator's option defaults (through compat.petsc_defaults) are in PETSc's
    database only while it runs; one the user set is left as the user set it."""
    pb = FlowProblem("A", 0.2, 50.0, 0.9, mesh="wall8", degree=4)
    prefix = options("fem_band_probe_dyn_", snes_max_it="30")
    integ = Integrator(pb, Settings(t_end=1.0), prefix=prefix)
    seen: dict[str, bool] = {}

    def observe(_t: float, _x: Any) -> tuple[()]:
        seen.update({k: PETSc.Options(prefix).hasName(k) for k in integ.defaults()})
        return ()

    opts = PETSc.Options(prefix)
    try:
        integ.run(pb.uniform_vector(), observe=observe)
        assert seen and all(seen.values())  # every default in force during the run
        assert [k for k in integ.defaults() if opts.hasName(k)] == ["snes_max_it"]  # only the user's stays
        assert opts.getString("snes_max_it") == "30"
    finally:
        opts.delValue("snes_max_it")


def test_bdf2_order_under_step_refinement() -> None:
    """Fixed steps (adapt none): halving Δt divides the change of the state at t = 200 by
    2² for the default BDF2 (successive differences at Δt = 10, 5, 2.5: measured 3.79),
    from a 0.1 mode-1 perturbation (nonlinear). (PETSc's BDF of order ≥ 3 starts with
    lower-order steps, so at fixed steps its global error is second order; not tested.)"""
    pb = FlowProblem("A", 0.5, 50.0, 0.9, mesh="wall8", degree=4)
    x0 = perturbation(pb, uniform_spectrum(pb, 4).modes[0], 1e-1)

    def final(dt: float) -> np.ndarray:
        prefix = options(f"t_ord2_{dt:g}_".replace(".", "p"), ts_bdf_order=2, ts_adapt_type="none")
        tr = Integrator(pb, Settings(t_end=200.0, dt0=dt), prefix=prefix).run(x0)
        assert tr.t[-1] == pytest.approx(200.0, rel=1e-12) and tr.steps == round(200.0 / dt)
        return tr.x_end

    X = [final(dt) for dt in (10.0, 5.0, 2.5)]
    d1, d2 = np.max(np.abs(X[0] - X[1])), np.max(np.abs(X[1] - X[2]))
    assert 4 * 0.8 <= d1 / d2 <= 4 * 1.25, d1 / d2


def test_adaptive_error_falls_with_tolerance() -> None:
    """Adaptive BDF2: tightening tol by 100 reduces the error at t = 200 by at least
    100^(2/3)/2 (local error ∝ tol, Δt ∝ tol^(1/3), global error ∝ Δt² ∝ tol^(2/3))."""
    pb = FlowProblem("A", 0.5, 50.0, 0.9, mesh="wall8", degree=4)
    x0 = perturbation(pb, uniform_spectrum(pb, 4).modes[0], 1e-1)

    def final(tol: float) -> np.ndarray:
        prefix = options("t_tol2_", ts_bdf_order=2)
        return Integrator(pb, Settings(t_end=200.0, tol=tol), prefix=prefix).run(x0).x_end

    ref = final(1e-11)
    e = [np.max(np.abs(final(tol) - ref)) for tol in (1e-5, 1e-7)]
    assert e[1] <= e[0] / (100 ** (2 / 3) / 2)


def test_clean_stop_where_the_dense_band_reaches_the_limit() -> None:
    """Model D, ν̄ 0.5, H 50 (no steady banded state there) from mode 2: the run stops
    cleanly with a reason once ν_max ≥ ν_μ (1 − 1e-8), every value finite, mass kept
    (coarse mesh: what is checked is the stop, not the time it happens)."""
    s = evolve("D", 0.5, 50.0, 0.9, init="mode:2", mesh="wall12", degree=4, branches=False).summary.as_dict()
    nu_lim = 0.71
    assert s["final_state"] == "limit" and "crystallises" in s["stop_message"]
    assert nu_lim * (1 - 1e-8) <= s["nu_max"] < nu_lim
    assert all(np.isfinite(s[k]) for k in ("beta_d_final", "nu_min", "T_min", "T_max", "t_final"))
    assert s["mass_error"] <= 1e-12 and s["polished"] is False
    assert s["beta_d_final"] > s["beta_d_uniform"]


def test_inadmissible_trial_state_has_no_finite_residual() -> None:
    """A trial state with ν ≥ ν_lim is never accepted: the residual there is not finite."""
    pb = FlowProblem("A", 0.5, 50.0, 0.9, mesh="wall8", degree=4)
    x = pb.uniform_vector()
    x[pb.nu_dofs()[0]] = pb.nu_lim
    assert not pb.admissible(x)
    assert np.all(np.isnan(pb.residual(x, np.zeros(pb.size))))


@pytest.mark.parametrize("text", ["mode:0", "mode:x", "noise:-1", "file:", "eigen:1"])
def test_bad_init_is_input_error(text: str) -> None:
    with pytest.raises(InputError, match="init"):
        parse_init(text)


ENV = {**os.environ, "PYTHONWARNINGS": "ignore"}


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "fem_band", "evolve", *args], capture_output=True, text=True, env=ENV, timeout=300
    )


@pytest.mark.parametrize(
    "extra, name",
    [
        (["--amplitude", "-1e-3"], "amplitude"),
        (["--t-end", "0"], "t-end"),
        (["--t-end", "-5"], "t-end"),
        (["--init", "wave:3"], "init"),
    ],
)
def test_cli_bad_input_exit_2(extra: list[str], name: str) -> None:
    r = cli("--model", "A", "--nu", "0.5", "--H", "50", *extra)
    assert r.returncode == 2
    assert name in r.stderr and len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


def test_cli_json(tmp_path: Any) -> None:
    """One JSON object with the keys of the contract; the files exist; a stable case stays uniform."""
    r = cli(
        "--model", "A", "--nu", "0.2", "--H", "20", "--t-end", "100", "--mesh", "wall8", "--degree", "4",
        "--out", str(tmp_path / "o"), "--json",
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    for key in (
        "final_state", "t_final", "beta_d_final", "beta_d_uniform", "nu_min", "nu_max", "T_min", "T_max",
        "mode_final", "stable_final", "leading_eigenvalue_final", "growth_rate_measured", "growth_rate_linear",
        "mass_error", "steps", "series_npz", "series_xdmf",
    ):  # fmt: skip
        assert key in out, key
    assert out["final_state"] in ("t_end", "steady")
    assert out["growth_rate_linear"] < 0 and out["mass_error"] <= 1e-12
    assert os.path.isfile(out["series_npz"]) and os.path.isfile(out["series_xdmf"])
    d = np.load(out["series_npz"])
    assert d["nu"].shape == (d["t_profiles"].size, d["y"].size) and d["beta_d"].shape == d["t"].shape
    # continue from the saved end state: same mass, starts where the first run ended
    r2 = cli(
        "--model", "A", "--nu", "0.2", "--H", "20", "--t-end", "10", "--mesh", "wall8", "--degree", "4",
        "--init", f"file:{out['final_state_npz']}", "--out", str(tmp_path / "p"), "--json", "--no-branches",
        "--petsc", "-fem_band_dyn_ts_type rosw -fem_band_dyn_not_an_option 1",
    )  # fmt: skip
    # (PETSc reports the unused option at exit: not on stdout under --json)
    assert r2.returncode == 0, r2.stderr
    out2 = json.loads(r2.stdout)
    assert out2["mass_error"] <= 1e-12 and out2["scheme"] == "rosw"


def test_scenes_registered_and_pick_logic() -> None:
    """The two scenes are registered; a run is matched to a known state only by β_d and mode."""
    from fem_band.app.scenes.dynamics import picked
    from fem_band.app.scenes.registry import get_scene

    assert get_scene("dynamics-A").compute is not None and get_scene("dynamics-selection").compute is not None
    known = [
        {"state": "uniform", "exists": True, "beta_d": 0.3},
        {"state": "banded n=1", "exists": True, "beta_d": 0.2},
        {"state": "banded n=2", "exists": False},
    ]
    s = {"final_state": "steady", "beta_d_final": 0.2 * (1 + 1e-9), "mode_final": 1}
    assert picked(s, known) == "banded n=1"
    assert picked({**s, "mode_final": 2}, known).endswith("not a known state")
    assert picked({**s, "final_state": "limit"}, known) == "limit"


def test_continue_from_a_band_profile(tmp_path: Any) -> None:
    """init file: the CSV of a steady banded state (fem-band band's profile, model A, ν̄ 0.5,
    H 50) is steady from the start: the run stops steady at once and polishes back to the
    same state (β_d to ≤ 1e-8 relative), mass of the run = ν̄ to rounding."""
    from fem_band.app.output import write_csv
    from fem_band.banded.api import banded_state

    st, _ = banded_state("A", 0.5, 50.0, 0.9, mode=1, stability=False)
    path = write_csv(tmp_path / "band.csv", st.disc.evaluator.profile(st.z, H=st.H))
    run = evolve("A", 0.5, 50.0, 0.9, init=f"file:{path}", settings=Settings(t_end=1e6), branches=False)
    s = run.summary.as_dict()
    assert s["final_state"] == "steady" and s["polished"]
    assert abs(s["beta_d_final"] - st.beta_d) <= 1e-8 * st.beta_d
    assert abs(run.trajectory.mass[0] - 0.5) <= 1e-14 and s["mass_error"] <= 1e-12

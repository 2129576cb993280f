"""The kind of the long-time 2D state (fem_band.dynamics2d.analysis.classify) on synthetic
series with a closed form: steady (x-invariant or not), travelling (speed), time-periodic
(period; also periodic in a moving frame), irregular (incommensurate frequencies), and a
decaying oscillation, which is a transient (undetermined), not irregular."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

pytest.importorskip("dolfinx")

from fem_band.dynamics2d.analysis import classify  # noqa: E402
from fem_band.dynamics2d.problem import FlowProblem2D  # noqa: E402

Field = Callable[[np.ndarray, np.ndarray, float], np.ndarray]


@pytest.fixture(scope="module")
def pb() -> FlowProblem2D:
    return FlowProblem2D("A", 0.5, 50, 0.9, Lx=4.0, nx=8, y_mesh="uniform2", degree=2)


def series(pb: FlowProblem2D, t: np.ndarray, f: Field) -> np.ndarray:
    """States uniform + ν'(x, y, t) at the recorded times t."""
    xs, ys = pb.xy[0]
    X = np.array([pb.uniform_vector() for _ in t])
    for j, tj in enumerate(t):
        X[j, pb.nu_dofs()] += f(xs, ys, float(tj))
    return X


def uneven(t_end: float, n: int, seed: int = 0) -> np.ndarray:
    """Frame times as an adaptive stepper leaves them: uneven, increasing."""
    dt = np.random.default_rng(seed).uniform(0.5, 1.5, n)
    return np.concatenate([[0.0], np.cumsum(dt) * t_end / dt.sum()])


def test_steady_states_say_whether_they_are_x_invariant(pb: FlowProblem2D) -> None:
    t = np.linspace(0.0, 10.0, 11)
    k = 2 * np.pi / pb.Lx
    flat = series(pb, t, lambda x, y, s: 1e-2 * np.cos(np.pi * (y + 0.5)))
    v = classify(pb, t, flat, "steady", "steady at t = 10")
    assert (v.final_state, v.complete, v.x_invariant) == ("steady", True, True)
    wavy = series(pb, t, lambda x, y, s: 1e-2 * np.cos(np.pi * (y + 0.5)) + 1e-4 * np.cos(k * x))
    w = classify(pb, t, wavy, "steady", "steady at t = 10")
    assert (w.final_state, w.x_invariant) == ("steady", False)


def test_travelling_wave_speed(pb: FlowProblem2D) -> None:
    k, c = 2 * np.pi / pb.Lx, 0.013
    t = uneven(30.0, 60)
    X = series(pb, t, lambda x, y, s: 1e-2 * np.cos(k * (x - c * s)) * np.cos(np.pi * (y + 0.5)))
    v = classify(pb, t, X, "t_end", "t reached t_end", 1e-6)
    assert v.final_state == "travelling" and v.complete and v.period is None
    assert v.speed == pytest.approx(c, rel=1e-9)  # the phase of an exact harmonic: to rounding


def test_standing_oscillation_is_periodic_with_its_period(pb: FlowProblem2D) -> None:
    """Two harmonics, both modulated at period P = 7.3; 5.5 periods recorded at uneven times
    (about 30 frames a period). The period comes from the refined return at 2P: measured
    within 2e-4 relative (the grid of the refinement is 5e-4 P wide)."""
    k, P = 2 * np.pi / pb.Lx, 7.3
    w = 2 * np.pi / P

    def f(x: np.ndarray, y: np.ndarray, s: float) -> np.ndarray:
        return 1e-2 * np.cos(k * x) * np.cos(np.pi * (y + 0.5)) * (1 + 0.5 * np.sin(w * s)) + 4e-3 * np.cos(
            2 * k * x + 0.4
        ) * np.sin(np.pi * (y + 0.5)) * np.cos(w * s + 0.3)

    t = uneven(40.0, 160, seed=1)
    v = classify(pb, t, series(pb, t, f), "t_end", "t reached t_end", 1e-6)
    assert v.final_state == "periodic" and v.complete, v.reason
    assert v.period == pytest.approx(P, rel=1e-3)
    assert v.speed is None  # standing: no drift per period


def test_modulated_travelling_wave_is_periodic_in_a_moving_frame(pb: FlowProblem2D) -> None:
    k, P, c = 2 * np.pi / pb.Lx, 6.1, 0.02
    w = 2 * np.pi / P
    t = uneven(30.0, 150, seed=2)
    X = series(
        pb, t, lambda x, y, s: 1e-2 * (1 + 0.4 * np.sin(w * s)) * np.cos(k * (x - c * s)) * np.cos(np.pi * (y + 0.5))
    )
    v = classify(pb, t, X, "t_end", "t reached t_end", 1e-6)
    assert v.final_state == "periodic", v.reason
    assert v.period == pytest.approx(P, rel=1e-3)
    assert v.speed == pytest.approx(c, rel=1e-2)


def test_incommensurate_frequencies_are_irregular(pb: FlowProblem2D) -> None:
    """Frequencies 1, √2 and √5 − 1: no return within RETURN_TOL in the record (the nearest,
    t ≈ 2π·29, misses by ~1e-2), sustained swings: irregular."""
    k = 2 * np.pi / pb.Lx

    def f(x: np.ndarray, y: np.ndarray, s: float) -> np.ndarray:
        c = np.cos(np.pi * (y + 0.5))
        return 1e-2 * (
            np.cos(k * x) * c * (1 + 0.3 * np.sin(s))
            + 0.5 * np.cos(2 * k * x) * c * (1 + 0.3 * np.sin(np.sqrt(2) * s + 1))
            + 0.3 * np.cos(3 * k * x + 1) * c * (1 + 0.3 * np.sin((np.sqrt(5) - 1) * s))
        )

    t = uneven(200.0, 1500, seed=3)
    v = classify(pb, t, series(pb, t, f), "t_end", "t reached t_end", 1e-6)
    assert v.final_state == "irregular" and v.complete, v.reason


def test_a_decaying_oscillation_is_a_transient_not_irregular(pb: FlowProblem2D) -> None:
    k = 2 * np.pi / pb.Lx

    def f(x: np.ndarray, y: np.ndarray, s: float) -> np.ndarray:
        c = np.cos(np.pi * (y + 0.5))
        return 1e-2 * np.cos(k * x) * c * (1 + 0.3 * np.exp(-0.05 * s) * np.sin(s)) + 1e-3 * np.exp(-0.08 * s) * np.cos(
            2 * k * x
        ) * c * np.sin(np.sqrt(2) * s)

    t = uneven(60.0, 600, seed=4)
    v = classify(pb, t, series(pb, t, f), "t_end", "t reached t_end", 1e-6)
    assert v.final_state == "undetermined" and not v.complete, v.reason
    growing = series(pb, t, lambda x, y, s: 1e-4 * np.exp(0.05 * s) * np.cos(k * x) * np.cos(np.pi * (y + 0.5)))
    g = classify(pb, t, growing, "t_end", "t reached t_end", 1e-6)
    assert g.final_state == "undetermined" and not g.complete, g.reason


def test_a_real_run_to_a_steady_x_invariant_band() -> None:
    """Uniform A ν 0.5, H 50 is unstable across the gap (mode 1) and, on a strip this short
    (L_x = 2: k_x ≥ π), stable along it: x-dependent noise ends in a steady banded state,
    x-invariant, which the 1D flow's residual on the same y nodes and degree (a second
    route: the 1D forms) confirms as its steady state."""
    from fem_band.dynamics.integrator import Settings
    from fem_band.dynamics2d.api import evolve2d
    from fem_band.dynamics2d.initial import line_problem, profile

    r = evolve2d(
        "A", 0.5, 50, Lx=2.0, nx=3, y_mesh="uniform4", degree=2, init="noise:1", amplitude=1e-2,
        settings=Settings(t_end=1e6, tol=1e-6, steady_tol=1e-8),
    )  # fmt: skip
    s = r.summary
    assert s["final_state"] == "steady" and s["complete"] and s["x_invariant"] is True, s["reason"]
    # the end state checked by the k_x solver about it: stable at every harmonic the strip carries
    assert s["end_state_growth_rate"] is not None and s["end_state_growth_rate"] < 0.0
    assert s["nu_max"] - s["nu_min"] > 0.1  # banded, not uniform
    p1 = line_problem(r.problem)
    names = ("nu", "u", "v", "theta")
    x1 = p1.set_fields(p1.uniform_vector(), {n: profile(r.problem, r.trajectory.x_end, i) for i, n in enumerate(names)})
    F = p1.residual(x1, np.zeros_like(x1))
    assert np.abs(F).max() <= 1e-8  # steady_tol 1e-8 on U̇, times the mass matrix's ≤ 1 weights


def test_swings_over_a_drifting_mean_are_a_transient(pb: FlowProblem2D) -> None:
    """The irregular series of the test above plus a slow drift of the mean profile (as the
    banded A H 50 run showed, docs/dynamics2d.md): no longer irregular but undetermined."""
    k = 2 * np.pi / pb.Lx

    def f(x: np.ndarray, y: np.ndarray, s: float) -> np.ndarray:
        c = np.cos(np.pi * (y + 0.5))
        return 1e-2 * (
            np.cos(k * x) * c * (1 + 0.3 * np.sin(s))
            + 0.5 * np.cos(2 * k * x) * c * (1 + 0.3 * np.sin(np.sqrt(2) * s + 1))
            + 0.3 * np.cos(3 * k * x + 1) * c * (1 + 0.3 * np.sin((np.sqrt(5) - 1) * s))
        ) + 2e-4 * s * np.cos(np.pi * (y + 0.5))

    t = uneven(200.0, 1500, seed=3)
    v = classify(pb, t, series(pb, t, f), "t_end", "t reached t_end", 1e-6)
    assert v.final_state == "undetermined" and not v.complete, v.reason


def test_travelling_wave_speed_beyond_half_a_wavelength(pb: FlowProblem2D) -> None:
    """A wave that moves several wavelengths over the last third of the record (the shift of
    one pair of states is known only modulo a wavelength): the speed from the phase tracked
    frame by frame, not the aliased shift between the two ends over their time apart."""
    k, c = 2 * np.pi / pb.Lx, 0.5  # over the last third (t 20 to 30) the wave moves 5 = 1.25 Lx
    t = uneven(30.0, 240)  # < 0.2 per frame: far below half a wavelength (2)
    X = series(pb, t, lambda x, y, s: 1e-2 * np.cos(k * (x - c * s)) * np.cos(np.pi * (y + 0.5)))
    v = classify(pb, t, X, "t_end", "t reached t_end", 1e-6)
    assert v.final_state == "travelling" and v.complete
    assert v.speed == pytest.approx(c, rel=1e-9)


def test_travelling_wave_whose_dominant_harmonic_is_not_the_first(pb: FlowProblem2D) -> None:
    """Dominant harmonic m = 2 with a weaker m = 1 travelling with it: the shift over the last
    third (1.3) is, from the m = 2 phase alone, known only modulo L_x/2 = 2 (read as −0.7), which
    turns the m = 1 part by π; the mismatch must be taken at the tracked shift."""
    k, c = 2 * np.pi / pb.Lx, 0.13
    t = uneven(30.0, 240)

    def f(x: np.ndarray, y: np.ndarray, s: float) -> np.ndarray:
        return (1e-2 * np.cos(2 * k * (x - c * s)) + 3e-3 * np.cos(k * (x - c * s))) * np.cos(np.pi * (y + 0.5))

    v = classify(pb, t, series(pb, t, f), "t_end", "t reached t_end", 1e-6)
    assert v.final_state == "travelling" and v.complete
    assert v.speed == pytest.approx(c, rel=1e-9)


def test_a_steady_stop_on_an_unstable_x_invariant_state_is_not_complete() -> None:
    """Uniform A H 150 run on reached the n = 2 band (dense core), steady to the time stepper
    whose steps (24-1000) damped that state's growing k_x = 2 harmonic (0.0168 + 0.084i by the
    k_x solver about it): a steady stop whose end state grows at a carried harmonic is steady
    but no final state (complete false, the reason says why); a stable one is unchanged; an
    unknown rate (NaN) is no verdict either."""
    from fem_band.dynamics2d.analysis import UNSTABLE_END_RATE, Verdict, unstable_steady

    v = Verdict("steady", True, None, None, "steady at t = 2e4; x-invariant", True)
    bad = unstable_steady(v, 0.01679)
    assert bad.final_state == "steady" and not bad.complete and "linearly unstable" in bad.reason
    assert "ts_adapt_dt_max" in bad.reason
    assert unstable_steady(v, -8.3e-4) == v
    assert unstable_steady(v, UNSTABLE_END_RATE / 2) == v  # rounding of a neutral rate
    nan = unstable_steady(v, float("nan"))
    assert not nan.complete and "unknown" in nan.reason

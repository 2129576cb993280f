"""The Landau predictions (fem_band.banded.landau) against the time stepper (evolve),
which shares with them only the residual: the saturated band of a supercritical case,
and the threshold of a subcritical one (docs/landau.md)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("dolfinx")

from fem_band.banded.landau import landau  # noqa: E402
from fem_band.dynamics.api import Run, evolve  # noqa: E402
from fem_band.dynamics.integrator import Settings  # noqa: E402
from fem_band.physics.uniform import neutral_gap  # noqa: E402

E = 0.9


def _deviation(run: Run, nu: float, i: int = -1) -> float:
    return float(np.abs(run.problem.field(run.trajectory.X[i], 0)[1] - nu).max())


def test_supercritical_saturation_matches_evolve() -> None:
    """A, ν̄ = 0.5, H = 1.01 H_1: from a small mode-1 start the flow settles on a band whose
    max|ν − ν̄| is the order-5 prediction to 5e-4 relative (measured 6.4e-5; order 3:
    4.7e-3, the O(ε) of the truncation)."""
    H = float(neutral_gap("A", 0.5, E, 1)) * 1.01
    r5 = landau("A", 0.5, H, E, order=5)
    r3 = landau("A", 0.5, H, E, order=3)
    run = evolve("A", 0.5, H, E, init="mode:1", amplitude=1e-3, polish=False, branches=False)
    assert run.trajectory.reason == "steady"
    dev = _deviation(run, 0.5)
    assert r5.nu_deviation_predicted is not None and r3.nu_deviation_predicted is not None
    assert abs(r5.nu_deviation_predicted - dev) <= 5e-4 * dev
    assert abs(r5.nu_deviation_predicted - dev) < abs(r3.nu_deviation_predicted - dev)


def test_subcritical_threshold_separates_growth_from_decay() -> None:
    """B, ν̄ = 0.3, H = 0.98 H_1 (linearly stable, subcritical): a start of max|ν'| =
    1.25 ν̄ A_th grows (by 1.4× at t = 6000; measured 1.54×, it reaches the limit density
    by t ≈ 1e4), one of 0.75 ν̄ A_th returns to uniform shear (steady, max|ν − ν̄| < 1e-4;
    measured 2.7e-6)."""
    H = float(neutral_gap("B", 0.3, E, 1)) * 0.98
    r = landau("B", 0.3, H, E, order=5)
    assert r.kind == "subcritical" and r.amplitude_threshold is not None
    a_th = 0.3 * r.amplitude_threshold  # max|ν'| of the start: the eigenfunction's density is ν̄ A cos
    up = evolve(
        "B", 0.3, H, E, init="mode:1", amplitude=1.25 * a_th, polish=False, branches=False, settings=Settings(t_end=6e3)
    )
    assert _deviation(up, 0.3) >= 1.4 * _deviation(up, 0.3, 0)
    down = evolve("B", 0.3, H, E, init="mode:1", amplitude=0.75 * a_th, polish=False, branches=False)
    assert down.trajectory.reason == "steady" and _deviation(down, 0.3) < 1e-4

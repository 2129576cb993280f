"""``evolve``'s tolerances by phase and its stop level (docs/dynamics.md "Error control"):
the linear phase's tolerance from the start's amplitude (unless given), the nonlinear phase's
own tolerance, and ``limit_margin``; each claim checked against the run at one tolerance."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fem_band.core.errors import InputError
from fem_band.dynamics.api import evolve
from fem_band.dynamics.integrator import COLLAPSE_MARGIN, EVOLVE, TOL_PER_AMPLITUDE, Settings

SMALL = {"mesh": "wall8", "degree": 4, "polish": False, "branches": False}
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def test_linear_phase_tolerance_follows_the_amplitude_and_keeps_the_rate_claim() -> None:
    """A ν̄ 0.5, H 50 from 1e-3 (wall8, degree 4) to t = 8000 (past the linear window, t ≈ 6.9e3):
    at the defaults the linear phase runs at 1e-3 × 1e-3 = 1e-6 and the nonlinear one at 3e-7;
    with tol 1e-8 given (in every phase) the window takes more steps. Both measured rates lie
    within their own error estimates of the stepper's eigenvalue, and the two estimates differ
    by ≤ 5 % (the nonlinear share, first order in the amplitude, dominates both)."""
    fast = evolve("A", 0.5, 50.0, 0.9, amplitude=1e-3, settings=Settings(t_end=8000.0), **SMALL).summary
    ref = Settings(t_end=8000.0, tol=1e-8, tol_from_amplitude=False, tol_nonlinear=1e-8)
    tight = evolve("A", 0.5, 50.0, 0.9, amplitude=1e-3, settings=ref, **SMALL).summary
    assert fast.tol == pytest.approx(TOL_PER_AMPLITUDE * 1e-3, rel=1e-15) and fast.tol_nonlinear == 3e-7
    assert tight.tol == 1e-8 and tight.tol_nonlinear == 1e-8
    assert fast.steps < tight.steps
    for s in (fast, tight):
        assert s.growth_rate_measured is not None and s.growth_rate_error is not None
        assert abs(s.growth_rate_measured - s.growth_rate_linear_mesh) <= s.growth_rate_error
    assert abs(fast.growth_rate_error - tight.growth_rate_error) <= 0.05 * tight.growth_rate_error
    # from a small start the rule gives nothing looser than tol (the default-settings test at 1e-6)
    small = evolve("A", 0.5, 50.0, 0.9, amplitude=1e-6, settings=Settings(t_end=1.0), **SMALL).summary
    assert small.tol == 1e-8


def test_nonlinear_tolerance_changes_nothing_before_the_window_closes() -> None:
    """Two runs differing only in tol_nonlinear (3e-7 and 1e-4) are bit for bit the same up to
    the step where the perturbation first exceeds 10× its start, and the looser one takes fewer
    steps after it."""
    runs = [
        evolve(
            "A", 0.5, 50.0, 0.9, amplitude=1e-3, settings=Settings(t_end=2e4, tol_nonlinear=tn, rows=1 << 12), **SMALL
        )
        for tn in (3e-7, 1e-4)
    ]
    size = runs[0].trajectory.extra[:, 0]
    k = int(np.argmax(size > 10 * size[0]))  # the first row past the linear window
    assert k > 10
    a, b = (r.trajectory.rows[: k + 1] for r in runs)
    assert np.array_equal(a, b)
    assert runs[1].summary.steps < runs[0].summary.steps


def test_limit_margin_stops_at_its_level() -> None:
    """B ν̄ 0.5, H 20 from 1e-2 × mode 1 with limit_margin 1e-3: the run stops "limit" at the
    first accepted step with ν_max ≥ ν_lim (1 − 1e-3), the one before it is below, and the
    message names the margin."""
    run = evolve(
        "B", 0.5, 20.0, 0.9, amplitude=1e-2, settings=Settings(limit_margin=1e-3, rows=1 << 12), **SMALL
    )  # fmt: skip
    s, pb = run.summary, run.problem
    level = pb.nu_lim * (1.0 - 1e-3)
    numax = pb.nu_bar + run.trajectory.extra[:, 0]
    assert s.final_state == "limit" and s.complete and "nu_lim (1 - 0.001)" in s.stop_message
    assert s.nu_max >= level and numax[-1] >= level and numax[-2] < level
    assert s.mass_error <= 1e-12


def test_bad_phase_settings_are_input_errors() -> None:
    with pytest.raises(InputError, match=r"tol-nonlinear = 0.0 is outside the allowed range \[1e-14, 1\)"):
        Settings(tol_nonlinear=0.0)
    margin = rf"limit-margin = 0.5 is outside the allowed range \(0, {COLLAPSE_MARGIN:g}\]"
    with pytest.raises(InputError, match=margin):
        Settings(limit_margin=0.5)
    assert EVOLVE.tol_nonlinear == 3e-7


def test_cli_tol_given_is_used_as_given(tmp_path: Path) -> None:
    """--tol given: that tolerance in the linear phase (no rule from the amplitude: 1e-3 × 1e-3
    would be 1e-6); --tol-nonlinear: after it. Reported in --json (the default is the first test's)."""
    cmd = [sys.executable, "-m", "fem_band", "evolve", "--model", "A", "--nu", "0.2", "--H", "20"]
    cmd += ["--mesh", "wall8", "--degree", "4", "--no-branches", "--t-end", "10", "--json"]
    cmd += ["--tol", "1e-8", "--tol-nonlinear", "1e-6", "--out", str(tmp_path / "o")]
    env = {**os.environ, "PYTHONWARNINGS": "ignore", "PYTHONPATH": ROOT}
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["tol"] == 1e-8 and out["tol_nonlinear"] == 1e-6


def test_a_start_that_cannot_grow_tenfold_runs_at_the_nonlinear_tolerance() -> None:
    """A ν̄ 0.5, H 50 from 0.06 × mode 1: 10 × 0.06 = 0.6 exceeds max(ν̄, ν_lim − ν̄) = 0.5,
    so max |ν − ν̄| can never pass 10× its start and there is no linear phase to end; the
    run is nonlinear from its first step and steps at tol_nonlinear (reported in the
    summary), so runs at tol_nonlinear 1e-4 and 1e-9 take different steps (they were bit for
    bit the same: the linear phase's 1e-5 was used to the end, tol_nonlinear never)."""
    runs = [
        evolve("A", 0.5, 50.0, 0.9, amplitude=0.06, settings=Settings(t_end=50.0, tol_nonlinear=tn), **SMALL)
        for tn in (1e-4, 1e-9)
    ]
    assert runs[0].summary.tol == 1e-5 and runs[1].summary.tol_nonlinear == 1e-9
    assert runs[0].summary.steps < runs[1].summary.steps

"""The parts of route 3 on their own: settings grouped by what they tune, the
shift rules as functions, the immutable pencil, the one missed-leader check.
Truth: the rules' own definitions (docs/methods-fem.md), the assembled
matrices, the analytical route."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fem_band.core.errors import ConvergenceError, InputError
from fem_band.spectra.fem import resolution as R


def test_resolution_policy_rules() -> None:
    """Degree 8: max(8, ⌈0.35 s⌉), s = H (1 − e²)^¼; degree 6: max(20, ⌈s/2⌉);
    scenes: the first bucket with ≥ 2n cells; banded: degree 6 on wall24."""
    s = 300.0 * (1 - 0.9**2) ** 0.25
    assert R.default_cells(300.0, 0.9) == int(np.ceil(0.35 * s)) == 70
    assert R.default_cells(1.0, 0.9) == 8
    assert R.default_cells(300.0, 0.9, 6) == int(np.ceil(s / 2))
    assert R.default_cells(1.0, 0.9, 3) == 40
    assert [R.cells_for_mode(n) for n in (1, 10, 11, 40, 41, 500)] == [20, 20, 40, 80, 160, 160]
    assert (R.BANDED_DEGREE, R.BANDED_MESH, R.DEFAULT_DEGREE, R.SCENE_DEGREE) == (6, "wall24", 8, 6)
    assert R.uniform_resolution(300.0, 0.9) == R.Resolution(8, 70)
    assert R.uniform_resolution(300.0, 0.9, 6, 33) == R.Resolution(6, 33)
    with pytest.raises(InputError, match="H = 1e\\+06"):
        R.uniform_resolution(1e6, 0.9)


def test_the_uniform_state_tail_rule() -> None:
    """Degree 8: the first mesh max(9, ⌈0.1 s⌉) up to s = 250, ⌈12.5 + 0.05 s⌉ beyond,
    then refined while the largest tail of the reported modes exceeds 5e-6, predicted
    from the tail's decay ∝ cells^-6.5, at least one cell more; other degrees keep the
    a-priori default and are not refined."""
    s = 300.0 * (1 - 0.9**2) ** 0.25
    assert R.start_cells(300.0, 0.9) == int(np.ceil(0.1 * s)) == 20
    assert R.start_cells(1.0, 0.9) == 9
    s2 = 2000.0 * (1 - 0.9**2) ** 0.25
    assert R.start_cells(2000.0, 0.9) == int(np.ceil(12.5 + 0.05 * s2)) == 79
    assert R.start_cells(300.0, 0.9, 6) == R.default_cells(300.0, 0.9, 6)
    assert R.refined_cells(10, [1e-7, R.TAIL_TARGET]) is None
    assert R.refined_cells(10, []) is None
    assert R.refined_cells(10, [1e-7, 1.01 * R.TAIL_TARGET]) == 11
    assert R.refined_cells(6, [9.4e-4, 1e-6]) == int(np.ceil(6 * (9.4e-4 / 5e-6) ** (1 / 6.5))) == 14
    assert R.refined_cells(10, [1.0], 6) is None


def test_the_tail_rule_judges_the_dropped_pairs_when_nothing_is_reported() -> None:
    pytest.importorskip("dolfinx")
    from fem_band.spectra.fem.eigen import resolution_indicator

    assert resolution_indicator([1e-7, 2e-6], 0.3) == [1e-7, 2e-6]
    assert resolution_indicator([], 0.3) == [0.3]
    assert resolution_indicator([], None) == []


def test_the_other_layers_take_their_resolution_from_the_policy() -> None:
    from fem_band.app.scenes import engine
    from fem_band.banded import meshes

    assert engine.SCENE_DEGREE is R.SCENE_DEGREE and engine.CELL_BUCKETS is R.CELL_BUCKETS
    assert meshes.DEFAULT_MESH == R.BANDED_MESH
    pytest.importorskip("dolfinx")
    from fem_band.banded import steady

    assert steady.DEFAULT_DEGREE == R.BANDED_DEGREE


def test_resolution_module_needs_no_fem_stack() -> None:
    import subprocess
    import sys

    code = "import sys, fem_band.spectra.fem.resolution; print('dolfinx' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout.strip() == "False"


def test_shift_rules() -> None:
    pytest.importorskip("dolfinx")
    from fem_band.spectra.fem.scan import ScanResult
    from fem_band.spectra.fem.shift import Shift, ShiftSettings, first_shift, next_shift

    s = ShiftSettings()
    # no scan: the target, or right of a probe beyond target − margin·|target|
    assert first_shift(s, 0.1, -1.0, None, 1.0) == Shift(0.1)
    assert first_shift(s, 0.1, 6.61, None, 1.0) == Shift(6.61 + 6.61)
    # a stationary scan leader: just right of it by the cluster gap, accepted at half of it
    sc = ScanResult(complex(-1e-4, 0.0), 40, 30, 1e-9)
    sh = first_shift(s, 0.1, -np.inf, sc, 1.0)
    assert sh.imag == 0.0 and sh.target == pytest.approx(-1e-4 + 4e-9) and sh.accept == pytest.approx(2e-9)
    # a travelling scan leader beyond n = 1: the complex shift at its frequency
    tw = first_shift(s, 0.1, -np.inf, ScanResult(complex(1e-3, 0.2), 5, 30, 1e-5), 1.0)
    assert tw.complex and tw.imag == 0.2 and tw.target == pytest.approx(1e-3 * 1.1)
    # acceptance and re-targeting
    assert next_shift(Shift(0.1), 0.0, False, s, 1.0, "x") is None
    moved = next_shift(Shift(0.1), 0.2, False, s, 1.0, "x")
    assert moved == Shift(0.4, retargets=1)
    with pytest.raises(ConvergenceError, match="re-targets"):
        next_shift(Shift(0.1, retargets=s.max_retargets), 0.2, False, s, 1.0, "x")
    # stopped short: once, just right of the leader found
    inward = next_shift(Shift(0.1), -0.6, True, s, 1.0, "x")
    assert inward is not None and inward.moved_in and inward.target == pytest.approx(-0.6 + 0.06)
    assert next_shift(inward, -0.6, True, s, 1.0, "x") is None


def test_missed_leader_is_one_check_with_two_sources() -> None:
    pytest.importorskip("dolfinx")
    from fem_band.spectra.fem.checks import missed_leader

    assert missed_leader("the probe", 1.0, 1.0 - 1e-7, 1e-6, 0.0) is None
    w = missed_leader("the mode scan (n = 3)", complex(1.0, 0.5), 0.9, 1e-6, 0.0)
    assert w is not None and w.startswith("missed leader: the mode scan (n = 3)")
    assert missed_leader("the probe", -np.inf, -1.0, 1e-6, 0.0) is None


def test_settings_grouped_and_by_name() -> None:
    pytest.importorskip("dolfinx")
    from fem_band.spectra.fem import EigenSettings

    s = EigenSettings.of(target=0.2, polish=False, tol=1e-12, cond_tol=1e-7, mass_constraint=False)
    assert (s.shift.target, s.polish.enabled, s.slepc.tol, s.checks.cond_tol, s.mass_constraint) == (
        0.2,
        False,
        1e-12,
        1e-7,
        False,
    )
    assert EigenSettings.of() == EigenSettings() and hash(EigenSettings.of(target=0.1)) == hash(EigenSettings())
    with pytest.raises(InputError, match="setting 'nope'"):
        EigenSettings.of(nope=1)


def test_pencil_is_an_immutable_value_of_its_base_state() -> None:
    """Assembly returns a frozen Pencil; a later assembly does not change an earlier
    one; its eigenvalues (dense QZ on a tiny mesh) are those of the analytical route."""
    pytest.importorskip("dolfinx")
    import scipy.linalg

    from fem_band.physics.uniform import UniformState
    from fem_band.spectra import analytic
    from fem_band.spectra.fem import StabilitySolver

    s = StabilitySolver("A", cells=12)
    state = UniformState("A", 0.5, 20.0, 0.9)
    s.set_uniform(state)
    p = s.pencil()
    A0 = p.A.copy()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.A = None  # type: ignore[misc]
    s.set_uniform(UniformState("A", 0.4, 70.0, 0.9))
    s.pencil()
    assert (p.A != A0).nnz == 0
    w = scipy.linalg.eigvals(p.A.toarray(), p.B.toarray())
    w = w[np.isfinite(w) & (np.abs(w) < 1e12)]
    lead = w[np.argmax(w.real)]
    ref = analytic.spectrum(state, 1).modes[0].value
    assert abs(lead - ref) <= 1e-9 * abs(ref)
    assert p.size == p.fields + 1 and p.rounding > 0

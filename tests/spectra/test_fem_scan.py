"""Route 3 at large gaps: the mode-number scan that picks the first shift
(fem_band.spectra.fem.scan). Truth: the analytical 4×4 dispersion relation and the
scaled quartic over all n (used here as the reference only, never by the FEM)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("dolfinx")

from fem_band.bench.stress import reference_leading  # noqa: E402
from fem_band.physics.uniform import UniformState  # noqa: E402
from fem_band.spectra import analytic  # noqa: E402
from fem_band.spectra.fem.eigen import (
    EigenSettings,
    StabilitySolver,
    default_cells,  # noqa: E402
)


def rel(a: complex, b: complex) -> float:
    return abs(a - b) / abs(b)


def test_per_mode_ritz_values_are_the_analytic_mode_eigenvalues() -> None:
    """The 4×4 Galerkin projection on cos/sin of mode n gives mode n's leading
    eigenvalue (second order in the interpolation error): 1e-10 relative, plus the
    rounding of the assembled pencil, ROUNDING_SLACK·eps·r absolute (n = 1 at
    4.8e-5 is 2.3e-10 off on Debian's stack, 1e-11 in the venv)."""
    from fem_band.spectra.fem.eigen import ROUNDING_SLACK

    state = UniformState("A", 0.5, 200.0, 0.9)
    s = StabilitySolver("A", cells=60)
    s.set_uniform(state)
    p = s.pencil()
    rounding = ROUNDING_SLACK * p.rounding
    ms = s.disc.projection
    for n in (1, 7, 30):
        w = analytic.mode_eigenvalues("A", 0.5, 200.0, 0.9, n)
        lead = w[np.argmax(w.real)]
        assert abs(ms.ritz(p.A, p.B, n) - lead) < 1e-10 * abs(lead) + rounding, n
        assert rounding < 1e-3 * abs(lead)  # the allowance is far below the value


@pytest.mark.parametrize("cell", [("A", 0.5, 0.9, 50.0), ("C", 0.709, 0.5, 1.0)])
def test_small_mesh_results_are_unchanged_by_the_scan(cell) -> None:
    """At the default 20 cells (38 resolvable modes < scan_modes) the scan does not
    run: the same values as with it switched off, to 1e-13 (relative)."""
    m, nu, e, H = cell
    state = UniformState(m, nu, H, e)
    new = StabilitySolver(m, cells=20).spectrum(state, 3)
    old = StabilitySolver(m, cells=20, settings=EigenSettings.of(scan_modes=0)).spectrum(state, 3)
    assert new.info["scan"] is None
    assert len(new.modes) == len(old.modes) == 3
    for a, b in zip(new.modes, old.modes):
        assert rel(a.value, b.value) <= 1e-13


def test_large_gap_leader_found_with_the_scanned_shift() -> None:
    """A, ν = 0.5, e = 0.9, H = 2e3 (661 cells, n* = 38, neighbours 8e-8 apart far left of
    the default shift 0.1: that path took 27 s, measured): the scan's shift gives
    the reference leading eigenvalue to 1e-12 in a few seconds."""
    m, nu, e, H = "A", 0.5, 0.9, 2e3
    ref = reference_leading(m, nu, e, H)
    s = StabilitySolver(m, cells=default_cells(H, e))
    sp = s.spectrum(UniformState(m, nu, H, e), 1, label=False)
    assert sp.info["scan"] is not None and sp.info["target"] < 1e-3
    assert sp.complete
    assert rel(sp.modes[0].value, ref["value"]) < 1e-12


def test_travelling_leader_keeps_the_default_search_and_a_miss_is_warned(monkeypatch) -> None:
    """Ad, ν = 0.01, e = 0.99999, H = 1e4: the leader 2.9e-5 + 8.4e-3i is a travelling
    wave; a real shift just right of it is nearer the stationary modes near 0.
    The default search is kept (right to 1e-8); forcing the scanned shift
    returns a stationary mode, which the scan check warns about (incomplete)."""
    m, nu, e, H = "Ad", 0.01, 0.99999, 1e4
    ref = reference_leading(m, nu, e, H)
    state = UniformState(m, nu, H, e)
    # at the default degree 8 mesh the default search finds a neighbouring wave
    # (2.892e-5 + 0.0169i) and the Ritz-probe check flags it: right or flagged
    d8 = StabilitySolver(m, cells=default_cells(H, e)).spectrum(state, 1, label=False)
    assert (d8.complete and rel(d8.modes[0].value, ref["value"]) < 1e-8) or (
        not d8.complete and any(w.startswith("missed leader") for w in d8.warnings)
    )
    s = StabilitySolver(m, degree=6, cells=default_cells(H, e, 6))
    sp = s.spectrum(state, 1, label=False)
    assert sp.complete and rel(sp.modes[0].value, ref["value"]) < 1e-8
    import fem_band.spectra.fem.shift as shift

    monkeypatch.setattr(shift, "travelling", lambda w, margin: False)
    forced = s.spectrum(state, 1, label=False)
    assert rel(forced.modes[0].value, ref["value"]) > 1e-3  # the failure the rule exists for
    assert not forced.complete
    assert any(w.startswith("missed leader") for w in forced.warnings)


def test_travelling_leader_at_a_large_gap_by_a_complex_shift() -> None:
    """Ad, ν = 0.1, e = 0.5, H = 1e3 (466 cells, n* = 88, leader 9.8e-3 + 0.168i): with
    real shifts SLEPc found no eigenpair (flag in the stress run); the complex
    shift from the scan (real form of twice the size) gives the reference to 1e-12."""
    m, nu, e, H = "Ad", 0.1, 0.5, 1e3
    ref = reference_leading(m, nu, e, H)
    sp = StabilitySolver(m, cells=default_cells(H, e)).spectrum(UniformState(m, nu, H, e), 2, label=False)
    assert sp.info["target_imag"] > 0.1
    assert sp.complete
    assert rel(sp.modes[0].value, ref["value"]) < 1e-12
    # the conjugate comes next (a real pencil), from the same solve
    assert rel(sp.modes[1].value, ref["value"].conjugate()) < 1e-12


def test_real_form_has_the_shifted_spectrum_and_its_conjugate() -> None:
    """complex_shift.real_form: eig(K, B2) = {ω − σ} ∪ {ω − σ̄} for a small dense pencil."""
    import scipy.linalg
    import scipy.sparse as sps

    from fem_band.spectra.fem.complex_shift import real_form

    rng = np.random.default_rng(3)
    A, B = rng.standard_normal((5, 5)), np.diag([1.0, 2.0, 0.5, 1.5, 1.0])
    sigma = 0.3 + 0.7j
    w = scipy.linalg.eigvals(A, B)
    K, B2 = real_form(sps.csr_matrix(A), sps.csr_matrix(B), sigma)
    lam = scipy.linalg.eigvals(K.toarray(), B2.toarray())
    want = np.concatenate([w - sigma, w - np.conj(sigma)])
    for x in want:
        assert np.min(np.abs(lam - x)) < 1e-10


def test_stress_runs_the_fem_at_large_gaps_up_to_the_mesh_limit() -> None:
    """The stress grid runs the FEM wherever default_cells(H, e) <= FEM_MAX_CELLS, now
    including H = 1e4 and (at e = 0.99999) H = 1e5, and gives the reference there;
    bigger meshes are SKIPPED with the measured reason, not run."""
    from fem_band.bench import stress as S

    assert S.FEM_MAX_H >= 1e5
    ok = S.spectrum_level(("A", 0.5, 0.99999, 1e4), routes=("fem",))
    assert ok["fem"] == "ok" and ok["fem_rel_err"] < 1e-12 and ok["fem_time"] < 60
    big = S.spectrum_level(("A", 0.5, 0.9, 1e5), routes=("fem",))
    assert default_cells(1e5, 0.9) > S.FEM_MAX_CELLS
    assert big["fem"].startswith("SKIPPED:") and "fem_rel_err" not in big

"""The dynamics workload's method-of-lines peer (fem_band.bench.workloads.dynamics) is
right before it is timed: exact Jacobian, steady uniform shear, conserved mass, and its
linearisation converging to the analytic dispersion relation at second order."""

from __future__ import annotations

import numpy as np

from fem_band.bench.ratios import WORKLOADS
from fem_band.bench.workloads import dynamics as D
from fem_band.spectra.analytic import mode_eigenvalues


def test_registered() -> None:
    assert WORKLOADS["dynamics"] == "dynamics" and callable(D.measure)


def test_uniform_shear_is_steady_and_mass_is_conserved() -> None:
    fv = D.FiniteVolumeFlow("A", 0.5, 50.0, 0.9, 40)
    assert np.max(np.abs(fv.rhs(fv.uniform()))) <= 1e-12
    rng = np.random.default_rng(1)
    y = fv.uniform() + 1e-2 * rng.standard_normal(fv.size)
    # d/dt ∫ν = h Σ ν_t: the flux form telescopes to the zero wall fluxes
    assert abs(np.sum(fv.rhs(y)[fv.i_nu])) * fv.h <= 1e-14


def test_complex_step_jacobian_matches_finite_differences() -> None:
    """The banded complex-step Jacobian against central differences (an independent
    derivative): agreement to the differences' own error, ~1e-7 relative."""
    fv = D.FiniteVolumeFlow("B", 0.5, 20.0, 0.9, 12)
    rng = np.random.default_rng(2)
    y = fv.uniform() + 1e-2 * rng.standard_normal(fv.size)
    J = fv.jacobian(y).toarray()
    Jfd = np.empty_like(J)
    for k in range(fv.size):
        h = 1e-6 * max(1.0, abs(y[k]))
        e = np.zeros(fv.size)
        e[k] = h
        Jfd[:, k] = (fv.rhs(y + e) - fv.rhs(y - e)) / (2 * h)
    assert np.max(np.abs(J - Jfd)) <= 1e-6 * np.max(np.abs(J))
    # banded: nothing outside the 7 sub- and super-diagonals
    i, j = np.nonzero(np.abs(Jfd) > 1e-12 * np.max(np.abs(J)))
    assert np.max(np.abs(i - j)) <= D.BAND


def test_peer_growth_rate_converges_to_the_dispersion_relation_at_second_order() -> None:
    """Mode 1 of A (ν̄ 0.5, H 50): the peer's eigenvalue against the analytic one, at 50 and
    100 cells; the error falls by 4 (second order) within [3, 5]."""
    exact = float(np.max(mode_eigenvalues("A", 0.5, 50.0, 0.9, 1).real))
    err = []
    for n in (50, 100):
        w, vec = D.FiniteVolumeFlow("A", 0.5, 50.0, 0.9, n).mode(1)
        assert abs(w.imag) <= 1e-12 and np.max(np.abs(vec[D.FiniteVolumeFlow("A", 0.5, 50.0, 0.9, n).i_nu])) == 1.0
        err.append(abs(w.real - exact))
    assert err[1] <= 1e-2 * exact
    assert 3.0 <= err[0] / err[1] <= 5.0

"""Route 1: the 4x4 dispersion relation, its quartic, and its invariances."""

from __future__ import annotations

import numpy as np
import pytest

from fem_band.physics.uniform import UniformState, neutral_gap
from fem_band.spectra import analytic


def test_quartic_roots_are_the_eigenvalues() -> None:
    A = analytic.dispersion_matrices("A", 0.5, 50.0, 0.9, np.pi * np.arange(1, 4))
    c = analytic.quartic_coefficients(A)
    for Ai, ci in zip(A, c, strict=True):
        roots = np.sort_complex(np.roots(ci))
        eig = np.sort_complex(np.linalg.eigvals(Ai))
        np.testing.assert_allclose(roots, eig, rtol=1e-9, atol=1e-14)
        assert ci[1] == pytest.approx(-np.trace(Ai), rel=1e-14)
        assert ci[4] == pytest.approx(np.linalg.det(Ai), rel=1e-9)


def test_stationary_root_vanishes_at_closed_form_neutral_gap() -> None:
    for model, nu in (("A", 0.5), ("B", 0.4), ("C", 0.6), ("A_torquato", 0.6)):
        Hn = float(neutral_gap(model, nu, 0.9, 2))
        w = analytic.mode_eigenvalues(model, nu, Hn, 0.9, 2)
        scale = np.abs(w).max()
        assert np.min(np.abs(w)) < 1e-13 * scale
        c = analytic.quartic_coefficients(analytic.dispersion_matrices(model, nu, Hn, 0.9, 2 * np.pi))
        assert abs(c[4]) < 1e-12 * abs(c[3]) * scale


def test_kn_over_H_invariance_with_non_dyadic_ratio() -> None:
    w1 = analytic.mode_eigenvalues("C", 0.6, 30.0, 0.9, 3)
    w2 = analytic.mode_eigenvalues("C", 0.6, 70.0, 0.9, 7)
    np.testing.assert_allclose(w2, w1, rtol=1e-12)


def test_spectrum_is_complete_and_sorted() -> None:
    s = analytic.spectrum(UniformState("Ad", 0.1, 100.0, 0.9), 10)
    re = s.values.real
    assert s.complete and np.all(np.diff(re) <= 0)
    # the leading modes of Ad at low density are travelling waves in conjugate pairs
    assert s.modes[0].kind == "travelling" and s.modes[1].value == np.conj(s.modes[0].value)
    # no mode beyond the searched range could be larger: the top block lies below
    assert s.info["nmax"] >= 12


def test_least_stable_grid_matches_pointwise() -> None:
    nu = np.array([0.2, 0.5, 0.7])
    H = np.array([30.0, 80.0, 150.0])
    g = analytic.least_stable_grid("A", nu, H, 0.9, nmax=30)
    for i in range(3):
        s = analytic.spectrum(UniformState("A", nu[i], H[i], 0.9), 1)
        assert g[i] == pytest.approx(s.modes[0].value, rel=1e-12)


def test_least_stable_grid_rejects_a_grid_beyond_the_model_limit() -> None:
    """A density grid reaching past the model's limit (C: nu_mu = 0.71) is the
    InputError of the CLI conventions, not numpy's LinAlgError from NaN coefficients."""
    import numpy as np
    import pytest

    from fem_band.core.errors import InputError

    with pytest.raises(InputError, match="nu"):
        analytic.least_stable_grid("C", np.linspace(0.1, 0.85, 5), 50.0, 0.9)
    with pytest.raises(InputError, match="H"):
        analytic.least_stable_grid("A", 0.5, np.array([10.0, -1.0]), 0.9)

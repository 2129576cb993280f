"""Route 1's computational core, spectra/quartic.py: the scaled dispersion relation
(its roots against the unscaled 4×4 matrices and against 60-digit arithmetic), the
stationary root, Routh–Hurwitz pruning of the least-stable grid, the root finder."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fem_band.physics.uniform import accumulation_rate, thermal_mode_rate
from fem_band.spectra import analytic
from fem_band.spectra import quartic as D


def decimal_charpoly(model: str, nu: float, H: float, e: float, n: int, w: float, digits: int = 60):
    """det(w − A_n) in 60-digit decimal arithmetic, A_n built from docs/physics.md §5's formulas
    (as in analytic.dispersion_matrices) on the double values of f, f': independent of
    the scaled route and of every double rounding after the constitutive functions."""
    from decimal import Decimal, localcontext

    from fem_band.physics.models import coefficients_and_derivatives, get_model

    f, df = coefficients_and_derivatives(get_model(model), nu, e)
    with localcontext() as ctx:
        ctx.prec = digits
        F = [Decimal(float(x)) for x in f]
        dF = [Decimal(float(x)) for x in df]
        Hd, n0, k = (
            Decimal(H),
            Decimal(nu),
            Decimal(n) * Decimal("3.14159265358979323846264338327950288419716939937510582"),
        )
        T0 = F[1] / (F[4] * Hd * Hd)
        sT = T0.sqrt()
        p, p_nu, p_T = F[0] * T0, dF[0] * T0, F[0]
        mu, mu_nu, mu_T = F[1] * sT / Hd, dF[1] * sT / Hd, F[1] / (2 * sT * Hd)
        zeta, kappa = F[2] * sT / Hd, F[3] * sT / Hd
        D_nu, D_T = Hd * dF[4] * T0 * sT, Decimal("1.5") * Hd * F[4] * sT
        Z = Decimal(0)
        A = [
            [Z, Z, -n0 * k, Z],
            [-mu_nu * k / n0, -mu * k * k / n0, Decimal(-1), -mu_T * k / n0],
            [k * p_nu / n0, Z, -(zeta + mu) * k * k / n0, k * p_T / n0],
            [(mu_nu - D_nu) / n0, 2 * mu * k / n0, -p * k / n0, (-kappa * k * k + mu_T - D_T) / n0],
        ]
        wd = Decimal(w)
        m = [[(wd if i == j else Z) - A[i][j] for j in range(4)] for i in range(4)]

        def det(mm):
            if len(mm) == 1:
                return mm[0][0]
            return sum(
                ((-1) ** j) * mm[0][j] * det([row[:j] + row[j + 1 :] for row in mm[1:]])
                for j in range(len(mm))
                if mm[0][j] != 0
            )

        return det(m)


@pytest.mark.parametrize("model,nu,H", [("A", 0.5, 50.0), ("C", 0.6, 30.0), ("Ad", 0.1, 100.0), ("B", 0.3, 10.0)])
def test_scaled_roots_match_analytic_at_moderate_H(model: str, nu: float, H: float) -> None:
    n = np.arange(1, 9)
    w0 = analytic.mode_eigenvalues(model, nu, H, 0.9, n)
    w1 = D.mode_eigenvalues(model, nu, H, 0.9, n)
    # same roots, same order; tolerance: eigvals' absolute error eps*||A|| over |w| at these H
    assert np.max(np.abs(w0 - w1) / np.abs(w1)) < 1e-10


@pytest.mark.parametrize(
    "model,nu,H", [("A", 0.5, 1e5), ("A", 0.1, 1e4), ("C", 0.6, 1e5), ("B", 0.85, 1e5), ("A0", 0.01, 1e5)]
)
def test_stationary_root_is_bracketed_in_exact_arithmetic(model: str, nu: float, H: float) -> None:
    """Independent truth: det(ω − A_1), in 60-digit arithmetic from the unscaled
    formulas, changes sign within ±1e-12 relative of the scaled route's stationary root.
    (Exact arithmetic on the *double* unscaled matrix would not do: rounding its
    entries alone moves this root by ~H²·1e-19 relative, 3.5e-9 at H = 1e5.)"""
    ws = float(D.stationary_root_exact(model, nu, H, 0.9, 1))
    roots = D.mode_eigenvalues(model, nu, H, 0.9, 1)
    assert np.min(np.abs(roots - ws)) <= 1e-13 * abs(ws)  # the same root is in the full set
    lo = decimal_charpoly(model, nu, H, 0.9, 1, ws * (1 - 1e-12))
    hi = decimal_charpoly(model, nu, H, 0.9, 1, ws * (1 + 1e-12))
    assert lo * hi < 0


def test_dense_model_stationary_root_scales_like_K4() -> None:
    """Dense models (Ad): β_d is independent of ν, so a0's K⁴ bracket vanishes identically
    and ω_s = −(A01/A10) K⁴ (1 + O(K²)). (A decimal check from double f values cannot test
    this case: their rounding leaves that bracket at ~1e-17 instead of 0.)"""
    w4, w5, w6 = (float(D.stationary_root_exact("Ad", 0.1, H, 0.9, 1)) for H in (1e4, 1e5, 1e6))
    assert w5 / w4 == pytest.approx(1e-4, rel=1e-6) and w6 / w5 == pytest.approx(1e-4, rel=1e-8)
    P = D.k_polynomials(D.scaled_entries("Ad", 0.1, 0.9))
    assert P["A00"] == 0.0
    assert w6 == pytest.approx(-P["A01"] / P["A10"] * (np.pi / 1e6) ** 4, rel=1e-9)


def test_unscaled_eigvals_lose_the_stationary_root_at_large_H() -> None:
    """The defect the scaled quartic fixes: eigvals of the unscaled A_n is off,
    route 1 (analytic.mode_eigenvalues, now the scaled quartic) is not."""
    ws = float(D.stationary_root_exact("Ad", 0.1, 1e5, 0.9, 1))
    w_unscaled = np.linalg.eigvals(analytic.dispersion_matrices("Ad", 0.1, 1e5, 0.9, np.pi))
    assert np.min(np.abs(w_unscaled - ws)) / abs(ws) > 1e-6
    w = analytic.mode_eigenvalues("Ad", 0.1, 1e5, 0.9, 1)
    assert np.min(np.abs(w - ws)) / abs(ws) < 1e-9


def test_pruned_grid_equals_unpruned_maximum() -> None:
    H = np.geomspace(3.0, 800.0, 19)[None, :]
    for model, top in (("A", 0.85), ("Ad", 0.85), ("C", 0.7)):
        nu = np.linspace(0.05, top, 23)[:, None]
        fast, stats = D.least_stable_grid(model, nu, H, 0.9, nmax=20, return_stats=True)
        # unpruned maximum by eigvals of the unscaled 4x4 matrices (H <= 800: accurate)
        k = np.pi * np.arange(1, 21)
        ref = np.linalg.eigvals(analytic.dispersion_matrices(model, nu[..., None], H[..., None], 0.9, k))
        ref = ref.reshape(ref.shape[:-2] + (-1,)).real.max(axis=-1)
        assert stats["solved"] < stats["quartics"]  # pruning did prune
        assert np.max(np.abs(fast.real - ref)) < 1e-9
        # route 1's grid adds the n = 0 temperature mode and the accumulation point
        full = analytic.least_stable_grid(model, nu, H, 0.9, nmax=20)
        extra = np.maximum(thermal_mode_rate(model, nu + 0 * H, 0.9), accumulation_rate(model, nu + 0 * H, 0.9))
        np.testing.assert_allclose(full.real, np.maximum(fast.real, extra), rtol=0, atol=1e-15)
        # and the brute force over every n of the scaled roots picks the same value
        brute = D.mode_eigenvalues(model, nu[..., None], H[..., None], 0.9, np.arange(1, 21))
        bmax = brute.reshape(brute.shape[:-2] + (-1,)).real.max(axis=-1)
        assert np.max(np.abs(bmax - fast.real)) <= 1e-12 * np.max(np.abs(bmax))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])  # no clock in the verdict
@given(
    st.lists(st.complex_numbers(max_magnitude=10.0, allow_nan=False, allow_infinity=False), min_size=2, max_size=2),
    st.floats(-3.0, 3.0),
    st.floats(-3.0, 3.0),
    st.floats(-5.0, 5.0),
)
def test_hurwitz_test_agrees_with_roots(z: list[complex], r1: float, r2: float, b: float) -> None:
    """Quartic with roots z0, conj(z0), r1, r2 (real coefficients): the Routh–Hurwitz test
    says 'root right of b' exactly when one is (away from the boundary)."""
    roots = np.array([z[0], np.conj(z[0]), r1, r2])
    if np.min(np.abs(roots.real - b)) < 1e-6:
        return
    c = np.real(np.poly(roots))[1:]
    assert bool(D.has_root_right_of(c[None, :], b)[0]) == bool(np.any(roots.real > b))


def test_quartic_roots_recover_known_roots() -> None:
    rng = np.random.default_rng(1)
    r = rng.normal(size=(200, 4)) * np.array([1e-9, 1e-3, 1.0, 10.0])  # widely graded real roots
    c = np.stack([np.real(np.poly(ri))[1:] for ri in r])
    got = D.quartic_roots(c)
    want = np.sort_complex(r.astype(complex))[:, ::-1]
    want = np.take_along_axis(want, np.lexsort((-want.imag, -want.real), axis=-1), axis=-1)
    assert np.max(np.abs(got - want) / np.abs(want)) < 1e-6  # graded 1e-9..10: cond-limited

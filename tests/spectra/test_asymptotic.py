"""Large-H asymptotic roots (fem_band.spectra.asymptotic) against the exact 4×4 eigenvalues.

Truth: the exact eigenvalues of the float matrix of analytic.dispersion_matrices, obtained
from its characteristic polynomial computed in rational arithmetic (Faddeev–LeVerrier on
Fractions, no rounding) and Newton-polished in 80-digit decimal arithmetic. This is needed
because double-precision eigvals of that matrix (analytic.mode_eigenvalues) loses relative
accuracy in the O(K²) stationary root at large H (~1e-5 for model Ad at H = 1e4, O(1) at
H = 1e5), which would swamp the O(H^-6) asymptotic error. The reference itself is checked
against analytic.mode_eigenvalues at moderate H.
"""

from __future__ import annotations

from decimal import Decimal, localcontext
from fractions import Fraction

import numpy as np
import pytest
from scipy.optimize import brentq

from fem_band.core.errors import InputError
from fem_band.physics.uniform import critical_densities, dbeta_d
from fem_band.spectra import analytic, asymptotic

E = 0.9
CASES = [("A", 0.5), ("A", 0.2), ("Ad", 0.1), ("C", 0.6)]
#: H values for the slope, per family: the asymptotic error must sit well above the
#: rounding floor (|ω| × 1e-15) at the largest H and well inside the asymptotic regime at
#: the smallest. Stationary/thermal errors fall like H^-6/H^-4, so they hit the floor
#: beyond H ~ 1e4; the travelling error (H^-3) is measurable up to 1e5.
H_SLOPE = {"stationary": (1e3, 3e3, 1e4), "travelling": (1e3, 1e4, 1e5), "thermal": (1e3, 3e3, 1e4)}
FAMILY_OF_COLUMN = ("stationary", "travelling", "travelling", "thermal")


# ------------------------------------------------------------ exact reference
def _charpoly_exact(A: np.ndarray) -> list[Fraction]:
    """Coefficients (1, c1, .., c4) of det(ω − A), exact for the float entries of A."""
    n = A.shape[0]
    a = [[Fraction(float(x)) for x in row] for row in A]

    def mul(X: list, Y: list) -> list:
        return [[sum(X[i][k] * Y[k][j] for k in range(n)) for j in range(n)] for i in range(n)]

    coeffs = [Fraction(1)]
    Mk = [[Fraction(0)] * n for _ in range(n)]
    ck = Fraction(1)
    for k in range(1, n + 1):
        AM = mul(a, Mk)
        Mk = [[AM[i][j] + (ck if i == j else 0) for j in range(n)] for i in range(n)]
        AM = mul(a, Mk)
        ck = -sum(AM[i][i] for i in range(n)) / k
        coeffs.append(ck)
    return coeffs


def _polish(coeffs: list[Fraction], z0: complex) -> complex:
    """Newton on the exact polynomial in 80-digit decimal complex arithmetic, from z0."""
    with localcontext() as ctx:
        ctx.prec = 80
        cd = [Decimal(c.numerator) / Decimal(c.denominator) for c in coeffs]
        zr, zi = Decimal(z0.real), Decimal(z0.imag)
        for _ in range(100):
            pr = pi = dr = di = Decimal(0)
            for c in cd:  # Horner for p and p'
                dr, di = dr * zr - di * zi + pr, dr * zi + di * zr + pi
                pr, pi = pr * zr - pi * zi + c, pr * zi + pi * zr
            den = dr * dr + di * di
            sr, si = (pr * dr + pi * di) / den, (pi * dr - pr * di) / den
            zr, zi = zr - sr, zi - si
            if abs(sr) + abs(si) <= (abs(zr) + abs(zi)) * Decimal(10) ** -60:
                break
        else:  # pragma: no cover - would mean the start was not in the basin
            raise AssertionError("Newton polish did not converge")
        return complex(float(zr), float(zi))


def exact_roots(model: str, nu: float, H: float, n: int = 1) -> np.ndarray:
    A = analytic.dispersion_matrices(model, nu, H, E, np.pi * n)
    coeffs = _charpoly_exact(A)
    return np.array([_polish(coeffs, complex(z)) for z in np.linalg.eigvals(A)])


def matched(exact: np.ndarray, approx: np.ndarray) -> np.ndarray:
    """exact root nearest to each asymptotic root; the matching must be one-to-one."""
    idx = [int(np.argmin(np.abs(exact - z))) for z in approx]
    assert len(set(idx)) == len(idx), (exact, approx)
    return exact[idx]


# ----------------------------------------------------------------------- tests
@pytest.mark.parametrize("model,nu", CASES)
def test_reference_agrees_with_mode_eigenvalues(model: str, nu: float) -> None:
    """The rational/decimal reference reproduces analytic.mode_eigenvalues where the
    latter is accurate (H = 50: all four roots to 1e-11 relative)."""
    w_np = analytic.mode_eigenvalues(model, nu, 50.0, E, 1)
    w_ex = matched(exact_roots(model, nu, 50.0), w_np)
    assert np.all(np.abs(w_ex - w_np) <= 1e-11 * np.abs(w_np))


@pytest.mark.parametrize("model,nu", CASES)
def test_approaches_mode_eigenvalues(model: str, nu: float) -> None:
    """Relative distance to analytic.mode_eigenvalues, per root, falls by at least 30×
    from H = 100 to H = 1000 (expected ≥ 100×: relative orders 4, 2, 2, 4) and is below
    2e-3 at H = 1000."""
    rel = []
    for H in (100.0, 1000.0):
        wa = asymptotic.asymptotic_roots(model, nu, H, E)
        we = matched(analytic.mode_eigenvalues(model, nu, H, E, 1), wa)
        rel.append(np.abs(we - wa) / np.abs(we))
    assert np.all(rel[1] < rel[0] / 30.0), rel
    assert np.all(rel[1] < 2e-3), rel


@pytest.mark.parametrize("model,nu", CASES)
def test_measured_order(model: str, nu: float) -> None:
    """log-log slope of |exact − asymptotic| over H_SLOPE equals ORDER within ±0.1,
    on both H intervals, for every root family."""
    for col, fam in enumerate(FAMILY_OF_COLUMN):
        Hs = np.array(H_SLOPE[fam])
        err = []
        for H in Hs:
            wa = asymptotic.asymptotic_roots(model, nu, H, E)
            we = matched(exact_roots(model, nu, H), wa)
            err.append(abs(we[col] - wa[col]))
        slopes = -np.diff(np.log(err)) / np.diff(np.log(Hs))
        assert np.all(np.abs(slopes - asymptotic.ORDER[fam]) <= 0.1), (fam, slopes, err)


def test_thermal_limit_and_pair_structure() -> None:
    """As K → 0 the thermal root tends to −√(f2 f5)/ν0 (from the model directly), the exact
    thermal root at H = 1e6 is within 1e-8 of it relative (error t1 K², K² ≈ 1e-11, |t1| < 1e3 here), and the travelling
    pair is complex conjugate (A10 > 0 in these cases)."""
    from fem_band.physics.models import get_model

    for model, nu in CASES:
        m = get_model(model)
        lam = np.sqrt(m.f2(nu, E) * m.f5(nu, E)) / nu
        w = asymptotic.asymptotic_roots(model, nu, 1e12, E)
        assert abs(w[3] + lam) <= 1e-14 * lam
        we = exact_roots(model, nu, 1e6)
        assert np.min(np.abs(we + lam)) <= 1e-8 * lam
        assert w[1] == np.conj(w[2]) and w[1].imag > 0


def test_stationary_sign_is_criterion_model_A() -> None:
    """sign ω_s = sign dβ_d/dν for model A over 0.02 ≤ ν ≤ 0.88 (both signs occur), and
    also the sign of the exact stationary root; the zero of ω_s at large H is ν_cr."""
    nus = np.linspace(0.02, 0.88, 44)
    ws = asymptotic.stationary_root_series("A", nus, 1e3, E)
    db = dbeta_d("A", nus, E)
    assert np.all(asymptotic.expansion_coefficients("A", nus, E)["A10"] > 0)  # Q > 0
    assert np.all(np.sign(ws) == np.sign(db)) and (db > 0).any() and (db < 0).any()
    for nu in nus[::4]:
        wa = asymptotic.asymptotic_roots("A", nu, 1e3, E)
        w_ex = matched(exact_roots("A", nu, 1e3), wa)[0]
        assert abs(w_ex.imag) <= 1e-12 * abs(w_ex)
        assert np.sign(w_ex.real) == np.sign(db[nus == nu][0])
    nu0 = brentq(lambda q: float(asymptotic.stationary_root_series("A", q, 1e8, E)), 0.2, 0.4, xtol=1e-13)
    assert abs(nu0 - critical_densities("A", E)[0]) < 1e-9
    assert abs(nu0 - 0.31733) < 5e-6


def test_vectorised_shapes() -> None:
    nus = np.array([0.1, 0.3, 0.5])
    Hs = np.array([[200.0], [2000.0]])
    w = asymptotic.asymptotic_roots("A", nus, Hs, E, n=2)
    assert w.shape == (2, 3, 4)
    for i in range(2):
        for j in range(3):
            one = asymptotic.asymptotic_roots("A", nus[j], Hs[i, 0], E, 2)
            np.testing.assert_allclose(w[i, j], one, rtol=1e-14)
    # the eigenvalues depend on H and n only through k/H
    np.testing.assert_allclose(
        asymptotic.asymptotic_roots("A", 0.5, 400.0, E, n=2),
        asymptotic.asymptotic_roots("A", 0.5, 200.0, E, n=1),
        rtol=1e-14,
    )


@pytest.mark.parametrize("kw", [dict(n=0), dict(n=1.5), dict(H=-1.0), dict(nu=0.95), dict(e=1.2)])
def test_bad_input(kw: dict) -> None:
    args = dict(model="A", nu=0.5, H=100.0, e=E, n=1) | kw
    with pytest.raises(InputError):
        asymptotic.asymptotic_roots(**args)

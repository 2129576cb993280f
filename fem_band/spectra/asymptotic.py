"""Large-H asymptotic roots of the uniform-shear dispersion relation (docs/physics.md §5; (3.10)–(3.15)).

Why: the closed forms expose the physics of the 4×4 problem of :mod:`fem_band.spectra.analytic` —
the sign of the stationary root *is* the dynamic-friction criterion of docs/physics.md §4 — and
give an independent check of the numerical eigenvalues at large gaps.

Scaled form. With τ = f2/f5 (so T0 = τ/H²), K = k/H = nπ/H and the rescaled amplitudes
U = Ũ/H, V = Ṽ/H, Θ = Θ̃/H², the matrix A_n of :func:`fem_band.spectra.analytic.dispersion_matrices`
becomes similar to the H-free matrix (s = √τ, fᵢ = fᵢ(ν0), gᵢ = fᵢ'(ν0))::

        [ 0        0      −ν0 K     0        ]      α = g2 s/ν0     β = f2 s/ν0     γ = f2/(2 s ν0)
    M = [ −αK     −βK²    −1      −γK       ]      δ = g1 τ/ν0     ε = (f2+f3) s/ν0  φ = f1/ν0
        [ δK       0      −εK²     φK       ]      η = (g2 s − g5 τ s)/ν0          ρ = 2 f2 s/ν0
        [ η        ρK     −σK     −λ − χK²  ]      σ = f1 τ/ν0     λ = f5 s/ν0     χ = f4 s/ν0

(λ uses μ_T − D_T = −f5 s, exact for T0 = τ/H²). Its characteristic polynomial is
ω⁴ + a3 ω³ + a2 ω² + a1 ω + a0 with

    a3 = λ + A32 K²,  a2 = A22 K² + A24 K⁴,  a1 = A12 K² + A14 K⁴ + A16 K⁶,  a0 = A04 K⁴ + A06 K⁶,

    A32 = β + χ + ε,               A22 = βλ + δν0 + ελ + γρ + φσ,
    A12 = ν0 δλ + ν0 ηφ + φρ = (s/ν0) f1 f2 Q,   Q = g1/f1 + g2/f2 − g5/f5 + 2/ν0,
    A14 = ν0 βδ + βελ + βφσ + ν0 χδ + εγρ,
    A04 = ν0 (βδλ + βηφ + γδρ − αφρ) = −τ f2² g1 Ψ2/ν0²,   A06 = ν0 βχδ = τ² f2 f4 g1/ν0²,

with Ψ2 = (f5'/f5 + f2'/f2) f1/f1' − 2 of docs/physics.md §4. (a0 = 0 is exactly the neutral
stationary curve K² = Ψ2/Ψ1 of (5.1).) At K = 0 the matrix has the triple eigenvalue 0
(U and V coupled in a Jordan block) and −λ; the Newton polygon of the quartic splits the
small roots into one O(K²) root and a pair O(K). The expansions (derived with sympy,
written here in closed form so nothing symbolic is needed at run time):

* stationary (shear-banding) root, a series in K²:
  ω_s = s0 K² + s1 K⁴ + O(K⁶),  s0 = −A04/A12,
  s1 = −(λ s0³ + A22 s0² + A14 s0 + A06)/A12.
  In constitutive terms s0 = √τ f2 f1' Ψ2/(ν0 f1 Q) = 2 τ f1 (dβ_d/dν)/(ν0 Q), since
  d ln β_d/dν = f1' Ψ2/(2 f1). Q > 0 (hence A12 > 0, which also makes the K-pair
  oscillatory) holds for every registered model over its whole density range, so the
  stationary mode grows exactly where dβ_d/dν > 0 — docs/physics.md §4's criterion (5.2); the physics docs'
  proviso f1' > 0 is needed only for the Ψ2 form. Where β_d is constant (dense models Ad,
  E, ...: Ψ2 ≡ 0) s0 = 0 and ω_s = s1 K⁴ = −(A06/A12) K⁴ < 0.
* travelling pair, a series in K with odd coefficients imaginary, even ones real:
  ω_± = ± i c K + d K² + O(K³),  c = √(A12/λ),
  d = A12/(2λ²) − A22/(2λ) + A04/(2 A12).
  (If A12 < 0 the pair is real, one root growing like K; c is then taken as the complex
  square root, so the formula still holds.)
* thermal root, a series in K²:  ω_T = −λ + t1 K² + O(K⁴),  λ = f5 √τ/ν0,
  t1 = −A32 + A22/λ − A12/λ².

``ORDER`` gives p with |ω_exact − ω_asymptotic| = O(H^−p) at fixed n: 6, 3, 4.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fem_band.core.errors import InputError
from fem_band.physics.models import Model, _check_e, coefficients_and_derivatives, get_model
from fem_band.physics.uniform import psi

#: Absolute error exponent p, |exact − asymptotic| = O(H^-p) as H → ∞ at fixed n.
ORDER: dict[str, int] = {"stationary": 6, "travelling": 3, "thermal": 4}

#: Column order of :func:`asymptotic_roots`.
FAMILIES: tuple[str, ...] = ("stationary", "travelling+", "travelling-", "thermal")


def _check_n(n: Any) -> np.ndarray:
    n = np.asarray(n)
    if np.any(n < 1) or np.any(np.asarray(n, dtype=float) != np.round(n)):
        raise InputError(f"n = {n} is outside the allowed range: integers n >= 1")
    return n.astype(float)


def scaled_coefficients(model: Model | str, nu: Any, e: float) -> dict[str, np.ndarray]:
    """Entries of the H-free matrix M (see module docstring) and the K-expansion
    coefficients A_ij of its characteristic polynomial, arrays over ``nu``."""
    model = get_model(model)
    _check_e(e)
    nu = np.asarray(nu, dtype=float)
    if np.any(nu <= 0) or np.any(nu >= model.nu_limit):
        raise InputError(f"nu is outside the allowed range (0, {model.nu_limit}) of model {model.name}")
    f, df = coefficients_and_derivatives(model, nu, e)
    f1, f2, f3, f4, f5 = f
    g1, g2, g5 = df[0], df[1], df[4]
    n0 = nu
    tau = f2 / f5
    s = np.sqrt(tau)
    be, ga = f2 * s / n0, f2 / (2.0 * s * n0)
    de, ep, ph = g1 * tau / n0, (f2 + f3) * s / n0, f1 / n0
    et, rh, si = (g2 * s - g5 * tau * s) / n0, 2.0 * f2 * s / n0, f1 * tau / n0
    la, ch = f5 * s / n0, f4 * s / n0
    return {
        "lam": la,
        "tau": tau,
        "A32": be + ch + ep,
        "A22": be * la + de * n0 + ep * la + ga * rh + ph * si,
        "A24": be * ch + be * ep + ch * ep,
        "A12": n0 * de * la + n0 * et * ph + ph * rh,
        "A14": n0 * be * de + be * ep * la + be * ph * si + n0 * ch * de + ep * ga * rh,
        "A16": be * ch * ep,
        # = ν0 (βδλ + βηφ + γδρ − αφρ); through uniform.psi so that Ψ2 at rounding level is 0
        # (e.g. dense models, where β_d is constant and ω_s = O(K⁴)).
        "A04": -tau * f2**2 * g1 * psi(model, nu, e)[1] / n0**2,
        "A06": n0 * be * ch * de,
    }


def _K(nu: Any, H: Any, n: Any) -> tuple[np.ndarray, np.ndarray]:
    H = np.asarray(H, dtype=float)
    if np.any(~(H > 0)):
        raise InputError("H is outside the allowed range H > 0")
    nu, H, n = np.broadcast_arrays(np.asarray(nu, dtype=float), H, _check_n(n))
    return nu, np.pi * n / H


def stationary_root(model: Model | str, nu: Any, H: Any, e: float, n: Any = 1) -> np.ndarray:
    """Stationary (shear-banding) root ω_s = s0 K² + s1 K⁴, error O(K⁶), K = nπ/H.

    s0 = −A04/A12 = 2 τ f1 (dβ_d/dν)/(ν0 Q) = √τ f2 f1' Ψ2/(ν0 f1 Q),
    s1 = −(λ s0³ + A22 s0² + A14 s0 + A06)/A12 (A_ij, Q, λ: module docstring).
    Real; its sign is the sign of dβ_d/dν wherever Q > 0.
    """
    nu, K = _K(nu, H, n)
    c = scaled_coefficients(model, nu, e)
    s0 = -c["A04"] / c["A12"]
    s1 = -(c["lam"] * s0**3 + c["A22"] * s0**2 + c["A14"] * s0 + c["A06"]) / c["A12"]
    return s0 * K**2 + s1 * K**4


def travelling_roots(model: Model | str, nu: Any, H: Any, e: float, n: Any = 1) -> np.ndarray:
    """Travelling pair ω_± = ± i c K + d K², error O(K³); shape (..., 2), (+, −).

    c = √(A12/λ) (complex square root: real pair if A12 < 0),
    d = A12/(2λ²) − A22/(2λ) + A04/(2 A12).
    """
    nu, K = _K(nu, H, n)
    co = scaled_coefficients(model, nu, e)
    c = np.sqrt(np.asarray(co["A12"] / co["lam"], dtype=complex))
    lam = co["lam"]
    d = co["A12"] / (2.0 * lam**2) - co["A22"] / (2.0 * lam) + co["A04"] / (2.0 * co["A12"])
    return np.stack([1j * c * K + d * K**2, -1j * c * K + d * K**2], axis=-1)


def thermal_root(model: Model | str, nu: Any, H: Any, e: float, n: Any = 1) -> np.ndarray:
    """Thermal root ω_T = −λ + t1 K², error O(K⁴); λ = f5 √τ/ν0 = √(f2 f5)/ν0,
    t1 = −A32 + A22/λ − A12/λ²."""
    nu, K = _K(nu, H, n)
    c = scaled_coefficients(model, nu, e)
    t1 = -c["A32"] + c["A22"] / c["lam"] - c["A12"] / c["lam"] ** 2
    return -c["lam"] + t1 * K**2


def asymptotic_roots(model: Model | str, nu: Any, H: Any, e: float, n: Any = 1) -> np.ndarray:
    """The four large-H roots, shape (..., 4) complex, columns in :data:`FAMILIES` order
    (stationary, travelling +, travelling −, thermal); ``nu``, ``H``, ``n`` broadcast."""
    model = get_model(model)
    ws = stationary_root(model, nu, H, e, n)
    wt = travelling_roots(model, nu, H, e, n)
    wT = thermal_root(model, nu, H, e, n)
    return np.concatenate([ws[..., None].astype(complex), wt, wT[..., None].astype(complex)], axis=-1)


__all__ = [
    "FAMILIES",
    "ORDER",
    "asymptotic_roots",
    "scaled_coefficients",
    "stationary_root",
    "thermal_root",
    "travelling_roots",
]

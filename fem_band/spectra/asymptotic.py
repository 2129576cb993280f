"""Large-H asymptotic roots of the uniform-shear dispersion relation (docs/physics.md §5; (3.10)–(3.15)).

Why: the closed forms expose the physics of the 4×4 problem of :mod:`fem_band.spectra.analytic` —
the sign of the stationary root *is* the dynamic-friction criterion of docs/physics.md §4 — and
give an independent check of the numerical eigenvalues at large gaps.

Scaled form. With τ = f2/f5 (so T0 = τ/H²) and K = k/H = nπ/H, A_n is similar to the
H-free matrix of :mod:`fem_band.spectra.quartic`, whose entries are the
:class:`~fem_band.physics.transport.LinearCoefficients` of uniform shear. Its characteristic
polynomial ω⁴ + a3 ω³ + a2 ω² + a1 ω + a0 has the K-expansion of
:func:`fem_band.spectra.quartic.k_polynomials`,

    a3 = λ + A31 K²,  a2 = A20 K² + A21 K⁴,  a1 = A10 K² + A11 K⁴ + A12 K⁶,  a0 = A00 K⁴ + A01 K⁶,

with λ = A30 = −(μ_T − D_T)/ν0 = √(f2 f5)/ν0 and, in constitutive terms (s = √τ,
fᵢ = fᵢ(ν0), gᵢ = fᵢ'(ν0)),

    A10 = (s/ν0) f1 f2 Q,   Q = g1/f1 + g2/f2 − g5/f5 + 2/ν0,
    A00 = −τ f2² g1 Ψ2/ν0²,   A01 = τ² f2 f4 g1/ν0²,

with Ψ2 = (f5'/f5 + f2'/f2) f1/f1' − 2 of docs/physics.md §4. (a0 = 0 is exactly the neutral
stationary curve K² = Ψ2/Ψ1 of (5.1).) At K = 0 the matrix has the triple eigenvalue 0
(U and V coupled in a Jordan block) and −λ; the Newton polygon of the quartic splits the
small roots into one O(K²) root and a pair O(K). The expansions (derived with sympy,
written here in closed form so nothing symbolic is needed at run time):

* stationary (shear-banding) root, a series in K²:
  ω_s = s0 K² + s1 K⁴ + O(K⁶),  s0 = −A00/A10,
  s1 = −(λ s0³ + A20 s0² + A11 s0 + A01)/A10.
  In constitutive terms s0 = √τ f2 f1' Ψ2/(ν0 f1 Q) = 2 τ f1 (dβ_d/dν)/(ν0 Q), since
  d ln β_d/dν = f1' Ψ2/(2 f1). Q > 0 (hence A10 > 0, which also makes the K-pair
  oscillatory) holds for every registered model over its whole density range, so the
  stationary mode grows exactly where dβ_d/dν > 0 — docs/physics.md §4's criterion (5.2); the physics docs'
  proviso f1' > 0 is needed only for the Ψ2 form. Where β_d is constant (dense models Ad,
  E, ...: Ψ2 ≡ 0, A00 zeroed at its rounding level) s0 = 0 and ω_s = s1 K⁴ = −(A01/A10) K⁴ < 0.
* travelling pair, a series in K with odd coefficients imaginary, even ones real:
  ω_± = ± i c K + d K² + O(K³),  c = √(A10/λ),
  d = A10/(2λ²) − A20/(2λ) + A00/(2 A10).
  (If A10 < 0 the pair is real, one root growing like K; c is then taken as the complex
  square root, so the formula still holds.)
* thermal root, a series in K²:  ω_T = −λ + t1 K² + O(K⁴),
  t1 = −A31 + A20/λ − A10/λ².

``ORDER`` gives p with |ω_exact − ω_asymptotic| = O(H^−p) at fixed n: 6, 3, 4.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fem_band.core.errors import InputError
from fem_band.physics.models import Model, _check_e, get_model
from fem_band.spectra import quartic

#: Absolute error exponent p, |exact − asymptotic| = O(H^-p) as H → ∞ at fixed n.
ORDER: dict[str, int] = {"stationary": 6, "travelling": 3, "thermal": 4}

#: Column order of :func:`asymptotic_roots`.
FAMILIES: tuple[str, ...] = ("stationary", "travelling+", "travelling-", "thermal")


def _check_n(n: Any) -> np.ndarray:
    n = np.asarray(n)
    if np.any(n < 1) or np.any(np.asarray(n, dtype=float) != np.round(n)):
        raise InputError(f"n = {n} is outside the allowed range: integers n >= 1")
    return n.astype(float)


def expansion_coefficients(model: Model | str, nu: Any, e: float) -> dict[str, np.ndarray]:
    """λ and the K-expansion coefficients A_ij of the characteristic polynomial
    (module docstring; :func:`fem_band.spectra.quartic.k_polynomials`), arrays over ``nu``."""
    model = get_model(model)
    _check_e(e)
    nu = np.asarray(nu, dtype=float)
    if np.any(nu <= 0) or np.any(nu >= model.nu_limit):
        raise InputError(f"nu is outside the allowed range (0, {model.nu_limit}) of model {model.name}")
    P = quartic.k_polynomials(quartic.scaled_entries(model, nu, e))
    return {"lam": P["A30"], **P}


def _K(nu: Any, H: Any, n: Any) -> tuple[np.ndarray, np.ndarray]:
    H = np.asarray(H, dtype=float)
    if np.any(~(H > 0)):
        raise InputError("H is outside the allowed range H > 0")
    nu, H, n = np.broadcast_arrays(np.asarray(nu, dtype=float), H, _check_n(n))
    return nu, np.pi * n / H


def stationary_root_series(model: Model | str, nu: Any, H: Any, e: float, n: Any = 1) -> np.ndarray:
    """Large-H series of the stationary (shear-banding) root, ω_s = s0 K² + s1 K⁴,
    error O(K⁶), K = nπ/H (the root itself, to rounding, is
    :func:`fem_band.spectra.quartic.stationary_root_exact`).

    s0 = −A00/A10 = 2 τ f1 (dβ_d/dν)/(ν0 Q) = √τ f2 f1' Ψ2/(ν0 f1 Q),
    s1 = −(λ s0³ + A20 s0² + A11 s0 + A01)/A10 (A_ij, Q, λ: module docstring).
    Real; its sign is the sign of dβ_d/dν wherever Q > 0.
    """
    nu, K = _K(nu, H, n)
    c = expansion_coefficients(model, nu, e)
    s0 = -c["A00"] / c["A10"]
    s1 = -(c["lam"] * s0**3 + c["A20"] * s0**2 + c["A11"] * s0 + c["A01"]) / c["A10"]
    return s0 * K**2 + s1 * K**4


def travelling_roots(model: Model | str, nu: Any, H: Any, e: float, n: Any = 1) -> np.ndarray:
    """Travelling pair ω_± = ± i c K + d K², error O(K³); shape (..., 2), (+, −).

    c = √(A10/λ) (complex square root: real pair if A10 < 0),
    d = A10/(2λ²) − A20/(2λ) + A00/(2 A10).
    """
    nu, K = _K(nu, H, n)
    co = expansion_coefficients(model, nu, e)
    c = np.sqrt(np.asarray(co["A10"] / co["lam"], dtype=complex))
    lam = co["lam"]
    d = co["A10"] / (2.0 * lam**2) - co["A20"] / (2.0 * lam) + co["A00"] / (2.0 * co["A10"])
    return np.stack([1j * c * K + d * K**2, -1j * c * K + d * K**2], axis=-1)


def thermal_root(model: Model | str, nu: Any, H: Any, e: float, n: Any = 1) -> np.ndarray:
    """Thermal root ω_T = −λ + t1 K², error O(K⁴); λ = √(f2 f5)/ν0,
    t1 = −A31 + A20/λ − A10/λ²."""
    nu, K = _K(nu, H, n)
    c = expansion_coefficients(model, nu, e)
    t1 = -c["A31"] + c["A20"] / c["lam"] - c["A10"] / c["lam"] ** 2
    return -c["lam"] + t1 * K**2


def asymptotic_roots(model: Model | str, nu: Any, H: Any, e: float, n: Any = 1) -> np.ndarray:
    """The four large-H roots, shape (..., 4) complex, columns in :data:`FAMILIES` order
    (stationary, travelling +, travelling −, thermal); ``nu``, ``H``, ``n`` broadcast."""
    model = get_model(model)
    ws = stationary_root_series(model, nu, H, e, n)
    wt = travelling_roots(model, nu, H, e, n)
    wT = thermal_root(model, nu, H, e, n)
    return np.concatenate([ws[..., None].astype(complex), wt, wT[..., None].astype(complex)], axis=-1)


__all__ = [
    "FAMILIES",
    "ORDER",
    "asymptotic_roots",
    "expansion_coefficients",
    "stationary_root_series",
    "thermal_root",
    "travelling_roots",
]

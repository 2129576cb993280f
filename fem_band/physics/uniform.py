"""Uniform shear and the dynamic-friction criterion (docs/physics.md §4).

Uniform shear: u = y, v = 0, ν = ν̄, T0 = f2/(f5 H²). Dynamic friction
β_d = P_xy/p = sqrt(f2 f5)/f1 does not depend on H. The stationary
shear-banding mode is unstable where dβ_d/dν > 0 (5.2); its neutral curve is
k_n²/H² = Ψ2/Ψ1 (5.1), i.e. the closed-form gap H_n(ν) = nπ sqrt(Ψ1/Ψ2).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import brentq

from fem_band.core.errors import InputError, check_range
from fem_band.physics.models import NU_MIN, NUMPY, Model, _check_e, coefficients_and_derivatives, get_model
from fem_band.physics.transport import linear_coefficients, uniform_temperature

#: Allowed gaps H (in particle diameters) of uniform shear, every route. Inside,
#: T0 = f2/(f5 H^2) and every coefficient of the scaled problems are normal
#: doubles for nu >= NU_MIN (at H = 1e300 T0 underflowed to 0 and route 1
#: returned 0.0 for every eigenvalue); beyond 1e12 the leading mode number
#: n ~ H k*/pi (k* = the leading k/H, a property of model, nu, e) nears 2^53,
#: where mode numbers stop being exact doubles, and no discretising route
#: resolves it.
H_MIN = 1e-10
H_MAX = 1e12


def check_density(model: Model, nu: Any, name: str = "nu") -> Any:
    """``nu`` unchanged if every (real part of an) element is a finite density of
    ``model``, NU_MIN <= nu < nu_limit (the range of uniform shear on every
    route; below NU_MIN the complex-step derivatives, step 1e-30, and T0 lose
    their digits); else InputError naming the range. Arrays are checked at their
    extremes; complex input (the complex step) by its real part."""
    x = np.real(np.asarray(nu))
    if x.dtype.kind not in "fiu" or x.dtype == bool:
        raise InputError(f"{name} = {nu!r} is not a number")
    if x.size:
        lim = float(model.nu_limit)
        lo, hi = float(np.min(x)), float(np.max(x))
        for v in (lo, hi) if np.all(np.isfinite(x)) else (float("nan"),):
            check_range(name, v, NU_MIN, lim, lo_open=False, where=f"of model {model.name}")
    return nu


def _check_gap(H: Any) -> Any:
    x = np.asarray(H)
    if x.dtype.kind not in "fiu" or x.dtype == bool:
        raise InputError(f"H = {H!r} is not a number")
    if x.size:
        for v in (float(np.min(x)), float(np.max(x))) if np.all(np.isfinite(x)) else (float("nan"),):
            check_range("H", v, 0.0, np.inf, where="(the gap in particle diameters)")
    return H


def _check_mode_number(n: Any) -> int:
    if isinstance(n, bool) or not isinstance(n, int | np.integer) and not (isinstance(n, float) and n.is_integer()):
        raise InputError(f"n = {n!r} is not an integer mode number n >= 1")
    if int(n) < 1:
        raise InputError(f"n = {n} is outside the allowed range n >= 1")
    return int(n)


@dataclass(frozen=True)
class UniformState:
    """Uniform shear of ``model`` at density ``nu``, gap ``H``, restitution ``e``.

    Construction validates every parameter (InputError names the bad one).
    """

    model: Model
    nu: float
    H: float
    e: float = 0.9

    def __post_init__(self) -> None:
        object.__setattr__(self, "model", get_model(self.model))
        object.__setattr__(self, "nu", self.model.check_nu(self.nu))
        H = check_range(
            "H", self.H, H_MIN, H_MAX, lo_open=False, hi_open=False, where="(the gap in particle diameters)"
        )
        object.__setattr__(self, "H", H)
        object.__setattr__(self, "e", _check_e(self.e))

    @property
    def T0(self) -> float:
        """Base temperature f2/(f5 H²) (:func:`fem_band.physics.transport.uniform_temperature`)."""
        return float(uniform_temperature(self.model, self.nu, self.H, self.e))

    def coefficients(self) -> tuple[np.ndarray, np.ndarray]:
        """(f, f') at the base density: arrays of the five functions and their ν-derivatives."""
        return coefficients_and_derivatives(self.model, self.nu, self.e)


def beta_d(model: Model | str, nu: Any, e: float = 0.9) -> Any:
    """Dynamic friction β_d = sqrt(f2 f5)/f1 of uniform shear (independent of H)."""
    model = get_model(model)
    check_density(model, nu), _check_e(e)
    return _beta_d(model, nu, e)


def _beta_d(model: Model, nu: Any, e: float) -> Any:
    f1, f2, _, _, f5 = model.coefficients(nu, e, NUMPY)
    return np.sqrt(f2 * f5) / f1


def dbeta_d(model: Model | str, nu: Any, e: float = 0.9) -> np.ndarray:
    """dβ_d/dν, exact to rounding (complex step through the constitutive functions)."""
    model = get_model(model)
    check_density(model, nu), _check_e(e)
    return _dbeta_d(model, nu, e)


def _dbeta_d(model: Model, nu: Any, e: float) -> np.ndarray:
    nu = np.asarray(nu, dtype=float)
    z = nu + 1j * 1e-30
    return np.imag(_beta_d(model, z, e)) / 1e-30


def psi(model: Model | str, nu: Any, e: float = 0.9) -> tuple[np.ndarray, np.ndarray]:
    """(Ψ1, Ψ2) of the neutral curve (5.1): Ψ1 = f4/f5,
    Ψ2 = (f5'/f5 + f2'/f2) f1/f1' − 2."""
    model = get_model(model)
    check_density(model, nu), _check_e(e)
    f, df = coefficients_and_derivatives(model, nu, e)
    psi1 = f[3] / f[4]
    psi2 = (df[4] / f[4] + df[1] / f[1]) * f[0] / df[0] - 2.0
    # Rounding level of Ψ2 (it is a difference of O(1) terms): below it, Ψ2 is 0.
    noise = 64 * np.finfo(float).eps * ((np.abs(df[4] / f[4]) + np.abs(df[1] / f[1])) * np.abs(f[0] / df[0]) + 2.0)
    psi2 = np.where(np.abs(psi2) <= noise, 0.0, psi2)
    return psi1, psi2


def neutral_gap(model: Model | str, nu: Any, e: float = 0.9, n: int = 1) -> np.ndarray:
    """Closed-form gap H_n(ν) = nπ sqrt(Ψ1/Ψ2) at which the stationary mode n is
    neutral; NaN where Ψ2 <= 0 (that mode is stable at every gap)."""
    n = _check_mode_number(n)
    psi1, psi2 = psi(model, nu, e)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = np.where(psi2 > 0, n * np.pi * np.sqrt(np.abs(psi1 / psi2)), np.nan)
    return h


def thermal_mode_rate(model: Model | str, nu: Any, e: float = 0.9) -> np.ndarray:
    """ω of the n = 0 temperature mode (ν' = u' = v' = 0, T' = const):
    ω = (μ_T − D_T)/ν = −sqrt(f2 f5)/ν, independent of H (the linear
    coefficient ``src_theta`` of :mod:`fem_band.physics.transport` over ν). A genuine damped
    mode; its partner in the n = 0 block is the neutral mass mode."""
    model = get_model(model)
    check_density(model, nu), _check_e(e)
    L = linear_coefficients(model, nu, e)
    return L.src_theta / L.nu0


def accumulation_rate(model: Model | str, nu: Any, e: float = 0.9) -> np.ndarray:
    """Accumulation point ω∞ = −ν p_ν/(ζ + μ) = −ν f1' sqrt(f2/f5)/(f2 + f3) of
    the uniform-shear spectrum (independent of H).

    The mass equation has no diffusion: as k → ∞ one root of every mode n
    tends to ω∞ (density relaxed by the pressure-driven flow that viscosity
    resists), so eigenvalues accumulate there. When ω∞ lies above the
    eigenvalues of low n (small gaps), the leading part of the spectrum is this
    accumulation point, not a resolvable eigenfunction.
    """
    model = get_model(model)
    check_density(model, nu), _check_e(e)
    L = linear_coefficients(model, nu, e)
    return -L.nu0 * L.p_nu / L.visc


def critical_densities(
    model: Model | str, e: float = 0.9, *, samples: int = 4000, rtol_zero: float = 1e-9
) -> list[float]:
    """Every ν at which dβ_d/dν changes sign, ascending (docs/physics.md §4's ν_cr).

    The open interval (0, nu_limit) is sampled on a grid graded towards both
    ends; each sign change is refined by Brent's method to full precision.
    Values with |dβ_d/dν| below ``rtol_zero`` times its scale count as zero, so a
    model with dβ_d/dν ≡ 0 (model E) reports no spurious crossings.
    """
    model = get_model(model)
    e = _check_e(e)
    if isinstance(samples, bool) or not isinstance(samples, int | np.integer) or not 3 <= samples <= 10**7:
        raise InputError(f"samples = {samples!r} is outside the allowed range [3, 1e7] (an integer)")
    lim = model.nu_limit
    s = np.linspace(0.0, 1.0, samples)
    # graded towards 0 and the limit: tanh-like map
    x = 0.5 * (1.0 - np.cos(np.pi * s))
    nu = 1e-6 + x * (lim * (1.0 - 1e-7) - 1e-6)
    f, df = coefficients_and_derivatives(model, nu, e)
    # d ln β_d/dν = f2'/(2 f2) + f5'/(2 f5) − f1'/f1 has the sign of dβ_d/dν; its
    # terms set the rounding scale below which the sum counts as zero.
    terms = np.array([0.5 * df[1] / f[1], 0.5 * df[4] / f[4], -df[0] / f[0]])
    d = terms.sum(axis=0)
    scale = np.abs(terms).sum(axis=0)
    sgn = np.where(np.abs(d) <= rtol_zero * scale, 0, np.sign(d))
    roots: list[float] = []
    last_i, last_s = None, 0
    for i, si in enumerate(sgn):
        if si == 0 or not np.isfinite(d[i]):
            continue
        if last_i is not None and si != last_s:
            a, b = nu[last_i], nu[i]
            r = brentq(lambda q: float(_dbeta_d(model, q, e)), a, b, xtol=1e-14, rtol=1e-15)
            roots.append(float(r))
        last_i, last_s = i, si
    return roots


__all__ = [
    "H_MAX",
    "H_MIN",
    "UniformState",
    "check_density",
    "accumulation_rate",
    "beta_d",
    "thermal_mode_rate",
    "critical_densities",
    "dbeta_d",
    "neutral_gap",
    "psi",
]

"""The Loose–Hess criterion (docs/physics.md §4; the paper's §5.3, (5.10)–(5.16)).

Loose & Hess's condition for a shear-banding instability of a fluid whose
stresses of uniform shear are p_yx(ν, γ) and p_yy(ν, γ) (γ the shear rate) is
the general form

    (∂p_yx/∂γ)(∂p_yy/∂ν) ≤ (∂p_yx/∂ν)(∂p_yy/∂γ).                       (5.10)

Here it is evaluated from a model's own stresses of uniform shear: the local
energy balance μγ² = D gives T = (f2/f5) γ², so (gap H = 1; H only scales both
stresses by 1/H²)

    p_yy = f1 f2/f5 γ² = p⁰_yy(ν) γ²,   p_yx = μγ = f2^{3/2} f5^{-1/2} γ² = p⁰_yx(ν) γ²,

Bagnold scaling. Then ∂p/∂γ = 2p/γ and (5.10) reduces to d(p⁰_yx/p⁰_yy)/dν ≥ 0,
i.e. dβ_d/dν ≥ 0: the dynamic-friction criterion (5.2). For a shear-thinning or
-thickening fluid with p_yx = p⁰_yx(ν) γ^{n+1} and p_yy = p⁰_yy(ν) γ^{2n} (n = 1
is Bagnold) the same general form becomes

    p⁰_yx dp⁰_yy/dν ≤ (2n/(n+1)) p⁰_yy dp⁰_yx/dν,                       (5.16)

which, with the model's p⁰(ν), gives ν_cr(n). Every derivative is a complex step
(exact to rounding); the sign changes are refined by Brent's method.

Functions return the criterion divided by the positive p_yx p_yy/γ (a sum of two
terms of O(1)), so one scale-free zero test serves every model: a value below
``rtol_zero`` times the sum of the terms' moduli counts as zero (model E, whose
β_d is constant, then has no critical density, as in
:func:`fem_band.physics.uniform.critical_densities`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import brentq

from fem_band.core.errors import check_range
from fem_band.physics.models import NUMPY, Model, _check_e, get_model

_H = 1e-30  #: complex step
#: A stress law: (ν, γ) -> (p_yx, p_yy), complex-analytic in both.
StressLaw = Callable[[Any, Any], tuple[Any, Any]]


def bagnold_coefficients(model: Model, nu: Any, e: float) -> tuple[Any, Any]:
    """(p⁰_yx, p⁰_yy) = (f2^{3/2} f5^{-1/2}, f1 f2/f5): the stresses of uniform shear at γ = 1."""
    f1, f2, f5 = model.f1(nu, e, NUMPY), model.f2(nu, e, NUMPY), model.f5(nu, e, NUMPY)
    return f2 * np.sqrt(f2 / f5), f1 * f2 / f5


def model_stresses(model: Model, e: float) -> StressLaw:
    """The model's stresses of uniform shear as functions of (ν, γ): T = (f2/f5) γ²
    from μγ² = D, p_yy = f1 T, p_yx = f2 √T γ (gap H = 1)."""

    def law(nu: Any, gamma: Any) -> tuple[Any, Any]:
        f1, f2, f5 = model.f1(nu, e, NUMPY), model.f2(nu, e, NUMPY), model.f5(nu, e, NUMPY)
        T = f2 / f5 * gamma**2
        return f2 * np.sqrt(T) * gamma, f1 * T

    return law


def power_law_stresses(model: Model, e: float, n: float) -> StressLaw:
    """p_yx = p⁰_yx(ν) γ^{n+1}, p_yy = p⁰_yy(ν) γ^{2n} with the model's p⁰ (n = 1: Bagnold)."""
    n = check_index(n)

    def law(nu: Any, gamma: Any) -> tuple[Any, Any]:
        pyx, pyy = bagnold_coefficients(model, nu, e)
        return pyx * gamma ** (n + 1.0), pyy * gamma ** (2.0 * n)

    return law


def check_index(n: Any) -> float:
    """The rate index n > 0 (n < 1 shear-thinning, n > 1 shear-thickening)."""
    return check_range("n", n, 0.0, 100.0)


def _log_derivatives(law: StressLaw, nu: np.ndarray, gamma: float) -> tuple[np.ndarray, ...]:
    """∂ ln p/∂ν and ∂ ln p/∂ ln γ of p_yx and p_yy (complex steps in ν and in γ)."""
    z = nu + 1j * _H
    yx_n, yy_n = (np.asarray(v, dtype=complex) for v in law(z, gamma))
    yx_g, yy_g = (np.asarray(v, dtype=complex) for v in law(nu.astype(complex), gamma + 1j * _H))
    dyx_dnu = np.imag(yx_n) / (_H * np.real(yx_n))
    dyy_dnu = np.imag(yy_n) / (_H * np.real(yy_n))
    dyx_dlg = gamma * np.imag(yx_g) / (_H * np.real(yx_g))
    dyy_dlg = gamma * np.imag(yy_g) / (_H * np.real(yy_g))
    return dyx_dnu, dyy_dnu, dyx_dlg, dyy_dlg


def general_terms(law: StressLaw, nu: Any, gamma: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """The two terms of (5.10) divided by p_yx p_yy/γ:
    ((∂p_yx/∂ν)(∂p_yy/∂γ), −(∂p_yx/∂γ)(∂p_yy/∂ν)) · γ/(p_yx p_yy). Unstable where their sum ≥ 0."""
    nu = np.asarray(nu, dtype=float)
    dyx_dnu, dyy_dnu, dyx_dlg, dyy_dlg = _log_derivatives(law, nu, float(gamma))
    return dyx_dnu * dyy_dlg, -dyx_dlg * dyy_dnu


def general_form(law: StressLaw, nu: Any, gamma: float = 1.0) -> np.ndarray:
    """(∂p_yx/∂ν)(∂p_yy/∂γ) − (∂p_yx/∂γ)(∂p_yy/∂ν), divided by p_yx p_yy/γ (> 0: unstable)."""
    a, b = general_terms(law, nu, gamma)
    return a + b


def bagnold_terms(model: Model, nu: Any, e: float) -> tuple[np.ndarray, np.ndarray]:
    """d ln(p⁰_yx/p⁰_yy)/dν as its two terms ((ln p⁰_yx)', −(ln p⁰_yy)'): the Bagnold
    reduction d(p⁰_yx/p⁰_yy)/dν ≥ 0 divided by the positive p⁰_yx/p⁰_yy."""
    nu = np.asarray(nu, dtype=float)
    pyx, pyy = bagnold_coefficients(model, nu + 1j * _H, e)
    return np.imag(pyx) / (_H * np.real(pyx)), -np.imag(pyy) / (_H * np.real(pyy))


def index_terms(model: Model, nu: Any, e: float, n: float) -> tuple[np.ndarray, np.ndarray]:
    """(5.16) divided by p⁰_yx p⁰_yy: ((2n/(n+1)) (ln p⁰_yx)', −(ln p⁰_yy)'), unstable where the sum ≥ 0."""
    n = check_index(n)
    a, b = bagnold_terms(model, nu, e)
    return 2.0 * n / (n + 1.0) * a, b


def sign_changes(
    terms: Callable[[np.ndarray], tuple[np.ndarray, ...]],
    lim: float,
    *,
    samples: int = 4000,
    rtol_zero: float = 1e-9,
) -> list[float]:
    """Every ν in (0, lim) where the sum of ``terms(ν)`` changes sign, ascending.

    The interval is sampled on a grid graded towards both ends (as
    :func:`fem_band.physics.uniform.critical_densities`); each sign change is
    refined by Brent's method to ~1e-14. Sums below ``rtol_zero`` times the sum of
    the terms' moduli count as zero."""
    s = np.linspace(0.0, 1.0, samples)
    x = 0.5 * (1.0 - np.cos(np.pi * s))
    nu = 1e-6 + x * (lim * (1.0 - 1e-7) - 1e-6)
    t = np.array(terms(nu))
    d, scale = t.sum(axis=0), np.abs(t).sum(axis=0)
    sgn = np.where(np.abs(d) <= rtol_zero * scale, 0, np.sign(d))

    def f(q: float) -> float:
        return float(np.sum(terms(np.array([q])), axis=0)[0])

    roots: list[float] = []
    last_i, last_s = None, 0.0
    for i, si in enumerate(sgn):
        if si == 0 or not np.isfinite(d[i]):
            continue
        if last_i is not None and si != last_s:
            roots.append(float(brentq(f, nu[last_i], nu[i], xtol=1e-14, rtol=1e-15)))
        last_i, last_s = i, si
    return roots


@dataclass(frozen=True)
class LooseHess:
    """The Loose–Hess critical densities of one model at restitution ``e`` and index ``n``.

    ``nu_cr``: sign changes of the general form (5.10) from the stresses
    p_yx = p⁰_yx γ^{n+1}, p_yy = p⁰_yy γ^{2n} (for n = 1 the model's own stresses
    of uniform shear, :func:`model_stresses`); ``nu_cr_index_form``: of (5.16);
    ``nu_cr_bagnold``: of d(p⁰_yx/p⁰_yy)/dν (n = 1 only, else empty);
    ``unstable``: the ν intervals where the criterion holds.
    """

    model: str
    e: float
    n: float
    nu_limit: float
    nu_cr: tuple[float, ...]
    nu_cr_index_form: tuple[float, ...]
    nu_cr_bagnold: tuple[float, ...]
    unstable: tuple[tuple[float, float], ...]


def loose_hess(model: Model | str, e: float = 0.9, n: float = 1.0) -> LooseHess:
    """Every critical density of the Loose–Hess criterion of ``model`` (see :class:`LooseHess`)."""
    m = get_model(model)
    e = _check_e(e)
    n = check_index(n)
    lim = m.nu_limit
    law = model_stresses(m, e) if n == 1.0 else power_law_stresses(m, e, n)
    roots = sign_changes(lambda q: general_terms(law, q), lim)
    index_roots = sign_changes(lambda q: index_terms(m, q, e, n), lim)
    bag = sign_changes(lambda q: bagnold_terms(m, q, e), lim) if n == 1.0 else []
    edges = [0.0, *roots, lim]
    mids = np.array([0.5 * (a + b) for a, b in zip(edges[:-1], edges[1:])])
    t = np.array(general_terms(law, mids))
    d, scale = t.sum(axis=0), np.abs(t).sum(axis=0)
    unstable = tuple((float(edges[i]), float(edges[i + 1])) for i in range(len(mids)) if d[i] > 1e-9 * scale[i])
    return LooseHess(m.name, e, n, lim, tuple(roots), tuple(index_roots), tuple(bag), unstable)


def nu_cr_of_index(model: Model | str, n: Any, e: float = 0.9) -> list[list[float]]:
    """ν_cr(n) of (5.16) for each index in ``n`` (a list of critical densities per n)."""
    m = get_model(model)
    e = _check_e(e)
    return [_index_roots(m, e, float(k)) for k in np.atleast_1d(np.asarray(n, dtype=float))]


def _index_roots(m: Model, e: float, n: float) -> list[float]:
    return sign_changes(lambda q: index_terms(m, q, e, n), m.nu_limit)


__all__ = [
    "LooseHess",
    "StressLaw",
    "bagnold_coefficients",
    "bagnold_terms",
    "check_index",
    "general_form",
    "general_terms",
    "index_terms",
    "loose_hess",
    "model_stresses",
    "nu_cr_of_index",
    "power_law_stresses",
    "sign_changes",
]

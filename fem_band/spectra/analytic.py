"""Route 1: the analytical dispersion relation of the uniform state (docs/physics.md §5).

Linearising docs/physics.md §1 about u = y, v = 0, ν = ν̄, T = T0 with perturbations
ν̂, T̂ ∝ cos k_n(y+1/2) and û, v̂ ∝ sin k_n(y+1/2), k_n = nπ, gives, with
amplitudes X = (Φ, U, V, Θ),

    ω Φ          = −ν0 k V
    ν0 ω U + ν0 V = −μ0 k² U − μ_ν k Φ − μ_T k Θ
    ν0 ω V       =  k (p_ν Φ + p_T Θ) − (ζ0 + μ0) k² V
    ν0 ω Θ       = −κ0 k² Θ + (μ_ν − D_ν) Φ + (μ_T − D_T) Θ + 2 μ0 k U − p0 k V

(μ_ν = ∂μ/∂ν etc. at the base state; the base shear rate is 1). This is
M X = ω B X with B = diag(1, ν0, ν0, ν0); A_n = B⁻¹M is the 4×4 matrix of
(3.5)–(3.8) and det(A_n − ω) = 0 the quartic. The coefficients and their ν-
and T-derivatives come from :mod:`fem_band.physics.transport` (exact complex
steps, not finite differences).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fem_band.core.errors import InputError, check_range
from fem_band.physics.models import Model, _check_e, get_model
from fem_band.physics.transport import uniform_coefficients
from fem_band.physics.uniform import UniformState, accumulation_rate, thermal_mode_rate
from fem_band.spectra import quartic
from fem_band.spectra.result import Mode, Spectrum, kind_of, sort_modes


def base_coefficients(model: Model, nu: Any, H: Any, e: float) -> dict[str, np.ndarray]:
    """Transport coefficients of the uniform state and their ν- and T-derivatives
    (arrays broadcast over ν and H): :func:`fem_band.physics.transport.uniform_coefficients`
    as a dict (also the Dedalus peer's input)."""
    return uniform_coefficients(model, nu, H, e).as_dict()


def dispersion_matrices(model: Model | str, nu: Any, H: Any, e: float, k: Any) -> np.ndarray:
    """A_n = B⁻¹M for wavenumbers k (arrays broadcast together): shape (..., 4, 4),
    unknowns ordered (Φ, U, V, Θ)."""
    model = get_model(model)
    nu, H, k = np.broadcast_arrays(np.asarray(nu, float), np.asarray(H, float), np.asarray(k, float))
    c = base_coefficients(model, nu, H, e)
    n0 = c["nu"]
    A = np.zeros(nu.shape + (4, 4))
    A[..., 0, 2] = -n0 * k
    A[..., 1, 0] = -c["mu_nu"] * k / n0
    A[..., 1, 1] = -c["mu"] * k**2 / n0
    A[..., 1, 2] = -1.0
    A[..., 1, 3] = -c["mu_T"] * k / n0
    A[..., 2, 0] = k * c["p_nu"] / n0
    A[..., 2, 2] = -(c["zeta"] + c["mu"]) * k**2 / n0
    A[..., 2, 3] = k * c["p_T"] / n0
    A[..., 3, 0] = (c["mu_nu"] - c["D_nu"]) / n0
    A[..., 3, 1] = 2.0 * c["mu"] * k / n0
    A[..., 3, 2] = -c["p"] * k / n0
    A[..., 3, 3] = (-c["kappa"] * k**2 + c["mu_T"] - c["D_T"]) / n0
    return A


def quartic_coefficients(A: np.ndarray) -> np.ndarray:
    """Coefficients (1, a3, a2, a1, a0) of det(ω − A) = ω⁴ + a3ω³ + a2ω² + a1ω + a0
    for stacked 4×4 matrices (Faddeev–LeVerrier), shape (..., 5)."""
    eye = np.eye(4)
    coeffs = [np.ones(A.shape[:-2])]
    Mk = np.zeros_like(A)
    c = np.ones(A.shape[:-2])
    for kk in range(1, 5):
        Mk = A @ Mk + c[..., None, None] * eye
        c = -np.trace(A @ Mk, axis1=-2, axis2=-1) / kk
        coeffs.append(c)
    return np.stack(coeffs, axis=-1)


def mode_eigenvalues(model: Model | str, nu: Any, H: Any, e: float, n: Any) -> np.ndarray:
    """The four eigenvalues of mode n (k = nπ), shape (..., 4), sorted by decreasing
    real part. Roots of the quartic written in K = k/H with (ν, e)-only
    coefficients (:mod:`fem_band.spectra.quartic`), polished by Newton: relative accuracy
    ~eps·cond at any H, where eigvals of the unscaled A_n loses the small
    stationary root like H² (absolute error eps·‖A_n‖)."""
    return quartic.mode_eigenvalues(model, nu, H, e, n)


def spectrum(state: UniformState, nev: int = 6, *, nmax: int | None = None) -> Spectrum:
    """The ``nev`` leading eigenvalues of the uniform state over all modes.

    Modes n = 1, 2, ... are added until the highest ones lie below the nev-th
    eigenvalue (real parts fall like −k² for large n, except the density root,
    which tends to the accumulation point ω∞). The n = 0 block holds the
    temperature mode ω = −sqrt(f2 f5)/ν (listed) and the neutral mass mode
    (never listed). When ω∞ lies above the nev-th eigenvalue, only the
    eigenvalues above ω∞ (plus a margin) are listed and ``accumulation`` = ω∞.
    """
    if nev < 1:
        raise InputError(f"nev = {nev} is outside the allowed range nev >= 1")
    w_inf = float(accumulation_rate(state.model, state.nu, state.e))
    w_T = complex(float(thermal_mode_rate(state.model, state.nu, state.e)))
    n_hi = nmax or max(2 * nev, 8)
    while True:
        ns = np.arange(1, n_hi + 1)
        w = mode_eigenvalues(state.model, state.nu, state.H, state.e, ns)  # (n_hi, 4)
        flat = np.concatenate([[w_T], w.ravel()])
        labels = np.concatenate([[0], np.repeat(ns, 4)])
        order = np.lexsort((-flat.imag, -flat.real))
        cut = flat[order[min(nev, flat.size) - 1]].real
        tail = w[-max(2, n_hi // 4) :]
        # complete when the top block sits below the nev-th value, or when the
        # only roots above it are those converging to the accumulation point
        if nmax is not None or tail.real.max() < max(cut, w_inf + 1e-6 * abs(w_inf)) or n_hi > 4096:
            break
        n_hi *= 2
    acc = None
    if w_inf >= cut:
        # list only eigenvalues clearly above the accumulation point
        keep = flat.real > w_inf + 1e-6 * abs(w_inf)
        order = [i for i in order if keep[i]]
        acc = w_inf
    modes = [Mode(complex(flat[i]), int(labels[i]), kind_of(complex(flat[i]))) for i in order[:nev]]
    return Spectrum("analytic", sort_modes(modes), nev, info={"nmax": int(n_hi)}, accumulation=acc)


def least_stable_grid(
    model: Model | str,
    nu: Any,
    H: Any,
    e: float,
    nmax: int = 40,
    *,
    accumulation: bool = True,
    modes: bool = False,
    newton: int = 1,
) -> Any:
    """Least-stable point of the spectrum on a grid (``nu`` and ``H`` broadcast):
    the eigenvalue of largest real part over n = 1..nmax and the 4 branches, the
    n = 0 temperature mode, and (``accumulation``) the accumulation point ω∞
    (returned as ω∞ + 0j where it is the supremum, i.e. at small gaps).
    Vectorised; (point, n) pairs whose quartic is Hurwitz-stable with respect to
    the best so far are never rooted (exact pruning,
    :func:`fem_band.spectra.quartic.least_stable_grid`). ``newton``: Newton steps on each
    root (1 is ~eps relative away from near-double roots; a reference takes 3).
    ``modes``: also return the mode number (0: temperature mode, −1: ω∞)."""
    model = get_model(model)
    _check_e(e)
    nu, H = np.broadcast_arrays(np.asarray(nu, float), np.asarray(H, float))
    if nu.size:  # the grid's extremes, so that a bad grid is the CLI's one-line error
        lim = float(model.nu_limit)
        check_range("nu", float(np.min(nu)), 0.0, lim, where=f"(model {model.name}: 0 < nu < {lim:g})")
        check_range("nu", float(np.max(nu)), 0.0, lim, where=f"(model {model.name}: 0 < nu < {lim:g})")
        check_range("H", float(np.min(H)), 0.0, np.inf, where="(the gap in particle diameters)")
    best, n = quartic.least_stable_grid(model, nu, H, e, nmax, newton=newton, return_modes=True)
    extra = [(thermal_mode_rate(model, nu, e), 0)]
    if accumulation:
        extra.append((accumulation_rate(model, nu, e), -1))
    for w, label in extra:
        top = w > best.real
        best = np.where(top, w + 0j, best)
        n = np.where(top, label, n)
    return (best, n) if modes else best


__all__ = [
    "base_coefficients",
    "dispersion_matrices",
    "least_stable_grid",
    "mode_eigenvalues",
    "quartic_coefficients",
    "spectrum",
]

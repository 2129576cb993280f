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
(3.5)–(3.8) and det(A_n − ω) = 0 the quartic. The ν-derivatives of the
constitutive functions are exact (complex step), not finite differences.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fem_band.core.errors import ConvergenceError, InputError, check_range
from fem_band.physics.models import Model, _check_e, coefficients_and_derivatives, get_model
from fem_band.physics.uniform import UniformState, accumulation_rate, thermal_mode_rate
from fem_band.spectra import quartic
from fem_band.spectra.result import Mode, Spectrum, kind_of, sort_modes


def base_coefficients(model: Model, nu: Any, H: Any, e: float) -> dict[str, np.ndarray]:
    """Transport coefficients of the uniform state and their ν- and T-derivatives
    (arrays broadcast over ν and H)."""
    f, df = coefficients_and_derivatives(model, nu, e)
    H = np.asarray(H, dtype=float)
    T0 = f[1] / (f[4] * H**2)
    sT = np.sqrt(T0)
    c = {
        "nu": np.asarray(nu, dtype=float) + 0.0 * H,
        "T0": T0,
        "p": f[0] * T0,
        "p_nu": df[0] * T0,
        "p_T": f[0] + 0.0 * H,
        "mu": f[1] * sT / H,
        "mu_nu": df[1] * sT / H,
        "mu_T": f[1] / (2.0 * sT * H),
        "zeta": f[2] * sT / H,
        "kappa": f[3] * sT / H,
        "D_nu": H * df[4] * T0**1.5,
        "D_T": 1.5 * H * f[4] * sT,
    }
    return c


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


#: Most modes n the analytical route enumerates for one state (memory ~130 B per mode).
N_MODES_MAX = 2**18


def spectrum(state: UniformState, nev: int = 6, *, nmax: int | None = None) -> Spectrum:
    """The ``nev`` leading eigenvalues of the uniform state over all modes.

    The eigenvalues of mode n depend on H and n only through K = nπ/H, so the
    leading ones sit at a K fixed by (model, ν, e) and their mode numbers grow
    like H. Modes n = 1 … n_hi are enumerated, n_hi doubling from
    max(2 nev, 8) until the top quarter of the window lies below the nev-th
    eigenvalue found (real parts fall like −K² at large K, except the density
    root, which tends to the accumulation point ω∞). If that needs more than
    :data:`N_MODES_MAX` modes (model A, ν = 0.5: H ≳ 5e6), the result carries a warning and is
    not complete: the leading eigenvalues may lie beyond the window. The n = 0
    block holds the temperature mode ω = −sqrt(f2 f5)/ν (listed) and the
    neutral mass mode (never listed). When ω∞ lies above the nev-th
    eigenvalue, only the eigenvalues above ω∞ (plus a margin) are listed and
    ``accumulation`` = ω∞. ``nmax`` fixes the window n <= nmax instead.
    """
    if isinstance(nev, bool) or not isinstance(nev, int | np.integer) or not 1 <= nev <= 10**4:
        raise InputError(f"nev = {nev!r} is outside the allowed range [1, 10000] (an integer)")
    if nmax is not None and (
        isinstance(nmax, bool) or not isinstance(nmax, int | np.integer) or not 1 <= nmax <= N_MODES_MAX
    ):
        raise InputError(f"nmax = {nmax!r} is outside the allowed range [1, {N_MODES_MAX}] (an integer)")
    nev = int(nev)
    w_inf = float(accumulation_rate(state.model, state.nu, state.e))
    w_T = complex(float(thermal_mode_rate(state.model, state.nu, state.e)))
    n_hi = int(nmax or max(2 * nev, 8))
    warnings_: list[str] = []
    while True:
        ns = np.arange(1, n_hi + 1)
        w = mode_eigenvalues(state.model, state.nu, state.H, state.e, ns)  # (n_hi, 4)
        flat = np.concatenate([[w_T], w.ravel()])
        if not np.all(np.isfinite(flat)):
            raise ConvergenceError(
                f"analytic: the dispersion relation has non-finite roots at nu = {state.nu:g}, H = {state.H:g}"
            )
        labels = np.concatenate([[0], np.repeat(ns, 4)])
        order = np.lexsort((-flat.imag, -flat.real))
        cut = flat[order[min(nev, flat.size) - 1]].real
        tail = w[-max(2, n_hi // 4) :]
        # complete when the top block sits below the nev-th value, or when the
        # only roots above it are those converging to the accumulation point
        if nmax is not None or tail.real.max() < max(cut, w_inf + 1e-6 * abs(w_inf)):
            break
        if 2 * n_hi > N_MODES_MAX:
            warnings_.append(
                f"incomplete: the modes n <= {n_hi} (k/H <= {np.pi * n_hi / state.H:.3g}) do not reach "
                f"where the leading eigenvalues lie at H = {state.H:g}; the analytical route enumerates "
                f"at most {N_MODES_MAX} modes"
            )
            break
        n_hi *= 2
    acc = None
    if w_inf >= cut:
        # list only eigenvalues clearly above the accumulation point
        keep = flat.real > w_inf + 1e-6 * abs(w_inf)
        order = np.array([i for i in order if keep[i]], dtype=int)
        acc = w_inf
    modes = [Mode(complex(flat[i]), int(labels[i]), kind_of(complex(flat[i]))) for i in order[:nev]]
    return Spectrum("analytic", sort_modes(modes), nev, info={"nmax": int(n_hi)}, accumulation=acc, warnings=warnings_)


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

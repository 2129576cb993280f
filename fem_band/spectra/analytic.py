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

from fem_band.core.errors import ConvergenceError, InputError, check_range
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


#: Mode numbers up to this are enumerated one by one (every state with H ≲ 1e5).
N_DENSE = 2**13
#: Most modes enumerated one by one beyond N_DENSE, in the windows where the
#: leading eigenvalues can lie (memory ~130 B per mode).
N_MODES_MAX = 2**18
#: Samples per level of the K-windowed search (log-spaced, then zoomed).
WINDOW_SAMPLES = 2048
#: Most zoom levels of the windowed search. A level keeps the samples at or above
#: the nev-th value, so the windows shrink by about WINDOW_SAMPLES/nev per level:
#: ~300x for nev = 6, only ~2x for nev ~ 1000, which at H = 1e12 needs ~15 levels
#: (8 had left such inputs "incomplete").
ZOOM_LEVELS = 64
#: Most samples of one zoom level over all its windows (memory ~2 kB per sample in the
#: transport laws): with many windows (nev ~ 1000) each gets fewer than WINDOW_SAMPLES.
ZOOM_SAMPLES_MAX = 2**19
#: Largest K = nπ/H searched: every root but the density one has fallen like −K² long before.
K_MAX = 1e8


def _roots(state: UniformState, ns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """All four roots of modes ``ns`` (flat, with their mode numbers), finite or ConvergenceError."""
    w = mode_eigenvalues(state.model, state.nu, state.H, state.e, ns.astype(float))
    if not np.all(np.isfinite(w)):
        raise ConvergenceError(
            f"analytic: the dispersion relation has non-finite roots at nu = {state.nu:g}, H = {state.H:g}"
        )
    return w.ravel(), np.repeat(ns, 4)


def _nth(values: np.ndarray, nev: int) -> float:
    """The nev-th largest real part (the smallest if there are fewer)."""
    r = np.sort(values.real)[::-1]
    return float(r[min(nev, r.size) - 1])


def _hot_intervals(ns: np.ndarray, top: np.ndarray, thr: float) -> list[tuple[int, int]]:
    """Integer intervals [a, b] of mode numbers that contain every sample at or above
    ``thr``, each widened to the neighbouring samples (the crossing lies between them)."""
    hot = np.nonzero(top >= thr)[0]
    out: list[tuple[int, int]] = []
    for i in (int(j) for j in hot):
        a, b = int(ns[max(i - 1, 0)]), int(ns[min(i + 1, ns.size - 1)])
        if out and a <= out[-1][1] + 1:
            out[-1] = (out[-1][0], max(out[-1][1], b))
        else:
            out.append((a, b))
    return out


def _windowed(
    state: UniformState, nev: int, w_t: complex, thr_floor: float
) -> tuple[np.ndarray, np.ndarray, int, list[str]]:
    """Candidates for the nev leading eigenvalues when they lie beyond N_DENSE modes.

    The roots depend on n and H only through K = nπ/H, smoothly, so the search
    runs over K: modes 1..N_DENSE one by one; beyond, WINDOW_SAMPLES log-spaced
    mode numbers up to where the top quarter of them lies below the nev-th value
    found (at most K = K_MAX); then the intervals around samples at or above it
    are zoomed (WINDOW_SAMPLES per level, the threshold rising as it goes) until
    they hold at most N_MODES_MAX modes, which are enumerated one by one. Every
    eigenvalue above the final threshold lies in those intervals (barring a peak
    narrower than the sample spacing, 0.5 % in K at the first level)."""
    dense = np.arange(1, N_DENSE + 1)
    vals, labs = _roots(state, dense)
    vals = np.concatenate([[w_t], vals])
    labs = np.concatenate([[0], labs])
    n_far = 4 * N_DENSE
    while True:
        nc = np.unique(np.rint(np.geomspace(N_DENSE + 1, n_far, WINDOW_SAMPLES)).astype(np.int64))
        wc, _ = _roots(state, nc)
        top = wc.reshape(-1, 4).real.max(axis=1)
        thr = max(_nth(np.concatenate([vals, wc]), nev), thr_floor)
        if top[-max(2, nc.size // 4) :].max() < thr:
            break
        if np.pi * n_far / state.H > K_MAX or n_far > 2**52:
            return (
                vals,
                labs,
                n_far,
                [
                    f"incomplete: the roots do not fall below the leading ones up to k/H = "
                    f"{np.pi * n_far / state.H:.3g} (n = {n_far:.3g}) at H = {state.H:g}"
                ],
            )
        n_far *= 4
    samples, tops = nc, top
    for _level in range(ZOOM_LEVELS):
        iv = _hot_intervals(samples, tops, thr)
        count = sum(b - a + 1 for a, b in iv)
        if count <= N_MODES_MAX:
            if not iv:
                return vals, labs, n_far, []
            ns = np.unique(np.concatenate([np.arange(a, b + 1) for a, b in iv]))
            ns = ns[ns > N_DENSE]
            wv, lv = _roots(state, ns)
            return np.concatenate([vals, wv]), np.concatenate([labs, lv]), n_far, []
        per = max(2, min(WINDOW_SAMPLES, ZOOM_SAMPLES_MAX // len(iv)))
        zs = np.unique(np.concatenate([np.rint(np.linspace(a, b, per)).astype(np.int64) for a, b in iv]))
        zs = zs[zs > N_DENSE]
        wz, _ = _roots(state, zs)
        # distinct modes (none counted twice), so the threshold is a true nev-th value; it only rises
        thr = max(thr, _nth(np.concatenate([vals, wz]), nev), thr_floor)
        samples, tops = zs, wz.reshape(-1, 4).real.max(axis=1)
    return (
        vals,
        labs,
        n_far,
        [f"incomplete: the windows of the leading eigenvalues at H = {state.H:g} hold more than {N_MODES_MAX} modes"],
    )


def spectrum(state: UniformState, nev: int = 6, *, nmax: int | None = None) -> Spectrum:
    """The ``nev`` leading eigenvalues of the uniform state over all modes.

    The eigenvalues of mode n depend on H and n only through K = nπ/H, so the
    leading ones sit at a K fixed by (model, ν, e) and their mode numbers grow
    like H. Modes n = 1 … n_hi are enumerated, n_hi doubling from
    max(2 nev, 8) until the top quarter of the window lies below the nev-th
    eigenvalue found (real parts fall like −K² at large K, except the density
    root, which tends to the accumulation point ω∞). Beyond :data:`N_DENSE`
    modes the search goes on in K (:func:`_windowed`): only the modes in the
    windows where the leading eigenvalues can lie are enumerated. A result
    that cannot be made complete carries a warning (``complete`` False). The
    n = 0 block holds the temperature mode ω = −sqrt(f2 f5)/ν (listed) and the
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
    thr_floor = w_inf + 1e-6 * abs(w_inf)
    n_hi = int(nmax or max(2 * nev, 8))
    warnings_: list[str] = []
    while True:
        ns = np.arange(1, n_hi + 1)
        w, labels = _roots(state, ns)
        flat = np.concatenate([[w_T], w])
        labels = np.concatenate([[0], labels])
        cut = _nth(flat, nev)
        tail = w.reshape(-1, 4)[-max(2, n_hi // 4) :]
        # complete when the top block sits below the nev-th value, or when the
        # only roots above it are those converging to the accumulation point
        if nmax is not None or tail.real.max() < max(cut, thr_floor):
            break
        if 2 * n_hi > N_DENSE:
            flat, labels, n_hi, warnings_ = _windowed(state, nev, w_T, thr_floor)
            break
        n_hi *= 2
    order = np.lexsort((-flat.imag, -flat.real))
    cut = flat[order[min(nev, flat.size) - 1]].real
    acc = None
    if w_inf >= cut:
        # list only eigenvalues clearly above the accumulation point
        keep = flat.real > thr_floor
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

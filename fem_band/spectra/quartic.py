"""Scaled, structure-exploiting form of the analytical dispersion relation.

The computational core of route 1 (:mod:`fem_band.spectra.analytic` delegates
``mode_eigenvalues`` and ``least_stable_grid`` here): accurate at any H, and
fast on grids.

Why
---
``analytic.dispersion_matrices`` builds A_n with entries of sizes 1, 1/H,
1/H², … (T0 ~ 1/H²), and ``np.linalg.eigvals`` returns eigenvalues with
*absolute* error ~ eps·‖A_n‖ ~ 1e-16. The stationary root is ~ K² (K = k/H), so
its *relative* error grows like H²: 1.6e-5 at H = 1e4 and O(1) at H = 1e5 (model
Ad, ν = 0.1). Similarity cannot help eigvals (the root is small compared with
‖A‖ in any scaling), but the characteristic polynomial can be written exactly
as a polynomial in K whose coefficients depend on (ν, e) only.

Scaled system
-------------
In the scaled unknowns of :mod:`fem_band.physics.transport` (φ = ν', U = H u',
V = H v', θ = T'/T0, rows mass ×1, momentum ×H, energy ×1/T0, the similarity of
route 2's scaling) A_n becomes a matrix of (ν, e, K) only:

    [  0      0      −a K      0     ]
    [ −b K   −c K²   −1       −d K   ]
    [  g K    0      −h K²     m K   ]
    [  q      r K    −s K      t − w K²]

whose entries are the H-free :class:`~fem_band.physics.transport.LinearCoefficients`
over ν0 (B = diag(1, ν0, ν0, ν0)): a = ν0, b = mu_nu/ν0, c = mu/ν0,
d = mu_theta/ν0, g = p_nu/ν0, h = visc/ν0, m = p_theta/ν0, q = src_nu/ν0,
r = work_u/ν0, s = work_v/ν0, t = src_theta/ν0, w = kappa/ν0 (:func:`scaled_entries`).

Its characteristic polynomial det(ω − A) = ω⁴ + a3ω³ + a2ω² + a1ω + a0 has
(expanded symbolically, sympy):

    a3 = −t + (c + h + w) K²
    a2 = K² (ag − ct + dr − ht + ms) + K⁴ (ch + cw + hw)
    a1 = K² (−agt + amq + mr) + K⁴ (acg + agw − cht + cms + dhr) + K⁶ chw
    a0 = K⁴ (−abmr − acgt + acmq + adgr) + K⁶ acgw

Every power of K is kept apart, so the coefficients carry relative error
~eps at any H; cancellation happens only inside the (ν, e) brackets, which do
not depend on H. Roots: eigenvalues of the (balanced) companion matrix, then
Newton steps on the quartic itself, which bring each simple root to relative
accuracy ~eps·cond. The stationary root (→ −a0/a1 ~ K² as K → 0) is then
accurate to ~1e-15 relative at H = 1e5.

Least-stable grid
-----------------
Whether a quartic has a root with Re ω > b is decided exactly, without
roots, by the Routh–Hurwitz conditions of the shifted quartic p(s + b)
(a quartic is Hurwitz iff A3, A1, A0 > 0, A3A2 − A1 > 0 and
A3A2A1 − A1² − A3²A0 > 0). So the grid search computes roots for n = 1 only,
and then for the few (ν, H, n) whose quartic is *not* Hurwitz with respect to
the current best; pruning is exact (up to rounding at the boundary, where the
missed root's real part equals the best to rounding).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fem_band.physics.models import Model, _check_e, get_model
from fem_band.physics.transport import linear_coefficients


def scaled_entries(model: Model | str, nu: Any, e: float) -> dict[str, np.ndarray]:
    """The H-independent entries a..w of the scaled dispersion matrix (see module doc),
    from :func:`fem_band.physics.transport.linear_coefficients`."""
    L = linear_coefficients(get_model(model), np.asarray(nu, dtype=float), e)
    n0 = L.nu0
    return {
        "a": n0 + 0.0 * L.tau,
        "b": L.mu_nu / n0,
        "c": L.mu / n0,
        "d": L.mu_theta / n0,
        "g": L.p_nu / n0,
        "h": L.visc / n0,
        "m": L.p_theta / n0,
        "q": L.src_nu / n0,
        "r": L.work_u / n0,
        "s": L.work_v / n0,
        "t": L.src_theta / n0,
        "w": L.kappa / n0,
    }


def _bracket(*terms: np.ndarray) -> np.ndarray:
    """Sum of ``terms``, set to exactly 0 where it is below its own rounding level
    (16 eps Σ|terms|). For the dense models (Ad, …) β_d does not depend on ν and
    the K⁴ bracket of a0 vanishes identically; left at rounding level (~1e-17) it
    would outweigh the true K⁶ term for K² < 1e-16/A01 and bias the stationary root
    (3e-8 relative at H = 1e5), exactly as uniform.psi zeroes Ψ2 there."""
    total = sum(terms)
    scale = sum(np.abs(t) for t in terms)
    return np.where(np.abs(total) <= 16.0 * np.finfo(float).eps * scale, 0.0, total)


def k_polynomials(ent: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Coefficients of a0..a3 as polynomials in K² (arrays over ν):
    a3 = A30 + A31 K², a2 = K²(A20 + A21 K²), a1 = K²(A10 + A11 K² + A12 K⁴),
    a0 = K⁴(A00 + A01 K²); brackets below their rounding level are exactly 0."""
    a, b, c, d, g, h, m, q, r, s, t, w = (ent[x] for x in "abcdghmqrstw")
    return {
        "A30": -t,
        "A31": c + h + w,
        "A20": _bracket(a * g, -c * t, d * r, -h * t, m * s),
        "A21": c * h + c * w + h * w,
        "A10": _bracket(-a * g * t, a * m * q, m * r),
        "A11": _bracket(a * c * g, a * g * w, -c * h * t, c * m * s, d * h * r),
        "A12": c * h * w,
        "A00": _bracket(-a * b * m * r, -a * c * g * t, a * c * m * q, a * d * g * r),
        "A01": a * c * g * w,
    }


def quartic(P: dict[str, np.ndarray], K: Any) -> np.ndarray:
    """(a3, a2, a1, a0) of det(ω − A) at wavenumber ratio K (broadcast with P's arrays),
    stacked on the last axis."""
    K2 = np.asarray(K, dtype=float) ** 2
    a3 = P["A30"] + P["A31"] * K2
    a2 = K2 * (P["A20"] + P["A21"] * K2)
    a1 = K2 * (P["A10"] + K2 * (P["A11"] + P["A12"] * K2))
    a0 = K2 * K2 * (P["A00"] + P["A01"] * K2)
    return np.stack(np.broadcast_arrays(a3, a2, a1, a0), axis=-1)


def _horner(c: np.ndarray, z: np.ndarray, deriv: bool = True) -> tuple[np.ndarray, Any]:
    """p(z) and (if ``deriv``) p'(z) for monic quartics c = (..., 4) = (a3, a2, a1, a0)."""
    a3, a2, a1, a0 = (c[..., i, None] for i in range(4))
    p = (((z + a3) * z + a2) * z + a1) * z + a0
    if not deriv:
        return p, None
    dp = ((4.0 * z + 3.0 * a3) * z + 2.0 * a2) * z + a1
    return p, dp


def quartic_roots(c: np.ndarray, *, newton: int = 3) -> np.ndarray:
    """The four roots of monic quartics c = (..., 4) = (a3, a2, a1, a0), sorted by
    decreasing real part: balanced companion eigenvalues, then ``newton`` guarded
    Newton steps on the quartic (a step is kept only where it lowers |p|)."""
    c = np.asarray(c, dtype=float)
    shape = c.shape[:-1]
    C = np.zeros(shape + (4, 4))
    C[..., 0, :] = -c
    C[..., 1, 0] = C[..., 2, 1] = C[..., 3, 2] = 1.0
    z = np.linalg.eigvals(C).astype(complex)
    p, dp = _horner(c, z)
    for it in range(newton):
        with np.errstate(divide="ignore", invalid="ignore"):
            zn = z - p / dp
        pn, dpn = _horner(c, zn, deriv=it < newton - 1)
        ok = np.isfinite(zn) & (np.abs(pn) < np.abs(p))
        z = np.where(ok, zn, z)
        if it < newton - 1:
            p, dp = np.where(ok, pn, p), np.where(ok, dpn, dp)
    # real coefficients: restore exact conjugate symmetry and exactly real roots
    z = np.where(np.abs(z.imag) <= 1e-14 * np.abs(z), z.real + 0j, z)
    order = np.lexsort((-z.imag, -z.real), axis=-1)
    return np.take_along_axis(z, order, axis=-1)


def mode_eigenvalues(model: Model | str, nu: Any, H: Any, e: float, n: Any) -> np.ndarray:
    """Drop-in for ``analytic.mode_eigenvalues`` (shape (..., 4), decreasing real part),
    accurate to ~eps relative for every simple root at any H."""
    model = get_model(model)
    _check_e(e)
    nu, H, n = np.broadcast_arrays(np.asarray(nu, float), np.asarray(H, float), np.asarray(n, float))
    P = k_polynomials(scaled_entries(model, nu, e))
    return quartic_roots(quartic(P, np.pi * n / H))


def stationary_root_exact(model: Model | str, nu: Any, H: Any, e: float, n: Any = 1) -> np.ndarray:
    """The real root of the quartic that tends to 0 as K → 0 (the shear-banding root),
    to rounding: Newton on the quartic from −a0/a1 (its large-H series is
    :func:`fem_band.spectra.asymptotic.stationary_root_series`). Exact to ~eps relative
    where it is a simple root and the small-K ordering holds (|ω_s| well below the
    other three roots)."""
    model = get_model(model)
    nu, H, n = np.broadcast_arrays(np.asarray(nu, float), np.asarray(H, float), np.asarray(n, float))
    c = quartic(k_polynomials(scaled_entries(model, nu, e)), np.pi * n / H)
    z = (-c[..., 3] / c[..., 2])[..., None].astype(float)
    for _ in range(8):
        a3, a2, a1, a0 = (c[..., i, None] for i in range(4))
        p = (((z + a3) * z + a2) * z + a1) * z + a0
        dp = ((4.0 * z + 3.0 * a3) * z + 2.0 * a2) * z + a1
        z = z - p / dp
    return z[..., 0]


def _shifted(c: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, ...]:
    """Coefficients (A3, A2, A1, A0) of p(s + b) for quartics c (..., 4)."""
    a3, a2, a1, a0 = (c[..., i] for i in range(4))
    A3 = a3 + 4.0 * b
    A2 = a2 + b * (3.0 * a3 + 6.0 * b)
    A1 = a1 + b * (2.0 * a2 + b * (3.0 * a3 + 4.0 * b))
    A0 = a0 + b * (a1 + b * (a2 + b * (a3 + b)))
    return A3, A2, A1, A0


def has_root_right_of(c: np.ndarray, b: Any) -> np.ndarray:
    """True where the quartic c has a root with Re ω >= b (Routh–Hurwitz on p(s + b))."""
    A3, A2, A1, A0 = _shifted(c, np.asarray(b, dtype=float))
    hurwitz = (A3 > 0) & (A1 > 0) & (A0 > 0) & (A3 * A2 - A1 > 0) & (A3 * A2 * A1 - A1**2 - A3**2 * A0 > 0)
    return ~hurwitz


def least_stable_grid(
    model: Model | str,
    nu: Any,
    H: Any,
    e: float,
    nmax: int = 40,
    *,
    newton: int = 1,
    return_stats: bool = False,
    return_modes: bool = False,
) -> Any:
    """Drop-in for ``analytic.least_stable_grid``: the eigenvalue of largest real part
    over n = 1..nmax and the 4 branches, on the grid ``nu`` × ``H`` (broadcast).

    Roots are computed for n = 1 and then only for the (point, n) whose quartic
    has a root right of the current best (exact Hurwitz test), in increasing n.
    ``return_modes`` also returns the mode number n of each point's eigenvalue;
    ``return_stats`` also returns {"quartics": tested, "solved": rooted}.
    """
    model = get_model(model)
    _check_e(e)
    nu, H = np.broadcast_arrays(np.asarray(nu, float), np.asarray(H, float))
    shape = nu.shape
    nu_f, H_f = nu.ravel(), H.ravel()
    # constitutive work once per distinct density
    nu_u, inv = np.unique(nu_f, return_inverse=True)
    P = {k: v[inv] for k, v in k_polynomials(scaled_entries(model, nu_u, e)).items()}
    best = quartic_roots(quartic(P, np.pi / H_f), newton=newton)[:, 0]
    mode = np.ones(nu_f.size, dtype=int)
    solved = nu_f.size
    # increasing n: the best so far only grows, so later n are pruned harder
    for n in range(2, int(nmax) + 1):
        c = quartic(P, np.pi * n / H_f)
        idx = np.nonzero(has_root_right_of(c, best.real))[0]
        if idx.size:
            w = quartic_roots(c[idx], newton=newton)[:, 0]
            solved += idx.size
            better = w.real > best[idx].real
            best[idx[better]] = w[better]
            mode[idx[better]] = n
    out: tuple[Any, ...] = (best.reshape(shape),)
    if return_modes:
        out += (mode.reshape(shape),)
    if return_stats:
        out += ({"quartics": int(nu_f.size * nmax), "solved": int(solved)},)
    return out[0] if len(out) == 1 else out


__all__ = [
    "has_root_right_of",
    "k_polynomials",
    "least_stable_grid",
    "mode_eigenvalues",
    "quartic",
    "quartic_roots",
    "scaled_entries",
    "stationary_root_exact",
]

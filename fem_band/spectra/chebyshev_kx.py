"""Route 2 at k_x ≠ 0: dense complex Chebyshev collocation of uniform shear's
stability to perturbations X̂(y) e^{i k x + ω t} (docs/physics.md §1, §5).

The FEM's check at k_x ≠ 0, so it shares no code with it (import-linter's
independence contract): the linearised equations are written out here by
hand from docs/physics.md §1 in two dimensions, about u0 = y, v0 = 0, ν0, T0
(base shear rate 1, base gradients of ν, T zero; p' = p_ν ν' + p_T T',
μ' = μ_ν ν' + μ_T T', D' = D_ν ν' + D_T T'; k is in units of the inverse gap):

    mass        ω ν'      = −i k y ν' − i k ν0 u' − ν0 v'_y
    x-momentum  ν0 ω u'   = −i k y ν0 u' − ν0 v' − i k p' − k²(ζ0 + μ0) u'
                            + i k ζ0 v'_y + μ'_y + μ0 u'_yy
    y-momentum  ν0 ω v'   = −i k y ν0 v' + i k μ' + i k ζ0 u'_y − k² μ0 v'
                            − p'_y + (ζ0 + μ0) v'_yy
    energy      ν0 ω T'   = −i k y ν0 T' − k² κ0 T' + κ0 T'_yy − i k p0 u'
                            − p0 v'_y + μ' + 2 μ0 (u'_y + i k v') − D'

(P_xx' = p' − (ζ0+μ0) i k u' − (ζ0−μ0) v'_y, P_xy' = −μ' − μ0 (u'_y + i k v'),
P_yy' = p' − (ζ0+μ0) v'_y − (ζ0−μ0) i k u'; −(P:∇u)' = −p0 ∇·u' + μ' +
2 μ0 (u'_y + i k v')). BCs u' = v' = 0, T'_y = 0 at y = ±1/2.

Discretisation as route 2 at k = 0 (:mod:`fem_band.spectra.chebyshev`, whose
grid it uses): u', v' on the interior nodes, wall values of T' eliminated by
the Neumann rows, ν' as its N Chebyshev coefficients of degree ≤ N − 1 with the
mass equation imposed on them; the new term y ν' has degree N and its T_N
coefficient is truncated (a Galerkin projection, spectrally accurate). The
same diagonal scaling (u' = U/H, v' = V/H, T' = T0 θ; momentum rows × H,
energy × 1/T0). At k ≠ 0 mass is not conserved mode by mode (∫ν' changes
through ∂x(ν u)), so there is no neutral mass mode and no border: B =
diag(1, ν0, ν0, ν0) is nonsingular and B⁻¹A is solved as a standard dense
complex eigenproblem (LAPACK), each reported pair then polished by two steps of
inverse iteration (right and left) and the two-sided Rayleigh quotient.

Continuous spectrum. The mass equation has no diffusion: at k ≠ 0 the
accumulation point ω∞ of k = 0 becomes the segment {ω∞ − i k y : |y| ≤ 1/2}
(the density advected by the base flow); collocation puts grid-dependent,
unresolved eigenvalues along it. As at k = 0 an eigenvector whose Chebyshev
tail exceeds ``TAIL_THRESHOLD`` is not reported and the list is cut at Re ω∞.

At k = 0 this module defers to :func:`fem_band.spectra.chebyshev.spectrum`
(the bordered y-only route).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg

from fem_band.core.errors import InputError, check_range
from fem_band.physics.models import coefficients_and_derivatives
from fem_band.physics.uniform import UniformState, accumulation_rate
from fem_band.spectra import chebyshev
from fem_band.spectra.result import Mode, Spectrum, count_holes, cut_at_accumulation, kind_of, sort_modes

#: default polynomial degree (measured: the test states' six leaders converged to 1e-12 by N = 48)
DEFAULT_N = 64
#: an eigenvector whose top Chebyshev coefficients exceed this fraction of its peak is unresolved
TAIL_THRESHOLD = 1e-6
FIELDS = ("nu", "u", "v", "T")


def check_kx(kx: Any) -> float:
    """k_x (units of the inverse gap) as a finite float of any sign, else InputError."""
    return check_range("kx", kx, -np.inf, np.inf, where="(finite, in units of 1/gap)")


@dataclass(frozen=True)
class KxPencil:
    """Scaled dense operator Ã = B⁻¹A (unknowns: φ̂ coefficients, U, V, θ interior) at one k."""

    M: np.ndarray
    grid: chebyshev.Grid
    E: np.ndarray
    H: float
    T0: float
    kx: float

    def fields(self, X: np.ndarray) -> dict[str, np.ndarray]:
        """Physical nodal fields (ν', u', v', T') on all N + 1 nodes (descending y)."""
        N = self.grid.N
        m = N - 1
        X = np.asarray(X)
        U = np.zeros((N + 1,) + X.shape[1:], dtype=complex)
        V = np.zeros_like(U)
        U[1:N] = X[N : N + m]
        V[1:N] = X[N + m : N + 2 * m]
        return {
            "nu": self.grid.T[:, :N] @ X[:N],
            "u": U / self.H,
            "v": V / self.H,
            "T": self.T0 * (self.E @ X[N + 2 * m :]),
        }


def kx_pencil(state: UniformState, kx: float, N: int = DEFAULT_N) -> KxPencil:
    """The collocation operator B⁻¹A of the module docstring (scaled unknowns)."""
    N = int(check_range("N", N, chebyshev.N_MIN, chebyshev.N_MAX, lo_open=False, hi_open=False))
    k = check_kx(kx)
    g = chebyshev.grid(N)
    f, df = coefficients_and_derivatives(state.model, state.nu, state.e)
    H, n0 = state.H, state.nu
    T0 = f[1] / (f[4] * H**2)
    sT = np.sqrt(T0)
    p0, p_nu, p_T = f[0] * T0, df[0] * T0, f[0]
    mu0, mu_nu, mu_T = f[1] * sT / H, df[1] * sT / H, f[1] / (2.0 * sT * H)
    zeta0, kappa0 = f[2] * sT / H, f[3] * sT / H
    D_nu, D_T = H * df[4] * T0**1.5, 1.5 * H * f[4] * sT
    ik = 1j * k
    inner = slice(1, N)
    walls = [0, N]
    D = g.D
    D2 = D @ D
    E = np.zeros((N + 1, N - 1))
    E[inner] = np.eye(N - 1)
    E[walls] = -np.linalg.solve(D[np.ix_(walls, walls)], D[np.ix_(walls, range(1, N))])
    P = g.T[:, :N]  # φ̂ -> nodal ν'
    I_in = np.eye(N + 1)[:, inner]  # interior values -> nodal (zero walls)
    Y = np.diag(g.y)
    m = N - 1
    n = N + 3 * m
    # physical unknowns: ν' coefficients, u', v' interior, T' interior; nodal maps
    Z = np.zeros((N + 1, n), dtype=complex)
    nu_, u_, v_, T_ = Z.copy(), Z.copy(), Z.copy(), Z.copy()
    nu_[:, :N] = P
    u_[:, N : N + m] = I_in
    v_[:, N + m : N + 2 * m] = I_in
    T_[:, N + 2 * m :] = E
    pp = p_nu * nu_ + p_T * T_
    mup = mu_nu * nu_ + mu_T * T_
    Dp = D_nu * nu_ + D_T * T_
    A = np.zeros((n, n), dtype=complex)
    # mass on the coefficients 0..N−1 of the degree-N nodal right-hand side
    A[:N] = (g.C @ (-ik * (Y @ nu_) - ik * n0 * u_ - n0 * (D @ v_)))[:N]
    rows = {
        "u": -ik * n0 * (Y @ u_)
        - n0 * v_
        - ik * pp
        - k**2 * (zeta0 + mu0) * u_
        + ik * zeta0 * (D @ v_)
        + D @ mup
        + mu0 * (D2 @ u_),
        "v": -ik * n0 * (Y @ v_)
        + ik * mup
        + ik * zeta0 * (D @ u_)
        - k**2 * mu0 * v_
        - D @ pp
        + (zeta0 + mu0) * (D2 @ v_),
        "T": -ik * n0 * (Y @ T_)
        - k**2 * kappa0 * T_
        + kappa0 * (D2 @ T_)
        - ik * p0 * u_
        - p0 * (D @ v_)
        + mup
        + 2 * mu0 * (D @ u_ + ik * v_)
        - Dp,
    }
    for j, name in enumerate(("u", "v", "T")):
        A[N + j * m : N + (j + 1) * m] = rows[name][inner] / n0  # B⁻¹: ν0 on the momentum/energy rows
    # diagonal similarity: unknowns U = H u', V = H v', θ = T'/T0 (rows scaled inversely)
    s = np.concatenate([np.ones(N), np.full(2 * m, 1.0 / H), np.full(m, T0)])
    M = (A * s[None, :]) / s[:, None]
    return KxPencil(M=M, grid=g, E=E, H=H, T0=T0, kx=k)


def _tail(p: KxPencil, X: np.ndarray) -> np.ndarray:
    """Per eigenvector (columns): max over fields of the top max(4, N//8) Chebyshev
    coefficients over the field's peak; fields below 1e-6 of the largest are ignored."""
    N = p.grid.N
    nt = max(4, N // 8)
    H, T0 = p.H, p.T0
    f = p.fields(X)
    scaled = {"nu": f["nu"], "u": f["u"] * H, "v": f["v"] * H, "T": f["T"] / T0}
    peaks, tails = [], []
    for name in FIELDS:
        a = np.abs(p.grid.C @ scaled[name])
        peaks.append(a.max(axis=0))
        tails.append(a[N + 1 - nt :].max(axis=0))
    pk, tl = np.array(peaks), np.array(tails)
    big = pk.max(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(pk >= 1e-6 * big, tl / np.maximum(pk, 1e-8 * big), 0.0)
    return r.max(axis=0)


def _polish(M: np.ndarray, w: complex, x: np.ndarray, steps: int = 2) -> tuple[complex, np.ndarray]:
    """Two steps of inverse iteration (right, left) at the fixed shift w and the
    two-sided Rayleigh quotient; the QZ pair back if that moves w by > 1e-6 relative."""
    n = M.shape[0]
    K = M - w * np.eye(n)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", scipy.linalg.LinAlgWarning)
        lu = scipy.linalg.lu_factor(K, check_finite=False)
    xr = x.astype(complex)
    yl = np.cos(np.arange(n) + 0.5).astype(complex)
    for _ in range(steps):
        xr = scipy.linalg.lu_solve(lu, xr, check_finite=False)
        xr /= np.linalg.norm(xr)
        yl = scipy.linalg.lu_solve(lu, yl, trans=2, check_finite=False)
        yl /= np.linalg.norm(yl)
    den = np.vdot(yl, xr)
    new = complex(np.vdot(yl, M @ xr) / den) if den != 0 else w
    if not np.isfinite(new) or abs(new - w) > 1e-6 * max(abs(w), 1.0):
        return w, x
    return new, xr


def spectrum(state: UniformState, kx: float, nev: int = 6, *, N: int | None = None, vectors: bool = False) -> Spectrum:
    """The ``nev`` leading resolved eigenvalues of ``state`` at wavenumber ``kx``
    (largest real part first; ``vectors``: physical eigenfunctions on the nodes,
    max |ν'| = 1). Method "chebyshev-kx"; ``info`` has kx, N, unresolved counts.

    ``N`` None: from DEFAULT_N up by factors 1.5 (to N_MAX) until the list is
    complete (nev resolved eigenvalues, none unresolved above them): the
    leading modes at k ≠ 0 can be wall modes that need N ~ 120 (Ad, ν = 0.1,
    H = 100, k = 2: at N = 80 all but 4 eigenvectors are unresolved)."""
    if isinstance(nev, bool) or int(nev) != nev or nev < 1:
        raise InputError(f"nev = {nev} is outside the allowed range nev >= 1 (integer)")
    k = check_kx(kx)
    if N is None:
        n_try = DEFAULT_N
        while True:
            out = spectrum(state, k, nev, N=n_try, vectors=vectors)
            if out.complete or n_try >= chebyshev.N_MAX:
                return out
            n_try = min(int(1.5 * n_try), chebyshev.N_MAX)
    if k == 0.0:
        sp0 = chebyshev.spectrum(state, nev, N=N, vectors=vectors)
        sp0.info["kx"] = 0.0
        return Spectrum("chebyshev-kx", sp0.modes, sp0.requested, sp0.info, sp0.accumulation, sp0.holes, sp0.warnings)
    p = kx_pencil(state, k, N)
    w, X = scipy.linalg.eig(p.M)
    order = np.lexsort((-w.imag, -w.real))
    tails = _tail(p, X)
    modes: list[Mode] = []
    dropped: list[complex] = []
    for i in order:
        if len(modes) >= int(nev) + 2:
            break
        wi, xi = complex(w[i]), X[:, i]
        if tails[i] > TAIL_THRESHOLD:
            wi1, xi1 = _polish(p.M, wi, xi)
            if _tail(p, xi1[:, None])[0] > TAIL_THRESHOLD:
                dropped.append(wi)
                continue
        wi, xi = _polish(p.M, wi, xi)
        vec = None
        if vectors:
            f = p.fields(xi[:, None])
            f = {kk: v[:, 0] for kk, v in f.items()}
            j = int(np.argmax(np.abs(f["nu"])))
            sc = 1.0 / f["nu"][j] if abs(f["nu"][j]) > 0 else 1.0
            vec = {kk: (p.grid.y.copy(), v * sc) for kk, v in f.items()}
        modes.append(Mode(wi, None, kind_of(wi), vec))
    w_inf = float(accumulation_rate(state.model, state.nu, state.e))
    modes, acc = cut_at_accumulation(sort_modes(modes), int(nev), w_inf, dropped)
    info = {"kx": k, "N": p.grid.N, "size": int(p.M.shape[0]), "dropped_unresolved": len(dropped)}
    return Spectrum(
        "chebyshev-kx", modes, int(nev), info=info, accumulation=acc, holes=count_holes(modes, dropped, w_inf)
    )


__all__ = ["DEFAULT_N", "KxPencil", "check_kx", "kx_pencil", "spectrum"]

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
from collections.abc import Callable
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
#: relative agreement of the leading eigenvalues between two successive N (auto N);
#: the last one is left out of the comparison (a conjugate pair may straddle the cut)
CROSSCHECK_TOL = 1e-10


def check_kx(kx: Any) -> float:
    """k_x (units of the inverse gap) as a finite float of any sign, else InputError."""
    return check_range("kx", kx, -np.inf, np.inf, where="(finite, in units of 1/gap)")


@dataclass(frozen=True)
class Base:
    """An x-invariant steady base state (v0 = 0) as functions of y: ``profile(y)``
    returns arrays ``nu``, ``T``, ``u``, ``u_y``, ``T_y`` at the points y (the
    gradients exact, not differentiated numerically: for a banded state they come
    from its ODE, u_y = S/μ, T_y = q/κ), plus the model, H and e."""

    model: Any
    H: float
    e: float
    profile: Callable[[np.ndarray], dict[str, np.ndarray]]
    T_scale: float


def uniform_base(state: UniformState) -> Base:
    """Uniform shear: ν̄, T0, u0 = y, u0_y = 1, T0_y = 0."""

    def prof(y: np.ndarray) -> dict[str, np.ndarray]:
        one = np.ones_like(y)
        return {"nu": state.nu * one, "T": state.T0 * one, "u": y.copy(), "u_y": one, "T_y": 0 * one}

    return Base(state.model, state.H, state.e, prof, state.T0)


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
        """Scaled nodal fields (φ, U, V, θ) on all N + 1 nodes (descending y), as
        :meth:`fem_band.spectra.chebyshev.Pencil.fields` (so route 2's resolution
        measure :func:`~fem_band.spectra.chebyshev.tail_ratio` applies as it is)."""
        N = self.grid.N
        m = N - 1
        X = np.asarray(X)
        U = np.zeros((N + 1,) + X.shape[1:], dtype=complex)
        V = np.zeros_like(U)
        U[1:N] = X[N : N + m]
        V[1:N] = X[N + m : N + 2 * m]
        return {"nu": self.grid.T[:, :N] @ X[:N], "u": U, "v": V, "T": self.E @ X[N + 2 * m :]}

    def physical(self, scaled: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Undo the scaling: ν' = φ, u' = U/H, v' = V/H, T' = T̄ θ."""
        return {"nu": scaled["nu"], "u": scaled["u"] / self.H, "v": scaled["v"] / self.H, "T": scaled["T"] * self.T0}


def kx_pencil(state: UniformState | Base, kx: float, N: int = DEFAULT_N) -> KxPencil:
    """The collocation operator B⁻¹A of the module docstring (scaled unknowns) about a
    uniform state or any x-invariant :class:`Base` (variable coefficients: every
    product is collocated, every ∂y acts on the product)."""
    N = int(check_range("N", N, chebyshev.N_MIN, chebyshev.N_MAX, lo_open=False, hi_open=False))
    k = check_kx(kx)
    base = uniform_base(state) if isinstance(state, UniformState) else state
    g = chebyshev.grid(N)
    b = base.profile(g.y)
    H = float(base.H)
    nu0, T0, u0, u0_y, T0_y = (np.asarray(b[key], dtype=float) for key in ("nu", "T", "u", "u_y", "T_y"))
    f, df = coefficients_and_derivatives(base.model, nu0, base.e)
    sT = np.sqrt(T0)
    p0, p_nu, p_T = f[0] * T0, df[0] * T0, f[0]
    mu0, mu_nu, mu_T = f[1] * sT / H, df[1] * sT / H, f[1] / (2.0 * sT * H)
    zeta0 = f[2] * sT / H
    kappa0, kappa_nu, kappa_T = f[3] * sT / H, df[3] * sT / H, f[3] / (2.0 * sT * H)
    D_nu, D_T = H * df[4] * T0**1.5, 1.5 * H * f[4] * sT
    ik = 1j * k
    inner = slice(1, N)
    walls = [0, N]
    D = g.D
    E = np.zeros((N + 1, N - 1))
    E[inner] = np.eye(N - 1)
    E[walls] = -np.linalg.solve(D[np.ix_(walls, walls)], D[np.ix_(walls, range(1, N))])
    I_in = np.eye(N + 1)[:, inner]  # interior values -> nodal (zero walls)
    m = N - 1
    n = N + 3 * m
    # nodal values of each perturbation field as linear maps of the unknowns
    nu_ = np.zeros((N + 1, n))
    u_, v_, T_ = nu_.copy(), nu_.copy(), nu_.copy()
    nu_[:, :N] = g.T[:, :N]
    u_[:, N : N + m] = I_in
    v_[:, N + m : N + 2 * m] = I_in
    T_[:, N + 2 * m :] = E

    def c(a: np.ndarray) -> np.ndarray:  # pointwise coefficient (column vector)
        return np.asarray(a)[:, None]

    pp = c(p_nu) * nu_ + c(p_T) * T_
    mup = c(mu_nu) * nu_ + c(mu_T) * T_
    kap = c(kappa_nu) * nu_ + c(kappa_T) * T_
    Dp = c(D_nu) * nu_ + c(D_T) * T_
    Du, Dv, DT = D @ u_, D @ v_, D @ T_
    A = np.zeros((n, n), dtype=complex)
    # mass on the coefficients 0..N−1: ω ν' = −ik(u0 ν' + ν0 u') − ∂y(ν0 v')
    A[:N] = (g.C @ (-ik * (c(u0) * nu_ + c(nu0) * u_) - D @ (c(nu0) * v_)))[:N]
    rows = {
        # ν0 ω u' = −ik ν0 u0 u' − ν0 u0_y v' − ik P_xx' − ∂y P_xy'
        "u": -ik * c(nu0 * u0) * u_
        - c(nu0 * u0_y) * v_
        - ik * pp
        - k**2 * c(zeta0 + mu0) * u_
        + ik * c(zeta0 - mu0) * Dv
        + D @ (c(u0_y) * mup + c(mu0) * Du + ik * c(mu0) * v_),
        # ν0 ω v' = −ik ν0 u0 v' − ik P_xy' − ∂y P_yy'
        "v": -ik * c(nu0 * u0) * v_
        + ik * c(u0_y) * mup
        + ik * c(mu0) * Du
        - k**2 * c(mu0) * v_
        - D @ pp
        + D @ (c(zeta0 + mu0) * Dv)
        + ik * (D @ (c(zeta0 - mu0) * u_)),
        # ν0 ω T' = −ik ν0 u0 T' − ν0 T0_y v' − ∂x q_x' − ∂y q_y' − (P:∇u)' − D'
        "T": -ik * c(nu0 * u0) * T_
        - c(nu0 * T0_y) * v_
        - k**2 * c(kappa0) * T_
        + D @ (c(T0_y) * kap + c(kappa0) * DT)
        - c(p0) * (ik * u_ + Dv)
        + c(u0_y**2) * mup
        + 2 * c(mu0 * u0_y) * (Du + ik * v_)
        - Dp,
    }
    for j, name in enumerate(("u", "v", "T")):
        A[N + j * m : N + (j + 1) * m] = rows[name][inner] / c(nu0[inner])  # B⁻¹: ν0 on these rows
    # diagonal similarity: unknowns U = H u', V = H v', θ = T'/T̄ (rows scaled inversely)
    Ts = float(base.T_scale)
    s = np.concatenate([np.ones(N), np.full(2 * m, 1.0 / H), np.full(m, Ts)])
    M = (A * s[None, :]) / s[:, None]
    return KxPencil(M=M, grid=g, E=E, H=H, T0=Ts, kx=k)


def _tail(p: KxPencil, X: np.ndarray) -> np.ndarray:
    """Route 2's resolution measure of eigenvectors (columns of X), unchanged."""
    return chebyshev.tail_ratio(p, X)  # type: ignore[arg-type]  # KxPencil has Pencil's grid and fields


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


def spectrum(
    state: UniformState | Base, kx: float, nev: int = 6, *, N: int | None = None, vectors: bool = False
) -> Spectrum:
    """The ``nev`` leading resolved eigenvalues of ``state`` at wavenumber ``kx``
    (largest real part first; ``vectors``: physical eigenfunctions on the nodes,
    max |ν'| = 1). Method "chebyshev-kx"; ``info`` has kx, N, unresolved counts.

    ``N`` None: from DEFAULT_N up by factors 1.5 (to N_MAX) until two successive
    N give complete lists (nev resolved eigenvalues, none unresolved above them)
    that agree to ``CROSSCHECK_TOL``; the finer one is returned (``info["crosscheck"]``).
    Why both: the leading modes at k ≠ 0 can be wall modes that need N ~ 120
    (Ad, ν = 0.1, H = 100, k = 2: at N = 80 all but 4 eigenvectors are
    unresolved), and a complete list can still miss a leader (A, ν = 0.5,
    H = 150, k = 1: N = 48 is 0.2 off, N = 64 right to 1e-13)."""
    if isinstance(nev, bool) or int(nev) != nev or nev < 1:
        raise InputError(f"nev = {nev} is outside the allowed range nev >= 1 (integer)")
    k = check_kx(kx)
    if N is None:
        n_try, prev = DEFAULT_N, None
        while True:
            out = spectrum(state, k, nev, N=n_try, vectors=vectors)
            if out.complete and prev is not None and prev.complete:
                worst = max(float(np.min(np.abs(prev.values - w))) / abs(w) for w in out.values[: nev - 1])
                out.info["crosscheck"] = {"N2": prev.info["N"], "max_rel_diff": worst}
                if worst <= CROSSCHECK_TOL:
                    return out
            if n_try >= chebyshev.N_MAX:
                out.warnings.append(f"no two successive N up to {n_try} agree to {CROSSCHECK_TOL:g}")
                return out
            prev, n_try = out, min(int(1.5 * n_try), chebyshev.N_MAX)
    if k == 0.0:
        if not isinstance(state, UniformState):
            raise InputError("kx = 0 about a non-uniform base: outside this route (no mass-mode border)")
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
            f = p.physical(p.fields(xi[:, None]))
            f = {kk: v[:, 0] for kk, v in f.items()}
            j = int(np.argmax(np.abs(f["nu"])))
            sc = 1.0 / f["nu"][j] if abs(f["nu"][j]) > 0 else 1.0
            vec = {kk: (p.grid.y.copy(), v * sc) for kk, v in f.items()}
        modes.append(Mode(wi, None, kind_of(wi), vec))
    if isinstance(state, UniformState):
        w_inf = float(accumulation_rate(state.model, state.nu, state.e))
    else:  # the local accumulation rate's largest value over the gap
        w_inf = float(np.max(accumulation_rate(state.model, state.profile(p.grid.y)["nu"], state.e)))
    modes, acc = cut_at_accumulation(sort_modes(modes), int(nev), w_inf, dropped)
    info = {"kx": k, "N": p.grid.N, "size": int(p.M.shape[0]), "dropped_unresolved": len(dropped)}
    return Spectrum(
        "chebyshev-kx", modes, int(nev), info=info, accumulation=acc, holes=count_holes(modes, dropped, w_inf)
    )


__all__ = ["DEFAULT_N", "Base", "KxPencil", "check_kx", "kx_pencil", "spectrum", "uniform_base"]

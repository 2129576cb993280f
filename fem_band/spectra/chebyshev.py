"""Route 2: Chebyshev collocation of the uniform-shear stability problem (docs/physics.md §5).

Independent of route 1 (:mod:`fem_band.spectra.analytic`): the linearised equations
are discretised in physical space, with the boundary conditions imposed on the
collocation operator instead of being built into a Fourier ansatz.

Linearised equations
--------------------
About u0 = y, v0 = 0, ν = ν0, T = T0 = f2/(f5 H²) (docs/physics.md §1–§2, ∂/∂x = 0,
X(y, t) = X̂(y) e^{ωt}; base shear rate 1, base gradients of ν and T zero):

    mass        ω ν'          = −ν0 v'_y
    x-momentum  ν0 (ω u' + v') = (μ0 u'_y + μ_ν ν' + μ_T T')_y
    y-momentum  ν0 ω v'        = −(p_ν ν' + p_T T')_y + (ζ0 + μ0) v'_yy
    energy      ν0 ω T'        = κ0 T'_yy + (μ_ν − D_ν) ν' + (μ_T − D_T) T'
                                 + 2 μ0 u'_y − p0 v'_y

with p = f1 T, μ = f2 √T/H, ζ = f3 √T/H, κ = f4 √T/H, D = H f5 T^{3/2}, so
p_T = f1, μ_T = f2/(2√T0 H), D_T = (3/2) H f5 √T0 and ν-derivatives from the
exact (complex-step) f_i'. The term v'·1 in x-momentum is the advection of the
base shear; P:∇u = P_xy u_y + P_yy v_y gives μ' + 2 μ0 u'_y − p0 v'_y in the
energy equation (perturbations of ζ, κ multiply vanishing base gradients).
BCs: u' = v' = 0 and T'_y = 0 at y = ±1/2; none on ν'.

Scaling (conditioning at large H)
---------------------------------
All coefficients carry powers of H (T0 ~ H⁻², μ0, κ0, p0 ~ H⁻², μ_T, D_T ~ 1),
while the eigenvalues depend on H only through k/H. The solver therefore uses
the scaled unknowns and rows

    ν' = φ,   u' = U/H,   v' = V/H,   T' = T0 θ,
    rows: mass ×1, x- and y-momentum ×H, energy ×1/T0,

and writes every derivative as D̃ = H⁻¹ d/dy. Every coefficient then depends
on ν and e only (e.g. μ0 H² = f2 √τ, p0/T0 = f1, μ_T − D_T = −√(f2 f5), with
τ = T0 H² = f2/f5), and H enters only through D̃: the matrices stay O(1)
(plus the spectral D̃² ~ N⁴/H²) for H from O(1) to 1e4 and beyond, instead of
mixing entries of size 1 and 1/H². This is a diagonal similarity of the
pencil: eigenvalues are unchanged, eigenvectors are scaled back on output.

Boundary conditions: elimination, not row replacement
-----------------------------------------------------
Replacing PDE rows at the wall nodes by BC rows with zero rows in B gives six
infinite eigenvalues; QZ returns them as α/β with β at rounding level, i.e. as
huge finite numbers of arbitrary sign that a "largest real part" sort can pick
up as spurious leading eigenvalues. The boundary unknowns are instead
eliminated: u', v' are expanded on the interior nodes only (Dirichlet), and the
wall values of T' are solved from the two Neumann rows, T' = E T'_int.

ν' has no boundary condition, and its degree is fixed by the mass equation:
ν' = −ν0 v'_y/ω is the derivative of the degree-N interpolant of v', so ν' is
carried as its N Chebyshev coefficients of degree <= N − 1 and the mass
equation is imposed on those coefficients (exact, since D v' has degree N − 1).
Nodal ν' at all N + 1 nodes would add one spurious ω = 0 eigenpair: the
y-momentum rows see ν' only through D ν' at the interior nodes, where
D T_N = T_N' vanishes, so ν' ∝ T_N (a grid-scale sawtooth) costs nothing.

The result is A X = ω B X with B = diag(1, ν0, ν0, ν0) *nonsingular*, 4N − 3
unknowns and exactly 4N − 3 finite eigenvalues, none spurious from the BCs.

Mass mode and the mass constraint
---------------------------------
The discrete dynamics conserve mass exactly: Clenshaw–Curtis weights w
integrate the degree-N interpolant exactly, so wᵀ D v' = v'(½) − v'(−½) = 0.
Hence the neutral mass mode (ν' = const, T' = const · dT0/dν, u' = v' = 0,
ω = 0) is an exact discrete eigenpair, and every other eigenvector has
wᵀν' = 0. It is removed by construction by bordering the pencil with the
constraint ∫ν' dy = 0 and a Lagrange multiplier λ:

    [[A, r], [rᵀ, 0]] (X, λ) = ω [[B, 0], [0, 0]] (X, λ),   r = w on the ν' block.

Every eigenpair with ω ≠ 0 survives unchanged (λ = 0); the mass mode is the one
finite eigenvalue lost (4N − 4 finite remain), while a genuine ω = 0 mode
(mode n at the neutral gap, ∫ν' = 0) is kept. The border adds two infinite
eigenvalues (one 2×2 Jordan block, since rᵀB⁻¹r ≠ 0); QZ returns them with
β = 0 (or, in general, |β| at rounding level), and the two eigenvalues of
smallest |β|/|α| are discarded: their count is known exactly, and
``info["infinite_gap"]`` records how far they sit from the finite ones.

Polishing
---------
QZ (scipy.linalg.eig, dense) is normwise backward stable, but ‖A‖ grows like
N⁴/H² and the leading eigenvalues are O(1) or, at large H, O((k/H)²): QZ values
carry relative errors up to ~1e-9 (N = 64) or 1e-6 (H = 1e5). Each reported
pair is therefore polished by two steps of inverse iteration (right and left
vectors, fixed shift) and the two-sided Rayleigh quotient (:func:`refine`);
measured against route 1 and an extended-precision solution of the 4×4
problem this gives ~1e-12 relative, also at H = 1e6.

Resolution
----------
An eigenvector whose Chebyshev coefficients have not decayed (largest of the
top ``max(4, N//8)`` coefficients over the largest coefficient, per scaled
field, above ``TAIL_THRESHOLD`` = 1e-6) is an artefact of the truncation, not
an eigenvalue of the PDE; it is never reported. (Measured at N = 16…32 over
several models: eigenvalues with tail < 1e-6 agree with route 1 to < 4e-10.)
The density branch accumulates at the finite value ω∞ = −ν0 p_ν/(ζ0 + μ0) as
n → ∞, so unresolved high-n modes near ω∞ can outrank resolved ones: filtering
on resolution, not on |ω|, is what keeps them out. ``info["dropped_unresolved"]``
counts those skipped among the leading ones; if fewer than ``nev`` resolved
eigenvalues remain, the Spectrum is incomplete. When it is > 0 the list can
also miss true eigenvalues (a mode n ~ N): raise N. The leading modes have
fixed k/H, so their n grows like H (model Ad, ν = 0.1: n ≈ 5 at H = 100,
n ≈ 47 at H = 1000): N must grow with H for such states.

The n = 0 temperature mode
--------------------------
ν' = u' = v' = 0, T' = const, ω = (μ_T − D_T)/ν0 = −√(f2 f5)/ν0 is a genuine
damped eigenmode (it satisfies dT'/dy = 0 and conserves mass); it is reported,
labelled n = 0. Route 1 (n >= 1) does not contain it.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg

from fem_band.core.errors import ConvergenceError, InputError, check_range
from fem_band.physics.transport import LinearCoefficients, linear_coefficients
from fem_band.physics.uniform import UniformState, accumulation_rate, thermal_mode_rate
from fem_band.spectra.result import (
    Mode,
    Spectrum,
    count_holes,
    cut_at_accumulation,
    dominant_mode_number,
    kind_of,
    sort_modes,
)

#: Default polynomial degree. Mode n has Chebyshev coefficients ~ J_k(nπ/2):
#: at N = 48 modes n <= 12 have tails ~1e-10 and n <= ~14 pass the 1e-6
#: threshold, enough for the leading six at moderate H (the test states need
#: n <= 6, their k/H check n -> 2n <= 12). With polishing, N = 32 already gives
#: 1e-12 there; 48 buys headroom at ~30–100 ms per dense QZ of the 4N − 2 pencil.
#: States whose leading modes have n ∝ H (travelling waves of Ad at H ~ 1e3)
#: need N well above that n: pass N explicitly.
DEFAULT_N = 48
#: Smallest accepted N (the paper uses 20).
N_MIN = 8
#: Largest accepted N (dense QZ is O((4N)³)).
N_MAX = 400
#: An eigenvector with tail/total above this is under-resolved (never reported).
TAIL_THRESHOLD = 1e-6
#: Fields whose peak coefficient is below this fraction of the largest field's
#: are ignored by the resolution test (their tail is rounding noise of the others).
FIELD_FLOOR = 1e-6

#: Scaled fields below this fraction of the largest are rounding noise for labelling.
LABEL_FLOOR = 1e-8

FIELDS = ("nu", "u", "v", "T")


# ------------------------------------------------------------------ grid
@dataclass(frozen=True)
class Grid:
    """Chebyshev–Gauss–Lobatto grid on y in [−1/2, 1/2].

    ``y[j] = cos(πj/N)/2`` (descending), ``D`` the first-derivative matrix in y,
    ``w`` the Clenshaw–Curtis weights (∫ over the gap, exact for degree <= N),
    ``C`` the map from nodal values to Chebyshev coefficients, ``T`` its inverse
    (T[j, k] = T_k(x_j)).
    """

    N: int
    y: np.ndarray
    D: np.ndarray
    w: np.ndarray
    C: np.ndarray
    T: np.ndarray


def grid(N: int) -> Grid:
    """The degree-N Chebyshev grid on [−1/2, 1/2]."""
    N = int(N)
    j = np.arange(N + 1)
    x = np.cos(np.pi * j / N)
    # Trefethen's cheb: D_x with the negative-sum trick for the diagonal
    c = np.where((j == 0) | (j == N), 2.0, 1.0) * (-1.0) ** j
    dX = x[:, None] - x[None, :]
    Dx = np.outer(c, 1.0 / c) / (dX + np.eye(N + 1))
    Dx -= np.diag(Dx.sum(axis=1))
    # Clenshaw–Curtis weights on [−1, 1] (Trefethen's clencurt)
    theta = np.pi * j / N
    wx = np.zeros(N + 1)
    v = np.ones(N - 1)
    inner = slice(1, N)
    if N % 2 == 0:
        wx[0] = wx[N] = 1.0 / (N**2 - 1)
        for k in range(1, N // 2):
            v -= 2.0 * np.cos(2 * k * theta[inner]) / (4 * k**2 - 1)
        v -= np.cos(N * theta[inner]) / (N**2 - 1)
    else:
        wx[0] = wx[N] = 1.0 / N**2
        for k in range(1, (N - 1) // 2 + 1):
            v -= 2.0 * np.cos(2 * k * theta[inner]) / (4 * k**2 - 1)
    wx[inner] = 2.0 * v / N
    # nodal values -> coefficients a_k of sum a_k T_k(x) (discrete cosine transform I)
    half = np.where((j == 0) | (j == N), 0.5, 1.0)
    T = np.cos(np.pi * np.outer(j, j) / N)
    C = (2.0 / N) * T * half[None, :]
    C[0] *= 0.5
    C[N] *= 0.5
    return Grid(N=N, y=0.5 * x, D=2.0 * Dx, w=0.5 * wx, C=C, T=T)


# ------------------------------------------------------------------ pencil
@dataclass(frozen=True)
class Pencil:
    """The (optionally bordered) collocation pencil A X = ω B X in scaled unknowns.

    Unknown layout: the N Chebyshev coefficients of φ (degree <= N − 1), then U,
    V at the N − 1 interior nodes, then θ at the N − 1 interior nodes (wall
    values of θ are ``E`` θ_int), then the Lagrange multiplier if ``bordered``.
    """

    A: np.ndarray
    B: np.ndarray
    grid: Grid
    E: np.ndarray
    bordered: bool
    coeffs: LinearCoefficients
    H: float
    T0: float

    @property
    def n_infinite(self) -> int:
        """Exact number of infinite eigenvalues (the border's Jordan block)."""
        return 2 if self.bordered else 0

    @property
    def n_finite(self) -> int:
        """Exact number of finite eigenvalues: 4N − 3, minus the mass mode if bordered."""
        return 4 * self.grid.N - 3 - (1 if self.bordered else 0)

    @property
    def n_unknowns(self) -> int:
        return 4 * self.grid.N - 3

    def fields(self, X: np.ndarray) -> dict[str, np.ndarray]:
        """Scaled nodal fields (φ, U, V, θ) on all N+1 nodes (walls included) from
        unknown vectors (the columns of X; a trailing multiplier is ignored)."""
        N = self.grid.N
        m = N - 1
        X = np.asarray(X)
        phi = self.grid.T[:, :N] @ X[:N]
        U = np.zeros((N + 1,) + X.shape[1:], dtype=X.dtype)
        V = np.zeros_like(U)
        U[1:N] = X[N : N + m]
        V[1:N] = X[N + m : N + 2 * m]
        theta = self.E @ X[N + 2 * m : N + 3 * m]
        return {"nu": phi, "u": U, "v": V, "T": theta}

    def physical(self, scaled: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Undo the scaling: ν' = φ, u' = U/H, v' = V/H, T' = T0 θ."""
        H, T0 = self.H, self.T0
        return {"nu": scaled["nu"], "u": scaled["u"] / H, "v": scaled["v"] / H, "T": scaled["T"] * T0}


def pencil(state: UniformState, N: int = DEFAULT_N, *, mass_constraint: bool = True) -> Pencil:
    """Assemble the collocation pencil of ``state`` (boundary unknowns eliminated,
    ν' of degree N − 1; bordered with ∫ν' dy = 0 when ``mass_constraint``)."""
    if isinstance(N, bool) or int(N) != N:
        raise InputError(f"N = {N!r} is not an integer")
    N = int(check_range("N", N, N_MIN, N_MAX, lo_open=False, hi_open=False))
    g = grid(N)
    # the scaled operator's H-free coefficients (module docstring)
    c = linear_coefficients(state.model, state.nu, state.e)
    H = state.H
    Dt = g.D / H  # D̃ = H⁻¹ d/dy
    Dt2 = Dt @ Dt
    inner = slice(1, N)
    walls = [0, N]
    # Neumann elimination: rows 0, N of D θ = 0 give θ_walls = −Dw⁻¹ D_{w,int} θ_int
    E = np.zeros((N + 1, N - 1))
    E[inner] = np.eye(N - 1)
    Dw = g.D[np.ix_(walls, walls)]
    E[walls] = -np.linalg.solve(Dw, g.D[np.ix_(walls, range(1, N))])
    P = g.T[:, :N]  # φ coefficients (degree <= N−1) -> nodal values

    n0 = float(c.nu0)
    m = N - 1
    M = N + 3 * m
    A = np.zeros((M, M))
    B = np.zeros((M, M))
    rp = slice(0, N)  # φ̂ (coefficients 0..N−1)
    ru = slice(N, N + m)  # U (interior nodes)
    rv = slice(N + m, N + 2 * m)  # V (interior nodes)
    rt = slice(N + 2 * m, M)  # θ (interior nodes)
    Dt_in = Dt[inner]  # derivative rows at interior nodes
    Dt2_in = Dt2[inner]

    # mass, in coefficient space (exact: D̃V has degree N−1, its T_N coefficient is 0):
    # ω φ̂ = −ν0 [C D̃ V]_{0..N−1}
    A[rp, rv] = -n0 * (g.C @ Dt[:, inner])[:N]
    B[rp, rp] = np.eye(N)
    # x-momentum ×H: ν0 (ω U + V) = μ0H² D̃²U + μ_νH² D̃φ + μ_T T0H² D̃θ
    A[ru, ru] = c.mu * Dt2_in[:, inner]
    A[ru, rp] = c.mu_nu * Dt_in @ P
    A[ru, rv] = -n0 * np.eye(m)
    A[ru, rt] = c.mu_theta * Dt_in @ E
    B[ru, ru] = n0 * np.eye(m)
    # y-momentum ×H: ν0 ω V = −p_νH² D̃φ − p_T T0H² D̃θ + (ζ0+μ0)H² D̃²V
    A[rv, rp] = -c.p_nu * Dt_in @ P
    A[rv, rt] = -c.p_theta * Dt_in @ E
    A[rv, rv] = c.visc * Dt2_in[:, inner]
    B[rv, rv] = n0 * np.eye(m)
    # energy ×1/T0: ν0 ω θ = κ0H² D̃²θ + (μ_ν−D_ν)/T0 φ + (μ_T−D_T) θ + 2μ0/T0 D̃U − p0/T0 D̃V
    A[rt, rt] = (c.kappa * Dt2_in + c.src_theta * np.eye(N + 1)[inner]) @ E
    A[rt, rp] = c.src_nu * P[inner]
    A[rt, ru] = c.work_u * Dt_in[:, inner]
    A[rt, rv] = -c.work_v * Dt_in[:, inner]
    B[rt, rt] = n0 * np.eye(m)

    if mass_constraint:
        r = np.zeros(M)
        r[rp] = g.w @ P  # ∫ν' dy = Σ_k φ̂_k ∫T_k (Clenshaw–Curtis, exact)
        A = np.block([[A, r[:, None]], [r[None, :], np.zeros((1, 1))]])
        B = np.block([[B, np.zeros((M, 1))], [np.zeros((1, M + 1))]])
    return Pencil(A=A, B=B, grid=g, E=E, bordered=mass_constraint, coeffs=c, H=float(H), T0=state.T0)


def _missed_temperature_mode(state: UniformState, modes: list[Mode], nev: int, acc: float | None) -> str:
    """A warning if the n = 0 temperature mode, an exact eigenvalue
    ω_T = −sqrt(f2 f5)/ν of every state, belongs in the list but is not in it.

    Why: at small H or ν the pencil's rounding (entries ~1/H², 1/ν²) can lose it
    (ν = 1e-6, H = 50; H = 1e-10), and the list left is then either short or,
    cut at the accumulation point, empty — which would read as a complete
    spectrum with nothing above ω∞. Empty is right only where ω_T < ω∞."""
    w_t = float(thermal_mode_rate(state.model, state.nu, state.e))
    floor = -np.inf if acc is None else acc + 1e-6 * abs(acc)
    if w_t <= floor:
        return ""
    if len(modes) >= nev and modes[-1].value.real > w_t + 1e-6 * abs(w_t):
        return ""  # the list is full above ω_T: it need not contain it
    if any(abs(m.value - w_t) <= 1e-6 * abs(w_t) for m in modes):
        return ""
    return (
        f"incomplete: the n = 0 temperature mode (omega = {w_t:.6e}) was not resolved by the collocation "
        f"at nu = {state.nu:g}, H = {state.H:g} (the pencil is too ill-conditioned here); "
        f"use method analytic or fem"
    )


# ------------------------------------------------------------------ solve
@dataclass(frozen=True)
class Eigensystem:
    """All finite eigenpairs of a pencil, with per-vector diagnostics."""

    values: np.ndarray  # (n_finite,)
    vectors: np.ndarray  # (M, n_finite), scaled unknowns (multiplier dropped)
    tail: np.ndarray  # resolution measure per eigenvector
    infinite_gap: float  # min |ω| of the discarded pair / max |ω| finite (inf if none)


def tail_ratio(p: Pencil, X: np.ndarray) -> np.ndarray:
    """Per eigenvector: max over fields of (largest of the top max(4, N//8)
    Chebyshev coefficients)/(largest coefficient). Fields below FIELD_FLOOR of
    the largest field are ignored."""
    N = p.grid.N
    ntail = max(4, N // 8)
    fields = p.fields(X)
    peaks, tails = [], []
    for name in FIELDS:
        a = np.abs(p.grid.C @ fields[name])  # (N+1, nvec)
        peaks.append(a.max(axis=0))
        tails.append(a[N + 1 - ntail :].max(axis=0))
    peaks_a, tails_a = np.array(peaks), np.array(tails)
    big = peaks_a.max(axis=0)
    # a field far below the largest is judged against a floor set by the
    # largest (1e-8 of it): its rounding noise, relative to its own tiny peak,
    # is not under-resolution (fields differ by many orders near ν → 0, ν_max)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(peaks_a >= FIELD_FLOOR * big, tails_a / np.maximum(peaks_a, 1e-8 * big), 0.0)
    return ratio.max(axis=0)


def solve(p: Pencil) -> Eigensystem:
    """Dense QZ of the pencil (scipy.linalg.eig). The pencil's known number of
    infinite eigenvalues (those of smallest |β|/|α|) is discarded; complex
    conjugate pairs (consecutive in LAPACK's output) are made exactly conjugate."""
    if not (np.all(np.isfinite(p.A)) and np.all(np.isfinite(p.B))):
        raise ConvergenceError("chebyshev: the collocation pencil has non-finite entries (coefficients overflow)")
    ab, X = scipy.linalg.eig(p.A, p.B, right=True, homogeneous_eigvals=True)
    alpha, beta = ab
    with np.errstate(divide="ignore", invalid="ignore"):
        w = alpha / beta
    i = 0
    while i < w.size - 1:
        if alpha[i].imag > 0 and np.isfinite(w[i]):  # LAPACK: the + member first
            w[i + 1] = np.conj(w[i])
            i += 2
        else:
            i += 1
    ratio = np.abs(beta) / np.maximum(np.abs(alpha), np.finfo(float).tiny)
    order = np.argsort(ratio, kind="stable")
    inf_idx, fin_idx = order[: p.n_infinite], order[p.n_infinite :]
    if fin_idx.size != p.n_finite:  # pragma: no cover - structural
        raise RuntimeError("pencil size and finite count disagree")
    values = w[fin_idx]
    if not np.all(np.isfinite(values)):
        raise ConvergenceError(
            "chebyshev: QZ returned a non-finite eigenvalue among the finite ones (singular pencil?)"
        )
    gap = np.inf
    if inf_idx.size:
        with np.errstate(divide="ignore"):
            winf = np.abs(alpha[inf_idx]) / np.abs(beta[inf_idx])
        gap = float(winf.min() / np.abs(values).max())
    V = X[: p.n_unknowns, fin_idx]
    return Eigensystem(values=values, vectors=V, tail=tail_ratio(p, V), infinite_gap=gap)


def refine(p: Pencil, omega: complex, x: np.ndarray, *, steps: int = 2) -> tuple[complex, np.ndarray, float]:
    """Polish one QZ eigenpair: ``steps`` of inverse iteration for the right and
    the left eigenvector with the fixed shift ω, then the two-sided Rayleigh
    quotient yᴴAx / yᴴBx.

    Why: QZ is normwise backward stable, and ‖A‖ grows like N⁴/H² (the D̃²
    blocks) while the leading eigenvalues are O(1) and non-normal, so QZ values
    carry errors up to ~1e-9 at N = 64; the Rayleigh quotient of the polished
    pair is accurate to ~1e-13 (measured against route 1). Returns (ω, x, rel.
    change); the QZ pair is returned unchanged if polishing moves ω by more than
    1e-6 relative (e.g. two eigenvalues too close to separate with one shift).
    """
    A, B = p.A, p.B
    n = A.shape[0]
    real = omega.imag == 0.0
    dtype = float if real else complex
    sigma = omega.real if real else omega
    K = (A - sigma * B).astype(dtype)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", scipy.linalg.LinAlgWarning)
        lu = scipy.linalg.lu_factor(K, check_finite=False)
    xr = np.zeros(n, dtype=dtype)
    xr[: x.size] = x.real if real else x
    if p.bordered:  # multiplier of an ω ≠ 0 mode is 0
        xr[-1] = 0.0
    yl = np.cos(np.arange(n) + 0.5).astype(dtype)  # deterministic generic start
    for _ in range(steps):
        xr = scipy.linalg.lu_solve(lu, B @ xr, check_finite=False)
        xr /= np.linalg.norm(xr)
        yl = scipy.linalg.lu_solve(lu, B.T @ yl, trans=2 if not real else 1, check_finite=False)
        yl /= np.linalg.norm(yl)
    den = np.vdot(yl, B @ xr)
    new = complex(np.vdot(yl, A @ xr) / den) if den != 0 else omega
    if real:
        new = complex(new.real, 0.0)
    change = abs(new - omega) / max(abs(omega), 1e-300)
    if not np.isfinite(new) or abs(new - omega) > 1e-6 * max(abs(omega), 1.0):
        return omega, x, change
    return new, xr[: x.size], change


def backward_error(p: Pencil, omega: complex, x: np.ndarray) -> float:
    """‖(A − ωB)x‖ / ((‖A‖ + |ω|‖B‖) ‖x‖), 1-norms (x padded with a zero multiplier)."""
    xx = np.zeros(p.A.shape[0], dtype=complex)
    xx[: x.size] = x
    r = p.A @ xx - omega * (p.B @ xx)
    nA, nB = np.linalg.norm(p.A, 1), np.linalg.norm(p.B, 1)
    return float(np.linalg.norm(r, 1) / ((nA + abs(omega) * nB) * np.linalg.norm(xx, 1)))


def _normalised(p: Pencil, x: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Physical eigenfunction, scaled so that max |ν'| = 1 with ν' real positive
    there; for the n = 0 temperature mode, whose ν' is rounding noise (below
    LABEL_FLOOR of the largest scaled field), max |T'| = 1 instead."""
    scaled = p.fields(x)
    big = max(np.abs(v).max() for v in scaled.values())
    f = p.physical(scaled)
    key = "nu" if np.abs(scaled["nu"]).max() > LABEL_FLOOR * big else "T"
    j = int(np.argmax(np.abs(f[key])))
    s = 1.0 / f[key][j] if abs(f[key][j]) > 0 else 1.0
    return {k: (p.grid.y.copy(), v * s) for k, v in f.items()}


def label(p: Pencil, x: np.ndarray) -> int | None:
    """Mode number of an eigenvector: spectrum.dominant_mode_number with
    Clenshaw–Curtis weights, and n = 0 for the uniform-temperature mode.

    That mode (ν' = u' = v' = 0, T' = const, ω = (μ_T − D_T)/ν0 = −√(f2 f5)/ν0)
    is a genuine, damped eigenmode of docs/physics.md §5's problem (T' = const satisfies
    dT'/dy = 0); it is the n = 0 member of the cosine family, which route 1
    (n >= 1) does not list and dominant_mode_number does not label (it reserves
    n = 0). It is recognised here from its scaled fields: φ, U, V at rounding
    level (below LABEL_FLOOR of θ) and θ constant to 1e-8 in Chebyshev coefficients.
    """
    g = p.grid
    f = {k: v[:, 0] for k, v in p.fields(np.asarray(x)[:, None]).items()}
    # fields at rounding level (e.g. ν', u', v' of the n = 0 mode) carry no
    # information, and dominant_mode_number would normalise their noise to unit norm
    norms = {k: float(np.sqrt(np.sum(g.w * np.abs(v) ** 2))) for k, v in f.items()}
    big = max(norms.values())
    kept = {k: v for k, v in f.items() if norms[k] > LABEL_FLOOR * big}
    n = dominant_mode_number(g.y, g.w, kept, nmax=g.N)
    if n is None and set(kept) == {"T"}:
        th = np.abs(g.C @ f["T"])
        if th[1:].max() <= 1e-8 * th[0]:
            return 0
    return n


#: relative agreement between N and N + crosscheck that a cross-checked spectrum needs:
#: 100× below the 1e-8 it vouches for (at the n = 0 mode near e → 1 both N carry
#: nearly the same rounding: 2e-8 off with N, N + 8 differing by 6e-10)
CROSSCHECK_TOL = 1e-10


def spectrum(
    state: UniformState, nev: int = 6, *, N: int = DEFAULT_N, vectors: bool = False, crosscheck: int | None = None
) -> Spectrum:
    """The ``nev`` leading resolved eigenvalues of ``state`` by Chebyshev collocation.

    Largest real part first, each labelled with its mode number n and kind.
    With ``vectors`` each Mode carries its eigenfunction as a dict
    field -> (y, values) for "nu", "u", "v", "T" (physical perturbations on the
    N+1 nodes, descending y, normalised to max |ν'| = 1). The mass mode is
    excluded by construction (bordered pencil); under-resolved eigenvectors are
    skipped and counted in ``info["dropped_unresolved"]``, so the Spectrum may
    hold fewer than ``nev`` modes (``complete`` is then False).

    ``info``: N; size of the pencil; number of finite eigenvalues; how many of
    all finite ones are under-resolved (``unresolved_total``) and how many were
    skipped while collecting the leading ones (``dropped_unresolved``); the tail
    threshold and the largest tail among the reported modes; ``infinite_gap``
    (|ω| of the discarded infinite pair over the largest finite |ω|: >> 1 or inf
    means they were unambiguous); ``max_refinement`` (largest relative change
    by polishing) and ``max_backward_error`` of the reported pairs.

    ``crosscheck = m``: also solve at N + m and compare the reported
    eigenvalues; a relative difference above :data:`CROSSCHECK_TOL` gives an
    "inconsistent" warning (the Spectrum is then not complete). Why: the
    collocation pencil's rounding (‖A‖ ~ N⁴) and under-resolution both change
    with N, while a correct eigenvalue does not; the a-priori bound
    eps‖A‖κ/|ω| of the polished values is far too pessimistic to flag with
    (measured on the stress grid: it exceeds 1e-8 in 105 of 120 cells that
    agree with route 1 to 1e-8). ``info["crosscheck"]`` records the largest
    difference. Off by default (it costs a second solve); the dispatcher
    :func:`fem_band.spectra.dispatch.spectrum` turns it on.
    """
    if isinstance(nev, bool) or int(nev) != nev or nev < 1:
        raise InputError(f"nev = {nev} is outside the allowed range nev >= 1 (integer)")
    nev = int(nev)
    p = pencil(state, N, mass_constraint=True)
    es = solve(p)
    # candidates: real eigenvalues and the upper member of each conjugate pair
    cand = np.where(es.values.imag >= 0.0)[0]
    cand = cand[np.lexsort((-es.values[cand].imag, -es.values[cand].real))]
    resolved = es.tail <= TAIL_THRESHOLD
    modes: list[Mode] = []
    dropped = 0
    dropped_values: list[complex] = []
    tails: list[float] = []
    changes: list[float] = []
    berr: list[float] = []
    extra = 0
    for i in cand:
        # collect a little beyond nev so that polishing cannot reorder the cut
        if len(modes) >= nev:
            extra += 1
            if extra > 2:
                break
        w = complex(es.values[i])
        pair = 2 if w.imag > 0 else 1
        x = es.vectors[:, i]
        tail = float(es.tail[i])
        if not resolved[i]:
            if len(modes) >= nev:
                continue
            # QZ vectors carry rounding noise of size eps‖A‖/gap; judge the polished one
            w1, x1, ch1 = refine(p, w, x)
            tail1 = float(tail_ratio(p, x1[:, None])[0])
            if not tail1 <= TAIL_THRESHOLD:
                dropped += pair
                dropped_values.extend([w, w.conjugate()][:pair])
                continue
            resolved[i] = True
            tail = tail1
        w, x, ch = refine(p, w, x)
        changes.append(ch)
        berr.append(backward_error(p, w, x))
        tails.append(tail)
        n = label(p, x)
        modes.append(Mode(w, n, kind_of(w), _normalised(p, x) if vectors else None))
        if pair == 2:
            xc = np.conj(x)
            modes.append(Mode(w.conjugate(), n, kind_of(w), _normalised(p, xc) if vectors else None))
    w_inf = float(accumulation_rate(state.model, state.nu, state.e))
    modes, acc = cut_at_accumulation(sort_modes(modes), nev, w_inf, dropped_values)
    holes = count_holes(modes, dropped_values, w_inf)
    info: dict[str, Any] = {
        "N": p.grid.N,
        "size": int(p.A.shape[0]),
        "finite": int(es.values.size),
        "unresolved_total": int(np.sum(~resolved)),
        "dropped_unresolved": dropped,
        "tail_threshold": TAIL_THRESHOLD,
        "max_tail": max(tails) if tails else float("nan"),
        "infinite_gap": es.infinite_gap,
        "max_refinement": max(changes) if changes else float("nan"),
        "max_backward_error": max(berr) if berr else float("nan"),
    }
    warnings_: list[str] = []
    missed = _missed_temperature_mode(state, modes, nev, acc)
    if missed:
        warnings_.append(missed)
    if crosscheck:
        # N + m, or N − m where N + m is past N_MAX (N = 400 was refused as "N = 408" after the first solve)
        N2 = N + int(crosscheck) if N + int(crosscheck) <= N_MAX else N - int(crosscheck)
        other = spectrum(state, nev, N=N2, vectors=False)
        k = min(len(modes), len(other.modes))
        diffs = [abs(a.value - b.value) / max(abs(b.value), 1e-300) for a, b in zip(modes[:k], other.modes[:k])]
        worst = max(diffs, default=0.0)
        info["crosscheck"] = {"N2": N2, "max_rel_diff": worst}
        if worst > CROSSCHECK_TOL or len(other.modes) != len(modes):
            warnings_.append(
                f"inconsistent: N = {N} and N = {N2} differ by {worst:.1e} "
                f"(relative) in the leading eigenvalues ({len(modes)} vs {len(other.modes)} found)"
            )
    return Spectrum("chebyshev", modes, nev, info=info, accumulation=acc, holes=holes, warnings=warnings_)


__all__ = [
    "CROSSCHECK_TOL",
    "DEFAULT_N",
    "Eigensystem",
    "Grid",
    "Pencil",
    "TAIL_THRESHOLD",
    "backward_error",
    "grid",
    "label",
    "pencil",
    "refine",
    "solve",
    "spectrum",
    "tail_ratio",
]

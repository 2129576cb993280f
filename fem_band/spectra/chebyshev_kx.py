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
complex eigenproblem (LAPACK); the reported pairs are then polished by two steps
of inverse iteration (right and left) and the two-sided Rayleigh quotient.

Resolution (N unset). The search starts where the length scales say
(:func:`resolution_scales`: the critical layer (χ/k)^{1/3}, the density layer
|ω∞|/k, the wall's conduction length, at least the y-only default N = 48),
grows N by 1.5× to N_CAP = 400 and stops at the first two successive N whose
leading lists agree: by their QZ values first (no polishing in the search), then
by the polished values (only the ≤ nev + 1 members of those two lists). Where
even a lower bound on the N the leading modes need exceeds N_CAP/GROWTH (266, the
coarser of the search's last pair: both N must resolve them), k is refused
(InputError, the state's range of k stated) before any matrix is built.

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
from fem_band.physics.transport import linear_coefficients
from fem_band.physics.uniform import UniformState, accumulation_rate
from fem_band.spectra import chebyshev
from fem_band.spectra.result import Mode, Spectrum, count_holes, cut_at_accumulation, kind_of, sort_modes

#: an eigenvector whose top Chebyshev coefficients exceed this fraction of its peak is unresolved
TAIL_THRESHOLD = 1e-6
FIELDS = ("nu", "u", "v", "T")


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


def kx_pencil(state: UniformState | Base, kx: float, N: int = chebyshev.DEFAULT_N) -> KxPencil:
    """The collocation operator B⁻¹A of the module docstring (scaled unknowns) about a
    uniform state or any x-invariant :class:`Base` (variable coefficients: every
    product is collocated, every ∂y acts on the product)."""
    N = int(check_range("N", N, chebyshev.N_MIN, chebyshev.N_MAX, lo_open=False, hi_open=False))
    k = check_kx(kx)
    resolution_scales(state, k)  # refuses a k beyond the route's reach (and one whose k² overflows)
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


# ------------------------------------------------------------------ where N starts, where it stops
#: the automatic search's largest N: route 2's explicit-N cap (chebyshev.N_MAX = 400), a dense
#: complex matrix of 4N − 3 = 1597 rows (41 MB; the eigen-solve with vectors holds about four
#: such and the search keeps the previous resolution's: ≈ 250 MB, one eigen-solve ≈ 10 s)
N_CAP = chebyshev.N_MAX
#: the search's smallest N: the y-only route's own default (chebyshev.DEFAULT_N)
N_FLOOR = chebyshev.DEFAULT_N
#: successive N of the search grow by this factor (the last step is cut at N_CAP)
GROWTH = 1.5
#: N ≥ LAYER_CONST / sqrt(δ) for a layer of δ gap widths: a lower bound (measured over A, Ad, B,
#: ν 0.05–0.5, H 5–1000, k 1–1e4: the leading eigenvectors first pass the tail test at
#: N sqrt(δ) = 13.8 … 26, and none with N sqrt(δ) < 13.8 did); the search starts there (starting
#: at 14/sqrt(δ) ended higher: Ad, ν = 0.1, H = 100, k = 2 at N = 82, 123, 185 against 59, 89, 134)
LAYER_CONST = 10.0
#: the same for the wall (conduction) layer ℓ of the y-only problem (measured: A, H = 1000,
#: k = 1 first resolved at N sqrt(ℓ) = 9.3; Ad, H = 100: 11.8)
WALL_CONST = 8.0
#: the search compares QZ values (not polished): relative agreement, plus their rounding
#: eps (‖M_N‖₁ + ‖M_N'‖₁) — QZ errors grow like ‖M‖ ~ N⁴/H² (measured at most 0.1 eps‖M‖₁)
SEARCH_RTOL = 1e-6
#: ... and complete needs the polished values of the two N to agree to this, relative
#: (measured between N = 48 and 72: ≤ 6e-10; at N ≥ 240, H ≤ 5, rounding alone reaches 1e-9) …
CROSSCHECK_TOL = 1e-8
#: … or absolutely to this fraction of |ω∞| (the spectrum's own scale; eigenvalues near 0)
ABS_FLOOR = 1e-12


@dataclass(frozen=True)
class Scales:
    """The length scales, in gap widths, that set the resolution at wavenumber k.

    ``layer``: the thinner of the critical layer (χ/|k|)^{1/3} where advection −iky balances the
    largest diffusivity χ = max(μ0, ζ0 + μ0, κ0)/ν0, and the density layer |ω∞|/|k| (the mass
    equation has no diffusion: a mode within |ω∞| of the continuous spectrum ω∞ − iky varies on
    the distance over which −iky moves by |ω∞|, i.e. |ω∞|/2π wavelengths 2π/|k|); ``wall``: the
    conduction length sqrt(κ0/|μ_T − D_T|) of the y-only problem (∝ 1/H). For a non-uniform
    base the thinnest over the gap (local uniform coefficients at the base's densities).
    ``N_lower`` = LAYER_CONST/sqrt(layer) is a lower bound on the N the leading modes need."""

    layer: float
    wall: float
    N_lower: float
    N_start: int
    kx_max: float

    def as_dict(self) -> dict[str, float]:
        return {"layer": self.layer, "wall": self.wall, "N_lower": self.N_lower, "N_start": float(self.N_start)}


def resolution_scales(state: UniformState | Base, kx: float) -> Scales:
    """:class:`Scales` of ``state`` at ``kx``; InputError (exit 2) when even N_lower exceeds
    N_CAP/GROWTH (the coarser N of the search's last pair, which must resolve the leading
    modes as well as N_CAP for the search to complete): then no pair of N this route can
    afford resolves them and the search cannot complete (the answer is known
    to be out of reach, so it is refused before any matrix is built — also where k² would
    overflow), with the state's range of k stated."""
    k = abs(check_kx(kx))
    base = uniform_base(state) if isinstance(state, UniformState) else state
    nu = np.atleast_1d(np.asarray(base.profile(chebyshev.grid(N_FLOOR).y)["nu"], dtype=float))
    c = linear_coefficients(base.model, nu, base.e)
    H = float(base.H)
    chi = np.max(np.vstack([c.mu, c.visc, c.kappa]) / (c.nu0 * H * H), axis=0)
    w_inf = np.abs(np.asarray(accumulation_rate(base.model, nu, base.e), dtype=float))
    wall = float(np.min(np.sqrt(c.kappa / np.abs(c.src_theta)) / H))
    chi_min, w_min = float(np.min(chi)), float(np.min(w_inf))
    # the search completes only on two successive N that both resolve the leaders, and the
    # coarser of the last pair is at most N_CAP/GROWTH (266: the start is capped there, the
    # ladder ends 266, 400), so the reach is N_lower ≤ that, not N_lower ≤ N_CAP (measured:
    # A 0.05 5 at k = 5900, inside the former |kx| ≤ 5949, tried 266, 400 and resolved nothing).
    # The largest k whose layer is still ≥ δ* = (LAYER_CONST/n_pair)²:
    n_pair = int(N_CAP / GROWTH)
    d_star = (LAYER_CONST / n_pair) ** 2
    kx_max = min(chi_min / d_star**3, w_min / d_star if w_min > 0 else np.inf)
    if k == 0.0:
        layer = np.inf
    else:
        layer = (chi_min / k) ** (1.0 / 3.0)
        if w_min > 0:
            layer = min(layer, w_min / k)
    n_lower = LAYER_CONST / np.sqrt(layer)
    if n_lower > n_pair:
        raise InputError(
            f"kx = {kx:g} is outside the range the chebyshev route can reach at this state: |kx| <= {kx_max:.4g} "
            f"(its modes vary on {layer:.3g} of the gap, which needs N >= {n_lower:.3g}, more than N = {n_pair}, "
            f"the coarser of the two N that must agree below N_MAX = {N_CAP}; inside the range the N search "
            "says whether it resolved them)"
        )
    start = max(N_FLOOR, int(np.ceil(n_lower)), int(np.ceil(WALL_CONST / np.sqrt(wall))))
    start = min(start, n_pair)  # room for a second, finer N
    return Scales(layer=float(layer), wall=wall, N_lower=float(n_lower), N_start=start, kx_max=float(kx_max))


def ladder(n_start: int) -> list[int]:
    """The search's N: n_start, then ×GROWTH (rounded up) up to N_CAP, N_CAP last (a step
    that would end within 5 % of N_CAP ends at N_CAP instead: 266, 399, 400 is 266, 400)."""
    out = [int(n_start)]
    while out[-1] < N_CAP:
        nxt = min(int(np.ceil(GROWTH * out[-1])), N_CAP)
        out.append(N_CAP if nxt * 1.05 >= N_CAP else nxt)
    return out


# ------------------------------------------------------------------ one resolution, no polishing
@dataclass(frozen=True)
class _Attempt:
    """One N: the pencil and the QZ eigenpairs of the resolved candidates (QZ vectors' tails ≤
    TAIL_THRESHOLD), at most nev + 1, largest real part first; the unresolved ones met before
    the list was full; the list cut at ω∞ (``modes``, ``accumulation``) and its holes."""

    pencil: KxPencil
    values: np.ndarray
    vectors: np.ndarray
    tails: np.ndarray
    dropped: list[complex]
    w_inf: float
    norm: float
    modes: list[Mode]
    accumulation: float | None
    holes: int
    nev: int

    @property
    def full(self) -> bool:
        """nev resolved eigenvalues (or all down to ω∞) and none unresolved above them."""
        return (len(self.modes) >= self.nev or self.accumulation is not None) and self.holes == 0


def _w_inf(state: UniformState | Base, y: np.ndarray) -> float:
    if isinstance(state, UniformState):
        return float(accumulation_rate(state.model, state.nu, state.e))
    # the local accumulation rate's largest value over the gap
    return float(np.max(accumulation_rate(state.model, state.profile(y)["nu"], state.e)))


def _cut(
    values: list[complex], nev: int, w_inf: float, dropped: list[complex], errors: list[float] | None = None
) -> tuple[list[Mode], float | None, int, list[int]]:
    """Sorted, cut at ω∞ (the rule of every route), holes; and the kept ones' indices into
    ``values``. Each labelled by its value and error (:func:`~fem_band.spectra.result.kind_of`)."""
    err = errors if errors is not None else [0.0] * len(values)
    tagged = [Mode(w, None, kind_of(w, err[i])) for i, w in enumerate(values)]
    kept, acc = cut_at_accumulation(sort_modes(tagged), nev, w_inf, dropped)
    idx = [next(i for i, t in enumerate(tagged) if t is m) for m in kept]
    return kept, acc, count_holes(kept, dropped, w_inf), idx


def _lead(att: _Attempt, values: np.ndarray) -> np.ndarray:
    """The leading list (sorted, cut at ω∞) of an attempt's candidate ``values``."""
    return np.array([m.value for m in _cut(list(values), att.nev, att.w_inf, att.dropped)[0]], dtype=complex)


def _attempt(state: UniformState | Base, k: float, N: int, nev: int) -> _Attempt:
    p = kx_pencil(state, k, N)
    w, X = scipy.linalg.eig(p.M, check_finite=False)
    order = np.lexsort((-w.imag, -w.real))
    tails = _tail(p, X)
    keep: list[int] = []
    dropped: list[complex] = []
    for i in order:
        if len(keep) >= nev + 1:
            break
        if tails[i] <= TAIL_THRESHOLD:
            keep.append(int(i))
        else:
            dropped.append(complex(w[i]))
    w_inf = _w_inf(state, p.grid.y)
    vals = [complex(w[i]) for i in keep]
    modes, acc, holes, _ = _cut(vals, nev, w_inf, dropped)
    return _Attempt(
        pencil=p,
        values=np.array(vals, dtype=complex),
        vectors=X[:, keep],
        tails=tails[keep],
        dropped=dropped,
        w_inf=w_inf,
        norm=float(np.linalg.norm(p.M, 1)),
        modes=modes,
        accumulation=acc,
        holes=holes,
        nev=nev,
    )


def _match(a: np.ndarray, b: np.ndarray, pool: np.ndarray, rtol: float, floor: float) -> tuple[bool, list[float]]:
    """Whether every value of ``a`` has one of ``pool`` within rtol |a| + floor (and ``a``, ``b``
    are equally long); the distances."""
    if a.size != b.size:
        return False, []
    if a.size == 0:
        return True, []
    d = [float(np.min(np.abs(pool - x))) if pool.size else np.inf for x in a]
    return all(di <= rtol * abs(x) + floor for di, x in zip(d, a)), d


def _agree(
    a: np.ndarray, a_ext: np.ndarray, b: np.ndarray, b_ext: np.ndarray, rtol: float, floor: float
) -> tuple[bool, list[float]]:
    """Two leading lists agree: each member of one within tolerance of a candidate of the other
    (the candidates reach one beyond the list, so a conjugate-like pair whose members trade
    places at the cut still agrees). Returns the verdict and ``a``'s distances."""
    ok_a, d = _match(a, b, b_ext, rtol, floor)
    ok_b, _ = _match(b, a, a_ext, rtol, floor)
    return ok_a and ok_b, d


def _polished(att: _Attempt) -> tuple[np.ndarray, np.ndarray]:
    """The attempt's candidates polished (one dense LU each: at most nev + 1)."""
    vals, vecs = [], []
    for j, w in enumerate(att.values):
        wj, xj = _polish(att.pencil.M, complex(w), att.vectors[:, j])
        vals.append(wj)
        vecs.append(xj)
    return np.array(vals, dtype=complex), (np.array(vecs).T if vecs else att.vectors)


def _vector(p: KxPencil, x: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Physical eigenfunction on the nodes, max |ν'| = 1."""
    f = {kk: v[:, 0] for kk, v in p.physical(p.fields(x[:, None])).items()}
    j = int(np.argmax(np.abs(f["nu"])))
    sc = 1.0 / f["nu"][j] if abs(f["nu"][j]) > 0 else 1.0
    return {kk: (p.grid.y.copy(), v * sc) for kk, v in f.items()}


def _result(
    att: _Attempt,
    values: np.ndarray,
    vectors: np.ndarray,
    errors: list[float],
    vectors_wanted: bool,
    info: dict[str, Any],
    warnings_: list[str],
) -> Spectrum:
    """The Spectrum of one attempt's (polished) values: labels by each value's error
    (:func:`fem_band.spectra.result.kind_of`), cut at ω∞ again (polishing may reorder)."""
    modes, acc, holes, idx = _cut(list(values), att.nev, att.w_inf, att.dropped, errors)
    if vectors_wanted:
        modes = [Mode(m.value, None, m.kind, _vector(att.pencil, vectors[:, i])) for m, i in zip(modes, idx)]
    p = att.pencil
    info = {
        "kx": p.kx,
        "N": p.grid.N,
        "size": int(p.M.shape[0]),
        "dropped_unresolved": len(att.dropped),
        "max_tail": float(max((att.tails[i] for i in idx), default=float("nan"))),
        **info,
    }
    return Spectrum("chebyshev-kx", modes, att.nev, info=info, accumulation=acc, holes=holes, warnings=warnings_)


def _shortfall(att: _Attempt) -> str:
    """Why one N's list is not full."""
    if att.holes:
        return f"{att.holes} unresolved eigenvalue(s) above the resolved list at N = {att.pencil.grid.N}"
    n = att.pencil.grid.N
    return f"only {len(att.modes)} of {att.nev} eigenvalues resolved above the continuous spectrum at N = {n}"


def spectrum(
    state: UniformState | Base, kx: float, nev: int = 6, *, N: int | None = None, vectors: bool = False
) -> Spectrum:
    """The ``nev`` leading resolved eigenvalues of ``state`` at wavenumber ``kx``
    (largest real part first; ``vectors``: physical eigenfunctions on the nodes,
    max |ν'| = 1). Method "chebyshev-kx"; ``info`` has kx, N, unresolved counts.

    ``N`` given: that N alone (complete when its list is: nev resolved, none unresolved
    above them). ``N`` None, the search: from :func:`resolution_scales`' N_start (the k and
    H length scales, at least the y-only default) up by ×GROWTH to N_CAP (:func:`ladder`).
    At each N one dense eigen-solve and the tails of its QZ vectors, no polishing; it stops
    at the first N whose list and the previous N's are both full and agree to SEARCH_RTOL
    (plus the QZ rounding). Only then are the two lists' members polished (≤ nev + 1 each)
    and the result is complete if the polished values agree to CROSSCHECK_TOL (or
    ABS_FLOOR |ω∞|); else the search goes on. No such pair up to N_CAP: the last N's list,
    incomplete, with the reason. Why two N: a full list can still miss a leader (A, ν = 0.5,
    H = 150, k = 1: N = 48 missed one) and rounding grows like N⁴/H², so the search stops at
    the smallest N that agrees (A, ν = 0.05, H = 5, k = 0.1: N = 48 and 72; the former search
    asked 1e-10, which rounding forbids there from N ≈ 100 on, and went to N = 400).
    ``info``: N_tried, N_start, N_cap, scales, crosscheck (N2, max_rel_diff, tol).
    Beyond the state's range of k (:func:`resolution_scales`): InputError."""
    if isinstance(nev, bool) or int(nev) != nev or nev < 1:
        raise InputError(f"nev = {nev} is outside the allowed range nev >= 1 (integer)")
    nev = int(nev)
    k = check_kx(kx)
    if k == 0.0:
        if not isinstance(state, UniformState):
            raise InputError("kx = 0 about a non-uniform base: outside this route (no mass-mode border)")
        # the y-only route with its own N and its N + 8 cross-check when N is not given
        # (an explicit N is that N, also N = 0, which the y-only route refuses; not the default)
        n0 = chebyshev.DEFAULT_N if N is None else N
        sp0 = chebyshev.spectrum(state, nev, N=n0, vectors=vectors, crosscheck=8 if N is None else None)
        sp0.info["kx"] = 0.0
        return Spectrum("chebyshev-kx", sp0.modes, sp0.requested, sp0.info, sp0.accumulation, sp0.holes, sp0.warnings)
    sc = resolution_scales(state, k)
    if N is not None:
        att = _attempt(state, k, int(N), nev)
        vals, vecs = _polished(att)
        floor = ABS_FLOOR * abs(att.w_inf)
        errs = [max(abs(v - w), floor) for v, w in zip(vals, att.values)]
        return _result(att, vals, vecs, errs, vectors, {"scales": sc.as_dict()}, [])
    info: dict[str, Any] = {"N_tried": [], "N_start": sc.N_start, "N_cap": N_CAP, "scales": sc.as_dict()}
    prev: _Attempt | None = None
    why = ""
    for n in ladder(sc.N_start):
        att = _attempt(state, k, n, nev)
        info["N_tried"].append(n)
        if not att.full:
            why = _shortfall(att)
        elif prev is not None:
            done, why, out = _crosscheck(att, prev)
            if out is not None:
                info["crosscheck"] = out[3]
            if done and out is not None:
                return _result(att, out[0], out[1], out[2], vectors, info, [])
        prev = att
    assert prev is not None
    vals, vecs = _polished(prev)
    floor = ABS_FLOOR * abs(prev.w_inf)
    errs = [max(abs(v - w), floor) for v, w in zip(vals, prev.values)]
    tried = ", ".join(map(str, info["N_tried"]))
    warn = f"incomplete: {why or _shortfall(prev)} (N tried: {tried}; N_MAX = {N_CAP})"
    return _result(prev, vals, vecs, errs, vectors, info, [warn])


def _crosscheck(
    att: _Attempt, prev: _Attempt
) -> tuple[bool, str, tuple[np.ndarray, np.ndarray, list[float], dict[str, Any]] | None]:
    """Whether two full successive lists agree: their QZ values to SEARCH_RTOL plus the QZ
    rounding eps (‖M‖₁ + ‖M'‖₁) first (no polishing), then, only if they do, their polished
    values to CROSSCHECK_TOL or ABS_FLOOR |ω∞|. Returns the verdict, the reason if not, and
    once polished: the finer list's values, vectors, per-value errors (distance to the
    coarser's, at least the floor) and the ``crosscheck`` record."""
    eps = float(np.finfo(float).eps)
    n1, n2 = att.pencil.grid.N, prev.pencil.grid.N
    a, b = _lead(att, att.values), _lead(prev, prev.values)
    ok, _ = _agree(a, att.values, b, prev.values, SEARCH_RTOL, eps * (att.norm + prev.norm))
    if not ok:
        return False, f"N = {n2} and N = {n1} disagree on the leading eigenvalues (QZ values, {SEARCH_RTOL:g})", None
    va, xa = _polished(att)
    vb, _ = _polished(prev)
    la, lb = _lead(att, va), _lead(prev, vb)
    floor = ABS_FLOOR * abs(att.w_inf)
    ok, d = _agree(la, va, lb, vb, CROSSCHECK_TOL, floor)
    worst = max((di / max(abs(x), 1e-300) for di, x in zip(d, la)), default=0.0)
    record = {"N2": n2, "max_rel_diff": worst, "tol": CROSSCHECK_TOL, "abs_floor": floor}
    errs = [max(float(np.min(np.abs(vb - v))) if vb.size else 0.0, floor) for v in va]
    why = "" if ok else f"the polished eigenvalues of N = {n2} and N = {n1} differ by {worst:.1e} (relative)"
    return ok, why, (va, xa, errs, record)


__all__ = [
    "CROSSCHECK_TOL",
    "N_CAP",
    "Base",
    "KxPencil",
    "Scales",
    "check_kx",
    "kx_pencil",
    "ladder",
    "resolution_scales",
    "spectrum",
    "uniform_base",
]

"""Landau coefficients of the shear-banding bifurcation (docs/landau.md): the amplitude
equation of mode n of uniform shear, from the one residual.

About uniform shear U0 at (ν̄, H) the state near the stationary mode n is expanded as

    U = U0 + A q1 + A² q2 + A³ q3 + …,   dA/dt = c A + b A² + a3 A³ + a4 A⁴ + a5 A⁵,

(Stuart–Watson amplitude expansion at the given point; at H = H_n it is the
centre-manifold reduction). Putting U(A), U_t = (dA/dt) dU/dA into the residual
F(U, U_t; W) of :func:`fem_band.physics.forms.residual` and collecting A^k:

    (A − k c B) q_k = g_k B q1 + R_k,      g_1 = c, g_2 = b, g_3 = a3, …

with A = −∂F/∂U and B = ∂F/∂U_t (the pencil of :mod:`fem_band.spectra.fem.pencil`)
and R_k the A^k Taylor coefficient of F along the known part of the path,
U0 + Σ_{j<k} A^j q_j with rates Σ_{j≤k} A^j ρ_j (ρ_j of the lower orders). R_k is
(1/k!) times the k-th ``ufl.derivative`` of the one residual in a scalar amplitude
variable (a DG0 Function set to 0 after): the second, third, … Fréchet derivatives
of F composed with the path by UFL's chain rule, no hand-written expansion.

* q1: the right eigenvector of mode n (SLEPc shift-and-invert on the bordered,
  scaled pencil), scaled to the **convention**: the cos(nπ(y + ½)) coefficient
  of its density part is ν̄ (so ν = ν̄ (1 + A cos(nπ(y + ½))) + O(A²)).
* q1*: the left eigenvector, SLEPc on the transposed pencil (same shift).
* solvability: g_k = −⟨q1*, R_k⟩ / ⟨q1*, B q1⟩ (the only g_k for which the
  correction can be B-orthogonal to the adjoint).
* the correction q_k: the linear problem bordered twice — by the mass constraint
  ∫ν_k dy = 0 (mass conserved at every order: the mean density stays ν̄) and by
  ⟨q1*, B q_k⟩ = 0 (the corrections orthogonal to the adjoint) — solved by PETSc LU.
  The two multipliers of the border must come out zero (the forcing has no mass
  and no adjoint component); their sizes are reported as checks.
* dc/dH: the first-order perturbation of the eigenvalue, ⟨q1*, ∂_H(A − c B) q1⟩ /
  ⟨q1*, B q1⟩, where ∂_H is ``ufl.derivative`` of the linearised residual in H (a
  DG0 Function) and in the base temperature T0(H) = f2/(f5 H²).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse as sp
import ufl

from fem_band.banded.steady import solve_sparse
from fem_band.core.cache import Memo
from fem_band.core.compat import PETSc, dolfinx
from fem_band.core.errors import ConvergenceError, InputError
from fem_band.physics.forms import residual
from fem_band.physics.models import Model, get_model
from fem_band.physics.uniform import UniformState, accumulation_rate, neutral_gap
from fem_band.spectra.analytic import mode_eigenvalues
from fem_band.spectra.fem.eigen import StabilitySolver
from fem_band.spectra.fem.pencil import Pencil
from fem_band.spectra.fem.resolution import DEFAULT_DEGREE, Resolution, uniform_resolution
from fem_band.spectra.fem.sinvert import RealShiftSolver, SlepcSettings

if TYPE_CHECKING:
    from fem_band.banded.hopf import HopfResult

fem = dolfinx.fem

#: orders of the expansion the code computes (3: c, b, a3; 5: also a4, a5)
ORDERS = (3, 5)
#: |b| below this fraction of the rate scale |a3| + |c| + |dc/dlnH| is zero (the
#: reflection-symmetric case): rounding gives ~1e-12 of it, a broken symmetry ≥ 1e-3
SYMMETRIC_B = 1e-8
#: the eigenvalue SLEPc returns must match the labelled one to this fraction of the rate scale
MATCH_TOL = 1e-7

#: the fold of the quintic is reported only where the linear c(H) that maps it to H is
#: right there to this fraction of c_fold − c (checked against c(H) of the dispersion relation)
FOLD_LINEAR_TOL = 0.1
#: mode n's default mesh gives it at least this many nodes per wavelength (the mode-1
#: eigenvalue is mislabelled below ~18, docs/landau.md)
NODES_PER_WAVELENGTH = 32

CONVENTION = (
    "A is the amplitude of the eigenfunction q1 whose density part has cos(n pi (y + 1/2)) coefficient nu_bar "
    "(nu = nu_bar (1 + A cos(n pi (y + 1/2))) + O(A^2), A > 0: density excess at the wall y = -1/2); "
    "the corrections q_k (k >= 2) carry no mass (integral of nu_k = 0) and are B-orthogonal to the adjoint "
    "eigenfunction; dA/dt = c A + b A^2 + a3 A^3 + a4 A^4 + a5 A^5 (rates in units of the shear rate)"
)


def _cplx(z: complex) -> dict[str, float]:
    return {"real": float(np.real(z)), "imag": float(np.imag(z))}


@dataclass(frozen=True)
class Expansion:
    """The amplitude expansion at one point: coefficients g_k (g[1] = c, g[2] = b, …),
    the eigenvector and corrections q_k (field dof values, index k), the density dofs
    and their y,
    dc/dH, and the checks (per order: the mass and adjoint multipliers of the
    bordered solve, relative to the forcing)."""

    g: dict[int, float]
    q: dict[int, np.ndarray]
    nu_dofs: np.ndarray
    nu_y: np.ndarray
    c_H: float
    checks: dict[str, float]


@dataclass
class LandauResult:
    """The amplitude equation of mode ``n`` of uniform shear and what it predicts."""

    model: str
    nu: float
    H: float
    e: float
    n: int
    order: int
    H_n: float
    c: float
    c_H: float
    b: float
    a3: float
    a4: float | None
    a5: float | None
    kind: str
    amplitude_branch: float | None
    amplitude_equilibrium: float | None
    amplitude_threshold: float | None
    nu_deviation_predicted: float | None
    H_fold_predicted: float | None
    cells: int
    degree: int
    checks: dict[str, float] = field(default_factory=dict)
    #: what the numbers do not say by themselves (e.g. no bifurcation of this mode at ν̄)
    note: str | None = None
    #: (y, ν) of the predicted banded state at ``amplitude_branch`` (density nodes along
    #: the gap, ascending), None without a branch; not in the JSON
    nu_profile: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False)
    #: every nonzero real equilibrium of the truncated equation: A, stable, physical
    #: (its predicted density within (0, ν_lim)); only physical ones are reported above
    equilibria: list[dict[str, Any]] = field(default_factory=list)
    convention: str = CONVENTION

    def as_dict(self) -> dict[str, Any]:
        """The JSON object of ``fem-band landau --json``."""
        return {
            "model": self.model,
            "nu": self.nu,
            "H": self.H,
            "e": self.e,
            "mode": self.n,
            "order": self.order,
            "H_n": self.H_n,
            "c": _cplx(self.c),
            "dc_dH": self.c_H,
            "b": _cplx(self.b),
            "a3": _cplx(self.a3),
            "a4": None if self.a4 is None else _cplx(self.a4),
            "a5": None if self.a5 is None else _cplx(self.a5),
            "kind": self.kind,
            "amplitude_branch": self.amplitude_branch,
            "amplitude_equilibrium": self.amplitude_equilibrium,
            "amplitude_threshold": self.amplitude_threshold,
            "nu_deviation_predicted": self.nu_deviation_predicted,
            "H_fold_predicted": self.H_fold_predicted,
            "equilibria": self.equilibria,
            "note": self.note,
            "convention": self.convention,
            "resolution": {"cells": self.cells, "degree": self.degree},
            "checks": self.checks,
            "complete": True,
        }


class LandauSolver:
    """The amplitude expansion of one model on one mesh and degree.

    The eigenproblem is the :class:`~fem_band.spectra.fem.eigen.StabilitySolver`'s
    (its space, base Function, pencil and mode labels); the forcing forms R_k are
    compiled once per order on the same space."""

    def __init__(self, model: Model, *, cells: int, degree: int = DEFAULT_DEGREE, prefix: str = "fem_band_"):
        self.model = model  # resolved by landau() (names are resolved once, at the entry)
        self.eig = StabilitySolver(self.model, cells=cells, degree=degree, prefix=prefix)
        self.degree, self.cells = self.eig.degree, self.eig.cells
        V, msh = self.eig.V, self.eig.mesh
        R0 = fem.functionspace(msh, ("DG", 0))
        self._amp = fem.Function(R0, name="amplitude")
        self._one = fem.Function(R0, name="one")
        self._one.x.array[:] = 1.0
        self._Hf = fem.Function(R0, name="H")
        self._Q = {j: fem.Function(V, name=f"q{j}") for j in range(1, 6)}
        self._P = {j: fem.Function(V, name=f"rate{j}") for j in range(1, 6)}
        self._dU0 = fem.Function(V, name="dU0_dH")
        self._W = ufl.TestFunction(V)
        self._forms: dict[int, Any] = {}
        self._cH_form: Any = None
        self._cos_form: Any = None
        self._qf = fem.Function(V, name="q")
        self._nf = fem.Constant(msh, np.asarray(1.0, dtype=PETSc.ScalarType))
        lay = self.eig.layout
        self._nu_dofs = np.asarray(lay.dofs[0])
        self._adjoint_eps = RealShiftSolver(prefix + "landau_adjoint_", SlepcSettings())
        self._right_eps = RealShiftSolver(prefix + "landau_", SlepcSettings())
        q0 = ufl.TestFunction(V)[0]
        self._mass_vec = fem.assemble_vector(fem.form(q0 * ufl.dx)).array.copy()

    # ----------------------------------------------------------------- forms
    def _residual(self, nq: int, nrate: int) -> Any:
        """F along the amplitude path U0 + Σ_{j≤nq} a^j q_j, rates Σ_{j≤nrate} a^j ρ_j."""
        a, U0 = self._amp, self.eig.U0
        U = U0 + sum((a**j * self._Q[j] for j in range(1, nq + 1)), ufl.as_vector([0.0] * 4))
        Ut = sum((a**j * self._P[j] for j in range(1, nrate + 1)), ufl.as_vector([0.0] * 4))
        W = self._W
        return residual(
            self.model,
            [U[i] for i in range(4)],
            [Ut[i] for i in range(4)],
            [W[i] for i in range(4)],
            self._Hf,
            self.eig.e,
            self.eig.quadrature_degree,
        )

    def forcing_form(self, k: int) -> Any:
        """The compiled linear form R_k = (1/k!) d^k F/da^k at a = 0 (``ufl.derivative`` k times)."""
        if k not in self._forms:
            F = self._residual(k - 1, k)
            for _ in range(k):
                F = ufl.derivative(F, self._amp, self._one)
            F = ufl.replace(F, {self._amp: ufl.as_ufl(0.0)})
            self._forms[k] = fem.form((1.0 / math.factorial(k)) * F)
        return self._forms[k]

    def _dc_dH_form(self) -> Any:
        """d/dH of the linearised residual (−A + c B) q1 (c held fixed): ``ufl.derivative``
        in H and in the base state along dU0/dH."""
        if self._cH_form is None:
            L1 = ufl.derivative(self._residual(1, 1), self._amp, self._one)
            dL = ufl.derivative(L1, self._Hf, self._one) + ufl.derivative(L1, self.eig.U0, self._dU0)
            self._cH_form = fem.form(ufl.replace(dL, {self._amp: ufl.as_ufl(0.0)}))
        return self._cH_form

    # ------------------------------------------------------------ eigenpairs
    def mode(self, state: UniformState, n: int) -> tuple[float, np.ndarray, np.ndarray, Pencil]:
        """(c, q1, q1*, pencil): the stationary mode n's eigenvalue and its right and left
        eigenvectors (field dofs, arbitrary scale) at ``state``."""
        c_exact, nev = self._analytic_mode(state, n)
        spec = self.eig.spectrum(state, nev)
        cands = [m for m in spec.modes if m.n == n and m.kind == "stationary"]
        if not cands:
            raise ConvergenceError(
                f"mode {n} (stationary, c = {c_exact:.6g} from the dispersion relation) is not among the "
                f"{len(spec.modes)} leading eigenvalues of the FEM spectrum at nu = {state.nu:g}, H = {state.H:g} "
                f"({self.cells} cells, degree {self.degree}): a finer mesh (--cells) may resolve it"
            )
        m = min(cands, key=lambda m: abs(m.value - c_exact))
        scale = self.eig.rate_scale
        c = float(m.value.real)
        pencil = self.eig.pencil()
        target = c + 1e-3 * scale  # near c, never exactly on it (the shifted matrix stays regular)
        what = f"mode {n} of model {self.model.name}"
        right = self._right_eps.solve(pencil, 1, target, what)
        pt = Pencil(
            pencil.A.T.tocsr(), pencil.B.T.tocsr(), pencil.col_scale, pencil.row_scale, None, pencil.pattern, True
        )
        left = self._adjoint_eps.solve(pt, 1, target, what + " (adjoint)")
        vecs = []
        for eigs in (right, left):
            w, v = min(eigs.pairs, key=lambda p: abs(p[0] - c))
            if abs(w - c) > MATCH_TOL * scale:
                raise ConvergenceError(f"SLEPc's eigenvalue {w:.10g} near the shift is not mode {n}'s ({c:.10g})")
            v = v / v[np.argmax(np.abs(v))]
            vecs.append(np.real(v))
        return c, vecs[0], vecs[1], pencil

    def _analytic_mode(self, state: UniformState, n: int) -> tuple[float, int]:
        """(c, nev): mode n's stationary eigenvalue from the dispersion relation of uniform
        shear (:func:`fem_band.spectra.analytic.mode_eigenvalues`), and how many leading
        eigenvalues the FEM spectrum must hold to contain it (every root of the modes
        0 … the mesh's resolvable ones at or above it, plus two). Far above H_n mode n
        is not among the few leading ones (at H = 27 H_1 modes 2 … 26 grow faster than
        mode 1). Refused (ConvergenceError, exit 3) with the reason where mode n is no
        stationary mode to expand: it is travelling (a complex pair above every real
        root of mode n that lies above ω∞), or every eigenvalue of mode n lies below the
        accumulation point ω∞, where the FEM spectrum is cut."""
        w = np.asarray(mode_eigenvalues(self.model, state.nu, state.H, state.e, n))
        if not np.all(np.isfinite(w)):
            raise ConvergenceError(f"the dispersion relation of mode {n} has no finite roots at nu = {state.nu:g}")
        tol = 1e-9 * max(1.0, float(np.max(np.abs(w))))
        w_inf = float(accumulation_rate(self.model, state.nu, state.e))
        stationary = [float(x.real) for x in w if abs(x.imag) <= tol and x.real > w_inf]
        where = f"at nu = {state.nu:g}, H = {state.H:g}, e = {state.e:g}"
        if not stationary:
            lead = w[np.argmax(w.real)]
            if abs(lead.imag) > tol and lead.real > w_inf:
                raise ConvergenceError(
                    f"mode {n} is travelling {where} (eigenvalue {lead.real:.6g} {lead.imag:+.6g}i; no real "
                    f"eigenvalue above the accumulation point w_inf = {w_inf:.6g}): the amplitude expansion "
                    "covers stationary modes only"
                )
            raise ConvergenceError(
                f"every eigenvalue of mode {n} lies below the accumulation point w_inf = {w_inf:.6g} of the "
                f"spectrum {where} (its largest {lead.real:.6g}): no slow mode to expand (the FEM spectrum is "
                "cut at w_inf)"
            )
        c = min(stationary, key=abs)
        travelling = [x for x in w if abs(x.imag) > tol and x.real > c]
        if travelling:  # the slow dynamics of mode n is the travelling pair's, not this root's
            lead = max(travelling, key=lambda x: x.real)
            raise ConvergenceError(
                f"mode {n} is travelling {where}: its eigenvalue {lead.real:.6g} {abs(lead.imag):+.6g}i decays more "
                f"slowly than its stationary one {c:.6g}: the amplitude expansion covers stationary modes only"
            )
        nmax = max(int(self.cells * self.degree / np.pi), n)
        roots = np.asarray(mode_eigenvalues(self.model, state.nu, state.H, state.e, np.arange(0, nmax + 1.0)))
        above = int(np.count_nonzero(roots.real >= c - 1e-6 * abs(c) - 1e-14))
        return c, max(3, above + 2)

    def cos_coefficient(self, q: np.ndarray, n: int) -> float:
        """2 ∫ ν cos(nπ(y + ½)) dy of the density part of the field dofs q (the FE
        interpolant against the exact cosine, Gauss quadrature of degree 2p + 8)."""
        if self._cos_form is None:
            self._cos_form = fem.form(
                self._qf[0]
                * ufl.cos(self._nf * np.pi * (ufl.SpatialCoordinate(self.eig.mesh)[0] + 0.5))
                * ufl.dx(metadata={"quadrature_degree": 2 * self.degree + 8})
            )
        self._qf.x.array[:] = q
        self._nf.value = np.asarray(float(n), dtype=PETSc.ScalarType)
        return 2.0 * float(np.real(fem.assemble_scalar(self._cos_form)))

    # ------------------------------------------------------------- expansion
    def expand(self, state: UniformState, n: int, order: int, q1: Any = None, q1adj: Any = None) -> Expansion:
        """The expansion of mode n at ``state`` to ``order`` (3 or 5). ``q1``, ``q1adj``:
        eigenvectors to use instead of SLEPc's (any scale; the convention is applied
        here): the normalisation test passes rescaled ones."""
        c, r, adj, pencil = self.mode(state, n)
        r = r if q1 is None else np.asarray(q1, dtype=float)
        adj = adj if q1adj is None else np.asarray(q1adj, dtype=float)
        r = r * (state.nu / self.cos_coefficient(r, n))
        R, S, keep = pencil.row_scale, pencil.col_scale, pencil.pattern.keep
        nf = pencil.fields
        x1 = r / S
        y1 = adj / R
        Bs = pencil.B[:nf, :nf]
        Bx1 = Bs @ x1
        norm = float(y1 @ Bx1)
        if norm == 0.0:
            raise ConvergenceError("the adjoint is B-orthogonal to the eigenvector (a degenerate mode)")
        self._Hf.x.array[:] = state.H
        for j in self._Q:
            self._Q[j].x.array[:] = 0.0
            self._P[j].x.array[:] = 0.0
        g: dict[int, float] = {1: c}
        q: dict[int, np.ndarray] = {1: r}
        checks: dict[str, float] = {}
        # dc/dH by first-order perturbation of the eigenvalue
        self._Q[1].x.array[:] = r
        self._P[1].x.array[:] = c * r
        self._dU0.x.array[:] = 0.0
        self._dU0.x.array[self.eig.layout.dofs[3]] = -2.0 * state.T0 / state.H
        dL = fem.assemble_vector(self._dc_dH_form()).array
        c_H = float(-(adj @ dL) / norm)
        border_col = np.concatenate([Bx1, [0.0]])
        border_row = np.concatenate([Bs.T @ y1, [0.0]])
        for k in range(2, order + 1):
            # rates: ρ_j = Σ_{m=1}^{j} g_m (j − m + 1) q_{j−m+1}; at order k the known part (1 < m < k)
            self._Q[k - 1].x.array[:] = q[k - 1]
            self._P[k - 1].x.array[:] = sum(g[m] * (k - m) * q[k - m] for m in range(1, k))
            self._P[k].x.array[:] = sum((g[m] * (k - m + 1) * q[k - m + 1] for m in range(2, k)), np.zeros(nf))
            Rk = fem.assemble_vector(self.forcing_form(k)).array.copy()
            g[k] = float(-(adj @ Rk) / norm)
            rhs = keep * R * Rk + g[k] * Bx1
            K = sp.bmat(
                [
                    [pencil.A - k * c * pencil.B, sp.csr_matrix(border_col[:, None])],
                    [sp.csr_matrix(border_row[None, :]), None],
                ],
                format="csr",
            )
            sol = solve_sparse(K, np.concatenate([rhs, [0.0, 0.0]]), prefix="fem_band_landau_correction_")
            q[k] = S * sol[:nf]
            size = float(np.max(np.abs(rhs))) or 1.0
            checks[f"order{k}_mass_multiplier"] = float(abs(sol[nf]) / size)
            checks[f"order{k}_adjoint_multiplier"] = float(abs(sol[nf + 1]) / size)
            checks[f"order{k}_mass"] = float(abs(self._mass_vec @ q[k]) / max(np.max(np.abs(q[k])), 1e-300))
        return Expansion(g, q, self._nu_dofs, self.eig.layout.coords[0], c_H, checks)

    def release(self) -> None:
        self._right_eps.release()
        self._adjoint_eps.release()


# ------------------------------------------------------------------ predictions
def _equilibria(g: dict[int, float], order: int) -> list[tuple[float, bool]]:
    """Nonzero real equilibria A of dA/dt = Σ_{k≤order} g_k A^k, each with its stability."""
    coeffs = [g.get(k, 0.0) for k in range(order, 0, -1)]  # A^{order-1} … A^0 of the reduced polynomial
    while coeffs and coeffs[0] == 0.0:
        coeffs.pop(0)
    if len(coeffs) < 2:
        return []
    roots = np.roots(coeffs)
    out = []
    for z in roots:
        if abs(z.imag) > 1e-9 * max(abs(z), 1.0) or abs(z) == 0.0:
            continue
        A = float(z.real)
        slope = sum(k * g.get(k, 0.0) * A ** (k - 1) for k in range(1, order + 1))
        out.append((A, bool(slope < 0.0)))
    return sorted(out, key=lambda t: (abs(t[0]), -t[0]))


def cells_for_landau_mode(n: int, degree: int) -> int:
    """The fewest cells that give mode n :data:`NODES_PER_WAVELENGTH` nodes per wavelength
    at ``degree`` (the wavelength of mode n is 2/n of the gap)."""
    return int(math.ceil(NODES_PER_WAVELENGTH * n / (2.0 * degree)))


def mode_resolution(state: UniformState, n: int, degree: int | None, cells: int | None) -> Resolution:
    """The resolution of mode n's expansion at ``state``: the given degree and cells, else
    the uniform-state rule, which resolves the leading modes, raised to what mode n needs
    (:func:`cells_for_landau_mode`); shared by the stationary and the Hopf expansion."""
    res = uniform_resolution(state.H, state.e, degree, cells)
    if cells is None:
        res = uniform_resolution(state.H, state.e, res.degree, max(res.cells, cells_for_landau_mode(n, res.degree)))
    return res


def quintic_fold(
    c: float,
    c_H: float,
    a3: float,
    a5: float,
    H: float,
    physical: Callable[[float], bool],
    rate_at: Callable[[float, float], float],
    lim: float,
) -> tuple[float | None, str | None]:
    """The gap of the fold that the quintic dA/dt = c A + a3 A³ + a5 A⁵ implies (c the
    growth rate, real; for a travelling mode the real parts and A = |A|): where a3 and a5
    have opposite signs the branch c = −a3 A² − a5 A⁴ turns at A² = −a3/(2 a5),
    c_fold = a3²/(4 a5), mapped to the gap by the local dc/dH. With the reason (a note)
    where it is not reported: its predicted density leaves (0, ν_lim) (``physical``
    false at A_fold), the linear c(H) puts it at no gap, or c(H) is not linear over
    [H, H_fold] to :data:`FOLD_LINEAR_TOL` (``rate_at(H_fold, c_fold)``: the eigenvalue
    there, from the dispersion relation; not finite where the mode has none, e.g. the Hopf
    pair's NaN where it is no pair: not reported either). Shared by the stationary and the
    Hopf expansion."""
    if a5 == 0.0 or not -a3 / (2 * a5) > 0:
        return None, None
    c_fold = a3**2 / (4.0 * a5)
    A_fold = math.sqrt(-a3 / (2 * a5))
    H_fold = float(H + (c_fold - c) / c_H)
    if not physical(A_fold):  # as for the equilibria: no state of the flow there
        return None, (
            f"the quintic's fold at A = {A_fold:.6g} (H = {H_fold:.6g}) is not reported: its predicted "
            f"density leaves (0, {lim:g}) (beyond the expansion's reach)"
        )
    if H_fold <= 0.0:  # the linear c(H) extrapolated beyond any gap: no fold near onset
        return None, None
    c_at = rate_at(H_fold, c_fold)
    if not math.isfinite(c_at):  # e.g. a travelling pair that is no pair at H_fold (NaN)
        return None, (
            f"the quintic's fold (c = {c_fold:.6g}, H = {H_fold:.6g} by the local dc/dH) is not reported: "
            f"the mode has no such eigenvalue there, so c(H) is not linear over [H, H_fold]"
        )
    if not abs(c_at - c_fold) <= FOLD_LINEAR_TOL * abs(c_fold - c):
        return None, (
            f"the quintic's fold (c = {c_fold:.6g}, H = {H_fold:.6g} by the local dc/dH) is not reported: "
            f"the eigenvalue there is {c_at:.6g}, so c(H) is not linear over [H, H_fold]"
        )
    return H_fold, None


def landau(
    model: Model | str,
    nu: float,
    H: float,
    e: float = 0.9,
    *,
    mode: int = 1,
    order: int = 3,
    cells: int | None = None,
    degree: int | None = None,
    solver: LandauSolver | None = None,
    travelling: bool = False,
) -> LandauResult | HopfResult:
    """The amplitude equation of mode ``mode`` of uniform shear at (ν̄, H, e) to ``order``
    (3 or 5), and its predictions (module docstring; docs/landau.md). Where a travelling
    pair carries mode n's slow dynamics, the Stuart–Landau (Hopf) normal form instead
    (:func:`fem_band.banded.hopf.landau_hopf`, a :class:`~fem_band.banded.hopf.HopfResult`);
    ``travelling=True`` asks for mode n's travelling pair even where its stationary root
    decays more slowly (a secondary Hopf point)."""
    m = get_model(model)
    state = UniformState(m, nu, H, e)
    if isinstance(mode, bool) or not isinstance(mode, int | np.integer) or not 1 <= int(mode) <= 100:
        raise InputError(f"mode = {mode!r} is outside the allowed range [1, 100] (an integer)")
    if order not in ORDERS:
        raise InputError(f"order = {order!r} is not one of: 3, 5")
    n = int(mode)
    from fem_band.banded.hopf import HopfSolver, hopf_solver_for, landau_hopf, travelling_root

    root = travelling_root(m, state, n, force=bool(travelling))
    if travelling and root is None:
        raise ConvergenceError(
            f"mode {n} has no travelling pair above the accumulation point at nu = {state.nu:g}, H = {state.H:g}, "
            f"e = {state.e:g} (dispersion relation): nothing to expand with --travelling"
        )
    if root is not None:  # a travelling pair carries mode n's slow dynamics: the Hopf normal form
        hs = solver if isinstance(solver, HopfSolver) else None
        if solver is not None and hs is None:
            hs = hopf_solver_for(m, solver.cells, solver.degree)  # cached and bounded, as every solver
        return landau_hopf(m, state, n, int(order), root, cells=cells, degree=degree, solver=hs)
    if solver is None:
        res = mode_resolution(state, n, degree, cells)
        solver = solver_for(m, res.cells, res.degree)
    ex = solver.expand(state, n, order)
    g = ex.g
    c, b, a3 = g[1], g[2], g[3]
    H_n = float(neutral_gap(m, state.nu, state.e, n))
    rate = abs(a3) + abs(c) + abs(ex.c_H) * state.H
    symmetric = abs(b) <= SYMMETRIC_B * rate
    gg = dict(g)
    if symmetric:
        gg[2] = 0.0
        if order >= 5:
            gg[4] = 0.0
    kind = "transcritical" if not symmetric else ("supercritical" if a3 < 0 else "subcritical")
    eq = _equilibria(gg, order)
    if symmetric:  # ±A are one state and its mirror image: report A > 0 (the convention's sign)
        eq = [(A, s) for A, s in eq if A > 0]

    def density(A: float) -> np.ndarray:
        return state.nu + sum(A**k * ex.q[k][ex.nu_dofs] for k in range(1, order + 1))

    # an equilibrium whose predicted density leaves (0, ν_lim) is no state of the flow:
    # the truncated polynomial extrapolated far beyond its range (listed, not used)
    lim = float(m.nu_limit)

    def _physical(nu_pred: np.ndarray) -> bool:
        return bool(nu_pred.min() > 0.0 and nu_pred.max() < lim)

    physical = {A: _physical(density(A)) for A, _ in eq}
    listed = [{"A": A, "stable": s, "physical": physical[A]} for A, s in eq]
    eq = [(A, s) for A, s in eq if physical[A]]
    stable = [A for A, s in eq if s]
    unstable = [A for A, s in eq if not s]
    branch = eq[0][0] if eq else None
    equilibrium = stable[0] if stable else None
    threshold = unstable[0] if (unstable and c < 0) else None
    deviation, profile = None, None
    if branch is not None:
        nu_pred = density(branch)
        deviation = float(np.max(np.abs(nu_pred - state.nu)))
        order_y = np.argsort(ex.nu_y)
        profile = (ex.nu_y[order_y], nu_pred[order_y])
    notes = []
    if not math.isfinite(H_n):
        notes.append(
            f"mode {n} is stable at every gap at nu = {state.nu:g} (no H_{n}): no bifurcation here; "
            "kind gives only the sign of a3 of the damped mode"
        )
    dropped = [d["A"] for d in listed if not d["physical"]]
    if dropped:
        notes.append(
            "equilibria of the truncated equation at A = "
            + ", ".join(f"{A:.6g}" for A in dropped)
            + f" are not reported: their predicted density leaves (0, {lim:g}) (beyond the expansion's reach)"
        )
    H_fold = None
    a4 = g.get(4) if order >= 5 else None
    a5 = g.get(5) if order >= 5 else None
    if order >= 5 and symmetric and a5 is not None:

        def rate_at(H_f: float, c_fold: float) -> float:  # c(H) of uniform shear in closed form
            w_f = np.asarray(mode_eigenvalues(m, state.nu, H_f, state.e, n))
            real = [float(x.real) for x in w_f if abs(x.imag) <= 1e-9 * max(1.0, abs(x))]
            return min(real, key=lambda x: abs(x - c_fold)) if real else math.inf

        H_fold, why = quintic_fold(c, ex.c_H, a3, a5, state.H, lambda A: _physical(density(A)), rate_at, lim)
        if why:
            notes.append(why)
    return LandauResult(
        model=m.name,
        nu=state.nu,
        H=state.H,
        e=state.e,
        n=n,
        order=int(order),
        H_n=H_n,
        c=c,
        c_H=ex.c_H,
        b=b,
        a3=a3,
        a4=a4,
        a5=a5,
        kind=kind,
        amplitude_branch=branch,
        amplitude_equilibrium=equilibrium,
        amplitude_threshold=threshold,
        nu_deviation_predicted=deviation,
        H_fold_predicted=H_fold,
        cells=solver.cells,
        degree=solver.degree,
        checks=ex.checks,
        equilibria=listed,
        nu_profile=profile,
        note="; ".join(notes) or None,
    )


#: the solvers of :func:`solver_for` (bounded, evicted ones released: fem_band.core.cache)
_SOLVERS: Memo[tuple[str, int, int], LandauSolver] = Memo("landau-solvers")


def solver_for(model: Model, cells: int, degree: int) -> LandauSolver:
    """A cached :class:`LandauSolver` of (model, cells, degree) (forms compile once)."""
    return _SOLVERS.get_or_make(
        (model.name, int(cells), int(degree)),
        lambda: LandauSolver(model, cells=cells, degree=degree),
        valid=lambda s: bool(s.model == model),
    )


__all__ = ["CONVENTION", "ORDERS", "Expansion", "LandauResult", "LandauSolver", "landau", "quintic_fold", "solver_for"]

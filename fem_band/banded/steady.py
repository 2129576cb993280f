"""Steady shear-banded states (docs/physics.md §6): the one residual with ∂t = 0 and v = 0, by PETSc SNES.

Why the first integrals. With v = 0 the steady y-momentum equation says
(p)' = 0 and the x-momentum equation (μ u')' = 0: p = f1(ν)T ≡ P and
μ u' ≡ S are constants of the gap. Imposing them in Galerkin form (as this
module did before) makes them constant only to discretisation accuracy
(1e-9 at H = 50, 1e-6 at H = 125 on the default mesh). Here they are
*eliminated* instead, so that they hold exactly at every point:

    T  = P / f1(ν)                       (p = f1 T = P identically)
    u' = S / μ(ν, T),   μ = f2 √T / H    (μ u' = S identically)

with P = exp(π) and S = exp(σ) global unknowns. T > 0 by construction and
T → 0 by itself in a crystalline zone where f1 → ∞. The velocity is not an
unknown any more: no slip u(±1/2) = ±1/2 becomes the global constraint

    ∫_{−1/2}^{1/2} S/μ dy = 1,

and u(y) = −1/2 + ∫_{−1/2}^{y} S/μ is reconstructed by quadrature (the
Evaluator of :mod:`.evaluate`) for output and stability.

Unknowns and equations. The one field left is s (ν = ν_lim·sigmoid(s), so
0 < ν < ν_lim whatever Newton does; ν_lim is the model's limit density, ν_m
or ν_μ for C, D) in *continuous* P_p with Gauss–Lobatto–Legendre nodes: ν must
be H¹ now, because the heat flux κ T' = −κ P f1'(ν) ν'/f1² involves ν'. The
equations are

* the steady energy balance in weak form, for every test r ∈ P_p,
  ∫ κ T' r' − (μ u'² − D) r dy = 0, μ u'² = S²/μ, zero heat flux natural —
  :func:`fem_band.physics.forms.steady_reduced_residual`, the energy row of
  the one residual on the reduced state (laws from
  :func:`fem_band.physics.transport.reduced_steady`);
* the mass constraint ∫ ν dy = ν̄ (for π);
* the velocity constraint ∫ S/μ dy = 1 (for σ).

A square system of N + 2 unknowns (N dofs of s, π, σ), assembled natively by
dolfinx and bordered by hand into one PETSc AIJ matrix (serial, COMM_SELF:
1D problems of ~10² dofs). π, σ and H are DG0 Functions in the forms, so
every border column/row (∂F/∂π, ∂F/∂σ, ∂F/∂H, ∂(∫S/μ)/∂·) is
``ufl.derivative`` in them: the Jacobian is exact.

What it costs. Nothing in accuracy that was not already lost: the
discretisation error moves from p, μu' (now exact) into the pointwise energy
balance (whose Galerkin residual is still zero to solver tolerance) and into
the quadrature of ∫S/μ. The system is about 1/3 of the previous one (one
field of degree p instead of three), and there are no Dirichlet rows. The
price is that ν is one degree higher and continuous while the eigen-solver
carries ν in P_{p−1}: the stability base state interpolates ν there (and
u, T into P_p), so it is an exact steady state of this discretisation, not of
the eigen-solver's (the difference is the discretisation error).

Continuation adds one more global unknown λ (H or ν̄) and one more equation,
the pseudo-arclength condition ⟨t, z − z_pred⟩_W = 0.

Newton: SNES ``newtonls`` with backtracking line search, options prefix
``fem_band_snes_`` (its KSP/PC inherit it; the tangent solver has
``fem_band_tangent_``). Convergence is declared on the Newton step
(max-norm ≤ ``step_tol`` in the variables s, π, σ, λ, all O(1) or, for λ = H,
in the units of H); failure raises :class:`~fem_band.core.errors.ConvergenceError`
and leaves the solver's state as it was.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
import ufl

from fem_band.core.cache import Memo
from fem_band.core.compat import PETSc, aij_from_scipy, bind_form, direct_lu, dolfinx, line_search, petsc_defaults
from fem_band.core.errors import ConvergenceError, InputError
from fem_band.core.progress import mark
from fem_band.physics.forms import steady_reduced_residual
from fem_band.physics.models import UFL, Model
from fem_band.physics.transport import reduced_steady, transport_laws, uniform_temperature
from fem_band.spectra.fem.resolution import BANDED_DEGREE
from fem_band.spectra.fem.spaces import field_element

#: Degree of the banded-state discretisation (fem_band.spectra.fem.resolution decides
#: it; the resolution verdicts of docs/measurements.md §7 were measured at it)
DEFAULT_DEGREE = BANDED_DEGREE

fem = dolfinx.fem


@dataclass
class SolveInfo:
    """What one Newton solve did."""

    iterations: int
    reason: int
    residual_norm: float
    step_norm: float


@dataclass
class _Template:
    """Compiled forms of one (model, degree) and the coefficients/constants they were made with
    (the steady solver's, and the fold system's second derivatives: :mod:`.fold`)."""

    model: Model
    coefficients: list[Any]
    constants: list[Any]
    forms: dict[str, Any]


#: compiled forms per (model name, degree, quadrature degree) (bounded: fem_band.core.cache)
_TEMPLATES: Memo[tuple[str, int, int], _Template] = Memo("steady-templates")


def _same_model(a: Model, b: Model) -> bool:
    if a is b:
        return True
    try:
        return bool(a == b)
    except Exception:  # pragma: no cover - a model without a usable ==
        return False


@dataclass
class Arclength:
    """The pseudo-arclength condition ⟨t, z − z_pred⟩_W = 0 of a corrector step.

    ``free``: "H" or "nu" (the continuation parameter λ, last entry of z);
    ``tangent`` and ``predictor`` are full vectors (N dofs of s, π, σ, λ);
    ``weight``: the weight of λ in the W inner product (1/λ_scale², chosen by the
    continuation so that a step in λ and a step in the profile count alike).
    """

    free: str
    tangent: np.ndarray
    predictor: np.ndarray
    weight: float = 1.0


class SteadySolver:
    """Steady states of ``model`` at restitution ``e`` on one mesh and degree.

    The forms compile once; H, ν̄ and the iterate change without recompiling.
    The iterate is the global vector z = (dofs of s, π, σ) or, in continuation,
    (dofs of s, π, σ, λ); :meth:`solve` works on a copy of it.
    """

    NGLOBAL = 2  #: z[N] = π = ln P, z[N + 1] = σ = ln S

    def __init__(
        self,
        model: Model,
        mesh: Any,
        *,
        e: float = 0.9,
        degree: int = DEFAULT_DEGREE,
        prefix: str = "fem_band_snes_",
        step_tol: float = 1e-10,
        max_it: int = 40,
    ):
        self.model = model  # resolved by the caller (banded.api: names are resolved once, at the entry)
        if not 2 <= int(degree) <= 10:
            raise InputError(f"degree = {degree} is outside the allowed range [2, 10]")
        self.degree = int(degree)
        self.mesh = mesh
        self.prefix = prefix
        self.step_tol = float(step_tol)
        self.max_it = int(max_it)
        self.nu_lim = float(self.model.nu_limit)
        p = self.degree
        msh = mesh

        self.W = fem.functionspace(msh, field_element(msh, p))
        self.X = fem.Function(self.W, name="s")
        self.N = self.X.x.array.size
        R0 = fem.functionspace(msh, ("DG", 0))
        self.Hf = fem.Function(R0, name="H")
        self.pif = fem.Function(R0, name="pi")
        self.sigf = fem.Function(R0, name="sigma")
        self.Hf.x.array[:] = 1.0
        one = fem.Function(R0)
        one.x.array[:] = 1.0
        self.one = one  #: the constant 1 on the DG0 space of H, π, σ (direction of derivatives in them)
        self.e = fem.Constant(msh, np.asarray(e, dtype=PETSc.ScalarType))
        self.nu_bar = 0.5
        self.quadrature_degree = 3 * p + 2
        dx = ufl.dx(metadata={"quadrature_degree": self.quadrature_degree})
        self.dx = dx

        # The forms compile once per (model, degree) (compile_form, the slow part: UFL
        # signatures and JIT) and are bound to each new mesh by create_form, so that the
        # meshes of adaptive refinement cost ~10 ms each instead of ~200 ms.
        coeffs, consts = [self.X, self.Hf, self.pif, self.sigf, one], [self.e]
        key = (self.model.name, p, self.quadrature_degree)
        tpl = _TEMPLATES.get_or_make(
            key,
            lambda: _Template(self.model, coeffs, consts, self._compile(self._ufl_forms(one))),
            valid=lambda t: _same_model(t.model, self.model),
        )
        cmap = dict(zip(tpl.coefficients, coeffs))
        kmap = dict(zip(tpl.constants, consts))

        def bind(name: str, rank: int) -> Any:
            cf = tpl.forms[name]
            make = lambda c: bind_form(c, [self.W] * rank, msh, cmap, kmap)  # noqa: E731
            return [make(c) for c in cf] if isinstance(cf, list) else make(cf)

        self._F, self._J = bind("F", 1), bind("J", 2)
        self._cols, self._dFdH = bind("cols", 1), bind("dFdH", 1)
        self._mass, self._dmass = bind("mass", 0), bind("dmass", 1)
        self._vel, self._dvel = bind("vel", 0), bind("dvel", 1)
        self._dvel_g, self._dvel_H = bind("dvel_g", 0), bind("dvel_H", 0)
        self.M = fem.assemble_matrix(bind("M", 2)).to_scipy().tocsr()
        self._Jcsr = fem.create_matrix(self._J)  #: ∂F/∂s, assembled into (fixed sparsity)
        self._layouts: dict[int, _BorderedLayout] = {}  #: border width -> CSR layout
        self._newton: dict[int, SnesNewton] = {}  #: system size -> its kept Newton solver
        self._tangent_lu = SparseLU("fem_band_tangent_")
        self._coords = [self.W.tabulate_dof_coordinates()[:, 0]]
        self._sub = [(self.W, np.arange(self.N, dtype=np.int32))]
        self.nsnes = 0
        self.newton_its: list[int] = []

    def _ufl_forms(self, one: Any) -> dict[str, Any]:
        """The UFL forms of the system on this solver's mesh (see the module docstring)."""
        msh, dx = self.mesh, self.dx
        s = self.X
        r = ufl.TestFunction(self.W)
        ds_ = ufl.TrialFunction(self.W)
        nu = self.nu_of(s)
        P, S = ufl.exp(self.pif), ufl.exp(self.sigf)
        F = steady_reduced_residual(self.model, nu, P, S, r, self.Hf, self.e, self.quadrature_degree)
        u_y = reduced_steady(self.model, nu, P, S, self.Hf, self.e, UFL).u_y
        vel = u_y * dx
        mass = nu * dx
        return {
            "F": F,
            "J": ufl.derivative(F, self.X, ds_),
            "cols": [ufl.derivative(F, g, one) for g in (self.pif, self.sigf)],
            "dFdH": ufl.derivative(F, self.Hf, one),
            "mass": mass,
            "dmass": ufl.derivative(mass, self.X, r),
            "vel": vel,
            "dvel": ufl.derivative(vel, self.X, r),
            "dvel_g": [ufl.derivative(vel, g, one) for g in (self.pif, self.sigf)],
            "dvel_H": ufl.derivative(vel, self.Hf, one),
            # L2 (mass-matrix) inner product of s, for arclength norms
            "M": ds_ * r * ufl.dx(domain=msh),
        }

    @staticmethod
    def _compile(forms: dict[str, Any]) -> dict[str, Any]:
        comm = PETSc.COMM_SELF.tompi4py()
        return {
            k: [fem.compile_form(comm, f) for f in v] if isinstance(v, list) else fem.compile_form(comm, v)
            for k, v in forms.items()
        }

    def release(self) -> None:
        """Destroy the kept PETSc solvers (Newton, tangent); made again when next needed."""
        for newton in self._newton.values():
            newton.destroy()
        self._newton.clear()
        self._tangent_lu.destroy()

    # ------------------------------------------------------------ variables
    def nu_of(self, s: Any) -> Any:
        """ν = ν_lim · sigmoid(s) (UFL or numpy)."""
        if isinstance(s, np.ndarray):
            return self.nu_lim / (1.0 + np.exp(-s))
        return self.nu_lim / (1.0 + ufl.exp(-s))

    def s_of(self, nu: Any) -> Any:
        """Inverse of :meth:`nu_of`: s = logit(ν/ν_lim)."""
        x = np.asarray(nu, dtype=float) / self.nu_lim
        return np.log(x / (1.0 - x))

    def field(self, z: np.ndarray, name: str = "s") -> tuple[np.ndarray, np.ndarray]:
        """(sorted node coordinates, nodal values) of s in z."""
        if name != "s":
            raise InputError(f"field = {name!r}: the steady solver carries only s")
        xc = self._coords[0]
        order = np.argsort(xc)
        return xc[order], z[: self.N][order]

    def uniform(self, nu_bar: float, H: float) -> np.ndarray:
        """z of uniform shear (ν̄, T0, P = f1 T0, S = μ0 = f2 √T0/H): an exact discrete solution."""
        e = float(self.e.value)
        T0 = float(uniform_temperature(self.model, nu_bar, H, e))
        laws = transport_laws(self.model, nu_bar, T0, H, e)
        z = np.zeros(self.N + self.NGLOBAL)
        z[: self.N] = self.s_of(nu_bar)
        z[self.N] = np.log(float(laws.p))
        z[self.N + 1] = np.log(float(laws.mu))  # S = μ0 · (shear rate 1)
        return z

    # --------------------------------------------------------------- assembly
    def _set(self, z: np.ndarray, free: str | None) -> None:
        self.X.x.array[:] = z[: self.N]
        self.pif.x.array[:] = z[self.N]
        self.sigf.x.array[:] = z[self.N + 1]
        if free == "H":
            self.Hf.x.array[:] = z[self.N + 2]
        elif free == "nu":
            self.nu_bar = float(z[self.N + 2])

    def set_parameters(self, H: float | None = None, nu_bar: float | None = None, e: float | None = None) -> None:
        if H is not None:
            self.Hf.x.array[:] = float(H)
        if nu_bar is not None:
            self.nu_bar = float(nu_bar)
        if e is not None:
            self.e.value = np.asarray(e, dtype=PETSc.ScalarType)

    @property
    def H(self) -> float:
        return float(self.Hf.x.array[0])

    def residual_vector(self, z: np.ndarray, arc: Arclength | None = None) -> np.ndarray:
        """[energy rows; ∫ν − ν̄; ∫S/μ − 1; (arclength)] at z."""
        free = arc.free if arc else None
        self._set(z, free)
        F = fem.assemble_vector(self._F).array.copy()
        mass = fem.assemble_scalar(self._mass) - self.nu_bar
        vel = fem.assemble_scalar(self._vel) - 1.0
        out: list[Any] = [F, [mass, vel]]
        if arc is not None:
            out.append([self._inner(arc.tangent, z - arc.predictor, arc.weight)])
        return np.concatenate(out)

    def _weights(self, a: np.ndarray, weight: float = 1.0) -> np.ndarray:
        """W a: the M-weighted s part, π and σ with unit weight, λ (if present) with ``weight``."""
        out = a.copy()
        out[: self.N] = self.M @ a[: self.N]
        out[self.N + self.NGLOBAL :] *= weight
        return out

    def _inner(self, a: np.ndarray, b: np.ndarray, weight: float = 1.0) -> float:
        return float(np.dot(self._weights(a, weight), b))

    def norm(self, a: np.ndarray, weight: float = 1.0) -> float:
        """The W-norm of a (λ, if present, weighted by ``weight``)."""
        return float(np.sqrt(max(self._inner(a, a, weight), 0.0)))

    def parameter_column(self, z: np.ndarray, free: str) -> np.ndarray:
        """∂G/∂λ at z (length N + 2, no λ row) for λ = H or ν̄ (``free``), the parameters
        as they are set: ∂F/∂H and ∂(∫S/μ)/∂H by ufl.derivative, or −1 in the mass row."""
        out = np.zeros(self.N + self.NGLOBAL)
        if free == "H":
            self._set(z, None)
            out[: self.N] = fem.assemble_vector(self._dFdH).array
            out[self.N + 1] = fem.assemble_scalar(self._dvel_H)
        else:
            out[self.N] = -1.0
        return out

    def columns(self, z: np.ndarray) -> np.ndarray:
        """(N + 2) × 2 block [∂G/∂π, ∂G/∂σ] of the unbordered system at z (no λ)."""
        self._set(z, None)
        C = np.column_stack([fem.assemble_vector(c).array.copy() for c in self._cols])
        corner = np.array([[0.0, 0.0], [fem.assemble_scalar(f) for f in self._dvel_g]])
        return np.vstack([C, corner])

    def jacobian(self, z: np.ndarray, arc: Arclength | None = None) -> sp.csr_matrix:
        """Bordered Jacobian of :meth:`residual_vector` (scipy CSR, sorted indices, explicit
        zeros kept: one fixed pattern per system size).

        Why a fixed layout. The ∂F/∂s block is assembled into one dolfinx matrix made
        once (its sparsity is the mesh's), and its values and the dense border columns
        and rows are written into a CSR layout computed once per border width
        (:class:`_BorderedLayout`): building the matrix by scipy block stacking cost
        ~5 ms per call, 45 % of a model-A branch (profile in docs/measurements.md §12)."""
        free = arc.free if arc else None
        self._set(z, free)
        self._Jcsr.set_value(0.0)
        fem.assemble_matrix(self._Jcsr, self._J)
        A = self._Jcsr.to_scipy()  # a view of the dolfinx matrix's arrays
        cols = [fem.assemble_vector(c).array.copy() for c in self._cols]
        rmass = fem.assemble_vector(self._dmass).array.copy()
        rvel = fem.assemble_vector(self._dvel).array.copy()
        cmass = [0.0, 0.0]
        cvel = [fem.assemble_scalar(f) for f in self._dvel_g]
        if arc is not None:
            if arc.free == "H":
                cols.append(fem.assemble_vector(self._dFdH).array.copy())
                cmass.append(0.0)
                cvel.append(fem.assemble_scalar(self._dvel_H))
            else:
                cols.append(np.zeros(self.N))
                cmass.append(-1.0)
                cvel.append(0.0)
        border = [np.concatenate([rmass, cmass]), np.concatenate([rvel, cvel])]
        if arc is not None:
            border.append(self._weights(arc.tangent, arc.weight))
        k = len(cols)
        lay = self._layouts.get(k)
        if lay is None:
            lay = self._layouts[k] = _BorderedLayout(A.indptr, A.indices, self.N, k)
        return lay.matrix(A.data, np.column_stack(cols), np.vstack(border))

    # ---------------------------------------------------------------- Newton
    def _state(self) -> tuple[np.ndarray, float, float, float, float]:
        return (self.X.x.array.copy(), float(self.pif.x.array[0]), float(self.sigf.x.array[0]), self.H, self.nu_bar)

    def _restore(self, st: tuple[np.ndarray, float, float, float, float]) -> None:
        self.X.x.array[:] = st[0]
        self.pif.x.array[:] = st[1]
        self.sigf.x.array[:] = st[2]
        self.Hf.x.array[:] = st[3]
        self.nu_bar = st[4]

    def solve(self, z0: np.ndarray, arc: Arclength | None = None) -> tuple[np.ndarray, SolveInfo]:
        """Newton (PETSc SNES, line search) from z0; returns (z, info) or raises ConvergenceError."""
        saved = self._state()
        newton = self._newton.get(z0.size)
        if newton is None:  # one per system size: plain (N + 2) and in continuation (N + 3)
            newton = self._newton[z0.size] = SnesNewton(self.prefix, self.step_tol, self.max_it)
        z, its, reason, last = newton.solve(
            lambda z: self.residual_vector(z, arc),
            lambda z: self.jacobian(z, arc),
            z0,
        )
        self.nsnes += 1
        ok = reason > 0 and np.all(np.isfinite(z))
        if ok:
            self.newton_its.append(its)
            res = self.residual_vector(z, arc)
            return z, SolveInfo(its, reason, float(np.linalg.norm(res)), last["step"])
        self._restore(saved)
        raise ConvergenceError(
            f"steady Newton (SNES) did not converge for model {self.model.name}: reason {reason}, "
            f"{its} iterations, last step {last['step']:.3e}, residual {last['fnorm']:.3e}"
        )

    def tangent(self, z: np.ndarray, arc: Arclength) -> np.ndarray:
        """Unit (W-norm) tangent of the solution curve at z, oriented along arc.tangent.

        Solves [∂G/∂z; (W t_prev)ᵀ] t = [0; 1] with the corrector's own Jacobian
        (KSP prefix ``fem_band_tangent_``)."""
        Jsp = self.jacobian(z, arc)
        rhs = np.zeros(z.size)
        rhs[-1] = 1.0
        t = self._tangent_lu.solve(Jsp, rhs)
        t /= self.norm(t, arc.weight)
        if self._inner(t, arc.tangent, arc.weight) < 0:
            t = -t
        return t


# ------------------------------------------------------------------ helpers
class _BorderedLayout:
    """The CSR layout of the bordered matrix [[A, C], [R]] with A (N × N, the pattern of one
    dolfinx CSR matrix), C (N × k dense columns) and R (r × (N + k) dense rows): sorted
    column indices, explicit zeros kept, so every call gives the same pattern (PETSc's
    factorisation of the previous Newton step stays valid for it).

    Row i < N holds A's row i (sorted) then the k border columns; the dense rows follow."""

    def __init__(self, indptr: np.ndarray, indices: np.ndarray, N: int, k: int):
        indptr = np.asarray(indptr[: N + 1], dtype=np.int64)
        indices = np.asarray(indices[: indptr[-1]], dtype=np.int64)
        self.N, self.k, self.nnz_a = N, k, int(indptr[-1])
        lengths = np.diff(indptr)
        rows = np.repeat(np.arange(N), lengths)
        self.perm = np.lexsort((indices, rows))  #: A's data in row-then-column order
        top_ptr = indptr + np.arange(N + 1) * k
        self.pos_a = np.arange(self.nnz_a) + rows * k  #: slot of sorted A entry j (row r): j + r k
        self.pos_c = (indptr[1:] + np.arange(N) * k)[:, None] + np.arange(k)[None, :]
        top_idx = np.empty(top_ptr[-1], dtype=np.int64)
        top_idx[self.pos_a] = indices[self.perm]
        top_idx[self.pos_c] = N + np.arange(k)[None, :]
        self.top_ptr, self.top_idx = top_ptr, top_idx

    def matrix(self, a_data: np.ndarray, C: np.ndarray, R: np.ndarray) -> sp.csr_matrix:
        """The bordered matrix with A's values ``a_data`` (dolfinx order), C and R."""
        N, k = self.N, self.k
        r, width = R.shape
        top = self.top_ptr[-1]
        data = np.empty(top + r * width)
        data[self.pos_a] = np.asarray(a_data[: self.nnz_a])[self.perm]
        data[self.pos_c] = C
        data[top:] = R.ravel()
        indptr = np.concatenate([self.top_ptr, top + width * np.arange(1, r + 1)])
        indices = np.concatenate([self.top_idx, np.tile(np.arange(width), r)])
        return sp.csr_matrix((data, indices, indptr), shape=(N + r, N + k))


def _dense_block(C: np.ndarray) -> sp.coo_matrix:
    """A COO block that keeps explicit zeros (fixed sparsity across Newton steps)."""
    r, c = np.indices(C.shape)
    return sp.coo_matrix((C.ravel(), (r.ravel(), c.ravel())), shape=C.shape)


def _user_options(prefix: str) -> tuple[tuple[str, str], ...]:
    """The PETSc options set under ``prefix`` (outside :func:`petsc_defaults`: the user's own):
    a kept solver read them once, when made, and is remade when they change, so that an
    option set between two solves wins as it did for a solver made per solve."""
    return tuple(sorted((k, str(v)) for k, v in PETSc.Options().getAll().items() if k.startswith(prefix)))


class SnesNewton:
    """Newton by PETSc SNES ``newtonls`` (back-tracking line search, LU by MUMPS, options
    prefix ``prefix``) on small serial systems of one size given by numpy callbacks,
    kept alive across solves.

    Why kept. A continuation step is 2–4 Newton iterations on a ~150-unknown system:
    making the SNES, its KSP/PC and the matrix per solve (and MUMPS' analysis of the
    same pattern every time) cost more than the iterations. The Jacobians of one size
    share one pattern (:class:`_BorderedLayout`), so the symbolic factorisation is
    reused; every solve starts from its own z0 and the same options.

    Converged when the max-norm of the Newton step is ≤ ``step_tol``; gives up after
    ``max_it`` iterations or at a non-finite residual."""

    def __init__(self, prefix: str, step_tol: float, max_it: int):
        self.prefix, self.step_tol, self.max_it = prefix, float(step_tol), int(max_it)
        self._snes: Any = None
        self._mats: list[Any] = []
        self.size = -1
        self._residual: Callable[[np.ndarray], np.ndarray] | None = None
        self._jacobian: Callable[[np.ndarray], sp.csr_matrix] | None = None
        self._last = {"step": np.inf, "fnorm": np.inf}
        self._prev = np.zeros(0)
        self._options: tuple[tuple[str, str], ...] = ()

    def _make(self, J0: sp.csr_matrix) -> None:
        n = J0.shape[0]
        Jm = aij_from_scipy(J0)
        Jm.setOption(PETSc.Mat.Option.NEW_NONZERO_ALLOCATION_ERR, False)  # type: ignore[arg-type]  # stub: int
        b = PETSc.Vec().createSeq(n, comm=PETSc.COMM_SELF)
        snes = PETSc.SNES().create(PETSc.COMM_SELF)
        snes.setOptionsPrefix(self.prefix)
        snes.setType("newtonls")
        searched = line_search(snes, "bt")
        snes.setFunction(self._fun, b)
        snes.setJacobian(self._jac, Jm)
        snes.setConvergenceTest(self._converged)
        snes.setTolerances(max_it=self.max_it)
        with petsc_defaults(self.prefix, {**direct_lu(), **searched}):  # MUMPS LU (PETSc's own LU where no MUMPS)
            snes.setFromOptions()
        self._snes, self._mats, self.size = snes, [Jm, b], n
        self._options = _user_options(self.prefix)

    def _fun(self, _snes: Any, xv: Any, fv: Any) -> None:
        assert self._residual is not None
        fv.setArray(self._residual(xv.getArray(readonly=True).copy()))

    def _jac(self, _snes: Any, xv: Any, J: Any, P: Any) -> None:
        assert self._jacobian is not None
        mark("newton")
        M = self._jacobian(xv.getArray(readonly=True).copy())
        P.zeroEntries()
        P.setValuesCSR(M.indptr.astype(PETSc.IntType), M.indices.astype(PETSc.IntType), M.data.astype(PETSc.ScalarType))
        P.assemble()
        if J != P:
            J.assemble()

    def _converged(self, _snes: Any, its: int, norms: Any) -> Any:  # a SNES.ConvergedReason
        _xn, _gn, fnorm = norms
        xcur = _snes.getSolution().getArray(readonly=True)
        step = float(np.max(np.abs(xcur - self._prev))) if its > 0 else np.inf
        self._prev = xcur.copy()
        self._last["step"], self._last["fnorm"] = step, float(fnorm)
        if not np.isfinite(fnorm):
            return PETSc.SNES.ConvergedReason.DIVERGED_FNORM_NAN  # type: ignore[attr-defined]  # not in the stubs
        if fnorm == 0.0 or (its > 0 and step <= self.step_tol):
            return PETSc.SNES.ConvergedReason.CONVERGED_SNORM_RELATIVE
        if its >= self.max_it:
            return PETSc.SNES.ConvergedReason.DIVERGED_MAX_IT
        return PETSc.SNES.ConvergedReason.ITERATING

    def solve(
        self,
        residual: Callable[[np.ndarray], np.ndarray],
        jacobian: Callable[[np.ndarray], sp.csr_matrix],
        z0: np.ndarray,
    ) -> tuple[np.ndarray, int, int, dict[str, float]]:
        """Newton from z0. Returns (z, iterations, SNES converged reason, {"step", "fnorm"}
        of the last iteration); the caller judges the reason (> 0: converged). A system of
        another size than the last gets new PETSc objects."""
        if self._snes is None or z0.size != self.size or _user_options(self.prefix) != self._options:
            self.destroy()
            self._make(jacobian(z0))
        self._residual, self._jacobian = residual, jacobian
        self._last = {"step": np.inf, "fnorm": np.inf}
        self._prev = z0.copy()
        x = PETSc.Vec().createSeq(z0.size, comm=PETSc.COMM_SELF)
        x.setArray(z0.copy())  # type: ignore[arg-type]  # petsc4py stubs want a Sequence
        try:
            self._snes.solve(None, x)
            reason = int(self._snes.getConvergedReason())  # type: ignore[call-overload]  # an IntEnum at run time
            its = int(self._snes.getIterationNumber())
            z = x.getArray().copy()
        finally:
            x.destroy()
            self._residual = self._jacobian = None
        return z, its, reason, dict(self._last)

    def destroy(self) -> None:
        """Destroy the PETSc objects (made again by the next solve)."""
        if self._snes is not None:
            self._snes.destroy()
        for m in self._mats:
            m.destroy()
        self._snes, self._mats, self.size = None, [], -1


def snes_newton(
    residual: Callable[[np.ndarray], np.ndarray],
    jacobian: Callable[[np.ndarray], sp.csr_matrix],
    z0: np.ndarray,
    prefix: str,
    step_tol: float,
    max_it: int,
) -> tuple[np.ndarray, int, int, dict[str, float]]:
    """One Newton solve by a :class:`SnesNewton` made for it (and destroyed after); see
    there. Returns (z, iterations, SNES converged reason, {"step", "fnorm"})."""
    newton = SnesNewton(prefix, step_tol, max_it)
    try:
        return newton.solve(residual, jacobian, z0)
    finally:
        newton.destroy()


class SparseLU:
    """x = M⁻¹ rhs by PETSc LU (KSP preonly, options prefix ``prefix``) for matrices of one
    pattern, the KSP kept alive so that the symbolic factorisation is reused (tangents:
    one per continuation step, all with the pattern of :class:`_BorderedLayout`). A
    matrix of another shape or pattern gets new PETSc objects."""

    def __init__(self, prefix: str):
        self.prefix = prefix
        self._ksp: Any = None
        self._A: Any = None
        self._pattern: tuple[np.ndarray, np.ndarray] | None = None
        self._options: tuple[tuple[str, str], ...] = ()

    def solve(self, M: sp.csr_matrix, rhs: np.ndarray) -> np.ndarray:
        M = M.tocsr()
        M.sort_indices()
        p = self._pattern
        same = p is not None and np.array_equal(p[0], M.indptr) and np.array_equal(p[1], M.indices)
        if self._ksp is None or not same or _user_options(self.prefix) != self._options:
            self.destroy()
            self._A = aij_from_scipy(M)
            self._ksp = PETSc.KSP().create(PETSc.COMM_SELF)
            self._ksp.setOptionsPrefix(self.prefix)
            self._ksp.setOperators(self._A)
            with petsc_defaults(self.prefix, direct_lu()):  # MUMPS LU (PETSc's own LU where no MUMPS)
                self._ksp.setFromOptions()
            self._pattern = (M.indptr.copy(), M.indices.copy())
            self._options = _user_options(self.prefix)
        else:
            self._A.zeroEntries()
            self._A.setValuesCSR(
                M.indptr.astype(PETSc.IntType), M.indices.astype(PETSc.IntType), M.data.astype(PETSc.ScalarType)
            )
            self._A.assemble()
            self._ksp.setOperators(self._A)
        b = PETSc.Vec().createSeq(rhs.size, comm=PETSc.COMM_SELF)
        b.setArray(rhs)  # type: ignore[arg-type]  # petsc4py stubs want a Sequence
        x = b.duplicate()
        try:
            self._ksp.solve(b, x)
            reason = int(self._ksp.getConvergedReason())  # type: ignore[call-overload]  # an IntEnum at run time
            out = x.getArray().copy()
        finally:
            b.destroy()
            x.destroy()
        if reason < 0 or not np.all(np.isfinite(out)):
            raise ConvergenceError(f"linear solve ({self.prefix}) failed: reason {reason}")
        return out

    def destroy(self) -> None:
        if self._ksp is not None:
            self._ksp.destroy()
        if self._A is not None:
            self._A.destroy()
        self._ksp = self._A = self._pattern = None


def solve_sparse(M: sp.csr_matrix, rhs: np.ndarray, prefix: str) -> np.ndarray:
    """x = M⁻¹ rhs by PETSc LU (KSP preonly, options prefix ``prefix``), one-off."""
    lu = SparseLU(prefix)
    try:
        return lu.solve(M, rhs)
    finally:
        lu.destroy()


__all__ = ["Arclength", "SnesNewton", "SolveInfo", "SparseLU", "SteadySolver", "snes_newton", "solve_sparse"]

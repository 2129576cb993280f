"""Steady shear-banded states (SPEC §6): the one residual with ∂t = 0 and v = 0, by PETSc SNES.

Unknowns. Steady, fully developed flow has v = 0, so the fields reduce to
(ν, u, T) plus the constant pressure P. They are carried in variables that keep
the physics admissible *by construction*, right into the crystalline limit:

    ν = ν_lim · sigmoid(s),   T = exp(θ),   P = exp(π),

s ∈ P_{p−1}, u, θ ∈ P_p (Gauss–Lobatto–Legendre nodes, the element pairing of
the eigen-solver); ν_lim is the model's limit density (ν_m, or ν_μ for C, D).
Whatever Newton does, 0 < ν < ν_lim and T, P > 0 at every quadrature point.

Equations. The x-momentum and energy equations are those of
:func:`fem_band.fem.forms.residual`, called with these UFL expressions, rates
None, v = 0, and the mass and y-momentum tests set to zero. With v = 0 the mass
equation is void and the y-momentum equation says p = f1(ν)T is constant; it is
imposed as ∫ (ln p − π) q dy = 0 for every q ∈ P_{p−1} (one equation per ν
dof). The constant π is the extra global unknown matched by the mass constraint
∫ ν dy = ν̄. No-slip u = ±1/2 enters as Dirichlet rows; zero heat flux is
natural. The result is a square system of N + 1 unknowns (N field dofs plus π),
assembled natively by dolfinx and bordered by hand into one PETSc AIJ matrix
(serial, COMM_SELF: these are 1D problems of ~10³ dofs).

Continuation adds one more global unknown λ (H or ν̄) and one more equation,
the pseudo-arclength condition ⟨t, z − z_pred⟩_W = 0. ∂F/∂H is exact:
H is a DG0 Function in the forms and the column is ufl.derivative in it.

Newton: SNES ``newtonls`` with backtracking line search, options prefix
``fem_band_snes_`` (its KSP/PC inherit it; the tangent solver has
``fem_band_tangent_``). Convergence is declared on the Newton step
(max-norm ≤ ``step_tol`` in the variables s, u, θ, π, λ, all O(1)); failure
raises :class:`~fem_band.errors.ConvergenceError` and leaves the solver's
state as it was.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
import ufl

from ..compat import MPI, PETSc, aij_from_scipy, collapse, dolfinx, set_line_search
from ..errors import ConvergenceError, InputError
from ..fem.eigen import DEFAULT_DEGREE, field_element
from ..fem.forms import residual, transport
from ..models import Model, get_model
from ..uniform import temperature

fem = dolfinx.fem

FIELDS = ("s", "u", "theta")


@dataclass
class SolveInfo:
    """What one Newton solve did."""

    iterations: int
    reason: int
    residual_norm: float
    step_norm: float


@dataclass
class Arclength:
    """The pseudo-arclength condition ⟨t, z − z_pred⟩_W = 0 of a corrector step.

    ``free``: "H" or "nu" (the continuation parameter λ, last entry of z);
    ``tangent`` and ``predictor`` are full vectors (N field dofs, π, λ).
    """

    free: str
    tangent: np.ndarray
    predictor: np.ndarray


class SteadySolver:
    """Steady states of ``model`` at restitution ``e`` on one mesh and degree.

    The forms compile once; H, ν̄ and the iterate change without recompiling.
    The iterate is the global vector z = (field dofs, π) or, in continuation,
    (field dofs, π, λ); :meth:`solve` and :meth:`correct` work on copies of it.
    """

    def __init__(self, model: Model | str, mesh: Any, *, e: float = 0.9,
                 degree: int = DEFAULT_DEGREE, prefix: str = "fem_band_snes_",
                 step_tol: float = 1e-10, max_it: int = 40):
        self.model = get_model(model)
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
        import basix.ufl

        el = basix.ufl.mixed_element([field_element(msh, p - 1), field_element(msh, p),
                                      field_element(msh, p)])
        self.W = fem.functionspace(msh, el)
        self.X = fem.Function(self.W, name="steady")
        self.N = self.X.x.array.size
        R0 = fem.functionspace(msh, ("DG", 0))
        self.Hf = fem.Function(R0, name="H")
        self.Hf.x.array[:] = 1.0
        one = fem.Function(R0)
        one.x.array[:] = 1.0
        self.e = fem.Constant(msh, PETSc.ScalarType(e))
        self.pi = fem.Constant(msh, PETSc.ScalarType(0.0))
        self.nu_bar = 0.5
        self.quadrature_degree = 3 * p + 2
        dx = ufl.dx(metadata={"quadrature_degree": self.quadrature_degree})
        self.dx = dx

        s, u, th = ufl.split(self.X)
        q, w, r = ufl.TestFunctions(self.W)
        dX = ufl.TrialFunction(self.W)
        nu, T = self.nu_of(s), ufl.exp(th)
        self._nu_expr, self._T_expr = nu, T
        # v = 0 and the void mass / y-momentum tests: a Constant 0 (not UFL's Zero, which
        # would erase the integrals' domain); those terms vanish identically.
        zero = fem.Constant(msh, PETSc.ScalarType(0.0))
        F = residual(self.model, (nu, u, zero, T), None, (zero * w, w, zero * w, r), self.Hf,
                     self.e, self.quadrature_degree)
        pres = transport(self.model, nu, T, self.Hf, self.e)["p"]
        F += (ufl.ln(pres) - self.pi) * q * dx
        self._F = fem.form(F)
        self._J = fem.form(ufl.derivative(F, self.X, dX))
        self._dFdH = fem.form(ufl.derivative(F, self.Hf, one))
        self._mass = fem.form(nu * dx)
        self._dmass = fem.form(ufl.derivative(nu * dx, self.X, ufl.TestFunction(self.W)))
        self._col_pi = -fem.assemble_vector(fem.form(q * dx)).array.copy()
        # L2 (mass-matrix) inner product of the field part, for arclength norms
        Xt = ufl.TestFunction(self.W)
        self.M = fem.assemble_matrix(fem.form(ufl.inner(dX, Xt) * ufl.dx)).to_scipy().tocsr()
        # sub-spaces, coordinates, Dirichlet dofs of u
        self._sub = [collapse(self.W.sub(c)) for c in range(3)]
        self._coords = [Vi.tabulate_dof_coordinates()[:, 0] for Vi, _ in self._sub]
        ud = self._sub[1][1]
        wall = np.isclose(np.abs(self._coords[1]), 0.5)
        self._bc_dofs = ud[wall]
        self._bc_vals = np.sign(self._coords[1][wall]) * 0.5
        self.lam_weight = 1.0  #: weight of λ in the arclength norm (set by the continuation)
        self.nsnes = 0
        self.newton_its: list[int] = []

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

    def field(self, z: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(sorted node coordinates, nodal values) of one of s, u, theta in z."""
        c = FIELDS.index(name)
        xc, dofs = self._coords[c], self._sub[c][1]
        order = np.argsort(xc)
        return xc[order], z[dofs][order]

    def uniform(self, nu_bar: float, H: float) -> np.ndarray:
        """z of uniform shear (ν̄, u = y, T0, P = f1 T0): an exact discrete solution."""
        T0 = float(temperature(self.model, nu_bar, H, float(self.e.value)))
        z = np.zeros(self.N + 1)
        z[self._sub[0][1]] = self.s_of(nu_bar)
        z[self._sub[1][1]] = self._coords[1]
        z[self._sub[2][1]] = np.log(T0)
        z[self.N] = np.log(float(self.model.f1(nu_bar, float(self.e.value))) * T0)
        return z

    # --------------------------------------------------------------- assembly
    def _set(self, z: np.ndarray, free: str | None) -> None:
        self.X.x.array[:] = z[:self.N]
        self.pi.value = z[self.N]
        if free == "H":
            self.Hf.x.array[:] = z[self.N + 1]
        elif free == "nu":
            self.nu_bar = float(z[self.N + 1])

    def set_parameters(self, H: float | None = None, nu_bar: float | None = None,
                       e: float | None = None) -> None:
        if H is not None:
            self.Hf.x.array[:] = float(H)
        if nu_bar is not None:
            self.nu_bar = float(nu_bar)
        if e is not None:
            self.e.value = float(e)

    @property
    def H(self) -> float:
        return float(self.Hf.x.array[0])

    def residual_vector(self, z: np.ndarray, arc: Arclength | None = None) -> np.ndarray:
        """[F; ∫ν − ν̄; (arclength)] at z, with Dirichlet rows u − g."""
        free = arc.free if arc else None
        self._set(z, free)
        F = fem.assemble_vector(self._F).array.copy()
        F[self._bc_dofs] = z[self._bc_dofs] - self._bc_vals
        mass = fem.assemble_scalar(self._mass) - self.nu_bar
        out = [F, [mass]]
        if arc is not None:
            out.append([self._inner(arc.tangent, z - arc.predictor)])
        return np.concatenate(out)

    def _weights(self, a: np.ndarray) -> np.ndarray:
        """W a: the M-weighted field part, π and λ with unit weight."""
        out = a.copy()
        out[:self.N] = self.M @ a[:self.N]
        out[self.N + 1:] *= self.lam_weight
        return out

    def _inner(self, a: np.ndarray, b: np.ndarray) -> float:
        return float(np.dot(self._weights(a), b))

    def norm(self, a: np.ndarray) -> float:
        return float(np.sqrt(max(self._inner(a, a), 0.0)))

    def jacobian(self, z: np.ndarray, arc: Arclength | None = None) -> sp.csr_matrix:
        """Bordered Jacobian of :meth:`residual_vector` (scipy CSR)."""
        free = arc.free if arc else None
        self._set(z, free)
        A = fem.assemble_matrix(self._J).to_scipy().tocsr()
        A.sort_indices()
        cpi = self._col_pi.copy()
        rmass = fem.assemble_vector(self._dmass).array.copy()
        for i in self._bc_dofs:  # Dirichlet rows: identity
            lo, hi = A.indptr[i], A.indptr[i + 1]
            cols = A.indices[lo:hi]
            A.data[lo:hi] = np.where(cols == i, 1.0, 0.0)
        cpi[self._bc_dofs] = 0.0
        N = self.N
        cols = [cpi]
        corner = [0.0]
        if arc is not None:
            if arc.free == "H":
                cH = fem.assemble_vector(self._dFdH).array.copy()
                cH[self._bc_dofs] = 0.0
                cols.append(cH)
                corner.append(0.0)
            else:
                cols.append(np.zeros(N))
                corner.append(-1.0)
        C = np.column_stack(cols)
        top = sp.hstack([A, sp.csr_matrix(_dense_block(C))])
        rows = [top, sp.csr_matrix(_dense_block(np.concatenate([rmass, corner])[None, :]))]
        if arc is not None:
            rows.append(sp.csr_matrix(_dense_block(self._weights(arc.tangent)[None, :])))
        J = sp.vstack(rows).tocsr()
        J.sort_indices()
        return J

    # ---------------------------------------------------------------- Newton
    def solve(self, z0: np.ndarray, arc: Arclength | None = None) -> tuple[np.ndarray, SolveInfo]:
        """Newton (PETSc SNES, line search) from z0; returns (z, info) or raises ConvergenceError."""
        n = z0.size
        X_old = self.X.x.array.copy()
        pi_old, H_old, nu_old = float(self.pi.value), self.H, self.nu_bar
        Jsp = self.jacobian(z0, arc)
        Jm = aij_from_scipy(Jsp)
        Jm.setOption(PETSc.Mat.Option.NEW_NONZERO_ALLOCATION_ERR, False)
        b = PETSc.Vec().createSeq(n, comm=PETSc.COMM_SELF)
        x = PETSc.Vec().createSeq(n, comm=PETSc.COMM_SELF)
        x.setArray(z0.copy())
        snes = PETSc.SNES().create(PETSc.COMM_SELF)
        snes.setOptionsPrefix(self.prefix)
        snes.setType("newtonls")
        set_line_search(snes, "bt")
        last = {"step": np.inf, "fnorm": np.inf}

        def fun(_snes: Any, xv: Any, fv: Any) -> None:
            r = self.residual_vector(xv.getArray(readonly=True).copy(), arc)
            fv.setArray(r)

        def jac(_snes: Any, xv: Any, J: Any, P: Any) -> None:
            M = self.jacobian(xv.getArray(readonly=True).copy(), arc)
            P.zeroEntries()
            P.setValuesCSR(M.indptr.astype(PETSc.IntType), M.indices.astype(PETSc.IntType),
                           M.data.astype(PETSc.ScalarType))
            P.assemble()
            if J != P:
                J.assemble()

        prev = {"x": z0.copy()}

        def converged(_snes: Any, its: int, norms: Any) -> int:
            _xn, _gn, fnorm = norms
            xcur = _snes.getSolution().getArray(readonly=True)
            step = float(np.max(np.abs(xcur - prev["x"]))) if its > 0 else np.inf
            prev["x"] = xcur.copy()
            last["step"], last["fnorm"] = step, float(fnorm)
            if not np.isfinite(fnorm):
                return PETSc.SNES.ConvergedReason.DIVERGED_FNORM_NAN
            if fnorm == 0.0 or (its > 0 and step <= self.step_tol):
                return PETSc.SNES.ConvergedReason.CONVERGED_SNORM_RELATIVE
            if its >= self.max_it:
                return PETSc.SNES.ConvergedReason.DIVERGED_MAX_IT
            return PETSc.SNES.ConvergedReason.ITERATING

        snes.setFunction(fun, b)
        snes.setJacobian(jac, Jm)
        snes.setConvergenceTest(converged)
        snes.setTolerances(max_it=self.max_it)
        ksp = snes.getKSP()
        ksp.setType("preonly")
        pc = ksp.getPC()
        pc.setType("lu")
        try:
            pc.setFactorSolverType("mumps")
        except PETSc.Error:  # pragma: no cover - PETSc without MUMPS
            pass
        snes.setFromOptions()
        try:
            snes.solve(None, x)
            reason = int(snes.getConvergedReason())
            its = int(snes.getIterationNumber())
            z = x.getArray().copy()
        finally:
            snes.destroy()
            Jm.destroy()
            b.destroy()
            x.destroy()
        self.nsnes += 1
        ok = reason > 0 and np.all(np.isfinite(z))
        if ok:
            self.newton_its.append(its)
            res = self.residual_vector(z, arc)
            return z, SolveInfo(its, reason, float(np.linalg.norm(res)), last["step"])
        # restore the state and report
        self.X.x.array[:] = X_old
        self.pi.value = pi_old
        self.Hf.x.array[:] = H_old
        self.nu_bar = nu_old
        raise ConvergenceError(
            f"steady Newton (SNES) did not converge for model {self.model.name}: reason {reason}, "
            f"{its} iterations, last step {last['step']:.3e}, residual {last['fnorm']:.3e}")

    def tangent(self, z: np.ndarray, arc: Arclength) -> np.ndarray:
        """Unit (W-norm) tangent of the solution curve at z, oriented along arc.tangent.

        Solves [∂G/∂z; (W t_prev)ᵀ] t = [0; 1] with the corrector's own Jacobian
        (KSP prefix ``fem_band_tangent_``)."""
        Jsp = self.jacobian(z, arc)
        rhs = np.zeros(z.size)
        rhs[-1] = 1.0
        t = solve_sparse(Jsp, rhs, prefix="fem_band_tangent_")
        t /= self.norm(t)
        if self._inner(t, arc.tangent) < 0:
            t = -t
        return t


# ------------------------------------------------------------------ helpers
def _dense_block(C: np.ndarray) -> sp.coo_matrix:
    """A COO block that keeps explicit zeros (fixed sparsity across Newton steps)."""
    r, c = np.indices(C.shape)
    return sp.coo_matrix((C.ravel(), (r.ravel(), c.ravel())), shape=C.shape)


def solve_sparse(M: sp.csr_matrix, rhs: np.ndarray, prefix: str) -> np.ndarray:
    """x = M⁻¹ rhs by PETSc LU (KSP preonly, options prefix ``prefix``)."""
    A = aij_from_scipy(M)
    b = PETSc.Vec().createSeq(rhs.size, comm=PETSc.COMM_SELF)
    b.setArray(rhs)
    x = b.duplicate()
    ksp = PETSc.KSP().create(PETSc.COMM_SELF)
    ksp.setOptionsPrefix(prefix)
    ksp.setOperators(A)
    ksp.setType("preonly")
    pc = ksp.getPC()
    pc.setType("lu")
    try:
        pc.setFactorSolverType("mumps")
    except PETSc.Error:  # pragma: no cover
        pass
    ksp.setFromOptions()
    try:
        ksp.solve(b, x)
        reason = ksp.getConvergedReason()
        out = x.getArray().copy()
    finally:
        ksp.destroy()
        A.destroy()
        b.destroy()
        x.destroy()
    if reason < 0 or not np.all(np.isfinite(out)):
        raise ConvergenceError(f"linear solve ({prefix}) failed: reason {reason}")
    return out


__all__ = ["Arclength", "SolveInfo", "SteadySolver", "solve_sparse"]

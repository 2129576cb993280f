"""The semi-discrete flow F(t, U, U̇) = 0 of docs/physics.md §1 with ∂/∂x = 0, for PETSc TS.

Unknowns U = (ν, u, v, θ) with θ = ln T, so T = e^θ > 0 by construction; ν itself
(not a transform of it) is the unknown of the mass equation, whose weak form
∫ ν_t q − ν v q_y is conservative: its test q = 1 lies in the space of ν, so the
rows of the mass equation sum to d/dt ∫ν dy = 0. A linear multistep or
Runge–Kutta step then conserves ∫ν dy to rounding, after a single Newton
iteration (the sum of those rows is linear in U, so Newton makes it vanish).

The residual is :func:`fem_band.physics.forms.residual` — the same form whose
derivatives are the eigen-solver's operators — called with T = e^θ and the rate
T_t = e^θ θ_t. The IJacobian is ``ufl.derivative(F, U) + a·ufl.derivative(F, U̇)``
with the shift a that TS passes held in a ``fem.Constant`` (forms compile once).

Walls: no slip, u(±1/2) = ±1/2 and v(±1/2) = 0, imposed as the algebraic rows
U_i − g_i = 0 (Jacobian row = identity, independent of the shift); zero heat
flux is the natural condition of the energy row. ν has no boundary condition.

Admissible states: 0 < ν < ν_lim at every node and finite values. A trial state
outside is reported to SNES as a non-finite residual, which fails that Newton
solve; TS then retries the step smaller (at most ``integrator.MAX_REJECTIONS`` times).
Nothing is clipped.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import ufl

from fem_band.core.cache import Memo
from fem_band.core.compat import collapse, csr_values, dolfinx
from fem_band.core.errors import InputError
from fem_band.dynamics.spaces import (
    DEFAULT_DEGREE,
    DEFAULT_MESH,
    check_degree,
    check_size,
    mesh_from_nodes,
    mesh_nodes,
    mixed_space_element,
)
from fem_band.physics.forms import residual, transport
from fem_band.physics.models import NUMPY, Model, get_model
from fem_band.physics.uniform import UniformState

fem = dolfinx.fem

FIELDS = ("nu", "u", "v", "theta")


@dataclass(frozen=True)
class Snapshot:
    """Diagnostics of one state (plain numbers)."""

    mass: float  #: ∫ ν dy
    nu_min: float
    nu_max: float
    T_min: float
    T_max: float
    beta_d: float  #: gap-averaged shear stress over gap-averaged pressure, ∫μ u_y / ∫p


def scalar(form: Any) -> float:
    """The value of an assembled functional (real PETSc: its real part is all of it)."""
    return float(fem.assemble_scalar(form).real)


class WallRows:
    """The wall rows of a Jacobian with a fixed CSR pattern replaced by identity rows
    (the Dirichlet walls of the time stepper); the entries' positions are found on the
    first matrix and reused, the pattern being fixed."""

    def __init__(self, wall_dofs: np.ndarray):
        self.wall_dofs = wall_dofs
        self._rows: np.ndarray | None = None
        self._diag: np.ndarray | None = None

    def apply(self, A: Any) -> Any:
        """``A`` (scipy CSR) with its wall rows made identity rows, in place."""
        if self._rows is None or self._diag is None:
            rows = np.repeat(np.arange(A.shape[0]), np.diff(A.indptr))
            wall = np.isin(rows, self.wall_dofs)
            self._rows = np.nonzero(wall)[0]
            self._diag = np.nonzero(wall & (rows == A.indices))[0]
            if self._diag.size != self.wall_dofs.size:  # pragma: no cover - structural
                raise RuntimeError("wall dofs without a diagonal entry in the Jacobian pattern")
        self.apply_data(A.data)
        return A

    def apply_data(self, data: np.ndarray) -> np.ndarray:
        """The same on the value array of a matrix of the pattern :meth:`apply` saw first."""
        if self._rows is None or self._diag is None:  # pragma: no cover - usage
            raise RuntimeError("WallRows.apply_data before the pattern was seen by apply")
        data[self._rows] = 0.0
        data[self._diag] = 1.0
        return data


class FlowForms:
    """What a :class:`FlowProblem` compiles, per (model, mesh nodes, degree): the mesh, the mixed
    space, the Functions U and U̇, the constants H, e and the shift, the forms (residual,
    Jacobian, diagnostics), the fields' dofs and coordinates, the wall rows, the Jacobian's
    CSR pattern and the mass weights. Kept per process (:data:`_FORMS`, bounded), so that a
    second run on the same mesh does not process the forms again; the problems sharing one
    set bind their own H and e before every assembly (:meth:`FlowProblem.bind`)."""

    def __init__(self, model: Model, nodes: np.ndarray, degree: int):
        self.model = model
        self.degree = degree
        self.mesh = mesh_from_nodes(nodes)
        self.nodes = nodes
        msh = self.mesh
        self.V = fem.functionspace(msh, mixed_space_element(msh, self.degree))
        self.U = fem.Function(self.V, name="U")
        self.Udot = fem.Function(self.V, name="Udot")
        self.H = fem.Constant(msh, 1.0)
        self.e = fem.Constant(msh, 0.9)
        self.shift = fem.Constant(msh, 0.0)
        self.quadrature_degree = 3 * self.degree + 2
        dx = ufl.dx(metadata={"quadrature_degree": self.quadrature_degree})

        U, Ud = self.U, self.Udot
        nu, u, v, th = (U[i] for i in range(4))
        T = ufl.exp(th)
        rates = (Ud[0], Ud[1], Ud[2], T * Ud[3])
        W = ufl.TestFunction(self.V)
        dU = ufl.TrialFunction(self.V)
        F = residual(model, (nu, u, v, T), rates, [W[i] for i in range(4)], self.H, self.e, self.quadrature_degree)
        J = ufl.derivative(F, U, dU) + self.shift * ufl.derivative(F, Ud, dU)
        c = transport(model, nu, T, self.H, self.e)
        self._F = fem.form(F)
        self._J = fem.form(J)
        self._mass = fem.form(nu * dx)
        self._mass_weights = fem.form(W[0] * dx)  # ∫ν = w·x: the mass functional is linear in U
        self._stress = fem.form(c["mu"] * u.dx(0) * dx)
        self._pressure = fem.form(c["p"] * dx)

        self.sub = [collapse(self.V.sub(i)) for i in range(4)]
        self.coords = [Vi.tabulate_dof_coordinates()[:, 0] for Vi, _ in self.sub]
        self.order = [np.argsort(xc) for xc in self.coords]
        walls = []
        values = []
        for i, g in ((1, lambda y: y), (2, lambda y: 0.0 * y)):
            dofs = self.sub[i][1]
            at = np.isclose(np.abs(self.coords[i]), 0.5)
            walls.append(dofs[at])
            values.append(g(self.coords[i][at]))
        self.wall_dofs = np.concatenate(walls).astype(np.int32)
        self.wall_values = np.concatenate(values)
        self.size = self.V.dofmap.index_map.size_local * self.V.dofmap.index_map_bs
        self._Jcsr = fem.create_matrix(self._J)
        self._walls = WallRows(self.wall_dofs)
        self._walls.apply(self._Jcsr.to_scipy())  # positions of the wall entries in the fixed pattern
        nnz = int(self._Jcsr.indptr[self.size])
        self._nnz = nnz
        self.pattern = (self._Jcsr.indptr[: self.size + 1].copy(), self._Jcsr.indices[:nnz].copy())
        w = np.zeros(self.size)
        fem.assemble_vector(w, self._mass_weights)
        self.mass_weights = w

    def release(self) -> None:
        """Nothing to destroy (no PETSc objects): for the memo table's eviction hook."""


#: the compiled forms of the time stepper (fem_band.core.cache.BOUNDS["flow-forms"])
_FORMS: Memo[tuple[Any, bytes, int], FlowForms] = Memo("flow-forms")


class FlowStates:
    """What the 1D flow (:class:`FlowProblem`) and the 2D flow
    (:class:`fem_band.dynamics2d.problem.FlowProblem2D`) share: the parameters, validated
    before anything is built (:meth:`_parameters`), the admissibility rule and the assembly of
    dF/dU + shift·dF/dU̇ into the fixed CSR matrix. A subclass sets ``sub``, ``size``, ``U``,
    ``Udot``, ``shift``, ``_J``, ``_Jcsr`` and ``_walls``; :meth:`bind` puts its parameters
    into the forms' constants before an assembly (nothing to do where they are its own)."""

    sub: list[Any]
    size: int
    U: Any
    Udot: Any
    shift: Any
    _J: Any
    _Jcsr: Any
    _walls: WallRows

    def _parameters(self, model: Model | str, nu_bar: float, H: float, e: float, degree: int) -> None:
        self.model = get_model(model)
        self.uniform = UniformState(self.model, nu_bar, H, e)  # validates ν̄, H, e
        self.nu_bar, self.H_value, self.e_value = self.uniform.nu, self.uniform.H, self.uniform.e
        self.nu_lim = float(self.model.nu_limit)
        self.degree = check_degree(degree)

    def bind(self) -> None:
        """This problem's parameters into the constants of its forms (none to bind here)."""

    def nu_dofs(self) -> np.ndarray:
        return np.asarray(self.sub[0][1])

    def admissible(self, x: np.ndarray) -> bool:
        """Finite values and 0 < ν < ν_lim at every node."""
        nu = x[self.sub[0][1]]
        return bool(np.all(np.isfinite(x)) and np.all(nu > 0.0) and np.all(nu < self.nu_lim))

    def check_state(self, x: np.ndarray, what: str = "initial state") -> None:
        if x.shape != (self.size,):
            raise InputError(f"{what}: {x.size} values, expected {self.size}")
        if not self.admissible(x):
            raise InputError(f"{what}: needs finite values and 0 < nu < {self.nu_lim:g} at every node")

    def _assembled(self, x: np.ndarray, xdot: np.ndarray, shift: float) -> Any:
        """dF/dU + shift·dF/dU̇ at (x, xdot) in the fixed CSR matrix (wall rows as assembled)."""
        self.bind()
        self.U.x.array[:] = x
        self.Udot.x.array[:] = xdot
        self.shift.value = float(shift)  # type: ignore[assignment]
        M = self._Jcsr
        M.set_value(0.0)
        fem.assemble_matrix(M, self._J)
        return M

    def jacobian(self, x: np.ndarray, xdot: np.ndarray, shift: float) -> Any:
        """dF/dU + shift·dF/dU̇ as scipy CSR, wall rows replaced by identity rows (fixed pattern)."""
        return self._walls.apply(self._assembled(x, xdot, shift).to_scipy())


class FlowProblem(FlowStates):
    """The flow of ``model`` at (ν̄, H, e) on one mesh and degree: forms, wall rows, diagnostics."""

    def __init__(
        self,
        model: Model | str,
        nu_bar: float,
        H: float,
        e: float = 0.9,
        *,
        mesh: str = DEFAULT_MESH,
        degree: int = DEFAULT_DEGREE,
    ):
        self._parameters(model, nu_bar, H, e, degree)
        self.mesh_name = mesh
        nodes = mesh_nodes(mesh)  # the size guard at this degree on every call, cached or not
        check_size(nodes.size - 1, self.degree, f"mesh = {mesh!r} ({nodes.size - 1} cells) at degree = {self.degree}")
        # keyed by the nodes, not the name: a mesh file rewritten in the same process is another mesh
        key = (self.model, nodes.tobytes(), self.degree)
        c = _FORMS.get_or_make(key, lambda: FlowForms(self.model, nodes, self.degree))
        self.mesh, self.nodes, self.V, self.U, self.Udot = c.mesh, c.nodes, c.V, c.U, c.Udot
        self.H, self.e, self.shift, self.quadrature_degree = c.H, c.e, c.shift, c.quadrature_degree
        self._F, self._J, self._mass, self._mass_weights = c._F, c._J, c._mass, c._mass_weights
        self._stress, self._pressure = c._stress, c._pressure
        self.sub, self.coords, self.order = c.sub, c.coords, c.order
        self.wall_dofs, self.wall_values, self.size = c.wall_dofs, c.wall_values, c.size
        self._Jcsr, self._walls, self._nnz, self.pattern = c._Jcsr, c._walls, c._nnz, c.pattern
        self.mass_weights = c.mass_weights
        self._F_array = np.zeros(self.size)
        self.bind()

    def bind(self) -> None:
        """This problem's H and e into the (possibly shared) constants of the forms."""
        self.H.value = float(self.H_value)  # type: ignore[assignment]
        self.e.value = float(self.e_value)  # type: ignore[assignment]

    # ----------------------------------------------------------------- states
    def field(self, x: np.ndarray, i: int) -> tuple[np.ndarray, np.ndarray]:
        """(ascending coordinates, values) of field i of the vector x."""
        o = self.order[i]
        return self.coords[i][o], x[self.sub[i][1][o]]

    def uniform_vector(self) -> np.ndarray:
        """Uniform shear ν̄, u = y, v = 0, θ = ln T0: an exact discrete steady state."""
        x = np.zeros(self.size)
        x[self.sub[0][1]] = self.nu_bar
        x[self.sub[1][1]] = self.coords[1]
        x[self.sub[3][1]] = np.log(self.uniform.T0)
        return x

    def set_fields(self, x: np.ndarray, fields: dict[str, tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
        """x with each named field ("nu", "u", "v", "T" or "theta") replaced by its values
        interpolated (linearly, or exactly where the nodes coincide) from (y, values)."""
        out = x.copy()
        for name, (y, f) in fields.items():
            i = {"nu": 0, "u": 1, "v": 2, "T": 3, "theta": 3}[name]
            vals = np.interp(self.coords[i], np.asarray(y, float), np.asarray(f, float))
            out[self.sub[i][1]] = np.log(vals) if name == "T" else vals
        return out

    def snapshot(self, x: np.ndarray) -> Snapshot:
        self.bind()
        self.U.x.array[:] = x
        nu = x[self.sub[0][1]]
        T = np.exp(x[self.sub[3][1]])
        stress = scalar(self._stress)
        pressure = scalar(self._pressure)
        return Snapshot(
            mass=scalar(self._mass),
            nu_min=float(nu.min()),
            nu_max=float(nu.max()),
            T_min=float(T.min()),
            T_max=float(T.max()),
            beta_d=float(stress / pressure),
        )

    def beta_d(self, x: np.ndarray) -> float:
        """∫μu_y / ∫p of x: :attr:`Snapshot.beta_d` alone (two functionals, not five numbers:
        the time stepper's observer asks for it at every accepted step)."""
        self.bind()
        self.U.x.array[:] = x
        return float(scalar(self._stress) / scalar(self._pressure))

    def mass(self, x: np.ndarray) -> float:
        """∫ν dy = w·x (w = ∫ q_j dy over the ν test functions; exact, ν lies in the space)."""
        return float(self.mass_weights @ x)

    # --------------------------------------------------------------- assembly
    def residual(self, x: np.ndarray, xdot: np.ndarray) -> np.ndarray:
        """F(U, U̇) with the wall rows U_i − g_i; all-NaN for an inadmissible state."""
        if not self.admissible(x) or not np.all(np.isfinite(xdot)):
            return np.full(self.size, np.nan)
        self.bind()
        self.U.x.array[:] = x
        self.Udot.x.array[:] = xdot
        F = self._F_array
        F[:] = 0.0
        fem.assemble_vector(F, self._F)  # into one array: no allocation per call
        F[self.wall_dofs] = x[self.wall_dofs] - self.wall_values
        return F.copy()

    def jacobian_values(self, x: np.ndarray, xdot: np.ndarray, shift: float) -> np.ndarray:
        """The values of :meth:`jacobian` in the fixed CSR pattern :attr:`pattern` (indptr,
        indices), without building a scipy matrix: what the time stepper passes to PETSc."""
        return self._walls.apply_data(csr_values(self._assembled(x, xdot, shift))[: self._nnz])

    def T_of(self, x: np.ndarray) -> np.ndarray:
        return np.exp(x[self.sub[3][1]])

    def f1(self, nu: np.ndarray) -> np.ndarray:
        return np.asarray(self.model.f1(nu, self.e_value, NUMPY), dtype=float)


__all__ = ["FIELDS", "FlowProblem", "FlowStates", "Snapshot", "scalar"]

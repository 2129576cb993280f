"""The semi-discrete 2D flow F(t, U, U̇) = 0 on the x-periodic channel, for PETSc TS.

The same unknowns and conventions as the 1D flow (:mod:`fem_band.dynamics.problem`):
U = (ν, u, v, θ) with T = e^θ, in Q_{p−1} × Q_p × Q_p × Q_p (GLL nodes) on the
prism surface of :mod:`.geometry`; walls u = ±½, v = 0 as algebraic rows;
adiabatic walls natural; an inadmissible trial state (ν ∉ (0, ν_lim), non-finite)
makes the residual NaN, so TS retries the step smaller.

The residual is :func:`fem_band.physics.forms.residual` with its x-derivative
slots filled by real derivatives: first = ∂x of (ν, u, v, T) (∂x = e_θ·∇, exact on
each flat cell). That form is strong in x; its second x-derivatives appear only
linearly, as c_k f_k,xx with f = (u, v, T) and c_k = ∂(integrand)/∂(f_k,xx) taken
from the residual itself by ``ufl.diff`` (c_k = −(ζ+μ)w, −μz, −κs). A continuous
Q_p field's ∂x jumps across the edges x = const, so a cell-wise f_xx would miss a
line measure there; instead those terms are integrated by parts along the periodic
x, ∫ c_k f_k,xx → −∫ ∂x(c_k) f_k,x (c_k is continuous: no edge terms). This is the
operator the last version built from the cell-wise f_xx plus the interior-edge
terms −∫_E {c_k}[[∂x f_k n_x]] (tests/dynamics2d/test_geometry.py checks that
identity for the Laplacian): the same residual and Jacobian to rounding at an
x-invariant state (measured 1e-16 relative), to the quadrature error elsewhere —
without the interior-facet integrals, whose 2-cell blocks had doubled the
Jacobian's pattern (1.13e6 → 4.9e5 nonzeros at N_x 8, uniform8, Q4) and half its
assembly (docs/measurements.md §18). The mixed ∂y∂x terms need no such treatment
on this mesh: its edges run along x or along y, and ∂x of a continuous field is
continuous across the edges along x.

Quadrature (:func:`cell_rule`): Gauss–Jacobi, exact to degree 3p+2 along y (the 1D
flow's and the k_x solver's rule: an x-invariant state is integrated exactly as in
1D) and 2p+1 along x. Linearised about an x-invariant base the x-integrands are
polynomials of degree ≤ 2p (ν u_t w, ν T_t s), so that rule integrates the
linear operator exactly: its eigenvalues are those of the 3p+2 rule to rounding
(2p−1 changed the Jacobian at the base by 6e-4, measured); only nonlinear
x-dependent states see the lower x rule (residual 1.1e-7 relative at N_x 8, Q4 for
a resolved O(0.1) harmonic).

Mass: the mass row is ∫ ν_t q − ν v q_y + ∂x(ν u) q; with q = 1 it is d/dt ∫ν
(∂x(νu) is the exact cell-wise derivative of a continuous periodic product, of
degree 2p−2 in x and 2p−1 in y, integrated exactly by the rule above), so ∫ν is
conserved to rounding as in 1D.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import ufl

from fem_band.banded.meshes import mesh_nodes
from fem_band.core.compat import collapse, dolfinx
from fem_band.core.errors import InputError
from fem_band.core.progress import mark
from fem_band.dynamics.problem import FlowStates, Snapshot, WallRows, scalar
from fem_band.dynamics.spaces import check_degree, mixed_space_element
from fem_band.dynamics2d.geometry import PeriodicStrip
from fem_band.physics.forms import XDerivatives, residual, transport
from fem_band.physics.models import Model
from fem_band.spectra.fem.resolution import MAX_DOFS_ENV, max_dofs

fem = dolfinx.fem


def unknowns(nx: int, ny: int, degree: int) -> int:
    """Unknowns of the mixed space on nx × ny cells (x periodic): Q_{p−1} + 3 Q_p."""
    p = int(degree)
    return nx * (p - 1) * (ny * (p - 1) + 1) + 3 * nx * p * (ny * p + 1)


def check_size(nx: int, ny: int, degree: int) -> int:
    """The size guard, before anything is built: InputError (exit 2) beyond
    :func:`fem_band.spectra.fem.resolution.max_dofs` unknowns."""
    if int(nx) < 3 or int(ny) < 1:
        raise InputError(f"cells = {nx} {ny} is outside the allowed range: NX >= 3, NY >= 1")
    n = unknowns(int(nx), int(ny), check_degree(degree))
    limit = max_dofs()
    if n > limit:
        raise InputError(
            f"cells = {nx} {ny} at degree {degree}: {n} unknowns exceed the allowed range of at most {limit} "
            f"unknowns (raise it with the environment variable {MAX_DOFS_ENV})"
        )
    return n


def reference_x_axis(strip: PeriodicStrip) -> int | None:
    """The reference axis (0 or 1) of the quadrilateral that runs along x in every cell
    (on all ranks), or None if the cells differ. Read from the geometry: reference axis 0
    runs from a cell's vertex 0 to its vertex 1, and y is the 3D coordinate 0."""
    from fem_band.core.compat import MPI

    msh = strip.mesh
    n = msh.topology.index_map(2).size_local
    g = dolfinx.mesh.entities_to_geometry(msh, 2, np.arange(n, dtype=np.int32), False)
    X = msh.geometry.x
    d = X[g[:, 1]] - X[g[:, 0]]
    along_y = np.abs(d[:, 0]) > 0.5 * np.linalg.norm(d, axis=1)
    votes = (int(np.sum(~along_y)), int(np.sum(along_y)))
    x0, x1 = (strip.comm.allreduce(v, op=MPI.SUM) for v in votes)
    if x1 == 0:
        return 0
    if x0 == 0:
        return 1
    return None


def cell_rule(strip: PeriodicStrip, qx: int, qy: int) -> dict[str, Any]:
    """The cell quadrature: the tensor product of Gauss–Jacobi rules exact to degree ``qx``
    along x and ``qy`` along y (UFL metadata of a custom rule). The cells' reference axes are
    read from the mesh: the rule needs every cell to have the same one along x (the prism's
    cells do, :class:`.geometry.PeriodicStrip`); otherwise the isotropic rule of degree
    max(qx, qy)."""
    import basix

    def line(d: int) -> tuple[np.ndarray, np.ndarray]:
        pts, wts = basix.make_quadrature(basix.CellType.interval, int(d), rule=basix.QuadratureType.gauss_jacobi)
        return np.asarray(pts, dtype=float)[:, 0], np.asarray(wts, dtype=float)

    axis = reference_x_axis(strip)
    if axis is None or qx >= qy:
        return {"quadrature_degree": max(qx, qy)}
    (px, wx), (py, wy) = line(qx), line(qy)
    a, b = (px, py) if axis == 0 else (py, px)
    wa, wb = (wx, wy) if axis == 0 else (wy, wx)
    A, B = np.meshgrid(a, b, indexing="ij")
    points = np.column_stack([A.ravel(), B.ravel()])
    weights = np.outer(wa, wb).ravel()
    return {"quadrature_rule": "custom", "quadrature_points": points, "quadrature_weights": weights}


def with_rule(form: Any, rule: dict[str, Any]) -> Any:
    """``form`` with every cell integral on the quadrature ``rule`` (UFL metadata)."""
    return ufl.Form(
        [itg.reconstruct(metadata=rule) if itg.integral_type() == "cell" else itg for itg in form.integrals()]
    )


@dataclass(frozen=True)
class Snapshot2D(Snapshot):
    """Diagnostics of one 2D state; ``beta_d`` is the wall-averaged shear stress over the
    wall-averaged pressure, ∮_walls μ u_y / ∮_walls p."""


class FlowProblem2D(FlowStates):
    """The 2D flow of ``model`` at (ν̄, H, e) on an x-periodic strip of length L_x with
    ``nx`` cells along x and the y nodes of the 1D mesh called ``y_mesh`` (uniform<N>,
    wall<N>[-a], a file: :func:`fem_band.banded.meshes.mesh_nodes`)."""

    def __init__(
        self,
        model: Model | str,
        nu_bar: float,
        H: float,
        e: float = 0.9,
        *,
        Lx: float,
        nx: int,
        y_mesh: str,
        degree: int = 4,
        comm: Any = None,
        quadrature_degree: int | None = None,
        x_quadrature_degree: int | None = None,
    ):
        self._parameters(model, nu_bar, H, e, degree)
        self.y_mesh = y_mesh
        y_nodes = mesh_nodes(y_mesh)
        self.n_unknowns = check_size(nx, y_nodes.size - 1, self.degree)
        self.strip = PeriodicStrip(Lx, nx, y_nodes, comm)
        self.Lx = self.strip.Lx
        msh = self.mesh = self.strip.mesh
        self.V = fem.functionspace(msh, mixed_space_element(msh, self.degree))
        self.U = fem.Function(self.V, name="U")
        self.Udot = fem.Function(self.V, name="Udot")
        self.H = fem.Constant(msh, float(self.H_value))
        self.e = fem.Constant(msh, float(self.e_value))
        self.shift = fem.Constant(msh, 0.0)
        self.quadrature_degree = qd = int(quadrature_degree or 3 * self.degree + 2)
        self.x_quadrature_degree = qx = min(qd, int(x_quadrature_degree or 2 * self.degree + 1))
        md = {"quadrature_degree": qd}
        S = self.strip
        rule = cell_rule(S, qx, qd)
        dx = ufl.dx(metadata=rule)

        U, Ud = self.U, self.Udot
        nu, u, v, th = (U[i] for i in range(4))
        T = ufl.exp(th)
        rates = (Ud[0], Ud[1], Ud[2], T * Ud[3])
        W = ufl.TestFunction(self.V)
        tests = [W[i] for i in range(4)]
        dU = ufl.TrialFunction(self.V)
        first = (S.dx(nu), S.dx(u), S.dx(v), S.dx(T))
        second = tuple(ufl.variable(S.dx(f)) for f in (first[1], first[2], first[3]))
        Fc = residual(self.model, (nu, u, v, T), rates, tests, self.H, self.e, qd, x=XDerivatives(first, (0, *second)))
        integrand = sum(itg.integrand() for itg in Fc.integrals())
        # the x-fluxes' second derivatives integrated by parts along the periodic x (module docstring)
        F0 = residual(self.model, (nu, u, v, T), rates, tests, self.H, self.e, qd, x=XDerivatives(first, (0, 0, 0, 0)))
        flux = sum(S.dx(ufl.diff(integrand, var)) * g for var, g in zip(second, first[1:]))
        F = with_rule(F0 - flux * ufl.dx, rule)
        J = ufl.derivative(F, U, dU) + self.shift * ufl.derivative(F, Ud, dU)
        co = transport(self.model, nu, T, self.H, self.e)
        ds = ufl.ds(metadata=md)
        self._F = fem.form(F)
        self._J = fem.form(J)
        self._mass = fem.form(nu * dx)
        self._wall_stress = fem.form(co["mu"] * u.dx(0) * ds)
        self._wall_pressure = fem.form(co["p"] * ds)

        self.sub = [collapse(self.V.sub(i)) for i in range(4)]
        self.points = [Vi.tabulate_dof_coordinates() for Vi, _ in self.sub]
        self.xy = [S.flat(P) for P in self.points]  #: per field (x, y) of its dofs
        walls, values = [], []
        for i in (1, 2):
            y = self.xy[i][1]
            at = np.isclose(np.abs(y), 0.5)
            walls.append(self.sub[i][1][at])
            values.append(y[at] if i == 1 else 0.0 * y[at])
        self.wall_dofs = np.concatenate(walls).astype(np.int32)
        self.wall_values = np.concatenate(values)
        imap = self.V.dofmap.index_map
        self.size = (imap.size_local + imap.num_ghosts) * self.V.dofmap.index_map_bs
        self._Jcsr = fem.create_matrix(self._J)
        self._walls = WallRows(self.wall_dofs)

    # ----------------------------------------------------------------- states
    def uniform_vector(self) -> np.ndarray:
        """Uniform shear ν̄, u = y, v = 0, θ = ln T0: an exact discrete steady state."""
        x = np.zeros(self.size)
        x[self.sub[0][1]] = self.nu_bar
        x[self.sub[1][1]] = self.xy[1][1]
        x[self.sub[3][1]] = np.log(self.uniform.T0)
        return x

    def from_profiles(
        self, fields: dict[str, tuple[np.ndarray, np.ndarray]], x: np.ndarray | None = None
    ) -> np.ndarray:
        """A state with each named field ("nu", "u", "v", "T" or "theta") a function of y
        only, interpolated (linearly, exactly where the nodes coincide) from (y, values)."""
        out = self.uniform_vector() if x is None else x.copy()
        for name, (y, f) in fields.items():
            i = {"nu": 0, "u": 1, "v": 2, "T": 3, "theta": 3}[name]
            vals = np.interp(self.xy[i][1], np.asarray(y, float), np.asarray(f, float))
            out[self.sub[i][1]] = np.log(vals) if name == "T" else vals
        return out

    def mass(self, x: np.ndarray) -> float:
        """∫ν over the strip divided by L_x (the gap-averaged density, ν̄ for uniform shear)."""
        self.U.x.array[:] = x
        return scalar(self._mass) / self.Lx

    def snapshot(self, x: np.ndarray) -> Snapshot2D:
        self.U.x.array[:] = x
        nu = x[self.sub[0][1]]
        T = np.exp(x[self.sub[3][1]])
        return Snapshot2D(
            mass=scalar(self._mass) / self.Lx,
            nu_min=float(nu.min()),
            nu_max=float(nu.max()),
            T_min=float(T.min()),
            T_max=float(T.max()),
            beta_d=scalar(self._wall_stress) / scalar(self._wall_pressure),
        )

    # --------------------------------------------------------------- assembly
    def residual(self, x: np.ndarray, xdot: np.ndarray) -> np.ndarray:
        """F(U, U̇) with the wall rows U_i − g_i; all-NaN for an inadmissible state."""
        if not self.admissible(x) or not np.all(np.isfinite(xdot)):
            return np.full(self.size, np.nan)
        self.U.x.array[:] = x
        self.Udot.x.array[:] = xdot
        F = fem.assemble_vector(self._F).array.copy()
        F[self.wall_dofs] = x[self.wall_dofs] - self.wall_values
        return F

    def jacobian(self, x: np.ndarray, xdot: np.ndarray, shift: float) -> Any:
        """dF/dU + shift·dF/dU̇ as scipy CSR, wall rows replaced by identity rows."""
        mark("time-step")  # inside the TS callback (fem_band.core.progress: a test's Ctrl-C moment)
        return super().jacobian(x, xdot, shift)


__all__ = ["FlowProblem2D", "Snapshot2D", "check_size", "unknowns"]

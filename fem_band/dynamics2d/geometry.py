"""The channel periodic along the flow, as a surface in 3D: what makes x periodic in dolfinx.

dolfinx has no periodic constraint without dolfinx_mpc. The strip
x ∈ [0, L_x) (periodic) × y ∈ [−½, ½] is meshed instead as the surface of a
regular prism in 3D (gdim 3, tdim 2): the 3D coordinate X₀ is y (the axis), and
the cross-section is a regular polygon of N_x sides, each of length h = L_x/N_x,
circumradius R = L_x / (2 N_x sin(π/N_x)). Each cell is a flat rectangle
h × Δy, so the surface is *exactly* isometric to the flat periodic strip (its
perimeter is L_x; it is not the round cylinder, whose faceted approximation
would carry a geometric error): the finite-element space on it is the tensor
product Q_p space of the periodic strip, nothing more and nothing less, and the
seam x = 0 ≡ L_x is an ordinary interior edge. Only the two end polygons are
boundary facets (the walls).

Derivatives: ∂y = e₀·∇ = ``f.dx(0)`` (e₀ is tangent to every cell), which is
what :func:`fem_band.physics.forms.residual` takes as its y-derivative, and
∂x = e_θ·∇ with e_θ the unit chord direction of each cell (a DG0 vector field,
exact on each flat cell). The mesh is built from points and cells by
``dolfinx.mesh.create_mesh`` with keyword arguments (dolfinx 0.9 and 0.11 order
the positional ones differently); under MPI rank 0 passes the cells and the
mesh is partitioned with shared-facet ghosts (what interior-facet integrals need;
the residual of :mod:`.problem` has none since its x-fluxes are integrated by parts,
:meth:`PeriodicStrip.dS_across_x` serves the geometry test's edge-term form).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import ufl

from fem_band.core.compat import MPI, dolfinx, shared_facet_partitioner
from fem_band.core.errors import InputError

fem = dolfinx.fem


class PeriodicStrip:
    """The mesh of [0, L_x) × [−½, ½] on the prism surface and its flat derivatives."""

    def __init__(self, Lx: float, nx: int, y_nodes: np.ndarray, comm: Any = None):
        Lx, nx = float(Lx), int(nx)
        if not (np.isfinite(Lx) and Lx > 0):
            raise InputError(f"Lx = {Lx} is outside the allowed range (0, inf)")
        if nx < 3:
            raise InputError(f"cells along x = {nx} is outside the allowed range >= 3")
        y = np.asarray(y_nodes, dtype=float)
        if y.ndim != 1 or y.size < 2 or not np.all(np.diff(y) > 0):
            raise InputError("y nodes must be ascending, at least two")
        self.comm = comm or MPI.COMM_SELF
        self.Lx, self.nx, self.y_nodes = Lx, nx, y
        self.ny = y.size - 1
        self.h = Lx / nx
        self.R = Lx / (2.0 * nx * np.sin(np.pi / nx))
        theta = 2.0 * np.pi * np.arange(nx) / nx
        if self.comm.rank == 0:
            # point (i, j): angle i, axial position j
            pts = np.zeros((nx * (y.size), 3))
            ii, jj = np.meshgrid(np.arange(nx), np.arange(y.size), indexing="ij")
            pts[:, 0] = y[jj.ravel()]
            pts[:, 1] = self.R * np.cos(theta[ii.ravel()])
            pts[:, 2] = self.R * np.sin(theta[ii.ravel()])
            idx = lambda i, j: (i % nx) * y.size + j  # noqa: E731
            gi, gj = np.meshgrid(np.arange(nx), np.arange(self.ny), indexing="ij")
            ci, cj = gi.ravel(), gj.ravel()
            # dolfinx quadrilateral vertex order: (0,0), (1,0), (0,1), (1,1)
            cells = np.column_stack([idx(ci, cj), idx(ci + 1, cj), idx(ci, cj + 1), idx(ci + 1, cj + 1)])
        else:
            pts = np.zeros((0, 3))
            cells = np.zeros((0, 4), dtype=np.int64)
        import basix.ufl

        domain = ufl.Mesh(basix.ufl.element("Lagrange", "quadrilateral", 1, shape=(3,)))
        kw: dict[str, Any] = {}
        if self.comm.size > 1:
            kw["partitioner"] = shared_facet_partitioner()
        self.mesh = dolfinx.mesh.create_mesh(self.comm, cells=cells.astype(np.int64), x=pts, e=domain, **kw)
        V0 = fem.functionspace(self.mesh, ("DG", 0, (3,)))
        self.e_theta = fem.Function(V0, name="e_theta")
        # the centre of each flat cell lies on its chord's perpendicular bisector: e_θ there is the chord direction
        self.e_theta.interpolate(lambda X: _tangent(X))
        self._across: Any = None

    def dS_across_x(self, metadata: dict[str, Any] | None = None) -> Any:
        """The interior-facet measure restricted to the edges x = const (where n_x = ±1;
        on the edges along x n_x = 0, and leaving them out thins the Jacobian's pattern)."""
        if self._across is None:
            msh = self.mesh
            tdim = msh.topology.dim
            msh.topology.create_connectivity(tdim - 1, tdim)
            imap = msh.topology.index_map(tdim - 1)
            facets = np.arange(imap.size_local + imap.num_ghosts, dtype=np.int32)
            g = dolfinx.mesh.entities_to_geometry(msh, tdim - 1, facets, False)
            X = msh.geometry.x[g]
            axial = np.abs(X[:, 0, 0] - X[:, 1, 0]) > 1e-12  # the edge runs along y: it lies across x
            sel = facets[axial]
            self._across = dolfinx.mesh.meshtags(msh, tdim - 1, sel, np.ones(sel.size, dtype=np.int32))
        return ufl.Measure("dS", domain=self.mesh, subdomain_data=self._across, metadata=metadata or {})(1)

    def dx(self, f: Any) -> Any:
        """∂f/∂x (UFL), exact on each flat cell."""
        return ufl.dot(ufl.grad(f), self.e_theta)

    @staticmethod
    def dy(f: Any) -> Any:
        """∂f/∂y (UFL)."""
        return f.dx(0)

    def n_x(self) -> Any:
        """The x-component of the (in-surface) facet normal: ±1 on edges across x, 0 on edges along it."""
        return ufl.dot(ufl.FacetNormal(self.mesh), self.e_theta)

    def flat(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(x ∈ [0, L_x), y) of 3D points X (shape (n, 3)) on the prism."""
        X = np.asarray(X, dtype=float)
        phi = np.mod(np.arctan2(X[:, 2], X[:, 1]), 2.0 * np.pi)
        step = 2.0 * np.pi / self.nx
        i = np.minimum(np.floor(phi / step + 1e-12), self.nx - 1)
        a0, a1 = i * step, (i + 1) * step
        P0 = np.column_stack([np.cos(a0), np.sin(a0)]) * self.R
        P1 = np.column_stack([np.cos(a1), np.sin(a1)]) * self.R
        d = P1 - P0
        t = np.sum((X[:, 1:] - P0) * d, axis=1) / np.sum(d * d, axis=1)
        x = np.mod((i + np.clip(t, 0.0, 1.0)) * self.h, self.Lx)
        x[np.isclose(x, self.Lx, rtol=0, atol=1e-12 * self.Lx)] = 0.0
        return x, X[:, 0].copy()

    def area(self) -> float:
        one = fem.form(fem.Constant(self.mesh, 1.0) * ufl.dx)
        return float(self.comm.allreduce(fem.assemble_scalar(one), op=MPI.SUM))


def _tangent(X: np.ndarray) -> np.ndarray:
    r = np.hypot(X[1], X[2])
    return np.vstack([np.zeros_like(r), -X[2] / r, X[1] / r])


__all__ = ["PeriodicStrip"]

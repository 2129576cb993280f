"""The discrete spaces of route 3: elements, the interval mesh, the dof layout.

Numbers of the layout (which dofs are which field, where they sit along the
gap, which are Dirichlet) are computed once per space and held in an immutable
:class:`Layout` that every other part of the solver reads; nothing else
inspects the dolfinx space.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from fem_band.core.compat import MPI, collapse, dolfinx
from fem_band.core.errors import InputError

FIELDS = ("nu", "u", "v", "T")


def field_element(msh: Any, degree: int) -> Any:
    """Scalar Lagrange element of ``degree`` with Gauss–Lobatto–Legendre nodes
    (well conditioned at high degree)."""
    import basix
    import basix.ufl

    return basix.ufl.element(
        "Lagrange", msh.basix_cell(), int(degree), lagrange_variant=basix.LagrangeVariant.gll_warped
    )


def mixed_space_element(msh: Any, degree: int) -> Any:
    """(ν, u, v, T) in P_{p−1} × P_p × P_p × P_p.

    ν one degree lower than v is the stable pairing for the mass equation
    ν_t = −(ν v)_y (as Taylor–Hood for Stokes): with equal orders the
    discrete ν has more freedom than v_y can control, and a spurious neutral
    cell-wise oscillating density mode appears beside the mass mode.
    """
    import basix.ufl

    return basix.ufl.mixed_element([field_element(msh, degree - 1)] + [field_element(msh, degree)] * 3)


def interval_mesh(cells: int, comm: Any = None, grading: Any = None) -> Any:
    """Interval mesh of y ∈ [−1/2, 1/2] with ``cells`` cells; ``grading`` maps
    [−1/2, 1/2] onto itself monotonically (e.g. clustering nodes at the walls)."""
    if int(cells) < 1:
        raise InputError(f"cells = {cells} is outside the allowed range cells >= 1")
    msh = dolfinx.mesh.create_interval(comm or MPI.COMM_SELF, int(cells), [-0.5, 0.5])
    if grading is not None:
        x = msh.geometry.x
        x[:, 0] = grading(x[:, 0])
    return msh


@dataclass(frozen=True)
class Layout:
    """Where the fields of the mixed space live: per field (ν, u, v, T) its dofs in
    the mixed space (``dofs``), their y coordinates (``coords``), the order along
    the gap (``by_y``), its cell-to-dof map in the mixed space (``cell_dofs``) and
    degree; the Dirichlet dofs (u', v' at both walls); ``size`` the number of
    mixed-space dofs (the bordered pencil has one more)."""

    dofs: tuple[np.ndarray, ...]
    coords: tuple[np.ndarray, ...]
    by_y: tuple[np.ndarray, ...]
    cell_dofs: tuple[np.ndarray, ...]
    degrees: tuple[int, ...]
    dirichlet: np.ndarray
    size: int

    @classmethod
    def of(cls, V: Any) -> Layout:
        """The layout of the mixed space ``V`` (collapsed sub-spaces are dropped after)."""
        sub = [collapse(V.sub(c)) for c in range(4)]
        coords = tuple(Vi.tabulate_dof_coordinates()[:, 0] for Vi, _ in sub)
        dofs = tuple(np.asarray(d) for _, d in sub)
        dirichlet = np.concatenate([dofs[c][np.isclose(np.abs(coords[c]), 0.5)] for c in (1, 2)])
        return cls(
            dofs=dofs,
            coords=coords,
            by_y=tuple(np.argsort(xc) for xc in coords),
            cell_dofs=tuple(d[np.asarray(Vi.dofmap.list)] for (Vi, _), d in zip(sub, dofs)),
            degrees=tuple(int(Vi.ufl_element().basix_element.degree) for Vi, _ in sub),
            dirichlet=dirichlet,
            size=int(V.dofmap.index_map.size_local * V.dofmap.index_map_bs),
        )

    def split(self, x: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per field: (sorted dof coordinates, dof values) of a mixed-space vector."""
        return [(xc[order], x[d][order]) for d, xc, order in zip(self.dofs, self.coords, self.by_y)]

    def gap_order(self) -> np.ndarray:
        """All mixed-space dofs in the order of their y along the gap (stable)."""
        y = np.empty(self.size)
        for d, xc in zip(self.dofs, self.coords):
            y[d] = xc
        return np.argsort(y, kind="stable")


__all__ = ["FIELDS", "Layout", "field_element", "interval_mesh", "mixed_space_element"]

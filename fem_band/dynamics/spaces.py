"""The finite-element spaces and meshes of the time stepper.

The one module of :mod:`fem_band.dynamics` that takes them from the eigen-solver's
module, so that the time stepper and the eigen-solver share one discretisation:
(ν, u, v, θ) in P_{p−1} × P_p × P_p × P_p with Gauss–Lobatto–Legendre nodes on
the same mesh — the linearisation of the time stepper about uniform shear is
then the eigen-solver's pencil itself (θ = ln T, T' = T0 θ').
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fem_band.banded.meshes import mesh_nodes
from fem_band.core.errors import InputError
from fem_band.spectra.fem.eigen import StabilitySolver, field_element, interval_mesh, mixed_space_element

#: The default mesh and degree of the time stepper: the banded steady solver's
#: (wall-graded, 24 cells, degree 6), so that a steady end state is resolved as
#: well as the steady solver resolves it and maps onto it without interpolation error.
DEFAULT_MESH = "wall24"
DEFAULT_DEGREE = 6


def gap_mesh(name: str) -> tuple[Any, np.ndarray]:
    """(dolfinx interval mesh, its ascending nodes) of the mesh called ``name``
    (a file meshes/<name>.json, uniform<N> or wall<N>[-<a>])."""
    y = mesh_nodes(name)
    return mesh_from_nodes(y), y


def mesh_from_nodes(y: np.ndarray) -> Any:
    """An interval mesh of the gap with the ascending nodes y (y[0] = −1/2, y[−1] = 1/2)."""
    cells = y.size - 1
    xi = np.linspace(-0.5, 0.5, cells + 1)
    return interval_mesh(cells, grading=lambda x: np.interp(x, xi, y))


def check_degree(degree: int) -> int:
    if not 2 <= int(degree) <= 10:
        raise InputError(f"degree = {degree} is outside the allowed range [2, 10]")
    return int(degree)


__all__ = [
    "DEFAULT_DEGREE",
    "DEFAULT_MESH",
    "StabilitySolver",
    "check_degree",
    "field_element",
    "gap_mesh",
    "mesh_from_nodes",
    "mixed_space_element",
]

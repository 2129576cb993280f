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
from fem_band.spectra.fem.eigen import spectrum as fem_spectrum
from fem_band.spectra.fem.resolution import Resolution, check_size, uniform_resolution
from fem_band.spectra.result import Spectrum

#: The default mesh and degree of the time stepper: the banded steady solver's
#: (wall-graded, 24 cells, degree 6), so that a steady end state is resolved as
#: well as the steady solver resolves it and maps onto it without interpolation error.
DEFAULT_MESH = "wall24"
DEFAULT_DEGREE = 6


def gap_mesh(name: str, degree: int = DEFAULT_DEGREE) -> tuple[Any, np.ndarray]:
    """(dolfinx interval mesh, its ascending nodes) of the mesh called ``name``
    (a file meshes/<name>.json, uniform<N> or wall<N>[-<a>]); refused by the size
    guard at the time stepper's own ``degree`` before anything is built."""
    y = mesh_nodes(name)
    check_size(y.size - 1, int(degree), f"mesh = {name!r} ({y.size - 1} cells) at degree = {int(degree)}")
    return mesh_from_nodes(y), y


def linear_resolution(H: float, e: float) -> Resolution:
    """The resolution policy's mesh for the spectrum of uniform shear at (H, e) (size-guarded)."""
    return uniform_resolution(H, e)


def resolved_spectrum(state: Any, nev: int, res: Resolution, vectors: bool = False) -> Spectrum:
    """Leading eigenvalues of uniform shear at the resolution policy's mesh ``res``: the
    linear rates a run is compared with (the time stepper's own mesh is fixed, and under-
    resolves large gaps: 1.6e-4 relative at H = 1000 on wall24)."""
    return fem_spectrum(state, nev, degree=res.degree, cells=res.cells, vectors=vectors)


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
    "check_size",
    "field_element",
    "gap_mesh",
    "linear_resolution",
    "resolved_spectrum",
    "mesh_from_nodes",
    "mesh_nodes",
    "mixed_space_element",
]

"""One mesh of the gap with everything that is compiled for it.

The steady solver, its evaluators and (made when first needed, released on
demand) the eigen-solver: the unit that :class:`~.problem.BandedProblem`
caches per visited mesh, so forms compile once per mesh.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fem_band.banded.evaluate import Evaluator, _gauss_evaluator
from fem_band.banded.meshes import mesh_from_nodes
from fem_band.banded.steady import SteadySolver
from fem_band.physics.models import Model
from fem_band.spectra.fem.eigen import StabilitySolver

#: the components (index in the eigen-solver's mixed space, field) a base state fills; v = 0
BASE_FIELDS = ((0, "nu"), (1, "u"), (3, "T"))


class Discretisation:
    """One mesh of the gap (ascending ``nodes``) with its steady solver, evaluators and,
    made when first needed, its eigen-solver."""

    def __init__(self, model: Model, nodes: np.ndarray, e: float, degree: int, mesh: Any = None):
        self.nodes = np.asarray(nodes, dtype=float)
        self.model, self.degree = model, int(degree)
        self.mesh = mesh if mesh is not None else mesh_from_nodes(self.nodes)
        self.steady = SteadySolver(model, self.mesh, e=e, degree=self.degree)
        self.evaluator = Evaluator(self.steady)
        self.gauss = _gauss_evaluator(self.steady)
        self._eig: StabilitySolver | None = None
        self._base_nodes: list[tuple[np.ndarray, np.ndarray, str]] | None = None

    @property
    def cells(self) -> int:
        return int(self.nodes.size - 1)

    @property
    def eig(self) -> StabilitySolver:
        if self._eig is None:
            self._eig = StabilitySolver(self.model, degree=self.degree, mesh=self.mesh)
            self._base_nodes = None
        return self._eig

    def base_nodes(self) -> list[tuple[np.ndarray, np.ndarray, str]]:
        """Where a steady state is interpolated into the eigen-solver's space as its base
        state (:meth:`~.problem.BandedProblem.base_function`): (dofs, reference nodes,
        field) of ν, u and T (:meth:`~.evaluate.Evaluator.nodes_of`), made once per
        eigen-solver (the sub-spaces and their dof maps cost ~1.5 ms per state)."""
        E = self.eig
        if self._base_nodes is None:
            self._base_nodes = [(*self.evaluator.nodes_of(E.V.sub(c)), name) for c, name in BASE_FIELDS]
        return self._base_nodes

    def release(self) -> None:
        """Drop the eigen-solver and the steady solver's kept PETSc solvers (remade when
        next needed). Every dolfinx mesh, space and solver holds duplicated MPI
        communicators, of which MPICH has only 2048 per process: adaptive runs must
        not keep one eigen-solver per visited mesh. Its PETSc/SLEPc objects are
        destroyed here, not left to the garbage collector."""
        if self._eig is not None:
            self._eig.release()
        self._eig = None
        self._base_nodes = None
        self.steady.release()


#: discretisations kept per problem besides the base and the current one (see release)
DISC_CACHE = 6


__all__ = ["BASE_FIELDS", "DISC_CACHE", "Discretisation"]

"""The one place that imports the PETSc stack and papers over dolfinx versions.

* ``dolfinx_solver`` (the PyPI wheel ``dolfinx-solver-real``) must be imported
  before dolfinx, petsc4py and slepc4py; Debian's stack has no such module.
* dolfinx 0.9 .. 0.11 differ in a few names used here; each difference is a
  small function below, so no other module tests ``dolfinx.__version__``.
"""

from __future__ import annotations

import importlib.util

if importlib.util.find_spec("dolfinx_solver") is not None:  # PyPI wheel only
    import dolfinx_solver  # noqa: F401  (orders MPI ahead of the bindings)

import dolfinx  # noqa: E402
import dolfinx.fem.petsc  # noqa: E402,F401
from mpi4py import MPI  # noqa: E402
from petsc4py import PETSc  # noqa: E402
from slepc4py import SLEPc  # noqa: E402

DOLFINX_VERSION: tuple[int, int] = tuple(int(x) for x in dolfinx.__version__.split(".")[:2])  # type: ignore[assignment]

__all__ = ["DOLFINX_VERSION", "MPI", "PETSc", "SLEPc", "dolfinx"]

"""MPI for the scenes, imported only when needed.

Serial runs never import mpi4py. Under ``mpirun`` (detected from the launcher's
environment) the communicator comes from mpi4py, imported through
:mod:`fem_band.core.compat` (which orders dolfinx_solver before MPI) whenever the
FEM engine is used; for closed-form/analytic-only runs compat is imported too
when available, because that is always safe.
"""

from __future__ import annotations

import os
from typing import Any

_LAUNCHER_VARS = ("PMI_SIZE", "PMI_RANK", "PMIX_RANK", "OMPI_COMM_WORLD_SIZE", "MPI_LOCALNRANKS", "HYDRA_CONTROL_FD")


def under_mpirun() -> bool:
    """True when this process was started by an MPI launcher."""
    return any(v in os.environ for v in _LAUNCHER_VARS)


class SerialComm:
    """The one-process stand-in with the few mpi4py calls the engine uses."""

    rank = 0
    size = 1

    def bcast(self, obj: Any, root: int = 0) -> Any:
        return obj

    def gather(self, obj: Any, root: int = 0) -> list[Any]:
        return [obj]

    def barrier(self) -> None:
        return None


class MPIComm:
    """mpi4py COMM_WORLD wrapped with the same interface."""

    def __init__(self, comm: Any):
        self._c = comm
        self.rank = comm.Get_rank()
        self.size = comm.Get_size()

    @property
    def mpi(self) -> Any:
        """The mpi4py communicator itself (for solvers that run on the distributed mesh)."""
        return self._c

    def bcast(self, obj: Any, root: int = 0) -> Any:
        return self._c.bcast(obj, root=root)

    def gather(self, obj: Any, root: int = 0) -> list[Any] | None:
        return self._c.gather(obj, root=root)

    def barrier(self) -> None:
        self._c.Barrier()


def world(need_fem: bool) -> SerialComm | MPIComm:
    """COMM_WORLD under mpirun, else a serial stand-in (no MPI import)."""
    if not under_mpirun():
        return SerialComm()
    try:
        from fem_band.core import compat  # noqa: F401  (dolfinx_solver before mpi4py)
    except ImportError:
        if need_fem:
            raise
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    return SerialComm() if comm.Get_size() == 1 else MPIComm(comm)


__all__ = ["MPIComm", "SerialComm", "under_mpirun", "world"]

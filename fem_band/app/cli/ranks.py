"""The command line under an MPI launcher (``mpiexec -n N fem-band ...``): rank 0
speaks, and every rank ends with rank 0's status, after rank 0 has written.

Ranks are read from the launcher's environment, so that a command that needs no
MPI (a usage error, the analytic route) starts none until its very end.
"""

from __future__ import annotations

import os
import sys

#: Environment variables in which MPI launchers (MPICH/Hydra, Open MPI, PMIx) give the rank.
_RANK_VARS = ("PMI_RANK", "OMPI_COMM_WORLD_RANK", "PMIX_RANK")
#: ... and the number of ranks.
_SIZE_VARS = ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "OMPI_UNIVERSE_SIZE")


def _env_int(names: tuple[str, ...]) -> int | None:
    for var in names:
        value = os.environ.get(var, "")
        if value.isdigit():
            return int(value)
    return None


def launcher_rank() -> int:
    """This process's rank under an MPI launcher (0 when not launched by one),
    read from the launcher's environment, so that no MPI is imported for it."""
    return _env_int(_RANK_VARS) or 0


def launched() -> bool:
    """True under an MPI launcher that may have started more than one rank."""
    if _env_int(_RANK_VARS) is None:
        return False
    size = _env_int(_SIZE_VARS)
    return size is None or size > 1


def silence_nonroot() -> None:
    """On ranks other than 0, send stdout and stderr (the file descriptors too,
    so PETSc's C-level messages as well) to the null device: under ``mpiexec``
    every command prints once, from rank 0 (one JSON object for ``--json``)."""
    sys.stdout.flush()
    sys.stderr.flush()
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    os.dup2(null, 2)
    os.close(null)


def agree(status: int) -> int:
    """The exit status every rank ends with: rank 0's, sent to all once rank 0
    has flushed what it wrote. No rank can exit before rank 0's line or JSON is
    out (an Open MPI launcher ends the job at the first non-zero exit, which had
    lost rank 0's one line), and all ranks report the same outcome.

    Outside a launcher (or with one rank) this is ``status`` and starts no MPI."""
    if not launched():
        return status
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    if "fem_band.core.compat" in sys.modules:  # the PETSc stack is up: its MPI
        comm = sys.modules["fem_band.core.compat"].MPI.COMM_WORLD
    else:
        try:  # mpi4py.MPI first is the order the PETSc stack wants as well
            from mpi4py import MPI
        except ImportError:  # no MPI in this environment: the ranks are independent runs
            return status
        comm = MPI.COMM_WORLD
    if comm.Get_size() == 1:
        return status
    return int(comm.bcast(status, root=0))


__all__ = ["agree", "launched", "launcher_rank", "silence_nonroot"]

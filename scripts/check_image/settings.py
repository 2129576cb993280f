"""The checker's fixed settings: recipe version, paths, Debian suites, host variables, the MPI check."""

from __future__ import annotations

RECIPE_VERSION = "1"  # bump to invalidate every cached base root
DEFAULT_PATH = "/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin"
DEBIAN_SUITES = {"bullseye", "bookworm", "trixie", "forky", "sid", "unstable", "testing", "stable"}
# Host variables a container on this machine may need for correct numerics
# (see the machine notes: OpenBLAS core type on some processors).
PASS_THROUGH_ENV = ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE")
MPI_CHECK = "from mpi4py import MPI\nc = MPI.COMM_WORLD\nn = c.allreduce(1)\nif c.rank == 0: print(c.size, n)"

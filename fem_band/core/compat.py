"""The one place that imports the PETSc stack and papers over dolfinx versions.

* ``dolfinx_solver`` (the PyPI wheel ``dolfinx-solver-real``) must be imported
  before dolfinx, petsc4py and slepc4py; Debian's stack has no such module.
* dolfinx 0.9 .. 0.11 differ in a few names used here; each difference is a
  small function below, so no other module tests ``dolfinx.__version__``.
* PETSc is initialised here with ``-no_signal_handler``: signals stay with
  Python (Ctrl-C is KeyboardInterrupt, a closed pipe is BrokenPipeError).
* Option defaults the code gives a PETSc object go through
  :func:`petsc_defaults` (as dolfinx's ``petsc_options``, but a value the user
  set under the object's prefix wins); :func:`direct_lu` is the one direct-LU
  recipe, with MUMPS only where this PETSc build has it.
"""

from __future__ import annotations

import importlib.util
import signal
import sys
import threading
import warnings
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from typing import Any

import numpy as np

from fem_band.core.progress import mark

mark("petsc-import")
# The Python SIGINT handler in force now (the launcher's, or Python's own), put back below.
_SIGINT = signal.getsignal(signal.SIGINT)
# SIGINT is held (blocked, not lost) while the MPI/PETSc stack initialises in C: an
# interrupt that lands inside MPI_Init or PetscInitialize is delivered when they are
# done, below, where Python raises KeyboardInterrupt cleanly (under Open MPI an
# interrupt inside its initialisation could end the process with extra words).
_MAIN = threading.current_thread() is threading.main_thread()
if _MAIN:
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})

try:  # the SIGINT state is put back whether or not the imports succeed
    if importlib.util.find_spec("dolfinx_solver") is not None:  # PyPI wheel only
        import dolfinx_solver  # noqa: F401  (orders MPI ahead of the bindings)

    # PETSc's initialisation installs C-level handlers for SIGINT, SIGPIPE, SIGTERM,
    # SIGSEGV and a dozen more, over Python's: Ctrl-C then killed the process without
    # a word or was lost inside a solve, and a closed stdout pipe ended in PETSc's
    # "signal 13" block with exit 15. PETSc is therefore initialised here, before
    # dolfinx can do it, with -no_signal_handler: every signal stays with Python
    # (SIGINT raises KeyboardInterrupt, SIGPIPE is ignored so a write raises
    # BrokenPipeError), from the first moment PETSc exists. If PETSc was already
    # initialised in this process (a caller imported petsc4py first), that is kept.
    if "petsc4py.PETSc" not in sys.modules:
        import petsc4py

        petsc4py.init(["-no_signal_handler"])

    import dolfinx  # noqa: E402
    import dolfinx.fem.petsc  # noqa: E402,F401
    from mpi4py import MPI  # noqa: E402
    from petsc4py import PETSc  # noqa: E402
    from slepc4py import SLEPc  # noqa: E402
finally:
    # Belt and braces for a PETSc initialised elsewhere with its handlers: SIGINT goes
    # back to the Python handler that was in force before the import.
    if _MAIN:
        signal.signal(signal.SIGINT, _SIGINT if callable(_SIGINT) else signal.default_int_handler)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})  # a held interrupt arrives now
mark("petsc-ready")

DOLFINX_VERSION: tuple[int, int] = tuple(int(x) for x in dolfinx.__version__.split(".")[:2])  # type: ignore[assignment]

# UFL of dolfinx 0.9 (Debian) warns "Applying str() to a metadata value of type ndarray"
# when a form carries a custom quadrature rule (the 2D strip's x-rule, dynamics2d/problem.py):
# it only builds the form's signature (the JIT cache key) from str(points), and our rules
# differ in their number of points, so the str is a safe key. Newer UFL does not warn.
warnings.filterwarnings("ignore", message=r"Applying str\(\) to a metadata value of type ndarray", category=UserWarning)

__all__ = [
    "DOLFINX_VERSION",
    "MPI",
    "PETSc",
    "SLEPc",
    "aij_from_scipy",
    "bind_form",
    "collapse",
    "csr_values",
    "direct_lu",
    "dolfinx",
    "petsc_defaults",
    "line_search",
    "shared_facet_partitioner",
    "unused_options",
]


def collapse(subspace: dolfinx.fem.FunctionSpace) -> tuple[dolfinx.fem.FunctionSpace, np.ndarray]:
    """(collapsed space, indices of its dofs in the parent space).

    dolfinx returns the map as a list (0.9) or as a list wrapping an array
    (0.11 prints ``[array(...)]``); both become one int64 array here.
    """
    Vi, dofs = subspace.collapse()
    arr = np.asarray(
        dofs[0] if (isinstance(dofs, (list, tuple)) and len(dofs) == 1 and hasattr(dofs[0], "__len__")) else dofs,
        dtype=np.int64,
    ).ravel()
    return Vi, arr


def shared_facet_partitioner() -> Any:
    """A cell partitioner that ghosts the cells across process-boundary facets (needed by
    interior-facet integrals under MPI): ``create_cell_partitioner(mode)`` in dolfinx 0.9,
    ``create_cell_partitioner(mode, max_facet_to_cell_links)`` from 0.10."""
    make: Any = dolfinx.mesh.create_cell_partitioner
    mode = dolfinx.mesh.GhostMode.shared_facet
    return make(mode) if DOLFINX_VERSION < (0, 10) else make(mode, 2)


def line_search(snes: PETSc.SNES, kind: str) -> dict[str, str]:
    """Choose the SNES line search; returns the options to add to the
    :func:`petsc_defaults` block around ``snes.setFromOptions()``.

    petsc4py >= 3.23 (the wheel) has ``SNES.getLineSearch``: the type is set on the
    object (a user's ``-<prefix>snes_linesearch_type`` still wins at setFromOptions)
    and nothing is returned. Debian 13's 3.22 has none, so there the choice is the
    option ``snes_linesearch_type`` under the SNES's prefix, set for the block only:
    set for good (as before) it stayed in the database, looked user-set and entered
    the 2D scenes' cache keys after any steady solve."""
    if hasattr(snes, "getLineSearch"):
        snes.getLineSearch().setType(kind)
        return {}
    return {"snes_linesearch_type": kind}


@contextmanager
def petsc_defaults(prefix: str, defaults: Mapping[str, str | int | float | bool]) -> Iterator[None]:
    """``defaults`` (option name -> value, relative to ``prefix``) in PETSc's options
    database for the duration of the block, each only where the user has not set
    that option, so that ``-<prefix><name>`` on the command line or in PETSC_OPTIONS
    still wins. Call the object's ``setFromOptions()`` inside the block. The options
    set here are removed on exit, so none is left unused (PETSc would warn) or looks
    user-set to the next object with the same prefix."""
    opts = PETSc.Options()
    mine = [prefix + k for k in defaults if not opts.hasName(prefix + k)]
    for key in mine:
        opts.setValue(key, defaults[key[len(prefix) :]])
    try:
        yield
    finally:
        for key in mine:
            opts.delValue(key)


def direct_lu() -> dict[str, str]:
    """The options of the code's direct solve (KSP and PC under one prefix, for
    :func:`petsc_defaults`): KSP ``preonly``, PC ``lu``, factored by MUMPS.

    Where this PETSc build has no MUMPS, the factorisation is PETSc's own LU
    instead (the same direct method; no ``pc_factor_mat_solver_type`` is set):
    asking for MUMPS there would only fail at the first solve ("Could not locate
    solver type mumps"), as PETSc does not check the name when it is set."""
    lu = {"ksp_type": "preonly", "pc_type": "lu"}
    if PETSc.Sys.hasExternalPackage("mumps"):
        lu["pc_factor_mat_solver_type"] = "mumps"
    return lu


def csr_values(M: Any) -> np.ndarray:
    """The entry values of a ``dolfinx.la.MatrixCSR`` (``fem.create_matrix``), in its own CSR
    pattern, as a view: the ``data`` property of dolfinx 0.9 and 0.11 (no PETSc matrix)."""
    return np.asarray(M.data)


def aij_from_scipy(M: Any) -> PETSc.Mat:
    """A sequential PETSc AIJ matrix with the pattern and values of scipy sparse ``M``."""
    M = M.tocsr()
    M.sort_indices()
    return PETSc.Mat().createAIJ(
        size=M.shape,
        csr=(M.indptr.astype(PETSc.IntType), M.indices.astype(PETSc.IntType), M.data.astype(PETSc.ScalarType)),
        comm=PETSc.COMM_SELF,
    )


def bind_form(compiled: Any, spaces: list, mesh: Any, coefficients: dict, constants: dict) -> Any:
    """``dolfinx.fem.create_form`` of a compiled form with only the coefficients and
    constants that occur in it: dolfinx 0.9 looks every map entry up in the form
    and raises ValueError for one it does not contain; 0.11 ignores extras."""
    import ufl

    form = compiled.ufl_form
    present = set(ufl.algorithms.extract_coefficients(form))
    cmap = {k: v for k, v in coefficients.items() if k in present}
    present = set(ufl.algorithms.analysis.extract_constants(form))
    kmap = {k: v for k, v in constants.items() if k in present}
    return dolfinx.fem.create_form(compiled, spaces, mesh, {}, cmap, kmap)


def unused_options() -> list[str]:
    """PETSc options that are set (``PETSC_OPTIONS``, the command line, code) but
    that no PETSc object read, as ``-name``; and PETSc told not to list them itself.

    PETSc lists such options at finalisation on *stdout* ("WARNING! There are
    options you set that were not used!"), which would corrupt a ``--json``
    answer; the command line reports them on stderr instead (a misspelt
    ``-fem_band_eps_...`` is still said). A user's explicit ``-options_left``
    is respected."""
    opts = PETSc.Options()
    if opts.hasName("options_left"):
        return []
    names = sorted(opts.getAll())
    left = [f"-{k}" for k in names if hasattr(opts, "used") and not opts.used(k)]
    opts.setValue("options_left", "false")
    return left

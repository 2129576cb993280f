"""Command line ``fem-band``: a thin layer over the Python API.

Sub-commands live in their own modules, each with ``add_parser(subparsers)``
registering a parser whose ``func(args) -> int`` runs it. This module turns
:class:`~fem_band.core.errors.InputError` (bad input) into a one-line message and
exit status 2, and :class:`~fem_band.core.errors.ConvergenceError` into a one-line
message and exit status 3 — never a traceback, never a number.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import re
import sys
from typing import Any

from fem_band.core.errors import ConvergenceError, InputError

#: Modules that add sub-commands (each defines ``add_parser(subparsers)``).
COMMAND_MODULES = [
    "fem_band.app.cli.uniform",
    "fem_band.app.cli.banded",
    "fem_band.app.cli.scenes",
    "fem_band.app.cli.evolve",
    "fem_band.app.cli.evolve2d",
    "fem_band.app.cli.landau",
    "fem_band.bench.cli",
]


class _Parser(argparse.ArgumentParser):
    """argparse with usage errors as one line naming the parameter, status 2,
    and no abbreviated options (``branch --H 50`` is not ``--Hmax 50``)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs["allow_abbrev"] = False
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"fem-band: error: {message}\n")
        raise SystemExit(2)


def number(
    name: str,
    *,
    lo: float = -math.inf,
    hi: float = math.inf,
    lo_open: bool = True,
    hi_open: bool = True,
    integer: bool = False,
) -> Any:
    """argparse type: a finite number in a range, else a message naming ``name``."""

    def parse(text: str) -> float | int:
        try:
            x: float | int = int(text) if integer else float(text)
        except ValueError:
            kind = "an integer" if integer else "a number"
            raise argparse.ArgumentTypeError(f"{name} = {text!r} is not {kind}") from None
        if isinstance(x, float) and not math.isfinite(x):
            raise argparse.ArgumentTypeError(f"{name} = {text} is not a finite number")
        bad = (x <= lo if lo_open else x < lo) or (x >= hi if hi_open else x > hi)
        if bad:
            lb, rb = ("(" if lo_open else "["), (")" if hi_open else "]")
            raise argparse.ArgumentTypeError(f"{name} = {text} is outside the allowed range {lb}{lo:g}, {hi:g}{rb}")
        return x

    parse.__name__ = name
    return parse


def emit_json(obj: Any) -> None:
    """One JSON object on stdout (NaN/inf written as null)."""
    from fem_band.core.jsonsafe import json_safe

    json.dump(json_safe(obj), sys.stdout, indent=2)
    sys.stdout.write("\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="fem-band", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in COMMAND_MODULES:
        try:
            mod = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name and name.startswith(exc.name):
                continue  # that part of the product is not installed yet
            raise
        mod.add_parser(sub)
    return parser


_CYFUNCTION = re.compile(r"<cyfunction ([\w.]+) at 0x[0-9a-fA-F]+> returned a result with an exception set")


def readable(exc: BaseException) -> str:
    """The message of ``exc`` on one line, with Cython's object reprs (petsc4py's
    SystemError "<cyfunction EPS.solve at 0x…> returned a result with an
    exception set") said in words."""
    text = _CYFUNCTION.sub(r"PETSc error in \1 (no result)", str(exc))
    return " ".join(text.split())


#: Environment variables in which MPI launchers (MPICH/Hydra, Open MPI, PMIx) give the rank.
_RANK_VARS = ("PMI_RANK", "OMPI_COMM_WORLD_RANK", "PMIX_RANK")


def launcher_rank() -> int:
    """This process's rank under an MPI launcher (0 when not launched by one),
    read from the launcher's environment, so that no MPI is imported for it."""
    for var in _RANK_VARS:
        value = os.environ.get(var, "")
        if value.isdigit():
            return int(value)
    return 0


def _silence_nonroot() -> None:
    """On ranks other than 0, send stdout and stderr (the file descriptors too,
    so PETSc's C-level messages as well) to the null device: under ``mpiexec``
    every command prints once, from rank 0 (one JSON object for ``--json``)."""
    sys.stdout.flush()
    sys.stderr.flush()
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    os.dup2(null, 2)
    os.close(null)


def _interrupted(exc: BaseException) -> bool:
    """True if a KeyboardInterrupt is among the causes of ``exc`` (petsc4py turns one
    raised in a Python callback of SNES/TS/KSP into a PETSc error, which the solvers
    may in turn report as not converged)."""
    seen: set[int] = set()
    e: BaseException | None = exc
    while e is not None and id(e) not in seen:
        if isinstance(e, KeyboardInterrupt):
            return True
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    return False


def _report_unused_petsc_options() -> None:
    """One stderr line naming the PETSc options nothing used (PETSc itself would
    print them on stdout at exit); only when the PETSc stack was loaded."""
    if "fem_band.core.compat" not in sys.modules:
        return
    left = sys.modules["fem_band.core.compat"].unused_options()
    if left:
        sys.stderr.write(f"fem-band: warning: PETSc options set but not used: {', '.join(left)}\n")


def main(argv: list[str] | None = None) -> int:
    """Run one command; returns the exit status (0 ok, 2 bad input, 3 not
    converged or incomplete, 130 interrupted), never raises."""
    # One BLAS/OpenMP thread per process (set before numpy loads BLAS): every
    # matrix here is small, and threads contending for shared cores, or MPI
    # ranks each spawning threads, cost 30-100x. A value set by the caller wins.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    if launcher_rank() != 0:
        _silence_nonroot()
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        try:
            return int(args.func(args) or 0)
        finally:
            _report_unused_petsc_options()
    except SystemExit as exc:  # argparse: --help (0) and usage errors (2)
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    except KeyboardInterrupt:
        sys.stderr.write("fem-band: interrupted\n")
        return 130
    except BrokenPipeError:
        return 0
    except Exception as exc:
        if _interrupted(exc):  # Ctrl-C inside a PETSc callback arrives wrapped in a PETSc error
            sys.stderr.write("fem-band: interrupted\n")
            return 130
        if isinstance(exc, InputError):
            sys.stderr.write(f"fem-band: error: {readable(exc)}\n")
            return 2
        if isinstance(exc, ConvergenceError):
            sys.stderr.write(f"fem-band: not converged: {readable(exc)}\n")
            return 3
        raise


if __name__ == "__main__":
    sys.exit(main())

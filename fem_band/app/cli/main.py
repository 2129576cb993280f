"""Command line ``fem-band``: a thin layer over the Python API.

Sub-commands live in their own modules, each with ``add_parser(subparsers)``
registering a parser whose ``func(args) -> int`` runs it. This module turns
:class:`~fem_band.core.errors.InputError` (bad input) into a one-line message and
exit status 2, and :class:`~fem_band.core.errors.ConvergenceError` into a one-line
message and exit status 3 — never a traceback, never a number.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
from collections.abc import Sequence
from types import ModuleType
from typing import Any

from fem_band.app.cli import band, branch, criterion, evolve, evolve2d, landau, models, ranks, scenes, uniform
from fem_band.app.cli.args import JSON_OUT, readable
from fem_band.core.errors import ConvergenceError, InputError

#: The library's sub-command modules (each defines ``add_parser(subparsers)``).
#: Commands above the library (the benchmark) are passed in by the launcher
#: (:mod:`fem_band.launcher`) as ``extra``: nothing here imports them.
COMMAND_MODULES: tuple[ModuleType, ...] = (
    uniform,
    criterion,
    models,
    band,
    branch,
    scenes,
    evolve,
    evolve2d,
    landau,
)


#: an argument that is a negative number, not an option: -1, -.5, -1e9, -2.5E-3, -inf, -nan
NEGATIVE_NUMBER = re.compile(r"^-(?:(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|inf|infinity|nan)$", re.IGNORECASE)


#: the options whose value is a string of PETSc options (it may begin with "-")
PETSC_FLAGS = ("--petsc",)


class _Parser(argparse.ArgumentParser):
    """argparse with usage errors as one line naming the parameter, status 2,
    and no abbreviated options (``branch --H 50`` is not ``--Hmax 50``)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs["allow_abbrev"] = False
        super().__init__(*args, **kwargs)
        # argparse takes "-1e9", "-1e-3" or "-inf" for an option ("expected one argument"):
        # its negative-number pattern has no exponent. With this one they reach the
        # option's type, which names the allowed range (no option here looks like a number).
        self._negative_number_matcher = NEGATIVE_NUMBER

    def parse_known_args(self, args: Sequence[str] | None = None, namespace: Any = None) -> Any:  # type: ignore[override]
        # ``--petsc -opt`` (one PETSc option without a value) would be read as an unknown
        # option "-opt" and leave --petsc without its argument: it is --petsc=-opt.
        argv = list(sys.argv[1:] if args is None else args)
        joined: list[str] = []
        i = 0
        while i < len(argv):
            if argv[i] in PETSC_FLAGS and i + 1 < len(argv) and argv[i + 1].startswith("-"):
                joined.append(f"{argv[i]}={argv[i + 1]}")
                i += 2
            else:
                joined.append(argv[i])
                i += 1
        return super().parse_known_args(joined, namespace)

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"fem-band: error: {message}\n")
        raise SystemExit(2)


def build_parser(extra: Sequence[ModuleType] = ()) -> argparse.ArgumentParser:
    """The ``fem-band`` parser: the library's sub-commands and those of ``extra``."""
    parser = _Parser(prog="fem-band", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for mod in (*COMMAND_MODULES, *extra):
        mod.add_parser(sub)
    return parser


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


def main(argv: list[str] | None = None, extra: Sequence[ModuleType] = ()) -> int:
    """Run one command; returns the exit status (0 ok, 2 bad input, 3 not
    converged or incomplete, 130 interrupted), never raises. Under an MPI
    launcher every rank returns rank 0's status, after rank 0 has written."""
    return ranks.agree(_run(argv, extra))


def _run(argv: list[str] | None, extra: Sequence[ModuleType]) -> int:
    # One BLAS/OpenMP thread per process (set before numpy loads BLAS): every
    # matrix here is small, and threads contending for shared cores, or MPI
    # ranks each spawning threads, cost 30-100x. A value set by the caller wins.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    if ranks.launcher_rank() != 0:
        ranks.silence_nonroot()
    try:
        parser = build_parser(extra)
        args = parser.parse_args(argv)
        if getattr(args, "json", False):
            JSON_OUT.claim()  # only the JSON object reaches stdout
        try:
            return int(args.func(args) or 0)
        finally:
            _report_unused_petsc_options()
            JSON_OUT.release()
    except SystemExit as exc:  # argparse: --help (0) and usage errors (2)
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    except KeyboardInterrupt:
        sys.stderr.write("fem-band: interrupted\n")
        return 130
    except BrokenPipeError:
        return _closed_pipe()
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
        factor = _missing_factor(exc)
        if factor:
            sys.stderr.write(f"fem-band: error: {factor}\n")
            return 2
        raise


#: PETSc's error code for a factorisation its build cannot make (PETSC_ERR_MISSING_FACTOR)
MISSING_FACTOR = 92


def _missing_factor(exc: BaseException) -> str | None:
    """The one line for a PETSc error 92 (a ``-…pc_factor_mat_solver_type`` this build has no
    LU by: bad input, which PETSc finds only at the first factorisation, deep in a solve),
    naming the options that set one; None for any other error."""
    compat = sys.modules.get("fem_band.core.compat")
    PETSc = getattr(compat, "PETSc", None)
    if PETSc is None or not isinstance(exc, PETSc.Error) or getattr(exc, "ierr", None) != MISSING_FACTOR:
        return None
    opts = PETSc.Options().getAll()
    named = [f"-{k} = {v}" for k, v in sorted(opts.items()) if k.endswith("pc_factor_mat_solver_type")]
    what = ", ".join(named) if named else "-pc_factor_mat_solver_type"
    return (
        f"petsc = {what}: not a factor package of this PETSc build for this LU "
        f"(PETSc error {MISSING_FACTOR}; e.g. mumps where built, petsc on one rank)"
    )


def _closed_pipe() -> int:
    """The reader of stdout went away (``fem-band ... | head -1``): a normal end,
    status 0, no message. What is still buffered for stdout goes to the null
    device, so that the interpreter's last flush at exit raises nothing either."""
    try:
        if sys.stdout.fileno() == 1:
            null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(null, 1)
            os.close(null)
    except (AttributeError, OSError, ValueError):
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The front door: ``fem-band`` and ``python -m fem_band``.

It composes the command line of the library's sub-commands
(:mod:`fem_band.app.cli.main`) and the benchmark's (:mod:`fem_band.bench.cli`,
which is above the library: nothing in ``fem_band.app`` or below imports it),
and owns Ctrl-C from the first line that runs to the last: an interrupt at any
moment, the imports of the PETSc stack included, ends in one line
``fem-band: interrupted`` and exit status 130.

Only the standard library is imported before the handler is in place.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Callable
from typing import Any

INTERRUPTED = 130


class _Interrupts:
    """Whether SIGINT arrived. The handler also raises KeyboardInterrupt at once;
    the flag catches the interrupt that Python could only report as "ignored"
    (raised inside a finaliser), so that the run still ends with status 130."""

    def __init__(self) -> None:
        self.seen = False

    def __call__(self, signum: int, frame: object) -> None:
        self.seen = True
        raise KeyboardInterrupt


_INTERRUPTS = _Interrupts()


def _interrupted_line() -> int:
    sys.stderr.write("fem-band: interrupted\n")
    sys.stderr.flush()
    return INTERRUPTED


def _after_the_end(signum: int, frame: object) -> None:
    """SIGINT once the status is decided and written: the same line and status, at once."""
    os.write(2, b"fem-band: interrupted\n")
    os._exit(INTERRUPTED)


def _held(init: Callable[[Any, Any], Any]) -> Callable[[Any, Any], Any]:
    """``init`` (a step of a C extension module's initialisation) with SIGINT held:
    blocked in the calling (main) thread, so an interrupt that arrives meanwhile
    stays pending and is delivered when the step returns, where Python raises
    KeyboardInterrupt in the importing code. Raised *inside* an extension's
    initialisation (Cython modules run Python code there), it could not propagate:
    Python printed "Exception ignored … KeyboardInterrupt" and Cython a warning
    before the one line (seen in the Debian CI stage: an interrupt just after the
    PETSc stack, while scipy/ufl/basix were being imported)."""

    def step(loader: Any, arg: Any) -> Any:
        if threading.current_thread() is not threading.main_thread():
            return init(loader, arg)
        mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            return init(loader, arg)
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)

    step.__wrapped__ = init  # type: ignore[attr-defined]
    return step


def hold_interrupts_in_extension_init() -> None:
    """Every C extension module imported from now on initialises with SIGINT held
    (:func:`_held` around ``ExtensionFileLoader.create_module``/``exec_module``).
    Idempotent; it stays for the life of the process (it only defers an interrupt
    by the milliseconds an extension takes to initialise)."""
    from importlib.machinery import ExtensionFileLoader

    for name in ("create_module", "exec_module"):
        fn = getattr(ExtensionFileLoader, name)
        if not hasattr(fn, "__wrapped__"):
            setattr(ExtensionFileLoader, name, _held(fn))


def main(argv: list[str] | None = None) -> int:
    """Run ``fem-band`` with ``argv`` (default ``sys.argv[1:]``); the exit status.
    The SIGINT handler in force before is put back at the end."""
    own_signals = threading.current_thread() is threading.main_thread()
    before = signal.signal(signal.SIGINT, _INTERRUPTS) if own_signals else None
    if own_signals:
        hold_interrupts_in_extension_init()
    try:
        from fem_band.core.progress import mark

        mark("start")
        from fem_band.app.cli.main import main as run_cli
        from fem_band.bench import cli as bench

        status = run_cli(argv, extra=(bench,))
        if _INTERRUPTS.seen and status != INTERRUPTED:  # an interrupt that Python swallowed
            status = _interrupted_line()
    except KeyboardInterrupt:
        status = _interrupted_line()
    except Exception:
        if not _INTERRUPTS.seen:
            raise
        # the interrupt came back as another error: petsc4py turns a KeyboardInterrupt
        # raised in a Python callback (a residual evaluated by SNES's line search) into
        # PETSc error 101, not always with the interrupt among its causes
        status = _interrupted_line()
    finally:
        if own_signals:
            signal.signal(signal.SIGINT, before)
    return status


def _to_devnull(stream: object) -> None:
    """Point ``stream``'s descriptor at the null device, so that the interpreter's last
    flush at exit writes its buffer there instead of raising (status 120) on a closed pipe."""
    try:
        fd = stream.fileno()  # type: ignore[attr-defined]
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, fd)
        os.close(null)
    except (AttributeError, OSError, ValueError):
        pass


def run(argv: list[str] | None = None) -> int:
    """The program (console script ``fem-band``, ``python -m fem_band``): :func:`main`,
    then, once the status is decided and the output flushed, Ctrl-C during the
    interpreter's shutdown still says its line and ends with status 130."""
    status = main(argv)
    if threading.current_thread() is threading.main_thread():
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except BrokenPipeError:  # the reader left: what is still buffered goes nowhere, quietly
                _to_devnull(stream)
            except (OSError, ValueError):
                pass
        if status == INTERRUPTED:
            # Decided: interrupted, line written. Python's own exit may still re-raise
            # SIGINT at its very end (it does when a KeyboardInterrupt ever left a
            # PyRun_* call, as one made inside an extension's import, even one this
            # launcher caught): status -2 after the line. Held from here, that
            # self-sent SIGINT stays pending and the status is 130.
            signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        else:
            signal.signal(signal.SIGINT, _after_the_end)
    return status


__all__ = ["hold_interrupts_in_extension_init", "main", "run"]

"""Named phases of a run, announced to whoever asked for them: a test harness.

A test that must act at a given moment of a real ``fem-band`` process (send it
Ctrl-C while PETSc is being initialised, inside a SNES callback, ...) cannot
synchronise on sleeps: a loaded machine moves every moment. Instead it passes
a pipe's write end as ``FEM_BAND_PHASE_FD=<fd>`` and reads one line per phase
the program reaches, each phase announced once per process::

    start          the launcher, before the command line is imported
    petsc-import   core.compat, before the PETSc stack is imported and initialised
    petsc-ready    core.compat, after it (signal handling settled)
    newton         inside a SNES callback (the Jacobian of a steady solve)
    continuation   at a step of pseudo-arclength continuation

Without the variable (every ordinary run) :func:`mark` does nothing. Writing
never fails the run: a reader that went away is ignored.
"""

from __future__ import annotations

import os

#: The environment variable naming the file descriptor that receives the phases.
PHASE_FD_ENV = "FEM_BAND_PHASE_FD"

_seen: set[str] = set()


def mark(phase: str) -> None:
    """Announce ``phase`` (once per process) on the descriptor of :data:`PHASE_FD_ENV`, if set."""
    raw = os.environ.get(PHASE_FD_ENV)
    if not raw or phase in _seen:
        return
    _seen.add(phase)
    try:
        os.write(int(raw), f"{phase}\n".encode())
    except (OSError, ValueError):  # no such descriptor, or the reader is gone
        pass


__all__ = ["PHASE_FD_ENV", "mark"]

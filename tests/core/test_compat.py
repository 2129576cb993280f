"""fem_band.core.compat: what its import leaves behind when the FEM stack is missing."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

PROBE = """
import signal
try:
    import fem_band.core.compat
except ImportError:
    pass
else:
    raise SystemExit("the stack imported: nothing hidden")
print(signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, []))
"""


@pytest.mark.skipif(not hasattr(signal, "pthread_sigmask"), reason="no POSIX signal masks")
def test_sigint_is_not_left_blocked_when_the_stack_imports_fail() -> None:
    """compat holds SIGINT blocked while MPI/PETSc initialise; an import that raises on
    the way (here: the stack hidden by tests/nofem) must still unblock it, or Ctrl-C is
    lost for the rest of the process."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "tests" / "nofem"), str(ROOT)])}
    r = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "False"


def test_the_line_search_choice_leaves_no_option_in_the_database() -> None:
    """Where petsc4py has no SNES.getLineSearch (Debian 13's 3.22), the line search is an
    option for the petsc_defaults block only: it was set for good, stayed in the database
    after every steady solve, looked user-set and entered the 2D scenes' cache keys (the
    Debian stage's test_a_users_petsc_option_is_part_of_the_scene_key). Both paths, and a
    real steady solve, leave the database as they found it."""
    pytest.importorskip("dolfinx")
    from fem_band.banded.api import banded_state
    from fem_band.core.compat import PETSc, line_search

    class OldSNES:  # the 3.22 bindings: no getLineSearch
        def getOptionsPrefix(self) -> str:
            return "fem_band_test_"

    before = dict(PETSc.Options().getAll())
    assert line_search(OldSNES(), "bt") == {"snes_linesearch_type": "bt"}  # type: ignore[arg-type]
    assert dict(PETSc.Options().getAll()) == before
    banded_state("A", 0.5, 50.0, stability=False)
    left = {k: v for k, v in PETSc.Options().getAll().items() if k.startswith("fem_band_") and k not in before}
    assert left == {}, left

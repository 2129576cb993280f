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

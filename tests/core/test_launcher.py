"""The launcher holds Ctrl-C while a C extension module initialises
(fem_band.launcher.hold_interrupts_in_extension_init).

Why: an interrupt raised *inside* an extension's initialisation (Cython modules run
Python code there) cannot propagate: Python printed "Exception ignored …
KeyboardInterrupt" and Cython a RuntimeWarning before the one line
``fem-band: interrupted`` (the Debian CI stage, an interrupt just after
'petsc-ready'). Deterministic: the interrupt is sent to the main thread from
inside the held step itself, so no timing decides the verdict.
"""

from __future__ import annotations

import os
import subprocess
import sys

CODE = r"""
import importlib, importlib.util, signal, sys, threading
from importlib.machinery import ExtensionFileLoader
from fem_band import launcher as L

L.hold_interrupts_in_extension_init()
L.hold_interrupts_in_extension_init()  # idempotent: wrapped once
assert ExtensionFileLoader.exec_module.__wrapped__.__name__ == "exec_module"
assert not hasattr(ExtensionFileLoader.exec_module.__wrapped__, "__wrapped__")

inside = []

def init(loader, arg):
    signal.pthread_kill(threading.main_thread().ident, signal.SIGINT)
    x = 0
    for _ in range(100000):  # Python bytecode runs here: an interrupt not held would raise in it
        x += 1
    inside.append(signal.SIGINT in signal.sigpending())
    return x

try:
    L._held(init)(None, None)
    for _ in range(1000):
        pass
    print("not raised")
except KeyboardInterrupt:
    print("raised after the step, pending inside:", inside)

# a real extension module (of the standard library) still imports through the held loader
for name in ("_lzma", "_bz2", "_ctypes", "_decimal", "_sqlite3", "mmap", "_csv", "_json"):
    spec = importlib.util.find_spec(name)
    if name not in sys.modules and spec is not None and isinstance(spec.loader, ExtensionFileLoader):
        mod = importlib.import_module(name)
        print("imported", mod.__name__)
        break
"""


def test_an_interrupt_during_an_extensions_initialisation_is_delivered_after_it() -> None:
    env = {**os.environ, "PYTHONWARNINGS": "error"}
    r = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0] == "raised after the step, pending inside: [True]", (r.stdout, r.stderr)
    assert r.stderr == ""


WRAPPED = r"""
import signal, sys
import fem_band.app.cli.main as cli
from fem_band import launcher as L

def run_cli(argv=None, extra=()):
    # as petsc4py does with an interrupt inside a solver's Python callback: the
    # KeyboardInterrupt comes back as another error, without the interrupt among its causes
    try:
        signal.raise_signal(signal.SIGINT)
        for _ in range(100000):
            pass
    except KeyboardInterrupt:
        raise RuntimeError("error code 101") from None
    return 0

cli.main = run_cli
sys.exit(L.run([]))
"""


def test_an_interrupt_that_comes_back_as_another_error_is_status_130() -> None:
    """Ctrl-C inside SNES's line search came out as PETSc error 101 with a traceback
    (status 1): once the launcher has seen the interrupt, an error it turned into is
    the interrupt — one line, status 130."""
    r = subprocess.run([sys.executable, "-c", WRAPPED], capture_output=True, text=True, timeout=120)
    assert (r.returncode, r.stderr) == (130, "fem-band: interrupted\n"), r.stderr

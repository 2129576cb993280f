"""The numpy parts of the library work on a machine without the FEM stack.

A subprocess runs with tests/nofem first on PYTHONPATH (its sitecustomize hides
dolfinx, dolfinx_solver, petsc4py, slepc4py, ufl, basix, ffcx) and must (a) fail to
import dolfinx and ufl, (b) import the physics and the two numpy routes and agree
between them on a spectrum, (c) refuse the FEM route (its solver module; the package itself loads lazily
so that its numpy-only resolution policy imports) with an ImportError, not a
wrong answer. docs/testing.md runs the whole suite the same way.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

SCRIPT = r"""
import numpy as np
for name in ("dolfinx", "ufl", "petsc4py", "slepc4py", "basix", "ffcx", "dolfinx_solver"):
    try:
        __import__(name)
    except ModuleNotFoundError:
        pass
    else:
        raise SystemExit(f"{name} was importable")
from fem_band.physics import models, transport, uniform
from fem_band.spectra import analytic, asymptotic, chebyshev, quartic
from fem_band.spectra.fem.resolution import default_cells
assert default_cells(50.0, 0.9) >= 8
st = uniform.UniformState("A", 0.5, 50.0, 0.9)
a = analytic.spectrum(st, 4).values
c = chebyshev.spectrum(st, 4).values
assert np.max(np.abs(a - c) / np.abs(a)) < 1e-8, (a, c)
assert abs(float(transport.uniform_temperature(st.model, 0.5, 50.0, 0.9)) - st.T0) == 0.0
try:
    import fem_band.spectra.fem.eigen  # noqa: F401
except ImportError:
    print("fem refused")
else:
    raise SystemExit("the FEM route imported without its stack")
print("ok")
"""


def test_numpy_routes_run_with_the_fem_stack_hidden() -> None:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "tests" / "nofem"), str(ROOT)])
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=300, check=False
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["fem", "refused", "ok"]

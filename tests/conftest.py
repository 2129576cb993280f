"""Test-suite set-up.

Where the FEM stack is installed, it is imported through fem_band.core.compat
first (the PyPI wheel needs ``import dolfinx_solver`` before dolfinx). Where it
is not, the numpy routes are still tested; FEM tests skip through
``pytest.importorskip("dolfinx")`` (docs/testing.md: run with tests/nofem on
PYTHONPATH to check).
"""

import importlib.util


def _installed(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is not None
    except ImportError:  # a finder that hides the module (tests/nofem) raises
        return False


if _installed("dolfinx"):
    import fem_band.core.compat  # noqa: F401

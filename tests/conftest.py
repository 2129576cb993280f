"""Test-suite set-up.

Where the FEM stack is installed, it is imported through fem_band.core.compat
first (the PyPI wheel needs ``import dolfinx_solver`` before dolfinx). Where it
is not, the numpy routes are still tested; FEM tests skip through
``pytest.importorskip("dolfinx")``.
"""

import importlib.util

if importlib.util.find_spec("dolfinx") is not None:
    import fem_band.core.compat  # noqa: F401

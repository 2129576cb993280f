"""Hide the FEM stack from Python: put this directory first on PYTHONPATH and every
import of dolfinx, dolfinx_solver, petsc4py, slepc4py, ufl, basix or ffcx (and of
their sub-modules) raises ModuleNotFoundError, as on a machine without them.

    PYTHONPATH=$PWD/tests/nofem:$PWD python -m pytest tests -q

(docs/testing.md). The numpy routes must then pass and the FEM tests skip.
"""

import importlib.abc
import sys

HIDDEN = ("dolfinx", "dolfinx_solver", "petsc4py", "slepc4py", "ufl", "basix", "ffcx")


class _HideFEMStack(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):  # noqa: ANN001, ANN201
        if name.split(".")[0] in HIDDEN:
            raise ModuleNotFoundError(f"No module named {name!r} (hidden by tests/nofem)", name=name)
        return None


sys.meta_path.insert(0, _HideFEMStack())

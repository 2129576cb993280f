"""Test-suite set-up: the PETSc stack is imported through fem_band.compat first
(the PyPI wheel needs ``import dolfinx_solver`` before dolfinx)."""

import fem_band.compat  # noqa: F401

"""Nonlinear shear-banded steady states (docs/physics.md §6): steady solver, branch switching,
pseudo-arclength continuation, stability of banded states, graded meshes, the
independent solve_bvp check.

Importing this package imports dolfinx (through :mod:`fem_band.core.compat`)."""

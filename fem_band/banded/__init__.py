"""Nonlinear shear-banded steady states (SPEC §6): steady solver, branch switching,
pseudo-arclength continuation, stability of banded states, graded meshes, CLI, scene data.

Importing this package imports dolfinx (through :mod:`fem_band.compat`)."""

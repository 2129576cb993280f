"""Route 3, the product's engine: UFL weak forms on an interval mesh + SLEPc.

:mod:`.forms` holds the one nonlinear residual (physics); :mod:`.eigen` the
eigen-solver built from its derivatives. Importing this package imports
dolfinx (through :mod:`fem_band.core.compat`).
"""

from fem_band.physics.forms import residual, stability_forms, transport
from fem_band.spectra.fem.eigen import (
    DEFAULT_CELLS,
    DEFAULT_DEGREE,
    EigenSettings,
    StabilitySolver,
    default_cells,
    interval_mesh,
    solver_for,
    spectrum,
)

__all__ = [
    "DEFAULT_CELLS",
    "DEFAULT_DEGREE",
    "EigenSettings",
    "StabilitySolver",
    "default_cells",
    "interval_mesh",
    "residual",
    "solver_for",
    "spectrum",
    "stability_forms",
    "transport",
]

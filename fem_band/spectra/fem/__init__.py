"""Route 3, the product's engine: UFL weak forms on an interval mesh + SLEPc.

:mod:`fem_band.physics.forms` holds the one nonlinear residual (physics);
:mod:`.eigen` the eigen-solver built from its derivatives, in parts:
:mod:`.spaces` (elements, mesh, dof layout), :mod:`.base` (the base state's
space, Function, H/e constants and scales, shared with :mod:`.kx`, the k_x ≠ 0
solver), :mod:`.pencil` (the bordered, scaled
pencil), :mod:`.scan` (cos/sin projections: Ritz probe, mode-number scan),
:mod:`.shift` (the choice of shift), :mod:`.sinvert` (SLEPc), :mod:`.polish`,
:mod:`.labels`, :mod:`.checks`; :mod:`.resolution` decides degree and cells for
every FEM use (numpy only). The names below are loaded on first use, so that
importing :mod:`.resolution` does not import dolfinx.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    from fem_band.physics.forms import residual, stability_forms, transport
    from fem_band.spectra.fem.eigen import EigenSettings, StabilitySolver, solver_for, spectrum
    from fem_band.spectra.fem.resolution import DEFAULT_CELLS, DEFAULT_DEGREE, default_cells
    from fem_band.spectra.fem.spaces import interval_mesh

_WHERE = {
    "DEFAULT_CELLS": "fem_band.spectra.fem.resolution",
    "DEFAULT_DEGREE": "fem_band.spectra.fem.resolution",
    "default_cells": "fem_band.spectra.fem.resolution",
    "EigenSettings": "fem_band.spectra.fem.eigen",
    "StabilitySolver": "fem_band.spectra.fem.eigen",
    "solver_for": "fem_band.spectra.fem.eigen",
    "spectrum": "fem_band.spectra.fem.eigen",
    "interval_mesh": "fem_band.spectra.fem.spaces",
    "residual": "fem_band.physics.forms",
    "stability_forms": "fem_band.physics.forms",
    "transport": "fem_band.physics.forms",
}


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(_WHERE[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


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

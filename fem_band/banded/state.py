"""The value types of banded steady states: one state, a bifurcation point, a branch.

Plain records (numbers, arrays, the verdicts of :mod:`.adapt`), made by
:class:`~.problem.BandedSteadyProblem` and :mod:`.continuation`, read by the API,
the CLI, the scenes and the dynamics; kept apart so that readers of results need
none of the solvers.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fem_band.banded.adapt import Resolution
from fem_band.spectra.result import Spectrum


@dataclass
class BandedState:
    """One converged steady state with its diagnostics (all plain numbers/arrays)."""

    z: np.ndarray  #: solver vector (dofs of s, π = ln P, σ = ln S)
    H: float
    nu_bar: float
    e: float
    beta_d: float  #: S/P (both constant across the gap)
    beta_d_uniform: float
    amplitude: float  #: 2∫(ν − ν̄) cos(nπ(y + 1/2)) dy (signed)
    nu_min: float
    nu_max: float
    T_min: float
    T_max: float
    P: float
    tau: float  #: shear stress S = μ u_y (exactly constant)
    mass_error: float  #: ∫ν dy − ν̄
    p_variation: float  #: max |p − P|/P over nodes and Gauss points
    stress_variation: float  #: max |μ u_y − τ|/τ over nodes and Gauss points
    wall_u_error: float  #: max |u(±1/2) ∓ 1/2| of the reconstructed u
    energy_balance_error: float  #: max |q − ∫(D − μu_y²)| / ∫D (integrated energy balance)
    newton_iterations: int
    residual_norm: float
    leading_eigenvalue: complex | None = None
    stable: bool | None = None
    spectrum: Spectrum | None = field(default=None, repr=False)
    resolution: Resolution | None = None  #: the resolution verdict (None: not checked)
    disc: Any = field(default=None, repr=False)  #: the Discretisation (mesh) z lives on

    @property
    def cells(self) -> int:
        return int(self.disc.cells) if self.disc is not None else 0

    @property
    def resolved(self) -> bool | None:
        """True/False by the verdict of :mod:`.adapt`; None when it was not checked."""
        return None if self.resolution is None else self.resolution.resolved

    def resolution_summary(self) -> dict[str, Any]:
        if self.resolution is None:
            return {"resolved": None, "beta_d_change": None, "cells": self.cells, "resolution_note": "not checked"}
        return self.resolution.summary()

    def summary(self) -> dict[str, Any]:
        """JSON-ready key numbers."""
        ev = self.leading_eigenvalue
        return {
            "H": self.H,
            "nu_bar": self.nu_bar,
            "e": self.e,
            "beta_d": self.beta_d,
            "beta_d_uniform": self.beta_d_uniform,
            "amplitude": self.amplitude,
            "nu_min": self.nu_min,
            "nu_max": self.nu_max,
            "T_min": self.T_min,
            "T_max": self.T_max,
            "P": self.P,
            "tau": self.tau,
            "mass_error": self.mass_error,
            "p_variation": self.p_variation,
            "stress_variation": self.stress_variation,
            "wall_u_error": self.wall_u_error,
            "energy_balance_error": self.energy_balance_error,
            "newton_iterations": self.newton_iterations,
            "leading_eigenvalue": None if ev is None else {"real": ev.real, "imag": ev.imag},
            "stable": self.stable,
            **self.resolution_summary(),
        }


@dataclass
class Bifurcation:
    """The bifurcation point of mode n and the branch direction there."""

    n: int
    H_closed_form: float
    H: float  #: refined by the FEM eigen-solver
    eigenvalue: complex  #: of mode n at H (≈ 0)
    direction: np.ndarray  #: (s', π', σ', H' = 0), unit W-norm


@dataclass
class Branch:
    """A continuation run: states in order, folds, and bookkeeping."""

    parameter: str  #: "H" or "nu"
    states: list[BandedState]
    folds: list[float]
    steps: int
    newton_iterations: list[int]
    wall_time: float
    bifurcation: Bifurcation | None = None
    stopped: str = ""
    #: the continuation parameter's value at the last accepted point (recorded or not)
    last: float | None = None

    @property
    def unresolved(self) -> int:
        """How many states failed the resolution verdict."""
        return sum(1 for s in self.states if s.resolved is False)


__all__ = ["BandedState", "Bifurcation", "Branch"]

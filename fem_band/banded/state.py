"""The value types of banded steady states: one state, a bifurcation point, a fold, a branch.

Frozen records (numbers, arrays, the verdicts of :mod:`.adapt`), made by
:class:`~.problem.BandedProblem`, :mod:`.continuation` and :mod:`.fold`, read by the
API, the CLI, the scenes and the dynamics; kept apart so that readers of results
need none of the solvers. Updates are copies (:func:`dataclasses.replace`); each
type writes its own JSON-ready dict (``as_dict``), which the command line prints.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fem_band.banded.adapt import Resolution
from fem_band.spectra.result import Spectrum


def eigenvalue_dict(w: complex | None) -> dict[str, float] | None:
    """{"real", "imag"} of an eigenvalue, None when it was not determined."""
    return None if w is None else {"real": float(w.real), "imag": float(w.imag)}


@dataclass(frozen=True, eq=False)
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

    def profile(self, per_cell: int | None = None) -> dict[str, np.ndarray]:
        """The fields (y, ν, T, u, …) on ascending points of the state's own mesh
        (:meth:`~.evaluate.Evaluator.profile`)."""
        return dict(self.disc.evaluator.profile(self.z, per_cell, H=self.H))

    def resolution_summary(self) -> dict[str, Any]:
        if self.resolution is None:
            return {"resolved": None, "beta_d_change": None, "cells": self.cells, "resolution_note": "not checked"}
        return self.resolution.summary()

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready: the key numbers, stability, resolution verdict and the checks."""
        return {
            "H": self.H,
            "nu": self.nu_bar,
            "e": self.e,
            "beta_d": self.beta_d,
            "beta_d_uniform": self.beta_d_uniform,
            "amplitude": self.amplitude,
            "nu_min": self.nu_min,
            "nu_max": self.nu_max,
            "T_min": self.T_min,
            "T_max": self.T_max,
            "P": self.P,
            "shear_stress": self.tau,
            "stable": self.stable,
            "leading_eigenvalue": eigenvalue_dict(self.leading_eigenvalue),
            "newton_iterations": self.newton_iterations,
            "energy_balance_error": self.energy_balance_error,
            **self.resolution_summary(),
            "checks": {
                "mass_error": self.mass_error,
                "p_variation": self.p_variation,
                "stress_variation": self.stress_variation,
                "wall_u_error": self.wall_u_error,
                "energy_balance_error": self.energy_balance_error,
            },
        }


@dataclass(frozen=True, eq=False)
class Bifurcation:
    """The bifurcation point of mode n and the branch direction there."""

    n: int
    H_closed_form: float
    H: float  #: refined by the FEM eigen-solver
    eigenvalue: complex  #: of mode n at H (≈ 0)
    direction: np.ndarray  #: (s', π', σ', H' = 0), unit W-norm

    def as_dict(self) -> dict[str, Any]:
        return {"H_bifurcation": self.H, "H_bifurcation_closed_form": self.H_closed_form}


@dataclass(frozen=True, eq=False)
class Fold:
    """A fold (turning point) of a branch in its parameter λ (H or ν̄), located exactly.

    ``located``: Newton on the extended system (:mod:`.fold`) converged; then
    ``value`` is the fold of the discrete problem to the Newton tolerance and
    ``value_change`` its relative change under one uniform refinement of the mesh
    (the discretisation error). Otherwise ``value`` is the estimate from the
    continuation's bracket and ``reason`` says why. ``state`` is the steady state at
    the fold (with its stability when the branch's states have it: one eigenvalue
    ≈ 0 there), ``null_vector`` the (s, π, σ) part of the kernel of the steady
    Jacobian (unit W-norm), ``bracket`` the λ of the last state before and the
    first after. ``stable_before``/``stable_after``: the verdicts of those two
    states (None: not computed)."""

    parameter: str  #: "H" or "nu"
    value: float
    located: bool
    state: BandedState | None
    bracket: tuple[float, float]
    estimate: float  #: the bracket's linear interpolation of dλ/ds (the start of Newton)
    newton_iterations: int = 0
    value_change: float | None = None
    null_vector: np.ndarray | None = field(default=None, repr=False)
    nu_wall: tuple[float, float] | None = None  #: ν(−1/2), ν(1/2) at the fold
    stable_before: bool | None = None
    stable_after: bool | None = None
    reason: str = ""

    @property
    def H(self) -> float:
        """The fold's gap (its λ for a fold in H, the state's H for one in ν̄)."""
        if self.parameter == "H" or self.state is None:
            return float(self.value)
        return float(self.state.H)

    @property
    def stable_side(self) -> str | None:
        """ "before" or "after" (the side of the bracket that is stable), "neither",
        "both" (no eigenvalue crosses: the fold is then not where stability changes),
        or None when the stability of the two sides is not known."""
        a, b = self.stable_before, self.stable_after
        if a is None or b is None:
            return None
        return {(True, False): "before", (False, True): "after", (False, False): "neither"}.get((a, b), "both")

    def as_dict(self) -> dict[str, Any]:
        st = self.state
        return {
            "parameter": self.parameter,
            "value": self.value,
            "H": self.H,
            "located": self.located,
            "reason": self.reason,
            "newton_iterations": self.newton_iterations,
            "value_change": self.value_change,
            "estimate": self.estimate,
            "bracket": list(self.bracket),
            "beta_d": None if st is None else st.beta_d,
            "nu_wall": None if self.nu_wall is None else list(self.nu_wall),
            "leading_eigenvalue": None if st is None else eigenvalue_dict(st.leading_eigenvalue),
            "stable_before": self.stable_before,
            "stable_after": self.stable_after,
            "stable_side": self.stable_side,
            "state": None if st is None else st.as_dict(),
        }


@dataclass(frozen=True, eq=False)
class Branch:
    """A continuation run: states in order, folds, and bookkeeping."""

    parameter: str  #: "H" or "nu"
    states: list[BandedState]
    fold_points: list[Fold]
    steps: int
    newton_iterations: list[int]
    wall_time: float
    bifurcation: Bifurcation | None = None
    stopped: str = ""
    #: the continuation parameter's value at the last accepted point (recorded or not)
    last: float | None = None

    @property
    def folds(self) -> list[float]:
        """The gaps H of the folds, in the order passed."""
        return [f.H for f in self.fold_points]

    @property
    def unresolved(self) -> int:
        """How many states failed the resolution verdict."""
        return sum(1 for s in self.states if s.resolved is False)

    def as_dict(self, states: bool = True) -> dict[str, Any]:
        """JSON-ready: the bifurcation point, the folds, why it stopped, the bookkeeping
        and (``states``) every state's :meth:`BandedState.as_dict`."""
        out: dict[str, Any] = {
            "parameter": self.parameter,
            **(self.bifurcation.as_dict() if self.bifurcation is not None else {}),
            "folds": self.folds,
            "fold_points": [f.as_dict() for f in self.fold_points],
            "stopped": self.stopped,
            "continuation_steps": self.steps,
            "newton_iterations": list(self.newton_iterations),
        }
        if states:
            out.update(
                {
                    "beta_d_uniform": self.states[0].beta_d_uniform if self.states else None,
                    "all_stable": all(s.stable is True for s in self.states) if self.states else None,
                    "unresolved_states": self.unresolved,
                    "states": [s.as_dict() for s in self.states],
                }
            )
        return out


__all__ = ["BandedState", "Bifurcation", "Branch", "Fold", "eigenvalue_dict"]

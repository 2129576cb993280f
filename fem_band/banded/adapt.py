"""Resolution verdict and adaptive h-refinement of banded steady states.

Why a verdict. A banded state is a solution of the discrete problem on one
mesh; whether its β_d is the β_d of the PDE depends on whether the mesh
resolves the profile. Model B's branch below its fold has an interior layer
where ν crosses ν_f = 0.7 (the merging function m(ν) has width m0 = 0.012 in ν)
which the wall-graded default mesh does not resolve there: β_d is then off by
up to 1e-5 with no sign of it in the Newton residual (zero to solver
tolerance on *that* mesh).

The indicator. ``energy_balance_error`` (the integrated pointwise energy
balance) was the previous flag; it is a bad verdict: it measures the heat flux
κT′ pointwise, which converges one order lower than ν and is dominated by the
layer's steep slope, so it stays at 1e-2 – 1e-1 on wall96 states whose β_d is
right to 5e-8, and it says nothing about β_d in the units of β_d. The verdict
here is instead the **change of β_d under one uniform refinement**: every cell
is bisected (the state, s ∈ P_p, is represented exactly on the nested mesh),
Newton is run there from it (2–4 iterations, ~10 ms), and

    beta_d_change = |β_d(M/2) − β_d(M)| / β_d(M).

In the asymptotic regime the error on M/2 is 2^-(p+1) or less times the error on
M, so beta_d_change is the error of β_d(M) to a few per cent; a state is
``resolved`` when it is ≤ ``tol`` (default 1e-9 relative). Should Newton fail on
M/2, the state is unresolved (reason says so), never assumed converged. The
same solve gives the **local indicator** for marking,
η_K = max |ν(M/2) − ν(M)| over the nodes of M/2 in cell K.

Adaptive refinement (``adapt=True``): a state that fails is moved to the mesh M
plus the midpoints of the cells with η_K ≥ ``theta`` · max η (the solution of
M/2, restricted exactly, is the starting guess), re-solved by Newton at the same
(H, ν̄), and checked again, until it passes or the mesh would exceed
``max_cells`` (the state is then unresolved, and the reason says so). Meshes only
ever gain vertices along a continuation (no coarsening; measured on model B from
wall24: 25 cells at H = 14, 33 at 12, 44 at 10, 47 from 8 to 5.7, then 72 and,
at the last state with ν_max within 1e-6 of ν_m, the cap).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

DEFAULT_TOL = 1e-9  #: β_d relative change under uniform refinement that counts as resolved
DEFAULT_MAX_CELLS = 400  #: adaptive refinement stops (unresolved) beyond this many cells
DEFAULT_THETA = 0.25  #: mark cells with η_K ≥ theta · max η


@dataclass(frozen=True)
class Resolution:
    """The resolution verdict of one banded state (see the module docstring); frozen
    (:func:`dataclasses.replace` for the refinement count and the reason)."""

    resolved: bool
    beta_d_change: float | None  #: |β_d(M/2) − β_d(M)|/β_d(M); None if M/2 failed
    tol: float
    cells: int  #: cells of the state's mesh M
    refinements: int = 0  #: adaptive refinement passes spent on this state
    reason: str = ""  #: why unresolved ("" when resolved)

    def summary(self) -> dict[str, Any]:
        return {
            "resolved": self.resolved,
            "beta_d_change": self.beta_d_change,
            "resolution_tol": self.tol,
            "cells": self.cells,
            "refinements": self.refinements,
            "resolution_note": self.reason,
        }


def bisect_all(nodes: np.ndarray) -> np.ndarray:
    """Nodes of the uniform refinement (every cell bisected)."""
    return refine_nodes(nodes, np.ones(nodes.size - 1, dtype=bool))


def refine_nodes(nodes: np.ndarray, flags: np.ndarray) -> np.ndarray:
    """The nodes plus the midpoints of the flagged cells (ascending)."""
    y = np.asarray(nodes, dtype=float)
    mid = 0.5 * (y[:-1] + y[1:])[np.asarray(flags, dtype=bool)]
    return np.sort(np.concatenate([y, mid]))


def mark(eta: np.ndarray, theta: float = DEFAULT_THETA) -> np.ndarray:
    """Cells to refine: η_K ≥ theta · max η (at least the worst one)."""
    eta = np.asarray(eta, dtype=float)
    flags = eta >= theta * eta.max()
    flags[int(np.argmax(eta))] = True
    return flags


def evaluate_s(ev: Any, z: np.ndarray, y: np.ndarray) -> np.ndarray:
    """s of the solver vector z (on the evaluator ``ev``'s mesh) at arbitrary points y.

    Exact polynomial evaluation (basix tabulation) in the cell containing each point."""
    o = ev.order
    x0, h = ev.x0[o], ev.h[o]
    y = np.asarray(y, dtype=float)
    k = np.clip(np.searchsorted(x0, y, side="right") - 1, 0, x0.size - 1)
    xi = np.clip((y - x0[k]) / h[k], 0.0, 1.0)
    tab = ev.element.tabulate(0, xi[:, None])[0, :, :, 0]  # (points, dofs per cell)
    c = z[ev.dofs[o][k]]  # (points, dofs per cell)
    return np.sum(c * tab, axis=1)


def transfer(ev_old: Any, z_old: np.ndarray, S_new: Any, extra: int = 0) -> np.ndarray:
    """The solver vector z_old (mesh of ``ev_old``) on the solver ``S_new``'s mesh: s evaluated
    at the new nodes (exact when the new mesh is a refinement), the globals π, σ (and the
    ``extra`` trailing entries, e.g. λ) copied."""
    N_old = ev_old.S.N
    y = S_new.W.tabulate_dof_coordinates()[:, 0]
    out = np.empty(S_new.N + S_new.NGLOBAL + extra)
    out[: S_new.N] = evaluate_s(ev_old, z_old, y)
    out[S_new.N :] = z_old[N_old : N_old + S_new.NGLOBAL + extra]
    return out


def cell_indicator(ev_coarse: Any, ev_fine: Any, dnu: np.ndarray) -> np.ndarray:
    """η_K = max |Δν| over the fine nodes in coarse cell K (Δν given at the fine dofs)."""
    of = ev_fine.order
    per_fine = np.abs(dnu[ev_fine.dofs[of]]).max(axis=1)  # fine cells ascending
    mid = ev_fine.x0[of] + 0.5 * ev_fine.h[of]
    x0 = ev_coarse.x0[ev_coarse.order]
    k = np.clip(np.searchsorted(x0, mid, side="right") - 1, 0, x0.size - 1)
    eta = np.zeros(x0.size)
    np.maximum.at(eta, k, per_fine)
    return eta


__all__ = [
    "DEFAULT_MAX_CELLS",
    "DEFAULT_THETA",
    "DEFAULT_TOL",
    "Resolution",
    "bisect_all",
    "cell_indicator",
    "evaluate_s",
    "mark",
    "refine_nodes",
    "transfer",
]

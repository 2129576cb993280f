"""Plain functions over :class:`~.continuation.BandedProblem`: one banded state, one branch.

Problems (compiled forms, meshes, eigen-solvers) are cached per
(model, e, mesh, degree) within a process.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fem_band.banded.continuation import BandedProblem, BandedState, Branch
from fem_band.banded.meshes import DEFAULT_MESH
from fem_band.banded.steady import DEFAULT_DEGREE
from fem_band.physics.models import Model, get_model

_PROBLEMS: dict[tuple[Any, ...], BandedProblem] = {}


def problem(
    model: Model | str, e: float = 0.9, mesh: str | None = None, degree: int | None = None, adapt: bool = False
) -> BandedProblem:
    """The cached BandedProblem of (model, e, mesh, degree, adapt)."""
    m = get_model(model)
    key = (m, float(e), mesh or DEFAULT_MESH, int(degree or DEFAULT_DEGREE), bool(adapt))
    try:
        return _PROBLEMS[key]
    except (KeyError, TypeError):
        pass
    pb = BandedProblem(m, e=e, mesh=key[2], degree=key[3], adapt=key[4])
    try:
        _PROBLEMS[key] = pb
    except TypeError:
        pass
    return pb


def banded_state(
    model: Model | str,
    nu: float,
    H: float,
    e: float = 0.9,
    *,
    mode: int = 1,
    sign: int = 1,
    mesh: str | None = None,
    degree: int | None = None,
    stability: bool = True,
    adapt: bool = False,
    subcritical: bool = False,
) -> tuple[BandedState, Branch]:
    """The banded steady state of ``mode`` at (ν̄, H), continued from its bifurcation point.

    ``sign`` = ±1 picks the member of the symmetric pair. Returns the state (with
    its leading eigenvalue if ``stability``, and always its resolution verdict
    ``state.resolution``) and the continuation record. ``adapt``: adaptive
    refinement along the way (:mod:`.adapt`). ``subcritical``: H may be below H_n
    (the first state of the branch at H, after a fold; e.g. model B).
    Raises InputError when H is not above the bifurcation gap H_n (or mode n
    never bifurcates at ν̄), ConvergenceError when a solve fails.
    """
    pb = problem(model, e, mesh, degree, adapt)
    br = pb.branch_from_bifurcation(nu, float(H), n=mode, sign=sign, record=False, subcritical=subcritical)
    st = br.states[-1]
    if stability and st.leading_eigenvalue is None:
        pb.add_stability(st)
    return st, br


def banded_branch(
    model: Model | str,
    nu: float,
    Hmax: float,
    e: float = 0.9,
    *,
    mode: int = 1,
    sign: int = 1,
    mesh: str | None = None,
    degree: int | None = None,
    adapt: bool = False,
) -> Branch:
    """The banded branch of ``mode`` from H_n to Hmax, every state with its stability and
    resolution verdict (``adapt``: adaptive refinement where a state fails it)."""
    pb = problem(model, e, mesh, degree, adapt)
    return pb.branch_from_bifurcation(nu, float(Hmax), n=mode, sign=sign, record=True, require_target=False)


def branch_table(br: Branch) -> dict[str, np.ndarray]:
    """Columns of a branch: H, beta_d, beta_d_uniform, amplitude, nu_max, T_min, growth, stable,
    resolved (the verdict of :mod:`.adapt`), beta_d_change (its indicator) and cells."""
    s = br.states
    return {
        "H": np.array([x.H for x in s]),
        "beta_d": np.array([x.beta_d for x in s]),
        "beta_d_uniform": np.array([x.beta_d_uniform for x in s]),
        "amplitude": np.array([x.amplitude for x in s]),
        "nu_min": np.array([x.nu_min for x in s]),
        "nu_max": np.array([x.nu_max for x in s]),
        "T_min": np.array([x.T_min for x in s]),
        "T_max": np.array([x.T_max for x in s]),
        "growth_rate": np.array([np.nan if x.leading_eigenvalue is None else x.leading_eigenvalue.real for x in s]),
        "stable": np.array([x.stable is True for x in s]),
        "stability_known": np.array([x.stable is not None for x in s]),
        "resolved": np.array([x.resolved is True for x in s]),
        "beta_d_change": np.array(
            [
                np.nan if x.resolution is None or x.resolution.beta_d_change is None else x.resolution.beta_d_change
                for x in s
            ]
        ),
        "cells": np.array([x.cells for x in s]),
        "newton_iterations": np.array([x.newton_iterations for x in s]),
    }


__all__ = ["banded_branch", "banded_state", "branch_table", "problem"]

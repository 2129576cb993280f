"""Plain functions over :class:`~.problem.BandedProblem`: one banded state, one branch.

Problems (compiled forms, meshes, eigen-solvers) are cached per
(model, e, mesh, degree) within a process.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fem_band.banded.adapt import DEFAULT_TOL
from fem_band.banded.meshes import DEFAULT_MESH, mesh_nodes
from fem_band.banded.problem import BandedProblem
from fem_band.banded.state import BandedState, Branch
from fem_band.banded.steady import DEFAULT_DEGREE
from fem_band.core.cache import Memo
from fem_band.core.errors import ConvergenceError, InputError, check_range
from fem_band.physics.models import Model, _check_e, get_model
from fem_band.physics.uniform import H_MAX

#: polynomial degrees the banded solver accepts (as ``--degree``)
DEGREES = (2, 10)


def _check_integer(name: str, value: Any, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or not lo <= value <= hi:
        raise InputError(f"{name} = {value!r} is outside the allowed range [{lo}, {hi}] (an integer)")
    return int(value)


def _check_problem(model: Model, e: Any, mesh: Any, degree: Any) -> float:
    """e, mesh and degree of a banded problem, checked as the command line checks them."""
    e = _check_e(e)
    if mesh is not None:
        mesh_nodes(mesh)
    if degree is not None:
        _check_integer("degree", degree, *DEGREES)
    return e


def _check_state(model: Model, nu: Any, H: Any, mode: Any, sign: Any, name: str = "H") -> tuple[float, float]:
    nu = model.check_nu(nu)
    H = check_range(name, H, 0.0, H_MAX, hi_open=False, where="(the gap in particle diameters)")
    _check_integer("mode", mode, 1, 100)
    if isinstance(sign, bool) or sign not in (1, -1):
        raise InputError(f"sign = {sign!r} is not one of: 1, -1")
    return nu, H


def extent(br: Branch) -> str:
    """Where a branch went, in words: from H_n through its folds to its last state."""
    bif = br.bifurcation
    parts = [] if bif is None else [f"from H_{bif.n} = {bif.H:.6g}"]
    if br.folds:
        parts.append("through fold(s) at H = " + ", ".join(f"{h:.6g}" for h in br.folds))
    last = br.last if br.last is not None else (br.states[-1].H if br.states else None)
    if last is not None:
        parts.append(f"to its last state at H = {last:.6g}")
    return " ".join(parts) or "nowhere"


#: the problems of :func:`problem` (bounded, evicted ones released: fem_band.core.cache)
_PROBLEMS: Memo[tuple[Any, ...], BandedProblem] = Memo("banded-problems")


def problem(
    model: Model | str,
    e: float = 0.9,
    mesh: str | None = None,
    degree: int | None = None,
    adapt: bool = False,
    tol: float = DEFAULT_TOL,
) -> BandedProblem:
    """The cached BandedProblem of (model, e, mesh, degree, adapt, tol); ``tol``: the
    resolution verdict's β_d tolerance (:mod:`.adapt`)."""
    m = get_model(model)
    e = _check_problem(m, e, mesh, degree)
    key = (m, float(e), mesh or DEFAULT_MESH, int(degree or DEFAULT_DEGREE), bool(adapt), float(tol))
    return _PROBLEMS.get_or_make(
        key, lambda: BandedProblem(m, e=e, mesh=key[2], degree=key[3], adapt=key[4], tol=key[5])
    )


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
    never bifurcates at ν̄) and not ``subcritical``, ConvergenceError when a
    solve fails or the branch ends before H (the message says where it went:
    its folds and its last state).
    """
    pb = problem(model, e, mesh, degree, adapt)
    nu, H = _check_state(pb.model, nu, H, mode, sign)
    bif = pb.bifurcation(nu, mode)
    if H <= bif.H and not subcritical:
        raise InputError(
            f"H = {H:g} is outside the allowed range (H_{mode} = {bif.H:.6g}, inf) of the banded branch of "
            f"mode {mode} (model {pb.model.name}, nu = {nu:g}); a branch that turns back at a fold has states "
            "below H_n: ask for them with --subcritical (API: subcritical=True)"
        )
    br = pb.branch_from_bifurcation(
        nu, H, n=mode, sign=sign, record=False, subcritical=subcritical, bif=bif, require_target=False
    )
    if br.stopped != "target" or not br.states:
        raise ConvergenceError(
            f"the banded branch of mode {mode} did not reach H = {H:g}: it went {extent(br)} "
            f"(stopped: {br.stopped or 'no state'})"
        )
    st = br.states[-1]
    if stability and st.leading_eigenvalue is None:
        st = pb.with_stability(st)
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
    stability: bool = True,
    tol: float = DEFAULT_TOL,
) -> Branch:
    """The banded branch of ``mode`` from H_n to Hmax, every state with its stability (unless
    ``stability`` is False: the states, folds and verdicts alone, for about half the time) and
    resolution verdict (``adapt``: adaptive refinement where a state fails it), and every
    fold it passes located exactly (``branch.fold_points``: :class:`~.state.Fold`, with the
    state there, its profile by ``fold.state.profile()``, the stability solve at the fold
    and which side is stable; ``branch.folds``: their H). ``branch.as_dict()`` is the JSON
    of ``fem-band branch``. ``tol``: the verdict's β_d tolerance (with ``adapt``, states
    are refined until they meet it)."""
    pb = problem(model, e, mesh, degree, adapt, tol)
    nu, Hmax = _check_state(pb.model, nu, Hmax, mode, sign, name="Hmax")
    return pb.branch_from_bifurcation(
        nu, Hmax, n=mode, sign=sign, record=True, require_target=False, stability=bool(stability)
    )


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


__all__ = ["banded_branch", "banded_state", "branch_table", "extent", "problem"]

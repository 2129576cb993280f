"""Pseudo-arclength continuation of banded states in H (at fixed ν̄) or ν̄ (at fixed H).

Predictor along the tangent, SNES corrector with the arclength condition
(:class:`~.steady.Arclength`, λ weighted by 1/λ_scale²), step size adapted to the
Newton iteration count, an exact stop at a requested λ (natural-parameter
corrector at λ = target from the interpolated predictor, or from the state
interpolated between the last two when the corrector crossed the target), and
folds: a sign change of dλ/ds between two accepted states brackets one, which
:func:`~.fold.locate_fold` then locates exactly.

:class:`Continuation` is a collaborator of :class:`~.problem.BandedProblem`: the
problem makes states (diagnostics, verdict, stability) and meshes; the
continuation is given the discretisation to start on and keeps the one it is on
(an adaptive run moves to refined meshes) to itself. Branch switching at a
bifurcation point and continuation in ν̄ of one state are the problem's
:meth:`~.problem.BandedProblem.branch_from_bifurcation` and
:meth:`~.problem.BandedProblem.continue_in_density`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from fem_band.banded.adapt import transfer
from fem_band.banded.fold import locate_fold
from fem_band.banded.state import BandedState, Branch, Fold
from fem_band.banded.steady import Arclength, SteadySolver
from fem_band.core.errors import ConvergenceError
from fem_band.core.progress import mark

if TYPE_CHECKING:
    from fem_band.banded.discretisation import Discretisation
    from fem_band.banded.problem import BandedProblem


def chord_fraction(lam0: float, dlam0: float, lam1: float, target: float) -> float:
    """Where along the chord from a state at λ0 to the next at λ1 the branch reaches
    ``target``: λ(σ) = λ0 + dlam0 σ + (λ1 − λ0 − dlam0) σ² (``dlam0`` = ds · dλ/ds at the
    first state, exact at both ends), solved for σ in [0, 1]. Off a turning point this is
    the linear fraction; from a pitchfork (dλ/ds = 0 there) it is √((target − λ0)/(λ1 − λ0)),
    the square-root law of the bifurcating branch. The linear fraction there put the guess
    at a fraction of the band's amplitude, and Newton converged to the uniform state (model
    A ν̄ 0.5, H 37.21, 0.004 above H_1: `band` reported uniform shear as the band)."""
    d, b = float(target) - float(lam0), float(dlam0)
    c = float(lam1) - float(lam0) - b
    linear = d / (float(lam1) - float(lam0))
    if abs(c) <= 1e-12 * max(abs(b), abs(d), 1e-300):
        return linear
    disc = b * b + 4.0 * c * d
    if disc < 0.0:
        return linear
    roots = [(-b + sgn * math.sqrt(disc)) / (2.0 * c) for sgn in (1.0, -1.0)]
    inside = [r for r in roots if 0.0 <= r <= 1.0]
    return min(inside, key=lambda r: abs(r - linear)) if inside else linear


class Continuation:
    """Pseudo-arclength continuation of the states of ``problem`` in ``free`` ∈ {"H", "nu"}
    at the other parameter ``lam_fixed`` (ν̄ when free = "H", H when free = "nu"), states
    diagnosed as mode ``n``; ``lam_scale``: the scale of λ in the arclength norm."""

    def __init__(self, problem: BandedProblem, free: str, lam_fixed: float, *, n: int, lam_scale: float = 1.0):
        if free not in ("H", "nu"):
            raise ValueError(f"free = {free!r} is not one of: H, nu")
        self.problem = problem
        self.free = free
        self.lam_fixed = float(lam_fixed)
        self.n = int(n)
        self.weight = 1.0 / lam_scale**2  #: λ's weight in the W inner product

    def parameters(self, lam: float) -> tuple[float, float]:
        """(H, ν̄) at λ."""
        return (lam, self.lam_fixed) if self.free == "H" else (self.lam_fixed, lam)

    def arclength(self, tangent: np.ndarray, predictor: np.ndarray) -> Arclength:
        return Arclength(self.free, tangent, predictor, self.weight)

    def solver(self, disc: Discretisation) -> SteadySolver:
        """The steady solver of ``disc`` with the fixed parameter set."""
        S = disc.steady
        if self.free == "H":
            S.set_parameters(nu_bar=self.lam_fixed)
        else:
            S.set_parameters(H=self.lam_fixed)
        return S

    def tangent(self, disc: Discretisation, z: np.ndarray, direction: np.ndarray) -> np.ndarray:
        """The unit tangent at the solution z on ``disc``, oriented along ``direction``."""
        return self.solver(disc).tangent(z, self.arclength(direction, z))

    def run(
        self,
        disc: Discretisation,
        z0: np.ndarray,
        t0: np.ndarray,
        *,
        lam_target: float | None,
        ds: float,
        ds_max: float,
        ds_min: float = 1e-6,
        max_steps: int = 200,
        stop: Callable[[BandedState], str] | None = None,
        record: bool = True,
        raise_on_stall: bool = True,
        reject: Callable[[np.ndarray, SteadySolver], str] | None = None,
        stability: bool | None = None,
    ) -> Branch:
        """Continuation on ``disc`` from (z0, t0): z0 = (field dofs, π, σ, λ) a solution, t0
        the initial direction (unit W-norm).

        Stops at λ = lam_target exactly (if given), after max_steps, or when
        ``stop(state)`` returns a non-empty reason, or before a corrected solution z is
        accepted when ``reject(z, solver)`` does (z is then discarded). ``record``: keep
        every state (else only the one at the target). Every fold passed is located
        (:func:`~.fold.locate_fold`, with its stability when the states have theirs).
        ``stability``: the states' stability solves (default: the problem's ``want_stability``),
        each recorded state's spectrum only the leading eigenvalue its verdict needs
        (``problem.verdict_nev``), the state at the target alone (``record`` False) and a
        fold's state with ``problem.spectrum_nev``."""
        pb, free = self.problem, self.free
        stability = pb.want_stability if stability is None else bool(stability)
        S = self.solver(disc)
        tic = time.perf_counter()
        its_log: list[int] = []
        z, t = z0.copy(), t0.copy()
        states: list[BandedState] = []
        folds: list[Fold] = []
        steps = 0
        stopped = "max_steps"
        while steps < max_steps:
            mark("continuation")
            zp = z + ds * t
            lam0, lamp = z[-1], zp[-1]
            hit = lam_target is not None and (lamp - lam_target) * (lam0 - lam_target) <= 0 and lam0 != lam_target
            try:
                if hit:
                    assert lam_target is not None  # hit implies a target
                    frac = (lam_target - lam0) / (lamp - lam0)
                    guess = z + frac * ds * t
                    H, nu = self.parameters(lam_target)
                    S.set_parameters(H=H, nu_bar=nu)
                    zn, info = S.solve(guess[:-1])
                    its_log.append(info.iterations)
                    znew = np.concatenate([zn, [lam_target]])
                else:
                    znew, info = S.solve(zp, self.arclength(t, zp))
                    its_log.append(info.iterations)
                    if lam_target is not None and (znew[-1] - lam_target) * (lam0 - lam_target) < 0:
                        # the corrector (not the predictor) crossed the target: solve at the
                        # target from the state interpolated between the two
                        frac = chord_fraction(lam0, ds * t[-1], znew[-1], lam_target)
                        guess = z + frac * (znew - z)
                        H, nu = self.parameters(lam_target)
                        S.set_parameters(H=H, nu_bar=nu)
                        zn, info = S.solve(guess[:-1])
                        its_log.append(info.iterations)
                        znew, hit = np.concatenate([zn, [lam_target]]), True
            except ConvergenceError:
                ds *= 0.5
                if abs(ds) < ds_min:
                    if not raise_on_stall:
                        stopped = f"stalled at {free} = {z[-1]:.6g}"
                        break
                    raise ConvergenceError(
                        f"continuation in {free} stalled at {free} = {z[-1]:.6g} (step below {ds_min:g})"
                    ) from None
                continue
            if reject is not None:
                why = reject(znew, S)
                if why:
                    stopped = why
                    break
            steps += 1
            tnew = S.tangent(znew, self.arclength(t, znew))
            fold = None
            if tnew[-1] * t[-1] < 0 and not hit:
                # fold: dλ/ds changed sign between z and znew; located exactly on this mesh
                fold = locate_fold(
                    pb,
                    disc,
                    free,
                    self.lam_fixed,
                    self.n,
                    (z, t),
                    (znew, tnew),
                    stability=record and stability,
                )
                if record and states:
                    fold = replace(fold, stable_before=states[-1].stable)
                S = self.solver(disc)
            z, t = znew, tnew
            H, nu = self.parameters(z[-1])
            verdict = None
            if pb.adapt:
                old = disc
                zs, disc, verdict = pb.resolve(z[:-1], H, nu, disc)
                if disc is not old:  # go on on the adapted mesh: state and tangent move with it
                    t_moved = transfer(old.evaluator, t, disc.steady, extra=1)
                    if old is not pb.base:
                        old.release()
                    S = self.solver(disc)
                    z = np.concatenate([zs, [z[-1]]])
                    S.set_parameters(H=H, nu_bar=nu)
                    t = S.tangent(z, self.arclength(t_moved, z))
            st = None
            if record or hit:
                st = pb.state(
                    z[:-1],
                    H,
                    nu,
                    self.n,
                    info.iterations,
                    info.residual_norm,
                    stability=stability,
                    resolution=verdict,
                    disc=disc,
                    nev=pb.verdict_nev if record else pb.spectrum_nev,
                )
                states.append(st)
            if fold is not None:
                folds.append(replace(fold, stable_after=st.stable) if record and st is not None else fold)
            if st is not None and stop is not None:
                why = stop(st)
                if why:
                    stopped = why
                    break
            if hit:
                stopped = "target"
                break
            k = info.iterations
            factor = 2.0 if k <= 2 else 1.5 if k <= 3 else 1.2 if k <= 4 else 1.0 if k <= 5 else 0.6
            ds = math.copysign(min(abs(ds) * factor, ds_max), ds)
        wall = time.perf_counter() - tic
        return Branch(free, states, folds, steps, its_log, wall, stopped=stopped, last=float(z[-1]))


__all__ = ["Continuation"]

"""Pseudo-arclength continuation of banded states, branch switching, continuation in density.

* **Pseudo-arclength continuation** in λ = H (at fixed ν̄) or λ = ν̄ (at fixed H):
  predictor along the tangent, SNES corrector with the arclength condition,
  step size adapted to the Newton iteration count, folds detected as sign
  changes of dλ/ds, and an exact stop at a requested λ (natural-parameter
  corrector at λ = target from the interpolated predictor, or from the state
  interpolated between the last two when the corrector crossed the target).
* **Branch switching** at the bifurcation point of mode n along the direction of
  :meth:`~.problem.BandedSteadyProblem.bifurcation` (``sign`` picks the member of
  the symmetric pair), and **continuation in ν̄** of one state at fixed H.

:class:`BandedProblem` is :class:`~.problem.BandedSteadyProblem` (meshes,
resolution, bifurcation, diagnostics, stability) with these three methods. The
value types and the evaluator are re-exported here for the callers that import
them from this module.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from fem_band.banded.adapt import transfer
from fem_band.banded.discretisation import DISC_CACHE, Discretisation
from fem_band.banded.evaluate import Evaluator
from fem_band.banded.problem import BandedSteadyProblem
from fem_band.banded.state import BandedState, Bifurcation, Branch
from fem_band.banded.steady import Arclength, SteadySolver
from fem_band.core.errors import ConvergenceError, InputError
from fem_band.core.progress import mark


class BandedProblem(BandedSteadyProblem):
    """Banded steady states of one model, e, base mesh and degree, and the branches
    through them: pseudo-arclength continuation in H or ν̄ from a solution
    (:meth:`continuation`), from the bifurcation point of mode n
    (:meth:`branch_from_bifurcation`) or from one state in ν̄
    (:meth:`continue_in_density`). Construction and everything else: the base class."""

    # ----------------------------------------------------------- continuation
    def continuation(
        self,
        z0: np.ndarray,
        t0: np.ndarray,
        free: str,
        *,
        lam_target: float | None,
        lam_fixed: float,
        n: int,
        ds: float,
        ds_max: float,
        ds_min: float = 1e-6,
        max_steps: int = 200,
        lam_scale: float = 1.0,
        stop: Callable[[BandedState], str] | None = None,
        record: bool = True,
        raise_on_stall: bool = True,
        reject: Callable[[np.ndarray], str] | None = None,
    ) -> Branch:
        """Pseudo-arclength continuation from (z0, t0) in ``free`` ∈ {"H", "nu"}.

        z0 = (field dofs, π, λ) is a solution; t0 the initial direction (unit W-norm).
        Stops at λ = lam_target exactly (if given), after max_steps, or when
        ``stop(state)`` returns a non-empty reason, or before a corrected solution z is
        accepted when ``reject(z)`` does (z is then discarded). ``lam_fixed`` is the other
        parameter (ν̄ when free = "H", H when free = "nu").
        """
        Hnu = (lambda lam: (lam, lam_fixed)) if free == "H" else (lambda lam: (lam_fixed, lam))

        def setup() -> SteadySolver:
            S = self.steady
            S.lam_weight = 1.0 / lam_scale**2
            if free == "H":
                S.set_parameters(nu_bar=lam_fixed)
            else:
                S.set_parameters(H=lam_fixed)
            return S

        S = setup()
        tic = time.perf_counter()
        its_log: list[int] = []
        z, t = z0.copy(), t0.copy()
        states: list[BandedState] = []
        folds: list[float] = []
        steps = 0
        stopped = "max_steps"
        while steps < max_steps:
            mark("continuation")
            zp = z + ds * t
            lam0, lamp = z[-1], zp[-1]
            hit = lam_target is not None and (lamp - lam_target) * (lam0 - lam_target) <= 0 and lam0 != lam_target
            try:
                if hit:
                    frac = (lam_target - lam0) / (lamp - lam0)
                    guess = z + frac * ds * t
                    H, nu = Hnu(lam_target)
                    S.set_parameters(H=H, nu_bar=nu)
                    zn, info = S.solve(guess[:-1])
                    its_log.append(info.iterations)
                    znew = np.concatenate([zn, [lam_target]])
                else:
                    znew, info = S.solve(zp, Arclength(free, t, zp))
                    its_log.append(info.iterations)
                    if lam_target is not None and (znew[-1] - lam_target) * (lam0 - lam_target) < 0:
                        # the corrector (not the predictor) crossed the target: solve at the
                        # target from the state interpolated between the two
                        frac = (lam_target - lam0) / (znew[-1] - lam0)
                        guess = z + frac * (znew - z)
                        H, nu = Hnu(lam_target)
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
                why = reject(znew)
                if why:
                    stopped = why
                    break
            steps += 1
            tnew = S.tangent(znew, Arclength(free, t, znew))
            if tnew[-1] * t[-1] < 0 and not hit:
                # fold: dλ/ds changed sign; locate by linear interpolation of dλ/ds
                a = t[-1] / (t[-1] - tnew[-1])
                folds.append(float(z[-1] + a * (znew[-1] - z[-1])))
            z, t = znew, tnew
            H, nu = Hnu(z[-1])
            verdict = None
            if self.adapt:
                old = self.disc
                zs, disc, verdict = self.resolve(z[:-1], H, nu)
                if disc is not old:  # go on on the adapted mesh: state and tangent move with it
                    t_moved = transfer(old.evaluator, t, disc.steady, extra=1)
                    if old is not self.base:
                        old.release()
                    self.disc = disc
                    S = setup()
                    z = np.concatenate([zs, [z[-1]]])
                    S.set_parameters(H=H, nu_bar=nu)
                    t = S.tangent(z, Arclength(free, t_moved, z))
            if record or hit:
                st = self.state(z[:-1], H, nu, n, info.iterations, info.residual_norm, resolution=verdict)
                states.append(st)
                if stop is not None:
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
        return Branch(
            free, states, folds, steps, its_log, time.perf_counter() - tic, stopped=stopped, last=float(z[-1])
        )

    def branch_from_bifurcation(
        self,
        nu_bar: float,
        H_target: float,
        *,
        n: int = 1,
        sign: int = 1,
        ds: float = 0.05,
        ds_max: float = 1.0,
        record: bool = True,
        max_steps: int = 400,
        bif: Bifurcation | None = None,
        require_target: bool = True,
        nu_margin: float = 1e-7,
        subcritical: bool = False,
    ) -> Branch:
        """The banded branch of mode n from its bifurcation point to H = H_target.

        ``subcritical``: allow H_target < H_n (a branch that turns back at a fold,
        e.g. model B; the run stops where it first reaches H_target). The run
        stops at H_target, or earlier when the dense band reaches the model's
        limit density (a state with ν_max > ν_lim(1 − ``nu_margin``) at a node is
        discarded; e.g. ν_μ of models C, D: the branch ends there) or the branch
        returns to the uniform state; with ``require_target`` an early stop raises
        ConvergenceError, otherwise the partial branch is returned (``stopped`` says why)."""
        bif = bif or self.bifurcation(nu_bar, n)
        if H_target <= bif.H and not (subcritical and H_target < bif.H):
            raise InputError(
                f"H = {H_target} is outside the allowed range (H_{n} = {bif.H:.6g}, inf) "
                f"of the banded branch of mode {n} (model {self.model.name}, nu = {nu_bar})"
            )
        self.disc = self.base
        S = self.steady
        S.set_parameters(H=bif.H, nu_bar=nu_bar)
        z0 = np.concatenate([S.uniform(nu_bar, bif.H), [bif.H]])
        t0 = float(np.sign(sign) or 1.0) * bif.direction
        if t0.size != z0.size:
            raise InputError("the bifurcation's direction was computed on another mesh")
        lim = S.nu_lim

        def reject(z: np.ndarray) -> str:
            S = self.steady
            if S.nu_of(z[: S.N]).max() > lim * (1.0 - nu_margin):
                return (
                    f"nu_max reached the model's limit density: the next state had "
                    f"nu_max > nu_lim (1 - {nu_margin:g}), nu_lim = {lim:.6g} (discarded: the "
                    f"branch ends at nu_lim, and closer to it rounding of nu_lim - nu "
                    f"spoils the constitutive laws)"
                )
            return ""

        def stop(st: BandedState) -> str:
            if st.H < 0.25 * bif.H:
                return "H fell below H_n/4"
            if len(branch_amps) > 3 and st.H < bif.H and abs(st.amplitude) < 1e-3:
                return "returned to the uniform state"
            branch_amps.append(st.amplitude)
            return ""

        branch_amps: list[float] = []
        br = self.continuation(
            z0,
            t0,
            "H",
            lam_target=H_target,
            lam_fixed=nu_bar,
            n=n,
            ds=ds,
            ds_max=ds_max,
            lam_scale=0.1 * bif.H,
            stop=stop,
            record=record,
            max_steps=max_steps,
            raise_on_stall=require_target,
            reject=reject,
        )
        br.bifurcation = bif
        if require_target and br.stopped != "target":
            raise ConvergenceError(
                f"the banded branch of mode {n} did not reach H = {H_target:g} "
                f"(stopped: {br.stopped}, last H = {br.states[-1].H if br.states else bif.H:.6g})"
            )
        return br

    def continue_in_density(
        self,
        st: BandedState,
        nu_target: float,
        *,
        n: int = 1,
        ds: float = 0.05,
        ds_max: float = 0.5,
        max_steps: int = 200,
    ) -> Branch:
        """Pseudo-arclength continuation of a banded state in ν̄ at fixed H, to ν̄ = nu_target."""
        self.model.check_nu(nu_target)
        if st.disc is not None:
            self.disc = st.disc
        S = self.steady
        S.set_parameters(H=st.H, nu_bar=st.nu_bar)
        z0 = np.concatenate([st.z, [st.nu_bar]])
        S.lam_weight = 1.0 / 0.01**2
        arc = Arclength("nu", np.concatenate([np.zeros(S.N + S.NGLOBAL), [1.0]]), z0)
        t0 = S.tangent(z0, arc)
        if t0[-1] * (nu_target - st.nu_bar) < 0:
            t0 = -t0
        br = self.continuation(
            z0,
            t0,
            "nu",
            lam_target=nu_target,
            lam_fixed=st.H,
            n=n,
            ds=ds,
            ds_max=ds_max,
            lam_scale=0.01,
            max_steps=max_steps,
        )
        return br


__all__ = [
    "DISC_CACHE",
    "BandedProblem",
    "BandedState",
    "BandedSteadyProblem",
    "Bifurcation",
    "Branch",
    "Discretisation",
    "Evaluator",
]

"""PETSc TS over :class:`~fem_band.dynamics.problem.FlowProblem`: implicit, adaptive, error-controlled.

TS object with options prefix ``fem_band_dyn_`` (its SNES/KSP/PC inherit it), so
the scheme and its controls are chosen on the command line or in PETSC_OPTIONS:
``-fem_band_dyn_ts_type bdf -fem_band_dyn_ts_bdf_order 3``, ``-fem_band_dyn_ts_type arkimex``,
``-fem_band_dyn_ts_type rosw``, ``-fem_band_dyn_ts_adapt_type none`` (fixed steps), …
Defaults set here (a user value wins): BDF of order 2, step limits
[1e-12, ``dt_max``], unlimited SNES failures (an inadmissible trial state fails
the Newton solve, TS retries the step smaller), Newton with the plain full step
(a non-finite residual is not a line-search direction) and one forced iteration,
LU by MUMPS.

Stops (``Trajectory.reason``):

* ``"t_end"``   — t reached ``t_end``;
* ``"steady"``  — the rate ‖U̇‖∞ ≤ ``steady_tol`` (U̇ = (Uₙ − Uₙ₋₁)/Δt, components
  ν, u, v and θ = ln T, i.e. ν_t, u_t, v_t and T_t/T, in units of the wall shear
  rate);
* ``"limit"``   — ν_max ≥ ν_lim (1 − 1e-8): the dense band reaches the end of the
  constitutive model's range; or, with ν_max ≥ ν_lim (1 − 1e-3), TS cannot make a
  step or the step has collapsed (the last 500 steps advanced t by less than
  1e-4 t); the reason text says which;
* ``"max_steps"``.

Any other TS failure raises :class:`~fem_band.core.errors.ConvergenceError`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fem_band.core.compat import PETSc, aij_from_scipy
from fem_band.core.errors import ConvergenceError, InputError
from fem_band.dynamics.problem import FlowProblem

#: relative distance from ν_lim at which a run stops cleanly
LIMIT_MARGIN = 1e-8
#: relative distance from ν_lim within which a failed or stalled run counts as running into the limit
COLLAPSE_MARGIN = 1e-3
#: stalled: the last STALL_STEPS accepted steps advanced t by less than STALL_FRACTION·t
STALL_STEPS = 500
STALL_FRACTION = 1e-4


@dataclass(frozen=True)
class Settings:
    """Controls of one run (each validated; the TS scheme itself comes from the options)."""

    t_end: float = 1e6
    tol: float = 1e-8  #: TS atol = rtol (on ν, u, v, θ)
    steady_tol: float = 1e-9  #: ‖U̇‖∞ below which the state is steady
    dt0: float | None = None  #: first step (None: 1e-2/H)
    dt_max: float = 1e5
    max_steps: int = 200_000
    keep_every: int = 1  #: store every k-th accepted state (and always the last)

    def __post_init__(self) -> None:
        for name in ("t_end", "tol", "steady_tol", "dt_max"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"{name.replace('_', '-')} = {v} is outside the allowed range (0, inf)")
        if self.dt0 is not None and not (math.isfinite(self.dt0) and self.dt0 > 0):
            raise InputError(f"dt0 = {self.dt0} is outside the allowed range (0, inf)")
        if int(self.max_steps) < 1:
            raise InputError(f"max_steps = {self.max_steps} is outside the allowed range max_steps >= 1")
        if int(self.keep_every) < 1:
            raise InputError(f"keep_every = {self.keep_every} is outside the allowed range keep_every >= 1")


@dataclass
class Trajectory:
    """Accepted states of one run (the first is the initial state)."""

    t: np.ndarray
    X: np.ndarray  #: (samples, dofs)
    dt: np.ndarray  #: the step that led to each sample (0 for the first)
    rate: np.ndarray  #: ‖U̇‖∞ at each sample
    mass: np.ndarray
    reason: str
    message: str
    steps: int
    rejected: int
    snes_failures: int
    scheme: str
    info: dict[str, Any] = field(default_factory=dict)


class Integrator:
    """TS time stepping of one :class:`FlowProblem`."""

    def __init__(self, problem: FlowProblem, settings: Settings | None = None, prefix: str = "fem_band_dyn_"):
        self.problem = problem
        self.settings = settings or Settings()
        self.prefix = prefix

    def _defaults(self) -> list[str]:
        """Option defaults under the prefix (a value the user set wins); returns the keys set
        here, removed again after the run so that they never look user-set to the next one."""
        s = self.settings
        opts = PETSc.Options(self.prefix)
        mine = []
        for key, val in (
            ("ts_bdf_order", 2),
            ("ts_adapt_dt_min", 1e-12),
            ("ts_adapt_dt_max", s.dt_max),
            ("snes_linesearch_type", "basic"),
            ("snes_force_iteration", "true"),
            ("snes_rtol", 1e-10),
            ("snes_atol", 1e-14),
            ("snes_stol", 1e-14),
            ("snes_max_it", 25),
        ):
            if not opts.hasName(key):
                opts.setValue(key, val)
                mine.append(key)
        return mine

    def run(self, x0: np.ndarray, monitor: Callable[[float, float], None] | None = None) -> Trajectory:
        """Evolve from x0 to a stop (see the module docstring)."""
        pb, s = self.problem, self.settings
        pb.check_state(x0)
        mine = self._defaults()
        n = pb.size
        x0 = x0.copy()
        x0[pb.wall_dofs] = pb.wall_values
        Jsp = pb.jacobian(x0, np.zeros(n), 1.0)
        J = aij_from_scipy(Jsp)
        J.setOption(PETSc.Mat.Option.NEW_NONZERO_ALLOCATION_ERR, True)  # type: ignore[arg-type]
        Fv = PETSc.Vec().createSeq(n, comm=PETSc.COMM_SELF)
        X = PETSc.Vec().createSeq(n, comm=PETSc.COMM_SELF)
        X.setArray(x0)  # type: ignore[arg-type]

        def ifunction(_ts: Any, _t: float, u: Any, udot: Any, f: Any) -> None:
            f.setArray(pb.residual(u.getArray(readonly=True).copy(), udot.getArray(readonly=True).copy()))

        def ijacobian(_ts: Any, _t: float, u: Any, udot: Any, a: float, _J: Any, P: Any) -> None:
            xu = u.getArray(readonly=True).copy()
            if not pb.admissible(xu):  # the residual there is NaN already: keep the old matrix
                return
            A = pb.jacobian(xu, udot.getArray(readonly=True).copy(), a)
            P.setValuesCSR(A.indptr.astype(PETSc.IntType), A.indices.astype(PETSc.IntType), A.data)
            P.assemble()
            if _J != P:
                _J.assemble()

        ts = PETSc.TS().create(PETSc.COMM_SELF)
        ts.setOptionsPrefix(self.prefix)
        ts.setProblemType(PETSc.TS.ProblemType.NONLINEAR)  # type: ignore[arg-type]
        ts.setType("bdf")
        ts.setIFunction(ifunction, Fv)
        ts.setIJacobian(ijacobian, J, J)
        ts.setTime(0.0)
        ts.setTimeStep(float(s.dt0) if s.dt0 is not None else 1e-2 / pb.H_value)
        ts.setMaxTime(float(s.t_end))
        ts.setMaxSteps(int(s.max_steps))
        ts.setExactFinalTime(PETSc.TS.ExactFinalTime.MATCHSTEP)  # type: ignore[arg-type]
        ts.setTolerances(rtol=float(s.tol), atol=float(s.tol))
        ts.setMaxSNESFailures(-1)
        ts.setMaxStepRejections(-1)
        ts.setErrorIfStepFails(False)
        snes = ts.getSNES()
        snes.setType("newtonls")
        ksp = snes.getKSP()
        ksp.setType("preonly")
        pc = ksp.getPC()
        pc.setType("lu")
        try:
            pc.setFactorSolverType("mumps")
        except PETSc.Error:  # pragma: no cover - PETSc without MUMPS
            pass
        ts.setFromOptions()

        nu_stop = pb.nu_lim * (1.0 - LIMIT_MARGIN)
        rec: dict[str, list[Any]] = {"t": [0.0], "X": [x0.copy()], "dt": [0.0], "rate": [np.inf]}
        rec["mass"] = [pb.mass(x0)]
        times: list[float] = []
        state: dict[str, Any] = {"prev": x0.copy(), "tprev": 0.0, "reason": "", "message": "", "count": 0}

        def poststep(_ts: Any) -> None:
            t = float(_ts.getTime())
            x = _ts.getSolution().getArray(readonly=True).copy()
            dt = t - state["tprev"]
            rate = float(np.max(np.abs(x - state["prev"]))) / dt if dt > 0 else np.inf
            state["prev"], state["tprev"] = x, t
            state["count"] += 1
            numax = float(x[pb.nu_dofs()].max())
            stop = ""
            if numax >= nu_stop:
                stop = "limit"
                state["message"] = (
                    f"nu_max reached nu_lim (1 - {LIMIT_MARGIN:g}) = {nu_stop:.10g} at t = {t:.6g}: the dense "
                    f"band crystallises; the constitutive model's range ends here"
                )
            elif rate <= s.steady_tol:
                stop = "steady"
            times.append(t)
            if len(times) > STALL_STEPS:
                t_old = times.pop(0)
                if numax >= pb.nu_lim * (1.0 - COLLAPSE_MARGIN) and t - t_old <= STALL_FRACTION * t:
                    stop = "limit"
                    state["message"] = (
                        f"the time step collapsed at t = {t:.6g} (the last {STALL_STEPS} steps advanced t by "
                        f"{t - t_old:.3g}) with nu_max = {numax:.10g} within {COLLAPSE_MARGIN:g} of nu_lim = "
                        f"{pb.nu_lim:.6g}: the dense band crystallises; the constitutive model's range ends here"
                    )
            keep = stop or state["count"] % s.keep_every == 0
            if keep:
                rec["t"].append(t)
                rec["X"].append(x)
                rec["dt"].append(dt)
                rec["rate"].append(rate)
                rec["mass"].append(pb.mass(x))
            state["last"] = (t, x, dt, rate)
            if stop:
                state["reason"] = stop
                _ts.setConvergedReason(PETSc.TS.ConvergedReason.CONVERGED_USER)
            if monitor is not None:
                monitor(t, rate)

        ts.setPostStep(poststep)
        try:
            ts.solve(X)
            reason = int(ts.getConvergedReason())  # type: ignore[call-overload]
            steps = int(ts.getStepNumber())
            rejected = int(ts.getStepRejections())
            fails = int(ts.getSNESFailures())
            scheme = str(ts.getType())
            if scheme == "bdf":
                scheme += f"{PETSc.Options(self.prefix).getInt('ts_bdf_order', 2)}"
        finally:
            opts = PETSc.Options(self.prefix)
            for key in mine:
                opts.delValue(key)
            ts.destroy()
            J.destroy()
            Fv.destroy()
            X.destroy()
        last = state.get("last")
        if last is not None and rec["t"][-1] != last[0]:
            t, x, dt, rate = last
            rec["t"].append(t)
            rec["X"].append(x)
            rec["dt"].append(dt)
            rec["rate"].append(rate)
            rec["mass"].append(pb.mass(x))
        why, msg = state["reason"], state["message"]
        if not why:
            R = PETSc.TS.ConvergedReason
            xlast = rec["X"][-1]
            numax = float(xlast[pb.nu_dofs()].max())
            if reason == R.CONVERGED_ITS:
                why, msg = "max_steps", f"stopped after max_steps = {s.max_steps} steps at t = {rec['t'][-1]:.6g}"
            elif reason > 0:
                why, msg = "t_end", f"t reached t_end = {s.t_end:g}"
            elif numax >= pb.nu_lim * (1.0 - COLLAPSE_MARGIN):
                why = "limit"
                msg = (
                    f"the time step collapsed at t = {rec['t'][-1]:.6g} with nu_max = {numax:.10g} within "
                    f"{COLLAPSE_MARGIN:g} of nu_lim = {pb.nu_lim:.6g}: the dense band crystallises; the "
                    f"constitutive model's range ends here"
                )
            else:
                raise ConvergenceError(
                    f"time stepping ({scheme}) failed at t = {rec['t'][-1]:.6g} after {steps} steps: "
                    f"TS reason {reason}, nu_max = {numax:.6g}"
                )
        elif why == "steady":
            msg = f"steady at t = {rec['t'][-1]:.6g}: |dX/dt|_inf = {rec['rate'][-1]:.3g} <= {s.steady_tol:g}"
        return Trajectory(
            t=np.array(rec["t"]),
            X=np.array(rec["X"]),
            dt=np.array(rec["dt"]),
            rate=np.array(rec["rate"]),
            mass=np.array(rec["mass"]),
            reason=why,
            message=msg,
            steps=steps,
            rejected=rejected,
            snes_failures=fails,
            scheme=scheme,
        )


__all__ = ["COLLAPSE_MARGIN", "Integrator", "LIMIT_MARGIN", "Settings", "Trajectory"]

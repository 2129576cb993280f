"""PETSc TS over :class:`~fem_band.dynamics.problem.FlowProblem`: implicit, adaptive, error-controlled.

TS object with options prefix ``fem_band_dyn_`` (its SNES/KSP/PC inherit it), so
the scheme and its controls are chosen on the command line or in PETSC_OPTIONS:
``-fem_band_dyn_ts_type bdf -fem_band_dyn_ts_bdf_order 2``, ``-fem_band_dyn_ts_type arkimex``,
``-fem_band_dyn_ts_type rosw``, ``-fem_band_dyn_ts_adapt_type none`` (fixed steps), …
Defaults set here (a user value wins): the :class:`Scheme` (BDF order, LU, step control;
``evolve`` uses :data:`EVOLVE`: BDF3, PETSc's own LU), step limits
[:data:`DT_MIN`, ``dt_max``], at most :data:`MAX_REJECTIONS` rejections of one step
(an inadmissible trial state fails the Newton solve, TS retries the step smaller;
without a bound it retries with a step shrinking to zero for ever), Newton with
the plain full step (a non-finite residual is not a line-search direction) and
one forced iteration. Option values PETSc refuses (an unknown
``ts_type``, ``ts_bdf_order 9``, a scheme that cannot take an implicit residual)
are an :class:`~fem_band.core.errors.InputError`, and so are the TS options that would
move the stop, the start or the handling of failed steps away from the settings the
report describes (:data:`OWN_OPTIONS`: ``ts_max_time``, ``ts_max_steps``, …).

Error control relative to the perturbation: TS's tolerances are ``tol·s`` with
s = min(1, D/:data:`PERTURBATION_SCALE`), D = max |X − X_uniform| of the last
accepted state (never below :data:`ROUNDING_FLOOR`/tol). The perturbation of
uniform shear, not the state, is what the linear phase measures: at tolerances
fixed relative to the O(1) state a 1e-6 perturbation is integrated to only ~1e-2
relative accuracy (the measured growth rate was 1.9 % off); scaled, each step's
local error is ≤ tol relative to the perturbation, and the steps in the linear
phase are those of an O(1e-2) perturbation. ``tol`` serves the linear phase (the growth
rate's window, until max |ν − ν̄| first exceeds analysis.LINEAR_FACTOR times its start);
after it (from the start where 10× its start's max |ν − ν̄| is beyond max(ν̄, ν_lim − ν̄):
no linear phase) the tolerance is ``tol_nonlinear`` (:meth:`Integrator.tol_nonlinear`; ``evolve``'s
scheme: 3e-7, what keeps a collapse time to 1e-4, docs/dynamics.md).

Stops (``Trajectory.reason``):

* ``"t_end"``   — t reached ``t_end``;
* ``"steady"``  — the rate ‖U̇‖∞ ≤ ``steady_tol`` (U̇ = (Uₙ − Uₙ₋₁)/Δt, components
  ν, u, v and θ = ln T, i.e. ν_t, u_t, v_t and T_t/T, in units of the wall shear
  rate), measured above rounding (Δt ≥ 100 ε ‖U‖∞ / steady_tol), and, when uniform
  shear is unstable (``linear_rate`` > 0), ‖U̇‖∞ ≤ :data:`STEADY_FRACTION` ·
  linear_rate · D: in the linear neighbourhood of unstable uniform shear the rate
  is ≈ linear_rate · D however small the perturbation, so a perturbation that has
  not yet grown is never taken for a steady state;
* ``"limit"``   — ν_max ≥ ν_lim (1 − 1e-8): the dense band reaches the end of the
  constitutive model's range; or, with ν_max ≥ ν_lim (1 − 1e-3), TS cannot make a
  step or the step has collapsed (the last 500 steps advanced t by less than
  1e-4 t); the reason text says which;
* ``"vacuum"``  — the same at the other end: ν_min ≤ 1e-8 ν_lim (the dilute band
  empties: ν → 0, where the constitutive laws end too), or a failed or collapsed
  step with ν_min ≤ 1e-3 ν_lim;
* ``"max_steps"`` — ``max_steps`` accepted steps before ``t_end``.

Any other TS failure raises :class:`~fem_band.core.errors.ConvergenceError`.

Memory is bounded (:mod:`.series`): at most :data:`ROWS` rows of scalars and
:data:`FRAMES` states are kept, evenly thinned over the run, plus the last state.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fem_band.core.compat import PETSc, aij_from_scipy, direct_lu, petsc_defaults
from fem_band.core.errors import ConvergenceError, InputError
from fem_band.dynamics.analysis import LINEAR_FACTOR
from fem_band.dynamics.problem import FlowProblem
from fem_band.dynamics.series import Thinned

#: relative distance from ν_lim at which a run stops cleanly
LIMIT_MARGIN = 1e-8
#: relative distance from ν_lim within which a failed or stalled run counts as running into the limit
COLLAPSE_MARGIN = 1e-3
#: stalled: the last STALL_STEPS accepted steps advanced t by less than STALL_FRACTION·t
STALL_STEPS = 500
STALL_FRACTION = 1e-4
#: smallest time step (TS's dt_min, and the least t_end)
DT_MIN = 1e-12
#: rejections of one step (error estimate or failed Newton) before TS gives up
MAX_REJECTIONS = 60
#: perturbation size above which TS's tolerances are ``tol`` itself (below: tol·D/scale)
PERTURBATION_SCALE = 1.0
#: ``evolve``'s linear-phase tolerance from a start of amplitude a is max(tol, TOL_PER_AMPLITUDE·a)
#: unless the user gives tol: the growth rate's error estimate has a nonlinear share first
#: order in a (~ 2·LINEAR_FACTOR·a/min(ν̄, ν_lim − ν̄) relative), so from a large start the
#: time stepper's share N·τ/window (analysis.STEP_FACTOR) stays a small fraction of it
TOL_PER_AMPLITUDE = 1e-3
#: smallest TS tolerance (rounding of O(1) states is ~1e-16)
ROUNDING_FLOOR = 1e-14
#: near unstable uniform shear, steady needs ‖U̇‖∞ ≤ STEADY_FRACTION · linear_rate · D
STEADY_FRACTION = 1e-2
#: TS options that would change when the run stops, where it starts or how a failed step
#: ends, behind the back of the stop logic and its report (a -ts_max_time 0.5 run was
#: reported as "t reached t_end = 10", complete): refused, with what to use instead
OWN_OPTIONS = {
    "ts_max_time": "--t-end",
    "ts_final_time": "--t-end",
    "ts_max_steps": "--max-steps",
    "ts_run_steps": "--max-steps",
    "ts_init_time": "nothing (a run starts at t = 0)",
    "ts_time_span": "nothing (a run starts at t = 0 and records every step)",
    "ts_exact_final_time": "nothing (the last step ends at t_end)",
    "ts_max_reject": f"nothing (at most {MAX_REJECTIONS} rejections of one step, then exit 3)",
    "ts_max_snes_failures": "nothing (failed Newton solves are retried as rejected steps)",
    "ts_error_if_step_fails": "nothing (a failed step is reported, not raised)",
}


@dataclass(frozen=True)
class Scheme:
    """The scheme defaults of one kind of run (options under the prefix; a user value wins):
    the BDF order, the LU of each Newton step (``None``: :func:`~fem_band.core.compat.direct_lu`,
    MUMPS where the build has it; else the factor package, e.g. "petsc"), and how many steps
    TSAdapt keeps a step reduced after a failed Newton solve before growing it again."""

    bdf_order: int = 2
    lu: str | None = None
    step_increase_delay: int = 0
    #: TS tolerance after the linear phase when the settings give none; None: ``tol`` in every phase
    tol_nonlinear: float | None = None

    def options(self) -> dict[str, Any]:
        """The KSP/PC/TSAdapt options of :func:`~fem_band.core.compat.petsc_defaults`."""
        out: dict[str, Any] = (
            direct_lu()
            if self.lu is None
            else {"ksp_type": "preonly", "pc_type": "lu", "pc_factor_mat_solver_type": self.lu}
        )
        if self.step_increase_delay:
            out["ts_adapt_time_step_increase_delay"] = int(self.step_increase_delay)
        return out


#: the scheme of ``evolve`` (1D), chosen by measurement on the bench's dynamics rows
#: (docs/dynamics.md "Scheme, linear solve and step control"): BDF3 (A(86°)-stable; BDF2,
#: BDF4/5, ARKIMEX 3 and ROSW measured), PETSc's own sequential LU (the problem is serial and
#: ~600 unknowns: MUMPS's fixed cost per factorisation was a quarter of a run), and after a
#: failed Newton solve (an inadmissible trial state, near ν_lim) the reduced step kept for 5
#: steps (without: fail, grow, fail, …; B ν̄ 0.5 H 20 to the limit had 256 failed solves, with
#: it 73). An :class:`Integrator` without a scheme keeps BDF2 and :func:`direct_lu` (the 2D runs).
EVOLVE = Scheme(bdf_order=3, lu="petsc", step_increase_delay=5, tol_nonlinear=3e-7)

#: rows of scalars and states kept in memory (evenly thinned)
ROWS = 8192
FRAMES = 512


@dataclass(frozen=True)
class Settings:
    """Controls of one run (each validated; the TS scheme itself comes from the options)."""

    t_end: float = 1e6
    #: the time of the initial state (a run continued from a state file it wrote: evolve2d's
    #: ``state:PATH``); the run goes from there to ``t_end``
    t_start: float = 0.0
    tol: float = 1e-8  #: TS atol = rtol (on ν, u, v, θ), relative to the perturbation below 1e-2
    #: ``evolve`` may raise ``tol`` to :data:`TOL_PER_AMPLITUDE` × the start's amplitude (a
    #: ``tol`` given by the user is used as given: False)
    tol_from_amplitude: bool = True
    #: the same after the linear phase (the perturbation grown LINEAR_FACTOR times); None: the
    #: scheme's, else ``tol``
    tol_nonlinear: float | None = None
    #: stop ("limit") when ν_max ≥ ν_lim (1 − limit_margin)
    limit_margin: float = LIMIT_MARGIN
    steady_tol: float = 1e-9  #: ‖U̇‖∞ below which the state is steady
    dt0: float | None = None  #: first step (None: 1e-2/H)
    dt_max: float = 1e5
    max_steps: int = 200_000
    rows: int = ROWS  #: scalar rows kept in memory
    frames: int = FRAMES  #: states kept in memory

    def __post_init__(self) -> None:
        for name in ("t_end", "tol", "steady_tol", "dt_max"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"{name.replace('_', '-')} = {v} is outside the allowed range (0, inf)")
        if not self.t_end >= DT_MIN:
            raise InputError(f"t-end = {self.t_end} is outside the allowed range [{DT_MIN:g}, inf) (the least step)")
        if not (math.isfinite(self.t_start) and self.t_start >= 0):
            raise InputError(f"t-start = {self.t_start} is outside the allowed range [0, inf)")
        if not self.t_end - self.t_start >= DT_MIN:
            raise InputError(
                f"t-end = {self.t_end} is outside the allowed range [t-start + {DT_MIN:g}, inf) "
                f"(the run starts at t = {self.t_start:g})"
            )
        if not ROUNDING_FLOOR <= self.tol < 1:  # below: TS's weighted error norm overflows (1e-300)
            raise InputError(f"tol = {self.tol} is outside the allowed range [{ROUNDING_FLOOR:g}, 1)")
        if self.tol_nonlinear is not None and not ROUNDING_FLOOR <= self.tol_nonlinear < 1:
            raise InputError(
                f"tol-nonlinear = {self.tol_nonlinear} is outside the allowed range [{ROUNDING_FLOOR:g}, 1)"
            )
        if not (math.isfinite(self.limit_margin) and 0 < self.limit_margin <= COLLAPSE_MARGIN):
            raise InputError(
                f"limit-margin = {self.limit_margin} is outside the allowed range (0, {COLLAPSE_MARGIN:g}]"
            )
        if self.dt0 is not None and not (math.isfinite(self.dt0) and self.dt0 >= DT_MIN):
            raise InputError(f"dt0 = {self.dt0} is outside the allowed range [{DT_MIN:g}, inf)")
        if int(self.max_steps) < 1:
            raise InputError(f"max_steps = {self.max_steps} is outside the allowed range max_steps >= 1")
        for name in ("rows", "frames"):
            if int(getattr(self, name)) < 2:
                raise InputError(f"{name} = {getattr(self, name)} is outside the allowed range {name} >= 2")


@dataclass(frozen=True)
class Trajectory:
    """What one run kept: evenly thinned rows (t, dt, rate, mass, extras) and states, and the last state."""

    rows: np.ndarray  #: (kept rows, 4 + extras): t, dt, ‖U̇‖∞, ∫ν, then the observer's values
    frames_t: np.ndarray  #: times of the kept states
    X: np.ndarray  #: (kept states, dofs), the first is the initial state, the last the final one
    x_end: np.ndarray  #: the final state
    t_end: float  #: the final time
    reason: str
    message: str
    steps: int
    rejected: int
    snes_failures: int
    scheme: str
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def t(self) -> np.ndarray:
        return self.rows[:, 0]

    @property
    def dt(self) -> np.ndarray:
        return self.rows[:, 1]

    @property
    def rate(self) -> np.ndarray:
        return self.rows[:, 2]

    @property
    def mass(self) -> np.ndarray:
        return self.rows[:, 3]

    @property
    def extra(self) -> np.ndarray:
        return self.rows[:, 4:]


#: called at every accepted state (t, state) → scalars stored in that row
Observer = Callable[[float, np.ndarray], Sequence[float]]


class Integrator:
    """TS time stepping of one :class:`FlowProblem`. ``linear_rate``: the leading growth rate
    of uniform shear (the steady test's guard, see the module docstring); None: no guard."""

    def __init__(
        self,
        problem: FlowProblem,
        settings: Settings | None = None,
        prefix: str = "fem_band_dyn_",
        linear_rate: float | None = None,
        scheme: Scheme | None = None,
    ):
        self.problem = problem
        self.scheme = scheme or Scheme()
        self.settings = settings or Settings()
        self.prefix = prefix
        self.linear_rate = linear_rate

    def defaults(self) -> dict[str, str | int | float]:
        """The code's option defaults under the prefix, for
        :func:`~fem_band.core.compat.petsc_defaults` (a value the user set wins; they are
        removed again after the run, so that they never look user-set to the next one)."""
        return {
            "ts_bdf_order": self.scheme.bdf_order,
            "ts_adapt_dt_min": DT_MIN,
            "ts_adapt_dt_max": self.settings.dt_max,
            "snes_linesearch_type": "basic",
            "snes_force_iteration": "true",
            "snes_rtol": 1e-10,
            "snes_atol": 1e-14,
            "snes_stol": 1e-14,
            "snes_max_it": 25,
        }

    def _refuse_own_options(self) -> None:
        """InputError for a TS option of :data:`OWN_OPTIONS` under the prefix."""
        opts = PETSc.Options(self.prefix)
        for key, instead in OWN_OPTIONS.items():
            if opts.hasName(key):
                raise InputError(
                    f"petsc = -{self.prefix}{key} is not allowed: the stop, the start and the step failures "
                    f"are the command's own (use {instead})"
                )

    def tol_nonlinear(self) -> float:
        """The TS tolerance after the linear phase: the settings' ``tol_nonlinear``, else the
        scheme's, else ``tol``."""
        s, own = self.settings, self.scheme.tol_nonlinear
        if s.tol_nonlinear is not None:
            return float(s.tol_nonlinear)
        return float(s.tol) if own is None else float(own)

    def scale(self, D: float, tol: float | None = None) -> float:
        """The factor s of TS's tolerances tol·s at perturbation size D (module docstring)."""
        tol = self.settings.tol if tol is None else tol
        return float(min(1.0, max(D / PERTURBATION_SCALE, ROUNDING_FLOOR / tol)))

    def run(
        self,
        x0: np.ndarray,
        monitor: Callable[[float, float], None] | None = None,
        observe: Observer | None = None,
        on_step: Callable[[float, np.ndarray, float], None] | None = None,
    ) -> Trajectory:
        """Evolve from x0 (at ``settings.t_start``) to a stop (see the module docstring);
        ``on_step(t, x, dt)`` is called at every accepted step (a checkpoint writer)."""
        pb, s = self.problem, self.settings
        pb.check_state(x0)
        self._refuse_own_options()
        n = pb.size
        x0 = x0.copy()
        x0[pb.wall_dofs] = pb.wall_values
        xu = pb.uniform_vector()
        nu_dofs = pb.nu_dofs()
        held = ExitStack()  # the code's option defaults, for the whole run
        held.enter_context(petsc_defaults(self.prefix, self.defaults()))
        Jsp = pb.jacobian(x0, np.zeros(n), 1.0)
        J = aij_from_scipy(Jsp)
        J.setOption(PETSc.Mat.Option.NEW_NONZERO_ALLOCATION_ERR, True)  # type: ignore[arg-type]
        Fv = PETSc.Vec().createSeq(n, comm=PETSc.COMM_SELF)
        X = PETSc.Vec().createSeq(n, comm=PETSc.COMM_SELF)
        X.setArray(x0)  # type: ignore[arg-type]

        def ifunction(_ts: Any, _t: float, u: Any, udot: Any, f: Any) -> None:
            f.setArray(pb.residual(u.getArray(readonly=True).copy(), udot.getArray(readonly=True).copy()))

        # a problem that gives its Jacobian's values in its fixed CSR pattern (FlowProblem) is
        # passed to PETSc without a scipy matrix per call; others (the 2D problem) as a matrix
        fixed = getattr(pb, "pattern", None)
        indptr, indices = (a.astype(PETSc.IntType) for a in (fixed or (Jsp.indptr, Jsp.indices)))

        def ijacobian(_ts: Any, _t: float, u: Any, udot: Any, a: float, _J: Any, P: Any) -> None:
            xu_ = u.getArray(readonly=True).copy()
            if not pb.admissible(xu_):  # the residual there is NaN already: keep the old matrix
                return
            xd = udot.getArray(readonly=True).copy()
            if fixed is not None:
                P.setValuesCSR(indptr, indices, pb.jacobian_values(xu_, xd, a))
            else:
                A = pb.jacobian(xu_, xd, a)
                P.setValuesCSR(A.indptr.astype(PETSc.IntType), A.indices.astype(PETSc.IntType), A.data)
            P.assemble()
            if _J != P:
                _J.assemble()

        rows = Thinned(s.rows)
        frames = Thinned(s.frames)
        mass0 = pb.mass(x0)
        drift = [0.0]  # max |∫ν − ∫ν₀| over every accepted step (not only the kept rows)

        def record(t: float, x: np.ndarray, dt: float, rate: float) -> None:
            extra = tuple(observe(t, x)) if observe is not None else ()
            m = pb.mass(x)
            drift[0] = max(drift[0], abs(m - mass0))
            rows.offer((t, dt, rate, m, *extra))
            frames.offer((t, x))

        ts = PETSc.TS().create(PETSc.COMM_SELF)
        try:
            D0 = float(np.max(np.abs(x0 - xu)))
            tol0 = float(s.tol) * self.scale(D0)
            try:
                configure_ts(
                    ts, self.prefix, s, pb.H_value, tol0, (ifunction, Fv), (ijacobian, J), self.scheme.options()
                )
                ts.setSolution(X)
                ts.setUp()
            except PETSc.Error as exc:
                raise InputError(
                    f"petsc = the TS options under -{self.prefix} are not usable here "
                    f"(PETSc error {getattr(exc, 'ierr', '?')}; the scheme must be implicit: bdf, rosw, arkimex, "
                    f"beuler, cn, theta, alpha, ...; ts_bdf_order in 1..6)"
                ) from None
            user_tol = PETSc.Options(self.prefix).hasName("ts_rtol") or PETSc.Options(self.prefix).hasName("ts_atol")
            if user_tol and not any(float(v) > 0 for v in ts.getTolerances() if np.isscalar(v)):
                # PETSc skips the components whose tolerance is 0: no error control at all
                raise InputError(
                    f"petsc = -{self.prefix}ts_rtol and -{self.prefix}ts_atol are both 0: the step would have no "
                    f"error control (one of them must be > 0; or use --tol)"
                )
            record(float(s.t_start), x0, 0.0, math.inf)
            result = self._solve(ts, X, x0, xu, nu_dofs, record, monitor, user_tol, on_step)
        finally:
            held.close()
            ts.destroy()
            J.destroy()
            Fv.destroy()
            X.destroy()
        last, why, msg, steps, rejected, fails, scheme = result
        t_last, x_last, dt_last, rate_last = last
        kept_rows = rows.items()
        if kept_rows[-1][0] != t_last:  # the last state is always in the record
            extra = tuple(observe(t_last, x_last)) if observe is not None else ()
            kept_rows.append((t_last, dt_last, rate_last, pb.mass(x_last), *extra))
        kept_frames = frames.items()
        if kept_frames[-1][0] != t_last:
            kept_frames.append((t_last, x_last))
        return Trajectory(
            rows=np.array(kept_rows, dtype=float),
            frames_t=np.array([f[0] for f in kept_frames]),
            X=np.array([f[1] for f in kept_frames]),
            x_end=x_last,
            t_end=t_last,
            reason=why,
            message=msg,
            steps=steps,
            rejected=rejected,
            snes_failures=fails,
            scheme=scheme,
            info={
                "rows_offered": rows.offered,
                "rows_stride": rows.stride,
                "frames_stride": frames.stride,
                "mass_error": drift[0] / abs(mass0),
            },
        )

    def _solve(
        self,
        ts: Any,
        X: Any,
        x0: np.ndarray,
        xu: np.ndarray,
        nu_dofs: np.ndarray,
        record: Callable[[float, np.ndarray, float, float], None],
        monitor: Callable[[float, float], None] | None,
        user_tol: bool,
        on_step: Callable[[float, np.ndarray, float], None] | None = None,
    ) -> tuple[tuple[float, np.ndarray, float, float], str, str, int, int, int, str]:
        pb, s = self.problem, self.settings
        nu_stop = pb.nu_lim * (1.0 - s.limit_margin)
        nu_vac = pb.nu_lim * LIMIT_MARGIN
        # the linear phase (analysis.LinearWindow's) ends when max |ν − ν̄| first exceeds
        # LINEAR_FACTOR times its start; after it the tolerance is tol_late
        tol_late = self.tol_nonlinear()
        size0 = float(np.max(np.abs(x0[nu_dofs] - pb.nu_bar))) if tol_late != s.tol else 0.0
        eps = float(np.finfo(float).eps)
        times: list[float] = []
        t0 = float(s.t_start)
        state: dict[str, Any] = {"prev": x0.copy(), "tprev": t0, "reason": "", "message": "", "count": 0}
        # a start that cannot grow LINEAR_FACTOR times inside (0, ν_lim) (a large amplitude, a
        # file's state) has no linear phase to end: tol_late from the first step's control on
        reach = max(pb.nu_bar, pb.nu_lim - pb.nu_bar)
        state["tol"] = float(s.tol) if LINEAR_FACTOR * size0 < reach else tol_late
        state["last"] = (t0, x0.copy(), 0.0, math.inf)

        def poststep(_ts: Any) -> None:
            t = float(_ts.getTime())
            x = _ts.getSolution().getArray(readonly=True).copy()
            dt = t - state["tprev"]
            change = float(np.max(np.abs(x - state["prev"])))
            rate = change / dt if dt > 0 else math.inf
            state["prev"], state["tprev"] = x, t
            state["count"] += 1
            nu = x[nu_dofs]
            numax, numin = float(nu.max()), float(nu.min())
            D = float(np.max(np.abs(x - xu)))
            stop = ""
            resolvable = dt > 0 and 100.0 * eps * float(np.max(np.abs(x))) <= s.steady_tol * dt
            grown = self.linear_rate is None or self.linear_rate <= 0 or rate <= STEADY_FRACTION * self.linear_rate * D
            if numax >= nu_stop:
                stop = "limit"
                state["message"] = (
                    f"nu_max reached nu_lim (1 - {s.limit_margin:g}) = {nu_stop:.10g} at t = {t:.6g}: the dense "
                    f"band crystallises; the constitutive model's range ends here"
                )
            elif numin <= nu_vac:
                stop = "vacuum"
                state["message"] = (
                    f"nu_min fell to {numin:.3g} <= {LIMIT_MARGIN:g} nu_lim at t = {t:.6g}: the dilute band "
                    f"empties (vacuum, nu -> 0); the constitutive model's range ends here"
                )
            elif rate <= s.steady_tol and resolvable and grown:
                stop = "steady"
            elif s.t_end - t <= max(DT_MIN, 1e-12 * s.t_end):
                stop = "t_end"
                state["message"] = f"t reached t_end = {s.t_end:g}"
            times.append(t)
            if len(times) > STALL_STEPS:
                t_old = times.pop(0)
                if t - t_old <= STALL_FRACTION * t and not stop:
                    edge = _edge(pb, numax, numin)
                    if edge:
                        stop = edge
                        state["message"] = (
                            f"the time step collapsed at t = {t:.6g} (the last {STALL_STEPS} steps advanced t by "
                            f"{t - t_old:.3g}) {_edge_text(pb, edge, numax, numin)}"
                        )
            record(t, x, dt, rate)
            state["last"] = (t, x, dt, rate)
            if on_step is not None:
                on_step(t, x, dt)
            if stop:
                state["reason"] = stop
                _ts.setConvergedReason(PETSc.TS.ConvergedReason.CONVERGED_USER)
            elif not user_tol:
                if state["tol"] != tol_late and max(numax - pb.nu_bar, pb.nu_bar - numin) > LINEAR_FACTOR * size0:
                    state["tol"] = tol_late
                tol = state["tol"] * self.scale(D, state["tol"])
                _ts.setTolerances(rtol=tol, atol=tol)
            if monitor is not None:
                monitor(t, rate)

        ts.setPostStep(poststep)
        solve_ts(ts, X, self.prefix)
        reason = int(ts.getConvergedReason())  # type: ignore[call-overload]
        steps = int(ts.getStepNumber())
        rejected = int(ts.getStepRejections())
        fails = int(ts.getSNESFailures())
        scheme = str(ts.getType())
        if scheme == "bdf":
            scheme += f"{PETSc.Options(self.prefix).getInt('ts_bdf_order', self.scheme.bdf_order)}"
        last = state["last"]
        t_last, x_last = last[0], last[1]
        why, msg = state["reason"], state["message"]
        if not why:
            R = PETSc.TS.ConvergedReason
            nu = x_last[nu_dofs]
            numax, numin = float(nu.max()), float(nu.min())
            edge = _edge(pb, numax, numin)
            if reason == R.CONVERGED_ITS:
                why = "max_steps"
                msg = f"stopped at max-steps = {s.max_steps} at t = {t_last:.6g}, before t-end = {s.t_end:g}"
            elif reason > 0:
                why, msg = "t_end", f"t reached t_end = {s.t_end:g}"
            elif edge:
                why = edge
                msg = f"TS cannot make a step at t = {t_last:.6g} {_edge_text(pb, edge, numax, numin)}"
            else:
                what = {
                    int(R.DIVERGED_STEP_REJECTED): f"one step rejected {MAX_REJECTIONS} times",
                    int(R.DIVERGED_NONLINEAR_SOLVE): "too many failed Newton solves",
                }.get(reason, f"TS reason {reason}")
                raise ConvergenceError(
                    f"time stepping ({scheme}) cannot go on at t = {t_last:.6g} after {steps} steps: {what} "
                    f"(step {float(ts.getTimeStep()):.3g}), nu in [{numin:.6g}, {numax:.6g}]"
                )
        elif why == "steady":
            msg = f"steady at t = {t_last:.6g}: |dX/dt|_inf = {last[3]:.3g} <= {s.steady_tol:g}"
        return last, why, msg, steps, rejected, fails, scheme


#: PETSc's error code for a factorisation its build cannot make (PETSC_ERR_MISSING_FACTOR)
MISSING_FACTOR = 92


def solve_ts(ts: Any, X: Any, prefix: str) -> None:
    """``ts.solve(X)``, a factor package the build lacks (the user's
    ``-pc_factor_mat_solver_type`` under ``prefix``; PETSc finds out at the first
    factorisation, inside the first step) an :class:`~fem_band.core.errors.InputError`
    naming the option, every other PETSc error as it is."""
    try:
        ts.solve(X)
    except PETSc.Error as exc:
        if getattr(exc, "ierr", None) != MISSING_FACTOR:
            raise
        pkg = PETSc.Options(prefix).getString("pc_factor_mat_solver_type", "?")
        raise InputError(
            f"petsc = -{prefix}pc_factor_mat_solver_type = {pkg} is not a factor package of this PETSc build "
            f"for this LU (PETSc error {MISSING_FACTOR}; e.g. mumps where built, petsc on one rank)"
        ) from None


def configure_ts(
    ts: Any,
    prefix: str,
    s: Settings,
    H: float,
    tol0: float,
    ifunction: tuple[Callable[..., None], Any],
    ijacobian: tuple[Callable[..., None], Any],
    linear: dict[str, Any] | None = None,
) -> None:
    """The TS set-up of every run, 1D (:class:`Integrator`) and 2D
    (fem_band.dynamics2d.parallel): under ``prefix``, implicit BDF of the residual
    ``ifunction = (callback, vector)`` and its Jacobian ``ijacobian = (callback,
    matrix)``, first step ``s.dt0`` (else 1e-2/H), stop at ``s.t_end`` or
    ``s.max_steps``, tolerances ``tol0``, failed Newton solves and rejected steps
    retried by the step (the command decides what a failure is), Newton with the
    linear-solve (and TSAdapt) defaults ``linear`` (default :func:`direct_lu`: MUMPS LU,
    PETSc's own where no MUMPS; :meth:`Scheme.options`); then the user's options
    (``setFromOptions``), which win."""
    ts.setOptionsPrefix(prefix)
    ts.setProblemType(PETSc.TS.ProblemType.NONLINEAR)
    ts.setType("bdf")
    ts.setIFunction(ifunction[0], ifunction[1])
    ts.setIJacobian(ijacobian[0], ijacobian[1], ijacobian[1])
    ts.setTime(float(s.t_start))
    ts.setTimeStep(min(float(s.dt0) if s.dt0 is not None else 1e-2 / H, float(s.t_end) - float(s.t_start)))
    ts.setMaxTime(float(s.t_end))
    ts.setMaxSteps(int(s.max_steps))
    ts.setExactFinalTime(PETSc.TS.ExactFinalTime.MATCHSTEP)
    ts.setTolerances(rtol=tol0, atol=tol0)
    ts.setMaxSNESFailures(-1)
    ts.setMaxStepRejections(MAX_REJECTIONS)
    ts.setErrorIfStepFails(False)
    ts.getSNES().setType("newtonls")
    with petsc_defaults(prefix, direct_lu() if linear is None else linear):
        ts.setFromOptions()


def _edge(pb: FlowProblem, numax: float, numin: float) -> str:
    """ "limit" or "vacuum" if the state is within COLLAPSE_MARGIN of an end of ν's range, else ""."""
    if numax >= pb.nu_lim * (1.0 - COLLAPSE_MARGIN):
        return "limit"
    if numin <= pb.nu_lim * COLLAPSE_MARGIN:
        return "vacuum"
    return ""


def _edge_text(pb: FlowProblem, edge: str, numax: float, numin: float) -> str:
    if edge == "limit":
        return (
            f"with nu_max = {numax:.10g} within {COLLAPSE_MARGIN:g} of nu_lim = {pb.nu_lim:.6g}: the dense band "
            f"crystallises; the constitutive model's range ends here"
        )
    return (
        f"with nu_min = {numin:.3g} within {COLLAPSE_MARGIN:g} nu_lim of 0: the dilute band empties (vacuum, "
        f"nu -> 0); the constitutive model's range ends here"
    )


__all__ = [
    "COLLAPSE_MARGIN",
    "DT_MIN",
    "EVOLVE",
    "FRAMES",
    "Integrator",
    "LIMIT_MARGIN",
    "MAX_REJECTIONS",
    "MISSING_FACTOR",
    "ROWS",
    "Scheme",
    "Settings",
    "Trajectory",
    "solve_ts",
]

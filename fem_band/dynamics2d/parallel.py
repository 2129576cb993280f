"""PETSc TS of the 2D flow on a distributed mesh (``mpirun -n N``).

The serial path is the 1D :class:`fem_band.dynamics.integrator.Integrator` itself
(scipy matrices on COMM_SELF). Under MPI the same forms are assembled into
distributed PETSc objects (``dolfinx.fem.petsc.create_matrix``/``assemble_matrix``,
ghosted vectors) and stepped by one TS on the world communicator, with the same
option defaults (the 1D integrator's, under ``fem_band_dyn2d_``; its tolerances relative
to the perturbation of uniform shear and its bound on rejections), the same wall
rows (identity rows by ``MatZeroRows``, the residual U_i − g_i) and the same
admissibility rule (agreed by all ranks: a trial state inadmissible anywhere is
a NaN residual everywhere). Stops: t_end, steady (‖U̇‖∞ ≤ steady_tol over all
ranks), limit (ν_max ≥ ν_lim (1 − 1e-8)), max_steps; other TS failures raise
ConvergenceError. (The 1D stall rule near the limit is not repeated here.)

Initial data and every diagnostic are computed on a serial twin of the problem
(each rank builds it; identical by construction): states move between the twin
and the distributed problem by the (field, x, y) of each dof, so the result of a
run is the serial Trajectory whatever the number of ranks.
"""

from __future__ import annotations

from contextlib import ExitStack
from typing import Any

import numpy as np

from fem_band.core.compat import MPI, PETSc, dolfinx, petsc_defaults
from fem_band.core.errors import ConvergenceError
from fem_band.dynamics.integrator import (
    LIMIT_MARGIN,
    STEADY_FRACTION,
    Integrator,
    Settings,
    Trajectory,
    configure_ts,
    solve_ts,
)
from fem_band.dynamics2d.problem import FlowProblem2D

fem = dolfinx.fem


def dof_keys(pb: FlowProblem2D) -> dict[tuple[int, float, float], int]:
    """(field, x, y) rounded → local dof of ``pb`` (owned and ghost)."""
    keys: dict[tuple[int, float, float], int] = {}
    for i in range(4):
        xs, ys = pb.xy[i]
        for a, b, d in zip(xs, ys, pb.sub[i][1]):
            keys[(i, round(float(a), 8) % round(pb.Lx, 8), round(float(b), 8))] = int(d)
    return keys


class DistributedRun:
    """One TS run of the distributed problem ``pb`` from the twin's state."""

    def __init__(self, pb: FlowProblem2D, twin: FlowProblem2D, settings: Settings, prefix: str):
        self.pb, self.twin, self.settings, self.prefix = pb, twin, settings, prefix
        imap = pb.V.dofmap.index_map
        self.owned = imap.size_local * pb.V.dofmap.index_map_bs
        tk = dof_keys(twin)
        self.to_twin = np.full(pb.size, -1, dtype=np.int64)  #: local dof → twin dof
        for k, d in dof_keys(pb).items():
            self.to_twin[d] = tk[k]
        if np.any(self.to_twin < 0):  # pragma: no cover - structural
            raise RuntimeError("a distributed dof has no serial twin")
        w = pb.wall_dofs[pb.wall_dofs < self.owned]
        self.wall_local = w
        self.wall_values = pb.wall_values[pb.wall_dofs < self.owned]
        self.wall_global = imap.local_to_global(w.astype(np.int32)).astype(PETSc.IntType)
        self.comm = pb.mesh.comm

    def _set(self, u: Any, udot: Any | None) -> bool:
        pb = self.pb
        pb.U.x.array[: self.owned] = u.getArray(readonly=True)
        pb.U.x.scatter_forward()
        if udot is not None:
            pb.Udot.x.array[: self.owned] = udot.getArray(readonly=True)
            pb.Udot.x.scatter_forward()
        ok = pb.admissible(pb.U.x.array) and (udot is None or bool(np.all(np.isfinite(pb.Udot.x.array))))
        return bool(self.comm.allreduce(ok, op=MPI.LAND))

    def _steady_ok(self, rate: float, dt: float, x: np.ndarray, xu: np.ndarray, linear_rate: float | None) -> bool:
        """The serial integrator's guards on a steady stop: the rate measured above rounding, and near an
        unstable base (``linear_rate`` > 0) the rate small against linear_rate times the perturbation."""
        comm, s = self.comm, self.settings
        xmax = comm.allreduce(float(np.max(np.abs(x))) if x.size else 0.0, op=MPI.MAX)
        D = comm.allreduce(float(np.max(np.abs(x - xu))) if x.size else 0.0, op=MPI.MAX)
        resolvable = dt > 0 and 100.0 * float(np.finfo(float).eps) * xmax <= s.steady_tol * dt
        grown = linear_rate is None or linear_rate <= 0 or rate <= STEADY_FRACTION * linear_rate * D
        return bool(resolvable and grown)

    def run(
        self, x0_twin: np.ndarray, base_twin: np.ndarray | None = None, linear_rate: float | None = None
    ) -> Trajectory:
        """Evolve from x0; ``base_twin``/``linear_rate`` as for the serial run (:func:`.api.evolve2d`):
        the perturbation is measured from the base, and steady needs it to have grown."""
        pb, s, comm = self.pb, self.settings, self.comm
        integ = Integrator(self.twin, s, prefix=self.prefix)  # type: ignore[arg-type]
        held = ExitStack()  # the code's option defaults, for the whole run
        held.enter_context(petsc_defaults(self.prefix, integ.defaults()))
        X = pb.U.x.petsc_vec.duplicate()
        X.setArray(x0_twin[self.to_twin[: self.owned]])  # type: ignore[arg-type]
        Fv = X.duplicate()
        J = dolfinx.fem.petsc.create_matrix(pb._J)
        owned = self.owned

        def ifunction(_ts: Any, _t: float, u: Any, udot: Any, f: Any) -> None:
            if not self._set(u, udot):
                f.set(np.nan)
                return
            b = fem.assemble_vector(pb._F)
            b.scatter_reverse(dolfinx.la.InsertMode.add)
            arr = b.array[:owned].copy()
            arr[self.wall_local] = pb.U.x.array[self.wall_local] - self.wall_values
            f.setArray(arr)

        def ijacobian(_ts: Any, _t: float, u: Any, udot: Any, a: float, _J: Any, P: Any) -> None:
            if not self._set(u, udot):
                return
            pb.shift.value = float(a)  # type: ignore[assignment]
            P.zeroEntries()
            dolfinx.fem.petsc.assemble_matrix(P, pb._J)
            P.assemble()
            P.zeroRows(self.wall_global, diag=1.0)
            if _J != P:
                _J.assemble()

        ts = PETSc.TS().create(comm)
        # TS tolerances relative to the perturbation of uniform shear, as the serial integrator's
        xu = (pb.uniform_vector() if base_twin is None else base_twin[self.to_twin])[:owned]
        D0 = comm.allreduce(float(np.max(np.abs(X.getArray() - xu))) if owned else 0.0, op=MPI.MAX)
        tol0 = float(s.tol) * integ.scale(D0)
        configure_ts(ts, self.prefix, s, pb.H_value, tol0, (ifunction, Fv), (ijacobian, J))
        user_tol = PETSc.Options(self.prefix).hasName("ts_rtol") or PETSc.Options(self.prefix).hasName("ts_atol")
        nu_own = pb.nu_dofs()[pb.nu_dofs() < owned]
        nu_stop = pb.nu_lim * (1.0 - LIMIT_MARGIN)
        rec: dict[str, list[Any]] = {"t": [float(s.t_start)], "X": [X.getArray().copy()], "dt": [0.0], "rate": [np.inf]}
        t0 = float(s.t_start)
        st: dict[str, Any] = {"prev": X.getArray().copy(), "tprev": t0, "reason": "", "message": "", "n": 0}

        def poststep(_ts: Any) -> None:
            t = float(_ts.getTime())
            x = _ts.getSolution().getArray(readonly=True).copy()
            dt = t - st["tprev"]
            loc = float(np.max(np.abs(x - st["prev"]))) if x.size else 0.0
            rate = comm.allreduce(loc, op=MPI.MAX) / dt if dt > 0 else np.inf
            numax = comm.allreduce(float(x[nu_own].max()) if nu_own.size else -np.inf, op=MPI.MAX)
            st["prev"], st["tprev"] = x, t
            st["n"] += 1
            stop = ""
            if numax >= nu_stop:
                stop = "limit"
                st["message"] = f"nu_max reached nu_lim (1 - {LIMIT_MARGIN:g}) at t = {t:.6g}"
            elif rate <= s.steady_tol and self._steady_ok(rate, dt, x, xu, linear_rate):
                stop = "steady"
                st["message"] = f"steady at t = {t:.6g}: |dX/dt|_inf = {rate:.3g} <= {s.steady_tol:g}"
            if True:  # every accepted state (thinned to settings.frames at the end)
                rec["t"].append(t)
                rec["X"].append(x)
                rec["dt"].append(dt)
                rec["rate"].append(rate)
            if stop:
                st["reason"] = stop
                _ts.setConvergedReason(PETSc.TS.ConvergedReason.CONVERGED_USER)
            elif not user_tol:
                D = comm.allreduce(float(np.max(np.abs(x - xu))) if x.size else 0.0, op=MPI.MAX)
                tol = float(s.tol) * integ.scale(D)
                _ts.setTolerances(rtol=tol, atol=tol)

        ts.setPostStep(poststep)
        try:
            solve_ts(ts, X, self.prefix)
            reason = int(ts.getConvergedReason())  # type: ignore[call-overload]
            steps, rejected, fails = int(ts.getStepNumber()), int(ts.getStepRejections()), int(ts.getSNESFailures())
            scheme = str(ts.getType())
            if scheme == "bdf":
                scheme += f"{PETSc.Options(self.prefix).getInt('ts_bdf_order', 2)}"
            last = (float(ts.getTime()), X.getArray().copy())
        finally:
            held.close()
            ts.destroy()
            J.destroy()
            Fv.destroy()
            X.destroy()
        if rec["t"][-1] != last[0]:
            rec["t"].append(last[0])
            rec["X"].append(last[1])
            rec["dt"].append(last[0] - rec["t"][-2])
            rec["rate"].append(np.nan)
        why, msg = st["reason"], st["message"]
        if not why:
            R = PETSc.TS.ConvergedReason
            if reason == R.CONVERGED_ITS:
                why, msg = "max_steps", f"stopped after max_steps = {s.max_steps} steps at t = {rec['t'][-1]:.6g}"
            elif reason > 0:
                why, msg = "t_end", f"t reached t_end = {s.t_end:g}"
            else:
                raise ConvergenceError(f"time stepping ({scheme}) failed at t = {rec['t'][-1]:.6g}: TS reason {reason}")
        # the trajectory in the twin's numbering, on every rank
        parts = comm.allgather((self.to_twin[:owned], np.array(rec["X"])))
        Xs = np.zeros((len(rec["t"]), self.twin.size))
        for idx, vals in parts:
            Xs[:, idx] = vals
        mass = np.array([self.twin.mass(x) for x in Xs])
        t_arr = np.array(rec["t"])
        keep = np.unique(np.linspace(0, t_arr.size - 1, min(int(s.frames), t_arr.size)).astype(int))
        return Trajectory(
            rows=np.column_stack([t_arr, np.array(rec["dt"]), np.array(rec["rate"]), mass]),
            frames_t=t_arr[keep],
            X=Xs[keep],
            x_end=Xs[-1].copy(),
            t_end=float(t_arr[-1]),
            reason=why,
            message=msg,
            steps=steps,
            rejected=rejected,
            snes_failures=fails,
            scheme=scheme,
            info={
                "ranks": comm.size,
                "local_cells": pb.mesh.topology.index_map(2).size_local,
                "mass_error": float(np.max(np.abs(mass - mass[0])) / abs(mass[0])),
            },
        )


__all__ = ["DistributedRun", "dof_keys"]

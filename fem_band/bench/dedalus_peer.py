"""The benchmark's peer: the uniform-shear stability EVP in Dedalus 3.

Runs as a *script* in Dedalus's own virtual environment and process (Debian
Open MPI there, MPICH in dolfinx's wheel: never one process); it imports
nothing from fem_band. Input: one JSON object on stdin,

    {"cases": [{"label": ..., "coef": {...}, "N": [..], "nev": 6, "target": 0.1,
                "sparse_extra": 8, "repeats": 3, "sweep": [{...}, ...]}, ...]}

with the coefficients of the linearised equations (docs/physics.md §5, the same numbers
every route of fem_band uses: ``fem_band.physics.transport.uniform_coefficients``, whose
field names are the keys of ``coef``; the peer does only the discretisation). Output: one
JSON object on stdout with, per case and N, the eigenvalues and the timings
of the dense and the sparse solve.

Equations (∂/∂x = 0, X ∝ e^{ωt}), first-order (tau) formulation, Chebyshev
basis on y ∈ [−1/2, 1/2]:

    mass     ω ν'            = −ν0 v'_y
    x-mom    ν0 (ω u' + v')  = (μ0 u'_y + μ_ν ν' + μ_T T')_y
    y-mom    ν0 ω v'         = −(p_ν ν' + p_T T')_y + (ζ0 + μ0) v'_yy
    energy   ν0 ω T'         = κ0 T'_yy + (μ_ν − D_ν) ν' + (μ_T − D_T) T' + 2 μ0 u'_y − p0 v'_y
    BCs      u' = v' = 0, T'_y = 0 at y = ±1/2

The mass mode (ω = 0, ν' = const) is an exact eigenpair of this system; it is
removed by *filtering*: an eigenpair whose density eigenfunction has mean
|⟨ν'⟩| > 0.5 max|ν'| (every n ≥ 1 mode has ⟨ν'⟩ = 0) and |ω| below 1e-8 of the
spectral scale is dropped. Infinite/NaN eigenvalues (singular B from the tau
rows) are dropped too. Nothing else is filtered: under-resolved eigenvalues
stay in the list, as a user would see them.

Timings (time.perf_counter, in this process, single-threaded BLAS set by the
caller's environment): ``build`` = problem + solver construction;
``dense`` = solve_dense including matrix build on a fresh solver;
``dense_warm`` / ``sparse_warm`` = repeated solves on the same solver (the
matrices already built: the amortised cost of a point in a sweep of this
one point); ``sparse`` = solve_sparse(N = nev + extra, target) on a fresh solver.
``oracle`` = the same with the target placed just right of the known leading
eigenvalue (an upper bound on what a well-chosen target gives the peer).
``sweep`` (and ``oracle_sweep``) = the per-point cost of a parameter sweep
done the Dedalus 3 way: coefficients as constant fields of one problem and
solver, per point set the fields and ``solve_sparse(..., rebuild_matrices=True)``
over the points ``case["sweep"]`` (nearby states) and the bench point; the
warm re-solve above re-solves *identical* matrices and is no sweep point.
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from typing import Any

import numpy as np

#: the linearised equations' coefficients, by their names in the equations
#: (docs/physics.md §5; ``zm`` = ζ0 + μ0, ``q_*`` = μ_* − D_*): the fields of the sweep mode
PARAMS = ("n0", "mu0", "mu_nu", "mu_T", "p_nu", "p_T", "zm", "kappa0", "p0", "q_nu", "q_T")


def _param_values(coef: dict[str, float]) -> dict[str, float]:
    """The equations' coefficients (names of :data:`PARAMS`) from the fields of
    ``fem_band.physics.transport.UniformCoefficients`` (sums of them, no physics)."""
    c = {k: float(x) for k, x in coef.items()}
    return {
        "n0": c["nu"],
        "mu0": c["mu"],
        "mu_nu": c["mu_nu"],
        "mu_T": c["mu_T"],
        "p_nu": c["p_nu"],
        "p_T": c["p_T"],
        "zm": c["zeta"] + c["mu"],
        "kappa0": c["kappa"],
        "p0": c["p"],
        "q_nu": c["mu_nu"] - c["D_nu"],
        "q_T": c["mu_T"] - c["D_T"],
    }


def _problem(coef: dict[str, float], N: int, fields: bool = False) -> tuple[Any, Any, dict[str, Any]]:
    """The EVP at resolution N: (problem, the density field, the parameter fields).

    ``fields=False``: the coefficients enter as Python numbers (baked into the
    matrices: a new point needs a new problem). ``fields=True``: each coefficient
    is a constant ``dist.Field`` without bases (an NCC of the products it appears
    in), so one problem and solver serve a sweep: set the fields' values and
    solve with ``rebuild_matrices=True`` (the idiom of Dedalus 3 parameter
    sweeps). Solvers for it must be built with ``ncc_cutoff=0``: Dedalus drops
    an NCC whose coefficients are below ``ncc_cutoff`` (1e-6, absolute) in
    magnitude, and at large H several of these coefficients are ~1e-6 or less
    (Ad, ν = 0.1, H = 100: μ0 = 1.3e-6, μ_ν − D_ν ≈ 0).
    """
    import dedalus.public as d3

    coords = d3.Coordinate("y")
    dist = d3.Distributor(coords, dtype=np.complex128)
    yb = d3.Chebyshev(coords, size=N, bounds=(-0.5, 0.5))
    nu = dist.Field(name="nu", bases=yb)
    u = dist.Field(name="u", bases=yb)
    v = dist.Field(name="v", bases=yb)
    T = dist.Field(name="T", bases=yb)
    taus = [dist.Field(name=f"tau_{i}") for i in range(6)]
    tau_u1, tau_u2, tau_v1, tau_v2, tau_T1, tau_T2 = taus
    omega = dist.Field(name="omega")
    dy = lambda A: d3.Differentiate(A, coords)  # noqa: E731
    lift_basis = yb.derivative_basis(1)
    lift = lambda A: d3.Lift(A, lift_basis, -1)  # noqa: E731
    uy = dy(u) + lift(tau_u1)
    vy = dy(v) + lift(tau_v1)
    Ty = dy(T) + lift(tau_T1)
    vals = _param_values(coef)
    params: dict[str, Any] = {}
    if fields:
        for k in PARAMS:
            params[k] = dist.Field(name=k)  # no bases: a constant
        _set_params(params, vals)
    ns = {
        "omega": omega,
        "nu": nu,
        "u": u,
        "v": v,
        "T": T,
        "uy": uy,
        "vy": vy,
        "Ty": Ty,
        "dy": dy,
        "lift": lift,
        "tau_u2": tau_u2,
        "tau_v2": tau_v2,
        "tau_T2": tau_T2,
        **(params if fields else vals),
    }
    problem = d3.EVP([nu, u, v, T] + taus, eigenvalue=omega, namespace=ns)
    problem.add_equation("omega*nu + n0*vy = 0")
    problem.add_equation("n0*(omega*u + v) - dy(mu0*uy + mu_nu*nu + mu_T*T) + lift(tau_u2) = 0")
    problem.add_equation("n0*omega*v + dy(p_nu*nu + p_T*T) - zm*dy(vy) + lift(tau_v2) = 0")
    problem.add_equation("n0*omega*T - kappa0*dy(Ty) - q_nu*nu - q_T*T - 2*mu0*uy + p0*vy + lift(tau_T2) = 0")
    problem.add_equation("u(y=-0.5) = 0")
    problem.add_equation("u(y=0.5) = 0")
    problem.add_equation("v(y=-0.5) = 0")
    problem.add_equation("v(y=0.5) = 0")
    problem.add_equation("Ty(y=-0.5) = 0")
    problem.add_equation("Ty(y=0.5) = 0")
    return problem, nu, params


def _set_params(params: dict[str, Any], vals: dict[str, float]) -> None:
    """Set the constant coefficient fields of the sweep mode to ``vals``."""
    for k, f in params.items():
        f["g"] = vals[k]


def _leading(solver: Any, nu: Any, nev: int) -> tuple[list[complex], int]:
    """Finite eigenvalues minus the mass mode, largest real part first; and how many
    mass-mode candidates were filtered."""
    w = np.asarray(solver.eigenvalues)
    fin = np.isfinite(w)
    scale = float(np.max(np.abs(w[fin]))) if fin.any() else 1.0
    keep: list[complex] = []
    filtered = 0
    sp = solver.subproblems[0]
    for i in np.argsort(-np.where(fin, w.real, -np.inf)):
        if not fin[i]:
            continue
        if abs(w[i]) < 1e-8 * scale:
            solver.set_state(int(i), sp.subsystems[0])
            g = np.asarray(nu["g"])
            if abs(np.mean(g)) > 0.5 * np.max(np.abs(g)):
                filtered += 1
                continue
        keep.append(complex(w[i]))
        if len(keep) >= nev + 4:
            break
    keep.sort(key=lambda z: (-z.real, -z.imag))
    return keep[:nev], filtered


def _stats(ts: list[float]) -> dict[str, float]:
    return {"median": statistics.median(ts), "min": min(ts), "max": max(ts), "repeats": len(ts)}


def _sparse_times(coef: Any, N: int, k: int, target: Any, R: int) -> tuple[list[float], list[float], Any, Any]:
    """Sparse solve timings at ``target``: R cold ones (a new problem and solver
    each, build not timed) and R warm re-solves of the last solver; returns
    (cold, warm, solver, nu)."""
    cold, warm = [], []
    for _ in range(R):
        problem, nu, _ = _problem(coef, N)
        solver = problem.build_solver()
        t0 = time.perf_counter()
        solver.solve_sparse(solver.subproblems[0], N=k, target=target)
        cold.append(time.perf_counter() - t0)
    for _ in range(R):
        t0 = time.perf_counter()
        solver.solve_sparse(solver.subproblems[0], N=k, target=target)
        warm.append(time.perf_counter() - t0)
    return cold, warm, solver, nu


def _sweep_times(
    case: dict[str, Any], N: int, k: int, target: Any, R: int
) -> tuple[list[float], list[float], list[complex], int, list[list[complex]]]:
    """The sweep idiom: one problem with constant coefficient fields, one solver
    (``ncc_cutoff=0``, see :func:`_problem`); per point the fields are set and
    ``solve_sparse(..., rebuild_matrices=True)`` is called (timed together, per
    point). The points: ``case["sweep"]`` (coefficients of nearby states, e.g. ν
    perturbed) then the bench point itself, ``R`` times over, so every solve
    follows a parameter change and the bench point's eigenvalues are those of
    matrices rebuilt from other values. Also times ``build_matrices`` alone (the
    rebuild's share). Returns (per-point times, rebuild times, leading eigenvalues
    at the bench point, mass modes filtered, leading eigenvalue at each sweep point)."""
    others = [_param_values(c) for c in case.get("sweep", [])]
    here = _param_values(case["coef"])
    problem, nu, params = _problem(case["coef"], N, fields=True)
    solver = problem.build_solver(ncc_cutoff=0)
    sp = solver.subproblems[0]
    solver.solve_sparse(sp, N=k, target=target, rebuild_matrices=True)  # first build: not timed
    per, rebuild = [], []
    lead, filt, at_others = [], 0, []
    for rep in range(R):
        for j, vals in enumerate(others + [here]):
            t0 = time.perf_counter()
            _set_params(params, vals)
            solver.solve_sparse(sp, N=k, target=target, rebuild_matrices=True)
            per.append(time.perf_counter() - t0)
            if rep == R - 1:
                got, f = _leading(solver, nu, 1 if j < len(others) else int(case.get("nev", 6)))
                if j < len(others):
                    at_others.append(got)
                else:
                    lead, filt = got, f
    for _ in range(R):
        t0 = time.perf_counter()
        solver.build_matrices([sp], ["M", "L"])
        rebuild.append(time.perf_counter() - t0)
    return per, rebuild, lead, filt, at_others


def run_case(case: dict[str, Any]) -> list[dict[str, Any]]:
    import dedalus.public as d3

    out = []
    nev = int(case.get("nev", 6))
    R = int(case.get("repeats", 3))
    for N in case["N"]:
        rec: dict[str, Any] = {"label": case.get("label"), "N": int(N)}
        try:
            tb, td, tdw = [], [], []
            for _ in range(R):
                t0 = time.perf_counter()
                problem, nu, _ = _problem(case["coef"], int(N))
                solver = problem.build_solver()
                t1 = time.perf_counter()
                solver.solve_dense(solver.subproblems[0])
                t2 = time.perf_counter()
                tb.append(t1 - t0)
                td.append(t2 - t1)
            dense, filt = _leading(solver, nu, nev)
            for _ in range(R):
                t0 = time.perf_counter()
                solver.solve_dense(solver.subproblems[0])
                tdw.append(time.perf_counter() - t0)
            rec.update(dense=[[z.real, z.imag] for z in dense], mass_filtered_dense=filt)
            k = nev + int(case.get("sparse_extra", 8))
            target = float(case.get("target", 0.1))
            ts, tsw, solver, nu = _sparse_times(case["coef"], int(N), k, target, R)
            sparse, filt_s = _leading(solver, nu, nev)
            if case.get("oracle_target") is not None:
                ot = complex(*case["oracle_target"])
                to, tow, solver, nu = _sparse_times(case["coef"], int(N), k, ot, R)
                oracle, _ = _leading(solver, nu, nev)
                rec.update(
                    oracle=[[z.real, z.imag] for z in oracle],
                    t_oracle=_stats(to),
                    t_oracle_warm=_stats(tow),
                    oracle_target=[ot.real, ot.imag],
                )
            tsw_s, tsw_b, sw, filt_sw, sw_others = _sweep_times(case, int(N), k, target, R)
            rec.update(
                sweep=[[z.real, z.imag] for z in sw],
                mass_filtered_sweep=filt_sw,
                t_sweep=_stats(tsw_s),
                t_sweep_rebuild=_stats(tsw_b),
                sweep_points=len(case.get("sweep", [])) + 1,
                sweep_leading_others=[[z.real, z.imag] for g in sw_others for z in g[:1]],
            )
            if case.get("oracle_target") is not None:
                to_s, _, osw, _, _ = _sweep_times(case, int(N), k, ot, R)
                rec.update(oracle_sweep=[[z.real, z.imag] for z in osw], t_oracle_sweep=_stats(to_s))
            rec.update(
                sparse=[[z.real, z.imag] for z in sparse],
                mass_filtered_sparse=filt_s,
                t_build=_stats(tb),
                t_dense=_stats(td),
                t_dense_warm=_stats(tdw),
                t_sparse=_stats(ts),
                t_sparse_warm=_stats(tsw),
                sparse_k=k,
                target=target,
            )
        except Exception as exc:  # reported, never a number
            rec["error"] = f"{type(exc).__name__}: {exc}"
        out.append(rec)
    del d3
    return out


def main() -> int:
    req = json.load(sys.stdin)
    import logging

    logging.disable(logging.WARNING)
    import dedalus
    import scipy

    res = {
        "dedalus": dedalus.__version__,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "python": sys.version.split()[0],
        "results": [],
    }
    for case in req["cases"]:
        res["results"].extend(run_case(case))
    json.dump(res, sys.stdout)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Uniform-state workload: the 6 leading eigenvalues per point of a sweep, FEM
against the cheapest equally accurate Chebyshev N and the Dedalus sparse sweep.

Per bench point (:data:`POINTS`: A, C, Ad of :mod:`fem_band.bench.measure` and
one large gap, A ν 0.5 H 2000) everything is timed the same way, as the cost of
one point of a sweep: the bench point and the four nearby densities
ν (1 + d), d in :data:`~fem_band.bench.measure.SWEEP_DNU` (every point sets a
new base state), the median over ``repeats`` passes divided by the points.

* fem_band: the default, a :class:`~fem_band.spectra.fem.eigen.StabilitySolver`
  without a fixed mesh (the resolution ``fem-band eig`` gives each state), kept
  across the sweep: set the base state, assemble, solve, polish, label, check.
* Chebyshev (route 2): the smallest N of :data:`CHEB_NS` whose 6 leading are as
  accurate as the FEM's (err6 ≤ max(FEM err6, :data:`ERROR_FLOOR`)), goal 0.5.
* Dedalus 3 (:mod:`fem_band.bench.dedalus_peer`, its sweep mode: coefficients as
  constant fields, matrices rebuilt per point): the cheapest N (and target:
  0.1, or the oracle just right of the known leader) as accurate as the FEM,
  the most accurate one where none is; goal 0.25.

Errors: err6 against route 1's scaled quartic (:func:`fem_band.bench.measure.reference`).
"""

from __future__ import annotations

import math
import statistics
import subprocess
import time
from typing import Any

from fem_band.bench import measure as M
from fem_band.bench.ratios import Log, Ratio
from fem_band.physics.models import get_model
from fem_band.physics.uniform import UniformState

#: (model, ν, H) at e = 0.9: the bench points and a large gap where Chebyshev needs a large N
POINTS: list[tuple[str, float, float]] = [*M.POINTS, ("A", 0.5, 2000.0)]
#: Chebyshev N tried, smallest first (the first as accurate as the FEM is the peer)
CHEB_NS = (16, 20, 24, 28, 32, 40, 48, 56, 64, 80, 96, 104, 112, 120, 128, 144, 160, 192, 224, 256, 320, 400)
#: Dedalus N per point: the small gaps, and the large one (Chebyshev's N there and beyond)
DEDALUS_NS = (16, 20, 24, 32, 48, 64)
DEDALUS_NS_LARGE = (112, 128, 144)
#: seconds the Dedalus process of one point may take (N 112-160 at H 2000 took ~17 min on a loaded machine; 160 was no more accurate than 144)
DEDALUS_TIMEOUT = 1800.0
#: errors at or below this count as equal (rounding level of the 6 leading)
ERROR_FLOOR = 1e-12
GOAL_CHEBYSHEV = 0.5
GOAL_DEDALUS = 0.25
TRUTH = "route 1 (scaled quartic): max relative error of the 6 leading eigenvalues (err6)"


def sweep_states(m: str, nu: float, H: float) -> list[UniformState]:
    """The bench point first, then the nearby densities of the Dedalus sweep."""
    model = get_model(m)
    return [UniformState(model, nu * (1 + d), H, M.E) for d in (0.0, *M.SWEEP_DNU)]


def _per_point(fn: Any, states: list[UniformState], repeats: int) -> tuple[Any, float, float]:
    """(result at the bench point, median wall seconds per sweep point, median CPU
    seconds of this process per sweep point: on a shared machine the CPU time shows
    the work where the wall time shows the load too)."""
    walls, cpus, out = [], [], None
    for _ in range(max(1, repeats)):
        t0, c0 = time.perf_counter(), time.process_time()
        out = [fn(s) for s in states]
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    assert out is not None
    return out[0], statistics.median(walls) / len(states), statistics.median(cpus) / len(states)


def fem_point(m: str, nu: float, H: float, repeats: int) -> dict[str, Any]:
    """fem_band's default per sweep point (solver kept, forms compiled and warmed once)."""
    from fem_band.spectra.fem.eigen import StabilitySolver

    states = sweep_states(m, nu, H)
    ref, _ = M.reference(states[0])
    solver = StabilitySolver(m)
    for s in states:  # compilation, first factorisations: not a sweep point's cost
        solver.spectrum(s, M.NEV)
    spec, sec, cpu = _per_point(lambda s: solver.spectrum(s, M.NEV), states, repeats)
    return {
        "seconds": sec,
        "cpu": cpu,
        "err6": M.errors(spec.values, ref)["err6"],
        "complete": spec.complete,
        "resolution": f"degree {spec.info['degree']}, {spec.info['cells']} cells",
        "ref": ref,
    }


def chebyshev_point(m: str, nu: float, H: float, target: float, repeats: int, log: Log) -> dict[str, Any]:
    """The smallest N of :data:`CHEB_NS` with err6 ≤ ``target``, timed per sweep point."""
    from fem_band.spectra import chebyshev

    states = sweep_states(m, nu, H)
    ref, _ = M.reference(states[0])
    best: tuple[int, float] | None = None
    for N in CHEB_NS:
        try:
            e6 = M.errors(chebyshev.spectrum(states[0], M.NEV, N=N).values, ref)["err6"]
        except Exception as exc:  # an N the route refuses: the next one
            log(f"bench: uniform {m} {nu} {H}: Chebyshev N {N} failed ({type(exc).__name__})")
            continue
        if best is None or e6 < best[1]:
            best = (N, e6)
        if e6 <= target:
            break
    if best is None:
        return {"seconds": math.nan, "cpu": math.nan, "err6": math.inf, "N": None}
    N = best[0]
    spec, sec, cpu = _per_point(lambda s: chebyshev.spectrum(s, M.NEV, N=N), states, repeats)
    return {"seconds": sec, "cpu": cpu, "err6": M.errors(spec.values, ref)["err6"], "N": N}


def dedalus_point(m: str, nu: float, H: float, target: float, repeats: int) -> dict[str, Any]:
    """The cheapest Dedalus sweep (target 0.1 or the oracle) with err6 ≤ ``target``,
    else the most accurate one; a skip reason where the peer cannot run."""
    Ns = list(DEDALUS_NS_LARGE if H > 500 else DEDALUS_NS)
    try:
        recs = M.dedalus_records(Ns, repeats, points=[(m, nu, H)], timeout=DEDALUS_TIMEOUT)
    except subprocess.TimeoutExpired:  # a peer that does not finish is a stated skip, not a crash
        recs = [{"method": "dedalus", "skipped": f"the Dedalus process exceeded {DEDALUS_TIMEOUT:g} s"}]
    skipped = [r["skipped"] for r in recs if "skipped" in r]
    sweeps = [
        r
        for r in recs
        if r.get("method") in ("dedalus-sparse-sweep", "dedalus-sparse-oracle-sweep") and "t_amortised" in r
    ]
    if not sweeps:
        reason = skipped[0] if skipped else "no Dedalus sweep record"
        return {"seconds": math.nan, "err6": math.inf, "peer": "Dedalus sweep", "note": f"skipped: {reason}"}
    ok = [r for r in sweeps if r["err6"] <= target]
    pick = min(ok, key=lambda r: r["t_amortised"]["median"]) if ok else min(sweeps, key=lambda r: (r["err6"], r["N"]))
    how = "oracle target" if pick["method"].endswith("oracle-sweep") else "target 0.1"
    return {
        "seconds": float(pick["t_amortised"]["median"]),
        "err6": float(pick["err6"]),
        "peer": f"Dedalus sparse sweep N {pick['N']} ({how})",
        "note": "" if ok else "no Dedalus N tried is as accurate: the most accurate one",
    }


def measure(quick: bool, repeats: int, log: Log) -> list[Ratio]:
    """Two Ratios per point: against Chebyshev (goal 0.5) and the Dedalus sweep (goal 0.25)."""
    out: list[Ratio] = []
    points = POINTS[:1] + POINTS[-1:] if quick else POINTS
    for m, nu, H in points:
        name = f"uniform {m} ({nu:g}, {H:g}), 6 leading, per sweep point"
        log(f"bench: {name}: FEM")
        fem = fem_point(m, nu, H, repeats)
        target = max(fem["err6"], ERROR_FLOOR)
        log(f"bench: {name}: Chebyshev")
        ch = chebyshev_point(m, nu, H, target, repeats, log)
        note = f"FEM {fem['resolution']}" + ("" if fem["complete"] else " (incomplete)")
        out.append(
            Ratio(
                name,
                fem["seconds"],
                fem["err6"],
                f"Chebyshev N {ch['N']}",
                ch["seconds"],
                ch["err6"],
                GOAL_CHEBYSHEV,
                ERROR_FLOOR,
                TRUTH,
                f"{note}; the smallest N as accurate; CPU per point FEM {fem['cpu'] * 1e3:.2f} ms, "
                f"Chebyshev {ch['cpu'] * 1e3:.2f} ms (CPU ratio {fem['cpu'] / ch['cpu']:.2f})",
            )
        )
        log(f"bench: {name}: Dedalus")
        dd = dedalus_point(m, nu, H, target, repeats)
        out.append(
            Ratio(
                name,
                fem["seconds"],
                fem["err6"],
                dd["peer"],
                dd["seconds"],
                dd["err6"],
                GOAL_DEDALUS,
                ERROR_FLOOR,
                TRUTH,
                "; ".join(x for x in (note, dd["note"]) if x),
            )
        )
    return out


__all__ = ["POINTS", "chebyshev_point", "dedalus_point", "fem_point", "measure", "sweep_states"]

"""Measurements of the benchmark: error against the analytical route versus wall time.

Every function here returns plain records (dicts) — method, resolution,
point, errors, timings with repeats, median and spread — that
:mod:`fem_band.bench.report` turns into JSON/CSV, the Pareto plot and the
markdown table. Nothing here plots or prints.

Error of a spectrum against the reference (the 6 leading eigenvalues):

* ``err_lead`` = |ω₁ − ω₁*| / |ω₁*| (the leading eigenvalue; ω₁ or its conjugate,
  whichever is nearer: the two members of a leading pair tie in real part, and the
  one listed first is decided by rounding);
* ``err6``     = max over the 6 reference ω_k* of min_j |ω_j − ω_k*| / |ω_k*|
  (a missed eigenvalue therefore counts, with the distance to the nearest one
  returned).

The reference is the analytical route evaluated through the scaled quartic of
:mod:`fem_band.spectra.quartic` (relative accuracy ~1e-15; its difference to
``analytic.spectrum`` is recorded as ``analytic_vs_scaled``).
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

from fem_band.physics.models import get_model
from fem_band.physics.uniform import UniformState
from fem_band.spectra import analytic
from fem_band.spectra import quartic as dispersion
from fem_band.spectra.result import Spectrum

#: (model, ν, H) benchmark points (e = 0.9): stationary-unstable A, C, and a travelling wave in Ad.
POINTS: list[tuple[str, float, float]] = [("A", 0.5, 50.0), ("C", 0.6, 30.0), ("Ad", 0.1, 100.0)]
E = 0.9
NEV = 6
#: relative ν offsets of the other points of the Dedalus sweep (each point of it sets new values)
SWEEP_DNU = (-2e-3, -1e-3, 1e-3, 2e-3)


def timed(fn: Callable[[], Any], repeats: int) -> tuple[Any, dict[str, float]]:
    """Run ``fn`` ``repeats`` times; (last result, {median, min, max, repeats, spread})."""
    ts, out = [], None
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    med = statistics.median(ts)
    return out, {
        "median": med,
        "min": min(ts),
        "max": max(ts),
        "repeats": len(ts),
        "spread": (max(ts) - min(ts)) / med if med > 0 else 0.0,
    }


def reference(state: UniformState, nev: int = NEV) -> tuple[np.ndarray, float]:
    """The ``nev`` leading eigenvalues by the scaled quartic (modes chosen by
    ``analytic.spectrum``), and their largest relative difference to analytic.spectrum."""
    spec = analytic.spectrum(state, nev)
    ns = np.array([m.n for m in spec.modes])
    roots = dispersion.mode_eigenvalues(state.model, state.nu, state.H, state.e, ns)  # (nev, 4)
    ref = np.array([roots[i][np.argmin(np.abs(roots[i] - w))] for i, w in enumerate(spec.values)])
    diff = float(np.max(np.abs(ref - spec.values) / np.abs(ref)))
    return ref, diff


def errors(values: np.ndarray, ref: np.ndarray) -> dict[str, float]:
    """err_lead and err6 (see module doc); inf when nothing was returned."""
    values = np.asarray(values, dtype=complex)
    if values.size == 0:
        return {"err_lead": float("inf"), "err6": float("inf"), "returned": 0}
    # a leading conjugate pair is a tie in real part: either member listed first is the leading one
    lead = float(min(abs(values[0] - ref[0]), abs(np.conj(values[0]) - ref[0])) / abs(ref[0]))
    e6 = max(float(np.min(np.abs(values - r)) / abs(r)) for r in ref)
    return {"err_lead": lead, "err6": e6, "returned": int(values.size)}


def _point(m: str, nu: float, H: float) -> dict[str, Any]:
    return {"model": m, "nu": nu, "H": H, "e": E}


# ------------------------------------------------------------------ FEM
def _fem_core(solver: Any, state: UniformState, target: float) -> np.ndarray:
    """The FEM work a sweep point cannot avoid: set the base state, assemble and border
    (A, B), refill the solver's PETSc pencil, one shift-invert Krylov–Schur solve at the
    shift the full solve settled on; no re-targeting, artefact check, polish or labels
    (private API of StabilitySolver: the timing shows what trimming those would give)."""
    solver.set_uniform(state)
    eigs = solver.disc.slepc.solve(solver.pencil(), NEV, float(target), "bench")
    return np.array([w for w, _ in eigs.pairs[:NEV]])


def fem_records(
    degrees: list[int],
    cells: list[int],
    repeats: int,
    points: list[tuple[str, float, float]] = POINTS,
    core: bool = True,
) -> list[dict[str, Any]]:
    """FEM: per (point, degree, cells) a new-solver solve (JIT cache warm) and the
    amortised per-point time of a reused solver (``t_amortised``); ``t_core`` is the
    assemble + eigensolve part alone (see :func:`_fem_core`). At the default degree
    the default mesh of each point (:func:`fem_band.spectra.fem.eigen.default_cells`) is
    measured too (``default: True``): it is what a user gets without options."""
    from fem_band.spectra.fem.eigen import DEFAULT_DEGREE, StabilitySolver, default_cells

    out = []
    warmed: set[tuple[str, int]] = set()
    for m, nu, H in points:
        state = UniformState(get_model(m), nu, H, E)
        ref, _ = reference(state)
        for p in degrees:
            if (m, p) not in warmed:  # first compilation (or disk-cache load) not timed here
                StabilitySolver(m, degree=p, cells=2).spectrum(state, NEV)
                warmed.add((m, p))
            c_default = default_cells(H, E, p) if p == DEFAULT_DEGREE else None
            for c in sorted(set(cells) | ({c_default} if c_default else set())):
                rec = {
                    "method": "fem",
                    "resolution": f"p={p},cells={c}",
                    "degree": p,
                    "cells": c,
                    "default": c == c_default,
                    **_point(m, nu, H),
                }
                try:

                    def cold() -> Spectrum:
                        return StabilitySolver(m, degree=p, cells=c).spectrum(state, NEV)

                    spec, t_cold = timed(cold, max(1, repeats // 2))
                    solver = StabilitySolver(m, degree=p, cells=c)
                    solver.spectrum(state, NEV)
                    spec, t_am = timed(lambda: solver.spectrum(state, NEV), repeats)
                    rec.update(
                        errors(spec.values, ref),
                        t_cold=t_cold,
                        t_amortised=t_am,
                        dofs=spec.info.get("dofs"),
                        dropped=spec.info.get("dropped"),
                        complete=spec.complete,
                    )
                    rec["retargets"] = spec.info.get("retargets")
                    if core:
                        try:
                            tgt = spec.info.get("target")
                            vals, t_core = timed(lambda: _fem_core(solver, state, tgt), repeats)
                            rec["t_core"] = t_core
                            rec["core_err_lead"] = errors(vals, ref)["err_lead"]
                        except Exception as exc:  # private API in flux: recorded, not fatal
                            rec["core_error"] = f"{type(exc).__name__}: {exc}"
                except Exception as exc:  # recorded, never a number
                    rec["error"] = f"{type(exc).__name__}: {exc}"
                out.append(rec)
    return out


def fem_fresh_cache_record(degree: int, cells: int, point: tuple[str, float, float] = POINTS[0]) -> dict[str, Any]:
    """A truly cold solve: a subprocess with an empty FFCx/dolfinx JIT cache
    (XDG_CACHE_HOME → a new directory), timing solver construction + first solve
    inside it (Python start-up and imports excluded, reported apart)."""
    import tempfile

    code = (
        "import time, json\n"
        "t0 = time.perf_counter()\n"
        "from fem_band.spectra.fem.eigen import StabilitySolver\n"
        "from fem_band.physics.uniform import UniformState\n"
        "t1 = time.perf_counter()\n"
        f"s = UniformState({point[0]!r}, {point[1]!r}, {point[2]!r}, {E!r})\n"
        f"sp = StabilitySolver({point[0]!r}, degree={degree}, cells={cells}).spectrum(s, {NEV})\n"
        "t2 = time.perf_counter()\n"
        "print(json.dumps({'import': t1 - t0, 'cold': t2 - t1, 'values': [[z.real, z.imag] for z in sp.values]}))\n"
    )
    with tempfile.TemporaryDirectory(prefix="fem_band_jit_") as d:
        env = dict(os.environ, XDG_CACHE_HOME=d)
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600)
    rec = {
        "method": "fem-fresh-jit",
        "resolution": f"p={degree},cells={cells}",
        "degree": degree,
        "cells": cells,
        **_point(*point),
    }
    if r.returncode != 0:
        rec["error"] = r.stderr.strip().splitlines()[-1] if r.stderr.strip() else f"exit {r.returncode}"
        return rec
    d = json.loads(r.stdout.strip().splitlines()[-1])
    ref, _ = reference(UniformState(get_model(point[0]), point[1], point[2], E))
    vals = np.array([complex(a, b) for a, b in d["values"]])
    rec.update(
        errors(vals, ref),
        t_cold={"median": d["cold"], "min": d["cold"], "max": d["cold"], "repeats": 1, "spread": 0.0},
        t_import=d["import"],
    )
    return rec


# ------------------------------------------------------------ Chebyshev
def chebyshev_records(
    Ns: list[int], repeats: int, points: list[tuple[str, float, float]] = POINTS
) -> list[dict[str, Any]]:
    """Route 2 (dense QZ of the collocation pencil) at each N; skipped when absent."""
    try:
        from fem_band.spectra import chebyshev
    except ImportError as exc:
        return [{"method": "chebyshev", "skipped": f"fem_band.spectra.chebyshev is absent ({exc})"}]
    out = []
    for m, nu, H in points:
        state = UniformState(get_model(m), nu, H, E)
        ref, _ = reference(state)
        for N in Ns:
            rec = {"method": "chebyshev", "resolution": f"N={N}", "N": N, **_point(m, nu, H)}
            try:
                spec, t = timed(lambda: chebyshev.spectrum(state, NEV, N=N), repeats)
                rec.update(
                    errors(spec.values, ref),
                    t_amortised=t,
                    complete=spec.complete,
                    dropped=spec.info.get("dropped_unresolved"),
                )
            except Exception as exc:
                rec["error"] = f"{type(exc).__name__}: {exc}"
            out.append(rec)
    return out


# ------------------------------------------------------------- analytic
def analytic_records(repeats: int, points: list[tuple[str, float, float]] = POINTS) -> list[dict[str, Any]]:
    """The analytical route per point (analytic.spectrum and the scaled quartic)."""
    out = []
    for m, nu, H in points:
        state = UniformState(get_model(m), nu, H, E)
        ref, diff = reference(state)
        spec, t = timed(lambda: analytic.spectrum(state, NEV), repeats)
        out.append(
            {
                "method": "analytic",
                "resolution": "4x4 eigvals",
                **_point(m, nu, H),
                **errors(spec.values, ref),
                "t_amortised": t,
                "analytic_vs_scaled": diff,
            }
        )
        _, t2 = timed(lambda: reference(state), repeats)
        out.append(
            {
                "method": "analytic-scaled",
                "resolution": "scaled quartic",
                **_point(m, nu, H),
                **errors(ref, ref),
                "t_amortised": t2,
            }
        )
    return out


def grid_records(
    n: int = 200, nmax: int = 20, repeats: int = 3, models: tuple[str, ...] = ("A", "Ad", "C")
) -> list[dict[str, Any]]:
    """Least-stable eigenvalue over an n × n (ν, H) grid: analytic.least_stable_grid
    against the Hurwitz-pruned scaled quartic; agreement of the two recorded."""
    from fem_band.physics.models import get_model

    out = []
    for m in models:
        lim = min(get_model(m).nu_limit - 1e-3, 0.85)
        nu = np.linspace(0.02, lim, n)[:, None]
        H = np.geomspace(5.0, 500.0, n)[None, :]
        w0, t0 = timed(lambda: analytic.least_stable_grid(m, nu, H, E, nmax=nmax), max(1, repeats - 1))
        (w1, st), t1 = timed(lambda: dispersion.least_stable_grid(m, nu, H, E, nmax=nmax, return_stats=True), repeats)
        scale = np.maximum(np.abs(w1), 1e-300)
        out.append(
            {
                "method": "grid",
                "model": m,
                "grid": f"{n}x{n}",
                "nmax": nmax,
                "t_analytic": t0,
                "t_scaled": t1,
                "solved_fraction": st["solved"] / st["quartics"],
                "max_abs_diff_growth": float(np.max(np.abs(w0.real - w1.real))),
                "max_rel_diff": float(np.max(np.abs(w0 - w1) / scale)),
                "same_mode_fraction": float(np.mean(np.abs(w0 - w1) <= 1e-8 * scale + 1e-14)),
            }
        )
    return out


# -------------------------------------------------------------- Dedalus
def dedalus_python(venv: str | None = None) -> Path | None:
    """Python of the Dedalus venv (FEM_BAND_DEDALUS_VENV or <repo>/.venv-dedalus), if it works."""
    root = Path(__file__).resolve().parents[2]
    v = Path(venv or os.environ.get("FEM_BAND_DEDALUS_VENV") or root / ".venv-dedalus")
    py = v / "bin" / "python"
    return py if py.exists() else None


def dedalus_records(
    Ns: list[int],
    repeats: int,
    points: list[tuple[str, float, float]] = POINTS,
    venv: str | None = None,
    timeout: float = 1800,
) -> list[dict[str, Any]]:
    """The peer: Dedalus 3 EVP (dense and sparse) in its own venv and process."""
    py = dedalus_python(venv)
    if py is None:
        return [
            {
                "method": "dedalus",
                "skipped": "Dedalus venv absent: run scripts/bench-setup-dedalus (or set FEM_BAND_DEDALUS_VENV)",
            }
        ]
    cases, refs, sweep_refs = [], {}, {}
    for m, nu, H in points:
        state = UniformState(get_model(m), nu, H, E)
        refs[(m, nu, H)] = reference(state)[0]
        c = analytic.base_coefficients(state.model, nu, H, E)
        lead = refs[(m, nu, H)][0]
        sweep = [
            {k: float(v) for k, v in analytic.base_coefficients(state.model, nu * (1 + d), H, E).items()}
            for d in SWEEP_DNU
        ]
        cases.append(
            {
                "label": [m, nu, H],
                "coef": {k: float(v) for k, v in c.items()},
                "N": list(Ns),
                "nev": NEV,
                "target": 0.1,
                "oracle_target": [lead.real + 0.01, lead.imag],
                "sparse_extra": 8,
                "repeats": repeats,
                "sweep": sweep,
            }
        )
        sweep_refs[(m, nu, H)] = [reference(UniformState(get_model(m), nu * (1 + d), H, E))[0][0] for d in SWEEP_DNU]
    script = Path(__file__).with_name("dedalus_peer.py")
    env = dict(os.environ)
    for k in ("PYTHONPATH", "PYTHONHOME"):
        env.pop(k, None)
    r = subprocess.run(
        [str(py), str(script)],
        input=json.dumps({"cases": cases}),
        capture_output=True,
        text=True,
        env=env,
        timeout=timeout,
    )
    if r.returncode != 0:
        tail = "; ".join(r.stderr.strip().splitlines()[-3:])
        return [{"method": "dedalus", "skipped": f"Dedalus process failed (exit {r.returncode}): {tail}"}]
    res = json.loads(r.stdout.strip().splitlines()[-1])
    out = []
    for rec in res["results"]:
        m, nu, H = rec["label"]
        ref = refs[(m, nu, float(H))]
        base = {
            "resolution": f"N={rec['N']}",
            "N": rec["N"],
            **_point(m, nu, float(H)),
            "versions": {k: res[k] for k in ("dedalus", "numpy", "scipy", "python")},
        }
        if "error" in rec:
            out.append({"method": "dedalus-dense", **base, "error": rec["error"]})
            continue
        out += peer_records(rec, ref, base, sweep_refs.get((m, nu, float(H))))
    return out


def peer_records(
    rec: dict[str, Any], ref: np.ndarray, base: dict[str, Any], sweep_refs: list[complex] | None = None
) -> list[dict[str, Any]]:
    """Bench records of one peer result (one point, one N). Time keys:

    * ``t_amortised`` = per point of a parameter sweep: only the ``*-sweep`` modes
      (coefficients as constant fields, values set and matrices rebuilt per point);
      for dense, rebuild + dense solve (sum of the two medians, ``t_amortised_note``);
    * ``t_resolve`` = re-solve of the *identical* matrices (no parameter change:
      what no sweep point costs, kept for comparison with earlier runs);
    * ``t_cold`` = new problem + solver + solve.
    """
    dense = np.array([complex(a, b) for a, b in rec["dense"]])
    sparse = np.array([complex(a, b) for a, b in rec["sparse"]])
    out = []
    d = {
        "method": "dedalus-dense",
        **base,
        **errors(dense, ref),
        "t_cold": _add(rec["t_build"], rec["t_dense"]),
        "t_resolve": rec["t_dense_warm"],
        "mass_filtered": rec["mass_filtered_dense"],
    }
    if "t_sweep_rebuild" in rec:
        d.update(
            t_amortised=_add(rec["t_sweep_rebuild"], rec["t_dense_warm"]),
            t_amortised_note="matrix rebuild + dense re-solve (sum of medians)",
        )
    out.append(d)
    out.append(
        {
            "method": "dedalus-sparse",
            **base,
            **errors(sparse, ref),
            "t_cold": _add(rec["t_build"], rec["t_sparse"]),
            "t_resolve": rec["t_sparse_warm"],
            "t_sparse_fresh": rec["t_sparse"],
            "mass_filtered": rec["mass_filtered_sparse"],
            "sparse_k": rec["sparse_k"],
            "target": rec["target"],
        }
    )
    if "oracle" in rec:
        o = np.array([complex(a, b) for a, b in rec["oracle"]])
        out.append(
            {
                "method": "dedalus-sparse-oracle",
                **base,
                **errors(o, ref),
                "t_cold": _add(rec["t_build"], rec["t_oracle"]),
                "t_resolve": rec["t_oracle_warm"],
                "target": rec["oracle_target"],
            }
        )
    if "sweep" in rec:
        sw = np.array([complex(a, b) for a, b in rec["sweep"]])
        r = {
            "method": "dedalus-sparse-sweep",
            **base,
            **errors(sw, ref),
            "t_amortised": rec["t_sweep"],
            "t_rebuild": rec["t_sweep_rebuild"],
            "t_cold": _add(rec["t_build"], rec["t_sparse"]),
            "t_resolve": rec["t_sparse_warm"],
            "sweep_points": rec["sweep_points"],
            "mass_filtered": rec["mass_filtered_sweep"],
            "target": rec["target"],
            # the same discretisation as dedalus-sparse: the sweep must reproduce its eigenvalues
            "vs_sparse": _agreement(sw, sparse),
        }
        others = [complex(a, b) for a, b in rec.get("sweep_leading_others", [])]
        if sweep_refs is not None and len(others) == len(sweep_refs):
            # leading eigenvalue at the other sweep points against their own reference:
            # shows the rebuilt matrices carry the new values
            r["sweep_others_err_lead"] = max((abs(w - z) / abs(z) for w, z in zip(others, sweep_refs)), default=0.0)
            r["sweep_others_moved"] = max((abs(w - ref[0]) / abs(ref[0]) for w in others), default=0.0)
        out.append(r)
    if "oracle_sweep" in rec:
        osw = np.array([complex(a, b) for a, b in rec["oracle_sweep"]])
        o = np.array([complex(a, b) for a, b in rec["oracle"]]) if "oracle" in rec else osw
        out.append(
            {
                "method": "dedalus-sparse-oracle-sweep",
                **base,
                **errors(osw, ref),
                "t_amortised": rec["t_oracle_sweep"],
                "t_cold": _add(rec["t_build"], rec["t_oracle"]),
                "t_resolve": rec["t_oracle_warm"],
                "target": rec["oracle_target"],
                "vs_sparse": _agreement(osw, o),
            }
        )
    return out


def _agreement(a: np.ndarray, b: np.ndarray) -> float:
    """Largest relative distance from each of ``b`` to the nearest of ``a`` (inf if either is empty)."""
    if a.size == 0 or b.size == 0:
        return float("inf")
    return max(float(np.min(np.abs(a - z)) / max(abs(z), 1e-300)) for z in b)


def _add(a: dict[str, float], b: dict[str, float]) -> dict[str, float]:
    med = a["median"] + b["median"]
    return {
        "median": med,
        "min": a["min"] + b["min"],
        "max": a["max"] + b["max"],
        "repeats": min(a["repeats"], b["repeats"]),
        "spread": (a["max"] + b["max"] - a["min"] - b["min"]) / med if med > 0 else 0.0,
    }


# ------------------------------------------------------- memory (subprocess)
_MEM_CODE = r"""
import json, resource, sys, time, tracemalloc
import numpy as np
tracemalloc.start()
from fem_band.spectra.fem.eigen import StabilitySolver
from fem_band.physics.uniform import UniformState
nn, nh, degree, cells, model = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
nus = np.linspace(0.05, 0.85, 120)[:: max(1, 120 // nn)][:nn]
Hs = np.geomspace(10.0, 300.0, 120)[:: max(1, 120 // nh)][:nh]
S = StabilitySolver(model, degree=degree, cells=cells)
rss = []
t0 = time.perf_counter()
grid = np.zeros((nus.size, Hs.size), dtype=complex)
for i, nu in enumerate(nus):
    for j, H in enumerate(Hs):
        grid[i, j] = S.spectrum(UniformState(model, nu, H, 0.9), 1, label=False).values[0]
    rss.append(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)
t = time.perf_counter() - t0
cur, peak = tracemalloc.get_traced_memory()
print(json.dumps({"points": int(grid.size), "seconds": t, "peak_rss_mb": rss[-1],
                  "rss_mb_by_row": rss, "tracemalloc_peak_mb": peak / 2**20}))
"""


def memory_record(
    rows: int = 120, cols: int = 120, degree: int = 6, cells: int = 20, model: str = "A", timeout: float = 3600
) -> dict[str, Any]:
    """Peak RSS (ru_maxrss) of an ``rows`` × ``cols`` FEM phase diagram (least-stable
    eigenvalue, one reused solver) in a fresh subprocess; with fewer than 120 × 120
    points the RSS at 120 × 120 is extrapolated linearly in the number of points from
    the per-row RSS (stated in the record)."""
    r = subprocess.run(
        [sys.executable, "-c", _MEM_CODE, str(rows), str(cols), str(degree), str(cells), model],
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    rec: dict[str, Any] = {
        "method": "memory",
        "grid": f"{rows}x{cols}",
        "degree": degree,
        "cells": cells,
        "model": model,
    }
    if r.returncode != 0:
        rec["error"] = "; ".join(r.stderr.strip().splitlines()[-2:])
        return rec
    d = json.loads(r.stdout.strip().splitlines()[-1])
    rec.update(d)
    rss = d["rss_mb_by_row"]
    if rows * cols < 120 * 120 and len(rss) >= 2:
        per_point = max(0.0, (rss[-1] - rss[0]) / ((len(rss) - 1) * cols))
        rec["extrapolated_peak_rss_mb_120x120"] = rss[-1] + per_point * (120 * 120 - rows * cols)
        rec["extrapolated"] = True
    else:
        rec["extrapolated"] = False
    rec["seconds_per_point"] = d["seconds"] / d["points"]
    return rec


# --------------------------------------------------------------- banded states
#: mesh and degree options timed by ``fem-band bench`` (β_d error vs time)
BENCH_OPTIONS: tuple[tuple[str, int], ...] = (
    ("wall8", 6),
    ("wall12", 6),
    ("wall16", 6),
    ("wall24", 6),
    ("wall24", 4),
    ("wall24", 8),
    ("uniform24", 6),
)


def bench_cases(
    H: float = 125.0, options: Iterable[tuple[str, int]] = BENCH_OPTIONS, reference: tuple[str, int] = ("wall48", 8)
) -> list[tuple[str, Callable[[], float], float]]:
    """``(label, run, beta_ref)`` per mesh/degree option, where
    ``run()`` computes β_d of model A, ν̄ = 0.5, e = 0.9 at gap ``H`` (the whole
    continuation from H_1, no stability) and ``beta_ref`` is β_d on the
    ``reference`` (finest) mesh and degree."""
    from fem_band.banded.api import banded_state

    def run_for(mesh: str, degree: int) -> Callable[[], float]:
        return lambda: float(banded_state("A", 0.5, H, 0.9, mesh=mesh, degree=degree, stability=False)[0].beta_d)

    ref = run_for(*reference)()
    return [(f"{m}, degree {p}, H = {H:g}", run_for(m, p), ref) for m, p in options]


def banded_records(repeats: int, cases: Any = None) -> list[dict[str, Any]]:
    """β_d error vs time for the mesh and degree options of the banded solver
    (``cases``: the output of :func:`bench_cases`, computed when None)."""
    from fem_band.core.errors import ConvergenceError

    out: list[dict[str, Any]] = []
    for label, run, ref in bench_cases() if cases is None else cases:
        try:
            beta, t = timed(run, repeats)
        except ConvergenceError as exc:  # an option that cannot reach the gap is a result too
            out.append({"method": "banded", "resolution": str(label), "error": str(exc)})
            continue
        out.append(
            {"method": "banded", "resolution": str(label), "err_lead": abs(beta - ref) / abs(ref), "t_amortised": t}
        )
    return out


__all__ = [
    "E",
    "NEV",
    "POINTS",
    "analytic_records",
    "banded_records",
    "bench_cases",
    "chebyshev_records",
    "dedalus_records",
    "errors",
    "fem_fresh_cache_record",
    "fem_records",
    "grid_records",
    "memory_record",
    "peer_records",
    "reference",
    "timed",
]

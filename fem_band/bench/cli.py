"""``fem-band bench [--quick] [--json] [--out DIR] [--stress]``: error against the
analytical route versus wall time for the uniform-state spectrum, one run on one
machine (FEM, Chebyshev, analytic, Dedalus 3 peer), with targets and ratios.

Measurements run single-threaded: unless OPENBLAS_NUM_THREADS and
OMP_NUM_THREADS are already 1, the command re-runs itself with them set (on a
shared 2-core machine a multi-threaded OpenBLAS makes tiny products 100×
slower through thread contention, which would measure the neighbours, not
the code).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from fem_band.app.cli.args import JSON_OUT, emit_json, number
from fem_band.core.errors import InputError

THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
SECTIONS = ("fem", "chebyshev", "analytic", "grid", "dedalus", "banded", "memory", "ratios")

#: errors below this count as equal when the FEM is compared with its peer "at equal or better accuracy"
ACC_FLOOR = 1e-12

#: The Dedalus comparisons of the per-point target: (label, methods, time key, is the target).
#: The target is the sweep mode: the cost of one point of a parameter sweep done the
#: Dedalus 3 way (coefficients as constant fields, per point set them and solve_sparse
#: with rebuild_matrices=True), which is what a FEM point (set base state, assemble,
#: solve) is. The re-solve of identical matrices skips the rebuild no real sweep point
#: can skip, and a new problem per point is more than a Dedalus user needs to pay:
#: both are shown as context.
PEER_MODES = (
    (
        "sweep: set coefficient fields + rebuild matrices + solve, per point — the per-point peer",
        ("dedalus-sparse-sweep", "dedalus-sparse-oracle-sweep"),
        "t_amortised",
        True,
    ),
    (
        "warm re-solve of the same matrices, no parameter change",
        ("dedalus-sparse", "dedalus-sparse-oracle"),
        "t_resolve",
        False,
    ),
    ("new problem + solver + solve per point", ("dedalus-sparse", "dedalus-sparse-oracle"), "t_cold", False),
)


def section_of(method: str) -> str:
    """Which section a record's method belongs to."""
    if method.startswith("fem"):
        return "fem"
    if method.startswith("dedalus"):
        return "dedalus"
    if method.startswith("analytic"):
        return "analytic"
    return method


def add_parser(sub: Any) -> None:
    p = sub.add_parser("bench", help="benchmark: error vs wall time of every route (writes DIR/bench.md)")
    p.add_argument("--quick", action="store_true", help="fewer resolutions and repeats (a few minutes)")
    p.add_argument("--json", action="store_true", help="print the summary (targets, recommendation) as JSON")
    p.add_argument("--out", default="out/bench", help="output directory (default out/bench)")
    p.add_argument(
        "--stress",
        action="store_true",
        help="also the stress grid of extremes (table of achieved accuracy per cell); the fuzzed command-line "
        "contract runs longer with FEM_BAND_FUZZ_EXAMPLES=N pytest tests/app/test_contract.py",
    )
    p.add_argument("--stress-only", action="store_true", help="only the stress grid")
    p.add_argument(
        "--workloads",
        default=None,
        help="comma-separated workloads of the side-by-side speed ratios (section 'ratios'; default all of "
        "fem_band.bench.ratios.WORKLOADS)",
    )
    p.add_argument("--no-dedalus", action="store_true", help="skip the Dedalus peer")
    p.add_argument("--no-memory", action="store_true", help="skip the 120 x 120 FEM phase-diagram memory run")
    p.add_argument(
        "--repeats",
        type=number("repeats", lo=1, hi=1000, lo_open=False, hi_open=False, integer=True),
        default=None,
        help="repeats per timing, 1 <= repeats <= 1000 (default 5, quick 3)",
    )
    p.add_argument(
        "--sections",
        default=",".join(SECTIONS),
        help=f"comma-separated subset of {','.join(SECTIONS)} to measure (default all)",
    )
    p.add_argument(
        "--reuse",
        metavar="DIR",
        help="take the records of sections not measured now (and the "
        "stress grid unless --stress) from DIR/bench.json of an earlier run (their git/time are kept)",
    )
    p.set_defaults(func=run_bench)


def _single_threaded() -> bool:
    return all(os.environ.get(k) == "1" for k in THREAD_VARS[:2])


def _check_args(args: argparse.Namespace) -> dict[str, Any]:
    """Bad arguments are refused before any measurement (and before the re-run):
    unknown sections, a --reuse DIR without a readable bench.json. Returns the
    reused run (empty without --reuse)."""
    want = {x.strip() for x in args.sections.split(",") if x.strip()}
    unknown = want - set(SECTIONS)
    if unknown or not want:
        raise InputError(f"sections = {args.sections!r} is not a subset of {', '.join(SECTIONS)}")
    if args.workloads is not None:
        from fem_band.bench.ratios import WORKLOADS

        names = [x.strip() for x in args.workloads.split(",") if x.strip()]
        if not names or set(names) - set(WORKLOADS):
            raise InputError(f"workloads = {args.workloads!r} is not a subset of {', '.join(WORKLOADS)}")
    if not args.reuse:
        return {}
    import json

    path = Path(args.reuse) / "bench.json"
    try:
        old = json.loads(path.read_text())
        if not isinstance(old, dict) or not isinstance(old.get("machine"), dict):
            raise ValueError("no machine record")
    except (OSError, ValueError) as exc:
        raise InputError(
            f"reuse = {args.reuse!r}: {path} is not a readable bench.json of an earlier run ({exc})"
        ) from None
    return old


def run_bench(args: argparse.Namespace) -> int:
    old = _check_args(args)
    if not _single_threaded() and not os.environ.get("FEM_BAND_BENCH_CHILD"):
        env = dict(os.environ, FEM_BAND_BENCH_CHILD="1", **{k: "1" for k in THREAD_VARS})
        rest = sys.argv[sys.argv.index("bench") + 1 :] if "bench" in sys.argv else sys.argv[1:]
        argv = [sys.executable, "-m", "fem_band", "bench", *rest]
        return subprocess.call(argv, env=env, stdout=JSON_OUT.stdout_fd())  # its JSON is the answer
    from fem_band.bench import measure as M
    from fem_band.bench import report as R

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    quick = args.quick
    reps = args.repeats or (3 if quick else 5)
    log = (lambda *a: None) if args.json else (lambda *a: print(*a, file=sys.stderr, flush=True))
    result: dict[str, Any] = {
        "machine": R.machine(),
        "repeats": reps,
        "quick": quick,
        "points": [list(p) for p in M.POINTS],
        "records": [],
    }
    recs = result["records"]
    t_start = time.perf_counter()
    ratio_list: list[Any] = []
    want = {x.strip() for x in args.sections.split(",") if x.strip()}
    if args.reuse:
        kept = [
            dict(
                r,
                reused_from=old["machine"].get("git"),
                **{k: float("inf") for k in ("err_lead", "err6") if k in r and r[k] is None},
            )
            for r in old.get("records", [])
            if section_of(r.get("method", "")) not in want
        ]
        recs += kept
        result["reused"] = {"from": str(args.reuse), "git": old["machine"].get("git"), "records": len(kept)}
        if not (args.stress or args.stress_only) and old.get("stress"):
            result["stress"] = old["stress"]
    if not args.stress_only:
        from fem_band.bench.measure import POINTS
        from fem_band.bench.measure import E as E_BENCH
        from fem_band.spectra.fem.eigen import DEFAULT_DEGREE, default_cells

        if "fem" in want:
            degrees = [2, 4, 6] if quick else [2, 3, 4, 5, 6, 7, 8]
            cells = [5, 10, 20] if quick else [2, 5, 10, 20, 40]
            log(f"bench: FEM degrees {degrees} x cells {cells}")
            recs += M.fem_records(degrees, cells, reps)
            log("bench: FEM with an empty JIT cache (default resolution)")
            m0, nu0, H0 = POINTS[0]
            recs.append(M.fem_fresh_cache_record(DEFAULT_DEGREE, default_cells(H0, E_BENCH, DEFAULT_DEGREE)))
        if "chebyshev" in want:
            Ns = [20, 32, 48] if quick else [12, 16, 20, 24, 32, 40, 48, 64, 96]
            log(f"bench: Chebyshev N {Ns}")
            recs += M.chebyshev_records(Ns, reps)
        if "analytic" in want:
            log("bench: analytic per point")
            recs += M.analytic_records(reps)
        if "grid" in want:
            log("bench: least-stable growth rate on the 200 x 200 grid")
            recs += M.grid_records(200, 20, reps, ("A",) if quick else ("A", "Ad", "C"))
        if "dedalus" in want:
            if args.no_dedalus:
                recs.append({"method": "dedalus", "skipped": "--no-dedalus"})
            else:
                dN = [20, 32] if quick else [16, 20, 24, 32, 48, 64]
                log(f"bench: Dedalus peer N {dN} (own venv and process)")
                recs += M.dedalus_records(dN, reps)
        if "banded" in want:
            recs += M.banded_records(reps)
        if "memory" in want and not args.no_memory:
            rows, cols = (120, 4) if quick else (120, 120)
            log(f"bench: memory of a {rows} x {cols} FEM phase diagram (subprocess)")
            recs.append(M.memory_record(rows, cols))
        result["targets"], result["recommendation"] = targets(recs, DEFAULT_DEGREE)
        if "ratios" in want:
            from fem_band.bench import ratios as RT

            names = (
                [x.strip() for x in args.workloads.split(",") if x.strip()] if args.workloads else list(RT.WORKLOADS)
            )
            ratio_list = RT.measure(names, quick, reps, log)
            result["ratios"] = [r.as_dict() for r in ratio_list]
    if args.stress or args.stress_only:
        log("bench: stress grid")
        result["stress"] = stress_run(quick, log)
    result["seconds"] = time.perf_counter() - t_start
    R.write_json_csv(result, out)
    if not args.stress_only:
        R.pareto_plot(result, out)
    md = R.markdown(result)
    if ratio_list:
        from fem_band.bench.ratios import markdown as ratios_markdown

        md += "\n" + ratios_markdown(ratio_list)
    (out / "bench.md").write_text(md)
    summary = {
        "out": str(out),
        "targets": result.get("targets"),
        "recommendation": result.get("recommendation"),
        "stress": {k: v for k, v in result.get("stress", {}).items() if k.endswith("summary")},
        "ratios": result.get("ratios", []),
        "seconds": result["seconds"],
    }
    if args.json:
        emit_json(summary)
    else:
        print(md)
        print(f"wrote {out}/bench.md, bench.json, bench.csv, pareto.png")
    return 0


# --------------------------------------------------------------------- targets
def _med(t: Any) -> float:
    return float(t["median"]) if isinstance(t, dict) else float("inf")


def targets(recs: list[dict[str, Any]], p0: int) -> tuple[list[dict[str, str]], str]:
    """The issue's targets, each measured in this run, and the recommended defaults.
    The FEM default of a point is degree ``p0`` on that point's default mesh
    (:func:`fem_band.spectra.fem.eigen.default_cells`): what a user gets without options."""
    from fem_band.bench.measure import POINTS, E
    from fem_band.spectra.fem.eigen import default_cells

    out: list[dict[str, str]] = []

    def add(target: str, measured: str, ok: bool | None, short: str = "") -> None:
        verdict = "n/a" if ok is None else ("met" if ok else f"MISSED{(' — ' + short) if short else ''}")
        out.append({"target": target, "measured": measured, "verdict": verdict})

    fem = [r for r in recs if r.get("method") == "fem" and "err_lead" in r]
    for m, nu, H in POINTS:
        pt = (m, nu, H)
        here = lambda r: (r.get("model"), r.get("nu"), r.get("H")) == pt  # noqa: E731
        c0 = default_cells(H, E, p0)
        d = next((r for r in fem if here(r) and r["degree"] == p0 and r["cells"] == c0), None)
        if d is None:
            add(f"{m}({nu},{H:g}): FEM default error ≤ 1e-10", "not measured", None)
            continue
        add(
            f"{m}({nu},{H:g}): FEM default (p={p0}, {c0} cells) relative error ≤ 1e-10",
            f"{d['err_lead']:.2e}",
            d["err_lead"] <= 1e-10,
            f"{d['err_lead'] / 1e-10:.1f}× the target",
        )
        t_fem = _med(d["t_amortised"])
        # equal or better accuracy: err_lead ≤ the FEM's, errors below ACC_FLOOR counting as equal
        # (rounding level, 100× below the 1e-10 target: there the comparison would rank noise)
        acc = max(d["err_lead"], ACC_FLOOR) * 1.0000001
        name = f"{m}({nu},{H:g}): FEM per point ≤ 0.5 × Dedalus sparse"
        for label, methods, key, is_target in PEER_MODES:
            pool = [r for r in recs if here(r) and r.get("method") in methods and "err_lead" in r and key in r]
            ded = [r for r in pool if r["err_lead"] <= acc]
            what = f"{name} ({label}) at equal or better accuracy"
            if not ded:
                best = min((r["err_lead"] for r in pool), default=None)
                msg = (
                    "no such Dedalus run"
                    + (
                        " (Dedalus absent)"
                        if not any(here(r) and r.get("method", "").startswith("dedalus") for r in recs)
                        else " (not in these records)"
                    )
                    if best is None
                    else f"no Dedalus run reached the FEM's accuracy (best {best:.1e})"
                )
                add(what, msg, (None if best is None else True) if is_target else None, "")
                continue
            bestd = min(ded, key=lambda r: _med(r[key]))
            ratio = t_fem / _med(bestd[key])
            measured = (
                f"FEM {t_fem * 1e3:.2f} ms / Dedalus {bestd['method']} {bestd['resolution']} "
                f"{_med(bestd[key]) * 1e3:.2f} ms (err {bestd['err_lead']:.1e}) = {ratio:.2f}"
            )
            if is_target:
                add(what, measured, ratio <= 0.5, f"{ratio / 0.5:.1f}× the allowed time")
            else:
                out.append(
                    {
                        "target": what + " — context, not the target",
                        "measured": measured,
                        "verdict": f"({'would be met' if ratio <= 0.5 else f'would miss by {ratio / 0.5:.1f}×'})",
                    }
                )
        ch = next(
            (r for r in recs if here(r) and r.get("method") == "chebyshev" and r.get("N") == 20 and "t_amortised" in r),
            None,
        )
        if ch is not None:
            ratio = t_fem / _med(ch["t_amortised"])
            add(
                f"{m}({nu},{H:g}): FEM per point ≤ Chebyshev N = 20 dense solve",
                f"FEM {t_fem:.4f} s / Chebyshev {_med(ch['t_amortised']):.4f} s = {ratio:.2f} "
                f"(Chebyshev N=20 err {ch['err_lead']:.1e}, 6 leading {ch['err6']:.1e}; FEM 6 leading "
                f"{d['err6']:.1e})",
                ratio <= 1.0,
                f"{ratio:.1f}× the allowed time",
            )
        # context: the cheapest Chebyshev N whose 6 leading eigenvalues are as good as the FEM's
        acc6 = max(d["err6"], ACC_FLOOR) * 1.0000001
        cheb = [
            r
            for r in recs
            if here(r) and r.get("method") == "chebyshev" and "t_amortised" in r and r.get("err6", float("inf")) <= acc6
        ]
        if cheb:
            best = min(cheb, key=lambda r: _med(r["t_amortised"]))
            ratio = t_fem / _med(best["t_amortised"])
            out.append(
                {
                    "target": f"{m}({nu},{H:g}): FEM per point vs the cheapest Chebyshev N with all 6 leading "
                    "eigenvalues as accurate — context, not the target",
                    "measured": f"FEM {t_fem:.4f} s / Chebyshev N={best['N']} {_med(best['t_amortised']):.4f} s "
                    f"(6 leading {best['err6']:.1e}) = {ratio:.2f}",
                    "verdict": f"({'FEM faster' if ratio <= 1 else f'FEM {ratio:.1f}× slower'})",
                }
            )
    for g in (r for r in recs if r.get("method") == "grid"):
        t = _med(g["t_scaled"])
        add(
            f"200 × 200 least-stable grid ≤ 1 s (model {g['model']}, nmax {g['nmax']})",
            f"scaled+pruned {t:.3f} s (analytic.least_stable_grid {_med(g['t_analytic']):.3f} s, which also "
            f"takes the n = 0 mode and ω∞ into account: max |Δ growth| {g['max_abs_diff_growth']:.1e} where "
            f"those lead)",
            t <= 1.0,
            f"{t:.1f}× the allowed time",
        )
    for mrec in (r for r in recs if r.get("method") == "memory"):
        if "error" in mrec:
            add("120 × 120 FEM phase diagram peak RSS ≤ 500 MB", f"failed: {mrec['error']}", False)
            continue
        v = (
            mrec.get("extrapolated_peak_rss_mb_120x120", mrec["peak_rss_mb"])
            if mrec.get("extrapolated")
            else mrec["peak_rss_mb"]
        )
        how = f"extrapolated from {mrec['grid']}" if mrec.get("extrapolated") else "measured in full"
        add(
            "120 × 120 FEM phase diagram peak RSS ≤ 500 MB",
            f"{v:.0f} MB ({how})",
            v <= 500,
            f"{v / 500:.2f}× the limit",
        )
    return out, recommend(fem, p0)


def recommend(fem: list[dict[str, Any]], p0: int, tol: float = 1e-10) -> str:
    """Cheapest fixed (degree, cells) whose worst leading error over the points is ≤ tol
    and whose 6 leading eigenvalues are all found (err6 ≤ 1e-8), by worst amortised time,
    set against the default (degree ``p0`` on each point's default mesh)."""
    from fem_band.bench.measure import POINTS

    cfgs: dict[tuple[int, int], list[dict[str, Any]]] = {}
    for r in fem:
        cfgs.setdefault((r["degree"], r["cells"]), []).append(r)
    ok = []
    for (p, c), rs in cfgs.items():
        if len(rs) < len(POINTS):
            continue
        worst_e = max(r["err_lead"] for r in rs)
        worst_e6 = max(r["err6"] for r in rs)
        worst_t = max(_med(r["t_amortised"]) for r in rs)
        if worst_e <= tol and worst_e6 <= 1e-8:
            ok.append((worst_t, p, c, worst_e, worst_e6))
    cur = [r for r in fem if r.get("default")]
    cur_t = max((_med(r["t_amortised"]) for r in cur), default=float("nan"))
    cur_e = max((r["err_lead"] for r in cur), default=float("nan"))
    cur_e6 = max((r["err6"] for r in cur), default=float("nan"))
    cells = ", ".join(f"{r['model']} {r['cells']}" for r in cur)
    default = (
        f"the default, degree {p0} on each point's default mesh ({cells} cells: worst error {cur_e:.1e}, "
        f"worst err6 {cur_e6:.1e}, worst {cur_t * 1e3:.1f} ms/point)"
    )
    if not ok:
        return f"No fixed (degree, cells) measured reaches {tol:g} at every point; {default}."
    ok.sort()
    t, p, c, e, e6 = ok[0]
    return (
        f"Cheapest fixed mesh for ≤ {tol:g} at these points with all 6 leading eigenvalues: degree {p}, {c} "
        f"cells (worst error {e:.1e}, worst err6 {e6:.1e}, worst {t * 1e3:.1f} ms/point); {default}. The default "
        "is not a fixed mesh because the least-stable mode number n* grows with H: default_cells scales the "
        "cells with H (1 − e²)^{1/4} by a rule measured over models A, Ad, B, C, D and H = 1 … 300 (all 6 leading "
        "eigenvalues ≤ 1e-10 with a 15 % margin), and degree 8 wins there because it needs 8 cells where degree 6 "
        "needed 20 at small gaps, while the per-point cost grows with the dofs (SLEPc/MUMPS solves, and the "
        "polish: one sparse LU and two inverse iterations per reported mode whose rounding estimate needs it)."
    )


# ---------------------------------------------------------------------- stress
def stress_run(quick: bool, log: Any) -> dict[str, Any]:
    from fem_band.bench import stress as S

    cells = S.cells()
    mode = [S.mode_level(c) for c in cells]
    res: dict[str, Any] = {
        "legend": (
            f"Mode level: the 4 roots of n = 1 by analytic.mode_eigenvalues vs the scaled quartic "
            f"(tolerance {S.RTOL:g} relative, or 10× the scaled route's own estimate eps·cond). "
            f"Spectrum level: the leading eigenvalue (nev = 1) of FEM (default resolution: degree 8, cells grown with H by fem.eigen.default_cells; each cell records it) and Chebyshev (N=48) "
            f"vs the reference over all n (tolerance {S.RTOL_SPECTRUM:g}; growth rate only, "
            f"{S.RTOL_ACCUMULATION:g}, where the accumulation point leads). "
            "ok = agrees; flag = the route or the reference says why not; UNRESOLVED = least-stable "
            "n beyond the route's resolution, not flagged by the route; WRONG = silent disagreement; "
            "ERROR = exception outside the contract."
        ),
        "mode": mode,
        "mode_summary": S.summarise(mode, ["analytic", "scaled"]),
    }
    res["mode_by_H"] = _by_H(
        mode, ["analytic", "scaled"], {"analytic": "analytic_rel_err", "scaled": "scaled_est_rel_err"}
    )
    sub = cells if not quick else [c for c in cells if c[2] in (0.9, 0.99999) and c[3] in (1.0, 100.0, 1e4)]
    log(f"bench: stress spectrum level on {len(sub)} cells")
    spec = [S.spectrum_level(c) for c in sub]
    res["spectrum"] = spec
    res["spectrum_summary"] = S.summarise(spec, ["fem", "chebyshev"])
    res["spectrum_by_H"] = _by_H(spec, ["fem", "chebyshev"], {"fem": "fem_rel_err", "chebyshev": "chebyshev_rel_err"})
    return res


def _by_H(recs: list[dict[str, Any]], routes: list[str], errkey: dict[str, str]) -> list[dict[str, Any]]:
    rows: dict[tuple[str, float], dict[str, Any]] = {}
    for r in recs:
        row = rows.setdefault(
            (r["model"], r["H"]),
            {"model": r["model"], "H": r["H"], **{k: {"ok": 0, "n": 0, "worst": 0.0} for k in routes}},
        )
        for k in routes:
            if k not in r:
                continue
            row[k]["n"] += 1
            row[k]["ok"] += r[k] == "ok"
            e = r.get(errkey[k])
            if e is not None and e == e:
                row[k]["worst"] = max(row[k]["worst"], float(e))
    return list(rows.values())


__all__ = [
    "ACC_FLOOR",
    "PEER_MODES",
    "SECTIONS",
    "add_parser",
    "recommend",
    "run_bench",
    "section_of",
    "stress_run",
    "targets",
]

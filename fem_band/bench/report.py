"""Outputs of the benchmark: JSON + CSV of every measurement, the Pareto plot
(error vs time, log–log, one curve per method) and the markdown table DIR/bench.md
with targets, ratios and the recommended FEM defaults."""

from __future__ import annotations

import csv
import json
import math
import os
import platform
import subprocess
import sys
from pathlib import Path
from typing import Any

from fem_band.core.jsonsafe import json_safe

#: floor of the error axis (an exact match plots here)
ERR_FLOOR = 1e-16

#: what the Dedalus columns mean (bench.md and docs/measurements.md §4)
PEER_NOTE = (
    "Dedalus: 'per point in a sweep' = dedalus-sparse-sweep, the Dedalus 3 sweep idiom (the "
    "coefficients are constant fields of one problem and solver; per point: set them, "
    "solve_sparse(rebuild_matrices=True); timed over the bench point and 4 points at ν(1 ± 1e-3, 2e-3)) "
    "— the per-point peer of the target, because a FEM point too sets a new base state, assembles and "
    "solves; 're-solve, same matrices' re-solves identical matrices (no parameter changed: no sweep "
    "point is that cheap), 'cold' builds a new problem per point (more than a sweep needs): both shown "
    "as context. dedalus-dense 'per point' = rebuild + dense re-solve (sum of medians). '-oracle' = "
    "target placed just right of the known leading eigenvalue; otherwise target 0.1."
)


def machine() -> dict[str, Any]:
    """Machine, versions and thread settings of this run."""
    info: dict[str, Any] = {
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
    }
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    info["cpu"] = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        info["loadavg_start"] = os.getloadavg()
    except OSError:
        pass
    try:
        from fem_band.core import compat  # noqa: F401  (dolfinx_solver must come before dolfinx)
    except Exception:  # noqa: BLE001
        pass
    for mod in ("numpy", "scipy", "dolfinx", "petsc4py", "slepc4py", "basix", "ffcx", "ufl"):
        try:
            m = __import__(mod)
            info[mod] = getattr(m, "__version__", "?")
        except Exception:  # noqa: BLE001  (a version is information, never fatal)
            pass
    for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE"):
        info[k] = os.environ.get(k)
    try:
        root = Path(__file__).resolve().parents[2]
        info["git"] = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True, text=True, timeout=10
        ).stdout.strip()
    except Exception:  # noqa: BLE001
        pass
    return info


def _med(t: Any) -> float:
    return float(t["median"]) if isinstance(t, dict) else float("nan")


def flatten(rec: dict[str, Any]) -> dict[str, Any]:
    """One CSV row: timing dicts become <name>_median/_min/_max/_repeats."""
    row: dict[str, Any] = {}
    for k, v in rec.items():
        if isinstance(v, dict) and "median" in v:
            for kk in ("median", "min", "max", "repeats", "spread"):
                row[f"{k}_{kk}"] = v.get(kk)
        elif isinstance(v, (dict, list)):
            row[k] = json.dumps(v)
        else:
            row[k] = v
    return row


def write_json_csv(result: dict[str, Any], out: Path) -> None:
    (out / "bench.json").write_text(json.dumps(json_safe(result), indent=1))
    rows = [flatten(r) for r in result["records"]]
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with open(out / "bench.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)


def _curves(
    records: list[dict[str, Any]], point: tuple[str, float, float], err: str = "err_lead", time_key: str = "t_amortised"
) -> dict[str, list[tuple[float, float, str]]]:
    cur: dict[str, list[tuple[float, float, str]]] = {}
    for r in records:
        if (r.get("model"), r.get("nu"), r.get("H")) != point or r.get(err) is None or time_key not in r:
            continue
        if not math.isfinite(float(r[err])):
            continue
        name = r["method"]
        if name == "fem":
            name = f"fem p={r['degree']}"
        cur.setdefault(name, []).append((_med(r[time_key]), max(float(r[err]), ERR_FLOOR), r.get("resolution", "")))
    return cur


def pareto_plot(result: dict[str, Any], out: Path) -> list[Path]:
    """One log–log panel per point: leading-eigenvalue error vs amortised time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    recs = result["records"]
    points = result["points"]
    fig, axes = plt.subplots(1, len(points), figsize=(6 * len(points), 5), squeeze=False)
    for ax, pt in zip(axes[0], points):
        pt = tuple(pt)
        for name, pts in sorted(_curves(recs, pt).items()):
            ts, es, _ = zip(*sorted(pts))
            marker = "o" if name.startswith("fem") else "s" if "dedalus" in name else "^"
            ls = "-" if name.startswith("fem") else "--" if "dedalus" in name else "-."
            lab = name + (" (reference)" if name == "analytic-scaled" else "")
            (line,) = ax.loglog(ts, es, marker, ms=4, alpha=0.5)
            fts, fes, _ = zip(*pareto_front(pts))  # each method's own Pareto front as its curve
            ax.loglog(fts, fes, marker + ls, ms=5, color=line.get_color(), label=lab)
        ax.set_title(f"{pt[0]}  ν={pt[1]}  H={pt[2]:g}  (6 leading, e=0.9)")
        ax.set_xlabel("wall time per point [s] (amortised; median); curve = that method's Pareto front")
        ax.set_ylabel("relative error of the leading eigenvalue")
        ax.axhline(1e-10, color="gray", lw=0.5, ls=":")
        ax.grid(True, which="both", lw=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    p = out / "pareto.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return [p]


def pareto_front(pts: list[tuple[float, float, str]]) -> list[tuple[float, float, str]]:
    """Points not dominated in (time, error)."""
    front: list[tuple[float, float, str]] = []
    for t, e, lab in sorted(pts):
        if not front or e < front[-1][1]:
            front.append((t, e, lab))
    return front


def _fmt(x: Any, spec: str = ".2e") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    return format(x, spec)


def markdown(result: dict[str, Any]) -> str:
    """README-ready tables: per point and method the best resolutions; targets and ratios."""
    recs = result["records"]
    lines = ["# fem_band benchmark", ""]
    m = result["machine"]
    lines.append(
        f"Machine: {m.get('cpu', m.get('processor'))}, {m.get('cpus')} cores (shared; load at start "
        f"{_fmt(m.get('loadavg_start', [None])[0], '.1f') if m.get('loadavg_start') else '?'}), "
        f"Python {m['python']}, numpy {m.get('numpy')}, dolfinx {m.get('dolfinx')}, "
        f"OPENBLAS_NUM_THREADS={m.get('OPENBLAS_NUM_THREADS')}; git {m.get('git')}. "
        f"Times: median of {result['repeats']} repeats (spread = (max−min)/median in the JSON). "
        "FEM 'new solver' = new StabilitySolver incl. form compilation with the JIT cache warm; "
        "'fem-fresh-jit' = empty FFCx cache. " + PEER_NOTE
    )
    if result.get("reused"):
        u = result["reused"]
        lines.append("")
        lines.append(
            f"{u['records']} records (the sections not re-measured) come from the earlier run in {u['from']} "
            f"(git {u['git']}); each such record carries `reused_from` in the JSON."
        )
    lines.append("")
    for pt in result["points"]:
        pt = tuple(pt)
        lines += [
            f"## {pt[0]}, ν = {pt[1]}, H = {pt[2]:g} (e = 0.9, 6 leading eigenvalues)",
            "",
            "| method | resolution | err (leading) | err (6 leading) | new solver / cold [s] | per point in a sweep [s] | "
            "re-solve, same matrices [s] | core [s] |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in recs:
            if (r.get("model"), r.get("nu"), r.get("H")) != pt or r.get("method") in ("grid", "memory"):
                continue
            if "error" in r:
                lines.append(f"| {r['method']} | {r.get('resolution', '')} | error: {r['error'][:60]} | | | | | |")
                continue
            if "err_lead" not in r:
                continue
            lines.append(
                f"| {r['method']} | {r.get('resolution', '')} | {_fmt(r['err_lead'])} | {_fmt(r.get('err6'))} | "
                f"{_fmt(_med(r.get('t_cold')), '.4f')} | {_fmt(_med(r.get('t_amortised')), '.4f')} | "
                f"{_fmt(_med(r.get('t_resolve')), '.4f')} | {_fmt(_med(r.get('t_core')), '.4f')} |"
            )
        lines.append("")
    for r in recs:
        if r.get("skipped"):
            lines.append(f"- {r['method']}: skipped — {r['skipped']}")
    lines.append("")
    g = [r for r in recs if r.get("method") == "grid"]
    if g:
        lines += [
            "## Least-stable growth rate over a 200 × 200 (ν, H) grid",
            "",
            "| model | nmax | analytic.least_stable_grid [s] | scaled + Hurwitz-pruned [s] | rooted fraction | max |Δ growth| | same mode |",
            "|---|---|---|---|---|---|---|",
        ]
        for r in g:
            lines.append(
                f"| {r['model']} | {r['nmax']} | {_fmt(_med(r['t_analytic']), '.3f')} | {_fmt(_med(r['t_scaled']), '.3f')} | "
                f"{r['solved_fraction']:.3f} | {_fmt(r['max_abs_diff_growth'])} | {r['same_mode_fraction']:.4f} |"
            )
        lines.append("")
    mem = [r for r in recs if r.get("method") == "memory"]
    for r in mem:
        if "error" in r:
            lines.append(f"Memory run failed: {r['error']}")
            continue
        ext = (
            f"; extrapolated to 120 × 120: {r['extrapolated_peak_rss_mb_120x120']:.0f} MB (linear in points from "
            f"the per-row RSS)"
            if r.get("extrapolated")
            else ""
        )
        lines.append(
            f"FEM phase diagram {r['grid']} (degree {r['degree']}, {r['cells']} cells, model {r['model']}, "
            f"subprocess): peak RSS {r['peak_rss_mb']:.0f} MB, tracemalloc peak {r['tracemalloc_peak_mb']:.1f} MB, "
            f"{r['seconds_per_point'] * 1e3:.1f} ms/point{ext}."
        )
    lines.append("")
    lines += ["## Targets", "", "| target | measured | verdict |", "|---|---|---|"]
    for t in result.get("targets", []):
        lines.append(f"| {t['target']} | {t['measured']} | {t['verdict']} |")
    lines.append("")
    if result.get("recommendation"):
        lines += ["## Recommended FEM defaults", "", result["recommendation"], ""]
    banded = [r for r in result.get("records", []) if r.get("method") == "banded"]
    if banded:
        lines += [
            "## Banded states: β_d error vs time",
            "",
            "Whole continuation from H_n to the stated H (model A, ν̄ = 0.5, e = 0.9), error "
            "against the finest option; an option that did not converge says so.",
            "",
            "| option | β_d error | time [s] |",
            "|---|---|---|",
        ]
        for r in banded:
            err = (
                ("0 (the reference)" if r["err_lead"] == 0 else _fmt(r["err_lead"]))
                if "err_lead" in r
                else r.get("error", "–")
            )
            t = f"{r['t_amortised']['median']:.3f}" if "t_amortised" in r else "–"
            lines.append(f"| {r.get('resolution', '')} | {err} | {t} |")
        lines.append("")
    if result.get("stress"):
        lines += stress_markdown(result["stress"])
    return "\n".join(lines) + "\n"


def stress_markdown(st: dict[str, Any]) -> list[str]:
    lines = ["## Stress grid", "", st.get("legend", ""), ""]
    for level in ("mode", "spectrum"):
        summ = st.get(f"{level}_summary")
        if not summ:
            continue
        lines += [
            f"### {level} level",
            "",
            "| route | ok | flag | SKIPPED | UNRESOLVED | WRONG | ERROR |",
            "|---|---|---|---|---|---|---|",
        ]
        for route, c in summ.items():
            lines.append(
                f"| {route} | {c.get('ok', 0)} | {c.get('flag', 0)} | {c.get('SKIPPED', 0)} | "
                f"{c.get('UNRESOLVED', 0)} | {c.get('WRONG', 0)} | {c.get('ERROR', 0)} |"
            )
        lines.append("")
        tab = st.get(f"{level}_by_H")
        if tab:
            routes = list(summ)
            lines += [
                "| model | H | " + " | ".join(f"{r}: ok/cells, worst rel err" for r in routes) + " |",
                "|---|---|" + "---|" * len(routes),
            ]
            for row in tab:
                lines.append(
                    f"| {row['model']} | {row['H']:g} | "
                    + " | ".join(f"{row[r]['ok']}/{row[r]['n']}, {_fmt(row[r]['worst'])}" for r in routes)
                    + " |"
                )
            lines.append("")
    return lines


__all__ = ["machine", "markdown", "pareto_front", "pareto_plot", "write_json_csv"]

"""Render scenes: compute (engine), draw (scene's plot), write PNG, PDF, NPZ and JSON.

Only rank 0 draws and writes; the other ranks take part in the computation.
Importing this module registers every scene (:mod:`.catalog`, :mod:`.banded`).
``render_all`` also writes ``index.html`` (every figure with its caption, and a
table of the key numbers of every model).
"""

from __future__ import annotations

import html
import json
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from fem_band import __version__
from fem_band.app.output import writable_dir
from fem_band.app.scenes import banded as _banded  # noqa: F401  (registers fig11, bands-A..D)
from fem_band.app.scenes import catalog
from fem_band.app.scenes import dynamics as _dynamics  # noqa: F401  (registers dynamics-A, dynamics-selection)
from fem_band.app.scenes import dynamics2d as _dynamics2d  # noqa: F401  (registers dynamics2d-*)
from fem_band.app.scenes import kx as _kx  # noqa: F401  (registers kx-uniform-A, kx-uniform-dilute, kx-bands-A)
from fem_band.app.scenes import landau as _landau  # noqa: F401  (registers landau-map)
from fem_band.app.scenes import paper as _paper  # noqa: F401  (registers two-lobe, loose-hess, phase-*)
from fem_band.app.scenes.cache import STATS
from fem_band.app.scenes.engine import Context, compute, compute_all, deviation, resolve_summary
from fem_band.app.scenes.registry import get_scene, scene_names
from fem_band.app.scenes.requests import ModelSummary
from fem_band.core.errors import InputError
from fem_band.core.jsonsafe import json_safe


def _summarise_inputs(req: Any) -> dict[str, Any]:
    d = {"quantity": req.quantity, **asdict(req)}
    for k, v in list(d.items()):
        if isinstance(v, tuple) and len(v) > 8 and all(isinstance(x, float) for x in v):
            a = np.asarray(v)
            d[k] = {
                "min": float(a.min()),
                "max": float(a.max()),
                "count": int(a.size),
                "spacing": "linear" if np.allclose(np.diff(a), a[1] - a[0]) else "non-uniform",
            }
    return d


def render(name: str, ctx: Context, out: Path | str) -> dict[str, Any] | None:
    """Render one scene into ``out``; returns its JSON record on rank 0 (None elsewhere).

    ``out`` is checked before anything is computed (:func:`~fem_band.app.output.writable_dir`,
    on every rank, so all of them stop together); a write that fails later is an
    InputError naming ``out`` too, never a traceback."""
    scene = get_scene(name)
    out = writable_dir(out, "out")
    t0 = time.perf_counter()
    ctx.log = []
    s0 = dict(STATS)
    reqs: dict[str, Any] = {}
    if scene.requests is not None:
        reqs = scene.requests(ctx)
        data = compute_all(reqs, ctx)
    else:
        assert scene.compute is not None, "a scene has requests or compute (registry.register)"
        data = scene.compute(ctx)
    t_compute = time.perf_counter() - t0
    if not ctx.root:
        return None
    assert data is not None, "rank 0 holds the scene's data"
    try:
        return _write(name, scene, ctx, out, data, reqs, t0, t_compute, s0)
    except OSError as exc:
        raise InputError(f"out = {str(out)!r}: cannot write {name} there ({exc.strerror or exc})") from None


def _write(
    name: str,
    scene: Any,
    ctx: Context,
    out: Path,
    data: dict[str, Any],
    reqs: dict[str, Any],
    t0: float,
    t_compute: float,
    s0: dict[str, int],
) -> dict[str, Any]:
    """Draw and write PNG, PDF, NPZ and JSON of a computed scene (rank 0)."""
    from fem_band.app.scenes.plotting import figure

    t1 = time.perf_counter()
    fig = figure(scene.size)
    scene.plot(fig, data, ctx)
    fig.tight_layout()
    fig.savefig(out / f"{name}.png", dpi=150)
    fig.savefig(out / f"{name}.pdf")
    import matplotlib.pyplot as plt

    plt.close(fig)
    t_plot = time.perf_counter() - t1
    arrays: dict[str, Any] = {f"{lab}__{k}": np.asarray(v) for lab, d in data.items() for k, v in d.items()}
    np.savez(out / f"{name}.npz", **arrays)
    keys = scene.key_numbers(data, ctx)
    accuracy = {}
    for lab, d in data.items():
        if "ref_growth" in d:
            neutral = lab.startswith("check:")
            acc = deviation(
                d["growth"] + 1j * d["frequency"], d["ref_growth"] + 1j * d["ref_frequency"], neutral=neutral
            )
            if "flagged" in d:  # solver warnings and failures (NaN) over the grid
                acc["flagged_points"] = int(np.count_nonzero(d["flagged"]))
                acc["failed_points"] = int(np.count_nonzero(~np.isfinite(d["growth"])))
            resolved = resolve_summary(d, ctx)  # flagged first solves and their re-solves
            if resolved is not None:
                acc["re_solve"] = resolved
            if ctx.method == "analytic":
                acc["note"] = "method is the analytical route itself: no independent cross-check"
            accuracy[lab] = acc
    uses_solver = any(getattr(r, "uses_method", False) for r in reqs.values()) or scene.compute is not None
    fixed = sorted({r.fixed_method for r in reqs.values() if getattr(r, "fixed_method", None)})
    if fixed:
        method, resolution = ", ".join(fixed), {lab: r.resolution(ctx) for lab, r in reqs.items()}
    elif uses_solver:
        method, resolution = ctx.method, ctx.resolution()
    else:
        method, resolution = "closed form (docs/physics.md §4, (5.1))", {}
    record = {
        "scene": name,
        "caption": scene.caption,
        "package_version": __version__,
        "method": method,
        "resolution": resolution,
        "resolution_note": (
            "fem cells: the user's --cells; else, with --degree, per point from the analytical "
            "least-stable mode (the cell buckets); else per point by the uniform-state tail rule "
            "on the scenes' ladder (see requests' resolution and re_solve.first_solve_cells)"
        )
        if uses_solver and ctx.method == "fem" and not fixed
        else "",
        "grid_level": ctx.level,
        "mpi_ranks": ctx.comm.size,
        "inputs": {lab: _summarise_inputs(r) for lab, r in reqs.items()},
        "run_time_s": time.perf_counter() - t0,
        "compute_time_s": t_compute,
        "plot_time_s": t_plot,
        "cache": {
            "hits": STATS["hits"] - s0["hits"],
            "misses": STATS["misses"] - s0["misses"],
            "damaged": STATS["damaged"] - s0["damaged"],
            "dir": str(ctx.cache.root),
            "enabled": ctx.cache.enabled,
            "stored": ctx.cache.enabled and ctx.cache.writable,
        },
        "requests": ctx.log,
        "accuracy": accuracy,
        "key_numbers": keys,
        "files": [f"{name}.png", f"{name}.pdf", f"{name}.npz", f"{name}.json"],
    }
    record = json_safe(record)
    (out / f"{name}.json").write_text(json.dumps(record, indent=1))
    return record


def model_table(ctx: Context, models: tuple[str, ...]) -> list[dict[str, Any]] | None:
    """Key numbers of every model (closed forms + analytic route, cached)."""
    from fem_band.physics.models import get_model, model_descriptions

    rows = []
    desc = model_descriptions()
    for m in models:
        d = compute(ModelSummary(m, 0.9), ctx)
        if d is None:  # ranks > 0
            continue
        ns, nt = int(d["n_stationary"]), int(d["n_travelling"])
        char = (
            "stable"
            if ns + nt == 0
            else "stationary"
            if nt == 0
            else "travelling"
            if ns == 0
            else "stationary and travelling"
        )
        rows.append(
            json_safe(
                {
                    "model": m,
                    "description": desc.get(m, ""),
                    "nu_limit": get_model(m).nu_limit,
                    "nu_cr": [float(x) for x in d["nu_cr"]],
                    "H_cr_stationary_closed_form": float(d["H_cr_stationary"]),
                    "nu_at_H_cr": float(d["nu_at_H_cr"]),
                    "H_cr_grid_analytic": float(d["H_cr_grid"]),
                    "beta_d_at_0.5": float(d["beta_d_05"]),
                    "instability": char,
                    "travelling_up_to_nu": float(d["nu_travelling_max"]),
                }
            )
        )
    return rows if ctx.root else None


def render_all(ctx: Context, out: Path | str, names: list[str] | None = None) -> list[dict[str, Any]] | None:
    """Every registered scene, then ``index.html``."""
    out = writable_dir(out, "out")
    t0 = time.perf_counter()
    rendered = [render(n, ctx, out) for n in (names or scene_names())]
    rows = model_table(ctx, catalog.TABLE_MODELS)
    if not ctx.root:
        return None
    records = [r for r in rendered if r is not None]  # every one on rank 0
    total = time.perf_counter() - t0
    try:
        write_index(out, records, rows or [], total, ctx)
    except OSError as exc:
        raise InputError(f"out = {str(out)!r}: cannot write index.html there ({exc.strerror or exc})") from None
    return records


def _fmt(v: Any, digits: int = 6) -> str:
    if v is None:
        return "–"
    if isinstance(v, list):
        return ", ".join(_fmt(x, digits) for x in v) or "none"
    if isinstance(v, float):
        return f"{v:.{digits}g}"
    return html.escape(str(v))


def write_index(
    out: Path, records: list[dict[str, Any]], rows: list[dict[str, Any]], total: float, ctx: Context
) -> None:
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'><title>fem_band: figures</title>",
        "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}"
        "table{border-collapse:collapse}td,th{border:1px solid #aaa;padding:3px 6px;"
        "font-size:13px}figure{display:inline-block;width:48%;vertical-align:top;margin:0 0 1em}"
        "img{width:100%}figcaption{font-size:13px}</style></head><body>",
        "<h1>fem_band: the figures of Alam, Shukla &amp; Luding (2008)</h1>",
        f"<p>method {html.escape(ctx.method)}, grid level {html.escape(ctx.level)}, "
        f"{ctx.comm.size} MPI rank(s), total {total:.1f} s.</p>",
        "<h2>Key numbers of every model (e = 0.9)</h2>",
        "<table><tr><th>model</th><th>description</th><th>ν_cr (dβ_d/dν = 0; none: one sign "
        "throughout)</th>"
        "<th>H_cr stationary (closed form, min over ν of H_1)</th><th>at ν</th>"
        "<th>H_cr on analytic grid (incl. travelling)</th><th>β_d at ν = 0.5</th>"
        "<th>instability</th><th>travelling up to ν</th></tr>",
    ]
    for r in rows:
        parts.append(
            "<tr>"
            + "".join(
                f"<td>{_fmt(r[k])}</td>"
                for k in (
                    "model",
                    "description",
                    "nu_cr",
                    "H_cr_stationary_closed_form",
                    "nu_at_H_cr",
                    "H_cr_grid_analytic",
                    "beta_d_at_0.5",
                    "instability",
                    "travelling_up_to_nu",
                )
            )
            + "</tr>"
        )
    parts.append(
        "</table><p>H_cr on the analytic grid: smallest H of 60 log-spaced gaps in "
        "[1, 300] with an unstable point on 60 densities (resolution-limited).</p>"
    )
    parts.append("<h2>Figures</h2>")
    for rec in records:
        acc = rec.get("accuracy") or {}
        worst = [a.get("max_rel_eigenvalue") for a in acc.values() if a.get("max_rel_eigenvalue") is not None]
        note = (
            f" Largest relative deviation from the analytical route: {max(worst):.2e}."
            if worst and ctx.method != "analytic"
            else ""
        )
        parts.append(
            f"<figure><a href='{rec['scene']}.pdf'><img src='{rec['scene']}.png' "
            f"alt='{rec['scene']}'></a><figcaption><b>{rec['scene']}</b>: "
            f"{html.escape(rec['caption'])}{note} ({rec['run_time_s']:.1f} s; "
            f"<a href='{rec['scene']}.json'>numbers</a>)</figcaption></figure>"
        )
    parts.append("</body></html>")
    (out / "index.html").write_text("\n".join(parts))


__all__ = ["model_table", "render", "render_all", "write_index"]

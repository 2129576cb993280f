"""Scenes of streamwise-varying perturbations (k_x ≠ 0; docs/kx.md).

* ``kx-uniform-A``: model A, e = 0.9, growth rate of the least-stable mode in the
  (k_x, H) plane at ν = 0.5 and in the (k_x, ν) plane at H = 50, neutral contour 0.
* ``kx-uniform-dilute``: the same at ν = 0.05 (y-only: stable at every H) and in
  the (k_x, ν) plane at H = 50 over dilute densities.
* ``kx-bands-A``: the banded branch of model A, ν̄ = 0.5, e = 0.9: max over k_x of
  Re ω against H, beside the y-only (k_x = 0) growth rate.

Self-contained: each computes only what it draws, deals its columns (one base
state each, all k of it on one assembly) over the MPI ranks round-robin and
gathers them on rank 0, and caches its arrays in the scene cache keyed by every
input. k_x grids resolve k → 0 (logarithmic from 1e-4) and include k = 0; the
plots use a logarithmic k axis (k > 0), k = 0 is in the key numbers.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fem_band.app.scenes.registry import register_custom

E = 0.9
KMAX = 3.0
#: (log points in [1e-4, 0.1], linear points in (0.1, KMAX], points along H or ν) per level
SIZES = {"coarse": (4, 6, 6), "default": (10, 20, 16), "fine": (16, 40, 32)}
H_RANGE = (5.0, 150.0)


def k_grid(level: str) -> np.ndarray:
    nlog, nlin, _ = SIZES[level]
    return np.concatenate([[0.0], np.logspace(-4, -1, nlog), np.linspace(0.1, KMAX, nlin + 1)[1:]])


def _method(ctx: Any) -> str:
    """The k_x route: fem or chebyshev (the analytic route is y-only: fem is used and the
    key numbers say so)."""
    return "chebyshev" if ctx.method == "chebyshev" else "fem"


def _column(model: str, nu: float, H: float, ks: np.ndarray, method: str, ctx: Any) -> np.ndarray:
    """Leading ω at every k of one uniform state (one assembly for all k with the FEM)."""
    from fem_band.physics.models import get_model
    from fem_band.physics.uniform import UniformState
    from fem_band.spectra.dispatch import kx_column

    st = UniformState(get_model(model), nu, H, E)
    # the batched dispatcher entry: the FEM column is one solver on one mesh for every
    # k (one assembly), the leader of each k the hint of the next
    res = {"N": ctx.N} if method == "chebyshev" else {"degree": ctx.degree, "cells": ctx.cells}
    spectra = kx_column(st, ks, 2, method, **res)
    return np.array([s.modes[0].value if s is not None and s.modes else np.nan + 0j for s in spectra])


def _dealt(ctx: Any, columns: list[Any], work: Any) -> list[Any] | None:
    """``work(column)`` for every column, round-robin over the ranks; all on rank 0."""
    mine = [(i, work(c)) for i, c in enumerate(columns) if i % ctx.comm.size == ctx.comm.rank]
    parts = ctx.comm.gather(mine, root=0)
    if not ctx.root:
        return None
    res: list[Any] = [None] * len(columns)
    for part in parts:
        for i, v in part:
            res[i] = v
    return res


def _cached(ctx: Any, quantity: str, inputs: dict[str, Any], make: Any) -> dict[str, np.ndarray] | None:
    """``make()`` (collective) through the scene cache; the arrays on rank 0."""
    from fem_band import __version__
    from fem_band.app.scenes.cache import STATS, key_of
    from fem_band.app.scenes.engine import route_digest

    # the source digest: a change of the k_x code recomputes the scene (the version alone did not)
    key = key_of({"quantity": quantity, "version": __version__, "route_source": route_digest("kx"), **inputs})
    hit = ctx.cache.load(quantity, "A", key) if ctx.root else None
    if ctx.comm.bcast(hit is not None, root=0):
        STATS["hits"] += 1 if ctx.root else 0
        return hit
    data = make()
    if ctx.root:
        STATS["misses"] += 1
        ctx.cache.save(quantity, "A", key, data)
    return data


def _plane(ctx: Any, model: str, nus: np.ndarray, Hs: np.ndarray, ks: np.ndarray) -> np.ndarray | None:
    """ω(point, k) over the points (ν_i, H_i)."""
    method = _method(ctx)
    cols = _dealt(ctx, list(zip(nus, Hs)), lambda c: _column(model, float(c[0]), float(c[1]), ks, method, ctx))
    return None if cols is None else np.array(cols)


def _uniform_compute(nu_line: float, nu_range: tuple[float, float]):
    def compute(ctx: Any) -> dict[str, Any] | None:
        ks = k_grid(ctx.level)
        n = SIZES[ctx.level][2]
        Hs = np.linspace(*H_RANGE, n)
        nus = np.linspace(*nu_range, n)
        inputs = {
            "model": "A",
            "e": E,
            "nu_line": nu_line,
            "H": Hs,
            "nu": nus,
            "kx": ks,
            "method": _method(ctx),
            "degree": ctx.degree,
            "cells": ctx.cells,
            "N": ctx.N,
        }

        def make() -> dict[str, np.ndarray] | None:
            a = _plane(ctx, "A", np.full(n, nu_line), Hs, ks)
            b = _plane(ctx, "A", nus, np.full(n, 50.0), ks)
            if a is None or b is None:
                return None
            return {"kx": ks, "H": Hs, "nu": nus, "w_H": a, "w_nu": b}

        raw = _cached(ctx, f"kx-uniform-{nu_line:g}", inputs, make)
        if raw is None:
            return None
        return {
            "kx-H plane": {"kx": raw["kx"], "H": raw["H"], "growth": raw["w_H"].real, "frequency": raw["w_H"].imag},
            "kx-nu plane": {
                "kx": raw["kx"],
                "nu": raw["nu"],
                "growth": raw["w_nu"].real,
                "frequency": raw["w_nu"].imag,
            },
        }

    return compute


def _plot_plane(ax: Any, ks: np.ndarray, y: np.ndarray, g: np.ndarray, ylabel: str, title: str) -> None:
    from fem_band.app.scenes.plotting import phase_diagram

    pos = ks > 0
    phase_diagram(ax, np.log10(ks[pos]), y, g[:, pos], title=title)
    ax.set_xlabel(r"$\log_{10} k_x$ (k in units of 1/gap)")
    ax.set_ylabel(ylabel)


def _uniform_plot(nu_line: float):
    def plot(fig: Any, data: dict[str, Any], ctx: Any) -> None:
        a, b = data["kx-H plane"], data["kx-nu plane"]
        ax1, ax2 = fig.subplots(1, 2)
        _plot_plane(ax1, a["kx"], a["H"], a["growth"], "$H$", f"model A, ν = {nu_line:g}, e = {E:g}: Re ω")
        _plot_plane(ax2, b["kx"], b["nu"], b["growth"], r"$\nu$", f"model A, H = 50, e = {E:g}: Re ω")

    return plot


def _uniform_keys(nu_line: float):
    def keys(data: dict[str, Any], ctx: Any) -> dict[str, Any]:
        out: dict[str, Any] = {"kx_method": _method(ctx)}
        if ctx.method == "analytic":
            out["note"] = "the analytic route is y-only: the FEM k_x route was used"
        for lab, yname in (("kx-H plane", "H"), ("kx-nu plane", "nu")):
            d = data[lab]
            g, ks, y = d["growth"], d["kx"], d[yname]
            stable_y = g[:, 0] < 0  # k = 0 (y-only)
            gmax_k = np.nanmax(g[:, 1:], axis=1)
            i, j = np.unravel_index(np.nanargmax(g), g.shape)
            out[lab] = {
                "growth_max": float(g[i, j]),
                "at": {yname: float(y[i]), "kx": float(ks[j])},
                "y_only_stable_but_2d_unstable": [float(v) for v in y[stable_y & (gmax_k > 0)]],
                "y_only_unstable": [float(v) for v in y[~stable_y]],
                "failed_points": int(np.count_nonzero(~np.isfinite(g))),
                "kx0_growth": [float(v) for v in g[:, 0]],
                "kx0_plus_growth": [float(v) for v in g[:, 1]],
                "kx0_plus": float(ks[1]),
            }
        return out

    return keys


# ---------------------------------------------------------------- banded
def _bands_compute(ctx: Any) -> dict[str, Any] | None:
    level = ctx.level
    Hmax = 60.0 if level == "coarse" else 125.0
    mesh = "wall12" if level == "coarse" else None
    nlog, nlin, _ = SIZES[level]
    ks = np.concatenate([[0.0], np.logspace(-4, -1, 2 * nlog), np.linspace(0.1, 5.0, nlin // 2 + 1)[1:]])
    inputs = {"model": "A", "nu": 0.5, "e": E, "Hmax": Hmax, "mesh": mesh, "kx": ks}

    def make() -> dict[str, np.ndarray] | None:
        from fem_band.banded.api import banded_branch
        from fem_band.banded.kx import scan, solver_about
        from fem_band.physics.models import get_model

        model = get_model("A")  # resolved once, passed inward
        br = banded_branch(model, 0.5, Hmax, E, mesh=mesh)  # every rank: the states live on its meshes
        states = br.states

        def work(i: int) -> np.ndarray:
            S = solver_about(states[i], model, E, mesh=mesh)
            return scan(S, ks, nev=2, refine=False).omega

        rows = _dealt(ctx, list(range(len(states))), work)
        if rows is None:
            return None
        y_only = np.array([np.nan if s.leading_eigenvalue is None else s.leading_eigenvalue.real for s in states])
        return {"H": np.array([s.H for s in states]), "kx": ks, "w": np.array(rows), "y_only": y_only}

    raw = _cached(ctx, "kx-bands-A", inputs, make)
    if raw is None:
        return None
    g = raw["w"].real
    return {
        "branch": {
            "H": raw["H"],
            "growth_2d": np.nanmax(g, axis=1),
            "kx_most_dangerous": raw["kx"][np.nanargmax(g, axis=1)],
            "growth_y_only": raw["y_only"],
            "growth_kx0_plus": g[:, 1],
        },
        "scan": {"kx": raw["kx"], "growth": g, "frequency": raw["w"].imag},
    }


def _bands_plot(fig: Any, data: dict[str, Any], ctx: Any) -> None:
    b = data["branch"]
    ax1, ax2 = fig.subplots(1, 2)
    ax1.plot(b["H"], b["growth_2d"], "r-o", ms=3, label=r"max$_{k_x}$ Re ω (2D)")
    ax1.plot(b["H"], b["growth_y_only"], "b-s", ms=3, label=r"$k_x = 0$ (y-only)")
    ax1.axhline(0.0, color="k", lw=0.8)
    ax1.set_xlabel("$H$")
    ax1.set_ylabel(r"Re $\omega$")
    ax1.set_title(r"model A, $\bar\nu$ = 0.5, e = 0.9: banded branch n = 1", fontsize=10)
    ax1.legend(fontsize=8)
    s = data["scan"]
    pos = s["kx"] > 0
    for i in np.linspace(0, len(b["H"]) - 1, min(5, len(b["H"]))).astype(int):
        ax2.semilogx(s["kx"][pos], s["growth"][i, pos], label=f"H = {b['H'][i]:.1f}")
    ax2.axhline(0.0, color="k", lw=0.8)
    ax2.set_xlabel(r"$k_x$ (1/gap)")
    ax2.set_ylabel(r"Re $\omega$ (leading; symlog, linear within $10^{-6}$)")
    ax2.set_yscale("symlog", linthresh=1e-6)
    ax2.legend(fontsize=7)


def _bands_keys(data: dict[str, Any], ctx: Any) -> dict[str, Any]:
    b = data["branch"]
    unstable = b["growth_2d"] > 0
    return {
        "H": [float(x) for x in b["H"]],
        "growth_2d": [float(x) for x in b["growth_2d"]],
        "kx_most_dangerous": [float(x) for x in b["kx_most_dangerous"]],
        "growth_y_only": [float(x) for x in b["growth_y_only"]],
        "growth_kx0_plus": [float(x) for x in b["growth_kx0_plus"]],
        "stable_2d_states": int(np.count_nonzero(~unstable)),
        "unstable_2d_states": int(np.count_nonzero(unstable)),
        "y_only_stable_states": int(np.count_nonzero(b["growth_y_only"] < 0)),
    }


def _register() -> None:
    register_custom(
        "kx-uniform-A",
        "Model A, e = 0.9: growth rate of the least-stable perturbation X(y) exp(i k_x x + ω t) "
        "in the (k_x, H) plane at ν = 0.5 and the (k_x, ν) plane at H = 50 (neutral contour 0; "
        "k_x in units of 1/gap, logarithmic axis; k_x = 0 in the key numbers).",
        _uniform_compute(0.5, (0.05, 0.8)),
        _uniform_plot(0.5),
        _uniform_keys(0.5),
        size=(11.0, 4.4),
    )
    register_custom(
        "kx-uniform-dilute",
        "Model A, e = 0.9, dilute: growth rate of the least-stable streamwise-varying "
        "perturbation in the (k_x, H) plane at ν = 0.05 (y-only: stable at every H) and the "
        "(k_x, ν) plane at H = 50 for ν in [0.01, 0.2].",
        _uniform_compute(0.05, (0.01, 0.2)),
        _uniform_plot(0.05),
        _uniform_keys(0.05),
        size=(11.0, 4.4),
    )
    register_custom(
        "kx-bands-A",
        "Model A, ν̄ = 0.5, e = 0.9: banded branch n = 1, the largest growth rate over "
        "k_x in [0, 5] of each state (2D) beside its y-only (k_x = 0) growth rate; right: "
        "Re ω(k_x) of a few states.",
        _bands_compute,
        _bands_plot,
        _bands_keys,
        size=(11.0, 4.4),
    )


_register()

"""Scene data and plots of banded states (docs/physics.md §7: fig 11; bifurcation diagrams bands-A..D).

Data functions return plain dicts (numpy arrays + key numbers); plot functions
take such a dict and a matplotlib Figure. No solver code here beyond calls to
:mod:`.api`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fem_band.banded.api import banded_branch, banded_state, branch_table, problem
from fem_band.core.errors import ConvergenceError


def fig11_data(
    model: str = "A",
    nu: float = 0.5,
    e: float = 0.9,
    Hs: tuple[float, ...] = (50.0, 75.0, 125.0),
    mode: int = 1,
    mesh: str | None = None,
    adapt: bool = False,
) -> dict[str, Any]:
    """Banded profiles ν(y), T(y), u(y) at several gaps (paper fig. 11), each with its
    resolution verdict (``resolved``, ``beta_d_change``, ``cells``)."""
    out: dict[str, Any] = {
        "model": model,
        "nu_bar": nu,
        "e": e,
        "mode": mode,
        "H": list(Hs),
        "profiles": {},
        "beta_d": [],
        "beta_d_uniform": None,
        "stable": [],
        "leading_eigenvalue": [],
        "nu_max": [],
        "T_min": [],
        "resolved": [],
        "beta_d_change": [],
        "cells": [],
    }
    for H in Hs:
        st, br = banded_state(model, nu, H, e, mode=mode, mesh=mesh, adapt=adapt)
        prof = st.disc.evaluator.profile(st.z, H=st.H)
        out["profiles"][float(H)] = {k: prof[k] for k in ("y", "nu", "T", "u")}
        out["beta_d"].append(st.beta_d)
        out["beta_d_uniform"] = st.beta_d_uniform
        out["stable"].append(st.stable)
        out["leading_eigenvalue"].append(None if st.leading_eigenvalue is None else st.leading_eigenvalue.real)
        out["nu_max"].append(st.nu_max)
        out["T_min"].append(st.T_min)
        rs = st.resolution_summary()
        out["resolved"].append(rs["resolved"])
        out["beta_d_change"].append(rs["beta_d_change"])
        out["cells"].append(st.cells)
        out["H_bifurcation"] = br.bifurcation.H
    return out


def plot_fig11(data: dict[str, Any], fig: Any) -> Any:
    axs = fig.subplots(1, 3)
    for H, p in data["profiles"].items():
        axs[0].plot(p["y"], p["nu"], label=f"H = {H:g}")
        axs[1].semilogy(p["y"], p["T"], label=f"H = {H:g}")
        axs[2].plot(p["y"], p["u"], label=f"H = {H:g}")
    for ax, lab in zip(axs, (r"$\nu$", r"$T$", r"$u$")):
        ax.set_xlabel("y")
        ax.set_ylabel(lab)
    axs[0].axhline(data["nu_bar"], color="0.6", lw=0.8, ls=":")
    axs[0].legend(fontsize="small")
    fig.suptitle(
        f"model {data['model']}, " + r"$\bar\nu$" + f" = {data['nu_bar']:g}, e = {data['e']:g}: "
        f"banded steady states (mode {data['mode']})"
    )
    return fig


def bands_data(
    model: str,
    nu: float = 0.5,
    e: float = 0.9,
    Hmax: float = 125.0,
    modes: tuple[int, ...] = (1, 2),
    mesh: str | None = None,
    adapt: bool = False,
) -> dict[str, Any]:
    """Bifurcation diagram β_d(H) of the banded branches of ``modes`` beside uniform shear.

    Per branch: H, beta_d, stable (leading eigenvalue < 0; NaN growth where the
    eigen-solver did not converge), resolved / beta_d_change / cells (the resolution
    verdict of every state, :mod:`.adapt`), folds and why it stopped. ``selected``: at
    each H of a common grid, which state (uniform or branch label) has the lowest β_d.
    """
    pb = problem(model, e, mesh, adapt=adapt)
    out: dict[str, Any] = {
        "model": model,
        "nu_bar": nu,
        "e": e,
        "Hmax": Hmax,
        "branches": {},
        "beta_d_uniform": None,
        "errors": {},
    }
    for n in modes:
        try:
            hn = pb.check(nu, n)
        except Exception as exc:  # mode never bifurcates
            out["errors"][f"n={n}"] = str(exc)
            continue
        if hn >= Hmax:
            continue
        for sign in (1,) if n % 2 else (1, -1):  # odd n: the partner is the mirror image
            label = f"n={n}" + ("" if n % 2 else f",{'+' if sign > 0 else '-'}")
            try:
                br = banded_branch(model, nu, Hmax, e, mode=n, sign=sign, mesh=mesh, adapt=adapt)
            except ConvergenceError as exc:
                out["errors"][label] = str(exc)
                continue
            tab = branch_table(br)
            tab.update(
                folds=np.array(br.folds),
                stopped=br.stopped,
                H_bifurcation=br.bifurcation.H,
                unresolved=int(br.unresolved),
            )
            out["branches"][label] = tab
            out["beta_d_uniform"] = float(tab["beta_d_uniform"][0]) if len(tab["H"]) else None
    # lowest β_d on a common H grid (uniform is always available)
    from fem_band.physics.uniform import beta_d, neutral_gap

    bu = float(beta_d(model, nu, e))
    out["beta_d_uniform"] = bu
    out["H_neutral"] = {n: float(neutral_gap(model, nu, e, n)) for n in modes}
    grid = np.linspace(1.0, Hmax, 400)
    best = np.full(grid.size, bu)
    who = np.array(["uniform"] * grid.size, dtype=object)
    for label, tab in out["branches"].items():
        H, b = tab["H"], tab["beta_d"]
        if H.size < 2:
            continue
        for i, h in enumerate(grid):  # every branch point crossing h (folds: several)
            idx = np.nonzero((H[:-1] - h) * (H[1:] - h) <= 0)[0]
            for j in idx:
                if H[j + 1] == H[j]:
                    continue
                bb = b[j] + (h - H[j]) * (b[j + 1] - b[j]) / (H[j + 1] - H[j])
                if bb < best[i]:
                    best[i], who[i] = bb, label
    out["selected"] = {"H": grid, "beta_d": best, "state": who}
    return out


def plot_bands(data: dict[str, Any], fig: Any) -> Any:
    ax = fig.subplots()
    Hmax = data["Hmax"]
    ax.axhline(data["beta_d_uniform"], color="k", lw=1.0, label="uniform")
    for label, tab in data["branches"].items():
        H, b, st = tab["H"], tab["beta_d"], tab["stable"]
        (line,) = ax.plot(H, np.where(st, b, np.nan), lw=2.0, label=f"banded {label} (stable)")
        ax.plot(
            H,
            np.where(~st, b, np.nan),
            lw=1.0,
            ls="--",
            color=line.get_color(),
            label=f"banded {label} (unstable/undetermined)",
        )
        ax.plot([tab["H_bifurcation"]], [data["beta_d_uniform"]], "o", color=line.get_color())
    ax.set_xlim(0, Hmax)
    ax.set_xlabel("H")
    ax.set_ylabel(r"$\beta_d$")
    ax.legend(fontsize="small")
    ax.set_title(f"model {data['model']}, " + r"$\bar\nu$" + f" = {data['nu_bar']:g}, e = {data['e']:g}")
    return fig


def bands_A(**kw: Any) -> dict[str, Any]:
    return bands_data("A", **kw)


def bands_B(**kw: Any) -> dict[str, Any]:
    return bands_data("B", **kw)


def bands_C(**kw: Any) -> dict[str, Any]:
    return bands_data("C", **kw)


def bands_D(**kw: Any) -> dict[str, Any]:
    return bands_data("D", **kw)


__all__ = ["bands_A", "bands_B", "bands_C", "bands_D", "bands_data", "fig11_data", "plot_bands", "plot_fig11"]


# ------------------------------------------------------------------ scene registry
def _encode(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return {"__nd__": obj.tolist(), "dtype": "object" if obj.dtype == object else str(obj.dtype)}
    if isinstance(obj, dict):
        return {str(k): _encode(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_encode(v) for v in obj]
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    if isinstance(obj, complex):
        return {"__complex__": [obj.real, obj.imag]}
    return obj


def _decode(obj: Any, *, float_keys: bool = False) -> Any:
    if isinstance(obj, dict):
        if "__nd__" in obj:
            return np.array(obj["__nd__"], dtype=object if obj["dtype"] == "object" else obj["dtype"])
        if "__complex__" in obj:
            return complex(*obj["__complex__"])
        return {
            (float(k) if float_keys and _is_number(k) else k): _decode(v, float_keys=k == "profiles")
            for k, v in obj.items()
        }
    if isinstance(obj, list):
        return [_decode(v) for v in obj]
    return obj


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _cached(ctx: Any, quantity: str, model: str, inputs: dict[str, Any], make: Any) -> dict[str, Any]:
    """``make()`` through the scene cache (keyed by every input and the package version)."""
    import json

    from fem_band import __version__
    from fem_band.app.scenes.cache import STATS, key_of

    key = key_of({"quantity": quantity, "model": model, "version": __version__, **inputs})
    hit = ctx.cache.load(quantity, model, key)
    if hit is not None:
        STATS["hits"] += 1
        return _decode(json.loads(str(hit["json"])))
    STATS["misses"] += 1
    data = make()
    ctx.cache.save(quantity, model, key, {"json": np.array(json.dumps(_encode(data)))})
    return _decode(json.loads(json.dumps(_encode(data))))


#: bifurcation diagrams computed with adaptive refinement at the full level (B: the interior
#: layer at ν_f below the fold is not resolved by the graded meshes; docs/measurements.md §7)
ADAPTIVE_SCENES = ("B",)


def _mesh_for(ctx: Any) -> str | None:
    return "wall12" if ctx.level == "coarse" else None


def _fig11_compute(ctx: Any) -> dict[str, Any] | None:
    if not ctx.root:
        return None
    mesh = _mesh_for(ctx)
    raw = _cached(
        ctx,
        "fig11",
        "A",
        {"nu": 0.5, "e": 0.9, "H": [50.0, 75.0, 125.0], "mesh": mesh, "verdict": 1},
        lambda: fig11_data("A", 0.5, 0.9, (50.0, 75.0, 125.0), 1, mesh),
    )
    out: dict[str, Any] = {"raw": raw}
    for H, p in raw["profiles"].items():
        out[f"H{H:g}"] = {k: np.asarray(v) for k, v in p.items()}
    return out


def _fig11_keys(data: dict[str, Any], ctx: Any) -> dict[str, Any]:
    raw = data["raw"]
    return {
        "H": raw["H"],
        "beta_d": raw["beta_d"],
        "beta_d_uniform": raw["beta_d_uniform"],
        "H_bifurcation": raw["H_bifurcation"],
        "nu_max": raw["nu_max"],
        "T_min": raw["T_min"],
        "stable": raw["stable"],
        "resolved": raw["resolved"],
        "beta_d_change": raw["beta_d_change"],
        "cells": raw["cells"],
        "mesh": _mesh_for(ctx) or "default",
    }


def _bands_compute(model: str):
    def compute(ctx: Any) -> dict[str, Any] | None:
        if not ctx.root:
            return None
        mesh = _mesh_for(ctx)
        Hmax = 60.0 if ctx.level == "coarse" else 125.0
        # adaptive at the full level only: the coarse preview (wall12, Hmax = 60) stays cheap
        # (B adaptive there: ~35 s) and its unresolved states are counted in the key numbers
        adapt = model in ADAPTIVE_SCENES and ctx.level != "coarse"
        raw = _cached(
            ctx,
            "bands",
            model,
            {"nu": 0.5, "e": 0.9, "Hmax": Hmax, "mesh": mesh, "verdict": 1, "adapt": adapt},
            lambda: bands_data(model, 0.5, 0.9, Hmax, (1, 2), mesh, adapt),
        )
        out: dict[str, Any] = {"raw": raw}
        for label, tab in raw["branches"].items():
            out[f"branch {label}"] = {k: np.asarray(tab[k], dtype=float) for k in ("H", "beta_d")}
        return out

    return compute


def _bands_keys(data: dict[str, Any], ctx: Any) -> dict[str, Any]:
    raw = data["raw"]
    sel = raw["selected"]
    states = list(dict.fromkeys(str(s) for s in sel["state"]))
    keys: dict[str, Any] = {
        "beta_d_uniform": raw["beta_d_uniform"],
        "H_neutral": raw["H_neutral"],
        "errors": raw["errors"],
        "lowest_beta_d_states": states,
    }
    for label, tab in raw["branches"].items():
        b = np.asarray(tab["beta_d"], dtype=float)
        keys[f"branch {label}"] = {
            "H_bifurcation": tab["H_bifurcation"],
            "H_end": float(np.asarray(tab["H"])[-1]),
            "beta_d_min": float(np.nanmin(b)) if b.size else None,
            "folds": np.asarray(tab["folds"], dtype=float).tolist(),
            "stopped": tab["stopped"],
            "states": int(b.size),
            "unresolved_states": int(tab["unresolved"]),
            "max_beta_d_change": float(np.nanmax(tab["beta_d_change"])) if b.size else None,
            "max_cells": int(np.max(tab["cells"])) if b.size else None,
        }
    return keys


def _register_scenes() -> None:
    from fem_band.app.scenes.registry import register_custom

    register_custom(
        "fig11",
        "Model A, ν̄ = 0.5, e = 0.9: banded steady profiles ν(y), T(y), u(y) at "
        "H = 50, 75, 125 (mode n = 1), from the bifurcation point by continuation.",
        _fig11_compute,
        lambda fig, data, ctx: plot_fig11(data["raw"], fig),
        _fig11_keys,
        size=(11.0, 3.8),
    )
    for model in ("A", "B", "C", "D"):
        register_custom(
            f"bands-{model}",
            f"Model {model}, ν̄ = 0.5, e = 0.9: bifurcation diagram β_d(H) of the banded "
            "branches n = 1, 2 beside uniform shear (solid: stable, dashed: unstable or "
            "undetermined); the key numbers say which state has the lowest β_d.",
            _bands_compute(model),
            lambda fig, data, ctx: plot_bands(data["raw"], fig),
            _bands_keys,
            size=(7.0, 4.8),
        )


_register_scenes()

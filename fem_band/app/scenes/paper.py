"""The rest of the paper as scenes: the two-lobe model (§5.1), Loose–Hess (§5.3) and
a phase diagram of any model.

* ``two-lobe``: growth-rate contours of the two-lobe model A_chip (χ^p of (2.20) in
  every coefficient) at e = 0.9, its ν grid refined around ν_f where the neutral
  contour jumps;
* ``loose-hess``: the Loose–Hess critical densities ν_cr(n) against the rate index
  n for models A–D, with the side where the criterion holds shaded;
* ``phase-MODEL``: growth-rate contours in (H, ν) of any registered model (user
  models included) with the closed-form neutral curve, stationary and travelling
  unstable regions marked -- made on demand by :func:`phase_scene` (``fem-band
  scene phase --model NAME [--e E] [--param K=V]``); the diagrams the paper
  omits (A0, B, D, B_d, B^κ_d) are registered for the gallery.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from fem_band.app.scenes.catalog import CURVE_SIZES, H_RANGE, NU_LOW, NU_TOP, PHASE_SIZES, phase_key_numbers
from fem_band.app.scenes.engine import Context, Criterion, NeutralCurve, StabilityGrid, model_of
from fem_band.app.scenes.plotting import phase_diagram
from fem_band.app.scenes.registry import _SCENES, Scene, register, register_custom
from fem_band.core.errors import InputError

E = 0.9
#: |Im ω| above this fraction of |ω| marks a travelling (not stationary) mode
TRAVELLING_RTOL = 1e-8
#: the omitted diagrams of the paper, in the gallery
GALLERY = ("A0", "B", "D", "Bd", "Bkd")
Params = tuple[tuple[str, Any], ...]


def _level(ctx: Context) -> int:
    return 1 if ctx.method == "analytic" else 0


def phase_axes(ctx: Context, model: str, params: Params = (), refine: tuple[float, float] | None = None) -> Any:
    """(ν, H) grids of a phase diagram (sizes of catalog.PHASE_SIZES), ν up to the
    model's limit; ``refine``: an extra band of ν points (half as many again)."""
    n_nu, n_H = PHASE_SIZES[ctx.level][_level(ctx)]
    top = min(NU_TOP, model_of(model, params).nu_limit - 5e-3)
    nu = np.linspace(NU_LOW, top, n_nu)
    if refine is not None:
        nu = np.union1d(nu, np.linspace(*refine, max(5, n_nu // 2)))
    H = np.linspace(*H_RANGE, n_H)
    return tuple(float(x) for x in nu), tuple(float(x) for x in H)


def curve_axis(ctx: Context, model: str, params: Params = ()) -> tuple[float, ...]:
    top = model_of(model, params).nu_limit
    return tuple(float(x) for x in np.linspace(0.005, top * (1 - 1e-4), CURVE_SIZES[ctx.level]))


def _requests(model: str, e: float, params: Params, refine: tuple[float, float] | None = None) -> Any:
    def req(ctx: Context) -> dict[str, Any]:
        nu, H = phase_axes(ctx, model, params, refine)
        curve = curve_axis(ctx, model, params)
        return {
            "grid": StabilityGrid(model, e, params=params, nu=nu, H=H),
            "criterion": Criterion(model, e, params=params, nu=curve),
            "neutral": NeutralCurve(model, e, params=params, nu=curve, nmax=1),
        }

    return req


def regions(growth: np.ndarray, frequency: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Masks of the unstable points whose least-stable mode is stationary / travelling."""
    uns = np.isfinite(growth) & (growth > 0)
    trav = uns & (np.abs(frequency) > TRAVELLING_RTOL * np.hypot(growth, frequency))
    return uns & ~trav, trav


def _draw_phase(fig: Any, data: dict[str, Any], title: str, nu_marks: tuple[float, ...] = ()) -> Any:
    from matplotlib.patches import Patch

    g = data["grid"]
    H, nu, G = g["H"], g["nu"], g["growth"]
    n = data["neutral"]
    h1 = n["H_n"][0]
    ok = np.isfinite(h1) & (h1 <= H_RANGE[1])
    overlay = [(np.where(ok, h1, np.nan), n["nu"], "stationary neutral curve (5.1), n = 1")] if ok.any() else []
    ax = fig.add_subplot(111)
    phase_diagram(ax, H, nu, G, overlay=overlay, title=title)
    _, trav = regions(G, g["frequency"])
    handles = []
    if trav.any():
        ax.contourf(H, nu, trav.astype(float), levels=[0.5, 1.5], colors="none", hatches=["////"])
        handles.append(Patch(facecolor="#f6c9b0", hatch="////", edgecolor="k", label="unstable, travelling"))
    if (np.isfinite(G) & (G > 0) & ~trav).any():
        handles.append(Patch(facecolor="#f6c9b0", edgecolor="none", label="unstable, stationary"))
    for v in nu_marks:
        ax.axhline(v, color="0.3", lw=0.7, ls=":")
        ax.annotate(rf"$\nu_f$ = {v:g}", (H.max(), v), xytext=(-40, 3), textcoords="offset points", fontsize=7)
    for c in data["criterion"]["nu_cr"]:
        ax.axhline(float(c), color="r", lw=0.7, ls="--")
    if handles:
        extra, _ = ax.get_legend_handles_labels()
        ax.legend(handles=list(extra) + handles, loc="lower right", fontsize=7, framealpha=0.8)
    return ax


def _phase_keys(e: float):
    def keys(data: dict[str, Any], ctx: Context) -> dict[str, Any]:
        out = phase_key_numbers(data, ctx)
        g = data["grid"]
        stat, trav = regions(g["growth"], g["frequency"])
        out["e"] = e
        out["stationary_unstable_points"] = int(stat.sum())
        out["travelling_unstable_nu_range"] = (
            [float(g["nu"][np.any(trav, axis=1)].min()), float(g["nu"][np.any(trav, axis=1)].max())]
            if trav.any()
            else None
        )
        return out

    return keys


def phase_name(model: str, e: float = E, params: Params = ()) -> str:
    """``phase-MODEL``, with ``-eE`` when e ≠ 0.9 and ``-K=V`` per parameter."""
    name = f"phase-{model}" + ("" if e == E else f"-e{e:g}")
    return name + "".join(f"-{k}={v}" for k, v in params)


def phase_scene(model: str, e: float = E, params: Params = ()) -> str:
    """Register (once) the phase diagram of ``model`` at ``e`` with ``params``; its name.

    The model is resolved now, so a bad name, parameter or e is an InputError here."""
    from fem_band.physics.models import _check_e, model_descriptions

    m = model_of(model, params)
    what = model_descriptions().get(model) or m.describe()
    e = _check_e(e)
    name = phase_name(model, e, params)
    if name in _SCENES:
        return name
    ptxt = "".join(f", {k} = {v}" for k, v in params)
    caption = (
        f"Model {model} ({what}{ptxt}): contours of the least-stable growth rate in the (H, ν) "
        f"plane at e = {e:g}; shaded: unstable, hatched: the least-stable mode travels (Im ω ≠ 0); "
        "dashed black: closed-form stationary neutral curve (5.1), red: ν_cr."
    )

    def plot(fig: Any, data: dict[str, Any], ctx: Context) -> None:
        _draw_phase(fig, data, f"model {model}{ptxt}: least-stable growth rate, e = {e:g}")

    register(
        Scene(
            name,
            caption,
            plot,
            _phase_keys(e),
            requests=_requests(model, e, params),
            stability=True,
            tags=(model,),
        )
    )
    return name


for _m in GALLERY:
    phase_scene(_m)


# ============================================================== two lobes
TWO_LOBE = "A_chip"
NU_F_BAND = (0.68, 0.73)
#: the gap at which the key numbers count the lobes (between the ~40 of the flanks and the peak ~72)
LOBE_H = 55.0


def _two_lobe_plot(fig: Any, data: dict[str, Any], ctx: Context) -> None:
    from fem_band.physics.models import NU_F

    _draw_phase(
        fig,
        data,
        r"two-lobe model ($\chi^p$ in every coefficient): growth rate, e = 0.9",
        nu_marks=(NU_F,),
    )


def _runs(mask: np.ndarray) -> int:
    m = np.asarray(mask, dtype=int)
    return int(np.sum(np.diff(np.concatenate([[0], m])) == 1))


def _two_lobe_keys(data: dict[str, Any], ctx: Context) -> dict[str, Any]:
    from fem_band.physics.models import NU_F
    from fem_band.physics.uniform import neutral_gap

    out = _phase_keys(E)(data, ctx)
    nu = np.linspace(0.6, 0.8, 4001)
    h = np.asarray(neutral_gap(TWO_LOBE, nu, E, 1))
    i = int(np.nanargmax(h))
    g = data["grid"]
    j = int(np.argmin(np.abs(g["H"] - LOBE_H)))
    col = g["growth"][:, j] > 0
    out["two_lobes"] = {
        "H1_peak": float(h[i]),
        "nu_at_H1_peak": float(nu[i]),
        "H1_at_nu_f_minus_0.02": float(neutral_gap(TWO_LOBE, NU_F - 0.02, E, 1)),
        "H1_at_nu_f_plus_0.02": float(neutral_gap(TWO_LOBE, NU_F + 0.02, E, 1)),
        "stable_window_at_H": LOBE_H,
        "stable_window_nu_closed_form": [float(nu[h > LOBE_H].min()), float(nu[h > LOBE_H].max())],
        "unstable_nu_runs_on_grid_at_H": {"H": float(g["H"][j]), "runs": _runs(col)},
    }
    return out


register(
    Scene(
        "two-lobe",
        "Two-lobe model (paper §5.1: χ^p of (2.20) as the contact value of every transport "
        "coefficient) at e = 0.9: growth-rate contours in the (H, ν) plane. The neutral contour "
        "jumps at ν = ν_f (dotted): the closed-form H_1(ν) rises from ~40 to 71.7 in a window "
        "of width ~0.03, so below H ≈ 72 the instability has two lobes.",
        _two_lobe_plot,
        _two_lobe_keys,
        requests=_requests(TWO_LOBE, E, (), refine=NU_F_BAND),
        stability=True,
        tags=(TWO_LOBE,),
    )
)


# ============================================================ Loose–Hess
LH_MODELS = ("A", "B", "C", "D")
LH_SIZES = {"coarse": (24, 200), "default": (80, 600), "fine": (200, 1500)}
LH_N = (0.2, 5.0)
LH_TICKS = (0.2, 0.5, 1.0, 2.0, 5.0)


def _lh_compute(ctx: Context) -> dict[str, dict[str, np.ndarray]] | None:
    from fem_band.physics.loose_hess import index_terms, nu_cr_of_index
    from fem_band.physics.uniform import critical_densities

    if not ctx.root:
        return None
    n_n, n_nu = LH_SIZES[ctx.level]
    ns = np.unique(np.concatenate([np.geomspace(*LH_N, n_n), [0.5, 1.0, 2.0]]))
    out = {}
    for m in LH_MODELS:
        lim = model_of(m).nu_limit
        roots = nu_cr_of_index(m, ns, E)
        k = max(1, max(len(r) for r in roots))
        R = np.full((ns.size, k), np.nan)
        for i, r in enumerate(roots):
            R[i, : len(r)] = r
        nu = np.linspace(1e-3, lim * (1 - 1e-4), n_nu)
        holds = np.array([np.sum(index_terms(m, nu, E, float(n)), axis=0) > 0 for n in ns])
        out[m] = {
            "n": ns,
            "nu_cr": R,
            "nu": nu,
            "holds": holds,
            "nu_cr_dynamic_friction": np.asarray(critical_densities(m, E), dtype=float),
        }
    return out


def _lh_plot(fig: Any, data: dict[str, Any], ctx: Context) -> None:
    for k, m in enumerate(LH_MODELS):
        ax = fig.add_subplot(2, 2, k + 1)
        d = data[m]
        ax.contourf(d["n"], d["nu"], d["holds"].T.astype(float), levels=[0.5, 1.5], colors=["#f6c9b0"])
        for j in range(d["nu_cr"].shape[1]):
            ax.plot(d["n"], d["nu_cr"][:, j], "k.", ms=2.5)
        ax.axvline(1.0, color="0.5", lw=0.6, ls=":")
        for c in d["nu_cr_dynamic_friction"]:
            ax.plot([1.0], [c], "ro", mfc="none", ms=6)
        ax.set_xscale("log")
        ax.set_xticks(LH_TICKS, [f"{t:g}" for t in LH_TICKS])
        ax.minorticks_off()
        ax.set_xlim(*LH_N)
        ax.set_ylim(0, float(d["nu"].max()))
        ax.set_title(f"model {m}", fontsize=9)
        ax.set_xlabel("rate index $n$", fontsize=8)
        ax.set_ylabel(r"$\nu$", fontsize=8)
        ax.tick_params(labelsize=7)
    fig.suptitle(
        "Loose–Hess (5.16), e = 0.9: ν_cr(n) (dots), criterion holds (shaded);\n"
        "circles at n = 1: ν_cr of the dynamic-friction criterion dβ_d/dν > 0",
        fontsize=9,
    )


def _lh_keys(data: dict[str, Any], ctx: Context) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for m in LH_MODELS:
        d = data[m]
        at = {}
        for n in (0.5, 1.0, 2.0):
            i = int(np.argmin(np.abs(d["n"] - n)))
            at[f"{n:g}"] = [float(x) for x in d["nu_cr"][i] if math.isfinite(x)]
        ref = [float(x) for x in d["nu_cr_dynamic_friction"]]
        diff = [abs(a - b) for a, b in zip(at["1"], ref)] if len(at["1"]) == len(ref) else None
        out[m] = {
            "nu_cr_at_n": at,
            "nu_cr_dynamic_friction": ref,
            "n1_max_abs_difference": (max(diff) if diff else 0.0) if diff is not None else None,
        }
    return {"models": out, "n_range": list(LH_N)}


register_custom(
    "loose-hess",
    "Loose–Hess criterion (paper §5.3) for models A–D at e = 0.9: the critical densities "
    "ν_cr(n) of p⁰_yx dp⁰_yy/dν ≤ (2n/(n+1)) p⁰_yy dp⁰_yx/dν against the rate index n "
    "(n < 1 shear-thinning, n > 1 shear-thickening), shaded where it holds; at n = 1 (Bagnold) "
    "it is the dynamic-friction criterion (circles).",
    _lh_compute,
    _lh_plot,
    _lh_keys,
    size=(7.0, 6.0),
)


def params_of(items: list[str] | None) -> Params:
    """``--param KEY=VALUE`` items as a tuple (numbers as floats), in the order given."""
    out: list[tuple[str, Any]] = []
    for item in items or []:
        if "=" not in item:
            raise InputError(f"param = {item!r} is not of the form KEY=VALUE")
        k, v = item.split("=", 1)
        try:
            out.append((k, float(v)))
        except ValueError:
            out.append((k, v))
    return tuple(out)


def check_phase_args(name: str | None, model: str | None, e: Any, params: list[str] | None) -> None:
    """--model/--param/--e belong to ``scene phase``; ``phase`` needs --model."""
    if name == "phase" and not model:
        raise InputError("model is required for scene phase: fem-band scene phase --model NAME")
    if name != "phase" and (model or params or e is not None):
        raise InputError("--model/--e/--param apply to scene phase only")


__all__ = ["GALLERY", "check_phase_args", "params_of", "phase_axes", "phase_name", "phase_scene", "regions"]

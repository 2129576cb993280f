"""The Landau map (docs/landau.md): super- or subcritical banding along the neutral curve.

* ``landau-map``: for models A, B, C, D (e = 0.9) the first Landau coefficient a3 of
  mode 1 at H = H_1(ν) along the neutral curve (symlog axis; a3 < 0 supercritical,
  a3 > 0 subcritical) with the densities where it changes sign marked; right: the
  threshold max|ν'| = ν̄ A_th above which the linearly stable flow at H = 0.95 H_1
  bands, where the bifurcation is subcritical.
* ``landau-map-MODEL[-eE][-K=V…]`` (:func:`landau_scene`, ``scene landau-map --model M
  [--e E] [--param K=V]``): the same for any registered model, named as exactly as its
  cache key (every number by its shortest round-trip repr, as ``scene phase`` names).

Points are dealt over the MPI ranks round-robin and cached in the scene cache keyed by
every input; a point whose expansion does not converge is NaN (counted in the key
numbers), never a guess.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fem_band.app.scenes.registry import _SCENES, exact, register_custom

Params = tuple[tuple[str, Any], ...]
#: one curve of the map: (label, model name, e, parameters)
Case = tuple[str, str, float, Params]

E = 0.9
MODELS = ("A", "B", "C", "D")
#: points along ν per level
POINTS = {"coarse": 8, "default": 24, "fine": 48}
#: the stable side where the threshold is shown: H = STABLE_SIDE · H_1
STABLE_SIDE = 0.95
NU_LOW = 0.25


def _nus(model: Any, level: str) -> np.ndarray:
    """The densities of a curve: NU_LOW to 0.02 below the model's limit (name or instance)."""
    from fem_band.physics.models import get_model

    top = float(get_model(model).nu_limit) - 0.02
    return np.linspace(NU_LOW, top, POINTS[level])


def _point(model: Any, nu: float, e: float = E) -> tuple[float, float, float, float, float]:
    """(H_1, a3 at H_1, c at H_1, ν̄ A_th at STABLE_SIDE · H_1, travelling), NaN where not
    defined. Where a travelling pair carries mode 1's slow dynamics at H_1 the expansion is
    the Hopf normal form (docs/landau.md): its Re a3 and Re c (the sign of Re a3 tells
    super- from subcritical), travelling = 1 (0 for the stationary expansion); its
    threshold only from the Hopf normal form at STABLE_SIDE · H_1 as well."""
    from fem_band.banded.hopf import HopfResult
    from fem_band.banded.landau import landau
    from fem_band.core.errors import ConvergenceError
    from fem_band.physics.uniform import neutral_gap

    Hn = float(neutral_gap(model, nu, e, 1))
    if not np.isfinite(Hn):
        return (np.nan, np.nan, np.nan, np.nan, np.nan)
    try:
        r = landau(model, nu, Hn, e, order=3)
        hopf = isinstance(r, HopfResult)
        a3, c = float(np.real(r.a3)), float(np.real(r.c))
        th = np.nan
        if a3 > 0:
            rs = landau(model, nu, STABLE_SIDE * Hn, e, order=3)
            same = isinstance(rs, HopfResult) == hopf
            th = nu * rs.amplitude_threshold if (same and rs.amplitude_threshold is not None) else np.nan
    except ConvergenceError:
        return (Hn, np.nan, np.nan, np.nan, np.nan)
    return (Hn, a3, c, th, float(hopf))


def _compute(ctx: Any) -> dict[str, Any] | None:
    """The default map: models A–D at e = 0.9."""
    return _compute_cases(ctx, [(m, m, E, ()) for m in MODELS])


def _compute_cases(ctx: Any, cases: list[Case]) -> dict[str, Any] | None:
    """``{label: arrays}`` on rank 0 of every case, each cached under a key holding its
    model, e and parameters (a case without parameters keys as the A–D map always has)."""
    from fem_band import __version__
    from fem_band.app.scenes.cache import STATS, key_of
    from fem_band.app.scenes.engine import model_of, route_digest

    out: dict[str, Any] = {}
    for label, name, e, params in cases:
        model = model_of(name, params)
        nus = _nus(model, ctx.level)
        inputs = {"quantity": "landau-map", "version": __version__, "model": name, "e": e, "nu": nus}
        inputs["route_source"] = route_digest("landau")  # recomputed when the expansion's code changes
        if params:
            inputs["params"] = [list(kv) for kv in params]
        key = key_of(inputs)
        hit = ctx.cache.load("landau-map", name, key) if ctx.root else None
        if ctx.comm.bcast(hit is not None, root=0):
            STATS["hits"] += 1 if ctx.root else 0
            data = hit
        else:
            mine = [(i, _point(model, float(nu), e)) for i, nu in enumerate(nus) if i % ctx.comm.size == ctx.comm.rank]
            parts = ctx.comm.gather(mine, root=0)
            data = None
            if ctx.root:
                rows = np.full((nus.size, 5), np.nan)
                for part in parts:
                    for i, v in part:
                        rows[i] = v
                data = {
                    "nu": nus,
                    "H1": rows[:, 0],
                    "a3": rows[:, 1],
                    "c": rows[:, 2],
                    "threshold": rows[:, 3],
                    "travelling": rows[:, 4],
                }
                STATS["misses"] += 1
                ctx.cache.save("landau-map", name, key, data)
        if ctx.root:
            out[label] = data
    return out if ctx.root else None


def sign_changes(nu: np.ndarray, a3: np.ndarray) -> list[float]:
    """Densities where a3 changes sign between neighbouring finite points (linear interpolation)."""
    out = []
    for i in range(nu.size - 1):
        a, b = a3[i], a3[i + 1]
        if np.isfinite(a) and np.isfinite(b) and a * b < 0:
            out.append(float(nu[i] - a * (nu[i + 1] - nu[i]) / (b - a)))
    return out


def _plot(fig: Any, data: dict[str, Any], ctx: Any) -> None:
    _draw(fig, data, f"first Landau coefficient of mode 1, e = {E:g}")


def _draw(fig: Any, data: dict[str, Any], title: str) -> None:
    ax1, ax2 = fig.subplots(1, 2)
    for model, d in data.items():
        (line,) = ax1.plot(d["nu"], d["a3"], "-o", ms=3, label=f"model {model}")
        for x in sign_changes(d["nu"], d["a3"]):
            ax1.axvline(x, color=line.get_color(), lw=0.6, ls=":")
        tr = np.asarray(d.get("travelling", np.zeros_like(d["a3"]))) == 1.0
        if tr.any():  # Re a3 of the Hopf normal form (mode 1 travelling at H_1)
            ax1.plot(d["nu"][tr], d["a3"][tr], "s", mfc="none", ms=7, color=line.get_color(), label="Re a3, travelling")
        ax2.semilogy(d["nu"], d["threshold"], "-o", ms=3, color=line.get_color(), label=f"model {model}")
    ax1.axhline(0.0, color="k", lw=0.8)
    ax1.set_yscale("symlog", linthresh=1e-4)
    ax1.set_xlabel(r"$\bar\nu$")
    ax1.set_ylabel(r"$a_3$ at $H = H_1(\bar\nu)$ (> 0: subcritical)")
    ax1.set_title(title, fontsize=10)
    ax1.legend(fontsize=8)
    ax2.set_xlabel(r"$\bar\nu$")
    ax2.set_ylabel(rf"threshold max$|\nu'|$ at $H = {STABLE_SIDE:g} H_1$")
    ax2.set_title("finite-amplitude banding of a stable flow", fontsize=10)
    ax2.legend(fontsize=8)


def _keys(data: dict[str, Any], ctx: Any) -> dict[str, Any]:
    return _curve_keys(data, {"e": E, "stable_side": STABLE_SIDE})


def _curve_keys(data: dict[str, Any], head: dict[str, Any]) -> dict[str, Any]:
    """``head`` and, per curve, a3 and its kind at every ν̄, the sign changes, the
    thresholds and the points whose expansion failed."""
    out = dict(head)
    for model, d in data.items():
        a3 = d["a3"]
        ok = np.isfinite(a3)
        tr = np.asarray(d.get("travelling", np.zeros_like(a3))) == 1.0
        out[model] = {
            "nu": [float(x) for x in d["nu"]],
            "a3": [float(x) for x in a3],
            "kind": ["none" if not f else ("subcritical" if x > 0 else "supercritical") for x, f in zip(a3, ok)],
            "sign_changes_nu": sign_changes(d["nu"], a3),
            "threshold_nu_amplitude": [float(x) for x in d["threshold"]],
            "failed_points": int(np.count_nonzero(np.isfinite(d["H1"]) & ~ok)),
            "travelling": [bool(x) for x in tr],
            "travelling_points": int(np.count_nonzero(tr)),
        }
    return out


register_custom(
    "landau-map",
    "Models A–D, e = 0.9: the first Landau coefficient a3 of mode 1 along the neutral curve "
    "H_1(ν) (a3 < 0 supercritical, > 0 subcritical; dotted: sign changes) and, where subcritical, "
    f"the threshold density amplitude above which the linearly stable flow at H = {STABLE_SIDE:g} H_1 bands.",
    _compute,
    _plot,
    _keys,
    size=(11.0, 4.4),
)


def landau_name(model: str, e: float = E, params: Params = ()) -> str:
    """``landau-map-MODEL``, with ``-eE`` when e ≠ 0.9 and ``-K=V`` per parameter."""
    name = f"landau-map-{model}" + ("" if e == E else f"-e{exact(e)}")
    return name + "".join(f"-{k}={exact(v)}" for k, v in params)


def landau_scene(model: str, e: float = E, params: Params = ()) -> str:
    """Register (once) the Landau map of ``model`` at ``e`` with ``params``; its name.

    The model is resolved now, so a bad name, parameter or e is an InputError here,
    before any computation."""
    from fem_band.app.scenes.engine import model_of
    from fem_band.physics.models import _check_e, model_descriptions

    m = model_of(model, params)
    what = model_descriptions().get(model) or m.describe()
    e = _check_e(e)
    name = landau_name(model, e, params)
    if name in _SCENES:
        return name
    ptxt = "".join(f", {k} = {exact(v)}" for k, v in params)
    case: Case = (model, model, e, params)

    def compute(ctx: Any) -> dict[str, Any] | None:
        return _compute_cases(ctx, [case])

    def plot(fig: Any, data: dict[str, Any], ctx: Any) -> None:
        _draw(fig, data, f"model {model}{ptxt}: first Landau coefficient of mode 1, e = {exact(e)}")

    def keys(data: dict[str, Any], ctx: Any) -> dict[str, Any]:
        head = {"model": model, "e": e, "params": [list(kv) for kv in params], "stable_side": STABLE_SIDE}
        return _curve_keys(data, head)

    register_custom(
        name,
        f"Model {model} ({what}{ptxt}), e = {exact(e)}: the first Landau coefficient a3 of mode 1 "
        "along the neutral curve H_1(ν) (a3 < 0 supercritical, > 0 subcritical; dotted: sign changes) "
        f"and, where subcritical, the threshold density amplitude above which the linearly stable flow "
        f"at H = {STABLE_SIDE:g} H_1 bands.",
        compute,
        plot,
        keys,
        size=(11.0, 4.4),
    )
    return name


__all__ = ["MODELS", "landau_name", "landau_scene", "sign_changes"]

"""The rest of the paper as scenes: the two-lobe model (§5.1), Loose–Hess (§5.3) and
a phase diagram of any model.

* ``two-lobe``: growth-rate contours of the two-lobe model A_chip (χ^p of (2.20) in
  every coefficient) at e = 0.9, its ν grid refined around ν_f where the neutral
  contour peaks (the paper's "discontinuity");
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
from fem_band.app.scenes.engine import Context, model_of
from fem_band.app.scenes.plotting import phase_diagram
from fem_band.app.scenes.registry import _SCENES, Scene, exact, register, register_custom
from fem_band.app.scenes.requests import Criterion, NeutralCurve, StabilityGrid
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
    """``phase-MODEL``, with ``-eE`` when e ≠ 0.9 and ``-K=V`` per parameter, every
    number written exactly (:func:`exact`)."""
    name = f"phase-{model}" + ("" if e == E else f"-e{exact(e)}")
    return name + "".join(f"-{k}={exact(v)}" for k, v in params)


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
    ptxt = "".join(f", {k} = {exact(v)}" for k, v in params)
    caption = (
        f"Model {model} ({what}{ptxt}): contours of the least-stable growth rate in the (H, ν) "
        f"plane at e = {exact(e)}; shaded: unstable, hatched: the least-stable mode travels (Im ω ≠ 0); "
        "dashed black: closed-form stationary neutral curve (5.1), red: ν_cr."
    )

    def plot(fig: Any, data: dict[str, Any], ctx: Context) -> None:
        _draw_phase(fig, data, f"model {model}{ptxt}: least-stable growth rate, e = {exact(e)}")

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
        "coefficient) at e = 0.9: growth-rate contours in the (H, ν) plane. What the paper calls a "
        "discontinuity of the neutral contour at ν = ν_f (dotted) is a narrow peak: the closed-form "
        "H_1(ν) rises from ~40 on both sides to 71.7 at ν = 0.7045 (above 55 only for "
        "0.697 < ν < 0.712), so below H ≈ 72 the instability has two lobes (docs/findings.md §3).",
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
        model = model_of(m)  # resolved once, passed inward
        lim = model.nu_limit
        roots = nu_cr_of_index(model, ns, E)
        k = max(1, max(len(r) for r in roots))
        R = np.full((ns.size, k), np.nan)
        for i, r in enumerate(roots):
            R[i, : len(r)] = r
        nu = np.linspace(1e-3, lim * (1 - 1e-4), n_nu)
        holds = np.array([np.sum(index_terms(model, nu, E, float(n)), axis=0) > 0 for n in ns])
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


# ============================================ growing travelling pair of C and D
TRAVELLING_MODELS = ("C", "D")
#: gaps of the curves; the checks on three routes at (model, ν, H)
TRAVELLING_H = (100.0, 200.0, 1000.0)
TRAVELLING_CHECKS = (("C", 0.70, 100.0), ("D", 0.709, 200.0))
TRAVELLING_NU = (0.69, 0.7099)


def travelling_pair(model: str, nu: float, H: float, e: float = E, n: int = 1) -> complex | None:
    """The upper member of mode n's travelling pair (analytical route), None if that pair is real."""
    from fem_band.spectra.analytic import mode_eigenvalues

    w = mode_eigenvalues(model, nu, H, e, n)
    t = [complex(x) for x in w if x.imag > 1e-10 * abs(x)]
    return t[0] if t else None


def large_gap_threshold(model: str, e: float = E) -> float:
    """ν where the large-H growth d K² of the travelling pair (3.12) changes sign (d = 0)."""
    from scipy.optimize import brentq

    from fem_band.spectra.asymptotic import expansion_coefficients

    def d(q: float) -> float:
        c = expansion_coefficients(model, q, e)
        lam = c["lam"]
        return float(np.real(c["A10"] / (2 * lam**2) - c["A20"] / (2 * lam) + c["A00"] / (2 * c["A10"])))

    return float(brentq(d, *TRAVELLING_NU, xtol=1e-13))


def travelling_threshold(model: str, H: float, e: float = E) -> float:
    """Lower edge of the window of ν in which the n = 1 travelling pair grows at gap H:
    the smallest ν of TRAVELLING_NU with Re ω > 0 (NaN: none); the upper edge is
    :func:`travelling_upper_edge`."""
    from scipy.optimize import brentq

    nus = np.linspace(*TRAVELLING_NU, 400)
    g = np.array([np.nan if (w := travelling_pair(model, q, H, e)) is None else w.real for q in nus])
    up = np.flatnonzero(g > 0)
    if up.size == 0 or up[0] == 0:
        return math.nan
    i = int(up[0])

    def f(q: float) -> float:
        w = travelling_pair(model, q, H, e)
        return -1.0 if w is None else w.real

    return float(brentq(f, nus[i - 1], nus[i], xtol=1e-12))


def travelling_upper_edge(model: str, H: float, lower: float, e: float = E) -> float:
    """Largest ν below the model's limit density ν_μ at which the n = 1 travelling pair
    still grows at gap H, above its onset ``lower`` (:func:`travelling_threshold`): the
    pair grows in a window, not above a density, and the window's upper edge tends to
    ν_μ as H grows (≈ ν_μ − 1e-6 at H = 1000). Searched on points geometric in ν_μ − ν,
    then by brentq on Re ω (NaN: no sign change of Re ω with the pair complex on both
    sides)."""
    from scipy.optimize import brentq

    lim = float(model_of(model).nu_limit)
    if not math.isfinite(lower):
        return math.nan
    q = lim - (lim - lower) * np.geomspace(0.5, 1e-12, 400)

    def f(x: float) -> float:
        w = travelling_pair(model, x, H, e)
        return math.nan if w is None else w.real

    g = np.array([f(x) for x in q])
    down = np.flatnonzero((g[:-1] > 0) & (g[1:] < 0))  # both finite: the pair is complex on both sides
    if down.size == 0:
        return math.nan
    i = int(down[-1])
    return float(brentq(f, q[i], q[i + 1], xtol=1e-13))


def travelling_on_routes(model: str, nu: float, H: float, fem: bool, e: float = E) -> dict[str, Any]:
    """The n = 1 travelling eigenvalue by the analytical route, Chebyshev (all eigenvalues of
    the N = 160 pencil, the nearest) and, if ``fem``, FEM + SLEPc shift-and-invert at the
    complex shift next to it; and the leading growth rate (analytical, n ≤ 400)."""
    from fem_band.physics.uniform import UniformState
    from fem_band.spectra import chebyshev
    from fem_band.spectra.analytic import mode_eigenvalues

    wa = travelling_pair(model, nu, H, e)
    if wa is None:
        raise InputError(f"the n = 1 travelling pair of {model} at nu = {nu}, H = {H} is real")
    st = UniformState(model_of(model), nu, H, e)
    lead = max(np.concatenate([mode_eigenvalues(model, nu, H, e, n) for n in range(1, 401)]).real)
    out: dict[str, Any] = {"analytic": wa, "leading_growth": float(lead)}
    wc = chebyshev.solve(chebyshev.pencil(st, 160)).values
    out["chebyshev"] = complex(wc[int(np.argmin(np.abs(wc - wa)))])
    if fem:
        from fem_band.spectra.fem import solver_for
        from fem_band.spectra.fem.sinvert import SlepcSettings, solve_complex_shift

        s = solver_for(model)
        s.set_uniform(st)
        eigs = solve_complex_shift(
            s.pencil(), wa * (1 + 1e-3), 2, SlepcSettings(tol=1e-12, max_it=500), "travelling_", "travelling pair"
        )
        out["fem"] = min((complex(w) for w, _ in eigs.pairs), key=lambda x: abs(x - wa))
    return out


def _trav_compute(ctx: Context) -> dict[str, dict[str, np.ndarray]] | None:
    if not ctx.root:
        return None
    n_nu = {"coarse": 60, "default": 300, "fine": 800}[ctx.level]
    out: dict[str, dict[str, np.ndarray]] = {}
    for m in TRAVELLING_MODELS:
        nu = np.linspace(*TRAVELLING_NU, n_nu)
        G = np.array(
            [[np.nan if (w := travelling_pair(m, q, H)) is None else w.real for q in nu] for H in TRAVELLING_H]
        )
        out[m] = {
            "nu": nu,
            "H": np.asarray(TRAVELLING_H),
            "growth": G,
            "threshold": (lo := np.array([travelling_threshold(m, H) for H in TRAVELLING_H])),
            "upper_edge": np.array([travelling_upper_edge(m, H, float(t)) for H, t in zip(TRAVELLING_H, lo)]),
            "nu_limit": np.asarray(model_of(m).nu_limit),
            "threshold_large_H": np.asarray(large_gap_threshold(m)),
        }
    for m, nu0, H0 in TRAVELLING_CHECKS:
        r = travelling_on_routes(m, nu0, H0, fem=ctx.method == "fem")
        out[f"check:{m}"] = {
            "nu": np.asarray(nu0),
            "H": np.asarray(H0),
            "leading_growth": np.asarray(r["leading_growth"]),
            **{k: np.asarray(v) for k, v in r.items() if k in ("analytic", "chebyshev", "fem")},
        }
    return out


def _trav_plot(fig: Any, data: dict[str, Any], ctx: Context) -> None:
    for k, m in enumerate(TRAVELLING_MODELS):
        ax = fig.add_subplot(1, 2, k + 1)
        d = data[m]
        for j, H in enumerate(d["H"]):
            ax.plot(d["nu"], d["growth"][j] * H**2, lw=1.2, label=f"H = {H:g}")
        ax.axhline(0.0, color="k", lw=0.5)
        ax.axvline(float(d["threshold_large_H"]), color="r", lw=0.8, ls="--")
        ax.annotate(
            f"H → ∞: ν = {float(d['threshold_large_H']):.4f}",
            (float(d["threshold_large_H"]), 0),
            xytext=(-70, 20),
            textcoords="offset points",
            fontsize=7,
            color="r",
        )
        c = data[f"check:{m}"]
        H0 = float(c["H"])
        for key, mk in (("chebyshev", "s"), ("fem", "o")):
            if key in c:
                ax.plot(float(c["nu"]), complex(c[key]).real * H0**2, mk, mfc="none", ms=7, label=f"{key}, H = {H0:g}")
        ax.set_yscale("symlog", linthresh=100.0)
        ax.set_xlabel(r"$\nu$")
        ax.set_ylabel(r"$H^2\,\mathrm{Re}\,\omega$ of the travelling pair, n = 1")
        ax.set_title(f"model {m}", fontsize=9)
        ax.legend(fontsize=6)
    fig.suptitle("growing travelling pair (the paper: it always decays); the stationary mode still leads", fontsize=9)


def _trav_keys(data: dict[str, Any], ctx: Context) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for m in TRAVELLING_MODELS:
        d = data[m]
        out[m] = {
            "threshold_nu_at_H": {f"{H:g}": float(t) for H, t in zip(d["H"], d["threshold"])},
            "window_nu_at_H": {
                f"{H:g}": [float(a), float(b)] for H, a, b in zip(d["H"], d["threshold"], d["upper_edge"])
            },
            "nu_limit_minus_upper_edge_at_H": {
                f"{H:g}": float(d["nu_limit"]) - float(b) for H, b in zip(d["H"], d["upper_edge"])
            },
            "threshold_nu_large_H": float(d["threshold_large_H"]),
        }
        c = data[f"check:{m}"]
        wa = complex(c["analytic"])
        chk = {"nu": float(c["nu"]), "H": float(c["H"]), "analytic": [wa.real, wa.imag]}
        chk["leading_growth_stationary"] = float(c["leading_growth"])
        for key in ("chebyshev", "fem"):
            if key in c:
                w = complex(c[key])
                chk[key] = [w.real, w.imag]
                chk[f"{key}_rel_deviation"] = abs(w - wa) / abs(wa)
        out[m]["check"] = chk
    return out


register_custom(
    "travelling-CD",
    "Where fem_band disagrees with the paper: the travelling pair of mode n = 1 of the full "
    "models C and D grows (Re ω > 0) in a window of densities (at H = 100: C for 0.69858 < ν < "
    "0.70988, D for 0.70699 < ν < 0.70919) whose lower edge falls with H towards ν = 0.6981 (C) "
    "and 0.7059 (D) and whose upper edge tends to ν_μ = 0.71 as H → ∞ (the paper: roots 3, 4 "
    "always decay for the full models); the stationary mode still leads. Curves: analytical "
    "route, H² Re ω; squares/circles: the same eigenvalue by Chebyshev (N = 160) and FEM "
    "(complex shift).",
    _trav_compute,
    _trav_plot,
    _trav_keys,
    size=(9.0, 4.2),
)


def params_of(items: list[str] | None, model: str) -> Params:
    """``--param KEY=VALUE`` items for ``model``, by the command line's one parser
    (:func:`fem_band.app.params.parse_params`: typed, duplicates refused)."""
    from fem_band.app.params import parse_params

    return parse_params(model, items)


#: the scenes that take --model/--e/--param (``landau-map``: only with --model; without
#: it the map is of models A–D at e = 0.9)
MODEL_SCENES = ("phase", "landau-map")


def check_phase_args(name: str | None, model: str | None, e: Any, params: list[str] | None) -> None:
    """--model/--param/--e belong to ``scene phase`` and ``scene landau-map``; ``phase``
    needs --model, and ``landau-map`` takes --e/--param only with --model."""
    if name == "phase" and not model:
        raise InputError("model is required for scene phase: fem-band scene phase --model NAME")
    if name not in MODEL_SCENES and (model or params or e is not None):
        raise InputError("--model/--e/--param apply to scenes landau-map and phase only")
    if name == "landau-map" and not model and (params or e is not None):
        raise InputError("--e/--param need --model for scene landau-map (without it: models A-D at e = 0.9)")


__all__ = [
    "GALLERY",
    "MODEL_SCENES",
    "check_phase_args",
    "exact",
    "params_of",
    "phase_axes",
    "phase_name",
    "phase_scene",
    "regions",
]

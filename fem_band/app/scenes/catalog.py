"""The figures of docs/physics.md §7 as scenes: what each computes, how it is drawn, its key numbers.

Grids are chosen per resolution level and method (the eigen-solver costs ~20 ms
a point, the analytic route microseconds) and recorded in every scene's JSON.
e = 0.9 and ν_max = ν_m unless stated (docs/physics.md §7).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from fem_band.app.scenes.engine import Context, model_of
from fem_band.app.scenes.plotting import frequency_diagram, neutral_lines, phase_diagram
from fem_band.app.scenes.registry import Scene, register
from fem_band.app.scenes.requests import Criterion, Eigenfunctions, NeutralCheck, NeutralCurve, StabilityGrid

E = 0.9
H_RANGE = (2.0, 250.0)
NU_LOW = 0.01
NU_TOP = 0.9

#: (n_nu, n_H) of a phase diagram per level, for eigen-solvers and for the analytic route.
PHASE_SIZES = {"coarse": ((10, 12), (40, 40)), "default": ((32, 32), (200, 200)), "fine": ((64, 64), (400, 400))}
#: points of a line plot along H.
LINE_SIZES = {"coarse": (24, 100), "default": (200, 1000), "fine": (500, 2000)}
#: points of closed-form curves along ν.
CURVE_SIZES = {"coarse": 200, "default": 800, "fine": 2000}


def _eig(ctx: Context) -> int:
    return 1 if ctx.method == "analytic" else 0


def _nu_top(model: str) -> float:
    return min(NU_TOP, model_of(model).nu_limit - 5e-3)


def phase_grid(ctx: Context, model: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
    n_nu, n_H = PHASE_SIZES[ctx.level][_eig(ctx)]
    nu = np.linspace(NU_LOW, _nu_top(model), n_nu)
    H = np.linspace(*H_RANGE, n_H)
    return tuple(float(x) for x in nu), tuple(float(x) for x in H)


def line_H(ctx: Context) -> tuple[float, ...]:
    n = LINE_SIZES[ctx.level][_eig(ctx)]
    return tuple(float(x) for x in np.linspace(*H_RANGE, n))


def curve_nu(ctx: Context, model: str, lo: float = 0.005) -> tuple[float, ...]:
    top = model_of(model).nu_limit
    return tuple(float(x) for x in np.linspace(lo, top * (1 - 1e-4), CURVE_SIZES[ctx.level]))


def _f(x: Any) -> Any:
    """JSON-able float (NaN -> None)."""
    x = float(x)
    return x if math.isfinite(x) else None


# ============================================================ phase diagrams
def _phase_requests(model: str):
    def req(ctx: Context) -> dict[str, Any]:
        nu, H = phase_grid(ctx, model)
        return {
            "grid": StabilityGrid(model, E, nu=nu, H=H),
            "criterion": Criterion(model, E, nu=curve_nu(ctx, model)),
            "neutral": NeutralCurve(model, E, nu=curve_nu(ctx, model), nmax=1),
        }

    return req


def _overlay(data: dict[str, Any]) -> list[tuple[np.ndarray, np.ndarray, str]]:
    n = data["neutral"]
    h1 = n["H_n"][0]
    ok = np.isfinite(h1) & (h1 <= H_RANGE[1])
    if not ok.any():
        return []
    return [(np.where(ok, h1, np.nan), n["nu"], "stationary neutral curve (5.1), n = 1")]


def phase_key_numbers(data: dict[str, Any], ctx: Context) -> dict[str, Any]:
    g = data["grid"]
    G, F = g["growth"], g["frequency"]
    H, nu = g["H"], g["nu"]
    lines = neutral_lines(H, nu, G)
    pts = np.concatenate(lines) if lines else np.zeros((0, 2))
    unstable = np.isfinite(G) & (G > 0)
    trav = unstable & (np.abs(F) > 1e-8 * np.hypot(G, F))
    imax = np.unravel_index(int(np.nanargmax(G)), G.shape)
    out = {
        "nu_cr": [float(x) for x in data["criterion"]["nu_cr"]],
        "H_cr_closed_form": _f(data["neutral"]["H_min"]),
        "nu_at_H_cr_closed_form": _f(data["neutral"]["nu_at_H_min"]),
        "H_cr_grid": _f(pts[:, 0].min()) if len(pts) else None,
        "nu_at_H_cr_grid": _f(pts[int(np.argmin(pts[:, 0])), 1]) if len(pts) else None,
        "max_growth": _f(G[imax]),
        "max_growth_at": {"nu": _f(nu[imax[0]]), "H": _f(H[imax[1]])},
        "unstable_points": int(unstable.sum()),
        "travelling_unstable_points": int(trav.sum()),
        "instability": _character(int(unstable.sum()), int(trav.sum())),
        "neutral_contour": [[_f(a), _f(b)] for a, b in pts],
        "failed_points": int(np.sum(~np.isfinite(G))),
        "grid": {
            "nu": [float(nu.min()), float(nu.max()), int(nu.size)],
            "H": [float(H.min()), float(H.max()), int(H.size)],
        },
    }
    return out


def _character(n_unstable: int, n_trav: int) -> str:
    if n_unstable == 0:
        return "stable"
    if n_trav == 0:
        return "stationary"
    if n_trav == n_unstable:
        return "travelling"
    return "stationary and travelling"


def _phase_scene(name: str, model: str, label: str, caption: str) -> None:
    def plot(fig: Any, data: dict[str, Any], ctx: Context) -> None:
        g = data["grid"]
        ax = fig.add_subplot(111)
        phase_diagram(
            ax,
            g["H"],
            g["nu"],
            g["growth"],
            overlay=_overlay(data),
            title=f"{label}: growth rate of the least-stable mode, e = {E}",
        )

    register(
        Scene(name, caption, plot, phase_key_numbers, requests=_phase_requests(model), stability=True, tags=(model,))
    )


_phase_scene(
    "fig1",
    "A",
    "model A",
    "Model A: contours of the least-stable growth rate in the (H, ν) plane; the neutral "
    "contour is labelled 0 (shaded: unstable).",
)
_phase_scene(
    "fig3a",
    "Ad",
    "model $A_d$",
    "Model A_d (dense limit, Haff): growth-rate contours in the (H, ν) plane; the instability is a travelling wave.",
)
_phase_scene(
    "fig5",
    "Bk",
    r"model $B^\kappa$",
    "Model B^κ (global thermal conductivity): growth-rate contours in the (H, ν) plane.",
)
_phase_scene(
    "fig6a", "Bp", "model $B^p$", "Model B^p (global equation of state): growth-rate contours in the (H, ν) plane."
)
_phase_scene(
    "fig6b", "Bpd", "model $B^p_d$", "Model B^p_d (dense limit of B^p): growth-rate contours in the (H, ν) plane."
)
_phase_scene(
    "fig7a",
    "C",
    "model C",
    "Model C (viscosity diverging at ν_μ = 0.71): growth-rate contours in the (H, ν) plane, up to ν_μ.",
)
_phase_scene(
    "fig7b", "Cd", "model $C_d$", "Model C_d (dense limit of C): growth-rate contours in the (H, ν) plane, up to ν_μ."
)


def _fig3b_plot(fig: Any, data: dict[str, Any], ctx: Context) -> None:
    g = data["grid"]
    ax = fig.add_subplot(111)
    frequency_diagram(
        ax,
        g["H"],
        g["nu"],
        np.where(g["growth"] > -np.inf, g["frequency"], np.nan),
        g["growth"],
        title=f"model $A_d$: frequency of the least-stable mode, e = {E}",
    )


def _fig3b_keys(data: dict[str, Any], ctx: Context) -> dict[str, Any]:
    k = phase_key_numbers(data, ctx)
    g = data["grid"]
    F, G = g["frequency"], g["growth"]
    uns = np.isfinite(G) & (G > 0)
    k["frequency_range_unstable"] = [_f(F[uns].min()), _f(F[uns].max())] if uns.any() else None
    return k


register(
    Scene(
        "fig3b",
        "Model A_d: contours of the frequency Im ω of the least-stable mode in the "
        "(H, ν) plane (dashed: neutral growth contour); non-zero frequency = travelling wave.",
        _fig3b_plot,
        _fig3b_keys,
        requests=_phase_requests("Ad"),
        stability=True,
        tags=("Ad",),
    )
)


# ================================================================ line plots
def _line_requests(model: str, nu: float):
    def req(ctx: Context) -> dict[str, Any]:
        return {
            "line": StabilityGrid(model, E, nu=(nu,), H=line_H(ctx), labels=True),
            "neutral": NeutralCurve(model, E, nu=(nu,), nmax=6),
        }

    return req


def _crossings(x: np.ndarray, y: np.ndarray) -> list[float]:
    """x where y changes sign (linear interpolation)."""
    out = []
    for i in range(len(y) - 1):
        if np.isfinite(y[i]) and np.isfinite(y[i + 1]) and (y[i] < 0) != (y[i + 1] < 0):
            out.append(float(x[i] - y[i] * (x[i + 1] - x[i]) / (y[i + 1] - y[i])))
    return out


def _mode_changes(H: np.ndarray, n: np.ndarray) -> list[dict[str, Any]]:
    out = []
    for i in range(len(n) - 1):
        if n[i] != n[i + 1]:
            out.append({"H": [float(H[i]), float(H[i + 1])], "from": int(n[i]), "to": int(n[i + 1])})
    return out


def line_key_numbers(data: dict[str, Any], ctx: Context) -> dict[str, Any]:
    d = data["line"]
    H, G, F = d["H"], d["growth"][0], d["frequency"][0]
    n, nref = d["mode"][0], d["ref_mode"][0]
    uns = np.isfinite(G) & (G > 0)
    imax = int(np.nanargmax(G))
    labels_known = n >= 0
    return {
        "nu": float(d["nu"][0]),
        "neutral_H_grid": _crossings(H, G),
        "neutral_H_stationary_closed_form": [_f(h) for h in data["neutral"]["H_n"][:, 0]],
        "max_growth": _f(G[imax]),
        "max_growth_at_H": _f(H[imax]),
        "frequency_at_max_growth": _f(F[imax]),
        "frequency_range_unstable": [_f(F[uns].min()), _f(F[uns].max())] if uns.any() else None,
        "instability": _character(int(uns.sum()), int(np.sum(uns & (np.abs(F) > 1e-8 * np.hypot(G, F))))),
        "mode_changes": _mode_changes(H, n),
        "mode_changes_analytic": _mode_changes(H, nref),
        "mode_label_agreement": float(np.mean(n[labels_known] == nref[labels_known])) if labels_known.any() else None,
        "unlabelled_points": int(np.sum(~labels_known)),
        "grid": {"H": [float(H.min()), float(H.max()), int(H.size)]},
    }


def _plot_line(ax: Any, H: np.ndarray, y: np.ndarray, n: np.ndarray, ylabel: str) -> None:
    import matplotlib.pyplot as plt

    cmap = plt.get_cmap("tab20")
    ax.plot(H, y, "-", color="0.6", lw=0.8, zorder=1)
    for m in np.unique(n):
        sel = n == m
        lab = f"n = {m}" if m >= 0 else "n = ?"
        ax.plot(H[sel], y[sel], ".", ms=3, color=cmap(int(m) % 20) if m >= 0 else "k", label=lab, zorder=2)
    ax.set_xlabel("$H$")
    ax.set_ylabel(ylabel)
    ax.set_xlim(float(H.min()), float(H.max()))
    if len(np.unique(n)) <= 14:
        ax.legend(fontsize=6, ncol=2, title="least-stable mode", title_fontsize=6)


def _fig2a_plot(fig: Any, data: dict[str, Any], ctx: Context) -> None:
    d = data["line"]
    ax = fig.add_subplot(111)
    G = d["growth"][0]
    _plot_line(ax, d["H"], G, d["mode"][0], r"growth rate $\omega_r$")
    ax.axhline(0.0, color="k", lw=0.6)
    gmax = float(np.nanmax(G))
    ax.set_ylim(-4 * abs(gmax), 1.5 * abs(gmax))
    ax.set_title(f"model A, ν = 0.5, e = {E}: least-stable growth rate vs H (kinks: mode crossings)", fontsize=9)


register(
    Scene(
        "fig2a",
        "Model A at ν = 0.5: growth rate of the least-stable mode vs H; kinks where "
        "the least-stable mode number n changes (colours).",
        _fig2a_plot,
        line_key_numbers,
        requests=_line_requests("A", 0.5),
        stability=True,
        tags=("A",),
    )
)


def _fig4_plot(which: str):
    def plot(fig: Any, data: dict[str, Any], ctx: Context) -> None:
        d = data["line"]
        ax = fig.add_subplot(111)
        if which == "growth":
            _plot_line(ax, d["H"], d["growth"][0], d["mode"][0], r"growth rate $\omega_r$")
            ax.axhline(0.0, color="k", lw=0.6)
            g = d["growth"][0]
            ax.set_ylim(max(float(np.nanmin(g)), -3 * abs(float(np.nanmax(g)))), 1.3 * abs(float(np.nanmax(g))))
        else:
            _plot_line(ax, d["H"], d["frequency"][0], d["mode"][0], r"frequency $\omega_i$")
        ax.set_title(
            f"model $A_d$, ν = 0.1, e = {E}: least-stable {'growth rate' if which == 'growth' else 'frequency'} vs H",
            fontsize=9,
        )

    return plot


register(
    Scene(
        "fig4a",
        "Model A_d at ν = 0.1: growth rate of the least-stable mode vs H.",
        _fig4_plot("growth"),
        line_key_numbers,
        requests=_line_requests("Ad", 0.1),
        stability=True,
        tags=("Ad",),
    )
)
register(
    Scene(
        "fig4b",
        "Model A_d at ν = 0.1: frequency of the least-stable mode vs H (non-zero: travelling wave).",
        _fig4_plot("frequency"),
        line_key_numbers,
        requests=_line_requests("Ad", 0.1),
        stability=True,
        tags=("Ad",),
    )
)


# ============================================================ eigenfunctions
FIG2B_H = (50.0, 100.0, 150.0)
FIG2B_N = (1, 2, 3)


def zero_crossings(y: np.ndarray, f: np.ndarray, rtol: float = 1e-6) -> int:
    """Sign changes of f along y, ignoring values below rtol·max|f| (nodes at a zero)."""
    f = np.asarray(f, float)
    keep = np.abs(f) > rtol * np.abs(f).max()
    s = np.sign(f[keep])
    return int(np.sum(s[1:] != s[:-1]))


def _fig2b_req(ctx: Context) -> dict[str, Any]:
    return {
        "eig": Eigenfunctions("A", E, nu=0.5, H=FIG2B_H, modes=FIG2B_N),
        "line": StabilityGrid("A", E, nu=(0.5,), H=FIG2B_H, labels=True),
    }


def _fig2b_plot(fig: Any, data: dict[str, Any], ctx: Context) -> None:
    d = data["eig"]
    ax = fig.add_subplot(111)
    for H, n, f in zip(d["H"], d["modes"], d["nu_hat"]):
        ax.plot(d["y"], f, lw=1.4, label=f"H = {H:g} (n = {n})")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel("$y$")
    ax.set_ylabel(r"density eigenfunction $\hat\nu(y)$ (max |ν̂| = 1)")
    ax.set_xlim(-0.5, 0.5)
    ax.legend(fontsize=8)
    ax.set_title(f"model A, ν = 0.5, e = {E}: least-stable density eigenfunctions", fontsize=9)


def _fig2b_keys(data: dict[str, Any], ctx: Context) -> dict[str, Any]:
    from fem_band.spectra.analytic import mode_eigenvalues

    d = data["eig"]
    out = []
    for H, n, f, w, lead in zip(d["H"], d["modes"], d["nu_hat"], d["omega"], data["line"]["mode"][0]):
        wa = complex(mode_eigenvalues("A", 0.5, H, E, n)[0])
        out.append(
            {
                "H": float(H),
                "mode": int(n),
                "zero_crossings": zero_crossings(d["y"], f),
                "least_stable_mode_at_H": int(lead),
                "growth": _f(complex(w).real),
                "growth_analytic": _f(wa.real),
                "rel_deviation": _f(abs(complex(w) - wa) / abs(wa)),
            }
        )
    return {"eigenfunctions": out}


register(
    Scene(
        "fig2b",
        "Model A at ν = 0.5: density eigenfunctions of the least-stable mode at "
        "H = 50, 100, 150 (mode numbers n = 1, 2, 3: n zero crossings).",
        _fig2b_plot,
        _fig2b_keys,
        requests=_fig2b_req,
        stability=True,
        tags=("A",),
    )
)


# ================================================================ criterion
def _crit_requests(models: tuple[str, ...], es: tuple[float, ...] = (E,)):
    def req(ctx: Context) -> dict[str, Any]:
        return {f"{m}@{e}": Criterion(m, e, nu=curve_nu(ctx, m, lo=0.002)) for m in models for e in es}

    return req


def _crit_keys(data: dict[str, Any], ctx: Context) -> dict[str, Any]:
    from fem_band.physics.uniform import beta_d

    out = {}
    for lab, d in data.items():
        m, e = lab.split("@")
        out[lab] = {
            "model": m,
            "e": float(e),
            "nu_cr": [float(x) for x in d["nu_cr"]],
            "beta_d_at_nu_cr": [float(x) for x in d["beta_d_at_cr"]],
            "beta_d_at_0.5": _f(beta_d(m, 0.5, float(e))),
        }
    return {"curves": out}


def _beta_plot(models: tuple[str, ...], main: str, labels: dict[str, str]):
    def plot(fig: Any, data: dict[str, Any], ctx: Context) -> None:
        ax = fig.add_subplot(111)
        for m in models:
            d = data[f"{m}@{E}"]
            ax.plot(d["nu"], d["beta_d"], lw=1.4, label=labels[m])
        ax.set_xlabel(r"$\nu$")
        ax.set_ylabel(r"$\beta_d = P_{xy}/p$")
        ax.set_xlim(0, 0.91)
        top = max(float(np.nanmax(data[f"{m}@{E}"]["beta_d"][data[f"{m}@{E}"]["nu"] > 0.05])) for m in models)
        ax.set_ylim(0, 1.15 * top)
        ax.legend(loc="upper right", fontsize=8)
        ax.set_title(f"dynamic friction of uniform shear, e = {E}", fontsize=10)
        ins = ax.inset_axes([0.47, 0.07, 0.42, 0.3])
        d = data[f"{main}@{E}"]
        ins.plot(d["nu"], d["dbeta_d"], "k", lw=1.0)
        ins.axhline(0.0, color="0.5", lw=0.5)
        for c in d["nu_cr"]:
            ins.axvline(c, color="r", lw=0.8, ls="--")
            ins.annotate(
                rf"$\nu_{{cr}}$ = {c:.4f}", (c, 0), xytext=(4, 6), textcoords="offset points", fontsize=7, color="r"
            )
        sel = d["nu"] > 0.05
        lo, hi = np.nanpercentile(d["dbeta_d"][sel], [2, 98])
        ins.set_ylim(lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo))
        ins.set_xlabel(r"$\nu$", fontsize=7)
        ins.set_ylabel(rf"$d\beta_d/d\nu$ ({labels[main]})", fontsize=7)
        ins.tick_params(labelsize=6)

    return plot


register(
    Scene(
        "fig8",
        "β_d(ν) of uniform shear for models A, A0 (dilute) and A_d (dense); inset: "
        "dβ_d/dν of model A with the onset ν_cr of the shear-banding instability.",
        _beta_plot(("A", "A0", "Ad"), "A", {"A": "A", "A0": "$A_0$", "Ad": "$A_d$"}),
        _crit_keys,
        requests=_crit_requests(("A", "A0", "Ad")),
    )
)
register(
    Scene(
        "fig10",
        "As fig8 for model B: β_d(ν) for B, its dilute limit (= A0: χ^p, χ^κ only "
        "change the dense terms) and B_d; inset dβ_d/dν of B with ν_cr.",
        _beta_plot(("B", "A0", "Bd"), "B", {"B": "B", "A0": "$B_0 = A_0$", "Bd": "$B_d$"}),
        _crit_keys,
        requests=_crit_requests(("B", "A0", "Bd")),
    )
)

FIG9_E = (0.5, 0.7, 0.9, 0.99)


def _fig9_plot(fig: Any, data: dict[str, Any], ctx: Context) -> None:
    ax = fig.add_subplot(111)
    for e in FIG9_E:
        d = data[f"A@{e}"]
        ax.plot(d["nu"], d["dbeta_d"], lw=1.2, label=f"e = {e}")
    d = data[f"A@{E}"]
    for c in d["nu_cr"]:
        ax.axvline(c, color="r", lw=0.8, ls="--")
        ax.annotate(
            rf"$\nu_{{cr}}$ = {c:.5f}", (c, 0), xytext=(5, 8), textcoords="offset points", color="r", fontsize=8
        )
    ax.axhline(0.0, color="k", lw=0.5)
    sel = d["nu"] > 0.03
    vals = np.concatenate([data[f"A@{e}"]["dbeta_d"][sel] for e in FIG9_E])
    lo, hi = np.nanpercentile(vals, [1, 99])
    ax.set_ylim(lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo))
    ax.set_xlim(0, 0.91)
    ax.set_xlabel(r"$\nu$")
    ax.set_ylabel(r"$d\beta_d/d\nu$")
    ax.legend(fontsize=8)
    ax.set_title("model A: dβ_d/dν at several e (ν_cr does not depend on e)", fontsize=10)


def _fig9_keys(data: dict[str, Any], ctx: Context) -> dict[str, Any]:
    k = _crit_keys(data, ctx)
    crs = [v["nu_cr"][0] for v in k["curves"].values() if v["nu_cr"]]
    k["nu_cr_spread_over_e"] = _f(max(crs) - min(crs)) if crs else None
    return k


register(
    Scene(
        "fig9",
        "Model A: dβ_d/dν vs ν at e = 0.5, 0.7, 0.9, 0.99; the sign change ν_cr is the same for every e.",
        _fig9_plot,
        _fig9_keys,
        requests=_crit_requests(("A",), FIG9_E),
    )
)


# ============================================================ fig12: H* collapse
FIG12_E = (0.9, 0.99, 0.999)
FIG12 = {
    "fig12a": (("A",), "model A"),
    "fig12b": (("B", "Bp", "Bk"), "models B, $B^p$, $B^\\kappa$"),
    "fig12c": (("C", "D"), "models C and D"),
    "fig12d": (
        ("A_nur", "A_torquato", "A_q"),
        r"model A with $\nu_{max}=\nu_r$, with $\chi_{Torquato}$, with $q = 2.25$",
    ),
}
FIG12_LABEL = {
    "A": "A",
    "B": "B",
    "Bp": "$B^p$",
    "Bk": r"$B^\kappa$",
    "C": "C",
    "D": "D",
    "A_nur": r"A, $\nu_{max} = \nu_r$",
    "A_torquato": r"A, $\chi_{Torquato}$",
    "A_q": "A, q = 2.25",
}
FIG12_XMAX = 100.0


def _check_nu(model: str) -> tuple[float, ...]:
    """Three densities on the closed-form neutral curve for the eigen-solver check."""
    from fem_band.physics.uniform import neutral_gap

    nu = np.linspace(0.01, model_of(model).nu_limit * (1 - 1e-3), 400)
    h = np.asarray(neutral_gap(model, nu, E, 1))
    ok = np.where(np.isfinite(h) & (h < 400))[0]
    if ok.size == 0:
        return ()
    idx = ok[[ok.size // 4, ok.size // 2, (3 * ok.size) // 4]]
    return tuple(float(round(nu[i], 4)) for i in idx)


def _fig12_requests(models: tuple[str, ...]):
    def req(ctx: Context) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for m in models:
            for e in FIG12_E:
                out[f"{m}@{e}"] = NeutralCurve(m, e, nu=curve_nu(ctx, m), nmax=1)
            nus = _check_nu(m)
            if nus:
                out[f"check:{m}"] = NeutralCheck(m, E, nu=nus)
        return out

    return req


def _fig12_plot(models: tuple[str, ...], title: str):
    def plot(fig: Any, data: dict[str, Any], ctx: Context) -> None:
        ax = fig.add_subplot(111)
        styles = {0.9: "-", 0.99: "--", 0.999: ":"}
        for j, m in enumerate(models):
            for e in FIG12_E:
                d = data[f"{m}@{e}"]
                ax.plot(
                    d["H_star"][0],
                    d["nu"],
                    styles[e],
                    color=f"C{j}",
                    lw=1.4 if e == 0.9 else 1.8,
                    label=f"{FIG12_LABEL[m]}, e = {e}",
                )
            c = data.get(f"check:{m}")
            if c is not None:
                ax.plot(c["H"] * math.sqrt(1 - E**2), c["nu"], "o", mfc="none", color=f"C{j}", ms=6)
        ax.set_xlim(0, FIG12_XMAX)
        ax.set_ylim(0, 0.91)
        ax.set_xlabel(r"$H^* = H\sqrt{1-e^2}$")
        ax.set_ylabel(r"$\nu$")
        ax.legend(fontsize=6, ncol=1 if len(models) == 1 else 2, loc="lower right")
        ax.set_title(
            f"neutral stationary curves (n = 1), {title}\ncircles: eigen-solver ({ctx.method}) check at e = {E}",
            fontsize=9,
        )

    return plot


def _fig12_keys(models: tuple[str, ...]):
    def keys(data: dict[str, Any], ctx: Context) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for m in models:
            ref = data[f"{m}@{E}"]
            hs0 = ref["H_star"][0]
            curves, collapse = {}, 0.0
            for e in FIG12_E:
                d = data[f"{m}@{e}"]
                hs = d["H_star"][0]
                ok = np.isfinite(hs) & np.isfinite(hs0)
                dev = float(np.max(np.abs(hs[ok] - hs0[ok]) / hs0[ok])) if ok.any() else 0.0
                collapse = max(collapse, dev)
                pts = [[_f(a), _f(b)] for a, b in zip(hs, d["nu"]) if math.isfinite(a) and a <= FIG12_XMAX]
                curves[str(e)] = {
                    "H_star_min": _f(d["H_min"] * math.sqrt(1 - e * e)),
                    "nu_at_min": _f(d["nu_at_H_min"]),
                    "H_min": _f(d["H_min"]),
                    "neutral_curve_H_star_nu": pts[:: max(1, len(pts) // 200)],
                }
            entry: dict[str, Any] = {"collapse_max_rel_deviation": collapse, "curves": curves}
            c = data.get(f"check:{m}")
            if c is not None:
                entry["eigen_check"] = {
                    "method": ctx.method,
                    "e": E,
                    "nu": [float(x) for x in c["nu"]],
                    "H_neutral_closed_form": [_f(x) for x in c["H"]],
                    "growth_at_neutral": [_f(x) for x in c["growth"]],
                    "growth_at_neutral_analytic": [_f(x) for x in c["ref_growth"]],
                    "mode": [int(x) for x in c["mode"]],
                    "max_abs_growth": _f(np.nanmax(np.abs(c["growth"]))),
                }
            out[m] = entry
        return {"models": out}

    return keys


FIG12_PLAIN = {
    "fig12a": "model A",
    "fig12b": "models B, B^p, B^κ",
    "fig12c": "models C and D",
    "fig12d": "model A with ν_max = ν_r, with χ_Torquato, and with q = 2.25",
}

for _name, (_models, _title) in FIG12.items():
    register(
        Scene(
            _name,
            f"Neutral stationary curves (5.1), n = 1, in the (H*, ν) plane, "
            f"H* = H√(1−e²), for e = 0.9, 0.99, 0.999: {FIG12_PLAIN[_name]}. The curves "
            "of different e collapse; circles: the eigen-solver's least-stable growth rate "
            "vanishes there.",
            _fig12_plot(_models, _title),
            _fig12_keys(_models),
            requests=_fig12_requests(_models),
            stability=True,
            tags=_models,
        )
    )


#: Models in the index table of key numbers.
TABLE_MODELS = ("A", "A0", "Ad", "Bk", "Bp", "Bpd", "B", "Bd", "C", "Cd", "D", "A_nur", "A_torquato", "A_q")

__all__ = ["PHASE_SIZES", "LINE_SIZES", "TABLE_MODELS", "phase_grid", "zero_crossings"]

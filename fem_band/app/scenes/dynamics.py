"""Scenes of the nonlinear initial-value problem (docs/dynamics.md): ``dynamics-A`` and
``dynamics-selection``.

Data functions return plain dicts; the plots draw them. No solver code here beyond
calls to :func:`fem_band.dynamics.api.evolve` and :func:`fem_band.banded.api.banded_state`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fem_band.banded.api import banded_state
from fem_band.core.errors import ConvergenceError, InputError

#: the (model, ν̄, H) of the selection scene: uniform shear unstable at each
SELECTION_POINTS: tuple[tuple[str, float, float], ...] = (
    ("A", 0.5, 50.0),
    ("B", 0.5, 50.0),
    ("C", 0.5, 50.0),
    ("D", 0.5, 50.0),
)
#: the initial states of each selection point
SELECTION_INITS: tuple[str, ...] = ("mode:1", "noise:1")
KNOWN_MODES = (1, 2, 3)


def run_data(model: str, nu: float, H: float, e: float = 0.9, init: str = "mode:1", amplitude: float = 1e-3) -> dict:
    """One run: its summary and the series the pictures need (ν(y, t), β_d(t), z(t))."""
    from fem_band.dynamics.api import evolve

    run = evolve(model, nu, H, e, init=init, amplitude=amplitude, branches=False)
    pb, tr = run.problem, run.trajectory
    y = pb.field(tr.X[0], 0)[0]
    nu_yt = np.array([pb.field(x, 0)[1] for x in tr.X])  # the kept states (evenly thinned)
    keep = np.unique(np.linspace(0, tr.t.size - 1, min(400, tr.t.size)).astype(int))
    frames = np.unique(np.linspace(0, tr.frames_t.size - 1, min(400, tr.frames_t.size)).astype(int))
    return {
        "summary": run.summary.as_dict(),
        "t": tr.t[keep],
        "t_frames": tr.frames_t[frames],
        "y": y,
        "nu": nu_yt[frames],
        "beta_d": run.beta_d[keep],
        "amplitude": np.abs(run.amplitude[keep]),
    }


def known_states(model: str, nu: float, H: float, e: float = 0.9) -> list[dict[str, Any]]:
    """Every steady state known at (ν̄, H): uniform shear and the banded states of modes
    1–3 (continued from their bifurcation points; absent ones with the reason)."""
    from fem_band.physics.uniform import beta_d

    out: list[dict[str, Any]] = [
        {"state": "uniform", "beta_d": float(beta_d(model, nu, e)), "stable": None, "exists": True}
    ]
    for n in KNOWN_MODES:
        try:
            st, _ = banded_state(model, nu, H, e, mode=n, stability=True)
        except (InputError, ConvergenceError) as exc:
            out.append({"state": f"banded n={n}", "exists": False, "why": str(exc)})
            continue
        out.append(
            {
                "state": f"banded n={n}",
                "exists": True,
                "beta_d": st.beta_d,
                "stable": st.stable,
                "nu_max": st.nu_max,
                "nu_min": st.nu_min,
            }
        )
    return out


def picked(summary: dict[str, Any], known: list[dict[str, Any]]) -> str:
    """Which known state the run ended in (β_d within 1e-7 relative and, for a banded one,
    the same mode), or the run's own stop."""
    if summary["final_state"] != "steady":
        return summary["final_state"]
    for k in known:
        if not k["exists"]:
            continue
        same = abs(k["beta_d"] - summary["beta_d_final"]) <= 1e-7 * k["beta_d"]
        mode_ok = k["state"] == "uniform" or k["state"] == f"banded n={summary['mode_final']}"
        if same and mode_ok:
            return str(k["state"])
    return f"steady, n={summary['mode_final']}, not a known state"


def selection_data(points: tuple[tuple[str, float, float], ...] = SELECTION_POINTS) -> dict[str, Any]:
    rows = []
    for model, nu, H in points:
        known = known_states(model, nu, H)
        existing = [k for k in known if k["exists"]]
        lowest = min(existing, key=lambda k: k["beta_d"])
        for init in SELECTION_INITS:
            r = run_data(model, nu, H, init=init)
            s = r["summary"]
            known[0]["stable"] = s["leading_eigenvalue_uniform"]["real"] < 0  # the eigen-solver's verdict
            pick = picked(s, known)
            rows.append(
                {
                    "model": model,
                    "nu": nu,
                    "H": H,
                    "init": init,
                    "final_state": s["final_state"],
                    "stop_message": s["stop_message"],
                    "t_final": s["t_final"],
                    "mode_final": s["mode_final"],
                    "beta_d_final": s["beta_d_final"],
                    "beta_d_uniform": s["beta_d_uniform"],
                    "nu_max": s["nu_max"],
                    "stable_final": s["stable_final"],
                    "growth_rate_linear": s["growth_rate_linear"],
                    "leading_mode_uniform": s["leading_mode_uniform"],
                    "picked": pick,
                    "lowest_known": lowest["state"],
                    "lowest_beta_d": lowest["beta_d"],
                    "picked_is_lowest": pick == lowest["state"],
                    "known": known,
                    "steps": s["steps"],
                    "beta_d_series": r["beta_d"].tolist(),
                    "t_series": r["t"].tolist(),
                }
            )
    return {"rows": rows}


# -------------------------------------------------------------------- plots
def plot_run(fig: Any, runs: dict[str, dict[str, Any]]) -> None:
    """Per run (one column): space–time ν(y, t) over log t, β_d(t), amplitude with e^{ωt}."""
    cols = len(runs)
    axes = fig.subplots(3, cols, squeeze=False)
    for j, (label, r) in enumerate(runs.items()):
        s = r["summary"]
        t = np.asarray(r["t"])
        tt = np.maximum(t, t[1] / 10 if t.size > 1 else 1.0)
        tf = np.asarray(r.get("t_frames", t))
        ttf = np.maximum(tf, tf[1] / 10 if tf.size > 1 else 1.0)
        ax = axes[0, j]
        pc = ax.pcolormesh(np.asarray(r["y"]), ttf, np.asarray(r["nu"]), shading="auto", cmap="viridis")
        ax.set_yscale("log")
        ax.set_xlabel("y")
        ax.set_ylabel("t")
        ax.set_title(f"{label}: ν(y, t)")
        fig.colorbar(pc, ax=ax)
        ax = axes[1, j]
        ax.semilogx(tt, r["beta_d"], label="β_d(t)")
        ax.axhline(s["beta_d_uniform"], color="k", ls="--", label="uniform")
        if s["final_state"] == "steady":
            ax.axhline(s["beta_d_final"], color="C3", ls=":", label="steady banded")
        ax.set_xlabel("t")
        ax.set_ylabel("β_d")
        ax.legend(fontsize=7)
        ax = axes[2, j]
        amp = np.asarray(r["amplitude"])
        ax.semilogy(t, amp, label="|z(t)|")
        w = s["growth_rate_linear"]
        ax.semilogy(t, amp[0] * np.exp(w * t), "k--", label=f"e^(ωt), ω = {w:.3g}")
        ax.set_ylim(amp.min() / 3, amp.max() * 3)
        ax.set_xlabel("t")
        ax.set_ylabel("modal amplitude")
        ax.legend(fontsize=7)
    fig.tight_layout()


def plot_selection(fig: Any, data: dict[str, Any]) -> None:
    """β_d of each run's final state (marker) against every known steady state (lines)."""
    ax = fig.subplots()
    rows = data["rows"]
    models = list(dict.fromkeys(r["model"] for r in rows))
    for i, m in enumerate(models):
        mine = [r for r in rows if r["model"] == m]
        for k in mine[0]["known"]:
            if k["exists"]:
                ls = "-" if k["stable"] else "--"
                ax.plot([i - 0.3, i + 0.3], [k["beta_d"]] * 2, ls, color="gray")
                ax.annotate(k["state"], (i + 0.31, k["beta_d"]), fontsize=6, va="center")
        for j, r in enumerate(mine):
            marker = "o" if r["final_state"] == "steady" else "x"
            ax.plot(i - 0.1 + 0.2 * j, r["beta_d_final"], marker, color=f"C{j}", label=r["init"] if i == 0 else None)
    ax.set_xticks(range(len(models)), [f"{m}\nν̄ {rows[0]['nu']:g}, H {rows[0]['H']:g}" for m in models])
    ax.set_ylabel("β_d")
    ax.set_title("final state of the flow (o steady, x stopped) vs steady states (— stable, -- unstable)")
    ax.legend(fontsize=7)


# --------------------------------------------------------------- registration
def _dynamics_a_compute(ctx: Any) -> dict[str, Any] | None:
    if not ctx.root:
        return None
    Hs = (50.0,) if ctx.level == "coarse" else (50.0, 125.0)
    return {"runs": {f"H = {H:g}": run_data("A", 0.5, H) for H in Hs}}


def _dynamics_a_keys(data: dict[str, Any], ctx: Any) -> dict[str, Any]:
    keys = ("final_state", "t_final", "beta_d_final", "beta_d_uniform", "mode_final", "stable_final", "steps")
    return {label: {k: r["summary"][k] for k in keys} for label, r in data["runs"].items()}


def _selection_compute(ctx: Any) -> dict[str, Any] | None:
    if not ctx.root:
        return None
    pts = SELECTION_POINTS[:1] if ctx.level == "coarse" else SELECTION_POINTS
    return {"selection": selection_data(pts)}


def _selection_keys(data: dict[str, Any], ctx: Any) -> dict[str, Any]:
    keep = ("model", "nu", "H", "init", "final_state", "picked", "beta_d_final", "lowest_known", "picked_is_lowest")
    return {"rows": [{k: r[k] for k in keep} for r in data["selection"]["rows"]]}


def _register() -> None:
    from fem_band.app.scenes.registry import register_custom

    register_custom(
        "dynamics-A",
        "Model A, ν̄ = 0.5, e = 0.9, H = 50 and 125, from uniform shear + 1e-3 × mode 1: "
        "space–time ν(y, t), β_d(t) against the uniform and the steady banded β_d, and the "
        "modal amplitude against e^(ωt) of the eigen-solver (PETSc TS, BDF2).",
        _dynamics_a_compute,
        lambda fig, data, ctx: plot_run(fig, data["runs"]),
        _dynamics_a_keys,
        size=(10.0, 10.0),
    )
    register_custom(
        "dynamics-selection",
        "Which state the flow picks: models A, B, C, D at ν̄ = 0.5, H = 50 (uniform shear "
        "unstable), from mode 1 and from noise; the final β_d against every known steady "
        "state, and whether it is the lowest.",
        _selection_compute,
        lambda fig, data, ctx: plot_selection(fig, data["selection"]),
        _selection_keys,
        size=(8.0, 5.0),
    )


_register()

__all__ = ["known_states", "picked", "run_data", "selection_data"]

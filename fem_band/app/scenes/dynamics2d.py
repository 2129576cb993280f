"""Scenes of the 2D flow periodic along the flow (docs/dynamics2d.md, issue 22): what the
2D-unstable states become.

* ``dynamics2d-bands-A``: the banded model A state (ν̄ 0.5, H 50, mode 1) with its most
  dangerous long wave (the peak of the k_x solver's growth rate about the band);
* ``dynamics2d-uniform-A150``: uniform A, ν 0.5, H 150: the k_x = 1 mode against the
  y-only band (the leading k_x = 0 mode, seeded with the same amplitude);
* ``dynamics2d-dilute``: uniform A, ν 0.05, H 20 with its unstable k_x = 0.3: the cluster.

Each is one :func:`fem_band.dynamics2d.api.evolve2d` run at a resolution per grid level
(:data:`RESOLUTIONS`), cached in the scene cache under every input, the package version and
the digest of the code it runs. The banded base is made here: the 1D ``evolve`` from uniform
shear + mode 1 relaxed to steady on the strip's own y nodes and degree (so it is steady on
the 2D discretisation too), written as an npz and given to ``evolve2d`` as ``file:``; its β_d
is compared with the ``band`` state's (polished by the 1D evolve). What each scene checks
(linear growth measured against the k_x solver's, mass, the outcome class) and what it cannot
tell at its resolution is in its key numbers (``checks``, ``notes``); an unresolved or
undetermined run is a note, not an error.
"""

from __future__ import annotations

import json
import math
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fem_band.app.scenes.registry import register_custom

E = 0.9
#: relative error of the measured linear growth rate against the k_x solver's that the
#: coarse scenes are held to (docs/dynamics2d.md: 1e-4 needs N_x ≥ 6 with Q4 and long fits)
LINEAR_TOL = 2e-2
#: mass error that counts as "to rounding" (BDF2); BDF4 drifts to ~1e-11 (docs/dynamics2d.md)
MASS_TOL = 1e-12
#: the highest x-harmonic the strip carries, relative to the largest, above which the run is
#: said not to resolve x (a smooth state's harmonics fall off fast; ≥ 0.1 at the cut-off: not)
X_RESOLVED = 0.1
#: relative β_d difference between the relaxed banded base and the polished band above which
#: the base is said not to be the band (measured 1.2e-6 at the default level)
BASE_TOL = 1e-4


@dataclass(frozen=True)
class Case:
    """What one scene evolves: model A at (ν̄, H), base, the k_x of its mode (None: the peak
    of the k_x solver's growth over ``scan``), amplitudes."""

    nu: float
    H: float
    base: str  #: "uniform" or "band" (mode 1, made here)
    kx: float | None
    amplitude: float
    y_mode: float = 0.0  #: amplitude of the leading k_x = 0 mode added (the y-only competitor)
    scan: tuple[float, float, int] = (1e-3, 3.0, 12)  #: log k_x grid of the k_x solver's scan
    #: start from the 2D operator's eigenvector nearest the k_x mode (initial.discrete_mode);
    #: False: from the interpolated k_x mode (said in the notes)
    project: bool = True


@dataclass(frozen=True)
class Resolution:
    """The strip and the time stepping of one grid level."""

    nx: int
    y_mesh: str
    degree: int
    t_end: float
    tol: float = 1e-8
    bdf_order: int = 2
    max_steps: int = 20000


CASES: dict[str, Case] = {
    "dynamics2d-bands-A": Case(0.5, 50.0, "band", None, 1e-2, scan=(1e-3, 2e-2, 12)),
    "dynamics2d-uniform-A150": Case(0.5, 150.0, "uniform", 1.0, 1e-3, y_mode=1e-3, scan=(1e-2, 3.0, 12)),
    # the projection's inverse iteration stalls at residual 2e-11 to 5e-11 (> 1e-11) here on every
    # strip tried (N_x 6, 8 × uniform6, 8, Q3, Q4; measured): the interpolated mode is the start
    "dynamics2d-dilute": Case(0.05, 20.0, "uniform", 0.3, 1e-3, scan=(1e-2, 1.0, 10), project=False),
}

#: per scene and grid level; "default" is what `fem-band scene NAME` runs (minutes, serial)
RESOLUTIONS: dict[str, dict[str, Resolution]] = {
    "dynamics2d-bands-A": {
        "coarse": Resolution(4, "uniform8", 3, 2.0e4, tol=1e-6, bdf_order=4),
        "default": Resolution(4, "uniform8", 3, 4.0e4, tol=1e-6, bdf_order=4),
        "fine": Resolution(8, "uniform8", 4, 2.0e5, tol=1e-6, bdf_order=4),
    },
    "dynamics2d-uniform-A150": {
        "coarse": Resolution(4, "uniform4", 3, 800.0, tol=1e-6),
        "default": Resolution(6, "uniform6", 3, 5000.0, tol=1e-6),
        "fine": Resolution(8, "uniform8", 4, 6000.0, tol=1e-7),
    },
    # N_x 6, uniform6, Q3 (the first default) put the cluster's peak 13 % and its wall β_d 1.9 %
    # high; N_x 12, uniform8, Q4 is within 2 % and 2e-6 of N_x 20 (docs/dynamics2d.md, refinement)
    "dynamics2d-dilute": {
        "coarse": Resolution(4, "uniform4", 3, 2000.0),
        "default": Resolution(12, "uniform8", 4, 6000.0),
        "fine": Resolution(20, "uniform8", 4, 6000.0),
    },
}


def band_base(nu: float, H: float, res: Resolution, directory: Path) -> tuple[str, dict[str, Any]]:
    """The banded state (mode 1) as ``file:`` base for evolve2d: uniform shear + 1e-3 × mode 1
    relaxed by the 1D evolve to steady on the strip's y nodes and degree, and polished onto the
    band's branch (its β_d the band's); the npz path and what was checked."""
    from fem_band.dynamics.api import evolve
    from fem_band.dynamics.initial import save_state

    run = evolve("A", nu, H, E, init="mode:1", mesh=res.y_mesh, degree=res.degree, branches=False)
    s = run.summary
    spread = s.unpolished["nu_max"] - s.unpolished["nu_min"]
    if s.final_state != "steady" or s.mode_final != 1 or spread < 0.1 * nu:
        from fem_band.core.errors import ConvergenceError

        # on y uniform6, Q3 the 1D eigen-solver misses the unstable mode 1 and the run stops
        # "steady" at uniform shear (measured): not a base for this scene
        raise ConvergenceError(
            f"the 1D evolve on y {res.y_mesh}, Q{res.degree} did not reach the banded state: {s.final_state}, "
            f"mode {s.mode_final}, nu in [{s.unpolished['nu_min']:.4g}, {s.unpolished['nu_max']:.4g}]"
        )
    path = directory / "band.npz"
    save_state(run.problem, run.trajectory.x_end, path)
    info = {
        "how": "1D evolve from uniform shear + 1e-3 mode 1 to steady, on the strip's y nodes and degree",
        "mode": s.mode_final,
        "beta_d": s.beta_d_final_unpolished,
        "beta_d_band": s.beta_d_final if s.polished else None,
        "beta_d_relative_difference": (
            abs(s.beta_d_final_unpolished - s.beta_d_final) / s.beta_d_final if s.polished else None
        ),
        "nu_min": s.unpolished["nu_min"],
        "nu_max": s.unpolished["nu_max"],
        "steps_1d": s.steps,
        "t_1d": s.t_final,
    }
    return f"file:{path}", info


def kx_scan(case: Case, res: Resolution, base: str) -> dict[str, np.ndarray]:
    """Leading ω(k_x) of the base on the strip's y nodes and degree (the k_x solver evolve2d
    uses), over the case's log grid."""
    from fem_band.dynamics2d.initial import base_state, kx_solver, line_problem
    from fem_band.dynamics2d.problem import FlowProblem2D

    pb = FlowProblem2D("A", case.nu, case.H, E, Lx=1.0, nx=3, y_mesh=res.y_mesh, degree=res.degree)
    x_base = base_state(pb, line_problem(pb), base)
    S = kx_solver(pb, x_base)
    ks = np.logspace(math.log10(case.scan[0]), math.log10(case.scan[1]), case.scan[2])
    w = np.array([S.solve(float(k), 2).modes[0].value for k in ks])
    return {"kx": ks, "growth": w.real, "frequency": w.imag}


def peak_kx(scan: dict[str, np.ndarray]) -> float:
    """The k_x of largest growth: a parabola in log k through the best grid point and its
    neighbours, rounded to 3 significant digits (a stable cache key and L_x)."""
    k, g = scan["kx"], scan["growth"]
    i = int(np.argmax(g))
    lk = math.log(k[i])
    if 0 < i < k.size - 1:
        x, y = np.log(k[i - 1 : i + 2]), g[i - 1 : i + 2]
        a, b, _ = np.polyfit(x, y, 2)
        if a < 0:
            lk = float(np.clip(-b / (2 * a), x[0], x[-1]))
    return float(f"{math.exp(lk):.3g}")


def snapshot_frames(t: np.ndarray, size: np.ndarray) -> np.ndarray:
    """Four frames: the start, where the perturbation first reaches half its largest size,
    midway from there to the end, and the end."""
    n = t.size
    j = int(np.argmax(size >= 0.5 * size.max())) if n > 1 else 0
    mid = int(np.argmin(np.abs(t - 0.5 * (t[j] + t[-1]))))
    return np.unique(np.array([0, j, mid, n - 1]))


def run_case(name: str, ctx: Any) -> dict[str, dict[str, np.ndarray]] | None:
    """The scene's run (collective under MPI); its arrays on rank 0."""
    from fem_band.core.compat import PETSc
    from fem_band.dynamics.integrator import Settings
    from fem_band.dynamics2d.analysis import Harmonics, perturbation_size2d
    from fem_band.dynamics2d.api import PREFIX, evolve2d

    case, res = CASES[name], RESOLUTIONS[name][ctx.level]
    with tempfile.TemporaryDirectory(prefix="fem_band_scene2d_") as tmp:
        base, base_info = band_base(case.nu, case.H, res, Path(tmp)) if case.base == "band" else ("uniform", {})
        scan = kx_scan(case, res, base)
        kx = case.kx if case.kx is not None else peak_kx(scan)
        opts = PETSc.Options(PREFIX)
        mine = not opts.hasName("ts_bdf_order")  # a user's value wins; ours is removed after the run
        if mine:
            opts.setValue("ts_bdf_order", res.bdf_order)
        try:
            run = evolve2d(
                "A",
                case.nu,
                case.H,
                E,
                Lx=2 * math.pi / kx,
                nx=res.nx,
                y_mesh=res.y_mesh,
                degree=res.degree,
                base=base,
                init=f"mode2d:{kx!r}",
                amplitude=case.amplitude,
                y_mode=case.y_mode,
                project=case.project,
                settings=Settings(t_end=res.t_end, tol=res.tol, max_steps=res.max_steps),
                comm=getattr(ctx.comm, "mpi", None),
            )
        finally:
            if mine:
                opts.delValue("ts_bdf_order")
    if not ctx.root:
        return None
    pb, tr = run.problem, run.trajectory
    Hm = Harmonics(pb)
    harm = []
    for x in tr.X:
        c = np.abs(Hm.coefficients(x))
        c[:, 0] = np.abs(Hm.coefficients(x)[:, 0].real - pb.nu_bar)
        harm.append(c.max(axis=0))
    size = perturbation_size2d(pb, tr.X, run.x_base)
    xs, ys = pb.xy[0]
    seam = np.isclose(xs, 0.0, atol=1e-12 * pb.Lx)  # x = 0 is x = L_x: drawn at both ends
    order = np.concatenate([np.arange(xs.size), np.nonzero(seam)[0]])
    frames = snapshot_frames(tr.frames_t, size)
    summary = dict(run.summary, base_state=base_info, kx=kx, scene=name)
    return {
        "trace": {"t": tr.frames_t, "harmonics": np.array(harm), "size": size},
        "snapshots": {
            "x": np.concatenate([xs, np.full(int(seam.sum()), pb.Lx)]),
            "y": ys[order],
            "t": tr.frames_t[frames],
            "nu": tr.X[frames][:, pb.nu_dofs()][:, order],
        },
        "scan": scan,
        "summary": {"json": np.array(json.dumps(summary, default=float))},
    }


def user_options() -> dict[str, str]:
    """The PETSc options set by the user (command line, ``--petsc``, PETSC_OPTIONS) for the
    code's own objects (prefix ``fem_band_``): they change the run (``ts_bdf_order``, the
    tolerances, the linear solver; a user's value wins over the scene's), so they are part
    of its cache key. The code's own defaults are never left in the database
    (:func:`fem_band.core.compat.petsc_defaults`), so the key is stable between runs."""
    from fem_band.core.compat import PETSc

    opts = PETSc.Options().getAll()
    return {k: str(v) for k, v in sorted(opts.items()) if k.startswith("fem_band_")}


def cache_inputs(name: str, level: str) -> dict[str, Any]:
    """Everything one scene's result depends on: its key in the scene cache."""
    from fem_band import __version__
    from fem_band.app.scenes.engine import route_digest

    return {
        "scene": name,
        "version": __version__,
        "source": route_digest("dynamics2d"),
        "e": E,
        "case": asdict(CASES[name]),
        "resolution": asdict(RESOLUTIONS[name][level]),
        "petsc_options": user_options(),
        "ranks": 1,  # the result does not depend on the ranks (docs/dynamics2d.md)
    }


def _cached_compute(name: str):
    def compute(ctx: Any) -> dict[str, Any] | None:
        from fem_band.app.scenes.cache import STATS, key_of

        key = key_of(cache_inputs(name, ctx.level))
        flat = ctx.cache.load(name, "A", key) if ctx.root else None
        if ctx.comm.bcast(flat is not None, root=0):
            STATS["hits"] += 1 if ctx.root else 0
            return _unflatten(flat) if flat is not None else None
        data = run_case(name, ctx)
        if ctx.root:
            assert data is not None
            STATS["misses"] += 1
            ctx.cache.save(name, "A", key, {f"{a}__{b}": v for a, d in data.items() for b, v in d.items()})
        return data

    return compute


def _unflatten(flat: dict[str, np.ndarray]) -> dict[str, dict[str, np.ndarray]]:
    out: dict[str, dict[str, np.ndarray]] = {}
    for k, v in flat.items():
        a, b = k.split("__", 1)
        out.setdefault(a, {})[b] = v
    return out


def summary_of(data: dict[str, Any]) -> dict[str, Any]:
    return dict(json.loads(str(data["summary"]["json"])))


# ------------------------------------------------------------------ key numbers
def key_numbers(name: str):
    def keys(data: dict[str, Any], ctx: Any) -> dict[str, Any]:
        s = summary_of(data)
        res = RESOLUTIONS[name][ctx.level]
        tr = data["trace"]
        harm = np.asarray(tr["harmonics"])
        g_m, g_l = s["growth_rate_measured"], s["growth_rate_linear"]
        rel = None if g_m is None or not g_l else abs(g_m - g_l) / abs(g_l)
        notes: list[str] = []
        kh = s["kx"] * s["Lx"] / res.nx
        notes.append(
            f"resolution: N_x {res.nx} (harmonics m <= {res.nx // 2} on the cell-edge grid; k h = {kh:.3g} for "
            f"the mode), y {res.y_mesh}, Q{res.degree}, {s['scheme']} (the run's), tol {res.tol:g}, t <= {res.t_end:g}"
        )
        if not CASES[name].project:
            notes.append(
                "start: the interpolated k_x mode, not the 2D operator's eigenvector (its inverse iteration "
                "stalls above the 1e-11 residual here): the linear phase mixes in the other eigenvectors "
                "of the same Bloch wavenumber, and the measured rate includes their decay"
            )
        if rel is None:
            notes.append(f"no linear growth rate measured: {s['growth_rate_why_none']}")
        elif rel > LINEAR_TOL:
            notes.append(f"linear phase not resolved: growth measured {g_m:.6g} vs k_x solver {g_l:.6g} ({rel:.2g})")
        if s["mass_error"] > MASS_TOL:
            notes.append(
                f"mass error {s['mass_error']:.2g} above rounding ({MASS_TOL:g})"
                + (
                    f": {s['scheme']}'s known drift (docs/dynamics2d.md)"
                    if s["scheme"] in ("bdf3", "bdf4", "bdf5", "bdf6")
                    else ""
                )
            )
        top = harm[:, -1].max() / max(harm[:, 1:].max(), 1e-300) if harm.shape[1] > 2 else None
        if top is not None and top > X_RESOLVED:
            notes.append(
                f"not resolved along x: the highest harmonic the strip carries (m = {harm.shape[1] - 1}) "
                f"reaches {top:.2g} of the largest one (more cells along x needed)"
            )
        notes.append("one resolution: neither N_x nor the y mesh refined (a finding needs both)")
        b = s.get("base_state") or {}
        base_ok = None
        if b:
            rel_b = b.get("beta_d_relative_difference")
            base_ok = rel_b is not None and rel_b <= BASE_TOL
            if rel_b is None:
                notes.append("base: the band's polish did not run, so the relaxed base is not compared with the band")
            elif not base_ok:
                notes.append(
                    f"base: beta_d {b['beta_d']:.8g} of the relaxed base is {rel_b:.2g} off the polished band's "
                    f"{b['beta_d_band']:.8g} (more than {BASE_TOL:g})"
                )
        ignored = [
            f"--{k} {v}"
            for k, v in (("method", None if ctx.method == "fem" else ctx.method), ("degree", ctx.degree))
            + (("cells", ctx.cells), ("N", ctx.N))
            if v
        ]
        if ignored:  # the engine's eigen-solver options: this scene's strip, degree and solver are its own
            notes.append(
                f"{', '.join(ignored)} not used: this scene runs the FEM on the strip and degree of its grid "
                "level (--resolution coarse|default|fine)"
            )
        if not s["complete"]:
            notes.append(f"end state undetermined at t = {s['t_final']:.6g}: {s['reason']}")
        end = harm[-1]
        out: dict[str, Any] = {
            "kx": s["kx"],
            "Lx": s["Lx"],
            "kx_scan_peak": {
                "kx": float(data["scan"]["kx"][int(np.argmax(data["scan"]["growth"]))]),
                "growth": float(np.max(data["scan"]["growth"])),
            },
            "final_state": s["final_state"],
            "complete": s["complete"],
            "reason": s["reason"],
            "speed": s["speed"],
            "period": s["period"],
            "x_invariant": s["x_invariant"],
            "t_final": s["t_final"],
            "dominant_kx": s["dominant_kx"],
            "growth_rate_measured": g_m,
            "growth_rate_linear": g_l,
            "growth_rate_discrete": s["growth_rate_discrete"],
            "growth_rate_relative_error": rel,
            "frequency_measured": s["frequency_measured"],
            "frequency_linear": s["frequency_linear"],
            "mass_error": s["mass_error"],
            "nu_min": s["nu_min"],
            "nu_max": s["nu_max"],
            "beta_d_walls": s["beta_d_walls"],
            "beta_d_walls_mean_in_time": s["beta_d_walls_mean_in_time"],
            "steps": s["steps"],
            "unknowns": s["unknowns"],
            "time_per_step": s["time_per_step"],
            "cells": s["cells"],
            "degree": s["degree"],
            "y_mesh": s["y_mesh"],
            "ranks": s["ranks"],
            "harmonics_final": {
                "x_mean_minus_nu_bar": float(end[0]),
                **{f"m{m}": float(v) for m, v in enumerate(end) if m},
            },
            "checks": {
                "linear_rate_within_tol": None if rel is None else bool(rel <= LINEAR_TOL),
                "linear_tol": LINEAR_TOL,
                "mass_to_rounding": bool(s["mass_error"] <= MASS_TOL),
                "base_is_the_band": base_ok,  # None: a uniform base
                # the class itself is "final_state"; what can fail is whether it was determined
                "outcome_determined": bool(s["complete"]),
            },
            "notes": notes,
            "highest_harmonic_relative": top,
        }
        if s.get("base_state"):
            out["base_state"] = s["base_state"]
        if s["y_mode"]:
            y_end, x_end = float(end[0]), float(end[1:].max()) if end.size > 1 else 0.0
            out["y_only"] = {
                "amplitude": s["y_mode"],
                "mode": s["y_mode_n"],
                "growth_rate_linear": s["y_mode_growth_rate"],
                "x_mean_amplitude_final": y_end,
                "x_harmonics_final": x_end,
                "larger_at_end": "x-dependent (k_x modes)" if x_end > y_end else "y-only (x-mean band)",
            }
        return out

    return keys


# ------------------------------------------------------------------------ plot
def _g(v: float | None) -> str:
    return "none" if v is None else f"{v:.6g}"


def plot(name: str):
    def draw(fig: Any, data: dict[str, Any], ctx: Any) -> None:
        s = summary_of(data)
        sn, tr = data["snapshots"], data["trace"]
        gs = fig.add_gridspec(3, 2, height_ratios=(1, 1, 1.3))
        lo, hi = float(np.min(sn["nu"])), float(np.max(sn["nu"]))
        for j in range(len(sn["t"])):
            ax = fig.add_subplot(gs[j // 2, j % 2])
            cs = ax.tricontourf(sn["x"], sn["y"], sn["nu"][j], levels=np.linspace(lo, hi + 1e-12, 30), cmap="viridis")
            ax.set_title(f"ν(x, y), t = {sn['t'][j]:.4g}", fontsize=9)
            ax.set_xlabel("x (gaps)", fontsize=8)
            ax.set_ylabel("y", fontsize=8)
            fig.colorbar(cs, ax=ax)
        ax = fig.add_subplot(gs[2, :])
        t, harm = np.asarray(tr["t"]), np.asarray(tr["harmonics"])
        floor = 1e-300
        ax.semilogy(t, np.maximum(harm[:, 0], floor), "k-", lw=1, label="max_y |ν̂₀ − ν̄| (x-mean)")
        for m in range(1, harm.shape[1]):
            ax.semilogy(t, np.maximum(harm[:, m], floor), lw=1, label=f"max_y |ν̂_{m}| (k_x = {m * s['kx']:.3g})")
        g = s["growth_rate_linear"]
        if g is not None and harm.shape[1] > 1:
            line = harm[0, 1] * np.exp(g * t)
            keep = line <= 3 * harm[:, 1:].max()
            ax.semilogy(t[keep], line[keep], "C0--", lw=1, label=f"e^(ωt), ω = {g:.4g} (k_x solver)")
        if s.get("y_mode_growth_rate") is not None:
            gy = s["y_mode_growth_rate"]
            line = max(harm[0, 0], 1e-300) * np.exp(gy * t)
            ax.semilogy(t, line, "k:", lw=1, label=f"y-only e^(ωt), ω = {gy:.3g}")
        pos = harm[harm > 0]
        if pos.size:
            ax.set_ylim(max(pos.min(), pos.max() * 1e-12) / 3, pos.max() * 3)
        ax.set_xlabel("t (1/shear rate)")
        ax.set_ylabel("harmonic amplitude")
        ax.set_title(
            f"{s['final_state']} at t = {s['t_final']:.4g}; growth {_g(s['growth_rate_measured'])} measured; "
            f"mass error {s['mass_error']:.1e}",
            fontsize=9,
        )
        ax.legend(fontsize=7)

    return draw


CAPTIONS = {
    "dynamics2d-bands-A": "Model A, ν̄ = 0.5, e = 0.9, H = 50: the banded state (mode 1) plus its most "
    "dangerous long streamwise wave (peak of the k_x solver's growth about the band), evolved on the "
    "x-periodic strip: ν(x, y) snapshots and the x-harmonics of ν against e^(ωt) of the k_x solver.",
    "dynamics2d-uniform-A150": "Model A, ν = 0.5, e = 0.9, H = 150: uniform shear + the k_x = 1 mode and "
    "the y-only mode (k_x = 0) at the same amplitude: which wins and the end state; ν(x, y) snapshots, "
    "x-mean and x-harmonics of ν against the linear rates.",
    "dynamics2d-dilute": "Model A, ν = 0.05, e = 0.9, H = 20 (y-only stable): uniform shear + its unstable "
    "k_x = 0.3 mode: the cluster it grows into; ν(x, y) snapshots and the x-harmonics against e^(ωt).",
}


def _register() -> None:
    for name in CASES:
        register_custom(name, CAPTIONS[name], _cached_compute(name), plot(name), key_numbers(name), size=(11.0, 9.0))


_register()

__all__ = [
    "CASES",
    "RESOLUTIONS",
    "Case",
    "Resolution",
    "band_base",
    "cache_inputs",
    "kx_scan",
    "peak_kx",
    "run_case",
    "user_options",
]

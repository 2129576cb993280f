"""One 2D run: :func:`evolve2d` (base state + k_x mode or noise → TS → diagnostics → files).

The time stepping is the 1D :class:`fem_band.dynamics.integrator.Integrator`
itself (its stops, step control and option defaults), under its own options
prefix ``fem_band_dyn2d_`` (``-fem_band_dyn2d_ts_type``, ``-fem_band_dyn2d_pc_type`` …).
"""

from __future__ import annotations

import json
import math
import os
import re
import time
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from fem_band.core.errors import ConvergenceError, InputError
from fem_band.dynamics.analysis import fit_growth
from fem_band.dynamics.integrator import DT_MIN, Integrator, Settings, Trajectory
from fem_band.dynamics2d.analysis import Harmonics, classify, modal_amplitude2d, perturbation_size2d, unstable_steady
from fem_band.dynamics2d.initial import (
    base_key,
    base_state,
    check_base,
    discrete_mode,
    kx_mode,
    kx_multiple,
    kx_solver,
    line_problem,
    mode_basis,
    noise2d,
    parse_init2d,
    strip_growth_rate,
    y_only_direction,
)
from fem_band.dynamics2d.problem import FlowProblem2D, check_size

PREFIX = "fem_band_dyn2d_"
#: the allowed period along the flow, in gaps (k_x = 2π/L_x from 6e-7 to 6e3): beyond it the
#: prism's 3D coordinates (circumradius ≈ L_x/2π against the unit gap) lose the digits that the
#: map back to flat (x, y) and the cell-edge grid need (L_x 1e300 or 1e-300 failed with NaN there)
LX_RANGE = (1e-3, 1e7)


class _AroundBase:
    """The problem as the integrator sees it: ``uniform_vector`` is the base state, so that its
    perturbation size (TS tolerance scaling, the steady guard) is measured from the base the
    run starts from, banded or uniform, not from uniform shear; everything else is ``pb``'s."""

    def __init__(self, pb: FlowProblem2D, x_base: np.ndarray):
        self._pb, self._base = pb, x_base.copy()

    def uniform_vector(self) -> np.ndarray:
        return self._base.copy()

    def __getattr__(self, name: str) -> Any:
        return getattr(self._pb, name)


@dataclass
class Run2D:
    problem: FlowProblem2D
    trajectory: Trajectory
    x_base: np.ndarray
    summary: dict[str, Any]


def evolve2d(
    model: Any,
    nu: float,
    H: float,
    e: float = 0.9,
    *,
    Lx: float,
    nx: int = 8,
    y_mesh: str = "uniform8",
    degree: int = 4,
    base: str = "uniform",
    init: str = "noise:0",
    amplitude: float = 1e-3,
    phase: float = 0.0,
    project: bool = True,
    y_mode: float = 0.0,
    settings: Settings | None = None,
    monitor: Callable[[float, float], None] | None = None,
    comm: Any = None,
    checkpoint: str | Path | None = None,
    checkpoint_every: int = 50,
) -> Run2D:
    """Evolve the base state of ``model`` at (ν̄, H, e) plus the perturbation ``init`` on
    the x-periodic strip of length ``Lx``; ``phase`` shifts a mode2d perturbation by
    ``phase``/k_x in x; ``y_mode`` > 0 adds the base's leading x-invariant (k_x = 0) mode
    with max |ν'| = ``y_mode`` (the y-only competitor of a k_x mode). Inputs are checked
    (InputError) before anything is built.
    ``comm`` with more than one rank: the time stepping runs on the distributed mesh
    (:mod:`.parallel`); initial data and diagnostics on the serial twin.
    ``init = "state:PATH"``: the state file PATH written by this function (``final_state.npz`` of
    ``write_outputs2d``, or a checkpoint) on the same strip and degree, continued from its time
    (``settings.t_start`` is replaced by it; ``settings.t_end`` must lie beyond); ``amplitude`` is
    then unused. ``checkpoint``: the current state is written there (same format, atomically)
    every ``checkpoint_every`` accepted steps and at the end (serial runs), so that a killed run
    can go on from it."""
    if not (math.isfinite(Lx) and LX_RANGE[0] <= Lx <= LX_RANGE[1]):
        raise InputError(
            f"Lx = {Lx:g} is outside the allowed range [{LX_RANGE[0]:g}, {LX_RANGE[1]:g}] "
            f"(kx = 2 pi / Lx in [{2 * math.pi / LX_RANGE[1]:.3g}, {2 * math.pi / LX_RANGE[0]:.4g}])"
        )
    if not (math.isfinite(amplitude) and amplitude > 0):
        raise InputError(f"amplitude = {amplitude} is outside the allowed range (0, inf)")
    if not (math.isfinite(y_mode) and y_mode >= 0):
        raise InputError(f"y_mode = {y_mode} is outside the allowed range [0, inf)")
    spec = parse_init2d(init)
    check_base(base)
    if not int(checkpoint_every) >= 1:
        raise InputError(f"checkpoint_every = {checkpoint_every} is outside the allowed range >= 1")
    if checkpoint is not None and comm is not None and comm.size > 1:
        raise InputError("checkpoint = a path is allowed for serial runs only (under MPI: --out's final state)")
    if spec.kind == "state" and not Path(spec.path).is_file():
        raise InputError(f"init = state:{spec.path} is not a file (allowed: a state file written by evolve2d)")
    if spec.kind == "mode2d" and abs(kx_multiple(spec.kx, Lx)) > int(nx) // 2:
        # the harmonics that dominant_kx, the travelling test and the steady guard see: m <= N_x/2
        raise InputError(
            f"init: kx = {spec.kx:g} is outside the allowed range for {nx} cells along x: |kx| <= "
            f"{int(nx) // 2} * 2 pi / Lx = {2 * math.pi * (int(nx) // 2) / Lx:.6g} (more cells along x, or a longer Lx)"
        )
    from fem_band.banded.meshes import mesh_nodes

    rule = re.fullmatch(r"(?:uniform|wall)(\d+)(?:-[0-9.]+)?", y_mesh)
    if rule:  # the 2D guard first: the 1D mesh's own guard would name another degree and size
        check_size(nx, int(rule.group(1)), degree)
    check_size(nx, mesh_nodes(y_mesh).size - 1, degree)
    settings = settings or Settings()
    start = None
    if spec.kind == "state":  # checked against the inputs before anything is built
        start = read_state2d(spec.path, model, nu, H, e, Lx=Lx, nx=nx, y_mesh=y_mesh, degree=degree, base=base)
        if not settings.t_end - start.t >= DT_MIN:
            raise InputError(
                f"t-end = {settings.t_end:g} is outside the allowed range "
                f"(t of state:{spec.path} = {start.t:.10g}, inf)"
            )
        settings = replace(settings, t_start=start.t, dt0=settings.dt0 if settings.dt0 is not None else start.dt)
    tic = time.perf_counter()
    pb = FlowProblem2D(model, nu, H, e, Lx=Lx, nx=nx, y_mesh=y_mesh, degree=degree)
    room = min(pb.nu_bar, pb.nu_lim - pb.nu_bar)
    if spec.kind != "state" and amplitude >= room:  # a file's start has no amplitude
        raise InputError(f"amplitude = {amplitude} is outside the allowed range (0, {room:g})")
    if y_mode >= room:
        raise InputError(f"y_mode = {y_mode} is outside the allowed range [0, {room:g})")
    p1 = line_problem(pb)
    base_info: dict[str, Any] = {}
    x_base = base_state(pb, p1, base, base_info)
    mode, basis, dm = None, None, None
    E = kx_solver(pb, x_base)
    linear_rate = strip_growth_rate(pb, x_base, E)
    if spec.kind == "mode2d":
        mode = kx_mode(pb, x_base, spec.kx, spec.n, E)
        basis = mode_basis(pb, x_base, mode, spec.kx)
        if project:  # the 2D operator's own eigenvector (initial.discrete_mode): one exponential
            dm = discrete_mode(pb, x_base, mode, basis)
            basis = dm.basis
        Br, Bi = basis
        d = math.cos(phase) * Br + math.sin(phase) * Bi
        x0 = x_base + amplitude * d / np.abs(d[pb.nu_dofs()]).max()
    elif spec.kind == "noise":
        x0 = noise2d(pb, x_base, amplitude, spec.seed)
    elif start is not None:
        pts = start.points_nu
        if (
            start.x.shape != (pb.size,)
            or pts.shape != pb.points[0].shape
            or not np.allclose(pts, pb.points[0], rtol=0, atol=1e-9 * pb.Lx)
        ):
            raise InputError(
                f"init = state:{spec.path} is on another strip: its nodes are not this strip's "
                f"(allowed: a state written by evolve2d on the same Lx, cells, y mesh and degree)"
            )
        x0 = start.x.copy()
    else:
        x0 = x_base.copy()
    ymode, y_n = None, None
    if y_mode > 0:
        ymode, d_y, y_n = y_only_direction(pb, x_base, E)
        x0 = x0 + y_mode * d_y
    x0[pb.wall_dofs] = pb.wall_values
    build = time.perf_counter() - tic
    tic = time.perf_counter()
    if comm is None or comm.size == 1:
        on_step = None
        count = [0]
        latest: list[tuple[float, np.ndarray, float]] = []  # the last accepted step, for a failing run
        if checkpoint is not None:

            def on_step(t: float, x: np.ndarray, dt: float) -> None:
                count[0] += 1
                latest[:] = [(t, x.copy(), dt)]
                if count[0] % int(checkpoint_every) == 0:
                    write_state2d(checkpoint, pb, t, x, dt, base=base)

        integ = Integrator(_AroundBase(pb, x_base), settings, prefix=PREFIX, linear_rate=linear_rate)  # type: ignore[arg-type]
        try:
            tr = integ.run(x0, monitor, on_step=on_step)
        except ConvergenceError:  # exit 3: its last accepted state is the checkpoint (to go on otherwise)
            if checkpoint is not None and latest and count[0] % int(checkpoint_every) != 0:
                write_state2d(checkpoint, pb, *latest[0], base=base)
            raise
        if checkpoint is not None:
            write_state2d(checkpoint, pb, tr.t_end, tr.x_end, float(tr.dt[-1]), base=base)
    else:
        from fem_band.dynamics2d.parallel import DistributedRun

        pb.check_state(x0)
        pd = FlowProblem2D(model, nu, H, e, Lx=Lx, nx=nx, y_mesh=y_mesh, degree=degree, comm=comm)
        tr = DistributedRun(pd, pb, settings, PREFIX).run(x0, x_base, linear_rate)
    wall = time.perf_counter() - tic
    growth = None
    if basis is not None:
        z = modal_amplitude2d(pb, tr.X, x_base, *basis)
        growth = fit_growth(tr.frames_t, z, perturbation_size2d(pb, tr.X, x_base))
    verdict = classify(pb, tr.frames_t, tr.X, tr.reason, tr.message, float(tr.rate[-1]))
    end_rate = None
    if verdict.final_state == "steady" and verdict.x_invariant:
        # the steady stop trusts the time stepper, whose large steps can damp a growing oscillatory
        # harmonic that sits at rounding (BDF2 at |ω|Δt of 2-80: measured, docs/dynamics2d.md); an
        # x-invariant end state is checked by the k_x solver about it at every carried harmonic
        end_rate = strip_growth_rate(pb, tr.x_end)
        verdict = unstable_steady(verdict, end_rate)
    snap = pb.snapshot(tr.x_end)
    bd = [pb.snapshot(x).beta_d for x in tr.X]
    mass0 = tr.mass[0]
    summary: dict[str, Any] = {
        "model": pb.model.name,
        "nu": pb.nu_bar,
        "H": pb.H_value,
        "e": pb.e_value,
        "Lx": pb.Lx,
        "base": base,
        "base_band": base_info or None,
        "init": init,
        "amplitude": None if spec.kind == "state" else amplitude,  # unused from a file
        "final_state": verdict.final_state,
        "complete": verdict.complete,
        "reason": verdict.reason,
        "speed": verdict.speed,
        "period": verdict.period,
        "x_invariant": verdict.x_invariant,
        "t_start": float(settings.t_start),
        "t_final": float(tr.t_end),
        "dominant_kx": Harmonics(pb).dominant_kx(tr.x_end - x_base),
        "growth_rate_measured": None if growth is None else growth.growth_rate,
        "frequency_measured": None if growth is None else growth.frequency,
        "growth_fit_window": None if growth is None else [growth.t_start, growth.t_stop],
        "growth_rate_error_estimate": None if growth is None else growth.error,
        "growth_rate_why_none": None if growth is None else growth.why_none,
        "growth_rate_linear": None if mode is None else float(mode.value.real),
        "frequency_linear": None if mode is None else float(mode.value.imag),
        "kx_linear": None if mode is None else spec.kx,
        "growth_rate_discrete": None if dm is None else dm.value.real,
        "frequency_discrete": None if dm is None else dm.value.imag,
        "projection_cosine": None if dm is None else dm.cosine,
        "growth_rate_linear_strip": linear_rate,
        "end_state_growth_rate": end_rate,
        "y_mode": y_mode,
        "y_mode_growth_rate": None if ymode is None else float(ymode.value.real),
        "y_mode_n": y_n,
        "mass_error": float(tr.info.get("mass_error", np.max(np.abs(tr.mass - mass0)) / abs(mass0))),
        "nu_min": snap.nu_min,
        "nu_max": snap.nu_max,
        "T_min": snap.T_min,
        "T_max": snap.T_max,
        "beta_d_walls": snap.beta_d,
        "beta_d_walls_mean_in_time": (
            float(np.trapezoid(bd, tr.frames_t) / (tr.frames_t[-1] - tr.frames_t[0]))
            if tr.frames_t[-1] > tr.frames_t[0]
            else snap.beta_d
        ),
        "steps": tr.steps,
        "rejected_steps": tr.rejected,
        "snes_failures": tr.snes_failures,
        "scheme": tr.scheme,
        "tol": settings.tol,
        "cells": [pb.strip.nx, pb.strip.ny],
        "y_mesh": pb.y_mesh,
        "degree": pb.degree,
        "unknowns": pb.size,
        "ranks": 1 if comm is None else comm.size,
        "cells_on_rank0": tr.info.get("local_cells", pb.strip.nx * pb.strip.ny),
        "build_time": build,
        "time_per_step": wall / max(tr.steps, 1),
        "unknowns_per_second": pb.size * max(tr.steps, 1) / wall if wall > 0 else None,
    }
    return Run2D(pb, tr, x_base, summary)


@dataclass(frozen=True)
class State2D:
    """A state file of :func:`write_state2d`: the state, its time, the last step and the ν nodes."""

    t: float
    x: np.ndarray
    dt: float
    points_nu: np.ndarray


def _strip_key(
    model: Any, nu: float, H: float, e: float, Lx: float, nx: int, y_mesh: str, degree: int
) -> dict[str, Any]:
    import dataclasses

    from fem_band.physics.models import get_model

    m = get_model(model)  # its parameters too (--param): another nu_max is another model under one name
    params = json.dumps(dataclasses.asdict(m), sort_keys=True, default=str) if dataclasses.is_dataclass(m) else repr(m)
    return {"model": str(m.name), "model_params": params,
            "nu": float(nu), "H": float(H), "e": float(e), "Lx": float(Lx), "nx": int(nx),
            "y_mesh": str(y_mesh), "degree": int(degree)}  # fmt: skip


def write_state2d(
    path: str | Path, pb: FlowProblem2D, t: float, x: np.ndarray, dt: float, base: str | None = None
) -> Path:
    """The state ``x`` at time ``t`` (last step ``dt``) with what it belongs to (model, ν̄, H, e,
    L_x, cells along x, y mesh, degree, the ν nodes, and the run's ``base`` if given: the
    integrator's scaling and the reported perturbation are about it), written to a temporary name and renamed: a
    kill during the write leaves the previous file whole. ``init = state:PATH`` reads it."""
    p = Path(path)
    key = _strip_key(pb.model, pb.nu_bar, pb.H_value, pb.e_value, pb.Lx, pb.strip.nx, pb.y_mesh, pb.degree)
    if base is not None:
        key["base"] = base_key(base)
    tmp = p.with_name(f".{p.stem}.tmp{os.getpid()}.npz")
    np.savez(tmp, t=float(t), x=x, dt=float(dt), points_nu=pb.points[0], strip=np.array(json.dumps(key)))
    os.replace(tmp, p)
    return p


def read_state2d(
    path: str | Path,
    model: Any,
    nu: float,
    H: float,
    e: float,
    *,
    Lx: float,
    nx: int,
    y_mesh: str,
    degree: int,
    base: str | None = None,
) -> State2D:
    """The state file at ``path``, checked to belong to this run's model, parameters, strip and
    degree, and to ``base`` if given and the file records one (files written before the base
    was recorded have none) (InputError naming what differs: a state is continued only on its
    own strip, about its own base)."""
    try:
        with np.load(path, allow_pickle=False) as z:  # a bare .npy array has no context manager: TypeError
            key, t, x = json.loads(str(z["strip"])), float(z["t"]), np.array(z["x"])
            dt, pts = float(z["dt"]), np.array(z["points_nu"])
        if not isinstance(key, dict):
            raise ValueError("its strip record is not a mapping")
    except (OSError, KeyError, ValueError, TypeError, EOFError, zipfile.BadZipFile) as err:
        raise InputError(f"init = state:{path} is not a state file written by evolve2d ({err})") from None
    want = _strip_key(model, nu, H, e, Lx, nx, y_mesh, degree)
    for k, v in want.items():
        got = key.get(k)
        same = math.isclose(got, v, rel_tol=1e-12) if isinstance(v, float) and isinstance(got, float) else got == v
        if not same:
            raise InputError(
                f"init = state:{path} was written for {k} = {got}, this run has {k} = {v} "
                f"(allowed: a state of the same model, parameters, Lx, cells along x, y mesh and degree)"
            )
    if base is not None and "base" in key and key["base"] != base_key(base):
        raise InputError(
            f"base = {base!r} is not the base of init = state:{path} (allowed: its own base, {key['base']!r})"
        )
    if not (math.isfinite(t) and t >= 0 and np.all(np.isfinite(x))):
        raise InputError(f"init = state:{path} holds a non-finite state or time")
    return State2D(t, x, dt if math.isfinite(dt) and dt > 0 else DT_MIN, pts)


def check_out(out: str | Path) -> Path:
    """The output directory, made and tried before the run (a run of hours must not end in a
    traceback at its first file): InputError if it is a file or cannot be written."""
    d = Path(out)
    if d.exists() and not d.is_dir():
        raise InputError(f"out = {str(out)!r} is a file: the allowed values are a directory, new or existing")
    try:
        d.mkdir(parents=True, exist_ok=True)
        probe = d / f".write-test{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as err:
        raise InputError(f"out = {str(out)!r} is not a writable directory ({err.strerror})") from None
    return d


def _atomic_savefig(fig: Any, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}.png")
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, path)


def _animation(plt: Any, xs: np.ndarray, ys: np.ndarray, t: np.ndarray, nu: np.ndarray, d: Path) -> Path | None:
    """nu.gif: ν(x, y) over the run (up to 60 frames), by matplotlib's Pillow writer (Pillow
    is a dependency of matplotlib: no new system package); None where it is unavailable."""
    from matplotlib import animation

    if not animation.writers.is_available("pillow"):
        return None
    frames = np.unique(np.linspace(0, t.size - 1, min(60, t.size)).astype(int))
    lo, hi = float(nu.min()), float(nu.max())
    fig, ax = plt.subplots(figsize=(6, 2.4))

    def draw(j: int) -> Any:
        ax.clear()
        ax.tricontourf(xs, ys, nu[j], levels=np.linspace(lo, hi + 1e-15, 30), cmap="viridis")
        ax.set_title(f"nu, t = {t[j]:.4g}")
        ax.set_xlabel("x (gaps)")
        return []

    anim = animation.FuncAnimation(fig, draw, frames=list(frames), blit=False)
    path = d / "nu.gif"
    tmp = d / f".nu.tmp{os.getpid()}.gif"
    anim.save(str(tmp), writer=animation.PillowWriter(fps=8))
    plt.close(fig)
    os.replace(tmp, path)
    return path


def write_outputs2d(run: Run2D, out: str | Path, max_frames: int = 200, snapshots: int = 4) -> dict[str, str]:
    """XDMF time series (ν, u, v, T as Q1 fields on the prism mesh, ParaView), PNG
    snapshots of ν(x, y), an animation (nu.gif) and an npz of the final state, each written to a temporary
    name and renamed (atomic)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from fem_band.core.compat import MPI, dolfinx

    pb, tr = run.problem, run.trajectory
    d = Path(out)
    d.mkdir(parents=True, exist_ok=True)
    files: dict[str, str] = {}
    V1 = dolfinx.fem.functionspace(pb.mesh, ("Lagrange", 1))
    funcs = {k: dolfinx.fem.Function(V1, name=k) for k in ("nu", "u", "v", "T")}
    keep = np.unique(np.linspace(0, tr.frames_t.size - 1, min(max_frames, tr.frames_t.size)).astype(int))
    xdmf = d / "series.xdmf"
    tmp = d / f".series.tmp{os.getpid()}.xdmf"
    with dolfinx.io.XDMFFile(MPI.COMM_SELF, str(tmp), "w") as f:
        f.write_mesh(pb.mesh)
        for j in keep:
            pb.U.x.array[:] = tr.X[j]
            for i, (k, fn) in enumerate(funcs.items()):
                c = pb.U.sub(i).collapse()
                if k == "T":
                    c.x.array[:] = np.exp(c.x.array)
                fn.interpolate(c)
                f.write_function(fn, float(tr.frames_t[j]))
    os.replace(tmp, xdmf)
    h5 = tmp.with_suffix(".h5")
    if h5.exists():
        os.replace(h5, d / "series.h5")
        text = xdmf.read_text().replace(h5.name, "series.h5")
        tmpx = d / f".series.fix{os.getpid()}"
        tmpx.write_text(text)
        os.replace(tmpx, xdmf)
    files["xdmf"] = str(xdmf)
    xs, ys = pb.xy[0]
    seam = np.isclose(xs, 0.0, atol=1e-12 * pb.Lx)  # x = 0 is x = L_x: drawn at both ends
    order = np.concatenate([np.arange(xs.size), np.nonzero(seam)[0]])
    xs = np.concatenate([xs, np.full(int(seam.sum()), pb.Lx)])
    ys = ys[order]
    nu_all = tr.X[:, pb.nu_dofs()][:, order]
    for n, j in enumerate(np.unique(np.linspace(0, tr.frames_t.size - 1, snapshots).astype(int))):
        fig, ax = plt.subplots(figsize=(7, 2.6))
        sc = ax.tricontourf(xs, ys, nu_all[j], levels=40, cmap="viridis")
        fig.colorbar(sc, ax=ax, label="nu")
        ax.set_xlabel("x (gaps)")
        ax.set_ylabel("y")
        ax.set_title(f"t = {tr.frames_t[j]:.4g}")
        fig.tight_layout()
        p = d / f"nu_{n:02d}.png"
        _atomic_savefig(fig, p)
        plt.close(fig)
        files[f"png_{n}"] = str(p)
    gif = _animation(plt, xs, ys, tr.frames_t, nu_all, d)
    if gif is not None:
        files["animation"] = str(gif)
    npz = d / "final_state.npz"
    write_state2d(npz, pb, tr.t_end, tr.x_end, float(tr.dt[-1]), base=str(run.summary["base"]))
    files["final_state"] = str(npz)
    return files


__all__ = [
    "LX_RANGE",
    "PREFIX",
    "Run2D",
    "State2D",
    "check_out",
    "evolve2d",
    "read_state2d",
    "write_outputs2d",
    "write_state2d",
]

"""One run from perturbed uniform shear to its final state: :func:`evolve`.

Uniform spectrum (FEM eigen-solver at the resolution policy's mesh: the labelled
eigenvalues, the one excited reported as the linear rate; then the same modes of the
time stepper's own linearisation, :mod:`.linearisation`: the eigenvector to start from
and to project on) → initial state → TS (:mod:`.integrator`), with the
diagnostics of every accepted step (:mod:`.analysis`) streamed into bounded
records → for a steady end state, polish, stability and branch distance
(:mod:`.outcome`) → :class:`Summary` (``as_dict()`` is the command line's JSON) →
files, written atomically (:func:`write_outputs`).
"""

from __future__ import annotations

import math
import os
import shutil
import signal
import tempfile
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from fem_band.core.compat import MPI, dolfinx
from fem_band.core.errors import ConvergenceError, InputError
from fem_band.dynamics.analysis import GrowthFit, LinearWindow, ModalProjector, dominant_mode
from fem_band.dynamics.initial import at_most, initial_state, parse_init, save_state
from fem_band.dynamics.integrator import EVOLVE, TOL_PER_AMPLITUDE, Integrator, Settings, Trajectory
from fem_band.dynamics.linearisation import stepper_spectrum
from fem_band.dynamics.outcome import Polished, Polisher
from fem_band.dynamics.problem import FlowProblem
from fem_band.dynamics.spaces import DEFAULT_DEGREE, DEFAULT_MESH, linear_resolution, mesh_from_nodes, resolved_spectrum
from fem_band.physics.uniform import beta_d
from fem_band.spectra.result import Mode, Spectrum

#: final states of a run that reached what it was asked for (or a physical end)
COMPLETE_STATES = ("steady", "t_end", "limit", "vacuum")
#: the largest linear-phase tolerance TOL_PER_AMPLITUDE × amplitude gives (a start of 1e-2 and more)
MAX_AMPLITUDE_TOL = 1e-5
#: columns the observer adds to each row of the trajectory
EXTRA_COLUMNS = ("size", "z_real", "z_imag", "beta_d")


@dataclass(frozen=True)
class Summary:
    """The numbers of one run (``as_dict()``: the JSON of ``fem-band evolve``; see docs/dynamics.md)."""

    model: str
    nu: float
    H: float
    e: float
    init: str
    amplitude: float  #: max |nu - nu_bar| asked for (mode, noise) or of the file's start
    final_state: str  #: steady, t_end, limit, vacuum or max_steps
    complete: bool  #: False: stopped at max_steps before t_end
    stop_message: str
    t_final: float
    beta_d_final: float
    beta_d_final_unpolished: float
    beta_d_uniform: float
    nu_min: float
    nu_max: float
    T_min: float
    T_max: float
    unpolished: dict[str, float]
    polished: bool
    polish_error: str | None
    mode_final: int
    stable_final: bool | None
    leading_eigenvalue_final: dict[str, float] | None
    distance_to_branch: float | None
    branches: list[dict[str, Any]]
    growth_rate_measured: float | None
    growth_rate_error: float | None  #: estimate of |measured − growth_rate_linear_mesh|
    growth_rate_why_none: str | None
    frequency_measured: float | None
    growth_fit_window: list[float]
    growth_rate_linear: float  #: the excited (or leading) mode's rate at the resolution policy's mesh
    frequency_linear: float
    growth_rate_linear_mesh: float  #: the same eigenvalue on the time stepper's own mesh and degree
    frequency_linear_mesh: float
    linear_resolution: dict[str, Any]
    mode_linear: int | None
    leading_eigenvalue_uniform: dict[str, float]
    leading_mode_uniform: int | None
    mass_error: float
    steps: int
    rejected_steps: int
    snes_failures: int
    scheme: str
    tol: float  #: TS tolerance of the linear phase (relative to the perturbation)
    tol_nonlinear: float  #: TS tolerance after it
    steady_tol: float
    mesh: str
    degree: int
    dofs: int
    series_rows: int  #: rows kept in series.npz (evenly thinned over the steps)
    series_frames: int  #: states kept (profiles in series.npz, frames of series.xdmf ≤ 400)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class Run:
    """Everything one run produced."""

    problem: FlowProblem
    trajectory: Trajectory
    spectrum: Spectrum
    growth: GrowthFit
    polished: Polished | None
    summary: Summary
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def amplitude(self) -> np.ndarray:
        """Modal amplitude z(t) at the kept rows."""
        e = self.trajectory.extra
        return e[:, 1] + 1j * e[:, 2]

    @property
    def beta_d(self) -> np.ndarray:
        """β_d(t) = ∫μu_y / ∫p at the kept rows."""
        return self.trajectory.extra[:, 3]


def check_amplitude(pb: FlowProblem, amplitude: float) -> None:
    """InputError unless 0 < amplitude < min(ν̄, ν_lim − ν̄) (ν stays inside (0, ν_lim));
    the bounds stated are rounded down, so that every value below them is accepted."""
    room = min(pb.nu_bar, pb.nu_lim - pb.nu_bar)
    if not (math.isfinite(amplitude) and 0 < amplitude < room):
        raise InputError(
            f"amplitude = {amplitude} is outside the allowed range (0, {at_most(room)}) "
            f"(nu must stay in (0, {at_most(pb.nu_lim)}))"
        )


def _linear_mode(uspec: Spectrum, spec_kind: str, mode_n: int) -> Mode:
    if spec_kind == "mode":  # the fit follows the mode that was excited
        return next(m for m in uspec.modes if m.n == mode_n)
    return uspec.modes[0]


def evolve(
    model: Any,
    nu: float,
    H: float,
    e: float = 0.9,
    *,
    init: str = "mode:1",
    amplitude: float = 1e-3,
    settings: Settings | None = None,
    mesh: str = DEFAULT_MESH,
    degree: int = DEFAULT_DEGREE,
    polish: bool = True,
    branches: bool = True,
    monitor: Callable[[float, float], None] | None = None,
) -> Run:
    """Evolve perturbed uniform shear of ``model`` at (ν̄, H, e) (see the module docstring)."""
    if not (math.isfinite(amplitude) and amplitude > 0):
        raise InputError(f"amplitude = {amplitude} is outside the allowed range (0, inf)")
    spec = parse_init(init)
    settings = settings or Settings()
    pb = FlowProblem(model, nu, H, e, mesh=mesh, degree=degree)
    if spec.kind != "file":
        check_amplitude(pb, amplitude)
    res = linear_resolution(pb.H_value, pb.e_value)  # size-guarded before any eigen-solve
    x0 = initial_state(pb, spec, amplitude, None) if spec.kind == "file" else None  # a bad file fails first
    if settings.tol_from_amplitude:  # the linear phase's tolerance from the start's size (TOL_PER_AMPLITUDE)
        a0 = float(np.max(np.abs(x0[pb.nu_dofs()] - pb.nu_bar))) if x0 is not None else amplitude
        settings = replace(settings, tol=max(settings.tol, min(TOL_PER_AMPLITUDE * a0, MAX_AMPLITUDE_TOL)))
    # the labelled spectrum at the resolution policy's mesh (the linear rate reported), then the
    # same modes of the time stepper's own linearisation (the start, the projection, the guard)
    rspec = resolved_spectrum(pb.uniform, max(6, spec.mode + 3), res, vectors=True)
    if not rspec.modes:
        raise ConvergenceError("the eigen-solver found no eigenvalue of uniform shear")
    wanted = {0}
    if spec.kind == "mode":
        k = next((i for i, m in enumerate(rspec.modes) if m.n == spec.mode), None)
        if k is None:
            initial_state(pb, spec, amplitude, rspec)  # the refusal, naming the modes found
        wanted.add(int(k))  # type: ignore[arg-type]
    uspec = stepper_spectrum(pb, rspec, wanted)
    if x0 is None:
        x0 = initial_state(pb, spec, amplitude, uspec)
    lead = _linear_mode(uspec, spec.kind, spec.mode)
    same = [m for m in rspec.modes if m.n == lead.n and (m.value.imag == 0) == (lead.value.imag == 0)]
    ref = min(same, key=lambda m: abs(m.value - lead.value)) if same else None
    linear_rate = uspec.modes[0].value.real
    integ = Integrator(pb, settings, linear_rate=linear_rate, scheme=EVOLVE)
    project = ModalProjector(pb, lead)
    xu = pb.uniform_vector()
    window = LinearWindow(room=min(pb.nu_bar, pb.nu_lim - pb.nu_bar))

    def observe(t: float, x: np.ndarray) -> tuple[float, float, float, float]:
        z = complex(project(x)[0])
        size = float(np.max(np.abs(x[pb.nu_dofs()] - pb.nu_bar)))
        D = float(np.max(np.abs(x - xu)))
        tol = settings.tol * integ.scale(D)
        window.offer(t, z, size, tol * (1.0 + float(np.max(np.abs(x)))) / D if D > 0 else 0.0)
        return size, z.real, z.imag, pb.beta_d(x)

    tr = integ.run(x0, monitor, observe)
    if spec.kind == "mode":
        growth = window.fit()
    else:
        growth = GrowthFit(
            None, None, 0.0, 0.0, 0, None,
            f"init {spec.kind}: the start is not one eigenvector, so there is no linear phase of one mode to measure",
        )  # fmt: skip
    x_end = tr.x_end
    snap = pb.snapshot(x_end)
    n_end = dominant_mode(pb, x_end)
    polished, perr = None, None
    if tr.reason == "steady" and polish:
        try:
            polished = Polisher(pb).polish(x_end, n_end, branches=branches)
        except ConvergenceError as exc:
            perr = str(exc)
    st = polished.state if polished else None
    lead_ref = ref.value if ref is not None else lead.value
    summary = Summary(
        model=pb.model.name,
        nu=pb.nu_bar,
        H=pb.H_value,
        e=pb.e_value,
        init=init,
        # from a file, --amplitude plays no part: the start's own max |nu - nu_bar| is reported
        amplitude=float(np.max(np.abs(x0[pb.nu_dofs()] - pb.nu_bar))) if spec.kind == "file" else amplitude,
        final_state=tr.reason,
        complete=tr.reason in COMPLETE_STATES,
        stop_message=tr.message,
        t_final=float(tr.t_end),
        beta_d_final=st.beta_d if st else snap.beta_d,
        beta_d_final_unpolished=snap.beta_d,
        beta_d_uniform=float(beta_d(pb.model, pb.nu_bar, pb.e_value)),
        nu_min=st.nu_min if st else snap.nu_min,
        nu_max=st.nu_max if st else snap.nu_max,
        T_min=st.T_min if st else snap.T_min,
        T_max=st.T_max if st else snap.T_max,
        unpolished={
            "nu_min": snap.nu_min,
            "nu_max": snap.nu_max,
            "T_min": snap.T_min,
            "T_max": snap.T_max,
            "beta_d": snap.beta_d,
        },
        polished=st is not None,
        polish_error=perr,
        mode_final=n_end,
        stable_final=st.stable if st else None,
        leading_eigenvalue_final=(
            None
            if st is None or st.leading_eigenvalue is None
            else {"real": st.leading_eigenvalue.real, "imag": st.leading_eigenvalue.imag}
        ),
        distance_to_branch=polished.distance if polished else None,
        branches=polished.branches if polished else [],
        growth_rate_measured=growth.growth_rate,
        growth_rate_error=growth.error,
        growth_rate_why_none=growth.why_none,
        frequency_measured=growth.frequency,
        growth_fit_window=[growth.t_start, growth.t_stop],
        growth_rate_linear=float(lead_ref.real),
        frequency_linear=float(lead_ref.imag),
        growth_rate_linear_mesh=float(lead.value.real),
        frequency_linear_mesh=float(lead.value.imag),
        linear_resolution={
            "complete": bool(rspec.complete),
            "found": ref is not None,
            "degree": res.degree,
            "cells": res.cells,
        },
        mode_linear=lead.n,
        leading_eigenvalue_uniform={"real": uspec.modes[0].value.real, "imag": uspec.modes[0].value.imag},
        leading_mode_uniform=uspec.modes[0].n,
        mass_error=float(tr.info["mass_error"]),
        steps=tr.steps,
        rejected_steps=tr.rejected,
        snes_failures=tr.snes_failures,
        scheme=tr.scheme,
        tol=settings.tol,
        tol_nonlinear=integ.tol_nonlinear(),
        steady_tol=settings.steady_tol,
        mesh=pb.mesh_name,
        degree=pb.degree,
        dofs=pb.size,
        series_rows=int(tr.rows.shape[0]),
        series_frames=int(tr.X.shape[0]),
    )
    return Run(pb, tr, uspec, growth, polished, summary, {"polish_error": perr})


#: the files of a run in its output directory (series.h5 is series.xdmf's data)
FILES = ("series.npz", "final_state.npz", "series.xdmf", "series.h5")


def check_out(out: str | Path) -> Path:
    """InputError (naming ``out``) unless the run's files can be written in ``out``: checked
    before computing. (The directory itself is probed by the caller.)"""
    d = Path(out)
    for name in FILES:
        f = d / name
        if f.is_dir():
            raise InputError(f"out = {str(out)!r}: {f} is a directory")
        if f.exists() and not os.access(f, os.W_OK):
            raise InputError(f"out = {str(out)!r}: {f} exists and is not writable")
    return d


def write_outputs(run: Run, out: str | Path, max_frames: int = 400) -> dict[str, str]:
    """npz time series, XDMF (ParaView: ν, u, v, T as P1 on the mesh of the P_p nodes)
    and the final state (npz that ``--init file:`` reads). Returns the paths.

    Atomic as a set: all files are written into a fresh directory beside them, then
    moved into place with os.replace with SIGINT held back, so an interrupt or a
    failure leaves either the complete new set or the old files, never a mix, and a
    path is returned only once its file is in place."""
    pb, tr = run.problem, run.trajectory
    d = Path(out)
    d.mkdir(parents=True, exist_ok=True)
    check_out(d)
    tmp = Path(tempfile.mkdtemp(dir=d, prefix=".evolve-"))
    try:
        _write_all(run, tmp, max_frames, pb, tr)
        old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            for name in FILES:
                os.replace(tmp / name, d / name)
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
    except OSError as exc:
        raise InputError(f"out = {str(out)!r}: cannot write the results ({exc.strerror or exc})") from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return {"npz": str(d / "series.npz"), "xdmf": str(d / "series.xdmf"), "final_state": str(d / "final_state.npz")}


def _write_all(run: Run, d: Path, max_frames: int, pb: FlowProblem, tr: Trajectory) -> None:
    y = pb.field(tr.X[0], 1)[0]
    prof = {k: [] for k in ("nu", "u", "v", "T")}  # type: dict[str, list[np.ndarray]]
    for x in tr.X:
        for name, i in (("nu", 0), ("u", 1), ("v", 2), ("T", 3)):
            yi, f = pb.field(x, i)
            f = np.exp(f) if name == "T" else f
            prof[name].append(f if yi.size == y.size else np.interp(y, yi, f))
    s = run.summary
    with open(d / "series.npz", "wb") as fh:
        np.savez(
            fh,
            t=tr.t,
            dt=tr.dt,
            y=y,
            rate=tr.rate,
            mass=tr.mass,
            beta_d=run.beta_d,
            amplitude_real=run.amplitude.real,
            amplitude_imag=run.amplitude.imag,
            t_profiles=tr.frames_t,
            growth_rate_linear=s.growth_rate_linear,
            frequency_linear=s.frequency_linear,
            **{k: np.array(v) for k, v in prof.items()},  # type: ignore[arg-type]
        )
    save_state(pb, tr.x_end, d / "final_state.npz")
    from dolfinx.io import XDMFFile

    msh = mesh_from_nodes(y)
    V1 = dolfinx.fem.functionspace(msh, ("Lagrange", 1))
    order = np.argsort(V1.tabulate_dof_coordinates()[:, 0])
    funcs = {k: dolfinx.fem.Function(V1, name=k) for k in prof}
    nf = tr.frames_t.size
    keep = np.unique(np.linspace(0, nf - 1, min(max_frames, nf)).astype(int))
    with XDMFFile(MPI.COMM_SELF, str(d / "series.xdmf"), "w") as f:
        f.write_mesh(msh)
        for j in keep:
            for k, fn in funcs.items():
                fn.x.array[order] = prof[k][j]
                f.write_function(fn, float(tr.frames_t[j]))


__all__ = ["COMPLETE_STATES", "FILES", "Run", "Summary", "check_amplitude", "check_out", "evolve", "write_outputs"]

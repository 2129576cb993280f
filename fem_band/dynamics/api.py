"""One run from perturbed uniform shear to its final state: :func:`evolve`.

Uniform spectrum (FEM eigen-solver on the time stepper's mesh) → initial state →
TS (:mod:`.integrator`) → diagnostics (:mod:`.analysis`) → for a steady end
state, polish, stability and branch distance (:mod:`.outcome`) → files.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fem_band.core.compat import MPI, dolfinx
from fem_band.core.errors import ConvergenceError, InputError
from fem_band.dynamics.analysis import GrowthFit, dominant_mode, fit_growth, modal_amplitude, perturbation_size
from fem_band.dynamics.initial import initial_state, parse_init, save_state, uniform_spectrum
from fem_band.dynamics.integrator import Integrator, Settings, Trajectory
from fem_band.dynamics.outcome import Polished, Polisher
from fem_band.dynamics.problem import FlowProblem
from fem_band.dynamics.spaces import DEFAULT_DEGREE, DEFAULT_MESH, mesh_from_nodes
from fem_band.physics.uniform import beta_d
from fem_band.spectra.result import Spectrum


@dataclass
class Run:
    """Everything one run produced."""

    problem: FlowProblem
    trajectory: Trajectory
    spectrum: Spectrum
    amplitude: np.ndarray  #: modal amplitude z(t) on the leading mode of uniform shear
    beta_d: np.ndarray  #: β_d(t) = ∫μu_y / ∫p
    growth: GrowthFit
    polished: Polished | None
    polish_error: str | None
    summary: dict[str, Any]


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
    if spec.kind != "file" and amplitude >= min(pb.nu_bar, pb.nu_lim - pb.nu_bar):
        raise InputError(
            f"amplitude = {amplitude} is outside the allowed range (0, {min(pb.nu_bar, pb.nu_lim - pb.nu_bar):g}) "
            f"(nu must stay in (0, {pb.nu_lim:g}))"
        )
    uspec = uniform_spectrum(pb, max(6, spec.mode + 3))
    if not uspec.modes:
        raise ConvergenceError("the eigen-solver found no eigenvalue of uniform shear")
    x0 = initial_state(pb, spec, amplitude, uspec)
    tr = Integrator(pb, settings).run(x0, monitor)
    lead = uspec.modes[0]
    if spec.kind == "mode":  # the fit follows the mode that was excited
        lead = next(m for m in uspec.modes if m.n == spec.mode)
    z = modal_amplitude(pb, tr.X, lead)
    size = perturbation_size(pb, tr.X)
    growth = fit_growth(tr.t, z, size, from_noise=spec.kind != "mode")
    bd = np.array([pb.snapshot(x).beta_d for x in tr.X])
    x_end = tr.X[-1]
    snap = pb.snapshot(x_end)
    n_end = dominant_mode(pb, x_end)
    polished, perr = None, None
    if tr.reason == "steady" and polish:
        try:
            polished = Polisher(pb).polish(x_end, n_end, branches=branches)
        except ConvergenceError as exc:
            perr = str(exc)
    mass0 = tr.mass[0]
    st = polished.state if polished else None
    summary: dict[str, Any] = {
        "model": pb.model.name,
        "nu": pb.nu_bar,
        "H": pb.H_value,
        "e": pb.e_value,
        "init": init,
        "amplitude": amplitude,
        "final_state": tr.reason,
        "stop_message": tr.message,
        "t_final": float(tr.t[-1]),
        "beta_d_final": st.beta_d if st else snap.beta_d,
        "beta_d_final_unpolished": snap.beta_d,
        "beta_d_uniform": float(beta_d(pb.model, pb.nu_bar, pb.e_value)),
        "nu_min": st.nu_min if st else snap.nu_min,
        "nu_max": st.nu_max if st else snap.nu_max,
        "T_min": st.T_min if st else snap.T_min,
        "T_max": st.T_max if st else snap.T_max,
        "unpolished": {
            "nu_min": snap.nu_min,
            "nu_max": snap.nu_max,
            "T_min": snap.T_min,
            "T_max": snap.T_max,
            "beta_d": snap.beta_d,
        },
        "polished": st is not None,
        "polish_error": perr,
        "mode_final": n_end,
        "stable_final": st.stable if st else None,
        "leading_eigenvalue_final": (
            None
            if st is None or st.leading_eigenvalue is None
            else {"real": st.leading_eigenvalue.real, "imag": st.leading_eigenvalue.imag}
        ),
        "distance_to_branch": polished.distance if polished else None,
        "branches": polished.branches if polished else [],
        "growth_rate_measured": growth.growth_rate,
        "frequency_measured": growth.frequency,
        "growth_fit_window": [growth.t_start, growth.t_stop],
        "growth_rate_linear": lead.value.real,
        "frequency_linear": lead.value.imag,
        "mode_linear": lead.n,
        "leading_eigenvalue_uniform": {"real": uspec.modes[0].value.real, "imag": uspec.modes[0].value.imag},
        "leading_mode_uniform": uspec.modes[0].n,
        "mass_error": float(np.max(np.abs(tr.mass - mass0)) / abs(mass0)),
        "steps": tr.steps,
        "rejected_steps": tr.rejected,
        "snes_failures": tr.snes_failures,
        "scheme": tr.scheme,
        "tol": settings.tol,
        "steady_tol": settings.steady_tol,
        "mesh": pb.mesh_name,
        "degree": pb.degree,
        "dofs": pb.size,
    }
    return Run(pb, tr, uspec, z, bd, growth, polished, perr, summary)


def write_outputs(run: Run, out: str | Path, max_frames: int = 400) -> dict[str, str]:
    """npz time series, XDMF (ParaView: ν, u, v, T as P1 on the mesh of the P_p nodes)
    and the final state (npz that ``--init file:`` reads). Returns the paths."""
    pb, tr = run.problem, run.trajectory
    d = Path(out)
    d.mkdir(parents=True, exist_ok=True)
    y = pb.field(tr.X[0], 1)[0]
    prof = {k: [] for k in ("nu", "u", "v", "T")}  # type: dict[str, list[np.ndarray]]
    for x in tr.X:
        for name, i in (("nu", 0), ("u", 1), ("v", 2), ("T", 3)):
            yi, f = pb.field(x, i)
            f = np.exp(f) if name == "T" else f
            prof[name].append(f if yi.size == y.size else np.interp(y, yi, f))
    npz = d / "series.npz"
    np.savez(
        npz,
        t=tr.t,
        dt=tr.dt,
        y=y,
        rate=tr.rate,
        mass=tr.mass,
        beta_d=run.beta_d,
        amplitude_real=run.amplitude.real,
        amplitude_imag=run.amplitude.imag,
        growth_rate_linear=run.summary["growth_rate_linear"],
        frequency_linear=run.summary["frequency_linear"],
        **{k: np.array(v) for k, v in prof.items()},  # type: ignore[arg-type]
    )
    final = d / "final_state.npz"
    save_state(pb, tr.X[-1], final)
    xdmf = d / "series.xdmf"
    from dolfinx.io import XDMFFile

    msh = mesh_from_nodes(y)
    V1 = dolfinx.fem.functionspace(msh, ("Lagrange", 1))
    order = np.argsort(V1.tabulate_dof_coordinates()[:, 0])
    funcs = {k: dolfinx.fem.Function(V1, name=k) for k in prof}
    keep = np.unique(np.linspace(0, tr.t.size - 1, min(max_frames, tr.t.size)).astype(int))
    with XDMFFile(MPI.COMM_SELF, str(xdmf), "w") as f:
        f.write_mesh(msh)
        for j in keep:
            for k, fn in funcs.items():
                fn.x.array[order] = prof[k][j]
                f.write_function(fn, float(tr.t[j]))
    return {"npz": str(npz), "xdmf": str(xdmf), "final_state": str(final)}


__all__ = ["Run", "evolve", "write_outputs"]

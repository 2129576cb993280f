"""What a trajectory says: the modal amplitude, the fitted linear growth, the dominant mode.

Modal amplitude z(t): the perturbation X − X_uniform projected (weighted least
squares, every field scaled by its size in the eigenvector) on the real and
imaginary parts of an eigenvector X̂ of uniform shear; in the linear phase
X − X_uniform = Re(c X̂ e^{ωt}), so the coefficients (α, β) of (Re X̂, Im X̂) give
z = α − iβ = c e^{ωt}: ln|z| grows at ω_r and arg z turns at ω_i.

Linear phase: the samples before max|ν − ν̄| first exceeds ``LINEAR_FACTOR`` times
its initial value (the nonlinear terms are then ≤ that factor times the initial
amplitude, relative); from noise, the first half of that window is left out
(the decay of the other modes). Growth rate and frequency are the least-squares
slopes of ln|z| and of the unwrapped arg z over it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fem_band.dynamics.problem import FlowProblem
from fem_band.spectra.result import Mode

LINEAR_FACTOR = 10.0


@dataclass(frozen=True)
class GrowthFit:
    growth_rate: float | None
    frequency: float | None
    t_start: float
    t_stop: float
    samples: int


def mode_vectors(pb: FlowProblem, mode: Mode) -> tuple[np.ndarray, np.ndarray]:
    """(Re X̂, Im X̂) of an eigenvector in the time stepper's unknowns (θ' = T'/T0)."""
    assert mode.vector is not None
    out = []
    for part in (np.real, np.imag):
        X = np.zeros(pb.size)
        fields = {k: (mode.vector[k][0], part(np.asarray(mode.vector[k][1], dtype=complex))) for k in ("nu", "u", "v")}
        fields["theta"] = (mode.vector["T"][0], part(np.asarray(mode.vector["T"][1], dtype=complex)) / pb.uniform.T0)
        out.append(pb.set_fields(X, fields))
    return out[0], out[1]


def modal_amplitude(pb: FlowProblem, X: np.ndarray, mode: Mode) -> np.ndarray:
    """z(t) of every row of X (see the module docstring). All four fields take part, each
    weighted by the inverse of its size in the eigenvector: the ν part of a travelling
    mode can be real to 1e-9 (a standing oscillation of the density), its phase is in u, v, T."""
    Xr, Xi = mode_vectors(pb, mode)
    w = np.ones(pb.size)
    for _, dofs in pb.sub:
        big = max(np.abs(Xr[dofs]).max(), np.abs(Xi[dofs]).max())
        w[dofs] = 1.0 / big if big > 0 else 0.0
    basis = np.column_stack([w * Xr, w * Xi])
    if np.linalg.norm(basis[:, 1]) <= 1e-12 * np.linalg.norm(basis[:, 0]):
        basis = basis[:, :1]
    D = ((X - pb.uniform_vector()[None, :]) * w[None, :]).T
    coef = np.linalg.lstsq(basis, D, rcond=None)[0]
    return coef[0] - 1j * coef[1] if coef.shape[0] == 2 else coef[0].astype(complex)


def perturbation_size(pb: FlowProblem, X: np.ndarray) -> np.ndarray:
    """max |ν − ν̄| over the nodes, per sample."""
    return np.asarray(np.max(np.abs(X[:, pb.nu_dofs()] - pb.nu_bar), axis=1))


def fit_growth(t: np.ndarray, z: np.ndarray, size: np.ndarray, from_noise: bool = False) -> GrowthFit:
    """Least-squares growth rate (and frequency) over the linear phase."""
    if size.size < 3 or size[0] <= 0:
        return GrowthFit(None, None, 0.0, 0.0, 0)
    over = np.nonzero(size > LINEAR_FACTOR * size[0])[0]
    stop = int(over[0]) if over.size else size.size
    start = stop // 2 if from_noise else 0
    sel = slice(start, stop)
    tt, zz = t[sel], z[sel]
    if tt.size < 3 or np.any(zz == 0) or tt[-1] <= tt[0]:
        return GrowthFit(None, None, float(t[0]), float(t[stop - 1]), int(tt.size))
    g = float(np.polyfit(tt, np.log(np.abs(zz)), 1)[0])
    ph = np.unwrap(np.angle(zz))
    w = float(np.polyfit(tt, ph, 1)[0])
    return GrowthFit(g, w, float(tt[0]), float(tt[-1]), int(tt.size))


def dominant_mode(pb: FlowProblem, x: np.ndarray, nmax: int = 40) -> int:
    """The n of the largest cosine coefficient |2∫(ν − ν̄) cos nπ(y + ½) dy| (0: uniform)."""
    y, nu = pb.field(x, 0)
    yy = np.linspace(-0.5, 0.5, 4001)
    d = np.interp(yy, y, nu) - pb.nu_bar
    if np.max(np.abs(d)) <= 1e-14:
        return 0
    w = np.full(yy.size, yy[1] - yy[0])
    w[[0, -1]] *= 0.5  # trapezoid weights
    c = [abs(np.sum(w * d * np.cos(n * np.pi * (yy + 0.5)))) for n in range(1, nmax + 1)]
    return int(np.argmax(c)) + 1


__all__ = ["GrowthFit", "LINEAR_FACTOR", "dominant_mode", "fit_growth", "modal_amplitude", "perturbation_size"]

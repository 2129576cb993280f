"""What a trajectory says: the modal amplitude, the fitted linear growth, the dominant mode.

Modal amplitude z(t): the perturbation X − X_uniform projected (weighted least
squares, every field scaled by its size in the eigenvector) on the real and
imaginary parts of an eigenvector X̂ of uniform shear; in the linear phase
X − X_uniform = Re(c X̂ e^{ωt}), so the coefficients (α, β) of (Re X̂, Im X̂) give
z = α − iβ = c e^{ωt}: ln|z| grows at ω_r and arg z turns at ω_i.

Linear phase (:class:`LinearWindow`, fed at every accepted step, bounded memory):
the samples before max|ν − ν̄| first exceeds ``LINEAR_FACTOR`` times its initial
value (the nonlinear terms are then ≤ that factor times the initial amplitude,
relative). Growth rate and frequency are the least-squares slopes of ln|z| and of
the unwrapped arg z over it, at the accepted step times. Only a start on one
eigenvector has a linear phase to measure (from noise or a file the other modes'
decay and the nonlinear terms are in z from the start: no rate is claimed).

Error estimate of the fitted rate (``GrowthFit.error``), the sum of
* |g₁ − g₂|: the slopes over the first and the second half of the window differ by
  what the nonlinear terms and any decaying modes change along it;
* (|g| + 1/(t₁ − t₀)) · max|ν − ν̄| / min(ν̄, ν_lim − ν̄): the nonlinear terms' share,
  first order in the largest perturbation of the window relative to the room ν has:
  the fields slaved quadratically to the mode add a relative c·|z| to z (a rate error
  ~ c|z|·|g|), and their fast start-up a constant offset (~ c|z|/(t₁ − t₀));

A rate is claimed only when ln|z| changes by at least ``MIN_LOG_CHANGE`` over the
window (a few short steps say nothing about the rate: from 1e-2 at ν̄ 0.2, H 30 the
first five steps gave a rate 12 % off).
* ``STEP_FACTOR`` · N·τ/(t₁ − t₀): the time stepper's share (N steps in the window,
  each with a local relative error ≤ τ = TS tolerance / perturbation size, which
  accumulates coherently along a single exponential).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fem_band.dynamics.problem import FlowProblem
from fem_band.dynamics.series import Thinned
from fem_band.spectra.result import Mode

LINEAR_FACTOR = 10.0
#: safety factor on the time stepper's share N·τ/(t₁ − t₀) of the error estimate (measured:
#: the actual error is 1.6–1.8 times N·τ/(t₁ − t₀) for model A, docs/dynamics.md)
STEP_FACTOR = 4.0
#: least change of ln|z| over the window for a rate to be claimed
MIN_LOG_CHANGE = 0.1
#: samples of the linear window kept (evenly thinned beyond)
WINDOW_SAMPLES = 4096


@dataclass(frozen=True)
class GrowthFit:
    growth_rate: float | None
    frequency: float | None
    t_start: float
    t_stop: float
    samples: int
    error: float | None = None  #: estimate of |growth_rate − the time stepper's linear rate|
    why_none: str | None = None  #: why there is no rate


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


class ModalProjector:
    """z of a state on one eigenvector (the module docstring). All four fields take part, each
    weighted by the inverse of its size in the eigenvector: the ν part of a travelling
    mode can be real to 1e-9 (a standing oscillation of the density), its phase is in u, v, T."""

    def __init__(self, pb: FlowProblem, mode: Mode):
        Xr, Xi = mode_vectors(pb, mode)
        w = np.ones(pb.size)
        for _, dofs in pb.sub:
            big = max(np.abs(Xr[dofs]).max(), np.abs(Xi[dofs]).max())
            w[dofs] = 1.0 / big if big > 0 else 0.0
        basis = np.column_stack([w * Xr, w * Xi])
        if np.linalg.norm(basis[:, 1]) <= 1e-12 * np.linalg.norm(basis[:, 0]):
            basis = basis[:, :1]
        self.w = w
        self.pinv = np.linalg.pinv(basis)
        self.xu = pb.uniform_vector()

    def __call__(self, X: np.ndarray) -> np.ndarray:
        """z of each row of X (or of the one state X)."""
        D = (np.atleast_2d(X) - self.xu[None, :]) * self.w[None, :]
        coef = self.pinv @ D.T
        z = coef[0] - 1j * coef[1] if coef.shape[0] == 2 else coef[0].astype(complex)
        return z if np.ndim(X) == 2 else z[:1]


def modal_amplitude(pb: FlowProblem, X: np.ndarray, mode: Mode) -> np.ndarray:
    """z(t) of every row of X (see :class:`ModalProjector`)."""
    return ModalProjector(pb, mode)(X)


def perturbation_size(pb: FlowProblem, X: np.ndarray) -> np.ndarray:
    """max |ν − ν̄| over the nodes, per sample."""
    return np.asarray(np.max(np.abs(np.atleast_2d(X)[:, pb.nu_dofs()] - pb.nu_bar), axis=1))


class LinearWindow:
    """The linear phase, fed one accepted step at a time (bounded memory): see the module docstring."""

    def __init__(self, room: float = 1.0, capacity: int = WINDOW_SAMPLES):
        self.room = float(room)  #: min(ν̄, ν_lim − ν̄): the scale of a nonlinear perturbation
        self.size_max = 0.0
        self.samples = Thinned(capacity)
        self.size0: float | None = None
        self.closed = False
        self.steps = 0  #: accepted steps inside the window
        self.tau = 0.0  #: the largest local relative tolerance over the window

    def offer(self, t: float, z: complex, size: float, tau: float = 0.0) -> None:
        if self.closed:
            return
        if self.size0 is None:
            self.size0 = size
        if size > LINEAR_FACTOR * self.size0:
            self.closed = True
            return
        self.steps += 1
        self.size_max = max(self.size_max, size)
        self.tau = max(self.tau, tau)
        self.samples.offer((t, z))

    def fit(self) -> GrowthFit:
        rows = self.samples.items()
        if len(rows) < 6 or not self.size0:
            t0 = rows[0][0] if rows else 0.0
            t1 = rows[-1][0] if rows else 0.0
            return GrowthFit(None, None, t0, t1, len(rows), None, "fewer than 6 samples in the linear phase")
        t = np.array([r[0] for r in rows])
        z = np.array([r[1] for r in rows])
        if np.any(z == 0) or t[-1] <= t[0]:
            return GrowthFit(None, None, float(t[0]), float(t[-1]), t.size, None, "no growth to fit")
        g, w = _slopes(t, z)
        if abs(g) * (t[-1] - t[0]) < MIN_LOG_CHANGE:
            return GrowthFit(
                None, None, float(t[0]), float(t[-1]), int(t.size), None,
                f"ln|z| changed by {abs(g) * (t[-1] - t[0]):.2g} < {MIN_LOG_CHANGE:g} over the linear window: "
                f"too short to measure a rate",
            )  # fmt: skip
        h = t.size // 2
        g1, _ = _slopes(t[: h + 1], z[: h + 1])
        g2, _ = _slopes(t[h:], z[h:])
        span = t[-1] - t[0]
        nonlinear = (abs(g) + 1.0 / span) * self.size_max / self.room
        err = abs(g1 - g2) + nonlinear + STEP_FACTOR * self.steps * self.tau / span
        return GrowthFit(g, w, float(t[0]), float(t[-1]), int(t.size), float(err))


def _slopes(t: np.ndarray, z: np.ndarray) -> tuple[float, float]:
    g = float(np.polyfit(t, np.log(np.abs(z)), 1)[0])
    w = float(np.polyfit(t, np.unwrap(np.angle(z)), 1)[0])
    return g, w


def fit_growth(t: np.ndarray, z: np.ndarray, size: np.ndarray) -> GrowthFit:
    """Least-squares growth rate (and frequency) over the linear phase of a recorded series."""
    lw = LinearWindow(capacity=max(int(t.size), 2))
    for ti, zi, si in zip(t, z, size):
        lw.offer(float(ti), complex(zi), float(si))
    return lw.fit()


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


__all__ = [
    "GrowthFit",
    "LINEAR_FACTOR",
    "LinearWindow",
    "ModalProjector",
    "dominant_mode",
    "fit_growth",
    "modal_amplitude",
    "perturbation_size",
]

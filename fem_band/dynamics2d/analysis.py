"""What a 2D trajectory says: the modal amplitude of a k_x mode, the dominant k_x,
and the kind of final state.

Modal amplitude: as in 1D (:mod:`fem_band.dynamics.analysis`), the perturbation
X − X_base projected by weighted least squares on (Re, Im) of X̂(y) e^{i k x}; in the
linear phase it is c e^{ωt}, and :func:`fem_band.dynamics.analysis.fit_growth`
(reused) fits ω over the same linear window.

Harmonics: ν at the dofs on the cell edges x = j L_x/N_x (uniform in x: the GLL
nodes include the cell ends) Fourier-transformed along x for each y;
``dominant_kx`` = 2π m/L_x for the m ≥ 1 of largest Σ_y |ν̂_m(y)|².

Final state at t_end: ``travelling`` when the last state is the state at 2/3 of
the run shifted in x (every harmonic, relative mismatch ≤ ``SHIFT_TOL``), with the
speed of that shift (a shift below 1e-6 L_x is no travelling: a nearly steady state
whose rate is still above steady-tol is ``undetermined``); ``steady``/``limit`` come
from the integrator; otherwise the run has not shown its final state
(``undetermined``, complete: false).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fem_band.dynamics2d.problem import FlowProblem2D

SHIFT_TOL = 1e-3


def modal_amplitude2d(
    pb: FlowProblem2D, X: np.ndarray, x_base: np.ndarray, Br: np.ndarray, Bi: np.ndarray
) -> np.ndarray:
    w = np.ones(pb.size)
    for _, dofs in pb.sub:
        big = max(np.abs(Br[dofs]).max(), np.abs(Bi[dofs]).max())
        w[dofs] = 1.0 / big if big > 0 else 0.0
    basis = np.column_stack([w * Br, w * Bi])
    D = ((X - x_base[None, :]) * w[None, :]).T
    coef = np.linalg.lstsq(basis, D, rcond=None)[0]
    return np.asarray(coef[0] - 1j * coef[1])


def perturbation_size2d(pb: FlowProblem2D, X: np.ndarray, x_base: np.ndarray) -> np.ndarray:
    d = pb.nu_dofs()
    return np.asarray(np.max(np.abs(X[:, d] - x_base[None, d]), axis=1))


class Harmonics:
    """ν on the uniform x grid of the cell edges, by y: its x-Fourier coefficients."""

    def __init__(self, pb: FlowProblem2D):
        xs, ys = pb.xy[0]
        j = np.rint(xs / pb.strip.h)
        on = np.abs(xs - j * pb.strip.h) <= 1e-9 * pb.strip.h
        yv = np.unique(np.round(ys[on], 12))
        self.grid = np.full((yv.size, pb.strip.nx), -1, dtype=np.int64)
        rows = np.searchsorted(yv, np.round(ys[on], 12))
        self.grid[rows, (j[on].astype(np.int64)) % pb.strip.nx] = pb.nu_dofs()[on]
        if np.any(self.grid < 0):  # pragma: no cover - structural
            raise RuntimeError("nu dofs missing on the cell-edge grid")
        self.k = 2 * np.pi * np.arange(pb.strip.nx // 2 + 1) / pb.Lx

    def coefficients(self, x: np.ndarray) -> np.ndarray:
        """ν̂_m(y), m = 0 … N_x/2 (rows: y)."""
        return np.fft.rfft(x[self.grid], axis=1) / self.grid.shape[1]

    def dominant_kx(self, x: np.ndarray) -> float:
        c = self.coefficients(x)
        power = np.sum(np.abs(c[:, 1:]) ** 2, axis=0)
        if power.size == 0 or power.max() <= 1e-28:
            return 0.0
        return float(self.k[1 + int(np.argmax(power))])


@dataclass(frozen=True)
class Verdict:
    final_state: str
    complete: bool
    speed: float | None
    period: float | None
    reason: str


def classify(
    pb: FlowProblem2D, t: np.ndarray, X: np.ndarray, integrator_reason: str, message: str, rate: float = np.nan
) -> Verdict:
    if integrator_reason in ("steady", "limit"):
        return Verdict(integrator_reason, True, None, None, message)
    H = Harmonics(pb)
    i_a = int(np.searchsorted(t, t[-1] * 2.0 / 3.0))
    if t.size < 3 or i_a >= t.size - 1:
        return Verdict("undetermined", False, None, None, f"{message}; too few samples to classify")
    ca, cb = H.coefficients(X[i_a]), H.coefficients(X[-1])
    k = H.k
    power = np.sum(np.abs(cb[:, 1:]) ** 2, axis=0)
    m = 1 + int(np.argmax(power)) if power.size else 1
    # the shift s that maps the earlier dominant harmonic onto the last: ν̂(t_b) = ν̂(t_a) e^{−i k s}
    row = int(np.argmax(np.abs(cb[:, m])))
    dphi = np.angle(cb[row, m] / ca[row, m]) if ca[row, m] != 0 else 0.0
    s = -dphi / k[m]
    mism = np.abs(cb[:, 1:] - ca[:, 1:] * np.exp(-1j * k[None, 1:] * s))
    rel = float(mism.max() / max(np.abs(cb[:, 1:]).max(), 1e-300))
    if rel <= SHIFT_TOL and abs(s) <= 1e-6 * pb.Lx:
        return Verdict(
            "undetermined",
            False,
            None,
            None,
            f"{message}; the state is not moving along x (the last third changed it by {rel:.2g} relative) "
            f"but its rate {float(rate):.3g} is above steady-tol: nearly steady, run longer",
        )
    if rel <= SHIFT_TOL and np.abs(cb[:, 1:]).max() > 1e-10:
        speed = float(s / (t[-1] - t[i_a]))
        return Verdict(
            "travelling", True, speed, None, f"{message}; travelling at speed {speed:.6g} (shift mismatch {rel:.2g})"
        )
    return Verdict(
        "undetermined",
        False,
        None,
        None,
        f"{message}; the last state is not steady, not at the limit and not a shifted copy of the state at "
        f"t = {t[i_a]:.6g} (mismatch {rel:.2g}): run longer (periodic and irregular states are not yet told apart)",
    )


__all__ = ["Harmonics", "SHIFT_TOL", "Verdict", "classify", "modal_amplitude2d", "perturbation_size2d"]

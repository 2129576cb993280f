"""What a 2D trajectory says: the modal amplitude of a k_x mode, the dominant k_x,
and the kind of final state.

Modal amplitude: as in 1D (:mod:`fem_band.dynamics.analysis`), the perturbation
X − X_base projected by weighted least squares on (Re, Im) of X̂(y) e^{i k x}; in the
linear phase it is c e^{ωt}, and :func:`fem_band.dynamics.analysis.fit_growth`
(reused) fits ω over the same linear window.

Harmonics: ν at the dofs on the cell edges x = j L_x/N_x (uniform in x: the GLL
nodes include the cell ends) Fourier-transformed along x for each y;
``dominant_kx`` = 2π m/L_x for the m ≥ 1 of largest Σ_y |ν̂_m(y)|².

Final state (:func:`classify`), from the recorded frames, as the 1D evolve reports its
outcome: ``steady`` (x-invariant or not) and ``limit`` are the integrator's stops; the
others are read off the *signature* — what an x-shift leaves unchanged, ν̂_0(y) − ν̄ and
|ν̂_m(y)| for m ≥ 1 — by its return map d(τ) = ‖A(t_last − τ) − A(t_last)‖/‖A(t_last)‖:
``travelling`` (d ≈ 0 over the last third while the state moves; speed from the phase of the
dominant harmonic, so a shift is known modulo its wavelength), ``periodic`` (d returns to ≈ 0
at τ = P and 2P; a drift per period is reported as a speed: periodic in a moving frame),
``irregular`` (sustained swings of d without a return), else ``undetermined``
(complete: false: a transient, or a record too short).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from fem_band.dynamics2d.problem import FlowProblem2D

SHIFT_TOL = 1e-3


def field_weights(pb: FlowProblem2D, Br: np.ndarray, Bi: np.ndarray) -> np.ndarray:
    """Per-dof weights 1/(each field's largest entry in the mode): the fields' scales differ by decades."""
    w = np.ones(pb.size)
    for _, dofs in pb.sub:
        big = max(np.abs(Br[dofs]).max(), np.abs(Bi[dofs]).max())
        w[dofs] = 1.0 / big if big > 0 else 0.0
    return w


def modal_amplitude2d(
    pb: FlowProblem2D, X: np.ndarray, x_base: np.ndarray, Br: np.ndarray, Bi: np.ndarray
) -> np.ndarray:
    w = field_weights(pb, Br, Bi)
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
    x_invariant: bool | None = None  #: of a steady state: ν independent of x (to X_INVARIANT_TOL)


#: relative size of ν's x-harmonics m >= 1 (to its x-mean) below which a steady state is
#: x-invariant: a harmonic of size a decaying at rate λ moves the state at λa, so a steady stop at
#: steady-tol 1e-9 leaves harmonics of ~1e-9/|λ|; this bound is met for |λ| ≥ 2e-3
X_INVARIANT_TOL = 1e-6
#: relative distance of the shift-invariant signature at which a state has returned (periodic)
#: or stayed put (travelling)
RETURN_TOL = 1e-3
#: the signature must first move away by this much before a return counts
RISE = 10 * RETURN_TOL
#: local minima of the distance-to-the-last-state (none a return) for a record to be irregular
MIN_SWINGS = 6
#: largest change (factor) of the signature's size and of its rate of change over the last half
#: of the record for a motion to count as sustained (a decaying oscillation is a transient)
SUSTAIN = 2.0
#: largest drift of the signature's mean between the last two quarters, relative to its swings
DRIFT = 0.5


def signature(H: Harmonics, x: np.ndarray, nu_bar: float) -> np.ndarray:
    """What a shift along x leaves unchanged: ν̂_0(y) − ν̄ and |ν̂_m(y)|, m >= 1, for every y row."""
    c = H.coefficients(x)
    return np.concatenate([c[:, 0].real - nu_bar, np.abs(c[:, 1:]).ravel()])


class ReturnMap:
    """The distance d(τ) = ‖A(t_last − τ) − A(t_last)‖ / ‖A(t_last)‖ of the signature A (a local
    cubic in time between the recorded frames: linear interpolation alone errs by ~Δt²|A''|/8,
    3e-3 of A at 25 frames a period, above RETURN_TOL) and its minima: a time-periodic state returns
    (d = 0) at τ = P, 2P, …; a travelling wave keeps d = 0 throughout."""

    def __init__(self, t: np.ndarray, A: np.ndarray):
        self.t, self.A = np.asarray(t, float), np.asarray(A, float)
        self.scale = max(float(np.linalg.norm(self.A[-1])), float(np.abs(self.A).max()) * 1e-12, 1e-300)

    def state(self, tq: float) -> np.ndarray:
        return at_time(self.t, self.A, tq)

    def d(self, tau: float) -> float:
        return float(np.linalg.norm(self.state(self.t[-1] - tau) - self.A[-1]) / self.scale)

    def at_frames(self) -> tuple[np.ndarray, np.ndarray]:
        """(τ_j, d_j) at the frames, τ ascending (the last frame left out)."""
        tau = self.t[-1] - self.t[:-1][::-1]
        dist = np.linalg.norm(self.A[:-1][::-1] - self.A[-1], axis=1) / self.scale
        return tau, dist

    def refine(self, lo: float, hi: float, n: int = 400) -> tuple[float, float]:
        """(τ, d) of the least d on [lo, hi] (a fine grid between frames, d is piecewise smooth there)."""
        from scipy.interpolate import CubicSpline

        taus = np.linspace(lo, hi, n)
        tq = self.t[-1] - taus
        a = max(int(np.searchsorted(self.t, tq.min())) - 4, 0)
        b = min(int(np.searchsorted(self.t, tq.max())) + 4, self.t.size)
        Y = CubicSpline(self.t[a:b], self.A[a:b], axis=0)(tq) if b - a >= 4 else np.array([self.state(x) for x in tq])
        ds = np.linalg.norm(Y - self.A[-1], axis=1) / self.scale
        i = int(np.argmin(ds))
        return float(taus[i]), float(ds[i])

    def minima(self) -> list[tuple[float, float]]:
        """Refined local minima (τ, d) of d after it first rose above RISE, τ ascending."""
        tau, dist = self.at_frames()
        risen = np.nonzero(dist > RISE)[0]
        if risen.size == 0:
            return []
        out = []
        for j in range(int(risen[0]) + 1, tau.size - 1):
            if dist[j] <= dist[j - 1] and dist[j] <= dist[j + 1]:
                out.append(self.refine(tau[j - 1], tau[j + 1]))
        return out


def shift_between(H: Harmonics, xa: np.ndarray, xb: np.ndarray, s: float | None = None) -> tuple[float, float]:
    """(s, mismatch): the x-shift s with ν̂_m(b) ≈ ν̂_m(a) e^{−i k_m s} (from the dominant
    harmonic's phase at its largest row, so modulo its wavelength; or the given ``s``) and the
    largest relative mismatch over all harmonics at that shift."""
    ca, cb = H.coefficients(xa), H.coefficients(xb)
    k = H.k
    if s is None:
        power = np.sum(np.abs(cb[:, 1:]) ** 2, axis=0)
        m = 1 + int(np.argmax(power)) if power.size else 1
        row = int(np.argmax(np.abs(cb[:, m])))
        dphi = np.angle(cb[row, m] / ca[row, m]) if ca[row, m] != 0 else 0.0
        s = float(-dphi / k[m])
    mism = np.abs(cb[:, 1:] - ca[:, 1:] * np.exp(-1j * k[None, 1:] * s))
    return s, float(mism.max() / max(np.abs(cb[:, 1:]).max(), 1e-300))


def tracked_shift(H: Harmonics, t: np.ndarray, X: np.ndarray, t0: float) -> float:
    """The x-shift of the state from t0 to the last frame, summed frame by frame
    (:func:`shift_between` of consecutive states: each is known only modulo a wavelength of
    the dominant harmonic, so the shift over a long interval is the sum of the short ones;
    valid while the state moves less than half a wavelength between frames)."""
    j = int(np.searchsorted(t, t0, side="right"))
    states = [at_time(t, X, t0)] + [X[i] for i in range(j, t.size)]
    return float(sum(shift_between(H, a, b)[0] for a, b in zip(states[:-1], states[1:])))


def trend(t: np.ndarray, y: np.ndarray) -> float:
    """The factor by which y changes over t, by a least-squares fit of ln y (inf where y vanishes)."""
    if y.size < 3 or np.any(y <= 0):
        return np.inf
    g = float(np.polyfit(t, np.log(y), 1)[0])
    return float(np.exp(abs(g) * (t[-1] - t[0])))


def drift(t: np.ndarray, A: np.ndarray) -> float:
    """‖mean of A over the third quarter − over the fourth‖ / RMS of A about its mean over the last
    half of the record (time averages): ≪ 1 for a statistically stationary motion, ≳ 1 where the
    state still drifts under its swings."""
    h = t >= t[0] + (t[-1] - t[0]) / 2.0
    th, Ah = t[h], A[h]
    mid = 0.5 * (th[0] + th[-1])
    q3, q4 = th <= mid, th >= mid
    if q3.sum() < 2 or q4.sum() < 2:
        return np.inf
    mean = lambda m: np.trapezoid(Ah[m], th[m], axis=0) / (th[m][-1] - th[m][0])  # noqa: E731
    m_all = np.trapezoid(Ah, th, axis=0) / (th[-1] - th[0])
    rms = float(np.sqrt(np.trapezoid(np.sum((Ah - m_all) ** 2, axis=1), th) / (th[-1] - th[0])))
    return float(np.linalg.norm(mean(q3) - mean(q4)) / max(rms, 1e-300))


def sustained(t: np.ndarray, A: np.ndarray) -> bool:
    """Over the last half of the record neither ‖A‖ nor ‖dA/dt‖ (between frames) changes by SUSTAIN
    or more, and the mean of A does not drift (:func:`drift` ≤ DRIFT)."""
    h = t >= t[0] + (t[-1] - t[0]) / 2.0
    th, Ah = t[h], A[h]
    if th.size < 4:
        return False
    rate = np.linalg.norm(np.diff(Ah, axis=0), axis=1) / np.diff(th)
    tm = 0.5 * (th[1:] + th[:-1])
    return trend(th, np.linalg.norm(Ah, axis=1)) < SUSTAIN and trend(tm, rate) < SUSTAIN and drift(t, A) <= DRIFT


def at_time(t: np.ndarray, Y: np.ndarray, tq: float) -> np.ndarray:
    """Y (rows at the times t) at tq by the cubic spline through the 8 nearest frames."""
    from scipy.interpolate import CubicSpline

    j = int(np.clip(np.searchsorted(t, tq), 1, t.size - 1))
    lo, hi = max(j - 4, 0), min(j + 4, t.size)
    if hi - lo < 4:
        a = (tq - t[j - 1]) / (t[j] - t[j - 1])
        return np.asarray((1 - a) * Y[j - 1] + a * Y[j])
    return np.asarray(CubicSpline(t[lo:hi], Y[lo:hi], axis=0)(tq))


#: growth rate above which an x-invariant steady end state is unstable (rounding of the k_x
#: solver's leading eigenvalue is ~1e-14 at these gaps)
UNSTABLE_END_RATE = 1e-12


def unstable_steady(verdict: Verdict, end_rate: float) -> Verdict:
    """The verdict of a steady x-invariant stop given the largest growth rate of the end state
    over the strip's harmonics (k_x solver about it): unchanged where that is ≤
    :data:`UNSTABLE_END_RATE`; otherwise the state is steady but no attractor — the time stepper
    stopped on a state it cannot leave at its step size — so the run is not complete, and says so
    (not a silent "steady")."""
    if not (end_rate > UNSTABLE_END_RATE):  # a NaN rate (nothing solved) is no verdict either
        if math.isfinite(end_rate):
            return verdict
        why = f"{verdict.reason}; the end state's linear stability is unknown (no eigenvalue found)"
        return replace(verdict, complete=False, reason=why)
    why = (
        f"{verdict.reason}; but the end state is linearly unstable (growth rate {end_rate:.3g} at a harmonic "
        "the strip carries): the time stepper's steps damped it, so this is no final state (rerun with "
        "a step cap, e.g. -fem_band_dyn2d_ts_adapt_dt_max)"
    )
    return replace(verdict, complete=False, reason=why)


def classify(
    pb: FlowProblem2D, t: np.ndarray, X: np.ndarray, integrator_reason: str, message: str, rate: float = np.nan
) -> Verdict:
    """The kind of the long-time state from the recorded frames (t, X) (module docstring):

    * ``steady``/``limit``: the integrator's stops; a steady state says whether it is x-invariant;
    * ``travelling`` (speed c): the shift-invariant signature stayed within RETURN_TOL over the last
      third of the record while the state moved along x, the last state the one at 2/3 of the record
      shifted by c Δt (every harmonic within SHIFT_TOL);
    * ``periodic`` (period P; ``speed`` the drift per period where it is a periodic wave in a moving
      frame): the signature returns to within RETURN_TOL of the last state at τ = P and again at
      2P, after having moved away (≥ RISE) — two periods in the record;
    * ``irregular``: the signature keeps swinging (at least MIN_SWINGS minima of its distance to the
      last state within the last half of the record) without any return within RETURN_TOL, and the
      motion is sustained (neither the signature's size nor its rate of change trends by SUSTAIN
      over the last half: a decaying oscillation is a transient) and stationary (its mean over the
      third and the fourth quarter differ by at most DRIFT times its swings: a drift under the
      swings is a transient too);
    * otherwise ``undetermined`` (complete: false): a transient, or too short a record.
    """
    H = Harmonics(pb)
    if integrator_reason in ("steady", "limit"):
        inv = None
        if integrator_reason == "steady":
            c = H.coefficients(X[-1])
            inv = bool(np.abs(c[:, 1:]).max(initial=0.0) <= X_INVARIANT_TOL * max(np.abs(c[:, 0]).max(), 1e-300))
            message += "; x-invariant" if inv else "; varying along x"
        return Verdict(integrator_reason, True, None, None, message, inv)
    if t.size < 8:
        return Verdict("undetermined", False, None, None, f"{message}; too few samples to classify")
    A = np.array([signature(H, x, pb.nu_bar) for x in X])
    rm = ReturnMap(t, A)
    tau, dist = rm.at_frames()
    span = float(t[-1] - t[0])
    i_a = int(np.searchsorted(t, t[-1] - span / 3.0))
    if np.all(dist[tau <= span / 3.0] <= RETURN_TOL) and i_a < t.size - 1:
        # the shift tracked frame by frame (one pair of states gives it only modulo the dominant
        # harmonic's wavelength, which would turn the other harmonics), the mismatch at it
        s = tracked_shift(H, t, X, float(t[i_a]))
        _, rel = shift_between(H, X[i_a], X[-1], s)
        if rel <= SHIFT_TOL and abs(s) <= 1e-6 * pb.Lx:
            return Verdict(
                "undetermined",
                False,
                None,
                None,
                f"{message}; the state is not moving along x (the last third changed it by {rel:.2g} relative) "
                f"but its rate {float(rate):.3g} is above steady-tol: nearly steady, run longer",
            )
        if rel <= SHIFT_TOL and np.abs(H.coefficients(X[-1])[:, 1:]).max() > 1e-10:
            speed = float(s / (t[-1] - t[i_a]))
            why = f"{message}; travelling at speed {speed:.6g} (shift mismatch {rel:.2g})"
            return Verdict("travelling", True, speed, None, why)
    mins = rm.minima()
    back = [(x, dv) for x, dv in mins if dv <= RETURN_TOL]
    for P1, d1 in back:  # the least τ that returns again at 2τ (a one-dimensional signature also
        if 2 * P1 > span:  # returns inside a period, where it passes its last value going the other way)
            break
        tau2, d2 = rm.refine(max(2 * P1 - 0.1 * P1, 0.0), min(2 * P1 + 0.1 * P1, span))
        if d2 <= RETURN_TOL:
            P = tau2 / 2.0
            s = tracked_shift(H, t, X, float(t[-1] - tau2))
            drift = abs(s) > 1e-6 * pb.Lx and np.abs(H.coefficients(X[-1])[:, 1:]).max() > 1e-10
            moving = float(s / tau2) if drift else None
            where = f" in a frame moving at {moving:.6g}" if moving is not None else ""
            return Verdict(
                "periodic",
                True,
                moving,
                float(P),
                f"{message}; time-periodic{where}, period {P:.6g} (returns within {max(d1, d2):.2g})",
            )
    if back:
        return Verdict(
            "undetermined",
            False,
            None,
            None,
            f"{message}; the state returned after {back[0][0]:.6g} but not again at twice that within the record: "
            "run longer",
        )
    half = [x for x, _ in mins if x <= span / 2.0]
    if len(half) >= MIN_SWINGS and sustained(t, A):
        least = min(dv for _, dv in mins)
        return Verdict(
            "irregular",
            True,
            None,
            None,
            f"{message}; irregular: {len(mins)} near-returns over the record, none within {RETURN_TOL:g} "
            f"(closest {least:.2g})",
        )
    return Verdict(
        "undetermined",
        False,
        None,
        None,
        f"{message}; the last state is not steady, not at the limit, not travelling, not periodic and not "
        f"yet irregular (the signature has swung {len(mins)} times): run longer",
    )


__all__ = [
    "MIN_SWINGS",
    "RETURN_TOL",
    "RISE",
    "SHIFT_TOL",
    "DRIFT",
    "SUSTAIN",
    "drift",
    "X_INVARIANT_TOL",
    "at_time",
    "Harmonics",
    "ReturnMap",
    "Verdict",
    "classify",
    "field_weights",
    "modal_amplitude2d",
    "perturbation_size2d",
    "shift_between",
    "tracked_shift",
    "signature",
    "sustained",
    "trend",
]

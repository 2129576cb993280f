"""Result types shared by the three spectral routes.

An eigenvalue ω of X(y,t) = X̂(y) e^{ωt}: Re ω > 0 is growth, Im ω ≠ 0 a
travelling wave. Every route returns a :class:`Spectrum`: eigenvalues sorted by
decreasing real part, each a :class:`Mode` labelled with its mode number n (or
None) and kind, plus how many were requested and how many converged.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: relative rounding of an eigenvalue's own digits: the least error :func:`kind_of` assumes
KIND_RTOL = 1e-10

#: the verdict of a growth rate within its error of zero
NEUTRAL = "neutral within rounding"


def verdict(rate: float, error: float = 0.0) -> str:
    """ "unstable" when the growth rate exceeds its absolute error, "stable" when it
    lies below minus it, else :data:`NEUTRAL` (the one place a verdict is made:
    the sign of a value within its rounding says nothing)."""
    err = abs(float(error)) if np.isfinite(error) else np.inf
    if rate > err:
        return "unstable"
    if rate < -err:
        return "stable"
    return NEUTRAL


def kind_of(omega: complex, error: float = 0.0, rtol: float = KIND_RTOL) -> str:
    """ "stationary" if Im ω is zero within the value's error, else "travelling": the one
    labelling rule of every route.

    ``error`` is the route's absolute error of ω (its solve or rounding error: e.g. the
    difference between two resolutions, or between the polished and the raw value); at least
    ``rtol`` |ω| is assumed. Why absolute: a small eigenvalue's rounding is set by the whole
    spectrum's scale, not by itself (A, ν = 0.05, H = 5, k_x = 0.1: ω = 8.2e-4 with
    |Im ω| = 5e-13 from rounding, a relative 6e-10, was labelled travelling)."""
    tol = max(float(error), rtol * abs(omega))
    return "travelling" if abs(omega.imag) > tol else "stationary"


@dataclass(frozen=True)
class Mode:
    """One eigenvalue with its label. ``vector`` (optional) is the eigenfunction
    as a dict of field name -> (y, values)."""

    value: complex
    n: int | None
    kind: str
    vector: dict[str, Any] | None = field(default=None, compare=False, repr=False)

    @property
    def growth_rate(self) -> float:
        return float(self.value.real)

    @property
    def frequency(self) -> float:
        return float(self.value.imag)

    def as_dict(self) -> dict[str, Any]:
        return {
            "real": float(self.value.real),
            "imag": float(self.value.imag),
            "mode": None if self.n is None else int(self.n),
            "kind": self.kind,
        }


@dataclass
class Spectrum:
    """Leading eigenvalues, largest real part first.

    ``requested`` is how many were asked for; ``converged`` how many the solver
    delivered (fewer means the solver says it could not find the rest: check
    :attr:`complete`). ``info`` holds method-specific diagnostics.
    """

    method: str
    modes: list[Mode]
    requested: int
    info: dict[str, Any] = field(default_factory=dict)
    #: supremum of the accumulation point(s) of the continuous spectrum (ω∞ of
    #: :func:`fem_band.physics.uniform.accumulation_rate`) when it lies above the last
    #: reported eigenvalue; eigenvalues cluster there and no finite list of
    #: eigenfunctions represents that part of the spectrum.
    accumulation: float | None = None
    #: eigenvalues dropped as under-resolved that lie above the last reported
    #: one: the list has holes there and is not the leading part of the spectrum
    holes: int = 0
    #: reasons not to trust the numbers (e.g. ill-conditioning); any makes the
    #: result incomplete
    warnings: list[str] = field(default_factory=list)
    #: absolute error bound of the growth rate Re ω (rounding of the assembled
    #: operator, the solve's error); 0 where a route states none. A growth rate
    #: within it of zero is :data:`NEUTRAL`, neither stable nor unstable
    rate_error: float = 0.0

    @property
    def converged(self) -> int:
        return len(self.modes)

    @property
    def complete(self) -> bool:
        """All requested eigenvalues were delivered (or the shortfall is the
        accumulation point, reported in ``accumulation``), with no under-resolved
        eigenvalue dropped above the last one delivered, and no warning."""
        return (
            (self.converged >= self.requested or self.accumulation is not None)
            and self.holes == 0
            and not self.warnings
        )

    @property
    def growth_rate(self) -> float:
        """Largest real part of the spectrum: leading eigenvalue or accumulation point."""
        rates = [m.value.real for m in self.modes[:1]]
        if self.accumulation is not None:
            rates.append(self.accumulation)
        if not rates:
            raise LookupError(f"{self.method}: no eigenvalue converged")
        return float(max(rates))

    @property
    def verdict(self) -> str:
        """The stability verdict of the leading eigenvalue (:func:`verdict`)."""
        if not self.modes:
            return verdict(self.growth_rate, self.rate_error) if self.accumulation is not None else "unknown"
        return verdict(self.modes[0].value.real, self.rate_error)

    @property
    def values(self) -> np.ndarray:
        return np.array([m.value for m in self.modes], dtype=complex)

    @property
    def least_stable(self) -> Mode:
        if not self.modes:
            raise LookupError(f"{self.method}: no eigenvalue converged")
        return self.modes[0]

    def as_dict(self) -> dict[str, Any]:
        return {
            "method": self.method,
            "requested": self.requested,
            "converged": self.converged,
            "complete": self.complete,
            "accumulation_point": self.accumulation,
            "unresolved_above": self.holes,
            "warnings": list(self.warnings),
            "verdict": self.verdict,
            "rate_error": float(self.rate_error),
            "eigenvalues": [m.as_dict() for m in self.modes],
        }


def sort_modes(modes: list[Mode]) -> list[Mode]:
    """Largest real part first; among equal real parts, the positive frequency first."""
    return sorted(modes, key=lambda m: (-m.value.real, -m.value.imag))


def cut_at_accumulation(
    modes: list[Mode], nev: int, w_inf: float | None, unresolved: list[complex] | None = None
) -> tuple[list[Mode], float | None]:
    """Apply the accumulation point ω∞ to a sorted candidate list, the same rule
    on every route. ω∞ is reported (and only eigenvalues clearly above it kept)
    when it lies above the nev-th candidate, or when fewer than nev candidates
    exist and the list has reached ω∞: a candidate, or an eigenvalue dropped as
    under-resolved (``unresolved``), lies at or below ω∞ (within 1 %). Any
    other shortfall is a resolution limit, and the Spectrum stays incomplete."""
    if w_inf is None or not np.isfinite(w_inf):
        return modes[:nev], None
    if len(modes) >= nev and modes[nev - 1].value.real > w_inf:
        return modes[:nev], None
    tol = 1e-6 * abs(w_inf)
    above = [m for m in modes if m.value.real > w_inf + tol]
    reached = len(above) < len(modes) or any(w.real <= w_inf + 1e-2 * abs(w_inf) for w in (unresolved or []))
    if len(modes) < nev and not reached:
        return modes[:nev], None
    return above[:nev], float(w_inf)


def count_holes(modes: list[Mode], dropped: list[complex], w_inf: float | None) -> int:
    """How many dropped (under-resolved) eigenvalues lie above the last reported
    mode (and above the accumulation point, where unresolvable ones cluster)."""
    if not dropped:
        return 0
    floor = modes[-1].value.real if modes else -np.inf
    if w_inf is not None and np.isfinite(w_inf):
        floor = max(floor, w_inf + 1e-2 * abs(w_inf))
    return int(sum(1 for w in dropped if w.real > floor))


def mode_basis(y: np.ndarray, nmax: int) -> tuple[np.ndarray, np.ndarray]:
    """cos(nπ(y+1/2)) and sin(nπ(y+1/2)) for n = 0..nmax on nodes ``y`` (rows n):
    the basis of :func:`dominant_mode_number`, to be built once per node set."""
    arg = np.pi * np.outer(np.arange(0, nmax + 1), np.asarray(y) + 0.5)
    return np.cos(arg), np.sin(arg)


def dominant_mode_number_fft(y: np.ndarray, fields: dict[str, np.ndarray], nmax: int) -> int | None:
    """As :func:`dominant_mode_number`, in O(N log N) memory and time for large
    meshes: each field is resampled (linearly) at N = 2·(nmax + 1) uniform
    midpoints of [0, 1] and transformed by the orthonormal DCT-II (ν, T: cos
    nπs, n = 0 … N−1) or DST-II (u, v: sin nπs, n = 1 … N), whose squared
    coefficients are each mode's share of the field (Parseval). Why: the
    quadrature projection forms a dense (nmax + 1) × nodes basis, 3 GB at
    3300 cells of degree 8."""
    import scipy.fft

    N = 2 * (int(nmax) + 1)
    s = (np.arange(N) + 0.5) / N
    energy = np.zeros(N + 1)
    total = 0.0
    for name, f in fields.items():
        f = np.asarray(f)
        g = np.interp(s, np.asarray(y) + 0.5, f.real) + 1j * np.interp(s, np.asarray(y) + 0.5, np.imag(f))
        norm2 = float(np.sum(np.abs(g) ** 2))
        if norm2 <= 0.0:
            continue
        if name in ("nu", "T"):
            c = scipy.fft.dct(g.real, type=2, norm="ortho") + 1j * scipy.fft.dct(g.imag, type=2, norm="ortho")
            energy[:N] += np.abs(c) ** 2 / norm2
        else:
            c = scipy.fft.dst(g.real, type=2, norm="ortho") + 1j * scipy.fft.dst(g.imag, type=2, norm="ortho")
            energy[1:] += np.abs(c) ** 2 / norm2
        total += 1.0
    if total == 0.0:
        return None
    energy = energy[: int(nmax) + 1] / total
    best = int(np.argmax(energy))
    return best if energy[best] >= 0.5 else None


def dominant_mode_number(
    y: np.ndarray,
    weights: np.ndarray,
    fields: dict[str, np.ndarray],
    nmax: int,
    basis: tuple[np.ndarray, np.ndarray] | None = None,
) -> int | None:
    """Mode number n of an eigenfunction of the uniform state: the n whose
    cos(nπ(y+1/2)) (for ν, T) and sin(nπ(y+1/2)) (for u, v) capture the most of
    its energy, by quadrature with ``weights`` on nodes ``y``. Fields are scaled
    to unit norm first so that none dominates by its units. n = 0 is the
    temperature mode (T' = const). Returns None when no n in 0..nmax captures
    a clear majority (a non-uniform base state). ``basis``: :func:`mode_basis`
    of (y, nmax), when the caller labels many vectors on one node set.
    """
    n = np.arange(0, nmax + 1)
    cos, sin = basis if basis is not None else mode_basis(y, nmax)
    energy = np.zeros(nmax + 1)
    total = 0.0
    for name, f in fields.items():
        f = np.asarray(f)
        norm2 = float(np.sum(weights * np.abs(f) ** 2))
        if norm2 <= 0.0:
            continue
        b = cos if name in ("nu", "T") else sin
        coeff = b @ (weights * f)
        # normalisation: ∫cos² = 1/2 (n>0), 1 (n=0); ∫sin² = 1/2
        nrm = np.where(n == 0, 1.0, 0.5)
        energy += np.abs(coeff) ** 2 / nrm / norm2
        total += 1.0
    if total == 0.0:
        return None
    energy /= total
    best = int(np.argmax(energy))
    if energy[best] < 0.5:
        return None
    return best


def orientation(y: np.ndarray, nu: np.ndarray, n: int) -> float:
    """+1 or −1: the sign that makes the density part of an eigenvector of mode n
    have a non-negative cosine coefficient ∫ Re ν̂ cos(nπ(y + 1/2)) dy.

    An eigenvector's sign is arbitrary (SLEPc's depends on the platform's
    rounding); this convention makes "sign +1" of a branch or of an initial
    perturbation name the same member of a symmetric pair on every stack: for
    n = 1 the density excess at the wall y = −1/2."""
    order = np.argsort(y)
    ys = np.asarray(y, dtype=float)[order]
    f = np.real(np.asarray(nu))[order] * np.cos(int(n) * np.pi * (ys + 0.5))
    c = float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(ys)))
    return -1.0 if c < 0.0 else 1.0


__all__ = [
    "orientation",
    "NEUTRAL",
    "Mode",
    "Spectrum",
    "count_holes",
    "cut_at_accumulation",
    "dominant_mode_number",
    "dominant_mode_number_fft",
    "KIND_RTOL",
    "kind_of",
    "mode_basis",
    "sort_modes",
    "verdict",
]

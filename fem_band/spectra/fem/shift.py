"""The choice of shift σ of shift-and-invert: functions that return a shift.

SLEPc returns the eigenvalues whose real part is nearest σ; for σ right of the
spectrum those are the ones of largest real part, which is what is wanted. The
first shift comes from the settings (or a user's ``-<prefix>eps_target``), moved
right of the low-mode Ritz probe, or, on large meshes of the uniform state, put
just right of the mode-number scan's leader (a complex shift for a travelling
leader). After each solve, :func:`next_shift` accepts the result or moves σ.
The reasons and measurements are in docs/methods-fem.md.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from fem_band.core.errors import ConvergenceError
from fem_band.spectra.fem.scan import ScanResult


@dataclass(frozen=True)
class ShiftSettings:
    """``target``: first shift, in units of the base shear rate; ``margin``: a
    result is accepted when every resolved eigenvalue lies left of
    σ − margin·|σ|, otherwise σ moves right (at most ``max_retargets`` times);
    ``probe_modes``: modes per field of the Ritz probe (0: no probe);
    ``scan_modes``: meshes resolving at least this many mode numbers use the
    mode-number scan (0: never); ``scan_ratio``: its coarse geometric step."""

    target: float = 0.1
    margin: float = 0.05
    max_retargets: int = 12
    probe_modes: int = 6
    scan_modes: int = 100
    scan_ratio: float = 1.15


@dataclass(frozen=True)
class Shift:
    """A shift σ = ``target`` + i·``imag``; ``accept``: the acceptance gap when it
    differs from margin·|σ| (the scan's first shift); ``retargets``: moves right so
    far; ``moved_in``: the shift moved left once, towards a leader SLEPc stopped
    short of."""

    target: float
    imag: float = 0.0
    accept: float | None = None
    retargets: int = 0
    moved_in: bool = False

    @property
    def complex(self) -> bool:
        return self.imag != 0.0


def right_of(w: float, target: float, margin: float) -> float:
    """The shift moved right of the real part ``w`` found at or right of ``target``."""
    return w + max(abs(w), 2.0 * margin * abs(target))


def just_right_of(w: float, margin: float, rate_scale: float) -> float:
    """A shift right of ``w`` by 2·margin·|w| (so that w passes the acceptance
    test), at least by 1e-6 of the rate scale when w ≈ 0."""
    return float(w + max(2.0 * margin * abs(w), 1e-6 * rate_scale))


def cluster_gap(w: float, spacing: float, margin: float, rate_scale: float) -> float:
    """Distance δ of the scan's shift right of its largest Ritz real part w:
    min(2·margin·|w|, max(4c, 1e-8|w|)), c the cluster's spacing."""
    full = just_right_of(w, margin, rate_scale) - w
    tight = max(4.0 * spacing, 1e-8 * abs(w)) if np.isfinite(spacing) else full
    return float(min(full, max(tight, 1e-300)))


def travelling(w: complex, margin: float) -> bool:
    """Whether the scan's leader ``w`` is a travelling wave whose frequency exceeds
    the distance 2·margin·|Re w| of a real shift placed just right of it."""
    return bool(abs(w.imag) > 2.0 * margin * abs(w.real))


def first_shift(s: ShiftSettings, target: float, probe: float, scan: ScanResult | None, rate_scale: float) -> Shift:
    """The first shift: ``target`` (the settings' or a user's), moved right of the
    probe ``probe``, or from the mode-number scan ``scan`` where it ran."""
    top = max(scan.value.real, probe) if scan is not None else probe
    if scan is None:
        if top > target - s.margin * abs(target):
            return Shift(right_of(top, target, s.margin))
        return Shift(target)
    gap = cluster_gap(top, scan.spacing, s.margin, rate_scale)
    if not travelling(scan.value, s.margin):
        return Shift(top + gap, accept=0.5 * gap)
    if scan.n <= 1:
        # n* = 1: its neighbour n = 2 is no nearer a complex shift than the dense
        # stationary cluster near 0; the default search with the probe rule finds it
        t = s.target
        return Shift(right_of(top, t, s.margin) if top > t - s.margin * abs(t) else t)
    # neighbours differ in frequency, not only in growth: the standard gap
    return Shift(just_right_of(top, s.margin, rate_scale), imag=float(abs(scan.value.imag)))


def next_shift(
    shift: Shift, top: float, stopped_short: bool, s: ShiftSettings, rate_scale: float, what: str
) -> Shift | None:
    """After a solve at ``shift`` whose rightmost resolved eigenvalue has real part
    ``top``: None when accepted (every resolved eigenvalue lies left of σ − gap),
    else the next shift. A solve that stopped short (``stopped_short``) of the
    requested pairs gets, once, a shift just right of its leader; an eigenvalue
    right of σ − gap moves σ right of it (ConvergenceError after
    ``max_retargets`` moves; ``what`` names the problem)."""
    target = shift.target
    gap = shift.accept if shift.accept is not None else s.margin * abs(target)
    if top <= target - gap:
        closer = just_right_of(top, s.margin, rate_scale)
        if stopped_short and not shift.complex and not shift.moved_in and closer < target - gap:
            return replace(shift, target=closer, moved_in=True)
        return None
    retargets = shift.retargets + 1
    if retargets > s.max_retargets:
        raise ConvergenceError(
            f"the eigenvalue of largest real part ({top:.6e}) kept moving right of the "
            f"shift after {retargets - 1} re-targets ({what})"
        )
    return replace(shift, target=right_of(top, target, s.margin), accept=None, retargets=retargets)


__all__ = [
    "Shift",
    "ShiftSettings",
    "cluster_gap",
    "first_shift",
    "just_right_of",
    "next_shift",
    "right_of",
    "travelling",
]

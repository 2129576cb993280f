"""A-posteriori checks of a FEM spectrum: each returns a warning (the Spectrum is
then not ``complete``) or None; none changes a number.

* SLEPc stopped short (:func:`stopped_short`): with fewer pairs than requested,
  the ones it has need not be those nearest the shift.
* A Ritz value right of the reported leader (:func:`missed_leader`), from either
  of two sources: the low-mode Ritz probe or the mode-number scan. For the
  uniform state both project the pencil on its own cos/sin eigenvectors (up to
  interpolation), so their Ritz values are eigenvalues to ~1e-12: a reported
  leader left of one means SLEPc missed a mode.
* The a-priori rounding estimate of an unpolished leader (:func:`rounding`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fem_band.spectra.fem.sinvert import Eigs
from fem_band.spectra.result import Mode

#: multiple of the absolute rounding estimate eps·r allowed between a Ritz value
#: (probe, scan) and the reported leader before "missed leader" (measured in
#: docs/methods-fem.md)
ROUNDING_SLACK = 1000.0


@dataclass(frozen=True)
class CheckSettings:
    """``artefact_tol``: an eigenvector whose part beyond degree p − 1 exceeds this
    fraction is an artefact (dropped); ``cond_tol``: above this estimated relative
    rounding error of the leader the result is "ill-conditioned"; ``leader_tol``:
    a Ritz value right of the reported leader by more than this fraction of its
    modulus (plus rounding) is a "missed leader"."""

    artefact_tol: float = 0.1
    cond_tol: float = 1e-8
    leader_tol: float = 1e-6


def stopped_short(eigs: Eigs) -> str | None:
    """SLEPc stopped (negative converged reason) with fewer pairs than requested."""
    if not eigs.stopped_short:
        return None
    return (
        f"not converged: SLEPc stopped (reason {eigs.reason}) with {eigs.nconv} of the {eigs.requested} "
        f"requested pairs; eigenvalues nearer the shift may be missing"
    )


def missed_leader(source: str, ritz: complex, lead: float, tol: float, floor: float) -> str | None:
    """A Ritz value ``ritz`` of ``source`` whose real part lies right of the
    reported leader's real part ``lead`` by more than tol·|ritz| + ``floor`` (the
    rounding of the assembled pencil the Ritz values share with SLEPc's)."""
    ritz = complex(ritz)
    if not np.isfinite(ritz.real) or ritz.real <= lead + tol * abs(ritz) + floor:
        return None
    return (
        f"missed leader: {source} has a Ritz value {ritz:.6e} right of the reported "
        f"leading eigenvalue (Re = {lead:.6e})"
    )


def rounding(modes: list[Mode], cond: float, cond_tol: float) -> str | None:
    """The a-priori estimate cond/|ω| of the (unpolished) leader beyond ``cond_tol``."""
    if not modes:
        return None
    est = cond / max(abs(modes[0].value), 1e-300)
    if est <= cond_tol:
        return None
    return (
        f"ill-conditioned: estimated relative rounding error {est:.1e} of the "
        f"leading eigenvalue (fastest rates ~{cond / np.finfo(float).eps:.1e} "
        f"vs |w| = {abs(modes[0].value):.1e})"
    )


__all__ = ["ROUNDING_SLACK", "CheckSettings", "missed_leader", "rounding", "stopped_short"]

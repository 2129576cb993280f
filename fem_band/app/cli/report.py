"""How a result ends a command: a spectrum's verdict in words and its exit status, shared
by ``eig`` at k_x = 0 (:mod:`.uniform`) and at k_x != 0 (:mod:`.kx`); a banded branch's
bifurcation point, shared by ``band`` and ``branch``."""

from __future__ import annotations

import sys
from typing import Any

from fem_band.core.errors import ConvergenceError


def verdict_text(spec: Any) -> str:
    """The verdict of a spectrum as the text output writes it: UNSTABLE, stable or
    neutral within rounding (:attr:`fem_band.spectra.result.Spectrum.verdict`)."""
    v = spec.verdict
    return "UNSTABLE" if v == "unstable" else v


def spectrum_status(spec: Any) -> int:
    """0 for a complete spectrum; else 3, with one line on stderr saying why."""
    if spec.complete:
        return 0
    if spec.warnings:
        why = spec.warnings[0].removeprefix("incomplete: ")
    elif spec.holes:
        why = f"{spec.holes} under-resolved eigenvalue(s) above the last one listed"
    else:
        why = f"only {spec.converged} of {spec.requested} eigenvalues converged"
    sys.stderr.write(f"fem-band: not converged: {spec.method} spectrum incomplete: {why}\n")
    return 3


def print_warnings(spec: Any) -> None:
    """The text output's WARNING lines of a spectrum: its warnings, under-resolved
    eigenvalues above the list, and too few converged."""
    for w in spec.warnings:
        print(f"WARNING: {w}")
    if spec.holes:
        print(f"WARNING: {spec.holes} under-resolved eigenvalue(s) above the last one listed: refine the resolution")
    if not spec.complete and spec.converged < spec.requested and spec.accumulation is None:
        print(f"WARNING: only {spec.converged} of {spec.requested} eigenvalues converged")


def bifurcation_of(br: Any) -> Any:
    """The branch's bifurcation point (every branch from the API has one)."""
    if br.bifurcation is None:
        raise ConvergenceError("the banded branch has no bifurcation point")
    return br.bifurcation

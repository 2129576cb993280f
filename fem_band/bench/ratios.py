"""Speed against the fastest equally accurate peer, one ratio per workload.

Each workload (uniform points, k_x points and maps, dynamics, banded branches,
scenes) has a module under :mod:`fem_band.bench.workloads` with one function
``measure(quick: bool, repeats: int, log: Callable[..., None]) -> list[Ratio]``
that times fem_band and the peer a user would otherwise pick *in the same run*
(ratios, not absolute times, survive a shared, noisy machine), and measures
both errors against an independent truth. ``WORKLOADS`` names them; the bench
runs the ones asked for and writes ``ratios`` (``bench --json``) and a table
(bench.md).

A ratio counts only at equal accuracy: ``met`` needs ``ratio <= goal`` *and*
``fem_error <= max(peer_error, error_floor)`` — a speed-up that loses digits
is not a speed-up.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass
from typing import Any

Log = Callable[..., None]


@dataclass(frozen=True)
class Ratio:
    """fem_band against one peer on one workload, timed side by side.

    ``fem_error``/``peer_error`` are measured against the same truth, stated in
    ``truth``; errors at or below ``error_floor`` count as equal (rounding level:
    below it a comparison would rank noise). ``goal`` is the largest allowed
    ``fem_seconds / peer_seconds``.
    """

    workload: str
    fem_seconds: float
    fem_error: float
    peer: str
    peer_seconds: float
    peer_error: float
    goal: float
    error_floor: float
    truth: str
    note: str = ""

    @property
    def ratio(self) -> float:
        if self.peer_seconds > 0 and math.isfinite(self.peer_seconds):
            return self.fem_seconds / self.peer_seconds
        return math.inf

    @property
    def equally_accurate(self) -> bool:
        return self.fem_error <= max(self.peer_error, self.error_floor)

    @property
    def met(self) -> bool:
        return self.equally_accurate and self.ratio <= self.goal

    def as_dict(self) -> dict[str, Any]:
        return {**asdict(self), "ratio": self.ratio, "equally_accurate": self.equally_accurate, "met": self.met}


#: workload name -> module (under fem_band.bench.workloads) providing ``measure``
WORKLOADS: dict[str, str] = {
    "uniform": "uniform",
    "kx": "kx",
    "dynamics": "dynamics",
    "branch": "branch",
    "scenes": "scenes",
}


def measure(names: Iterable[str], quick: bool, repeats: int, log: Log) -> list[Ratio]:
    """The ratios of the named workloads, in the order given."""
    out: list[Ratio] = []
    for name in names:
        mod = importlib.import_module(f"fem_band.bench.workloads.{WORKLOADS[name]}")
        log(f"bench: workload {name}")
        out += mod.measure(quick, repeats, log)
    return out


def markdown(ratios: list[Ratio]) -> str:
    """The side-by-side table of bench.md."""
    if not ratios:
        return ""
    rows = [
        "## Speed against the fastest equally accurate peer",
        "",
        "| workload | fem_band | error | peer | peer time | peer error | ratio | goal | verdict |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in ratios:
        verdict = "met" if r.met else ("MISSED (less accurate)" if not r.equally_accurate else "MISSED")
        rows.append(
            f"| {r.workload} | {_t(r.fem_seconds)} | {r.fem_error:.1e} | {r.peer} | {_t(r.peer_seconds)} | "
            f"{r.peer_error:.1e} | {r.ratio:.2f} | ≤ {r.goal:g} | {verdict} |"
        )
    notes = [f"* {r.workload}: {r.truth}{(' — ' + r.note) if r.note else ''}" for r in ratios]
    return "\n".join([*rows, "", "Errors against:", *notes, ""])


def _t(s: float) -> str:
    return f"{s * 1e3:.2f} ms" if s < 1 else f"{s:.2f} s"


__all__ = ["WORKLOADS", "Log", "Ratio", "markdown", "measure"]

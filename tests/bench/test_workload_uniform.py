"""The uniform-state workload of the speed ratios (fem_band.bench.workloads.uniform):
registered, its sweep, its choice of the Chebyshev peer, and a stated skip of the
Dedalus peer where its venv is absent. (Timings are never asserted.)"""

from __future__ import annotations

import math

import pytest

from fem_band.bench import measure as M
from fem_band.bench.ratios import WORKLOADS
from fem_band.bench.workloads import uniform as U


def test_registered_and_covers_the_issue_points() -> None:
    assert WORKLOADS["uniform"] == "uniform"
    assert ("A", 0.5, 2000.0) in U.POINTS and all(p in U.POINTS for p in M.POINTS)


def test_sweep_starts_at_the_bench_point_and_moves_the_density() -> None:
    states = U.sweep_states("A", 0.5, 50.0)
    assert states[0].nu == 0.5 and len(states) == 1 + len(M.SWEEP_DNU)
    assert len({s.nu for s in states}) == len(states) and {s.H for s in states} == {50.0}


def test_chebyshev_peer_is_the_smallest_N_as_accurate(monkeypatch: pytest.MonkeyPatch) -> None:
    """A (0.5, 50): N = 16 gets the 6 leading wrong, N = 24 to ~3e-13 (docs/measurements.md §14)."""
    monkeypatch.setattr(U, "CHEB_NS", (16, 24, 32))
    got = U.chebyshev_point("A", 0.5, 50.0, 1e-12, 1, lambda *a: None)
    assert got["N"] == 24 and got["err6"] <= 1e-12 and got["seconds"] > 0
    # a target no N of the list meets: the most accurate one, with its error
    worst = U.chebyshev_point("A", 0.5, 50.0, 1e-30, 1, lambda *a: None)
    assert worst["N"] in (24, 32) and worst["err6"] > 1e-30


def test_dedalus_absent_is_a_stated_skip(monkeypatch: pytest.MonkeyPatch, tmp_path: object) -> None:
    monkeypatch.setenv("FEM_BAND_DEDALUS_VENV", str(tmp_path))
    got = U.dedalus_point("A", 0.5, 50.0, 1e-12, 1)
    assert math.isnan(got["seconds"]) and got["note"].startswith("skipped:")


def test_dedalus_timeout_is_a_stated_skip(monkeypatch: pytest.MonkeyPatch) -> None:
    """A Dedalus process past its timeout raised out of the whole bench run (all its
    ratios lost); now that peer is skipped, saying why."""
    import subprocess

    def slow(*a: object, **k: object) -> list[dict[str, object]]:
        raise subprocess.TimeoutExpired("dedalus_peer.py", U.DEDALUS_TIMEOUT)

    monkeypatch.setattr(M, "dedalus_records", slow)
    got = U.dedalus_point("A", 0.5, 2000.0, 1e-12, 1)
    assert math.isnan(got["seconds"]) and "exceeded" in got["note"]

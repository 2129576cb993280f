"""The bench workload "kx" is registered and its map grid is the issue's 64 × 64
(k = 0 first, logarithmic from 1e-4, linear to 3; H 5 to 150); its error measure
takes the nearest truth value (a conjugate-closed spectrum lists pairs in either order)."""

from __future__ import annotations

import numpy as np

from fem_band.bench.ratios import WORKLOADS
from fem_band.bench.workloads import kx


def test_registered_and_grid() -> None:
    assert WORKLOADS["kx"] == "kx"
    ks, Hs = kx.map_grid(64, 64)
    assert ks.size == 64 and Hs.size == 64
    assert ks[0] == 0.0 and ks[1] == 1e-4 and ks[-1] == 3.0 and np.all(np.diff(ks) > 0)
    assert Hs[0] == 5.0 and Hs[-1] == 150.0
    assert kx.map_grid(8, 8)[0].size == 8


def test_rel_error_is_against_the_nearest_truth() -> None:
    truth = np.array([1.0 + 2.0j, 1.0 - 2.0j, -3.0])
    assert kx.rel_error(np.array([1.0 - 2.0j, -3.0]), truth) == 0.0
    assert kx.rel_error(np.array([], dtype=complex), truth) == float("inf")
    assert abs(kx.rel_error(np.array([-3.0 + 3e-9]), truth) - 1e-9) < 1e-15


def test_cpu_median_returns_the_result_and_cpu_seconds() -> None:
    calls: list[int] = []
    seconds, out = kx.cpu_median(lambda: calls.append(1) or len(calls), 3)
    assert out == 3 and len(calls) == 3 and seconds >= 0.0


def test_map_cells_scale_the_kx_policy() -> None:
    from fem_band.spectra.fem.resolution import kx_cells

    assert kx.map_cells(150.0, 1.0) == kx_cells(150.0, kx.E, 3.0) == 35
    assert kx.map_cells(150.0, 0.5) == 18
    assert kx.map_cells(5.0, 0.5) == kx.MAP_MIN_CELLS

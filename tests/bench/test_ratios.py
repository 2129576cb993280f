"""The speed ratio counts only at equal accuracy (fem_band.bench.ratios)."""

from __future__ import annotations

import json
import math

from fem_band.bench.ratios import Ratio, markdown


def _r(fem_s: float, fem_e: float, peer_s: float, peer_e: float) -> Ratio:
    return Ratio("w", fem_s, fem_e, "peer N 24", peer_s, peer_e, goal=0.5, error_floor=1e-12, truth="closed form")


def test_met_needs_speed_and_equal_accuracy() -> None:
    assert _r(1.0, 1e-11, 2.0, 1e-11).met  # ratio 0.5, same accuracy
    assert not _r(1.1, 1e-11, 2.0, 1e-11).met  # too slow
    fast_but_worse = _r(0.1, 1e-9, 2.0, 1e-11)
    assert fast_but_worse.ratio < 0.5 and not fast_but_worse.equally_accurate and not fast_but_worse.met
    # both at rounding level: equal
    assert _r(1.0, 5e-13, 2.0, 1e-15).equally_accurate


def test_as_dict_has_the_issue_fields_and_is_json() -> None:
    d = _r(1.0, 1e-11, 4.0, 1e-10).as_dict()
    for k in ("workload", "fem_seconds", "fem_error", "peer", "peer_seconds", "peer_error", "ratio", "goal"):
        assert k in d
    assert d["ratio"] == 0.25 and d["met"] is True
    json.dumps(d)
    assert math.isinf(_r(1.0, 0.0, 0.0, 0.0).ratio)


def test_markdown_names_peer_and_verdict() -> None:
    md = markdown([_r(1.0, 1e-11, 4.0, 1e-10), _r(0.1, 1e-9, 4.0, 1e-11)])
    assert "peer N 24" in md and "| met |" in md and "MISSED (less accurate)" in md


def test_scenes_workload_is_registered_and_compares_the_runs_values() -> None:
    import numpy as np

    from fem_band.bench import ratios
    from fem_band.bench.workloads import scenes

    assert ratios.WORKLOADS["scenes"] == "scenes" and scenes.BASELINE == "d10aa6d"
    assert (scenes.repo_root() / "fem_band" / "bench" / "workloads" / "scenes.py").is_file()
    g = np.array([[1e-3, -2.0]])
    a = {
        "s": (
            {"accuracy": {"grid": {"max_rel_eigenvalue": 1e-11}, "k": {"points": 1}}},
            {"grid__growth": g, "grid__frequency": 0 * g},
        )
    }
    b = {
        "s": (
            {"accuracy": {"grid": {"max_rel_eigenvalue": 2e-8}}},
            {"grid__growth": g * (1 + 3e-9), "grid__frequency": 0 * g},
        )
    }
    assert scenes.own_error(a) == 1e-11 and scenes.own_error(b) == 2e-8
    assert math.isclose(scenes.run_deviation(a, b), 3e-9 / (1 + 3e-9), rel_tol=1e-6)
    assert scenes.run_deviation(a, a) == 0.0
    assert math.isnan(scenes.own_error({"s": ({"accuracy": {}}, {})}))

"""The landau-map scene on a tiny grid: registered, rendered, each point the API's a3,
the sign change found between the points that straddle it, served from the cache again."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("dolfinx")

from fem_band.app.scenes import landau as landau_scene  # noqa: E402
from fem_band.app.scenes.cache import Cache  # noqa: E402
from fem_band.app.scenes.engine import Context  # noqa: E402
from fem_band.app.scenes.registry import scene_names  # noqa: E402
from fem_band.app.scenes.render import render  # noqa: E402
from fem_band.banded.landau import landau  # noqa: E402
from fem_band.physics.uniform import neutral_gap  # noqa: E402


def test_sign_changes_interpolate_between_finite_neighbours() -> None:
    nu = np.array([0.3, 0.4, 0.5, 0.6])
    assert landau_scene.sign_changes(nu, np.array([1.0, -1.0, np.nan, 2.0])) == [pytest.approx(0.35)]
    assert landau_scene.sign_changes(nu, np.array([-1.0, -2.0, -3.0, -1.0])) == []


def test_landau_map_renders_each_point_as_the_api_and_caches(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(landau_scene, "MODELS", ("B",))
    monkeypatch.setattr(landau_scene, "_nus", lambda model, level: np.array([0.3, 0.5]))
    ctx = Context(level="coarse", cache=Cache(tmp_path / "cache"), progress=False)
    rec = render("landau-map", ctx, tmp_path / "out")
    assert rec is not None and rec["cache"]["misses"] == 1
    keys = json.loads((tmp_path / "out" / "landau-map.json").read_text())["key_numbers"]["B"]
    assert keys["kind"] == ["subcritical", "supercritical"] and keys["failed_points"] == 0
    for nu, a3 in zip((0.3, 0.5), keys["a3"]):
        ref = landau("B", nu, float(neutral_gap("B", nu, 0.9, 1)), 0.9, order=3).a3
        assert abs(a3 - ref) <= 1e-12 * abs(ref)
    assert len(keys["sign_changes_nu"]) == 1 and 0.3 < keys["sign_changes_nu"][0] < 0.5
    # the threshold where subcritical: ν̄ A_th at 0.95 H_1
    r = landau("B", 0.3, 0.95 * float(neutral_gap("B", 0.3, 0.9, 1)), 0.9, order=3)
    assert r.amplitude_threshold is not None
    assert keys["threshold_nu_amplitude"][0] == pytest.approx(0.3 * r.amplitude_threshold, rel=1e-12)
    assert keys["threshold_nu_amplitude"][1] is None  # supercritical: none (NaN is null in the JSON)
    again = render("landau-map", ctx, tmp_path / "out")
    assert again is not None and again["cache"]["hits"] == 1 and again["cache"]["misses"] == 0
    assert "landau-map" in scene_names()

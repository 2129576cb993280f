"""The k_x scenes on a tiny grid: registered, rendered, k = 0 column = the y-only
analytic route (1e-8), served from the cache the second time."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("dolfinx")

from fem_band.app.scenes import kx as kx_scenes  # noqa: E402
from fem_band.app.scenes.cache import Cache  # noqa: E402
from fem_band.app.scenes.engine import Context  # noqa: E402
from fem_band.app.scenes.registry import scene_names  # noqa: E402
from fem_band.app.scenes.render import render  # noqa: E402
from fem_band.physics.uniform import UniformState  # noqa: E402
from fem_band.spectra import analytic  # noqa: E402


def test_kx_scenes_are_registered() -> None:
    assert {"kx-uniform-A", "kx-uniform-dilute", "kx-bands-A"} <= set(scene_names())


def test_kx_uniform_scene_renders_and_caches(tmp_path, monkeypatch) -> None:
    monkeypatch.setitem(kx_scenes.SIZES, "coarse", (1, 1, 2))
    monkeypatch.setattr(kx_scenes, "H_RANGE", (20.0, 50.0))
    ctx = Context(level="coarse", cache=Cache(tmp_path / "cache"), progress=False)
    rec = render("kx-uniform-A", ctx, tmp_path / "out")
    assert rec is not None and rec["cache"]["misses"] == 1
    for f in rec["files"]:
        assert (tmp_path / "out" / f).exists()
    data = np.load(tmp_path / "out" / "kx-uniform-A.npz")
    ks, H, g = data["kx-H plane__kx"], data["kx-H plane__H"], data["kx-H plane__growth"]
    assert list(ks) == [0.0, 1e-4, kx_scenes.KMAX] and list(H) == [20.0, 50.0]
    for i, h in enumerate(H):  # k = 0 is the y-only problem: route 1 (the mass mode excluded)
        ref = analytic.spectrum(UniformState("A", 0.5, float(h), 0.9), 1).modes[0].value
        assert abs(g[i, 0] - ref.real) <= 1e-8 * abs(ref)
    keys = json.loads((tmp_path / "out" / "kx-uniform-A.json").read_text())["key_numbers"]
    assert keys["kx-H plane"]["y_only_unstable"] == [50.0] and keys["kx-H plane"]["failed_points"] == 0
    again = render("kx-uniform-A", ctx, tmp_path / "out")
    assert again is not None and again["cache"] == {**again["cache"], "hits": 1, "misses": 0}

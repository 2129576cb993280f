"""The banded scenes (fig11, bands-A) render through the scene framework, with
key numbers checked against independent facts and a cache hit on re-render."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fem_band.app.scenes.cache import STATS, Cache
from fem_band.app.scenes.engine import Context
from fem_band.app.scenes.render import render
from fem_band.physics.uniform import beta_d, neutral_gap


def test_fig11_and_bands_A_render_and_are_cached(tmp_path) -> None:
    pytest.importorskip("dolfinx")
    ctx = Context(method="fem", level="coarse", cache=Cache(tmp_path / "cache"), progress=False)
    rec = render("fig11", ctx, tmp_path / "out")
    keys = rec["key_numbers"]
    assert keys["H"] == [50.0, 75.0, 125.0]
    # the banded state has the lower beta_d, decreasing with H (docs/physics.md §6, the paper's fig. 11)
    assert keys["beta_d_uniform"] == float(beta_d("A", 0.5, 0.9))
    assert all(b < keys["beta_d_uniform"] for b in keys["beta_d"])
    assert np.all(np.diff(keys["beta_d"]) < 0)
    # the dense band approaches nu_max and T falls by orders of magnitude
    assert keys["nu_max"][-1] > 0.89 and keys["T_min"][-1] < 1e-6
    assert abs(keys["H_bifurcation"] - float(neutral_gap("A", 0.5, 0.9, 1))) < 1e-6 * keys["H_bifurcation"]
    for ext in ("png", "pdf", "npz", "json"):
        assert (tmp_path / "out" / f"fig11.{ext}").stat().st_size > 0
    json.loads((tmp_path / "out" / "fig11.json").read_text())

    hits = STATS["hits"]
    again = render("fig11", ctx, tmp_path / "out2")
    assert STATS["hits"] == hits + 1 and again["cache"]["misses"] == 0
    assert again["key_numbers"] == keys

    rec = render("bands-A", ctx, tmp_path / "out")
    kb = rec["key_numbers"]
    b1 = kb["branch n=1"]
    assert abs(b1["H_bifurcation"] - float(neutral_gap("A", 0.5, 0.9, 1))) < 1e-6 * b1["H_bifurcation"]
    assert b1["beta_d_min"] < kb["beta_d_uniform"]
    assert "n=1" in kb["lowest_beta_d_states"]

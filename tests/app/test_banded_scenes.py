"""The banded scenes (fig11, bands-A) render through the scene framework, with
key numbers checked against independent facts and a cache hit on re-render."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from fem_band.app.scenes import engine
from fem_band.app.scenes.banded import FIG11, BandedBranches
from fem_band.app.scenes.cache import STATS, Cache, key_of
from fem_band.app.scenes.engine import Context, route_digest, source_files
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


def test_banded_cache_key_digests_everything_the_banded_scenes_run(monkeypatch):
    """The key of a banded entry changes with banded/steady.py (issue 11 #4: a change
    there served stale figures), and covers the physics and the FEM route."""
    pkg = Path(engine.__file__).resolve().parents[2]
    files = {str(f.relative_to(pkg)) for f in source_files("banded")}
    must = {"banded/steady.py", "banded/continuation.py", "banded/adapt.py", "banded/meshes.py", "banded/api.py"}
    must |= {"banded/state.py", "banded/evaluate.py", "banded/discretisation.py", "banded/problem.py"}
    must |= {"physics/models.py", "physics/forms.py", "physics/uniform.py", "spectra/fem/eigen.py"}
    must |= {"app/scenes/banded.py", "app/scenes/engine.py", "core/compat.py"}
    assert must <= files, must - files
    assert "banded/steady.py" not in {str(f.relative_to(pkg)) for f in source_files("fem")}
    ctx = Context(method="analytic", level="coarse", progress=False)
    for req in (FIG11, BandedBranches("A", 0.9, Hmax=60.0)):
        assert req.inputs(ctx)["route_source"] == route_digest("banded")
    before = key_of(FIG11.inputs(ctx))
    steady = pkg / "banded" / "steady.py"
    real = Path.read_bytes
    monkeypatch.setattr(engine, "_DIGEST", {})
    monkeypatch.setattr(Path, "read_bytes", lambda p: real(p) + (b"# edited" if p == steady else b""))
    assert key_of(FIG11.inputs(ctx)) != before
    monkeypatch.undo()
    assert key_of(FIG11.inputs(ctx)) == before

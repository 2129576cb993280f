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
    # the key holds the digest of the expansion's source: changed code is recomputed, not served
    from fem_band.app.scenes import engine

    engine.route_digest("landau")
    monkeypatch.setitem(engine._DIGEST, "landau", "another source")
    changed = render("landau-map", ctx, tmp_path / "out")
    assert changed is not None and changed["cache"]["misses"] == 1 and changed["cache"]["hits"] == 0


def test_landau_map_of_any_model_through_the_cli_is_the_api_and_cached(tmp_path, monkeypatch) -> None:
    """``scene landau-map --model M --e E --param K=V``: one curve of that model, named as
    exactly as its key, each a3 the API's, served from the cache on the second render."""
    from fem_band.app.cli.main import main
    from fem_band.physics.models import get_model

    monkeypatch.setattr(landau_scene, "_nus", lambda model, level: np.array([0.5]))
    argv = ["scene", "landau-map", "--model", "A", "--e", "0.85", "--param", "nu_max=0.66", "--resolution", "coarse"]
    argv += ["--out", str(tmp_path / "out"), "--cache-dir", str(tmp_path / "cache"), "--quiet"]
    assert main(argv) == 0
    name = "landau-map-A-e0.85-nu_max=0.66"
    rec = json.loads((tmp_path / "out" / f"{name}.json").read_text())
    assert rec["cache"]["misses"] == 1 and rec["cache"]["hits"] == 0
    k = rec["key_numbers"]
    assert k["model"] == "A" and k["e"] == 0.85 and k["params"] == [["nu_max", 0.66]] and set(k) >= {"A"}
    assert "B" not in k and k["A"]["failed_points"] == 0 and k["A"]["nu"] == [0.5]
    m = get_model("A", nu_max=0.66)
    H1 = float(neutral_gap(m, 0.5, 0.85, 1))
    assert H1 != pytest.approx(float(neutral_gap("A", 0.5, 0.9, 1)), rel=1e-3)  # e and nu_max reach the curve
    ref = landau(m, 0.5, H1, 0.85, order=3).a3
    assert abs(k["A"]["a3"][0] - ref) <= 1e-12 * abs(ref)
    assert k["A"]["kind"] == ["subcritical" if ref > 0 else "supercritical"]
    for ext in ("png", "pdf", "npz"):
        assert (tmp_path / "out" / f"{name}.{ext}").stat().st_size > 0
    assert main(argv) == 0
    again = json.loads((tmp_path / "out" / f"{name}.json").read_text())
    assert again["cache"]["hits"] == 1 and again["cache"]["misses"] == 0
    assert again["key_numbers"]["A"]["a3"] == k["A"]["a3"]
    # names as exact as the keys (which write floats by repr): a nearby e gets its own files
    assert landau_scene.landau_name("A", 0.8500000001, (("nu_max", 0.66),)) == "landau-map-A-e0.8500000001-nu_max=0.66"
    assert landau_scene.landau_name("A") == "landau-map-A"


@pytest.mark.parametrize(
    "argv, word",
    [
        (["landau-map", "--model", "nope"], "model"),
        (["landau-map", "--model", "A", "--param", "bogus=1"], "bogus"),
        (["landau-map", "--e", "0.8"], "--model"),
        (["landau-map", "--model", "A", "--e", "1.5"], "e"),
    ],
)
def test_bad_landau_map_input_is_one_line_exit_2(argv, word, tmp_path, capsys) -> None:
    from fem_band.app.cli.main import main

    try:
        code = main(["scene", *argv, "--out", str(tmp_path)])
    except SystemExit as exc:  # argparse's own range check
        code = exc.code
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and word in err and "Traceback" not in err


def test_landau_map_marks_a_travelling_point_with_the_hopf_coefficient(tmp_path, monkeypatch) -> None:
    """C_d at ν̄ = 0.3, H = H_1: mode 1's travelling pair (dispersion relation ≈ 2.2e-3 + 0.18i)
    grows faster than its stationary root (0 at H_1), so the point (refused before) carries
    Re a3 of the Hopf normal form, marked travelling in the key numbers."""
    from fem_band.app.cli.main import main
    from fem_band.banded.hopf import HopfResult

    monkeypatch.setattr(landau_scene, "_nus", lambda model, level: np.array([0.3]))
    argv = ["scene", "landau-map", "--model", "Cd", "--resolution", "coarse"]
    argv += ["--out", str(tmp_path / "out"), "--cache-dir", str(tmp_path / "cache"), "--quiet"]
    assert main(argv) == 0
    k = json.loads((tmp_path / "out" / "landau-map-Cd.json").read_text())["key_numbers"]["Cd"]
    H1 = float(neutral_gap("Cd", 0.3, 0.9, 1))
    ref = landau("Cd", 0.3, H1, 0.9, order=3)
    assert isinstance(ref, HopfResult)
    assert k["travelling"] == [True] and k["travelling_points"] == 1 and k["failed_points"] == 0
    assert abs(k["a3"][0] - ref.a3.real) <= 1e-12 * abs(ref.a3.real)

"""Scenes (issue 3): every figure renders, its key numbers are right, MPI = serial, cache hits.

Key numbers are checked against values computed here independently of the
scene engine (closed forms evaluated afresh, the physics docs. quoted numbers, zero
crossings counted from the stored eigenfunctions). Scenes render at the
``coarse`` grid level; every registered scene renders once on tiny grids
(``test_every_scene_renders_its_contract``, one test per scene).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

# the scenes' render module loads the banded scenes and with them dolfinx
pytest.importorskip("dolfinx")

from fem_band.app.scenes.cache import STATS, Cache  # noqa: E402
from fem_band.app.scenes.engine import Context, compute  # noqa: E402
from fem_band.app.scenes.registry import register_custom, scene_names  # noqa: E402
from fem_band.app.scenes.render import render  # noqa: E402
from fem_band.app.scenes.requests import Criterion  # noqa: E402
from fem_band.physics.uniform import neutral_gap  # noqa: E402

ALL_FIGS = [
    "fig1",
    "fig2a",
    "fig2b",
    "fig3a",
    "fig3b",
    "fig4a",
    "fig4b",
    "fig5",
    "fig6a",
    "fig6b",
    "fig7a",
    "fig7b",
    "fig8",
    "fig9",
    "fig10",
    "fig12a",
    "fig12b",
    "fig12c",
    "fig12d",
]


def have_fem() -> bool:
    try:
        import fem_band.core.compat  # noqa: F401
    except ImportError:
        return False
    return True


needs_fem = pytest.mark.skipif(not have_fem(), reason="dolfinx/petsc4py/slepc4py not importable")


def ctx_for(tmp: Path, method: str = "fem") -> Context:
    return Context(method=method, level="coarse", cache=Cache(tmp / "cache"), progress=False)


def run_scene(name: str, tmp: Path, method: str = "fem") -> tuple[dict, dict]:
    rec = render(name, ctx_for(tmp, method), tmp / "out")
    with np.load(tmp / "out" / f"{name}.npz") as z:
        data = {k: z[k] for k in z.files}
    return rec, data


def test_every_figure_is_registered_and_listed(capsys):
    from fem_band.app.cli.main import main

    assert set(ALL_FIGS) | {"fig11", "bands-A", "bands-B", "bands-C", "bands-D"} <= set(scene_names())
    assert main(["scene", "--list"]) == 0
    out = capsys.readouterr().out
    for n in scene_names():
        assert any(line.startswith(n + " ") for line in out.splitlines()), n


@pytest.mark.parametrize(
    "argv, word",
    [
        (["scene", "fig99"], "scene"),
        (["scene", "fig1", "--method", "analytic", "--cells", "40"], "cells = 40 applies to method fem only"),
        (["scene"], "name"),
    ],
)
def test_bad_input_is_one_line_exit_2(argv, word, capsys, tmp_path):
    from fem_band.app.cli.main import main

    code = main(argv + ["--out", str(tmp_path)])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and word in err and "Traceback" not in err


def test_fig1_nu_cr_and_closed_form_neutral_gap(tmp_path):
    """Model A: ν_cr = 0.31733 (docs/physics.md §4) and H_cr = min_ν H_1(ν) from (5.1); the grid's
    neutral contour lies on the closed-form curve H_1(ν) within one grid spacing."""
    rec, data = run_scene("fig1", tmp_path, method="analytic")
    k = rec["key_numbers"]
    assert k["nu_cr"] == pytest.approx([0.31733], abs=5e-6)
    r = minimize_scalar(
        lambda q: float(neutral_gap("A", q, 0.9, 1)), bounds=(0.35, 0.85), method="bounded", options={"xatol": 1e-10}
    )
    assert k["H_cr_closed_form"] == pytest.approx(r.fun, rel=1e-6)
    assert 30.0 < k["H_cr_closed_form"] < 45.0
    H, nu = data["grid__H"], data["grid__nu"]
    dH, dnu = H[1] - H[0], nu[1] - nu[0]
    pts = np.asarray(k["neutral_contour"], dtype=float)
    assert len(pts) > 10
    # every contour point lies within one grid cell of the closed-form curve (H_1(ν), ν)
    nf = np.linspace(0.3174, 0.9, 20000)
    hf = neutral_gap("A", nf, 0.9, 1)
    dist = np.min(np.maximum(np.abs(pts[:, :1] - hf[None, :]) / dH, np.abs(pts[:, 1:] - nf[None, :]) / dnu), axis=1)
    assert np.all(dist <= 1.0), dist.max()
    assert k["instability"] == "stationary"
    assert {"png", "pdf", "npz", "json"} == {p.suffix[1:] for p in (tmp_path / "out").glob("fig1.*")}


@needs_fem
def test_fig2a_fem_accuracy_is_measured_and_within_target(tmp_path):
    rec, data = run_scene("fig2a", tmp_path)
    acc = rec["accuracy"]["line"]
    assert acc["points"] == data["line__H"].size
    assert acc["max_rel_eigenvalue"] <= 1e-8
    # the mode number along H increases by one at each crossing (kinks), as the analytic route says
    # (n = 0, the uniform temperature mode, leads at small H; FEM labels it -1 = unknown)
    ch = [c for c in rec["key_numbers"]["mode_changes"] if c["from"] >= 1]
    assert [c["to"] - c["from"] for c in ch] == [1] * len(ch) and len(ch) >= 3
    assert ch == [c for c in rec["key_numbers"]["mode_changes_analytic"] if c["from"] >= 1]


@needs_fem
def test_fig2b_eigenfunctions_have_n_zero_crossings(tmp_path):
    rec, data = run_scene("fig2b", tmp_path)
    y, prof = data["eig__y"], data["eig__nu_hat"]
    counted = []
    for f in prof:  # counted here from the stored profiles, not from the JSON
        s = np.sign(f[np.abs(f) > 1e-6 * np.abs(f).max()])
        counted.append(int(np.sum(s[1:] != s[:-1])))
    assert counted == [1, 2, 3]
    assert [e["zero_crossings"] for e in rec["key_numbers"]["eigenfunctions"]] == [1, 2, 3]
    assert [e["least_stable_mode_at_H"] for e in rec["key_numbers"]["eigenfunctions"]] == [1, 2, 3]
    assert y.min() == pytest.approx(-0.5) and y.max() == pytest.approx(0.5)


@needs_fem
def test_fig4_low_density_Ad_instability_travels(tmp_path):
    rec, data = run_scene("fig4b", tmp_path)
    k = rec["key_numbers"]
    g, f = data["line__growth"][0], data["line__frequency"][0]
    assert np.any(g > 0)
    assert np.all(f[g > 0] > 1e-2), "unstable Ad modes at nu = 0.1 must have non-zero frequency"
    assert k["instability"] == "travelling"
    assert k["neutral_H_stationary_closed_form"][0] is None  # no stationary neutral curve for Ad
    assert rec["accuracy"]["line"]["max_rel_eigenvalue"] <= 1e-6


@needs_fem
def test_fig3_Ad_phase_diagram_travelling(tmp_path):
    rec, data = run_scene("fig3b", tmp_path)
    k = rec["key_numbers"]
    assert k["unstable_points"] > 0 and k["travelling_unstable_points"] == k["unstable_points"]
    assert k["frequency_range_unstable"][0] > 1e-2


@needs_fem
def test_fig12_collapse_in_H_star(tmp_path):
    """H* = H√(1−e²) of the neutral curves of e = 0.9, 0.99, 0.999 coincide (5.4)-(5.5):
    relative spread ≤ 1e-10; recomputed here from uniform.neutral_gap at each e."""
    rec, data = run_scene("fig12a", tmp_path)
    nu = data["A@0.9__nu"]
    curves = [neutral_gap("A", nu, e, 1) * math.sqrt(1 - e * e) for e in (0.9, 0.99, 0.999)]
    ok = np.isfinite(curves[0])
    assert ok.sum() > 50
    for c in curves[1:]:
        assert np.max(np.abs(c[ok] - curves[0][ok]) / curves[0][ok]) <= 1e-10
    # the H at e = 0.999 is ~ 22 times that at e = 0.9: the collapse is not trivial
    assert np.nanmin(data["A@0.999__H_n"]) / np.nanmin(data["A@0.9__H_n"]) == pytest.approx(
        math.sqrt((1 - 0.81) / (1 - 0.998001)), rel=1e-9
    )
    m = rec["key_numbers"]["models"]["A"]
    assert m["collapse_max_rel_deviation"] <= 1e-10
    chk = m["eigen_check"]  # the eigen-solver at the closed-form neutral gap: growth ≈ 0, mode 1
    assert chk["max_abs_growth"] <= 1e-9 and chk["mode"] == [1, 1, 1]


def test_fig8_beta_d_and_nu_cr(tmp_path):
    rec, _ = run_scene("fig8", tmp_path)
    c = rec["key_numbers"]["curves"]
    assert c["A@0.9"]["beta_d_at_0.5"] == pytest.approx(0.26965, abs=1e-5)
    assert c["A@0.9"]["nu_cr"] == pytest.approx([0.31733], abs=5e-6)
    assert c["A0@0.9"]["nu_cr"] == [] and rec["method"].startswith("closed form")


def test_second_render_is_served_from_cache(tmp_path):
    ctx = ctx_for(tmp_path, "analytic")
    first = render("fig9", ctx, tmp_path / "a")
    before = dict(STATS)
    second = render("fig9", ctx, tmp_path / "b")
    assert first["cache"]["misses"] > 0
    assert second["cache"] == {**second["cache"], "misses": 0, "hits": len(second["requests"])}
    assert STATS["misses"] == before["misses"]
    a = np.load(tmp_path / "a" / "fig9.npz")
    b = np.load(tmp_path / "b" / "fig9.npz")
    assert all(np.array_equal(a[k], b[k]) for k in a.files)


def test_changing_one_input_recomputes_only_it(tmp_path):
    ctx = ctx_for(tmp_path, "analytic")
    nu = tuple(np.linspace(0.1, 0.8, 50))
    compute(Criterion("A", 0.9, nu=nu), ctx)
    compute(Criterion("A0", 0.9, nu=nu), ctx)
    before = dict(STATS)
    compute(Criterion("A", 0.9, nu=nu), ctx)
    compute(Criterion("A0", 0.8, nu=nu), ctx)  # only e of this one changed
    assert STATS["hits"] - before["hits"] == 1 and STATS["misses"] - before["misses"] == 1


def test_custom_scene_registration(tmp_path):
    def data(ctx):
        return {"toy": {"x": np.arange(3.0), "y": np.arange(3.0) ** 2}}

    def plot(fig, d, ctx):
        fig.add_subplot(111).plot(d["toy"]["x"], d["toy"]["y"])

    register_custom("toy-scene", "a toy", data, plot, lambda d, ctx: {"max": float(d["toy"]["y"].max())})
    rec = render("toy-scene", ctx_for(tmp_path, "analytic"), tmp_path)
    assert rec["key_numbers"] == {"max": 4.0} and (tmp_path / "toy-scene.png").exists()


def _mpirun() -> str | None:
    cand = Path(sys.executable).parent / "mpirun"
    return str(cand) if cand.exists() else None


@needs_fem
@pytest.mark.mpi
@pytest.mark.skipif(_mpirun() is None, reason=f"no mpirun next to {sys.executable}")
@pytest.mark.parametrize("scene, exact", [("fig4a", False), ("fig11", True)])
def test_mpi_two_ranks_equal_serial(tmp_path, scene, exact):
    """Grid points (fig4a) and banded states (fig11: three gaps, dealt 2 + 1) over two
    ranks give the serial arrays: to 1e-12 for eigenvalues, bit for bit for banded states."""
    env = {**os.environ, "FEM_BAND_CACHE": str(tmp_path / "unused")}
    base = [sys.executable, "-m", "fem_band", "scene", scene, "--resolution", "coarse", "--quiet"]
    for tag, pre in (("serial", []), ("mpi", [_mpirun(), "-n", "2"])):
        r = subprocess.run(
            pre + base + ["--out", str(tmp_path / tag), "--cache-dir", str(tmp_path / f"cache-{tag}")],
            env=env,
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert r.returncode == 0, r.stderr
    js = json.loads((tmp_path / "mpi" / f"{scene}.json").read_text())
    assert js["mpi_ranks"] == 2 and js["cache"]["misses"] > 0
    a = np.load(tmp_path / "serial" / f"{scene}.npz")
    b = np.load(tmp_path / "mpi" / f"{scene}.npz")
    assert sorted(a.files) == sorted(b.files)
    for k in a.files:
        x, y = a[k], b[k]
        if exact:
            assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), k
        elif x.dtype.kind in "fc":
            assert np.allclose(x, y, rtol=1e-12, atol=0.0, equal_nan=True), k
        else:
            assert np.array_equal(x, y), k


#: tiny grids for the every-scene render (the coarse level with fewer points): what is
#: checked is that each scene computes, draws and writes its contract, not its numbers
#: (those are checked above, and the full grids by ``fem-band bench``'s scenes workload)
TINY = {
    "PHASE_SIZES": ((3, 4), (40, 40)),
    "LINE_SIZES": (6, 100),
    "CURVE_SIZES": 50,
    "LH_SIZES": (6, 50),
    "KX_SIZES": (1, 2, 2),
    "LANDAU_POINTS": 3,
    # phase diagrams from H = 10: at H = 2 the FEM's SLEPc runs to its iteration limit and
    # the point walks the re-solve ladder (a minute on a loaded machine; tested in
    # test_scene_resolve.py and by fig1 above)
    "H_RANGE": (10.0, 250.0),
    # k_x planes up to H = 50 (the k_x solves grow with H)
    "KX_H_RANGE": (5.0, 50.0),
    # the 2D-flow scenes: (resolution fields, k_x scan) of N_x 3 strips and short runs; the
    # bands scene needs y uniform8 (on uniform6, Q3 the 1D evolve stops at uniform shear)
    "DYNAMICS2D": {
        "dynamics2d-bands-A": ((3, "uniform8", 3, 60.0, 1e-5, 4), (1e-3, 2e-2, 5)),
        "dynamics2d-uniform-A150": ((3, "uniform3", 3, 40.0, 1e-6, 2), (0.1, 3.0, 3)),
        "dynamics2d-dilute": ((3, "uniform3", 3, 100.0, 1e-6, 2), (0.01, 1.0, 3)),
    },
}


@pytest.fixture(scope="module")
def tiny_scenes(tmp_path_factory):
    """A shared cache and output directory, and the coarse level shrunk to TINY."""
    from dataclasses import replace

    from fem_band.app.scenes import catalog, kx, landau, paper
    from fem_band.app.scenes import dynamics2d as d2

    mp = pytest.MonkeyPatch()
    for name, (res, scan) in TINY["DYNAMICS2D"].items():
        mp.setitem(d2.RESOLUTIONS[name], "coarse", d2.Resolution(*res))
        mp.setitem(d2.CASES, name, replace(d2.CASES[name], scan=scan))
    mp.setitem(catalog.PHASE_SIZES, "coarse", TINY["PHASE_SIZES"])
    mp.setitem(catalog.LINE_SIZES, "coarse", TINY["LINE_SIZES"])
    mp.setitem(catalog.CURVE_SIZES, "coarse", TINY["CURVE_SIZES"])
    mp.setitem(paper.LH_SIZES, "coarse", TINY["LH_SIZES"])
    mp.setitem(kx.SIZES, "coarse", TINY["KX_SIZES"])
    mp.setitem(landau.POINTS, "coarse", TINY["LANDAU_POINTS"])
    mp.setattr(catalog, "H_RANGE", TINY["H_RANGE"])
    mp.setattr(paper, "H_RANGE", TINY["H_RANGE"])
    mp.setattr(kx, "H_RANGE", TINY["KX_H_RANGE"])
    root = tmp_path_factory.mktemp("tiny_scenes")
    yield root
    mp.undo()


def _render_tiny(name: str, root: Path) -> dict:
    out = root / "out"
    if not (out / f"{name}.json").exists():
        rec = render(name, ctx_for(root), out)
        assert rec is not None
        return rec
    return json.loads((out / f"{name}.json").read_text())


@needs_fem
@pytest.mark.parametrize("name", scene_names())
def test_every_scene_renders_its_contract(name, tiny_scenes):
    """Each registered scene computes, draws and writes PNG, PDF, NPZ and a JSON record
    that says what it computed: inputs, resolution, accuracy (points > 0 wherever an
    eigen-solver grid was compared), key numbers, files."""
    rec = _render_tiny(name, tiny_scenes)
    out = tiny_scenes / "out"
    assert rec["scene"] == name and rec["files"] == [f"{name}.{x}" for x in ("png", "pdf", "npz", "json")]
    for ext in ("png", "pdf", "npz", "json"):
        assert (out / f"{name}.{ext}").stat().st_size > 0
    on_disk = json.loads((out / f"{name}.json").read_text())  # valid JSON (json_safe: no NaN)
    assert on_disk["scene"] == name and on_disk["grid_level"] == "coarse"
    for key in ("caption", "method", "resolution", "inputs", "accuracy", "key_numbers", "requests"):
        assert key in on_disk, key
    for acc in on_disk["accuracy"].values():
        assert acc["points"] > 0


@needs_fem
def test_dilute_2d_scene_rate_mass_note_and_cache(tiny_scenes) -> None:
    """dynamics2d-dilute on its tiny strip (N_x 3, y uniform3, Q3, t ≤ 100): the linear rate it
    reports is the k_x solver's, solved here; on N_x 3 (k h = 2.1) the measured one is off by
    several 1e-2 and the scene says so; mass to rounding; the short run is 'undetermined' with
    a note (not an error); a second render is served from the cache with the same numbers."""
    from fem_band.physics.uniform import UniformState
    from fem_band.spectra.fem.kx import KxSettings, KxSolver

    k = _render_tiny("dynamics2d-dilute", tiny_scenes)["key_numbers"]
    S = KxSolver("A", degree=3, cells=3, settings=KxSettings(artefact_tol=math.inf))
    S.set_uniform(UniformState("A", 0.05, 20.0, 0.9))
    ref = S.solve(0.3, 2).modes[0].value
    assert ref.real > 0 and k["growth_rate_linear"] == pytest.approx(ref.real, rel=1e-9)
    assert 1e-2 < k["growth_rate_relative_error"] < 0.2 and k["checks"]["linear_rate_within_tol"] is False
    assert any("linear phase not resolved" in n for n in k["notes"])
    assert any(n.startswith("start: the interpolated k_x mode") for n in k["notes"])
    assert k["mass_error"] <= 1e-12 and k["checks"]["mass_to_rounding"] is True
    assert k["final_state"] == "undetermined" and k["complete"] is False
    assert k["checks"]["outcome_determined"] is False and "outcome_class" not in k["checks"]
    assert any(n.startswith("end state undetermined") for n in k["notes"])
    h0 = STATS["hits"]
    again = render("dynamics2d-dilute", ctx_for(tiny_scenes), tiny_scenes / "again")
    assert again is not None and again["cache"]["hits"] == 1 and STATS["hits"] == h0 + 1
    assert not any("not used" in n for n in again["key_numbers"]["notes"])
    # --degree/--cells choose the engine's eigen-solver, not this scene's run: said, not silently dropped
    asked = Context(method="fem", level="coarse", cache=Cache(tiny_scenes / "cache"), progress=False, degree=2)
    k2 = render("dynamics2d-dilute", asked, tiny_scenes / "asked")["key_numbers"]
    assert any(n.startswith("--degree 2 not used") for n in k2["notes"]) and k2["degree"] == k["degree"]
    assert json.loads(json.dumps(again["key_numbers"])) == json.loads(json.dumps(k))


@needs_fem
def test_bands_2d_scene_checks_its_base_is_the_band(tiny_scenes, monkeypatch) -> None:
    """dynamics2d-bands-A makes its base by the 1D relaxation; its β_d against the polished band's
    was reported but held to nothing. Now a check (and a note when it fails): the tiny strip's
    base is the band (y uniform8, Q3: within BASE_TOL); with the tolerance at 0 the same cached
    run says it is not."""
    from fem_band.app.scenes import dynamics2d as d2

    k = _render_tiny("dynamics2d-bands-A", tiny_scenes)["key_numbers"]
    assert k["base_state"]["beta_d_relative_difference"] <= d2.BASE_TOL and k["checks"]["base_is_the_band"] is True
    assert not any(n.startswith("base:") for n in k["notes"])
    monkeypatch.setattr(d2, "BASE_TOL", 0.0)
    k0 = render("dynamics2d-bands-A", ctx_for(tiny_scenes), tiny_scenes / "strict")["key_numbers"]
    assert k0["checks"]["base_is_the_band"] is False and any(n.startswith("base: beta_d") for n in k0["notes"])
    u = _render_tiny("dynamics2d-dilute", tiny_scenes)["key_numbers"]
    assert u["checks"]["base_is_the_band"] is None


@needs_fem
def test_index_shows_every_scene_and_the_model_table(tiny_scenes):
    from fem_band.app.scenes import catalog
    from fem_band.app.scenes.render import model_table, write_index

    names = scene_names()
    assert set(ALL_FIGS) <= set(names)
    records = [_render_tiny(n, tiny_scenes) for n in names]  # served by the tests above
    ctx = ctx_for(tiny_scenes)
    rows = model_table(ctx, catalog.TABLE_MODELS)
    write_index(tiny_scenes / "out", records, rows or [], 0.0, ctx)
    html = (tiny_scenes / "out" / "index.html").read_text()
    assert all(f"{n}.png" in html for n in names) and "0.31733" in html

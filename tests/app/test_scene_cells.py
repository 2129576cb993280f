"""The scenes' per-point cells meet the accuracy target at every point (issue 18 #2).

``fem-band scene all`` exited 3 at its defaults because ``phase-Bd`` missed its
target: at grid index (15, 30) (B_d, ν = 0.44065, H = 242; n = 10, ω = 1.27e-3,
unflagged) the rule "first bucket with ≥ 2 n cells" chose 20 cells, 1.28e-8 off the
analytical route. The cells now also follow the accuracy the relative target asks
of the point's |ω| (resolution.cells_for_point, predicted error measured in
docs/methods-fem.md); the point, solved alone with the scene's own settings, meets
the target against the analytical route.
"""

from __future__ import annotations

import numpy as np
import pytest

from fem_band.app.scenes.cache import Cache
from fem_band.app.scenes.engine import ACCURACY_TARGET, Context, compute, deviation
from fem_band.app.scenes.requests import StabilityGrid
from fem_band.spectra.fem.resolution import (
    CELL_BUCKETS,
    SCENE_CELL_LADDER,
    SCENE_TAIL_RULE,
    cells_for_mode,
    cells_for_point,
    scene_error,
)

#: phase-Bd's default grid point (15, 30): ν = linspace(0.01, 0.9, 32)[15], H = linspace(2, 250, 32)[30]
BD_POINT = ("Bd", float(np.linspace(0.01, 0.9, 32)[15]), 242.0)


def test_cells_follow_the_wavelength_and_the_accuracy_asked_of_the_rate():
    for n in (0, 1, 5, 10, 11, 20, 40, 79, 80, 500):
        for w in (1.0, 1e-2, 1e-3, 1e-6):
            c = cells_for_point(n, w, ACCURACY_TARGET)
            assert c in CELL_BUCKETS and c >= cells_for_mode(n)  # never coarser than the wavelength rule
            # the first bucket that meets the predicted error, unless none does
            ok = [b for b in CELL_BUCKETS if b >= 2 * n and scene_error(n, b) <= ACCURACY_TARGET * w / 10]
            assert c == (ok[0] if ok else CELL_BUCKETS[-1])
    # a fast mode keeps the wavelength rule; a slow one of the same n gets more cells
    assert cells_for_point(8, 5e-2, ACCURACY_TARGET) == 20
    assert cells_for_point(8, 1e-3, ACCURACY_TARGET) == 40
    assert cells_for_point(10, 1.27e-3, ACCURACY_TARGET) == 40  # the phase-Bd point below


def test_a_given_degree_keeps_the_per_point_buckets():
    """--degree 6 without --cells: the a-priori per-point buckets at that degree (the
    tail rule is measured at degree 8 only); the point meets the target there too."""
    pytest.importorskip("dolfinx")
    model, nu, H = BD_POINT
    req = StabilityGrid(model, 0.9, nu=(nu,), H=(H,))
    ctx = Context(cache=Cache(enabled=False), progress=False, degree=6)
    d = compute(req, ctx)
    assert d is not None
    assert ctx.log[-1]["resolution"]["cells_histogram"] == {"40": 1}  # 20 by the wavelength alone
    acc = deviation(d["growth"] + 1j * d["frequency"], d["ref_growth"] + 1j * d["ref_frequency"])
    assert acc["meets_target"] and acc["max_rel_eigenvalue"] <= ACCURACY_TARGET, acc


def test_phase_Bd_point_meets_the_target_with_the_scene_settings():
    pytest.importorskip("dolfinx")
    model, nu, H = BD_POINT
    req = StabilityGrid(model, 0.9, nu=(nu,), H=(H,))
    ctx = Context(cache=Cache(enabled=False), progress=False)
    d = compute(req, ctx)
    assert d is not None
    assert ctx.log[-1]["resolution"]["cells_rule"] == SCENE_TAIL_RULE  # the default: the tail rule
    assert not d["flagged"].any() and not d["first_flagged"].any()  # an ordinary point: no re-solve
    assert int(d["resolve_resolution"][0, 0]) in SCENE_CELL_LADDER  # the tail rule's mesh, on its ladder
    acc = deviation(d["growth"] + 1j * d["frequency"], d["ref_growth"] + 1j * d["ref_frequency"])
    assert acc["meets_target"] and acc["max_rel_eigenvalue"] <= ACCURACY_TARGET, acc


def test_the_scenes_tail_rule_rounds_up_to_its_ladder_and_is_in_the_key():
    """The default scene resolution (the tail rule at the scenes' looser tail target, meshes
    on a ladder) is its own cache key: a cached degree-6 bucket result is never reused."""
    from fem_band.app.scenes.cache import key_of
    from fem_band.spectra.fem.resolution import SCENE_TAIL_TARGET, TAIL_TARGET, on_ladder, refined_cells

    L = SCENE_CELL_LADDER
    assert [on_ladder(c, L) for c in (1, 9, 10, 12, 13, 60, 61, 564, 565)] == [9, 9, 12, 12, 15, 60, 75, 564, 565]
    assert on_ladder(10) == 10  # no ladder: the rule's own cells
    # a tail between the two targets: resolved for a scene, refined for fem-band eig
    t = (TAIL_TARGET * SCENE_TAIL_TARGET) ** 0.5
    assert refined_cells(9, [t], 8, SCENE_TAIL_TARGET) is None and refined_cells(9, [t], 8) == 11
    assert refined_cells(9, [SCENE_TAIL_TARGET * 2], 8, SCENE_TAIL_TARGET) == 11
    req = StabilityGrid("Bd", 0.9, nu=(0.5,), H=(100.0,))
    tail, six = Context(cache=Cache(enabled=False)), Context(cache=Cache(enabled=False), degree=6)
    assert tail.tail_rule and not six.tail_rule
    assert tail.resolution()["degree"] == 8 and tail.resolution()["cells_rule"] == SCENE_TAIL_RULE
    assert key_of(req.inputs(tail)) != key_of(req.inputs(six))


def test_the_ladder_does_not_round_a_fitting_mesh_beyond_the_size_guard(monkeypatch):
    """A ν 0.5 H 200: the tail rule's first mesh is 14 cells (a ladder rung of 15). Under a
    size guard of exactly 14 cells the rung is not taken: the point is solved on the 14
    cells that fit (as ``fem-band eig`` solves it), not refused for "needing 15"."""
    pytest.importorskip("dolfinx")
    from fem_band.app.scenes.engine import analytic_least_stable, least_stable_point, model_of
    from fem_band.spectra.fem.resolution import MAX_DOFS_ENV, on_ladder, pencil_dofs, start_cells

    L = SCENE_CELL_LADDER
    assert start_cells(200.0, 0.9) == 14 and on_ladder(14, L) == 15
    monkeypatch.setenv(MAX_DOFS_ENV, str(pencil_dofs(14, 8)))
    re, im, n, flagged, first, route, cells, _ = least_stable_point(
        Context(cache=Cache(enabled=False)), model_of("A"), 0.5, 200.0, 0.9, False
    )
    ref = complex(analytic_least_stable("A", 0.5, 200.0, 0.9)[0])
    assert (flagged, first, route, cells) == (0, 0, 0, 14)
    assert abs(complex(re, im) - ref) <= ACCURACY_TARGET * abs(ref)
    assert on_ladder(14, L, 8) == 14 and on_ladder(13, L, 8) == 13 and on_ladder(12, L, 8) == 12
    assert on_ladder(15, L, 8) == 15  # no rounding: the guard itself judges it


def test_eigenfunctions_on_different_tail_rule_meshes_are_resampled_exactly():
    """fig2b's request at the default (the tail rule): its gaps get different meshes
    (9 and 12 cells), so the profiles are put on one y grid. Each must stay the FEM
    field, checked against the closed form cos nπ(y + 1/2) of a uniform state's
    density eigenfunction: linear interpolation between the 64 nodes of the first
    gap's mesh left 2.9e-3 on mode 3 (on one shared degree-6 mesh: 2e-8)."""
    pytest.importorskip("dolfinx")
    from fem_band.app.scenes.requests import Eigenfunctions

    req = Eigenfunctions("A", 0.9, nu=0.5, H=(50.0, 100.0, 150.0), modes=(1, 2, 3))
    d = compute(req, Context(cache=Cache(enabled=False), progress=False))
    assert d is not None
    y = d["y"]
    for n, f in zip(d["modes"], d["nu_hat"]):
        assert np.max(np.abs(f - np.cos(n * np.pi * (y + 0.5)))) <= 1e-6, n


def test_the_grid_solver_keeps_no_more_meshes_than_its_budget():
    """The scenes' tail-rule solver holds at most the meshes its memo table is budgeted
    for (fem_band.core.cache.BOUNDS, summed against MESH_BUDGET), however many rungs of
    the ladder a grid visits."""
    pytest.importorskip("dolfinx")
    from fem_band.app.scenes.engine import model_of, scene_grid_solver
    from fem_band.core.cache import BOUNDS

    solver = scene_grid_solver(model_of("A"))
    for c in SCENE_CELL_LADDER[:9]:  # one more than it keeps
        solver._use_cells(c)
    assert len(solver._discs) == BOUNDS["scene-solvers"][1] and solver.cells == SCENE_CELL_LADDER[8]

"""The scene engine re-solves a flagged point before it gives up (issue 18 #2).

``fem-band scene two-lobe`` (and ``all``) reported "2 of 1536 points flagged by
the solver" at its defaults: at H = 2, ν = 0.41194 and 0.44065 the FEM's SLEPc
solve stops short (reason −1, 2 of the 10 requested pairs) on every mesh of the
cell buckets, although both values agree with the analytical route to rounding.
The engine now re-solves such a point along a stated ladder (the next cell
bucket, then the Chebyshev route with its N + 8 cross-check) and records what it
did; the re-solved value is compared with the analytical route like every other.
"""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from fem_band.app.cli.scenes import verdict
from fem_band.app.scenes import engine
from fem_band.app.scenes.cache import Cache
from fem_band.app.scenes.engine import (
    ACCURACY_TARGET,
    Context,
    analytic_least_stable,
    least_stable_point,
    model_of,
    resolve_ladder,
    resolve_summary,
)

#: a point of the two-lobe scene's default grid whose first FEM solve is flagged (measured)
FLAGGED = ("A_chip", 0.41193548387096773, 2.0)


def test_the_ladder_is_the_resolution_policy_then_the_other_route():
    # the default (the tail rule): twice the first mesh, rounded up to the scenes' ladder
    tail = Context(cache=Cache(enabled=False))
    assert tail.tail_rule
    assert resolve_ladder(tail, 12) == [("fem", 24), ("chebyshev", 48), ("chebyshev", 96)]
    assert resolve_ladder(tail, 20) == [("fem", 48), ("chebyshev", 48), ("chebyshev", 96)]
    # per-point buckets (chosen a priori at a given degree): the next bucket
    fem = Context(cache=Cache(enabled=False), point_cells=(20,))
    assert resolve_ladder(fem, 20) == [("fem", 40), ("chebyshev", 48), ("chebyshev", 96)]
    assert resolve_ladder(fem, 160) == [("chebyshev", 48), ("chebyshev", 96)]  # no bucket above 160
    cheb = Context(method="chebyshev", cache=Cache(enabled=False))
    assert resolve_ladder(cheb, 48) == [("chebyshev", 96), ("chebyshev", 192)]
    assert resolve_ladder(cheb, 300) == [("chebyshev", 400)]  # N_MAX
    assert resolve_ladder(cheb, 400) == []
    assert resolve_ladder(Context(method="analytic", cache=Cache(enabled=False)), 0) == []
    # a resolution the user gave is what is asked: no re-solve (the fault tests rely on it)
    assert resolve_ladder(Context(cells=20, cache=Cache(enabled=False)), 20) == []
    assert resolve_ladder(Context(degree=4, cache=Cache(enabled=False)), 20) == []
    assert resolve_ladder(Context(method="chebyshev", N=48, cache=Cache(enabled=False)), 48) == []


STOPPED = "not converged: SLEPc stopped (reason -1) with 2 of the 10 requested pairs"
ROUNDED = "ill-conditioned: polished w = 1e-05, but SLEPc's rounding estimate 1.8e-04 is so large"


def _fake(clean: set[tuple[str, int]], calls: list[tuple[str, int]], warning: str = STOPPED):
    """A stand-in for engine._solve_on: ω = −(1 + resolution/1000), flagged by ``warning``
    unless (route, resolution) is in ``clean``; every call recorded."""

    def solve_on(route, resolution, ctx, model, state, label):
        calls.append((route, resolution))
        w = -(1.0 + resolution / 1000.0)
        mode = SimpleNamespace(value=complex(w, 0.0), n=1)
        return SimpleNamespace(least_stable=mode, warnings=[] if (route, resolution) in clean else [warning])

    return solve_on


CHEB = [("chebyshev", 48), ("chebyshev", 96)]


@pytest.mark.parametrize(
    "clean, warning, expect, tried",
    [
        ({("fem", 20)}, STOPPED, (-1.02, 0, 0, 0, 20), [("fem", 20)]),  # clean first solve: nothing else runs
        # a rounding flag: the next mesh is tried (here clean)
        ({("fem", 40)}, ROUNDED, (-1.04, 0, 1, 1, 40), [("fem", 20), ("fem", 40)]),
        # SLEPc stopped short: a finer mesh does not change that, straight to the other route
        ({("fem", 40), ("chebyshev", 96)}, STOPPED, (-1.096, 0, 1, 2, 96), [("fem", 20), *CHEB]),
        (set(), STOPPED, (-1.02, 1, 1, 0, 20), [("fem", 20), *CHEB]),
        # rounding flags that disagree by 2e-2 between meshes: the whole ladder, still flagged
        (set(), ROUNDED, (-1.02, 1, 1, 0, 20), [("fem", 20), ("fem", 40), *CHEB]),
    ],
)
def test_a_flagged_point_walks_the_ladder_and_reports_what_it_used(monkeypatch, clean, warning, expect, tried):
    calls: list[tuple[str, int]] = []
    monkeypatch.setattr(engine, "_solve_on", _fake(clean, calls, warning))
    ctx = Context(cache=Cache(enabled=False), point_cells=(20,))
    re, im, n, flagged, first, route, res, agree = least_stable_point(ctx, model_of("A"), 0.5, 50.0, 0.9, True, 0)
    assert (re, flagged, first, route, res) == pytest.approx(expect, abs=0, rel=1e-15)
    assert calls == tried and math.isnan(agree)


def test_a_failed_point_stays_nan_and_flagged_when_nothing_is_clean(monkeypatch):
    def fail(*a):
        raise engine.ConvergenceError("no")

    monkeypatch.setattr(engine, "_solve_on", fail)
    # the tail rule failed before choosing a mesh: its first mesh at H = 50, e = 0.9 is the record
    r = least_stable_point(Context(cache=Cache(enabled=False)), model_of("A"), 0.5, 50.0, 0.9, False)
    assert math.isnan(r[0]) and r[2:7] == (-2, 1, 1, 0, 9) and math.isnan(r[7])
    ctx = Context(cache=Cache(enabled=False), point_cells=(20,))
    r = least_stable_point(ctx, model_of("A"), 0.5, 50.0, 0.9, False, 0)
    assert math.isnan(r[0]) and r[2:7] == (-2, 1, 1, 0, 20) and math.isnan(r[7])


def test_a_tail_rule_solve_that_fails_after_refining_is_re_solved_beyond_its_last_mesh(monkeypatch):
    """The tail rule refined 9 -> 48 cells and SLEPc failed there: the fem re-solve is at
    twice 48 on the ladder (118), not at twice the rule's first mesh (19, a mesh the rule
    had already found too coarse, whose fixed-mesh solve would not say so), and the
    failed point records the 48 cells it failed on."""
    from fem_band.spectra import chebyshev

    class Refined:  # a stand-in for the scenes' grid solver: refines, then fails
        cells = 9

        def spectrum(self, *a, **k):
            self.cells = 48
            raise engine.ConvergenceError("no")

    tried: list[tuple[str, int]] = []

    def fixed(model, degree, cells):
        tried.append(("fem", cells))
        return Refined()

    def cheb(state, nev, N, **kw):
        tried.append(("chebyshev", N))
        raise engine.ConvergenceError("no")

    monkeypatch.setattr(engine, "scene_grid_solver", lambda model: Refined())
    monkeypatch.setattr(engine, "scene_solver", fixed)
    monkeypatch.setattr(chebyshev, "spectrum", cheb)
    r = least_stable_point(Context(cache=Cache(enabled=False)), model_of("A"), 0.5, 50.0, 0.9, False)
    assert tried == [("fem", 118), *CHEB]
    assert math.isnan(r[0]) and r[2:7] == (-2, 1, 1, 0, 48) and math.isnan(r[7])


def test_the_recorded_policy_names_the_tail_rules_re_solve_mesh():
    """The policy in every grid's cache key and JSON record says what the default does:
    twice the tail rule's last mesh on the ladder (it named only the cell buckets)."""
    assert "twice the mesh the tail rule ended on" in engine.RESOLVE_POLICY
    assert "ladder" in engine.RESOLVE_POLICY and "size guard" in engine.RESOLVE_POLICY


def test_the_re_solve_skips_a_fem_rung_beyond_the_size_guard(monkeypatch):
    """Under a size guard that the first mesh fits and twice it does not, the fem rung is
    left out (Chebyshev re-solves), instead of refusing the whole scene for a re-solve."""
    from fem_band.spectra.fem.resolution import MAX_DOFS_ENV, pencil_dofs

    monkeypatch.setenv(MAX_DOFS_ENV, str(pencil_dofs(14, 8)))
    assert resolve_ladder(Context(cache=Cache(enabled=False)), 14) == CHEB
    monkeypatch.setenv(MAX_DOFS_ENV, str(pencil_dofs(28, 8)))  # 28 fits, its rung 30 does not
    assert resolve_ladder(Context(cache=Cache(enabled=False)), 14) == [("fem", 28), *CHEB]


def test_the_flagged_two_lobe_point_is_re_solved_and_checked_against_the_analytic_route(tmp_path):
    pytest.importorskip("dolfinx")
    from fem_band.app.scenes.registry import Scene, register
    from fem_band.app.scenes.render import render
    from fem_band.app.scenes.requests import StabilityGrid

    model, nu, H = FLAGGED
    req = StabilityGrid(model, 0.9, nu=(nu,), H=(H,))
    register(
        Scene(
            "test-resolve",
            "one flagged point",
            lambda fig, data, ctx: None,
            lambda data, ctx: {},
            requests=lambda ctx: {"grid": req},
            stability=True,
        )
    )
    rec = render("test-resolve", Context(cache=Cache(tmp_path / "c"), progress=False), tmp_path / "o")
    assert rec is not None
    acc = rec["accuracy"]["grid"]
    rs = acc["re_solve"]
    # the value reported is unflagged and within the scenes' target of route 1
    assert acc["flagged_points"] == 0 and acc["meets_target"], acc
    ref, _ = analytic_least_stable(model_of(model), np.array([nu]), np.array([H]), 0.9)
    d = np.load(tmp_path / "o" / "test-resolve.npz")
    w = d["grid__growth"][0, 0] + 1j * d["grid__frequency"][0, 0]
    assert abs(w - ref[0]) / abs(ref[0]) <= ACCURACY_TARGET
    # what was done is said: a flagged first solve is re-solved, an unflagged one is not
    first = bool(d["grid__first_flagged"][0, 0])
    assert rs["first_solve_flagged"] == rs["re_solved"] == int(first)
    assert (d["grid__resolve_route"][0, 0] > 0) == first
    assert json.loads((tmp_path / "o" / "test-resolve.json").read_text())["accuracy"]["grid"]["re_solve"] == rs
    line, bad = verdict(rec)
    assert not bad and (("1 of 1 points re-solved" in line) == first)


def test_resolve_summary_and_verdict_say_what_was_done():
    d = {
        "flagged": np.array([[False, False, True]]),
        "first_flagged": np.array([[True, True, True]]),
        "resolve_route": np.array([[1, 2, 0]]),
        "resolve_resolution": np.array([[40, 48, 20]]),
    }
    rs = resolve_summary(d, Context(cache=Cache(enabled=False)))
    assert rs is not None and rs["first_solve_flagged"] == 3 and rs["re_solved"] == 2 and rs["still_flagged"] == 1
    assert rs["enabled"] and not resolve_summary(d, Context(cells=40, cache=Cache(enabled=False)))["enabled"]
    assert rs["re_solved_by"] == {"fem, 40 cells": 1, "chebyshev, N = 48 (cross-checked at N + 8)": 1}
    rec = {
        "scene": "two-lobe",
        "accuracy": {"grid": {"points": 3, "meets_target": True, "flagged_points": 0, "re_solve": rs}},
    }
    line, bad = verdict(rec)
    assert not bad and line.startswith("fem-band: scene two-lobe note: grid: 2 of 3 points re-solved")
    assert "1 by fem, 40 cells" in line and len(line.splitlines()) == 1


def _rounding_fake(values: dict[tuple[str, int], tuple[float, str]], calls: list[tuple[str, int]]):
    """A stand-in for engine._solve_on: (ω, warning) per (route, resolution); "" is clean."""

    def solve_on(route, resolution, ctx, model, state, label):
        calls.append((route, resolution))
        w, warn = values[(route, resolution)]
        mode = SimpleNamespace(value=complex(w, 0.0), n=1)
        return SimpleNamespace(least_stable=mode, warnings=[warn] if warn else [])

    return solve_on


ROUND = "ill-conditioned: polished w = 2.7e-05, but SLEPc's rounding estimate 1.8e-04 is so large"


@pytest.mark.parametrize(
    "first, second, accepted",
    [
        ((1.0, ROUND), (1.0 + 2e-9, ROUND), True),  # two meshes agree to the target: the measured error
        ((1.0, ROUND), (1.0 + 2e-8, ROUND), False),  # they disagree beyond it
        ((1.0, "not converged: SLEPc stopped"), (1.0, ROUND), False),  # the first may have missed a mode
        ((1.0, ROUND), (1.0, "missed leader: the probe has a Ritz value"), False),
    ],
)
def test_a_rounding_flag_is_cleared_only_by_two_meshes_that_agree(monkeypatch, first, second, accepted):
    calls: list[tuple[str, int]] = []
    flagged = (1.0, "stopped short")  # the Chebyshev rungs never clear it here
    values = {("fem", 20): first, ("fem", 40): second, ("chebyshev", 48): flagged, ("chebyshev", 96): flagged}
    monkeypatch.setattr(engine, "_solve_on", _rounding_fake(values, calls))
    ctx = Context(cache=Cache(enabled=False), point_cells=(20,))
    re, im, n, flag, was, route, res, agree = least_stable_point(ctx, model_of("A"), 0.5, 50.0, 0.9, True, 0)
    if accepted:
        assert (re, flag, was, route, res) == (second[0], 0, 1, engine.RESOLVE_ROUTES.index("fem agreement"), 40)
        assert agree == pytest.approx(2e-9 / (1 + 2e-9), rel=1e-6) and calls == [("fem", 20), ("fem", 40)]
    else:
        assert (re, flag, route) == (first[0], 1, 0) and math.isnan(agree)
        fem40 = [("fem", 40)] if first[1] == ROUND else []  # no finer mesh after SLEPc stopped short
        assert calls == [("fem", 20), *fem40, ("chebyshev", 48), ("chebyshev", 96)]


#: fig5's grid point (31, 20) (model B^k, ν = 0.9, H = 162; measured on d10aa6d): every mesh
#: of the buckets flags the value by its a-priori rounding estimate (1.8e-8 at 20 cells, more
#: on finer meshes) and Chebyshev's N + 8 cross-check disagrees at its rounding (4.5e-10), so
#: the ladder left it flagged; 20 and 40 cells agree to 8.6e-11, the analytic route to 4e-11.
ROUNDING_FLAGGED = ("Bk", 0.9, 162.0)


def test_fig5s_rounding_flagged_point_is_resolved_by_two_agreeing_meshes():
    pytest.importorskip("dolfinx")
    model, nu, H = ROUNDING_FLAGGED
    ctx = Context(cache=Cache(enabled=False), point_cells=(20,))
    re, im, n, flag, was, route, res, agree = least_stable_point(ctx, model_of(model), nu, H, 0.9, False, 0)
    assert was == 1 and flag == 0 and engine.RESOLVE_ROUTES[route] == "fem agreement" and res == 40
    assert agree <= ACCURACY_TARGET
    ref, _ = analytic_least_stable(model_of(model), np.array([nu]), np.array([H]), 0.9)
    assert abs(complex(re, im) - ref[0]) / abs(ref[0]) <= ACCURACY_TARGET

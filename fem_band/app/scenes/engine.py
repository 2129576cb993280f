"""The scene engine: computes declared quantities, only those, once.

A scene declares *requests* (frozen dataclasses, :mod:`.requests`): which
model, which parameter grid, which quantity. The engine

* evaluates closed forms where docs/physics.md gives them (β_d, dβ_d/dν, ν_cr, the
  stationary neutral curve) -- no eigen-solver;
* runs the eigen-solver (``ctx.method``: fem, chebyshev or analytic) only for
  growth rates, frequencies, mode numbers and eigenfunctions, asking for as
  little as drawn: ``nev=2`` for the least-stable mode (a conjugate pair), eigenvectors only for
  :class:`Eigenfunctions`, mode labels only when the scene draws them; one
  StabilitySolver per (model, mesh) (:func:`scene_solver`), reused over the whole grid;
* spreads grid points over MPI ranks (interleaved, each rank with its own
  COMM_SELF solver) and gathers them on rank 0, which alone writes;
* caches every result on disk under a key of all its inputs, including the
  digest of the source it runs (:func:`route_digest`; :mod:`.cache`);
* computes other requests the same way: the banded states of
  :mod:`.banded` are requests whose points are gaps or branches;
* compares every eigen-solver grid with the analytical route on the same grid
  (:func:`analytic_least_stable`) and records the largest deviation.
"""

from __future__ import annotations

import hashlib
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from fem_band.app.scenes.cache import STATS, Cache, key_of
from fem_band.core.cache import BOUNDS, Memo
from fem_band.core.errors import ConvergenceError, InputError

# the scenes' FEM resolution (degree, per-point cell buckets) comes from the one
# policy, fem_band.spectra.fem.resolution (measured reasons: docs/methods-fem.md)
from fem_band.spectra.fem.resolution import (
    CELL_BUCKETS,
    CELLS_RULE,
    DEFAULT_DEGREE,
    SCENE_CELL_LADDER,
    SCENE_DEGREE,
    SCENE_TAIL_RULE,
    SCENE_TAIL_TARGET,
    fits,
    on_ladder,
)

METHODS = ("fem", "chebyshev", "analytic")
LEVELS = ("coarse", "default", "fine")
#: Relative deviation from the analytical route that a stability scene must meet.
ACCURACY_TARGET = 1e-8


@dataclass
class Context:
    """How to compute: method and its resolution, grid level, communicator, cache."""

    method: str = "fem"
    level: str = "default"
    degree: int | None = None
    cells: int | None = None
    N: int | None = None
    comm: Any = None
    cache: Cache = field(default_factory=Cache)
    progress: bool = True
    log: list[dict[str, Any]] = field(default_factory=list)
    #: per-point FEM cells chosen by the engine (when the user gave no --cells)
    point_cells: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        from fem_band.spectra.dispatch import check_resolution

        check_resolution(self.method, degree=self.degree or None, cells=self.cells or None, N=self.N or None)
        if self.level not in LEVELS:
            raise InputError(f"resolution = {self.level!r} is not one of: {', '.join(LEVELS)}")
        if self.comm is None:
            from fem_band.app.scenes.parallel import SerialComm

            self.comm = SerialComm()

    @property
    def root(self) -> bool:
        return self.comm.rank == 0

    @property
    def tail_rule(self) -> bool:
        """Whether FEM points are resolved by the scenes' tail rule (:func:`scene_grid_solver`):
        method fem and the user gave neither --degree nor --cells (nor per-point cells)."""
        return self.method == "fem" and not self.degree and not self.cells and self.point_cells is None

    def resolution(self) -> dict[str, Any]:
        """The solver resolution actually used (defaults filled in)."""
        if self.method == "fem":
            if self.tail_rule:
                return {"degree": DEFAULT_DEGREE, "cells": "per point", "cells_rule": SCENE_TAIL_RULE}
            if self.point_cells is not None:
                u, c = np.unique(np.asarray(self.point_cells), return_counts=True)
                return {
                    "degree": int(self.degree or SCENE_DEGREE),
                    "cells": "per point",
                    "cells_rule": CELLS_RULE,
                    "cells_histogram": {str(int(a)): int(b) for a, b in zip(u, c)},
                }
            return {"degree": int(self.degree or SCENE_DEGREE), "cells": int(self.cells or CELL_BUCKETS[0])}
        if self.method == "chebyshev":
            from fem_band.spectra.chebyshev import DEFAULT_N

            return {"N": int(self.N or DEFAULT_N)}
        return {}


#: What each route runs, as paths under the package root (a directory: every
#: ``*.py`` below it). Every digest also covers the analytical reference the
#: engine compares with, the physics, the core and this engine.
ROUTE_SOURCES: dict[str, tuple[str, ...]] = {
    "fem": ("spectra/fem", "spectra/chebyshev.py", "spectra/result.py"),  # chebyshev: the re-solve
    "chebyshev": ("spectra/chebyshev.py", "spectra/result.py"),
    "analytic": (),
    "banded": ("banded", "spectra/fem", "spectra/result.py", "app/scenes/banded.py"),
    "landau": ("banded", "spectra/fem", "spectra/result.py", "app/scenes/landau.py"),
    # banded: the y nodes (banded.meshes) and the 1D evolve's polish onto the band (banded.api)
    "dynamics2d": ("dynamics2d", "dynamics", "banded", "spectra/fem", "spectra/result.py", "app/scenes/dynamics2d.py"),
    # the k_x scenes: the column of uniform states (spectra) and the banded states' scan (banded.kx)
    "kx": ("banded", "app/scenes/kx.py"),
}
#: every route: the whole of spectra/ (the engine's check of a point's resolution goes
#: through spectra.dispatch, which imports every route, so a change anywhere there may
#: change a cached point), the physics, the core, this engine and the package's root
_COMMON_SOURCES = (
    "__init__.py",
    "spectra",
    "physics",
    "core",
    "app/scenes/engine.py",
    "app/scenes/requests.py",
)
#: one source digest per route (bounded: fem_band.core.cache)
_DIGEST: Memo[str, str] = Memo("scene-digests")


def source_files(route: str) -> list[Path]:
    """The source files behind ``route`` (:data:`ROUTE_SOURCES`), sorted; an entry
    that names nothing is an error, so a moved module cannot silently drop out."""
    pkg = Path(__file__).resolve().parents[2]
    files: set[Path] = set()
    for rel in ROUTE_SOURCES[route] + _COMMON_SOURCES:
        p = pkg / rel
        found = sorted(p.rglob("*.py")) if p.is_dir() else [p] if p.is_file() else []
        if not found:
            raise RuntimeError(f"scene source digest: {p} does not exist (update ROUTE_SOURCES)")
        files.update(found)
    return sorted(files)


def route_digest(route: str) -> str:
    """SHA-256 of the source of ``route`` (fem, chebyshev, analytic or banded) and
    of the physics and reference it uses, so a cached result is recomputed when
    any of that code changes."""
    if route not in _DIGEST:
        pkg = Path(__file__).resolve().parents[2]
        h = hashlib.sha256()
        for f in source_files(route):
            h.update(str(f.relative_to(pkg)).encode() + b"\0")
            h.update(f.read_bytes())
        _DIGEST[route] = h.hexdigest()
    return _DIGEST[route]


#: one model instance per (name, params) (bounded: fem_band.core.cache)
_MODELS: Memo[tuple[str, tuple[tuple[str, Any], ...]], Any] = Memo("scene-models")


def model_of(name: str, params: tuple[tuple[str, Any], ...] = ()) -> Any:
    """One model instance per (name, params) in the process: FEM solvers are cached
    per model, and a user model class without value equality would otherwise get a
    new solver (and new MPI communicators, until MPI runs out of them) per point."""
    from fem_band.physics.models import get_model

    return _MODELS.get_or_make((name, params), lambda: get_model(name, **dict(params)))


# ------------------------------------------------------------------ analytic
def nmax_for(H: float) -> int:
    """Modes n = 1..nmax searched by the analytical reference at gap H: every mode
    with k_n/H <= pi/2 (unstable bands reach k/H ~ pi/H_cr with H_cr ~ 2.6 for
    model B^p), at least 40."""
    return max(40, int(math.ceil(H / 2.0)) + 10)


def analytic_least_stable(
    model: Any, nu: Any, H: Any, e: float, nmax: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Least-stable eigenvalue and its mode number by the analytical route, on a grid.

    :func:`fem_band.spectra.analytic.least_stable_grid` (scaled quartic, 3 Newton steps
    per root: ~eps relative also next to the neutral curve, where the growth
    rate passes through 0 and the 4×4 ``eigvals`` loses ~1e-8 of it) over
    n = 1..nmax *and* n = 0, the spatially uniform temperature mode; not the
    accumulation point ω∞, which is no eigenvalue (the solvers report modes).
    ``nmax`` defaults to :func:`nmax_for` of the largest H. Frequency is returned
    ≥ 0 (the upper member of a conjugate pair), as the solvers report it.
    """
    from fem_band.physics.models import get_model
    from fem_band.spectra.analytic import least_stable_grid

    model = get_model(model)
    nu, H = np.broadcast_arrays(np.asarray(nu, float), np.asarray(H, float))
    nm = int(nmax) if nmax is not None else nmax_for(float(np.max(H)) if H.size else 1.0)
    best, n = least_stable_grid(model, nu, H, e, nm, accumulation=False, modes=True, newton=3)
    return best.real + 1j * np.abs(best.imag), np.asarray(n, int)


def deviation(omega: np.ndarray, ref: np.ndarray, *, neutral: bool = False) -> dict[str, Any]:
    """Largest deviation of ``omega`` from ``ref`` over a grid (NaN points skipped).

    ``neutral``: the points are neutral (ref ≈ 0), where a relative deviation means
    nothing; only absolute deviations are reported."""
    ok = np.isfinite(omega) & np.isfinite(ref)
    if not ok.any():
        return {"points": 0}
    if neutral:
        return {
            "points": int(ok.sum()),
            "max_abs_growth": float(np.max(np.abs(omega.real - ref.real)[ok])),
            "max_abs_frequency": float(np.max(np.abs(omega.imag - ref.imag)[ok])),
            "definition": "neutral points: absolute deviations from the analytical route",
        }
    d = np.abs(omega - ref)
    g, gr = omega.real, ref.real
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(np.abs(ref) > 0, d / np.abs(ref), d)
        grel = np.where(np.abs(gr) > 1e-14, np.abs(g - gr) / np.abs(gr), np.abs(g - gr))
    i = int(np.argmax(np.where(ok, rel, -1)))
    return {
        "points": int(ok.sum()),
        "max_rel_eigenvalue": float(np.max(rel[ok])),
        "max_rel_growth": float(np.max(grel[ok])),
        "max_abs_growth": float(np.max(np.abs(g - gr)[ok])),
        "max_abs_frequency": float(np.max(np.abs(omega.imag - ref.imag)[ok])),
        "worst_index": list(np.unravel_index(i, omega.shape)),
        "target_rel": ACCURACY_TARGET,
        "meets_target": bool(np.max(rel[ok]) <= ACCURACY_TARGET),
        "definition": "max over the grid of |w - w_analytic|/|w_analytic| (eigenvalue), "
        "|Re w - Re w_analytic|/|Re w_analytic| (growth); analytic includes n = 0",
    }


#: SLEPc first shift of the scene solvers, recorded in their cache keys: the solver's
#: own default (EigenSettings().shift.target = 0.1), right of every growth rate of
#: the scenes (re-targeted by the solver when one lies beyond). A shift far left of
#: that, near the n = 1 shear-diffusion rate (~1e-4 at large H), would let
#: Krylov-Schur return the cluster of near-neutral stationary modes of A_d and miss
#: its travelling wave of growth 0.012 (nu = 0.1, H >= 99).
SCENE_TARGET = 0.1


#: the scenes' tail-rule solver of the current model (bounded: fem_band.core.cache)
_GRID_SOLVERS: Memo[Any, Any] = Memo("scene-solvers")
#: discretisations the tail-rule solver keeps (its ladder's last rungs; points are
#: solved in order of H, so the meshes a grid visits change monotonically): the meshes
#: per entry its table is budgeted for (fem_band.core.cache.BOUNDS), not a second number
GRID_SOLVER_KEEP = BOUNDS["scene-solvers"][1]


def scene_grid_solver(model: Any) -> Any:
    """The process's adaptive StabilitySolver of ``model`` for the scenes' grids: degree 8,
    each uniform state resolved by the tail rule at the scenes' :data:`SCENE_TAIL_TARGET`
    on the meshes of :data:`SCENE_CELL_LADDER` (a few discretisations per grid), the
    scenes' first shift."""
    from fem_band.spectra.fem.eigen import EigenSettings, StabilitySolver

    return _GRID_SOLVERS.get_or_make(
        model,
        lambda: StabilitySolver(
            model,
            degree=DEFAULT_DEGREE,
            settings=EigenSettings.of(target=SCENE_TARGET),
            tail_target=SCENE_TAIL_TARGET,
            ladder=SCENE_CELL_LADDER,
            keep=GRID_SOLVER_KEEP,
        ),
    )


def scene_solver(model: Any, degree: int, cells: int) -> Any:
    """The process's StabilitySolver for (model, degree, cells) with the scenes' first
    shift (fem.eigen.solver_for: forms compile once)."""
    from fem_band.spectra.fem.eigen import EigenSettings, solver_for

    return solver_for(model, degree=int(degree), cells=int(cells), settings=EigenSettings.of(target=SCENE_TARGET))


#: The route of a point's reported value, by code (the ``resolve_route`` arrays):
#: "fem agreement" is a fem re-solve whose flag, like the first solve's, is only the
#: a-priori rounding estimate ("ill-conditioned") and whose value agrees with the first
#: solve's to :data:`ACCURACY_TARGET`.
RESOLVE_ROUTES = ("first solve", "fem", "chebyshev", "fem agreement")
#: Warnings of a FEM spectrum that are about the rounding of the reported values only
#: (the polish's a-priori estimate eps·r/|ω|), not about which eigenvalues were found:
#: two meshes (two different pencils, whose rounding errors are independent) that agree
#: measure the actual error of such a value.
ROUNDING_ONLY = "ill-conditioned"
#: What :func:`least_stable_point` does with a flagged point (recorded in the cache key).
RESOLVE_POLICY = (
    "a point whose first solve is flagged (solver warning or failure) is re-solved: fem on twice "
    "the mesh the tail rule ended on (also when it failed there), rounded up to the scenes' ladder, "
    "none beyond the size guard (per-point buckets: the next of the cell buckets) "
    "(only after a failure or a flag that is the rounding estimate alone: "
    "SLEPc stopping short, a missed leader or a rejected polish recur on every mesh), then "
    "chebyshev at N = 48 and 96 (each cross-checked at N + 8); "
    "chebyshev by N doubled twice (at most 400), cross-checked at N + 8; the first solve "
    "without a warning is reported; a fem re-solve whose only warnings, like the first solve's, "
    "are the a-priori rounding estimate (ill-conditioned) is reported when its value agrees with "
    "the first solve's to the accuracy target 1e-08 (relative; the agreement is recorded); else "
    "the first solve's value stays flagged; off when the user gives the resolution (--degree, "
    "--cells or --N): that resolution is what is asked"
)
#: Chebyshev degrees of the fem re-solve (the route's default and twice it)
RESOLVE_CHEBYSHEV_N = (48, 96)
#: the re-solve's Chebyshev cross-check (as the dispatcher's: route 2 alone cannot tell its rounding)
RESOLVE_CROSSCHECK = 8


def resolve_ladder(ctx: Context, first: int) -> list[tuple[str, int]]:
    """The re-solves of a flagged point, in order, as (route, resolution): after a fem
    first solve at ``first`` cells, the next larger of :data:`CELL_BUCKETS` (the one
    resolution policy) and then the Chebyshev route (:data:`RESOLVE_CHEBYSHEV_N`);
    after a Chebyshev first solve at N = ``first``, 2N and 4N (at most N_MAX). The
    analytical route is not on it: it is the reference the scene is checked against.
    Empty when the user gave the resolution (``degree``, ``cells`` or ``N``): a scene
    at a chosen resolution reports that resolution's answers, flags included."""
    if ctx.degree or ctx.cells or ctx.N:
        return []
    if ctx.method == "fem":
        if ctx.tail_rule:  # twice the tail rule's mesh, on its ladder; none beyond the size guard
            twice = on_ladder(2 * first, SCENE_CELL_LADDER, DEFAULT_DEGREE)
            up = [twice] if fits(twice, DEFAULT_DEGREE) else []
        else:
            up = [c for c in CELL_BUCKETS if c > first][:1]
        return [("fem", c) for c in up] + [("chebyshev", n) for n in RESOLVE_CHEBYSHEV_N]
    if ctx.method == "chebyshev":
        from fem_band.spectra.chebyshev import N_MAX

        return [("chebyshev", n) for n in sorted({min(2 * first, N_MAX), min(4 * first, N_MAX)}) if n > first]
    return []


class TailRuleError(ConvergenceError):
    """A tail-rule solve (:func:`scene_grid_solver`) that failed, with the mesh it failed
    on: the rule's last choice, which a re-solve starts from (not the rule's first mesh,
    which the rule may already have found too coarse)."""

    def __init__(self, message: str, cells: int):
        super().__init__(message)
        self.cells = int(cells)


def _solve_on(route: str, resolution: int, ctx: Context, model: Any, state: Any, label: bool) -> Any:
    """The nev = 2 spectrum of ``state`` by ``route`` at ``resolution`` (cells or N;
    0: the tail rule, :func:`scene_grid_solver`, whose failure is a :class:`TailRuleError`);
    a re-solve by Chebyshev is cross-checked at N + :data:`RESOLVE_CROSSCHECK`."""
    if route == "fem" and resolution == 0:
        solver = scene_grid_solver(model)
        try:
            return solver.spectrum(state, 2, vectors=False, label=label)
        except ConvergenceError as exc:
            raise TailRuleError(str(exc), solver.cells) from exc
    if route == "fem":
        degree = ctx.resolution()["degree"]
        return scene_solver(model, degree, resolution).spectrum(state, 2, vectors=False, label=label)
    from fem_band.spectra import chebyshev

    cross = RESOLVE_CROSSCHECK if (ctx.method != "chebyshev" or resolution != ctx.resolution()["N"]) else None
    return chebyshev.spectrum(state, 2, N=resolution, vectors=False, crosscheck=cross)


def least_stable_point(
    ctx: Context, model: Any, nu: float, H: float, e: float, label: bool, i: int | None = None
) -> tuple[float, float, int, int, int, int, int, float]:
    """(Re ω, Im ω, n or −1, flagged, first_flagged, route, resolution, agreement) of
    the least-stable mode at one point.

    flagged = 1 when the reported solve carries a warning (SLEPc stopped short,
    ill-conditioned, polish rejected) or failed ((NaN, NaN, −2): never a
    number). A first solve that is flagged (first_flagged = 1) is re-solved along
    :func:`resolve_ladder` (its fem rung skipped when the first solve's warnings are
    about which eigenvalues SLEPc found, not their rounding: in ``scene all`` at
    the defaults on a9ce73a no such point was ever cleared by a finer mesh, all by
    Chebyshev, and at H = 2 each such FEM solve runs SLEPc to its iteration
    limit); the first re-solve without a warning is reported, with
    its route (code in :data:`RESOLVE_ROUTES`) and resolution (cells or N). A fem
    re-solve flagged only by the rounding estimate (:data:`ROUNDING_ONLY`), as the
    first solve was, is reported (route "fem agreement") when the two values agree
    to :data:`ACCURACY_TARGET`: that estimate is an a-priori bound eps·r/|ω|, and the
    agreement of two pencils with independent rounding is the measured error.
    ``agreement`` is that relative difference (NaN for every other route). If no
    re-solve is clean, the first solve's value is reported, still flagged (route 0).
    The value is compared with the analytical route like every other point.

    nev = 2: the least-stable mode may be a conjugate pair, and the solver's
    acceptance test is on the whole requested list."""
    from fem_band.physics.uniform import UniformState

    state = UniformState(model, nu, H, e)
    if ctx.tail_rule:
        first = 0  # the tail rule's mesh, known after the solve
    elif ctx.method == "fem":
        res = ctx.resolution()
        first = int(ctx.point_cells[i] if (ctx.point_cells is not None and i is not None) else res["cells"])
    else:
        first = int(ctx.resolution()["N"])

    def attempt(route: str, resolution: int) -> tuple[tuple[float, float, int, int], bool] | None:
        """((Re ω, |Im ω|, n, flagged), whether every warning is a rounding estimate)."""
        nonlocal first
        try:
            spec = _solve_on(route, resolution, ctx, model, state, label)
            if route == "fem" and resolution == 0:
                first = int(spec.info["cells"])  # the mesh the tail rule chose
            m = spec.least_stable
        except (ConvergenceError, LookupError) as exc:
            if isinstance(exc, TailRuleError):
                first = exc.cells  # the mesh the tail rule failed on
            return None
        n = -1 if m.n is None or (not label and route != ctx.method) else int(m.n)  # labels as asked
        rounding = route == "fem" and all(str(w).startswith(ROUNDING_ONLY) for w in spec.warnings)
        return (m.value.real, abs(m.value.imag), n, int(bool(spec.warnings))), rounding

    nan = math.nan
    got = attempt(ctx.method, first)
    if first == 0:  # the tail rule failed without saying where: re-solve from its start
        from fem_band.spectra.fem.resolution import start_cells

        first = on_ladder(start_cells(H, e), SCENE_CELL_LADDER, DEFAULT_DEGREE)
    if got is not None and not got[0][3]:
        return (*got[0], 0, 0, first, nan)
    for route, resolution in resolve_ladder(ctx, first):
        if route == "fem" and got is not None and not got[1]:
            continue  # a finer mesh does not change what SLEPc found (see RESOLVE_POLICY)
        again = attempt(route, resolution)
        if again is None:
            continue
        if not again[0][3]:
            return (*again[0], 1, RESOLVE_ROUTES.index(route), resolution, nan)
        if got is not None and got[1] and again[1]:  # both flagged by the rounding estimate only
            a, b = complex(got[0][0], got[0][1]), complex(again[0][0], again[0][1])
            agree = abs(a - b) / max(abs(b), 1e-300)
            if agree <= ACCURACY_TARGET:
                return (*again[0][:3], 0, 1, RESOLVE_ROUTES.index("fem agreement"), resolution, agree)
    return (*(got[0] if got is not None else (nan, nan, -2, 1)), 1, 0, first, nan)


def resolve_summary(d: dict[str, np.ndarray], ctx: Context) -> dict[str, Any] | None:
    """The re-solves of a computed grid for the scene's JSON: how many points the
    first solve flagged, how many were re-solved and by what, how many stay
    flagged (None: the arrays carry no re-solve record)."""
    if "first_flagged" not in d:
        return None
    first = np.asarray(d["first_flagged"], bool)
    route = np.asarray(d["resolve_route"], int)
    res = np.asarray(d["resolve_resolution"], int)
    by: dict[str, int] = {}
    for r, n in zip(route[route > 0], res[route > 0]):
        what = {
            "fem": f"fem, {n} cells",
            "chebyshev": f"chebyshev, N = {n} (cross-checked at N + {RESOLVE_CROSSCHECK})",
            "fem agreement": f"fem, {n} cells agreeing with the first solve to {ACCURACY_TARGET:g}",
        }[RESOLVE_ROUTES[r]]
        by[what] = by.get(what, 0) + 1
    out: dict[str, Any] = {
        "first_solve_flagged": int(first.sum()),
        "re_solved": int((route > 0).sum()),
        "re_solved_by": by,
        "still_flagged": int(np.count_nonzero(d["flagged"])),
        "enabled": not (ctx.degree or ctx.cells or ctx.N) and ctx.method != "analytic",
        "policy": RESOLVE_POLICY,
    }
    if ctx.tail_rule:  # the meshes the tail rule chose for the points' first solves
        u, c = np.unique(res[route == 0], return_counts=True)
        out["first_solve_cells"] = {str(int(a)): int(b) for a, b in zip(u, c)}
    agree = np.asarray(d.get("resolve_agreement", np.full(route.shape, np.nan)), float)
    if np.isfinite(agree).any():  # the measured error of the points two meshes agree on
        out["largest_agreement"] = float(np.nanmax(agree))
    return out


# ------------------------------------------------------------------- engine
class RequestLike(Protocol):
    """What the engine needs of a request (the request types, :mod:`.requests`,
    sit above this module and import it)."""

    @property
    def model(self) -> str: ...
    @property
    def quantity(self) -> str: ...
    @property
    def uses_method(self) -> bool: ...
    def inputs(self, ctx: Context) -> dict[str, Any]: ...
    def resolution(self, ctx: Context) -> dict[str, Any]: ...
    def method_label(self, ctx: Context) -> str: ...
    def auto_cells(self, ctx: Context) -> tuple[int, ...] | None: ...
    def points(self, ctx: Context) -> int: ...
    def point_order(self, n: int) -> np.ndarray: ...
    def solve_point(self, i: int, ctx: Context) -> Any: ...
    def assemble(self, results: list[Any], ctx: Context) -> dict[str, np.ndarray]: ...
    def closed(self, ctx: Context) -> dict[str, np.ndarray]: ...


def _map_points(req: RequestLike, n: int, ctx: Context, desc: str) -> list[Any] | None:
    """Solve points 0..n-1 spread over the ranks; the ordered list on rank 0.

    Rank r takes every size-th point in the request's cost order
    (``point_order`` of the request): costs vary by orders of magnitude along the
    grid (a point at H = 2 costs ~50 points at large H), so each cost class is
    dealt out evenly instead of landing on one rank.
    Each rank solves its points in that order (serial runs too): the meshes of the
    tail rule grow with H, so a grid's points visit each discretisation once.

    A point that raises InputError or ConvergenceError stops this rank's share;
    the first failure (in point order) is raised on *every* rank after the
    gather, so under MPI all ranks stop with the same one-line error instead of
    the others waiting forever."""
    comm = ctx.comm
    order = np.asarray(req.point_order(n))
    mine = [int(i) for i in order[comm.rank :: comm.size]]  # in cost order: a grid's meshes change monotonically
    show = ctx.progress and comm.rank == 0 and sys.stderr.isatty() and n > 20
    bar = None
    if show:
        from tqdm import tqdm

        bar = tqdm(total=len(mine), desc=desc, unit="pt", leave=False, file=sys.stderr)
    out = []
    failed: tuple[int, str, str] | None = None
    for i in mine:
        try:
            out.append((i, req.solve_point(i, ctx)))
        except (InputError, ConvergenceError) as exc:
            failed = (i, type(exc).__name__, str(exc))
            break
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    parts = comm.gather((out, failed), root=0)
    first = None
    if comm.rank == 0:
        fails = [f for _, f in parts if f is not None]
        first = min(fails) if fails else None
    first = comm.bcast(first, root=0)
    if first is not None:
        raise (InputError if first[1] == "InputError" else ConvergenceError)(first[2])
    if comm.rank != 0:
        return None
    res: list[Any] = [None] * n
    for part, _ in parts:
        for i, v in part:
            res[i] = v
    return res


def compute(req: RequestLike, ctx: Context) -> dict[str, np.ndarray] | None:
    """The arrays of ``req`` (from the cache when possible); None on ranks > 0."""
    t0 = time.perf_counter()
    if ctx.method == "fem" and ctx.cells is None and not ctx.tail_rule and req.uses_method and req.points(ctx):
        cells = ctx.comm.bcast(req.auto_cells(ctx) if ctx.root else None, root=0)
        if cells is not None:
            from dataclasses import replace

            ctx = replace(ctx, point_cells=cells, log=ctx.log)
    inputs = req.inputs(ctx)
    key = key_of(inputs)
    data = ctx.cache.load(req.quantity, req.model, key) if ctx.root else None
    hit = ctx.comm.bcast(data is not None, root=0)
    n = req.points(ctx)
    if hit:
        STATS["hits"] += 1
    else:
        STATS["misses"] += 1
        if n:
            res = _map_points(req, n, ctx, f"{req.quantity} {req.model}")
            data = req.assemble(res, ctx) if res is not None else None  # res: rank 0 only
        else:
            data = req.closed(ctx) if ctx.root else None
        if data is not None:
            ctx.cache.save(req.quantity, req.model, key, data)
    ctx.log.append(
        {
            "quantity": req.quantity,
            "model": req.model,
            "key": key[:24],
            "cached": bool(hit),
            "method": req.method_label(ctx),
            "resolution": req.resolution(ctx),
            "eigen_points": 0 if hit else int(n),
            "seconds": time.perf_counter() - t0,
        }
    )
    return data


def compute_all(requests: dict[str, RequestLike], ctx: Context) -> dict[str, dict[str, np.ndarray]] | None:
    out = {name: compute(r, ctx) for name, r in requests.items()}
    if not ctx.root:
        return None
    done: dict[str, dict[str, np.ndarray]] = {}
    for name, d in out.items():
        assert d is not None, "rank 0 holds every result"
        done[name] = d
    return done


__all__ = [
    "ACCURACY_TARGET",
    "CELL_BUCKETS",
    "LEVELS",
    "METHODS",
    "SCENE_DEGREE",
    "SCENE_TARGET",
    "Context",
    "TailRuleError",
    "RequestLike",
    "analytic_least_stable",
    "compute",
    "compute_all",
    "deviation",
    "least_stable_point",
    "resolve_ladder",
    "resolve_summary",
    "model_of",
    "route_digest",
    "scene_grid_solver",
    "scene_solver",
    "source_files",
]

"""The scene engine: computes declared quantities, only those, once.

A scene declares *requests* (frozen dataclasses below): which model, which
parameter grid, which quantity. The engine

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
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from fem_band import __version__
from fem_band.app.scenes.cache import ENGINE_VERSION, STATS, Cache, key_of
from fem_band.core.errors import ConvergenceError, InputError

# the scenes' FEM resolution (degree, per-point cell buckets) comes from the one
# policy, fem_band.spectra.fem.resolution (measured reasons: docs/methods-fem.md)
from fem_band.spectra.fem.resolution import CELL_BUCKETS, CELLS_RULE, SCENE_DEGREE, cells_for_mode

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

    def resolution(self) -> dict[str, Any]:
        """The solver resolution actually used (defaults filled in)."""
        if self.method == "fem":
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
    "fem": ("spectra/fem", "spectra/result.py"),
    "chebyshev": ("spectra/chebyshev.py", "spectra/result.py"),
    "analytic": (),
    "banded": ("banded", "spectra/fem", "spectra/result.py", "app/scenes/banded.py"),
}
_COMMON_SOURCES = (
    "spectra/analytic.py",
    "spectra/quartic.py",
    "spectra/asymptotic.py",
    "physics",
    "core",
    "app/scenes/engine.py",
)
_DIGEST: dict[str, str] = {}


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


_MODELS: dict[tuple[str, tuple[tuple[str, Any], ...]], Any] = {}


def model_of(name: str, params: tuple[tuple[str, Any], ...] = ()) -> Any:
    """One model instance per (name, params) in the process: FEM solvers are cached
    per model, and a user model class without value equality would otherwise get a
    new solver (and new MPI communicators, until MPI runs out of them) per point."""
    from fem_band.physics.models import get_model

    key = (name, params)
    if key not in _MODELS:
        _MODELS[key] = get_model(name, **dict(params))
    return _MODELS[key]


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


# ------------------------------------------------------------------ requests
_REF_MEMO: dict[Any, tuple[np.ndarray, np.ndarray]] = {}


@dataclass(frozen=True)
class Request:
    """Base of every request: a model and e; subclasses add grids."""

    model: str
    e: float = 0.9
    params: tuple[tuple[str, Any], ...] = ()

    quantity = "base"
    uses_method = False  # does the result depend on ctx.method / resolution?
    fixed_method: ClassVar[str | None] = None  # a solver the request always uses, whatever ctx.method

    def resolution(self, ctx: Context) -> dict[str, Any]:
        """The resolution this request's result depends on (recorded in the log)."""
        return ctx.resolution() if self.uses_method else {}

    def method_label(self, ctx: Context) -> str:
        if self.fixed_method:
            return self.fixed_method
        return ctx.method if self.uses_method else "closed form"

    def inputs(self, ctx: Context) -> dict[str, Any]:
        d = {"quantity": self.quantity, **asdict(self), "version": __version__, "engine": ENGINE_VERSION}
        if self.uses_method:
            d["method"] = ctx.method
            d["resolution"] = ctx.resolution()
            d["route_source"] = route_digest(ctx.method)
            d["target"] = SCENE_TARGET if ctx.method == "fem" else None
        else:
            d["route_source"] = route_digest("analytic")
        return d

    def auto_cells(self, ctx: Context) -> tuple[int, ...] | None:
        """Per-point FEM cells when the user gave none (None: the solver default)."""
        return None

    def points(self, ctx: Context) -> int:
        """Eigen-solver points (0: closed form, computed on rank 0 at once)."""
        return 0

    def solve_point(self, i: int, ctx: Context) -> Any:
        raise NotImplementedError

    def point_order(self, n: int) -> np.ndarray:
        """Points sorted by expected cost (for dealing them out over ranks)."""
        return np.arange(n)

    def assemble(self, results: list[Any], ctx: Context) -> dict[str, np.ndarray]:
        raise NotImplementedError

    def closed(self, ctx: Context) -> dict[str, np.ndarray]:
        raise NotImplementedError


#: SLEPc first shift of the scene solvers, recorded in their cache keys: the solver's
#: own default (EigenSettings().shift.target = 0.1), right of every growth rate of
#: the scenes (re-targeted by the solver when one lies beyond). A shift far left of
#: that, near the n = 1 shear-diffusion rate (~1e-4 at large H), would let
#: Krylov-Schur return the cluster of near-neutral stationary modes of A_d and miss
#: its travelling wave of growth 0.012 (nu = 0.1, H >= 99).
SCENE_TARGET = 0.1


def scene_solver(model: Any, degree: int, cells: int) -> Any:
    """The process's StabilitySolver for (model, degree, cells) with the scenes' first
    shift (fem.eigen.solver_for: forms compile once)."""
    from fem_band.spectra.fem.eigen import EigenSettings, solver_for

    return solver_for(model, degree=int(degree), cells=int(cells), settings=EigenSettings.of(target=SCENE_TARGET))


def _least_stable_point(
    ctx: Context, model: Any, nu: float, H: float, e: float, label: bool, i: int | None = None
) -> tuple[float, float, int, int]:
    """(Re ω, Im ω, n or −1, flagged) of the least-stable mode at one point;
    flagged = 1 when the solver attached a warning (ill-conditioned, polish
    rejected); a solver failure gives (NaN, NaN, −2, 1), never a number.

    nev = 2: the least-stable mode may be a conjugate pair, and the solver's
    acceptance test is on the whole requested list."""
    from fem_band.physics.uniform import UniformState

    state = UniformState(model, nu, H, e)
    try:
        if ctx.method == "fem":
            res = ctx.resolution()
            cells = ctx.point_cells[i] if (ctx.point_cells is not None and i is not None) else res["cells"]
            spec = scene_solver(model, res["degree"], int(cells)).spectrum(state, 2, vectors=False, label=label)
        else:
            from fem_band.spectra import chebyshev

            spec = chebyshev.spectrum(state, 2, N=ctx.resolution()["N"], vectors=False)
        m = spec.least_stable
    except (ConvergenceError, LookupError):
        return (math.nan, math.nan, -2, 1)
    return (m.value.real, abs(m.value.imag), -1 if m.n is None else int(m.n), int(bool(spec.warnings)))


@dataclass(frozen=True)
class StabilityGrid(Request):
    """Least-stable growth rate and frequency on the tensor grid nu × H
    (arrays of shape (len(nu), len(H))); mode numbers only if ``labels``."""

    nu: tuple[float, ...] = ()
    H: tuple[float, ...] = ()
    labels: bool = False

    quantity = "stability"
    uses_method = True

    def _pts(self) -> tuple[np.ndarray, np.ndarray]:
        NU, HH = np.meshgrid(np.asarray(self.nu), np.asarray(self.H), indexing="ij")
        return NU.ravel(), HH.ravel()

    def points(self, ctx: Context) -> int:
        return 0 if ctx.method == "analytic" else len(self.nu) * len(self.H)

    def point_order(self, n: int) -> np.ndarray:
        """By H (small gaps are the slow solves), then ν."""
        nus, Hs = self._pts()
        return np.lexsort((nus, Hs))

    def solve_point(self, i: int, ctx: Context) -> Any:
        nus, Hs = self._pts()
        return _least_stable_point(
            ctx, model_of(self.model, self.params), float(nus[i]), float(Hs[i]), self.e, self.labels, i
        )

    def _reference(self) -> tuple[np.ndarray, np.ndarray]:
        if self not in _REF_MEMO:
            NU, HH = np.meshgrid(np.asarray(self.nu), np.asarray(self.H), indexing="ij")
            _REF_MEMO[self] = analytic_least_stable(model_of(self.model, self.params), NU, HH, self.e)
        return _REF_MEMO[self]

    def auto_cells(self, ctx: Context) -> tuple[int, ...] | None:
        """Per-point cells from the analytical least-stable mode number (:data:`CELLS_RULE`)."""
        _, n = self._reference()
        return tuple(cells_for_mode(int(k)) for k in n.ravel())

    def closed(self, ctx: Context) -> dict[str, np.ndarray]:  # method == analytic
        w, n = self._reference()
        return {
            "nu": np.asarray(self.nu),
            "H": np.asarray(self.H),
            "growth": w.real,
            "frequency": w.imag,
            "mode": n if self.labels else np.full(w.shape, -1),
            "ref_growth": w.real,
            "ref_frequency": w.imag,
            "ref_mode": n,
        }

    def assemble(self, results: list[Any], ctx: Context) -> dict[str, np.ndarray]:
        shape = (len(self.nu), len(self.H))
        r = np.asarray(results, dtype=float).reshape(shape + (4,))
        w, n = self._reference()
        return {
            "nu": np.asarray(self.nu),
            "H": np.asarray(self.H),
            "growth": r[..., 0],
            "frequency": r[..., 1],
            "mode": r[..., 2].astype(int),
            "flagged": r[..., 3].astype(bool),
            "ref_growth": w.real,
            "ref_frequency": w.imag,
            "ref_mode": n,
        }


def normalise_profile(f: np.ndarray) -> np.ndarray:
    """max |f| = 1 with f > 0 at the lower wall y = −1/2 (f[0] on ascending y): a
    sign fixed by the geometry, not by which of two equal extrema rounding picks
    (cos nπ(y+1/2) has |ν̂| = 1 at both walls), so serial and MPI runs agree."""
    f = np.asarray(f, dtype=float)
    scale = np.abs(f).max()
    sign = 1.0 if f[0] >= 0 else -1.0
    return sign * f / scale


@dataclass(frozen=True)
class Eigenfunctions(Request):
    """Density eigenfunctions Re ν̂(y) of mode ``modes[i]`` at gap ``H[i]`` (ν fixed)."""

    nu: float = 0.5
    H: tuple[float, ...] = ()
    modes: tuple[int, ...] = ()

    quantity = "eigenfunction"
    uses_method = True

    def points(self, ctx: Context) -> int:
        return 0 if ctx.method == "analytic" else len(self.H)

    def solve_point(self, i: int, ctx: Context) -> Any:
        from fem_band.physics.uniform import UniformState

        model = model_of(self.model, self.params)
        state = UniformState(model, self.nu, self.H[i], self.e)
        want = int(self.modes[i])
        nev = want + 3  # mode `want` is among the leading want+3 here (labels checked below)
        if ctx.method == "fem":
            res = ctx.resolution()
            spec = scene_solver(model, res["degree"], res["cells"]).spectrum(state, nev, vectors=True, label=True)
        else:
            from fem_band.spectra import chebyshev

            spec = chebyshev.spectrum(state, nev, N=ctx.resolution()["N"], vectors=True)
        picks = [m for m in spec.modes if m.n == want]
        if not picks:
            raise ConvergenceError(
                f"mode n = {want} not among the {nev} leading eigenvalues of "
                f"{self.model} at nu = {self.nu}, H = {self.H[i]}"
            )
        m = picks[0]
        y, f = m.vector["nu"]
        order = np.argsort(y)
        y, f = np.asarray(y)[order], np.real(np.asarray(f)[order])
        return (y, normalise_profile(f), m.value)

    def closed(self, ctx: Context) -> dict[str, np.ndarray]:
        from fem_band.spectra.analytic import mode_eigenvalues

        y = np.linspace(-0.5, 0.5, 401)
        model = model_of(self.model, self.params)
        prof, om = [], []
        for H, n in zip(self.H, self.modes):
            w = mode_eigenvalues(model, self.nu, H, self.e, n)
            prof.append(np.cos(n * np.pi * (y + 0.5)))
            om.append(w[0])
        return {
            "H": np.asarray(self.H),
            "modes": np.asarray(self.modes),
            "y": y,
            "nu_hat": np.asarray(prof),
            "omega": np.asarray(om),
        }

    def assemble(self, results: list[Any], ctx: Context) -> dict[str, np.ndarray]:
        y = results[0][0]
        prof = []
        for yi, f, _ in results:
            prof.append(np.interp(y, yi, f) if yi.shape != y.shape or np.any(yi != y) else f)
        return {
            "H": np.asarray(self.H),
            "modes": np.asarray(self.modes),
            "y": y,
            "nu_hat": np.asarray(prof),
            "omega": np.asarray([r[2] for r in results]),
        }


@dataclass(frozen=True)
class Criterion(Request):
    """Closed forms of docs/physics.md §4 on a ν grid: β_d, dβ_d/dν and every ν_cr."""

    nu: tuple[float, ...] = ()

    quantity = "criterion"

    def closed(self, ctx: Context) -> dict[str, np.ndarray]:
        from fem_band.physics.uniform import beta_d, critical_densities, dbeta_d

        model = model_of(self.model, self.params)
        nu = np.asarray(self.nu)
        cr = np.asarray(critical_densities(model, self.e), dtype=float)
        return {
            "nu": nu,
            "beta_d": np.asarray(beta_d(model, nu, self.e)),
            "dbeta_d": np.asarray(dbeta_d(model, nu, self.e)),
            "nu_cr": cr,
            "beta_d_at_cr": np.asarray(beta_d(model, cr, self.e)) if cr.size else cr,
        }


@dataclass(frozen=True)
class NeutralCurve(Request):
    """Closed-form stationary neutral gaps H_n(ν) (5.1) for n = 1..nmax and H* = H √(1−e²)."""

    nu: tuple[float, ...] = ()
    nmax: int = 1

    quantity = "neutral"

    def closed(self, ctx: Context) -> dict[str, np.ndarray]:
        from fem_band.physics.uniform import neutral_gap

        model = model_of(self.model, self.params)
        nu = np.asarray(self.nu)
        Hn = np.asarray([neutral_gap(model, nu, self.e, n) for n in range(1, self.nmax + 1)])
        hmin, numin = refined_min_gap(model, nu, Hn[0], self.e)
        return {
            "nu": nu,
            "H_n": Hn,
            "H_star": Hn * math.sqrt(1.0 - self.e**2),
            "H_min": np.asarray(hmin),
            "nu_at_H_min": np.asarray(numin),
        }


def refined_min_gap(model: Any, nu: np.ndarray, h1: np.ndarray, e: float) -> tuple[float, float]:
    """min over ν of the closed-form H_1(ν): the sampled minimum refined by a bounded
    scalar minimisation between its neighbours (NaN if mode 1 is never unstable)."""
    from scipy.optimize import minimize_scalar

    from fem_band.physics.uniform import neutral_gap

    if not np.isfinite(h1).any():
        return math.nan, math.nan
    i = int(np.nanargmin(h1))
    best = (float(h1[i]), float(nu[i]))
    lo, hi = nu[max(i - 1, 0)], nu[min(i + 1, nu.size - 1)]
    if hi > lo:
        r = minimize_scalar(
            lambda q: float(neutral_gap(model, q, e, 1)), bounds=(lo, hi), method="bounded", options={"xatol": 1e-12}
        )
        if np.isfinite(r.fun) and r.fun <= best[0]:
            best = (float(r.fun), float(r.x))
    return best


@dataclass(frozen=True)
class NeutralCheck(Request):
    """Eigen-solver at (ν, H_1(ν)) on the closed-form neutral curve: the least-stable
    growth rate there should vanish (a cross-check of the closed form)."""

    nu: tuple[float, ...] = ()

    quantity = "neutralcheck"
    uses_method = True

    def _H(self) -> np.ndarray:
        from fem_band.physics.uniform import neutral_gap

        return np.asarray(neutral_gap(model_of(self.model, self.params), np.asarray(self.nu), self.e, 1))

    def points(self, ctx: Context) -> int:
        return 0 if ctx.method == "analytic" else len(self.nu)

    def solve_point(self, i: int, ctx: Context) -> Any:
        H = float(self._H()[i])
        if not np.isfinite(H):
            return (math.nan, math.nan, -2)
        return _least_stable_point(ctx, model_of(self.model, self.params), float(self.nu[i]), H, self.e, True)

    def _ref(self) -> tuple[np.ndarray, np.ndarray]:
        H = self._H()
        return analytic_least_stable(
            model_of(self.model, self.params), np.asarray(self.nu), np.where(np.isfinite(H), H, 1.0), self.e
        )

    def closed(self, ctx: Context) -> dict[str, np.ndarray]:
        w, n = self._ref()
        return {
            "nu": np.asarray(self.nu),
            "H": self._H(),
            "growth": w.real,
            "frequency": w.imag,
            "mode": n,
            "ref_growth": w.real,
            "ref_frequency": w.imag,
            "ref_mode": n,
        }

    def assemble(self, results: list[Any], ctx: Context) -> dict[str, np.ndarray]:
        r = np.asarray(results, dtype=float)
        w, n = self._ref()
        return {
            "nu": np.asarray(self.nu),
            "H": self._H(),
            "growth": r[:, 0],
            "frequency": r[:, 1],
            "mode": r[:, 2].astype(int),
            "flagged": r[:, 3].astype(bool),
            "ref_growth": w.real,
            "ref_frequency": w.imag,
            "ref_mode": n,
        }


@dataclass(frozen=True)
class ModelSummary(Request):
    """Key numbers of one model for the index table (closed forms + analytic route):
    ν_cr, the smallest unstable gap H_cr (stationary closed form, and on an analytic
    (H, ν) grid including travelling modes), β_d at ν = 0.5, the instability's character."""

    quantity = "summary"

    def closed(self, ctx: Context) -> dict[str, np.ndarray]:
        from fem_band.physics.uniform import beta_d, critical_densities, neutral_gap

        model = model_of(self.model, self.params)
        lim = model.nu_limit
        cr = np.asarray(critical_densities(model, self.e), dtype=float)
        nu = np.linspace(0.005, lim * (1 - 1e-4), 800)
        hcr_s, nu_s = refined_min_gap(model, nu, np.asarray(neutral_gap(model, nu, self.e, 1)), self.e)
        g_nu = np.linspace(0.01, min(0.9, lim - 5e-3), 60)
        g_H = np.geomspace(1.0, 300.0, 60)
        NU, HH = np.meshgrid(g_nu, g_H, indexing="ij")
        w, _ = analytic_least_stable(model, NU, HH, self.e)
        unstable = w.real > 0
        trav = unstable & (np.abs(w.imag) > 1e-10 * np.abs(w))
        stat = unstable & ~trav
        hcr_grid = float(HH[unstable].min()) if unstable.any() else math.nan
        return {
            "nu_cr": cr,
            "H_cr_stationary": np.asarray(hcr_s),
            "nu_at_H_cr": np.asarray(nu_s),
            "H_cr_grid": np.asarray(hcr_grid),
            "beta_d_05": np.asarray(beta_d(model, 0.5, self.e)),
            "n_stationary": np.asarray(int(stat.sum())),
            "n_travelling": np.asarray(int(trav.sum())),
            "nu_travelling_max": np.asarray(float(NU[trav].max()) if trav.any() else math.nan),
            "grid_nu": g_nu,
            "grid_H": g_H,
        }


# ------------------------------------------------------------------- engine
def _map_points(req: Request, n: int, ctx: Context, desc: str) -> list[Any] | None:
    """Solve points 0..n-1 spread over the ranks; the ordered list on rank 0.

    Rank r takes every size-th point in the request's cost order
    (:meth:`Request.point_order`): costs vary by orders of magnitude along the
    grid (a point at H = 2 costs ~50 points at large H), so each cost class is
    dealt out evenly instead of landing on one rank.

    A point that raises InputError or ConvergenceError stops this rank's share;
    the first failure (in point order) is raised on *every* rank after the
    gather, so under MPI all ranks stop with the same one-line error instead of
    the others waiting forever."""
    comm = ctx.comm
    order = np.asarray(req.point_order(n)) if comm.size > 1 else np.arange(n)
    mine = sorted(int(i) for i in order[comm.rank :: comm.size])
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


def compute(req: Request, ctx: Context) -> dict[str, np.ndarray] | None:
    """The arrays of ``req`` (from the cache when possible); None on ranks > 0."""
    t0 = time.perf_counter()
    if ctx.method == "fem" and ctx.cells is None and req.uses_method and req.points(ctx):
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


def compute_all(requests: dict[str, Request], ctx: Context) -> dict[str, dict[str, np.ndarray]] | None:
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
    "Context",
    "Criterion",
    "Eigenfunctions",
    "LEVELS",
    "METHODS",
    "ModelSummary",
    "NeutralCheck",
    "NeutralCurve",
    "Request",
    "StabilityGrid",
    "analytic_least_stable",
    "compute",
    "compute_all",
    "deviation",
    "model_of",
]

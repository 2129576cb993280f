"""The scene engine's request types: what a scene asks to be computed.

A request is a frozen dataclass of every input of one quantity (model, e,
parameter grid, what to compute); :func:`fem_band.app.scenes.engine.compute`
turns it into arrays. Each request says

* whether its result depends on the eigen-solver and its resolution
  (``uses_method``; then :meth:`Request.inputs` records method, resolution and
  the source digest of the route in the cache key);
* how many eigen-solver points it has (:meth:`Request.points`; 0: closed form,
  :meth:`Request.closed`), how to solve one (:meth:`Request.solve_point`, run on
  whichever rank the engine deals it to) and how to assemble the gathered
  results (:meth:`Request.assemble`).

The banded-state requests (:mod:`.banded`), the k_x requests (:mod:`.kx`) and the
dynamics requests (:mod:`.dynamics`) subclass :class:`Request` the same way.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, ClassVar

import numpy as np

from fem_band import __version__
from fem_band.app.scenes.cache import ENGINE_VERSION
from fem_band.app.scenes.engine import (
    ACCURACY_TARGET,
    RESOLVE_POLICY,
    SCENE_TARGET,
    Context,
    analytic_least_stable,
    least_stable_point,
    model_of,
    route_digest,
    scene_grid_solver,
    scene_solver,
)
from fem_band.core.cache import Memo
from fem_band.core.errors import ConvergenceError
from fem_band.spectra.fem.resolution import SCENE_DEGREE, cells_for_point

#: analytic reference arrays per request (bounded: fem_band.core.cache)
_REF_MEMO: Memo[Any, tuple[np.ndarray, np.ndarray]] = Memo("scene-references")


@dataclass(frozen=True)
class Request:
    """Base of every request: a model and e; subclasses add grids."""

    model: str
    e: float = 0.9
    params: tuple[tuple[str, Any], ...] = ()

    quantity = "base"
    uses_method = False  # does the result depend on ctx.method / resolution?
    fixed_method: ClassVar[str | None] = None  # a solver the request always uses, whatever ctx.method
    #: are flagged points re-solved (engine.least_stable_point)? Its policy is then in the key
    resolves_flagged: ClassVar[bool] = False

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
            if self.resolves_flagged:
                d["resolve"] = RESOLVE_POLICY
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


@dataclass(frozen=True)
class StabilityGrid(Request):
    """Least-stable growth rate and frequency on the tensor grid nu × H
    (arrays of shape (len(nu), len(H))); mode numbers only if ``labels``."""

    nu: tuple[float, ...] = ()
    H: tuple[float, ...] = ()
    labels: bool = False

    quantity = "stability"
    uses_method = True
    resolves_flagged = True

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
        return least_stable_point(
            ctx, model_of(self.model, self.params), float(nus[i]), float(Hs[i]), self.e, self.labels, i
        )

    def _reference(self) -> tuple[np.ndarray, np.ndarray]:
        def make() -> tuple[np.ndarray, np.ndarray]:
            NU, HH = np.meshgrid(np.asarray(self.nu), np.asarray(self.H), indexing="ij")
            return analytic_least_stable(model_of(self.model, self.params), NU, HH, self.e)

        return _REF_MEMO.get_or_make(self, make)

    def auto_cells(self, ctx: Context) -> tuple[int, ...] | None:
        """Per-point cells from the analytical least-stable mode number and eigenvalue
        (:data:`CELLS_RULE`: the wavelength and the accuracy the target asks of |ω|),
        when the user gave a degree but no cells (the default is the tail rule,
        :attr:`Context.tail_rule`: its cells are chosen per point by the solve)."""
        w, n = self._reference()
        degree = int(ctx.degree or SCENE_DEGREE)
        return tuple(cells_for_point(int(k), complex(z), ACCURACY_TARGET, degree) for k, z in zip(n.ravel(), w.ravel()))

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
        r = np.asarray(results, dtype=float).reshape(shape + (8,))
        w, n = self._reference()
        return {
            "nu": np.asarray(self.nu),
            "H": np.asarray(self.H),
            "growth": r[..., 0],
            "frequency": r[..., 1],
            "mode": r[..., 2].astype(int),
            "flagged": r[..., 3].astype(bool),
            "first_flagged": r[..., 4].astype(bool),
            "resolve_route": r[..., 5].astype(int),
            "resolve_resolution": r[..., 6].astype(int),
            "resolve_agreement": r[..., 7],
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


def resample_profile(y: np.ndarray, f: np.ndarray, cells: int, x: np.ndarray) -> np.ndarray:
    """The continuous piecewise polynomial whose nodes are (``y``, ``f``), sorted, on
    ``cells`` cells of equally many nodes (a Lagrange field; one cell: a global
    polynomial, e.g. on Chebyshev nodes), evaluated at ``x``: each cell's polynomial
    through its own nodes (barycentric form), so the field is kept, not its chords."""
    from scipy.interpolate import BarycentricInterpolator

    y, f, x = np.asarray(y, float), np.asarray(f, float), np.asarray(x, float)
    q = (y.size - 1) // int(cells)
    if q < 1 or q * int(cells) != y.size - 1:
        raise ValueError(f"{y.size} nodes are not {cells} cells of a continuous field")
    k = np.clip(np.searchsorted(y[::q], x, side="right") - 1, 0, int(cells) - 1)
    out = np.empty(x.size)
    for c in np.unique(k):
        at = k == c
        out[at] = BarycentricInterpolator(y[c * q : c * q + q + 1], f[c * q : c * q + q + 1])(x[at])
    return out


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
        if ctx.tail_rule:
            spec = scene_grid_solver(model).spectrum(state, nev, vectors=True, label=True)
        elif ctx.method == "fem":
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
        # the pieces of the field's polynomial: the FEM's cells, one for Chebyshev
        return (y, normalise_profile(f), m.value, int(spec.info.get("cells", 1)))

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
        """The profiles on one y grid: the nodes of the gap with the most (the tail rule
        gives each gap its own mesh), the others evaluated there exactly
        (:func:`resample_profile`, not interpolated linearly between their nodes)."""
        y = max((r[0] for r in results), key=len)
        prof = []
        for yi, f, _, cells in results:
            same = yi.shape == y.shape and not np.any(yi != y)
            prof.append(f if same else resample_profile(yi, f, cells, y))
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
    resolves_flagged = True

    def _H(self) -> np.ndarray:
        from fem_band.physics.uniform import neutral_gap

        return np.asarray(neutral_gap(model_of(self.model, self.params), np.asarray(self.nu), self.e, 1))

    def points(self, ctx: Context) -> int:
        return 0 if ctx.method == "analytic" else len(self.nu)

    def solve_point(self, i: int, ctx: Context) -> Any:
        H = float(self._H()[i])
        if not np.isfinite(H):
            return (math.nan, math.nan, -2, 1, 1, 0, 0, math.nan)  # no neutral gap: no point to solve
        return least_stable_point(ctx, model_of(self.model, self.params), float(self.nu[i]), H, self.e, True)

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
            "first_flagged": r[:, 4].astype(bool),
            "resolve_route": r[:, 5].astype(int),
            "resolve_resolution": r[:, 6].astype(int),
            "resolve_agreement": r[:, 7],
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


__all__ = [
    "Criterion",
    "Eigenfunctions",
    "ModelSummary",
    "NeutralCheck",
    "NeutralCurve",
    "Request",
    "StabilityGrid",
    "normalise_profile",
    "refined_min_gap",
    "resample_profile",
]

"""Streamwise-varying perturbations (k_x ≠ 0) of uniform and banded states: k_x scans.

A banded steady state (ν0(y), u0(y), T0(y), v0 = 0, from
:func:`fem_band.banded.api.banded_state`) is set as the base of the FEM k_x
solver (:mod:`fem_band.spectra.fem.kx`) on the state's own mesh and degree, so
the base is an exact steady state of that discretisation's y-only problem
(the same Function the y-only stability uses). A scan solves k_x ≥ 0 only
(ω(−k) = conj ω(k), tested in tests/banded/test_kx_banded.py) on
a grid that resolves k → 0: logarithmic from 1e-4 up to the linear range, then
linear to KMAX; k is in units of the inverse gap.

k = 0 and k → 0⁺ differ: at k = 0 the neutral mass mode is bordered out (and,
for a banded state, the y-only problem has the neutral translation-like modes
of the family it belongs to), while at k > 0 these become long-wave modes
whose growth rate tends to 0 (O(k²) measured for uniform A). The scan reports
both: ``kx0`` (the y-only leader) and ``kx0_plus`` (the leader at the smallest k).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from fem_band.banded.api import banded_state, problem
from fem_band.core.cache import Memo
from fem_band.core.errors import ConvergenceError, InputError, check_range
from fem_band.physics.models import Model, get_model
from fem_band.spectra.fem.kx import KxSolver
from fem_band.spectra.fem.resolution import check_size, resolvable_kx
from fem_band.spectra.result import verdict

#: smallest k of every scan (the k → 0⁺ limit)
KX_MIN = 1e-4


def kx_grid(kmax: float, linear: int = 16, per_decade: int = 2) -> np.ndarray:
    """0, then 1e-4 … min(0.1, kmax/linear) logarithmically (``per_decade``), then
    ``linear`` points up to ``kmax`` (> 0)."""
    kmax = check_range("kx_max", kmax, 0.0, 1e6, hi_open=False, where="(in units of 1/gap)")
    top = min(0.1, kmax / linear)
    lin = np.linspace(0.0, kmax, linear + 1)[1:]
    if top <= KX_MIN:  # kmax itself below the long-wave end: the linear points only
        return np.concatenate([[0.0], lin])
    logs = np.logspace(np.log10(KX_MIN), np.log10(top), max(2, int(round(per_decade * np.log10(top / KX_MIN))) + 1))
    return np.unique(np.concatenate([[0.0], logs[logs < lin[0]], lin]))


@dataclass(frozen=True)
class KxScan:
    """Leading ω over k_x of one base state, and its maximum over k."""

    kx: np.ndarray
    omega: np.ndarray  #: leading eigenvalue at each kx
    kx0: complex  #: at k = 0 (y-only, mass mode bordered out)
    kx0_plus: complex  #: at the smallest k > 0
    kx_best: float  #: most dangerous k (the grid's, refined between its neighbours)
    omega_best: complex  #: the leading ω there
    refined: bool = False  #: whether kx_best was refined off the grid
    rate_error: float = 0.0  #: the error bound of the growth rate at kx_best (its solve's)

    @property
    def most_dangerous(self) -> float:
        return float(self.kx_best)

    @property
    def growth_max(self) -> float:
        return float(self.omega_best.real)

    @property
    def verdict_2d(self) -> str:
        """:func:`fem_band.spectra.result.verdict` of the largest growth over the scan."""
        return verdict(self.growth_max, self.rate_error)

    @property
    def stable_2d(self) -> bool:
        """Re ω < 0 beyond its error at k = 0 and at every scanned k > 0 (a grid verdict:
        a growing band narrower than the grid's spacing would be missed; the long-wave
        end is resolved by the logarithmic part down to 1e-4)."""
        return self.verdict_2d == "stable"

    def as_dict(self) -> dict[str, Any]:
        return {
            "kx_scan": [
                {"kx": float(k), "real": float(w.real), "imag": float(w.imag)} for k, w in zip(self.kx, self.omega)
            ],
            "kx_most_dangerous": self.most_dangerous,
            "growth_max": self.growth_max,
            "omega_most_dangerous": {"real": float(self.omega_best.real), "imag": float(self.omega_best.imag)},
            "kx_most_dangerous_refined": self.refined,
            "stable_2d": self.stable_2d,
            "verdict_2d": self.verdict_2d,
            "rate_error_2d": float(self.rate_error),
            "kx0": {"real": float(self.kx0.real), "imag": float(self.kx0.imag)},
            "kx0_plus": {
                "kx": float(self.kx[self.kx > 0][0]),
                "real": float(self.kx0_plus.real),
                "imag": float(self.kx0_plus.imag),
            },
        }


def check_scan_range(solver: KxSolver, kmax: float, name: str = "kx_max") -> float:
    """The largest k of a scan on the solver's fixed mesh: at most what the mesh
    resolves (:func:`~fem_band.spectra.fem.resolution.resolvable_kx`), the mesh
    within the size guard; else InputError naming ``name`` and the range."""
    check_size(solver.cells, solver.degree, f"the base state's mesh ({solver.cells} cells at degree {solver.degree})")
    top = resolvable_kx(solver.cells, solver.degree)
    return check_range(
        name,
        kmax,
        0.0,
        top,
        hi_open=False,
        where=f"(in units of 1/gap; the state's mesh of {solver.cells} cells at degree {solver.degree} "
        f"resolves k_x up to cells x degree)",
    )


def _leader(solver: KxSolver, k: float, nev: int, hint: complex | None) -> tuple[complex, float]:
    sp = solver.solve(k, nev, hint=hint)
    if not sp.modes:
        raise ConvergenceError(f"fem-kx: no resolved eigenvalue at kx = {k:g} on the state's mesh")
    return sp.modes[0].value, sp.rate_error


def scan(solver: KxSolver, kx: np.ndarray, nev: int = 4, *, refine: bool = True, name: str = "kx_max") -> KxScan:
    """Leading ω at each k of ``kx`` (ascending, starting at 0) for the solver's base
    state; the largest k within :func:`check_scan_range` (``name`` names it).
    ``refine``: when the grid's largest growth is at an interior k > 0, the
    maximum is refined between its two neighbours (bounded Brent in log k, 1 % in k)."""
    from scipy.optimize import minimize_scalar

    kx = np.asarray(kx, dtype=float)
    if kx.size < 2 or kx[0] != 0.0 or np.any(np.diff(kx) <= 0):
        raise InputError("kx grid: must start at 0 and increase")
    check_scan_range(solver, float(kx[-1]), name)
    om = np.full(kx.size, np.nan + 0j)
    err = np.zeros(kx.size)
    hint = None
    for i, k in enumerate(kx):  # continuation in k: each leader is the next shift's hint
        om[i], err[i] = _leader(solver, float(k), nev, hint)
        hint = om[i] if k > 0 else None  # k = 0 → 0⁺: the mass mode appears near 0
    i = int(np.argmax(om.real))
    k_best, w_best, refined, e_best = float(kx[i]), complex(om[i]), False, float(err[i])
    if refine and 1 < i < kx.size - 1:

        def minus_growth(t: float) -> float:
            return -float(solver.solve(float(np.exp(t)), nev, hint=om[i]).modes[0].value.real)

        res = minimize_scalar(
            minus_growth, bounds=(np.log(kx[i - 1]), np.log(kx[i + 1])), method="bounded", options={"xatol": 1e-2}
        )
        if -res.fun > w_best.real:
            k_best = float(np.exp(res.x))
            w_best, e_best = _leader(solver, k_best, nev, om[i])
            refined = True
    return KxScan(kx, om, complex(om[0]), complex(om[1]), k_best, complex(w_best), refined, e_best)


def banded_kx_solver(
    model: Model | str, nu: float, H: float, e: float = 0.9, *, mode: int = 1, sign: int = 1, **kw: Any
) -> tuple[KxSolver, Any]:
    """The k_x solver about the banded state of ``mode`` at (ν̄, H) on the state's own
    mesh and degree, and the state."""
    m = get_model(model)  # resolved once, passed inward
    st, _ = banded_state(m, nu, H, e, mode=mode, sign=sign, stability=False, **kw)
    return solver_about(st, m, e, **{k: v for k, v in kw.items() if k in ("mesh", "degree", "adapt")}), st


#: k_x solvers about banded states, one per (mesh object, degree) (bounded, fem_band.core.cache;
#: adaptive runs visit many meshes). A kept solver holds its mesh, so the mesh's id stays its own.
_KX_SOLVERS: Memo[tuple[int, int], KxSolver] = Memo("banded-kx-solvers")


def solver_about(st: Any, model: Model, e: float, **kw: Any) -> KxSolver:
    """A k_x solver whose base is the banded state ``st`` (on its disc's mesh and
    degree; one solver per mesh object is kept, so a branch compiles once)."""
    pb = problem(model, e, kw.get("mesh"), kw.get("degree"), bool(kw.get("adapt", False)))
    disc = st.disc or pb.base
    S = _KX_SOLVERS.get_or_make(
        (id(disc.mesh), int(disc.degree)),
        lambda: KxSolver(pb.model, degree=disc.degree, mesh=disc.mesh),
        valid=lambda s: s.mesh is disc.mesh and s.model == pb.model,
    )
    S.set_base(pb.base_function(st.z, st.H, disc), st.H, e)
    return S


def bvp_base(st: Any, model: Model, e: float) -> Any:
    """The banded state ``st`` re-solved by the independent reduced BVP
    (:func:`fem_band.banded.bvp.solve_banded`, started from the FEM profile) as a
    :class:`fem_band.spectra.chebyshev_kx.Base` for the Chebyshev route: ν, u from its
    solution, T = P/f1(ν), and the exact gradients u_y = S/μ, T_y = q/κ."""
    from fem_band.banded.bvp import ReducedODE, solve_banded
    from fem_band.physics.models import coefficients_and_derivatives
    from fem_band.spectra.chebyshev_kx import Base

    prof = st.disc.evaluator.profile(st.z, H=st.H)
    guess = {"y": prof["y"], "nu": prof["nu"], "nu_y": prof["nu_y"], "u": prof["u"], "P": st.P, "S": st.tau}
    b = solve_banded(model, st.nu_bar, st.H, e, guess)
    ode = ReducedODE(model, st.nu_bar, st.H, e)
    H = float(st.H)

    def profile(y: np.ndarray) -> dict[str, np.ndarray]:
        s, qh, u, _ = b.sol(np.asarray(y, dtype=float))
        nu = ode.nu_of(s)
        f, _df = coefficients_and_derivatives(ode.model, nu, e)
        T = b.P / f[0]
        mu, kappa = f[1] * np.sqrt(T) / H, f[3] * np.sqrt(T) / H
        return {"nu": nu, "T": T, "u": u, "u_y": b.S / mu, "T_y": qh * ode.D0 / kappa}

    T_mean = float(np.mean(profile(np.linspace(-0.5, 0.5, 201))["T"]))
    return Base(ode.model, H, float(e), profile, T_mean)


__all__ = ["KX_MIN", "KxScan", "banded_kx_solver", "bvp_base", "kx_grid", "scan", "solver_about"]

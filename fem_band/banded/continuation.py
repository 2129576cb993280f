"""Branch switching, pseudo-arclength continuation and stability of banded states.

* **Bifurcation point** of mode n: closed form H_n = uniform.neutral_gap, refined
  by the FEM eigen-solver (secant on H until the stationary eigenvalue of mode n
  vanishes), whose eigenvector's density part ν' at H_n, mapped to the solver's
  variable (s' = ν'/(ν(1 − ν/ν_lim))) and completed by the perturbations of
  ln P, ln S (least squares of the steady Jacobian), is the branch direction.
  ``sign`` = ±1 picks the member of the symmetric pair (for n = 1: the dense
  band at one wall or the other).
* **Pseudo-arclength continuation** in λ = H (at fixed ν̄) or λ = ν̄ (at fixed H):
  predictor along the tangent, SNES corrector with the arclength condition,
  step size adapted to the Newton iteration count, folds detected as sign
  changes of dλ/ds, and an exact stop at a requested λ (natural-parameter
  corrector at λ = target from the interpolated predictor, or from the state
  interpolated between the last two when the corrector crossed the target).
* **Stability** of every state with the FEM eigen-solver about the banded base
  state (StabilitySolver.set_base; ν, u, T built from s, P, S by
  :meth:`Evaluator.on_space`), leading eigenvalue and verdict.
"""

from __future__ import annotations

import gc
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fem_band.banded.adapt import (
    DEFAULT_MAX_CELLS,
    DEFAULT_THETA,
    DEFAULT_TOL,
    Resolution,
    bisect_all,
    cell_indicator,
    mark,
    refine_nodes,
    transfer,
)
from fem_band.banded.meshes import DEFAULT_MESH, mesh_from_nodes, mesh_nodes
from fem_band.banded.steady import DEFAULT_DEGREE, Arclength, SteadySolver
from fem_band.core.errors import ConvergenceError, InputError
from fem_band.physics.models import Model, get_model
from fem_band.physics.transport import reduced_steady, reduced_temperature_slope
from fem_band.physics.uniform import UniformState, beta_d, neutral_gap
from fem_band.spectra.fem.eigen import StabilitySolver
from fem_band.spectra.result import Spectrum, orientation


@dataclass
class BandedState:
    """One converged steady state with its diagnostics (all plain numbers/arrays)."""

    z: np.ndarray  #: solver vector (dofs of s, π = ln P, σ = ln S)
    H: float
    nu_bar: float
    e: float
    beta_d: float  #: S/P (both constant across the gap)
    beta_d_uniform: float
    amplitude: float  #: 2∫(ν − ν̄) cos(nπ(y + 1/2)) dy (signed)
    nu_min: float
    nu_max: float
    T_min: float
    T_max: float
    P: float
    tau: float  #: shear stress S = μ u_y (exactly constant)
    mass_error: float  #: ∫ν dy − ν̄
    p_variation: float  #: max |p − P|/P over nodes and Gauss points
    stress_variation: float  #: max |μ u_y − τ|/τ over nodes and Gauss points
    wall_u_error: float  #: max |u(±1/2) ∓ 1/2| of the reconstructed u
    energy_balance_error: float  #: max |q − ∫(D − μu_y²)| / ∫D (integrated energy balance)
    newton_iterations: int
    residual_norm: float
    leading_eigenvalue: complex | None = None
    stable: bool | None = None
    spectrum: Spectrum | None = field(default=None, repr=False)
    resolution: Resolution | None = None  #: the resolution verdict (None: not checked)
    disc: Any = field(default=None, repr=False)  #: the Discretisation (mesh) z lives on

    @property
    def cells(self) -> int:
        return int(self.disc.cells) if self.disc is not None else 0

    @property
    def resolved(self) -> bool | None:
        """True/False by the verdict of :mod:`.adapt`; None when it was not checked."""
        return None if self.resolution is None else self.resolution.resolved

    def resolution_summary(self) -> dict[str, Any]:
        if self.resolution is None:
            return {"resolved": None, "beta_d_change": None, "cells": self.cells, "resolution_note": "not checked"}
        return self.resolution.summary()

    def summary(self) -> dict[str, Any]:
        """JSON-ready key numbers."""
        ev = self.leading_eigenvalue
        return {
            "H": self.H,
            "nu_bar": self.nu_bar,
            "e": self.e,
            "beta_d": self.beta_d,
            "beta_d_uniform": self.beta_d_uniform,
            "amplitude": self.amplitude,
            "nu_min": self.nu_min,
            "nu_max": self.nu_max,
            "T_min": self.T_min,
            "T_max": self.T_max,
            "P": self.P,
            "tau": self.tau,
            "mass_error": self.mass_error,
            "p_variation": self.p_variation,
            "stress_variation": self.stress_variation,
            "wall_u_error": self.wall_u_error,
            "energy_balance_error": self.energy_balance_error,
            "newton_iterations": self.newton_iterations,
            "leading_eigenvalue": None if ev is None else {"real": ev.real, "imag": ev.imag},
            "stable": self.stable,
            **self.resolution_summary(),
        }


@dataclass
class Bifurcation:
    """The bifurcation point of mode n and the branch direction there."""

    n: int
    H_closed_form: float
    H: float  #: refined by the FEM eigen-solver
    eigenvalue: complex  #: of mode n at H (≈ 0)
    direction: np.ndarray  #: (s', π', σ', H' = 0), unit W-norm


@dataclass
class Branch:
    """A continuation run: states in order, folds, and bookkeeping."""

    parameter: str  #: "H" or "nu"
    states: list[BandedState]
    folds: list[float]
    steps: int
    newton_iterations: list[int]
    wall_time: float
    bifurcation: Bifurcation | None = None
    stopped: str = ""
    #: the continuation parameter's value at the last accepted point (recorded or not)
    last: float | None = None

    @property
    def unresolved(self) -> int:
        """How many states failed the resolution verdict."""
        return sum(1 for s in self.states if s.resolved is False)


class Discretisation:
    """One mesh of the gap (ascending ``nodes``) with its steady solver, evaluators and,
    made when first needed, its eigen-solver."""

    def __init__(self, model: Model, nodes: np.ndarray, e: float, degree: int, mesh: Any = None):
        self.nodes = np.asarray(nodes, dtype=float)
        self.model, self.degree = model, int(degree)
        self.mesh = mesh if mesh is not None else mesh_from_nodes(self.nodes)
        self.steady = SteadySolver(model, self.mesh, e=e, degree=self.degree)
        self.evaluator = Evaluator(self.steady)
        self.gauss = _gauss_evaluator(self.steady)
        self._eig: StabilitySolver | None = None

    @property
    def cells(self) -> int:
        return int(self.nodes.size - 1)

    @property
    def eig(self) -> StabilitySolver:
        if self._eig is None:
            self._eig = StabilitySolver(self.model, degree=self.degree, mesh=self.mesh)
        return self._eig

    def release(self) -> None:
        """Drop the eigen-solver (remade when next needed). Every dolfinx mesh, space and
        solver holds duplicated MPI communicators, of which MPICH has only 2048 per
        process: adaptive runs must not keep one eigen-solver per visited mesh. Its
        PETSc/SLEPc objects are destroyed here, not left to the garbage collector."""
        if self._eig is not None:
            self._eig.release()
        self._eig = None


#: discretisations kept per problem besides the base and the current one (see release)
DISC_CACHE = 6


class BandedProblem:
    """Banded steady states of one model, e, base mesh and degree (forms compile once per mesh).

    Every state made by :meth:`state` carries a resolution verdict (:mod:`.adapt`: the β_d
    change under one uniform refinement against ``tol``) unless ``verify=False``. With
    ``adapt=True`` a state that fails is refined (cells of large local indicator
    bisected) and re-solved until it passes or the mesh would exceed ``max_cells``; a
    continuation then goes on on the refined mesh. ``self.disc`` is the current
    discretisation (``self.steady``, ``self.evaluator``, ``self.eig`` are its); branches
    start on the base mesh ``self.base``; a state's own mesh is ``state.disc``."""

    def __init__(
        self,
        model: Model | str,
        *,
        e: float = 0.9,
        mesh: str | Any = None,
        degree: int = DEFAULT_DEGREE,
        stability: bool = True,
        adapt: bool = False,
        tol: float = DEFAULT_TOL,
        max_cells: int = DEFAULT_MAX_CELLS,
        theta: float = DEFAULT_THETA,
        verify: bool = True,
    ):
        self.model = get_model(model)
        self.e = float(e)
        UniformState(self.model, 0.5 * self.model.nu_limit, 1.0, self.e)  # validates e
        self.degree = int(degree)
        if isinstance(mesh, (str, type(None))):
            self.mesh_name = mesh or DEFAULT_MESH
            nodes, msh = mesh_nodes(self.mesh_name), None
        else:
            self.mesh_name, msh = "custom", mesh
            nodes = np.sort(np.asarray(mesh.geometry.x[:, 0], dtype=float))
        if not (tol > 0 and math.isfinite(tol)):
            raise InputError(f"tol = {tol} is outside the allowed range (0, inf)")
        if int(max_cells) < 1:
            raise InputError(f"max_cells = {max_cells} is outside the allowed range max_cells >= 1")
        if not 0.0 < theta <= 1.0:
            raise InputError(f"theta = {theta} is outside the allowed range (0, 1]")
        self.adapt, self.tol, self.max_cells, self.theta = bool(adapt), float(tol), int(max_cells), float(theta)
        self.verify = bool(verify)
        self.base = Discretisation(self.model, nodes, self.e, self.degree, msh)
        self.disc = self.base
        self._discs: dict[bytes, Discretisation] = {nodes.tobytes(): self.base}
        self.want_stability = stability

    # ---------------------------------------------------------------- pieces
    @property
    def steady(self) -> SteadySolver:
        return self.disc.steady

    @property
    def evaluator(self) -> Evaluator:
        return self.disc.evaluator

    @property
    def mesh(self) -> Any:
        return self.disc.mesh

    @property
    def eig(self) -> StabilitySolver:
        return self.disc.eig

    @property
    def _gauss(self) -> Callable[..., dict[str, np.ndarray]]:
        return self.disc.gauss

    def discretisation(self, nodes: np.ndarray) -> Discretisation:
        """The (cached) discretisation of the mesh with these nodes."""
        nodes = np.asarray(nodes, dtype=float)
        key = nodes.tobytes()
        d = self._discs.pop(key, None)
        if d is None:
            old = [k for k, v in self._discs.items() if v is not self.base and v is not self.disc]
            if len(old) >= DISC_CACHE:  # least recently used first (dict order)
                for k in old[: len(old) - DISC_CACHE + 1]:
                    gone = self._discs.pop(k)
                    gone.release()
                gc.collect()  # free their MPI communicators now (see Discretisation.release)
            d = Discretisation(self.model, nodes, self.e, self.degree)
        self._discs[key] = d
        return d

    # ------------------------------------------------------------- resolution
    def resolution(
        self, z: np.ndarray, disc: Discretisation, H: float, nu_bar: float
    ) -> tuple[Resolution, np.ndarray | None, np.ndarray | None, Discretisation]:
        """The verdict of state z on ``disc`` (β_d change under one uniform refinement), the
        local indicator η_K, and the solution on the refined mesh (None if Newton failed)."""
        S = disc.steady
        fine = self.discretisation(bisect_all(disc.nodes))
        Sf = fine.steady
        Sf.set_parameters(H=H, nu_bar=nu_bar)
        zf0 = transfer(disc.evaluator, z[: S.N + S.NGLOBAL], Sf)
        try:
            zf, _ = Sf.solve(zf0)
        except ConvergenceError as exc:
            return (
                Resolution(
                    False,
                    None,
                    self.tol,
                    disc.cells,
                    reason=f"Newton failed on the uniformly refined mesh ({fine.cells} cells): {exc}",
                ),
                None,
                None,
                fine,
            )
        b = float(np.exp(z[S.N + 1] - z[S.N]))
        bf = float(np.exp(zf[Sf.N + 1] - zf[Sf.N]))
        change = abs(bf - b) / b
        eta = cell_indicator(disc.evaluator, fine.evaluator, Sf.nu_of(zf[: Sf.N]) - Sf.nu_of(zf0[: Sf.N]))
        ok = change <= self.tol
        why = (
            ""
            if ok
            else (
                f"beta_d changes by {change:.2e} relative (> tol {self.tol:g}) under "
                f"uniform refinement of the {disc.cells}-cell mesh"
            )
        )
        return Resolution(ok, change, self.tol, disc.cells, reason=why), eta, zf, fine

    def resolve(
        self, z: np.ndarray, H: float, nu_bar: float, disc: Discretisation | None = None
    ) -> tuple[np.ndarray, Discretisation, Resolution]:
        """The verdict of state z (on ``disc``, default the current one) and, with
        ``adapt``, adaptive refinement until it passes (see :mod:`.adapt`). Returns the
        (possibly re-solved) state, its discretisation and its verdict."""
        disc = disc or self.disc
        res, eta, zf, fine = self.resolution(z, disc, H, nu_bar)
        passes = 0
        while self.adapt and not res.resolved:
            if eta is None:
                res.reason += "; adaptive refinement cannot mark cells without the refined solution"
                break
            new_nodes = refine_nodes(disc.nodes, mark(eta, self.theta))
            if new_nodes.size - 1 > self.max_cells:
                res.reason += (
                    f"; adaptive refinement stopped: the next mesh would have "
                    f"{new_nodes.size - 1} cells > max_cells = {self.max_cells}"
                )
                break
            new = self.discretisation(new_nodes)
            new.steady.set_parameters(H=H, nu_bar=nu_bar)
            assert zf is not None  # eta is only computed from a refined solution
            try:
                znew, _ = new.steady.solve(transfer(fine.evaluator, zf, new.steady))
            except ConvergenceError as exc:
                res.reason += f"; Newton failed on the adapted mesh ({new.cells} cells): {exc}"
                break
            passes += 1
            z, disc = znew, new
            res, eta, zf, fine = self.resolution(z, disc, H, nu_bar)
        res.refinements = passes
        return z, disc, res

    def check(self, nu_bar: float, n: int) -> float:
        """Validate (ν̄, n); return the closed-form H_n, or InputError if mode n never bifurcates."""
        st = UniformState(self.model, nu_bar, 1.0, self.e)
        if int(n) < 1:
            raise InputError(f"mode = {n} is outside the allowed range mode >= 1")
        hn = float(neutral_gap(self.model, st.nu, self.e, int(n)))
        if not math.isfinite(hn):
            raise InputError(
                f"nu = {nu_bar} gives no banded branch for model {self.model.name}: "
                f"d beta_d/d nu <= 0 there, mode {n} is stable at every H"
            )
        return hn

    def bifurcation(self, nu_bar: float, n: int = 1) -> Bifurcation:
        """Bifurcation point of mode n, refined by the FEM eigen-solver, and its direction."""
        hn = self.check(nu_bar, n)
        self.disc = self.base
        H, w = hn, self._mode_eigenvalue(nu_bar, hn, n)[0]
        H1 = hn * (1.0 + 1e-4)
        for _ in range(8):  # secant on ω_n(H) = 0
            if abs(w.real) < 1e-13:
                break
            w1 = self._mode_eigenvalue(nu_bar, H1, n)[0]
            if w1.real == w.real:
                break
            H, H1, w = H1, H1 - w1.real * (H1 - H) / (w1.real - w.real), w1
        w, mode = self._mode_eigenvalue(nu_bar, H, n)
        return Bifurcation(int(n), hn, float(H), w, self._direction(mode.vector, nu_bar, H, n))

    def _mode_eigenvalue(self, nu_bar: float, H: float, n: int) -> tuple[complex, Any]:
        spec = self.eig.spectrum(UniformState(self.model, nu_bar, H, self.e), max(3, n + 2), vectors=True)
        cands = [m for m in spec.modes if m.n == n and m.kind == "stationary"]
        if not cands:
            raise ConvergenceError(f"the FEM eigen-solver found no stationary mode {n} at H = {H:g}")
        m = min(cands, key=lambda m: abs(m.value))
        return m.value, m

    def _direction(self, vec: dict[str, Any], nu_bar: float, H: float, n: int) -> np.ndarray:
        """Branch direction in the solver's variables from the FEM eigenvector at H_n.

        s' = ν'/(ν̄(1 − ν̄/ν_lim)), with the eigenvector's ν' ∈ P_{p−1} evaluated at the
        nodes of s ∈ P_p (exact: P_{p−1} ⊂ P_p); π', σ' (the perturbations of ln P, ln S)
        by least squares of the steady Jacobian at the uniform state,
        min ‖J_s s' + J_π π' + J_σ σ'‖ with rows scaled to unit max-norm. Oriented
        so that ν' has a non-negative cos(nπ(y + 1/2)) coefficient (``--sign +1``:
        positive amplitude on every platform; :func:`fem_band.spectra.result.orientation`)."""
        S, E = self.steady, self.eig
        y, vals = vec["nu"]
        vals = orientation(y, vals, n) * np.asarray(vals)
        dofs, xc = E.layout.dofs[0], E.layout.coords[0]
        if y.size != xc.size or not np.allclose(np.sort(xc), y, atol=1e-12):
            raise ConvergenceError("eigenvector and steady meshes do not match")
        parent = np.zeros(E.V.dofmap.index_map.size_local * E.V.dofmap.index_map_bs)
        parent[dofs[E.layout.by_y[0]]] = np.real(vals)
        src = _cell_dofs(E.V.sub(0))
        tab = _basix_element(E.V.sub(0)).tabulate(0, _basix_element(S.W).points)[0, :, :, 0]
        dst = _cell_dofs(S.W)
        d = np.zeros(S.N + S.NGLOBAL + 1)
        d[dst.ravel()] = (parent[src] @ tab.T).ravel()
        d[: S.N] /= nu_bar * (1.0 - nu_bar / S.nu_lim)
        S.set_parameters(H=H, nu_bar=nu_bar)
        z0 = S.uniform(nu_bar, H)
        J = S.jacobian(z0).toarray()
        J /= np.abs(J).max(axis=1, keepdims=True)
        rhs = -J[:, : S.N] @ d[: S.N]
        d[S.N : S.N + 2] = np.linalg.lstsq(J[:, S.N : S.N + 2], rhs, rcond=None)[0]
        d /= S.norm(d)
        return d

    # ------------------------------------------------------------ diagnostics
    def state(
        self,
        z: np.ndarray,
        H: float,
        nu_bar: float,
        n: int,
        its: int = 0,
        res: float = 0.0,
        stability: bool | None = None,
        resolution: Resolution | None = None,
        disc: Discretisation | None = None,
    ) -> BandedState:
        """Diagnostics, resolution verdict (``resolution``, or computed here when
        ``self.verify``) and, if asked, stability of a converged solver vector z on
        ``disc`` (default: the current discretisation)."""
        disc = disc or self.disc
        S, ev = disc.steady, disc.evaluator
        z = z[: S.N + S.NGLOBAL]
        g = disc.gauss(z, H)
        nodes = ev.at(z, _basix_element(S.W).points[:, 0], H)
        P, tau = float(np.exp(z[S.N])), float(np.exp(z[S.N + 1]))
        mass = float(np.sum(g["w"] * g["nu"]))
        amp = float(2.0 * np.sum(g["w"] * (g["nu"] - nu_bar) * np.cos(n * np.pi * (g["y"] + 0.5))))
        u_lo, u_hi = ev.wall_velocity(z, H)
        p = np.concatenate([g["p"], nodes["p"]])
        stress = np.concatenate([g["stress"], nodes["stress"]])
        escale = float(np.sum(g["w"] * g["D"]))
        ebal = np.concatenate([g["energy_balance"], nodes["energy_balance"]])
        st = BandedState(
            z=z.copy(),
            H=float(H),
            nu_bar=float(nu_bar),
            e=self.e,
            beta_d=tau / P,
            beta_d_uniform=float(beta_d(self.model, nu_bar, self.e)),
            amplitude=amp,
            nu_min=float(min(g["nu"].min(), nodes["nu"].min())),
            nu_max=float(max(g["nu"].max(), nodes["nu"].max())),
            T_min=float(min(g["T"].min(), nodes["T"].min())),
            T_max=float(max(g["T"].max(), nodes["T"].max())),
            P=P,
            tau=tau,
            mass_error=mass - nu_bar,
            p_variation=float(np.max(np.abs(p - P)) / P),
            stress_variation=float(np.max(np.abs(stress - tau)) / tau),
            wall_u_error=float(max(abs(u_lo + 0.5), abs(u_hi - 0.5))),
            energy_balance_error=float(np.max(np.abs(ebal)) / escale),
            newton_iterations=int(its),
            residual_norm=float(res),
            disc=disc,
        )
        if resolution is None and self.verify:
            resolution = self.resolution(z, disc, H, nu_bar)[0]
        st.resolution = resolution
        if stability if stability is not None else self.want_stability:
            try:
                self.add_stability(st)
            except ConvergenceError:
                pass  # leading_eigenvalue/stable stay None: "not determined", never a guess
        return st

    def base_function(self, z: np.ndarray, H: float | None = None, disc: Discretisation | None = None) -> Any:
        """The steady state as a Function on the eigen-solver's space (ν, u, v = 0, T):
        ν interpolated into its P_{p−1}, u (reconstructed) and T = P/f1(ν) into P_p."""
        disc = disc or self.disc
        E = disc.eig
        from fem_band.core.compat import dolfinx

        U = dolfinx.fem.Function(E.V)
        U.x.array[:] = 0.0
        for c, name in ((0, "nu"), (1, "u"), (3, "T")):
            dofs, vals = disc.evaluator.on_space(z, E.V.sub(c), name, H)
            U.x.array[dofs] = vals
        return U

    def add_stability(self, st: BandedState, nev: int = 4) -> None:
        """Leading eigenvalue of the banded base state (FEM eigen-solver on the state's own
        mesh, mass mode bordered out)."""
        disc = st.disc or self.disc
        disc.eig.set_base(self.base_function(st.z, st.H, disc), st.H, self.e)
        spec = disc.eig.solve(nev, vectors=False)
        if disc is not self.disc and disc is not self.base:
            disc.release()
        if not spec.modes:
            raise ConvergenceError(f"no eigenvalue converged for the banded state at H = {st.H:g}")
        lead = spec.modes[0].value
        st.spectrum, st.leading_eigenvalue, st.stable = spec, complex(lead), bool(lead.real < 0)

    # ----------------------------------------------------------- continuation
    def continuation(
        self,
        z0: np.ndarray,
        t0: np.ndarray,
        free: str,
        *,
        lam_target: float | None,
        lam_fixed: float,
        n: int,
        ds: float,
        ds_max: float,
        ds_min: float = 1e-6,
        max_steps: int = 200,
        lam_scale: float = 1.0,
        stop: Callable[[BandedState], str] | None = None,
        record: bool = True,
        raise_on_stall: bool = True,
        reject: Callable[[np.ndarray], str] | None = None,
    ) -> Branch:
        """Pseudo-arclength continuation from (z0, t0) in ``free`` ∈ {"H", "nu"}.

        z0 = (field dofs, π, λ) is a solution; t0 the initial direction (unit W-norm).
        Stops at λ = lam_target exactly (if given), after max_steps, or when
        ``stop(state)`` returns a non-empty reason, or before a corrected solution z is
        accepted when ``reject(z)`` does (z is then discarded). ``lam_fixed`` is the other
        parameter (ν̄ when free = "H", H when free = "nu").
        """
        Hnu = (lambda lam: (lam, lam_fixed)) if free == "H" else (lambda lam: (lam_fixed, lam))

        def setup() -> SteadySolver:
            S = self.steady
            S.lam_weight = 1.0 / lam_scale**2
            if free == "H":
                S.set_parameters(nu_bar=lam_fixed)
            else:
                S.set_parameters(H=lam_fixed)
            return S

        S = setup()
        tic = time.perf_counter()
        its_log: list[int] = []
        z, t = z0.copy(), t0.copy()
        states: list[BandedState] = []
        folds: list[float] = []
        steps = 0
        stopped = "max_steps"
        while steps < max_steps:
            zp = z + ds * t
            lam0, lamp = z[-1], zp[-1]
            hit = lam_target is not None and (lamp - lam_target) * (lam0 - lam_target) <= 0 and lam0 != lam_target
            try:
                if hit:
                    frac = (lam_target - lam0) / (lamp - lam0)
                    guess = z + frac * ds * t
                    H, nu = Hnu(lam_target)
                    S.set_parameters(H=H, nu_bar=nu)
                    zn, info = S.solve(guess[:-1])
                    its_log.append(info.iterations)
                    znew = np.concatenate([zn, [lam_target]])
                else:
                    znew, info = S.solve(zp, Arclength(free, t, zp))
                    its_log.append(info.iterations)
                    if lam_target is not None and (znew[-1] - lam_target) * (lam0 - lam_target) < 0:
                        # the corrector (not the predictor) crossed the target: solve at the
                        # target from the state interpolated between the two
                        frac = (lam_target - lam0) / (znew[-1] - lam0)
                        guess = z + frac * (znew - z)
                        H, nu = Hnu(lam_target)
                        S.set_parameters(H=H, nu_bar=nu)
                        zn, info = S.solve(guess[:-1])
                        its_log.append(info.iterations)
                        znew, hit = np.concatenate([zn, [lam_target]]), True
            except ConvergenceError:
                ds *= 0.5
                if abs(ds) < ds_min:
                    if not raise_on_stall:
                        stopped = f"stalled at {free} = {z[-1]:.6g}"
                        break
                    raise ConvergenceError(
                        f"continuation in {free} stalled at {free} = {z[-1]:.6g} (step below {ds_min:g})"
                    ) from None
                continue
            if reject is not None:
                why = reject(znew)
                if why:
                    stopped = why
                    break
            steps += 1
            tnew = S.tangent(znew, Arclength(free, t, znew))
            if tnew[-1] * t[-1] < 0 and not hit:
                # fold: dλ/ds changed sign; locate by linear interpolation of dλ/ds
                a = t[-1] / (t[-1] - tnew[-1])
                folds.append(float(z[-1] + a * (znew[-1] - z[-1])))
            z, t = znew, tnew
            H, nu = Hnu(z[-1])
            verdict = None
            if self.adapt:
                old = self.disc
                zs, disc, verdict = self.resolve(z[:-1], H, nu)
                if disc is not old:  # go on on the adapted mesh: state and tangent move with it
                    t_moved = transfer(old.evaluator, t, disc.steady, extra=1)
                    if old is not self.base:
                        old.release()
                    self.disc = disc
                    S = setup()
                    z = np.concatenate([zs, [z[-1]]])
                    S.set_parameters(H=H, nu_bar=nu)
                    t = S.tangent(z, Arclength(free, t_moved, z))
            if record or hit:
                st = self.state(z[:-1], H, nu, n, info.iterations, info.residual_norm, resolution=verdict)
                states.append(st)
                if stop is not None:
                    why = stop(st)
                    if why:
                        stopped = why
                        break
            if hit:
                stopped = "target"
                break
            k = info.iterations
            factor = 2.0 if k <= 2 else 1.5 if k <= 3 else 1.2 if k <= 4 else 1.0 if k <= 5 else 0.6
            ds = math.copysign(min(abs(ds) * factor, ds_max), ds)
        return Branch(
            free, states, folds, steps, its_log, time.perf_counter() - tic, stopped=stopped, last=float(z[-1])
        )

    def branch_from_bifurcation(
        self,
        nu_bar: float,
        H_target: float,
        *,
        n: int = 1,
        sign: int = 1,
        ds: float = 0.05,
        ds_max: float = 1.0,
        record: bool = True,
        max_steps: int = 400,
        bif: Bifurcation | None = None,
        require_target: bool = True,
        nu_margin: float = 1e-7,
        subcritical: bool = False,
    ) -> Branch:
        """The banded branch of mode n from its bifurcation point to H = H_target.

        ``subcritical``: allow H_target < H_n (a branch that turns back at a fold,
        e.g. model B; the run stops where it first reaches H_target). The run
        stops at H_target, or earlier when the dense band reaches the model's
        limit density (a state with ν_max > ν_lim(1 − ``nu_margin``) at a node is
        discarded; e.g. ν_μ of models C, D: the branch ends there) or the branch
        returns to the uniform state; with ``require_target`` an early stop raises
        ConvergenceError, otherwise the partial branch is returned (``stopped`` says why)."""
        bif = bif or self.bifurcation(nu_bar, n)
        if H_target <= bif.H and not (subcritical and H_target < bif.H):
            raise InputError(
                f"H = {H_target} is outside the allowed range (H_{n} = {bif.H:.6g}, inf) "
                f"of the banded branch of mode {n} (model {self.model.name}, nu = {nu_bar})"
            )
        self.disc = self.base
        S = self.steady
        S.set_parameters(H=bif.H, nu_bar=nu_bar)
        z0 = np.concatenate([S.uniform(nu_bar, bif.H), [bif.H]])
        t0 = float(np.sign(sign) or 1.0) * bif.direction
        if t0.size != z0.size:
            raise InputError("the bifurcation's direction was computed on another mesh")
        lim = S.nu_lim

        def reject(z: np.ndarray) -> str:
            S = self.steady
            if S.nu_of(z[: S.N]).max() > lim * (1.0 - nu_margin):
                return (
                    f"nu_max reached the model's limit density: the next state had "
                    f"nu_max > nu_lim (1 - {nu_margin:g}), nu_lim = {lim:.6g} (discarded: the "
                    f"branch ends at nu_lim, and closer to it rounding of nu_lim - nu "
                    f"spoils the constitutive laws)"
                )
            return ""

        def stop(st: BandedState) -> str:
            if st.H < 0.25 * bif.H:
                return "H fell below H_n/4"
            if len(branch_amps) > 3 and st.H < bif.H and abs(st.amplitude) < 1e-3:
                return "returned to the uniform state"
            branch_amps.append(st.amplitude)
            return ""

        branch_amps: list[float] = []
        br = self.continuation(
            z0,
            t0,
            "H",
            lam_target=H_target,
            lam_fixed=nu_bar,
            n=n,
            ds=ds,
            ds_max=ds_max,
            lam_scale=0.1 * bif.H,
            stop=stop,
            record=record,
            max_steps=max_steps,
            raise_on_stall=require_target,
            reject=reject,
        )
        br.bifurcation = bif
        if require_target and br.stopped != "target":
            raise ConvergenceError(
                f"the banded branch of mode {n} did not reach H = {H_target:g} "
                f"(stopped: {br.stopped}, last H = {br.states[-1].H if br.states else bif.H:.6g})"
            )
        return br

    def continue_in_density(
        self,
        st: BandedState,
        nu_target: float,
        *,
        n: int = 1,
        ds: float = 0.05,
        ds_max: float = 0.5,
        max_steps: int = 200,
    ) -> Branch:
        """Pseudo-arclength continuation of a banded state in ν̄ at fixed H, to ν̄ = nu_target."""
        self.model.check_nu(nu_target)
        if st.disc is not None:
            self.disc = st.disc
        S = self.steady
        S.set_parameters(H=st.H, nu_bar=st.nu_bar)
        z0 = np.concatenate([st.z, [st.nu_bar]])
        S.lam_weight = 1.0 / 0.01**2
        arc = Arclength("nu", np.concatenate([np.zeros(S.N + S.NGLOBAL), [1.0]]), z0)
        t0 = S.tangent(z0, arc)
        if t0[-1] * (nu_target - st.nu_bar) < 0:
            t0 = -t0
        br = self.continuation(
            z0,
            t0,
            "nu",
            lam_target=nu_target,
            lam_fixed=st.H,
            n=n,
            ds=ds,
            ds_max=ds_max,
            lam_scale=0.01,
            max_steps=max_steps,
        )
        return br


# ------------------------------------------------------------------ evaluation
def _cell_dofs(V: Any) -> np.ndarray:
    """(cells, dofs per cell) dof indices of V (a sub-space's are its parent's indices)."""
    ncell = V.mesh.topology.index_map(1).size_local
    dm = V.dofmaps(0) if callable(getattr(V, "dofmaps", None)) else V.dofmap
    return np.array([dm.cell_dofs(k) for k in range(ncell)])


def _basix_element(V: Any) -> Any:
    ue = V.ufl_element()
    return ue.basix_element if hasattr(ue, "basix_element") else ue


class Evaluator:
    """Evaluate the fields of a solver vector z = (s dofs, π, σ) at reference points of
    every cell (numpy, from basix tabulation; the laws from
    :func:`fem_band.physics.transport.reduced_steady` with the numpy backend):
    independent of dolfinx's point evaluation and of the UFL forms.

    ν = ν_lim sigmoid(s), T = P/f1(ν), u_y = S/μ, and the velocity
    u(y) = −1/2 + ∫_{−1/2}^{y} S/μ dy' by Gauss–Legendre quadrature of ``nquad``
    points on [cell start, y] (default 2p + 8, more than the forms' 3p + 2 degree
    rule: u(1/2) = 1/2 is then a check of the forms' quadrature, not an identity).
    The same primitive gives the integrated energy balance
    E(y) = q(y) − ∫_{−1/2}^{y} (D − μ u_y²) dy', q = κ T_y the heat flux: zero for
    an exact steady state with adiabatic walls.
    """

    def __init__(self, S: SteadySolver, nquad: int | None = None):
        self.S = S
        coord = S._coords[0]
        self.element = _basix_element(S.W)
        self.dofs = _cell_dofs(S.W)
        self.x0 = coord[self.dofs[:, 0]]
        self.h = coord[self.dofs[:, 1]] - self.x0
        if np.any(self.h <= 0):
            raise InputError("mesh cells must run in the +y direction (vertex 0 below vertex 1)")
        self.order = np.argsort(self.x0)
        tg, wg = np.polynomial.legendre.leggauss(int(nquad or 2 * S.degree + 8))
        self._tg, self._wg = 0.5 * (tg + 1.0), 0.5 * wg

    def _pointwise(self, z: np.ndarray, xi: np.ndarray, H: float) -> dict[str, np.ndarray]:
        """Fields at reference points xi of every cell: arrays (cells ascending, len(xi))."""
        S, o = self.S, self.order
        xi = np.asarray(xi, dtype=float)
        tab = self.element.tabulate(1, xi[:, None])[:, :, :, 0]
        c = z[self.dofs[o]]
        s = c @ tab[0].T
        s_y = (c @ tab[1].T) / self.h[o][:, None]
        P, Sh = float(np.exp(z[S.N])), float(np.exp(z[S.N + 1]))
        nu = S.nu_of(s)
        nu_y = nu * (1.0 - nu / S.nu_lim) * s_y
        e = float(S.e.value)
        red = reduced_steady(S.model, nu, P, Sh, H, e)
        T, u_y = red.T, red.u_y
        mu, kappa, D = red.laws.mu, red.laws.kappa, red.laws.D
        T_y = reduced_temperature_slope(S.model, nu, P, e) * nu_y
        y = self.x0[o][:, None] + xi[None, :] * self.h[o][:, None]
        return {
            "y": y,
            "s": s,
            "s_y": s_y,
            "nu": nu,
            "nu_y": nu_y,
            "T": T,
            "theta": np.log(T),
            "theta_y": T_y / T,
            "u_y": u_y,
            "p": red.laws.p,
            "stress": mu * u_y,
            "q": kappa * T_y,
            "source": D - mu * u_y**2,
            "D": D,
        }

    def _primitive(self, z: np.ndarray, xi: np.ndarray, H: float, keys: tuple[str, ...]) -> dict[str, np.ndarray]:
        """∫_{−1/2}^{y} g dy' at the points xi of every cell, for g = each field in ``keys``."""
        xi = np.asarray(xi, dtype=float)
        pts = (xi[:, None] * self._tg[None, :]).ravel()
        return self._integrate(self._pointwise(z, np.concatenate([pts, self._tg]), H), xi, keys)

    def _integrate(self, g: dict[str, np.ndarray], xi: np.ndarray, keys: tuple[str, ...]) -> dict[str, np.ndarray]:
        h = self.h[self.order][:, None]
        k, ng = xi.size, self._tg.size
        out = {}
        for key in keys:
            vals = g[key]
            part = h * xi[None, :] * (vals[:, : k * ng].reshape(-1, k, ng) @ self._wg)
            full = h[:, 0] * (vals[:, k * ng :] @ self._wg)
            start = np.concatenate([[0.0], np.cumsum(full)[:-1]])
            out[key] = start[:, None] + part
        return out

    def primitive(
        self,
        z: np.ndarray,
        xi: np.ndarray,
        integrand: Callable[[dict[str, np.ndarray]], np.ndarray],
        H: float | None = None,
    ) -> np.ndarray:
        """∫_{−1/2}^{y} integrand(fields) dy' at the points xi of every cell (flat, ascending),
        ``integrand`` mapping the dict of :meth:`at`'s pointwise fields to values."""
        H = self.S.H if H is None else float(H)
        xi = np.asarray(xi, dtype=float)
        pts = np.concatenate([(xi[:, None] * self._tg[None, :]).ravel(), self._tg])
        g = self._pointwise(z, pts, H)
        g["user"] = integrand(g)
        return self._integrate(g, xi, ("user",))["user"].ravel()

    def at(self, z: np.ndarray, xi: np.ndarray, H: float | None = None) -> dict[str, np.ndarray]:
        """Fields at reference points xi ∈ [0, 1] of every cell, cells in ascending y (flat)."""
        H = self.S.H if H is None else float(H)
        g = self._pointwise(z, xi, H)
        prim = self._primitive(z, xi, H, ("u_y", "source"))
        g["u"] = -0.5 + prim["u_y"]
        g["energy_balance"] = g["q"] - prim["source"]
        return {key: v.ravel() for key, v in g.items()}

    def wall_velocity(self, z: np.ndarray, H: float | None = None) -> tuple[float, float]:
        """u(−1/2), u(1/2) of the reconstruction (exactly −1/2 at the first wall)."""
        g = self.at(z, np.array([0.0, 1.0]), H)
        return float(g["u"][0]), float(g["u"][-1])

    def profile(self, z: np.ndarray, per_cell: int | None = None, H: float | None = None) -> dict[str, np.ndarray]:
        """Fields on ascending points (per_cell equispaced per cell, shared vertices once)."""
        k = per_cell or 2 * self.S.degree
        xi = np.linspace(0.0, 1.0, k + 1)
        g = self.at(z, xi, H)
        ncell = self.h.size
        keep = np.ones(ncell * (k + 1), dtype=bool)
        keep[(k + 1) * np.arange(1, ncell)] = False  # first point of every cell but the first
        return {key: v[keep] for key, v in g.items()}

    def on_space(self, z: np.ndarray, V: Any, name: str, H: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(dof indices, values) of field ``name`` interpolated into the (sub-)space V of
        the same mesh: the fields evaluated at V's nodes, cell by cell."""
        dofs = _cell_dofs(V)[self.order]
        pts = _basix_element(V).points[:, 0]
        return dofs.ravel(), self._at_cells(z, pts, H)[name].ravel()

    def _at_cells(self, z: np.ndarray, xi: np.ndarray, H: float | None) -> dict[str, np.ndarray]:
        H = self.S.H if H is None else float(H)
        g = self._pointwise(z, xi, H)
        g["u"] = -0.5 + self._primitive(z, xi, H, ("u_y",))["u_y"]
        return g


def _gauss_evaluator(S: SteadySolver, npts: int | None = None) -> Callable[..., dict[str, np.ndarray]]:
    """Fields at Gauss points of every cell, with quadrature weights ("w")."""
    ev = Evaluator(S)
    npts = npts or (S.degree + 4)
    xg, wg = np.polynomial.legendre.leggauss(npts)
    xi = 0.5 * (xg + 1.0)
    w = (np.abs(ev.h[ev.order])[:, None] * (0.5 * wg)[None, :]).ravel()

    def evaluate(z: np.ndarray, H: float | None = None) -> dict[str, np.ndarray]:
        g = ev.at(z, xi, H)
        g["w"] = w
        return g

    return evaluate


__all__ = ["BandedProblem", "BandedState", "Bifurcation", "Branch", "Discretisation", "Evaluator"]

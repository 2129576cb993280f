"""Banded steady states of one model: meshes, resolution, bifurcation points, stability.

* **Resolution**: every state carries the verdict of :mod:`.adapt` (the β_d change
  under one uniform refinement); with ``adapt`` a state that fails is refined and
  re-solved on a cached :class:`~.discretisation.Discretisation` of the new mesh.
* **Bifurcation point** of mode n: closed form H_n = uniform.neutral_gap, refined
  by the FEM eigen-solver (secant on H until the stationary eigenvalue of mode n
  vanishes), whose eigenvector's density part ν' at H_n, mapped to the solver's
  variable (s' = ν'/(ν(1 − ν/ν_lim))) and completed by the perturbations of
  ln P, ln S (least squares of the steady Jacobian), is the branch direction.
  ``sign`` = ±1 picks the member of the symmetric pair (for n = 1: the dense
  band at one wall or the other).
* **Stability** of every state with the FEM eigen-solver about the banded base
  state (StabilitySolver.set_base; ν, u, T built from s, P, S by
  :meth:`~.evaluate.Evaluator.on_space`), leading eigenvalue and verdict.

* **Branches**: from the bifurcation point of mode n to a gap, or of one state in
  ν̄, by pseudo-arclength continuation (:class:`~.continuation.Continuation`, a
  collaborator given the discretisation to start on), with every fold located
  exactly (:mod:`.fold`).

The problem holds no "current" mesh: every method takes the discretisation it
works on (default: the base mesh), and every state carries its own.
"""

from __future__ import annotations

import gc
import math
from collections.abc import Callable
from dataclasses import replace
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
from fem_band.banded.continuation import Continuation
from fem_band.banded.discretisation import DISC_CACHE, Discretisation
from fem_band.banded.evaluate import Evaluator, _basix_element, _cell_dofs
from fem_band.banded.meshes import DEFAULT_MESH, mesh_nodes
from fem_band.banded.state import BandedState, Bifurcation, Branch
from fem_band.banded.steady import DEFAULT_DEGREE, SteadySolver
from fem_band.core.errors import ConvergenceError, InputError
from fem_band.physics.models import Model, get_model
from fem_band.physics.uniform import UniformState, beta_d, neutral_gap
from fem_band.spectra.fem.eigen import StabilitySolver
from fem_band.spectra.fem.polish import leading_sign_stable
from fem_band.spectra.result import orientation


class BandedProblem:
    """Banded steady states of one model, e, base mesh and degree (forms compile once per mesh),
    and the branches through them.

    Every state made by :meth:`state` carries a resolution verdict (:mod:`.adapt`: the β_d
    change under one uniform refinement against ``tol``) unless ``verify=False``. With
    ``adapt=True`` a state that fails is refined (cells of large local indicator
    bisected) and re-solved until it passes or the mesh would exceed ``max_cells``; a
    continuation then goes on on the refined mesh. ``self.base`` is the base mesh's
    discretisation (``self.steady``, ``self.evaluator``, ``self.eig`` are its); branches
    start on it; a state's own mesh is ``state.disc``.

    Stability solves report :attr:`spectrum_nev` eigenvalues for a state asked for on its
    own or at a fold, :attr:`verdict_nev` for the states of a recorded branch: their
    verdict needs the leading eigenvalue alone (docs/measurements.md §16)."""

    #: eigenvalues in the spectrum of a state asked for on its own, and of a fold's state
    spectrum_nev = 4
    #: eigenvalues in the spectrum of each state of a recorded branch (the verdict's one)
    verdict_nev = 1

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
        self._discs: dict[bytes, Discretisation] = {nodes.tobytes(): self.base}
        self.want_stability = stability

    # ---------------------------------------------------------------- pieces
    # the base mesh's pieces
    @property
    def steady(self) -> SteadySolver:
        return self.base.steady

    @property
    def evaluator(self) -> Evaluator:
        return self.base.evaluator

    @property
    def mesh(self) -> Any:
        return self.base.mesh

    @property
    def eig(self) -> StabilitySolver:
        return self.base.eig

    @property
    def _gauss(self) -> Callable[..., dict[str, np.ndarray]]:
        return self.base.gauss

    def release(self) -> None:
        """Drop the eigen-solvers of every discretisation (remade when next needed): the
        release hook of the problem cache (fem_band.core.cache)."""
        for d in self._discs.values():
            d.release()

    def discretisation(self, nodes: np.ndarray, keep: Discretisation | None = None) -> Discretisation:
        """The (cached) discretisation of the mesh with these nodes. Making a new one may
        release the least recently used (their eigen-solvers), never the base or ``keep``."""
        nodes = np.asarray(nodes, dtype=float)
        key = nodes.tobytes()
        d = self._discs.pop(key, None)
        if d is None:
            old = [k for k, v in self._discs.items() if v is not self.base and v is not keep]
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
        fine = self.discretisation(bisect_all(disc.nodes), keep=disc)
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
        self, z: np.ndarray, H: float, nu_bar: float, disc: Discretisation
    ) -> tuple[np.ndarray, Discretisation, Resolution]:
        """The verdict of state z on ``disc`` and, with ``adapt``, adaptive refinement until
        it passes (see :mod:`.adapt`). Returns the (possibly re-solved) state, its
        discretisation and its verdict."""
        res, eta, zf, fine = self.resolution(z, disc, H, nu_bar)
        passes = 0
        why = ""
        while self.adapt and not res.resolved:
            if eta is None:
                why = "; adaptive refinement cannot mark cells without the refined solution"
                break
            new_nodes = refine_nodes(disc.nodes, mark(eta, self.theta))
            if new_nodes.size - 1 > self.max_cells:
                why = (
                    f"; adaptive refinement stopped: the next mesh would have "
                    f"{new_nodes.size - 1} cells > max_cells = {self.max_cells}"
                )
                break
            new = self.discretisation(new_nodes, keep=disc)
            new.steady.set_parameters(H=H, nu_bar=nu_bar)
            assert zf is not None  # eta is only computed from a refined solution
            try:
                znew, _ = new.steady.solve(transfer(fine.evaluator, zf, new.steady))
            except ConvergenceError as exc:
                why = f"; Newton failed on the adapted mesh ({new.cells} cells): {exc}"
                break
            passes += 1
            z, disc = znew, new
            res, eta, zf, fine = self.resolution(z, disc, H, nu_bar)
        return z, disc, replace(res, reason=res.reason + why, refinements=passes)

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
        nev: int | None = None,
    ) -> BandedState:
        """Diagnostics, resolution verdict (``resolution``, or computed here when
        ``self.verify``) and, if asked, stability of a converged solver vector z on
        ``disc`` (default: the base mesh's), its spectrum of ``nev`` eigenvalues
        (default :attr:`spectrum_nev`)."""
        disc = disc or self.base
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
        if resolution is None and self.verify:
            resolution = self.resolution(z, disc, H, nu_bar)[0]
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
            resolution=resolution,
            disc=disc,
        )
        if stability if stability is not None else self.want_stability:
            try:
                st = self.with_stability(st, self.spectrum_nev if nev is None else nev)
            except ConvergenceError:
                pass  # leading_eigenvalue/stable stay None: "not determined", never a guess
        return st

    def base_function(self, z: np.ndarray, H: float | None = None, disc: Discretisation | None = None) -> Any:
        """The steady state as a Function on the eigen-solver's space (ν, u, v = 0, T):
        ν interpolated into its P_{p−1}, u (reconstructed) and T = P/f1(ν) into P_p."""
        disc = disc or self.base
        E = disc.eig
        from fem_band.core.compat import dolfinx

        U = dolfinx.fem.Function(E.V)
        U.x.array[:] = 0.0
        targets = disc.base_nodes()
        for (dofs, _, _), vals in zip(targets, disc.evaluator.on_nodes(z, targets, H)):
            U.x.array[dofs.ravel()] = vals
        return U

    def with_stability(self, st: BandedState, nev: int | None = None) -> BandedState:
        """The state with its leading eigenvalue, verdict and spectrum: the FEM eigen-solver
        about the banded base state on the state's own mesh, mass mode bordered out.

        The verdict only from a complete spectrum: when the solver says its list is not
        the leading part (an unresolved eigenvalue dropped above it, a warning), the first
        listed value is not known to lead, so ``stable`` is None (undetermined; the
        spectrum, with its holes and warnings, is kept). Measured: model A0, ν̄ = 0.05,
        at the fold H = 298.66 the list had one hole above −0.0109 and the fold's zero
        eigenvalue was missing, yet the state was called stable. A list whose only flag
        is the polish's rounding one has its verdict where the sign is beyond that
        rounding (:func:`fem_band.spectra.fem.polish.leading_sign_stable`)."""
        disc = st.disc or self.base
        disc.eig.set_base(self.base_function(st.z, st.H, disc), st.H, self.e)
        spec = disc.eig.solve(self.spectrum_nev if nev is None else nev, vectors=False)
        if not spec.modes:
            raise ConvergenceError(f"no eigenvalue converged for the banded state at H = {st.H:g}")
        lead = spec.modes[0].value
        stable = leading_sign_stable(spec)
        return replace(st, spectrum=spec, leading_eigenvalue=complex(lead), stable=stable)

    # ------------------------------------------------------------------ branches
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
        stability: bool | None = None,
    ) -> Branch:
        """The banded branch of mode n from its bifurcation point to H = H_target.

        ``subcritical``: allow H_target < H_n (a branch that turns back at a fold,
        e.g. model B; the run stops where it first reaches H_target). The run
        stops at H_target, or earlier when the dense band reaches the model's
        limit density (a state with ν_max > ν_lim(1 − ``nu_margin``) at a node is
        discarded; e.g. ν_μ of models C, D: the branch ends there) or the branch
        returns to the uniform state; with ``require_target`` an early stop raises
        ConvergenceError, otherwise the partial branch is returned (``stopped`` says why).
        ``stability``: each state's stability solve (default: the problem's ``want_stability``)."""
        bif = bif or self.bifurcation(nu_bar, n)
        if H_target <= bif.H and not (subcritical and H_target < bif.H):
            raise InputError(
                f"H = {H_target} is outside the allowed range (H_{n} = {bif.H:.6g}, inf) "
                f"of the banded branch of mode {n} (model {self.model.name}, nu = {nu_bar})"
            )
        S = self.steady
        S.set_parameters(H=bif.H, nu_bar=nu_bar)
        z0 = np.concatenate([S.uniform(nu_bar, bif.H), [bif.H]])
        t0 = float(np.sign(sign) or 1.0) * bif.direction
        if t0.size != z0.size:
            raise InputError("the bifurcation's direction was computed on another mesh")
        lim = S.nu_lim

        def reject(z: np.ndarray, S: SteadySolver) -> str:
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
        br = Continuation(self, "H", nu_bar, n=n, lam_scale=0.1 * bif.H).run(
            self.base,
            z0,
            t0,
            lam_target=H_target,
            ds=ds,
            ds_max=ds_max,
            stop=stop,
            record=record,
            max_steps=max_steps,
            raise_on_stall=require_target,
            reject=reject,
            stability=stability,
        )
        br = replace(br, bifurcation=bif)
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
        """Pseudo-arclength continuation of a banded state in ν̄ at fixed H, to ν̄ = nu_target
        (on the state's own mesh)."""
        self.model.check_nu(nu_target)
        disc = st.disc if st.disc is not None else self.base
        cont = Continuation(self, "nu", st.H, n=n, lam_scale=0.01)
        disc.steady.set_parameters(H=st.H, nu_bar=st.nu_bar)
        z0 = np.concatenate([st.z, [st.nu_bar]])
        t0 = cont.tangent(disc, z0, np.concatenate([np.zeros(disc.steady.N + disc.steady.NGLOBAL), [1.0]]))
        if t0[-1] * (nu_target - st.nu_bar) < 0:
            t0 = -t0
        return cont.run(disc, z0, t0, lam_target=nu_target, ds=ds, ds_max=ds_max, max_steps=max_steps)


__all__ = ["BandedProblem"]

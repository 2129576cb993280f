"""Folds (turning points) of banded branches, located exactly by Newton on the extended system.

Why. The continuation sees a fold only as a sign change of dλ/ds between two
accepted states; a linear interpolation of dλ/ds there lands *inside* the
branch, below the turning point (model B, ν̄ = 0.5: 15.4434 against a branch
that reaches 15.4657). At a fold the steady Jacobian G_z (the N + 2 rows of
:class:`~.steady.SteadySolver`: energy, mass, no slip) is singular, with a
one-dimensional kernel φ and ∂G/∂λ outside its range. The fold is the regular
solution (z, φ, λ) of the extended (Moore–Spence) system

    G(z, λ) = 0,   G_z(z, λ) φ = 0,   ⟨ℓ, φ⟩ − 1 = 0,

ℓ = W φ0 (φ0 the continuation's tangent at the bracket, unit W-norm). Its
Jacobian needs the second derivatives (G_z φ)_z and (G_z φ)_λ: they are
``ufl.derivative`` of the directional derivative of the one residual
(:func:`fem_band.physics.forms.steady_reduced_residual`, with the mass and
no-slip functionals) in the direction φ, so the Jacobian is exact and Newton
(PETSc SNES, options prefix ``fem_band_fold_snes_``) converges quadratically
from the bracket's interpolation.

The fold of the discrete problem is then exact to the Newton step (1e-10); its
distance from the PDE's fold is measured as for every state (:mod:`.adapt`): the
fold is located again on the uniformly refined mesh, and ``value_change`` is
the relative change of λ (with the change of β_d, the state's verdict). A fixed-H
re-solve cannot do this at a fold: the refined problem may have no state at
that H at all.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse as sp
import ufl

from fem_band.banded.adapt import Resolution, bisect_all, transfer
from fem_band.banded.state import Fold
from fem_band.banded.steady import SteadySolver, _dense_block, _same_model, _Template, snes_newton
from fem_band.core.cache import Memo
from fem_band.core.compat import bind_form, dolfinx
from fem_band.core.errors import ConvergenceError

if TYPE_CHECKING:
    from fem_band.banded.discretisation import Discretisation
    from fem_band.banded.problem import BandedProblem

fem = dolfinx.fem

#: options prefix of the fold's SNES (its KSP/PC inherit it)
PREFIX = "fem_band_fold_snes_"


#: the compiled second-derivative forms per (model name, degree, quadrature degree), as the
#: steady solver's :class:`~.steady._Template` (bounded: fem_band.core.cache)
_TEMPLATES: Memo[tuple[str, int, int], _Template] = Memo("fold-templates")


class FoldSystem:
    """The extended system of a fold of one steady solver's problem in λ = H or ν̄ (``free``).

    The unknown is Z = (z, φ, λ): z = (s dofs, π, σ) the state, φ the null vector
    in the same variables, λ the fold's parameter; the other parameter is as set on
    the solver. Forms compile once per (model, degree), bound to each mesh."""

    def __init__(self, S: SteadySolver, free: str):
        if free not in ("H", "nu"):
            raise ValueError(f"free = {free!r} is not one of: H, nu")
        self.S, self.free = S, free
        self.m = S.N + S.NGLOBAL
        R0 = S.pif.function_space
        self.phi = fem.Function(S.W, name="phi_s")
        self.phi_pi = fem.Function(R0, name="phi_pi")
        self.phi_sig = fem.Function(R0, name="phi_sigma")
        coeffs = [S.X, S.Hf, S.pif, S.sigf, S.one, self.phi, self.phi_pi, self.phi_sig]
        consts = [S.e]
        key = (S.model.name, S.degree, S.quadrature_degree)
        tpl = _TEMPLATES.get_or_make(
            key,
            lambda: _Template(S.model, coeffs, consts, SteadySolver._compile(self._ufl_forms())),
            valid=lambda t: _same_model(t.model, S.model),
        )
        cmap, kmap = dict(zip(tpl.coefficients, coeffs)), dict(zip(tpl.constants, consts))

        def bind(name: str, rank: int) -> Any:
            cf = tpl.forms[name]
            make = lambda c: bind_form(c, [S.W] * rank, S.mesh, cmap, kmap)  # noqa: E731
            return [make(c) for c in cf] if isinstance(cf, list) else make(cf)

        self._Fphi_s, self._Fphi_g, self._Fphi_H = bind("Fphi_s", 2), bind("Fphi_g", 1), bind("Fphi_H", 1)
        self._mphi_s = bind("massphi_s", 1)
        self._vphi_s, self._vphi_g, self._vphi_H = bind("velphi_s", 1), bind("velphi_g", 0), bind("velphi_H", 0)
        self.ell = np.zeros(self.m)

    def _ufl_forms(self) -> dict[str, Any]:
        """(G_z φ)_z and (G_z φ)_H: ufl.derivative of the residual's derivative in the direction φ."""
        S = self.S
        base = S._ufl_forms(S.one)
        F, vel, mass = base["F"], base["vel"], base["mass"]
        dirs = ((S.X, self.phi), (S.pif, self.phi_pi), (S.sigf, self.phi_sig))
        Fphi = ufl.derivative(F, S.X, self.phi) + ufl.derivative(F, S.pif, self.phi_pi)
        Fphi = Fphi + ufl.derivative(F, S.sigf, self.phi_sig)
        velphi = sum((ufl.derivative(vel, g, d) for g, d in dirs[1:]), ufl.derivative(vel, *dirs[0]))
        massphi = ufl.derivative(mass, S.X, self.phi)
        r, dz = ufl.TestFunction(S.W), ufl.TrialFunction(S.W)
        return {
            "Fphi_s": ufl.derivative(Fphi, S.X, dz),
            "Fphi_g": [ufl.derivative(Fphi, g, S.one) for g in (S.pif, S.sigf)],
            "Fphi_H": ufl.derivative(Fphi, S.Hf, S.one),
            "massphi_s": ufl.derivative(massphi, S.X, r),
            "velphi_s": ufl.derivative(velphi, S.X, r),
            "velphi_g": [ufl.derivative(velphi, g, S.one) for g in (S.pif, S.sigf)],
            "velphi_H": ufl.derivative(velphi, S.Hf, S.one),
        }

    # ------------------------------------------------------------ the system
    def _split(self, Z: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        m = self.m
        return Z[:m], Z[m : 2 * m], float(Z[2 * m])

    def _set(self, Z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        S = self.S
        z, ph, lam = self._split(Z)
        if self.free == "H":
            S.set_parameters(H=lam)
        else:
            S.set_parameters(nu_bar=lam)
        self.phi.x.array[:] = ph[: S.N]
        self.phi_pi.x.array[:] = ph[S.N]
        self.phi_sig.x.array[:] = ph[S.N + 1]
        return z, ph

    def residual(self, Z: np.ndarray) -> np.ndarray:
        """[G(z, λ); G_z φ; ⟨ℓ, φ⟩ − 1]."""
        z, ph = self._set(Z)
        G = self.S.residual_vector(z)
        Gz = self.S.jacobian(z)
        return np.concatenate([G, Gz @ ph, [float(self.ell @ ph) - 1.0]])

    def second_derivatives(self, Z: np.ndarray) -> tuple[sp.csr_matrix, np.ndarray]:
        """((G_z φ)_z, (G_z φ)_λ) at Z: the (N + 2)² block and the column."""
        S = self.S
        z, _ = self._set(Z)
        S._set(z, None)
        N = S.N
        Bss = fem.assemble_matrix(self._Fphi_s).to_scipy().tocsr()
        Bsg = np.column_stack([fem.assemble_vector(c).array.copy() for c in self._Fphi_g])
        rmass = fem.assemble_vector(self._mphi_s).array.copy()
        rvel = fem.assemble_vector(self._vphi_s).array.copy()
        cvel = [fem.assemble_scalar(f) for f in self._vphi_g]
        border = np.vstack([np.concatenate([rmass, [0.0, 0.0]]), np.concatenate([rvel, cvel])])
        B = sp.vstack([sp.hstack([Bss, sp.csr_matrix(_dense_block(Bsg))]), sp.csr_matrix(_dense_block(border))]).tocsr()
        col = np.zeros(N + S.NGLOBAL)
        if self.free == "H":
            col[:N] = fem.assemble_vector(self._Fphi_H).array
            col[N + 1] = fem.assemble_scalar(self._vphi_H)
        return B, col

    def jacobian(self, Z: np.ndarray) -> sp.csr_matrix:
        """[[G_z, 0, G_λ], [(G_z φ)_z, G_z, (G_z φ)_λ], [0, ℓᵀ, 0]] (scipy CSR)."""
        z, _ = self._set(Z)
        S = self.S
        Gz = S.jacobian(z)
        Gl = S.parameter_column(z, self.free)
        B, Bl = self.second_derivatives(Z)
        m = self.m
        J = sp.bmat(
            [
                [Gz, sp.csr_matrix((m, m)), sp.csr_matrix(_dense_block(Gl[:, None]))],
                [B, Gz, sp.csr_matrix(_dense_block(Bl[:, None]))],
                [None, sp.csr_matrix(_dense_block(self.ell[None, :])), sp.csr_matrix((1, 1))],
            ]
        ).tocsr()
        J.sort_indices()
        return J

    def solve(self, Z0: np.ndarray, phi0: np.ndarray) -> tuple[np.ndarray, int]:
        """Newton (SNES, prefix :data:`PREFIX`) from Z0, normalised by ⟨W φ0, φ⟩ = 1 with φ0
        scaled to unit W-norm. Returns (Z, iterations); ConvergenceError when it fails.
        The solver's parameters and iterate are restored afterwards."""
        S = self.S
        phi0 = phi0 / S.norm(phi0)
        self.ell = S._weights(phi0)
        Z0 = np.concatenate([Z0[: self.m], phi0, Z0[2 * self.m :]])
        saved = S._state()
        try:
            Z, its, reason, last = snes_newton(self.residual, self.jacobian, Z0, PREFIX, S.step_tol, S.max_it)
        finally:
            S._restore(saved)
        if reason <= 0 or not np.all(np.isfinite(Z)):
            raise ConvergenceError(
                f"fold Newton (SNES) did not converge for model {S.model.name}: reason {reason}, {its} "
                f"iterations, last step {last['step']:.3e}, residual {last['fnorm']:.3e}"
            )
        return Z, its


def locate_fold(
    pb: BandedProblem,
    disc: Discretisation,
    free: str,
    lam_fixed: float,
    n: int,
    before: tuple[np.ndarray, np.ndarray],
    after: tuple[np.ndarray, np.ndarray],
    *,
    stability: bool,
) -> Fold:
    """The fold between two states of a continuation on ``disc``: (z, t) ``before`` and
    ``after`` (z = (s dofs, π, σ, λ), t the unit tangent), dλ/ds changing sign between
    them. Newton on the extended system from their interpolation; then the same on the
    uniformly refined mesh for the verdict; the state at the fold (its stability if
    ``stability``). A Newton failure gives an unlocated Fold that says why."""
    (za, ta), (zb, tb) = before, after
    a = ta[-1] / (ta[-1] - tb[-1])
    estimate = float(za[-1] + a * (zb[-1] - za[-1]))
    bracket = (float(za[-1]), float(zb[-1]))
    S = disc.steady
    m = S.N + S.NGLOBAL
    zi = za + a * (zb - za)
    phi0 = (ta + a * (tb - ta))[:m]
    Z0 = np.concatenate([zi[:m], phi0, [zi[-1]]])
    system = FoldSystem(S, free)
    try:
        Z, its = system.solve(Z0, phi0)
    except ConvergenceError as exc:
        return Fold(free, estimate, False, None, bracket, estimate, reason=str(exc))
    z, phi, lam = Z[:m], Z[m : 2 * m], float(Z[2 * m])
    H, nu = (lam, lam_fixed) if free == "H" else (lam_fixed, lam)
    resolution, change = _verdict(pb, disc, free, Z, phi)
    st = pb.state(z, H, nu, n, its, float(np.linalg.norm(system.residual(Z))), stability, resolution, disc)
    g = disc.evaluator.at(z, np.array([0.0, 1.0]), H)
    return Fold(
        free,
        lam,
        True,
        st,
        bracket,
        estimate,
        newton_iterations=its,
        value_change=change,
        null_vector=phi / S.norm(phi),
        nu_wall=(float(g["nu"][0]), float(g["nu"][-1])),
    )


def _verdict(
    pb: BandedProblem, disc: Discretisation, free: str, Z: np.ndarray, phi: np.ndarray
) -> tuple[Resolution, float | None]:
    """The fold located again on the uniformly refined mesh: the state's verdict (β_d
    change ≤ tol and λ change ≤ tol) and the relative change of λ."""
    S = disc.steady
    m = S.N + S.NGLOBAL
    fine = pb.discretisation(bisect_all(disc.nodes), keep=disc)
    Sf = fine.steady
    Sf.set_parameters(H=S.H, nu_bar=S.nu_bar)
    mf = Sf.N + Sf.NGLOBAL
    zf0 = transfer(disc.evaluator, Z[:m], Sf)
    phif = transfer(disc.evaluator, phi, Sf)
    try:
        Zf, _ = FoldSystem(Sf, free).solve(np.concatenate([zf0, phif, Z[2 * m :]]), phif)
    except ConvergenceError as exc:
        why = f"the fold's Newton failed on the uniformly refined mesh ({fine.cells} cells): {exc}"
        return Resolution(False, None, pb.tol, disc.cells, reason=why), None
    lam, lamf = float(Z[2 * m]), float(Zf[2 * mf])
    change = abs(lamf - lam) / abs(lam)
    b = float(np.exp(Z[S.N + 1] - Z[S.N]))
    bf = float(np.exp(Zf[Sf.N + 1] - Zf[Sf.N]))
    bchange = abs(bf - b) / b
    ok = bchange <= pb.tol and change <= pb.tol
    why = (
        ""
        if ok
        else (
            f"the fold's beta_d changes by {bchange:.2e} and its {free} by {change:.2e} (relative; tol "
            f"{pb.tol:g}) under uniform refinement of the {disc.cells}-cell mesh"
        )
    )
    return Resolution(ok, bchange, pb.tol, disc.cells, reason=why), change


__all__ = ["PREFIX", "FoldSystem", "locate_fold"]

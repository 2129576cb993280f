"""Independent route to banded steady states: the reduced boundary-value problem by
:func:`scipy.integrate.solve_bvp` (collocation, 4th order, adaptive mesh), written
from the numpy backend of the models. It shares no code with the FEM route beyond
the physics: the laws on the reduced state and dT/dν
(:func:`fem_band.physics.transport.reduced_steady`,
:func:`~fem_band.physics.transport.reduced_temperature_slope`).

The reduced problem (docs/physics.md §6 with the first integrals p = P, μ u' = S):
T = P/f1(ν), and with the heat flux q = κ T' as the second unknown,

    s' = ν' / (ν (1 − ν/ν_lim)),   ν' = q / (κ dT/dν),  dT/dν = −P f1'/f1²   (ν = ν_lim sigmoid(s))
    q' = D − S²/μ                                                (energy balance)
    u' = S/μ,  m' = ν                                            (velocity, mass)

with q(±1/2) = 0 (adiabatic walls), u(±1/2) = ±1/2 (no slip), m(−1/2) = 0 and
m(1/2) = ν̄ (mass): six conditions for four first-order equations and the two
unknown constants ln P, ln S. q is carried scaled by the uniform dissipation
D0 = H f5(ν̄) T0^{3/2}, so every unknown is O(1). Requires f1' > 0 (all the
library's models).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.integrate import solve_bvp

from fem_band.core.errors import ConvergenceError
from fem_band.physics.models import Model, get_model
from fem_band.physics.transport import (
    ReducedSteady,
    reduced_steady,
    reduced_temperature_slope,
    transport_laws,
    uniform_temperature,
)


class ReducedODE:
    """The reduced steady problem of one model at (ν̄, H, e) as a first-order system."""

    def __init__(self, model: Model | str, nu_bar: float, H: float, e: float):
        self.model = get_model(model)
        self.nu_bar, self.H, self.e = float(nu_bar), float(H), float(e)
        self.nu_lim = float(self.model.nu_limit)
        T0 = float(uniform_temperature(self.model, self.nu_bar, self.H, self.e))
        self.D0 = float(transport_laws(self.model, self.nu_bar, T0, self.H, self.e).D)

    def nu_of(self, s: np.ndarray) -> np.ndarray:
        return self.nu_lim / (1.0 + np.exp(-np.asarray(s, dtype=float)))

    def s_of(self, nu: np.ndarray) -> np.ndarray:
        x = np.asarray(nu, dtype=float) / self.nu_lim
        return np.log(x / (1.0 - x))

    def _laws(self, nu: np.ndarray, P: float, S: float, H: float | None = None) -> tuple[ReducedSteady, np.ndarray]:
        """The laws on the reduced state and dT/dν at ν (at the gap H, default self.H)."""
        red = reduced_steady(self.model, nu, P, S, self.H if H is None else H, self.e)
        return red, reduced_temperature_slope(self.model, nu, P, self.e)

    def flux(self, nu: np.ndarray, nu_y: np.ndarray, P: float) -> np.ndarray:
        """q/D0 = κ T'/D0 of a profile ν(y) with slope ν_y (T = P/f1(ν))."""
        red, dT = self._laws(nu, P, 1.0)
        return red.laws.kappa * dT * nu_y / self.D0

    def source(self, nu: np.ndarray, P: float, S: float) -> np.ndarray:
        """q'/D0 = (D − μ u'²)/D0 with u' = S/μ: the energy balance's right-hand side."""
        red, _ = self._laws(nu, P, S)
        return (red.laws.D - red.laws.mu * red.u_y**2) / self.D0

    def rhs(self, y: np.ndarray, Y: np.ndarray, p: np.ndarray) -> np.ndarray:
        return self._rhs(Y, np.exp(p[0]), np.exp(p[1]), None)

    def _rhs(self, Y: np.ndarray, P: float, S: float, H: float | None) -> np.ndarray:
        s, qh, _u, _m = Y
        nu = self.nu_of(s)
        red, dT = self._laws(nu, P, S, H)
        nu_y = qh * self.D0 / (red.laws.kappa * dT)
        dnu_ds = self.nu_lim / (4.0 * np.cosh(0.5 * s) ** 2)  # ν(1 − ν/ν_lim), no cancellation
        source = (red.laws.D - red.laws.mu * red.u_y**2) / self.D0
        return np.vstack([nu_y / dnu_ds, source, red.u_y, nu])

    def bc(self, ya: np.ndarray, yb: np.ndarray, p: np.ndarray) -> np.ndarray:
        return np.array([ya[1], yb[1], ya[2] + 0.5, yb[2] - 0.5, ya[3], yb[3] - self.nu_bar])


class FreeGapODE(ReducedODE):
    """The reduced problem with the gap H a third unknown constant and the density at the
    wall y = −1/2 prescribed instead: ν(−1/2) = ``nu_wall``. Along a branch, H as a function
    of the wall density has its extrema at the folds in H. ``H`` here only scales q."""

    def __init__(self, model: Model | str, nu_bar: float, nu_wall: float, H: float, e: float):
        super().__init__(model, nu_bar, H, e)
        self.s_wall = float(self.s_of(np.asarray(nu_wall, dtype=float)))

    def rhs(self, y: np.ndarray, Y: np.ndarray, p: np.ndarray) -> np.ndarray:
        return self._rhs(Y, np.exp(p[0]), np.exp(p[1]), p[2])

    def bc(self, ya: np.ndarray, yb: np.ndarray, p: np.ndarray) -> np.ndarray:
        return np.concatenate([super().bc(ya, yb, p), [ya[0] - self.s_wall]])


@dataclass
class BVPState:
    """A converged solution of the reduced BVP."""

    beta_d: float
    P: float
    S: float
    nu_min: float
    nu_max: float
    y: np.ndarray
    nu: np.ndarray
    nodes: int
    max_residual: float
    tol: float  #: the solve_bvp tolerance that converged
    sol: Any


def solve_banded(
    model: Model | str,
    nu_bar: float,
    H: float,
    e: float,
    guess: dict[str, Any],
    *,
    tols: tuple[float, ...] = (1e-10, 1e-8, 1e-6),
    max_nodes: int = 30000,
) -> BVPState:
    """The banded state of the reduced BVP nearest ``guess``.

    ``guess``: {"y", "nu", "nu_y", "u", "P", "S"} on ascending points of [−1/2, 1/2]
    (e.g. a FEM profile, or any rough sketch of the band; the trivial uniform
    state is a solution too, so the guess picks the branch). ``tols``: solve_bvp's
    relative residual tolerances (also the boundary-condition tolerance), tried in
    order until one converges (the tightest ones can exceed ``max_nodes`` where
    rounding in the constitutive laws, e.g. ν_μ − ν near the end of the C, D
    branches, floors the residual); ``BVPState.tol`` says which. Raises
    ConvergenceError when none converges."""
    ode = ReducedODE(model, nu_bar, H, e)
    y = np.asarray(guess["y"], dtype=float)
    nu = np.asarray(guess["nu"], dtype=float)
    P, S = float(guess["P"]), float(guess["S"])
    m = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(y) * (nu[1:] + nu[:-1]))])
    m *= nu_bar / m[-1]
    Y0 = np.vstack(
        [ode.s_of(nu), ode.flux(nu, np.asarray(guess["nu_y"], dtype=float), P), np.asarray(guess["u"], dtype=float), m]
    )
    msgs = []
    for tol in tols:
        res = solve_bvp(
            ode.rhs, ode.bc, y.copy(), Y0.copy(), p=np.log([P, S]), tol=tol, bc_tol=tol, max_nodes=max_nodes
        )
        if res.success:
            break
        msgs.append(f"tol {tol:g}: {res.message}")
    else:
        raise ConvergenceError(
            f"solve_bvp did not converge for model {ode.model.name} at nu = {nu_bar:g}, H = {H:g}: " + "; ".join(msgs)
        )
    P, S = np.exp(res.p)
    yf = np.linspace(-0.5, 0.5, 20001)
    nuf = np.concatenate([ode.nu_of(res.sol(yf)[0]), ode.nu_of(res.y[0])])
    return BVPState(
        beta_d=float(S / P),
        P=float(P),
        S=float(S),
        nu_min=float(nuf.min()),
        nu_max=float(nuf.max()),
        y=res.x,
        nu=ode.nu_of(res.y[0]),
        nodes=int(res.x.size),
        max_residual=float(np.max(res.rms_residuals)),
        tol=float(tol),
        sol=res.sol,
    )


@dataclass
class BVPFold:
    """The fold in H of a branch by the reduced BVP: the largest (or smallest) H over the
    wall density ν(−1/2), with the state there."""

    H: float
    nu_wall: float
    beta_d: float
    solves: int  #: solve_bvp runs spent


def fold_by_wall_density(
    model: Model | str,
    nu_bar: float,
    e: float,
    guess: dict[str, Any],
    H: float,
    nu_wall: float,
    width: float,
    *,
    turn: str = "max",
    tol: float = 1e-10,
    xatol: float = 1e-9,
    max_nodes: int = 30000,
) -> BVPFold:
    """The fold of the branch through ``guess`` (as for :func:`solve_banded`, at gap ≈ H and
    wall density ≈ ``nu_wall``): the extremum (``turn`` "max" or "min") of H(ν_w), H solved
    for at each prescribed wall density ν_w ∈ [nu_wall − width, nu_wall + width] by
    solve_bvp (H a free constant, :class:`FreeGapODE`), ν_w by bounded scalar minimisation
    to ``xatol``. H is stationary there, so its error is set by solve_bvp's ``tol``, not by
    the one in ν_w. Raises ConvergenceError when a solve fails."""
    from scipy.optimize import minimize_scalar

    y = np.asarray(guess["y"], dtype=float)
    nu = np.asarray(guess["nu"], dtype=float)
    P, S = float(guess["P"]), float(guess["S"])
    ode0 = FreeGapODE(model, nu_bar, nu_wall, H, e)
    m = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(y) * (nu[1:] + nu[:-1]))])
    m *= nu_bar / m[-1]
    nu_y, u = np.asarray(guess["nu_y"], dtype=float), np.asarray(guess["u"], dtype=float)
    Y0 = np.vstack([ode0.s_of(nu), ode0.flux(nu, nu_y, P), u, m])
    last = {"x": y, "Y": Y0, "p": np.array([np.log(P), np.log(S), H])}
    count = {"solves": 0}
    sign = 1.0 if turn == "max" else -1.0

    def gap(w: float) -> tuple[float, Any]:
        ode = FreeGapODE(model, nu_bar, w, H, e)
        res = solve_bvp(ode.rhs, ode.bc, last["x"], last["Y"], p=last["p"], tol=tol, bc_tol=tol, max_nodes=max_nodes)
        count["solves"] += 1
        if not res.success:
            raise ConvergenceError(
                f"solve_bvp with H free did not converge for model {ode.model.name} at nu = {nu_bar:g}, "
                f"wall density {w:.8g}: {res.message}"
            )
        last.update(x=res.x, Y=res.y, p=res.p)
        return float(res.p[2]), res

    opt = minimize_scalar(
        lambda w: -sign * gap(w)[0],
        bounds=(nu_wall - width, nu_wall + width),
        method="bounded",
        options={"xatol": xatol},
    )
    Hf, res = gap(float(opt.x))
    return BVPFold(Hf, float(opt.x), float(np.exp(res.p[1] - res.p[0])), count["solves"])


__all__ = ["BVPFold", "BVPState", "FreeGapODE", "ReducedODE", "fold_by_wall_density", "solve_banded"]

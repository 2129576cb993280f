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

    def _laws(self, nu: np.ndarray, P: float, S: float) -> tuple[ReducedSteady, np.ndarray]:
        """The laws on the reduced state and dT/dν at ν."""
        red = reduced_steady(self.model, nu, P, S, self.H, self.e)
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
        s, qh, _u, _m = Y
        P, S = np.exp(p[0]), np.exp(p[1])
        nu = self.nu_of(s)
        red, dT = self._laws(nu, P, S)
        nu_y = qh * self.D0 / (red.laws.kappa * dT)
        dnu_ds = self.nu_lim / (4.0 * np.cosh(0.5 * s) ** 2)  # ν(1 − ν/ν_lim), no cancellation
        source = (red.laws.D - red.laws.mu * red.u_y**2) / self.D0
        return np.vstack([nu_y / dnu_ds, source, red.u_y, nu])

    def bc(self, ya: np.ndarray, yb: np.ndarray, p: np.ndarray) -> np.ndarray:
        return np.array([ya[1], yb[1], ya[2] + 0.5, yb[2] - 0.5, ya[3], yb[3] - self.nu_bar])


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


__all__ = ["BVPState", "ReducedODE", "solve_banded"]

"""Independent route to banded steady states: the reduced boundary-value problem by
:func:`scipy.integrate.solve_bvp` (collocation, 4th order, adaptive mesh), written
from the numpy backend of the models. It shares no code with the FEM route beyond
the constitutive functions f_i and their derivatives
(:func:`fem_band.physics.models.coefficients_and_derivatives`).

The reduced problem (docs/physics.md §6 with the first integrals p = P, μ u' = S):
T = P/f1(ν), and with the heat flux q = κ T' as the second unknown,

    s' = ν' / (ν (1 − ν/ν_lim)),   ν' = −q f1² / (κ P f1'(ν))     (ν = ν_lim sigmoid(s))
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
from fem_band.physics.models import Model, coefficients_and_derivatives, get_model
from fem_band.physics.uniform import temperature


class ReducedODE:
    """The reduced steady problem of one model at (ν̄, H, e) as a first-order system."""

    def __init__(self, model: Model | str, nu_bar: float, H: float, e: float):
        self.model = get_model(model)
        self.nu_bar, self.H, self.e = float(nu_bar), float(H), float(e)
        self.nu_lim = float(self.model.nu_limit)
        T0 = float(temperature(self.model, self.nu_bar, self.H, self.e))
        f5 = float(self.model.f5(self.nu_bar, self.e))
        self.D0 = self.H * f5 * T0**1.5

    def nu_of(self, s: np.ndarray) -> np.ndarray:
        return self.nu_lim / (1.0 + np.exp(-np.asarray(s, dtype=float)))

    def s_of(self, nu: np.ndarray) -> np.ndarray:
        x = np.asarray(nu, dtype=float) / self.nu_lim
        return np.log(x / (1.0 - x))

    def _laws(self, nu: np.ndarray, P: float) -> dict[str, np.ndarray]:
        f, df = coefficients_and_derivatives(self.model, nu, self.e)
        T = P / f[0]
        sT = np.sqrt(T)
        return {
            "f1": f[0],
            "df1": df[0],
            "T": T,
            "mu": f[1] * sT / self.H,
            "kappa": f[3] * sT / self.H,
            "D": self.H * f[4] * T * sT,
        }

    def flux(self, nu: np.ndarray, nu_y: np.ndarray, P: float) -> np.ndarray:
        """q/D0 = κ T'/D0 of a profile ν(y) with slope ν_y (T = P/f1(ν))."""
        c = self._laws(nu, P)
        return -c["kappa"] * P * c["df1"] * nu_y / (c["f1"] ** 2 * self.D0)

    def source(self, nu: np.ndarray, P: float, S: float) -> np.ndarray:
        """q'/D0 = (D − S²/μ)/D0: the energy balance's right-hand side."""
        c = self._laws(nu, P)
        return (c["D"] - S**2 / c["mu"]) / self.D0

    def rhs(self, y: np.ndarray, Y: np.ndarray, p: np.ndarray) -> np.ndarray:
        s, qh, _u, _m = Y
        P, S = np.exp(p[0]), np.exp(p[1])
        nu = self.nu_of(s)
        c = self._laws(nu, P)
        nu_y = -qh * self.D0 * c["f1"] ** 2 / (c["kappa"] * P * c["df1"])
        dnu_ds = self.nu_lim / (4.0 * np.cosh(0.5 * s) ** 2)  # ν(1 − ν/ν_lim), no cancellation
        return np.vstack([nu_y / dnu_ds, (c["D"] - S**2 / c["mu"]) / self.D0, S / c["mu"], nu])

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

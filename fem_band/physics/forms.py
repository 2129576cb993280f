"""The nonlinear residual of docs/physics.md §1, written once in UFL (docs/physics.md §8).

Everything else in the FEM engine derives from :func:`residual`:

* the steady problem is the residual with zero rates;
* the linear stability operator about any base state (uniform or banded) is
  its Gateaux derivative in the fields, ``ufl.derivative``;
* the generalised eigenproblem's B matrix is its derivative in the rates
  (the time-derivative terms).

Weak form on y ∈ [−1/2, 1/2], x-invariant fields (ν, u, v, T), tests (q, w, z, s):

    mass     ∫ ν_t q − ν v q_y                                   = 0
    x-mom.   ∫ ν (u_t + v u_y) w + μ u_y w_y                      = 0
    y-mom.   ∫ ν (v_t + v v_y) z − (p − (ζ + μ) v_y) z_y          = 0
    energy   ∫ ν (T_t + v T_y) s + κ T_y s_y
               − (μ u_y² − p v_y + (ζ + μ) v_y² − D) s             = 0

with p = f1 T, μ = f2 √T/H, ζ = f3 √T/H, κ = f4 √T/H, D = H f5 T^{3/2}.
Boundary terms vanish: v = 0 and w = z = 0 at the walls (no slip), κ T_y = 0
(adiabatic walls). Testing the mass equation with q = 1 gives d/dt ∫ν = 0
exactly, the discrete form of mass conservation.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import ufl

from fem_band.physics.models import UFL, Model
from fem_band.physics.transport import reduced_steady, transport_laws


def transport(model: Model, nu: Any, T: Any, H: Any, e: Any) -> dict[str, Any]:
    """UFL expressions of p, μ, ζ, κ, D for fields ν, T (docs/physics.md §2;
    :func:`fem_band.physics.transport.transport_laws` with the UFL backend)."""
    return transport_laws(model, nu, T, H, e, UFL).as_dict()


def residual(
    model: Model,
    fields: Sequence[Any],
    rates: Sequence[Any] | None,
    tests: Sequence[Any],
    H: Any,
    e: Any,
    quadrature_degree: int | None = None,
) -> ufl.Form:
    """The residual form of the four balance equations.

    ``fields`` = (ν, u, v, T) and ``rates`` = their time derivatives (None for
    the steady problem) are UFL expressions (components of a Function, or
    transformed variables such as ν = ν_max·sigmoid(s)); ``tests`` = (q, w, z, s).
    ``H`` and ``e`` are typically ``fem.Constant`` so forms compile once.
    ``quadrature_degree``: the constitutive functions are not polynomials, and
    UFL's estimate for them is absurdly high (~17 p); pass an explicit degree
    (the solvers use 3p + 2, exact for a uniform base state and converged for
    smooth banded ones).
    """
    nu, u, v, T = fields
    q, w, z, s = tests
    if rates is None:
        nu_t = u_t = v_t = T_t = 0
    else:
        nu_t, u_t, v_t, T_t = rates
    c = transport(model, nu, T, H, e)
    p, mu, zeta, kappa, D = c["p"], c["mu"], c["zeta"], c["kappa"], c["D"]
    u_y, v_y, T_y = u.dx(0), v.dx(0), T.dx(0)
    dx = ufl.dx if quadrature_degree is None else ufl.dx(metadata={"quadrature_degree": int(quadrature_degree)})
    F = (nu_t * q - nu * v * q.dx(0)) * dx
    F += (nu * (u_t + v * u_y) * w + mu * u_y * w.dx(0)) * dx
    F += (nu * (v_t + v * v_y) * z - (p - (zeta + mu) * v_y) * z.dx(0)) * dx
    F += (
        nu * (T_t + v * T_y) * s + kappa * T_y * s.dx(0) - (mu * u_y**2 - p * v_y + (zeta + mu) * v_y**2 - D) * s
    ) * dx
    return F


def stability_forms(
    model: Model, U0: Any, H: Any, e: Any, quadrature_degree: int | None = None
) -> tuple[ufl.Form, ufl.Form]:
    """Bilinear forms (a, b) of the eigenproblem a(X, W) = ω b(X, W) about the
    steady base state ``U0`` (a Function with components ν, u, v, T).

    With U = U0 + X e^{ωt}: F(U0 + X, ω X) ≈ dF/dU·X + ω dF/dU_t·X = 0, so
    a = −dF/dU and b = dF/dU_t, both by ``ufl.derivative`` of the one residual.
    """
    from dolfinx import fem

    V = U0.function_space
    W = ufl.TestFunction(V)
    X = ufl.TrialFunction(V)
    # The rates are a coefficient so that b is a derivative too; a steady base
    # state has zero rates, substituted once b and a are formed.
    Udot = fem.Function(V, name="rates")
    F = residual(
        model, [U0[i] for i in range(4)], [Udot[i] for i in range(4)], [W[i] for i in range(4)], H, e, quadrature_degree
    )
    a = -ufl.derivative(F, U0, X)
    b = ufl.derivative(F, Udot, X)
    zero = ufl.as_vector([0.0] * 4)
    a = ufl.replace(a, {Udot: zero})
    return a, b


def steady_reduced_residual(
    model: Model,
    nu: Any,
    P: Any,
    S: Any,
    test: Any,
    H: Any,
    e: Any,
    quadrature_degree: int | None = None,
) -> ufl.Form:
    """The steady energy row of :func:`residual` on the reduced state of docs/physics.md §6.

    With v = 0 the steady momentum rows say p = P and μ u' = S are constants of
    the gap; eliminating them (T = P/f1(ν), u' = S/μ,
    :func:`fem_band.physics.transport.reduced_steady`) leaves, for every test r,

        ∫ κ T' r' − (μ u'² − D) r dy = 0,

    the energy row of :func:`residual` with ν_t = T_t = v = 0 (zero heat flux at
    the walls is natural). ``nu`` is a UFL expression of the unknown (e.g.
    ν = ν_max·sigmoid(s)); ``P``, ``S``, ``H``, ``e`` are UFL expressions or
    Constants (Functions when they are unknowns to differentiate in).
    """
    red = reduced_steady(model, nu, P, S, H, e, UFL)
    kappa, mu, D = red.laws.kappa, red.laws.mu, red.laws.D
    dx = ufl.dx if quadrature_degree is None else ufl.dx(metadata={"quadrature_degree": int(quadrature_degree)})
    return (kappa * red.T.dx(0) * test.dx(0) - (mu * red.u_y**2 - D) * test) * dx


__all__ = ["residual", "stability_forms", "steady_reduced_residual", "transport"]

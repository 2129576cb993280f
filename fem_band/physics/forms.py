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

Streamwise variation (docs/physics.md §1 in two dimensions). With the optional
``x`` slots (:class:`XDerivatives`: ∂/∂x of each field and ∂²/∂x² of u, v, T)
the same residual is the full 2D balance, weak in y and strong in x (the x
direction is never integrated by parts: the fluxes' x-derivatives are built by
the chain rule from the slots, c_x = ∂c/∂ν ν_x + ∂c/∂T T_x by ``ufl.diff``,
and ∂_y of a slot is its ``.dx(0)``). With P = (p − ζ∇·u)I − 2μS, S the 2D
deviatoric rate of strain, i.e. P_xx = p − (ζ+μ)u_x − (ζ−μ)v_y,
P_yy = p − (ζ+μ)v_y − (ζ−μ)u_x, P_xy = −μ(u_y + v_x), the added terms are

    mass     + ∂x(ν u) q
    x-mom.   + ν u u_x w + ∂x(P_xx) w + μ v_x w_y
    y-mom.   + ν u v_x z + ∂x(P_xy) z + (ζ − μ) u_x z_y
    energy   + ν u T_x s − ∂x(κ T_x) s
               + (p u_x − (ζ+μ)u_x² − 2(ζ−μ)u_x v_y − 2μ u_y v_x − μ v_x²) s

(the last line completes P:∇u). Without the slots these terms are absent and
the form is, expression for expression, the y-only one above.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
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
    x: XDerivatives | None = None,
) -> ufl.Form:
    """The residual form of the four balance equations.

    ``fields`` = (ν, u, v, T) and ``rates`` = their time derivatives (None for
    the steady problem) are UFL expressions (components of a Function, or
    transformed variables such as ν = ν_max·sigmoid(s)); ``tests`` = (q, w, z, s).
    ``H`` and ``e`` are typically ``fem.Constant`` so forms compile once.
    ``quadrature_degree``: the constitutive functions are not polynomials, and
    UFL's estimate for them is absurdly high (~17 p); pass an explicit degree
    (the solvers use 3p + 2, exact for a uniform base state and converged for
    smooth banded ones). ``x``: the x-derivative slots of the 2D equations
    (module docstring); None is the x-invariant problem.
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
    if x is not None:
        F += _streamwise_terms(model, fields, tests, H, e, c, x) * dx
    return F


@dataclass(frozen=True)
class XDerivatives:
    """The x-derivative slots of :func:`residual`: ``first`` = (ν_x, u_x, v_x, T_x),
    ``second`` = (ν_xx, u_xx, v_xx, T_xx) (ν_xx is not used: no flux differentiates
    ν_x in x). UFL expressions whose y-derivative ``.dx(0)`` is the mixed one
    (e.g. components of Functions). For a mode X̂(y) e^{i k x} about an
    x-invariant base they are the directions i k X and −k² X of ``ufl.derivative``."""

    first: Sequence[Any]
    second: Sequence[Any]


def _streamwise_terms(
    model: Model, fields: Sequence[Any], tests: Sequence[Any], H: Any, e: Any, c: dict[str, Any], x: XDerivatives
) -> Any:
    """The integrand the x-derivatives add to :func:`residual` (module docstring)."""
    nu, u, v, T = fields
    q, w, z, s = tests
    nu_x, u_x, v_x, T_x = x.first
    _, u_xx, v_xx, T_xx = x.second
    p, mu, zeta, kappa = c["p"], c["mu"], c["zeta"], c["kappa"]
    u_y, v_y = u.dx(0), v.dx(0)
    # x-derivatives of the transport coefficients by the chain rule in (ν, T)
    nu_v, T_v = ufl.variable(nu), ufl.variable(T)
    cv = transport(model, nu_v, T_v, H, e)
    p_x, mu_x, zeta_x, kappa_x = (
        ufl.diff(cv[k], nu_v) * nu_x + ufl.diff(cv[k], T_v) * T_x for k in ("p", "mu", "zeta", "kappa")
    )
    Pxx_x = p_x - (zeta_x + mu_x) * u_x - (zeta + mu) * u_xx - (zeta_x - mu_x) * v_y - (zeta - mu) * v_x.dx(0)
    Pxy_x = -mu_x * (u_y + v_x) - mu * (u_x.dx(0) + v_xx)
    work = p * u_x - (zeta + mu) * u_x**2 - 2 * (zeta - mu) * u_x * v_y - 2 * mu * u_y * v_x - mu * v_x**2
    return (
        (nu_x * u + nu * u_x) * q
        + (nu * u * u_x + Pxx_x) * w
        + mu * v_x * w.dx(0)
        + (nu * u * v_x + Pxy_x) * z
        + (zeta - mu) * u_x * z.dx(0)
        + (nu * u * T_x - kappa_x * T_x - kappa * T_xx + work) * s
    )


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


def stability_forms_kx(
    model: Model, U0: Any, H: Any, e: Any, quadrature_degree: int | None = None
) -> tuple[ufl.Form, ufl.Form, ufl.Form, ufl.Form]:
    """Real bilinear forms (a0, a1, a2, b) of the eigenproblem for perturbations
    X̂(y) e^{i k x + ω t} about the x-invariant steady base state ``U0``:

        (a0 + i k a1 − k² a2)(X, W) = ω b(X, W).

    The 2D residual (``x`` slots as Functions Uₓ, Uₓₓ) is differentiated by
    ``ufl.derivative`` at Uₓ = Uₓₓ = 0 in the directions X (fields), i k X (Uₓ)
    and −k² X (Uₓₓ): a_j = −∂F/∂(slot j)·X, b = ∂F/∂U_t·X. a0 and b are the
    y-only pair of :func:`stability_forms`.
    """
    from dolfinx import fem

    V = U0.function_space
    W = ufl.TestFunction(V)
    X = ufl.TrialFunction(V)
    Udot = fem.Function(V, name="rates")
    Ux = fem.Function(V, name="d_dx")
    Uxx = fem.Function(V, name="d2_dx2")
    slots = XDerivatives([Ux[i] for i in range(4)], [Uxx[i] for i in range(4)])
    F = residual(
        model,
        [U0[i] for i in range(4)],
        [Udot[i] for i in range(4)],
        [W[i] for i in range(4)],
        H,
        e,
        quadrature_degree,
        x=slots,
    )
    zero = ufl.as_vector([0.0] * 4)
    base = {Udot: zero, Ux: zero, Uxx: zero}
    forms = (
        -ufl.derivative(F, U0, X),
        -ufl.derivative(F, Ux, X),
        -ufl.derivative(F, Uxx, X),
        ufl.derivative(F, Udot, X),
    )
    a0, a1, a2, b = (ufl.replace(f, base) for f in forms)
    return a0, a1, a2, b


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


__all__ = ["XDerivatives", "residual", "stability_forms", "stability_forms_kx", "steady_reduced_residual", "transport"]

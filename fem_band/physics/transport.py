"""The scaled transport laws and the linear coefficients of uniform shear, written once.

docs/physics.md §2: with the five functions f1..f5 of the constitutive library,

    p = f1 T,   μ = f2 √T / H,   ζ = f3 √T / H,   κ = f4 √T / H,   D = H f5 T^{3/2}.

:func:`transport_laws` evaluates them for numpy arrays (real or complex) and for
UFL expressions through the xp backend of :mod:`.models`; every other module
(the UFL residual, the three spectral routes, the steady solver, its numpy
evaluator, the BVP check and the Dedalus peer's input) takes them from here.
Their ν- and T-derivatives (:func:`transport_derivatives`) are complex steps
through the same numpy code: exact to rounding, and never written by hand.

Uniform shear (docs/physics.md §4) has T0 = τ/H² with τ = f2/f5
(:func:`uniform_temperature`, the one place T0 is formed). The coefficients of
the linearised equations about it (docs/physics.md §5) are
:class:`UniformCoefficients` at a gap H, and, in the scaled unknowns
φ = ν', U = H u', V = H v', θ = T'/T0 with rows (mass ×1, momentum ×H,
energy ×1/T0) and D̃ = H⁻¹ d/dy, the H-free :class:`LinearCoefficients`:

    mass      ω φ          = −ν0 D̃V
    x-mom.    ν0 (ω U + V) = D̃(mu D̃U + mu_nu φ + mu_theta θ)
    y-mom.    ν0 ω V       = −D̃(p_nu φ + p_theta θ) + visc D̃²V
    energy    ν0 ω θ       = kappa D̃²θ + src_nu φ + src_theta θ + work_u D̃U − work_v D̃V

Each of these is a coefficient of the gap H = 1 (where T0 = τ): the scaling is
exact, so the eigenvalues depend on H only through D̃, i.e. k/H
(docs/physics.md §5). The analytical quartic, its large-H expansions and the
Chebyshev route all read them from :func:`linear_coefficients`.

The steady banded problem (docs/physics.md §6) eliminates T = P/f1(ν) and
u' = S/μ by its first integrals p = P, μ u' = S; :func:`reduced_steady` gives
the laws on that reduced state, for numpy and UFL alike.

Every function here takes a resolved :class:`~fem_band.physics.models.Model`: names
are resolved once, at the entry (``get_model``), and the model is passed inward.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from fem_band.physics.models import _CSTEP, NUMPY, Model

#: names of the transport laws, in docs/physics.md §2's order
LAWS: tuple[str, ...] = ("p", "mu", "zeta", "kappa", "D")


@dataclass(frozen=True)
class TransportLaws:
    """p, μ, ζ, κ, D at one state (numpy arrays or UFL expressions)."""

    p: Any
    mu: Any
    zeta: Any
    kappa: Any
    D: Any

    def as_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in LAWS}


def transport_laws(model: Model, nu: Any, T: Any, H: Any, e: Any, xp: Any = NUMPY) -> TransportLaws:
    """The scaled transport laws of docs/physics.md §2 at density ν and temperature T.

    ``xp`` is :data:`~fem_band.physics.models.NUMPY` (arrays, also complex, for
    complex-step derivatives) or :data:`~fem_band.physics.models.UFL` (``nu``,
    ``T``, ``H``, ``e`` UFL expressions or Constants): one code path for both.
    """
    f1, f2, f3, f4, f5 = model.coefficients(nu, e, xp)
    sT = xp.sqrt(T)
    return TransportLaws(p=f1 * T, mu=f2 * sT / H, zeta=f3 * sT / H, kappa=f4 * sT / H, D=H * f5 * T * sT)


@dataclass(frozen=True)
class TransportDerivatives:
    """The laws at (ν, T) and their partial derivatives ∂/∂ν (at fixed T) and ∂/∂T (at fixed ν)."""

    value: TransportLaws
    d_nu: TransportLaws
    d_T: TransportLaws


def _real_imag(laws: TransportLaws, shape: tuple[int, ...]) -> tuple[TransportLaws, TransportLaws]:
    parts = {k: np.broadcast_to(np.asarray(v, dtype=complex), shape) for k, v in laws.as_dict().items()}
    re = TransportLaws(**{k: np.real(v).copy() for k, v in parts.items()})
    im = TransportLaws(**{k: np.imag(v) / _CSTEP for k, v in parts.items()})
    return re, im


def transport_derivatives(model: Model, nu: Any, T: Any, H: Any, e: float) -> TransportDerivatives:
    """The numpy laws and their ν- and T-derivatives, each by one complex step
    through :func:`transport_laws` (exact to rounding: no cancellation)."""
    nu = np.asarray(nu, dtype=float)
    T = np.asarray(T, dtype=float)
    H = np.asarray(H, dtype=float)
    shape = np.broadcast_shapes(nu.shape, T.shape, H.shape)
    value, d_nu = _real_imag(transport_laws(model, nu + 1j * _CSTEP, T, H, e), shape)
    _, d_T = _real_imag(transport_laws(model, nu, T + 1j * _CSTEP, H, e), shape)
    return TransportDerivatives(value, d_nu, d_T)


# ------------------------------------------------------------- uniform shear
def uniform_temperature(model: Model, nu: Any, H: Any, e: Any) -> Any:
    """T0 = f2/(f5 H²) of uniform shear (docs/physics.md §4): the energy balance
    μ0 · 1² = D0 at shear rate 1. numpy (real or complex ν)."""
    return model.f2(nu, e, NUMPY) / (model.f5(nu, e, NUMPY) * np.asarray(H, dtype=float) ** 2)


@dataclass(frozen=True)
class UniformCoefficients:
    """Transport coefficients of uniform shear at gap H and their ν-, T-derivatives
    (docs/physics.md §5's linearisation; arrays broadcast over ν and H).

    The field names are also the keys of :meth:`as_dict`, the input of the
    Dedalus peer."""

    nu: np.ndarray
    T0: np.ndarray
    p: np.ndarray
    p_nu: np.ndarray
    p_T: np.ndarray
    mu: np.ndarray
    mu_nu: np.ndarray
    mu_T: np.ndarray
    zeta: np.ndarray
    kappa: np.ndarray
    D_nu: np.ndarray
    D_T: np.ndarray

    def as_dict(self) -> dict[str, np.ndarray]:
        return asdict(self)


def uniform_coefficients(model: Model, nu: Any, H: Any, e: float) -> UniformCoefficients:
    """:class:`UniformCoefficients` of uniform shear of ``model`` at (ν, H, e)."""
    nu, H = np.broadcast_arrays(np.asarray(nu, dtype=float), np.asarray(H, dtype=float))
    T0 = np.asarray(uniform_temperature(model, nu, H, e), dtype=float)
    d = transport_derivatives(model, nu, T0, H, e)
    v, dn, dT = d.value, d.d_nu, d.d_T
    return UniformCoefficients(
        nu=nu.copy(),
        T0=T0,
        p=v.p,
        p_nu=dn.p,
        p_T=dT.p,
        mu=v.mu,
        mu_nu=dn.mu,
        mu_T=dT.mu,
        zeta=v.zeta,
        kappa=v.kappa,
        D_nu=dn.D,
        D_T=dT.D,
    )


@dataclass(frozen=True)
class LinearCoefficients:
    """H-free coefficients of the linearised equations in the scaled unknowns
    (the equations are in the module docstring); arrays over ν.

    ``tau`` = T0 H² = f2/f5 and ``dtau_dnu`` its derivative (the mass mode's
    T'/ν' is dτ/dν / H²)."""

    nu0: np.ndarray
    tau: np.ndarray
    dtau_dnu: np.ndarray
    mu: np.ndarray  #: μ0 H²
    mu_nu: np.ndarray  #: μ_ν H²
    mu_theta: np.ndarray  #: μ_T T0 H²
    p_nu: np.ndarray  #: p_ν H²
    p_theta: np.ndarray  #: p_T T0 H²
    visc: np.ndarray  #: (ζ0 + μ0) H²
    kappa: np.ndarray  #: κ0 H²
    src_nu: np.ndarray  #: (μ_ν − D_ν)/T0
    src_theta: np.ndarray  #: μ_T − D_T
    work_u: np.ndarray  #: 2 μ0/T0
    work_v: np.ndarray  #: p0/T0


def linear_coefficients(model: Model, nu: Any, e: float) -> LinearCoefficients:
    """:class:`LinearCoefficients` of uniform shear of ``model`` at (ν, e): the
    coefficients of the gap H = 1, where T0 = τ."""
    nu = np.asarray(nu, dtype=float)
    c = uniform_coefficients(model, nu, 1.0, e)
    tau = c.T0
    dtau = np.imag(np.asarray(uniform_temperature(model, nu + 1j * _CSTEP, 1.0, e), dtype=complex)) / _CSTEP
    return LinearCoefficients(
        nu0=c.nu,
        tau=tau,
        dtau_dnu=dtau,
        mu=c.mu,
        mu_nu=c.mu_nu,
        mu_theta=c.mu_T * tau,
        p_nu=c.p_nu,
        p_theta=c.p_T * tau,
        visc=c.zeta + c.mu,
        kappa=c.kappa,
        src_nu=(c.mu_nu - c.D_nu) / tau,
        src_theta=c.mu_T - c.D_T,
        work_u=2.0 * c.mu / tau,
        work_v=c.p / tau,
    )


# ------------------------------------------------------- steady banded states
@dataclass(frozen=True)
class ReducedSteady:
    """The laws on a steady state with v = 0 and the first integrals p = P,
    μ u' = S eliminated (docs/physics.md §6): T = P/f1(ν), u' = S/μ."""

    T: Any
    laws: TransportLaws
    u_y: Any


def reduced_steady(model: Model, nu: Any, P: Any, S: Any, H: Any, e: Any, xp: Any = NUMPY) -> ReducedSteady:
    """:class:`ReducedSteady` at density ν for the constants P (pressure) and S
    (shear stress); numpy or UFL (``xp``)."""
    T = P / model.f1(nu, e, xp)
    laws = transport_laws(model, nu, T, H, e, xp)
    return ReducedSteady(T=T, laws=laws, u_y=S / laws.mu)


def reduced_temperature_slope(model: Model, nu: Any, P: Any, e: float) -> np.ndarray:
    """dT/dν = −P f1'/f1² of T = P/f1(ν) (numpy, complex step): the heat flux of a
    reduced steady state is q = κ T' = κ (dT/dν) ν'."""
    z = np.asarray(nu, dtype=float) + 1j * _CSTEP
    return np.imag(np.asarray(P / model.f1(z, e, NUMPY), dtype=complex)) / _CSTEP


__all__ = [
    "LAWS",
    "LinearCoefficients",
    "ReducedSteady",
    "TransportDerivatives",
    "TransportLaws",
    "UniformCoefficients",
    "linear_coefficients",
    "reduced_steady",
    "reduced_temperature_slope",
    "transport_derivatives",
    "transport_laws",
    "uniform_coefficients",
    "uniform_temperature",
]

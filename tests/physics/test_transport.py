"""The transport laws and the linear coefficients of uniform shear (physics/transport.py).

Truth: the UFL backend evaluated by dolfinx (numpy and UFL agree), central finite
differences (complex-step derivatives), the uniform state's energy balance
μ0·1² = D0 (T0), closed forms of the scaled coefficients and the exact H-scaling.
The UFL test skips where dolfinx is absent; the rest is numpy only.
"""

from __future__ import annotations

import numpy as np
import pytest

from fem_band.physics.models import Model, get_model, model_names
from fem_band.physics.transport import (
    LAWS,
    linear_coefficients,
    reduced_steady,
    reduced_temperature_slope,
    transport_derivatives,
    transport_laws,
    uniform_coefficients,
    uniform_temperature,
)

#: one model of every kind: Henderson (A), merging function (B), viscosity divergence (C),
#: piecewise χ (Torquato), ultra-dense (E), dilute limit (A0)
KINDS = ("A", "B", "C", "A_torquato", "E", "A0")
E = 0.9


def _densities(model: Model | str, k: int = 7) -> np.ndarray:
    lim = get_model(model).nu_limit
    return np.linspace(0.05, 0.95, k) * lim


# the transport laws take a resolved model (names are resolved once, at the entry)
@pytest.mark.parametrize("model", [get_model(k) for k in KINDS], ids=KINDS)
def test_numpy_and_ufl_laws_agree(model: Model) -> None:
    """The UFL backend, compiled and assembled by dolfinx with ν and T piecewise constant
    (DG0, 24 cells of a unit-length mesh, ν across the whole density range, through
    ν_f = 0.7 where Torquato's χ switches branch), gives the numpy values cell by cell
    to 1e-13 relative (∫ law · w over a cell of length h is h · law exactly)."""
    pytest.importorskip("dolfinx")
    import ufl

    from fem_band.core.compat import MPI, PETSc, dolfinx
    from fem_band.physics.models import UFL

    fem = dolfinx.fem
    ncell = 24
    msh = dolfinx.mesh.create_interval(MPI.COMM_SELF, ncell, [0.0, 1.0])
    Q = fem.functionspace(msh, ("DG", 0))
    nu, T = fem.Function(Q), fem.Function(Q)
    lim = get_model(model).nu_limit
    nu.x.array[:] = lim * np.linspace(0.02, 0.98, nu.x.array.size)
    T.x.array[:] = 1e-3 * (0.5 + np.linspace(0.0, 1.0, T.x.array.size) ** 2)
    H = fem.Constant(msh, PETSc.ScalarType(37.0))
    e = fem.Constant(msh, PETSc.ScalarType(E))
    laws = transport_laws(model, nu, T, H, e, UFL)
    w = ufl.TestFunction(fem.functionspace(msh, ("DG", 0, (len(LAWS),))))
    form = ufl.inner(ufl.as_vector([getattr(laws, k) for k in LAWS]), w) * ufl.dx(metadata={"quadrature_degree": 0})
    vals = fem.assemble_vector(fem.form(form)).array.reshape(-1, len(LAWS)) * ncell
    ref = transport_laws(model, nu.x.array, T.x.array, 37.0, E)
    for i, k in enumerate(LAWS):
        want = np.broadcast_to(np.asarray(getattr(ref, k), dtype=float), nu.x.array.shape)
        np.testing.assert_allclose(vals[:, i], want, rtol=1e-13, atol=0.0, err_msg=k)


@pytest.mark.parametrize("model", [get_model(k) for k in KINDS], ids=KINDS)
def test_derivatives_match_central_differences(model: Model) -> None:
    """∂/∂ν and ∂/∂T by complex step agree with central differences (step 1e-5 of the
    distance to the nearest singularity, ν = 0 or the limit density: truncation ~1e-10,
    rounding ~1e-11) to 1e-8 relative of each law's scale."""
    nu = _densities(model)
    T = 2e-3 * (1.0 + nu)
    H = 25.0
    d = transport_derivatives(model, nu, T, H, E)
    hn, hT = 1e-5 * np.minimum(nu, get_model(model).nu_limit - nu), 1e-5 * T
    up_n, dn_n = transport_laws(model, nu + hn, T, H, E), transport_laws(model, nu - hn, T, H, E)
    up_T, dn_T = transport_laws(model, nu, T + hT, H, E), transport_laws(model, nu, T - hT, H, E)
    for k in LAWS:
        value = np.asarray(getattr(d.value, k))
        # the real part of the complex evaluation is the real evaluation up to the
        # rounding of complex division (a few ulp)
        np.testing.assert_allclose(value, np.asarray(getattr(transport_laws(model, nu, T, H, E), k)), rtol=4e-15)
        fd_nu = (np.asarray(getattr(up_n, k)) - np.asarray(getattr(dn_n, k))) / (2 * hn)
        fd_T = (np.asarray(getattr(up_T, k)) - np.asarray(getattr(dn_T, k))) / (2 * hT)
        scale_nu = np.abs(value) / nu + np.abs(fd_nu)
        scale_T = np.abs(value) / T
        assert np.all(np.abs(getattr(d.d_nu, k) - fd_nu) <= 1e-8 * scale_nu), k
        assert np.all(np.abs(getattr(d.d_T, k) - fd_T) <= 1e-8 * scale_T), k


def test_temperature_derivatives_are_the_power_laws() -> None:
    """p ∝ T, μ, ζ, κ ∝ √T, D ∝ T^{3/2}: T ∂X/∂T = (1, ½, ½, ½, 3/2) X to rounding
    (a few ulp: complex square root and products)."""
    nu = _densities("A")
    T = 3e-4 * (1.0 + nu)
    d = transport_derivatives(get_model("A"), nu, T, 12.0, E)
    for k, power in zip(LAWS, (1.0, 0.5, 0.5, 0.5, 1.5)):
        v = np.asarray(getattr(d.value, k))
        np.testing.assert_allclose(T * getattr(d.d_T, k), power * v, rtol=2e-15, atol=1e-300, err_msg=k)


@pytest.mark.parametrize("model", [get_model(k) for k in model_names()], ids=model_names())
def test_T0_makes_the_uniform_energy_balance_vanish(model: Model) -> None:
    """At T0, uniform shear (shear rate 1) heats as much as it dissipates: μ0 = D0,
    for every registered model, at gaps from 1 to 1e5; and T0 ∝ 1/H²."""
    nu = _densities(model)
    for H in (1.0, 50.0, 1e5):
        T0 = uniform_temperature(model, nu, H, E)
        laws = transport_laws(model, nu, T0, H, E)
        assert np.all(np.abs(laws.mu * 1.0**2 - laws.D) <= 4e-16 * np.abs(laws.D)), H
    np.testing.assert_allclose(
        4.0 * uniform_temperature(model, nu, 100.0, E), uniform_temperature(model, nu, 50.0, E), rtol=1e-15
    )


def test_uniform_coefficients_scale_exactly_with_H() -> None:
    """Every coefficient of uniform shear scales like H⁻² except p_T, μ_T, D_T (H⁰): the
    gap-H coefficients times those powers are the H = 1 ones, at H = 10 and 1e6."""
    nu = _densities("A")
    one = uniform_coefficients(get_model("A"), nu, 1.0, E).as_dict()
    for H in (10.0, 1e6):
        at = uniform_coefficients(get_model("A"), nu, H, E).as_dict()
        for k, v in at.items():
            power = 0 if k in ("nu", "p_T", "mu_T", "D_T") else 2
            np.testing.assert_allclose(v * H**power, one[k], rtol=2e-15, err_msg=k)


def test_linear_coefficients_closed_forms() -> None:
    """The H-free coefficients in closed form: μ_T − D_T = −√(f2 f5), p0/T0 = f1,
    κ0 H² = f4 √(f2/f5), 2μ0/T0 = 2 f2/√τ, τ = f2/f5, and dτ/dν by central differences."""
    m = get_model("A")
    nu = _densities("A")
    L = linear_coefficients(m, nu, E)
    f1, f2, f3, f4, f5 = (np.asarray(f) for f in m.coefficients(nu, E))
    tau = f2 / f5
    np.testing.assert_allclose(L.tau, tau, rtol=1e-15)
    np.testing.assert_allclose(L.src_theta, -np.sqrt(f2 * f5), rtol=1e-14)
    np.testing.assert_allclose(L.work_v, f1, rtol=1e-14)
    np.testing.assert_allclose(L.kappa, f4 * np.sqrt(tau), rtol=1e-14)
    np.testing.assert_allclose(L.work_u, 2.0 * f2 / np.sqrt(tau), rtol=1e-14)
    np.testing.assert_allclose(L.visc, (f2 + f3) * np.sqrt(tau), rtol=1e-14)
    np.testing.assert_allclose(L.mu_theta, 0.5 * f2 * np.sqrt(tau), rtol=1e-14)
    np.testing.assert_allclose(L.p_theta, f1 * tau, rtol=1e-14)
    h = 1e-5 * np.minimum(nu, m.nu_limit - nu)
    fd = (uniform_temperature(m, nu + h, 1.0, E) - uniform_temperature(m, nu - h, 1.0, E)) / (2 * h)
    np.testing.assert_allclose(L.dtau_dnu, fd, rtol=1e-8)


def test_reduced_steady_state_keeps_its_first_integrals() -> None:
    """T = P/f1(ν), u' = S/μ: p = P and μ u' = S at every density, to rounding; and
    dT/dν = −P f1'/f1² by central differences."""
    m = get_model("C")
    nu = _densities("C", 11)
    P, S, H = 3.2e-4, 7.0e-5, 40.0
    red = reduced_steady(m, nu, P, S, H, E)
    np.testing.assert_allclose(red.laws.p, P, rtol=2e-16)
    np.testing.assert_allclose(red.laws.mu * red.u_y, S, rtol=4e-16)
    h = 1e-5 * np.minimum(nu, m.nu_limit - nu)
    fd = (reduced_steady(m, nu + h, P, S, H, E).T - reduced_steady(m, nu - h, P, S, H, E).T) / (2 * h)
    np.testing.assert_allclose(reduced_temperature_slope(m, nu, P, E), fd, rtol=1e-8)

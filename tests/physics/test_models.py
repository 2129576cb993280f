"""Constitutive library: closed forms, limits, numpy = UFL, complex-step derivatives."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fem_band.core.errors import InputError
from fem_band.physics.models import (
    NU_M,
    NU_MU,
    NU_R,
    NUMPY,
    UFL,
    chi_henderson,
    chi_torquato,
    coefficients_and_derivatives,
    get_model,
    model_names,
)
from fem_band.physics.uniform import beta_d

REQUIRED = [
    "A",
    "A0",
    "Ad",
    "Bp",
    "Bpd",
    "Bk",
    "Bkd",
    "B",
    "Bd",
    "C",
    "Cd",
    "D",
    "Dd",
    "E",
    "KM",
    "Losert",
    "A_nur",
    "A_torquato",
    "A_q",
]


def test_every_required_model_is_registered() -> None:
    assert set(REQUIRED) <= set(model_names())


def test_model_A_closed_forms() -> None:
    nu, e = 0.37, 0.8
    chi = (1 - 7 * nu / 16) / (1 - nu / NU_M) ** 2
    sp = math.sqrt(math.pi)
    f = get_model("A").coefficients(nu, e)
    expect = (
        nu + 2 * nu**2 * chi,
        sp / (8 * chi) + sp / 4 * nu + sp / 8 * (1 + 8 / math.pi) * nu**2 * chi,
        2 / sp * nu**2 * chi,
        sp / (2 * chi) + 1.5 * sp * nu + sp * (2 / math.pi + 9 / 8) * nu**2 * chi,
        4 / sp * (1 - e**2) * nu**2 * chi,
    )
    np.testing.assert_allclose(f, expect, rtol=1e-15)


def test_dilute_and_dense_limits_split_model_A() -> None:
    nu, e = 0.3, 0.9
    A, A0, Ad = (get_model(n).coefficients(nu, e) for n in ("A", "A0", "Ad"))
    chi = chi_henderson(nu)
    sp = math.sqrt(math.pi)
    # kinetic part of A (with chi) + collisional part = A, for f1, f2, f4
    kin = (nu, sp / (8 * chi) + sp / 4 * nu, 0.0, sp / (2 * chi) + 1.5 * sp * nu)
    for i in range(4):
        assert A[i] == pytest.approx(kin[i] + Ad[i], rel=1e-14)
    assert A0[0] == nu and A0[2] == 0.0
    assert A0[1] == pytest.approx(sp / 8 + sp / 4 * nu, rel=1e-15)
    assert A0[4] == pytest.approx(4 / sp * (1 - e**2) * nu**2, rel=1e-15)
    assert Ad[4] == A[4]


def test_variants_change_only_their_coefficient() -> None:
    nu, e = 0.55, 0.9
    A = get_model("A").coefficients(nu, e)
    for name, changed in (("Bp", {0}), ("Bk", {3}), ("B", {0, 3}), ("C", {1}), ("D", {0, 1, 3})):
        f = get_model(name).coefficients(nu, e)
        for i in range(5):
            if i in changed:
                assert f[i] != pytest.approx(A[i], rel=1e-6), (name, i)
            else:
                assert f[i] == A[i], (name, i)
    C = get_model("C").coefficients(nu, e)
    assert C[1] == pytest.approx(A[1] * (1 + 0.037 / (NU_MU - nu)), rel=1e-15)


def test_limits_and_parameters() -> None:
    assert get_model("A").nu_limit == NU_M
    assert get_model("C").nu_limit == NU_MU and get_model("D").nu_limit == NU_MU
    assert get_model("A_nur").nu_limit == NU_R and get_model("A_torquato").nu_limit == NU_R
    assert get_model("A", nu_max=0.82).f1(0.5, 0.9) == get_model("A_nur").f1(0.5, 0.9)
    assert get_model("A_q", viscosity_q=2.0).f2(0.5, 0.9) == pytest.approx(get_model("A").f2(0.5, 0.9), rel=1e-15)
    with pytest.raises(InputError, match="model"):
        get_model("nope")
    with pytest.raises(InputError, match="nu"):
        get_model("C").check_nu(0.72)


def test_torquato_is_continuous_at_freezing() -> None:
    lo = chi_torquato(np.array(0.7 - 1e-12), NUMPY)
    hi = chi_torquato(np.array(0.7 + 1e-12), NUMPY)
    assert float(hi) == pytest.approx(float(lo), rel=1e-10)


def test_ultra_dense_models() -> None:
    nu, e = 0.6, 0.9
    E = get_model("E").coefficients(nu, e)
    chi = chi_henderson(nu)
    assert E[0] == pytest.approx(2 * NU_M**2 * chi, rel=1e-15)
    assert E[3] == pytest.approx(math.sqrt(math.pi) * (1 / math.pi + 9 / 8) * NU_M**2 * chi, rel=1e-15)
    # beta_d of E does not depend on nu; KM and Losert increase with nu
    b = beta_d("E", np.array([0.3, 0.6, 0.8]), e)
    np.testing.assert_allclose(b, b[0], rtol=1e-14)
    assert np.all(np.diff(beta_d("KM", np.array([0.3, 0.5, 0.7]), e)) > 0)
    L = get_model("Losert").coefficients(nu, e)
    chi, chi_mu = 1 / (1 - nu / NU_R), (1 - nu / NU_R) ** -1.75
    assert L[1] == pytest.approx(math.sqrt(math.pi) / 8 * (1 + 8 / math.pi) * NU_M**2 * chi_mu, rel=1e-15)
    assert L[4] == pytest.approx(4 / math.sqrt(math.pi) * (1 - e**2) * NU_M**2 * chi, rel=1e-15)


@pytest.mark.parametrize("name", REQUIRED)
def test_complex_step_derivative_matches_central_difference(name: str) -> None:
    m = get_model(name)
    nu = 0.4 if m.nu_limit > 0.5 else 0.3
    f, df = coefficients_and_derivatives(m, nu, 0.9)
    h = 1e-6
    fp = np.array(m.coefficients(nu + h, 0.9), dtype=float)
    fm = np.array(m.coefficients(nu - h, 0.9), dtype=float)
    np.testing.assert_allclose(df, (fp - fm) / (2 * h), rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(f, m.coefficients(nu, 0.9), rtol=1e-15)


@pytest.mark.parametrize("name", REQUIRED)
def test_ufl_expressions_equal_numpy_values(name: str) -> None:
    """The same code builds UFL: assembled over a unit-length mesh, the UFL
    expression of each f_i at constant ν equals the numpy value."""
    pytest.importorskip("dolfinx")
    import ufl

    from fem_band.core.compat import MPI, dolfinx

    msh = dolfinx.mesh.create_interval(MPI.COMM_SELF, 1, [0.0, 1.0])
    m = get_model(name)
    nu_val = 0.72 if m.nu_limit > 0.75 else 0.45  # 0.72: the merging function is active
    nu = dolfinx.fem.Constant(msh, nu_val)
    e = dolfinx.fem.Constant(msh, 0.9)
    expect = np.array(m.coefficients(nu_val, 0.9, NUMPY), dtype=float)
    # one form for all five: ∫ Σ f_i w_i over a unit cell, w in a 5-vector DG0 space
    V = dolfinx.fem.functionspace(msh, ("DG", 0, (5,)))
    w = ufl.TestFunction(V)
    form = sum(f * w[i] for i, f in enumerate(m.coefficients(nu, e, UFL))) * ufl.dx
    vals = dolfinx.fem.assemble_vector(dolfinx.fem.form(form)).array
    np.testing.assert_allclose(vals, expect, rtol=1e-13)

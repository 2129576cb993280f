"""Uniform shear and the dynamic-friction criterion against docs/physics.md §4's numbers."""

from __future__ import annotations

import numpy as np
import pytest

from fem_band.core.errors import InputError
from fem_band.physics.models import get_model
from fem_band.physics.uniform import UniformState, beta_d, critical_densities, dbeta_d, neutral_gap, psi


@pytest.mark.parametrize("e", [0.9, 0.99, 0.999])
def test_model_A_critical_density(e: float) -> None:
    roots = critical_densities("A", e)
    assert len(roots) == 1
    assert roots[0] == pytest.approx(0.31733, abs=1e-4)


def test_critical_density_independent_of_e_to_rounding() -> None:
    r = [critical_densities("A", e)[0] for e in (0.5, 0.9, 0.99, 0.999)]
    assert np.ptp(r) < 1e-12


def test_beta_d_model_A() -> None:
    assert beta_d("A", 0.5, 0.9) == pytest.approx(0.26965, abs=1e-5)


def test_beta_d_is_sqrt_f2_f5_over_f1_and_shear_stress_over_pressure() -> None:
    st = UniformState("B", 0.4, 30.0, 0.9)
    f1, f2, _, _, f5 = st.model.coefficients(0.4, 0.9)
    T0 = st.T0
    mu = f2 * np.sqrt(T0) / 30.0  # shear stress mu*du/dy with du/dy = 1
    assert beta_d("B", 0.4, 0.9) == pytest.approx(mu / (f1 * T0), rel=1e-14)
    # energy balance of uniform shear: mu (du/dy)^2 = D
    assert mu == pytest.approx(30.0 * f5 * T0**1.5, rel=1e-14)


def test_dbeta_d_sign_change_brackets_nu_cr() -> None:
    r = critical_densities("A", 0.9)[0]
    assert dbeta_d("A", r - 1e-3, 0.9) < 0 < dbeta_d("A", r + 1e-3, 0.9)


def test_no_spurious_crossings_when_dbeta_vanishes_identically() -> None:
    assert critical_densities("Ad", 0.9) == []
    assert critical_densities("E", 0.9) == []
    assert np.all(np.isnan(neutral_gap("Ad", np.linspace(0.05, 0.85, 30), 0.9)))


def test_neutral_gap_closed_form() -> None:
    nu = 0.5
    p1, p2 = psi("A", nu, 0.9)
    H1 = neutral_gap("A", nu, 0.9, 1)
    assert (np.pi / H1) ** 2 == pytest.approx(p2 / p1, rel=1e-14)
    assert neutral_gap("A", nu, 0.9, 3) == pytest.approx(3 * H1, rel=1e-15)
    # stable side of nu_cr: no stationary neutral gap
    assert np.isnan(neutral_gap("A", 0.25, 0.9, 1))


def test_instability_length_scale_collapses_e() -> None:
    """H* = H sqrt(1 - e^2) collapses the stationary neutral curves of different e."""
    nu = np.linspace(0.35, 0.85, 11)
    curves = [neutral_gap("A", nu, e, 1) * np.sqrt(1 - e**2) for e in (0.9, 0.99, 0.999)]
    np.testing.assert_allclose(curves[1], curves[0], rtol=1e-12)
    np.testing.assert_allclose(curves[2], curves[0], rtol=1e-12)


@pytest.mark.parametrize(
    "kw,param",
    [
        ({"nu": 0.0}, "nu"),
        ({"nu": 0.95}, "nu"),
        ({"H": 0.0}, "H"),
        ({"H": -3}, "H"),
        ({"e": 1.0}, "e"),
        ({"e": 0.0}, "e"),
        ({"nu": "x"}, "nu"),
    ],
)
def test_uniform_state_validates(kw: dict, param: str) -> None:
    args = {"model": "A", "nu": 0.5, "H": 50.0, "e": 0.9} | kw
    with pytest.raises(InputError, match=rf"^{param} = "):
        UniformState(**args)


def test_viscosity_divergence_limits_density() -> None:
    with pytest.raises(InputError, match="0.71"):
        UniformState(get_model("C"), 0.71, 10.0, 0.9)


@pytest.mark.parametrize("model", ["A", "C", "Ad", "E"])
def test_thermal_mode_and_accumulation_point_closed_forms(model: str) -> None:
    """ω_T = −√(f2 f5)/ν and ω∞ = −ν f1' √(f2/f5)/(f2 + f3) (f1' by central differences),
    as read from the linear coefficients of physics/transport.py."""
    from fem_band.physics.uniform import accumulation_rate, thermal_mode_rate

    m = get_model(model)
    nu = np.linspace(0.1, 0.9, 9) * m.nu_limit
    f1, f2, f3, _, f5 = (np.asarray(f) for f in m.coefficients(nu, 0.9))
    h = 1e-6 * np.minimum(nu, m.nu_limit - nu)
    df1 = (np.asarray(m.f1(nu + h, 0.9)) - np.asarray(m.f1(nu - h, 0.9))) / (2 * h)
    np.testing.assert_allclose(thermal_mode_rate(m, nu, 0.9), -np.sqrt(f2 * f5) / nu, rtol=1e-14)
    np.testing.assert_allclose(accumulation_rate(m, nu, 0.9), -nu * df1 * np.sqrt(f2 / f5) / (f2 + f3), rtol=1e-8)

"""The Loose–Hess criterion (paper §5.3) against independent truths.

* Bagnold scaling: its critical densities are the dynamic-friction criterion's
  (uniform.critical_densities, which differentiates β_d = sqrt(f2 f5)/f1, a
  different expression) to 1e-10, for every library model, by the general form
  (5.10) from the model's stresses (complex steps in ν and γ), by the reduction
  d(p⁰_yx/p⁰_yy)/dν and by (5.16) at n = 1.
* n ≠ 1: a model with power-law p⁰_yy = ν^a (1 − ν/ν_m)^(−α), p⁰_yx = ν^b (1 − ν/ν_m)^(−β)
  has, with r = 2n/(n+1), the hand-derived root ν_cr(n) = (a − r b) ν_m/(a − r b + r β − α).
"""

from __future__ import annotations

import numpy as np
import pytest

from fem_band.core.errors import InputError
from fem_band.physics.loose_hess import (
    bagnold_coefficients,
    general_form,
    loose_hess,
    model_stresses,
    nu_cr_of_index,
    power_law_stresses,
)
from fem_band.physics.models import NU_M, FunctionModel, get_model, model_names
from fem_band.physics.uniform import beta_d, critical_densities

E = 0.9


@pytest.mark.parametrize("name", model_names())
def test_bagnold_reduction_is_the_dynamic_friction_criterion(name: str) -> None:
    ref = critical_densities(name, E)
    lh = loose_hess(name, E, 1.0)
    for got in (lh.nu_cr, lh.nu_cr_bagnold, lh.nu_cr_index_form):
        assert len(got) == len(ref)
        assert np.allclose(got, ref, rtol=0.0, atol=1e-10), (got, ref)


def test_unstable_side_is_where_beta_d_rises() -> None:
    lh = loose_hess("A", E)
    assert len(lh.unstable) == 1
    lo, hi = lh.unstable[0]
    assert lo == pytest.approx(0.31733, abs=1e-5) and hi == get_model("A").nu_limit
    assert beta_d("A", 0.5, E) > beta_d("A", 0.4, E)


def test_model_stresses_are_bagnold_and_give_beta_d() -> None:
    """p_yx, p_yy ∝ γ², p_yx/p_yy = β_d; the general form is 2 d ln β_d/dν at n = 1."""
    nu = np.array([0.2, 0.5, 0.8])
    law = model_stresses(get_model("B"), E)
    yx1, yy1 = law(nu, 1.0)
    yx3, yy3 = law(nu, 3.0)
    np.testing.assert_allclose(yx3 / yx1, 9.0, rtol=1e-14)
    np.testing.assert_allclose(yy3 / yy1, 9.0, rtol=1e-14)
    np.testing.assert_allclose(yx1 / yy1, beta_d("B", nu, E), rtol=1e-14)
    h = 1e-6  # central difference of ln β_d, an independent derivative
    dlnb = (np.log(beta_d("B", nu + h, E)) - np.log(beta_d("B", nu - h, E))) / (2 * h)
    np.testing.assert_allclose(general_form(law, nu, 1.0), 2 * dlnb, rtol=1e-7)
    np.testing.assert_allclose(general_form(law, nu, 2.5), 2 * dlnb, rtol=1e-7)  # γ-independent


A, B, ALPHA, BETA = 2.0, 1.0, 1.0, 2.0


def _power_law_model() -> FunctionModel:
    """f5 = 1 and f2 = (p⁰_yx)^(2/3), f1 = p⁰_yy/f2, so that p⁰_yx = f2^{3/2} f5^{-1/2}
    and p⁰_yy = f1 f2/f5 are the power laws above."""

    def pyx(nu, e, xp):
        return nu**B * (1 - nu / NU_M) ** (-BETA)

    def pyy(nu, e, xp):
        return nu**A * (1 - nu / NU_M) ** (-ALPHA)

    def f2(nu, e, xp):
        return pyx(nu, e, xp) ** (2.0 / 3.0)

    return FunctionModel(
        name="powerlaw",
        functions=(
            lambda nu, e, xp: pyy(nu, e, xp) / f2(nu, e, xp),
            f2,
            lambda nu, e, xp: 0.0 * nu,
            lambda nu, e, xp: 1.0 + 0.0 * nu,
            lambda nu, e, xp: 1.0 + 0.0 * nu,
        ),
    )


@pytest.mark.parametrize("n", [0.5, 0.75, 1.0, 2.0, 5.0])
def test_index_n_reproduces_a_closed_form(n: float) -> None:
    r = 2 * n / (n + 1)
    want = (A - r * B) * NU_M / (A - r * B + r * BETA - ALPHA)
    model = _power_law_model()
    nu = np.array([0.3, 0.6])
    yx, yy = bagnold_coefficients(model, nu, E)
    np.testing.assert_allclose(yx, nu * (1 - nu / NU_M) ** -2, rtol=1e-14)
    np.testing.assert_allclose(yy, nu**2 / (1 - nu / NU_M), rtol=1e-14)
    lh = loose_hess(model, E, n)
    assert len(lh.nu_cr) == 1 and abs(lh.nu_cr[0] - want) <= 1e-10, (lh.nu_cr, want)
    assert abs(lh.nu_cr_index_form[0] - want) <= 1e-10
    assert nu_cr_of_index(model, [n], E)[0] == pytest.approx([want], abs=1e-10)
    assert lh.unstable == ((pytest.approx(want, abs=1e-10), model.nu_limit),)


def test_power_law_stresses_scale_with_the_index() -> None:
    law = power_law_stresses(get_model("A"), E, 0.5)
    yx1, yy1 = law(np.array([0.4]), 1.0)
    yx2, yy2 = law(np.array([0.4]), 2.0)
    assert yx2 / yx1 == pytest.approx(2**1.5, rel=1e-14) and yy2 / yy1 == pytest.approx(2.0, rel=1e-14)


@pytest.mark.parametrize("n", [0.0, -1.0, float("nan")])
def test_bad_index_is_refused(n: float) -> None:
    with pytest.raises(InputError, match="n"):
        loose_hess("A", E, n)


def test_cli_json_and_errors(capsys: pytest.CaptureFixture[str]) -> None:
    import json

    from fem_band.app.cli.main import main

    assert main(["criterion", "--model", "B", "--loose-hess", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["nu_cr"] == pytest.approx(critical_densities("B", E), abs=1e-10)
    assert out["max_abs_difference_from_dynamic_friction"] <= 1e-10
    assert main(["criterion", "--model", "B", "--loose-hess", "--n", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["n"] == 2.0 and out["nu_cr"] == pytest.approx(nu_cr_of_index("B", [2.0], E)[0], abs=1e-12)
    assert main(["criterion", "--model", "B", "--n", "2"]) == 2  # --n without --loose-hess
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "n applies to --loose-hess" in err

"""A model defined here, outside the package, runs through the criterion and
all three spectral routes without touching solver code."""

from __future__ import annotations

import math

import pytest

from fem_band.physics.models import Model, chi_henderson, get_model, register
from fem_band.physics.uniform import UniformState, critical_densities, neutral_gap
from fem_band.spectra import analytic
from fem_band.spectra import dispatch as stability

SP = math.sqrt(math.pi)


@register("test_soft", "test model: model A with a softer contact value (nu_max = 0.85)")
class SoftModel(Model):
    """Model A's structure with chi = (1 - 7nu/16)/(1 - nu/0.85)^1.8."""

    nu_limit = 0.85

    def chi(self, nu):
        return (1.0 - 7.0 * nu / 16.0) / (1.0 - nu / 0.85) ** 1.8

    def f1(self, nu, e, xp):
        return nu + 2 * nu**2 * self.chi(nu)

    def f2(self, nu, e, xp):
        c = self.chi(nu)
        return SP / (8 * c) + SP / 4 * nu + SP / 8 * (1 + 8 / math.pi) * nu**2 * c

    def f3(self, nu, e, xp):
        return 2 / SP * nu**2 * self.chi(nu)

    def f4(self, nu, e, xp):
        c = self.chi(nu)
        return SP / (2 * c) + 1.5 * SP * nu + SP * (2 / math.pi + 9 / 8) * nu**2 * c

    def f5(self, nu, e, xp):
        return 4 / SP * (1 - e**2) * nu**2 * self.chi(nu)


def test_user_model_by_name_and_criterion() -> None:
    m = get_model("test_soft")
    assert isinstance(m, SoftModel) and m.name == "test_soft"
    roots = critical_densities(m, 0.9)
    assert len(roots) == 1 and 0.2 < roots[0] < 0.4
    # differs from model A (chi differs), so this is not model A in disguise
    assert abs(roots[0] - critical_densities("A", 0.9)[0]) > 1e-3
    assert chi_henderson(0.5) != m.chi(0.5)


@pytest.mark.parametrize("method", ["chebyshev", "fem"])
def test_user_model_through_every_route(method: str) -> None:
    if method == "fem":
        pytest.importorskip("dolfinx")
    st = UniformState("test_soft", 0.5, 60.0, 0.9)
    ref = analytic.spectrum(st, 6)
    s = stability.spectrum(st, 6, method)
    assert s.complete
    for a, b in zip(s.modes, ref.modes, strict=True):
        assert abs(a.value - b.value) <= 1e-8 * abs(b.value)
        assert a.n == b.n


def test_user_model_neutral_gap_is_where_fem_growth_changes_sign() -> None:
    pytest.importorskip("dolfinx")
    m = get_model("test_soft")
    Hn = float(neutral_gap(m, 0.5, 0.9, 1))
    lo = stability.spectrum(UniformState(m, 0.5, 0.99 * Hn, 0.9), 1, "fem").least_stable
    hi = stability.spectrum(UniformState(m, 0.5, 1.01 * Hn, 0.9), 1, "fem").least_stable
    assert lo.value.real < 0 < hi.value.real

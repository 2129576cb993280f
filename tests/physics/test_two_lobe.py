"""The two-lobe model of docs/physics.md §5 (paper §5.1): χ^p of (2.20) in every coefficient.

Truth: the closed-form stationary neutral gap H_1(ν) (5.1) and the analytical
dispersion relation (route 1); Chebyshev (route 2) and FEM (route 3) must agree
with route 1 to 1e-8 relative on the leading eigenvalues, as for the other
models (tests/spectra/test_fem.py), here on both sides of ν_f.
"""

from __future__ import annotations

import numpy as np
import pytest

from fem_band.core.errors import InputError
from fem_band.physics.models import NU_F, chi_pressure_global, get_model
from fem_band.physics.uniform import UniformState, critical_densities, neutral_gap
from fem_band.spectra import analytic, chebyshev
from fem_band.spectra.fem import solver_for

E = 0.9
#: densities of the two lobes and of the gap between them, at gap H_PROBE
BELOW, PEAK, ABOVE = 0.68, 0.7045, 0.73
H_PROBE = 55.0


def test_every_coefficient_uses_chi_p() -> None:
    """f1..f5 of the two-lobe model are model A's with χ → χ^p (the A formulas by hand)."""
    nu = np.array([0.1, 0.5, 0.69, 0.71, 0.85])
    chi = chi_pressure_global(nu)
    sp = np.sqrt(np.pi)
    f = get_model("A_chip").coefficients(nu, E)
    want = (
        nu + 2 * nu**2 * chi,
        sp / (8 * chi) + sp / 4 * nu + sp / 8 * (1 + 8 / np.pi) * nu**2 * chi,
        2 / sp * nu**2 * chi,
        sp / (2 * chi) + 1.5 * sp * nu + sp * (2 / np.pi + 9 / 8) * nu**2 * chi,
        4 / sp * (1 - E**2) * nu**2 * chi,
    )
    for got, ref in zip(f, want, strict=True):
        np.testing.assert_allclose(got, ref, rtol=1e-14)
    fd = get_model("A_chipd").coefficients(nu, E)
    np.testing.assert_allclose(fd[0], 2 * nu**2 * chi, rtol=1e-14)  # dense limit: collisional only
    np.testing.assert_allclose(fd[1], sp / 8 * (1 + 8 / np.pi) * nu**2 * chi, rtol=1e-14)


def test_dilute_regime_is_refused() -> None:
    with pytest.raises(InputError, match="A0"):
        get_model("A_chip", regime="dilute")


def test_neutral_contour_jumps_at_nu_f() -> None:
    """H_1(ν) (5.1) is ~40 on both sides of ν_f and peaks at ~72 in a window of
    width ~0.03 around ν_f: at H = 55 the unstable set is two lobes in ν."""
    nu = np.linspace(0.60, 0.80, 4001)
    h = neutral_gap("A_chip", nu, E, 1)
    assert np.all(np.isfinite(h))
    i = int(np.argmax(h))
    assert abs(nu[i] - NU_F) < 0.01 and 71.0 < h[i] < 72.5
    below, above = h[nu < NU_F - 0.02], h[nu > NU_F + 0.02]
    assert below.max() < 46.0 and above.max() < 46.0
    stable = nu[h > H_PROBE]  # one window, between the lobes
    assert stable.min() > BELOW and stable.max() < ABOVE
    assert np.all(np.diff(np.flatnonzero(h > H_PROBE)) == 1)
    assert 0.01 < stable.max() - stable.min() < 0.03
    # a criterion: β_d rises throughout above ν_cr (the lobes are set by Ψ1 = f4/f5, not by ν_cr)
    assert len(critical_densities("A_chip", E)) == 1


@pytest.mark.parametrize("nu,unstable", [(BELOW, True), (PEAK, False), (ABOVE, True)])
def test_two_lobes_on_three_routes(nu: float, unstable: bool) -> None:
    """At H = 55 the leading mode (n = 1, stationary) grows at ν = 0.68 and 0.73 and
    decays at ν = 0.7045; the four leading eigenvalues agree across the routes."""
    st = UniformState("A_chip", nu, H_PROBE, E)
    ref = analytic.spectrum(st, 4)
    che = chebyshev.spectrum(st, 4)
    fem = solver_for("A_chip").spectrum(st, 4)
    assert ref.complete and che.complete and fem.complete
    lead = ref.least_stable
    assert lead.n == 1 and lead.kind == "stationary"
    assert (lead.value.real > 0) == unstable
    for route in (che, fem):
        for a, b in zip(route.modes, ref.modes, strict=True):
            assert abs(a.value - b.value) <= 1e-8 * abs(b.value), (a, b)
            assert a.n == b.n and a.kind == b.kind


def test_dense_limit_on_three_routes() -> None:
    st = UniformState("A_chipd", 0.3, 80.0, E)
    ref = analytic.spectrum(st, 4)
    for route in (chebyshev.spectrum(st, 4), solver_for("A_chipd").spectrum(st, 4)):
        for a, b in zip(route.modes, ref.modes, strict=True):
            assert abs(a.value - b.value) <= 1e-8 * abs(b.value), (a, b)

"""Property-based tests (hypothesis) of route 3, the FEM engine, over random valid inputs.

The same properties the analytical and Chebyshev routes are tested for
(tests/test_stress.py), here for the product's engine at its default
resolution, against invariants and closed forms rather than another route:

* k_n/H invariance: every eigenvalue of the uniform state at gap H on c cells
  is an eigenvalue at gap sH on s·c cells (mode n there is mode s·n, with the
  same k/H and the same wave per cell, so the discrete problems agree too);
* complex eigenvalues come in conjugate pairs;
* the neutral mass mode (ν' = const, ω = 0) is never reported, and n = 0 is
  only the temperature mode ω = −sqrt(f2 f5)/ν;
* at the closed-form neutral gap H_n of the stationary mode n, the FEM has an
  eigenvalue 0 to rounding, and it changes sign across H_n.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

pytest.importorskip("dolfinx")

from fem_band.physics.models import get_model  # noqa: E402
from fem_band.physics.uniform import UniformState, neutral_gap  # noqa: E402
from fem_band.spectra.fem import StabilitySolver, default_cells  # noqa: E402

# filter_too_much: the neutral-gap test needs H_n finite (ν above ν_cr), which
# many drawn densities are not; the health check fires by chance on some stacks
SLOW = settings(
    max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much]
)


def _nu(model: str, x: float) -> float:
    return 1e-3 + x * (get_model(model).nu_limit - 2e-3)


def _solve(model: str, nu: float, H: float, e: float, cells: int, nev: int):
    return StabilitySolver(model, cells=cells).spectrum(UniformState(model, nu, H, e), nev)


@SLOW
@given(
    st.sampled_from(("A", "Ad", "B", "C")),
    st.floats(0.05, 0.95),
    st.floats(0.5, 0.99),
    st.floats(0.0, 2.0),
    st.sampled_from((2, 3)),
)
def test_fem_eigenvalues_depend_on_n_over_H_only(model, x, e, logH, s) -> None:
    """The 3 leading FEM eigenvalues at (H, c cells) are FEM eigenvalues at (sH, s·c
    cells) to 1e-9 relative (plus 1e-12 of the n = 1 rate, for values near zero)."""
    nu, H = _nu(model, x), 10.0**logH
    c = default_cells(H, e)
    small = _solve(model, nu, H, e, c, 3)
    big = _solve(model, nu, s * H, e, s * c, 4 * s + 6)
    assume(small.complete and big.complete and big.accumulation is None)
    rho = small.info["rate_scale"]
    for w in small.values:
        assert np.min(np.abs(big.values - w)) <= 1e-9 * abs(w) + 1e-12 * rho, (w, big.values)


@SLOW
@given(st.sampled_from(("A", "Ad", "C", "D")), st.floats(0.0, 1.0), st.floats(0.3, 0.999), st.floats(0.0, 2.5))
def test_fem_complex_eigenvalues_come_in_conjugate_pairs(model, x, e, logH) -> None:
    nu, H = _nu(model, x), 10.0**logH
    sp = _solve(model, nu, H, e, default_cells(H, e), 8)
    vals = sp.values
    for z in vals[:-1]:  # the last one may be cut from its partner
        if abs(z.imag) > 1e-12 * abs(z):
            assert np.min(np.abs(vals - np.conj(z))) <= 1e-10 * abs(z), (z, vals)


@SLOW
@given(st.sampled_from(("A", "Ad", "C")), st.floats(0.05, 0.95), st.floats(0.5, 0.99), st.floats(0.5, 2.7))
def test_fem_never_reports_the_mass_mode(model, x, e, logH) -> None:
    """No reported eigenvalue is zero to rounding (|ω| ≤ 1e-9 of the spectrum's scale)
    away from a neutral mode, and n = 0 is only the temperature mode."""
    nu, H = _nu(model, x), 10.0**logH
    sp = _solve(model, nu, H, e, default_cells(H, e), 6)
    f = get_model(model).coefficients(nu, e)
    w_T = -math.sqrt(f[1] * f[4]) / nu
    scale = max(abs(v) for v in sp.values)
    for m in sp.modes:
        near_neutral = abs(m.value.real) < 1e-6 * scale  # a genuine neutral n >= 1 mode
        assert abs(m.value) > 1e-9 * scale or near_neutral, m
        if m.n == 0:
            assert abs(m.value.real - w_T) <= 1e-8 * abs(w_T), m


@SLOW
@given(st.sampled_from(("A", "A0", "B", "C", "D")), st.floats(0.0, 1.0), st.floats(0.3, 0.99), st.integers(1, 2))
def test_fem_stationary_mode_is_neutral_at_the_closed_form_gap(model, x, e, n) -> None:
    """At H_n (uniform.neutral_gap) the FEM has a real eigenvalue within 1e-11 of the
    n = 1 rate of zero, and the eigenvalue nearest zero changes sign across H_n(1 ± 1e-3)."""
    nu = _nu(model, x)
    Hn = float(neutral_gap(model, nu, e, n))
    assume(np.isfinite(Hn) and Hn <= 300.0)

    def nearest_zero(H: float) -> tuple[complex, float]:
        sp = _solve(model, nu, H, e, default_cells(H, e), 8)
        real = [w for w in sp.values if w.imag == 0.0]
        assume(real)
        return min(real, key=abs), sp.info["rate_scale"]

    w0, rho = nearest_zero(Hn)
    assert abs(w0) <= 1e-11 * rho, (w0, rho)
    lo, _ = nearest_zero(Hn * (1 - 1e-3))
    hi, _ = nearest_zero(Hn * (1 + 1e-3))
    assert lo.real < 0 < hi.real

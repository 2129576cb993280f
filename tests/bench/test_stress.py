"""Stress grid (a representative subset of `fem-band bench --stress`) and property tests.

Every cell either agrees to a stated tolerance or carries an explicit flag with a
reason; a silently wrong number (status WRONG) fails the test. Fast: < 1 minute.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from fem_band.bench import stress as S
from fem_band.physics.models import get_model
from fem_band.physics.uniform import UniformState, neutral_gap
from fem_band.spectra import analytic
from fem_band.spectra import quartic as D

ALL_CELLS = S.cells()


def test_grid_is_the_issue_grid() -> None:
    assert S.densities("C")[-1] == pytest.approx(0.709) and max(S.densities("C")) < 0.71
    assert S.densities("A")[-1] == pytest.approx(get_model("A").nu_limit - 1e-3)
    assert len({c[0] for c in ALL_CELLS}) == 6 and {c[2] for c in ALL_CELLS} == set(S.ES)
    assert {c[3] for c in ALL_CELLS} == set(S.HS)


def test_scaled_route_is_accurate_or_flagged_in_every_cell() -> None:
    """All 1020 cells (0.5 s): the scaled quartic's own error estimate eps·cond stays below
    RTOL = 1e-8 everywhere, and no cell is WRONG against it for the analytic route at
    H <= 100 (where the unscaled 4×4 eigvals are still accurate)."""
    recs = [S.mode_level(c) for c in ALL_CELLS]
    assert all(r["scaled"] == "ok" for r in recs), [r for r in recs if r["scaled"] != "ok"][:3]
    small = [r for r in recs if r["H"] <= 100]
    bad = [r for r in small if r["analytic"] not in ("ok",) and not r["analytic"].startswith("flag:")]
    assert not bad, bad[:3]


LARGE_H_FAILURES = [("Ad", 0.1, 0.9, 1e5), ("Ad", 0.1, 0.9, 1e4), ("A", 0.85, 0.9, 1e5), ("Ad", 0.85, 0.9, 1e3)]


@pytest.mark.parametrize("cell", LARGE_H_FAILURES)
def test_analytic_route_at_large_H(cell) -> None:
    """Cells where eigvals of the unscaled A_n failed: route 1 (now the scaled quartic) is ok."""
    assert S.mode_level(cell)["analytic"] == "ok"


SPECTRUM_SUBSET = [(m, nu, 0.9, H) for m in ("A", "Ad", "C") for nu in (0.1, 0.5) for H in (10.0, 100.0)] + [
    ("B", 0.85, 0.99, 100.0),
    ("D", 0.709, 0.9, 10.0),
    ("A0", 0.01, 0.999, 1e3),
]


#: known silent failures of a route, reported to its owner (strict xfail: these tests
#: start failing as soon as the route is fixed, so the mark cannot outlive the bug)
KNOWN: dict = {
    # e.g. ("fem", ("Ad", 0.1, 0.9, 100.0)): "reason",  (both found by the bench were fixed in b53d70c)
}


def _cases():
    for cell in SPECTRUM_SUBSET:
        for route in ("fem", "chebyshev"):
            marks = [pytest.mark.xfail(strict=True, reason=KNOWN[(route, cell)])] if (route, cell) in KNOWN else []
            yield pytest.param(cell, route, marks=marks, id=f"{route}-{cell[0]}-{cell[1]}-{cell[2]}-{cell[3]:g}")


_SPEC_CACHE: dict = {}


@pytest.mark.parametrize("cell,route", list(_cases()))
def test_fem_and_chebyshev_agree_or_flag(cell, route) -> None:
    """Leading eigenvalue of FEM (p=6, 20 cells) and Chebyshev (N=48), nev = 1, against
    the reference over all n (RTOL_SPECTRUM = 1e-6): ok, or an explicit flag."""
    pytest.importorskip("dolfinx")
    if cell not in _SPEC_CACHE:
        _SPEC_CACHE[cell] = S.spectrum_level(cell)
    status = _SPEC_CACHE[cell][route]
    assert status == "ok" or status.startswith("flag:"), (route, _SPEC_CACHE[cell])


def test_reference_finds_the_accumulation_point_and_the_thermal_mode() -> None:
    # dilute, small gap: the n = 0 temperature mode leads (ω = −sqrt(f2 f5)/ν, H-free)
    r = S.reference_leading("A", 0.001, 0.9, 1.0)
    f = get_model("A").coefficients(0.001, 0.9)
    assert r["n"] == 0 and r["value"].real == pytest.approx(-math.sqrt(f[1] * f[4]) / 0.001, rel=1e-12)
    # every cell's reference search terminates with its check passed on the bench subset
    assert all(S.reference_leading(*c)["checked"] for c in SPECTRUM_SUBSET)


# ------------------------------------------------------------- properties
MODELS = ("A", "A0", "Ad", "B", "C", "D")


def _nu(model: str, x: float) -> float:
    return 1e-3 + x * (get_model(model).nu_limit - 2e-3)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.sampled_from(MODELS),
    st.floats(0.0, 1.0),
    st.floats(0.3, 0.99),
    st.floats(0.0, 3.0),
    st.integers(1, 4),
    st.integers(2, 7),
)
@example("A", 0.0, 0.5, 1.625, 3, 3)  # a near-double root pair (condition ~1e3)
def test_eigenvalues_depend_on_n_over_H_only(model, x, e, logH, n, s) -> None:
    """k_n/H invariance: mode n at gap H = mode s·n at gap s·H, for both routes
    (analytic to 1e-9 of the spectral radius at H ≤ 7e3; scaled to rounding × condition)."""
    nu, H = _nu(model, x), 10.0**logH
    a = analytic.mode_eigenvalues(model, nu, H, e, n)
    b = analytic.mode_eigenvalues(model, nu, s * H, e, s * n)
    assert np.max(np.abs(a - b)) <= 1e-9 * np.max(np.abs(a))
    c = D.mode_eigenvalues(model, nu, H, e, n)
    d = D.mode_eigenvalues(model, nu, s * H, e, s * n)
    # K = πn/H and π(sn)/(sH) differ by an ulp: allowed change 1e-14 × each root's condition
    cond = S.root_condition(D.quartic(D.k_polynomials(D.scaled_entries(model, nu, e)), np.pi * n / H), c)
    assert np.all(np.abs(c - d) / np.abs(c) <= 1e-13 + 1e-14 * cond)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(MODELS), st.floats(0.0, 1.0), st.floats(0.3, 0.999), st.floats(0.0, 4.0))
def test_complex_eigenvalues_come_in_conjugate_pairs(model, x, e, logH) -> None:
    nu, H = _nu(model, x), 10.0**logH
    for w in (
        analytic.mode_eigenvalues(model, nu, H, e, np.arange(1, 6)),
        D.mode_eigenvalues(model, nu, H, e, np.arange(1, 6)),
    ):
        for row in w:
            for z in row[np.abs(row.imag) > 1e-12 * np.abs(row)]:
                assert np.min(np.abs(row - np.conj(z))) <= 1e-10 * abs(z)
    sp = analytic.spectrum(UniformState(model, nu, H, e), 8)
    vals = sp.values
    for z in vals[:-1]:  # the last one may be cut from its partner
        if abs(z.imag) > 1e-12 * abs(z):
            assert np.min(np.abs(vals - np.conj(z))) <= 1e-10 * abs(z)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(("A", "Ad", "C")), st.floats(0.05, 0.95), st.floats(0.5, 0.99), st.floats(0.5, 2.7))
def test_mass_mode_is_never_reported(model, x, e, logH) -> None:
    """No route lists the neutral mass mode: away from a neutral gap no reported
    eigenvalue is zero to rounding (|ω| ≤ 1e-9 of the spectrum's scale), and no mode
    is labelled n = 0 other than the temperature mode ω = −sqrt(f2 f5)/ν."""
    from fem_band.spectra import chebyshev

    nu, H = _nu(model, x), 10.0**logH
    state = UniformState(model, nu, H, e)
    f = get_model(model).coefficients(nu, e)
    w_T = -math.sqrt(f[1] * f[4]) / nu
    for sp in (analytic.spectrum(state, 6), chebyshev.spectrum(state, 6, N=32)):
        scale = max(abs(v) for v in sp.values)
        for m in sp.modes:
            near_neutral = abs(m.value.real) < 1e-6 * scale  # a genuine neutral n >= 1 mode
            assert abs(m.value) > 1e-9 * scale or near_neutral, (sp.method, m)
            if m.n == 0:
                assert m.value.real == pytest.approx(w_T, rel=1e-8), (sp.method, m)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(("A", "A0", "B", "C", "D")), st.floats(0.0, 1.0), st.floats(0.3, 0.999), st.integers(1, 3))
def test_stationary_root_is_neutral_at_the_closed_form_gap(model, x, e, n) -> None:
    """At H_n = nπ sqrt(Ψ1/Ψ2) (uniform.neutral_gap) the stationary root of mode n
    vanishes: |ω_s| ≤ 1e-9 of the spectral radius, and it changes sign across H_n."""
    nu = _nu(model, x)
    Hn = float(neutral_gap(model, nu, e, n))
    if not np.isfinite(Hn) or Hn > 1e7:
        return  # this mode is stable at every gap here (Ψ2 <= 0)
    w = D.mode_eigenvalues(model, nu, Hn, e, n)
    ws = D.stationary_root_exact(model, nu, Hn, e, n)
    assert abs(ws) <= 1e-9 * np.max(np.abs(w))
    lo = D.stationary_root_exact(model, nu, Hn * (1 - 1e-4), e, n)
    hi = D.stationary_root_exact(model, nu, Hn * (1 + 1e-4), e, n)
    assert lo < 0 < hi  # unstable for gaps above the neutral gap
    if Hn <= 1e3:  # the unscaled route too, where it is accurate
        wa = analytic.mode_eigenvalues(model, nu, Hn, e, n)
        assert np.min(np.abs(wa)) <= 1e-9 * np.max(np.abs(wa))

"""Route 2 (Chebyshev collocation) against route 1 (the 4×4 dispersion relation)
and against closed-form facts of the uniform state (docs/physics.md §4–§5).

Tolerances: eigenvalues 1e-8 relative (|Δω|/|ω|), or 1e-8 relative to the
scale 1e-3 for ω ≈ 0 at the neutral gap; measured agreement is ~1e-12.
"""

from __future__ import annotations

import numpy as np
import pytest

from fem_band.core.errors import InputError
from fem_band.physics.uniform import UniformState, neutral_gap
from fem_band.spectra import analytic, chebyshev

RTOL = 1e-8
STATES = [("A", 0.5, 50.0), ("A", 0.2, 100.0), ("Ad", 0.1, 100.0), ("Bp", 0.75, 20.0), ("C", 0.6, 30.0)]


def _all_resolved(
    state: UniformState, N: int = chebyshev.DEFAULT_N, bordered: bool = True, modes: set[int] | None = None
):
    """Every resolved finite eigenpair of the pencil, polished and labelled, as a
    list of (ω, n, x): as spectrum() does, the resolution of a pair that fails
    on its QZ vector is judged again on its polished vector. Only Im ω >= 0 is
    polished; the conjugate follows. ``modes``: only pairs whose QZ vector has
    one of these labels (saves polishing the rest)."""
    p = chebyshev.pencil(state, N, mass_constraint=bordered)
    es = chebyshev.solve(p)
    out = []
    for i in range(es.values.size):
        if es.values[i].imag < 0 or es.tail[i] > 1e-3:
            continue
        if modes is not None and chebyshev.label(p, es.vectors[:, i]) not in modes:
            continue
        w, x, _ = chebyshev.refine(p, complex(es.values[i]), es.vectors[:, i])
        if es.tail[i] > chebyshev.TAIL_THRESHOLD and (
            chebyshev.tail_ratio(p, x[:, None])[0] > chebyshev.TAIL_THRESHOLD
        ):
            continue
        n = chebyshev.label(p, x)
        out.append((w, n, x))
        if w.imag > 0:
            out.append((w.conjugate(), n, x.conj()))
    return p, es, out


# ------------------------------------------------------------ building blocks
def test_grid_is_exact_on_polynomials() -> None:
    g = chebyshev.grid(12)
    y = g.y
    for d in range(13):
        exact = d * y ** (d - 1) if d else 0 * y
        assert np.allclose(g.D @ y**d, exact, atol=1e-12 * max(1, d))
        integral = (0.5 ** (d + 1) - (-0.5) ** (d + 1)) / (d + 1)
        assert abs(g.w @ y**d - integral) <= 1e-15
    assert np.allclose(g.C @ g.T, np.eye(13), atol=1e-13)


# ---------------------------------------------------- agreement with route 1
@pytest.mark.parametrize("model,nu,H", STATES)
def test_leading_six_match_route1(model: str, nu: float, H: float) -> None:
    state = UniformState(model, nu, H, 0.9)
    ref = analytic.spectrum(state, 6)
    sp = chebyshev.spectrum(state, 6)
    assert sp.method == "chebyshev" and sp.complete and sp.info["N"] == chebyshev.DEFAULT_N
    assert sp.info["dropped_unresolved"] == 0
    err = np.abs(sp.values - ref.values) / np.abs(ref.values)
    assert err.max() <= RTOL, err
    assert [m.n for m in sp.modes] == [m.n for m in ref.modes]
    assert [m.kind for m in sp.modes] == [m.kind for m in ref.modes]
    assert all(m.vector is None for m in sp.modes)


def test_large_H_stays_accurate() -> None:
    """H = 1e4: eigenvalues ~1e-8 (they scale like (k/H)²), still 1e-8 relative."""
    state = UniformState("A", 0.2, 1e4, 0.9)
    ref = analytic.spectrum(state, 6)
    sp = chebyshev.spectrum(state, 6)
    assert np.max(np.abs(sp.values - ref.values) / np.abs(ref.values)) <= RTOL
    assert [m.n for m in sp.modes] == [1, 2, 3, 4, 5, 6]


@pytest.mark.parametrize("model,nu,H", [("A", 0.5, 50.0), ("Ad", 0.1, 100.0)])
def test_no_spurious_finite_eigenvalue(model: str, nu: float, H: float) -> None:
    """Exactly 4N − 4 finite and 2 infinite eigenvalues; every resolved finite one is
    an eigenvalue of route 1 (mode n) or the n = 0 temperature mode, and every
    route-1 eigenvalue of modes 1..8 is found."""
    state = UniformState(model, nu, H, 0.9)
    N = chebyshev.DEFAULT_N
    p, es, pairs = _all_resolved(state, N)
    assert es.values.size == 4 * N - 4 == p.n_finite
    assert p.A.shape[0] - es.values.size == 2
    assert not np.isfinite(es.infinite_gap) or es.infinite_gap > 1e6
    f, _ = state.coefficients()
    w0 = -np.sqrt(f[1] * f[4]) / nu
    found = []
    for w, n, _ in pairs:
        assert n is not None
        ref = np.array([w0]) if n == 0 else analytic.mode_eigenvalues(model, nu, H, 0.9, n)
        assert np.min(np.abs(ref - w)) <= RTOL * abs(w), (w, n)
        found.append(w)
    found = np.array(found)
    for n in range(1, 9):
        for r in analytic.mode_eigenvalues(model, nu, H, 0.9, n):
            assert np.min(np.abs(found - r)) <= RTOL * abs(r), (n, r)


def test_temperature_mode_n0() -> None:
    """ν' = u' = v' = 0, T' = const, ω = −√(f2 f5)/ν0 is found and labelled n = 0;
    at ν = 0.05, H = 2 it is the least-stable mode (route 1 has no n = 0)."""
    state = UniformState("A", 0.05, 2.0, 0.9)
    f, _ = state.coefficients()
    w0 = -np.sqrt(f[1] * f[4]) / 0.05
    sp = chebyshev.spectrum(state, 1, vectors=True)
    m = sp.least_stable
    # 1e-9: at H = 2 the D̃² blocks are large (‖A‖ ~ 1e6), rounding ~ eps‖A‖
    assert m.n == 0 and abs(m.value - w0) <= 1e-9 * abs(w0)
    T = m.vector["T"][1]  # normalised to max |T'| = 1 (ν' vanishes)
    assert np.abs(T - 1.0).max() <= 1e-10
    # ν', u', v' at rounding level relative to T'/T0 (the natural scale of ν')
    for k in ("nu", "u", "v"):
        assert np.abs(m.vector[k][1]).max() <= 1e-9 / state.T0, k


# ------------------------------------------------------------- k/H invariance
def _by_mode(state: UniformState, modes: set[int]) -> dict[int, np.ndarray]:
    _, _, pairs = _all_resolved(state, modes=modes)
    out: dict[int, list[complex]] = {}
    for w, n, _ in pairs:
        out.setdefault(n, []).append(w)
    return {n: np.array(sorted(v, key=lambda z: (z.real, z.imag))) for n, v in out.items()}


@pytest.mark.parametrize("model,nu,H", [("A", 0.5, 50.0), ("Ad", 0.1, 100.0), ("A", 0.2, 1e5)])
def test_kH_invariance(model: str, nu: float, H: float) -> None:
    """All four eigenvalues of mode n at H equal those of mode 2n at 2H (n = 1..6),
    to 1e-10 relative (route 2 against itself; measured ~1e-12)."""
    a = _by_mode(UniformState(model, nu, H, 0.9), set(range(1, 7)))
    b = _by_mode(UniformState(model, nu, 2 * H, 0.9), set(range(2, 13, 2)))
    for n in range(1, 7):
        assert a[n].size == 4 and b[2 * n].size == 4, n
        assert np.max(np.abs(a[n] - b[2 * n]) / np.abs(a[n])) <= 1e-10, n


# -------------------------------------------------------- spectral convergence
def test_spectral_convergence() -> None:
    """Error of modes n = 3, 4 of model A (ν = 0.5, H = 50) against route 1 falls
    geometrically in N: at least ×20 per ΔN = 4 until the 1e-12 floor."""
    state = UniformState("A", 0.5, 50.0, 0.9)
    ref = np.concatenate([analytic.mode_eigenvalues("A", 0.5, 50.0, 0.9, n)[:1] for n in (3, 4)])
    errs = []
    for N in (8, 12, 16, 20, 24):
        p = chebyshev.pencil(state, N)
        es = chebyshev.solve(p)
        e = 0.0
        for r in ref:
            i = int(np.argmin(np.abs(es.values - r)))
            w, _, _ = chebyshev.refine(p, complex(es.values[i]), es.vectors[:, i])
            e = max(e, abs(w - r) / abs(r))
        errs.append(e)
    errs = np.array(errs)
    assert errs[0] > 1e-3 and errs[-1] < 1e-11, errs
    for e0, e1 in zip(errs[:-1], errs[1:]):
        assert e1 <= max(e0 / 20.0, 1e-12), errs


# ------------------------------------------------------------------ mass mode
def _constant_nu_modes(p, es, tol_w: float) -> list[int]:
    out = []
    for i in np.where(np.abs(es.values) <= tol_w)[0]:
        phi = es.vectors[: p.grid.N, i]  # Chebyshev coefficients of ν'
        if abs(phi[0]) > 0 and np.abs(phi[1:]).max() <= 1e-8 * abs(phi[0]):
            out.append(int(i))
    return out


@pytest.mark.parametrize("at_neutral_gap", [False, True])
def test_mass_mode_removed_by_border(at_neutral_gap: bool) -> None:
    nu = 0.5
    H = float(neutral_gap("A", nu, 0.9, 1)) if at_neutral_gap else 50.0
    state = UniformState("A", nu, H, 0.9)
    if at_neutral_gap:  # route 1: mode 1 is neutral there
        assert abs(analytic.mode_eigenvalues("A", nu, H, 0.9, 1)[0]) <= 1e-12
    tol = 1e-10
    # (a) without the border: the mass mode, ν' = const, T'/ν' = dT0/dν, u' = v' = 0
    p0 = chebyshev.pencil(state, mass_constraint=False)
    es0 = chebyshev.solve(p0)
    assert es0.values.size == 4 * p0.grid.N - 3
    mass = _constant_nu_modes(p0, es0, tol)
    assert len(mass) == 1
    f = p0.physical(p0.fields(es0.vectors[:, mass[0]][:, None]))
    ratio = f["T"][:, 0] / f["nu"][:, 0]
    dT0 = float(p0.coeffs.dtau_dnu) / p0.H**2
    assert np.max(np.abs(ratio - dT0)) <= 1e-8 * abs(dT0)
    assert np.abs(f["u"]).max() <= 1e-12 * np.abs(f["nu"]).max()
    assert np.sum(np.abs(es0.values) <= tol) == (2 if at_neutral_gap else 1)
    # (b) with it: no ω ≈ 0 mode with constant ν'; at the neutral gap exactly one
    # ω ≈ 0 mode, the genuine n = 1 (∫ν' = 0)
    p1 = chebyshev.pencil(state, mass_constraint=True)
    es1 = chebyshev.solve(p1)
    assert es1.values.size == es0.values.size - 1
    assert _constant_nu_modes(p1, es1, 1.0) == []
    near0 = np.where(np.abs(es1.values) <= tol)[0]
    assert near0.size == (1 if at_neutral_gap else 0)
    sp = chebyshev.spectrum(state, 6, vectors=True)
    for m in sp.modes:
        y, nuv = m.vector["nu"]
        assert abs(chebyshev.grid(sp.info["N"]).w @ nuv) <= 1e-10 * np.abs(nuv).max()
    if at_neutral_gap:
        m = sp.least_stable
        assert m.n == 1 and abs(m.value) <= RTOL * 1e-3
        assert chebyshev.label(p1, es1.vectors[:, near0[0]]) == 1


# ----------------------------------------------------------------- resolution
def test_unresolved_modes_are_never_reported() -> None:
    """Ad, ν = 0.1, H = 1000: the leading modes have n ≈ 47 (route 1), beyond
    N = 48. Route 2 drops the unresolved ones, says so, and every mode it does
    report is a correct eigenvalue of route 1's mode n."""
    state = UniformState("Ad", 0.1, 1000.0, 0.9)
    assert analytic.spectrum(state, 1).least_stable.n > 40
    sp = chebyshev.spectrum(state, 6)
    assert sp.info["dropped_unresolved"] > 0
    assert sp.info["max_tail"] <= chebyshev.TAIL_THRESHOLD
    for m in sp.modes:
        ref = analytic.mode_eigenvalues("Ad", 0.1, 1000.0, 0.9, m.n)
        assert np.min(np.abs(ref - m.value)) <= RTOL * abs(m.value)


def test_paper_N20_and_incomplete_spectrum() -> None:
    state = UniformState("A", 0.5, 50.0, 0.9)
    sp = chebyshev.spectrum(state, 6, N=20)
    assert sp.info["N"] == 20 and sp.converged == 6
    for m in sp.modes:
        ref = analytic.mode_eigenvalues("A", 0.5, 50.0, 0.9, m.n)
        assert np.min(np.abs(ref - m.value)) <= RTOL * abs(m.value)
    assert [m.n for m in sp.modes[:3]] == [1, 2, 3]
    # ask for more than N = 20 can resolve: fewer modes, complete is False
    big = chebyshev.spectrum(state, 200, N=20)
    assert not big.complete and 0 < big.converged < 200
    assert big.converged + big.info["unresolved_total"] == big.info["finite"]


# -------------------------------------------------------------- eigenvectors
def test_eigenvectors_satisfy_bcs_and_equations() -> None:
    state = UniformState("A", 0.5, 50.0, 0.9)
    sp = chebyshev.spectrum(state, 6, vectors=True)
    g = chebyshev.grid(sp.info["N"])
    for m in sp.modes:
        vec = m.vector
        assert set(vec) == {"nu", "u", "v", "T"}
        y = vec["nu"][0]
        assert np.array_equal(y, g.y)
        nu, u, v, T = (vec[k][1] for k in ("nu", "u", "v", "T"))
        assert np.abs(nu).max() == pytest.approx(1.0, rel=1e-14)
        for f in (u, v):
            assert f[0] == 0 and f[-1] == 0
        dT = g.D @ T
        assert max(abs(dT[0]), abs(dT[-1])) <= 1e-9 * np.abs(dT).max()
        # mass equation in physical units: ω ν' = −ν0 v'_y
        res = m.value * nu + state.nu * (g.D @ v)
        assert np.abs(res).max() <= 1e-7 * abs(m.value)  # a wrong unscaling gives O(1)
    # stationary mode 1 is cos(π(y + 1/2)) in ν'
    m1 = sp.least_stable
    assert m1.n == 1 and m1.kind == "stationary"
    c = np.cos(np.pi * (g.y + 0.5))
    nu1 = m1.vector["nu"][1]
    assert np.abs(nu1 - c * (nu1 @ c) / (c @ c)).max() <= 1e-8


def test_conjugate_pairs_exact() -> None:
    sp = chebyshev.spectrum(UniformState("Ad", 0.1, 100.0, 0.9), 6)
    v = sp.values
    for a, b in zip(v[::2], v[1::2]):
        assert a.imag > 0 and b == np.conj(a)


@pytest.mark.parametrize("kw", [dict(N=7), dict(N=401), dict(N=20.5), dict(nev=0), dict(nev=2.5)])
def test_bad_input(kw: dict) -> None:
    with pytest.raises(InputError):
        chebyshev.spectrum(UniformState("A", 0.5, 50.0), **kw)


@pytest.mark.parametrize("model, nu, H, e", [("A", 0.01, 1.0, 0.99999), ("B", 0.85, 1.0, 0.99999)])
def test_crosscheck_flags_the_rounding_of_the_collocation_pencil(model, nu, H, e) -> None:
    """Stress cells where N = 48 was silently off route 1 with the wheel's LAPACK (3e-4
    and 1.6e-8 relative, the n = 0 mode at e -> 1; Debian's LAPACK returns no mode at
    the first): through the dispatcher, with the N + 8 cross-check, the result agrees
    to 1e-8 or is flagged, and where the plain route was silently wrong it is flagged."""
    from fem_band.spectra import analytic
    from fem_band.spectra.dispatch import spectrum as routed

    state = UniformState(model, nu, H, e)
    ref = analytic.spectrum(state, 1).modes[0].value
    plain = chebyshev.spectrum(state, 1)
    checked = routed(state, 1, "chebyshev")
    if checked.complete:
        assert abs(checked.modes[0].value - ref) <= 1e-8 * abs(ref)
    silent = plain.complete and plain.modes and abs(plain.modes[0].value - ref) > 1e-8 * abs(ref)
    if silent:
        assert not checked.complete and any(w.startswith("inconsistent") for w in checked.warnings)


def test_crosscheck_passes_where_route_2_is_right() -> None:
    state = UniformState("A", 0.5, 50.0, 0.9)
    from fem_band.spectra.dispatch import spectrum as routed

    sp = routed(state, 6, "chebyshev")
    assert sp.complete and sp.info["crosscheck"]["max_rel_diff"] <= chebyshev.CROSSCHECK_TOL

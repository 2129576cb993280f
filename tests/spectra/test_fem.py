"""Route 3 (FEM + SLEPc) against route 1 (analytical dispersion relation).

Tolerances: eigenvalues are compared by |Δω|/|ω| (relative); the default
resolution must reach 1e-8 on the 6 leading eigenvalues.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pytest.importorskip("dolfinx")

from fem_band.core.errors import InputError  # noqa: E402
from fem_band.physics.uniform import (
    UniformState,
    neutral_gap,  # noqa: E402
)
from fem_band.spectra import analytic  # noqa: E402
from fem_band.spectra.fem import (
    EigenSettings,
    StabilitySolver,
    solver_for,  # noqa: E402
)

CASES = [("A", 0.5, 50.0), ("A", 0.2, 100.0), ("Ad", 0.1, 100.0), ("Bp", 0.75, 20.0), ("C", 0.6, 30.0)]


def rel(a: complex, b: complex) -> float:
    return abs(a - b) / abs(b)


@pytest.mark.parametrize("model,nu,H", CASES)
def test_six_leading_eigenvalues_match_analytic(model: str, nu: float, H: float) -> None:
    st = UniformState(model, nu, H, 0.9)
    fem_s = solver_for(model).spectrum(st, 6)
    ref = analytic.spectrum(st, 6)
    assert fem_s.complete and fem_s.info["dropped"] == 0
    for a, b in zip(fem_s.modes, ref.modes, strict=True):
        assert rel(a.value, b.value) <= 1e-8, (a, b)
        assert a.n == b.n and a.kind == b.kind


def test_ad_low_density_is_travelling() -> None:
    s = solver_for("Ad").spectrum(UniformState("Ad", 0.1, 100.0, 0.9), 2)
    lead = s.least_stable
    assert lead.value.real > 0 and lead.kind == "travelling"
    # conjugate partner reported next, exactly conjugate (real arithmetic)
    assert s.modes[1].value == np.conj(lead.value)


def test_no_spurious_finite_eigenvalue_in_a_long_list() -> None:
    """The 24 leading FEM eigenvalues are the 24 leading analytical ones: no
    spurious finite eigenvalue from Dirichlet rows, the border or the pairing."""
    st = UniformState("A", 0.5, 50.0, 0.9)
    s = StabilitySolver("A", degree=6, cells=40).spectrum(st, 24)
    ref = analytic.spectrum(st, 24)
    assert s.complete
    for a, b in zip(s.modes, ref.modes, strict=True):
        assert rel(a.value, b.value) <= 1e-6, (a, b)


def test_mass_mode_removed_by_the_border() -> None:
    st = UniformState("A", 0.5, 50.0, 0.9)
    raw = StabilitySolver("A", settings=EigenSettings(mass_constraint=False)).spectrum(st, 4, vectors=True)
    zeros = [m for m in raw.modes if abs(m.value) < 1e-12]
    assert len(zeros) == 1, "without the border the neutral mass mode is there"
    nu_part = zeros[0].vector["nu"][1]
    assert np.ptp(np.real(nu_part)) < 1e-8 * np.abs(nu_part).max()  # ν' = const
    bordered = solver_for("A").spectrum(st, 8)
    assert all(abs(m.value) > 1e-8 for m in bordered.modes)


def test_mass_mode_not_reported_at_the_neutral_gap() -> None:
    """Exactly at H_1 the genuine mode n = 1 has ω = 0: it is reported, once,
    labelled n = 1; the mass mode is not."""
    Hn = float(neutral_gap("A", 0.5, 0.9, 1))
    s = solver_for("A").spectrum(UniformState("A", 0.5, Hn, 0.9), 3)
    near0 = [m for m in s.modes if abs(m.value) < 1e-10]
    assert len(near0) == 1 and near0[0].n == 1


def test_growth_rate_changes_sign_across_closed_form_neutral_gap() -> None:
    Hn = float(neutral_gap("A", 0.5, 0.9, 1))
    solver = solver_for("A")
    below = solver.spectrum(UniformState("A", 0.5, Hn * (1 - 1e-3), 0.9), 1).least_stable
    above = solver.spectrum(UniformState("A", 0.5, Hn * (1 + 1e-3), 0.9), 1).least_stable
    assert below.n == above.n == 1
    assert below.value.real < 0 < above.value.real
    # and the analytical stationary root vanishes there (to rounding)
    w = analytic.mode_eigenvalues("A", 0.5, Hn, 0.9, 1)
    assert np.min(np.abs(w)) < 1e-14


def test_kn_over_H_invariance() -> None:
    """Mode n at gap H has the eigenvalues of mode 2n at gap 2H."""
    solver = solver_for("C")
    s1 = solver.spectrum(UniformState("C", 0.6, 30.0, 0.9), 6)
    s2 = StabilitySolver("C", cells=40).spectrum(UniformState("C", 0.6, 60.0, 0.9), 24)
    for m in s1.modes:
        partners = [x for x in s2.modes if x.n == 2 * m.n and x.kind == m.kind]
        assert partners, f"mode {m.n} at H=30 has no partner 2n at H=60"
        best = min(partners, key=lambda x: abs(x.value - m.value))
        assert rel(best.value, m.value) <= 1e-9


@pytest.mark.parametrize("degree,cells", [(2, (32, 64, 128)), (3, (16, 32, 64))])
def test_mesh_convergence_rate(degree: int, cells: tuple[int, ...]) -> None:
    """Eigenvalue error falls like h^(2p) (Galerkin superconvergence), measured
    on the least-stable mode and on the n = 1 sound wave."""
    st = UniformState("A", 0.5, 50.0, 0.9)
    ref = analytic.spectrum(st, 6).modes
    errs = []
    for c in cells:
        s = StabilitySolver("A", degree=degree, cells=c).spectrum(st, 6, label=False)
        errs.append([rel(s.modes[i].value, ref[i].value) for i in (0, 4)])
    errs = np.array(errs)
    rates = np.log2(errs[:-1] / errs[1:])
    assert np.all(rates[-1] >= 2 * degree - 0.3), rates
    assert np.all(rates[-1] <= 2 * degree + 1.0), rates


def test_eigenvectors_only_on_request_and_labelled_by_shape() -> None:
    st = UniformState("A", 0.5, 100.0, 0.9)
    solver = solver_for("A")
    plain = solver.spectrum(st, 3)
    assert all(m.vector is None for m in plain.modes)
    with_vec = solver.spectrum(st, 3, vectors=True)
    for m in with_vec.modes:
        y, nu = m.vector["nu"]
        # density eigenfunction ∝ cos(nπ(y + 1/2)): n sign changes
        crossings = np.count_nonzero(np.diff(np.sign(np.real(nu[np.abs(nu) > 1e-6]))))
        assert crossings == m.n


def test_options_prefix_reaches_slepc() -> None:
    from fem_band.core.compat import PETSc

    opts = PETSc.Options()
    opts.setValue("fem_band_test_eps_type", "lapack")
    try:
        s = StabilitySolver("A", cells=8, prefix="fem_band_test_").spectrum(UniformState("A", 0.5, 50.0, 0.9), 2)
    finally:
        opts.delValue("fem_band_test_eps_type")
    assert s.info["eps_type"] == "lapack"
    ref = analytic.spectrum(UniformState("A", 0.5, 50.0, 0.9), 2)
    assert rel(s.modes[0].value, ref.modes[0].value) < 1e-8


def test_forms_compile_once_per_solver() -> None:
    solver = StabilitySolver("A", cells=8)
    forms = (solver.disc.a, solver.disc.b)
    for H in (20.0, 40.0, 80.0):
        solver.spectrum(UniformState("A", 0.5, H, 0.9), 1)
    assert (solver.disc.a, solver.disc.b) == forms and solver.nassemble == 3


def test_bad_resolution_and_model_mismatch() -> None:
    with pytest.raises(InputError, match="degree"):
        StabilitySolver("A", degree=1)
    with pytest.raises(InputError, match="cells"):
        StabilitySolver("A", cells=0)
    with pytest.raises(InputError, match="model"):
        solver_for("A").spectrum(UniformState("C", 0.5, 10.0, 0.9), 1)


def test_small_gap_thermal_mode_and_accumulation_point_on_every_route() -> None:
    """At H = 1 the least-stable eigenvalue is the n = 0 temperature mode
    ω = −sqrt(f2 f5)/ν, and the rest of the spectrum accumulates at
    ω∞ = −ν p_ν/(ζ + μ): all three routes say so, with the same numbers."""
    from fem_band.physics.uniform import accumulation_rate, thermal_mode_rate
    from fem_band.spectra import chebyshev, fem

    st = UniformState("A", 0.5, 1.0, 0.9)
    w_T = float(thermal_mode_rate("A", 0.5, 0.9))
    w_inf = float(accumulation_rate("A", 0.5, 0.9))
    f = st.model.coefficients(0.5, 0.9)
    assert w_T == pytest.approx(-np.sqrt(f[1] * f[4]) / 0.5, rel=1e-15)
    for s in (analytic.spectrum(st, 6), chebyshev.spectrum(st, 6), fem.spectrum(st, 6)):
        assert s.accumulation == pytest.approx(w_inf, rel=1e-14)
        assert s.complete and s.modes[0].n == 0
        assert rel(s.modes[0].value, w_T) <= 1e-9
        assert all(m.value.real > w_inf for m in s.modes)


# Points where SLEPc's value on the assembled pencil carries a rounding error far
# above 1e-8 (its entries reach ~rho (cells p)^2 while |w| is small): measured before
# polishing 2.9e-8, 4.3e-8, 5.5e-8 and 3 % relative; after it 2e-13, 1e-11, 4e-13, 1.3e-9.
ILL_CONDITIONED = [
    ("A", 0.01, 2.0, 0.9, 1e-10),
    ("Bk", 0.89, 100.0, 0.9, 1e-10),
    ("Ad", 0.35451612903225804, 242.0, 0.9, 1e-10),
    ("A", 1e-3, 1.0, 0.99999, 1e-8),
]


@pytest.mark.parametrize("model, nu, H, e, tol", ILL_CONDITIONED)
def test_polished_leading_eigenvalue_is_accurate_where_the_pencil_is_ill_conditioned(
    model: str, nu: float, H: float, e: float, tol: float
) -> None:
    """The two-sided Rayleigh quotient of the forms restores the leading eigenvalue
    to the analytical one (route 1), and reports how far it still moved."""
    state = UniformState(model, nu, H, e)
    ref = analytic.spectrum(state, 1).modes[0].value
    spec = StabilitySolver(model, degree=6, cells=20).spectrum(state, 2)
    w = spec.modes[0].value
    assert abs(w - ref) <= tol * abs(ref)
    assert spec.info["polish_spread"] <= 1e-8
    assert not any(m.startswith("polish rejected") for m in spec.warnings)


def test_polish_can_be_switched_off_and_then_the_rounding_is_flagged() -> None:
    """Without polishing the same point carries SLEPc's rounding, and the a-priori
    estimate eps rho (cells p)^2/|w| attaches an ill-conditioned warning."""
    state = UniformState("A", 1e-3, 1.0, 0.99999)
    spec = StabilitySolver("A", degree=6, cells=20, settings=EigenSettings.of(polish=False)).spectrum(state, 1)
    assert any(m.startswith("ill-conditioned") for m in spec.warnings)
    assert not spec.complete


def test_isolated_eigenvalue_far_right_of_the_shift_is_found() -> None:
    """Model C near its viscosity divergence at a small gap: n = 1 grows at 6.61,
    n = 2 at 0.10 (route 1). Shift-and-invert at sigma = 0.1 alone returns the
    eigenvalues of real part nearest sigma and reported 0.10 as leading; the
    low-mode Ritz probe starts sigma right of 6.61."""
    state = UniformState("C", 0.709, 1.0, 0.5)
    ref = analytic.spectrum(state, 2).modes
    spec = StabilitySolver("C", degree=6, cells=20).spectrum(state, 2)
    assert [m.n for m in spec.modes] == [1, 2]
    for m, r in zip(spec.modes, ref):
        assert abs(m.value - r.value) <= 1e-10 * abs(r.value)
    assert spec.info["probe"] == pytest.approx(ref[0].value.real, rel=1e-3)
    unprobed = StabilitySolver("C", degree=6, cells=20, settings=EigenSettings.of(probe_modes=0)).spectrum(state, 1)
    assert unprobed.modes[0].n == 2  # the failure the probe exists for


def test_polish_survives_an_exactly_singular_factorisation(monkeypatch: pytest.MonkeyPatch) -> None:
    """SuperLU reports a zero pivot for A − wB at SLEPc's w (seen in the stress run,
    D, nu = 0.01, e = 0.99, H = 1: the value went out unpolished, 1.1e-7 off and
    unflagged); the polish nudges the shift and still converges."""
    import scipy.sparse.linalg as spla

    real_splu = spla.splu
    calls = {"n": 0}

    def flaky(K, *a, **k):
        calls["n"] += 1
        if calls["n"] == 1:
            raise RuntimeError("Factor is exactly singular")
        return real_splu(K, *a, **k)

    monkeypatch.setattr(spla, "splu", flaky)
    state = UniformState("D", 0.01, 1.0, 0.99)
    ref = analytic.spectrum(state, 1).modes[0].value
    spec = StabilitySolver("D", degree=6, cells=20).spectrum(state, 1)
    assert calls["n"] >= 2
    assert abs(spec.modes[0].value - ref) <= 1e-11 * abs(ref)
    assert not spec.warnings


def test_no_false_flag_at_a_neutral_point() -> None:
    """At the closed-form neutral gap the leading eigenvalue is 0 to rounding; its
    relative polish movement is meaningless there and must not flag the result."""
    H = float(neutral_gap("A", 0.5, 0.9, 1))
    solver = StabilitySolver("A", degree=6, cells=20)
    spec = solver.spectrum(UniformState("A", 0.5, H, 0.9), 2)
    assert abs(spec.modes[0].value) <= 1e-12 * solver.rate_scale
    assert not spec.warnings and spec.complete


def test_a_solve_does_not_depend_on_the_solves_before_it() -> None:
    """The solver reuses its PETSc/SLEPc objects between base states; the result at
    a point must not depend on what was solved before (MPI ranks see different
    sequences). Ad travelling wave: its growth rate is 2.5e-4 of |w| = 0.1."""
    solver = StabilitySolver("Ad", degree=6, cells=20)
    a = UniformState("Ad", 0.3258064516129032, 106.0, 0.9)
    first = solver.spectrum(a, 2).modes[0].value
    solver.spectrum(UniformState("Ad", 0.3, 100.0, 0.9), 2)
    solver.spectrum(UniformState("Ad", 0.6, 20.0, 0.9), 2)
    assert solver.spectrum(a, 2).modes[0].value == first


def test_polish_of_a_badly_conditioned_pencil() -> None:
    """C, nu = 0.709, e = 0.99999, H = 1: SLEPc's value of the n = 0 mode is 1e-7 off
    (rounding estimate eps r/|w| ~ 1e-4). The polish factorises K^T (column pivoting
    of K = A - wB): with K's own row-pivoted LU it ended 1.6e-8 off with its last
    step moving 3e-9 (unflagged by the movement); now it is at rounding. Where the
    estimate times POLISHED_SHARE exceeds cond_tol (40 cells: 2.8e-4 x 1e-4) the
    value is flagged a priori, however still its last step."""
    from fem_band.spectra.fem.eigen import POLISHED_SHARE

    state = UniformState("C", 0.709, 1.0, 0.99999)
    ref = analytic.spectrum(state, 1).modes[0].value
    solver = StabilitySolver("C", degree=6, cells=20)
    spec = solver.spectrum(state, 1)
    assert abs(spec.modes[0].value - ref) <= 1e-12 * abs(ref)
    assert not spec.warnings
    fine = StabilitySolver("C", degree=6, cells=40)
    spec = fine.spectrum(state, 1)
    est = np.finfo(float).eps * fine.pencil().fastest_rate / abs(ref)
    assert POLISHED_SHARE * est > fine.settings.checks.cond_tol
    assert any("ill-conditioned" in w for w in spec.warnings) and not spec.complete


def test_fastest_rate_bounds_the_unpolished_error() -> None:
    """SLEPc's unpolished eigenvalue is within a small multiple of eps r of the
    discrete one (measured <= 3x over 2041 modes but for non-normal travelling waves
    of Ad, up to 49x at this point); at e -> 1 the energy rows carry r, which the
    earlier estimate eps rho (cells p)^2 missed by 2e7 here (a travelling wave 7.6e-9
    off went out unpolished and unflagged)."""
    state = UniformState("Ad", 0.001, 100.0, 0.99999)
    ref = analytic.spectrum(state, 6).values
    raw = StabilitySolver("Ad", degree=8, cells=8, settings=EigenSettings.of(polish=False))
    spec = raw.spectrum(state, 6)
    r = raw.pencil().fastest_rate
    for w in spec.values:
        err = np.min(np.abs(ref - w))
        # absolute: eps r sets the scale (this wave: 49x in the venv, 101x on Debian's stack)
        assert err <= 1000 * np.finfo(float).eps * r
        assert err > 100 * np.finfo(float).eps * raw.rate_scale * (8 * 8) ** 2 or err < 1e-14 * abs(w)
    # and the default polishes those whose estimate exceeds polish_above: all at rounding
    pol = StabilitySolver("Ad", degree=8, cells=8).spectrum(state, 6)
    assert max(np.min(np.abs(ref - w)) / abs(w) for w in pol.values) <= 1e-12


def test_a_user_shift_starts_the_search_and_re_targeting_still_moves_it() -> None:
    """-fem_band_eps_target left of the leading eigenvalue: the solver starts there and
    moves right (before, the option overrode every re-target and the solve gave up)."""
    from fem_band.core.compat import PETSc

    opts = PETSc.Options()
    opts.setValue("fem_band_eps_target", 1e-5)
    try:
        state = UniformState("A", 0.5, 50.0, 0.9)
        spec = StabilitySolver("A", degree=6, cells=20).spectrum(state, 1)
    finally:
        opts.delValue("fem_band_eps_target")
    ref = analytic.spectrum(state, 1).modes[0].value
    assert spec.info["target"] > 3e-4  # moved right of the leading eigenvalue (probe or re-target)
    assert abs(spec.modes[0].value - ref) <= 1e-10 * abs(ref)


def test_slepc_stopping_short_of_the_requested_pairs_is_not_complete() -> None:
    """SLEPc at its iteration limit with fewer pairs than requested: the pairs it has
    need not be those nearest the shift (Ad, nu = 0.5, e = 0.5, H = 1e3: 2 of 9, a
    travelling wave reported as leading where the leader is a stationary mode)."""
    state = UniformState("A", 0.5, 50.0, 0.9)
    spec = StabilitySolver("A", cells=12, settings=EigenSettings.of(max_it=1)).spectrum(state, 6)
    assert spec.info["converged_pairs"] < 14
    assert not spec.complete and any(w.startswith("not converged") for w in spec.warnings)
    assert StabilitySolver("A", cells=12).spectrum(state, 6).complete


def test_a_leader_missed_by_slepc_is_caught_by_the_ritz_probe(monkeypatch: pytest.MonkeyPatch) -> None:
    """If the eigensolver's pairs lack the leader (simulated: the leading pair is
    dropped), the low-mode Ritz probe of the uniform state, right of the reported
    leader, makes the result incomplete with a "missed leader" warning."""
    solver = StabilitySolver("A", cells=12)
    real = solver._eigs

    def without_leader(*args, **kw):
        eigs = real(*args, **kw)
        return dataclasses.replace(eigs, pairs=eigs.pairs[1:])

    monkeypatch.setattr(solver, "_eigs", without_leader)
    spec = solver.spectrum(UniformState("A", 0.5, 50.0, 0.9), 2)
    assert spec.values[0].real < 0  # the unstable n = 1 mode is gone from the list
    assert not spec.complete and any(w.startswith("missed leader") for w in spec.warnings)


def test_mode_labels_of_large_meshes_by_dct_agree_with_the_projection(monkeypatch: pytest.MonkeyPatch) -> None:
    """Above LABEL_BASIS_ENTRIES the labels come from the DCT/DST of the resampled
    fields (no dense Fourier basis, which was ~3 GB at 3300 cells); on a mesh where
    both run they give the same mode numbers (A, nu = 0.5, e = 0.9, H = 300: n = 6 … 11)."""
    import fem_band.spectra.fem.eigen as E
    import fem_band.spectra.fem.labels as L

    state = UniformState("A", 0.5, 300.0, 0.9)
    cells = E.default_cells(300.0, 0.9)
    projected = E.StabilitySolver("A", cells=cells).spectrum(state, 6)  # 70 cells: below the limit
    monkeypatch.setattr(L, "LABEL_BASIS_ENTRIES", 0)
    dct = E.StabilitySolver("A", cells=cells).spectrum(state, 6)
    ref = analytic.spectrum(state, 6)
    assert [m.n for m in projected.modes] == [m.n for m in dct.modes] == [m.n for m in ref.modes]

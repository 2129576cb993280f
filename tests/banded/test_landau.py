"""The Landau coefficients of mode n (fem_band.banded.landau) against independent truth:
the computed banded branch (SNES continuation), the eigenvalue's finite difference,
refinement, and the exact invariances of the equations (docs/landau.md)."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

pytest.importorskip("dolfinx")

from fem_band.banded.api import problem  # noqa: E402
from fem_band.banded.landau import landau, solver_for  # noqa: E402
from fem_band.physics.models import get_model  # noqa: E402
from fem_band.physics.uniform import UniformState, neutral_gap  # noqa: E402

E = 0.9

# (model, ν̄, side of H_n where the branch is, ε of the order-3 check, ε of the order-5 check).
# The ε ranges are where the leading error term dominates (measured, docs/landau.md):
# B, C, D at ν̄ = 0.5 have their fold (or a fast-varying a5) within 1e-2 of H_1.
CASES = [
    ("A", 0.5, +1, (1e-2, 1e-3, 1e-4), (1e-2, 1e-3, 1e-4)),
    ("B", 0.5, +1, (1e-4, 1e-5), (1e-4, 1e-5)),
    ("C", 0.5, +1, (1e-4, 1e-5), (1e-4, 1e-5)),
    ("D", 0.5, +1, (1e-4, 1e-5), (1e-4, 1e-5)),
    ("B", 0.3, -1, (1e-3, 1e-4), (1e-3, 1e-4)),
    ("C", 0.3, -1, (1e-3, 1e-4), (1e-2, 1e-3)),
    ("D", 0.3, -1, (1e-3, 1e-4), (1e-3, 1e-4)),
]


@lru_cache(maxsize=64)
def _banded_deviation(model: str, nu: float, H: float, side: int, eps: float) -> float:
    """max|ν − ν̄| of the banded state at H, continued from the FEM bifurcation point."""
    pb = problem(model, E)
    bif = pb.bifurcation(nu, 1)
    br = pb.branch_from_bifurcation(
        nu, H, n=1, sign=1, ds=min(0.05, 2 * eps), record=False, require_target=True, bif=bif, subcritical=side < 0
    )
    st = br.states[-1]
    assert abs(st.H - H) <= 1e-9 * H
    return max(st.nu_max - nu, nu - st.nu_min)


@pytest.mark.parametrize("model,nu,side,eps3,eps5", CASES, ids=[f"{c[0]}-{c[1]}" for c in CASES])
def test_predicted_band_matches_the_branch_with_error_falling_like_eps(
    model: str, nu: float, side: int, eps3: tuple[float, ...], eps5: tuple[float, ...]
) -> None:
    """nu_deviation_predicted at H = H_1(1 ± ε) vs the continued branch: the order-3
    relative error falls like ε (each tenfold step in ε: ratio in [0.05, 0.2]), the
    order-5 one like ε² (ratio in [0.003, 0.03]); at the smallest ε below 2e-3 and 1e-6."""
    Hn = float(neutral_gap(model, nu, E, 1))
    for order, eps_list, (lo, hi), floor in ((3, eps3, (0.05, 0.2), 2e-3), (5, eps5, (0.003, 0.03), 1e-6)):
        rel = []
        for eps in eps_list:
            H = Hn * (1 + side * eps)
            r = landau(model, nu, H, E, order=order)
            assert r.kind == ("supercritical" if side > 0 else "subcritical")
            assert r.nu_deviation_predicted is not None
            dev = _banded_deviation(model, nu, H, side, eps)
            rel.append(abs(r.nu_deviation_predicted - dev) / dev)
        ratios = [b / a for a, b in zip(rel, rel[1:])]
        assert all(lo <= q <= hi for q in ratios), (order, rel)
        assert rel[-1] < floor, (order, rel)


def test_b_is_zero_for_odd_n_and_mode_2_at_2H_is_mode_1_at_H() -> None:
    """b = 0 to rounding for n = 1 (the reflection y → −y, u → −u, v → −v maps the mode onto
    minus itself). Mode 2 at gap 2H is mode 1 at gap H mirrored about the mid-plane (the
    equations have no length but the gap): c, a3, a5 coincide to 1e-9 and b vanishes too."""
    Hn = float(neutral_gap("A", 0.5, E, 1))
    r1 = landau("A", 0.5, Hn * 1.001, E, order=5)
    r2 = landau("A", 0.5, 2 * Hn * 1.001, E, mode=2, order=5)
    for r in (r1, r2):
        assert abs(r.b) <= 1e-10 * abs(r.a3)
        assert r.a4 is not None and abs(r.a4) <= 1e-10 * abs(r.a3)
    assert abs(r2.c - r1.c) <= 1e-9 * abs(r1.c)
    assert abs(r2.a3 - r1.a3) <= 1e-9 * abs(r1.a3)
    assert r1.a5 is not None and r2.a5 is not None and abs(r2.a5 - r1.a5) <= 1e-9 * abs(r1.a5)
    assert abs(2 * r2.c_H - r1.c_H) <= 1e-9 * abs(r1.c_H)  # dc/dH scales as 1/H


def test_coefficients_converge_under_degree_and_mesh_refinement() -> None:
    """a3 (and c) converge spectrally in the degree (6 cells: p = 5 and 7 against 8 differ
    by < 1e-7 and < 1e-11 relative; measured 1.6e-8, 1.2e-14) and as h^6 at degree 3
    (16, 32, 64 cells: successive error ratios ≥ 32, measured 58 and 62). Order 3 only,
    to keep the forms compiled few; a5 is checked by the ε² convergence to the branch."""
    Hn = float(neutral_gap("A", 0.5, E, 1))
    H = Hn * 1.001
    ref = landau("A", 0.5, H, E, order=3, cells=6, degree=8)
    for deg, tol in ((5, 1e-7), (7, 1e-11)):
        r = landau("A", 0.5, H, E, order=3, cells=6, degree=deg)
        assert abs(r.a3 - ref.a3) <= tol * abs(ref.a3)
        assert abs(r.c - ref.c) <= 100 * tol * abs(ref.c)
    err = [abs(landau("A", 0.5, H, E, order=3, cells=c, degree=3).a3 - ref.a3) for c in (16, 32, 64)]
    assert err[0] / err[1] >= 32 and err[1] / err[2] >= 32, err


def test_coefficients_do_not_depend_on_the_eigenvectors_normalisation() -> None:
    """The expansion from q1 × (−3.7) and q1* × 1e4 (the convention applied to q1, the
    adjoint entering only as ratios) gives the same coefficients to 1e-12."""
    m = get_model("A")
    Hn = float(neutral_gap(m, 0.5, E, 1))
    st = UniformState(m, 0.5, Hn * 1.001, E)
    S = solver_for(m, 9, 8)
    _, r, left, _ = S.mode(st, 1)
    a = S.expand(st, 1, 5)
    b = S.expand(st, 1, 5, q1=-3.7 * r, q1adj=1e4 * left)
    for k in range(1, 6):
        assert abs(a.g[k] - b.g[k]) <= 1e-12 * max(abs(a.g[3]), abs(a.g[k])), k
    assert np.allclose(a.q[2], b.q[2], rtol=0, atol=1e-12 * np.abs(a.q[2]).max())


def test_mass_and_solvability_hold_at_every_order_and_dc_dH_is_the_eigenvalue_slope() -> None:
    """∫ν_k = 0 and the two border multipliers (mass, adjoint) vanish to rounding (1e-11
    of the forcing) at each order; dc/dH by perturbation of the pencil matches the centred
    difference of the FEM eigenvalue (δH = 1e-4 H) to 1e-6."""
    m = get_model("A")
    H = float(neutral_gap(m, 0.5, E, 1)) * 1.001
    r = landau(m, 0.5, H, E, order=5, cells=9, degree=8)
    assert set(r.checks) == {
        f"order{k}_{w}" for k in range(2, 6) for w in ("mass", "mass_multiplier", "adjoint_multiplier")
    }
    assert all(v <= 1e-11 for v in r.checks.values()), r.checks
    S = solver_for(m, 9, 8)
    d = 1e-4 * H
    cp, cm = (S.mode(UniformState(m, 0.5, h, E), 1)[0] for h in (H + d, H - d))
    assert abs(r.c_H - (cp - cm) / (2 * d)) <= 1e-6 * abs(r.c_H)
    # and the predictions follow from the coefficients: A_eq² = −c/a3 at order 3
    r3 = landau(m, 0.5, H, E, order=3, cells=9, degree=8)
    assert r3.amplitude_equilibrium is not None
    assert abs(r3.amplitude_equilibrium**2 + r3.c / r3.a3) <= 1e-12 * abs(r3.c / r3.a3)
    assert r3.amplitude_threshold is None


def test_subcritical_threshold_on_the_stable_side() -> None:
    """Below H_1 of a subcritical case (B, ν̄ = 0.3) the uniform state is linearly stable
    (c < 0) and the threshold amplitude is the unstable branch state, A_th² = −c/a3 at order 3;
    there is no saturated state at order 3."""
    Hn = float(neutral_gap("B", 0.3, E, 1))
    r = landau("B", 0.3, Hn * 0.999, E, order=3)
    assert r.kind == "subcritical" and r.c < 0 < r.a3
    assert r.amplitude_threshold is not None and r.amplitude_equilibrium is None
    assert abs(r.amplitude_threshold**2 + r.c / r.a3) <= 1e-12 * abs(r.c / r.a3)
    # at order 5 (a5 < 0) the quintic has a second, stable root at A ≈ 2: ν would leave
    # (0, ν_lim) there, so it is listed as unphysical and not reported as saturation
    r5 = landau("B", 0.3, Hn * 0.999, E, order=5)
    assert r5.a5 is not None and r5.a5 < 0 and r5.amplitude_equilibrium is None
    far = [q for q in r5.equilibria if q["stable"]]
    assert len(far) == 1 and far[0]["A"] > 1.5 and far[0]["physical"] is False


def test_bad_input_names_the_parameter() -> None:
    from fem_band.core.errors import InputError

    for kw, needle in (({"order": 4}, "order"), ({"mode": 0}, "mode"), ({"mode": 1.5}, "mode")):
        with pytest.raises(InputError, match=needle):
            landau("A", 0.5, 40.0, E, **kw)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="nu"):
        landau("A", 1.5, 40.0, E)


def test_quintic_fold_approaches_the_computed_fold_as_it_nears_H1() -> None:
    """C near its tricritical density (a3 = 0 at ν̄_c = 0.52748 at H_1, a5 > 0): the branch
    leaves H_1 upwards and folds back. The order-5 fold's distance from H_1 over the
    computed one (continuation, folds by Newton on the extended system) tends to 1 as the
    fold nears H_1: measured 1.41, 1.18, 1.086 at ν̄ = 0.50748, 0.51748, 0.52248 (fold
    3.1e-3, 8.4e-4, 2.2e-4 of H_1 above it)."""
    pb = problem("C", E)
    ratios = []
    for nu in (0.50748, 0.51748, 0.52248):
        Hn = float(neutral_gap("C", nu, E, 1))
        r = landau("C", nu, Hn, E, order=5)
        assert r.kind == "supercritical" and r.a5 is not None and r.a5 > 0 and r.H_fold_predicted is not None
        bif = pb.bifurcation(nu, 1)
        br = pb.branch_from_bifurcation(
            nu, Hn * (1 - 1e-3), n=1, sign=1, ds=0.01, record=False, bif=bif, subcritical=True
        )
        assert len(br.folds) == 1
        ratios.append((r.H_fold_predicted - Hn) / (br.folds[0] - Hn))
    assert ratios[0] > ratios[1] > ratios[2] > 1.0, ratios
    assert ratios[2] < 1.12, ratios


@pytest.mark.parametrize("model,nu,side", [("A", 0.5, +1), ("B", 0.3, -1)])
def test_predicted_band_matches_the_reduced_bvp_started_from_the_prediction(model: str, nu: float, side: int) -> None:
    """The second route: solve_bvp of the reduced ODE (numpy laws, no FEM), started from
    the predicted density profile with the uniform P, S, converges to the banded state
    (not the uniform one) and its max|ν − ν̄| matches the order-3 prediction with error
    falling like ε (ratios in [0.05, 0.2]; measured 0.094, 0.098 for A and 0.063, 0.086
    for B) and the order-5 one to 1e-6 at ε = 1e-3 (measured 2.1e-7, 6.4e-8)."""
    from fem_band.banded.bvp import solve_banded
    from fem_band.physics.transport import transport_laws

    Hn = float(neutral_gap(model, nu, E, 1))
    rel = []
    for eps in (1e-2, 1e-3, 1e-4):
        H = Hn * (1 + side * eps)
        r = landau(model, nu, H, E, order=3)
        assert r.nu_profile is not None and r.nu_deviation_predicted is not None
        y, nu_pred = r.nu_profile
        state = UniformState(model, nu, H, E)
        laws = transport_laws(state.model, nu, state.T0, H, E)
        guess = {
            "y": y,
            "nu": nu_pred,
            "nu_y": np.gradient(nu_pred, y),
            "u": y.copy(),
            "P": float(laws.p),
            "S": float(laws.mu),
        }
        b = solve_banded(model, nu, H, E, guess)
        dev = max(b.nu_max - nu, nu - b.nu_min)
        assert dev > 0.5 * r.nu_deviation_predicted  # the band, not uniform shear
        rel.append(abs(r.nu_deviation_predicted - dev) / dev)
        if eps == 1e-3:
            r5 = landau(model, nu, H, E, order=5)
            assert r5.nu_deviation_predicted is not None
            assert abs(r5.nu_deviation_predicted - dev) <= 1e-6 * dev
    assert all(0.05 <= b / a <= 0.2 for a, b in zip(rel, rel[1:])), rel


def test_mode_far_above_its_neutral_gap_is_expanded() -> None:
    """At H = 8 H_1 (A, ν̄ = 0.5) modes 2 … 7 grow faster than mode 1, which is no longer
    among the few leading eigenvalues: it must still be found (not refused), with the
    eigenvalue of the dispersion relation of uniform shear (closed form, to 1e-9)."""
    from fem_band.spectra.analytic import mode_eigenvalues

    H = 300.0
    r = landau("A", 0.5, H, E, mode=1)
    exact = mode_eigenvalues("A", 0.5, H, E, 1)
    c = float(exact[np.argmin(np.abs(exact))].real)
    assert r.c > 0 and abs(r.c - c) <= 1e-9 * abs(c)


def test_a_high_mode_gets_a_mesh_that_resolves_it_and_is_mode_1_at_a_tenth_of_the_gap() -> None:
    """Mode 10 at gap 10 H is mode 1 at gap H repeated (the equations have no length but the
    gap): c and a3 coincide to 1e-8. The uniform-state mesh of H = 37.3 (8 cells at degree 8)
    gives mode 10 only 13 nodes per wavelength, too few to label it."""
    r10 = landau("A", 0.5, 37.3, E, mode=10)
    r1 = landau("A", 0.5, 3.73, E, mode=1)
    assert abs(r10.c - r1.c) <= 1e-8 * abs(r1.c)
    assert abs(r10.a3 - r1.a3) <= 1e-8 * abs(r1.a3)


@pytest.mark.parametrize(
    "nu,H,needle",
    [
        (0.01, 10.0, "below the accumulation point"),  # every root of mode 1 lies below w_inf
    ],
)
def test_a_mode_with_nothing_to_expand_is_refused_with_the_reason(nu: float, H: float, needle: str) -> None:
    from fem_band.core.errors import ConvergenceError

    with pytest.raises(ConvergenceError, match=needle):
        landau("A", nu, H, E, mode=1)


def test_an_equilibrium_beyond_the_expansions_reach_is_explained_not_silently_dropped() -> None:
    """A, ν̄ = 0.5, H = 2 (far below H_1): c < 0 < a3, so the cubic has the threshold
    √(−c/a3) = 0.543; its predicted density leaves (0, ν_lim), so none is reported, and the
    note must say so (a user reading kind = subcritical, threshold none, needs the reason)."""
    r = landau("A", 0.5, 2.0, E)
    A_th = float(np.sqrt(-r.c / r.a3))
    assert r.kind == "subcritical" and r.amplitude_threshold is None
    assert [q["physical"] for q in r.equilibria] == [False] and abs(r.equilibria[0]["A"] - A_th) <= 1e-12 * A_th
    assert r.note is not None and f"{A_th:.6g}" in r.note and "not reported" in r.note


def test_a_quintic_fold_beyond_the_expansions_reach_is_not_reported() -> None:
    """B, ν̄ = 0.3, H = 0.985 H_1, order 5 (a3 > 0 > a5): the quintic folds at
    A_f = √(−a3/(2 a5)) ≈ 1.3, where ν̄ (1 + A cos) is already negative at a wall: that fold
    (mapped by the local dc/dH to H ≈ 7, a sixth of the gap) is no prediction. It is
    dropped like an unphysical equilibrium, and the note says so."""
    r = landau("B", 0.3, 47.5, E, order=5)
    assert r.a5 is not None and r.a3 > 0 > r.a5
    A_f = float(np.sqrt(-r.a3 / (2 * r.a5)))
    assert A_f > 1.0  # ν̄ A cos(π(y + ½)) alone exceeds ν̄: the density leaves (0, ν_lim)
    assert r.H_fold_predicted is None
    assert r.note is not None and f"fold at A = {A_f:.6g}" in r.note


@pytest.mark.parametrize("nu,H", [(0.08, 10.0), (0.02, 30.0)])
def test_a_mode_led_by_its_travelling_pair_gets_the_hopf_normal_form(nu: float, H: float) -> None:
    """A, ν̄ = 0.08, H = 10: mode 1's roots (dispersion relation) are a travelling pair
    ≈ −1.99 ± 2.78i and a stationary −2.32 above ω∞ ≈ −3.98; at ν̄ = 0.02, H = 30 its real
    roots lie below ω∞ and a complex pair above. Mode 1's slow dynamics is the pair's:
    expanding the stationary root would be an amplitude equation of nothing slow. Once
    refused (exit 3), now the Stuart–Landau normal form of the pair (fem_band.banded.hopf):
    its c is the pair's root, and a damped pair has no limit cycle."""
    from fem_band.banded.hopf import HopfResult
    from fem_band.spectra.analytic import mode_eigenvalues

    w = mode_eigenvalues("A", nu, H, E, 1)
    pair = complex(w[np.argmax(w.imag)])
    r = landau("A", nu, H, E)
    assert isinstance(r, HopfResult) and abs(r.c - pair) <= 1e-10 * abs(pair)
    assert r.amplitude_equilibrium is None and r.note is not None and "travelling" in r.note


def test_a_fold_mapped_to_H_by_a_dc_dH_that_no_longer_holds_is_not_reported() -> None:
    """A, ν̄ = 0.5, H = 300 ≈ 8 H_1, order 5 (a3 < 0 < a5): the quintic fold c_f = a3²/(4 a5)
    lies 145 gap units away by the local dc/dH (< 0 here), but the exact eigenvalue of
    uniform shear there (dispersion relation) is ~10 c_f: the linear map is no map, and
    H_fold = 445 would be a number without meaning. Near H_1 the folds stay (the C fold
    test above)."""
    from fem_band.spectra.analytic import mode_eigenvalues

    r = landau("A", 0.5, 300.0, E, order=5)
    assert r.a5 is not None and r.a3 < 0 < r.a5
    c_f = r.a3**2 / (4 * r.a5)
    H_lin = 300.0 + (c_f - r.c) / r.c_H
    exact = mode_eigenvalues("A", 0.5, H_lin, E, 1)
    c_at = float(exact[np.argmin(np.abs(exact - c_f))].real)
    assert abs(c_at - c_f) > 0.3 * abs(c_f - r.c)  # 0.43 measured: far beyond the 10 % allowed
    assert r.H_fold_predicted is None and r.note is not None and "not linear over" in r.note

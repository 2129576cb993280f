"""Streamwise-varying perturbations of a banded state (model A, ν̄ = 0.5, e = 0.9, H = 50).

Second route: the Chebyshev k_x route (fem_band.spectra.chebyshev_kx, hand-written
variable-coefficient linearisation, no code shared with the FEM) about the same
state re-solved by the reduced BVP (fem_band.banded.bvp, solve_bvp). Measured
agreement of the six leaders at k = 1: 5.7e-13 (FEM wall24, p = 6; Chebyshev N = 64);
tolerance 1e-8.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("dolfinx")

from fem_band.banded.kx import banded_kx_solver, bvp_base, kx_grid, scan  # noqa: E402
from fem_band.spectra import chebyshev_kx  # noqa: E402

MODEL, NU, H, E = "A", 0.5, 50.0, 0.9


def nearest_rel(values: np.ndarray, ref: np.ndarray) -> float:
    return max(min(abs(v - r) for r in ref) / abs(v) for v in values)


@pytest.fixture(scope="module")
def banded():
    S, st = banded_kx_solver(MODEL, NU, H, E)
    return S, st, bvp_base(st, S.model, E)


def test_six_leading_agree_with_chebyshev_about_the_bvp_state(banded) -> None:
    S, _, base = banded
    f = S.solve(1.0, 6)
    c = chebyshev_kx.spectrum(base, 1.0, 8, N=64)
    assert f.complete and c.complete and len(f.modes) == 6
    assert nearest_rel(f.values, c.values) <= 1e-8
    assert f.values[5].real >= c.values[5].real - 1e-8 * abs(c.values[5])


def test_negative_kx_is_the_conjugate_where_the_spectrum_is_not_conjugation_closed(banded) -> None:
    """The band breaks the y → −y, x → −x symmetry: σ(L(k)) is not closed under
    conjugation, so ω(−k) = conj ω(k) from a solve at −k is a real check."""
    S, _, _ = banded
    p, m = S.solve(1.0, 6).values, S.solve(-1.0, 6).values
    assert nearest_rel(m, np.conj(p)) <= 1e-10
    assert nearest_rel(p[:1], np.conj(p)) > 1e-3  # the leader's conjugate is not an eigenvalue


def test_kx_zero_is_the_y_only_stability_of_the_state(banded) -> None:
    S, st, _ = banded
    ref = st.disc.eig
    from fem_band.banded.api import problem

    pb = problem(MODEL, E)
    ref.set_base(pb.base_function(st.z, st.H, st.disc), st.H, E)
    y = ref.solve(4).values
    got = S.solve(0.0, 4).values
    assert np.all(np.abs(got - y) <= 1e-12 * np.abs(y))


def test_long_wave_mode_of_the_band_by_both_routes(banded) -> None:
    """At k = 1e-3 the mass mode of k = 0 is a travelling long-wave mode; both routes
    give the same ω (1e-8 relative), growth positive: the state is unstable in 2D
    although stable to y-only perturbations (docs/kx.md)."""
    S, st, base = banded
    f = S.solve(1e-3, 4).values
    c = chebyshev_kx.spectrum(base, 1e-3, 4, N=64).values
    assert abs(f[0] - c[0]) <= 1e-8 * abs(c[0])
    assert f[0].real > 0 and abs(f[0].imag) > 0
    assert S.solve(0.0, 1).values[0].real < 0  # y-only: stable


def test_scan_resolves_kx_to_zero(banded) -> None:
    S, _, _ = banded
    g = kx_grid(2.0, linear=4, per_decade=1)
    assert g[0] == 0.0 and g[1] == pytest.approx(1e-4) and g[-1] == 2.0
    res = scan(S, g, nev=2)
    d = res.as_dict()
    assert [x["kx"] for x in d["kx_scan"]] == list(g)
    # the maximum refined off the grid (here between 1e-4 and 1e-2): at least the grid's,
    # and the growth of an actual solve at the reported k
    assert d["growth_max"] >= max(x["real"] for x in d["kx_scan"])
    w = S.solve(d["kx_most_dangerous"], 2).modes[0].value
    assert abs(w.real - d["growth_max"]) <= 1e-10 * abs(w)
    assert d["kx0_plus"]["kx"] == pytest.approx(1e-4)
    assert abs(res.kx0_plus) < 1e-3  # the long-wave mode: ω → 0 as k → 0⁺
    # the scan's continuation in k (each leader the next shift's hint) changes nothing
    alone = np.array([S.solve(float(k), 2).modes[0].value for k in g])
    assert np.all(np.abs(res.omega - alone) <= 1e-10 * np.abs(alone))
    assert res.kx0.real < 0 and d["stable_2d"] is False

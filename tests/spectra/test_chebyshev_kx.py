"""Route 2 at k_x ≠ 0 (fem_band.spectra.chebyshev_kx): the automatic N search is bounded and
convergent, k beyond the route's reach is refused, labels go by the value's error.

Truths: the route's own explicit N (a different grid), route 1 at the k → 0 limit (the
analytic dispersion relation), and the FEM k_x route at a benign point (dolfinx only).
Every assertion is on values, verdicts or the N the search chose (deterministic), none
on time. Tolerances: relative, stated at each test.
"""

from __future__ import annotations

import numpy as np
import pytest

import fem_band.spectra.chebyshev_kx as ck
from fem_band.core.errors import InputError
from fem_band.physics.uniform import UniformState
from fem_band.spectra import analytic
from fem_band.spectra.result import kind_of

#: issue 18's point: the former search ran to N = 400 (310 s) and returned an incomplete list
DILUTE = UniformState("A", 0.05, 5.0, 0.9)


def nearest(values: np.ndarray, w: complex) -> complex:
    return complex(values[np.argmin(np.abs(values - w))])


def test_auto_search_stops_at_the_first_agreeing_pair_and_matches_explicit_n() -> None:
    """A, ν = 0.05, H = 5, k = 0.1: the search starts at the y-only default N = 48 (every length
    scale is wider than that N resolves) and stops at N = 72, complete; its values agree with an
    explicit N = 48 solve to 1e-8 (measured 6.4e-10) and the labels say stationary (the
    leader 8.155e-4 is real by the (x, y) → (−x, −y) symmetry: a simple eigenvalue)."""
    sp = ck.spectrum(DILUTE, 0.1, 4)
    assert sp.complete, sp.warnings
    assert sp.info["N_tried"] == [48, 72] and sp.info["N"] == 72
    assert sp.info["crosscheck"]["max_rel_diff"] <= ck.CROSSCHECK_TOL
    ref = ck.spectrum(DILUTE, 0.1, 4, N=48)
    assert ref.complete and len(ref.modes) == len(sp.modes) == 2  # then the continuous spectrum
    assert sp.accumulation is not None and ref.accumulation == sp.accumulation
    for m in sp.modes:
        assert abs(m.value - nearest(ref.values, m.value)) <= 1e-8 * abs(m.value)
        assert m.kind == "stationary"
    assert 8.155e-4 < sp.modes[0].value.real < 8.156e-4


def test_ladder_and_start() -> None:
    """×1.5 from the start, N_MAX last; a last step within 5 % of N_MAX ends at N_MAX."""
    assert ck.ladder(48) == [48, 72, 108, 162, 243, 365, 400]
    assert ck.ladder(266) == [266, 400]
    assert ck.resolution_scales(DILUTE, 0.1).N_start == 48
    # the start grows with k: (A, 0.5, 50) at k = 1000 starts at 10/sqrt(|ω∞|/k) = 126
    assert ck.resolution_scales(UniformState("A", 0.5, 50.0, 0.9), 1e3).N_start == 126


@pytest.mark.parametrize("kx", [1e6, 1e300, 5900.0, 2700.0])
def test_kx_beyond_reach_is_refused_before_any_matrix(kx: float, monkeypatch: pytest.MonkeyPatch) -> None:
    """k = 1e6 (and 1e300, whose k² overflowed) at A (0.05, 5): even the lower bound on N
    (10/sqrt(|ω∞|/k) = 5.2e3) exceeds N_MAX, so no N the route can afford resolves the leaders
    (checked beyond the range: at k = 1e4 and N = 400 all leaders are unresolved). k = 5900 and
    2700: the lower bound (398, 269) is below N_MAX but above 266, the coarser N of the search's
    last pair (266, 400), which must resolve them too; the former range |kx| <= 5949 let 5900
    through to two dense solves that resolved nothing (measured: 400 dropped, incomplete).
    Refused with the state's range |kx| <= 2631 = |ω∞| (266/10)², no matrix built."""

    def boom(*a: object, **k: object) -> None:
        raise AssertionError("a pencil was built")

    monkeypatch.setattr(ck, "kx_pencil", boom)
    with pytest.raises(InputError, match=r"kx = (1e\+06|1e\+300|5900|2700) is outside the range .*\|kx\| <= 2631 "):
        ck.spectrum(DILUTE, kx, 4)
    with pytest.raises(InputError, match="kx"):
        ck.spectrum(DILUTE, kx, 4, N=48)


def test_the_search_is_bounded_and_says_why(monkeypatch: pytest.MonkeyPatch) -> None:
    """With the cap lowered to 96 (so that the test is cheap), A (0.5, 50) at k = 250 needs more
    (its layer |ω∞|/k = 0.025 gap widths: N ≈ 96–180 measured at k = 300): the search tries 63
    and 96 and stops there, incomplete, with the reason. At k = 300 the lower bound on N (68.6)
    exceeds 64, the coarser N of the last pair under this cap: refused, range stated."""
    monkeypatch.setattr(ck, "N_CAP", 96)
    state = UniformState("A", 0.5, 50.0, 0.9)
    sp = ck.spectrum(state, 250.0, 4)
    assert not sp.complete
    assert sp.info["N_tried"] == [63, 96]
    assert sp.warnings and sp.warnings[0].startswith("incomplete: ")
    assert "(N tried: 63, 96; N_MAX = 96)" in sp.warnings[0]
    with pytest.raises(InputError, match=r"kx = 300 is outside the range .*\|kx\| <= 261\.1 .*N = 64"):
        ck.spectrum(state, 300.0, 4)


@pytest.mark.parametrize("state", [DILUTE, UniformState("A", 0.5, 50.0, 0.9)])
def test_small_kx_tends_to_the_analytic_spectrum(state: UniformState) -> None:
    """k = 1e-8: every leading eigenvalue of route 1 (the 4×4 dispersion relation at k = 0) is
    one of the auto-N search's, to 1e-9 relative (the shift is O(k²); the long-wave mode
    ω ≈ i c k from the mass mode has no k = 0 counterpart and is not matched)."""
    ref = analytic.spectrum(state, 3)
    sp = ck.spectrum(state, 1e-8, 5)
    assert sp.complete, sp.warnings
    for m in ref.modes:
        assert abs(nearest(sp.values, m.value) - m.value) <= 1e-9 * abs(m.value) + 1e-13, m


def test_labels_go_by_the_value_and_its_error() -> None:
    """The one rule: stationary iff |Im ω| is within the value's (absolute) error of zero."""
    w = complex(8.155e-4, 5e-13)  # Im from rounding: relative 6e-10
    assert kind_of(w, error=1e-12) == "stationary"
    assert kind_of(w) == "travelling"  # no error given: only its own digits' rounding, 1e-10 |ω|
    assert kind_of(complex(-0.07, 0.48), error=1e-12) == "travelling"
    assert kind_of(complex(1.0, 0.0)) == "stationary"


def test_real_eigenvalues_at_large_n_are_stationary() -> None:
    """N = 243 at A (0.05, 5), k = 0.1: the second eigenvalue −0.4392 (real: simple, and the
    spectrum is closed under conjugation) has a polished Im of ~1e-10 from rounding, which the
    former relative rule (1e-10 |ω|) called travelling; its error (polished against QZ, 5e-8)
    covers it."""
    sp = ck.spectrum(DILUTE, 0.1, 2, N=243)
    assert [round(m.value.real, 6) for m in sp.modes] == [0.000816, -0.439233]
    assert [m.kind for m in sp.modes] == ["stationary", "stationary"]


def test_auto_search_agrees_with_the_fem_route() -> None:
    """The same point by the FEM k_x route (shares no code): 1e-8 relative (measured ≤ 1e-10)."""
    pytest.importorskip("dolfinx")
    from fem_band.spectra.fem import kx as fkx

    f = fkx.spectrum(DILUTE, 0.1, 2)
    c = ck.spectrum(DILUTE, 0.1, 2)
    assert f.complete and c.complete
    for m in c.modes:
        assert abs(nearest(f.values, m.value) - m.value) <= 1e-8 * abs(m.value)


@pytest.mark.parametrize("N", [0, 7, 401])
def test_an_explicit_N_outside_its_range_is_refused_also_at_kx_0(N: int) -> None:
    """At k = 0 the route defers to the y-only one; an explicit N = 0 was taken for "not
    given" (N or the default) and silently solved at N = 48 with the N + 8 cross-check."""
    with pytest.raises(InputError, match=r"N = .* outside the allowed range"):
        ck.spectrum(DILUTE, 0.0, 2, N=N)
    with pytest.raises(InputError, match=r"N = .* outside the allowed range"):
        ck.spectrum(DILUTE, 0.1, 2, N=N)

"""The result types shared by the routes (spectra/result.py): Mode, Spectrum and its
completeness rule, the accumulation cut, the hole count and the mode-number labels.
Truth: hand-made spectra and eigenfunctions built from the cos/sin family in closed
form. numpy only."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fem_band.spectra.result import (
    Mode,
    Spectrum,
    count_holes,
    cut_at_accumulation,
    dominant_mode_number,
    dominant_mode_number_fft,
    kind_of,
    sort_modes,
)


def _modes(values: list[complex]) -> list[Mode]:
    return [Mode(complex(w), i + 1, kind_of(complex(w))) for i, w in enumerate(values)]


def test_kind_of_uses_a_relative_threshold() -> None:
    assert kind_of(1e-3 + 1e-14j) == "stationary"  # |Im| = 1e-11 |ω|
    assert kind_of(1e-3 + 1e-12j) == "travelling"  # 1e-9 |ω|
    assert kind_of(0j) == "stationary"
    assert kind_of(1e-200j) == "travelling"


def test_sort_modes_real_part_first_then_positive_frequency() -> None:
    modes = _modes([-1.0, 0.5 - 2j, 0.5 + 2j, 2.0, -0.1])
    got = [m.value for m in sort_modes(modes)]
    assert got == [2.0, 0.5 + 2j, 0.5 - 2j, -0.1, -1.0]


def test_spectrum_completeness_rule_and_json() -> None:
    modes = sort_modes(_modes([0.1, -0.2 + 1j, -0.2 - 1j]))
    full = Spectrum("analytic", modes, 3)
    assert full.complete and full.converged == 3
    assert full.growth_rate == pytest.approx(0.1) and full.least_stable.value == 0.1
    np.testing.assert_array_equal(full.values, [0.1, -0.2 + 1j, -0.2 - 1j])
    assert not Spectrum("x", modes, 4).complete  # shortfall
    assert Spectrum("x", modes, 4, accumulation=-0.5).complete  # shortfall is ω∞
    assert not Spectrum("x", modes, 3, holes=1).complete
    assert not Spectrum("x", modes, 3, warnings=["inconsistent"]).complete
    # the accumulation point is the supremum when it lies above the leading eigenvalue
    assert Spectrum("x", modes, 3, accumulation=0.3).growth_rate == pytest.approx(0.3)
    d = json.loads(json.dumps(full.as_dict()))
    assert d["eigenvalues"][1] == {"real": -0.2, "imag": 1.0, "mode": 2, "kind": "travelling"}
    assert d["complete"] is True and d["converged"] == 3 and d["accumulation_point"] is None
    empty = Spectrum("fem", [], 2)
    with pytest.raises(LookupError):
        _ = empty.growth_rate
    with pytest.raises(LookupError):
        _ = empty.least_stable


def test_cut_at_accumulation() -> None:
    modes = sort_modes(_modes([0.1, -0.05, -0.3, -0.4]))
    # ω∞ below the nev-th candidate: no cut
    assert cut_at_accumulation(modes, 3, -1.0) == (modes[:3], None)
    # ω∞ above the 3rd: only those clearly above it, and ω∞ reported
    kept, acc = cut_at_accumulation(modes, 3, -0.2)
    assert [m.value for m in kept] == [0.1, -0.05] and acc == -0.2
    # too few candidates, none reached ω∞ and nothing dropped near it: a resolution limit
    assert cut_at_accumulation(modes[:2], 3, -0.2) == (modes[:2], None)
    # ... but an under-resolved eigenvalue at ω∞ (within 1 %) says the list reached it
    assert cut_at_accumulation(modes[:2], 3, -0.2, [-0.201 + 0j]) == (modes[:2], -0.2)
    assert cut_at_accumulation(modes, 2, None) == (modes[:2], None)


def test_count_holes() -> None:
    modes = sort_modes(_modes([0.1, -0.05]))
    assert count_holes(modes, [], None) == 0
    assert count_holes(modes, [0.0 + 0j, -0.01 + 0j, -0.5 + 0j], None) == 2  # above −0.05
    # those near or below the accumulation point are not holes
    assert count_holes(modes, [0.0 + 0j, -0.01 + 0j], -0.0101) == 1


@pytest.mark.parametrize("n", [0, 1, 3, 7])
def test_dominant_mode_number_of_the_cos_sin_family(n: int) -> None:
    """An eigenfunction ν, T ∝ cos nπ(y+½), u, v ∝ sin nπ(y+½) (n = 0: T only), with a
    10 % admixture of another mode, is labelled n by both the quadrature and the FFT
    labeller; an even mixture of three modes gets no label (none has a majority)."""
    y = np.linspace(-0.5, 0.5, 2001)
    w = np.full(y.size, y[1] - y[0])
    w[[0, -1]] *= 0.5  # trapezoidal weights
    c = lambda k: np.cos(k * np.pi * (y + 0.5))  # noqa: E731
    s = lambda k: np.sin(k * np.pi * (y + 0.5))  # noqa: E731
    other = n + 2
    if n == 0:
        fields = {"T": c(0) + 0.1 * c(other)}
    else:
        fields = {"nu": c(n) + 0.1 * c(other), "u": 3e-3 * s(n), "v": 1e5 * s(n), "T": -2.0 * c(n)}
    assert dominant_mode_number(y, w, fields, nmax=12) == n
    assert dominant_mode_number_fft(y, fields, nmax=12) == n
    mixed = {"nu": c(2) + c(5) + c(8)}  # a third each
    assert dominant_mode_number(y, w, mixed, nmax=12) is None
    assert dominant_mode_number_fft(y, mixed, nmax=12) is None
    assert dominant_mode_number(y, w, {"nu": 0 * y}, nmax=12) is None


def test_verdict_is_relative_to_the_rate_error() -> None:
    """#23 S3: a growth rate within its error of zero is neutral, not unstable."""
    from fem_band.spectra.result import NEUTRAL, verdict

    assert verdict(2.58e-16, 4.7e-9) == NEUTRAL and verdict(-2.58e-16, 4.7e-9) == NEUTRAL
    assert verdict(1e-6, 4.7e-9) == "unstable" and verdict(-1e-6, 4.7e-9) == "stable"
    assert verdict(2.58e-16) == "unstable"  # no stated error: the sign alone
    s = Spectrum("fem-kx", [Mode(complex(2.58e-16, 0.0), None, "stationary")], 1, rate_error=4.7e-9)
    assert s.verdict == NEUTRAL and s.as_dict()["verdict"] == NEUTRAL and s.as_dict()["rate_error"] == 4.7e-9

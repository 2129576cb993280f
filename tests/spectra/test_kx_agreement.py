"""The FEM k_x route against the Chebyshev k_x route (shares no code with it):
regressions of issue #23 (S1, S2, S3, the LAPACK trexc point, the size guard) and
a derandomised property test over random (model, ν, H, k_x) across the
dense/small-gap and dilute/large-gap corners.

Tolerance: wherever both routes say complete, the leading eigenvalue agrees to
1e-6 relative (measured ≤ 1e-9 at the regression points). S2 is compared with
its Chebyshev value at N = 200–300 (−8.43847433e-3 ± 0.647523104i, measured
once: the dense route takes minutes there on a loaded machine), not re-run.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("dolfinx")

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from fem_band.core.errors import InputError  # noqa: E402
from fem_band.physics.uniform import UniformState  # noqa: E402
from fem_band.spectra import chebyshev_kx  # noqa: E402
from fem_band.spectra.dispatch import spectrum  # noqa: E402
from fem_band.spectra.result import NEUTRAL  # noqa: E402

TOL = 1e-6


def cheb_n(H: float, kx: float) -> int:
    """An explicit Chebyshev N from the scales: the gap's mode content grows ∝ H at
    dilute large gaps and the y-structure sharpens ∝ k_x (measured: S2 needs 200)."""
    return int(min(320, max(64, 2.5 * H, 24 * kx)))


def leader_agrees(model: str, nu: float, H: float, kx: float, nev: int = 2) -> tuple[complex, complex] | None:
    s = UniformState(model, nu, H, 0.9)
    f = spectrum(s, nev, "fem", kx=kx)
    c = chebyshev_kx.spectrum(s, kx, nev, N=cheb_n(H, kx))
    if not (f.complete and c.complete and f.modes and c.modes):
        return None
    return f.modes[0].value, c.modes[0].value


@pytest.mark.parametrize(
    "model,nu,H,kx,truth",
    [
        # S1: dense, small gap: the leader 13.405 far right of the next (4.875)
        ("B", 0.8885, 1.751, 0.8525, 13.405142748),
        # the point where SLEPc failed in LAPACK trexc (a real shift: double eigenvalues)
        ("A", 0.05, 30.0, 0.1, None),
    ],
)
def test_regressions_agree_with_chebyshev(model: str, nu: float, H: float, kx: float, truth: complex | None) -> None:
    got = leader_agrees(model, nu, H, kx)
    assert got is not None, "both routes must say complete here"
    f, c = got
    assert abs(f - c) <= TOL * abs(c) or abs(f - np.conj(c)) <= TOL * abs(c), (f, c)
    if truth is not None:
        assert min(abs(f - truth), abs(f - np.conj(truth))) <= 1e-6 * abs(truth)


def test_s2_finds_the_travelling_leader_far_off_the_real_axis() -> None:
    """S2: −8.41968e-3 (nev 6), −0.018107 (nev 2), −0.026645 (cells 120) before."""
    s = UniformState("Losert", 0.0164, 86.948, 0.9)
    truth = complex(-8.43847433e-3, 0.647523104)
    f = spectrum(s, 2, "fem", kx=1.319, cells=49)  # 49 and 74 cells (the default 21 takes four meshes)
    assert f.complete
    w = f.modes[0].value
    assert abs(complex(w.real, abs(w.imag)) - truth) <= TOL * abs(truth)
    assert {np.sign(m.value.imag) for m in f.modes} == {-1.0, 1.0}  # the pair, each an eigenvector of L(k)


def test_tiny_kx_is_neutral_within_rounding_not_unstable() -> None:
    """S3: at k = 1e-12 the long-wave mode's ω ≈ −1.5e-23 (c k², c from k = 1e-3);
    the FEM gives rounding noise ~1e-16: its verdict is neutral, not unstable."""
    s = UniformState("A", 0.5, 20.0, 0.9)
    f = spectrum(s, 6, "fem", kx=1e-12)
    assert abs(f.modes[0].value.real) <= f.rate_error
    assert f.verdict == NEUTRAL and f.as_dict()["verdict"] == NEUTRAL
    # at a resolvable k the same mode is clearly stable: the verdict is not always neutral
    g = spectrum(s, 6, "fem", kx=0.05)
    assert g.verdict == "stable" and g.modes[0].value.real < -10 * g.rate_error


@pytest.mark.parametrize("H,kx", [(50.0, 1e5), (1e6, 0.1)])
def test_size_guard_holds_at_kx(monkeypatch: pytest.MonkeyPatch, H: float, kx: float) -> None:
    """H5: the guard refuses before anything is built (the same message as y-only)."""
    monkeypatch.delenv("FEM_BAND_MAX_DOFS", raising=False)
    with pytest.raises(InputError, match="unknowns exceed the allowed range"):
        spectrum(UniformState("A", 0.5, H, 0.9), 4, "fem", kx=kx)


corner = st.one_of(
    # dense, small gap
    st.tuples(st.sampled_from(["A", "B"]), st.floats(0.45, 0.6), st.floats(1.5, 6.0), st.floats(0.05, 2.0)),
    # dilute, large gap (up to 30: Chebyshev N ≤ 75 stays cheap)
    st.tuples(st.sampled_from(["A", "Losert"]), st.floats(0.02, 0.08), st.floats(15.0, 30.0), st.floats(0.1, 1.0)),
)


@settings(max_examples=3, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(corner)
def test_fem_and_chebyshev_agree_where_both_are_complete(p: tuple[str, float, float, float]) -> None:
    model, nu, H, kx = p
    got = leader_agrees(model, nu, H, kx)
    if got is None:
        return
    f, c = got
    assert abs(f - c) <= TOL * abs(c) or abs(f - np.conj(c)) <= TOL * abs(c), (p, f, c)


def test_kx_zero_agrees_between_routes() -> None:
    s = UniformState("A", 0.5, 50.0, 0.9)
    f = spectrum(s, 4, "fem", kx=0.0)
    c = spectrum(s, 4, "chebyshev", kx=0.0)
    assert f.complete and c.complete
    assert abs(f.modes[0].value - c.modes[0].value) <= TOL * abs(c.modes[0].value)

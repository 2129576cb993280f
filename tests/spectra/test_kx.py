"""Perturbations X̂(y) e^{i k x + ω t} of uniform shear: route 3 (fem.kx) against
route 2 at k ≠ 0 (chebyshev_kx, which shares no code with it), k → 0, symmetry.

Tolerances (relative |Δω|/|ω| unless stated): FEM vs Chebyshev 6 leaders 1e-8
(measured ≤ 4e-12); k = 0 vs the y-only solver 1e-12 (measured 2e-15 after the
polish); the forms without x-slots are bit-identical to the y-only forms.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("dolfinx")

from fem_band.core.compat import dolfinx  # noqa: E402
from fem_band.core.errors import InputError  # noqa: E402
from fem_band.physics.forms import stability_forms, stability_forms_kx  # noqa: E402
from fem_band.physics.uniform import UniformState  # noqa: E402
from fem_band.spectra import chebyshev_kx  # noqa: E402
from fem_band.spectra.fem import kx as fkx  # noqa: E402
from fem_band.spectra.fem.eigen import StabilitySolver  # noqa: E402

A50 = UniformState("A", 0.5, 50.0, 0.9)


def nearest_rel(values: np.ndarray, ref: np.ndarray) -> float:
    """Largest over ``values`` of the relative distance to the nearest of ``ref``."""
    return max(min(abs(v - r) for r in ref) / abs(v) for v in values)


@pytest.fixture(scope="module")
def solver() -> fkx.KxSolver:
    s = fkx.KxSolver("A", cells=16)
    s.set_uniform(A50)
    return s


def test_forms_without_slots_are_the_y_only_forms() -> None:
    """a0, b of the 2D residual at zero slots assemble bit-identically to the
    y-only pair, about a non-uniform base (every base-gradient term active)."""
    fem = dolfinx.fem
    S = StabilitySolver("A", cells=6, degree=4)
    S.set_uniform(A50)
    U = S.U0  # perturbed so that ν0, T0, u0 vary across the gap
    U.x.array[:] *= 1.0 + 0.1 * np.cos(3.0 * np.arange(U.x.array.size))
    a, b = stability_forms(S.model, U, S.H, S.e, 14)
    a0, a1, a2, b0 = stability_forms_kx(S.model, U, S.H, S.e, 14)
    for f, g in ((a, a0), (b, b0)):
        M = fem.assemble_matrix(fem.form(f)).to_scipy()
        N = fem.assemble_matrix(fem.form(g)).to_scipy()
        assert np.array_equal(M.indptr, N.indptr) and np.array_equal(M.indices, N.indices)
        assert np.array_equal(M.data, N.data)
    # the x-slots do contribute: a1 (advection, x-fluxes) and a2 (x-diffusion) are not zero
    for f in (a1, a2):
        assert np.abs(fem.assemble_matrix(fem.form(f)).to_scipy().data).max() > 0


def test_kx_zero_equals_the_y_only_solver(solver: fkx.KxSolver) -> None:
    ref = StabilitySolver("A", cells=16).spectrum(A50, 6)
    got = solver.solve(0.0, 6)
    assert len(got.modes) == 6
    for a, b in zip(got.modes, ref.modes, strict=True):
        assert abs(a.value - b.value) <= 1e-12 * abs(b.value), (a, b)


@pytest.mark.parametrize(
    "model,nu,H,kx,N",
    [("A", 0.5, 50.0, 1.0, 64), ("A", 0.5, 50.0, 5.0, 64), ("Ad", 0.1, 100.0, 2.0, 120), ("B", 0.5, 30.0, 1.0, 64)],
)
def test_six_leading_agree_with_chebyshev(model: str, nu: float, H: float, kx: float, N: int) -> None:
    st = UniformState(model, nu, H, 0.9)
    f = fkx.spectrum(st, kx, 6)
    c = chebyshev_kx.spectrum(st, kx, 8, N=N)
    assert f.complete and len(f.modes) == 6 and c.complete
    assert nearest_rel(f.values, c.values) <= 1e-8
    # and the same six: the FEM's sixth is not below Chebyshev's sixth
    assert f.values[5].real >= c.values[5].real - 1e-8 * abs(c.values[5])


def test_negative_kx_is_the_conjugate(solver: fkx.KxSolver) -> None:
    """ω(−k) = conj ω(k) from an actual solve at −k (trivially true for a conjugation-
    closed spectrum; the banded test checks it where the spectrum is not)."""
    p, m = solver.solve(1.0, 6).values, solver.solve(-1.0, 6).values
    assert nearest_rel(m, np.conj(p)) <= 1e-10


def test_rotation_symmetry_on_the_eigenvector(solver: fkx.KxSolver) -> None:
    """(x, y) → (−x, −y) maps a mode (ν, u, v, T)(y) at k to conj (ν, −u, −v, T)(−y) at k
    with ω̄: the eigenvector of ω̄ from the same solve is that map of ω's, to 1e-8."""
    sp = solver.solve(1.0, 6, vectors=True)
    w = sp.modes[0]
    assert abs(w.value.imag) > 1e-3  # a travelling wave: ω and ω̄ are distinct
    partner = min(sp.modes[1:], key=lambda m: abs(m.value - np.conj(w.value)))
    assert abs(partner.value - np.conj(w.value)) <= 1e-10 * abs(w.value)
    t = np.concatenate([s * np.conj(w.vector[f][1][::-1]) for f, s in zip(fkx.FIELDS, (1, -1, -1, 1))])
    g = np.concatenate([partner.vector[f][1] for f in fkx.FIELDS])
    for f in fkx.FIELDS:  # the dofs' y are symmetric about 0
        y = w.vector[f][0]
        assert np.allclose(y, -y[::-1], atol=1e-14)
    c = np.vdot(t, g) / np.vdot(t, t)
    assert np.linalg.norm(g - c * t) <= 1e-8 * np.linalg.norm(g)


def test_small_kx_is_smooth_and_even(solver: fkx.KxSolver) -> None:
    """k → 0: the y-only leader (real, simple) moves by c k² (ω(k) even in k); the mass
    mode becomes a long-wave mode whose ω → 0 like k² (no neutral mode at k ≠ 0)."""
    w0 = solver.solve(0.0, 6).values[0]
    h = 1e-5
    w1, w2 = (solver.solve(k, 7).values for k in (h, 2 * h))
    lead1 = w1[np.argmin(np.abs(w1 - w0))]
    lead2 = w2[np.argmin(np.abs(w2 - w0))]
    assert abs(lead1.imag) <= 1e-12 and abs(lead2.imag) <= 1e-12
    ratio = (lead2 - w0).real / (lead1 - w0).real
    assert abs(ratio - 4.0) <= 0.01  # second order in k: 4 ± 1 %
    long1 = w1[np.argmin(np.abs(w1))]
    long2 = w2[np.argmin(np.abs(w2))]
    assert abs(long1) <= 1e-6 and abs(long2 / long1 - 4.0) <= 0.01


def test_convergence_rate_in_h() -> None:
    """Degree 3 on 12, 24, 48 cells at k = 5 against Chebyshev (N = 96): the six
    leaders converge at rate ≥ 5 (measured 5.3–5.8; 2p = 6 for these eigenvalues)."""
    ref = chebyshev_kx.spectrum(A50, 5.0, 8, N=96).values
    errs = []
    for c in (12, 24, 48):
        f = fkx.KxSolver("A", cells=c, degree=3).spectrum(A50, 5.0, 6).values
        errs.append(max(min(abs(r - v) for v in f) / abs(r) for r in ref[:6]))
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(rates >= 5.0), (errs, rates)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), "x"])
def test_bad_kx_is_an_input_error(bad: object) -> None:
    with pytest.raises(InputError, match="kx"):
        fkx.check_kx(bad)
    with pytest.raises(InputError, match="kx"):
        chebyshev_kx.check_kx(bad)

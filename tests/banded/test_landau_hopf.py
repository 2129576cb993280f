"""The Stuart–Landau (Hopf) coefficients of a travelling mode (fem_band.banded.hopf)
against independent truth: the dispersion relation of uniform shear (eigenvalue and its
H-derivative), degree and mesh refinement, invariance under the eigenvectors' complex
scale, Kuznetsov's multilinear c3, and the JSON/CLI contract (docs/landau.md,
"Travelling modes"); the closed-form check of the order-5 algebra is
tests/banded/test_harmonics.py. Against the nonlinear dynamics (`evolve`): the decay at
the Hopf gap and one saturated cycle here, the ε-scaling with its numbers in docs/landau.md."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("dolfinx")

from fem_band.banded.hopf import HopfResult, hopf_gap, hopf_solver_for, travelling_root  # noqa: E402
from fem_band.banded.landau import landau  # noqa: E402
from fem_band.physics.models import get_model  # noqa: E402
from fem_band.physics.uniform import UniformState  # noqa: E402
from fem_band.spectra.analytic import mode_eigenvalues  # noqa: E402

E = 0.9
#: the dense-limit model A_d at ν̄ = 0.1: mode 1's travelling pair crosses Re = 0 at
#: H ≈ 9.3687 while every other mode decays (the next, mode 1's stationary root, at −4.1e-3)
MODEL, NU = "Ad", 0.1


def _pair(H: float) -> complex:
    w = mode_eigenvalues(MODEL, NU, H, E, 1)
    return complex(w[np.argmax(w.imag)])


def _state(eps: float) -> tuple[UniformState, complex]:
    m = get_model(MODEL)
    Hh = hopf_gap(m, NU, E, 1, 9.0)
    assert Hh is not None
    st = UniformState(m, NU, Hh * (1 + eps), E)
    root = travelling_root(m, st, 1)
    assert root is not None
    return st, root


def test_hopf_gap_is_where_the_pair_crosses() -> None:
    """hopf_gap: Re of the dispersion relation's pair vanishes there to rounding and changes sign."""
    Hh = hopf_gap(MODEL, NU, E, 1, 9.0)
    assert Hh is not None and 9.36 < Hh < 9.38
    assert abs(_pair(Hh).real) <= 1e-13
    assert _pair(Hh * (1 - 1e-6)).real < 0 < _pair(Hh * (1 + 1e-6)).real


def test_eigenvalue_and_its_H_derivative_match_the_dispersion_relation() -> None:
    """λ (SLEPc, complex shift) is the dispersion relation's root to 1e-12 relative, and
    dλ/dH (first-order perturbation with the left eigenvector, ufl.derivative in H) its
    centred difference (δH = 1e-4 H, error ~1e-9) to 1e-7 relative. Every correction to
    order 5 is massless and its solve consistent: mass multipliers and ∫ν_jk ≤ 1e-12 of the
    forcing (measured ≤ 2e-14), the adjoint multipliers of the resonant q21, q32 (the
    forcing has no adjoint component once c3, c5 are set) ≤ 1e-10 (measured 5e-12), and
    R_m has no harmonic of the wrong parity (the phase path is right) to 1e-14."""
    st, root = _state(1e-3)
    ex = hopf_solver_for(st.model, 8, 8).expand_hopf(st, 1, root, order=5)
    assert abs(ex.lam - _pair(st.H)) <= 1e-12 * abs(ex.lam)
    d = 1e-4 * st.H
    fd = (_pair(st.H + d) - _pair(st.H - d)) / (2 * d)
    assert abs(ex.lam_H - fd) <= 1e-7 * abs(fd)
    tags = ["q20", "q11", "q30", "q21", "q40", "q31", "q22", "q50", "q41", "q32"]
    for t in tags:
        for key in (f"{t}_mass_multiplier", f"{t}_mass"):
            assert ex.checks[key] <= 1e-12, key
    for t in ("q21", "q32"):
        assert ex.checks[f"{t}_adjoint_multiplier"] <= 1e-10, t
    for m in range(2, 6):
        assert ex.checks[f"order{m}_parity"] <= 1e-14, m


def test_harmonic_route_gives_kuznetsovs_c3() -> None:
    """c3 of the harmonic route (the stationary forcing on 7 phase paths, DFT) equals
    Kuznetsov's formula −p^T [D²F[z1, z11] + D²F[z̄1, z20] + ½ D³F[z1, z1, z̄1]] / p^T B q1
    evaluated with the multilinear forms D²F, D³F (``ufl.derivative`` in two or three
    amplitude variables, a separate UFL composition) to 1e-12 (measured 3.5e-16)."""
    st, root = _state(1e-3)
    s = hopf_solver_for(st.model, 8, 8)
    ex = s.expand_hopf(st, 1, root)
    lam, q1 = ex.lam, ex.q1
    z1, z1c = (q1, lam * q1), (np.conj(q1), np.conj(lam * q1))
    q11 = ex.q11.astype(complex)
    R21 = (
        s.multilinear(z1, (q11, 2 * lam.real * q11))
        + s.multilinear(z1c, (ex.q20, 2 * lam * ex.q20))
        + 0.5 * s.multilinear(z1, z1, z1c)
    )
    pen = s.eig.pencil()
    R, S, nf = pen.row_scale, pen.col_scale, pen.fields
    y1 = ex.p / R
    c3 = -(y1 @ (pen.pattern.keep * R * R21)) / (y1 @ (pen.B[:nf, :nf] @ (q1 / S)))
    assert abs(c3 - ex.c3) <= 1e-12 * abs(ex.c3)


def test_c3_and_c5_do_not_depend_on_the_eigenvectors_complex_scale() -> None:
    """q1 × (−3.7 + 2.1i) and p × 1e4 e^{0.7i}: the convention fixes q1's scale and phase,
    and c3, c5 are ratios in p (the resonant corrections' orthogonality to p is scale
    free): the same c3, c5 and dλ/dH to 1e-12."""
    st, root = _state(1e-3)
    s = hopf_solver_for(st.model, 8, 8)
    ex = s.expand_hopf(st, 1, root, order=5)
    ex2 = s.expand_hopf(st, 1, root, q1=ex.q1 * (-3.7 + 2.1j), p=ex.p * 1e4 * np.exp(0.7j), order=5)
    assert ex.c5 is not None and ex2.c5 is not None
    assert abs(ex2.c3 - ex.c3) <= 1e-12 * abs(ex.c3)
    assert abs(ex2.c5 - ex.c5) <= 1e-12 * abs(ex.c5)
    assert abs(ex2.lam_H - ex.lam_H) <= 1e-12 * abs(ex.lam_H)
    assert np.max(np.abs(ex2.q1 - ex.q1)) <= 1e-12 * np.max(np.abs(ex.q1))


def test_c3_converges_under_degree_and_mesh_refinement() -> None:
    """8 cells: c3 at degree 4 differs from degree 8 by ~3e-8 relative (measured 2.8e-8;
    degree 6: 2e-13, docs/landau.md), so it is asserted in (1e-9, 1e-7): the degree matters
    and has converged; 16 cells at degree 8 agree with 8 cells to 1e-10."""
    st, root = _state(1e-3)
    ref = hopf_solver_for(st.model, 8, 8).expand_hopf(st, 1, root).c3
    d4 = abs(hopf_solver_for(st.model, 8, 4).expand_hopf(st, 1, root).c3 - ref) / abs(ref)
    assert 1e-9 < d4 < 1e-7
    c16 = hopf_solver_for(st.model, 16, 8).expand_hopf(st, 1, root).c3
    assert abs(c16 - ref) <= 1e-10 * abs(ref)


def test_c5_converges_under_mesh_refinement_at_the_rate_h8() -> None:
    """Degree 4 on 8, 16, 32 cells against 8 cells at degree 8 (itself within 1e-13 of
    degree 7): the relative error of c5 falls like h^(2p) = h^8 (measured 2.76e-7, 9.0e-10,
    2.87e-12: ratios 307, 314; 2^8 = 256). The 32-cell error is at the rounding floor of
    these solves (dolfinx 0.9 / Debian's MUMPS gave 7.2e-12 there, ratio 125), so the rate
    is asserted between 8 and 16 cells (ratio in [230, 400]) and the finest error is
    asserted below 1e-11 (converged to that floor)."""
    st, root = _state(1e-3)
    ref = hopf_solver_for(st.model, 8, 8).expand_hopf(st, 1, root, order=5).c5
    assert ref is not None
    errs = []
    for cells in (8, 16, 32):
        c5 = hopf_solver_for(st.model, cells, 4).expand_hopf(st, 1, root, order=5).c5
        assert c5 is not None
        errs.append(abs(c5 - ref) / abs(ref))
    assert 230.0 <= errs[0] / errs[1] <= 400.0, errs
    assert errs[1] > 1e-10 and errs[-1] < 1e-11, errs


def test_landau_of_a_travelling_mode_predicts_the_limit_cycle() -> None:
    """landau() at H = H_hopf (1 + 1e-2) gives the Hopf normal form, not a refusal:
    supercritical (Re c3 < 0), |A|² = −σ/Re c3 and ω + Im c3 |A|² from its own
    coefficients; at order 5 (complete) the cycle solves σ + Re a3 r² + Re a5 r⁴ = 0 (to
    1e-13), its frequency is ω + Im a3 r² + Im a5 r⁴, a3 is order 3's, and with Re a3,
    Re a5 both negative there is no fold (H_fold_predicted null)."""
    st, _ = _state(1e-2)
    r = landau(MODEL, NU, st.H, E)
    assert isinstance(r, HopfResult) and r.kind == "supercritical"
    assert r.c.real > 0 and r.a3.real < 0
    A = float(np.sqrt(-r.c.real / r.a3.real))
    assert r.amplitude_equilibrium is not None and abs(r.amplitude_equilibrium - A) <= 1e-14 * A
    assert r.frequency_predicted is not None
    assert abs(r.frequency_predicted - (r.c.imag + r.a3.imag * A**2)) <= 1e-14
    assert r.amplitude_threshold is None and r.H_n is not None and abs(r.H_n / st.H - 1 / 1.01) < 1e-12
    # max|ν − ν̄| of the cycle: ν̄ A at first order (the convention), plus O(A²)
    assert r.nu_deviation_predicted is not None and abs(r.nu_deviation_predicted / (NU * A) - 1) < 3 * A
    d = r.as_dict()
    assert d["travelling"] is True and d["complete"] is True and d["b"] is None and d["a5"] is None
    r5 = landau(MODEL, NU, st.H, E, order=5)
    assert isinstance(r5, HopfResult) and r5.complete is True and r5.a5 is not None
    assert abs(r5.a3 - r.a3) <= 1e-13 * abs(r.a3) and r5.a5.real < 0
    A5 = r5.amplitude_equilibrium
    assert A5 is not None and r5.amplitude_branch == A5 and r5.amplitude_threshold is None
    assert abs(r5.c.real + r5.a3.real * A5**2 + r5.a5.real * A5**4) <= 1e-13 * r5.c.real
    assert r5.frequency_predicted is not None
    assert abs(r5.frequency_predicted - (r5.c.imag + r5.a3.imag * A5**2 + r5.a5.imag * A5**4)) <= 1e-14
    assert r5.H_fold_predicted is None
    d5 = r5.as_dict()
    assert d5["complete"] is True and "reason" not in d5
    assert d5["a5"] == {"real": r5.a5.real, "imag": r5.a5.imag}
    assert [e["stable"] for e in d5["equilibria"]] == [True] and d5["equilibria"][0]["A"] == A5
    assert "a5 |A|^4 A" in d5["convention"] and "B-orthogonal to the adjoint" in d5["convention"]


def test_subcritical_side_gives_no_cycle_below_the_hopf_gap() -> None:
    """Below H_hopf (σ < 0) a supercritical Hopf point has no cycle: no equilibrium, no threshold."""
    st, _ = _state(-1e-2)
    r = landau(MODEL, NU, st.H, E)
    assert isinstance(r, HopfResult) and r.c.real < 0 and r.a3.real < 0
    assert r.amplitude_equilibrium is None and r.amplitude_threshold is None and r.frequency_predicted is None


def test_cli_json_of_a_travelling_mode() -> None:
    """`fem-band landau --json` at a travelling mode: one JSON object, exit 0, c and a3 as
    {real, imag} equal to the API's; bad input is refused as for the stationary case (exit 2)."""
    st, _ = _state(1e-2)
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "fem_band", "landau", "--model", MODEL, "--nu", str(NU), "--H", repr(st.H)]
    p = subprocess.run([*cmd, "--json"], capture_output=True, text=True, env=env, timeout=600)
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    api = landau(MODEL, NU, st.H, E)
    assert d["travelling"] is True and d["kind"] == "supercritical"
    assert abs(complex(d["a3"]["real"], d["a3"]["imag"]) - api.a3) <= 1e-12 * abs(api.a3)
    assert d["amplitude_equilibrium"] == pytest.approx(api.amplitude_equilibrium, rel=1e-12)
    t = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    assert t.returncode == 0 and "Hopf" in t.stdout and "limit cycle" in t.stdout
    bad = subprocess.run([*cmd, "--mode", "0"], capture_output=True, text=True, env=env, timeout=600)
    assert bad.returncode == 2 and "mode" in bad.stderr and "Traceback" not in bad.stderr


def test_cli_order_5_of_a_travelling_mode() -> None:
    """`--order 5` at a travelling mode: one JSON object, complete, exit 0, a5 as
    {real, imag} equal to the API's to 1e-12; the text output names a5 and the fold line."""
    st, _ = _state(1e-2)
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "PYTHONWARNINGS": "ignore"}
    cmd = [sys.executable, "-m", "fem_band", "landau", "--model", MODEL, "--nu", str(NU), "--H", repr(st.H)]
    p = subprocess.run([*cmd, "--order", "5", "--json"], capture_output=True, text=True, env=env, timeout=600)
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    api = landau(MODEL, NU, st.H, E, order=5)
    assert isinstance(api, HopfResult) and api.a5 is not None
    assert d["complete"] is True and d["order"] == 5
    assert abs(complex(d["a5"]["real"], d["a5"]["imag"]) - api.a5) <= 1e-12 * abs(api.a5)
    t = subprocess.run([*cmd, "--order", "5"], capture_output=True, text=True, env=env, timeout=600)
    assert t.returncode == 0 and "a5 = " in t.stdout and "fold of the quintic cycle branch" in t.stdout


def test_travelling_asks_for_the_pair_at_a_secondary_hopf_point() -> None:
    """C, ν̄ = 0.70, H = 1.001 H_hopf (the C/D travelling window, docs/findings.md §1): mode 1's
    stationary root (≈ 0.34) grows faster than the pair, so landau() expands the stationary
    root; travelling=True gives the pair's normal form, its c the dispersion relation's pair
    to 1e-10 and c3 the same on twice the cells to 1e-10 (measured 8e-13). Where mode 1 has no
    pair above ω∞ (A, ν̄ = 0.01, H = 10), travelling=True is refused with the reason."""
    from fem_band.banded.landau import LandauResult
    from fem_band.core.errors import ConvergenceError

    Hh = hopf_gap("C", 0.70, E, 1, 50.0)
    assert Hh is not None
    H = Hh * 1.001
    w = mode_eigenvalues("C", 0.70, H, E, 1)
    pair = complex(w[np.argmax(w.imag)])
    assert isinstance(landau("C", 0.70, H, E), LandauResult)
    r = landau("C", 0.70, H, E, travelling=True)
    assert isinstance(r, HopfResult) and abs(r.c - pair) <= 1e-10 * abs(pair) and r.c.real > 0
    r2 = landau("C", 0.70, H, E, travelling=True, cells=2 * r.cells)
    assert abs(r2.a3 - r.a3) <= 1e-10 * abs(r.a3)
    with pytest.raises(ConvergenceError, match="no travelling pair"):
        landau("A", 0.01, 10.0, E, travelling=True)


def test_evolve_at_the_hopf_gap_decays_with_the_landau_constant() -> None:
    """The nonlinear dynamics (fem_band.dynamics, its own mesh and degree, PETSc TS; it
    shares only the physics' laws with the expansion) at H = H_hopf, where σ = 0: started
    from the travelling eigenvector with |A(0)| = 0.1, the oscillation's amplitude decays
    like |A|⁻² = |A(0)|⁻² − 2 Re a3 t (linear theory: no decay at all). The slope of |A|⁻²
    fitted over t ∈ [10, 60] (|A| = |z|/|z(0)| · 0.1, z the run's modal amplitude) is
    −2 Re a3 to 8.0 % (measured −7.97 %; over t ≤ 200 +2.9 %, at |A(0)| = 0.05 +1.3 %,
    docs/landau.md): asserted within 12 %."""
    from fem_band.dynamics.api import evolve
    from fem_band.dynamics.integrator import Settings

    st, _ = _state(0.0)
    r = landau(MODEL, NU, st.H, E)
    assert isinstance(r, HopfResult) and abs(r.c.real) <= 1e-12
    A0 = 0.1
    run = evolve(
        MODEL, NU, st.H, E, init="mode:1", amplitude=NU * A0, settings=Settings(t_end=60.0, tol=1e-6),
        polish=False, branches=False,
    )  # fmt: skip
    rows = run.trajectory.rows
    t, z = rows[:, 0], rows[:, 5] + 1j * rows[:, 6]
    A = np.abs(z) / abs(z[0]) * A0
    m = (t >= 10.0) & (t <= 60.0)
    slope = np.polyfit(t[m], 1.0 / A[m] ** 2, 1)[0]
    assert abs(slope / (-2.0 * r.a3.real) - 1.0) <= 0.12


def test_a_stationary_solver_on_a_travelling_mode_uses_the_cached_hopf_solver() -> None:
    """landau(solver=<a LandauSolver>) at a travelling mode expands with the Hopf solver
    of the same mesh from the bounded cache (hopf_solver_for), not a new, never-released
    one per call: two calls leave one cached solver and give the same a3."""
    from fem_band.banded import hopf
    from fem_band.banded.landau import solver_for

    st, _ = _state(1e-2)
    ls = solver_for(get_model(MODEL), 8, 6)
    hopf._SOLVERS.clear()
    r1 = landau(MODEL, NU, st.H, E, solver=ls)
    r2 = landau(MODEL, NU, st.H, E, solver=ls)
    assert isinstance(r1, HopfResult) and isinstance(r2, HopfResult)
    assert len(hopf._SOLVERS) == 1 and r1.a3 == r2.a3
    assert hopf_solver_for(get_model(MODEL), 8, 6) is next(iter(hopf._SOLVERS.values()))


def test_a_cycle_whose_density_leaves_the_models_range_is_not_reported() -> None:
    """Far from any Hopf gap (A, ν̄ 0.3, H 5, --travelling: σ ≈ −2) the truncated equation's
    threshold cycle |A| ≈ 0.61 would put ν below 0 (max|ν − ν̄| ≈ 0.65 > ν̄): as for the
    stationary equilibria, no state of the flow there — not reported, and said so."""
    r = landau("A", 0.3, 5.0, E, travelling=True)
    assert isinstance(r, HopfResult) and r.c.real < -1 and r.a3.real > 0
    assert r.amplitude_threshold is None and r.amplitude_equilibrium is None
    assert r.frequency_predicted is None and r.nu_deviation_predicted is None
    assert "beyond the expansion's reach" in r.note


def test_evolve_saturates_on_the_order_5_cycle() -> None:
    """The saturated cycle of the nonlinear dynamics (fem_band.dynamics, its own mesh
    wall24 and degree 6, PETSc TS, tol 1e-7) at H = 1.2 H_hopf (σ = 5.64e-3): started on
    the order-3 prediction (uniform shear + the cycle of order 3's expansion at its |A|,
    which knows nothing of c5), after t = 450 (the start forgotten to e^{−6}, the
    amplitude relaxing at ≈ 1.4e-2) the largest max|ν − ν̄| per period over t ∈ [450, 550]
    is order 5's nu_deviation_predicted to 1.5e-3 relative (measured +9.4e-4, 7660 steps,
    11 s of CPU; run to t = 700: +9.9e-4, at tol 1e-9 +9.7e-4) while order 3's is 9.6 % high (asserted in [9 %, 10 %]):
    the quintic removes 99 % of the cubic's error here. The ε-scaling (order 3 ∝ ε, order 5
    ∝ ε², runs of minutes) is in docs/landau.md."""
    import tempfile

    from fem_band.dynamics.api import evolve
    from fem_band.dynamics.integrator import Settings

    st, root = _state(0.2)
    r3 = landau(MODEL, NU, st.H, E)
    r5 = landau(MODEL, NU, st.H, E, order=5)
    assert isinstance(r3, HopfResult) and isinstance(r5, HopfResult)
    assert r3.amplitude_equilibrium is not None and r3.nu_deviation_predicted is not None
    assert r5.nu_deviation_predicted is not None and r5.frequency_predicted is not None
    s = hopf_solver_for(st.model, 8, 8)
    ex = s.expand_hopf(st, 1, root)
    assert ex.harmonics is not None
    Q = ex.harmonics.path(0.0, 3)
    U = s.eig.U0.x.array + sum(r3.amplitude_equilibrium**m * Q[m] for m in Q)
    lay = s.eig.layout
    prof: dict[str, np.ndarray] = {}
    for name, i in (("nu", 0), ("u", 1), ("v", 2), ("T", 3)):
        d, y = np.asarray(lay.dofs[i]), np.asarray(lay.coords[i])
        o = np.argsort(y)
        prof["y_" + name], prof[name] = y[o], U[d][o]
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "start.npz")
        np.savez(path, **prof)  # type: ignore[arg-type]
        run = evolve(
            MODEL, NU, st.H, E, init="file:" + path, amplitude=1.0,
            settings=Settings(t_end=550.0, tol=1e-7, rows=100_000, frames=2), polish=False, branches=False,
        )  # fmt: skip
    rows = run.trajectory.rows
    t, size = rows[:, 0], rows[:, 4]
    period = 2 * np.pi / r5.frequency_predicted
    peaks = [size[(t >= a) & (t < a + period)].max() for a in np.arange(450.0, 550.0 - period, period)]
    measured = float(np.max(peaks))
    err3 = r3.nu_deviation_predicted / measured - 1
    err5 = r5.nu_deviation_predicted / measured - 1
    assert 0.09 <= err3 <= 0.10, err3
    assert abs(err5) <= 1.5e-3, err5


def test_a_travelling_quintic_fold_goes_through_the_stationary_rules() -> None:
    """A, ν̄ 0.3, H 5, --travelling, order 5 (σ ≈ −2, Re a3 ≈ 5.5 > 0 > Re a5 ≈ −107): the
    cycle branch of the quintic turns at σ_f = (Re a3)²/(4 Re a5) ≈ −0.070, which Re dλ/dH
    maps to H ≈ 8.18; there the pair's Re λ (dispersion relation) is ≈ −0.905, not σ_f, so
    the fold is not reported (the stationary rule shared through landau.quintic_fold) and
    the note says why with σ_f; no cycle exists (σ + Re a3 r² + Re a5 r⁴ < 0 for all r)."""
    r = landau("A", 0.3, 5.0, E, travelling=True, order=5)
    assert isinstance(r, HopfResult) and r.a5 is not None
    assert r.c.real < -1 and r.a3.real > 0 > r.a5.real
    assert r.H_fold_predicted is None and r.equilibria == [] and r.amplitude_branch is None
    c_f = r.a3.real**2 / (4 * r.a5.real)
    assert r.note is not None and "not linear over" in r.note and f"c = {c_f:.6g}" in r.note


def test_a_quintic_fold_where_the_mode_has_no_eigenvalue_is_not_reported() -> None:
    """landau.quintic_fold with σ = −0.01, dσ/dH = 1e-3, Re a3 = 1, Re a5 = −1 at H = 500: the
    quintic turns at A² = 1/2, σ_f = −1/4, mapped to H = 500 + (−0.25 + 0.01)/1e-3 = 260.
    The Hopf expansion's rate there (hopf._pair_rate) is NaN where mode n has no travelling
    pair: c(H) is then not known to be linear and the fold is not reported (NaN compared
    false, so it was reported, H = 260), with the reason; a linear c(H) still reports it."""
    from fem_band.banded.landau import quintic_fold

    args = (-0.01, 1e-3, 1.0, -1.0, 500.0, lambda A: True)
    H_f, why = quintic_fold(*args, lambda H, c: float("nan"), 0.6)
    assert H_f is None and why is not None and "not reported" in why
    H_f, why = quintic_fold(*args, lambda H, c: -0.01 + 1e-3 * (H - 500.0), 0.6)
    assert H_f == pytest.approx(260.0, rel=1e-13) and why is None

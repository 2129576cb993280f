"""Folds of banded branches, located exactly (issue 18 item 3), and the spectra of
symmetric pairs of banded states (item 7).

Independent truths: the reduced BVP with the gap H as a free constant at a
prescribed wall density (fem_band.banded.bvp.fold_by_wall_density: solve_bvp and
the numpy laws, no FEM), whose largest H is the fold; the values of the issue
(15.4657, 24.7433, 13.4890 at ν̄ = 0.5, from another independent solve); mesh
refinement; the zero eigenvalue a fold must have; the reflection y → −y and the
half-gap structure of the n = 2 states.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("dolfinx")

from fem_band.banded.api import banded_state, problem  # noqa: E402
from fem_band.banded.fold import FoldSystem  # noqa: E402

NU, E = 0.5, 0.9
#: the folds of the ν̄ = 0.5 mode-1 branches by an independent solve (issue 18), to their digits
ISSUE_FOLDS = {"B": 15.4657, "C": 24.7433, "D": 13.4890}
FOLD_RTOL = 1e-9  #: FEM fold vs the reduced BVP with H free (required 1e-8; measured ≤ 1e-14)


@pytest.fixture(scope="module", params=["B", "C", "D"])
def fold(request):
    """The first fold of the model's mode-1 branch (default mesh, states not recorded)."""
    pb = problem(request.param, E)
    br = pb.branch_from_bifurcation(NU, 30.0, record=False, require_target=False)
    assert len(br.fold_points) == 1
    return request.param, br.fold_points[0]


def test_fold_jacobian_is_the_derivative_of_the_fold_residual(fold):
    """The extended system's Jacobian (second derivatives by ufl.derivative) against a
    central difference of its residual, at the fold, for λ = H and for λ = ν̄."""
    _, f = fold
    S = f.state.disc.steady
    m = S.N + S.NGLOBAL
    for free, lam in (("H", f.value), ("nu", NU)):
        system = FoldSystem(S, free)
        system.ell = S._weights(f.null_vector)
        S.set_parameters(H=f.value, nu_bar=NU)
        Z = np.concatenate([f.state.z, f.null_vector, [lam]])
        d = np.random.default_rng(4).standard_normal(Z.size)
        h = 1e-6
        fd = (system.residual(Z + h * d) - system.residual(Z - h * d)) / (2 * h)
        Jd = system.jacobian(Z) @ d
        assert Jd.size == 2 * m + 1
        assert np.abs(fd - Jd).max() <= 1e-7 * np.abs(Jd).max()


def test_fold_agrees_with_the_reduced_bvp_with_the_gap_free(fold):
    """The fold's H by Newton on the extended FEM system against the largest H over the
    wall density of the reduced BVP (solve_bvp, tol 1e-10): ≤ 1e-9 relative, and the
    issue's independent values to their 4-5 digits. The fold is the turning point of the
    discrete problem (Newton converged, a null vector of unit norm) and converged in the
    mesh: one uniform refinement moves it by ≤ 1e-12 relative (measured ≤ 4e-15)."""
    from fem_band.banded.bvp import fold_by_wall_density

    model, f = fold
    assert f.located and f.parameter == "H" and f.reason == ""
    assert f.value_change is not None and f.value_change <= 1e-12
    assert f.state.resolved is True
    prof = f.state.profile()
    guess = {"y": prof["y"], "nu": prof["nu"], "nu_y": prof["nu_y"], "u": prof["u"], "P": f.state.P, "S": f.state.tau}
    b = fold_by_wall_density(model, NU, E, guess, f.value, f.nu_wall[0], 0.01)
    assert abs(b.H - f.value) <= FOLD_RTOL * b.H
    assert abs(b.nu_wall - f.nu_wall[0]) <= 1e-6  # located by a scalar minimisation to 1e-9
    assert round(f.value, 4) == ISSUE_FOLDS[model]
    # the continuation's bracket holds it, and the old linear interpolation fell short of it
    lo, hi = sorted(f.bracket)
    assert max(f.bracket) < f.value and f.estimate < f.value and lo < f.estimate <= hi


def test_fold_has_the_zero_eigenvalue_and_the_branch_is_stable_up_to_it():
    """Model B, ν̄ = 0.5, the whole branch with stability: at the fold the banded stability
    solve has an eigenvalue zero to 1e-10 (the kernel of the steady Jacobian is a neutral
    perturbation), the next one is < −0.1; every state before the fold is stable, every
    one after it unstable (the last state before it at H = 15.4016, the first after at
    15.4639), and the fold says so; no state of the branch lies beyond the fold's H.
    `band` at H = 15.465 (before the fold, above every state the continuation records
    before it) returns a stable state."""
    pb = problem("B", E)
    br = pb.branch_from_bifurcation(NU, 16.0, record=True, require_target=False)
    (f,) = br.fold_points
    modes = f.state.spectrum.modes
    assert abs(modes[0].value) <= 1e-10 and modes[1].value.real < -0.1
    assert (f.stable_before, f.stable_after, f.stable_side) == (True, False, "before")
    Hs = np.array([s.H for s in br.states])
    # the amplitude grows through the fold: the states before it are those with less
    k = next(i for i, s in enumerate(br.states) if s.amplitude > f.state.amplitude)
    assert (br.states[k - 1].H, br.states[k].H) == f.bracket
    assert all(s.stable for s in br.states[:k]) and not any(s.stable for s in br.states[k:])
    assert Hs.max() < f.value
    st, _ = banded_state("B", NU, 15.465, E)
    assert st.stable is True and st.leading_eigenvalue.real < 0


def test_cli_branch_reports_the_fold(capsys):
    """`branch --json` carries the located fold (as_dict of the Fold) and its text output
    names it with its stability."""
    from fem_band.app.cli.main import main

    argv = ["branch", "--model", "D", "--nu", "0.5", "--Hmax", "30"]
    assert main([*argv, "--json"]) == 3  # the branch ends at nu_mu before Hmax
    out = json.loads(capsys.readouterr().out)
    (fp,) = out["fold_points"]
    assert out["folds"] == [fp["H"]] and fp["located"] is True and fp["stable_side"] == "before"
    assert round(fp["H"], 4) == ISSUE_FOLDS["D"] and fp["state"]["H"] == fp["H"]
    assert abs(fp["leading_eigenvalue"]["real"]) <= 1e-10 and len(fp["nu_wall"]) == 2
    assert main(argv) == 3
    text = capsys.readouterr().out
    assert f"fold at H = {fp['H']:.10g}" in text and "stable before the fold, unstable after" in text


# ---------------------------------------------------------------- symmetric pairs (item 7)
def _spectrum(H, n, sign, mesh=None, vectors=False):
    pb = problem("A", E, mesh)
    st, _ = banded_state("A", NU, H, E, mode=n, sign=sign, mesh=mesh, stability=False)
    st.disc.eig.set_base(pb.base_function(st.z, st.H, st.disc), st.H, E)
    return st.disc.eig.solve(6, vectors=vectors)


def _even_modes(spec):
    """The eigenvalues whose ν' is even about y = 0 (a half-gap mode)."""
    out = []
    for m in spec.modes:
        y, nu = m.vector["nu"]
        nu = np.real(np.asarray(nu))[np.argsort(y)]
        if np.abs(nu - nu[::-1]).max() <= 1e-6 * np.abs(nu).max():
            out.append(m.value)
    return np.array(out)


def test_mirror_pair_has_one_spectrum():
    """Model A, n = 1 at H = 62.5: the two members (dense band at one wall or the other) are
    mirror images under y → −y, a symmetry of the problem, and the banded stability solve
    gives them the same spectrum to 1e-12 of its largest |ω| (measured 4e-15)."""
    a, b = _spectrum(62.5, 1, 1), _spectrum(62.5, 1, -1)
    va, vb = np.array([m.value for m in a.modes]), np.array([m.value for m in b.modes])
    assert va.size == vb.size >= 4
    assert np.abs(va - vb).max() <= 1e-12 * np.abs(va).max()


def test_the_n2_pair_shares_the_half_gap_spectrum_and_differs_in_the_rest():
    """Model A, n = 2 at H = 125: sign +1 (dense bands at both walls) and −1 (one central
    band) are not mirror images of each other (each is symmetric about y = 0); each half of
    either is the n = 1 state of the half gap H/2 = 62.5, one the other's reflection. So the
    modes even about y = 0 (half-gap modes) of both are the n = 1 spectrum at 62.5 (1e-8
    relative: 12 cells per half against 24), while the odd ones, the leaders among them,
    differ: 6.65e-6 (+1) and 2.67e-5 (−1) are both right, mesh-converged to 1e-7 relative
    (default mesh against wall48; measured 5e-9)."""
    half = np.array([m.value for m in _spectrum(62.5, 1, 1).modes])
    lead = {}
    for sign in (1, -1):
        spec = _spectrum(125.0, 2, sign, vectors=True)
        even = _even_modes(spec)
        assert even.size >= 2
        assert np.all(np.abs(even[:2] - half[:2]) <= 1e-8 * np.abs(half[:2]))
        lead[sign] = spec.modes[0].value.real
        fine = _spectrum(125.0, 2, sign, mesh="wall48").modes[0].value.real
        assert abs(fine - lead[sign]) <= 1e-7 * abs(fine)
    assert 0 < lead[1] < lead[-1] / 3  # two different (unstable, coarsening) modes


@pytest.mark.parametrize("holes, warnings, verdict", [(1, [], None), (0, ["ill-conditioned"], None), (0, [], True)])
def test_no_stability_verdict_from_an_incomplete_spectrum(holes, warnings, verdict, monkeypatch):
    """An eigen-solve whose list is not the leading part (a hole above it, or a warning)
    gives no verdict: stable None, its leading value and spectrum kept. Measured: A0,
    ν̄ = 0.05, the fold at H = 298.66 had one unresolved eigenvalue above −0.0109 (the
    fold's zero eigenvalue missing) and was called stable. The solver is replaced by one
    returning that list (the rule is the problem's, not the solver's)."""
    from dataclasses import replace

    from fem_band.spectra.result import Mode, Spectrum

    pb = problem("B", E)
    st, _ = banded_state("B", NU, 15.3, stability=False)
    lead = complex(-0.010858809713905265, 0.0)
    spec = Spectrum("fem", [Mode(lead, None, "stationary"), Mode(-0.042, None, "stationary")], 2, holes=holes)
    spec.warnings.extend(warnings)

    class Eig:
        def set_base(self, *a: object) -> None:
            pass

        def solve(self, nev: int, vectors: bool = False) -> Spectrum:
            return spec

    class Disc:
        eig = Eig()

    monkeypatch.setattr(pb, "base_function", lambda *a, **k: None)
    out = pb.with_stability(replace(st, disc=Disc()))
    assert out.stable is verdict
    assert out.leading_eigenvalue == lead and out.spectrum is spec

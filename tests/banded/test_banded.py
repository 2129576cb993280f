"""Shear-banded steady states (issue 4): steady solver, branch switching, continuation,
stability, meshes, CLI. Independent truths: the closed-form bifurcation gap
H_n = uniform.neutral_gap, the exact uniform state, the reflection symmetry
y → −y, the pitchfork normal form (amplitude² ∝ H − H_n, exchange of stability
σ_banded ≈ −2 σ_uniform), and path independence of continuation.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("dolfinx")

from fem_band.banded.api import problem  # noqa: E402
from fem_band.banded.meshes import (
    DEFAULT_MESH,
    mesh_nodes,  # noqa: E402
)
from fem_band.physics.uniform import (
    UniformState,
    neutral_gap,  # noqa: E402
)

MODEL, NU, E = "A", 0.5, 0.9


@pytest.fixture(scope="module")
def pb():
    return problem(MODEL, E)


@pytest.fixture(scope="module")
def bif(pb):
    return pb.bifurcation(NU, 1)


@pytest.fixture(scope="module")
def branch(pb, bif):
    """The mode-1 branch from H_1 to 75 (every state with its stability)."""
    return pb.branch_from_bifurcation(NU, 75.0, n=1, sign=1, record=True, bif=bif)


def test_uniform_state_is_an_exact_discrete_solution(pb):
    S = pb.steady
    S.set_parameters(H=50.0, nu_bar=NU)
    r = S.residual_vector(S.uniform(NU, 50.0))
    assert np.abs(r).max() < 1e-13


def test_jacobian_is_the_derivative_of_the_residual(pb, branch):
    """ufl.derivative Jacobian against a central difference at a banded state."""
    S = pb.steady
    z = branch.states[5].z
    S.set_parameters(H=branch.states[5].H, nu_bar=NU)
    d = np.random.default_rng(1).standard_normal(z.size)
    h = 1e-6
    fd = (S.residual_vector(z + h * d) - S.residual_vector(z - h * d)) / (2 * h)
    Jd = S.jacobian(z) @ d
    assert np.abs(fd - Jd).max() <= 1e-7 * np.abs(Jd).max()


def test_every_state_satisfies_the_steady_equations(branch):
    """p = f1(ν)T and μ u_y constant across the gap, mass, walls: on every state of the branch.

    p and μ u_y are eliminated by the first integrals (T = P/f1(ν), u_y = S/μ), so their
    constancy at nodes and Gauss points is an identity of the reconstruction, checked
    to 1e-12 relative. What can fail: the reconstructed velocity u = −1/2 + ∫S/μ (by a
    Gauss rule richer than the forms') meets the second wall, u(1/2) = 1/2, to 1e-12
    (the forms' quadrature of the velocity constraint is converged)."""
    assert len(branch.states) > 10
    for st in branch.states:
        assert st.residual_norm < 1e-12
        assert abs(st.mass_error) < 1e-13
        assert st.p_variation <= 1e-12 and st.stress_variation <= 1e-12
        assert st.wall_u_error <= 1e-12
        assert st.T_min > 0 and st.nu_max < 0.9069


def test_energy_rows_are_the_energy_balance(pb, branch):
    """The energy rows (forms.residual with the velocity gradient replaced by S/μ) equal the
    weak energy balance ∫ κ T' r' − (S²/μ − D) r written directly from forms.transport."""
    import ufl

    from fem_band.core.compat import dolfinx
    from fem_band.physics.forms import transport
    from fem_band.physics.models import UFL

    S = pb.steady
    st = branch.states[-1]
    S.set_parameters(H=st.H, nu_bar=NU)
    r_mine = S.residual_vector(st.z)[: S.N]
    s, r = S.X, ufl.TestFunction(S.W)
    nu = S.nu_of(s)
    P, Sh = ufl.exp(S.pif), ufl.exp(S.sigf)
    T = P / S.model.f1(nu, S.e, UFL)
    c = transport(S.model, nu, T, S.Hf, S.e)
    flux = c["kappa"] * T.dx(0) * r.dx(0) * S.dx
    source = (Sh**2 / c["mu"] - c["D"]) * r * S.dx
    F = flux - source

    def vec(form):
        return dolfinx.fem.assemble_vector(dolfinx.fem.form(form)).array.copy()

    r_direct, scale = vec(F), np.abs(vec(source)).max()
    assert np.abs(r_direct).max() < 1e-10 * scale  # steady to solver tolerance (Newton step 1e-10)
    assert np.abs(r_mine - r_direct).max() <= 1e-14 * scale
    # and at a perturbed (non-steady) iterate, where the rows are far from zero
    z = st.z + 0.01 * np.random.default_rng(2).standard_normal(st.z.size)
    r_mine = S.residual_vector(z)[: S.N]
    r_direct = vec(F)
    assert np.abs(r_mine - r_direct).max() <= 1e-13 * np.abs(r_direct).max()


def test_pointwise_energy_balance_converges():
    """The integrated energy balance E(y) = q(y) − ∫_{−1/2}^{y} (D − S²/μ), with the heat
    flux q = κT' and the source both from the independent route's numpy formulas
    (fem_band.banded.bvp.ReducedODE), is zero for an exact steady state with adiabatic
    walls; on FEM states (A, ν̄ = 0.5, H = 50) max|E|/D0 falls under refinement at an
    observed rate > 4.5 per cell count (a flux, ν' ∈ P_{p−1}: p − 1 = 5 expected), and is
    < 1e-9 on the default mesh."""
    from fem_band.banded.bvp import ReducedODE

    ode = ReducedODE(MODEL, NU, 50.0, E)
    errs = []
    for mesh in ("wall8", "wall12", "wall16", DEFAULT_MESH):
        q = problem(MODEL, E, mesh)
        st = q.branch_from_bifurcation(NU, 50.0, record=False).states[-1]
        xi = np.linspace(0.0, 1.0, 9)
        g = q.evaluator.at(st.z, xi, st.H)
        src = q.evaluator.primitive(st.z, xi, lambda f: ode.source(f["nu"], st.P, st.tau), st.H)
        errs.append(np.abs(ode.flux(g["nu"], g["nu_y"], st.P) - src).max())
    n = np.array([8, 12, 16])
    rate = -np.polyfit(np.log(n), np.log(errs[:3]), 1)[0]
    assert np.all(np.diff(errs) < 0) and rate > 4.5
    assert errs[-1] < 1e-9


def test_zero_heat_flux_at_the_walls(pb, branch):
    st = branch.states[-1]
    g = pb.evaluator.at(st.z, np.array([0.0, 1.0]))
    ends = np.abs(g["theta_y"][[0, -1]])
    assert ends.max() < 1e-6 * np.abs(g["theta_y"]).max()


def test_branch_meets_the_uniform_state_at_the_closed_form_gap(bif, branch):
    """H(a) = H_n + c1 a² + c2 a⁴ through the first states; H(0) = closed form to 1e-6."""
    assert abs(bif.H - float(neutral_gap(MODEL, NU, E, 1))) <= 1e-10 * bif.H
    s = branch.states[:3]
    a2 = np.array([x.amplitude**2 for x in s])
    H = np.array([x.H for x in s])
    c = np.polyfit(a2, H, 2)
    assert abs(c[-1] - bif.H_closed_form) <= 1e-6 * bif.H_closed_form


def test_pitchfork_amplitude_grows_like_sqrt(bif, branch):
    s = branch.states[:2]
    ratio = [x.amplitude**2 / (x.H - bif.H) for x in s]
    # leading-order normal form: a²/(H − H_n) tends to a constant; O(H − H_n) corrections
    assert abs(ratio[1] / ratio[0] - 1.0) < 0.05
    assert all(x.H > bif.H for x in branch.states)


def test_exchange_of_stability_at_the_pitchfork(pb, branch):
    """Near onset the banded state's leading eigenvalue is −2 × the uniform growth rate."""
    st = branch.states[0]
    sig = pb.eig.spectrum(UniformState(MODEL, NU, st.H, E), 1).modes[0].value.real
    assert sig > 0 and st.leading_eigenvalue.real < 0
    assert abs(st.leading_eigenvalue.real / (-2.0 * sig) - 1.0) < 0.02


def test_banded_states_are_stable_and_below_uniform_beta_d(branch):
    for st in branch.states:
        assert st.stable and st.leading_eigenvalue.real < 0
        assert st.beta_d < st.beta_d_uniform


def test_symmetric_partner(pb, bif, branch):
    plus = branch.states[-1]
    minus = pb.branch_from_bifurcation(NU, 75.0, n=1, sign=-1, record=False, bif=bif).states[-1]
    assert abs(minus.beta_d - plus.beta_d) <= 1e-12 * plus.beta_d
    assert np.sign(minus.amplitude) == -np.sign(plus.amplitude)
    gp, gm = pb.evaluator.profile(plus.z), pb.evaluator.profile(minus.z)
    assert np.allclose(gp["y"], -gm["y"][::-1], atol=1e-15)  # the default mesh is symmetric
    assert np.abs(gp["nu"] - gm["nu"][::-1]).max() < 1e-9
    assert np.abs(gp["u"] + gm["u"][::-1]).max() < 1e-9


def test_continuation_in_density_is_path_independent(pb, bif, branch):
    """(H = 75, ν̄ = 0.5) → ν̄ = 0.53 by continuation in ν̄ equals the state reached in H at ν̄ = 0.53."""
    st = branch.states[-1]
    br = pb.continue_in_density(st, 0.53)
    assert br.stopped == "target"
    a = br.states[-1]
    for x in br.states:
        assert abs(x.mass_error) < 1e-13
    b = pb.branch_from_bifurcation(0.53, 75.0, record=False).states[-1]
    assert abs(a.nu_bar - 0.53) < 1e-15
    assert abs(a.beta_d - b.beta_d) <= 1e-11 * b.beta_d


@pytest.mark.parametrize("H", [125.0])
def test_beta_d_converges_under_mesh_refinement(bif, H):
    """β_d on wall-graded meshes of 8, 12, 16 cells against the finest (48 cells, degree 8):
    errors fall at an observed algebraic rate > 6 (per cell count) and the default mesh is
    within 1e-6 relative of the finest."""

    def bd(mesh, degree=6):
        return problem(MODEL, E, mesh, degree).branch_from_bifurcation(NU, H, record=False).states[-1].beta_d

    ref = bd("wall48", 8)
    n = np.array([8, 12, 16])
    err = np.array([abs(bd(f"wall{k}") - ref) / ref for k in n])
    rate = -np.polyfit(np.log(n), np.log(err), 1)[0]
    assert np.all(np.diff(err) < 0) and rate > 6
    assert abs(bd(DEFAULT_MESH) - ref) <= 1e-6 * ref


def test_meshes_are_symmetric_and_graded():
    y = mesh_nodes(DEFAULT_MESH)
    assert y[0] == -0.5 and y[-1] == 0.5 and np.allclose(y, -y[::-1], atol=1e-15)
    h = np.diff(y)
    assert h[0] < h[h.size // 2]


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["band", "--model", "A", "--nu", "0.5", "--H", "30"], "H = 30"),
        (["band", "--model", "C", "--nu", "0.72", "--H", "50"], "nu = 0.72"),
        (["band", "--model", "A", "--nu", "0.2", "--H", "50"], "nu = 0.2"),
        (["branch", "--model", "C", "--nu", "0.71", "--Hmax", "50"], "nu = 0.71"),
    ],
)
def test_impossible_requests_give_one_line_and_exit_2(capsys, argv, needle):
    from fem_band.app.cli.main import main

    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("fem-band: error:") and needle in err


def test_cli_band_json(tmp_path, capsys):
    import json

    from fem_band.app.cli.main import main

    assert main(["band", "--model", "A", "--nu", "0.5", "--H", "50", "--json", "--out", str(tmp_path / "prof")]) == 0
    out = json.loads(capsys.readouterr().out)
    for k in (
        "beta_d",
        "beta_d_uniform",
        "nu_min",
        "nu_max",
        "T_min",
        "T_max",
        "H_bifurcation",
        "stable",
        "leading_eigenvalue",
        "profile",
    ):
        assert k in out
    assert out["stable"] is True and out["beta_d"] < out["beta_d_uniform"]
    assert out["resolved"] is True and out["beta_d_change"] <= 1e-9 and out["cells"] == 24
    data = np.loadtxt(out["profile_csv"], delimiter=",")
    assert data.shape[1] == 5 and np.isclose(data[0, 3], -0.5) and np.isclose(data[-1, 3], 0.5)
    assert (tmp_path / "prof.xdmf").is_file()


# ---------------------------------------------------------------- independent route (solve_bvp)
BVP_BETA_RTOL = 1e-8  #: β_d, FEM (default mesh) vs the reduced BVP, relative
BVP_NU_ATOL = 1e-7  #: ν_min, ν_max, absolute (B's interior layer at ν ≈ ν_f: 3e-8 on wall24)


def _guess(pb, st):
    prof = pb.evaluator.profile(st.z, H=st.H)
    return {"y": prof["y"], "nu": prof["nu"], "nu_y": prof["nu_y"], "u": prof["u"], "P": st.P, "S": st.tau}


def _agree(st, b):
    assert abs(b.beta_d - st.beta_d) <= BVP_BETA_RTOL * st.beta_d
    assert abs(b.nu_max - st.nu_max) <= BVP_NU_ATOL and abs(b.nu_min - st.nu_min) <= BVP_NU_ATOL


@pytest.mark.parametrize("model,H", [("A", 50.0), ("B", 14.0), ("C", 24.0), ("D", 12.9)])
def test_banded_states_agree_with_the_reduced_bvp(model, H):
    """β_d, ν_min, ν_max of the FEM state (default mesh, degree 6) against solve_bvp of the
    reduced ODE (fem_band.banded.bvp, numpy constitutive laws). ν̄ = 0.5, e = 0.9, mode 1;
    B, C, D at a gap below H_1, on the branch after its fold (B subcritical; C, D fold back
    towards ν_μ). D at H = 12.9 is also reached only when the corrector, not the predictor,
    crosses the target."""
    from fem_band.banded.bvp import solve_banded

    pb = problem(model, E)
    st = pb.branch_from_bifurcation(NU, H, record=False, subcritical=True).states[-1]
    assert st.H == H and abs(st.amplitude) > 0.1  # a banded state, not the uniform one
    _agree(st, solve_banded(model, NU, H, E, _guess(pb, st)))


@pytest.mark.parametrize("model", ["C", "D"])
def test_end_of_the_branch_at_the_viscosity_divergence(model):
    """C, D: the branch ends where ν_max reaches ν_μ = 0.71. It stops with that reason,
    discarding the state that overshot ν_μ(1 − 1e-7); the last kept state (within 3e-5 of
    ν_μ) still agrees with the reduced BVP to the tolerances above, and there is exactly
    one fold (no spurious fold from a state beyond the margin)."""
    from fem_band.banded.bvp import solve_banded

    pb = problem(model, E)
    br = pb.branch_from_bifurcation(NU, 125.0, record=True, require_target=False)
    assert br.stopped.startswith("nu_max reached the model's limit density")
    assert len(br.folds) == 1
    st = br.states[-1]
    assert 0.71 * (1 - 1e-4) < st.nu_max < 0.71
    # solve_bvp's residual floors near ν_μ (rounding of ν_μ − ν): tolerance 1e-8, else 1e-6
    _agree(st, solve_banded(model, NU, st.H, E, _guess(pb, st), tols=(1e-8, 1e-6)))


def test_reduced_bvp_from_a_sketch_finds_the_fem_state(pb):
    """The BVP started from a cosine sketch of the band (not from the FEM state) and the
    uniform P, S converges to the FEM state of H = 50 (below H_2 ≈ 74.4: mode 1 is the
    only banded state there)."""
    from fem_band.banded.bvp import solve_banded

    st = pb.branch_from_bifurcation(NU, 50.0, record=False).states[-1]
    y = np.linspace(-0.5, 0.5, 201)
    a = st.amplitude
    k = np.pi * (y + 0.5)
    u0 = UniformState(MODEL, NU, st.H, E)
    f1, f2 = (float(f(NU, E)) for f in (u0.model.f1, u0.model.f2))
    guess = {
        "y": y,
        "nu": NU + a * np.cos(k),
        "nu_y": -a * np.pi * np.sin(k),
        "u": y,
        "P": f1 * u0.T0,
        "S": f2 * np.sqrt(u0.T0) / st.H,
    }
    _agree(st, solve_banded(MODEL, NU, st.H, E, guess))


# ---------------------------------------------------------------- resolution verdict and adaptivity
def test_refinement_helpers_are_exact():
    """refine_nodes adds exactly the flagged midpoints; a state moved to the bisected mesh
    (transfer) is the same polynomial: s agrees at random points to rounding, and on the
    uniform state the transferred vector is again an exact discrete solution."""
    from fem_band.banded.adapt import bisect_all, evaluate_s, mark, refine_nodes, transfer

    y = mesh_nodes("wall8")
    flags = np.zeros(8, dtype=bool)
    flags[[2, 5]] = True
    r = refine_nodes(y, flags)
    assert r.size == 11 and np.all(np.diff(r) > 0)
    assert np.allclose(np.setdiff1d(r, y), 0.5 * (y[[2, 5]] + y[[3, 6]]), atol=1e-16)
    assert bisect_all(y).size == 17
    assert mark(np.array([1.0, 0.1, 0.3, 0.2])).tolist() == [True, False, True, False]

    coarse, fine = problem(MODEL, E, "wall8"), problem(MODEL, E, "wall16")
    st = coarse.branch_from_bifurcation(NU, 50.0, record=False).states[-1]
    zf = transfer(st.disc.evaluator, st.z, fine.base.steady)
    pts = np.random.default_rng(3).uniform(-0.5, 0.5, 200)
    a = evaluate_s(st.disc.evaluator, st.z, pts)
    b = evaluate_s(fine.base.evaluator, zf, pts)
    assert np.abs(a - b).max() <= 1e-12 * np.abs(a).max()
    S = fine.base.steady
    S.set_parameters(H=50.0, nu_bar=NU)
    u = transfer(coarse.base.evaluator, coarse.base.steady.uniform(NU, 50.0), S)
    assert np.abs(S.residual_vector(u)).max() < 1e-13


def test_model_A_states_are_resolved_and_adaptivity_changes_nothing(branch):
    """Model A (ν̄ = 0.5, e = 0.9) on the default mesh: every state of the branch to H = 75
    passes the verdict (β_d change under uniform refinement ≤ 1e-9; measured ≤ 1e-13) on
    the 24 cells, and with adapt=True the same states come out on the same mesh, with the
    same β_d bit for bit."""
    for st in branch.states:
        assert st.resolved is True and st.cells == 24 and st.resolution.beta_d_change <= 1e-12
    pa = problem(MODEL, E, adapt=True)
    ba = pa.branch_from_bifurcation(NU, 75.0, record=True, bif=branch.bifurcation)
    assert [s.H for s in ba.states] == [s.H for s in branch.states]
    assert [s.beta_d for s in ba.states] == [s.beta_d for s in branch.states]
    assert all(s.cells == 24 and s.resolution.refinements == 0 for s in ba.states)


B_H = 12.5  #: model B, ν̄ = 0.5: on the lower part of the subcritical branch (fold at 15.44)


@pytest.fixture(scope="module")
def b_states():
    """Model B at H = 12.5 after the fold: default mesh without and with adaptivity, and the
    reduced BVP (solve_bvp, tol 1e-10) started from the adaptive profile."""
    from fem_band.banded.bvp import solve_banded

    plain = problem("B", E).branch_from_bifurcation(NU, B_H, record=False, subcritical=True).states[-1]
    pa = problem("B", E, adapt=True)
    adapted = pa.branch_from_bifurcation(NU, B_H, record=False, subcritical=True).states[-1]
    ref = solve_banded("B", NU, B_H, E, _guess_on(adapted))
    return plain, adapted, ref


def _guess_on(st):
    prof = st.disc.evaluator.profile(st.z, H=st.H)
    return {"y": prof["y"], "nu": prof["nu"], "nu_y": prof["nu_y"], "u": prof["u"], "P": st.P, "S": st.tau}


def test_unresolved_state_is_marked_and_its_indicator_is_its_error(b_states):
    """Model B below the fold on wall24 without adaptivity: the interior layer at ν_f is not
    resolved, β_d is ~1e-6 off the BVP, and the state says so (resolved False, a reason);
    its indicator (β_d change under one uniform refinement) is its actual error vs the BVP
    to within a factor 1.5 (measured: 0.9–1.2 on B's whole branch, wall24 to wall192)."""
    plain, _, ref = b_states
    err = abs(plain.beta_d - ref.beta_d) / ref.beta_d
    assert plain.H == B_H and plain.cells == 24 and err > 1e-7
    assert plain.resolved is False and "under uniform refinement" in plain.resolution.reason
    assert plain.as_dict()["resolved"] is False
    assert err / 1.5 <= plain.resolution.beta_d_change <= 1.5 * err


def test_adaptive_refinement_resolves_the_layer(b_states):
    """The same state with adapt=True: refined where ν changes under refinement, it passes
    the verdict (≤ 1e-9) and agrees with the BVP to 1e-9 relative in β_d (the task's bar is
    1e-8), with fewer cells than the 192-cell graded mesh that resolves it as well."""
    _, st, ref = b_states
    assert st.resolved is True and st.resolution.beta_d_change <= 1e-9
    assert abs(st.beta_d - ref.beta_d) <= 1e-9 * ref.beta_d
    assert abs(st.nu_max - ref.nu_max) <= BVP_NU_ATOL and abs(st.nu_min - ref.nu_min) <= BVP_NU_ATOL
    assert 24 < st.cells < 96
    y = st.disc.nodes
    assert np.all(np.isin(mesh_nodes(DEFAULT_MESH), y))  # a refinement of the default mesh


def test_cell_cap_leaves_the_state_unresolved_with_the_reason():
    """A cap on cells the layer needs more than: the state is returned unresolved, and says why."""
    from fem_band.banded.problem import BandedProblem

    pb = BandedProblem("B", e=E, adapt=True, max_cells=26, stability=False)
    st = pb.branch_from_bifurcation(NU, B_H, record=False, subcritical=True).states[-1]
    assert st.resolved is False and st.cells <= 26 and "max_cells = 26" in st.resolution.reason


def test_direct_lu_defaults_yield_to_the_user():
    """compat.petsc_defaults(prefix, direct_lu()): KSP preonly + PC lu (MUMPS where
    this PETSc has it) under the prefix; a user's -<prefix>pc_type wins and stays;
    the code's own options are gone after the block. solve_sparse (which uses it)
    solves to rounding, as an LU does and PETSc's default GMRES/ILU (rtol 1e-5) would not."""
    import scipy.sparse as sp

    from fem_band.banded.steady import solve_sparse
    from fem_band.core.compat import PETSc, direct_lu, petsc_defaults

    opts = PETSc.Options()

    def configured(prefix):
        ksp = PETSc.KSP().create(PETSc.COMM_SELF)
        ksp.setOptionsPrefix(prefix)
        with petsc_defaults(prefix, direct_lu()):
            ksp.setFromOptions()
        pc = ksp.getPC()
        kinds = (ksp.getType(), pc.getType(), pc.getFactorSolverType() if pc.getType() == "lu" else None)
        ksp.destroy()
        return kinds

    assert configured("t_lu_") == ("preonly", "lu", "mumps" if PETSc.Sys.hasExternalPackage("mumps") else None)
    assert not any(opts.hasName("t_lu_" + k) for k in direct_lu())
    opts.setValue("t_user_pc_type", "jacobi")
    try:
        assert configured("t_user_") == ("preonly", "jacobi", None)
        assert opts.getString("t_user_pc_type") == "jacobi"
    finally:
        opts.delValue("t_user_pc_type")

    rng = np.random.default_rng(7)
    M = (sp.random(60, 60, density=0.1, random_state=rng) + 4.0 * sp.eye(60)).tocsr()
    rhs = rng.standard_normal(60)
    x = solve_sparse(M, rhs, prefix="t_ss_")
    assert np.linalg.norm(x - np.linalg.solve(M.toarray(), rhs)) <= 1e-12 * np.linalg.norm(x)
    assert not any(opts.hasName("t_ss_" + k) for k in direct_lu())


def test_a_band_just_above_its_pitchfork_is_the_band_not_uniform_shear() -> None:
    """Model A ν̄ 0.5 (supercritical): 0.004 above H_1 `band` returned uniform shear (ν range
    1e-12, 'UNSTABLE') — the corrector's chord crossed the target and its linear fraction put
    the guess at ~1/5 of the band's amplitude, where Newton found the uniform state. Now the
    states obey the pitchfork's laws against independent truth: amplitude ∝ √(H − H_1) (the
    ratio at ΔH 1.3e-4, 4e-3 and 4e-2 within 2 %), and the band's leading eigenvalue is −2 σ,
    σ the uniform state's growth rate by the analytical route (within 2 %, O(ΔH) apart)."""
    from fem_band.banded.api import banded_state
    from fem_band.spectra import analytic

    H1 = float(neutral_gap("A", 0.5, 0.9, 1))
    ratios = []
    for dH in (1.3e-4, 4e-3, 4e-2):
        st, _ = banded_state("A", 0.5, H1 + dH)
        ratios.append((st.nu_max - 0.5) / np.sqrt(dH))
        if dH < 1e-2:
            sigma = analytic.spectrum(UniformState("A", 0.5, H1 + dH, 0.9), 1).modes[0].value.real
            assert sigma > 0 and st.stable
            assert abs(st.leading_eigenvalue.real + 2 * sigma) <= 2e-2 * 2 * sigma, (dH, st.leading_eigenvalue, sigma)
    assert max(ratios) <= 1.02 * min(ratios), ratios
    # the chord rule: linear off a turning point, the square-root law from one
    from fem_band.banded.continuation import chord_fraction

    assert chord_fraction(1.0, 0.5, 1.5, 1.2) == pytest.approx(0.4, abs=1e-15)
    assert chord_fraction(1.0, 0.0, 2.0, 1.25) == pytest.approx(0.5, abs=1e-15)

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
from fem_band.banded.meshes import DEFAULT_MESH, mesh_nodes  # noqa: E402
from fem_band.uniform import UniformState, neutral_gap  # noqa: E402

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
    """p and μ u_y constant, mass, walls: on every state of the branch.

    The discrete equations hold to solver tolerance (residual); pointwise
    constancy at Gauss points is a discretisation error, bounded here and
    shrinking with the mesh (test_pointwise_constancy_converges)."""
    assert len(branch.states) > 10
    for st in branch.states:
        assert st.residual_norm < 1e-12
        assert abs(st.mass_error) < 1e-13
        assert st.wall_u_error < 1e-14
        assert st.p_variation < 1e-6 and st.stress_variation < 1e-6
        assert st.T_min > 0 and st.nu_max < 0.9069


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
        return problem(MODEL, E, mesh, degree).branch_from_bifurcation(
            NU, H, record=False).states[-1].beta_d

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


@pytest.mark.parametrize("argv,needle", [
    (["band", "--model", "A", "--nu", "0.5", "--H", "30"], "H = 30"),
    (["band", "--model", "C", "--nu", "0.72", "--H", "50"], "nu = 0.72"),
    (["band", "--model", "A", "--nu", "0.2", "--H", "50"], "nu = 0.2"),
    (["branch", "--model", "C", "--nu", "0.71", "--Hmax", "50"], "nu = 0.71"),
])
def test_impossible_requests_give_one_line_and_exit_2(capsys, argv, needle):
    from fem_band.cli import main

    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("fem-band: error:") and needle in err


def test_cli_band_json(tmp_path, capsys):
    import json

    from fem_band.cli import main

    assert main(["band", "--model", "A", "--nu", "0.5", "--H", "50", "--json",
                 "--out", str(tmp_path / "prof")]) == 0
    out = json.loads(capsys.readouterr().out)
    for k in ("beta_d", "beta_d_uniform", "nu_min", "nu_max", "T_min", "T_max", "H_bifurcation",
              "stable", "leading_eigenvalue", "profile"):
        assert k in out
    assert out["stable"] is True and out["beta_d"] < out["beta_d_uniform"]
    data = np.loadtxt(out["profile_csv"], delimiter=",")
    assert data.shape[1] == 5 and np.isclose(data[0, 3], -0.5) and np.isclose(data[-1, 3], 0.5)
    assert (tmp_path / "prof.xdmf").is_file()

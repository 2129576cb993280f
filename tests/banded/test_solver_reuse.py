"""The fast paths of the steady solver change no number (issue 20): the fixed-pattern
bordered Jacobian is the scipy block matrix of the same blocks, a kept SNES gives the
iterates of a fresh one, and a branch without stability solves has the same states; the
stability fast paths (the verdict's one eigenvalue, the base state's interpolation) give
the verdicts and values of the paths they replaced."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import scipy.sparse as sp

pytest.importorskip("dolfinx")

from fem_band.banded.api import banded_branch, banded_state, problem  # noqa: E402
from fem_band.banded.steady import Arclength, _BorderedLayout, snes_newton  # noqa: E402

MODEL, NU, E = "A", 0.5, 0.9


def test_bordered_layout_is_the_block_matrix():
    """A random sparse A with a random pattern, dense C and R: the layout's matrix equals
    the dense [[A, C], [R]] entry for entry, with sorted indices and every border
    entry stored (explicit zeros kept)."""
    rng = np.random.default_rng(7)
    N, k, r = 30, 3, 4
    A = sp.random(N, N, density=0.2, random_state=11, format="csr") + sp.eye(N, format="csr")
    # dolfinx's order within a row need not be sorted: shuffle it
    data, indices = A.data.copy(), A.indices.copy()
    for i in range(N):
        lo, hi = A.indptr[i], A.indptr[i + 1]
        p = rng.permutation(hi - lo)
        data[lo:hi], indices[lo:hi] = data[lo:hi][p], indices[lo:hi][p]
    C, R = rng.standard_normal((N, k)), rng.standard_normal((r, N + k))
    C[0, 1] = 0.0  # an explicit zero must keep its slot
    M = _BorderedLayout(A.indptr, indices, N, k).matrix(data, C, R)
    ref = np.vstack([np.hstack([A.toarray(), C]), R])
    assert M.has_sorted_indices and M.nnz == A.nnz + N * k + r * (N + k)
    assert np.array_equal(M.toarray(), ref)


def test_kept_newton_gives_the_iterates_of_a_fresh_one():
    """Two solves on the steady solver's kept SNES (the second after a solve of another
    size) and a one-off snes_newton from the same start: the same z bit for bit."""
    pb = problem(MODEL, E)
    S = pb.steady
    br = pb.branch_from_bifurcation(NU, 45.0, record=True, stability=False)
    st = br.states[-1]
    S.set_parameters(H=st.H, nu_bar=NU)
    z0 = st.z + 1e-4 * np.cos(np.arange(st.z.size))
    fresh, *_ = snes_newton(S.residual_vector, S.jacobian, z0, "fem_band_snes_", S.step_tol, S.max_it)
    S.set_parameters(H=st.H, nu_bar=NU)
    a, _ = S.solve(z0)
    Z = np.concatenate([st.z, [st.H]])
    t = np.zeros(Z.size)
    t[-1] = 1.0
    S.solve(Z, Arclength("H", t, Z, 1.0))  # another size in between
    S.set_parameters(H=st.H, nu_bar=NU)
    b, _ = S.solve(z0)
    assert np.array_equal(a, fresh) and np.array_equal(b, fresh)


def test_branch_without_stability_has_the_same_states():
    """stability=False: the same gaps, β_d and Newton counts bit for bit, no eigenvalues."""
    with_ = banded_branch(MODEL, NU, 40.0, E)
    without = banded_branch(MODEL, NU, 40.0, E, stability=False)
    assert [s.H for s in without.states] == [s.H for s in with_.states]
    assert [s.beta_d for s in without.states] == [s.beta_d for s in with_.states]
    assert without.newton_iterations == with_.newton_iterations
    assert all(s.leading_eigenvalue is None and s.stable is None for s in without.states)
    assert all(s.stable is True for s in with_.states)


def test_branch_verdict_tolerance_reaches_the_states():
    """banded_branch(tol=...) is the verdict's tolerance of every state (a problem of its own
    in the cache: the default problem's states keep 1e-9)."""
    br = banded_branch(MODEL, NU, 40.0, E, stability=False, tol=1e-11)
    assert all(s.resolution.tol == 1e-11 and s.resolved is True for s in br.states)
    assert all(s.resolution.tol == 1e-9 for s in banded_branch(MODEL, NU, 40.0, E, stability=False).states)


def test_kept_solvers_take_options_set_after_they_were_made():
    """A PETSc option under the Newton or tangent prefix set between two solves is taken by
    the second (the kept SNES/KSP is remade when the user's options under its prefix change),
    as a solver made per solve took it."""
    from fem_band.core.compat import PETSc

    pb = problem(MODEL, E)
    S = pb.steady
    br = pb.branch_from_bifurcation(NU, 45.0, record=True, stability=False)
    st = br.states[-1]
    S.set_parameters(H=st.H, nu_bar=NU)
    S.solve(st.z)
    Z = np.concatenate([st.z, [st.H]])
    t = np.zeros(Z.size)
    t[-1] = 1.0
    arc = Arclength("H", t, Z, 1.0)
    S.tangent(Z, arc)
    opts = PETSc.Options()
    opts.setValue(f"{S.prefix}snes_max_it", 77)  # read back by getTolerances (every petsc4py)
    opts.setValue("fem_band_tangent_ksp_type", "gmres")
    try:
        S.set_parameters(H=st.H, nu_bar=NU)
        S.solve(st.z)
        S.tangent(Z, arc)
        assert S._newton[st.z.size]._snes.getTolerances()[3] == 77
        assert S._tangent_lu._ksp.getType() == "gmres"
    finally:
        opts.delValue(f"{S.prefix}snes_max_it")
        opts.delValue("fem_band_tangent_ksp_type")
        S.release()


def test_branch_verdicts_from_the_leading_eigenvalue_are_those_of_four():
    """A recorded branch's states ask the eigen-solver for their leading eigenvalue alone
    (verdict_nev): the verdict and the leading eigenvalue are those of the four-eigenvalue
    solve of the same state (to 1e-12 relative; measured 3.8e-14, 9e-18 absolute, on A to
    H 125: a different Krylov space before the polish), and a state asked for on its own
    keeps four."""
    pb = problem(MODEL, E)
    br = banded_branch(MODEL, NU, 45.0, E)
    assert pb.verdict_nev == 1 and pb.spectrum_nev == 4
    for st in br.states:
        assert st.spectrum.requested == 1 and len(st.spectrum.modes) == 1
        full = pb.with_stability(st, 4)
        assert len(full.spectrum.modes) == 4 and full.stable is st.stable is True
        assert abs(full.leading_eigenvalue - st.leading_eigenvalue) <= 1e-12 * abs(full.leading_eigenvalue)
    one, _ = banded_state(MODEL, NU, 45.0, E)
    assert one.spectrum.requested == 4 and one.stable is True


def test_base_function_is_the_interpolation_field_by_field():
    """The base state on the eigen-solver's space (one field evaluation per node set, nodes
    kept per eigen-solver) is, bit for bit, ν, u and T each interpolated on its own
    (Evaluator.on_space), v = 0; and again after the eigen-solver was released and remade."""
    pb = problem(MODEL, E)
    st = banded_branch(MODEL, NU, 45.0, E, stability=False).states[-1]
    for _ in range(2):
        disc = st.disc
        U = pb.base_function(st.z, st.H, disc)
        V = disc.eig.V
        ref = np.zeros(U.x.array.size)
        for c, name in ((0, "nu"), (1, "u"), (3, "T")):
            dofs, vals = disc.evaluator.on_space(st.z, V.sub(c), name, st.H)
            ref[dofs] = vals
        assert np.array_equal(U.x.array, ref)
        disc.release()


def test_a_state_flagged_only_for_rounding_has_its_verdict() -> None:
    """Model A's band at H 200 (ν̄ 0.5): its leader −1.04e-4 is flagged only by the
    polish's rounding estimate ("may be off by ~1e-8 (relative)"); the sign is beyond
    SLEPc's a-priori rounding eps·r (4.6e-7) 223 times, so the state is stable, not
    undetermined (it was None, as 59 of the 105 states of the whole branch)."""
    from fem_band.physics.models import get_model
    from fem_band.spectra.fem.polish import ROUNDING_FLAG

    st, _ = banded_state(get_model(MODEL), NU, 200.0)
    spec = st.spectrum
    assert spec is not None and not spec.complete and spec.holes == 0
    assert spec.warnings and all(w.startswith(ROUNDING_FLAG) for w in spec.warnings), spec.warnings
    assert st.leading_eigenvalue is not None and st.leading_eigenvalue.real < -1e-5
    assert abs(st.leading_eigenvalue.real) > 100 * spec.info["rounding"]  # measured 223 times
    assert st.stable is True


def test_the_rounding_rule_gives_no_verdict_where_the_list_or_the_sign_is_in_doubt() -> None:
    """The rule's refusals, on spectra made by hand: another warning, a hole, too few
    eigenvalues, or a growth rate within the rounding estimate leave ``stable`` None."""
    from fem_band.spectra.fem.polish import ROUNDING_FLAG, leading_sign_stable
    from fem_band.spectra.result import Mode, Spectrum

    flag = f"{ROUNDING_FLAG}-1.0e-04, but SLEPc's rounding estimate 1e-4 is so large ..."

    def spec(w: complex, **kw: Any) -> Spectrum:
        base: dict[str, Any] = {"warnings": [flag], "info": {"rounding": 1e-8}}
        base.update(kw)
        return Spectrum("fem", [Mode(w, None, "stationary"), Mode(-1.0, None, "stationary")], 2, **base)

    assert leading_sign_stable(spec(-1e-4)) is True
    assert leading_sign_stable(spec(+1e-4)) is False
    assert leading_sign_stable(spec(-1e-4, warnings=[flag, "missed: a leader above the list"])) is None
    assert leading_sign_stable(spec(-1e-4, holes=1)) is None
    assert leading_sign_stable(spec(-1e-9)) is None  # within the rounding estimate
    assert leading_sign_stable(spec(-1e-4, info={})) is None  # no estimate: no verdict
    short = Spectrum("fem", [Mode(-1e-4, None, "stationary")], 2, warnings=[flag], info={"rounding": 1e-8})
    assert leading_sign_stable(short) is None
    assert leading_sign_stable(spec(-1e-4, warnings=[])) is True  # complete: the sign

"""Route 3's side of the contract (issue 12): clean --json (#2), the size guard
(#8), bounded communicators over long sweeps (#11), a reused solver resolving
each state as the CLI does (#12). Truth: the CLI's own result, the analytical
route, JSON parsing, weak references."""

from __future__ import annotations

import gc
import json
import os
import subprocess
import sys
import weakref
from pathlib import Path

import numpy as np
import pytest

from fem_band.core.errors import InputError
from fem_band.spectra.fem import resolution as R

ROOT = Path(__file__).resolve().parents[2]


def _cli(*args: str, env: dict[str, str] | None = None, timeout: float = 240) -> subprocess.CompletedProcess[str]:
    full = {**os.environ, "PYTHONPATH": str(ROOT), "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", **(env or {})}
    return subprocess.run(
        [sys.executable, "-m", "fem_band", *args], capture_output=True, text=True, env=full, timeout=timeout
    )


# ------------------------------------------------------------------ size guard (#8)
def test_size_guard_counts_the_pencil_and_reads_its_limit(monkeypatch: pytest.MonkeyPatch) -> None:
    """cells·(4p − 1) + 5 unknowns (ν in P_{p−1}, three fields in P_p, continuous,
    plus the border); the limit from FEM_BAND_MAX_DOFS, refused beyond it."""
    assert R.pencil_dofs(8, 8) == 8 * 31 + 5
    monkeypatch.delenv(R.MAX_DOFS_ENV, raising=False)
    assert R.max_dofs() == R.DEFAULT_MAX_DOFS
    assert R.check_size(1000, 8, "cells") == 31005
    with pytest.raises(InputError, match=R.MAX_DOFS_ENV):
        R.check_size(99999, 8, "cells = 99999")
    monkeypatch.setenv(R.MAX_DOFS_ENV, "4e6")
    assert R.check_size(99999, 8, "cells = 99999") == 99999 * 31 + 5
    monkeypatch.setenv(R.MAX_DOFS_ENV, "lots")
    with pytest.raises(InputError, match=R.MAX_DOFS_ENV):
        R.max_dofs()


def test_kx_resolution_is_the_one_policy_and_guarded(monkeypatch: pytest.MonkeyPatch) -> None:
    """k_x ≠ 0 (#19, #23 H5): the y-only cells for H, 20 nodes per unit of k_x, and
    both meshes of the two-resolution check refused by the one size guard;
    degrees outside [2, 10] by the one degree check; a fixed mesh is scanned up to
    cells·degree (the y-only rule's largest wavenumber)."""
    monkeypatch.delenv(R.MAX_DOFS_ENV, raising=False)
    assert R.kx_cells(50.0, 0.9, 0.0) == max(R.default_cells(50.0, 0.9), 12)
    assert R.kx_cells(50.0, 0.9, 10.0) == 25 and R.kx_cells(50.0, 0.9, -10.0) == 25
    assert R.kx_cells(1000.0, 0.9, 1.0) == R.default_cells(1000.0, 0.9)
    coarse, fine = R.kx_resolution(50.0, 0.9, 1.0)
    assert (coarse.cells, fine.cells) == (12, 18)
    for H, kx in ((50.0, 1e5), (1e6, 0.1)):
        with pytest.raises(InputError, match="unknowns exceed the allowed range"):
            R.kx_resolution(H, 0.9, kx)
    # the coarse mesh fits, its check does not: refused too, before anything is built
    monkeypatch.setenv(R.MAX_DOFS_ENV, str(R.pencil_dofs(12, 8)))
    with pytest.raises(InputError, match="resolution check"):
        R.kx_resolution(50.0, 0.9, 1.0)
    for bad in (1, 11, 2.5, True):
        with pytest.raises(InputError, match="degree"):
            R.check_degree(bad)  # type: ignore[arg-type]
    assert R.resolvable_kx(24, 6) == 144.0


def test_the_one_shot_spectrum_guards_the_meshes_the_tail_rule_builds(monkeypatch: pytest.MonkeyPatch) -> None:
    """fem.spectrum on the tail rule (degree 8, no cells): the guard judges the rule's own
    meshes. Before, it refused on the a-priori default_cells (47 at A ν 0.5 H 200) that the
    rule never builds, while the rule's mesh (14 cells here) fits a limit of 30 cells. The
    answer is the analytical one (1e-10 relative, the rule's target)."""
    pytest.importorskip("dolfinx")
    from fem_band.physics.uniform import UniformState
    from fem_band.spectra import analytic
    from fem_band.spectra.fem import spectrum

    st = UniformState("A", 0.5, 200.0, 0.9)
    assert R.default_cells(st.H, st.e) > 30 >= R.start_cells(st.H, st.e)
    monkeypatch.setenv(R.MAX_DOFS_ENV, str(R.pencil_dofs(30, 8)))
    sp = spectrum(st, 2)
    assert max(sp.info["refinement"]["cells_tried"]) <= 30
    for a, b in zip(sp.modes, analytic.spectrum(st, 2).modes, strict=True):
        assert abs(a.value - b.value) <= 1e-10 * abs(b.value), (a, b)
    # a limit below the rule's first mesh is still refused, before anything is built
    monkeypatch.setenv(R.MAX_DOFS_ENV, str(R.pencil_dofs(13, 8)))
    with pytest.raises(InputError, match="H = 200"):
        spectrum(st, 2)


def test_size_guard_matches_the_assembled_pencil() -> None:
    pytest.importorskip("dolfinx")
    from fem_band.physics.uniform import UniformState
    from fem_band.spectra.fem import StabilitySolver

    s = StabilitySolver("A", cells=5, degree=3)
    s.set_uniform(UniformState("A", 0.5, 10.0, 0.9))
    assert s.pencil().size == R.pencil_dofs(5, 3)


@pytest.mark.parametrize(
    "args",
    [
        ("eig", "--model", "A", "--nu", "0.5", "--H", "1e6", "--json"),
        ("eig", "--model", "A", "--nu", "0.5", "--H", "50", "--cells", "99999", "--json"),
        ("band", "--model", "A", "--nu", "0.5", "--H", "50", "--mesh", "uniform5000000", "--json"),
    ],
)
def test_too_large_problems_are_refused_before_assembly(args: tuple[str, ...]) -> None:
    """Exit 2 at once, one line on stderr naming the parameter and how to raise the limit."""
    pytest.importorskip("dolfinx")
    r = _cli(*args)  # the default timeout guards against a hang only: the verdict is the status and the line
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and R.MAX_DOFS_ENV in lines[0]
    assert ("H = " in lines[0]) or ("cells = " in lines[0]) or ("mesh = " in lines[0])
    assert "Traceback" not in r.stderr and r.stdout == ""


# ------------------------------------------------------------- clean --json (#2)
def test_json_output_is_one_object_with_no_petsc_message() -> None:
    """Cd, ν = 0.2, H = 300, e = 0.9 (a travelling leader: only the complex-shift
    EPS runs): the MUMPS option the code sets was reported unused on stdout after
    the JSON object. Now stdout is exactly one JSON object. On 70 cells (the earlier
    default there), where the mode-number scan runs and sends the search to the
    complex shift; the tail rule's coarser mesh finds the same leader by a real shift."""
    pytest.importorskip("dolfinx")
    r = _cli(
        "eig",
        "--model",
        "Cd",
        "--nu",
        "0.2",
        "--H",
        "300",
        "--e",
        "0.9",
        "--method",
        "fem",
        "--nev",
        "4",
        "--cells",
        "70",
        "--json",
    )
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)  # raises on anything after the object
    assert out["complete"] and out["resolution"]["target_imag"] > 0
    assert "WARNING" not in r.stdout and "WARNING" not in r.stderr


def test_code_options_live_only_during_a_solve() -> None:
    pytest.importorskip("dolfinx")
    from fem_band.core.compat import PETSc, petsc_defaults
    from fem_band.spectra.fem.sinvert import CODE_OPTIONS

    opts = PETSc.Options()
    key = "fem_band_probe_" + next(iter(CODE_OPTIONS))
    with petsc_defaults("fem_band_probe_", CODE_OPTIONS):
        assert opts.hasName(key)
    assert not opts.hasName(key)
    opts.setValue(key, "50")  # a user's value is left alone
    try:
        with petsc_defaults("fem_band_probe_", CODE_OPTIONS):
            assert opts.getString(key) == "50"
        assert opts.getString(key) == "50"
    finally:
        opts.delValue(key)


# ---------------------------------------------------------- communicators (#11)
def test_solver_cache_is_bounded_and_releases_its_meshes() -> None:
    """A sweep over many distinct meshes keeps at most KEEP_SOLVERS solvers; the
    evicted ones (and their meshes, which hold MPI communicators) are freed."""
    pytest.importorskip("dolfinx")
    from fem_band.physics.uniform import UniformState
    from fem_band.spectra.fem import eigen as E

    E._SOLVERS.clear()
    meshes = []
    for cells in range(1, E.KEEP_SOLVERS + 4):
        s = E.solver_for("A", degree=2, cells=cells)
        s.spectrum(UniformState("A", 0.5, 5.0, 0.9), 1, label=False)
        meshes.append(weakref.ref(s.mesh))
        del s
    gc.collect()
    assert len(E._SOLVERS) == E.KEEP_SOLVERS
    alive = [m() is not None for m in meshes]
    assert alive == [False] * 3 + [True] * E.KEEP_SOLVERS


def test_thousands_of_distinct_meshes_in_one_process() -> None:
    """1500 meshes with their mixed space and dof layout, made and dropped in one
    process: kept alive, about 550 of them exhaust MPICH's communicators
    (measured: MPI_Abort between 500 and 600)."""
    pytest.importorskip("dolfinx")
    from fem_band.core.compat import dolfinx
    from fem_band.spectra.fem.spaces import Layout, interval_mesh, mixed_space_element

    sizes = set()
    for i in range(1500):
        msh = interval_mesh(1 + i % 7)
        lay = Layout.of(dolfinx.fem.functionspace(msh, mixed_space_element(msh, 2)))
        sizes.add(lay.size)
    assert sizes == {(1 + k) * 7 + 4 for k in range(7)}


def test_adaptive_solver_keeps_a_bounded_number_of_discretisations() -> None:
    pytest.importorskip("dolfinx")
    from fem_band.physics.uniform import UniformState
    from fem_band.spectra.fem import eigen as E

    s = E.StabilitySolver("A", degree=4)
    gaps = (10.0, 100.0, 150.0, 200.0, 260.0, 320.0)
    for H in gaps:
        s.set_uniform(UniformState("A", 0.5, H, 0.9))
        assert s.cells == R.default_cells(H, 0.9, 4)
    assert len({R.default_cells(H, 0.9, 4) for H in gaps}) == 6
    assert len(s._discs) == E.KEEP_DISCRETISATIONS


# -------------------------------------------------------- reused solver (#12)
@pytest.mark.parametrize(
    "model, nu, H, e, nev",
    [("Bp", 0.3946, 291.251, 0.8324, 6), ("A", 0.32, 2000.0, 0.9, 2)],
)
def test_a_reused_solver_resolves_each_state_as_the_cli_does(
    model: str, nu: float, H: float, e: float, nev: int
) -> None:
    """README's sweep: solver = StabilitySolver(model); solver.spectrum(state). With
    one fixed 8-cell mesh B^p was 1.45e-7 off (6th 5.4e-6) with no warning and A
    at H = 2000 raised ConvergenceError. Now the same numbers as fem.spectrum (the
    CLI's route), and those within 1e-9 of the analytical route."""
    pytest.importorskip("dolfinx")
    from fem_band.physics.uniform import UniformState
    from fem_band.spectra import analytic
    from fem_band.spectra.fem import StabilitySolver, spectrum

    state = UniformState(model, nu, H, e)
    solver = StabilitySolver(model)
    solver.spectrum(UniformState(model, nu, 20.0, e), 1)  # reused: another mesh before
    got = solver.spectrum(state, nev)
    tried = got.info["refinement"]["cells_tried"]
    assert got.complete and tried[0] == R.start_cells(H, e) and got.info["cells"] == tried[-1]
    assert got.info["refinement"]["tail"] <= R.TAIL_TARGET
    if H < 1e3:  # the CLI's numbers exactly (the large gap: its cells, to save a solve)
        assert np.array_equal(got.values, spectrum(state, nev).values)
    ref = analytic.spectrum(state, nev).values
    for w in got.values:
        assert np.min(np.abs(ref - w)) <= 1e-9 * abs(w) + 1e-12 * got.info["rate_scale"]


@pytest.mark.parametrize(
    "model, nu, e, H",
    [("D", 0.7, 0.9, 30.0), ("B", 0.709, 0.5, 30.0), ("D", 0.7, 0.5, 30.0), ("D", 0.705, 0.9, 1000.0)],
)
def test_the_default_meets_its_target_for_every_reported_mode(model: str, nu: float, e: float, H: float) -> None:
    """The uniform default claims 1e-10 for each of the 6 leading. The a-priori rule
    max(8, ⌈0.35 s⌉) gave the 6th mode 1.86e-10, 1.39e-10 and 1.02e-10 off at these
    points (8, 10, 10 cells; docs/measurements.md §14); the tail rule refines until
    the reported modes are resolved. At H = 1000 its first mesh (46 cells, the need
    ~0.4 s = 260) resolved no pair at all: refined from the dropped pairs' tails
    (nothing was reported before). Truth: route 1 (the dispersion relation), each
    of its 6 leading eigenvalues found among the FEM's to 1e-10 relative, and each
    FEM eigenvalue among route 1's."""
    pytest.importorskip("dolfinx")
    from fem_band.physics.uniform import UniformState
    from fem_band.spectra import analytic
    from fem_band.spectra.fem import spectrum

    state = UniformState(model, nu, H, e)
    got = spectrum(state, 6)
    ref = analytic.spectrum(state, 6).values
    assert got.complete and len(got.values) == len(ref) == 6
    for r in ref:
        assert np.min(np.abs(got.values - r)) <= 1e-10 * abs(r)
    for w in got.values:
        assert np.min(np.abs(ref - w)) <= 1e-10 * abs(w)

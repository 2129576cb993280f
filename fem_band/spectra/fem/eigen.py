"""Route 3: the linear stability of a base state by FEM + SLEPc shift-and-invert.

The operator pair (a, b) comes from differentiating the one residual
(:func:`fem_band.physics.forms.stability_forms`). Three things make the discrete
spectrum exactly the physical one:

* **Dirichlet rows** (u' = v' = 0 at the walls): rows and columns are zeroed,
  A gets 1 and B gets 0 on the diagonal, so these dofs carry infinite
  eigenvalues, which shift-and-invert maps to 0, never a spurious finite one.
* **The neutral mass mode** (ν' = const, ω = 0) is removed by construction:
  the pencil is bordered with the mass constraint ∫ν' dy = 0,
  [[A, r], [rᵀ, 0]] x = ω [[B, 0], [0, 0]] x, r_i = ∫ q_i dy on the ν' dofs.
  Every other mode satisfies the constraint already (testing the mass
  equation with q = 1 gives ω∫ν' = 0), and rᵀ(A − ωB)⁻¹r ≠ 0 for finite ω, so
  the border adds no finite eigenvalue and removes exactly the mass mode.
* **Artefacts**: each reported eigenvector is checked for resolution (its
  part not representable at degree p − 1, relative); an under-resolved one
  is dropped from the leading list and counted in ``info["dropped"]``.

One :class:`StabilitySolver` compiles its forms once for a (model, mesh,
degree); base states (uniform or any Function) and H, e change without
recompiling. The SLEPc object has options prefix ``fem_band_`` (its ST,
KSP and PC inherit it: ``-fem_band_eps_type``, ``-fem_band_st_pc_factor_mat_solver_type``), so
every solver setting can be tuned from the command line or PETSC_OPTIONS.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import basix
import numpy as np
import scipy.sparse as sp
import ufl

from fem_band.core.compat import MPI, PETSc, SLEPc, aij_from_scipy, collapse, dolfinx
from fem_band.core.errors import ConvergenceError, InputError
from fem_band.physics.forms import stability_forms
from fem_band.physics.models import NUMPY, Model, get_model
from fem_band.physics.uniform import UniformState, accumulation_rate
from fem_band.spectra.result import (
    Mode,
    Spectrum,
    count_holes,
    cut_at_accumulation,
    dominant_mode_number,
    dominant_mode_number_fft,
    kind_of,
    mode_basis,
)

fem = dolfinx.fem

#: Default resolution of the engine for the uniform state (see :func:`default_cells`
#: and the benchmark's Pareto front): degree 8 on at least 8 cells.
DEFAULT_DEGREE = 8
DEFAULT_CELLS = 8
FIELDS = ("nu", "u", "v", "T")
#: mode labels project on a dense (nmax + 1) × nodes Fourier basis up to this many
#: entries (2 × 8 MB), beyond it on the DCT/DST of the resampled fields
LABEL_BASIS_ENTRIES = 1_000_000
#: multiple of the absolute rounding estimate eps·r allowed between a Ritz value
#: (probe, scan) and the reported leader before "missed leader" (SLEPc's own
#: error measured ≤ 49× eps·r in the venv, 101× on Debian's stack: Ad, ν = 1e-3,
#: e = 0.99999, H = 100, a non-normal travelling wave)
ROUNDING_SLACK = 1000.0
#: scale of the mass-constraint border in the polish's LU (see :meth:`StabilitySolver.polish`)
BORDER_SCALE = 1e-6
#: Polished error over SLEPc's a-priori rounding estimate eps·r/|ω| (r from
#: :meth:`StabilitySolver.fastest_rate`): worst measured 1.8e-5 where the
#: estimate exceeds 1e-8 (1809 modes: models A, A0, Ad, B, C, D, ν from 1e-3 to
#: the limit, e 0.5 … 0.99999, H 1 … 100, default meshes; model C, ν = 0.709,
#: e = 0.99, H = 10), ×5; a polished value whose estimate times this exceeds
#: ``cond_tol`` is flagged "ill-conditioned" even when its last step is still.
#: (With the earlier estimate eps·ρ(cells·p)²/|ω| this was 1e-3: C, ν = 0.709,
#: e = 0.99999, H = 1 at degree 6 on 20 cells was 1.6e-8 off after polishing.)
POLISHED_SHARE = 1e-4


def field_element(msh: Any, degree: int) -> Any:
    """Scalar Lagrange element of ``degree`` with Gauss–Lobatto–Legendre nodes
    (well conditioned at high degree)."""
    import basix.ufl

    return basix.ufl.element(
        "Lagrange", msh.basix_cell(), int(degree), lagrange_variant=basix.LagrangeVariant.gll_warped
    )


def mixed_space_element(msh: Any, degree: int) -> Any:
    """(ν, u, v, T) in P_{p−1} × P_p × P_p × P_p.

    ν one degree lower than v is the stable pairing for the mass equation
    ν_t = −(ν v)_y (as Taylor–Hood for Stokes): with equal orders the
    discrete ν has more freedom than v_y can control, and a spurious neutral
    cell-wise oscillating density mode appears beside the mass mode.
    """
    import basix.ufl

    return basix.ufl.mixed_element([field_element(msh, degree - 1)] + [field_element(msh, degree)] * 3)


def interval_mesh(cells: int, comm: Any = None, grading: Any = None) -> Any:
    """Interval mesh of y ∈ [−1/2, 1/2] with ``cells`` cells; ``grading`` maps
    [−1/2, 1/2] onto itself monotonically (e.g. clustering nodes at the walls)."""
    if int(cells) < 1:
        raise InputError(f"cells = {cells} is outside the allowed range cells >= 1")
    msh = dolfinx.mesh.create_interval(comm or MPI.COMM_SELF, int(cells), [-0.5, 0.5])
    if grading is not None:
        x = msh.geometry.x
        x[:, 0] = grading(x[:, 0])
    return msh


@dataclass(frozen=True)
class EigenSettings:
    """How many eigenpairs SLEPc computes and where it looks.

    ``target``: shift σ of shift-and-invert, in units of the base shear rate
    (growth rates are a fraction of it); the wanted eigenvalues are those
    whose real part is nearest σ (SLEPc's ``target_real``), which for σ to the
    right of the spectrum are those of largest real part. Sorting by distance
    to σ instead would fill the list with the dense cluster of slow stationary
    modes near 0 and miss travelling waves of larger growth but large |Im ω|.
    When a resolved eigenvalue is found right of σ − margin·|σ|, σ moves right
    of it and the solve is repeated (at most ``max_retargets`` times, then
    ConvergenceError). ``extra``: eigenpairs computed beyond nev. ``tol``: SLEPc relative tolerance.
    ``artefact_tol``: an eigenvector whose part beyond degree p − 1 exceeds this
    fraction is an artefact of the discretisation. ``mass_constraint=False``
    drops the border (diagnostics only: the neutral mass mode then appears).
    ``cond_tol``: above this estimated relative rounding error of the leading
    eigenvalue the result carries an "ill-conditioned" warning (and is not
    ``complete``).
    ``probe_modes``: before SLEPc, the pencil is projected on the first
    ``probe_modes`` wall-compatible modes of each field (:meth:`ritz_probe`);
    if a Ritz value lies right of σ, σ starts right of it (0: no probe).
    ``polish``: refine each reported eigenvalue by the two-sided Rayleigh
    quotient of its forms (:meth:`StabilitySolver.polish`), ``polish_steps``
    inverse iterations for the right and left vectors, for every mode whose
    a-priori rounding estimate eps·r/|ω| (:meth:`StabilitySolver.fastest_rate`)
    exceeds ``polish_above``: measured, SLEPc's unpolished error is at most
    3× that estimate, 49× for non-normal travelling waves (see
    ``fastest_rate``), and where the estimate is ≤ 1e-12 at most 1.4e-12
    (80 of 2041 modes), so 1e-12 spares the polish (~0.7 ms per mode at 160
    dofs, 1–5 ms at 500) only where SLEPc's value is already that good.
    ``scan_modes``: for a uniform base state on a mesh that resolves at least
    this many mode numbers (cells·degree/π), the first shift is chosen by a
    scan of per-mode Ritz values over all resolvable n
    (:mod:`fem_band.spectra.fem.scan`), just right of the largest real part found
    (``margin``-compatible); 0 disables it. Why: at large H the leading modes
    are a near-continuum far left of ``target`` that shift-and-invert at
    ``target`` cannot separate. ``scan_ratio``: the scan's coarse geometric step
    in n. Below ``scan_modes`` (e.g. the default 8–20 cells) nothing changes.
    ``polish_max_dofs``: no polish on larger pencils (memory and time of its
    banded LU; see :meth:`StabilitySolver._polish_fits`), the a-priori
    estimate warns instead.
    ``complex_extra``: modes computed beyond nev at a complex shift (each
    comes with its conjugate); few, because beyond the leader's neighbours the
    next-nearest eigenvalues are the dense stationary cluster near 0, at
    distance |Im σ|, on which Krylov–Schur stalls (measured: Ad, ν = 1e-3,
    e = 0.99999, H = 1e5, 3344 cells, > 180 s with extra = 8).
    ``scan_tol``: a reported leader whose real part lies left of the scan's
    best Ritz value by more than this fraction of its modulus is warned about
    (SLEPc missed a mode; the result is then not complete).
    """

    target: float = 0.1
    margin: float = 0.05
    max_retargets: int = 12
    extra: int = 8
    tol: float = 1e-13
    max_it: int = 500
    artefact_tol: float = 0.1
    mass_constraint: bool = True
    cond_tol: float = 1e-8
    polish: bool = True
    polish_steps: int = 2
    polish_above: float = 1e-12
    probe_modes: int = 6
    scan_modes: int = 100
    scan_ratio: float = 1.15
    scan_tol: float = 1e-6
    polish_max_dofs: int = 2_000_000
    complex_extra: int = 2


class StabilitySolver:
    """Linear stability of base states of one model on one mesh and degree."""

    def __init__(
        self,
        model: Model | str,
        *,
        cells: int = DEFAULT_CELLS,
        degree: int = DEFAULT_DEGREE,
        mesh: Any = None,
        settings: EigenSettings | None = None,
        prefix: str = "fem_band_",
    ):
        self.model = get_model(model)
        if not 2 <= int(degree) <= 10:
            raise InputError(f"degree = {degree} is outside the allowed range [2, 10]")
        self.degree = int(degree)
        self.mesh = mesh if mesh is not None else interval_mesh(cells)
        self.cells = self.mesh.topology.index_map(1).size_local
        self.settings = settings or EigenSettings()
        self.prefix = prefix
        msh = self.mesh
        self.V = fem.functionspace(msh, mixed_space_element(msh, self.degree))
        self.U0 = fem.Function(self.V, name="base")
        self.H = fem.Constant(msh, PETSc.ScalarType(1.0))
        self.e = fem.Constant(msh, PETSc.ScalarType(0.9))
        self.quadrature_degree = 3 * self.degree + 2
        a, b = stability_forms(self.model, self.U0, self.H, self.e, self.quadrature_degree)
        self._a = fem.form(a)
        self._b = fem.form(b)
        # the same forms as functionals a(X, Y), b(X, Y) of two Functions, for the
        # Rayleigh quotient of :meth:`polish` (evaluated pointwise, not through A)
        self._X, self._Y = fem.Function(self.V), fem.Function(self.V)
        self._a_xy = fem.form(ufl.action(ufl.action(a, self._X), self._Y))
        self._b_xy = fem.form(ufl.action(ufl.action(b, self._X), self._Y))
        W = ufl.TestFunction(self.V)
        self._r = fem.form(W[0] * ufl.dx)
        # per-field collapsed spaces, their dofs in the mixed space, coordinates
        self._sub = [collapse(self.V.sub(c)) for c in range(4)]
        self._coords = [Vi.tabulate_dof_coordinates()[:, 0] for Vi, _ in self._sub]
        self._by_y = [np.argsort(xc) for xc in self._coords]  # dof order along the gap
        # Dirichlet dofs of u' and v' at both walls
        self._dirichlet = np.concatenate(
            [dofs[np.isclose(np.abs(xc), 0.5)] for (_, dofs), xc in ((self._sub[c], self._coords[c]) for c in (1, 2))]
        )
        # artefact check: per field, the cell-local operator I − (interpolate to
        # degree d − 1 and back), applied to cell dof values (built once)
        self._tail = []
        for Vi, dofs in self._sub:
            d = Vi.ufl_element().basix_element.degree
            if d < 2:
                self._tail.append(None)
                continue
            hi, lo = (
                basix.create_element(
                    basix.ElementFamily.P, basix.CellType.interval, k, basix.LagrangeVariant.gll_warped
                )
                for k in (d, d - 1)
            )
            to_lo = hi.tabulate(0, lo.points)[0, :, :, 0]  # hi dofs -> values at lo nodes
            to_hi = lo.tabulate(0, hi.points)[0, :, :, 0]  # lo dofs -> values at hi nodes
            cell_dofs = dofs[np.asarray(Vi.dofmap.list)]  # (cells, d + 1) in the mixed space
            self._tail.append((np.eye(d + 1) - to_hi @ to_lo, cell_dofs))
        opts = PETSc.Options()
        key = f"{self.prefix}st_mat_mumps_icntl_14"  # MUMPS workspace +100 %: room for
        if not opts.hasName(key):  # delayed pivots (a user value wins)
            opts.setValue(key, 100)
        self.nassemble = 0
        self.rate_scale = 1.0
        self.accumulation: float | None = None

    # ------------------------------------------------------------ base states
    def set_uniform(self, state: UniformState) -> None:
        """Base state = uniform shear (ν̄, u = y, v = 0, T0) of ``state``."""
        if state.model is not self.model and state.model != self.model:
            raise InputError(f"model = {state.model.name} differs from the solver's {self.model.name}")
        vals = (
            np.full(self._coords[0].size, state.nu),
            self._coords[1].copy(),
            np.zeros(self._coords[2].size),
            np.full(self._coords[3].size, state.T0),
        )
        for (_, dofs), v in zip(self._sub, vals):
            self.U0.x.array[dofs] = v
        self.H.value = state.H
        self.e.value = state.e
        f2 = float(self.model.f2(state.nu, state.e, NUMPY))
        self.rate_scale = f2 * np.sqrt(state.T0) / state.H * np.pi**2 / state.nu
        self.accumulation = float(accumulation_rate(self.model, state.nu, state.e))
        self._uniform = True

    def set_base(self, U: Any, H: float, e: float) -> None:
        """Base state = any steady Function on this solver's space (e.g. a banded state)."""
        self.U0.x.array[:] = U.x.array
        self.H.value = float(H)
        self.e.value = float(e)
        nu = self.U0.x.array[self._sub[0][1]]
        T = self.U0.x.array[self._sub[3][1]]
        if np.any(T <= 0) or np.any(nu <= 0):
            raise InputError("base state: T and nu must be positive everywhere")
        mu = np.asarray(self.model.f2(nu, float(e), NUMPY)) * np.sqrt(np.mean(T)) / float(H)
        self.rate_scale = float(np.mean(mu) * np.pi**2 / np.mean(nu))
        # ω∞ is local, −ν p_ν/(ζ + μ) at each y (H- and T-independent): its
        # largest value bounds the accumulating part of the spectrum
        self.accumulation = float(np.max(accumulation_rate(self.model, nu, float(e))))
        self._uniform = False

    # --------------------------------------------------------------- matrices
    def _scales(self) -> tuple[np.ndarray, np.ndarray]:
        """Row and column scales of the diagonal similarity (see :meth:`matrices`)."""
        H = float(self.H.value)
        T = float(np.mean(self.U0.x.array[self._sub[3][1]]))  # the base temperature scale
        n = self.V.dofmap.index_map.size_local * self.V.dofmap.index_map_bs
        R, S = np.ones(n), np.ones(n)
        for c, (rs, cs) in enumerate(((1.0, 1.0), (H, 1 / H), (H, 1 / H), (1 / T, T))):
            R[self._sub[c][1]] = rs
            S[self._sub[c][1]] = cs
        R[self._dirichlet] = 1.0
        S[self._dirichlet] = 1.0
        return R, S

    def _build_pattern(self, A: sp.csr_matrix, B: sp.csr_matrix) -> None:
        """Sparsity of the bordered pencil, built once: where each entry of A, B
        and the border lands in the bordered CSR arrays."""
        n = A.shape[0]
        keep = np.ones(n)
        keep[self._dirichlet] = 0.0
        rowsA = np.repeat(np.arange(n), np.diff(A.indptr))
        rowsB = np.repeat(np.arange(n), np.diff(B.indptr))
        diag = np.nonzero((rowsA == A.indices) & (keep[rowsA] == 0.0))[0]
        if diag.size != self._dirichlet.size:  # pragma: no cover - structural
            raise RuntimeError("Dirichlet dofs without a diagonal entry in the pattern")
        nu_dofs = np.sort(self._sub[0][1])
        nA, nr = A.nnz, nu_dofs.size
        tagA = sp.csr_matrix((np.arange(1, nA + 1, dtype=float), A.indices, A.indptr), shape=A.shape)
        col = sp.csr_matrix((np.arange(nA + 1, nA + nr + 1, dtype=float), (nu_dofs, np.zeros(nr, int))), shape=(n, 1))
        row = sp.csr_matrix(
            (np.arange(nA + nr + 1, nA + 2 * nr + 1, dtype=float), (np.zeros(nr, int), nu_dofs)), shape=(1, n)
        )
        tmpl = sp.bmat([[tagA, col], [row, None]], format="csr")
        tmpl.sort_indices()
        self._pattern = {
            "n": n,
            "nnzA": nA,
            "nnzB": B.nnz,
            "keep": keep,
            "rowsA": rowsA,
            "rowsB": rowsB,
            "diag": diag,
            "nu_dofs": nu_dofs,
            "src": tmpl.data.astype(np.int64) - 1,
            "indptr": tmpl.indptr,
            "indices": tmpl.indices,
            "B_indptr": np.append(B.indptr, B.indptr[-1]),
            "B_indices": B.indices.copy(),
            "A_indices": A.indices.copy(),
            # A and B come from forms on one space: dolfinx gives them one sparsity,
            # so B's entries sit at A's positions of the bordered pattern and
            # A − ωB (the polish) is a difference of two data arrays
            "same": bool(np.array_equal(A.indptr, B.indptr) and np.array_equal(A.indices, B.indices)),
        }

    def matrices(self) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        """Bordered (A, B) of the current base state as scipy CSR.

        Dirichlet rows/columns zeroed (A gets 1, B gets 0 on the diagonal), the
        diagonal similarity by the natural scales applied (docs/physics.md §2: velocity
        perturbations ∝ 1/H at fixed k/H, temperature perturbations ∝ the base
        temperature T0 = f2/(f5 H²), which also carries the 1/(1 − e²) of nearly
        elastic grains: unknowns u', v' = U/H, T' = T0 Θ, momentum rows × H,
        energy × 1/T0; the scaled pencil depends on ν, e and k/H only, so LU
        pivoting stays sound at large gaps and e → 1; eigenvalues are
        unchanged, eigenvectors are unscaled back), and the mass-constraint
        border added. The sparsity is fixed by the forms: it is worked out on
        the first call and only the values are refreshed afterwards.
        """
        if getattr(self, "_csr", None) is None:  # sparsity worked out once per solver
            self._csr = (fem.create_matrix(self._a), fem.create_matrix(self._b))
        for M, form in zip(self._csr, (self._a, self._b)):
            M.set_value(0.0)
            fem.assemble_matrix(M, form)
        A, B = (M.to_scipy() for M in self._csr)
        r = fem.assemble_vector(self._r).array
        self.nassemble += 1
        pat = getattr(self, "_pattern", None)
        if (
            pat is None
            or pat["nnzA"] != A.nnz
            or pat["nnzB"] != B.nnz
            or not np.array_equal(pat["A_indices"], A.indices)
        ):
            self._build_pattern(A, B)
            pat = self._pattern
        keep = pat["keep"]
        R, S = self._scales()
        self._row_scale, self._col_scale = R, S
        rowsA, rowsB = pat["rowsA"], pat["rowsB"]
        dA = A.data * (keep[rowsA] * keep[A.indices] * R[rowsA] * S[A.indices])
        dA[pat["diag"]] = 1.0
        dB = B.data * (keep[rowsB] * keep[B.indices] * R[rowsB] * S[B.indices])
        n = pat["n"]
        if not self.settings.mass_constraint:
            As = sp.csr_matrix((dA, A.indices, A.indptr), shape=(n, n))
            Bs = sp.csr_matrix((dB, B.indices, B.indptr), shape=(n, n))
            return As, Bs
        rv = r[pat["nu_dofs"]]
        rv = rv / np.linalg.norm(rv)
        src = np.concatenate([dA, rv, rv])
        Ab = sp.csr_matrix((src[pat["src"]], pat["indices"], pat["indptr"]), shape=(n + 1, n + 1))
        Bb = sp.csr_matrix((dB, pat["B_indices"], pat["B_indptr"]), shape=(n + 1, n + 1))
        self._B_on_A = np.concatenate([dB, np.zeros(2 * rv.size)])[pat["src"]] if pat["same"] else None
        return Ab, Bb

    # ------------------------------------------------------------------ solve
    def solve(self, nev: int = 6, *, vectors: bool = False, label: bool = True) -> Spectrum:
        """The ``nev`` leading eigenvalues (largest real part first) of the current base state."""
        if int(nev) < 1:
            raise InputError(f"nev = {nev} is outside the allowed range nev >= 1")
        nev = int(nev)
        Ab, Bb = self.matrices()
        A, B = self._petsc_pencil(Ab, Bb)
        rho = self.rate_scale
        opts = PETSc.Options()
        key = f"{self.prefix}eps_target"
        # a user's shift is where the search starts; re-targeting still moves it
        target = float(opts.getReal(key)) if opts.hasName(key) else self.settings.target
        probe = self.ritz_probe(Ab, Bb) if self.settings.probe_modes > 0 else -np.inf
        scan = self.mode_scan(Ab, Bb) if not opts.hasName(key) else None
        top = max(scan.value.real, probe) if scan is not None else probe
        imag = 0.0  # imaginary part of the shift (complex shifts: travelling leaders)
        accept = None  # acceptance gap of the first solve, when it differs from margin·|σ|
        if scan is not None:
            gap = self._cluster_gap(top, scan.spacing)
            target = top + gap
            accept = 0.5 * gap
            if self._travelling_lead(scan.value):
                if scan.n <= 1:
                    # n* = 1: its neighbour n = 2 (frequency ~2|Im|) is no nearer a
                    # complex shift than the dense stationary cluster near 0, on
                    # which Krylov–Schur stalls (Ad, ν = 0.01, e = 0.99999, H = 1e4:
                    # 30 s); the default search with the probe rule finds it
                    # (0.4 s). From n* = 2 on the neighbours are nearer (n* = 3,
                    # H = 1e5, 3344 cells: 5 s; the default search there > 5 min)
                    target, accept = self.settings.target, None
                    if top > target - self.settings.margin * abs(target):
                        target = self._right_of(top, target)
                else:
                    # neighbours differ in frequency, not only in growth: the
                    # standard gap (measured to converge, Ad at H = 1e3, 1e4)
                    imag = float(abs(scan.value.imag))
                    target, accept = self._shift_just_right_of(top), None
        elif top > target - self.settings.margin * abs(target):
            target = self._right_of(top, target)
        retargets = 0
        moved_in = False  # the shift moved left once, towards a leader SLEPc stopped short of
        try:
            while True:
                cands, nconv = (
                    self._eigs(A, B, nev, target)
                    if imag == 0.0
                    else self._eigs_complex(Ab, Bb, nev, complex(target, imag))
                )
                if not cands:
                    raise ConvergenceError(f"SLEPc converged no finite eigenvalue (model {self.model.name})")
                flags = list(self._artefacts(np.array([x for _, x in cands]).T))
                resolved = [w.real for (w, _), bad in zip(cands, flags) if not bad]
                if not resolved:
                    break
                top = max(resolved)
                # accepted when every resolved eigenvalue found lies left of the
                # target: then "real part nearest the target" is "largest real part"
                margin = self.settings.margin * abs(target)
                if accept is not None:  # the scan's shift: its own, smaller gap
                    margin = accept
                if top <= target - margin:
                    short = getattr(self, "last_reason", 1) < 0 and nconv < getattr(self, "last_requested", 0)
                    closer = self._shift_just_right_of(top)
                    if not (short and imag == 0.0 and not moved_in and closer < target - margin):
                        break
                    # SLEPc stopped (iteration limit) with fewer pairs than asked: the
                    # ones it has need not be those nearest the shift. Once, the shift
                    # moves just right of the leader found, where the nearest are the
                    # rightmost (small gaps: the n = 0 mode at −0.6, the rest beyond
                    # −5, 1 of 10 pairs at 0.1; the check after the loop warns if
                    # this solve stops short too)
                    moved_in = True
                    target = closer
                    continue
                accept = None  # a re-target is the standard rule
                retargets += 1
                if retargets > self.settings.max_retargets:
                    raise ConvergenceError(
                        f"the eigenvalue of largest real part ({top:.6e}) kept moving right of the "
                        f"shift after {retargets - 1} re-targets (model {self.model.name})"
                    )
                target = self._right_of(top, target)
        except BaseException:
            self.release()  # a failed solve leaves nothing half set up for the next one
            raise
        kept: list[tuple[complex, np.ndarray]] = []
        dropped = 0
        for (w, x), bad in zip(cands, flags):
            if len(kept) == nev + 2:
                break
            if bad:
                dropped += 1
                continue
            kept.append((w, x))  # cands come sorted, largest real part first
        modes = [Mode(w, None, kind_of(w)) for w, _ in kept]
        unresolved = [w for (w, _), bad in zip(cands, flags) if bad]
        cut, acc = cut_at_accumulation(modes, nev, self.accumulation, unresolved)
        vecs = {id(m): x for m, (_, x) in zip(modes, kept)}  # cut returns the same objects
        # Conditioning of SLEPc's values: an eigenvalue far below the pencil's
        # fastest rates carries a relative rounding error of about eps·r/|ω|,
        # r = the fastest rate (see :meth:`fastest_rate`); polishing removes most
        # of it, and the polished value is judged by how far it still moves.
        warnings = []
        cond = float(np.finfo(float).eps * self.fastest_rate(Ab, Bb))
        polished = []
        polish = self._polish_fits(Ab)
        if polish:
            cut, polished = self._polish_modes(cut, vecs, Ab, Bb, [w for w, _ in cands], cond, warnings)
        # labels and eigenfunctions only for the modes reported
        modes = [
            Mode(
                m.value,
                self._label(vecs[id(m)]) if label else None,
                m.kind,
                self._fields(vecs[id(m)]) if vectors else None,
            )
            for m in cut
        ]
        holes = count_holes(modes, unresolved, self.accumulation)
        if scan is not None:
            self._check_against_scan(scan, modes, warnings, cond)
        self._check_convergence(nconv, probe, modes, acc, warnings, cond)
        if modes and not polish:
            est = cond / max(abs(modes[0].value), 1e-300)
            if est > self.settings.cond_tol:
                warnings.append(
                    f"ill-conditioned: estimated relative rounding error {est:.1e} of the "
                    f"leading eigenvalue (fastest rates ~{cond / np.finfo(float).eps:.1e} "
                    f"vs |w| = {abs(modes[0].value):.1e})"
                )
        return Spectrum(
            "fem",
            modes,
            nev,
            accumulation=acc,
            holes=holes,
            warnings=warnings,
            info={
                "degree": self.degree,
                "cells": self.cells,
                "converged_pairs": nconv,
                "dropped": dropped,
                "dofs": int(Ab.shape[0]),
                "target": target,
                "retargets": retargets,
                "rate_scale": rho,
                "probe": probe,
                "target_imag": imag,
                "scan": None
                if scan is None
                else {"value": scan.value, "n": scan.n, "evaluations": scan.evaluations, "spacing": scan.spacing},
                "polish_change": max((c for c, _ in polished), default=0.0),
                "polish_spread": max((d for _, d in polished), default=0.0),
                "eps_type": self.last_eps_type,
            },
        )

    def _check_convergence(
        self, nconv: int, probe: float, modes: list[Mode], acc: float | None, warnings: list[str], cond: float = 0.0
    ) -> None:
        """A-posteriori checks that the reported leader is the leader (each adds a
        warning, so the Spectrum is not ``complete``; none changes a number).

        * SLEPc stopped (negative converged reason, e.g. its iteration limit)
          with fewer pairs than requested: the ones it has need not be those
          nearest the shift, so an eigenvalue right of the reported leader may
          be missing (measured: Ad, ν = 0.5, e = 0.5, H = 1e3 on 326 cells, shift
          0.1: 2 of 9 pairs, a travelling wave −3.0e-5 + 0.0105i reported as
          leading, complete, where the leader is the stationary n = 1 mode at
          −1.26e-10).
        * For the uniform state, the low-mode Ritz probe (:meth:`ritz_probe`:
          its basis holds the eigenvectors of modes n ≤ ``probe_modes`` up to
          interpolation, so these Ritz values are those eigenvalues to ~1e-12)
          lies right of the reported leader by more than 1e-6 of its size (at
          that point −1.26e-10 against −3.0e-5). For other base states the
          probe is only an estimate and is not used as a check.
        """
        reason = getattr(self, "last_reason", 1)
        requested = getattr(self, "last_requested", nconv)
        if reason < 0 and nconv < requested:
            warnings.append(
                f"not converged: SLEPc stopped (reason {reason}) with {nconv} of the {requested} "
                f"requested pairs; eigenvalues nearer the shift may be missing"
            )
        lead = modes[0].value.real if modes else (acc if acc is not None else -np.inf)
        # near a neutral point |w| means nothing; and the probe's Ritz values come
        # from the assembled matrices, rounded like SLEPc's by ~eps·r (``cond``,
        # up to 49× that for non-normal modes, see :meth:`fastest_rate`)
        floor = 1e-9 * abs(self.rate_scale) + ROUNDING_SLACK * cond
        if getattr(self, "_uniform", False) and np.isfinite(probe) and probe > lead + 1e-6 * abs(probe) + floor:
            warnings.append(
                f"missed leader: the low-mode Ritz probe has an eigenvalue with real part "
                f"{probe:.6e} right of the reported leading one (Re = {lead:.6e})"
            )

    def fastest_rate(self, Ab: sp.csr_matrix, Bb: sp.csr_matrix) -> float:
        """Scale of the fastest rates of the pencil: max over rows i with a B part of
        Σ_j |A_ij| / Σ_j |B_ij| (a Gershgorin-like bound per row, in the scaled
        unknowns of :meth:`matrices`).

        Why: SLEPc's eigenvalue is backward stable for the assembled pencil, so
        an eigenvalue ω far below these rates carries a relative rounding error
        of about eps·r/|ω|, times the eigenvalue's condition number. Measured
        over 2041 modes (models A, A0, Ad, B, C, D; ν from 1e-3 to the limit;
        e 0.5 … 0.99999; H 1 … 100; degree 8, default meshes), SLEPc's
        unpolished error is at most 3× eps·r/|ω| but for 18 modes, all of
        model Ad at ν ≤ 0.01 and e ≥ 0.99 (travelling waves, non-normal: up
        to 49×, at ν = 1e-3, e = 0.99999, H = 100; 101× there on Debian's
        dolfinx 0.9 stack). The earlier estimate
        eps·ρ(cells·p)²/|ω| (ρ the n = 1 shear-diffusion rate) was up to 2e7×
        below the error at e → 1, where the energy rows, not the momentum
        rows, carry the fastest rates: a travelling wave 7.6e-9 off went out
        unpolished and unflagged.
        """
        ones = np.ones(Ab.shape[1])
        a, b = (sp.csr_matrix((np.abs(M.data), M.indices, M.indptr), shape=M.shape) @ ones for M in (Ab, Bb))
        rows = b > 0
        return float(np.max(a[rows] / b[rows])) if rows.any() else float("inf")

    def _right_of(self, w: float, target: float) -> float:
        """The shift moved right of the real part ``w`` found at or right of ``target``."""
        return w + max(abs(w), 2.0 * self.settings.margin * abs(target))

    def resolvable_modes(self) -> int:
        """Largest mode number this mesh represents (π nodes per wavelength):
        ⌊cells·degree/π⌋."""
        return int(self.cells * self.degree / np.pi)

    def mode_scan(self, Ab: sp.csr_matrix, Bb: sp.csr_matrix) -> Any:
        """The :class:`~fem_band.spectra.fem.scan.ScanResult` of the current pencil, or None
        where the scan does not apply: a non-uniform base state (Fourier modes are
        not its eigenvectors, so the Ritz values would only be estimates and a
        shift moved left on them could miss the leader), ``scan_modes`` = 0, or a
        mesh resolving fewer than ``scan_modes`` mode numbers (the small-mesh path
        stays exactly as it was)."""
        from fem_band.spectra.fem.scan import mode_scan_for

        s = self.settings
        nres = self.resolvable_modes()
        if not getattr(self, "_uniform", False) or s.scan_modes <= 0 or nres < s.scan_modes:
            return None
        ms = getattr(self, "_scanner", None)
        if ms is None or ms.size != Ab.shape[0]:
            ms = self._scanner = mode_scan_for(self)
        return ms.scan(Ab, Bb, nres, ratio=s.scan_ratio)

    def _polish_fits(self, Ab: sp.csr_matrix) -> bool:
        """Whether :meth:`polish` runs: ``polish`` on and the pencil no larger than
        ``polish_max_dofs``. Why a limit: the SuperLU factorisation of A − ωB
        is kept banded (dofs along the gap, the border scaled by
        ``BORDER_SCALE`` so that it is never a pivot: before that scaling its
        dense fill took 11.3 GB and 55 s at 76 000 dofs); measured now, A,
        ν = 0.5, e = 0.9, H = 1e4, 71 646 dofs: the whole solve 4.0 s with the
        polish against 2.6 s without, peak 0.76 GB either way, error 8.3e-14
        against 4.3e-12. Beyond the limit SLEPc's values are reported as they
        are, and the a-priori rounding estimate warns (incomplete) where it
        exceeds ``cond_tol``, exactly as with ``polish=False``."""
        return bool(self.settings.polish and Ab.shape[0] <= self.settings.polish_max_dofs)

    def _travelling_lead(self, w: complex) -> bool:
        """True when the scan's leader ``w`` is a travelling wave whose frequency
        exceeds the distance 2·margin·|Re w| of a real shift placed just right
        of it: then that shift is nearer the slow stationary modes near 0 than
        to ``w`` and shift-and-invert would return those (measured: Ad, ν = 0.01,
        e = 0.99999, H = 1e4, leader 2.9e-5 + 8.4e-3i, stationary −3.6e-10
        reported), and the shift gets the leader's frequency as imaginary part
        (:meth:`_eigs_complex`)."""
        return abs(w.imag) > 2.0 * self.settings.margin * abs(w.real)

    def _eigs_complex(
        self, Ab: sp.csr_matrix, Bb: sp.csr_matrix, nev: int, sigma: complex
    ) -> tuple[list[tuple[complex, np.ndarray]], int]:
        """As :meth:`_eigs`, at a complex shift (real form of twice the size,
        :mod:`fem_band.spectra.fem.complex_shift`; its SLEPc options prefix ``<prefix>cx_``)."""
        from fem_band.spectra.fem.complex_shift import eigs_complex_shift

        s = self.settings
        n = Ab.shape[0]
        v0 = np.random.default_rng(20081208).standard_normal(2 * n)
        status: dict[str, int] = {}
        try:
            pairs, nconv = eigs_complex_shift(
                Ab,
                Bb,
                sigma,
                nev + s.complex_extra,
                tol=s.tol,
                max_it=s.max_it,
                prefix=self.prefix,
                v0=v0,
                status=status,
            )
            self.last_reason, self.last_requested = status.get("reason", 1), status.get("requested", nconv)
        except ConvergenceError as exc:
            raise ConvergenceError(f"{exc} (model {self.model.name})") from None
        self.last_eps_type = "krylovschur(complex shift, real form)"
        if nconv == 0:
            raise ConvergenceError(
                f"SLEPc found no eigenpair at the complex shift {sigma:.6e} for model {self.model.name}"
            )
        m = n - 1 if s.mass_constraint else n
        return [(w, z[:m] * self._col_scale) for w, z in pairs], nconv

    def _check_against_scan(self, scan: Any, modes: list[Mode], warnings: list[str], cond: float = 0.0) -> None:
        """A-posteriori: the scan's Ritz values of the uniform state are the FEM
        eigenvalues of mode n to ~1e-12 (relative) on resolved meshes, so a
        reported leader whose real part lies left of the scan's best by more than
        ``scan_tol``·|best| means SLEPc missed it: warned (the result is then
        not ``complete``), never reported silently."""
        best = scan.value
        lead = modes[0].value.real if modes else -np.inf
        # the Ritz values are rounded like SLEPc's (~eps·r = cond, see _check_convergence)
        if lead < best.real - self.settings.scan_tol * abs(best) - ROUNDING_SLACK * cond:
            warnings.append(
                f"missed leader: the mode scan has a Ritz value {best:.6e} (n = {scan.n}) "
                f"right of the reported leading eigenvalue (Re = {lead:.6e})"
            )

    def _cluster_gap(self, w: float, spacing: float) -> float:
        """Distance δ of the scan's shift right of the largest Ritz real part w.

        Shift-and-invert separates the cluster w − c j² (c = ``spacing``, j the
        distance in n from n*) by the ratios of 1/(δ + c j²): δ = 2·margin·|w|
        does where c is not tiny against it (A, ν = 0.5, e = 0.9, H = 1e4: c =
        1.9e-8, δ = 3.4e-5, 2 s), but not where the branch is flat over hundreds
        of modes (B, ν = ν_max − 1e-3, e = 0.9, H = 1e4: w = 2.58, c = 3.5e-9,
        no pair converged in 236 s). So δ = min(2·margin·|w|, max(4c, 1e-8|w|)):
        about four neighbours' spacing (neighbour ratios ≥ 0.8), but not below
        1e-8|w|, well above the Ritz values' error (≤ 5e-10 relative measured
        on meshes ≤ 4000 cells). The first solve then accepts at gap δ/2
        instead of margin·|σ|; the a-posteriori scan check still applies."""
        full = self._shift_just_right_of(w) - w
        tight = max(4.0 * spacing, 1e-8 * abs(w)) if np.isfinite(spacing) else full
        return float(min(full, max(tight, 1e-300)))

    def _shift_just_right_of(self, w: float) -> float:
        """A shift σ right of the real part ``w`` by 2·margin·|w| (so that w passes
        the acceptance test w ≤ σ − margin·|σ| of :meth:`solve`), at least by
        1e-6 of the rate scale when w ≈ 0. Why not :meth:`_right_of`: that moves
        by ≥ |w|, which at large H puts σ so far from a cluster of spacing
        ~1e-10 that shift-and-invert cannot separate it; 2·margin·|w| did (2 s
        at H = 1e4 for A, ν = 0.5, e = 0.9, against no convergence in 100 s)."""
        m = self.settings.margin
        return float(w + max(2.0 * m * abs(w), 1e-6 * self.rate_scale))

    def ritz_probe(self, Ab: sp.csr_matrix, Bb: sp.csr_matrix) -> float:
        """Largest real part of the pencil projected on low modes (Galerkin, dense).

        Why: shift-and-invert returns the eigenvalues whose real part is
        nearest σ; an isolated eigenvalue far right of σ is farther from it
        than the many left of σ (the density branch accumulates at ω∞), so it
        is never among them, and the re-targeting, which only reacts to what
        was found, cannot see it (measured: model C, ν = 0.709, e = 0.5, H = 1
        has ω = 6.61 for n = 1 and 0.10 for n = 2; σ = 0.1 reported 0.10 as
        leading). Such outliers are low modes; the basis ν, T ∝ cos kπ(y + ½),
        u, v ∝ sin kπ(y + ½), k ≤ ``probe_modes`` (T also k = 0; zero at the
        Dirichlet dofs, ∫ν = 0), contains the uniform state's low eigenvectors
        up to interpolation, so their Ritz values are close to exact; for other
        base states they are estimates. Only σ is taken from this, never an
        eigenvalue. Cost: two sparse-dense products and one small dense QZ.
        """
        import scipy.linalg

        V = getattr(self, "_probe_basis", None)
        if V is None or V.shape[0] != Ab.shape[0]:
            K = int(self.settings.probe_modes)
            n = Ab.shape[0]
            cols = []
            for c, (_, dofs) in enumerate(self._sub):
                y = self._coords[c] + 0.5
                ks = range(0, K + 1) if c == 3 else range(1, K + 1)
                for k in ks:
                    v = np.zeros(n)
                    v[dofs] = np.sin(k * np.pi * y) if c in (1, 2) else np.cos(k * np.pi * y)
                    v[self._dirichlet] = 0.0
                    if self.settings.mass_constraint:
                        v[-1] = 0.0
                    cols.append(v / np.linalg.norm(v))
            V = np.column_stack(cols)
            self._probe_basis = V
        Ap, Bp = V.T @ (Ab @ V), V.T @ (Bb @ V)
        try:
            w = scipy.linalg.eigvals(Ap, Bp, check_finite=False)
        except (ValueError, np.linalg.LinAlgError):  # pragma: no cover - degenerate projection
            return -np.inf
        w = w[np.isfinite(w) & (np.abs(w) < 1e12)]
        return float(w.real.max()) if w.size else -np.inf

    def _petsc_pencil(self, Ab: sp.csr_matrix, Bb: sp.csr_matrix) -> tuple[Any, Any]:
        """The bordered pencil as PETSc matrices, created once per sparsity and
        refilled in place afterwards (so SLEPc's factorisation keeps its
        symbolic analysis between base states)."""
        pm = getattr(self, "_pmats", None)
        if pm is not None and pm[2] == (Ab.nnz, Bb.nnz, Ab.shape):
            A, B = pm[0], pm[1]
            for P, M in ((A, Ab), (B, Bb)):
                P.zeroEntries()
                P.setValuesCSR(
                    M.indptr.astype(PETSc.IntType), M.indices.astype(PETSc.IntType), M.data.astype(PETSc.ScalarType)
                )
                P.assemble()
            return A, B
        self.release()
        A, B = aij_from_scipy(Ab), aij_from_scipy(Bb)
        self._pmats = (A, B, (Ab.nnz, Bb.nnz, Ab.shape))
        return A, B

    def _eps_object(self) -> Any:
        """The solver's SLEPc EPS (Krylov–Schur, shift-and-invert, MUMPS LU), made
        once with options prefix ``prefix`` and reused for every solve."""
        eps = getattr(self, "_eps", None)
        if eps is not None:
            return eps
        eps = shift_invert_eps(self.prefix, SLEPc.EPS.Which.TARGET_REAL, self.settings.tol, self.settings.max_it)
        self._eps = eps
        return eps

    def release(self) -> None:
        """Destroy the PETSc/SLEPc objects kept between solves (made anew on demand)."""
        for name in ("_eps", "_v0"):
            obj = getattr(self, name, None)
            if obj is not None:
                obj.destroy()
            setattr(self, name, None)
        pm = getattr(self, "_pmats", None)
        if pm is not None:
            pm[0].destroy()
            pm[1].destroy()
        self._pmats = None

    def __del__(self) -> None:  # pragma: no cover - interpreter shutdown order varies
        try:
            self.release()
        except Exception:
            pass

    def _eigs(self, A: Any, B: Any, nev: int, target: float) -> tuple[list[tuple[complex, np.ndarray]], int]:
        """Converged finite eigenpairs (ω, x without the multiplier), largest Re ω first."""
        s = self.settings
        eps = self._eps_object()
        eps.setOperators(A, B)  # values changed: SLEPc sets up (refactors) again
        nreq = nev + s.extra
        eps.setDimensions(nreq, max(3 * nreq, nreq + 32))
        eps.setFromOptions()  # command-line options win over these settings, as always,
        eps.setTarget(target)  # except the shift: a user's -eps_target is the first one (solve)
        # The same start vector for every solve: a reused EPS would otherwise draw
        # it from a random stream that depends on the solves before, and a point's
        # result on which other points its MPI rank did (1e-10 in a growth rate
        # of a travelling wave, seen when the EPS became reusable).
        v0 = getattr(self, "_v0", None)
        if v0 is None or v0.getSize() != A.getSize()[0]:
            v0 = A.createVecRight()
            v0.setArray(np.random.default_rng(20081208).standard_normal(A.getSize()[0]))
            self._v0 = v0
        eps.setInitialSpace([v0])
        try:
            eps.solve()
        except (PETSc.Error, SystemError) as exc:  # petsc4py re-raises some as SystemError
            self.release()
            raise ConvergenceError(
                f"SLEPc/PETSc failed at shift {target:.6e} (model {self.model.name}): {exc}"
            ) from None
        self.last_eps_type = eps.getType()
        nconv = eps.getConverged()
        reason = eps.getConvergedReason()
        self.last_reason, self.last_requested = int(reason), int(nreq)
        if nconv == 0:
            raise ConvergenceError(f"SLEPc found no eigenpair (reason {reason}) for model {self.model.name}")
        vr, vi = A.createVecs()
        cands = []
        for i in range(nconv):
            w = complex(eps.getEigenpair(i, vr, vi))
            # infinite eigenvalues of the singular B (Dirichlet rows, border):
            # a dense solver chosen by option (-fem_band_eps_type lapack)
            # returns them as huge finite numbers
            if not np.isfinite(w) or abs(w) > 1e12:
                continue
            x = vr.getArray().copy() + 1j * vi.getArray().copy()
            x = x[:-1] if self.settings.mass_constraint else x
            cands.append((w, x * self._col_scale))
        vr.destroy()
        vi.destroy()
        cands.sort(key=lambda c: (-c[0].real, -c[0].imag))
        return cands, nconv

    def _polish_modes(
        self,
        cut: list[Mode],
        vecs: dict[int, np.ndarray],
        Ab: sp.csr_matrix,
        Bb: sp.csr_matrix,
        found: list[complex],
        cond: float,
        warnings: list[str],
    ) -> tuple[list[Mode], list[tuple[float, float]]]:
        """:meth:`polish` every reported mode that needs it (see ``polish_above``;
        a conjugate partner takes the conjugate); re-sort. A quotient that moves ω by more than half the
        distance to the nearest other eigenvalue SLEPc found may have converged
        to that one: the SLEPc value is kept and a "polish rejected" warning
        says so; one that still moves by more than ``cond_tol`` between the
        last two steps gets an "ill-conditioned" warning."""
        out: list[Mode] = []
        stats: list[tuple[float, float]] = []
        done: dict[int, Mode] = {}
        for m in cut:
            w = m.value
            if cond <= self.settings.polish_above * abs(w):  # already accurate
                out.append(m)
                continue
            partner = next(
                (q for q in done.values() if w.imag != 0.0 and abs(q.value.conjugate() - w) <= 1e-6 * abs(w)), None
            )
            if partner is not None:
                new = Mode(partner.value.conjugate(), None, m.kind)
                vecs[id(new)] = vecs[id(m)]
                out.append(new)
                continue
            others = [abs(q - w) for q in found if q != w and q != w.conjugate()]
            gap = min(others, default=np.inf)
            value, x, change, spread = self.polish(w, vecs[id(m)], Ab, Bb)
            if change * abs(w) > 0.5 * gap or not np.isfinite(value):
                warnings.append(
                    f"polish rejected: the Rayleigh quotient moved w = {w:.6e} by "
                    f"{change * abs(w):.1e}, beyond half the distance {gap:.1e} to the "
                    f"nearest other eigenvalue"
                )
                value = w
            elif not np.isfinite(spread):
                warnings.append(
                    f"ill-conditioned: w = {w:.6e} not polished (A − wB exactly singular "
                    f"at three nearby shifts); SLEPc's rounding estimate is {cond / max(abs(w), 1e-300):.1e}"
                )
            elif spread * abs(w) > max(self.settings.cond_tol * abs(w), 10.0 * np.finfo(float).eps * self.rate_scale):
                # relative to |w|, but a movement below rounding of the n = 1 rate
                # is noise: at a neutral point w ~ 1e-17 and "relative" means nothing
                warnings.append(
                    f"ill-conditioned: the polished w = {value:.6e} still moves by "
                    f"{spread:.1e} (relative) in the last inverse iteration"
                )
            elif POLISHED_SHARE * cond > self.settings.cond_tol * max(abs(w), 1e-6 * gap):
                # (relative to |w|; at a neutral point, |w| far below the spacing of
                # the spectrum, relative to a millionth of the distance to the next)
                warnings.append(
                    f"ill-conditioned: polished w = {value:.6e}, but SLEPc's rounding "
                    f"estimate {cond / max(abs(w), 1e-300):.1e} is so large that the polished value may "
                    f"be off by ~{POLISHED_SHARE * cond / max(abs(w), 1e-300):.1e} (relative)"
                )
            stats.append((change, spread))
            new = Mode(value, None, kind_of(value))
            vecs[id(new)] = vecs[id(m)]
            done[id(new)] = new
            out.append(new)
        out.sort(key=lambda q: (-q.value.real, -q.value.imag))
        return out, stats

    def _form_value(self, form: Any, x: np.ndarray, y: np.ndarray) -> complex:
        """form(X = x, Y = y) of a bilinear functional, complex vectors by linearity."""
        out = 0j
        for xp, cx in ((x.real, 1.0), (x.imag, 1j)):
            if not xp.any():
                continue
            for yp, cy in ((y.real, 1.0), (y.imag, 1j)):
                if not yp.any():
                    continue
                self._X.x.array[:] = xp
                self._Y.x.array[:] = yp
                out += cx * cy * fem.assemble_scalar(form)
        return complex(out)

    def polish(
        self, w: complex, x: np.ndarray, Ab: sp.csr_matrix, Bb: sp.csr_matrix
    ) -> tuple[complex, np.ndarray, float, float]:
        """Two-sided Rayleigh quotient of one eigenpair, its forms evaluated pointwise.

        Why: SLEPc's eigenvalue is backward stable for the *assembled* pencil,
        whose entries reach ~ρ(cells·p)² (ρ the n = 1 rate); an eigenvalue far
        below that carries a relative rounding error ~eps·ρ(cells·p)²/|ω|
        (measured 3e-8 for the n = 0 mode of A at ν = 0.01, H = 2, 20 cells of
        degree 6), however exact the discretisation. The quotient
        ω = a(x, y)/b(x, y) with the right and left eigenvectors is stationary
        in both (its error is second order in theirs), and evaluating the two
        functionals at quadrature points — derivatives of the smooth x, y,
        times the coefficients — does not form the large cancelling sums A·x:
        measured 5e-14 at that point.

        The vectors: ``polish_steps`` inverse iterations with A − ωB (bordered,
        scaled; SuperLU, its transpose for the left vector, real arithmetic for
        real ω), from x and from B x. Returns (ω_RQ, x, change = |ω_RQ − ω|/|ω|,
        spread = |ω_RQ − ω_RQ(one step fewer)|/|ω|, an a-posteriori measure of
        how far the quotient still moves).
        """
        import scipy.sparse.linalg as spla

        real = w.imag == 0.0
        dtype = float if real else complex
        n = Ab.shape[0]
        m = x.size  # field dofs (n − 1 with the border)
        xs = np.zeros(n, dtype=dtype)
        x0 = x / self._col_scale
        if real:  # a real eigenvalue has a real eigenvector up to a phase
            k = int(np.argmax(np.abs(x0)))
            x0 = (x0 * np.conj(x0[k]) / abs(x0[k])).real
        xs[:m] = x0
        lu = None
        B_on_A = getattr(self, "_B_on_A", None)
        if B_on_A is not None and B_on_A.size != Ab.nnz:  # pragma: no cover - stale
            B_on_A = None
        # A − ωB can be exactly singular in floating point (a zero pivot); the
        # inverse iteration needs only a shift near ω, so nudge it and retry
        layout = self._band_layout(Ab) if B_on_A is not None else None
        for shift in (w, w * (1.0 + 1e-10), w * (1.0 - 1e-8)):
            s = shift.real if real else shift
            try:
                if layout is not None:
                    # one pattern: K = A − sB from the data arrays, rows and columns in
                    # the order of the dofs along the gap (border last), where K is
                    # banded and SuperLU needs no fill-reducing ordering of its own
                    perm, src, indices, indptr, border = layout
                    data = (Ab.data - s * B_on_A)[src].astype(dtype)
                    # the border (unit-norm ∫ν' row and column) scaled far below K's
                    # entries: partial pivoting then never takes the border row as
                    # pivot, whose dense fill made the LU O(n²) (11 GB at 76 000
                    # dofs; 1041 entries per row at 9305 dofs, 44 with the scaling).
                    # The solution x does not depend on this scale, only the
                    # multiplier, which the iteration discards.
                    data[border] *= BORDER_SCALE
                    Kp = sp.csr_matrix((data, indices, indptr), shape=Ab.shape)
                    # the CSR arrays of Kp are the CSC arrays of Kpᵀ: factorise that
                    # without a conversion; trans="T" then solves with Kp itself
                    lu = spla.splu(Kp.T, permc_spec="NATURAL")
                else:
                    perm = None
                    lu = spla.splu((Ab - s * Bb).astype(dtype).T.tocsc())
                break
            except RuntimeError:
                continue
        if lu is None:  # reported as not polished: the caller warns
            return w, x, 0.0, np.inf

        def solve(b: np.ndarray, trans: str) -> np.ndarray:
            """K z = b (trans "T" on the factor of Kᵀ) or Kᵀ z = b (trans "N")."""
            if perm is None:
                return lu.solve(b, trans=trans)
            z = np.empty_like(b, dtype=np.result_type(b, dtype))
            z[perm] = lu.solve(b[perm], trans=trans)
            return z

        R = self._row_scale
        keep = np.ones(m)
        keep[self._dirichlet] = 0.0
        Bt = Bb.T  # CSC view, no copy
        ys = Bt @ xs
        values = []
        for _ in range(max(1, self.settings.polish_steps)):
            xs = solve(Bb @ xs, "T")  # K x = B x_old
            xs[m:] = 0.0  # multiplier of a mode with ω ≠ 0
            xs /= np.linalg.norm(xs)
            ys = solve(Bt @ ys, "N")  # Kᵀ y = Bᵀ y_old
            ys /= np.linalg.norm(ys)
            xf = xs[:m] * self._col_scale * keep
            yf = ys[:m] * R * keep
            values.append(self._form_value(self._a_xy, xf, yf) / self._form_value(self._b_xy, xf, yf))
        new = values[-1]
        if real:
            new = complex(new.real, 0.0)
        scale = max(abs(w), 1e-300)
        change = abs(new - w) / scale
        spread = abs(values[-1] - values[-2]) / scale if len(values) > 1 else np.inf
        return new, xs[:m] * self._col_scale, change, spread

    def _band_layout(self, Ab: sp.csr_matrix) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The bordered pattern with rows and columns in the order of the dofs
        along the gap (the border last): (perm, src, indices, indptr, border) such that
        the permuted matrix is csr((data[src], indices, indptr)) and border indexes its border entries. Built once per
        sparsity; in this order A − ωB is banded (cells couple only neighbours),
        so its LU fills only the band and the border row and column."""
        lay = getattr(self, "_band", None)
        if lay is not None and lay[0] == (Ab.nnz, Ab.shape):
            return lay[1]
        y = np.empty(Ab.shape[0] - 1)
        for (_, dofs), xc in zip(self._sub, self._coords):
            y[dofs] = xc
        perm = np.append(np.argsort(y, kind="stable"), Ab.shape[0] - 1)
        tag = sp.csr_matrix((np.arange(1, Ab.nnz + 1, dtype=float), Ab.indices, Ab.indptr), shape=Ab.shape)
        tp = tag[perm][:, perm].tocsr()
        tp.sort_indices()
        last = Ab.shape[0] - 1
        rows = np.repeat(np.arange(Ab.shape[0]), np.diff(tp.indptr))
        border = np.nonzero((rows == last) | (tp.indices == last))[0]
        out = (perm, tp.data.astype(np.int64) - 1, tp.indices.copy(), tp.indptr.copy(), border)
        self._band = ((Ab.nnz, Ab.shape), out)
        return out

    def spectrum(self, state: UniformState, nev: int = 6, **kw: Any) -> Spectrum:
        """Leading eigenvalues of the uniform state ``state`` (forms are reused)."""
        self.set_uniform(state)
        return self.solve(nev, **kw)

    # ----------------------------------------------------------- eigenvectors
    def _split(self, x: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per field: (sorted dof coordinates, dof values) of a mixed-space vector."""
        return [(xc[order], x[dofs][order]) for (_, dofs), xc, order in zip(self._sub, self._coords, self._by_y)]

    def _fields(self, x: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Eigenfunction fields, normalised so that max |ν'| = 1 with real ν' there."""
        parts = self._split(x)
        ref = parts[0][1] if np.abs(parts[0][1]).max() > 0 else parts[3][1]
        k = int(np.argmax(np.abs(ref)))
        scale = ref[k]
        out = {}
        for name, (y, f) in zip(FIELDS, parts):
            g = f / scale
            out[name] = (y, g.real if np.allclose(g.imag, 0.0, atol=1e-14) else g)
        return out

    def _label(self, x: np.ndarray) -> int | None:
        """Dominant mode number of an eigenvector. Fields are compared in the
        H-free scaled unknowns (see :meth:`matrices`); a field below 1e-8 of the
        largest is rounding noise and left out (e.g. ν', u', v' of the n = 0
        temperature mode)."""
        xs = x / self._col_scale
        parts = self._split(x)
        sizes = [np.linalg.norm(xs[dofs]) for _, dofs in self._sub]
        big = max(sizes)
        # every field on the finest node set (that of u, v, T); ν by linear
        # interpolation: labels only need the dominant Fourier content
        y = parts[1][0]
        nmax = max(4, self.cells * self.degree // 2)
        if (nmax + 1) * y.size > LABEL_BASIS_ENTRIES:  # large mesh: no dense basis
            wf = {name: f for name, (yf, f), size in zip(FIELDS, parts, sizes) if size > 1e-8 * big}
            wf = {
                name: (f if yf.size == y.size else np.interp(y, yf, f.real) + 1j * np.interp(y, yf, np.imag(f)))
                for name, (yf, f), size in zip(FIELDS, parts, sizes)
                if name in wf
            }
            return dominant_mode_number_fft(y, wf, nmax)
        cache = getattr(self, "_label_basis", None)
        if cache is None:  # node set, trapezoid weights and Fourier basis: once per solver
            dy = np.diff(y)
            wts = np.zeros_like(y)
            wts[:-1] += dy / 2
            wts[1:] += dy / 2
            cache = self._label_basis = (wts, nmax, mode_basis(y, nmax))
        wts, nmax, basis = cache
        wfields = {
            name: (f if yf.size == y.size else np.interp(y, yf, f.real) + 1j * np.interp(y, yf, np.imag(f)))
            for name, (yf, f), size in zip(FIELDS, parts, sizes)
            if size > 1e-8 * big
        }
        return dominant_mode_number(y, wts, wfields, nmax, basis)

    def _artefacts(self, X: np.ndarray) -> np.ndarray:
        """Per eigenvector (columns of X): True when it is not resolved at this
        mesh and degree, i.e. some field's part beyond one degree lower (the
        cell-local interpolation residual) exceeds ``artefact_tol`` of that
        field. Fields are weighed in the H-free scaled unknowns; one below 1e-8
        of the largest is rounding noise (e.g. ν', u', v' of the n = 0
        temperature mode) and is not judged."""
        tol = self.settings.artefact_tol
        X = np.atleast_2d(X.T).T
        Xs = X / self._col_scale[:, None]
        sizes = np.array([np.linalg.norm(Xs[dofs], axis=0) for _, dofs in self._sub])  # (4, m)
        big = sizes.max(axis=0)
        bad = np.zeros(X.shape[1], dtype=bool)
        for c, op in enumerate(self._tail):
            if op is None:
                continue
            R, cell_dofs = op
            judged = sizes[c] > 1e-8 * big
            for part in (X.real, X.imag):
                F = part[cell_dofs]  # (cells, d + 1, m)
                res = np.einsum("ab,cbm->cam", R, F)
                rn = np.sqrt((res**2).sum(axis=(0, 1)))
                fn = np.sqrt((F**2).sum(axis=(0, 1)))
                own = fn > 1e-8 * np.sqrt((np.abs(X[self._sub[c][1]]) ** 2).sum(axis=0))
                bad |= judged & own & (rn > tol * fn)
        return bad


def shift_invert_eps(prefix: str, which: Any, tol: float, max_it: int) -> Any:
    """A SLEPc EPS for a generalised non-Hermitian pencil: Krylov–Schur, shift-and-
    invert with MUMPS LU, options prefix ``prefix`` (command-line options applied
    last). The one recipe of route 3 (real shifts here, complex ones in
    :mod:`fem_band.spectra.fem.complex_shift`)."""
    eps = SLEPc.EPS().create(PETSc.COMM_SELF)
    eps.setOptionsPrefix(prefix)
    eps.setProblemType(SLEPc.EPS.ProblemType.GNHEP)
    eps.setType(SLEPc.EPS.Type.KRYLOVSCHUR)
    eps.setWhichEigenpairs(which)
    eps.setTolerances(tol, max_it)
    st = eps.getST()
    st.setType(SLEPc.ST.Type.SINVERT)
    ksp = st.getKSP()
    ksp.setType(PETSc.KSP.Type.PREONLY)
    pc = ksp.getPC()
    pc.setType(PETSc.PC.Type.LU)
    pc.setFactorSolverType("mumps")
    eps.setFromOptions()
    return eps


def default_cells(H: float, e: float = 0.9, degree: int = DEFAULT_DEGREE) -> int:
    """Default mesh for gap H and restitution e at ``degree``.

    The leading modes of uniform shear sit at a fixed k/H, so their mode
    number n* grows ∝ H, and more slowly as e → 1: over the stress grid
    (models A, A0, Ad, B, C, D, ν up to the limit, e = 0.5 … 0.99999,
    H ≤ 1e3), n* ≤ 0.21·s with s = H (1 − e²)^{1/4}. Measured (models A, Ad,
    B, C, D at ν = 0.01 … 0.709, e = 0.5, 0.9, 0.99, H = 1 … 300), the fewest
    cells giving all 6 leading eigenvalues to ≤ 1e-10 relative: degree 6 up to
    0.516·s (C at ν = 0.709, e = 0.9, H = 50) and 10 at small H; degree 8 up
    to 0.303·s (same point) and 7 at small H (C, H = 10). Hence degree 8:
    max(8, ⌈0.35·s⌉) cells (15 % margin), also for degrees above 8; degree
    6 and 7 (7 measured no better than 6 at that point): max(20, ⌈s/2⌉), the
    earlier default; below 6 (not measured) that rule with the cells scaled
    by 6/degree, the same number of nodes, which is optimistic there.
    At small gaps degree 8 needs 65 nodes per field where degree 6 needed
    121, which is most of the benchmark's speed-up; at large gaps both need
    about 3 nodes per unit of s.
    """
    scale = float(H) * max(1.0 - float(e) ** 2, 0.0) ** 0.25
    p = int(degree)
    if p >= 8:
        return int(max(8, np.ceil(0.35 * scale)))
    cells = max(20, np.ceil(scale / 2.0))
    return int(cells if p >= 6 else np.ceil(cells * 6 / p))


def spectrum(
    state: UniformState, nev: int = 6, *, degree: int = DEFAULT_DEGREE, cells: int | None = None, vectors: bool = False
) -> Spectrum:
    """One-shot FEM spectrum of a uniform state (``cells`` None: :func:`default_cells`).
    Solvers are cached per (model, degree, cells); for sweeps keep a
    :class:`StabilitySolver` and call its ``spectrum``."""
    cells = default_cells(state.H, state.e, degree) if cells is None else cells
    return solver_for(state.model, degree=degree, cells=cells).spectrum(state, nev, vectors=vectors)


_SOLVERS: dict[tuple[Any, int, int, EigenSettings | None], StabilitySolver] = {}


def solver_for(
    model: Model | str,
    *,
    degree: int = DEFAULT_DEGREE,
    cells: int = DEFAULT_CELLS,
    settings: EigenSettings | None = None,
) -> StabilitySolver:
    """A cached solver per (model, degree, cells, settings): forms compile once per
    process (the one cache of the package: the scenes and the CLI use it too)."""
    m = get_model(model)
    key = (m, int(degree), int(cells), settings)
    try:
        return _SOLVERS[key]
    except (KeyError, TypeError):
        pass
    s = StabilitySolver(m, degree=degree, cells=cells, settings=settings)
    try:
        _SOLVERS[key] = s
    except TypeError:  # an unhashable user model: not cached
        pass
    return s


__all__ = [
    "DEFAULT_CELLS",
    "DEFAULT_DEGREE",
    "EigenSettings",
    "default_cells",
    "StabilitySolver",
    "interval_mesh",
    "solver_for",
    "spectrum",
]

"""The bordered, scaled pencil (A, B) of a base state, as an immutable value.

Assembly (:class:`PencilAssembler`) turns the stability forms into the pencil
the eigen-solver works on:

* **Dirichlet rows** (u' = v' = 0 at the walls): rows and columns zeroed, A gets
  1 and B gets 0 on the diagonal, so these dofs carry infinite eigenvalues,
  which shift-and-invert maps to 0, never a spurious finite one.
* **Scaling** (docs/physics.md §2): the diagonal similarity by the natural
  scales — velocity perturbations ∝ 1/H at fixed k/H, temperature perturbations
  ∝ the base temperature T0 (which carries the 1/(1 − e²) of nearly elastic
  grains): unknowns u', v' = U/H, T' = T0 Θ, momentum rows × H, energy rows
  × 1/T0. The scaled pencil depends on ν, e and k/H only, so LU pivoting stays
  sound at large gaps and e → 1; eigenvalues are unchanged, eigenvectors are
  unscaled back by :attr:`Pencil.col_scale`.
* **The mass-constraint border** removes the neutral mass mode (ν' = const,
  ω = 0): [[A, r], [rᵀ, 0]] x = ω [[B, 0], [0, 0]] x, r_i = ∫ q_i dy on the ν'
  dofs. Every other mode satisfies ∫ν' = 0 already (testing the mass equation
  with q = 1 gives ω∫ν' = 0), and rᵀ(A − ωB)⁻¹r ≠ 0 for finite ω, so the border
  adds no finite eigenvalue and removes exactly the mass mode.

The sparsity is fixed by the forms: it is worked out once (:class:`Pattern`)
and only the values are refreshed for each base state.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
import scipy.sparse as sp

from fem_band.core.compat import dolfinx
from fem_band.spectra.fem.base import scales
from fem_band.spectra.fem.spaces import Layout

fem = dolfinx.fem


@dataclass(frozen=True, eq=False)
class Pattern:
    """Sparsity of the bordered pencil: where each entry of A, B and the border
    lands in the bordered CSR arrays (built once per sparsity)."""

    layout: Layout
    n: int
    nnzA: int
    nnzB: int
    keep: np.ndarray
    rowsA: np.ndarray
    rowsB: np.ndarray
    diag: np.ndarray
    nu_dofs: np.ndarray
    src: np.ndarray
    indptr: np.ndarray
    indices: np.ndarray
    B_indptr: np.ndarray
    B_indices: np.ndarray
    A_indices: np.ndarray
    #: A and B come from forms on one space: dolfinx gives them one sparsity, so
    #: B's entries sit at A's positions of the bordered pattern and A − ωB (the
    #: polish) is a difference of two data arrays
    same: bool

    @classmethod
    def of(cls, layout: Layout, A: sp.csr_matrix, B: sp.csr_matrix) -> Pattern:
        n = A.shape[0]
        keep = np.ones(n)
        keep[layout.dirichlet] = 0.0
        rowsA = np.repeat(np.arange(n), np.diff(A.indptr))
        rowsB = np.repeat(np.arange(n), np.diff(B.indptr))
        diag = np.nonzero((rowsA == A.indices) & (keep[rowsA] == 0.0))[0]
        if diag.size != layout.dirichlet.size:  # pragma: no cover - structural
            raise RuntimeError("Dirichlet dofs without a diagonal entry in the pattern")
        nu_dofs = np.sort(layout.dofs[0])
        nA, nr = A.nnz, nu_dofs.size
        tagA = sp.csr_matrix((np.arange(1, nA + 1, dtype=float), A.indices, A.indptr), shape=A.shape)
        col = sp.csr_matrix((np.arange(nA + 1, nA + nr + 1, dtype=float), (nu_dofs, np.zeros(nr, int))), shape=(n, 1))
        row = sp.csr_matrix(
            (np.arange(nA + nr + 1, nA + 2 * nr + 1, dtype=float), (np.zeros(nr, int), nu_dofs)), shape=(1, n)
        )
        tmpl = sp.bmat([[tagA, col], [row, None]], format="csr")
        tmpl.sort_indices()
        return cls(
            layout=layout,
            n=n,
            nnzA=nA,
            nnzB=B.nnz,
            keep=keep,
            rowsA=rowsA,
            rowsB=rowsB,
            diag=diag,
            nu_dofs=nu_dofs,
            src=tmpl.data.astype(np.int64) - 1,
            indptr=tmpl.indptr,
            indices=tmpl.indices,
            B_indptr=np.append(B.indptr, B.indptr[-1]),
            B_indices=B.indices.copy(),
            A_indices=A.indices.copy(),
            same=bool(np.array_equal(A.indptr, B.indptr) and np.array_equal(A.indices, B.indices)),
        )

    def fits(self, A: sp.csr_matrix, B: sp.csr_matrix) -> bool:
        """Whether A and B still have this sparsity."""
        return self.nnzA == A.nnz and self.nnzB == B.nnz and np.array_equal(self.A_indices, A.indices)

    @cached_property
    def band(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The bordered pattern with rows and columns in the order of the dofs along
        the gap (the border last): (perm, src, indices, indptr, border) such that the
        permuted matrix is csr((data[src], indices, indptr)) and ``border`` indexes
        its border entries. In this order A − ωB is banded (cells couple only
        neighbours), so its LU fills only the band and the border row and column."""
        size = self.n + 1
        nnz = self.src.size
        perm = np.append(self.layout.gap_order(), size - 1)
        tag = sp.csr_matrix((np.arange(1, nnz + 1, dtype=float), self.indices, self.indptr), shape=(size, size))
        tp = tag[perm][:, perm].tocsr()
        tp.sort_indices()
        last = size - 1
        rows = np.repeat(np.arange(size), np.diff(tp.indptr))
        border = np.nonzero((rows == last) | (tp.indices == last))[0]
        return perm, tp.data.astype(np.int64) - 1, tp.indices.copy(), tp.indptr.copy(), border


@dataclass(frozen=True, eq=False)
class Pencil:
    """The pencil (A, B) of one base state: scaled, Dirichlet rows set, bordered
    (``bordered``) with the mass constraint. ``row_scale``/``col_scale``: the
    diagonal similarity (eigenvectors of the pencil times ``col_scale`` are those
    of the forms; left ones times ``row_scale``); ``B_on_A``: B's values at A's
    positions of the bordered pattern (None where the sparsities differ or there
    is no border); ``pattern``: the sparsity."""

    A: sp.csr_matrix
    B: sp.csr_matrix
    row_scale: np.ndarray
    col_scale: np.ndarray
    B_on_A: np.ndarray | None
    pattern: Pattern
    bordered: bool

    @property
    def size(self) -> int:
        """Rows of the pencil (field dofs plus the border)."""
        return int(self.A.shape[0])

    @property
    def fields(self) -> int:
        """Field dofs (the pencil without its border)."""
        return self.pattern.n

    def unscale(self, z: np.ndarray) -> np.ndarray:
        """A right eigenvector of the pencil as field dof values (border dropped)."""
        return z[: self.fields] * self.col_scale

    @cached_property
    def fastest_rate(self) -> float:
        """Scale r of the fastest rates: max over rows i with a B part of
        Σ_j |A_ij| / Σ_j |B_ij| (Gershgorin-like, in the scaled unknowns).
        SLEPc's eigenvalue is backward stable for the assembled pencil, so an
        eigenvalue ω far below r carries a relative rounding error ~eps·r/|ω|
        (times its condition number; docs/methods-fem.md)."""
        ones = np.ones(self.A.shape[1])
        a, b = (sp.csr_matrix((np.abs(M.data), M.indices, M.indptr), shape=M.shape) @ ones for M in (self.A, self.B))
        rows = b > 0
        return float(np.max(a[rows] / b[rows])) if rows.any() else float("inf")

    @property
    def rounding(self) -> float:
        """SLEPc's absolute rounding estimate eps·r of an eigenvalue."""
        return float(np.finfo(float).eps * self.fastest_rate)


class PencilAssembler:
    """Assembles the :class:`Pencil` of the forms (a, b) on one space; the
    matrices and the sparsity pattern are made on the first call and refilled
    afterwards. ``mass_constraint=False`` drops the border (diagnostics only:
    the neutral mass mode then appears)."""

    def __init__(self, a: Any, b: Any, r: Any, layout: Layout, mass_constraint: bool = True):
        self._a, self._b, self._r = a, b, r
        self.layout = layout
        self.mass_constraint = bool(mass_constraint)
        self._mats = (fem.create_matrix(a), fem.create_matrix(b))
        self._pattern: Pattern | None = None
        self.count = 0

    def scales(self, H: float, T: float) -> tuple[np.ndarray, np.ndarray]:
        """Row and column scales of the diagonal similarity for gap H and base
        temperature scale T (:func:`fem_band.spectra.fem.base.scales`)."""
        return scales(self.layout, H, T)

    def assemble(self, H: float, T: float) -> Pencil:
        """The pencil of the forms' current coefficients (base state, H, e); ``T``
        the base temperature scale."""
        for M, form in zip(self._mats, (self._a, self._b)):
            M.set_value(0.0)
            fem.assemble_matrix(M, form)
        A, B = (M.to_scipy() for M in self._mats)
        r = fem.assemble_vector(self._r).array
        self.count += 1
        pat = self._pattern
        if pat is None or not pat.fits(A, B):
            pat = self._pattern = Pattern.of(self.layout, A, B)
        keep = pat.keep
        R, S = self.scales(H, T)
        rowsA, rowsB = pat.rowsA, pat.rowsB
        dA = A.data * (keep[rowsA] * keep[A.indices] * R[rowsA] * S[A.indices])
        dA[pat.diag] = 1.0
        dB = B.data * (keep[rowsB] * keep[B.indices] * R[rowsB] * S[B.indices])
        n = pat.n
        if not self.mass_constraint:
            As = sp.csr_matrix((dA, A.indices, A.indptr), shape=(n, n))
            Bs = sp.csr_matrix((dB, B.indices, B.indptr), shape=(n, n))
            return Pencil(As, Bs, R, S, None, pat, False)
        rv = r[pat.nu_dofs]
        rv = rv / np.linalg.norm(rv)
        src = np.concatenate([dA, rv, rv])
        Ab = sp.csr_matrix((src[pat.src], pat.indices, pat.indptr), shape=(n + 1, n + 1))
        Bb = sp.csr_matrix((dB, pat.B_indices, pat.B_indptr), shape=(n + 1, n + 1))
        B_on_A = np.concatenate([dB, np.zeros(2 * rv.size)])[pat.src] if pat.same else None
        return Pencil(Ab, Bb, R, S, B_on_A, pat, True)


__all__ = ["Pattern", "Pencil", "PencilAssembler"]

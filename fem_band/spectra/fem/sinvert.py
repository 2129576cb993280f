"""The one place route 3 sets up and runs SLEPc: shift-and-invert at a real shift
(:class:`RealShiftSolver`, its EPS and matrices kept between base states) and at a
complex shift (:func:`solve_complex_shift`, the real form of
:mod:`fem_band.spectra.fem.complex_shift`).

Recipe: Krylov–Schur, shift-and-invert with MUMPS LU, options prefix (the ST,
KSP and PC inherit it: ``-fem_band_eps_type``, ``-fem_band_st_pc_factor_mat_solver_type``;
the complex shift's ``-fem_band_cx_…``), command-line options applied last, so
that every setting can be tuned from the command line or PETSC_OPTIONS. Options
the code sets itself (:data:`CODE_OPTIONS`) are put in PETSc's database only for
the duration of one solve and removed after it (unless the user set them), so
none is ever left unused (PETSc would print a warning on stdout at exit).
Start vectors are deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from fem_band.core.compat import PETSc, SLEPc, aij_from_scipy, direct_lu, petsc_defaults
from fem_band.core.errors import ConvergenceError
from fem_band.spectra.fem.complex_shift import decode, real_form
from fem_band.spectra.fem.pencil import Pencil

#: seed of every start vector
SEED = 20081208
#: options the code sets (relative to the EPS prefix) unless the user did: MUMPS
#: workspace +100 %, room for delayed pivots
CODE_OPTIONS = {"st_mat_mumps_icntl_14": "100"}
#: eigenvalues beyond this modulus are the infinite ones of the singular B
#: (Dirichlet rows, border), as a dense solver chosen by option returns them
INFINITE = 1e12


@dataclass(frozen=True)
class SlepcSettings:
    """What SLEPc computes: ``extra`` pairs beyond nev at a real shift,
    ``complex_extra`` beyond nev at a complex one (each with its conjugate; few,
    see docs/methods-fem.md), relative tolerance ``tol``, ``max_it`` restarts."""

    extra: int = 8
    complex_extra: int = 2
    tol: float = 1e-13
    max_it: int = 500


@dataclass(frozen=True)
class Eigs:
    """One SLEPc solve: finite eigenpairs (ω, field dof values), largest Re ω
    first; converged pairs, SLEPc's converged reason, pairs requested, EPS type."""

    pairs: list[tuple[complex, np.ndarray]]
    nconv: int
    reason: int
    requested: int
    eps_type: str

    @property
    def stopped_short(self) -> bool:
        """SLEPc stopped (negative reason, e.g. its iteration limit) with fewer
        pairs than requested."""
        return self.reason < 0 and self.nconv < self.requested


def shift_invert_eps(prefix: str, which: Any, tol: float, max_it: int) -> Any:
    """A SLEPc EPS for a generalised non-Hermitian pencil: Krylov–Schur, shift-and-
    invert with the code's direct LU (:func:`~fem_band.core.compat.direct_lu`: MUMPS
    where the build has it) under ``prefix`` + ``st_``, options prefix ``prefix``
    (command-line options applied last, so a user's value wins)."""
    eps = SLEPc.EPS().create(PETSc.COMM_SELF)
    eps.setOptionsPrefix(prefix)
    eps.setProblemType(SLEPc.EPS.ProblemType.GNHEP)
    eps.setType(SLEPc.EPS.Type.KRYLOVSCHUR)
    eps.setWhichEigenpairs(which)
    eps.setTolerances(tol, max_it)
    st = eps.getST()
    st.setType(SLEPc.ST.Type.SINVERT)
    with petsc_defaults(prefix + "st_", direct_lu()):
        eps.setFromOptions()
    return eps


def run(eps: Any, where: str) -> None:
    """eps.solve() with the code's options (:data:`CODE_OPTIONS`, by
    :func:`~fem_band.core.compat.petsc_defaults`); PETSc errors as ConvergenceError
    naming ``where``. Every SLEPc solve of route 3 goes through it."""
    with petsc_defaults(eps.getOptionsPrefix(), CODE_OPTIONS):
        try:
            eps.solve()
        except (PETSc.Error, SystemError) as exc:  # petsc4py re-raises some as SystemError
            raise ConvergenceError(f"SLEPc/PETSc failed at {where}: {_reason(exc)}") from None


def _reason(exc: BaseException) -> str:
    """A readable one-line reason of a PETSc failure."""
    inner = exc.__cause__ or exc.__context__ if isinstance(exc, SystemError) else None
    text = str(inner or exc).strip().splitlines()  # petsc4py wraps some PETSc errors
    return text[-1] if text else type(exc).__name__


def solve_once(
    K: Any, B: Any, nreq: int, target: float, which: Any, *, prefix: str, tol: float, max_it: int, ncv: int, where: str
) -> Eigs:
    """One shift-and-invert solve of the real scipy pencil (K, B) at ``target``
    (SLEPc's ``which``), ``nreq`` pairs in a subspace of ``ncv``; a deterministic
    start vector; every object destroyed after. Pairs with a finite eigenvalue
    below :data:`INFINITE`, as SLEPc orders them, the vector raw (not unscaled)."""
    Kp, Bp = aij_from_scipy(K), aij_from_scipy(B)
    eps = shift_invert_eps(prefix, which, tol, max_it)
    try:
        eps.setOperators(Kp, Bp)
        eps.setDimensions(int(nreq), int(ncv))
        eps.setFromOptions()  # a user's options win over these
        eps.setTarget(target)
        v0 = Kp.createVecRight()
        v0.setArray(np.random.default_rng(SEED).standard_normal(K.shape[0]))
        eps.setInitialSpace([v0])
        run(eps, where)
        v0.destroy()
        nconv = eps.getConverged()
        reason = int(eps.getConvergedReason())
        vr, vi = Kp.createVecs()  # type: ignore[misc]
        pairs: list[tuple[complex, np.ndarray]] = []
        for i in range(nconv):
            w = complex(eps.getEigenpair(i, vr, vi))
            if np.isfinite(w) and abs(w) < INFINITE:
                pairs.append((w, vr.getArray().copy() + 1j * vi.getArray().copy()))
        vr.destroy()
        vi.destroy()
        eps_type = str(eps.getType())
    finally:
        eps.destroy()
        Kp.destroy()
        Bp.destroy()
    return Eigs(pairs, nconv, reason, int(nreq), eps_type)


class RealShiftSolver:
    """Shift-and-invert at a real shift; its EPS, the pencil's PETSc matrices
    (created once per sparsity, refilled in place afterwards, so the
    factorisation keeps its symbolic analysis between base states) and the start
    vector are kept between solves until :meth:`release`."""

    def __init__(self, prefix: str, settings: SlepcSettings):
        self.prefix = prefix
        self.settings = settings
        self._eps: Any = None
        self._mats: tuple[Any, Any] | None = None
        self._key: tuple[int, int, tuple[int, ...]] | None = None
        self._v0: Any = None

    def _matrices(self, pencil: Pencil) -> tuple[Any, Any]:
        Ab, Bb = pencil.A, self._b_of(pencil)
        key = (Ab.nnz, Bb.nnz, tuple(Ab.shape))
        if self._mats is not None and self._key == key:
            for P, M in zip(self._mats, (Ab, Bb)):
                P.zeroEntries()
                P.setValuesCSR(
                    M.indptr.astype(PETSc.IntType), M.indices.astype(PETSc.IntType), M.data.astype(PETSc.ScalarType)
                )
                P.assemble()
            return self._mats
        self.release()
        self._mats, self._key = (aij_from_scipy(Ab), aij_from_scipy(Bb)), key
        return self._mats

    @staticmethod
    def _b_of(pencil: Pencil) -> Any:
        """B as SLEPc gets it: on A's sparsity (explicit zeros on the border) where
        the pencil has B's values there (:attr:`~.pencil.Pencil.B_on_A`), so that
        A − σB is an axpy of two value arrays of one pattern; B itself otherwise."""
        if pencil.B_on_A is None:
            return pencil.B
        A = pencil.A
        return sp.csr_matrix((pencil.B_on_A, A.indices, A.indptr), shape=A.shape)

    def solve(self, pencil: Pencil, nev: int, target: float, what: str) -> Eigs:
        """The ``nev`` + extra eigenpairs whose real part is nearest ``target``
        (SLEPc's TARGET_REAL); ``what`` names the problem in error messages."""
        A, B = self._matrices(pencil)
        if self._eps is None:
            self._eps = shift_invert_eps(
                self.prefix, SLEPc.EPS.Which.TARGET_REAL, self.settings.tol, self.settings.max_it
            )
        eps = self._eps
        # one sparsity for A and B: the ST forms A − σB in place (no merged
        # pattern per solve) and the LU keeps its symbolic analysis
        same = pencil.B_on_A is not None
        eps.getST().setMatStructure(
            PETSc.Mat.Structure.SAME_NONZERO_PATTERN if same else PETSc.Mat.Structure.UNKNOWN_NONZERO_PATTERN
        )
        eps.setOperators(A, B)  # values changed: SLEPc sets up (refactors) again
        nreq = nev + self.settings.extra
        eps.setDimensions(nreq, max(3 * nreq, nreq + 32))
        eps.setFromOptions()  # command-line options win over these settings, as always,
        eps.setTarget(target)  # except the shift (a user's -eps_target is the first one)
        # The same start vector for every solve: a reused EPS would otherwise draw
        # it from a random stream that depends on the solves before.
        if self._v0 is None or self._v0.getSize() != A.getSize()[0]:
            self._v0 = A.createVecRight()
            self._v0.setArray(np.random.default_rng(SEED).standard_normal(A.getSize()[0]))
        eps.setInitialSpace([self._v0])
        try:
            run(eps, f"shift {target:.6e} ({what})")
        except ConvergenceError:
            self.release()
            raise
        nconv = eps.getConverged()
        reason = int(eps.getConvergedReason())
        if nconv == 0:
            raise ConvergenceError(f"SLEPc found no eigenpair (reason {reason}) for {what}")
        vr, vi = A.createVecs()
        pairs = []
        for i in range(nconv):
            w = complex(eps.getEigenpair(i, vr, vi))
            if not np.isfinite(w) or abs(w) > INFINITE:
                continue
            pairs.append((w, pencil.unscale(vr.getArray().copy() + 1j * vi.getArray().copy())))
        vr.destroy()
        vi.destroy()
        pairs.sort(key=lambda c: (-c[0].real, -c[0].imag))
        return Eigs(pairs, nconv, reason, nreq, str(eps.getType()))

    def release(self) -> None:
        """Destroy the PETSc/SLEPc objects kept between solves (made anew on demand)."""
        for obj in (self._eps, self._v0, *(self._mats or ())):
            if obj is not None:
                obj.destroy()
        self._eps = self._v0 = None
        self._mats = self._key = None


def solve_complex_shift(
    pencil: Pencil, sigma: complex, nreq: int, settings: SlepcSettings, prefix: str, what: str
) -> Eigs:
    """Eigenpairs of the pencil nearest the complex shift σ (and their conjugates),
    by shift-and-invert at 0 of the real form (options prefix ``<prefix>cx_``),
    deduplicated, largest Re first; its objects are destroyed after the solve."""
    Ab, Bb = pencil.A, pencil.B
    n = Ab.shape[0]
    K, B2 = real_form(Ab, Bb, sigma)
    Kp, Bp = aij_from_scipy(K), aij_from_scipy(B2)
    eps = shift_invert_eps(prefix + "cx_", SLEPc.EPS.Which.TARGET_MAGNITUDE, settings.tol, settings.max_it)
    try:
        eps.setOperators(Kp, Bp)
        eps.setTarget(0.0)
        m = 2 * int(nreq)  # nreq modes near σ, each with its conjugate near σ̄
        eps.setDimensions(m, max(3 * m, m + 32))
        eps.setFromOptions()  # a user's -fem_band_cx_ options win over these
        v = Kp.createVecRight()
        v.setArray(np.random.default_rng(SEED).standard_normal(2 * n))
        eps.setInitialSpace([v])
        run(eps, f"complex shift {sigma:.6e} ({what})")
        v.destroy()
        nconv = eps.getConverged()
        reason = int(eps.getConvergedReason())
        vr, vi = Kp.createVecRight(), Kp.createVecRight()
        out: list[tuple[complex, np.ndarray]] = []
        for i in range(nconv):
            lam = complex(eps.getEigenpair(i, vr, vi))
            if not np.isfinite(lam) or abs(lam) > INFINITE:
                continue
            for omega, z in decode(lam, vr.getArray().copy() + 1j * vi.getArray().copy(), sigma):
                if not any(abs(omega - q) <= 1e-10 * max(abs(omega), 1e-300) for q, _ in out):
                    out.append((omega, z))
        vr.destroy()
        vi.destroy()
    finally:
        eps.destroy()
        Kp.destroy()
        Bp.destroy()
    if nconv == 0:
        raise ConvergenceError(f"SLEPc found no eigenpair at the complex shift {sigma:.6e} for {what}")
    out.sort(key=lambda c: (-c[0].real, -c[0].imag))
    pairs = [(w, pencil.unscale(z)) for w, z in out]
    return Eigs(pairs, nconv, reason, m, "krylovschur(complex shift, real form)")


__all__ = [
    "CODE_OPTIONS",
    "Eigs",
    "RealShiftSolver",
    "SlepcSettings",
    "run",
    "shift_invert_eps",
    "solve_complex_shift",
    "solve_once",
]

"""Route 3 at k_x ≠ 0: stability of x-invariant base states to X̂(y) e^{i k x + ω t}.

The forms are :func:`fem_band.physics.forms.stability_forms_kx`: the 2D residual
differentiated by ``ufl.derivative`` in the fields and in its x-derivative
slots, L(k) = A0 + i k A1 − k² A2 and B, four real matrices assembled once per
base state (k only recombines them, so a k scan costs one assembly).

Complex pencil on the real PETSc stack. With K = A0 − k²A2 and M = k A1,
(K + iM) x = ω B x is solved in its real form of twice the size,

    R = [[K, −M], [M, K]],   B₂ = diag(B, B),

whose spectrum is σ(L) ∪ conj σ(L): an eigenvector of R for μ splits as
[x; −ix] + [y; iy] with L x = μ B x and L ȳ = μ̄ B ȳ, so x = (a + ib)/2 and
y = (a − ib)/2 from its halves (a, b) tell which of μ, μ̄ belongs to σ(L) (both,
when both are eigenvalues, as for uniform shear, whose spectrum at each k is
closed under conjugation by the y → −y, x → −x symmetry). Every candidate is
kept only if its residual ‖(L − ωB)x‖ is at rounding level, so the frequency
sign is that of an actual eigenvector of L(k), never guessed; ω(−k) = conj ω(k)
holds for the real problem and is tested, not assumed.

Shift-and-invert at a real shift σ right of the spectrum (largest real parts
nearest; SLEPc ``target_real``), moved right when an eigenvalue is found right
of σ − margin·|σ|. Dirichlet rows (u' = v' = 0) as in :mod:`.eigen`: rows and
columns zeroed, K gets 1 and M, B get 0 on the diagonal (infinite eigenvalues,
mapped to 0 by the shift-and-invert). The same diagonal similarity by the
natural scales (u', v' ∝ 1/H, T' ∝ T̄). At k ≠ 0 there is no neutral mass mode
(∫ν' is not conserved mode by mode), so there is no border; at k = 0 the pencil
(A0, B) is bordered with ∫ν' dy = 0 exactly as the y-only solver's.

The density equation has no diffusion: at k ≠ 0 the accumulation point ω∞ of
the y-only problem becomes a segment of continuous spectrum (Re ω = ω∞, the
base flow advecting density); the list is cut there (``accumulation``).

SLEPc options prefix ``fem_band_kx_`` (``-fem_band_kx_eps_type`` …).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from fem_band.core.compat import SLEPc, aij_from_scipy, collapse, dolfinx
from fem_band.core.errors import ConvergenceError, InputError, check_range
from fem_band.physics.forms import stability_forms_kx
from fem_band.physics.models import Model, get_model
from fem_band.physics.uniform import UniformState, accumulation_rate

# the y-only engine's parts this solver shares: spaces, resolution policy, the one SLEPc set-up
from fem_band.spectra.fem.polish import bilinear_value
from fem_band.spectra.fem.resolution import DEFAULT_DEGREE, default_cells
from fem_band.spectra.fem.sinvert import _run as run_eps
from fem_band.spectra.fem.sinvert import shift_invert_eps
from fem_band.spectra.fem.spaces import interval_mesh, mixed_space_element
from fem_band.spectra.result import Mode, Spectrum, cut_at_accumulation, kind_of, sort_modes

fem = dolfinx.fem
FIELDS = ("nu", "u", "v", "T")


def check_kx(kx: Any) -> float:
    """k_x (units of the inverse gap) as a finite float of any sign, else InputError."""
    return check_range("kx", kx, -np.inf, np.inf, where="(finite, in units of 1/gap)")


@dataclass(frozen=True)
class KxSettings:
    """Where SLEPc looks and what it keeps.

    ``target``: first real shift (units of the base shear rate); moved right of
    any eigenvalue found right of ``target − margin·|target|`` (at most
    ``max_retargets`` times). ``extra``: eigenvalues of L computed beyond nev
    (the real form computes twice as many). ``tol``/``max_it``: SLEPc's.
    ``residual_tol``: a candidate (ω, x) of L is kept when
    ‖(L − ωB)x‖ ≤ residual_tol·(‖L‖ + |ω|‖B‖)‖x‖ (1-norms, scaled matrices).
    ``polish_steps``/``polish_jump``: see :meth:`KxSolver._polish` (0 steps: none).
    ``locate_tol``: tolerance of a first SLEPc pass at ``target`` that locates the
    leader w0; the solve proper then starts at w0 + max(margin·|w0|, ``locate_gap``)
    (0: no first pass).
    """

    target: float = 0.1
    margin: float = 0.05
    max_retargets: int = 8
    extra: int = 6
    tol: float = 1e-13
    max_it: int = 1000
    residual_tol: float = 1e-9
    polish_steps: int = 2
    polish_jump: float = 1e-6
    locate_tol: float = 1e-5
    locate_gap: float = 1e-3


class KxSolver:
    """FEM spectra at any k_x of base states of one model on one mesh and degree."""

    def __init__(
        self,
        model: Model | str,
        *,
        cells: int = 8,
        degree: int = DEFAULT_DEGREE,
        mesh: Any = None,
        settings: KxSettings | None = None,
        prefix: str = "fem_band_kx_",
    ):
        self.model = get_model(model)
        if not 2 <= int(degree) <= 10:
            raise InputError(f"degree = {degree} is outside the allowed range [2, 10]")
        self.degree = int(degree)
        self.mesh = mesh if mesh is not None else interval_mesh(cells)
        self.cells = self.mesh.topology.index_map(1).size_local
        self.settings = settings or KxSettings()
        self.prefix = prefix
        self.V = fem.functionspace(self.mesh, mixed_space_element(self.mesh, self.degree))
        self.U0 = fem.Function(self.V, name="base")
        self.H = fem.Constant(self.mesh, np.float64(1.0))
        self.e = fem.Constant(self.mesh, np.float64(0.9))
        forms = stability_forms_kx(self.model, self.U0, self.H, self.e, 3 * self.degree + 2)
        self._forms = [fem.form(f) for f in forms]
        import ufl

        # the same forms as functionals f(X, Y) of two Functions, for the quotient of _polish
        self._X, self._Y = fem.Function(self.V), fem.Function(self.V)
        self._functionals = [fem.form(ufl.action(ufl.action(f, self._X), self._Y)) for f in forms]

        self._r = fem.form(ufl.TestFunction(self.V)[0] * ufl.dx)
        self._sub = [collapse(self.V.sub(c)) for c in range(4)]
        self._coords = [Vi.tabulate_dof_coordinates()[:, 0] for Vi, _ in self._sub]
        self._dirichlet = np.concatenate([self._sub[c][1][np.isclose(np.abs(self._coords[c]), 0.5)] for c in (1, 2)])
        self._mats: tuple[sp.csr_matrix, ...] | None = None
        self.accumulation: float | None = None
        self.last_info: dict[str, Any] = {}

    # ------------------------------------------------------------ base states
    def set_uniform(self, state: UniformState) -> None:
        """Base state = uniform shear (ν̄, u = y, v = 0, T0) of ``state``."""
        if state.model != self.model:
            raise InputError(f"model = {state.model.name} differs from the solver's {self.model.name}")
        vals = (
            np.full(self._coords[0].size, state.nu),
            self._coords[1].copy(),
            np.zeros(self._coords[2].size),
            np.full(self._coords[3].size, state.T0),
        )
        for (_, dofs), v in zip(self._sub, vals):
            self.U0.x.array[dofs] = v
        self._set_parameters(state.H, state.e)

    def set_base(self, U: Any, H: float, e: float) -> None:
        """Base state = any steady x-invariant Function with this solver's element
        on this solver's mesh (e.g. a banded state, ν0(y), u0(y), T0(y))."""
        if U.x.array.size != self.U0.x.array.size:
            raise InputError("base state: its space differs from the k_x solver's (mesh or degree)")
        self.U0.x.array[:] = U.x.array
        nu, T = self.U0.x.array[self._sub[0][1]], self.U0.x.array[self._sub[3][1]]
        if np.any(T <= 0) or np.any(nu <= 0):
            raise InputError("base state: T and nu must be positive everywhere")
        self._set_parameters(H, e)

    def _set_parameters(self, H: float, e: float) -> None:
        self.H.value, self.e.value = float(H), float(e)  # type: ignore[assignment]
        nu = self.U0.x.array[self._sub[0][1]]
        # the local accumulation rate −ν p_ν/(ζ + μ) bounds the continuous spectrum
        self.accumulation = float(np.max(accumulation_rate(self.model, nu, float(e))))
        self._mats = None

    # --------------------------------------------------------------- matrices
    def matrices(self) -> tuple[sp.csr_matrix, sp.csr_matrix, sp.csr_matrix, sp.csr_matrix]:
        """Scaled (A0, A1, A2, B) of the current base state with the Dirichlet rows
        and columns zeroed (none of them carries the diagonal 1 yet)."""
        if self._mats is not None:
            return self._mats  # type: ignore[return-value]
        mats = []
        for form in self._forms:
            M = fem.assemble_matrix(form)
            mats.append(M.to_scipy().tocsr())
        n = mats[0].shape[0]
        H = float(self.H.value)
        T = float(np.mean(self.U0.x.array[self._sub[3][1]]))
        R, S = np.ones(n), np.ones(n)
        for c, (rs, cs) in enumerate(((1.0, 1.0), (H, 1 / H), (H, 1 / H), (1 / T, T))):
            R[self._sub[c][1]], S[self._sub[c][1]] = rs, cs
        keep = np.ones(n)
        keep[self._dirichlet] = 0.0
        R, S = R * keep, S * keep
        out = [(sp.diags(R) @ M @ sp.diags(S)).tocsr() for M in mats]
        self._R, self._S = R, S
        self._col_scale = np.where(keep > 0, S, 1.0)
        self._mats = tuple(out)  # type: ignore[assignment]
        return self._mats  # type: ignore[return-value]

    def pencil(self, kx: float) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        """The complex pair (L(k), B), scaled, Dirichlet dofs infinite (L = 1, B = 0 there)."""
        A0, A1, A2, B = self.matrices()
        n = A0.shape[0]
        d = np.zeros(n)
        d[self._dirichlet] = 1.0
        L = (A0 - kx**2 * A2 + 1j * kx * A1 + sp.diags(d)).tocsr()
        return L, B

    # ------------------------------------------------------------------ solve
    def solve(self, kx: float, nev: int = 6, *, vectors: bool = False, hint: complex | None = None) -> Spectrum:
        """The ``nev`` leading eigenvalues at wavenumber ``kx`` (units of 1/gap, any
        sign), largest real part first. Method "fem-kx"; ``info``: kx, dofs, shifts.
        ``hint``: an estimate of the leader (e.g. at the previous k of a scan): the
        first shift is placed just right of it and the locating pass is skipped."""
        if isinstance(nev, bool) or int(nev) != nev or int(nev) < 1:
            raise InputError(f"nev = {nev} is outside the allowed range nev >= 1 (integer)")
        k, nev = check_kx(kx), int(nev)
        s = self.settings
        L, B = self.pencil(k)
        n = L.shape[0]
        if k == 0.0:
            K, B2 = self._bordered(L.real.tocsr(), B)
        else:
            K = sp.bmat([[L.real, -L.imag], [L.imag, L.real]], format="csr")
            B2 = sp.block_diag([B, B], format="csr")
        target, shifts = s.target, []
        if hint is not None and np.isfinite(hint):
            w0 = float(np.real(hint))
            target = w0 + max(s.margin * abs(w0), s.locate_gap)
        elif s.locate_tol > 0:
            # a loose first pass locates the leader; the shift then sits just right of it,
            # where shift-and-invert separates the leading eigenvalues in few iterations
            # (A, ν = 0.05, H = 50, 25 cells: 9 s at the shift 0.1 against 0.4 s)
            shifts.append(target)
            rough = self._of_L(self._eigs(K, B2, 2 * (nev + 2), target, s.locate_tol), n, L, B, k, check=False)
            if rough and rough[0][0].real < target - s.margin * abs(target):
                w0 = rough[0][0].real
                target = w0 + max(s.margin * abs(w0), s.locate_gap)
        for _ in range(s.max_retargets + 1):
            shifts.append(target)
            pairs = self._eigs(K, B2, (1 if k == 0.0 else 2) * (nev + s.extra), target, s.tol)
            found = self._of_L(pairs, n, L, B, k)
            if found and found[0][0].real > target - s.margin * abs(target):
                target = found[0][0].real + max(1.0, 2 * abs(found[0][0].real)) * s.margin + 0.05
                continue
            break
        else:
            raise ConvergenceError(f"fem-kx: leading eigenvalue still right of the shift after {len(shifts)} shifts")
        found = [self._polish(K, B2, L, B, k, w, x) for w, x in found[: nev + 2]]
        modes = [Mode(w, None, kind_of(w), self._fields(x) if vectors else None) for w, x in found]
        modes, acc = cut_at_accumulation(sort_modes(modes), nev, self.accumulation)
        self.last_info = {"kx": k, "dofs": int(n), "cells": int(self.cells), "degree": self.degree, "shifts": shifts}
        return Spectrum("fem-kx", modes, nev, info=dict(self.last_info), accumulation=acc)

    def spectrum(self, state: UniformState, kx: float, nev: int = 6, **kw: Any) -> Spectrum:
        """Set ``state`` as the base and :meth:`solve` at ``kx``."""
        self.set_uniform(state)
        return self.solve(kx, nev, **kw)

    def _bordered(self, A: sp.csr_matrix, B: sp.csr_matrix) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        """k = 0: the pencil bordered with the mass constraint ∫ν' dy = 0 (as the y-only solver)."""
        r = fem.assemble_vector(self._r).array
        rv = np.zeros(A.shape[0])
        nu = self._sub[0][1]
        rv[nu] = r[nu]
        rv /= np.linalg.norm(rv)
        col = sp.csr_matrix(rv[:, None])
        Ab = sp.bmat([[A, col], [col.T, None]], format="csr")
        Bb = sp.bmat([[B, None], [None, sp.csr_matrix((1, 1))]], format="csr")
        return Ab, Bb

    def _eigs(
        self, K: sp.csr_matrix, B: sp.csr_matrix, nreq: int, target: float, tol: float
    ) -> list[tuple[complex, np.ndarray]]:
        """SLEPc shift-and-invert of the real pencil (K, B) at ``target``: finite pairs."""
        s = self.settings
        Kp, Bp = aij_from_scipy(K), aij_from_scipy(B)
        eps = shift_invert_eps(self.prefix, SLEPc.EPS.Which.TARGET_REAL, tol, s.max_it)
        out: list[tuple[complex, np.ndarray]] = []
        try:
            eps.setOperators(Kp, Bp)
            # a wide subspace: Krylov–Schur restarts far less (A ν = 0.05 H = 50 k = 10:
            # 6.7 s with ncv = 48, 2.2 s with 96)
            eps.setDimensions(nreq, max(4 * nreq, nreq + 64))
            eps.setFromOptions()
            eps.setTarget(target)
            v0 = Kp.createVecRight()
            v0.setArray(np.random.default_rng(20081208).standard_normal(K.shape[0]))
            eps.setInitialSpace([v0])
            run_eps(eps, f"fem-kx shift {target:.6e}")  # the code's MUMPS options only during the solve
            nconv = eps.getConverged()
            if nconv == 0:
                raise ConvergenceError(f"fem-kx: SLEPc found no eigenpair (reason {eps.getConvergedReason()})")
            vr, vi = Kp.createVecs()  # type: ignore[misc]
            for i in range(nconv):
                w = complex(eps.getEigenpair(i, vr, vi))
                if np.isfinite(w) and abs(w) < 1e12:
                    out.append((w, vr.getArray().copy() + 1j * vi.getArray().copy()))
            vr.destroy()
            vi.destroy()
            v0.destroy()
        finally:
            eps.destroy()
            Kp.destroy()
            Bp.destroy()
        return out

    def _of_L(
        self,
        pairs: list[tuple[complex, np.ndarray]],
        n: int,
        L: sp.csr_matrix,
        B: sp.csr_matrix,
        k: float,
        check: bool = True,
    ) -> list[tuple[complex, np.ndarray]]:
        """Eigenpairs of L(k) from those of its real form (module docstring), each
        verified by its residual, deduplicated, largest real part first."""
        nL = sp.linalg.norm(L, 1)
        nB = sp.linalg.norm(B, 1)
        out: list[tuple[complex, np.ndarray]] = []
        for mu, w in pairs:
            if k == 0.0:
                cands = [(mu, w[:n])]
            else:
                a, b = w[:n], w[n:]
                cands = [(mu, (a + 1j * b) / 2), (np.conj(mu), np.conj((a - 1j * b) / 2))]
            for om, x in cands:
                nx = np.linalg.norm(x, 1)
                if nx <= 1e-8 * np.linalg.norm(w, 1):
                    continue
                res = np.linalg.norm(L @ x - om * (B @ x), 1) / ((nL + abs(om) * nB) * nx)
                if check and res > self.settings.residual_tol:
                    continue
                if not check and res > 1e-3:  # the loose first pass: a rough value suffices
                    continue
                # the real form doubles every eigenvalue of L it has twice (real ones
                # always): the copies differ by rounding, relative to the spectrum's scale
                scale = max(abs(om), 1e-6 * max((abs(p[0]) for p in pairs), default=1.0))
                if any(abs(om - q) <= 1e-9 * scale for q, _ in out):
                    continue
                out.append((complex(om), x))
        out.sort(key=lambda c: (-c[0].real, -c[0].imag))
        return out

    def _polish(
        self,
        K: sp.csr_matrix,
        B2: sp.csr_matrix,
        L: sp.csr_matrix,
        B: sp.csr_matrix,
        k: float,
        w: complex,
        x: np.ndarray,
    ) -> tuple[complex, np.ndarray]:
        """Two-sided Rayleigh quotient ω = a_k(x, y)/b(x, y) after ``polish_steps``
        inverse iterations (right x, left y in the transpose sense) at the fixed
        shift w, on L(k) (k ≠ 0) or the bordered pencil (k = 0), the functionals
        evaluated from the forms at quadrature points, not through the matrices.
        Why (as the y-only solver's polish): SLEPc's value is backward stable for
        the assembled pencil, whose entries are far larger than small eigenvalues
        (A ν = 0.5 H = 50 k = 0: 1.6e-12 relative off at 3.4e-4 even with the
        quotient through the matrices); the form quotient is second order in the
        vectors' error and forms no cancelling sums A·x. A quotient that moves w
        by more than ``polish_jump`` relative is rejected (SLEPc's pair kept)."""
        s = self.settings
        if s.polish_steps <= 0:
            return w, x
        if k == 0.0:
            A, Bm = K.astype(complex), B2.astype(complex)
            xr = np.append(x, 0.0).astype(complex)
        else:
            A, Bm = L.astype(complex), B.astype(complex)
            xr = x.astype(complex)
        m = x.size
        # A − wB can be exactly singular in floating point (a zero pivot, e.g. w = 0 at
        # a bifurcation point); the inverse iteration needs only a shift near w
        lu, d = None, 1e-10 * max(abs(w), 1e-6)
        for shift in (w, w + d, w - 10 * d):
            try:
                lu = sp.linalg.splu((A - shift * Bm).tocsc())
                break
            except RuntimeError:
                continue
        if lu is None:
            return w, x
        yl = Bm.T @ xr
        for _ in range(s.polish_steps):
            xr = lu.solve(Bm @ xr)
            xr[m:] = 0.0  # the multiplier of a mode with ω ≠ 0 (k = 0 border)
            xr /= np.linalg.norm(xr)
            yl = lu.solve(Bm.T @ yl, trans="T")
            yl /= np.linalg.norm(yl)
        xf, yf = xr[:m] * self._S, yl[:m] * self._R
        a0, a1, a2, b = (bilinear_value(f, self._X, self._Y, xf, yf) for f in self._functionals)
        den = b
        new = complex((a0 + 1j * k * a1 - k**2 * a2) / den) if den != 0 else w
        if not np.isfinite(new) or abs(new - w) > s.polish_jump * max(abs(w), 1e-300):
            return w, x
        if k == 0.0 and w.imag == 0.0:
            new = complex(new.real, 0.0)
        return new, xr[:m]

    def _fields(self, x: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Physical eigenfunction per field on its dofs sorted by y, max |ν'| = 1 (ν' real there)."""
        X = x * self._col_scale
        out = {}
        for name, (_, dofs), y in zip(FIELDS, self._sub, self._coords):
            o = np.argsort(y)
            out[name] = (y[o], X[dofs][o])
        j = int(np.argmax(np.abs(out["nu"][1])))
        s = 1.0 / out["nu"][1][j]
        return {kk: (y, v * s) for kk, (y, v) in out.items()}


_SOLVERS: dict[tuple[Any, int, int], KxSolver] = {}


def solver_for(model: Model | str, *, degree: int = DEFAULT_DEGREE, cells: int = 8) -> KxSolver:
    """A cached k_x solver per (model, degree, cells) (forms compile once per process)."""
    m = get_model(model)
    key = (m, int(degree), int(cells))
    try:
        return _SOLVERS[key]
    except (KeyError, TypeError):
        pass
    s = KxSolver(m, degree=degree, cells=cells)
    try:
        _SOLVERS[key] = s
    except TypeError:
        pass
    return s


def kx_cells(H: float, e: float, kx: float, degree: int = DEFAULT_DEGREE) -> int:
    """Default mesh at k_x: the y-only default, and at least 2 cells per unit of k_x
    (the modes' y-structure sharpens with k: measured, A ν = 0.5 H = 50 k = 5 needs 16)."""
    return int(max(default_cells(H, e, degree), 12, np.ceil(2.5 * abs(float(kx)))))


def spectrum(
    state: UniformState,
    kx: float,
    nev: int = 6,
    *,
    degree: int = DEFAULT_DEGREE,
    cells: int | None = None,
    vectors: bool = False,
) -> Spectrum:
    """One-shot FEM spectrum of a uniform state at ``kx`` (``cells`` None: :func:`kx_cells`)."""
    k = check_kx(kx)
    cells = kx_cells(state.H, state.e, k, degree) if cells is None else int(cells)
    return solver_for(state.model, degree=degree, cells=cells).spectrum(state, k, nev, vectors=vectors)


__all__ = ["KxSettings", "KxSolver", "check_kx", "kx_cells", "solver_for", "spectrum"]

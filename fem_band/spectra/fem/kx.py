"""Route 3 at k_x ≠ 0: stability of x-invariant base states to X̂(y) e^{i k x + ω t}.

The forms are :func:`fem_band.physics.forms.stability_forms_kx`: the 2D residual
differentiated by ``ufl.derivative`` in the fields and in its x-derivative
slots, L(k) = A0 + i k A1 − k² A2 and B, four real matrices assembled once per
base state (k only recombines them, so a k scan costs one assembly). The space,
the base Function, H and e and the scales are the y-only solver's
(:class:`~.base.BaseSpace`).

Complex pencil on the real PETSc stack. Every solve is shift-and-invert of the
real form of the shifted pencil (L − σB, B), σ = α + iβ, twice the size:

    R_σ = [[Re(L − σB), −Im(L − σB)], [Im(L − σB), Re(L − σB)]],   B₂ = diag(B, B),

at 0, whose eigenvalues are {λ, λ̄ : λ + σ ∈ σ(L)}: an eigenvector [a; b] for λ
gives x = (a + ib)/2 with L x = (σ + λ) B x, or y = conj(a − ib)/2 with
L y = (σ + λ̄) B y. Each candidate is kept only if its residual
‖(L − ωB)x‖ is at rounding level, so the frequency sign is that of an actual
eigenvector of L(k), never guessed; ω(−k) = conj ω(k) holds for the real problem
and is tested, not assumed. β is never 0: at a real σ every real eigenvalue of L
is a double eigenvalue of R_σ (λ = λ̄), and Krylov–Schur's Schur reordering can
fail on it (LAPACK trexc, A ν = 0.05 H = 30 k = 0.1); a small β splits λ from λ̄.

Where the leading eigenvalues are (the locating pass, :meth:`KxSolver.solve`):

1. the Ritz values of L(k) on the low cos/sin modes of every field (the y-only
   probe's basis, :mod:`.scan`; at k ≠ 0 they are not eigenvectors, so the Ritz
   values are only estimates, and only shifts are taken from them);
2. a shift just right of the rightmost of them (TARGET_REAL: the largest real
   parts nearest), moved right while SLEPc finds an eigenvalue right of it;
3. a complex shift at every Ritz value right of the nev-th eigenvalue found that
   no solve so far has covered (a travelling leader far off the real axis:
   Losert ν = 0.0164 H = 86.9 k = 1.32, ω = −8.44e-3 ± 0.648i, is not found from
   the real axis; B ν = 0.8885 H = 1.751 k = 0.85 has its leader 13.4 far right
   of the next, 4.88).

Every reported eigenvector must be resolved (:meth:`~.labels.ModeShapes.artefacts`,
the y-only check); an unresolved one above the last reported is a hole. The
one-shot :func:`spectrum` solves at two resolutions of the k_x policy
(:func:`~.resolution.kx_resolution`) and is complete only where they agree
(refined while they do not, within the size guard).

Dirichlet rows (u' = v' = 0) as in :mod:`.eigen`: rows and columns zeroed, K gets
1 and M, B get 0 on the diagonal (infinite eigenvalues). At k ≠ 0 there is no
neutral mass mode (∫ν' is not conserved mode by mode), so there is no border; at
k = 0 the pencil (A0, B) is bordered with ∫ν' dy = 0 exactly as the y-only
solver's.

The density equation has no diffusion: at k ≠ 0 the accumulation point ω∞ of
the y-only problem becomes a segment of continuous spectrum (Re ω = ω∞, the
base flow advecting density); the list is cut there (``accumulation``).

SLEPc options prefix ``fem_band_kx_`` (``-fem_band_kx_eps_type`` …).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg
import scipy.sparse as sp

from fem_band.core.cache import BOUNDS, Memo
from fem_band.core.compat import MPI, SLEPc, bind_form, dolfinx
from fem_band.core.errors import ConvergenceError, InputError, check_range
from fem_band.physics.forms import stability_forms_kx
from fem_band.physics.models import Model, get_model
from fem_band.physics.uniform import UniformState

# the y-only engine's parts this solver shares: base space, resolution policy, the one SLEPc runner
from fem_band.spectra.fem.base import BaseSpace
from fem_band.spectra.fem.checks import ROUNDING_SLACK
from fem_band.spectra.fem.labels import ModeShapes
from fem_band.spectra.fem.polish import bilinear_value
from fem_band.spectra.fem.resolution import DEFAULT_DEGREE, check_size, kx_cells, kx_resolution
from fem_band.spectra.fem.scan import projection_for, ritz_values
from fem_band.spectra.fem.sinvert import solve_once
from fem_band.spectra.fem.spaces import interval_mesh
from fem_band.spectra.result import Mode, Spectrum, count_holes, cut_at_accumulation, kind_of, sort_modes

fem = dolfinx.fem
FIELDS = ("nu", "u", "v", "T")


def standard_projections(P: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...] | None:
    """The projected (A0, A1, A2) of the probe, P = (VᵀA0V, VᵀA1V, VᵀA2V, VᵀBV), in
    standard form C⁻¹ VᵀAᵢV C⁻ᵀ with C the Cholesky factor of VᵀBV (positive definite:
    B's mass part on a basis that is zero on the Dirichlet dofs); None if it is not.
    Once per base state; per k the Ritz values are then the eigenvalues alone (no
    vectors, no QZ) of T0 + i k T1 − k² T2, several times cheaper than the
    generalised problem's (only shifts are taken from them)."""
    try:
        C = scipy.linalg.cholesky(P[3], lower=True, check_finite=False)
    except np.linalg.LinAlgError:  # pragma: no cover - a base state with a non-positive mass
        return None
    Ci = scipy.linalg.solve_triangular(C, np.eye(C.shape[0]), lower=True, check_finite=False)
    return tuple(Ci @ Pi @ Ci.T for Pi in P[:3])


@dataclass(frozen=True)
class _Template:
    """The k_x forms of one (model, degree) compiled once, with the coefficients
    (U0, X, Y) and constants (H, e) they were made with: the four bilinear forms
    (a0, a1, a2, b), their functionals f(X, Y) (the polish's quotient) and the
    mass row ∫ν' (the k = 0 border)."""

    model: Model
    coefficients: tuple[Any, ...]
    constants: tuple[Any, ...]
    forms: tuple[Any, ...]
    functionals: tuple[Any, ...]
    r: Any


def _template(model: Model, base: BaseSpace, X: Any, Y: Any) -> _Template:
    """Derive (``ufl.derivative``, :func:`stability_forms_kx`) and compile the k_x forms
    about ``base``'s U0. Why: deriving and compiling took ~0.7 s per mesh (UFL
    derivative expansion and signatures; the JIT cache hit only spares the C
    compiler), paid once per column of a (k, H) map whose gaps need different
    cells; binding a compiled form to a new mesh (``create_form``) takes
    milliseconds, and its kernels are the same, so the matrices are too."""
    import ufl

    comm = MPI.COMM_SELF
    forms = stability_forms_kx(model, base.U0, base.H, base.e, base.quadrature_degree)
    return _Template(
        model,
        (base.U0, X, Y),
        (base.H, base.e),
        tuple(fem.compile_form(comm, f) for f in forms),
        tuple(fem.compile_form(comm, ufl.action(ufl.action(f, X), Y)) for f in forms),
        fem.compile_form(comm, ufl.TestFunction(base.V)[0] * ufl.dx),
    )


#: compiled k_x forms per (model, degree, quadrature degree): the first mesh's coefficients
_TEMPLATES: Memo[tuple[Any, int, int], _Template] = Memo("kx-templates")


def _finite(w: np.ndarray) -> np.ndarray:
    return w[np.isfinite(w) & (np.abs(w) < 1e12)]


def check_kx(kx: Any) -> float:
    """k_x (units of the inverse gap) as a finite float of any sign, else InputError."""
    return check_range("kx", kx, -np.inf, np.inf, where="(finite, in units of 1/gap)")


@dataclass(frozen=True)
class KxSettings:
    """Where SLEPc looks and what it keeps.

    ``target``: the first real shift when there is no Ritz probe (units of the
    base shear rate); a shift is moved right of any eigenvalue found right of
    ``α − margin·|α|`` (at most ``max_retargets`` times); every shift is placed
    ``max(margin·|w|, gap)`` right of the value w it aims at. ``extra``:
    eigenvalues of L computed beyond nev at the real-axis shift (the real form
    computes twice as many), ``complex_nev`` at each complex shift, at most
    ``max_complex_shifts`` of them. ``probe_modes``: cos/sin modes per field of
    the locating Ritz probe (0: none; capped by what the mesh resolves).
    ``cover``: a Ritz value is covered by a found eigenvalue within
    cover·|value|. ``tol``/``max_it``: SLEPc's. ``residual_tol``: a candidate
    (ω, x) of L is kept when ‖(L − ωB)x‖ ≤ residual_tol·(‖L‖ + |ω|‖B‖)‖x‖
    (1-norms, scaled matrices). ``polish_steps``/``polish_jump``: see
    :meth:`KxSolver._polish` (0 steps: none). ``artefact_tol``: the per-eigenvector
    resolution check (:class:`~.labels.ModeShapes`). ``agree_tol``: relative
    agreement of the leading eigenvalues between two resolutions
    (:func:`spectrum`), beyond the rounding floor."""

    target: float = 0.1
    margin: float = 0.05
    gap: float = 1e-3
    max_retargets: int = 8
    extra: int = 6
    complex_nev: int = 4
    max_complex_shifts: int = 6
    probe_modes: int = 32
    cover: float = 0.05
    tol: float = 1e-13
    max_it: int = 1000
    residual_tol: float = 1e-9
    polish_steps: int = 2
    polish_jump: float = 1e-6
    artefact_tol: float = 0.1
    agree_tol: float = 1e-7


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
        if mesh is None:
            check_size(int(cells), int(degree), f"cells = {cells} at degree {degree}")
            mesh = interval_mesh(cells)
        self.base = BaseSpace(self.model, mesh, degree)
        self.degree, self.mesh, self.cells = self.base.degree, mesh, self.base.cells
        self.settings = settings or KxSettings()
        self.prefix = prefix
        self.V, self.U0, self.H, self.e = self.base.V, self.base.U0, self.base.H, self.base.e
        self.layout = self.base.layout
        # the same forms as functionals f(X, Y) of two Functions, for the quotient of _polish
        self._X, self._Y = fem.Function(self.V), fem.Function(self.V)
        # compiled once per (model, degree) and bound to this mesh (:func:`_template`)
        tpl = _TEMPLATES.get_or_make(
            (self.model, self.degree, self.base.quadrature_degree),
            lambda: _template(self.model, self.base, self._X, self._Y),
            valid=lambda t: t.model is self.model or t.model == self.model,
        )
        cmap = dict(zip(tpl.coefficients, (self.U0, self._X, self._Y)))
        kmap = dict(zip(tpl.constants, (self.H, self.e)))
        self._forms = [bind_form(c, [self.V, self.V], mesh, cmap, kmap) for c in tpl.forms]
        self._functionals = [bind_form(c, [], mesh, cmap, kmap) for c in tpl.functionals]
        self._r = bind_form(tpl.r, [self.V], mesh, cmap, kmap)
        self._dirichlet = self.layout.dirichlet
        self.shapes = ModeShapes(self.layout, max(4, self.cells * self.degree // 2), self.settings.artefact_tol)
        self.projection = projection_for(self.layout, self.layout.size)
        self._probe_basis: np.ndarray | None = None
        self._mats: tuple[sp.csr_matrix, ...] | None = None
        self._projections: tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...] | None] | None = None
        self.accumulation: float | None = None
        self.last_info: dict[str, Any] = {}

    # ------------------------------------------------------------ base states
    def set_uniform(self, state: UniformState) -> None:
        """Base state = uniform shear (ν̄, u = y, v = 0, T0) of ``state``."""
        self.base.set_uniform(state)
        self.accumulation, self._mats, self._projections = self.base.accumulation, None, None

    def set_base(self, U: Any, H: float, e: float) -> None:
        """Base state = any steady x-invariant Function with this solver's element
        on this solver's mesh (e.g. a banded state, ν0(y), u0(y), T0(y))."""
        self.base.set_function(U, H, e)
        self.accumulation, self._mats, self._projections = self.base.accumulation, None, None

    # --------------------------------------------------------------- matrices
    def matrices(self) -> tuple[sp.csr_matrix, sp.csr_matrix, sp.csr_matrix, sp.csr_matrix]:
        """Scaled (A0, A1, A2, B) of the current base state with the Dirichlet rows
        and columns zeroed (none of them carries the diagonal 1 yet)."""
        if self._mats is not None:
            return self._mats  # type: ignore[return-value]
        mats = [fem.assemble_matrix(form).to_scipy().tocsr() for form in self._forms]
        n = mats[0].shape[0]
        R, S = self.base.scales()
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

    @staticmethod
    def rounding(L: sp.csr_matrix, B: sp.csr_matrix) -> float:
        """SLEPc's absolute rounding estimate eps·r of an eigenvalue, r the fastest
        rate max_i Σ_j|L_ij| / Σ_j|B_ij| over the rows with a B part (as the y-only
        :attr:`~.pencil.Pencil.rounding`)."""
        a = abs(L) @ np.ones(L.shape[1])
        b = abs(B) @ np.ones(B.shape[1])
        rows = b > 0
        return float(np.finfo(float).eps * (np.max(a[rows] / b[rows]) if rows.any() else 1.0))

    def probe(self, L: sp.csr_matrix, B: sp.csr_matrix, kx: float | None = None) -> np.ndarray:
        """The locating Ritz values: L(k) projected on the cos/sin modes 0 … M of every
        field (M = ``probe_modes``, at most what the mesh resolves), largest real part
        first; right of the accumulation point only. With ``kx`` (L = L(kx) of
        :meth:`pencil`) the projection is recombined from the base state's projected
        A0, A1, A2, B in standard form (:meth:`_projected`, once per base state)
        instead of projecting L again: V^T L(k) V = V^T A0 V + i k V^T A1 V − k² V^T A2 V
        (the basis is zero on the Dirichlet dofs, so their diagonal 1 drops out)."""
        M = min(int(self.settings.probe_modes), int(self.cells * self.degree / np.pi))
        if M < 1:
            return np.empty(0, dtype=complex)
        if self._probe_basis is None or self._probe_basis.shape[1] != 4 * M + 2:
            cols = []
            for c in range(4):
                for k in range(0, M + 1) if c in (0, 3) else range(1, M + 1):
                    v = self.projection.column(c, k)
                    cols.append(v / np.linalg.norm(v))
            self._probe_basis = np.column_stack(cols)
            self._projections = None
        if kx is None:
            w = ritz_values(L, B, self._probe_basis)
        else:
            P, T = self._projected()
            if T is not None:
                w = _finite(scipy.linalg.eigvals(T[0] - kx**2 * T[2] + 1j * kx * T[1], check_finite=False))
            else:  # pragma: no cover - QZ of the projected pencil
                w = _finite(scipy.linalg.eigvals(P[0] - kx**2 * P[2] + 1j * kx * P[1], P[3], check_finite=False))
        if self.accumulation is not None:
            w = w[w.real > self.accumulation]
        return w[np.lexsort((-w.imag, -w.real))]

    def _projected(self) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...] | None]:
        """V^T A V of the probe basis V for A = A0, A1, A2, B of the current base state,
        and their :func:`standard_projections` (kept until the base state changes)."""
        if self._projections is None:
            V = self._probe_basis
            assert V is not None
            P = tuple(V.T @ (A @ V) for A in self.matrices())
            self._projections = (P, standard_projections(P))
        return self._projections

    # ------------------------------------------------------------------ solve
    def solve(self, kx: float, nev: int = 6, *, vectors: bool = False, hint: complex | None = None) -> Spectrum:
        """The ``nev`` leading eigenvalues at wavenumber ``kx`` (units of 1/gap, any
        sign), largest real part first. Method "fem-kx"; ``info``: kx, dofs, shifts,
        the probe's leader, the rounding estimate. ``hint``: an estimate of the
        leader (e.g. at the previous k of a scan): the real-axis shift is placed
        right of it too."""
        if isinstance(nev, bool) or int(nev) != nev or int(nev) < 1:
            raise InputError(f"nev = {nev} is outside the allowed range nev >= 1 (integer)")
        k, nev = check_kx(kx), int(nev)
        L, B = self.pencil(k)
        n = L.shape[0]
        rounding = self.rounding(L, B)
        probe = self.probe(L, B, k)
        if k == 0.0:
            found, shifts = self._solve_bordered(L, B, nev, probe)
        else:
            found, shifts = self._search(L, B, k, nev, probe, hint)
        # the per-eigenvector resolution check
        flags = (
            self.shapes.artefacts(np.array([x * self._col_scale for _, x in found]).T, self._col_scale)
            if found
            else np.zeros(0, dtype=bool)
        )
        resolved = [(w, x) for (w, x), bad in zip(found, flags) if not bad]
        unresolved = [w for (w, _), bad in zip(found, flags) if bad]
        K, B2 = self._bordered(L.real.tocsr(), B) if k == 0.0 else (None, None)
        ops = self._polish_operators(K, B2, L, B) if resolved and self.settings.polish_steps > 0 else None
        listed = resolved[: nev + 2]
        which = self._to_polish(listed, nev)
        polished = [self._polish(ops, k, w, x) if p else (w, x) for (w, x), p in zip(listed, which)]
        modes = [Mode(w, None, kind_of(w), self._fields(x) if vectors else None) for w, x in polished]
        modes, acc = cut_at_accumulation(sort_modes(modes), nev, self.accumulation, unresolved)
        holes = count_holes(modes, unresolved, self.accumulation)
        self.last_info = {
            "kx": k,
            "dofs": int(n),
            "cells": int(self.cells),
            "degree": self.degree,
            "shifts": shifts,
            "probe": complex(probe[0]) if probe.size else None,
            "rounding": rounding,
            "unresolved": len(unresolved),
        }
        unresolved_values = [[w.real, w.imag] for w in unresolved]
        info = {**self.last_info, "probe": None if not probe.size else [probe[0].real, probe[0].imag]}
        info["shifts"] = [[z.real, z.imag] for z in shifts]
        info["unresolved_values"] = unresolved_values
        return Spectrum(
            "fem-kx", modes, nev, info=info, accumulation=acc, holes=holes, rate_error=ROUNDING_SLACK * rounding
        )

    def spectrum(self, state: UniformState, kx: float, nev: int = 6, **kw: Any) -> Spectrum:
        """Set ``state`` as the base and :meth:`solve` at ``kx``."""
        self.set_uniform(state)
        return self.solve(kx, nev, **kw)

    def _gap(self, w: float) -> float:
        return max(self.settings.margin * abs(w), self.settings.gap)

    def _search(
        self, L: sp.csr_matrix, B: sp.csr_matrix, k: float, nev: int, probe: np.ndarray, hint: complex | None
    ) -> tuple[list[tuple[complex, np.ndarray]], list[complex]]:
        """k ≠ 0: the real-axis shift right of the probe (and the hint), then complex
        shifts at the uncovered Ritz values right of the nev-th eigenvalue found
        (module docstring). Verified pairs, largest real part first, and the shifts."""
        s = self.settings
        tops = [float(probe[0].real)] if probe.size else [s.target]
        if hint is not None and np.isfinite(hint):
            tops.append(float(np.real(hint)))
        top = max(tops)
        alpha = top + self._gap(top)
        found: list[tuple[complex, np.ndarray]] = []
        shifts: list[complex] = []
        covered: list[tuple[complex, float]] = []  # (shift, radius of what it found)
        for _ in range(s.max_retargets + 1):
            sigma = complex(alpha, self._gap(alpha))  # β ≠ 0: no double eigenvalue (module docstring)
            pairs = self._at(L, B, k, sigma, 2 * (nev + s.extra), SLEPc.EPS.Which.TARGET_REAL)
            shifts.append(sigma)
            self._merge(found, pairs, covered, sigma)
            right = [w.real for w, _ in pairs if w.real > alpha - s.margin * abs(alpha)]
            if right:
                alpha = max(right) + max(1.0, 2 * abs(max(right))) * s.margin + 0.05
                continue
            break
        else:
            raise ConvergenceError(f"fem-kx: leading eigenvalue still right of the shift after {len(shifts)} shifts")
        extra = 0
        for c in probe:
            ranked = sorted((w.real for w, _ in found), reverse=True)
            if len(ranked) >= nev and c.real <= ranked[nev - 1]:
                break
            if extra >= s.max_complex_shifts:
                break
            if self._is_covered(c, found, covered):
                continue
            sigma = complex(c.real + self._gap(c.real), c.imag)
            pairs = self._at(L, B, k, sigma, 2 * s.complex_nev, SLEPc.EPS.Which.TARGET_MAGNITUDE)
            shifts.append(sigma)
            extra += 1
            self._merge(found, pairs, covered, sigma)
        found.sort(key=lambda c: (-c[0].real, -c[0].imag))
        return found, shifts

    def _is_covered(
        self, c: complex, found: list[tuple[complex, np.ndarray]], covered: list[tuple[complex, float]]
    ) -> bool:
        """Whether a solve so far accounts for the Ritz value c: an eigenvalue found
        within cover·|c|, or c inside half the radius of what a shift found."""
        scale = max(abs(c), self.settings.gap)
        if any(abs(w - c) <= self.settings.cover * scale for w, _ in found):
            return True
        return any(abs(c - sig) < 0.5 * rad for sig, rad in covered)

    @staticmethod
    def _merge(
        found: list[tuple[complex, np.ndarray]],
        pairs: list[tuple[complex, np.ndarray]],
        covered: list[tuple[complex, float]],
        sigma: complex,
    ) -> None:
        """Add the new pairs of one solve at ``sigma`` (deduplicated) and its radius."""
        for w, x in pairs:
            scale = max(abs(w), 1e-6 * max((abs(q) for q, _ in found), default=1.0))
            if not any(abs(w - q) <= 1e-9 * scale for q, _ in found):
                found.append((w, x))
        covered.append((sigma, max((abs(w - sigma) for w, _ in pairs), default=0.0)))

    def _solve_bordered(
        self, L: sp.csr_matrix, B: sp.csr_matrix, nev: int, probe: np.ndarray
    ) -> tuple[list[tuple[complex, np.ndarray]], list[complex]]:
        """k = 0: the bordered real pencil at a real shift right of the probe, moved
        right while an eigenvalue lies right of it (the y-only rule)."""
        s = self.settings
        K, B2 = self._bordered(L.real.tocsr(), B)
        n = L.shape[0]
        top = float(probe[0].real) if probe.size else s.target
        target = top + self._gap(top)
        shifts: list[complex] = []
        for _ in range(s.max_retargets + 1):
            shifts.append(complex(target))
            eigs = solve_once(
                K,
                B2,
                nev + s.extra,
                target,
                SLEPc.EPS.Which.TARGET_REAL,
                prefix=self.prefix,
                tol=s.tol,
                max_it=s.max_it,
                ncv=max(4 * (nev + s.extra), nev + s.extra + 64),
                where=f"fem-kx shift {target:.6e}",
            )
            found = self._verified(L, B, 0.0, [(w, x[:n]) for w, x in eigs.pairs])
            if found and found[0][0].real > target - s.margin * abs(target):
                target = found[0][0].real + max(1.0, 2 * abs(found[0][0].real)) * s.margin + 0.05
                continue
            return found, shifts
        raise ConvergenceError(f"fem-kx: leading eigenvalue still right of the shift after {len(shifts)} shifts")

    def _bordered(self, A: sp.csr_matrix, B: sp.csr_matrix) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        """k = 0: the pencil bordered with the mass constraint ∫ν' dy = 0 (as the y-only solver)."""
        r = fem.assemble_vector(self._r).array
        rv = np.zeros(A.shape[0])
        nu = self.layout.dofs[0]
        rv[nu] = r[nu]
        rv /= np.linalg.norm(rv)
        col = sp.csr_matrix(rv[:, None])
        Ab = sp.bmat([[A, col], [col.T, None]], format="csr")
        Bb = sp.bmat([[B, None], [None, sp.csr_matrix((1, 1))]], format="csr")
        return Ab, Bb

    def _at(
        self, L: sp.csr_matrix, B: sp.csr_matrix, k: float, sigma: complex, nreq: int, which: Any
    ) -> list[tuple[complex, np.ndarray]]:
        """SLEPc at the complex shift σ: shift-and-invert at 0 of the real form of
        (L − σB, B) (module docstring), ``nreq`` pairs of the real form; the
        verified eigenpairs of L(k), largest real part first."""
        s = self.settings
        C = (L - sigma * B).tocsr()
        R = sp.bmat([[C.real, -C.imag], [C.imag, C.real]], format="csr")
        B2 = sp.block_diag([B, B], format="csr")
        eigs = solve_once(
            R,
            B2,
            nreq,
            0.0,
            which,
            prefix=self.prefix,
            tol=s.tol,
            max_it=s.max_it,
            # a wide subspace: Krylov–Schur restarts far less (A ν = 0.05 H = 50 k = 10:
            # 6.7 s with ncv = 48, 2.2 s with 96)
            ncv=max(4 * nreq, nreq + 64),
            where=f"fem-kx shift {sigma:.6e}",
        )
        n = L.shape[0]
        cands = []
        for lam, w in eigs.pairs:
            a, b = w[:n], w[n:]
            cands += [(sigma + lam, (a + 1j * b) / 2), (sigma + np.conj(lam), np.conj(a - 1j * b) / 2)]
        return self._verified(L, B, k, cands)

    def _verified(
        self, L: sp.csr_matrix, B: sp.csr_matrix, k: float, cands: list[tuple[complex, np.ndarray]]
    ) -> list[tuple[complex, np.ndarray]]:
        """The candidates (ω, x) that are eigenpairs of L(k) by their residual,
        deduplicated, largest real part first."""
        nL = sp.linalg.norm(L, 1)
        nB = sp.linalg.norm(B, 1)
        top = max((abs(c[0]) for c in cands), default=1.0)
        out: list[tuple[complex, np.ndarray]] = []
        if not cands:
            return out
        # all residuals in two sparse products (one per matrix) instead of two per candidate
        om = np.array([c[0] for c in cands], dtype=complex)
        X = np.column_stack([c[1] for c in cands])
        nx = np.abs(X).sum(axis=0)
        with np.errstate(invalid="ignore", over="ignore"):
            res = np.abs(L @ X - (B @ X) * om[None, :]).sum(axis=0) / ((nL + np.abs(om) * nB) * nx)
        for i, (w, x) in enumerate(cands):
            if nx[i] == 0.0 or not np.isfinite(w):
                continue
            if not res[i] <= self.settings.residual_tol:
                continue
            # real eigenvalues come twice from the real form: the copies differ by rounding
            scale = max(abs(w), 1e-6 * top)
            if any(abs(w - q) <= 1e-9 * scale for q, _ in out):
                continue
            out.append((complex(w), x))
        out.sort(key=lambda c: (-c[0].real, -c[0].imag))
        return out

    def _polish_operators(
        self, K: sp.csr_matrix | None, B2: sp.csr_matrix | None, L: sp.csr_matrix, B: sp.csr_matrix
    ) -> tuple[sp.csc_matrix, sp.csc_matrix, sp.csc_matrix, np.ndarray | None]:
        """The complex (A, B, Bᵀ) of the polish's inverse iterations (CSC, the layout
        SuperLU factors), made once per solve for all its modes, and the permutation
        they are in (None: none, bordered). k ≠ 0: L(k) and B with rows and columns
        in the order of the dofs along the gap (``Layout.gap_order``), where
        A − wB is banded (cells couple only neighbours), so SuperLU factors it in
        that natural order and fills only the band (as the y-only polish; its own
        fill-reducing ordering took 19 ms per mode at 12 cells, degree 8). k = 0:
        the bordered pencil (K, B2) as it is (its dense border row and column)."""
        if K is not None and B2 is not None:
            Bc = B2.astype(complex).tocsc()
            return K.astype(complex).tocsc(), Bc, Bc.T.tocsc(), None
        perm = self.layout.gap_order()
        Ap = L[perm][:, perm].astype(complex).tocsc()
        Bp = B[perm][:, perm].astype(complex).tocsc()
        return Ap, Bp, Bp.T.tocsc(), perm

    def _to_polish(self, listed: list[tuple[complex, np.ndarray]], nev: int) -> list[bool]:
        """Which of the listed pairs (largest real part first) :meth:`solve` polishes:
        the ``nev`` it reports, and a later one only where a polish could change what
        is reported. A polish moves a value by at most ``polish_jump`` relative (else
        it is rejected), so a pair below the nev-th can enter the reported list, or
        cross the accumulation point (the cut of ``cut_at_accumulation``), only from
        within twice that of the nev-th value or of ω∞. Why: the reported values are
        the ones polished before (bit for bit); the rest were polished (a SuperLU
        factorisation and eight form evaluations each) and then dropped — two of
        three polishes of a map's nev = 1 point."""
        jump = 2 * self.settings.polish_jump
        if len(listed) <= nev:
            return [True] * len(listed)
        edges = [listed[nev - 1][0]]
        if self.accumulation is not None and np.isfinite(self.accumulation):
            edges.append(complex(self.accumulation))
        return [
            i < nev or any(abs(w.real - e.real) <= jump * max(abs(w), abs(e)) + 1e-6 * abs(e) for e in edges)
            for i, (w, _) in enumerate(listed)
        ]

    def _polish(
        self,
        ops: tuple[sp.csc_matrix, sp.csc_matrix, sp.csc_matrix, np.ndarray | None] | None,
        k: float,
        w: complex,
        x: np.ndarray,
    ) -> tuple[complex, np.ndarray]:
        """Two-sided Rayleigh quotient ω = a_k(x, y)/b(x, y) after ``polish_steps``
        inverse iterations (right x, left y in the transpose sense) at the fixed
        shift w, on L(k) (k ≠ 0) or the bordered pencil (K, B2) (k = 0) (``ops``, of
        :meth:`_polish_operators`), the functionals evaluated from the forms at
        quadrature points, not through the matrices.
        Why (as the y-only solver's polish): SLEPc's value is backward stable for
        the assembled pencil, whose entries are far larger than small eigenvalues
        (A ν = 0.5 H = 50 k = 0: 1.6e-12 relative off at 3.4e-4 even with the
        quotient through the matrices); the form quotient is second order in the
        vectors' error and forms no cancelling sums A·x. A quotient that moves w
        by more than ``polish_jump`` relative is rejected (SLEPc's pair kept)."""
        s = self.settings
        if s.polish_steps <= 0 or ops is None:
            return w, x
        A, Bm, BmT, perm = ops
        xr = np.append(x, 0.0).astype(complex) if perm is None else x[perm].astype(complex)
        m = x.size
        # A − wB can be exactly singular in floating point (a zero pivot, e.g. w = 0 at
        # a bifurcation point); the inverse iteration needs only a shift near w
        lu, d = None, 1e-10 * max(abs(w), 1e-6)
        for shift in (w, w + d, w - 10 * d):
            try:
                lu = sp.linalg.splu(A - shift * Bm, permc_spec="COLAMD" if perm is None else "NATURAL")
                break
            except RuntimeError:
                continue
        if lu is None:
            return w, x
        yl = BmT @ xr
        for _ in range(s.polish_steps):
            xr = lu.solve(Bm @ xr)
            xr[m:] = 0.0  # the multiplier of a mode with ω ≠ 0 (k = 0 border)
            xr /= np.linalg.norm(xr)
            yl = lu.solve(BmT @ yl, trans="T")
            yl /= np.linalg.norm(yl)
        if perm is not None:  # back to the mixed space's order
            xo, yo = np.empty_like(xr), np.empty_like(yl)
            xo[perm], yo[perm] = xr, yl
            xr, yl = xo, yo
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
        for name, dofs, y in zip(FIELDS, self.layout.dofs, self.layout.coords):
            o = np.argsort(y)
            out[name] = (y[o], X[dofs][o])
        j = int(np.argmax(np.abs(out["nu"][1])))
        s = 1.0 / out["nu"][1][j]
        return {kk: (y, v * s) for kk, (y, v) in out.items()}


#: k_x solvers kept by :func:`solver_for` (each holds a mesh and its spaces: the
#: y-only bound, for the same reason: MPI communicators are finite; fem_band.core.cache)
KEEP_SOLVERS = BOUNDS["kx-solvers"][0]
_SOLVERS: Memo[tuple[Any, int, int], KxSolver] = Memo("kx-solvers")


def solver_for(model: Model | str, *, degree: int = DEFAULT_DEGREE, cells: int = 8) -> KxSolver:
    """A cached k_x solver per (model, degree, cells) (forms compile once per
    process); the last :data:`KEEP_SOLVERS` are kept."""
    m = get_model(model)
    return _SOLVERS.get_or_make((m, int(degree), int(cells)), lambda: KxSolver(m, degree=degree, cells=cells))


#: the two-resolution check refines at most this many times beyond its first pair
MAX_REFINEMENTS = 3


def agreed_prefix(fine: Spectrum, coarse: Spectrum, tol: float) -> int:
    """How many of ``fine``'s leading modes, in order, have a partner among
    ``coarse``'s within tol·|ω| + the rounding floor of both (0: the leader differs)."""
    floor = fine.rate_error + coarse.rate_error
    count = 0
    for m in fine.modes:
        if not coarse.modes or min(abs(m.value - v.value) for v in coarse.modes) > tol * abs(m.value) + floor:
            break
        count += 1
    return count


def spectrum(
    state: UniformState,
    kx: float,
    nev: int = 6,
    *,
    degree: int | None = None,
    cells: int | None = None,
    vectors: bool = False,
) -> Spectrum:
    """One-shot FEM spectrum of a uniform state at ``kx``, at the resolution of
    :func:`~.resolution.kx_resolution` and its finer check, both refused by the
    size guard before anything is built. Reported: the finer one's leading modes
    that agree with the coarser one's to ``agree_tol`` (refined up to
    :data:`MAX_REFINEMENTS` times while the leader does not, within the size
    guard). Modes below them that do not agree depend on the resolution: near
    the continuous spectrum at k_x ≠ 0 the discretisation puts approximants that
    drift towards Re ω∞ as the mesh is refined (Losert ν = 0.0164 H = 86.9
    k = 1.32: −0.018 at 21 cells, −0.0267 at 75, ω∞ = −0.0289); they are not
    reported, and the list ends at the accumulation point."""
    k = check_kx(kx)
    if isinstance(nev, bool) or int(nev) != nev or int(nev) < 1:
        raise InputError(f"nev = {nev} is outside the allowed range nev >= 1 (integer)")
    nev = int(nev)
    coarse, fine = kx_resolution(state.H, state.e, k, degree, cells)  # refused before anything is built
    p, ratio = coarse.degree, fine.cells / coarse.cells
    tol = KxSettings().agree_tol
    a = solver_for(state.model, degree=p, cells=coarse.cells).spectrum(state, k, nev)
    meshes = [coarse.cells, fine.cells]
    while True:
        S = solver_for(state.model, degree=p, cells=meshes[-1])
        b = _agreed(S.spectrum(state, k, nev, vectors=vectors), a, tol, S.accumulation)
        nxt = int(np.ceil(meshes[-1] * ratio))
        if b.complete or len(meshes) - 2 >= MAX_REFINEMENTS or not _fits(nxt, p):
            break
        a = b.info["raw"]
        meshes.append(nxt)
    b.info.pop("raw", None)
    b.info["resolution_check"] = {**b.info.get("resolution_check", {}), "cells": meshes}
    return b


def _agreed(b: Spectrum, a: Spectrum, tol: float, w_inf: float | None) -> Spectrum:
    """The fine spectrum ``b`` cut to its modes that agree with the coarse ``a``
    (:func:`agreed_prefix`): the rest is resolution-dependent and the list ends at
    the accumulation point; no agreeing leader is a warning."""
    agreed = agreed_prefix(b, a, tol)
    info = {**b.info, "raw": b, "resolution_check": {"agreed": agreed, "tol": tol}}
    warnings = list(b.warnings)
    if agreed == 0:
        warnings.append(
            f"resolution: the leading eigenvalue at {b.info['cells']} cells (degree {b.info['degree']}) differs "
            f"from {a.info['cells']} cells' by more than {tol:.0e} relative"
        )
    modes, acc = b.modes, b.accumulation
    if 0 < agreed < len(b.modes) or (agreed and len(b.modes) < b.requested and acc is None):
        info["resolution_check"]["resolution_dependent"] = [[m.value.real, m.value.imag] for m in b.modes[agreed:]]
        modes = b.modes[:agreed]
        acc = w_inf if agreed < b.requested else None
    unresolved = [complex(*w) for w in b.info.get("unresolved_values", [])]
    holes = count_holes(modes, unresolved, acc)
    return Spectrum(b.method, modes, b.requested, info, acc, holes, warnings, b.rate_error)


def _fits(cells: int, degree: int) -> bool:
    try:
        check_size(cells, degree, "")
    except InputError:
        return False
    return True


__all__ = ["KxSettings", "KxSolver", "agreed_prefix", "check_kx", "kx_cells", "solver_for", "spectrum"]

"""Landau (Stuart–Landau) coefficients of a travelling mode of uniform shear: the
normal form of a Hopf bifurcation to order 5, from the one residual (docs/landau.md,
"Travelling modes").

Where the slow dynamics of mode n is a complex pair λ, λ̄ (λ = σ + iω, ω > 0) the state
near uniform shear U0 is expanded at the given point (the Stuart–Watson expansion; at
σ = 0 the centre-manifold reduction of the Hopf point) as

    U = U0 + Σ_{j+k≥1} A^j Ā^k q_jk,   q_kj = conj(q_jk),  q_10 = q1,
    dA/dt = λ A + c3 |A|² A + c5 |A|⁴ A + O(|A|⁷),

with A complex. Put into the residual F(U, U_t; W) of
:func:`fem_band.physics.forms.residual` and collected by harmonics A^j Ā^k, each
correction solves (A − (jλ + kλ̄) B) q_jk = δ_{j−k,1} c_{j+k} B q1 + R_jk, with A = −∂F/∂U,
B = ∂F/∂U_t (the stability pencil) and R_jk the A^j Ā^k coefficient of F along the known
part of the expansion: :mod:`fem_band.banded.harmonics` gets it from the stationary
expansion's forcing (:meth:`~fem_band.banded.landau.LandauSolver.forcing_form`, the
m-th ``ufl.derivative`` of the one residual along a real amplitude path) on 2m + 1
phases and a discrete Fourier transform. The resonant harmonics (j − k = 1: q21, q32)
give c3 and c5 by solvability, c_m = −p^T R_jk / p^T B q1 with p the left eigenvector of λ
(p^T (A − λB) = 0), and are taken B-orthogonal to p (the near-identity normal form); c3
is Kuznetsov's c1 for x' = f(x) (B = I). Every correction is massless (the pencil's mass
border). The complex shifted solves are the real form of twice the size of the
bordered, scaled real pencil (:func:`fem_band.spectra.fem.complex_shift.real_form`;
bordered once more by p^T B q = 0 for the resonant ones), by PETSc LU. The eigenvectors
are SLEPc's at a complex shift next to the dispersion relation's root
(:func:`fem_band.spectra.fem.sinvert.solve_complex_shift`), the left one on the
transposed pencil. :meth:`HopfSolver.multilinear` (D²F, D³F by ``ufl.derivative`` in
two or three amplitude variables) evaluates Kuznetsov's formula
c3 = −p^T [D²F[z1, z11] + D²F[z̄1, z20] + ½ D³F[z1, z1, z̄1]] / p^T B q1 directly, the
check of the harmonic route (tests).

Convention: q1's density part has cos(nπ(y + ½)) coefficient ν̄/2 (real), so that
ν = ν̄ (1 + |A| cos(θ) cos(nπ(y + ½))) + O(|A|²) with A = |A| e^{iθ}: |A| is the relative
amplitude of the density oscillation, as A is the relative band amplitude of the
stationary expansion."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
import ufl
from scipy.optimize import brentq, minimize_scalar

from fem_band.banded import harmonics
from fem_band.banded.harmonics import Harmonics
from fem_band.banded.landau import MATCH_TOL, LandauSolver, _equilibria, mode_resolution, quintic_fold
from fem_band.banded.steady import solve_sparse
from fem_band.core.cache import Memo
from fem_band.core.compat import dolfinx
from fem_band.core.errors import ConvergenceError
from fem_band.physics.forms import residual
from fem_band.physics.models import Model, get_model
from fem_band.physics.uniform import UniformState, accumulation_rate
from fem_band.spectra.analytic import mode_eigenvalues
from fem_band.spectra.fem.complex_shift import real_form
from fem_band.spectra.fem.pencil import Pencil
from fem_band.spectra.fem.resolution import DEFAULT_DEGREE
from fem_band.spectra.fem.sinvert import SlepcSettings, solve_complex_shift

fem = dolfinx.fem

#: the complex shift sits this fraction of the rate scale to the right of the root
#: (near it, never on it: the shifted matrix stays regular)
SHIFT_OFFSET = 1e-3
#: phases of the oscillation sampled for max|ν − ν̄| of the predicted cycle
PHASES = 256

CONVENTION = (
    "travelling mode: A is the complex amplitude of U = U0 + sum_{j+k>=1} A^j conj(A)^k q_jk "
    "(q_kj = conj(q_jk), q_10 = q1), q1 the eigenfunction of the eigenvalue c = sigma + i omega (omega > 0) whose "
    "density part has cos(n pi (y + 1/2)) coefficient nu_bar/2 (nu = nu_bar (1 + |A| cos(theta) cos(n pi (y + 1/2))) "
    "+ O(|A|^2), A = |A| e^{i theta}); every correction q_jk (j + k >= 2) carries no mass (integral of nu_jk = 0) and "
    "solves (A - (j c + k conj(c)) B) q_jk = forcing, the resonant ones (j - k = 1: q21, q32) B-orthogonal to the "
    "adjoint eigenfunction (near-identity normal form: A is the adjoint projection of U - U0); "
    "dA/dt = c A + a3 |A|^2 A + a5 |A|^4 A (a3 = c3, a5 = c5 the first and second Landau coefficients; "
    "b = a4 = 0 by the phase symmetry of the normal form: not computed); the limit cycles have |A| = r with "
    "sigma + Re a3 r^2 + Re a5 r^4 = 0 and frequency omega + Im a3 r^2 + Im a5 r^4 (rates and frequencies in units "
    "of the shear rate)"
)


def travelling_root(model: Model, state: UniformState, n: int, force: bool = False) -> complex | None:
    """The travelling eigenvalue (Im > 0) of mode n that carries its slow dynamics, from the
    dispersion relation, or None where mode n is stationary: the conditions under which
    :meth:`LandauSolver._analytic_mode` refuses the stationary expansion as travelling
    (no real root above the accumulation point ω∞ and a complex pair above it, or a
    complex pair decaying more slowly than the real root nearest 0). ``force``: mode n's
    leading pair above ω∞ even where a stationary root of mode n decays more slowly (a
    secondary Hopf point, e.g. the travelling window of models C and D), None where it
    has none."""
    w = np.asarray(mode_eigenvalues(model, state.nu, state.H, state.e, n))
    if not np.all(np.isfinite(w)):
        return None
    tol = 1e-9 * max(1.0, float(np.max(np.abs(w))))
    w_inf = float(accumulation_rate(model, state.nu, state.e))
    stationary = [float(x.real) for x in w if abs(x.imag) <= tol and x.real > w_inf]
    pairs = [complex(x.real, abs(x.imag)) for x in w if abs(x.imag) > tol and x.real > w_inf]
    if not pairs:
        return None
    lead = max(pairs, key=lambda x: x.real)
    if not force and stationary and lead.real <= min(stationary, key=abs):
        return None
    return lead


def _pair_rate(model: Model, nu: float, H: float, e: float, n: int) -> float:
    w = np.asarray(mode_eigenvalues(model, nu, H, e, n))
    tol = 1e-9 * max(1.0, float(np.max(np.abs(w))))
    tr = [x.real for x in w if abs(x.imag) > tol]
    return max(tr) if tr else math.nan


def hopf_gap(model: Model | str, nu: float, e: float, n: int, H: float) -> float | None:
    """The gap nearest H (within a factor 4) where mode n's travelling pair crosses
    Re λ = 0 (the dispersion relation, bracketed on 400 log-spaced gaps, then Brent to
    rounding), or None where it does not cross there."""
    m = get_model(model)
    Hs = np.geomspace(H / 4.0, H * 4.0, 401)
    r = np.array([_pair_rate(m, nu, float(h), e, n) for h in Hs])
    best: float | None = None
    for i in range(Hs.size - 1):
        if np.isfinite(r[i]) and np.isfinite(r[i + 1]) and r[i] * r[i + 1] < 0:
            Hh = float(brentq(lambda h: _pair_rate(m, nu, h, e, n), Hs[i], Hs[i + 1], xtol=1e-14 * Hs[i], rtol=1e-15))
            if best is None or abs(math.log(Hh / H)) < abs(math.log(best / H)):
                best = Hh
    return best


@dataclass(frozen=True)
class HopfExpansion:
    """The expansion of one travelling mode: eigenvalue λ, c3, dλ/dH, q1 (convention
    applied), q20, q11 (complex / real field dofs), the left eigenvector p (as
    solved: any scale) and the checks (mass multipliers of the bordered solves and
    the eigenvalue's agreement with the dispersion relation)."""

    lam: complex
    c3: complex
    lam_H: complex
    q1: np.ndarray
    q20: np.ndarray
    q11: np.ndarray
    p: np.ndarray
    checks: dict[str, float]
    #: the second Landau coefficient (order 5), None at order 3
    c5: complex | None = None
    #: every correction q_jk (j + k ≤ order) and the coefficients g_m
    harmonics: Harmonics | None = None


class HopfSolver(LandauSolver):
    """:class:`LandauSolver` with the multilinear forms D²F, D³F of the one residual and
    the complex eigenpairs of a travelling mode."""

    def __init__(self, model: Model, *, cells: int, degree: int = DEFAULT_DEGREE, prefix: str = "fem_band_"):
        super().__init__(model, cells=cells, degree=degree, prefix=prefix)
        V = self.eig.V
        R0 = self._amp.function_space
        self._ha = [fem.Function(R0, name=f"hopf_a{j}") for j in range(3)]
        self._hu = [fem.Function(V, name=f"hopf_u{j}") for j in range(3)]
        self._hr = [fem.Function(V, name=f"hopf_r{j}") for j in range(3)]
        self._mforms: dict[int, Any] = {}
        self._prefix = prefix
        self.settings = SlepcSettings()

    # ----------------------------------------------------------------- forms
    def _multilinear_form(self, k: int) -> Any:
        """D^k F[z_0, …, z_{k−1}] at (U0, 0) for the directions z_j = (hu_j, hr_j):
        ``ufl.derivative`` of F(U0 + Σ a_j hu_j, Σ a_j hr_j) in a_0 … a_{k−1}, at a = 0."""
        if k not in self._mforms:
            a, U0 = self._ha[:k], self.eig.U0
            zero = ufl.as_vector([0.0] * 4)
            U = U0 + sum((a[j] * self._hu[j] for j in range(k)), zero)
            Ut = sum((a[j] * self._hr[j] for j in range(k)), zero)
            W = self._W
            F = residual(
                self.model,
                [U[i] for i in range(4)],
                [Ut[i] for i in range(4)],
                [W[i] for i in range(4)],
                self._Hf,
                self.eig.e,
                self.eig.quadrature_degree,
            )
            for j in range(k):
                F = ufl.derivative(F, a[j], self._one)
            F = ufl.replace(F, {aj: ufl.as_ufl(0.0) for aj in a})
            self._mforms[k] = fem.form(F)
        return self._mforms[k]

    def multilinear(self, *dirs: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        """D^k F[z_1, …, z_k] (k = len(dirs), 2 or 3) as an assembled (complex) vector, each
        direction z = (u, rate) with complex field dofs: by multilinearity, the sum over
        the real/imaginary parts of each direction of i^(number of imaginary parts) times
        the real evaluation."""
        k = len(dirs)
        form = self._multilinear_form(k)
        out = np.zeros(self._mass_vec.size, dtype=complex)
        for pick in itertools.product((0, 1), repeat=k):
            parts = []
            for (u, r), im in zip(dirs, pick):
                pu, pr = (np.imag(u), np.imag(r)) if im else (np.real(u), np.real(r))
                parts.append((pu, pr))
            if any(not (np.any(pu) or np.any(pr)) for pu, pr in parts):
                continue
            for j, (pu, pr) in enumerate(parts):
                self._hu[j].x.array[:] = pu
                self._hr[j].x.array[:] = pr
            out += (1j ** sum(pick)) * fem.assemble_vector(form).array
        return out

    # ------------------------------------------------------------ eigenpairs
    def travelling_mode(
        self, state: UniformState, n: int, root: complex
    ) -> tuple[complex, np.ndarray, np.ndarray, Pencil]:
        """(λ, q1, p, pencil): the FEM eigenvalue of mode n's travelling pair nearest the
        dispersion relation's ``root`` (Im > 0), its right eigenvector and the left one
        (from the transposed pencil), both field dofs of arbitrary complex scale."""
        self.eig.set_uniform(state)
        pencil = self.eig.pencil()
        scale = self.eig.rate_scale
        shift = complex(root) + SHIFT_OFFSET * scale
        what = f"travelling mode {n} of model {self.model.name}"
        pt = Pencil(
            pencil.A.T.tocsr(), pencil.B.T.tocsr(), pencil.col_scale, pencil.row_scale, None, pencil.pattern, True
        )
        vecs = []
        lam = complex(root)
        for pen, tag, pre in ((pencil, "", "landau_hopf_"), (pt, " (adjoint)", "landau_hopf_adjoint_")):
            eigs = solve_complex_shift(pen, shift, 1, self.settings, self._prefix + pre, what + tag)
            w, v = min(eigs.pairs, key=lambda p: abs(p[0] - root))
            if abs(w - root) > MATCH_TOL * max(scale, abs(root)):
                raise ConvergenceError(
                    f"the FEM eigenvalue {w.real:.10g} {w.imag:+.10g}i nearest the dispersion relation's root "
                    f"{root.real:.10g} {root.imag:+.10g}i of {what}{tag} differs from it by {abs(w - root):.3g} "
                    f"({self.cells} cells, degree {self.degree}): a finer mesh (--cells) may resolve it"
                )
            if not tag:
                lam = complex(w)
            vecs.append(v / v[np.argmax(np.abs(v))])
        return lam, vecs[0], vecs[1], pencil

    def cos_coefficient_complex(self, q: np.ndarray, n: int) -> complex:
        """:meth:`cos_coefficient` of complex field dofs (real and imaginary parts)."""
        return complex(self.cos_coefficient(np.real(q), n), self.cos_coefficient(np.imag(q), n))

    def _shifted_solve(
        self,
        pencil: Pencil,
        mu: complex,
        rhs: np.ndarray,
        what: str,
        border: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> tuple[np.ndarray, float, float]:
        """x of the bordered, scaled (A − μB) x = rhs (μ, rhs complex; real form of twice
        the size when μ or rhs is complex), and the mass multiplier relative to the forcing;
        with ``border`` = (col, row) also bordered by row·x = 0 with multiplier column col
        (a resonant harmonic: B-orthogonal to the adjoint) and that multiplier likewise."""
        N = pencil.size
        extra = 0 if border is None else 1
        b = np.concatenate([rhs, np.zeros(1 + extra)])
        prefix = f"{self._prefix}landau_hopf_{what}_"
        if border is None and mu.imag == 0.0 and not np.any(np.imag(b)):
            K = (pencil.A - mu.real * pencil.B).tocsr()
            x = solve_sparse(K, np.real(b), prefix=prefix).astype(complex)
        else:
            if border is None:
                K, _ = real_form(pencil.A, pencil.B, mu)
            else:
                col, row = border
                Kc = (pencil.A - mu * pencil.B).astype(complex)
                M = sp.bmat([[Kc, sp.csr_matrix(col[:, None])], [sp.csr_matrix(row[None, :]), None]], format="csr")
                K = sp.bmat([[M.real, -M.imag], [M.imag, M.real]], format="csr")
            sol = solve_sparse(sp.csr_matrix(K), np.concatenate([np.real(b), np.imag(b)]), prefix=prefix)
            x = sol[: N + extra] + 1j * sol[N + extra :]
        size = float(np.max(np.abs(rhs))) or 1.0
        adjoint = float(abs(x[N]) / size) if border is not None else 0.0
        return x, float(abs(x[pencil.fields]) / size), adjoint

    # ------------------------------------------------------------- expansion
    def expand_hopf(
        self, state: UniformState, n: int, root: complex, q1: Any = None, p: Any = None, order: int = 3
    ) -> HopfExpansion:
        """The expansion of mode n's travelling pair at ``state`` to ``order`` (3 or 5;
        module docstring and :mod:`fem_band.banded.harmonics`). ``q1``, ``p``: eigenvectors
        to use instead of SLEPc's (any complex scale; the convention is applied here): the
        normalisation test passes rescaled ones."""
        lam, r, adj, pencil = self.travelling_mode(state, n, root)
        r = r if q1 is None else np.asarray(q1, dtype=complex)
        adj = adj if p is None else np.asarray(p, dtype=complex)
        r = r * (0.5 * state.nu / self.cos_coefficient_complex(r, n))
        R, S, keep = pencil.row_scale, pencil.col_scale, pencil.pattern.keep
        nf = pencil.fields
        Bs = pencil.B[:nf, :nf]
        x1, y1 = r / S, adj / R
        Bx1 = Bs @ x1
        norm = complex(y1 @ Bx1)
        if norm == 0.0:
            raise ConvergenceError("the adjoint is B-orthogonal to the eigenvector (a degenerate mode)")
        self._Hf.x.array[:] = state.H
        checks: dict[str, float] = {"eigenvalue_vs_dispersion": float(abs(lam - root) / abs(root))}
        border = (np.concatenate([Bx1, [0.0]]), np.concatenate([Bs.T @ y1, [0.0]]))

        def scaled(F: np.ndarray) -> np.ndarray:
            return keep * R * F

        def taylor(m: int, Q: dict[int, np.ndarray], P: dict[int, np.ndarray]) -> np.ndarray:
            # the stationary expansion's forcing R_m along the real path of one phase
            for j in range(1, m):
                self._Q[j].x.array[:] = Q[j]
            for j in range(1, m + 1):
                self._P[j].x.array[:] = P[j]
            return np.asarray(fem.assemble_vector(self.forcing_form(m)).array.copy())

        def project(F: np.ndarray) -> complex:
            return complex(-(y1 @ scaled(F)) / norm)

        def solve(mu: complex, F: np.ndarray, g: complex | None, tag: str) -> np.ndarray:
            rhs = scaled(F) + (0.0 if g is None else g * Bx1)
            x, checks[f"{tag}_mass_multiplier"], adjm = self._shifted_solve(
                pencil, mu, rhs, tag, border if g is not None else None
            )
            q = S * x[:nf]
            if g is not None:
                checks[f"{tag}_adjoint_multiplier"] = adjm
            checks[f"{tag}_mass"] = float(abs(self._mass_vec @ q) / max(np.max(np.abs(q)), 1e-300))
            return q

        hx = harmonics.expand(lam, r, int(order), taylor, project, solve)
        for m, v in hx.parity.items():
            checks[f"order{m}_parity"] = v
        # dλ/dH by first-order perturbation of the eigenvalue (the stationary form, linear in q1)
        for j in self._Q:
            self._Q[j].x.array[:] = 0.0
            self._P[j].x.array[:] = 0.0
        self._dU0.x.array[:] = 0.0
        self._dU0.x.array[self.eig.layout.dofs[3]] = -2.0 * state.T0 / state.H
        dL = np.zeros(nf, dtype=complex)
        for part, unit in ((np.real, 1.0), (np.imag, 1j)):
            self._Q[1].x.array[:] = part(r)
            self._P[1].x.array[:] = part(lam * r)
            dL += unit * fem.assemble_vector(self._dc_dH_form()).array
        lam_H = complex(-(adj @ dL) / norm)
        for arr in (self._Q[1], self._P[1]):
            arr.x.array[:] = 0.0
        c5 = hx.g.get(5)
        return HopfExpansion(lam, hx.g[3], lam_H, r, hx.q[(2, 0)], np.real(hx.q[(1, 1)]), adj, checks, c5, hx)


@dataclass
class HopfResult:
    """The Stuart–Landau equation of mode ``n``'s travelling pair and what it predicts
    (the JSON shape of :class:`fem_band.banded.landau.LandauResult`)."""

    model: str
    nu: float
    H: float
    e: float
    n: int
    order: int
    H_n: float | None
    c: complex
    c_H: complex
    a3: complex
    #: the second Landau coefficient c5 (order 5), None at order 3
    a5: complex | None
    kind: str
    amplitude_branch: float | None
    amplitude_equilibrium: float | None
    amplitude_threshold: float | None
    frequency_predicted: float | None
    nu_deviation_predicted: float | None
    #: order 5: the gap of the cycle branch's fold (Re a3, Re a5 of opposite signs), else None
    H_fold_predicted: float | None
    cells: int
    degree: int
    checks: dict[str, float] = field(default_factory=dict)
    #: every limit cycle r > 0 of the truncated radial equation: A (= r), stable, physical
    equilibria: list[dict[str, Any]] = field(default_factory=list)
    note: str | None = None
    complete: bool = True
    reason: str | None = None
    convention: str = CONVENTION

    @property
    def b(self) -> None:
        return None

    @property
    def a4(self) -> None:
        return None

    def as_dict(self) -> dict[str, Any]:
        """The JSON object of ``fem-band landau --json`` at a travelling mode."""

        def cx(z: complex | None) -> dict[str, float] | None:
            return None if z is None else {"real": float(z.real), "imag": float(z.imag)}

        out: dict[str, Any] = {
            "model": self.model,
            "nu": self.nu,
            "H": self.H,
            "e": self.e,
            "mode": self.n,
            "order": self.order,
            "travelling": True,
            "H_n": self.H_n,
            "c": cx(self.c),
            "dc_dH": cx(self.c_H),
            "b": None,
            "a3": cx(self.a3),
            "a4": None,
            "a5": cx(self.a5),
            "kind": self.kind,
            "amplitude_branch": self.amplitude_branch,
            "amplitude_equilibrium": self.amplitude_equilibrium,
            "amplitude_threshold": self.amplitude_threshold,
            "frequency_linear": float(self.c.imag),
            "frequency_predicted": self.frequency_predicted,
            "nu_deviation_predicted": self.nu_deviation_predicted,
            "H_fold_predicted": self.H_fold_predicted,
            "equilibria": self.equilibria,
            "note": self.note,
            "convention": self.convention,
            "resolution": {"cells": self.cells, "degree": self.degree},
            "checks": self.checks,
            "complete": self.complete,
        }
        if self.reason is not None:
            out["reason"] = self.reason
        return out


def _cycle_max(hx: Harmonics, r: float, order: int, nu_d: np.ndarray, th: np.ndarray, sampled: np.ndarray) -> float:
    """max over y (the density nodes) and the phase of |ν − ν̄| of the cycle of amplitude r:
    the best of the :data:`PHASES` samples ``sampled``, refined by a bounded scalar search
    over the phase between its neighbours (the sampled maximum alone is low by up to
    1 − cos(π/PHASES) ≈ 7.5e-5 relative, the size of the order-5 error near onset)."""
    k = int(np.argmax(np.max(np.abs(sampled), axis=1)))
    step = float(th[1] - th[0])

    def neg(t: float) -> float:
        Q = hx.path(t, order)
        return -float(np.max(np.abs(sum(r**m * Q[m][nu_d] for m in Q))))

    best = minimize_scalar(neg, bounds=(th[k] - step, th[k] + step), method="bounded", options={"xatol": 1e-12})
    return max(float(-best.fun), float(np.max(np.abs(sampled[k]))))


def landau_hopf(
    model: Model,
    state: UniformState,
    n: int,
    order: int,
    root: complex,
    *,
    cells: int | None = None,
    degree: int | None = None,
    solver: HopfSolver | None = None,
) -> HopfResult:
    """The Stuart–Landau equation of mode n's travelling pair at ``state`` (the root of
    the dispersion relation ``root``) to ``order`` (3: c3; 5: also c5) and its
    predictions: the limit cycles |A| = r > 0 of the radial equation
    dr/dt = σ r + Re a3 r³ (+ Re a5 r⁵) (stable ones: ``amplitude_equilibrium``, the
    smallest; the smallest unstable one where σ < 0: ``amplitude_threshold``), the
    frequency ω + Im a3 r² (+ Im a5 r⁴) of the branch's cycle, max|ν − ν̄| over that cycle
    (every q_jk up to ``order``) and, at order 5, the fold of the cycle branch where
    Re a3 and Re a5 have opposite signs (:func:`~fem_band.banded.landau.quintic_fold`)."""
    if solver is None:
        res = mode_resolution(state, n, degree, cells)
        solver = hopf_solver_for(model, res.cells, res.degree)
    ex = solver.expand_hopf(state, n, root, order=int(order))
    assert ex.harmonics is not None
    hx = ex.harmonics
    lam, c3, c5 = ex.lam, ex.c3, ex.c5
    sigma, omega = lam.real, lam.imag
    kind = "supercritical" if c3.real < 0 else "subcritical"
    radial = {1: sigma, 3: c3.real, 5: 0.0 if c5 is None else c5.real}
    nu_d = solver._nu_dofs
    lim = float(model.nu_limit)
    th = np.linspace(0.0, 2 * np.pi, PHASES, endpoint=False)
    paths = [hx.path(float(t), int(order)) for t in th]

    def dnu(r: float) -> np.ndarray:
        """ν − ν̄ over the cycle of amplitude r (rows: phases)."""
        return np.array([sum(r**mm * Q[mm][nu_d] for mm in Q) for Q in paths])

    def physical(r: float) -> bool:
        nu_cycle = state.nu + dnu(r)
        return bool(nu_cycle.min() > 0.0 and nu_cycle.max() < lim)

    cycles = [(r, st) for r, st in _equilibria(radial, int(order)) if r > 0]
    listed = [{"A": r, "stable": st, "physical": physical(r)} for r, st in cycles]
    notes = [
        f"mode {n} is travelling (eigenvalue {sigma:.6g} {omega:+.6g}i): Stuart-Landau (Hopf) normal form, "
        "complex amplitude"
    ]
    dropped = [d["A"] for d in listed if not d["physical"]]
    if dropped:  # as for the stationary equilibria: no state of the flow there
        notes.append(
            "the limit cycle of the truncated equation at |A| = "
            + ", ".join(f"{r:.6g}" for r in dropped)
            + f" is not reported: its predicted density leaves (0, {lim:g}) (beyond the expansion's reach)"
        )
    ok = [(d["A"], d["stable"]) for d in listed if d["physical"]]
    amp = ok[0][0] if ok else None
    stable = [r for r, st in ok if st]
    unstable = [r for r, st in ok if not st]
    equilibrium = stable[0] if stable else None
    threshold = unstable[0] if (unstable and sigma < 0) else None
    freq, deviation = None, None
    if amp is not None:
        freq = float(omega + c3.imag * amp**2 + (0.0 if c5 is None else c5.imag * amp**4))
        deviation = _cycle_max(hx, amp, int(order), nu_d, th, dnu(amp))
    H_n = hopf_gap(model, state.nu, state.e, n, state.H)
    if H_n is None:
        notes.append(f"its travelling pair does not cross Re = 0 within a factor 4 of H (no Hopf gap H_{n} nearby)")
    H_fold = None
    if c5 is not None:
        H_fold, why = quintic_fold(
            sigma,
            ex.lam_H.real,
            c3.real,
            c5.real,
            state.H,
            physical,
            lambda H_f, _: _pair_rate(model, state.nu, H_f, state.e, n),
            lim,
        )
        if why:
            notes.append(why)
    return HopfResult(
        model=model.name,
        nu=state.nu,
        H=state.H,
        e=state.e,
        n=n,
        order=int(order),
        H_n=H_n,
        c=lam,
        c_H=ex.lam_H,
        a3=c3,
        a5=c5,
        kind=kind,
        amplitude_branch=amp,
        amplitude_equilibrium=equilibrium,
        amplitude_threshold=threshold,
        frequency_predicted=freq,
        nu_deviation_predicted=deviation,
        H_fold_predicted=H_fold,
        cells=solver.cells,
        degree=solver.degree,
        checks=ex.checks,
        equilibria=listed,
        note="; ".join(notes),
    )


#: the solvers of :func:`hopf_solver_for` (bounded, evicted ones released: fem_band.core.cache)
_SOLVERS: Memo[tuple[str, int, int], HopfSolver] = Memo("hopf-solvers")


def hopf_solver_for(model: Model, cells: int, degree: int) -> HopfSolver:
    """A cached :class:`HopfSolver` of (model, cells, degree) (forms compile once)."""
    return _SOLVERS.get_or_make(
        (model.name, int(cells), int(degree)),
        lambda: HopfSolver(model, cells=cells, degree=degree),
        valid=lambda s: bool(s.model == model),
    )


__all__ = [
    "CONVENTION",
    "HopfExpansion",
    "HopfResult",
    "HopfSolver",
    "hopf_gap",
    "hopf_solver_for",
    "landau_hopf",
    "travelling_root",
]

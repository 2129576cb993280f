"""The Stuart–Landau expansion of a travelling mode by harmonics, to any odd order,
independent of the discretisation (docs/landau.md, "Travelling modes").

The state near a steady state U0 with the complex eigenpair (λ, q1) is written

    U = U0 + Σ_{j+k≥1} A^j Ā^k q_jk,   q_kj = conj(q_jk),  q_10 = q1,
    dA/dt = g_1 A + g_3 |A|² A + g_5 |A|⁴ A + …,   g_1 = λ,

A complex. For a fixed phase θ put A = a e^{iθ} (a real): the state is a real path
U0 + Σ_m a^m Q_m(θ), Q_m = Σ_{j+k=m} e^{i(j−k)θ} q_jk, and its rate is
Σ_m a^m P_m(θ) with

    P_m = Σ_{l odd} Σ_{j+k=m−l+1} e^{i(j−k)θ} (j g_l + k ḡ_l) q_jk

(d(A^j Ā^k)/dt = A^j Ā^k (j Ȧ/A + k Ā̇/Ā)). The a^m Taylor coefficient of the residual
F(U, U_t) along the *known* part of that path (orders < m of the state; the rate
without the order-m unknowns (j λ + k λ̄) q_jk and g_m q1) is a real function
R_m(θ) = Σ_{j+k=m} e^{i(j−k)θ} R_jk, a trigonometric polynomial of degree m: its 2m + 1
samples at θ_s = 2πs/(2m + 1) give every R_jk exactly (a discrete Fourier transform).
This is the stationary expansion's forcing (:meth:`fem_band.banded.landau.LandauSolver.forcing_form`)
evaluated on 2m + 1 real paths: the same Taylor coefficients of the one residual, no
hand-written expansion. Each harmonic then solves

    (A − μ_jk B) q_jk = δ_{j−k,1} g_m B q1 + R_jk,        μ_jk = j λ + k λ̄,

A = −∂F/∂U, B = ∂F/∂U_t. The harmonics j − k = 1 are resonant (μ_jk = λ + (m − 1)σ, the
eigenvalue itself at σ = 0): their g_m is the solvability coefficient
g_m = −p^T R_jk / p^T B q1 (p the left eigenvector) and q_jk is taken B-orthogonal to p
(the near-identity normal-form convention: A is the adjoint projection of U − U0 on q1);
the others are regular. Only j ≥ k is solved; q_kj is the conjugate.

The discretisation enters through three callbacks (:func:`expand`): the Taylor
coefficient of F along a real path, the solvability projection, and the shifted solve.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

#: taylor(m, Q, P): the a^m Taylor coefficient of F along U0 + Σ_{i<m} a^i Q[i] with rates
#: Σ_{i≤m} a^i P[i] (real vectors)
Taylor = Callable[[int, dict[int, np.ndarray], dict[int, np.ndarray]], np.ndarray]
#: project(R): the solvability coefficient −p^T R / p^T B q1
Project = Callable[[np.ndarray], complex]
#: solve(mu, R, g, tag): q of (A − μB) q = g B q1 + R; with g (resonant) B-orthogonal to p
Solve = Callable[[complex, np.ndarray, "complex | None", str], np.ndarray]


@dataclass(frozen=True)
class Harmonics:
    """The expansion: ``g`` (g[1] = λ, g[3], g[5], …: the coefficient of |A|^{m−1} A),
    ``q`` every q_jk with 1 ≤ j + k ≤ order (both j ≥ k and its conjugate), and
    ``parity`` per order m the largest harmonic of the wrong parity (j − k ≢ m mod 2) in
    R_m relative to R_m's largest: zero but for rounding (the path is right)."""

    g: dict[int, complex]
    q: dict[tuple[int, int], np.ndarray]
    parity: dict[int, float]

    def path(self, theta: float, upto: int) -> dict[int, np.ndarray]:
        """Q_m(θ) = Σ_{j+k=m} e^{i(j−k)θ} q_jk for m ≤ upto (real vectors)."""
        return _path(self.q, theta, upto)


def _path(q: dict[tuple[int, int], np.ndarray], theta: float, upto: int) -> dict[int, np.ndarray]:
    out: dict[int, np.ndarray] = {}
    for (j, k), v in q.items():
        m = j + k
        if m <= upto:
            out[m] = out.get(m, 0.0) + np.real(np.exp(1j * (j - k) * theta) * v)
    return out


def _rates(
    q: dict[tuple[int, int], np.ndarray], g: dict[int, complex], theta: float, upto: int
) -> dict[int, np.ndarray]:
    """P_i(θ) for i ≤ upto from the known q_jk and g_l (module docstring)."""
    out: dict[int, np.ndarray] = {}
    for (j, k), v in q.items():
        for order, gl in g.items():
            i = j + k + order - 1
            if i <= upto:
                out[i] = out.get(i, 0.0) + np.real(np.exp(1j * (j - k) * theta) * (j * gl + k * np.conj(gl)) * v)
    return out


def expand(lam: complex, q1: np.ndarray, order: int, taylor: Taylor, project: Project, solve: Solve) -> Harmonics:
    """The expansion to ``order`` (odd, ≥ 3) from the eigenpair (λ, q1) (q1 scaled to the
    caller's convention), order by order (module docstring)."""
    if order < 3 or order % 2 == 0:
        raise ValueError(f"order = {order}: the Stuart-Landau expansion has odd orders >= 3")
    q: dict[tuple[int, int], np.ndarray] = {(1, 0): np.asarray(q1, dtype=complex), (0, 1): np.conj(q1)}
    g: dict[int, complex] = {1: complex(lam)}
    parity: dict[int, float] = {}
    size = q[(1, 0)].size
    for m in range(2, order + 1):
        N = 2 * m + 1
        thetas = 2.0 * np.pi * np.arange(N) / N
        samples = []
        for th in thetas:
            Q = _path(q, th, m - 1)
            P = _rates(q, g, th, m)
            samples.append(np.asarray(taylor(m, Q, {i: P.get(i, np.zeros(size)) for i in range(1, m + 1)})))
        Rs = np.asarray(samples)
        coef = {h: (np.exp(-1j * h * thetas) @ Rs) / N for h in range(0, m + 1)}
        big = float(np.max(np.abs(Rs))) or 1.0
        parity[m] = float(max(np.max(np.abs(coef[h])) for h in coef if (h - m) % 2) / big)
        for j in range(m, (m - 1) // 2, -1):  # j ≥ k = m − j
            k = m - j
            h = j - k
            mu = j * lam + k * np.conj(lam)
            R = coef[h] if h else np.real(coef[h]).astype(complex)
            gm: complex | None = None
            if h == 1:
                gm = complex(project(R))
                g[m] = gm
            x = solve(complex(mu), R, gm, f"q{j}{k}")
            if h == 0:
                x = np.real(x).astype(complex)
            q[(j, k)] = x
            q[(k, j)] = np.conj(x)
    return Harmonics(g, q, parity)


__all__ = ["Harmonics", "expand"]

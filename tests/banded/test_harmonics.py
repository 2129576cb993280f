"""The Stuart–Landau expansion by harmonics (fem_band.banded.harmonics) against a closed
form: a three-variable ODE whose invariant manifold and normal form are known exactly.

In coordinates X = (x, y, w), z = x + iy,

    ż = λ z + α w z,    ẇ = γ w + |z|²,

the slow manifold is w = w11 |z|² + w22 |z|⁴ + …, and d|z|²/dt = 2(σ + Re α w)|z|² gives
w11 = 1/(2σ − γ), w22 = −2 Re α w11² / (4σ − γ): z is the normal-form amplitude A itself
(its equation has no other terms) and

    dA/dt = λ A + α w11 |A|² A + α w22 |A|⁴ A + O(|A|⁶),

i.e. g3 = α w11, g5 = α w22, with the corrections q11 = w11 e_w, q22 = w22 e_w and every
other q_jk zero. The test writes the system in scrambled coordinates U = T X with a mass
matrix M (residual F(U, U_t) = M U_t − M T f(T⁻¹U), so A = M T J T⁻¹ and B = M are full
matrices) at σ ≠ 0, and asks the expansion for g3, g5 and the corrections; the
callbacks are dense linear algebra, the Taylor coefficient along a path the exact
discrete Fourier transform of the polynomial residual on the unit circle."""

from __future__ import annotations

import numpy as np

from fem_band.banded.harmonics import expand

LAM = 0.3 + 1.7j
ALPHA = 0.6 - 0.9j
GAMMA = -0.8


def _f(X: np.ndarray) -> np.ndarray:
    """The right-hand side in X, as a polynomial (complex X allowed)."""
    x, y, w = X
    s, om, ar, ai = LAM.real, LAM.imag, ALPHA.real, ALPHA.imag
    return np.array(
        [s * x - om * y + ar * w * x - ai * w * y, om * x + s * y + ai * w * x + ar * w * y, GAMMA * w + x * x + y * y]
    )


def test_expansion_gives_the_closed_form_normal_form_of_a_reduced_ode() -> None:
    """g3 and g5 equal α w11 and α w22 to 1e-13 relative (exact algebra, rounding only),
    q11, q22 are w11, w22 along T e_w and every other correction vanishes (to 1e-13 of
    |q1|), for any scale and phase of the left eigenvector."""
    rng = np.random.default_rng(7)
    T = rng.standard_normal((3, 3)) + 3 * np.eye(3)
    M = rng.standard_normal((3, 3)) + 3 * np.eye(3)
    Ti = np.linalg.inv(T)
    J = np.array([[LAM.real, -LAM.imag, 0.0], [LAM.imag, LAM.real, 0.0], [0.0, 0.0, GAMMA]])
    A, B = M @ T @ J @ Ti, M
    q1 = T @ np.array([0.5, -0.5j, 0.0])  # z = A: X = 2 Re(A (1/2, −i/2, 0))
    p = np.linalg.solve((M @ T).T, np.array([1.0, 1.0j, 0.0])) * (2.0 - 3.0j)
    assert np.allclose(A @ q1, LAM * (B @ q1)) and np.allclose(p @ A, LAM * (p @ B))

    def residual(U: np.ndarray, Ut: np.ndarray) -> np.ndarray:
        return M @ Ut - M @ T @ _f(Ti @ U)

    def taylor(m: int, Q: dict[int, np.ndarray], P: dict[int, np.ndarray]) -> np.ndarray:
        K = 2 * m + 1  # F is quadratic in U, linear in U_t: degree ≤ 2m in a along the path
        a = np.exp(2j * np.pi * np.arange(K) / K)
        vals = [
            residual(sum(ai**i * Q[i] for i in range(1, m)) + 0j, sum(ai**i * P[i] for i in range(1, m + 1)) + 0j)
            for ai in a
        ]
        coef = sum(v * ai ** (-m) for v, ai in zip(vals, a)) / K
        assert np.max(np.abs(coef.imag)) <= 1e-13
        return np.real(coef)

    nB = complex(p @ B @ q1)

    def project(R: np.ndarray) -> complex:
        return complex(-(p @ R) / nB)

    def solve(mu: complex, R: np.ndarray, g: complex | None, tag: str) -> np.ndarray:
        if g is None:
            return np.linalg.solve(A - mu * B, R)
        K = np.block([[A - mu * B, (B @ q1)[:, None]], [(p @ B)[None, :], np.zeros((1, 1))]])
        sol = np.linalg.solve(K, np.concatenate([R + g * (B @ q1), [0.0]]))
        assert abs(sol[3]) <= 1e-13 * max(1.0, np.max(np.abs(R)))  # the multiplier: solvable
        return sol[:3]

    hx = expand(LAM, q1, 5, taylor, project, solve)
    s = LAM.real
    w11 = 1.0 / (2 * s - GAMMA)
    w22 = -2.0 * ALPHA.real * w11**2 / (4 * s - GAMMA)
    assert abs(hx.g[3] - ALPHA * w11) <= 1e-13 * abs(ALPHA * w11)
    assert abs(hx.g[5] - ALPHA * w22) <= 1e-13 * abs(ALPHA * w22)
    ew = T @ np.array([0.0, 0.0, 1.0])
    for (j, k), v in hx.q.items():
        want = {(1, 0): q1, (0, 1): np.conj(q1), (1, 1): w11 * ew, (2, 2): w22 * ew}.get((j, k), 0.0 * ew)
        assert np.max(np.abs(v - want)) <= 1e-13 * np.max(np.abs(q1)), (j, k)
    assert sorted(hx.q) == sorted((j, k) for j in range(6) for k in range(6) if 1 <= j + k <= 5)
    assert max(hx.parity.values()) <= 1e-14

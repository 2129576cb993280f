"""Galerkin projections of the FEM pencil on cos/sin modes: the low-mode Ritz
probe and the mode-number scan, which choose where the first shift goes.

For the uniform state, ν', T' ∝ cos nπ(y + ½) and u', v' ∝ sin nπ(y + ½) span,
up to interpolation, the right *and* left eigenvectors of mode n
(docs/physics.md §5), so the projection of the pencil on these vectors has Ritz
values equal to the FEM eigenvalues of mode n to second order in the
interpolation error. The probe projects on all modes k ≤ K of every field at
once (an isolated eigenvalue far right of the shift); the scan projects on the
four vectors of one n at a time, over a coarse geometric grid of n up to the
resolvable maximum, refined by integer golden section (the near-continuum of
leading modes at large gaps). Only a *shift* is taken from these, never a
reported eigenvalue; everything is route 3's own pencil. Why and what was
measured: docs/methods-fem.md.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg
import scipy.sparse as sp

#: golden ratio conjugate, for the integer golden-section search
_INVPHI = (np.sqrt(5.0) - 1.0) / 2.0


@dataclass(frozen=True)
class ScanResult:
    """Largest-real-part Ritz value ``value`` found, at mode number ``n``;
    ``evaluations``: number of 4×4 projections done; ``spacing``: |Re| difference
    to the better neighbour n ± 1 (the local density of the cluster)."""

    value: complex
    n: int
    evaluations: int
    spacing: float


class ModeProjection:
    """Galerkin projections of a bordered, scaled FEM pencil on cos/sin modes:
    ν', T' ∝ cos kπ(y + ½), u', v' ∝ sin kπ(y + ½), zero at the Dirichlet dofs and
    on the border. Shared by the low-mode Ritz probe (:meth:`probe`: all k ≤ K in
    one basis) and the per-mode scan (:meth:`ritz`: the four vectors of one n).

    ``fields``: per field (ν, u, v, T) its dofs in the mixed space and their y
    coordinates; ``dirichlet``: dofs zeroed (u', v' at the walls); ``size``: the
    pencil's dimension (the border entry of every vector is 0).
    """

    def __init__(self, fields: list[tuple[np.ndarray, np.ndarray]], dirichlet: np.ndarray, size: int):
        self.fields = fields
        self.dirichlet = dirichlet
        self.size = int(size)
        self._probe_basis: np.ndarray | None = None

    def column(self, c: int, k: int) -> np.ndarray:
        """Field c's mode-k vector (not normalised)."""
        dofs, y = self.fields[c]
        v = np.zeros(self.size)
        arg = k * np.pi * (y + 0.5)
        v[dofs] = np.sin(arg) if c in (1, 2) else np.cos(arg)
        v[self.dirichlet] = 0.0
        return v

    def basis(self, n: int) -> np.ndarray:
        """The four normalised single-field vectors of mode n (size × 4)."""
        V = np.column_stack([self.column(c, n) for c in range(4)])
        V /= np.linalg.norm(V, axis=0)
        return V

    def ritz(self, Ab: sp.csr_matrix, Bb: sp.csr_matrix, n: int) -> complex:
        """Ritz value of largest real part of mode n (−inf if degenerate)."""
        w = ritz_values(Ab, Bb, self.basis(n))
        return complex(w[np.argmax(w.real)]) if w.size else complex(-np.inf)

    def probe(self, Ab: sp.csr_matrix, Bb: sp.csr_matrix, modes: int) -> float:
        """Largest real part of the pencil projected on all modes k ≤ ``modes`` of
        every field (T also k = 0): the low-mode Ritz probe (docs/methods-fem.md).
        Its basis holds the uniform state's low eigenvectors up to interpolation,
        so for it these Ritz values are close to exact; for other base states
        they are estimates."""
        V = self._probe_basis
        if V is None:
            cols = []
            for c in range(4):
                for k in range(0, modes + 1) if c == 3 else range(1, modes + 1):
                    v = self.column(c, k)
                    cols.append(v / np.linalg.norm(v))
            V = self._probe_basis = np.column_stack(cols)
        w = ritz_values(Ab, Bb, V)
        return float(w.real.max()) if w.size else -np.inf

    def scan(
        self, Ab: sp.csr_matrix, Bb: sp.csr_matrix, n_max: int, ratio: float = 1.15, refine: int = 2
    ) -> ScanResult:
        """Largest real part over n = 1 … ``n_max``: every n ≤ 8 and a geometric
        grid of ``ratio`` beyond, then the ``refine`` best local maxima of the
        grid refined by golden section on the integers between their neighbours."""
        cache: dict[int, complex] = {}

        def f(n: int) -> complex:
            if n not in cache:
                cache[n] = self.ritz(Ab, Bb, n)
            return cache[n]

        n_max = max(1, int(n_max))
        grid = sorted(
            set(range(1, min(8, n_max) + 1))
            | set(
                int(round(x))
                for x in np.geomspace(8, n_max, max(2, int(np.log(max(n_max / 8, 1.0)) / np.log(ratio)) + 2))
                if 1 <= round(x) <= n_max
            )
        )
        vals = np.array([f(n).real for n in grid])
        # local maxima of the sampled curve, best first
        peaks = [
            i
            for i in range(len(grid))
            if (i == 0 or vals[i] >= vals[i - 1]) and (i == len(grid) - 1 or vals[i] >= vals[i + 1])
        ]
        peaks.sort(key=lambda i: -vals[i])
        for i in peaks[: max(1, refine)]:
            lo = grid[i - 1] if i > 0 else grid[i]
            hi = grid[i + 1] if i < len(grid) - 1 else grid[i]
            _golden_max(lambda n: f(n).real, lo, hi)
        n_best = max(cache, key=lambda n: cache[n].real)
        nb = [cache.get(k, f(k)) for k in (n_best - 1, n_best + 1) if 1 <= k <= n_max]
        spacing = min((abs(cache[n_best].real - z.real) for z in nb), default=np.inf)
        return ScanResult(cache[n_best], n_best, len(cache), float(spacing))


def ritz_values(Ab: sp.csr_matrix, Bb: sp.csr_matrix, V: np.ndarray) -> np.ndarray:
    """Finite Ritz values of the pencil (Ab, Bb) on the columns of V (dense QZ of
    the projection; empty if degenerate)."""
    try:
        w = scipy.linalg.eigvals(V.T @ (Ab @ V), V.T @ (Bb @ V), check_finite=False)
    except (ValueError, np.linalg.LinAlgError):  # pragma: no cover - degenerate projection
        return np.empty(0, dtype=complex)
    return w[np.isfinite(w) & (np.abs(w) < 1e12)]


def _golden_max(g: Callable[[int], float], lo: int, hi: int) -> int:
    """Integer maximiser of g on [lo, hi] by golden section (unimodal assumed),
    finishing with every integer of the last bracket (≤ 4)."""
    a, b = int(lo), int(hi)
    while b - a > 3:
        c = int(round(b - _INVPHI * (b - a)))
        d = int(round(a + _INVPHI * (b - a)))
        if c == d:
            d = c + 1
        if g(c) >= g(d):
            b = d
        else:
            a = c
    return max(range(a, b + 1), key=g)


def projection_for(layout: Any, size: int) -> ModeProjection:
    """The :class:`ModeProjection` of a :class:`~fem_band.spectra.fem.spaces.Layout`
    for a pencil of ``size`` rows."""
    return ModeProjection(list(zip(layout.dofs, layout.coords)), layout.dirichlet, size)


#: the per-mode scan is the projection's ``scan``
ModeScan = ModeProjection

__all__ = ["ModeProjection", "ModeScan", "ScanResult", "projection_for", "ritz_values"]

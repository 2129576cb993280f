"""Mode-number scan of the FEM pencil: where to put the first shift at large gaps.

Why: at large H the leading eigenvalues of uniform shear form a near-continuum
(mode numbers n* in the hundreds or thousands, neighbours ~1e-8 … 1e-10 apart)
far left of the default shift. Shift-and-invert maps that cluster onto nearly
equal transformed values and Krylov–Schur does not converge (measured: > 100 s
without a converged pair at H = 1e4). With a shift just right of the cluster's
top it converges in a few restarts.

What: for the uniform state, ν', T' ∝ cos nπ(y + ½) and u', v' ∝ sin nπ(y + ½)
span, up to interpolation, the right *and* left eigenvectors of mode n (docs/physics.md
§5), so the 4×4 Galerkin projection of the FEM pencil on these four single-field
vectors has Ritz values equal to the FEM eigenvalues of mode n to second order
in the interpolation error (measured 1e-12 … 1e-15 relative at 3302 cells).
A coarse geometric scan over n ≤ the resolvable maximum, then an integer
golden-section refinement around the best local maxima, gives the largest real
part. Only a *shift* is taken from this, never a reported eigenvalue: SLEPc
still computes the eigenpairs, and the re-targeting and a-posteriori checks of
:meth:`StabilitySolver.solve` still apply. Everything is route 3's own pencil
(no analytical or Chebyshev input).

Cost: per mode number one sparse product of each matrix with 4 vectors (no
dense n × many basis is formed), ~20 ms at 76 000 dofs.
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


class ModeScan:
    """Per-mode 4×4 Galerkin projections of a bordered, scaled FEM pencil.

    ``fields``: per field (ν, u, v, T) its dofs in the mixed space and their y
    coordinates; ``dirichlet``: dofs zeroed (u', v' at the walls); ``size``: the
    bordered dimension (the border entry of every probe vector is 0).
    """

    def __init__(self, fields: list[tuple[np.ndarray, np.ndarray]], dirichlet: np.ndarray, size: int):
        self.fields = fields
        self.dirichlet = dirichlet
        self.size = int(size)

    def basis(self, n: int) -> np.ndarray:
        """The four normalised single-field vectors of mode n (size × 4)."""
        V = np.zeros((self.size, 4))
        for c, (dofs, y) in enumerate(self.fields):
            arg = n * np.pi * (y + 0.5)
            V[dofs, c] = np.sin(arg) if c in (1, 2) else np.cos(arg)
        V[self.dirichlet] = 0.0
        V /= np.linalg.norm(V, axis=0)
        return V

    def ritz(self, Ab: sp.csr_matrix, Bb: sp.csr_matrix, n: int) -> complex:
        """Ritz value of largest real part of mode n (−inf if degenerate)."""
        V = self.basis(n)
        try:
            w = scipy.linalg.eigvals(V.T @ (Ab @ V), V.T @ (Bb @ V), check_finite=False)
        except (ValueError, np.linalg.LinAlgError):  # pragma: no cover - degenerate projection
            return complex(-np.inf)
        w = w[np.isfinite(w) & (np.abs(w) < 1e12)]
        return complex(w[np.argmax(w.real)]) if w.size else complex(-np.inf)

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


def mode_scan_for(solver: Any) -> ModeScan:
    """The :class:`ModeScan` of a :class:`~fem_band.spectra.fem.eigen.StabilitySolver`'s space."""
    n = solver.V.dofmap.index_map.size_local * solver.V.dofmap.index_map_bs
    size = n + 1 if solver.settings.mass_constraint else n
    return ModeScan([(dofs, xc) for (_, dofs), xc in zip(solver._sub, solver._coords)], solver._dirichlet, size)


__all__ = ["ModeScan", "ScanResult", "mode_scan_for"]

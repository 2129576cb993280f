"""What an eigenvector is: its dominant mode number (the label), its fields for
output, and whether it is resolved at all (the artefact check).

All three read the eigenvector in the H-free scaled unknowns (divided by the
pencil's column scale), where a field below 1e-8 of the largest is rounding
noise (e.g. ν', u', v' of the n = 0 temperature mode) and is left out.
"""

from __future__ import annotations

from typing import Any

import basix
import numpy as np

from fem_band.spectra.fem.spaces import FIELDS, Layout
from fem_band.spectra.result import dominant_mode_number, dominant_mode_number_fft, mode_basis

#: mode labels project on a dense (nmax + 1) × nodes Fourier basis up to this many
#: entries (2 × 8 MB), beyond it on the DCT/DST of the resampled fields
LABEL_BASIS_ENTRIES = 1_000_000
#: a field smaller than this fraction of the largest is rounding noise
NOISE = 1e-8


def _tail_operator(degree: int) -> np.ndarray | None:
    """Cell-local I − (interpolate to degree d − 1 and back) on GLL-warped Lagrange
    dof values of degree d (None below degree 2)."""
    if degree < 2:
        return None
    hi, lo = (
        basix.create_element(basix.ElementFamily.P, basix.CellType.interval, k, basix.LagrangeVariant.gll_warped)
        for k in (degree, degree - 1)
    )
    to_lo = np.asarray(hi.tabulate(0, np.asarray(lo.points)))[0, :, :, 0]  # hi dofs -> values at lo nodes
    to_hi = np.asarray(lo.tabulate(0, np.asarray(hi.points)))[0, :, :, 0]  # lo dofs -> values at hi nodes
    return np.asarray(np.eye(degree + 1) - to_hi @ to_lo)


class ModeShapes:
    """Labels, fields and the artefact check of eigenvectors on one space.
    ``nmax``: the largest mode number a label considers (cells·degree/2, ≥ 4);
    ``artefact_tol``: an eigenvector whose part beyond degree p − 1 exceeds this
    fraction of a field is an artefact of the discretisation."""

    def __init__(self, layout: Layout, nmax: int, artefact_tol: float):
        self.layout = layout
        self.nmax = int(nmax)
        self.artefact_tol = float(artefact_tol)
        self._tail = [_tail_operator(d) for d in layout.degrees]
        y = layout.split(np.zeros(layout.size))[1][0]  # the finest node set (u, v, T)
        self._y = y
        self._basis: tuple[np.ndarray, Any] | None = None  # weights, Fourier basis

    def fields(self, x: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Eigenfunction fields, normalised so that max |ν'| = 1 with real ν' there."""
        parts = self.layout.split(x)
        ref = parts[0][1] if np.abs(parts[0][1]).max() > 0 else parts[3][1]
        k = int(np.argmax(np.abs(ref)))
        scale = ref[k]
        out = {}
        for name, (y, f) in zip(FIELDS, parts):
            g = f / scale
            out[name] = (y, g.real if np.allclose(g.imag, 0.0, atol=1e-14) else g)
        return out

    def label(self, x: np.ndarray, col_scale: np.ndarray) -> int | None:
        """Dominant mode number of an eigenvector (field dof values)."""
        xs = x / col_scale
        parts = self.layout.split(x)
        sizes = [np.linalg.norm(xs[d]) for d in self.layout.dofs]
        big = max(sizes)
        # every field on the finest node set; ν by linear interpolation: labels
        # only need the dominant Fourier content
        y = self._y
        wf = {
            name: (f if yf.size == y.size else np.interp(y, yf, f.real) + 1j * np.interp(y, yf, np.imag(f)))
            for name, (yf, f), size in zip(FIELDS, parts, sizes)
            if size > NOISE * big
        }
        if (self.nmax + 1) * y.size > LABEL_BASIS_ENTRIES:  # large mesh: no dense basis
            return dominant_mode_number_fft(y, wf, self.nmax)
        if self._basis is None:  # trapezoid weights and Fourier basis: once
            dy = np.diff(y)
            wts = np.zeros_like(y)
            wts[:-1] += dy / 2
            wts[1:] += dy / 2
            self._basis = (wts, mode_basis(y, self.nmax))
        wts, basis = self._basis
        return dominant_mode_number(y, wts, wf, self.nmax, basis)

    def tails(self, X: np.ndarray, col_scale: np.ndarray) -> np.ndarray:
        """Per eigenvector (columns of X): the largest, over its fields and their real
        and imaginary parts, of the part beyond one degree lower (the cell-local
        interpolation residual) relative to that part: the decay of the highest-degree
        coefficients, which predicts how well the mesh resolves the mode (fields that
        are rounding noise are not judged; 0 where none is)."""
        X = np.atleast_2d(X.T).T
        Xs = X / col_scale[:, None]
        sizes = np.array([np.linalg.norm(Xs[d], axis=0) for d in self.layout.dofs])  # (4, m)
        big = sizes.max(axis=0)
        worst = np.zeros(X.shape[1])
        for c, R in enumerate(self._tail):
            if R is None:
                continue
            cell_dofs = self.layout.cell_dofs[c]
            judged = sizes[c] > NOISE * big
            whole = NOISE * np.sqrt((np.abs(X[self.layout.dofs[c]]) ** 2).sum(axis=0))
            for part in (X.real, X.imag):
                F = part[cell_dofs]  # (cells, d + 1, m)
                res = np.einsum("ab,cbm->cam", R, F)
                rn = np.sqrt((res**2).sum(axis=(0, 1)))
                fn = np.sqrt((F**2).sum(axis=(0, 1)))
                own = judged & (fn > whole)
                ratio = np.divide(rn, fn, out=np.zeros_like(rn), where=own)
                worst = np.maximum(worst, ratio)
        return worst

    def artefacts(self, X: np.ndarray, col_scale: np.ndarray) -> np.ndarray:
        """Per eigenvector (columns of X): True when it is not resolved at this mesh
        and degree, i.e. some field's part beyond one degree lower (:meth:`tails`)
        exceeds ``artefact_tol`` of that field."""
        X = np.atleast_2d(X.T).T
        if self.artefact_tol == np.inf:  # the check switched off (a caller that wants the discrete pairs as they are)
            return np.zeros(X.shape[1], dtype=bool)
        return np.asarray(self.tails(X, col_scale) > self.artefact_tol)


__all__ = ["LABEL_BASIS_ENTRIES", "ModeShapes"]

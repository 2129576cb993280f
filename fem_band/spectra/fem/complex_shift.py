"""Shift-and-invert at a complex shift σ = α + iβ in real arithmetic.

Why: a travelling-wave leader ω* (|Im ω*| ≫ its distance to the next modes)
cannot be brought near any *real* shift: a real σ just right of Re ω* is nearer
the slow stationary modes near 0 than to ω*, and a σ far right maps the whole
near-continuum of large-gap modes onto one cluster. The PETSc build is real,
so the complex pencil (A − σB, B) is solved in its real form of twice the size:

    K = [[A − αB,  βB], [−βB, A − αB]],   B₂ = diag(B, B),

whose eigenvalues are {ω − σ} ∪ {ω − σ̄} over the eigenvalues ω of (A, B)
(the real form of a complex matrix has its spectrum and its conjugate; the
spectrum of the real pencil is closed under conjugation). With shift-and-invert
at 0 SLEPc returns those λ nearest 0, i.e. the ω nearest σ (and nearest σ̄).
An eigenvector [w₁; w₂] of K is [z; −iz] for λ = ω − σ, (A − ωB) z = 0, and
[z̄; iz̄] for λ = ω − σ̄ with ω's eigenvector z̄: so z = (w₁ + iw₂)/2 resp.
(w₁ − iw₂)/2, whichever is not zero, tells ω = σ + λ from ω = σ̄ + λ; a real
λ (ω on the line Im ω = Im σ) has a real vector [2 Re z; 2 Im z] that gives
both ω = σ + λ and its conjugate.
Only the shift comes from the caller (route 3's own mode scan); the
eigenpairs are SLEPc's (:func:`fem_band.spectra.fem.sinvert.solve_complex_shift`).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


def real_form(Ab: sp.csr_matrix, Bb: sp.csr_matrix, sigma: complex) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """(K, B₂) of the module docstring for the bordered pencil (Ab, Bb)."""
    a, b = float(sigma.real), float(sigma.imag)
    D = (Ab - a * Bb).tocsr()
    K = sp.bmat([[D, b * Bb], [-b * Bb, D]], format="csr")
    B2 = sp.block_diag([Bb, Bb], format="csr")
    return K, B2


def decode(lam: complex, w: np.ndarray, sigma: complex) -> list[tuple[complex, np.ndarray]]:
    """The eigenpairs (ω, z) of the pencil that an eigenpair (λ, [w₁; w₂]) of the
    real form at σ stands for (module docstring): z = (w₁ ± iw₂)/2, whichever is
    not zero; a real λ gives both ω = σ + λ and its conjugate."""
    n = w.size // 2
    w1, w2 = w[:n], w[n:]
    zp, zm = (w1 + 1j * w2) / 2, (w1 - 1j * w2) / 2
    if lam.imag == 0.0:
        # a real λ (ω − σ real to rounding, i.e. ω on the shift's line): its real
        # vector is [2 Re z; 2 Im z], both ω = σ + λ (z) and its conjugate σ̄ + λ (z̄)
        return [(complex(sigma + lam), zp), (complex(np.conj(sigma) + lam), zm)]
    if np.linalg.norm(zp) >= np.linalg.norm(zm):
        return [(complex(sigma + lam), zp)]
    return [(complex(np.conj(sigma) + lam), zm)]


__all__ = ["decode", "real_form"]

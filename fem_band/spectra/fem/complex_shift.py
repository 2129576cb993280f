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
eigenpairs are SLEPc's.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from fem_band.core.compat import PETSc, SLEPc, aij_from_scipy
from fem_band.core.errors import ConvergenceError


def real_form(Ab: sp.csr_matrix, Bb: sp.csr_matrix, sigma: complex) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """(K, B₂) of the module docstring for the bordered pencil (Ab, Bb)."""
    a, b = float(sigma.real), float(sigma.imag)
    D = (Ab - a * Bb).tocsr()
    K = sp.bmat([[D, b * Bb], [-b * Bb, D]], format="csr")
    B2 = sp.block_diag([Bb, Bb], format="csr")
    return K, B2


def eigs_complex_shift(
    Ab: sp.csr_matrix,
    Bb: sp.csr_matrix,
    sigma: complex,
    nreq: int,
    *,
    tol: float,
    max_it: int,
    prefix: str,
    v0: np.ndarray | None = None,
    status: dict | None = None,
) -> tuple[list[tuple[complex, np.ndarray]], int]:
    """Eigenpairs (ω, z) of (Ab, Bb) nearest σ (and their conjugates), z of size
    Ab.shape[0] (bordered, scaled unknowns), deduplicated, largest Re first;
    and the number of converged pairs of the real form. ``status`` (if given)
    receives SLEPc's converged ``reason`` and the ``requested`` pair count of
    the real form."""
    n = Ab.shape[0]
    K, B2 = real_form(Ab, Bb, sigma)
    Kp, Bp = aij_from_scipy(K), aij_from_scipy(B2)
    from fem_band.spectra.fem.eigen import shift_invert_eps  # lazy: eigen imports this module in a method

    eps = shift_invert_eps(prefix + "cx_", SLEPc.EPS.Which.TARGET_MAGNITUDE, tol, max_it)
    try:
        eps.setOperators(Kp, Bp)
        eps.setTarget(0.0)
        m = 2 * int(nreq)  # nreq modes near σ, each with its conjugate near σ̄
        eps.setDimensions(m, max(3 * m, m + 32))
        eps.setFromOptions()  # a user's -fem_band_cx_ options win over these, as in eigen
        if v0 is not None:
            v = Kp.createVecRight()
            v.setArray(v0[: 2 * n] if v0.size >= 2 * n else np.resize(v0, 2 * n))
            eps.setInitialSpace([v])
        try:
            eps.solve()
        except (PETSc.Error, SystemError) as exc:
            raise ConvergenceError(f"SLEPc/PETSc failed at complex shift {sigma:.6e}: {exc}") from None
        nconv = eps.getConverged()
        if status is not None:
            status.update(reason=int(eps.getConvergedReason()), requested=m)
        vr, vi = Kp.createVecs()
        out: list[tuple[complex, np.ndarray]] = []
        for i in range(nconv):
            lam = complex(eps.getEigenpair(i, vr, vi))
            if not np.isfinite(lam) or abs(lam) > 1e12:
                continue
            w = vr.getArray().copy() + 1j * vi.getArray().copy()
            w1, w2 = w[:n], w[n:]
            zp, zm = (w1 + 1j * w2) / 2, (w1 - 1j * w2) / 2
            if lam.imag == 0.0:
                # a real λ (ω − σ real to rounding, i.e. ω on the shift's line): its
                # real vector is [2 Re z; 2 Im z], both ω = σ + λ (z) and its
                # conjugate σ̄ + λ (z̄) are eigenpairs
                found = [(sigma + lam, zp), (np.conj(sigma) + lam, zm)]
            elif np.linalg.norm(zp) >= np.linalg.norm(zm):
                found = [(sigma + lam, zp)]
            else:
                found = [(np.conj(sigma) + lam, zm)]
            for omega, z in found:
                if not any(abs(omega - q) <= 1e-10 * max(abs(omega), 1e-300) for q, _ in out):
                    out.append((complex(omega), z))
        vr.destroy()
        vi.destroy()
    finally:
        eps.destroy()
        Kp.destroy()
        Bp.destroy()
    out.sort(key=lambda c: (-c[0].real, -c[0].imag))
    return out, nconv


__all__ = ["eigs_complex_shift", "real_form"]

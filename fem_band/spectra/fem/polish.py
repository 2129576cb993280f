"""The polish: two-sided Rayleigh quotients of SLEPc's eigenpairs, the forms
evaluated pointwise.

Why (docs/methods-fem.md): SLEPc's eigenvalue is backward stable for the
*assembled* pencil, whose entries reach the fastest rates r of the
discretisation; an eigenvalue far below r carries a relative rounding error
~eps·r/|ω|, however exact the discretisation. The quotient ω = a(x, y)/b(x, y)
with the right and left eigenvectors is stationary in both (its error is second
order in theirs), and evaluating the two functionals at quadrature points does
not form the large cancelling sums A·x.

The vectors: a few inverse iterations with A − ωB (bordered, scaled; SuperLU,
its transpose for the left vector, real arithmetic for real ω), from x and from
B x. The factorisation is kept banded: dofs in their order along the gap, the
mass-constraint border scaled by :data:`BORDER_SCALE` so that it is never a
pivot.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
import ufl

from fem_band.core.compat import dolfinx
from fem_band.spectra.fem.pencil import Pencil
from fem_band.spectra.result import Mode, kind_of

fem = dolfinx.fem

#: scale of the mass-constraint border in the polish's LU
BORDER_SCALE = 1e-12
#: Polished error over SLEPc's a-priori rounding estimate eps·r/|ω| (measured in
#: docs/methods-fem.md): a polished value whose estimate times this exceeds
#: ``cond_tol`` is flagged "ill-conditioned" even when its last step is still (not moving).
POLISHED_SHARE = 1e-4
#: the start of the one polish warning that is about a value's last digits only (its
#: rounding estimate is large), not about whether it is an eigenvalue or which one leads
ROUNDING_FLAG = "ill-conditioned: polished w = "


def bilinear_value(form: Any, X: Any, Y: Any, x: np.ndarray, y: np.ndarray) -> complex:
    """A compiled functional ``form`` of the real Functions X, Y evaluated at complex
    vectors (X = x, Y = y), by linearity over their real and imaginary parts (the
    PETSc stack is real)."""
    out = 0j
    for xp, cx in ((x.real, 1.0), (x.imag, 1j)):
        if not xp.any():
            continue
        for yp, cy in ((y.real, 1.0), (y.imag, 1j)):
            if not yp.any():
                continue
            X.x.array[:] = xp
            Y.x.array[:] = yp
            out += cx * cy * fem.assemble_scalar(form)
    return complex(out)


@dataclass(frozen=True)
class PolishSettings:
    """``enabled``: polish the reported eigenvalues; ``steps``: inverse iterations
    for the right and left vectors; ``above``: only modes whose a-priori rounding
    estimate eps·r/|ω| exceeds this; ``max_dofs``: no polish on larger pencils
    (memory and time of the banded LU; the a-priori estimate warns instead)."""

    enabled: bool = True
    steps: int = 2
    above: float = 1e-12
    max_dofs: int = 2_000_000


class RayleighQuotient:
    """The forms a(X, Y), b(X, Y) as functionals of two Functions on V, evaluated
    pointwise (not through the assembled matrices)."""

    def __init__(self, a: Any, b: Any, V: Any):
        self._X, self._Y = fem.Function(V), fem.Function(V)
        self._a = fem.form(ufl.action(ufl.action(a, self._X), self._Y))
        self._b = fem.form(ufl.action(ufl.action(b, self._X), self._Y))

    def __call__(self, x: np.ndarray, y: np.ndarray) -> complex:
        """a(x, y) / b(x, y)."""
        return bilinear_value(self._a, self._X, self._Y, x, y) / bilinear_value(self._b, self._X, self._Y, x, y)


def polish(
    w: complex, x: np.ndarray, pencil: Pencil, rq: RayleighQuotient, dirichlet: np.ndarray, steps: int
) -> tuple[complex, np.ndarray, float, float]:
    """Two-sided Rayleigh quotient of one eigenpair (ω, field dof values x).
    Returns (ω_RQ, x, change = |ω_RQ − ω|/|ω|, spread = |ω_RQ − ω_RQ(one step
    fewer)|/|ω|, an a-posteriori measure of how far the quotient still moves);
    spread = inf when A − ωB could not be factorised (not polished)."""
    import scipy.sparse.linalg as spla

    Ab, Bb = pencil.A, pencil.B
    real = w.imag == 0.0
    dtype = float if real else complex
    n = Ab.shape[0]
    m = x.size  # field dofs (n − 1 with the border)
    xs = np.zeros(n, dtype=dtype)
    x0 = x / pencil.col_scale
    if real:  # a real eigenvalue has a real eigenvector up to a phase
        k = int(np.argmax(np.abs(x0)))
        x0 = (x0 * np.conj(x0[k]) / abs(x0[k])).real
    xs[:m] = x0
    lu = None
    B_on_A = pencil.B_on_A
    layout = pencil.pattern.band if B_on_A is not None else None
    perm = None
    # A − ωB can be exactly singular in floating point (a zero pivot); the
    # inverse iteration needs only a shift near ω, so nudge it and retry
    for shift in (w, w * (1.0 + 1e-10), w * (1.0 - 1e-8)):
        s = shift.real if real else shift
        try:
            if layout is not None and B_on_A is not None:
                # one pattern: K = A − sB from the data arrays, rows and columns in
                # the order of the dofs along the gap (border last), where K is
                # banded and SuperLU needs no fill-reducing ordering of its own
                perm, src, indices, indptr, border = layout
                data = (Ab.data - s * B_on_A)[src].astype(dtype)
                # the border scaled far below K's entries: partial pivoting then
                # never takes the border row as pivot (its dense fill made the LU
                # O(n²)); x does not depend on this scale, only the multiplier
                data[border] *= BORDER_SCALE
                # the CSR arrays of Kp are the CSC arrays of Kpᵀ: factorise that
                # without a conversion; trans="T" then solves with Kp itself
                KpT = sp.csc_matrix((data, indices, indptr), shape=Ab.shape[::-1])
                lu = spla.splu(KpT, permc_spec="NATURAL")
            else:
                perm = None
                lu = spla.splu((Ab - s * Bb).astype(dtype).T.tocsc())
            break
        except RuntimeError:
            continue
        except MemoryError:  # the LU's fill beyond the memory (docs/methods-fem.md)
            lu = None
            break
    if lu is None:  # reported as not polished: the caller warns
        return w, x, 0.0, np.inf
    factor = lu

    def solve(b: np.ndarray, trans: str) -> np.ndarray:
        """K z = b (trans "T" on the factor of Kᵀ) or Kᵀ z = b (trans "N")."""
        if perm is None:
            return np.asarray(factor.solve(b, trans=trans))
        z = np.empty_like(b, dtype=np.result_type(b, dtype))
        z[perm] = factor.solve(b[perm], trans=trans)
        return z

    keep = np.ones(m)
    keep[dirichlet] = 0.0
    Bt = Bb.T  # CSC view, no copy
    ys = Bt @ xs
    values = []
    for _ in range(max(1, steps)):
        xs = solve(Bb @ xs, "T")  # K x = B x_old
        xs[m:] = 0.0  # multiplier of a mode with ω ≠ 0
        xs /= np.linalg.norm(xs)
        ys = solve(Bt @ ys, "N")  # Kᵀ y = Bᵀ y_old
        ys /= np.linalg.norm(ys)
        values.append(rq(xs[:m] * pencil.col_scale * keep, ys[:m] * pencil.row_scale * keep))
    new = values[-1]
    if real:
        new = complex(new.real, 0.0)
    scale = max(abs(w), 1e-300)
    change = abs(new - w) / scale
    spread = abs(values[-1] - values[-2]) / scale if len(values) > 1 else np.inf
    return new, xs[:m] * pencil.col_scale, change, spread


def polish_modes(
    cut: list[Mode],
    vecs: dict[int, np.ndarray],
    found: list[complex],
    pencil: Pencil,
    rq: RayleighQuotient,
    dirichlet: np.ndarray,
    settings: PolishSettings,
    cond_tol: float,
    rate_scale: float,
) -> tuple[list[Mode], list[tuple[float, float]], list[str]]:
    """:func:`polish` every reported mode that needs it (a conjugate partner takes
    the conjugate), re-sorted; with (change, spread) per polished mode and the
    warnings. A quotient that moves ω by more than half the distance to the
    nearest other eigenvalue SLEPc found (``found``) may have converged to that
    one: the SLEPc value is kept ("polish rejected"); one that still moves by
    more than ``cond_tol`` between the last two steps is "ill-conditioned".
    ``vecs`` (eigenvectors by id of their Mode) gets the new Modes' entries."""
    cond = pencil.rounding
    out: list[Mode] = []
    stats: list[tuple[float, float]] = []
    warnings: list[str] = []
    done: dict[int, Mode] = {}
    for m in cut:
        w = m.value
        if cond <= settings.above * abs(w):  # already accurate
            out.append(m)
            continue
        partner = next(
            (q for q in done.values() if w.imag != 0.0 and abs(q.value.conjugate() - w) <= 1e-6 * abs(w)), None
        )
        if partner is not None:
            new = Mode(partner.value.conjugate(), None, m.kind)
            vecs[id(new)] = vecs[id(m)]
            out.append(new)
            continue
        others = [abs(q - w) for q in found if q != w and q != w.conjugate()]
        gap = min(others, default=np.inf)
        value, _, change, spread = polish(w, vecs[id(m)], pencil, rq, dirichlet, settings.steps)
        if change * abs(w) > 0.5 * gap or not np.isfinite(value):
            warnings.append(
                f"polish rejected: the Rayleigh quotient moved w = {w:.6e} by "
                f"{change * abs(w):.1e}, beyond half the distance {gap:.1e} to the "
                f"nearest other eigenvalue"
            )
            value = w
        elif not np.isfinite(spread):
            warnings.append(
                f"ill-conditioned: w = {w:.6e} not polished (A − wB exactly singular "
                f"at three nearby shifts, or its LU out of memory); SLEPc's rounding estimate is "
                f"{cond / max(abs(w), 1e-300):.1e}"
            )
        elif spread * abs(w) > max(cond_tol * abs(w), 10.0 * np.finfo(float).eps * rate_scale):
            # relative to |w|, but a movement below rounding of the n = 1 rate is
            # noise: at a neutral point w ~ 1e-17 and "relative" means nothing
            warnings.append(
                f"ill-conditioned: the polished w = {value:.6e} still moves by "
                f"{spread:.1e} (relative) in the last inverse iteration"
            )
        elif POLISHED_SHARE * cond > cond_tol * max(abs(w), 1e-6 * gap):
            # relative to |w|; at a neutral point, relative to a millionth of the
            # distance to the next eigenvalue
            warnings.append(
                f"{ROUNDING_FLAG}{value:.6e}, but SLEPc's rounding "
                f"estimate {cond / max(abs(w), 1e-300):.1e} is so large that the polished value may "
                f"be off by ~{POLISHED_SHARE * cond / max(abs(w), 1e-300):.1e} (relative)"
            )
        stats.append((change, spread))
        new = Mode(value, None, kind_of(value))
        vecs[id(new)] = vecs[id(m)]
        done[id(new)] = new
        out.append(new)
    out.sort(key=lambda q: (-q.value.real, -q.value.imag))
    return out, stats, warnings


def leading_sign_stable(spec: Any) -> bool | None:
    """Whether the leading eigenvalue of a FEM spectrum has a negative real part, where
    that is known: a complete spectrum, or one whose only warnings are the rounding flag
    (:data:`ROUNDING_FLAG`: the polished values' last digits are in doubt, not which
    eigenvalues lead; no hole, nothing missing) with |Re ω| above SLEPc's a-priori
    rounding estimate eps·r itself (the polished error is measured at ~1e-4 of it). Else
    None. Why: a banded state of model A beyond H ≈ 160 (leader −1.6e-4, flagged "may be
    off by 1.4e-8 relative") had no verdict, 59 of the 105 states of the whole branch."""
    if not spec.modes:
        return None
    re = spec.modes[0].value.real
    if spec.complete:
        return bool(re < 0)
    found = spec.converged >= spec.requested or spec.accumulation is not None
    only_rounding = bool(spec.warnings) and all(str(w).startswith(ROUNDING_FLAG) for w in spec.warnings)
    rounding = spec.info.get("rounding")
    if found and spec.holes == 0 and only_rounding and rounding is not None and abs(re) > rounding:
        return bool(re < 0)
    return None


__all__ = [
    "bilinear_value",
    "leading_sign_stable",
    "BORDER_SCALE",
    "POLISHED_SHARE",
    "ROUNDING_FLAG",
    "PolishSettings",
    "RayleighQuotient",
    "polish",
    "polish_modes",
]

"""The time stepper's own linearisation about uniform shear: its eigenpairs near given eigenvalues.

About the uniform state X_u the residual F(U, U̇) of :class:`~fem_band.dynamics.problem.FlowProblem`
linearises to J0 X' + M Ẋ' = 0 with J0 = dF/dU and M = dF/dU̇ (both from the one Jacobian
form: J(a) = J0 + a M at the shifts a = 0 and 1; the wall rows are identity rows of J0 and
zero rows of M, so eigenvectors vanish there). X' = X̂ e^{λt} gives −J0 X̂ = λ M X̂: the
FEM eigen-solver's pencil on the time stepper's mesh (θ' = T'/T0), with no second set of forms.

:func:`stepper_spectrum` finds, for each mode of a labelled reference spectrum of the same
uniform state (the resolution policy's, :func:`~fem_band.dynamics.spaces.resolved_spectrum`),
the stepper's eigenpair by inverse iteration shifted to the reference eigenvalue: (−J0 − σM)
is factorised once (scipy's sparse LU) and iterated to a residual
‖(J0 + λM) X̂‖ ≤ :data:`RESIDUAL_TOL` ‖|J0| |X̂| + |λ| |M| |X̂|‖ (the rounding scale of the
product: X̂ lies near the null space of J0 + λM, so ‖J0 X̂‖ itself is small). It is the same
mode when its eigenvalue lies nearer the reference's than :data:`NEAREST_SHARE` of the distance to any other reference
eigenvalue, and its density part matches the reference's (correlation ≥ :data:`SHAPE_MATCH`,
where the reference has vectors; the temperature part for a pure temperature mode, whose
density part is rounding); otherwise an error says which check failed (an
:class:`~fem_band.core.errors.InputError` naming the mesh and degree; no other method is tried).

Why: building the FEM eigen-solver on the stepper's mesh (UFL processing of the pencil's and
the polish's forms) was a third of ``evolve``'s run at A ν̄ 0.5, H 50 (docs/measurements.md).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse.linalg as spla

from fem_band.core.errors import ConvergenceError, InputError
from fem_band.dynamics.problem import FlowProblem
from fem_band.spectra.result import Mode, Spectrum, kind_of

#: inverse iteration stops at ‖(J0 + λM)x‖ ≤ RESIDUAL_TOL ‖|J0| |x| + |λ| |M| |x|‖
RESIDUAL_TOL = 1e-11
#: at most this many inverse iterations per mode
MAX_ITERATIONS = 100
#: the stepper's eigenvalue must lie within this share of the distance from the reference
#: eigenvalue to the nearest other one
NEAREST_SHARE = 0.1
#: a density part below this share of the eigenvector's largest field is rounding
NOISE = 1e-8
#: least |correlation| of the density parts of the stepper's and the reference eigenvector
SHAPE_MATCH = 0.99


class Linearisation:
    """J0 and M of one problem at uniform shear (assembled once)."""

    def __init__(self, pb: FlowProblem):
        self.pb = pb
        xu = pb.uniform_vector()
        zero = np.zeros(pb.size)
        self.J0 = pb.jacobian(xu, zero, 0.0).tocsc(copy=True)
        self.M = (pb.jacobian(xu, zero, 1.0).tocsc(copy=True) - self.J0).tocsc()
        self._absJ0, self._absM = abs(self.J0), abs(self.M)  # the residual's rounding scale

    def eigenpair(self, sigma: complex) -> tuple[complex, np.ndarray]:
        """(λ, X̂) nearest σ by inverse iteration (see the module docstring)."""
        real = complex(sigma).imag == 0.0
        s = complex(sigma).real if real else complex(sigma)
        K = (-self.J0 - s * self.M).tocsc()
        lu = spla.splu(K if real else K.astype(complex))
        rng = np.random.default_rng(0)
        x = rng.standard_normal(self.pb.size)
        x = x if real else x + 1j * rng.standard_normal(self.pb.size)
        x[self.pb.wall_dofs] = 0.0
        x /= np.linalg.norm(x)
        lam: complex = complex(s)
        for _ in range(MAX_ITERATIONS):
            y = lu.solve(self.M @ x)
            mu = np.vdot(x, y) / np.vdot(x, x)
            if mu == 0 or not np.all(np.isfinite(y)):
                break
            lam = complex(s + 1.0 / mu)
            x = y / np.linalg.norm(y)
            res = np.linalg.norm(self.J0 @ x + lam * (self.M @ x))
            size = np.linalg.norm(self._absJ0 @ np.abs(x) + abs(lam) * (self._absM @ np.abs(x)))
            if res <= RESIDUAL_TOL * size:
                return (lam.real + 0j if real else lam), x
        raise ConvergenceError(
            f"inverse iteration of the time stepper's linearisation at {complex(sigma):.6g} did not converge "
            f"in {MAX_ITERATIONS} iterations"
        )

    def fields(self, x: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """An eigenvector as the eigen-solver gives it: per field (ascending y, values), T' = T0 θ',
        normalised so that max |ν'| = 1 with ν' real there (T' where ν' vanishes)."""
        pb = self.pb
        parts = {name: (pb.field(x.real, i)[0], pb.field(x.real, i)[1] + 1j * pb.field(x.imag, i)[1])
                 for name, i in (("nu", 0), ("u", 1), ("v", 2), ("T", 3))}  # fmt: skip
        parts["T"] = (parts["T"][0], parts["T"][1] * pb.uniform.T0)
        # ν' of a pure temperature mode (n = 0) is rounding: then T' is the reference
        big = max(np.abs(x[d]).max() for _, d in pb.sub)
        ref = parts["nu"][1] if np.abs(x[pb.nu_dofs()]).max() > NOISE * big else parts["T"][1]
        scale = ref[int(np.argmax(np.abs(ref)))]
        out = {}
        for name, (y, f) in parts.items():
            g = f / scale
            out[name] = (y, g.real if np.allclose(g.imag, 0.0, atol=1e-14) else g)
        return out


def _correlation(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]) -> float:
    """|⟨a, b⟩| / (|a| |b|) of two profiles, b interpolated onto a's nodes."""
    ya, fa = a
    yb, fb = b
    fb = np.asarray(fb, dtype=complex)
    gb = np.interp(ya, yb, fb.real) + 1j * np.interp(ya, yb, fb.imag)
    fa = np.asarray(fa, dtype=complex)
    na, nb = np.linalg.norm(fa), np.linalg.norm(gb)
    return float(abs(np.vdot(fa, gb)) / (na * nb)) if na > 0 and nb > 0 else 0.0


def _shape_field(vector: dict[str, tuple[np.ndarray, np.ndarray]]) -> str | None:
    """The field whose profiles identify a reference mode: ν', unless it is rounding
    (below :data:`NOISE` of the largest field, a pure temperature mode n = 0, whose ν' the
    eigen-solver normalises to 1 all the same): then T'; None when both vanish."""
    big = {k: float(np.abs(np.asarray(vector[k][1])).max()) for k in ("nu", "T") if k in vector}
    top = max(float(np.abs(np.asarray(f)).max()) for _, f in vector.values())
    if big.get("nu", 0.0) > NOISE * top:
        return "nu"
    return "T" if big.get("T", 0.0) > 0 else None


def stepper_spectrum(pb: FlowProblem, reference: Spectrum, only: set[int] | None = None) -> Spectrum:
    """The stepper's eigenpairs of the reference's modes (those of index in ``only``; None: all),
    labelled as there (module docstring). A mode the checks do not confirm is an
    :class:`~fem_band.core.errors.InputError` naming the mesh and degree."""
    lin = Linearisation(pb)
    values = [m.value for m in reference.modes]
    modes: list[Mode] = []
    for k, m in enumerate(reference.modes):
        if only is not None and k not in only:
            continue
        lam, x = lin.eigenpair(m.value)
        others = [abs(v - m.value) for j, v in enumerate(values) if j != k]
        gap = min(others) if others else np.inf
        if not abs(lam - m.value) <= NEAREST_SHARE * gap:
            raise InputError(
                f"mesh = {pb.mesh_name!r} at degree = {pb.degree} does not resolve mode {m.n} of uniform shear: "
                f"the time stepper's eigenvalue {lam:.6g} is not within {NEAREST_SHARE:g} of the distance "
                f"{gap:.3g} to the next one of the reference's {m.value:.6g} (use a finer --mesh or --degree)"
            )
        vec = lin.fields(x)
        part = _shape_field(m.vector) if m.vector is not None else None
        if m.vector is not None and part is not None:
            c = _correlation(vec[part], m.vector[part])
            if c < SHAPE_MATCH:
                what = "density" if part == "nu" else "temperature"
                raise InputError(
                    f"mesh = {pb.mesh_name!r} at degree = {pb.degree} does not resolve mode {m.n} of uniform "
                    f"shear: the time stepper's eigenvector near {m.value:.6g} has a {what} profile correlating "
                    f"{c:.4f} < {SHAPE_MATCH} with the reference's (use a finer --mesh or --degree)"
                )
        modes.append(Mode(lam, m.n, kind_of(lam), vec))
    modes.sort(key=lambda md: -md.value.real)
    info = {
        "route": "the time stepper's linearisation, inverse iteration at the reference's eigenvalues",
        "reference_cells": reference.info.get("cells"),
        "reference_degree": reference.info.get("degree"),
    }
    return Spectrum("fem", modes, reference.requested, info=info)


__all__ = ["Linearisation", "stepper_spectrum"]

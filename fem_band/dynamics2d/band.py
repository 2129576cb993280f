"""The banded base of a 2D run, ``--base band:N[:SIGN]``: the ``band`` solver's steady state,
solved on the strip's own y nodes and degree.

The banded solver (:func:`fem_band.banded.api.banded_state`, the state of ``fem-band band
--mode N --sign SIGN`` on its own mesh and degree) picks the branch. Its fields interpolated onto
the time stepper's y nodes are not a steady state of the time stepper's discretisation (other
unknowns, ν ∈ P_{p−1}, another mesh): the mismatch relaxes at the start of a run, and with the TS
tolerances scaled to a small perturbation (``Integrator``) that relaxation alone takes hundreds
of tiny steps (measured: a band CSV as ``file:`` base at H 150, uniform8 Q4, steps of 4e-4 to
0.18 over t ≤ 40, docs/dynamics2d.md). So the interpolant is the start of Newton's method on
the 1D time stepper's steady equations F(x, 0) = 0 on the strip's y nodes and degree, which
extended constantly in x is the 2D strip's x-invariant steady state (the tensor-product space
contains the 1D one and the x-terms vanish on it).

Those equations are singular by one: the ν rows sum (test function q = 1) to d/dt ∫ν, zero at
any steady state, and the steady states form a family in the mass. Newton solves the bordered
system [[J, c], [wᵀ, 0]] [δx; λ] = [−F; ν̄ − w·x] with w the mass weights and c the indicator
of the ν rows (not in the range of J, since the q = 1 combination annihilates that range), so
the mass is ν̄ exactly and λ → 0. No fallback: a Newton that does not converge is a
:class:`~fem_band.core.errors.ConvergenceError`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from fem_band.core.errors import ConvergenceError, InputError
from fem_band.dynamics.problem import FlowProblem

#: the largest band number N of ``band:N`` (that of ``fem-band band --mode``)
MAX_BAND = 100
#: Newton on the 1D steady equations: at most this many iterations, stopped at max |δx| below
NEWTON_ITERATIONS = 30
NEWTON_STEP = 1e-12
#: ... or at its rounding floor: a step at most this that no longer halves. Near H_N the bordered
#: Jacobian is near-singular (condition ~1e10 at A ν̄ 0.5 H 37.21, 0.004 above H_1), and the steps
#: stagnate at ~1e-10 once quadratic convergence has reached rounding × condition
NEWTON_FLOOR = 1e-8
#: evaluation points per cell of the banded state's mesh for the interpolant (the start only)
PER_CELL = 24
#: a state whose ν range (max − min) is at most this is the uniform shear, not a band. Near H_N the
#: band's range grows as C √(H − H_N) (model A, ν̄ 0.5: C ≈ 0.13): 1e-9 is a band within
#: ≈ 1e-16 of H_N, below the rounding of H itself; the uniform states met are ranges of 1e-11 to 1e-12
UNIFORM_RANGE = 1e-9


@dataclass(frozen=True)
class BandSpec:
    n: int
    sign: int


def parse_band(text: str) -> BandSpec | None:
    """``band:N[:SIGN]`` → (N, SIGN); None for another base; InputError for a bad N or SIGN."""
    if not text.startswith("band:"):
        return None
    m = re.fullmatch(r"band:([0-9]+)(?::([+-]?1))?", text)  # [0-9]: \d takes any Unicode digit
    if not m or not 1 <= int(m.group(1)) <= MAX_BAND:
        raise InputError(
            f"base = {text!r}: band:N[:SIGN] needs N an integer in [1, {MAX_BAND}] (the band number) and SIGN 1 or -1"
        )
    return BandSpec(int(m.group(1)), int(m.group(2) or 1))


@dataclass(frozen=True)
class SteadyBand:
    """The 1D steady state ``x`` on the time stepper's mesh and the numbers that say where it came from."""

    x: np.ndarray
    n: int
    sign: int
    beta_d_band: float  #: the banded solver's β_d on its own mesh
    nu_min_band: float
    nu_max_band: float
    band_cells: int
    band_degree: int
    beta_d: float  #: β_d of x (∫μu_y / ∫p on the strip's y nodes and degree)
    newton_iterations: int
    residual: float  #: max |F(x, 0)| at the end
    #: max |ν(x) − ν_band| over the ν nodes, ν_band sampled at PER_CELL points per cell of its mesh
    #: and interpolated linearly (the discretisation difference plus that sampling's error)
    distance: float

    def summary(self) -> dict[str, object]:
        return {
            "band": self.n,
            "sign": self.sign,
            "beta_d_band_solver": self.beta_d_band,
            "nu_min_band_solver": self.nu_min_band,
            "nu_max_band_solver": self.nu_max_band,
            "band_solver_cells": self.band_cells,
            "band_solver_degree": self.band_degree,
            "beta_d": self.beta_d,
            "newton_iterations": self.newton_iterations,
            "steady_residual": self.residual,
            "nu_distance_to_band_solver": self.distance,
        }


def steady_1d(p1: FlowProblem, x0: np.ndarray) -> tuple[np.ndarray, int, float]:
    """Newton on F(x, 0) = 0 with ∫ν = ν̄ (bordered, module docstring) from x0:
    (x, iterations, max |F|). ConvergenceError if it does not converge."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as sla

    x = x0.copy()
    x[p1.wall_dofs] = p1.wall_values
    zero = np.zeros(p1.size)
    w = p1.mass_weights
    c = np.zeros(p1.size)
    c[p1.nu_dofs()] = 1.0
    step = previous = math.inf
    for it in range(1, NEWTON_ITERATIONS + 1):
        F = p1.residual(x, zero)
        if not np.all(np.isfinite(F)):
            raise ConvergenceError(f"base: Newton on the steady equations left the admissible states (iteration {it})")
        J = p1.jacobian(x, zero, 0.0)
        A = sp.bmat([[J, sp.csr_matrix(c[:, None])], [sp.csr_matrix(w[None, :]), None]], format="csc")
        rhs = np.concatenate([-F, [p1.nu_bar - float(w @ x)]])
        d = sla.spsolve(A, rhs)[: p1.size]
        x = x + d
        step = float(np.max(np.abs(d)))
        if not np.isfinite(step):
            raise ConvergenceError(f"base: Newton on the steady equations is singular (iteration {it})")
        if step <= NEWTON_STEP or (step <= NEWTON_FLOOR and step > 0.5 * previous):
            F = p1.residual(x, zero)
            return x, it, float(np.max(np.abs(F)))
        previous = step
    raise ConvergenceError(
        f"base: Newton on the steady equations did not converge ({NEWTON_ITERATIONS} iterations, last step {step:.2g})"
    )


def band_steady(p1: FlowProblem, spec: BandSpec) -> SteadyBand:
    """The banded state of band ``spec.n``, sign ``spec.sign`` (the ``band`` solver, its own mesh
    and degree), interpolated onto ``p1`` and solved there (module docstring)."""
    from fem_band.banded.api import banded_state

    name = f"base = band:{spec.n}:{spec.sign}"
    try:
        st, _ = banded_state(p1.model, p1.nu_bar, p1.H_value, p1.e_value, mode=spec.n, sign=spec.sign, stability=False)
    except InputError as err:  # e.g. H below H_N: the band solver's own reason, named by the option
        raise InputError(f"{name}: {err}") from None
    except ConvergenceError as err:  # e.g. the branch ends at the density limit before H
        raise ConvergenceError(f"{name}: {err}") from None
    if st.nu_max - st.nu_min <= UNIFORM_RANGE:
        raise ConvergenceError(
            f"{name}: the band solver's state at H = {p1.H_value:g} is the uniform shear "
            f"(nu range {st.nu_max - st.nu_min:.1e} <= {UNIFORM_RANGE:g}), not a band (H too close to H_{spec.n}?)"
        )
    prof = st.profile(PER_CELL)
    y = np.asarray(prof["y"], dtype=float)
    fields = {
        "nu": (y, np.asarray(prof["nu"], dtype=float)),
        "u": (y, np.asarray(prof["u"], dtype=float)),
        "v": (y, 0.0 * y),
        "T": (y, np.asarray(prof["T"], dtype=float)),
    }
    x0 = p1.set_fields(p1.uniform_vector(), fields)
    p1.check_state(x0, name)
    x, it, res = steady_1d(p1, x0)
    p1.check_state(x, name)
    yn, nun = p1.field(x, 0)
    if nun.max() - nun.min() <= UNIFORM_RANGE:
        raise ConvergenceError(
            f"{name}: Newton on the strip's y nodes went from the band solver's band to the uniform shear "
            f"(nu range {nun.max() - nun.min():.1e} <= {UNIFORM_RANGE:g}): no band there on this mesh"
        )
    dist = float(np.max(np.abs(nun - np.interp(yn, y, fields["nu"][1]))))
    disc = st.disc
    return SteadyBand(
        x=x,
        n=spec.n,
        sign=spec.sign,
        beta_d_band=float(st.beta_d),
        nu_min_band=float(st.nu_min),
        nu_max_band=float(st.nu_max),
        band_cells=int(disc.cells),
        band_degree=int(disc.degree),
        beta_d=p1.beta_d(x),
        newton_iterations=it,
        residual=res,
        distance=dist,
    )


__all__ = ["MAX_BAND", "UNIFORM_RANGE", "BandSpec", "SteadyBand", "band_steady", "parse_band", "steady_1d"]

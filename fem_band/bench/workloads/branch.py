"""Banded branch of model A (ν̄ 0.5, e 0.9, mode 1): fem_band against scipy ``solve_bvp``.

Two parts, each timed side by side with its peer in one run:

* **H_1 → 125**: ``banded_branch("A", 0.5, 125, adapt=True, stability=False)`` — the
  bifurcation point (closed form refined by the FEM eigen-solver), the continuation,
  every state with its resolution verdict and every fold located: the same product
  as the peer's (which gives no stability). The time with every state's stability
  solve (the product of ``fem-band branch``) is measured too and stated in the note;
* **whole branch**: the same to ``Hmax`` 1000, which the branch never reaches: it
  ends at H ≈ 378.6, where the dense band's ν_max reaches ν_m(1 − 1e-7)
  (docs/measurements.md §7). ``adapt=True`` because on the default mesh the states
  beyond H ≈ 293 miss the 1e-9 β_d target (the command says "try --adapt").

**The peer** is what a user without fem_band would write: natural-parameter
continuation of the reduced steady BVP (:class:`fem_band.banded.bvp.ReducedODE`, the
numpy constitutive laws, no FEM code) by ``scipy.integrate.solve_bvp``, each solve
started from the previous solution on at most 150 of its nodes (solve_bvp only ever
adds nodes: without the thinning the mesh grows past 10⁵ nodes by H ≈ 200), from a
cosine sketch of the band (amplitude 0.3, uniform P, S) at the state nearest H = 60,
then down to the first state and up to the last. It solves at the H of the FEM's
states, so both routes give the same states (the peer is spared step-size control
and finding the branch's end). Its tolerance is the loosest of 1e-6, 1e-7, 1e-8
whose error meets the floor (the cheapest equally accurate peer); it gives no
stability.

**Accuracy** at 8 states spread over each part (first and last included): the largest
of the relative β_d error and the absolute errors of the wall densities ν(±1/2),
against the FEM state re-solved by Newton on the state's mesh bisected three times
(8× the cells, same degree; mesh convergence: on wall24 the error falls as
2^-(p+1) per bisection, so the reference is 1e-5 of the state's own error or
rounding). Floor: 1e-9, the banded solver's β_d target (adapt.DEFAULT_TOL).

**Tolerances on both sides**: the FEM's verdict tolerance (``tol`` of the β_d change
under uniform refinement, to which ``adapt`` refines) is the loosest of 1e-9 (the
default) and 1e-10 whose error meets the floor, as the peer's is the loosest of its
ladder: on the whole branch the default meets β_d but the dilute-wall density is
1.04e-9 at H ≈ 267 on 24 cells, so 1e-10 is used there.

**Time** is CPU time (see :func:`_best`), best of the bench's repeats.

**Budgets**: the issue's absolute targets (H_1 → 125 in ≤ 0.34 s, the whole branch in
≤ 2 s) as a second Ratio per part whose "peer" is the budget.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from fem_band.bench.ratios import Log, Ratio

MODEL, NU, E, MODE = "A", 0.5, 0.9, 1
PARTS = (("H_1 -> 125", 125.0, 0.34), ("whole branch", 1000.0, 2.0))
FLOOR = 1e-9  #: β_d target of the banded solver (fem_band.banded.adapt.DEFAULT_TOL)
PEER_TOLS = (1e-6, 1e-7, 1e-8)
FEM_TOLS = (1e-9, 1e-10)  #: the verdict's β_d tolerance (adapt refines to it), loosest first
CHECKPOINTS = 8
THIN = 150  #: nodes the peer carries from one solve to the next
TRUTH = (
    "each checked state re-solved on its mesh bisected 3 times (8x cells, same degree; "
    "largest of rel. beta_d error and abs. wall-density errors nu(+-1/2) over 8 states)"
)


def _best(fn: Callable[[], Any], repeats: int) -> tuple[Any, float]:
    """(result, best CPU seconds of ``repeats`` runs). CPU time (``time.process_time``),
    not wall: both routes are single-threaded (one BLAS thread, no subprocess), so on a
    quiet machine the two are the same, while on a shared one wall time measures the
    other jobs (measured: wall 4–8× CPU at load 18, the ratio moving by 2× between runs)."""
    out, best = None, np.inf
    for _ in range(max(1, repeats)):
        t = time.process_time()
        out = fn()
        best = min(best, time.process_time() - t)
    return out, best


# ------------------------------------------------------------------ fem_band
def _fem(Hmax: float, tol: float, stability: bool = False) -> Any:
    from fem_band.banded.api import banded_branch

    return banded_branch(MODEL, NU, Hmax, E, mode=MODE, adapt=True, stability=stability, tol=tol)


def _fem_values(st: Any) -> tuple[float, float, float]:
    S = st.disc.steady
    _, s = S.field(st.z)
    nu = S.nu_of(s[[0, -1]])
    return float(st.beta_d), float(nu[0]), float(nu[1])


def _truth(st: Any) -> tuple[float, float, float]:
    """The state re-solved on its mesh bisected three times (same degree)."""
    from fem_band.banded.adapt import bisect_all, transfer
    from fem_band.banded.discretisation import Discretisation

    disc = st.disc
    fine = Discretisation(disc.model, bisect_all(bisect_all(bisect_all(disc.nodes))), E, disc.degree)
    try:
        S = fine.steady
        S.set_parameters(H=st.H, nu_bar=st.nu_bar)
        z, _ = S.solve(transfer(disc.evaluator, st.z, S))
        _, s = S.field(z)
        nu = S.nu_of(s[[0, -1]])
        return float(np.exp(z[S.N + 1] - z[S.N])), float(nu[0]), float(nu[1])
    finally:
        fine.release()


# ---------------------------------------------------------------------- peer
class _Peer:
    """Natural-parameter continuation of the reduced BVP by solve_bvp at given gaps."""

    def __init__(self, tol: float):
        from fem_band.physics.models import get_model

        self.model = get_model(MODEL)
        self.tol = float(tol)

    def _solve(self, H: float, x: np.ndarray, Y: np.ndarray, p: np.ndarray) -> Any:
        from scipy.integrate import solve_bvp

        from fem_band.banded.bvp import ReducedODE

        ode = ReducedODE(self.model, NU, H, E)
        r = solve_bvp(ode.rhs, ode.bc, x, Y, p=p, tol=self.tol, bc_tol=self.tol, max_nodes=100000)
        if not r.success:
            raise RuntimeError(f"solve_bvp (tol {self.tol:g}) failed at H = {H:g}: {r.message}")
        return r

    def _sketch(self, H: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        from fem_band.banded.bvp import ReducedODE
        from fem_band.physics.uniform import UniformState

        y = np.linspace(-0.5, 0.5, 41)
        k = np.pi * (y + 0.5)
        a = 0.3
        u0 = UniformState(self.model, NU, H, E)
        P = float(self.model.f1(NU, E)) * u0.T0
        S = float(self.model.f2(NU, E)) * np.sqrt(u0.T0) / H
        ode = ReducedODE(self.model, NU, H, E)
        nu, nu_y = NU + a * np.cos(k), -a * np.pi * np.sin(k)
        m = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(y) * (nu[1:] + nu[:-1]))])
        m *= NU / m[-1]
        return y, np.vstack([ode.s_of(nu), ode.flux(nu, nu_y, P), y, m]), np.log([P, S])

    @staticmethod
    def _thin(r: Any) -> tuple[np.ndarray, np.ndarray]:
        x = r.x
        if x.size > THIN:
            step = -(-x.size // THIN)
            x = np.concatenate([x[:-1:step], x[-1:]])
        return x, r.sol(x)

    def branch(self, Hs: np.ndarray) -> list[tuple[float, float, float]]:
        """(β_d, ν(−1/2), ν(1/2)) at every gap of ``Hs`` (ascending)."""
        nu_lim = float(self.model.nu_limit)
        i0 = int(np.argmin(np.abs(Hs - 60.0)))
        sols: list[Any] = [None] * Hs.size
        sols[i0] = r = self._solve(float(Hs[i0]), *self._sketch(float(Hs[i0])))
        amp = float(np.ptp(nu_lim / (1.0 + np.exp(-r.y[0]))))
        if amp < 0.1:
            raise RuntimeError(f"the peer's sketch at H = {Hs[i0]:g} converged to the uniform state")
        for order in (range(i0 - 1, -1, -1), range(i0 + 1, Hs.size)):
            prev = sols[i0]
            for i in order:
                prev = sols[i] = self._solve(float(Hs[i]), *self._thin(prev), prev.p)
        out = []
        for r in sols:
            nu = nu_lim / (1.0 + np.exp(-r.y[0][[0, -1]]))
            out.append((float(np.exp(r.p[1] - r.p[0])), float(nu[0]), float(nu[1])))
        return out


def _peer_branch(tol: float, Hs: np.ndarray) -> list[tuple[float, float, float]]:
    return _Peer(tol).branch(Hs)


# ------------------------------------------------------------------- measure
def _errors(values: list[tuple[float, float, float]], truth: list[tuple[float, float, float]]) -> tuple[float, float]:
    """(largest relative β_d error, largest absolute wall-density error)."""
    v, t = np.asarray(values), np.asarray(truth)
    return float(np.max(np.abs(v[:, 0] - t[:, 0]) / t[:, 0])), float(np.max(np.abs(v[:, 1:] - t[:, 1:])))


def measure(quick: bool, repeats: int, log: Log) -> list[Ratio]:
    reps = 1 if quick else max(1, repeats)
    for tol in FEM_TOLS:
        _fem(40.0, tol)  # forms compiled and problems made: every timed run below is warm
    out: list[Ratio] = []
    for name, Hmax, budget in PARTS:
        for ftol in FEM_TOLS:
            br, t_fem = _best(functools.partial(_fem, Hmax, ftol), reps)
            states = br.states
            Hs = np.array([s.H for s in states])
            idx = np.unique(np.linspace(0, len(states) - 1, CHECKPOINTS).round().astype(int))
            truth = [_truth(states[i]) for i in idx]
            fem_b, fem_w = _errors([_fem_values(states[i]) for i in idx], truth)
            fem_err = max(fem_b, fem_w)
            steps, its = br.steps, sum(br.newton_iterations)
            log(
                f"bench: branch {name}: fem_band (verdict tol {ftol:g}) {t_fem:.3f} s CPU, {len(states)} states "
                f"to H = {Hs[-1]:.6g} ({br.stopped[:40]}), {steps} steps, {its} Newton iterations, error beta_d "
                f"{fem_b:.1e}, wall density {fem_w:.1e}"
            )
            if fem_err <= FLOOR:
                break
        _, t_full = _best(functools.partial(_fem, Hmax, ftol, True), 1)
        log(f"bench: branch {name}: fem_band with every state's stability {t_full:.3f} s CPU")
        peer_err, t_peer, tol = np.inf, np.inf, PEER_TOLS[-1]
        for tol in PEER_TOLS:
            vals, t_peer = _best(functools.partial(_peer_branch, tol, Hs), reps)
            peer_b, peer_w = _errors([vals[i] for i in idx], truth)
            peer_err = max(peer_b, peer_w)
            log(
                f"bench: branch {name}: solve_bvp tol {tol:g}: {t_peer:.3f} s, error beta_d {peer_b:.1e}, "
                f"wall density {peer_w:.1e}"
            )
            if peer_err <= FLOOR:
                break
        peer = f"scipy solve_bvp natural continuation, tol {tol:g}, at the {len(states)} FEM gaps"
        note = (
            f"banded_branch(A, 0.5, Hmax {Hmax:g}, adapt, tol {ftol:g}, stability=False), verdict per state: "
            f"{len(states)} states to H = {Hs[-1]:.6g} ({br.stopped[:40]}), {steps} steps, {its} Newton "
            f"iterations; warm (forms compiled); CPU seconds; with every state's stability (fem-band branch) "
            f"{t_full:.2f} s; target {budget:g} s; errors beta_d {fem_b:.1e}, wall density {fem_w:.1e} "
            f"(peer {peer_b:.1e}, {peer_w:.1e})"
        )
        out.append(Ratio(f"branch A {name}", t_fem, fem_err, peer, t_peer, peer_err, 1.0, FLOOR, TRUTH, note))
        out.append(
            Ratio(
                f"branch A {name} (budget)",
                t_fem,
                fem_err,
                f"the issue's target {budget:g} s",
                budget,
                FLOOR,
                1.0,
                FLOOR,
                TRUTH,
                "the absolute target of issue 20 as the peer: met when fem_band takes <= the budget at <= 1e-9",
            )
        )
    return out


__all__ = ["measure"]

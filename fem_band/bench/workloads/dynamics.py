"""Workload "dynamics": ``fem-band evolve`` against a method-of-lines peer (scipy BDF).

The peer is what a user would otherwise write: the same equations of docs/physics.md §1
with ∂/∂x = 0 (strong form of :func:`fem_band.physics.forms.residual`), on a staggered
finite-volume grid, integrated by scipy's BDF (``scipy.integrate.BDF``, the solver of ``solve_ivp(method="BDF")``:
variable order 1–5, scipy's own step control and Jacobian reuse; stepped by hand so that
the stop is tested at the accepted steps) with an exact banded Jacobian.
It shares no code with the FEM beyond the constitutive model functions f1..f5 (numpy
backend); its initial state is the mode-n eigenvector of its *own* linearisation.

Grid: N equal cells on y ∈ [−1/2, 1/2]; ν and θ = ln T at the cell centres, u and v at
the faces (walls at faces: u = ±1/2, v = 0 there; no unknown). With σ = μ u_y and
Π = p − (ζ + μ) v_y at the centres and the heat flux Q = κ T_y at the faces (κ, ν
averaged to the faces, Q = 0 at the walls):

    ν_t             = −∂_y(ν v)                               (flux form: ∫ν exact)
    ν (u_t + v u_y) =  ∂_y σ
    ν (v_t + v v_y) = −∂_y Π
    ν T (θ_t + v θ_y) = ∂_y Q + μ u_y² − p v_y + (ζ + μ) v_y² − D

second order (central differences; advection central, θ_y = 0 at the walls). Unknowns
interleaved per cell (ν_i, θ_i, u_{i+½}, v_{i+½}): the Jacobian is banded (7 sub- and
super-diagonals) and is formed exactly (to rounding) by complex-step differentiation
with 15 colours — one complex residual on a (dofs, 15) array.

Cases (the issue's dynamics rows), both at e = 0.9:

* ``A-steady``: model A, ν̄ 0.5, H 50, mode 1 at 1e-3 → steady; compared: β_d of the end
  state (goal accuracy 1e-6). Truth: the steady banded solver's n = 1 state at H 50
  (``banded.api.banded_state``, converged to ~1e-14), cross-checked by the peer at 2N.
* ``B-limit``: model B, ν̄ 0.5, H 20, mode 1 at 1e-6 → the density limit; compared: the
  collapse time t_c (ν_max reaches ν_lim (1 − 1e-3); goal accuracy 1e-4 relative).
  Truth: a fine, tight FEM run (wall48, tol 1e-10), cross-checked by the peer at 2N with
  tight tolerances.

Times: ``evolve(..., polish=False, branches=False)`` whole (its eigen-solve, the stepping
and its per-step diagnostics), at its defaults and at its cheapest settings meeting the
target (``Case.fem_cheap``: mesh, degree, tol_nonlinear, from evolve's own convergence
study, as the peer's cells and tolerances are from its), against the peer whole (its
eigen-solve and stepping). Steps of both sides are in the note. For the collapse case
evolve stops at ν_lim (1 − 1e-3) (``Settings.limit_margin``), where the peer stops.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.integrate import BDF
from scipy.optimize import brentq
from scipy.sparse.linalg import eigs

from fem_band.bench.ratios import Log, Ratio
from fem_band.physics.models import NUMPY, get_model

#: sub-/super-diagonals of the peer's Jacobian (unknowns interleaved per cell, 4 per block,
#: each row couples to its own and the two neighbouring blocks)
BAND = 7
#: relative distance from ν_lim that defines the collapse time of case B
COLLAPSE = 1e-3
#: complex-step size (exact derivatives to rounding for analytic residuals)
CSTEP = 1e-30


class FiniteVolumeFlow:
    """The x-invariant flow on N staggered finite volumes: y' = f(y) and its banded Jacobian."""

    def __init__(self, model: str, nu_bar: float, H: float, e: float, cells: int):
        self.model = get_model(model)
        self.nu_bar, self.H, self.e = float(nu_bar), float(H), float(e)
        self.nu_lim = float(self.model.nu_limit)
        self.N = int(cells)
        self.h = 1.0 / self.N
        self.yc = -0.5 + (np.arange(self.N) + 0.5) * self.h
        self.yf = -0.5 + np.arange(self.N + 1) * self.h
        self.size = 4 * self.N - 2
        i = np.arange(self.N)
        self.i_nu, self.i_th = 4 * i, 4 * i + 1
        j = np.arange(1, self.N)
        self.i_u, self.i_v = 4 * (j - 1) + 2, 4 * (j - 1) + 3
        f = self.model.coefficients(np.array([self.nu_bar]), self.e, NUMPY)
        self.T0 = float(f[1][0] / (f[4][0] * self.H**2))  # μ u_y² = D at u_y = 1
        self.colours = 2 * BAND + 1
        self.calls = 0
        self.jacobians = 0

    # ----------------------------------------------------------------- states
    def uniform(self) -> np.ndarray:
        y = np.zeros(self.size)
        y[self.i_nu] = self.nu_bar
        y[self.i_th] = math.log(self.T0)
        y[self.i_u] = self.yf[1:-1]
        return y

    def fields(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(ν, θ at the centres; u, v at all N + 1 faces, walls included)."""
        nu, th = y[self.i_nu], y[self.i_th]
        shape = (1,) + y.shape[1:]
        dt = y.dtype
        u = np.concatenate([np.full(shape, -0.5, dt), y[self.i_u], np.full(shape, 0.5, dt)])
        v = np.concatenate([np.zeros(shape, dt), y[self.i_v], np.zeros(shape, dt)])
        return nu, th, u, v

    def laws(self, nu: Any, T: Any) -> tuple[Any, Any, Any, Any, Any]:
        f1, f2, f3, f4, f5 = self.model.coefficients(nu, self.e, NUMPY)
        sT = np.sqrt(T)
        return f1 * T, f2 * sT / self.H, f3 * sT / self.H, f4 * sT / self.H, self.H * f5 * T * sT

    # ------------------------------------------------------------------- f(y)
    def rhs(self, y: np.ndarray) -> np.ndarray:
        """dy/dt; y of shape (size,) or (size, k) (k states at once), real or complex."""
        self.calls += 1
        h = self.h
        nu, th, u, v = self.fields(y)
        T = np.exp(th)
        p, mu, zeta, kappa, D = self.laws(nu, T)
        uy = (u[1:] - u[:-1]) / h
        vy = (v[1:] - v[:-1]) / h
        sigma = mu * uy
        Pi = p - (zeta + mu) * vy
        nuf = 0.5 * (nu[1:] + nu[:-1])  # interior faces
        out = np.empty(y.shape, dtype=y.dtype)
        # mass
        flux = np.concatenate([np.zeros_like(nu[:1]), nuf * v[1:-1], np.zeros_like(nu[:1])])
        out[self.i_nu] = -(flux[1:] - flux[:-1]) / h
        # momentum at the interior faces
        adv_u = v[1:-1] * (u[2:] - u[:-2]) / (2 * h)
        adv_v = v[1:-1] * (v[2:] - v[:-2]) / (2 * h)
        out[self.i_u] = (sigma[1:] - sigma[:-1]) / (h * nuf) - adv_u
        out[self.i_v] = -(Pi[1:] - Pi[:-1]) / (h * nuf) - adv_v
        # energy (θ = ln T) at the centres
        kf = 0.5 * (kappa[1:] + kappa[:-1])
        Q = np.concatenate([np.zeros_like(nu[:1]), kf * (T[1:] - T[:-1]) / h, np.zeros_like(nu[:1])])
        src = mu * uy**2 - p * vy + (zeta + mu) * vy**2 - D
        thg = np.concatenate([th[:1], th, th[-1:]])  # θ_y = 0 at the walls
        adv_t = 0.5 * (v[1:] + v[:-1]) * (thg[2:] - thg[:-2]) / (2 * h)
        out[self.i_th] = ((Q[1:] - Q[:-1]) / h + src) / (nu * T) - adv_t
        return out

    def jacobian(self, y: np.ndarray) -> sp.csc_matrix:
        """df/dy, banded, exact to rounding: complex steps along 15 colour classes at once."""
        self.jacobians += 1
        n, c = self.size, self.colours
        col = np.arange(n) % c
        Y = np.repeat(y[:, None], c, axis=1).astype(complex)
        Y[np.arange(n), col] += 1j * CSTEP
        dF = self.rhs(Y).imag / CSTEP  # (n, c)
        rows, cols = [], []
        for k in range(-BAND, BAND + 1):
            cc = np.arange(max(0, -k), min(n, n - k))
            rows.append(cc + k)
            cols.append(cc)
        r = np.concatenate(rows)
        cl = np.concatenate(cols)
        return sp.csc_matrix((dF[r, col[cl]], (r, cl)), shape=(n, n))

    # --------------------------------------------------------- diagnostics
    def beta_d(self, y: np.ndarray) -> float:
        nu, th, u, _v = self.fields(y)
        p, mu, *_ = self.laws(nu, np.exp(th))
        return float(np.sum(mu * (u[1:] - u[:-1]) / self.h) / np.sum(p))

    def mass(self, y: np.ndarray) -> float:
        return float(np.sum(y[self.i_nu]) * self.h)

    def mode(self, n: int, nev: int = 8) -> tuple[complex, np.ndarray]:
        """(eigenvalue, real eigenvector) of the linearisation about uniform shear whose ν part
        is closest to cos(nπ(y + ½)), signed so that coefficient is positive, max |ν'| = 1."""
        J = self.jacobian(self.uniform())
        vals, vecs = eigs(J, k=nev, sigma=1e-2, which="LM")
        target = np.cos(n * math.pi * (self.yc + 0.5))
        target /= np.linalg.norm(target)
        score = np.array(
            [abs(np.vdot(target, vecs[self.i_nu, k])) / np.linalg.norm(vecs[self.i_nu, k]) for k in range(vals.size)]
        )
        # several modes (e.g. a wall mode and the bulk mode n) can match cos(nπ(y + ½)) well:
        # of the good matches, the least stable one
        good = np.nonzero(score >= 0.9)[0]
        if not good.size:
            raise RuntimeError(f"no eigenvector near sigma matches mode {n}")
        best = int(good[np.argmax(vals[good].real)])
        vec = vecs[:, best]
        vec = vec / vec[self.i_nu][np.argmax(np.abs(vec[self.i_nu]))]  # max |ν'| = 1, real there
        vec = np.real(vec)
        if np.dot(target, vec[self.i_nu]) < 0:
            vec = -vec
        return complex(vals[best]), vec / np.max(np.abs(vec[self.i_nu]))


@dataclass(frozen=True)
class PeerRun:
    """What one peer run gives: the end (steady or collapse), its time and cost."""

    reason: str
    t: float
    beta_d: float
    nu_max: float
    steps: int
    rhs_calls: int
    jacobians: int
    lu: int
    seconds: float
    mass_error: float


def peer_run(
    model: str,
    nu_bar: float,
    H: float,
    amplitude: float,
    *,
    cells: int,
    rtol: float,
    atol: float,
    stop: str,
    n: int = 1,
    e: float = 0.9,
    steady_tol: float = 1e-9,
    t_end: float = 1e6,
) -> PeerRun:
    """One peer run from uniform shear + amplitude × mode n to ``stop`` ("steady": max |f| ≤
    steady_tol once the perturbation has grown; "collapse": ν_max = ν_lim (1 − COLLAPSE))."""
    t0 = time.perf_counter()
    fv = FiniteVolumeFlow(model, nu_bar, H, e, cells)
    omega, vec = fv.mode(n)
    y0 = fv.uniform() + amplitude * vec
    yu = fv.uniform()
    m0 = fv.mass(y0)
    rate = max(float(omega.real), 0.0)
    level = fv.nu_lim * (1.0 - COLLAPSE)
    # scipy's BDF stepped by hand: the stop is tested at the accepted steps, as evolve does
    # (an event function on the dense output evaluates f at interpolated states, whose
    # interpolation error times the stiff Jacobian is above the 1e-9 steady bound)
    solver = BDF(
        lambda _t, y: fv.rhs(y),
        0.0,
        y0,
        t_end,
        rtol=rtol,
        atol=atol,
        jac=lambda _t, y: fv.jacobian(y),
        first_step=1e-2 / H,
    )
    steps = 0
    t_stop, y_stop = math.nan, y0
    while solver.status == "running":
        t_old = solver.t
        solver.step()
        if solver.status == "failed":
            break
        steps += 1
        y = solver.y
        if stop == "steady":
            r = float(np.max(np.abs(fv.rhs(y))))
            D = float(np.max(np.abs(y - yu)))
            if r <= steady_tol and (rate <= 0 or r <= 1e-2 * rate * D):
                t_stop, y_stop = solver.t, y.copy()
                break
        elif float(np.max(y[fv.i_nu])) >= level:
            dense = solver.dense_output()
            t_stop = float(brentq(lambda t: float(np.max(dense(t)[fv.i_nu])) - level, t_old, solver.t, xtol=1e-12))
            y_stop = dense(t_stop)
            break
    if not math.isfinite(t_stop):
        raise RuntimeError(f"peer ({model} H {H}, {cells} cells) did not reach {stop}: status {solver.status}")
    secs = time.perf_counter() - t0
    return PeerRun(
        reason=stop,
        t=t_stop,
        beta_d=fv.beta_d(y_stop),
        nu_max=float(np.max(y_stop[fv.i_nu])),
        steps=steps,
        rhs_calls=int(solver.nfev),
        jacobians=int(solver.njev),
        lu=int(solver.nlu),
        seconds=secs,
        mass_error=abs(fv.mass(y_stop) - m0) / m0,
    )


# ------------------------------------------------------------------ the FEM side
@dataclass(frozen=True)
class FemRun:
    reason: str
    t: float  #: the compared time: the stop, or t_c for ``stop = "collapse"``
    t_final: float  #: where evolve stopped
    beta_d: float
    steps: int
    seconds: float
    scheme: str


def fem_run(
    model: str,
    nu_bar: float,
    H: float,
    amplitude: float,
    *,
    stop: str,
    mesh: str | None = None,
    tol: float | None = None,
    degree: int | None = None,
    tol_nonlinear: float | None = None,
) -> FemRun:
    """``evolve`` at its defaults (or the mesh/tol given, in every phase), without polish and
    branches; for ``stop = "collapse"`` evolve stops at ν_lim (1 − COLLAPSE) (``limit_margin``,
    where the peer stops) and the collapse time is read from the run's rows (ν_max reaching
    ν_lim (1 − COLLAPSE), interpolated linearly between the two accepted steps around it)."""
    from fem_band.dynamics.api import evolve
    from fem_band.dynamics.integrator import Settings

    kw: dict[str, Any] = {}
    if mesh is not None:
        kw["mesh"] = mesh
    if degree is not None:
        kw["degree"] = degree
    st: dict[str, Any] = {}
    if tol is not None:  # as given, the same tolerance in every phase
        st.update(tol=tol, tol_from_amplitude=False, tol_nonlinear=tol)
    if tol_nonlinear is not None:
        st["tol_nonlinear"] = tol_nonlinear
    if st or stop == "collapse":
        st["rows"] = 1 << 18  # every row kept: the crossing needs the accepted steps
        if stop == "collapse":  # evolve stops where the compared event is, as the peer does
            st["limit_margin"] = COLLAPSE
        kw["settings"] = Settings(**st)
    t0 = time.perf_counter()
    run = evolve(model, nu_bar, H, amplitude=amplitude, polish=False, branches=False, **kw)
    secs = time.perf_counter() - t0
    s = run.summary
    t_end = float(s.t_final)
    if stop == "collapse":
        t_end = _crossing(run, run.problem.nu_lim * (1.0 - COLLAPSE))
    return FemRun(
        s.final_state, t_end, float(s.t_final), float(s.beta_d_final_unpolished), int(s.steps), secs, s.scheme
    )


def _crossing(run: Any, level: float) -> float:
    """The time ν_max first reaches ``level``, interpolated linearly between the two accepted
    steps around it. From the rows' max |ν − ν̄| (every accepted step while the run has fewer
    than ``ROWS`` steps), valid because the dense band's excess is the largest deviation
    there (checked on the last state)."""
    tr = run.trajectory
    pb = run.problem
    last = float(np.max(tr.x_end[pb.nu_dofs()]))
    if abs(last - (pb.nu_bar + tr.extra[-1, 0])) > 1e-12:
        raise RuntimeError("the largest deviation at the end is not the dense band's excess")
    if tr.info["rows_stride"] != 1:
        raise RuntimeError("the run's rows were thinned: the crossing is not resolved")
    numax = pb.nu_bar + tr.extra[:, 0]
    k = int(np.argmax(numax >= level))
    if numax[k] < level or k == 0:
        raise RuntimeError(f"the FEM run never reached nu_max = {level}")
    t_lo, t_hi = float(tr.t[k - 1]), float(tr.t[k])
    f_lo, f_hi = numax[k - 1] - level, numax[k] - level
    return t_lo + (t_hi - t_lo) * (-f_lo) / (f_hi - f_lo)


# ------------------------------------------------------------------ the workload
@dataclass(frozen=True)
class Case:
    """One dynamics row: the run, what is compared, the peer's settings (the cheapest of the
    convergence study in docs/measurements.md that meets ``target``) and the truth's."""

    name: str
    model: str
    nu: float
    H: float
    amplitude: float
    stop: str  #: "steady" (compare β_d of the end state) or "collapse" (compare t_c)
    target: float  #: the accuracy asked for (relative)
    peer_cells: int
    peer_rtol: float
    peer_atol: float
    truth_cells: tuple[int, int]  #: the peer's fine pair (cross-check / truth)
    truth_rtol: float
    truth_atol: float
    #: evolve's cheapest settings meeting ``target`` (mesh, degree, tol_nonlinear; None: the
    #: default), from its convergence study in docs/measurements.md, as the peer's are from its
    fem_cheap: tuple[str, int, float | None] = ("wall24", 6, None)


CASES = (
    Case(
        "A-steady", "A", 0.5, 50.0, 1e-3, "steady", 1e-6, 100, 1e-4, 1e-7, (800, 1600), 1e-9, 1e-12, ("wall8", 4, 1e-4)
    ),
    Case(
        "B-limit",
        "B",
        0.5,
        20.0,
        1e-6,
        "collapse",
        1e-4,
        100,
        1e-6,
        1e-12,
        (800, 1600),
        1e-10,
        1e-13,
        ("wall12", 4, None),
    ),
)


def _peer(c: Case, cells: int, rtol: float, atol: float) -> PeerRun:
    return peer_run(c.model, c.nu, c.H, c.amplitude, cells=cells, rtol=rtol, atol=atol, stop=c.stop)


def _value(c: Case, r: PeerRun | FemRun) -> float:
    return r.beta_d if c.stop == "steady" else r.t


def _truth(c: Case, log: Log) -> tuple[float, str]:
    """The converged reference and how it was obtained (with its cross-check)."""
    fine = [_peer(c, n, c.truth_rtol, c.truth_atol) for n in c.truth_cells]
    v1, v2 = (_value(c, r) for r in fine)
    peer_fine = v2 + (v2 - v1) / 3.0  # Richardson: the finite volumes are second order
    if c.stop == "steady":
        from fem_band.banded.api import banded_state

        st, _ = banded_state(c.model, c.nu, c.H, mode=1, sign=1, stability=False)
        truth = float(st.beta_d)
        how = (
            f"beta_d of the steady banded solver's n = 1 state ({truth:.12g}); cross-check: peer at "
            f"{c.truth_cells} cells, rtol {c.truth_rtol:g}, Richardson {peer_fine:.12g} "
            f"(differs by {abs(peer_fine - truth) / truth:.1e} rel.)"
        )
    else:
        fem_fine = fem_run(c.model, c.nu, c.H, c.amplitude, stop=c.stop, mesh="wall48", tol=1e-10)
        truth = peer_fine
        how = (
            f"t_c (nu_max = nu_lim (1 - {COLLAPSE:g})) of the peer at {c.truth_cells} cells, rtol "
            f"{c.truth_rtol:g}, atol {c.truth_atol:g}, Richardson: {truth:.10g} (the two: {v1:.10g}, {v2:.10g}); "
            f"cross-check: evolve on wall48, tol 1e-10: {fem_fine.t:.10g} "
            f"(differs by {abs(fem_fine.t - truth) / truth:.1e} rel.)"
        )
    log(f"bench: dynamics {c.name} truth: {how}")
    return truth, how


def measure(quick: bool, repeats: int, log: Log) -> list[Ratio]:
    """Two Ratios per case, evolve at its defaults and at its cheapest settings meeting the
    target (``Case.fem_cheap``): CPU seconds (process time: PETSc, MUMPS and BLAS
    single-threaded) of ``evolve`` and of the peer, each run ``repeats`` times, interleaved
    (best), and their relative errors against the truth; the steps of each side in the note."""
    out: list[Ratio] = []
    for c in CASES:
        truth, how = _truth(c, log)
        mesh, degree, tol_nl = c.fem_cheap
        variants: dict[str, dict[str, Any]] = {
            "defaults": {},
            f"{mesh}, degree {degree}" + ("" if tol_nl is None else f", tol_nonlinear {tol_nl:g}"): {
                "mesh": mesh,
                "degree": degree,
                "tol_nonlinear": tol_nl,
            },
        }
        fem_t = dict.fromkeys(variants, math.inf)
        fems: dict[str, FemRun] = {}
        peer_t = math.inf
        peer: PeerRun | None = None
        for _ in range(max(1, repeats if not quick else 1)):
            for name, kw in variants.items():
                t0 = time.process_time()
                fems[name] = fem_run(c.model, c.nu, c.H, c.amplitude, stop=c.stop, **kw)
                fem_t[name] = min(fem_t[name], time.process_time() - t0)
            t0 = time.process_time()
            peer = _peer(c, c.peer_cells, c.peer_rtol, c.peer_atol)
            peer_t = min(peer_t, time.process_time() - t0)
        assert peer is not None
        peer_err = abs(_value(c, peer) - truth) / abs(truth)
        what = "beta_d of the end state" if c.stop == "steady" else f"t_c (nu_max = nu_lim (1 - {COLLAPSE:g}))"
        for name, fem in fems.items():
            fem_err = abs(_value(c, fem) - truth) / abs(truth)
            note = (
                f"{what}, relative; target {c.target:g}. evolve: {fem.steps} steps ({fem.scheme}, {name}, "
                f"to '{fem.reason}' at t = {fem.t_final:.6g}), whole evolve(polish=False, branches=False); peer: "
                f"{peer.steps} steps, {peer.jacobians} Jacobians, {peer.lu} LU, {peer.rhs_calls} f-calls "
                f"({c.peer_cells} cells, rtol {c.peer_rtol:g}, atol {c.peer_atol:g}); CPU seconds (process time)"
            )
            r = Ratio(
                workload=f"dynamics {c.name} ({c.model} nu {c.nu:g} H {c.H:g}, mode:1 {c.amplitude:g}; evolve {name})",
                fem_seconds=fem_t[name],
                fem_error=fem_err,
                peer="scipy BDF (order 1-5), finite volumes, exact banded Jacobian",
                peer_seconds=peer_t,
                peer_error=peer_err,
                goal=1.0,
                error_floor=c.target,
                truth=how,
                note=note,
            )
            log(
                f"bench: {r.workload}: evolve {fem_t[name]:.3f} s ({fem.steps} steps), "
                f"peer {peer_t:.3f} s ({peer.steps} steps)"
            )
            out.append(r)
    return out

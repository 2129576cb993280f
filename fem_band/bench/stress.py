"""Stress grid: the routes at extreme (model, ν, e, H), each cell either agreeing
to a stated tolerance or carrying an explicit flag with its reason.

Two levels:

* **mode level** (every cell, cheap): the four roots of mode n = 1 by
  ``analytic.mode_eigenvalues`` (4×4 eigvals) against the scaled quartic of
  :mod:`fem_band.spectra.quartic`, whose root condition numbers
  κ_j = Σ_i |a_i ω_j^i| / |ω_j p'(ω_j)| give an error estimate ε κ_j of its own;
* **spectrum level** (optional, FEM and Chebyshev at their default
  resolutions): the leading eigenvalue against the reference leading
  eigenvalue (scaled quartic over all n up to where every branch is checked
  below it, by the Hurwitz test).

Status of a route in a cell:

* ``ok``          — agrees with the reference to ``RTOL`` (relative);
* ``flag:<why>``  — the route itself said so (ConvergenceError, InputError,
  incomplete spectrum), or the reference is ill-conditioned there
  (ε κ > RTOL), or the least-stable mode number n* exceeds what the route's
  resolution can represent (stated);
* ``SKIPPED:<why>`` — the route is not run in this cell (FEM on a mesh beyond
  :data:`FEM_MAX_CELLS` or a gap beyond :data:`FEM_MAX_H`, with the measured reason);
* ``ERROR:<exc>``  — an exception outside the contract (not InputError /
  ConvergenceError), e.g. a raw PETSc error: no number, but not the promised one;
* ``UNRESOLVED:<n*>`` — the least-stable mode number n* exceeds what the route's
  resolution represents and the route returned a lower mode without a flag
  (the bench detects it; the route should have);
* ``WRONG``       — a number that disagrees and carries no flag: a silent
  failure. The stress table counts them; tests require none for the routes
  that are fixed.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable
from typing import Any

import numpy as np

from fem_band.core.cache import Memo
from fem_band.core.errors import ConvergenceError, InputError
from fem_band.physics.models import coefficients_and_derivatives, get_model
from fem_band.physics.uniform import UniformState
from fem_band.spectra import analytic
from fem_band.spectra import quartic as dispersion

MODELS = ("A", "A0", "Ad", "B", "C", "D")
NUS = (1e-3, 0.01, 0.1, 0.5, 0.85, None)  # None: the model's limit − 1e-3
ES = (0.5, 0.9, 0.99, 0.999, 0.99999)
HS = (1.0, 10.0, 100.0, 1e3, 1e4, 1e5)
#: relative agreement required between routes (mode level)
RTOL = 1e-8
#: relative agreement required of FEM / Chebyshev leading eigenvalues (spectrum level);
#: both routes polish their eigenvalues by a two-sided Rayleigh quotient
RTOL_SPECTRUM = 1e-8
#: relative agreement of the growth rate where the accumulation point ω∞ leads
RTOL_ACCUMULATION = 1e-3
EPS = np.finfo(float).eps


def densities(model: str) -> list[float]:
    """The stress densities of ``model``: values at or beyond its limit are dropped and
    the limit − 1e-3 added (ν_μ − 1e-3 for C, D)."""
    lim = get_model(model).nu_limit
    out = [nu for nu in NUS if nu is not None and nu < lim - 1e-3]
    out.append(lim - 1e-3)
    return out


def cells(
    models: Iterable[str] = MODELS, es: Iterable[float] = ES, Hs: Iterable[float] = HS
) -> list[tuple[str, float, float, float]]:
    """Every (model, ν, e, H) of the stress grid."""
    return [(m, nu, e, H) for m in models for nu in densities(m) for e in es for H in Hs]


def root_condition(c: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Relative condition numbers of roots z (..., 4) of monic quartics c (..., 4)."""
    a3, a2, a1, a0 = (c[..., i, None] for i in range(4))
    az = np.abs(z)
    scale = (((az + np.abs(a3)) * az + np.abs(a2)) * az + np.abs(a1)) * az + np.abs(a0)
    dp = ((4.0 * z + 3.0 * a3) * z + 2.0 * a2) * z + a1
    with np.errstate(divide="ignore", invalid="ignore"):
        return scale / (az * np.abs(dp))


def mode_level(cell: tuple[str, float, float, float], n: int = 1) -> dict[str, Any]:
    """Mode-n roots: analytic.mode_eigenvalues vs the scaled quartic."""
    m, nu, e, H = cell
    rec: dict[str, Any] = {"model": m, "nu": nu, "e": e, "H": H, "n": n}
    P = dispersion.k_polynomials(dispersion.scaled_entries(m, nu, e))
    c = dispersion.quartic(P, math.pi * n / H)
    ref = dispersion.quartic_roots(c)
    cond = root_condition(c, ref)
    est = EPS * cond
    rec["scaled_est_rel_err"] = float(np.max(est))
    rec["stationary_rel_size"] = float(np.min(np.abs(ref)) / np.max(np.abs(ref)))
    try:
        w = analytic.mode_eigenvalues(m, nu, H, e, n)
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = np.array([np.min(np.abs(w - r)) / abs(r) for r in ref])
        rec["analytic_rel_err"] = float(np.max(rel))
        if not np.all(np.isfinite(w)):
            rec["analytic"] = "flag:non-finite eigenvalue"
        elif np.all(rel <= np.maximum(RTOL, 10 * est)):
            rec["analytic"] = "ok"
        elif np.any(est > RTOL):
            rec["analytic"] = f"flag:ill-conditioned root (eps*cond = {np.max(est):.1e})"
        else:
            rec["analytic"] = "WRONG"
    except (InputError, ConvergenceError) as exc:
        rec["analytic"] = f"flag:{type(exc).__name__}: {exc}"
    rec["scaled"] = "ok" if np.all(est <= RTOL) else f"flag:ill-conditioned root (eps*cond = {np.max(est):.1e})"
    return rec


def reference_leading(m: str, nu: float, e: float, H: float, n_cap: int = 1 << 16) -> dict[str, Any]:
    """Least-stable part of the spectrum over every n by the scaled quartic.

    Candidates: the n = 0 temperature mode ω = t = −sqrt(f2 f5)/ν, the roots of
    n = 1, 2, … (in blocks of doubling size), and the accumulation point
    ω∞ = −ν f1' sqrt(f2/f5)/(f2 + f3) (a supremum, not an eigenvalue). The
    search stops when the last root of a block and every root at 2× and 8× its
    K lie left of max(best, ω∞) (Hurwitz test): ``checked`` is False when n_cap
    came first. ``accumulation`` is True when ω∞ ≥ the best eigenvalue.
    """
    ent = dispersion.scaled_entries(m, np.array([nu]), e)
    P = {k: v[0] for k, v in dispersion.k_polynomials(ent).items()}
    f, df = coefficients_and_derivatives(get_model(m), nu, e)
    w_inf = float(-nu * df[0] * np.sqrt(f[1] / f[4]) / (f[1] + f[2]))
    best, nbest = complex(float(ent["t"][0])), 0
    n0, block, checked = 1, 64, False
    while n0 <= n_cap:
        ns = np.arange(n0, n0 + block)
        w = dispersion.quartic_roots(dispersion.quartic(P, np.pi * ns / H))[:, 0]
        i = int(np.argmax(w.real))
        if w[i].real > best.real:
            best, nbest = complex(w[i]), int(ns[i])
        target = max(best.real, w_inf)
        far = dispersion.quartic(P, np.pi * np.array([2 * ns[-1], 8 * ns[-1]]) / H)
        if w[-1].real < target and not np.any(dispersion.has_root_right_of(far, target)):
            checked = True
            break
        n0 += block
        block *= 2
    return {"value": best, "n": nbest, "checked": checked, "w_inf": w_inf, "accumulation": bool(w_inf >= best.real)}


def resolvable_n(route: str, sp: Any) -> int:
    """Largest mode number a route's resolution represents to spectral accuracy, by the
    rule of π points per wavelength: FEM ⌊cells·degree/π⌋, Chebyshev ⌊N/π⌋."""
    info = sp.info
    if route == "fem":
        return int(int(info.get("cells", 20)) * int(info.get("degree", 6)) / math.pi)
    return int(int(info.get("N", 48)) / math.pi)


#: Largest gap at which the stress run calls the FEM, and largest mesh
#: (``default_cells(H, e)``). History: with the fixed first shift 0.1, H = 1e4
#: failed (the leading modes are a near-continuum, n* ~ 200–2000, neighbours
#: 1e-8 … 1e-10 apart, far left of 0.1: SLEPc ended without a converged pair
#: after 87–102 s per cell) and the FEM was not run beyond H = 1e3. Now the FEM
#: picks its first shift from its own mode-number scan (:mod:`fem_band.spectra.fem.scan`;
#: complex shifts for travelling leaders, :mod:`fem_band.spectra.fem.complex_shift`).
#: Measured (out/stress-largeh, 2 shared cores): H = 1e4, all 170 cells, 2–17 s
#: per cell (degree 6, ≤ 4653 cells; the polish was off above 45 000 dofs then,
#: its SuperLU took 11 GB at 76 000 — banded since, 0.76 GB and 4 s for the
#: whole solve at 71 646 dofs); H = 1e5 at e = 0.99999 (3344 cells) 3–40 s per cell.
#: H = 1e5 at e ≤ 0.999 is beyond it: A ν = 0.5 e = 0.9 (33 011 cells, 760 000
#: dofs) took 295 s without polish and 4.9 GB resident (MUMPS), and its
#: assembled pencil is rounded at ~2e-4 relative for these small rates (Ritz
#: values of Fourier vectors 2e-4 off; SLEPc's leader 8.6e-7 off, reported
#: complete by the earlier a-priori estimate): cells with ``default_cells(H, e)`` >
#: :data:`FEM_MAX_CELLS` are SKIPPED, not run.
FEM_MAX_H = 1e5
FEM_MAX_CELLS = 5000

#: one model's FEM solvers per cells (bounded, evicted ones released: fem_band.core.cache)
_FEM: Memo[tuple[str, int], Any] = Memo("bench-fem")


def _fem_spectrum(state: UniformState) -> Any:
    """FEM at its default resolution for this gap (``DEFAULT_DEGREE``, ``default_cells(H, e)``
    cells: the mesh grows with H as the leading mode numbers do), one solver per
    (model, cells) kept while the model is the same, rebuilt after a failure."""
    from fem_band.spectra.fem.eigen import StabilitySolver, default_cells

    m = state.model.name
    key = (m, default_cells(state.H, state.e))
    for k in [k for k in _FEM if k[0] != m]:  # cells run model by model: free the last one's
        del _FEM[k]
    solver = _FEM.get_or_make(key, lambda: StabilitySolver(state.model, cells=key[1]))
    try:
        return solver.spectrum(state, 1)
    except Exception:
        _FEM.pop(key, None)
        raise


def spectrum_level(
    cell: tuple[str, float, float, float], routes: tuple[str, ...] = ("fem", "chebyshev")
) -> dict[str, Any]:
    """Leading part of the spectrum of FEM / Chebyshev (default resolutions) against the
    reference. Where the accumulation point leads, only the growth rate is compared,
    to ``RTOL_ACCUMULATION`` (a discrete spectrum approaches ω∞ slowly)."""
    m, nu, e, H = cell
    rec: dict[str, Any] = {"model": m, "nu": nu, "e": e, "H": H}
    ref = reference_leading(m, nu, e, H)
    rec.update(
        ref_real=ref["value"].real,
        ref_imag=ref["value"].imag,
        n_star=ref["n"],
        ref_checked=ref["checked"],
        w_inf=ref["w_inf"],
        accumulation=ref["accumulation"],
    )
    state = UniformState(get_model(m), nu, H, e)
    for route in routes:
        if route == "fem":
            from fem_band.spectra.fem.eigen import default_cells

            nc = default_cells(H, e)
            if H > FEM_MAX_H or nc > FEM_MAX_CELLS:
                rec[route] = (
                    f"SKIPPED:H = {H:g}, {nc} cells > {FEM_MAX_CELLS} (or H > {FEM_MAX_H:g}): "
                    "~5 min, ~5 GB per cell and a pencil rounded at ~1e-4 (measured at 33 011 cells)"
                )
                continue
        t0 = time.perf_counter()
        try:
            if route == "fem":
                sp = _fem_spectrum(state)
            else:
                from fem_band.spectra.dispatch import spectrum

                sp = spectrum(state, 1, route)
            acc = getattr(sp, "accumulation", None)
            if not sp.modes and not (ref["accumulation"] and acc is not None):
                # no eigenvalue: fine only if the route says it is incomplete
                rec[route] = (
                    "flag:no eigenvalue returned (incomplete)"
                    if not sp.complete
                    else f"WRONG:no eigenvalue yet 'complete' (accumulation={acc})"
                )
                continue
            if ref["accumulation"]:
                rate = sp.growth_rate if hasattr(sp, "growth_rate") else sp.modes[0].value.real
                err = abs(rate - ref["w_inf"]) / abs(ref["w_inf"])
                tol = RTOL_ACCUMULATION
            else:
                w = sp.modes[0].value
                err = abs(w - ref["value"]) / abs(ref["value"])
                tol = RTOL_SPECTRUM
                rec[f"{route}_n"] = sp.modes[0].n
            rec[f"{route}_rel_err"] = float(err)
            rec[f"{route}_time"] = time.perf_counter() - t0
            nres = resolvable_n(route, sp)
            rec[f"{route}_n_res"] = nres
            rec[f"{route}_resolution"] = {k: sp.info.get(k) for k in ("N", "degree", "cells") if k in sp.info}
            if err <= tol:
                rec[route] = "ok"
            elif not sp.complete:
                rec[route] = "flag:incomplete spectrum"
            elif not ref["checked"]:
                rec[route] = "flag:reference not checked"
            elif not ref["accumulation"] and ref["n"] > nres:
                rec[route] = f"UNRESOLVED:n*={ref['n']} > {nres} (not flagged by the route)"
            else:
                rec[route] = "WRONG"
        except (InputError, ConvergenceError) as exc:
            rec[route] = f"flag:{type(exc).__name__}: {str(exc)[:80]}"
            rec[f"{route}_time"] = time.perf_counter() - t0
        except Exception as exc:  # outside the contract (should be ConvergenceError)
            msg = str(exc).splitlines()[0][:80] if str(exc) else ""
            rec[route] = f"ERROR:{type(exc).__name__}: {msg}"
    return rec


def summarise(recs: list[dict[str, Any]], routes: Iterable[str]) -> dict[str, dict[str, int]]:
    """Counts of ok / flag / WRONG per route."""
    out: dict[str, dict[str, int]] = {}
    for r in routes:
        cnt = {"ok": 0, "flag": 0, "SKIPPED": 0, "UNRESOLVED": 0, "WRONG": 0, "ERROR": 0}
        for rec in recs:
            s = rec.get(r)
            if s is None:
                continue
            key = s.split(":")[0]
            cnt[key if key in cnt else "flag"] += 1
        out[r] = cnt
    return out


__all__ = [
    "ES",
    "FEM_MAX_CELLS",
    "FEM_MAX_H",
    "HS",
    "MODELS",
    "NUS",
    "RTOL",
    "RTOL_SPECTRUM",
    "cells",
    "densities",
    "mode_level",
    "reference_leading",
    "resolvable_n",
    "root_condition",
    "spectrum_level",
    "summarise",
]

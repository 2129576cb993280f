"""``fem-band branch``: the bifurcation diagram beta_d(H) of the banded branch, with stability."""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from fem_band.app.cli.args import (
    add_banded_args,
    add_model_args,
    banded_options,
    emit_json,
    gap,
    model_from_args,
    number,
)
from fem_band.app.cli.report import bifurcation_of


def add_parser(sub: Any) -> None:
    r = sub.add_parser("branch", help="bifurcation diagram beta_d(H) of the banded branch, with stability")
    add_model_args(r, H=False)
    r.add_argument("--Hmax", required=True, type=gap("Hmax", lowest=False), help="last gap of the branch")
    add_banded_args(r)
    r.add_argument(
        "--kx-max",
        type=number("kx-max", lo=0.0),
        metavar="KMAX",
        help="also, per state, the largest growth rate over kx in [0, KMAX] (units of 1/gap): stable in 2D?",
    )
    r.set_defaults(func=run_branch)


def _uniform_beta_d(br: Any) -> float:
    return float(br.states[0].beta_d_uniform) if br.states else float("nan")


def _fold_line(f: Any) -> str:
    """A fold in words: where, how exactly, its state and which side is stable."""
    if not f.located:
        return f"fold near {f.parameter} = {f.value:.6g} (bracket estimate; NOT located: {f.reason})"
    st = f.state
    ch = "not checked" if f.value_change is None else f"{f.value_change:.1e} under uniform refinement"
    line = (
        f"fold at {f.parameter} = {f.value:.10g} (Newton on the extended system, {f.newton_iterations} "
        f"iterations; change {ch}): beta_d = {st.beta_d:.12f}, nu(-1/2) = {f.nu_wall[0]:.6f}, "
        f"nu(1/2) = {f.nu_wall[1]:.6f}"
    )
    lead = st.leading_eigenvalue
    if lead is not None:
        line += f"; leading eigenvalue at the fold {lead.real:.2e}"
    side = f.stable_side
    if side is not None:
        line += {
            "before": "; stable before the fold, unstable after",
            "after": "; unstable before the fold, stable after",
            "neither": "; unstable on both sides",
            "both": "; stable on both sides",
        }[side]
    if st.resolved is False:
        line += f"; UNRESOLVED: {st.resolution.reason}"
    return line


def run_branch(args: argparse.Namespace) -> int:
    from fem_band.banded.api import banded_branch, extent, problem

    tic = time.perf_counter()
    model = model_from_args(args)
    br = banded_branch(model, args.nu, args.Hmax, args.e, **banded_options(args))
    pb = problem(model, args.e, args.mesh, args.degree, args.adapt)
    bif = bifurcation_of(br)
    out = {
        "model": model.name,
        "nu": args.nu,
        "e": args.e,
        "mode": args.mode,
        "sign": args.sign,
        "Hmax": args.Hmax,
        **br.as_dict(),
        "adapt": pb.adapt,
        "mesh": pb.mesh_name,
        "degree": pb.degree,
        "wall_time": time.perf_counter() - tic,
    }
    if getattr(args, "kx_max", None) is not None:  # streamwise-varying perturbations (docs/kx.md)
        from fem_band.app.cli.kx import branch_kx

        branch_kx(out, br, model, args)
        out["wall_time"] = time.perf_counter() - tic
    status = 0
    if br.stopped != "target":
        # the requested target was not reached: the table is what exists, the status says so
        sys.stderr.write(
            f"fem-band: not converged: the banded branch did not reach Hmax = {args.Hmax:g}: it went "
            f"{extent(br)} (stopped: {br.stopped})\n"
        )
        status = 3
    if args.json:
        emit_json(out)
        return status
    print(
        f"model {model.name}  nu = {args.nu:g}  e = {args.e:g}  mode {args.mode}: banded branch from "
        f"H_{args.mode} = {bif.H:.8g} to {args.Hmax:g} (uniform beta_d = {_uniform_beta_d(br):.10f})"
    )
    print(
        f"{'H':>10} {'beta_d':>16} {'amplitude':>11} {'nu_max':>9} {'T_min':>11} {'growth rate':>13} "
        f"{'cells':>5} {'d beta_d':>8}  verdict"
    )
    for s in br.states:
        w = s.leading_eigenvalue
        verdict = "undetermined" if s.stable is None else "stable" if s.stable else "UNSTABLE"
        wr = float("nan") if w is None else w.real
        r = s.resolution
        ch = float("nan") if r is None or r.beta_d_change is None else r.beta_d_change
        res = "" if s.resolved is not False else ", UNRESOLVED"
        print(
            f"{s.H:>10.4f} {s.beta_d:>16.12f} {s.amplitude:>11.6f} {s.nu_max:>9.6f} {s.T_min:>11.4e} "
            f"{wr:>13.5e} {s.cells:>5d} {ch:>8.1e}  {verdict}{res}"
        )
    if br.unresolved:
        print(
            f"{br.unresolved} of {len(br.states)} states UNRESOLVED: beta_d changes by more than "
            f"{pb.tol:g} (relative) under uniform refinement; try --adapt or a finer --mesh"
        )
    if br.stopped != "target":
        print(f"branch ended before Hmax: {br.stopped}")
    for f in br.fold_points:
        print(_fold_line(f))
    print(
        f"{br.steps} steps, mean Newton iterations per step "
        f"{sum(br.newton_iterations) / max(1, len(br.newton_iterations)):.2f}"
    )
    return status


__all__ = ["add_parser", "run_branch"]

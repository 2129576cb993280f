"""``fem-band band`` (one banded steady state) and ``fem-band branch`` (its bifurcation diagram)."""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from fem_band.app.cli.args import add_model_args, emit_json, model_from_args, number
from fem_band.core.errors import ConvergenceError


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--mode",
        default=1,
        type=number("mode", lo=1, hi=100, lo_open=False, integer=True),
        help="mode number n of the bifurcation point (default 1)",
    )
    p.add_argument(
        "--sign",
        default=1,
        type=int,
        choices=[1, -1],
        help="member of the symmetric pair: +1 or -1 times the eigenvector (default 1)",
    )
    p.add_argument(
        "--mesh",
        default=None,
        help="mesh name: a file meshes/<name>.json, uniform<N> or wall<N>[-<a>] (default: the package's DEFAULT_MESH)",
    )
    p.add_argument(
        "--degree",
        type=number("degree", lo=2, hi=10, lo_open=False, hi_open=False, integer=True),
        help="polynomial degree of s, nu = nu_lim sigmoid(s) (default 6)",
    )
    p.add_argument(
        "--adapt",
        action="store_true",
        help="adaptive refinement: a state whose beta_d changes by more than 1e-9 "
        "(relative) under one uniform refinement is refined where the profile "
        "changes and re-solved (every state carries this verdict, 'resolved', "
        "with or without --adapt)",
    )


def add_parser(sub: Any) -> None:
    b = sub.add_parser("band", help="one shear-banded steady state, continued from its bifurcation point")
    add_model_args(b)
    _common(b)
    b.add_argument(
        "--subcritical",
        action="store_true",
        help="allow H below the bifurcation gap H_n: the first state of the branch at H after it "
        "turns back at a fold (e.g. model C, nu = 0.5, H = 23; API: subcritical=True)",
    )
    b.add_argument(
        "--out",
        default=None,
        help="profile file prefix (writes PREFIX.csv and PREFIX.xdmf; default "
        "band-MODEL-nuNU-HH-nN in the current directory)",
    )
    b.add_argument(
        "--kx-scan",
        type=number("kx-scan", lo=0.0),
        metavar="KMAX",
        help="also the leading eigenvalue over streamwise wavenumbers kx in [0, KMAX] (units of 1/gap)",
    )
    b.set_defaults(func=run_band)

    r = sub.add_parser("branch", help="bifurcation diagram beta_d(H) of the banded branch, with stability")
    add_model_args(r, H=False)
    r.add_argument("--Hmax", required=True, type=number("Hmax", lo=0.0), help="last gap of the branch")
    _common(r)
    r.add_argument(
        "--kx-max",
        type=number("kx-max", lo=0.0),
        metavar="KMAX",
        help="also, per state, the largest growth rate over kx in [0, KMAX] (units of 1/gap): stable in 2D?",
    )
    r.set_defaults(func=run_branch)


def _bifurcation(br: Any) -> Any:
    """The branch's bifurcation point (every branch from the API has one)."""
    if br.bifurcation is None:
        raise ConvergenceError("the banded branch has no bifurcation point")
    return br.bifurcation


def run_band(args: argparse.Namespace) -> int:
    from fem_band.app.output import writable_prefix, write_profile
    from fem_band.banded.api import banded_state, problem

    tic = time.perf_counter()
    model = model_from_args(args)
    prefix = args.out or f"band-{model.name}-nu{args.nu:g}-H{args.H:g}-n{args.mode}"
    writable_prefix(prefix, "--out", (".csv", ".xdmf", ".h5"))  # before any computation
    st, br = banded_state(
        model,
        args.nu,
        args.H,
        args.e,
        mode=args.mode,
        sign=args.sign,
        mesh=args.mesh,
        degree=args.degree,
        adapt=args.adapt,
        subcritical=args.subcritical,
    )
    pb = problem(model, args.e, args.mesh, args.degree, args.adapt)
    prof = st.profile()
    files = write_profile(
        prefix,
        prof,
        header=f"model {model.name} nu_bar {st.nu_bar:g} H {st.H:g} e {st.e:g} mode {args.mode} sign {args.sign}",
    )
    bif = _bifurcation(br)
    out = {
        "model": model.name,
        "mode": args.mode,
        "sign": args.sign,
        **st.as_dict(),
        **br.as_dict(states=False),
        "profile": files["xdmf"],
        "profile_csv": files["csv"],
        "mesh": pb.mesh_name,
        "degree": pb.degree,
        "adapt": pb.adapt,
        "wall_time": time.perf_counter() - tic,
    }
    if getattr(args, "kx_scan", None) is not None:  # streamwise-varying perturbations (docs/kx.md)
        from fem_band.app.cli.kx import band_kx_scan

        band_kx_scan(out, st, model, args)
        out["wall_time"] = time.perf_counter() - tic
    if args.json:
        emit_json(out)
        return 0
    print(
        f"model {model.name}  nu = {st.nu_bar:g}  H = {st.H:g}  e = {st.e:g}  mode {args.mode} "
        f"(sign {args.sign:+d}), mesh {pb.mesh_name}, degree {pb.degree}"
    )
    print(f"bifurcation point H_{args.mode} = {bif.H:.10g} (closed form {bif.H_closed_form:.10g})")
    print(f"beta_d = {st.beta_d:.12f}   uniform beta_d = {st.beta_d_uniform:.12f}")
    print(_verdict_line(st))
    print(f"nu in [{st.nu_min:.6f}, {st.nu_max:.6f}]   T in [{st.T_min:.6e}, {st.T_max:.6e}]")
    lead = st.leading_eigenvalue
    if lead is None:
        print("leading eigenvalue not computed: stability undetermined")
    else:
        word = "undetermined (spectrum incomplete)" if st.stable is None else "stable" if st.stable else "UNSTABLE"
        print(f"leading eigenvalue {lead.real:.6e} {lead.imag:+.6e}i: {word}")
    print(f"{br.steps} continuation steps, Newton iterations {br.newton_iterations}")
    print(f"profile: {files['xdmf']}  {files['csv']}")
    return 0


def _verdict_line(st: Any) -> str:
    r = st.resolution
    if r is None:
        return f"resolution not checked ({st.cells} cells)"
    if r.resolved:
        return (
            f"resolved: beta_d changes by {r.beta_d_change:.1e} (<= {r.tol:g}) under uniform "
            f"refinement of its {r.cells}-cell mesh ({r.refinements} adaptive refinements)"
        )
    return f"UNRESOLVED (beta_d not converged): {r.reason}; try --adapt or a finer --mesh"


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
    br = banded_branch(
        model,
        args.nu,
        args.Hmax,
        args.e,
        mode=args.mode,
        sign=args.sign,
        mesh=args.mesh,
        degree=args.degree,
        adapt=args.adapt,
    )
    pb = problem(model, args.e, args.mesh, args.degree, args.adapt)
    bif = _bifurcation(br)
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


__all__ = ["add_parser", "run_band", "run_branch"]

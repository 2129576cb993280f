"""``fem-band band``: one banded steady state, continued from its bifurcation point."""

from __future__ import annotations

import argparse
import time
from typing import Any

from fem_band.app.cli.args import add_banded_args, add_model_args, banded_options, emit_json, model_from_args, number
from fem_band.app.cli.report import bifurcation_of


def add_parser(sub: Any) -> None:
    b = sub.add_parser("band", help="one shear-banded steady state, continued from its bifurcation point")
    add_model_args(b)
    add_banded_args(b)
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


def run_band(args: argparse.Namespace) -> int:
    from fem_band.app.output import writable_prefix, write_profile
    from fem_band.banded.api import banded_state, problem

    tic = time.perf_counter()
    model = model_from_args(args)
    prefix = args.out or f"band-{model.name}-nu{args.nu:g}-H{args.H:g}-n{args.mode}"
    writable_prefix(prefix, "--out", (".csv", ".xdmf", ".h5"))  # before any computation
    st, br = banded_state(model, args.nu, args.H, args.e, **banded_options(args), subcritical=args.subcritical)
    pb = problem(model, args.e, args.mesh, args.degree, args.adapt)
    prof = st.profile()
    files = write_profile(
        prefix,
        prof,
        header=f"model {model.name} nu_bar {st.nu_bar:g} H {st.H:g} e {st.e:g} mode {args.mode} sign {args.sign}",
    )
    bif = bifurcation_of(br)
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


__all__ = ["add_parser", "run_band"]

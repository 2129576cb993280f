"""``fem-band evolve2d``: the 2D flow on a channel periodic along the flow, by PETSc TS."""

from __future__ import annotations

import argparse
import math
import time
from typing import Any

from fem_band.app.cli.args import add_model_args, emit_json, model_from_args, number
from fem_band.core.errors import InputError

#: fem_band.dynamics2d.api.LX_RANGE (repeated here so that building the parser imports no PETSc)
LX_RANGE = (1e-3, 1e7)


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "evolve2d",
        help="time evolution (PETSc TS) of a base state plus a k_x mode or noise, periodic in x",
        description="PETSc TS options go under the prefix fem_band_dyn2d_ (e.g. "
        "--petsc='-fem_band_dyn2d_ts_bdf_order 3' (with '=': the value starts with '-') or PETSC_OPTIONS). "
        "Method: docs/dynamics2d.md.",
    )
    add_model_args(p)
    g = p.add_mutually_exclusive_group(required=True)
    lo, hi = LX_RANGE
    closed = {"lo_open": False, "hi_open": False}
    g.add_argument(
        "--Lx", type=number("Lx", lo=lo, hi=hi, **closed), help=f"period along the flow, in gaps ({lo:g} to {hi:g})"
    )
    g.add_argument(
        "--kx",
        type=number("kx", lo=2 * math.pi / hi, hi=2 * math.pi / lo, **closed),
        help="fundamental wavenumber: Lx = 2 pi / kx",
    )
    p.add_argument(
        "--cells",
        nargs=2,
        type=number("cells", lo=1, hi=1e6, lo_open=False, integer=True),
        default=[8, 8],
        metavar=("NX", "NY"),
        help="cells along x (>= 3) and across the gap (uniform, unless --y-mesh) (default 8 8)",
    )
    p.add_argument("--y-mesh", default=None, help="1D mesh name across the gap (uniform<N>, wall<N>[-a]; overrides NY)")
    p.add_argument(
        "--degree",
        default=4,
        type=number("degree", lo=2, hi=10, lo_open=False, hi_open=False, integer=True),
        help="polynomial degree (default 4)",
    )
    p.add_argument(
        "--base",
        default="uniform",
        help="uniform, file:PATH (band CSV / evolve npz) or band:N[:SIGN] (the band solver's state of band N, "
        "sign +1 or -1, solved on the strip's y nodes and degree) (default uniform)",
    )
    p.add_argument(
        "--init",
        default="noise:0",
        help="mode2d:K[:n], noise:SEED, none, or state:PATH (a final_state.npz or checkpoint.npz written by "
        "evolve2d on the same strip and degree, continued from its time) (default noise:0)",
    )
    p.add_argument("--amplitude", default=1e-3, type=number("amplitude", lo=0.0), help="max |nu'| (default 1e-3)")
    p.add_argument("--t-end", default=100.0, type=number("t-end", lo=0.0), help="final time (default 100)")
    p.add_argument("--tol", default=1e-8, type=number("tol", lo=0.0, hi=1.0), help="TS atol = rtol (default 1e-8)")
    p.add_argument("--max-steps", default=200000, type=number("max-steps", lo=1, hi=1e9, lo_open=False, integer=True))
    p.add_argument("--petsc", default="", help="PETSc options, e.g. --petsc='-fem_band_dyn2d_ts_type rosw'")
    p.add_argument("--out", default=None, help="output directory (XDMF, PNG, npz); none written without it")
    p.add_argument(
        "--checkpoint-every",
        default=None,
        type=number("checkpoint-every", lo=1, hi=1e9, lo_open=False, integer=True),
        help="write the state to OUT/checkpoint.npz every K accepted steps (serial; needs --out); "
        "--init state:OUT/checkpoint.npz goes on from it",
    )
    p.set_defaults(func=run_evolve2d)


def run_evolve2d(args: argparse.Namespace) -> int:
    from fem_band.core.compat import MPI, PETSc
    from fem_band.dynamics.integrator import Settings
    from fem_band.dynamics2d.api import check_out, evolve2d, write_outputs2d

    tic = time.perf_counter()
    if args.checkpoint_every is not None and not args.out:
        raise InputError("checkpoint-every = K needs --out DIR (the checkpoint is DIR/checkpoint.npz)")
    if args.checkpoint_every is not None and MPI.COMM_WORLD.size > 1:  # before --out is made
        raise InputError(
            f"checkpoint-every = {args.checkpoint_every} is allowed for serial runs only "
            f"(under MPI, --out's final_state.npz is the state to go on from)"
        )
    if args.out:  # made and tried by rank 0 (the writer) before the run; every rank takes its verdict
        why = None
        if MPI.COMM_WORLD.rank == 0:
            try:
                check_out(args.out)
            except InputError as err:
                why = str(err)
        why = MPI.COMM_WORLD.bcast(why, root=0)
        if why is not None:
            raise InputError(why)
    model = model_from_args(args)
    Lx = args.Lx if args.Lx is not None else 2 * math.pi / args.kx
    nx, ny = args.cells
    settings = Settings(t_end=args.t_end, tol=args.tol, max_steps=args.max_steps)
    opts = PETSc.Options()
    if args.petsc:
        opts.insertString(args.petsc)
    if args.json and not opts.hasName("options_left"):
        opts.setValue("options_left", "0")
    run = evolve2d(
        model,
        args.nu,
        args.H,
        args.e,
        Lx=Lx,
        nx=nx,
        y_mesh=args.y_mesh or f"uniform{ny}",
        degree=args.degree,
        base=args.base,
        init=args.init,
        amplitude=args.amplitude,
        settings=settings,
        comm=MPI.COMM_WORLD,
        checkpoint=None if args.checkpoint_every is None else f"{args.out}/checkpoint.npz",
        checkpoint_every=args.checkpoint_every or 50,
    )
    s = dict(run.summary)
    if args.out and MPI.COMM_WORLD.rank == 0:  # the serial twin's files, written once
        s["files"] = write_outputs2d(run, args.out)
    s["wall_time"] = time.perf_counter() - tic
    if args.json:
        emit_json(s)
        return 0
    print(f"model {s['model']}  nu = {s['nu']:g}  H = {s['H']:g}  Lx = {s['Lx']:.6g}  init {s['init']}")
    print(f"{s['scheme']}: {s['steps']} steps ({s['time_per_step']:.3g} s/step, {s['unknowns']} unknowns)")
    print(f"final: {s['final_state']} at t = {s['t_final']:.6g} ({s['reason']})")
    if s["growth_rate_linear"] is not None:
        print(f"growth rate: {s['growth_rate_measured']} measured, {s['growth_rate_linear']:.8g} k_x solver")
    print(
        f"dominant kx {s['dominant_kx']:.4g}; nu in [{s['nu_min']:.6g}, {s['nu_max']:.6g}]; "
        f"beta_d (walls) {s['beta_d_walls']:.8g}; mass error {s['mass_error']:.2e}"
    )
    return 0

"""``fem-band evolve``: perturbed uniform shear evolved by PETSc TS to its final state."""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from fem_band.app.cli.args import add_model_args, emit_json, model_from_args, number, readable


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "evolve",
        help="time evolution (PETSc TS) of perturbed uniform shear to its final state",
        description="PETSc TS options go under the prefix fem_band_dyn_ (e.g. "
        "--petsc '-fem_band_dyn_ts_type rosw' or PETSC_OPTIONS).",
    )
    add_model_args(p)
    p.add_argument("--init", default="mode:1", help="mode:N[:+1|-1], noise:SEED or file:PATH (default mode:1)")
    p.add_argument(
        "--amplitude",
        default=1e-3,
        type=number("amplitude", lo=0.0),
        help="max |nu'| of the perturbation (default 1e-3)",
    )
    p.add_argument("--t-end", default=1e6, type=number("t-end", lo=0.0), help="final time (default 1e6)")
    p.add_argument(
        "--tol",
        default=None,
        type=number("tol", lo=1e-14, hi=1.0, lo_open=False),  # lo: integrator.ROUNDING_FLOOR
        help="TS atol = rtol of the linear phase, relative to the perturbation, 1e-14 <= tol < 1 "
        "(default max(1e-8, 1e-3 x amplitude), at most 1e-5)",
    )
    p.add_argument(
        "--tol-nonlinear",
        default=None,
        type=number("tol-nonlinear", lo=1e-14, hi=1.0, lo_open=False),
        help="the same after the linear phase (the perturbation grown 10 times), 1e-14 <= tol < 1 (default 3e-7)",
    )
    p.add_argument(
        "--steady-tol",
        default=1e-9,
        type=number("steady-tol", lo=0.0),
        help="steady when max |dX/dt| (nu, u, v, ln T) is below this (default 1e-9)",
    )
    p.add_argument(
        "--max-steps",
        default=200000,
        type=number("max-steps", lo=1, hi=1e9, lo_open=False, integer=True),
    )
    p.add_argument("--mesh", default=None, help="mesh name (default wall24, the steady solver's)")
    p.add_argument(
        "--degree", default=None, type=number("degree", lo=2, hi=10, lo_open=False, hi_open=False, integer=True)
    )
    p.add_argument("--no-branches", action="store_true", help="skip the distance to the steady branches")
    p.add_argument(
        "--petsc",
        default="",
        help="PETSc options, e.g. --petsc='-fem_band_dyn_ts_type bdf -fem_band_dyn_ts_bdf_order 3' "
        "(one option without a value: --petsc=-fem_band_dyn_ts_monitor)",
    )
    p.add_argument("--out", default=None, help="output directory (default evolve-MODEL-nuNU-HH)")
    p.set_defaults(func=run_evolve)


class _Bar:
    """A progress bar on stderr in log time, only on a terminal."""

    def __init__(self, t_end: float):
        self.t_end = t_end
        self.on = sys.stderr.isatty()
        self.last = 0.0

    def __call__(self, t: float, rate: float) -> None:
        if not self.on or time.monotonic() - self.last < 0.2:
            return
        self.last = time.monotonic()
        import math

        frac = min(1.0, max(0.0, math.log10(1.0 + t) / math.log10(1.0 + self.t_end)))
        n = int(30 * frac)
        sys.stderr.write(f"\r[{'#' * n}{'.' * (30 - n)}] t = {t:10.4g}  |dX/dt| = {rate:8.2e}")
        sys.stderr.flush()

    def close(self) -> None:
        if self.on:
            sys.stderr.write("\n")


def _status_of(exc: BaseException) -> int:
    """The exit status the command line gives ``exc`` (fem_band.app.cli.main.main)."""
    from fem_band.core.errors import ConvergenceError, InputError

    if isinstance(exc, InputError):
        return 2
    if isinstance(exc, ConvergenceError):
        return 3
    if isinstance(exc, KeyboardInterrupt):
        return 130
    return 1


def run_evolve(args: argparse.Namespace) -> int:
    """Under mpirun, rank 0 runs and writes; the other ranks wait for its exit status and
    return it. The problem is one-dimensional (~600 unknowns, serial PETSc objects on
    COMM_SELF): distributing it would cost more in communication than it saves, and one
    rank writing is what keeps the files whole (two ranks writing the same HDF5 file
    lose its lock)."""
    from fem_band.core.compat import MPI

    comm = MPI.COMM_WORLD
    if comm.size > 1 and comm.rank != 0:
        return _wait_for_root(comm)
    from fem_band.core.errors import ConvergenceError, InputError

    try:
        code = _run_evolve(args)
    except (InputError, ConvergenceError) as exc:
        if comm.size == 1:
            raise
        # under mpirun: the line first, then the other ranks may exit (a launcher ends
        # the job at the first non-zero exit, possibly before rank 0 has written it)
        code = _status_of(exc)
        sys.stderr.write(f"fem-band: {'error' if code == 2 else 'not converged'}: {readable(exc)}\n")
        sys.stderr.flush()
        _tell_ranks(comm, code)
        return code
    except BaseException as exc:
        _tell_ranks(comm, _status_of(exc))
        raise
    sys.stdout.flush()
    sys.stderr.flush()
    _tell_ranks(comm, code)
    return code


#: tag of rank 0's exit status message to the idle ranks
_STATUS_TAG = 23


def _tell_ranks(comm: Any, code: int) -> None:
    for r in range(1, comm.size):
        comm.send(int(code), dest=r, tag=_STATUS_TAG)


def _wait_for_root(comm: Any) -> int:
    """Rank 0's exit status, waited for without spinning (a blocking MPI receive polls a
    core, which rank 0 needs on a small machine)."""
    req = comm.irecv(source=0, tag=_STATUS_TAG)
    while True:
        done, code = req.test()
        if done:
            return int(code)
        time.sleep(0.05)


def _run_evolve(args: argparse.Namespace) -> int:
    from fem_band.app.output import output_dir
    from fem_band.core.compat import PETSc
    from fem_band.dynamics.api import check_out, write_outputs
    from fem_band.dynamics.integrator import Settings

    tic = time.perf_counter()
    model = model_from_args(args)
    given = {} if args.tol is None else {"tol": args.tol, "tol_from_amplitude": False}
    settings = Settings(
        t_end=args.t_end,
        steady_tol=args.steady_tol,
        max_steps=args.max_steps,
        tol_nonlinear=args.tol_nonlinear,
        **given,  # type: ignore[arg-type]
    )
    out = args.out or f"evolve-{model.name}-nu{args.nu:g}-H{args.H:g}"
    # checked before computing, as band does; removed again if the run fails
    with output_dir(out, "out") as out_dir:
        check_out(out_dir)
        opts = PETSc.Options()
        if args.petsc:
            opts.insertString(args.petsc)
        if args.json and not opts.hasName("options_left"):
            # PETSc reports unused options on stdout at exit: --json keeps stdout to one object
            opts.setValue("options_left", "0")
        bar = _Bar(args.t_end)
        # with --json, what PETSc prints while computing (-ts_monitor) goes to stderr: args.JSON_OUT
        try:
            run = _evolve(args, model, settings, bar)
        finally:
            bar.close()
        files = write_outputs(run, out)
    s = run.summary.as_dict()
    s.update({"series_npz": files["npz"], "series_xdmf": files["xdmf"], "final_state_npz": files["final_state"]})
    s["wall_time"] = time.perf_counter() - tic
    code = 0 if s["complete"] else 3
    if args.json:
        emit_json(s)
    else:
        _print_text(s, files)
    if code:
        sys.stderr.write(f"fem-band: not converged: evolve incomplete: {s['stop_message']}\n")
    return code


def _evolve(args: argparse.Namespace, model: Any, settings: Any, bar: _Bar) -> Any:
    from fem_band.dynamics.api import evolve
    from fem_band.dynamics.spaces import DEFAULT_DEGREE, DEFAULT_MESH

    return evolve(
        model,
        args.nu,
        args.H,
        args.e,
        init=args.init,
        amplitude=args.amplitude,
        settings=settings,
        mesh=args.mesh or DEFAULT_MESH,
        degree=args.degree or DEFAULT_DEGREE,
        branches=not args.no_branches,
        monitor=bar,
    )


def _print_text(s: dict[str, Any], files: dict[str, str]) -> None:
    print(
        f"model {s['model']}  nu = {s['nu']:g}  H = {s['H']:g}  e = {s['e']:g}  init {s['init']} ({s['amplitude']:g})"
    )
    print(
        f"{s['scheme']}, tol {s['tol']:g} / {s['tol_nonlinear']:g} (linear / nonlinear phase): {s['steps']} steps, "
        f"{s['rejected_steps']} rejected; {s['stop_message']}"
    )
    gm, ge = s["growth_rate_measured"], s["growth_rate_error"]
    measured = f"n/a ({s['growth_rate_why_none']})" if gm is None else f"{gm:.8g} +- {ge:.2g}"
    print(
        f"linear phase: growth {measured} measured, {s['growth_rate_linear']:.8g} eigen-solver "
        f"({s['growth_rate_linear_mesh']:.8g} on the time stepper's mesh; mode {s['mode_linear']})"
    )
    print(
        f"final: {s['final_state']}, mode {s['mode_final']}, beta_d = {s['beta_d_final']:.10g} "
        f"(uniform {s['beta_d_uniform']:.10g}), nu in [{s['nu_min']:.6g}, {s['nu_max']:.6g}], "
        f"T in [{s['T_min']:.4g}, {s['T_max']:.4g}]"
    )
    if s["polished"]:
        ev = s["leading_eigenvalue_final"]
        print(
            f"polished steady state: stable {s['stable_final']}, leading eigenvalue "
            f"{'n/a' if ev is None else f'{ev["real"]:.6g}{ev["imag"]:+.3g}i'}, distance to branch "
            f"{s['distance_to_branch']}"
        )
    print(f"mass error {s['mass_error']:.2e}; files {files['xdmf']}, {files['npz']}, {files['final_state']}")

"""``fem-band scene NAME|all [--list]``: the figures of the paper, one command each."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from fem_band.app.cli.args import add_param_arg, add_resolution_args, number
from fem_band.core.errors import InputError


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "scene",
        help="render a figure of the paper (fem-band scene --list)",
        description="Render figures of the paper: DIR/NAME.{png,pdf,npz,json}; "
        "'all' renders every one and DIR/index.html. Under mpirun the "
        "grid points (and banded states) are dealt over the ranks. Exit status 3 "
        "when a scene misses its accuracy target (its files are written, the "
        "line on stderr says what is wrong).",
    )
    p.add_argument("name", nargs="?", help="scene name (see --list) or 'all'")
    p.add_argument("--list", action="store_true", help="list the scenes and what each shows")
    p.add_argument("--out", default="scenes", metavar="DIR", help="output directory (default ./scenes)")
    p.add_argument(
        "--method",
        default="fem",
        choices=["fem", "chebyshev", "analytic"],
        help="eigen-solver for growth rates and eigenfunctions (default fem)",
    )
    p.add_argument(
        "--resolution",
        default="default",
        choices=["coarse", "default", "fine"],
        help="grid sizes of the scenes (recorded in each JSON)",
    )
    add_resolution_args(p)
    p.add_argument("--no-cache", action="store_true", help="neither read nor write the cache")
    p.add_argument("--cache-dir", metavar="DIR", help="cache directory (default $FEM_BAND_CACHE or ~/.cache/fem_band)")
    p.add_argument("--quiet", action="store_true", help="no progress bars or per-scene lines")
    g = p.add_argument_group("scene phase / scene landau-map: the phase diagram or Landau map of any model")
    g.add_argument("--model", help="model name (fem-band models lists them; user models once registered)")
    g.add_argument("--e", type=number("e", lo=0.0, hi=1.0), help="restitution coefficient, 0 < e < 1 (default 0.9)")
    add_param_arg(g)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fem_band.app.scenes import paper
    from fem_band.app.scenes.registry import get_scene, scene_names
    from fem_band.app.scenes.render import render, render_all  # importing it registers every scene

    paper.check_phase_args(args.name, args.model, args.e, args.param)
    if args.name == "phase":
        args.name = paper.phase_scene(
            args.model, 0.9 if args.e is None else args.e, paper.params_of(args.param, args.model)
        )
    elif args.name == "landau-map" and args.model:
        from fem_band.app.scenes.landau import landau_scene

        args.name = landau_scene(args.model, 0.9 if args.e is None else args.e, paper.params_of(args.param, args.model))
    if args.list:
        for n in scene_names():
            print(f"{n:<8} {get_scene(n).caption}")
        print(f"{'phase':<8} --model NAME [--e E] [--param KEY=VALUE]: growth-rate contours in (H, nu) of any model")
        print(f"{'landau-map':<8} --model NAME [--e E] [--param KEY=VALUE]: the Landau map of any model")
        print(f"{'all':<8} every scene above, and DIR/index.html")
        return 0
    if not args.name:
        raise InputError("name is required: a scene name (fem-band scene --list) or all")
    names = scene_names() if args.name == "all" else [get_scene(args.name).name]
    from fem_band.app.output import writable_dir
    from fem_band.app.scenes.cache import Cache
    from fem_band.app.scenes.engine import Context
    from fem_band.app.scenes.parallel import world

    writable_dir(args.out, "--out")  # before any computation
    comm = world(need_fem=args.method == "fem")
    ctx = Context(
        method=args.method,
        level=args.resolution,
        degree=args.degree,
        cells=args.cells,
        N=args.N,
        comm=comm,
        cache=Cache(args.cache_dir, enabled=not args.no_cache),
        progress=not args.quiet,
    )
    if args.name == "all":
        records = render_all(ctx, args.out, names)
    else:
        one = render(names[0], ctx, args.out)
        records = None if one is None else [one]
    if not ctx.root:
        return 0
    untrustworthy = 0
    for r in records or []:
        if not args.quiet:
            c = r["cache"]
            sys.stderr.write(
                f"{r['scene']}: {args.out}/{r['scene']}.{{png,pdf,npz,json}} "
                f"({r['run_time_s']:.1f} s, cache {c['hits']} hit(s), "
                f"{c['misses']} miss(es))\n"
            )
        line, bad = verdict(r)
        if line:
            sys.stderr.write(line + "\n")
        untrustworthy += bad
    if args.name == "all" and not args.quiet:
        sys.stderr.write(f"index: {args.out}/index.html\n")
    return 3 if untrustworthy else 0


def verdict(record: dict[str, Any]) -> tuple[str, bool]:
    """One stderr line on a scene's accuracy, and whether it misses its target.

    A request whose largest deviation from the analytical route exceeds the target
    makes the scene untrustworthy (the caller exits 3: its files are written, but
    the numbers are not to be used); one that meets it with solver-flagged points
    says how many, and a banded scene with states not resolved to the banded
    package's tolerance (1e-9 relative in β_d) says how many. Empty line:
    nothing to say."""
    missed, flagged, notes = [], [], []
    for lab, acc in (record.get("accuracy") or {}).items():
        nf, pts = acc.get("flagged_points", 0), acc.get("points", 0)
        fail = acc.get("failed_points", 0)
        extra = f", {nf} of {pts} points flagged" + (f", {fail} failed" if fail else "") if nf else ""
        if acc.get("meets_target") is False:
            missed.append(
                f"{lab}: deviation from the analytical route {acc['max_rel_eigenvalue']:.3g} "
                f"> target {acc['target_rel']:g}{extra}"
            )
        elif nf:
            flagged.append(f"{lab}: {nf} of {pts} points flagged by the solver" + (f" ({fail} failed)" if fail else ""))
        rs = acc.get("re_solve") or {}
        if rs.get("re_solved"):  # said whether or not points stay flagged
            by = ", ".join(f"{n} by {what}" for what, n in rs["re_solved_by"].items())
            notes.append(f"{lab}: {rs['re_solved']} of {pts} points re-solved after a flagged first solve ({by})")
    keys = record.get("key_numbers") or {}  # banded scenes: the resolution verdict of their states
    if "resolved" in keys and not all(keys["resolved"]):  # banded profiles (fig11)
        flagged.append(
            f"{keys['resolved'].count(False)} of {len(keys['resolved'])} states not resolved to 1e-9 in beta_d"
        )
    for lab, b in keys.items():  # banded branches (bands-*)
        if lab.startswith("branch ") and isinstance(b, dict) and b.get("unresolved_states"):
            flagged.append(f"{lab}: {b['unresolved_states']} of {b['states']} states not resolved to 1e-9 in beta_d")
    if missed:
        return f"fem-band: scene {record['scene']} misses its accuracy target: " + "; ".join(missed), True
    if flagged:
        met = any(a.get("meets_target") for a in (record.get("accuracy") or {}).values())
        lead = "meets its accuracy target, but " if met else "note: "
        return f"fem-band: scene {record['scene']} {lead}" + "; ".join(flagged + notes), False
    if notes:
        return f"fem-band: scene {record['scene']} note: " + "; ".join(notes), False
    return "", False

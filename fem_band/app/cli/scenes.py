"""``fem-band scene NAME|all [--list]``: the figures of the paper, one command each."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from fem_band.app.cli.main import number
from fem_band.core.errors import InputError


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "scene",
        help="render a figure of the paper (fem-band scene --list)",
        description="Render figures of the paper: DIR/NAME.{png,pdf,npz,json}; "
        "'all' renders every one and DIR/index.html. Under mpirun the "
        "grid points are spread over the ranks.",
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
    p.add_argument(
        "--degree",
        type=number("degree", lo=2, hi=10, lo_open=False, hi_open=False, integer=True),
        help="fem: polynomial degree",
    )
    p.add_argument(
        "--cells", type=number("cells", lo=1, hi=100000, lo_open=False, integer=True), help="fem: number of cells"
    )
    p.add_argument(
        "--N",
        type=number("N", lo=8, hi=400, lo_open=False, hi_open=False, integer=True),
        help="chebyshev: polynomial degree, 8 <= N <= 400",
    )
    p.add_argument("--no-cache", action="store_true", help="neither read nor write the cache")
    p.add_argument("--cache-dir", metavar="DIR", help="cache directory (default $FEM_BAND_CACHE or ~/.cache/fem_band)")
    p.add_argument("--quiet", action="store_true", help="no progress bars or per-scene lines")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fem_band.app.scenes.registry import _SCENES, RESERVED, all_names, get_scene, scene_names

    if args.list:
        scene_names()
        for n in all_names():
            if n in _SCENES:
                print(f"{n:<8} {_SCENES[n].caption}")
            else:
                print(f"{n:<8} (reserved, needs fem_band.banded) {RESERVED[n]}")
        print(f"{'all':<8} every scene above that is available, and DIR/index.html")
        return 0
    if not args.name:
        raise InputError("name is required: a scene name (fem-band scene --list) or all")
    names = scene_names() if args.name == "all" else [get_scene(args.name).name]
    from fem_band.app.scenes.cache import Cache
    from fem_band.app.scenes.engine import Context
    from fem_band.app.scenes.parallel import world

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
    from fem_band.app.scenes.render import render, render_all

    if args.name == "all":
        records = render_all(ctx, args.out, names)
    else:
        records = [render(names[0], ctx, args.out)]
    if ctx.root and not args.quiet:
        for r in records or []:
            c = r["cache"]
            sys.stderr.write(
                f"{r['scene']}: {args.out}/{r['scene']}.{{png,pdf,npz,json}} "
                f"({r['run_time_s']:.1f} s, cache {c['hits']} hit(s), "
                f"{c['misses']} miss(es))\n"
            )
        if args.name == "all":
            sys.stderr.write(f"index: {args.out}/index.html\n")
    return 0

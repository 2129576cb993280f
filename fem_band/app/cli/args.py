"""The argument helpers every sub-command shares: checked number types, the model
and resolution options, the one ``--param`` parser, and the one JSON writer.

Sub-command modules import from here (and from nothing else in ``app.cli`` but
their own helpers); :mod:`.main` imports the sub-command modules, never the other
way round.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
from typing import Any, TextIO


def number(
    name: str,
    *,
    lo: float = -math.inf,
    hi: float = math.inf,
    lo_open: bool = True,
    hi_open: bool = True,
    integer: bool = False,
) -> Any:
    """argparse type: a finite number in a range, else a message naming ``name`` and
    the allowed range."""
    allowed = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"

    def parse(text: str) -> float | int:
        try:
            x: float | int = int(text) if integer else float(text)
        except ValueError:
            kind = "an integer" if integer else "a number"
            msg = f"{name} = {text!r} is not {kind} in the allowed range {allowed}"
            raise argparse.ArgumentTypeError(msg) from None
        if isinstance(x, float) and not math.isfinite(x):
            raise argparse.ArgumentTypeError(f"{name} = {text} is not a finite number in the allowed range {allowed}")
        bad = (x <= lo if lo_open else x < lo) or (x >= hi if hi_open else x > hi)
        if bad:
            raise argparse.ArgumentTypeError(f"{name} = {text} is outside the allowed range {allowed}")
        return x

    parse.__name__ = name
    return parse


def gap(name: str, *, lowest: bool = True) -> Any:
    """argparse type of a gap (H, Hmax): :func:`number` in the range the library
    checks, [H_MIN, H_MAX] (``lowest``; else (0, H_MAX]), so the parser names the
    same range as a value it lets through and the library then refuses. The bounds
    are read when a value is parsed, so loading the parser loads no physics."""

    def parse(text: str) -> float | int:
        from fem_band.physics.uniform import H_MAX, H_MIN

        lo = H_MIN if lowest else 0.0
        return number(name, lo=lo, hi=H_MAX, lo_open=not lowest, hi_open=False)(text)

    parse.__name__ = name
    return parse


def banded_options(args: argparse.Namespace) -> dict[str, Any]:
    """The options of :func:`add_banded_args` as the keywords of banded_state and
    banded_branch (mode, sign, mesh, degree, adapt): band and branch pass them alike."""
    return {"mode": args.mode, "sign": args.sign, "mesh": args.mesh, "degree": args.degree, "adapt": args.adapt}


def _flush_all() -> None:
    """Flush Python's stdout and every C stdio buffer (PETSc prints through C's stdout)."""
    import ctypes

    sys.stdout.flush()
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):  # pragma: no cover - no C library handle on this platform
        pass


class JsonChannel:
    """Where :func:`emit_json` writes: stdout, and for a ``--json`` run in a real
    process only the JSON ever reaches file descriptor 1.

    :meth:`claim` (called by the command line once it knows ``--json`` was
    given, undone by :meth:`release` when the command returns) keeps a private
    duplicate of descriptor 1 for the JSON and points descriptor 1 at stderr:
    then whatever else writes to stdout, Python or C (a PETSc deprecation
    warning, an option report), lands on stderr, and stdout holds exactly one
    JSON object. Where stdout is not descriptor 1 (a test capturing
    ``sys.stdout``) nothing is redirected and the JSON goes to ``sys.stdout``."""

    def __init__(self) -> None:
        self.fd: int | None = None

    def claim(self) -> None:
        try:
            if sys.stdout.fileno() != 1:
                return
        except (AttributeError, OSError, ValueError):
            return
        _flush_all()
        self.fd = os.dup(1)
        os.dup2(2, 1)

    def stdout_fd(self) -> int:
        """The descriptor of the real stdout (for a child process that answers in our place)."""
        return 1 if self.fd is None else self.fd

    def release(self) -> None:
        """Descriptor 1 back to where it pointed before :meth:`claim`."""
        if self.fd is not None:
            _flush_all()  # what C wrote while claimed (PETSc's monitors) lands on stderr, not after the JSON
            os.dup2(self.fd, 1)
            os.close(self.fd)
            self.fd = None

    def write(self, text: str) -> None:
        if self.fd is None:
            out: TextIO = sys.stdout
            out.write(text)
            out.flush()
            return
        data = text.encode()
        while data:
            data = data[os.write(self.fd, data) :]


#: The process's one JSON channel.
JSON_OUT = JsonChannel()


def emit_json(obj: Any) -> None:
    """One JSON object on stdout (NaN/inf written as null)."""
    from fem_band.core.jsonsafe import json_safe

    JSON_OUT.write(json.dumps(json_safe(obj), indent=2) + "\n")


def add_param_arg(p: Any) -> None:
    """``--param KEY=VALUE`` (repeatable), read by :func:`fem_band.app.params.parse_params`."""
    p.add_argument(
        "--param",
        action="append",
        metavar="KEY=VALUE",
        help="model parameter override, e.g. nu_max=0.82 or viscosity_q=2.25 (fem-band models --json lists each "
        "model's parameters and their allowed values; a key may be given once)",
    )


def model_from_args(args: argparse.Namespace) -> Any:
    """The model named by ``--model`` with its ``--param KEY=VALUE`` overrides
    (:func:`fem_band.app.params.parse_params`: the one parser of ``--param``)."""
    from fem_band.app.params import parse_params
    from fem_band.physics.models import get_model

    return get_model(args.model, **dict(parse_params(args.model, args.param)))


def add_model_args(p: argparse.ArgumentParser, *, nu: bool = True, H: bool = True) -> None:
    """--model, --e, --param (and --nu, --H) shared by the sub-commands."""
    p.add_argument("--model", required=True, help="model name (fem-band models lists them)")
    if nu:
        p.add_argument(
            "--nu",
            required=True,
            type=number("nu", lo=0.0, hi=1.0),
            help="mean area fraction, 0 < nu < the model's limit",
        )
    if H:
        p.add_argument("--H", required=True, type=gap("H"), help="gap in diameters, 1e-10 <= H <= 1e12")
    p.add_argument(
        "--e", default=0.9, type=number("e", lo=0.0, hi=1.0), help="restitution coefficient, 0 < e < 1 (default 0.9)"
    )
    add_param_arg(p)
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")


def add_resolution_args(p: argparse.ArgumentParser) -> None:
    """``--degree``, ``--cells`` (FEM) and ``--N`` (Chebyshev) with their allowed
    ranges: one definition for every sub-command that takes them."""
    p.add_argument(
        "--degree",
        type=number("degree", lo=2, hi=10, lo_open=False, hi_open=False, integer=True),
        help="fem: polynomial degree of u, v, T (nu has one less)",
    )
    p.add_argument(
        "--cells", type=number("cells", lo=1, hi=100000, lo_open=False, integer=True), help="fem: number of cells"
    )
    p.add_argument(
        "--N",
        type=number("N", lo=8, hi=400, lo_open=False, hi_open=False, integer=True),
        help="chebyshev: polynomial degree, 8 <= N <= 400",
    )


def add_banded_args(p: argparse.ArgumentParser) -> None:
    """The options that choose a banded state, shared by ``band`` and ``branch``."""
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


__all__ = [
    "add_banded_args",
    "JSON_OUT",
    "add_model_args",
    "add_param_arg",
    "add_resolution_args",
    "banded_options",
    "emit_json",
    "gap",
    "model_from_args",
    "number",
]


_CYFUNCTION = re.compile(r"<cyfunction ([\w.]+) at 0x[0-9a-fA-F]+> returned a result with an exception set")


def readable(exc: BaseException) -> str:
    """The message of ``exc`` on one line, with Cython's object reprs (petsc4py's
    SystemError "<cyfunction EPS.solve at 0x…> returned a result with an
    exception set") said in words."""
    text = _CYFUNCTION.sub(r"PETSc error in \1 (no result)", str(exc))
    return " ".join(text.split())

"""``fem-band landau``: the amplitude (Landau) equation of mode n of uniform shear at
(ν̄, H) — super-, sub- or transcritical, the saturated and threshold amplitudes
(:func:`fem_band.banded.landau.landau`; docs/landau.md)."""

from __future__ import annotations

import argparse
from typing import Any

from fem_band.app.cli.args import add_model_args, emit_json, model_from_args, number

#: the orders of the expansion (those of :data:`fem_band.banded.landau.ORDERS`, kept
#: here so that parsing the command line needs no FEM import)
ORDERS = (3, 5)


def add_parser(sub: Any) -> None:

    p = sub.add_parser("landau", help="Landau coefficients of the banding bifurcation of mode n (super-/subcritical)")
    add_model_args(p)
    p.add_argument(
        "--mode",
        default=1,
        type=number("mode", lo=1, hi=100, lo_open=False, hi_open=False, integer=True),
        help="mode number n, 1 <= n <= 100 (default 1)",
    )
    p.add_argument(
        "--order",
        default=3,
        type=_order,
        help="order of the expansion: 3 (c, b, a3) or 5 (also a4, a5 and the fold)",
    )
    p.add_argument(
        "--degree",
        type=number("degree", lo=2, hi=10, lo_open=False, hi_open=False, integer=True),
        help="polynomial degree of u, v, T (nu has one less); default that of fem-band eig",
    )
    p.add_argument(
        "--cells", type=number("cells", lo=1, hi=100000, lo_open=False, integer=True), help="number of cells"
    )
    p.add_argument(
        "--travelling",
        action="store_true",
        help="expand mode n's travelling pair (Hopf normal form) even where its stationary root decays more slowly",
    )
    p.set_defaults(func=run)


def _order(text: str) -> int:
    """argparse type of ``--order``: 3 or 5 only (4 is no order of the expansion, so a
    range [3, 5] would misstate what is allowed)."""
    try:
        k = number("order", integer=True)(text)
    except argparse.ArgumentTypeError:  # its message would state the range (-inf, inf)
        k = None
    if k not in ORDERS:
        raise argparse.ArgumentTypeError(f"order = {text} is not one of: 3, 5")
    return int(k)


def _fmt(x: float | None, spec: str = ".6e") -> str:
    return "none" if x is None or x != x else format(x, spec)


def run(args: argparse.Namespace) -> int:
    from fem_band.core.errors import InputError

    if args.order not in ORDERS:
        raise InputError(f"order = {args.order} is not one of: 3, 5")
    model = model_from_args(args)
    from fem_band.banded.landau import landau

    res = landau(
        model,
        args.nu,
        args.H,
        args.e,
        mode=args.mode,
        order=args.order,
        cells=args.cells,
        degree=args.degree,
        travelling=args.travelling,
    )
    complete = bool(getattr(res, "complete", True))
    if args.json:
        emit_json(res.as_dict())
        return _incomplete(res) if not complete else 0
    from fem_band.banded.hopf import HopfResult

    if isinstance(res, HopfResult):
        code = _print_hopf(res)
        return _incomplete(res) if not complete else code
    print(
        f"model {res.model}  nu = {res.nu:g}  H = {res.H:g}  e = {res.e:g}  mode {res.n}  order {res.order}  "
        f"(H_{res.n} = {_fmt(res.H_n, '.8g')}; {res.cells} cells, degree {res.degree})"
    )
    print(f"dA/dt = c A + b A^2 + a3 A^3{' + a4 A^4 + a5 A^5' if res.order >= 5 else ''}")
    print(f"  c  = {res.c:.10e}   (dc/dH = {res.c_H:.10e})")
    print(f"  b  = {res.b:.10e}")
    print(f"  a3 = {res.a3:.10e}")
    if res.order >= 5:
        print(f"  a4 = {_fmt(res.a4, '.10e')}")
        print(f"  a5 = {_fmt(res.a5, '.10e')}")
    print(f"bifurcation: {res.kind}")
    if res.note:
        print(f"note: {res.note}")
    print(f"saturated amplitude A_eq: {_fmt(res.amplitude_equilibrium)}")
    print(f"threshold amplitude A_th: {_fmt(res.amplitude_threshold)}")
    print(f"max |nu - nu_bar| of the predicted banded state: {_fmt(res.nu_deviation_predicted)}")
    if res.order >= 5:
        print(f"fold of the quintic branch: H = {_fmt(res.H_fold_predicted, '.8g')}")
    print(f"convention: {res.convention}")
    return 0


def _incomplete(res: Any) -> int:
    """Exit 3 with one stderr line for an incomplete result (the CLI's rule for every
    incomplete result: the output says ``complete: false``, the status says so too)."""
    import sys

    sys.stderr.write(f"fem-band: not converged: landau incomplete: {getattr(res, 'reason', None) or 'incomplete'}\n")
    return 3


def _print_hopf(res: Any) -> int:
    """The text output at a travelling mode (the Hopf normal form)."""
    print(
        f"model {res.model}  nu = {res.nu:g}  H = {res.H:g}  e = {res.e:g}  mode {res.n}  order {res.order}  "
        f"(Hopf gap H_{res.n} = {_fmt(res.H_n, '.10g')}; {res.cells} cells, degree {res.degree})"
    )
    five = " + a5 |A|^4 A" if res.a5 is not None else ""
    print(f"travelling mode: Stuart-Landau (Hopf) normal form dA/dt = c A + a3 |A|^2 A{five} (A complex)")
    print(f"  c  = {res.c.real:.10e} {res.c.imag:+.10e}i   (dc/dH = {res.c_H.real:.6e} {res.c_H.imag:+.6e}i)")
    print(f"  a3 = {res.a3.real:.10e} {res.a3.imag:+.10e}i")
    if res.a5 is not None:
        print(f"  a5 = {res.a5.real:.10e} {res.a5.imag:+.10e}i")
    print(f"bifurcation: {res.kind} (sign of Re a3)")
    if not res.complete:
        print(f"incomplete: {res.reason}")
    print(f"note: {res.note}")
    print(f"limit cycle |A| (stable): {_fmt(res.amplitude_equilibrium)}")
    print(f"limit cycle |A| (unstable, threshold): {_fmt(res.amplitude_threshold)}")
    print(f"frequency of the limit cycle: {_fmt(res.frequency_predicted, '.10e')} (linear {res.c.imag:.10e})")
    print(f"max |nu - nu_bar| over the predicted cycle: {_fmt(res.nu_deviation_predicted)}")
    if res.a5 is not None:
        print(f"fold of the quintic cycle branch: H = {_fmt(res.H_fold_predicted, '.8g')}")
    print(f"convention: {res.convention}")
    return 0


__all__ = ["add_parser", "run"]

"""``fem-band criterion``: the critical densities of the dynamic-friction criterion
(and, with ``--loose-hess``, the Loose–Hess criterion: :mod:`.loose_hess`)."""

from __future__ import annotations

import argparse
from typing import Any

from fem_band.app.cli.args import add_model_args, emit_json, model_from_args, number


def add_parser(sub: Any) -> None:
    c = sub.add_parser("criterion", help="dynamic-friction criterion: critical densities nu_cr")
    add_model_args(c, nu=False, H=False)
    g = c.add_argument_group("Loose-Hess criterion (paper section 5.3)")
    g.add_argument("--loose-hess", action="store_true", help="the Loose-Hess criterion from the model's stresses")
    g.add_argument(
        "--n", type=number("n", lo=0.0, hi=100.0), help="rate index: p_yx ~ g^(n+1), p_yy ~ g^(2n) (default 1, Bagnold)"
    )
    c.set_defaults(func=run_criterion)


def run_criterion(args: argparse.Namespace) -> int:
    from fem_band.physics.models import _check_e
    from fem_band.physics.uniform import beta_d, critical_densities

    model = model_from_args(args)
    e = _check_e(args.e)
    if args.loose_hess or args.n is not None:
        from fem_band.app.cli.loose_hess import run_loose_hess

        return run_loose_hess(args, model, e)
    roots = critical_densities(model, e)
    out = {
        "model": model.name,
        "e": e,
        "nu_limit": model.nu_limit,
        "nu_cr": roots,
        "beta_d_at_nu_cr": [float(beta_d(model, r, e)) for r in roots],
    }
    if args.json:
        emit_json(out)
        return 0
    print(f"model {model.name}  e = {e:g}  uniform shear exists for 0 < nu < {model.nu_limit:.6g}")
    if not roots:
        print("d beta_d / d nu does not change sign: no critical density")
    for r in roots:
        print(f"nu_cr = {r:.10f}   beta_d(nu_cr) = {float(beta_d(model, r, e)):.10f}")
    return 0

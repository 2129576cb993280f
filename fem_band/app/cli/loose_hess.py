"""``fem-band criterion --loose-hess [--n N]``: the Loose–Hess criterion (paper §5.3)."""

from __future__ import annotations

import argparse
from typing import Any

from fem_band.app.cli.args import emit_json
from fem_band.core.errors import InputError


def run_loose_hess(args: argparse.Namespace, model: Any, e: float) -> int:
    """Critical densities of the Loose–Hess criterion of ``model``; at n = 1 also the
    dynamic-friction criterion's, and their largest difference."""
    from fem_band.physics.loose_hess import loose_hess
    from fem_band.physics.uniform import critical_densities

    if not args.loose_hess:
        raise InputError("n applies to --loose-hess only (fem-band criterion --loose-hess --n N)")
    n = 1.0 if args.n is None else float(args.n)
    lh = loose_hess(model, e, n)
    out: dict[str, Any] = {
        "model": lh.model,
        "e": lh.e,
        "n": lh.n,
        "nu_limit": lh.nu_limit,
        "nu_cr": list(lh.nu_cr),
        "nu_cr_index_form": list(lh.nu_cr_index_form),
        "unstable_intervals": [list(iv) for iv in lh.unstable],
        "criterion": "(dp_yx/dg)(dp_yy/dnu) <= (dp_yx/dnu)(dp_yy/dg), p_yx ~ g^(n+1), p_yy ~ g^(2n)",
    }
    if n == 1.0:
        ref = critical_densities(model, e)
        out["nu_cr_bagnold"] = list(lh.nu_cr_bagnold)
        out["nu_cr_dynamic_friction"] = ref
        same = len(ref) == len(lh.nu_cr) == len(lh.nu_cr_bagnold)
        out["max_abs_difference_from_dynamic_friction"] = (
            max([abs(a - b) for a, b in zip(lh.nu_cr + lh.nu_cr_bagnold, ref + ref)] + [0.0]) if same else None
        )
    if args.json:
        emit_json(out)
        return 0
    kind = "Bagnold" if n == 1.0 else ("shear-thinning" if n < 1.0 else "shear-thickening")
    print(
        f"model {lh.model}  e = {e:g}  Loose-Hess criterion, rate index n = {n:g} ({kind}); "
        f"uniform shear exists for 0 < nu < {lh.nu_limit:.6g}"
    )
    if not lh.nu_cr:
        print("the criterion does not change sign: no critical density")
    for r in lh.nu_cr:
        print(f"nu_cr = {r:.10f}")
    iv = ", ".join(f"({a:.6g}, {b:.6g})" for a, b in lh.unstable) or "none"
    print(f"unstable (criterion holds) for nu in {iv}")
    if n == 1.0:
        d = out["max_abs_difference_from_dynamic_friction"]
        print(
            "Bagnold reduction d(p_yx/p_yy)/dnu >= 0: the dynamic-friction criterion d beta_d/d nu >= 0; "
            + (f"largest difference of nu_cr: {d:.1e}" if d is not None else "DIFFERENT numbers of roots")
        )
    return 0

"""``fem-band models``: the constitutive models, their limits and parameters."""

from __future__ import annotations

import argparse
from typing import Any

from fem_band.app.cli.args import emit_json


def add_parser(sub: Any) -> None:
    m = sub.add_parser("models", help="list the constitutive models")
    m.add_argument("--json", action="store_true")
    m.set_defaults(func=run_models)


def run_models(args: argparse.Namespace) -> int:
    from fem_band.physics.models import get_model, model_descriptions

    d = model_descriptions()
    if args.json:
        emit_json(
            {k: {"description": v, "nu_limit": get_model(k).nu_limit, "params": _param_table(k)} for k, v in d.items()}
        )
        return 0
    for k, v in d.items():
        print(f"{k:<12} nu < {get_model(k).nu_limit:<8.6g} {v}")
    print("parameters (--param KEY=VALUE): fem-band models --json")
    return 0


def _param_table(name: str) -> dict[str, Any]:
    from fem_band.physics.models import get_model, model_params

    spec = model_params(name) or {}
    m = get_model(name)
    return {
        p.name: {"default": getattr(m, p.name), "allowed": p.allowed(), "meaning": p.meaning} for p in spec.values()
    }

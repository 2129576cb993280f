"""``fem-band eig`` and ``fem-band criterion``."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from fem_band.app.cli.main import emit_json, number
from fem_band.core.errors import InputError


def model_from_args(args: argparse.Namespace) -> Any:
    """The model named by ``--model`` with ``--param KEY=VALUE`` overrides.

    Values stay strings: the model's parameter declarations convert and check
    them (``pressure_global=false`` is False, ``c_mu=nan`` is refused). For a
    user model that declares none, numbers are passed as floats."""
    from fem_band.physics.models import get_model, model_params

    declared = model_params(args.model) is not None
    params: dict[str, Any] = {}
    for item in args.param or []:
        k, sep, v = item.partition("=")
        k = k.strip()
        if not sep or not k:
            raise InputError(f"param = {item!r} is not of the form KEY=VALUE")
        if k in params:
            raise InputError(f"param = {k!r} is given more than once")
        params[k] = v if declared else _number_or_text(v)
    return get_model(args.model, **params)


def _number_or_text(v: str) -> Any:
    try:
        return float(v)
    except ValueError:
        return v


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
        p.add_argument("--H", required=True, type=number("H", lo=0.0), help="gap in diameters, H > 0")
    p.add_argument(
        "--e", default=0.9, type=number("e", lo=0.0, hi=1.0), help="restitution coefficient, 0 < e < 1 (default 0.9)"
    )
    p.add_argument(
        "--param",
        action="append",
        metavar="KEY=VALUE",
        help="model parameter override, e.g. nu_max=0.82 or viscosity_q=2.25 (fem-band models --json lists each "
        "model's parameters and their allowed values)",
    )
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


def add_parser(sub: Any) -> None:
    p = sub.add_parser("eig", help="leading eigenvalues of uniform shear")
    add_model_args(p)
    p.add_argument("--method", default="fem", choices=["fem", "chebyshev", "analytic"])
    p.add_argument("--nev", default=6, type=number("nev", lo=1, hi=1000, lo_open=False, integer=True))
    add_resolution_args(p)
    p.add_argument(
        "--kx",
        type=number("kx", lo=0.0, lo_open=False),
        help="streamwise wavenumber k_x >= 0 in units of 1/gap: perturbations X(y) exp(i k_x x + w t) (docs/kx.md)",
    )
    p.set_defaults(func=run_eig)

    c = sub.add_parser("criterion", help="dynamic-friction criterion: critical densities nu_cr")
    add_model_args(c, nu=False, H=False)
    g = c.add_argument_group("Loose-Hess criterion (paper section 5.3)")
    g.add_argument("--loose-hess", action="store_true", help="the Loose-Hess criterion from the model's stresses")
    g.add_argument(
        "--n", type=number("n", lo=0.0, hi=100.0), help="rate index: p_yx ~ g^(n+1), p_yy ~ g^(2n) (default 1, Bagnold)"
    )
    c.set_defaults(func=run_criterion)

    m = sub.add_parser("models", help="list the constitutive models")
    m.add_argument("--json", action="store_true")
    m.set_defaults(func=run_models)


def run_eig(args: argparse.Namespace) -> int:
    from fem_band.physics.uniform import UniformState, neutral_gap
    from fem_band.spectra.dispatch import spectrum

    if getattr(args, "kx", None) is not None:  # streamwise-varying perturbations (docs/kx.md)
        from fem_band.app.cli.kx import run_eig_kx

        return run_eig_kx(args)

    model = model_from_args(args)
    state = UniformState(model, args.nu, args.H, args.e)
    spec = spectrum(state, args.nev, args.method, degree=args.degree, cells=args.cells, N=args.N)
    h1 = float(neutral_gap(model, state.nu, state.e, 1))
    out = {
        "model": model.name,
        "nu": state.nu,
        "H": state.H,
        "e": state.e,
        "method": args.method,
        "nev": args.nev,
        **spec.as_dict(),
        "resolution": spec.info,
        "H_neutral_stationary_n1": None if h1 != h1 else h1,
    }
    if args.json:
        emit_json(out)
        return _status(spec)
    print(
        f"model {model.name}  nu = {state.nu:g}  H = {state.H:g}  e = {state.e:g}  "
        f"T0 = {state.T0:.6e}  method = {args.method} {_res_text(spec.info)}"
    )
    print(f"{'#':>3} {'growth rate Re(w)':>22} {'frequency Im(w)':>22} {'mode n':>7}  kind")
    for i, m in enumerate(spec.modes, 1):
        n = "-" if m.n is None else str(m.n)
        print(f"{i:>3} {m.value.real:>22.14e} {m.value.imag:>22.14e} {n:>7}  {m.kind}")
    if spec.accumulation is not None:
        print(
            f"eigenvalues accumulate at w_inf = {spec.accumulation:.10e} (density modes n -> inf); "
            f"only {spec.converged} eigenvalue(s) lie above it"
        )
    lead = spec.modes[0] if spec.modes else None
    if lead is not None:
        verdict = verdict_text(spec)
        print(
            f"uniform shear is {verdict}: least-stable mode n = {lead.n} ({lead.kind}), "
            f"growth rate {lead.value.real:.6e}"
        )
    if h1 == h1:
        print(f"closed-form neutral gap of the stationary mode n = 1: H_1 = {h1:.6f}")
    for w in spec.warnings:
        print(f"WARNING: {w}")
    if spec.holes:
        print(f"WARNING: {spec.holes} under-resolved eigenvalue(s) above the last one listed: refine the resolution")
    if not spec.complete and spec.converged < spec.requested and spec.accumulation is None:
        print(f"WARNING: only {spec.converged} of {spec.requested} eigenvalues converged")
    return _status(spec)


def verdict_text(spec: Any) -> str:
    """The verdict of a spectrum as the text output writes it: UNSTABLE, stable or
    neutral within rounding (:attr:`fem_band.spectra.result.Spectrum.verdict`)."""
    v = spec.verdict
    return "UNSTABLE" if v == "unstable" else v


def _status(spec: Any) -> int:
    """0 for a complete spectrum; else 3, with one line on stderr saying why."""
    if spec.complete:
        return 0
    if spec.warnings:
        why = spec.warnings[0].removeprefix("incomplete: ")
    elif spec.holes:
        why = f"{spec.holes} under-resolved eigenvalue(s) above the last one listed"
    else:
        why = f"only {spec.converged} of {spec.requested} eigenvalues converged"
    sys.stderr.write(f"fem-band: not converged: {spec.method} spectrum incomplete: {why}\n")
    return 3


def _res_text(info: dict[str, Any]) -> str:
    if "degree" in info:
        return f"(degree {info['degree']}, {info['cells']} cells)"
    if "N" in info:
        return f"(N = {info['N']})"
    return ""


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

"""``fem-band eig``: the leading eigenvalues of uniform shear."""

from __future__ import annotations

import argparse
from typing import Any

from fem_band.app.cli.args import add_model_args, add_resolution_args, emit_json, model_from_args, number
from fem_band.app.cli.report import print_warnings, spectrum_status, verdict_text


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
        return spectrum_status(spec)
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
    print_warnings(spec)
    return spectrum_status(spec)


def _res_text(info: dict[str, Any]) -> str:
    if "degree" in info:
        return f"(degree {info['degree']}, {info['cells']} cells)"
    if "N" in info:
        return f"(N = {info['N']})"
    return ""

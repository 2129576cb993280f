"""The k_x parts of the command line: ``eig --kx K``, ``band --kx-scan KMAX``,
``branch --kx-max KMAX`` (k_x in units of the inverse gap, k_x ≥ 0: ω(−k) = conj ω(k)).

Each sub-command's module adds one argument and calls one function here.
"""

from __future__ import annotations

import argparse
from typing import Any

from fem_band.app.cli.args import emit_json, model_from_args
from fem_band.app.cli.report import print_warnings, spectrum_status, verdict_text


def run_eig_kx(args: argparse.Namespace) -> int:
    """``eig --kx K``: the eig output at k_x = K, ``kx`` in the JSON."""
    from fem_band.physics.uniform import UniformState
    from fem_band.spectra.dispatch import spectrum

    model = model_from_args(args)
    state = UniformState(model, args.nu, args.H, args.e)
    kx = float(args.kx)
    spec = spectrum(state, args.nev, args.method, kx=kx, degree=args.degree, cells=args.cells, N=args.N)
    out = {
        "model": model.name,
        "nu": state.nu,
        "H": state.H,
        "e": state.e,
        "kx": kx,
        "method": args.method,
        "nev": args.nev,
        **spec.as_dict(),
        "resolution": spec.info,
    }
    if args.json:
        emit_json(out)
        return spectrum_status(spec)
    print(
        f"model {model.name}  nu = {state.nu:g}  H = {state.H:g}  e = {state.e:g}  kx = {kx:g} (1/gap)  "
        f"method = {args.method}"
    )
    print(f"{'#':>3} {'growth rate Re(w)':>22} {'frequency Im(w)':>22}  kind")
    for i, m in enumerate(spec.modes, 1):
        print(f"{i:>3} {m.value.real:>22.14e} {m.value.imag:>22.14e}  {m.kind}")
    if spec.accumulation is not None:
        print(f"continuous spectrum at Re w = {spec.accumulation:.10e} (density advected by the base flow)")
    if spec.modes:
        lead = spec.modes[0]
        print(f"uniform shear at kx = {kx:g} is {verdict_text(spec)}: {lead.value:.6e}")
    print_warnings(spec)
    return spectrum_status(spec)


def band_kx_scan(out: dict[str, Any], st: Any, model: Any, args: argparse.Namespace) -> None:
    """``band --kx-scan KMAX``: the leading ω of the state over k_x ∈ [0, KMAX] into ``out``
    (``kx_scan``, ``kx_most_dangerous``, ``growth_max``, ``stable_2d``, ``kx0``, ``kx0_plus``)."""
    from fem_band.banded.kx import kx_grid, scan, solver_about

    S = solver_about(st, model, args.e, mesh=args.mesh, degree=args.degree, adapt=args.adapt)
    res = scan(S, kx_grid(args.kx_scan), name="kx-scan")
    out.update(res.as_dict())
    if not args.json:
        print(
            f"kx scan [0, {args.kx_scan:g}] ({res.kx.size} points): max growth {res.growth_max:.6e} at kx = "
            f"{res.most_dangerous:.4g}; kx = 0: {res.kx0.real:.6e}, kx -> 0+: {res.kx0_plus.real:.6e}; "
            f"{_verdict_2d(res)} in 2D"
        )


def branch_kx(out: dict[str, Any], br: Any, model: Any, args: argparse.Namespace) -> None:
    """``branch --kx-max KMAX``: for every state, max over k_x ∈ [0, KMAX] of Re ω."""
    from fem_band.banded.kx import kx_grid, scan, solver_about

    grid = kx_grid(args.kx_max, linear=8, per_decade=1)
    rows = []
    for s, d in zip(br.states, out["states"]):
        S = solver_about(s, model, args.e, mesh=args.mesh, degree=args.degree, adapt=args.adapt)
        res = scan(S, grid, name="kx-max")
        d.update(growth_2d=res.growth_max, kx_most_dangerous=res.most_dangerous, stable_2d=res.stable_2d)
        rows.append((s.H, res))
    out["kx_max"] = float(args.kx_max)
    out["all_stable_2d"] = bool(all(r.stable_2d for _, r in rows)) if rows else None
    if not args.json:
        print(f"{'H':>10} {'max_kx Re(w)':>14} {'at kx':>8}  2D verdict (kx in [0, {args.kx_max:g}])")
        for H, r in rows:
            print(f"{H:>10.4f} {r.growth_max:>14.6e} {r.most_dangerous:>8.4g}  {_verdict_2d(r)}")


def _verdict_2d(res: Any) -> str:
    return "UNSTABLE" if res.verdict_2d == "unstable" else res.verdict_2d


__all__ = ["band_kx_scan", "branch_kx", "run_eig_kx"]

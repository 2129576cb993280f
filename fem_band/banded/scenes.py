"""Scene data and plots of banded states (SPEC §7: fig 11; bifurcation diagrams bands-A..D).

Data functions return plain dicts (numpy arrays + key numbers); plot functions
take such a dict and a matplotlib Figure. No solver code here beyond calls to
:mod:`.api`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import ConvergenceError
from .api import banded_branch, banded_state, branch_table, problem


def fig11_data(model: str = "A", nu: float = 0.5, e: float = 0.9,
               Hs: tuple[float, ...] = (50.0, 75.0, 125.0), mode: int = 1,
               mesh: str | None = None) -> dict[str, Any]:
    """Banded profiles ν(y), T(y), u(y) at several gaps (paper fig. 11)."""
    pb = problem(model, e, mesh)
    out: dict[str, Any] = {"model": model, "nu_bar": nu, "e": e, "mode": mode, "H": list(Hs),
                           "profiles": {}, "beta_d": [], "beta_d_uniform": None, "stable": [],
                           "leading_eigenvalue": [], "nu_max": [], "T_min": []}
    for H in Hs:
        st, br = banded_state(model, nu, H, e, mode=mode, mesh=mesh)
        prof = pb.evaluator.profile(st.z)
        out["profiles"][float(H)] = {k: prof[k] for k in ("y", "nu", "T", "u")}
        out["beta_d"].append(st.beta_d)
        out["beta_d_uniform"] = st.beta_d_uniform
        out["stable"].append(st.stable)
        out["leading_eigenvalue"].append(None if st.leading_eigenvalue is None
                                         else st.leading_eigenvalue.real)
        out["nu_max"].append(st.nu_max)
        out["T_min"].append(st.T_min)
        out["H_bifurcation"] = br.bifurcation.H
    return out


def plot_fig11(data: dict[str, Any], fig: Any) -> Any:
    axs = fig.subplots(1, 3)
    for H, p in data["profiles"].items():
        axs[0].plot(p["y"], p["nu"], label=f"H = {H:g}")
        axs[1].semilogy(p["y"], p["T"], label=f"H = {H:g}")
        axs[2].plot(p["y"], p["u"], label=f"H = {H:g}")
    for ax, lab in zip(axs, (r"$\nu$", r"$T$", r"$u$")):
        ax.set_xlabel("y")
        ax.set_ylabel(lab)
    axs[0].axhline(data["nu_bar"], color="0.6", lw=0.8, ls=":")
    axs[0].legend(fontsize="small")
    fig.suptitle(f"model {data['model']}, " + r"$\bar\nu$" + f" = {data['nu_bar']:g}, e = {data['e']:g}: "
                 f"banded steady states (mode {data['mode']})")
    return fig


def bands_data(model: str, nu: float = 0.5, e: float = 0.9, Hmax: float = 125.0,
               modes: tuple[int, ...] = (1, 2), mesh: str | None = None) -> dict[str, Any]:
    """Bifurcation diagram β_d(H) of the banded branches of ``modes`` beside uniform shear.

    Per branch: H, beta_d, stable (leading eigenvalue < 0; NaN growth where the
    eigen-solver did not converge), folds and why it stopped. ``selected``: at
    each H of a common grid, which state (uniform or branch label) has the lowest β_d.
    """
    pb = problem(model, e, mesh)
    out: dict[str, Any] = {"model": model, "nu_bar": nu, "e": e, "Hmax": Hmax, "branches": {},
                           "beta_d_uniform": None, "errors": {}}
    for n in modes:
        try:
            hn = pb.check(nu, n)
        except Exception as exc:  # mode never bifurcates
            out["errors"][f"n={n}"] = str(exc)
            continue
        if hn >= Hmax:
            continue
        for sign in ((1,) if n % 2 else (1, -1)):  # odd n: the partner is the mirror image
            label = f"n={n}" + ("" if n % 2 else f",{'+' if sign > 0 else '-'}")
            try:
                br = banded_branch(model, nu, Hmax, e, mode=n, sign=sign, mesh=mesh)
            except ConvergenceError as exc:
                out["errors"][label] = str(exc)
                continue
            tab = branch_table(br)
            tab.update(folds=np.array(br.folds), stopped=br.stopped, H_bifurcation=br.bifurcation.H)
            out["branches"][label] = tab
            out["beta_d_uniform"] = float(tab["beta_d_uniform"][0]) if len(tab["H"]) else None
    # lowest β_d on a common H grid (uniform is always available)
    from ..uniform import beta_d, neutral_gap

    bu = float(beta_d(model, nu, e))
    out["beta_d_uniform"] = bu
    out["H_neutral"] = {n: float(neutral_gap(model, nu, e, n)) for n in modes}
    grid = np.linspace(1.0, Hmax, 400)
    best = np.full(grid.size, bu)
    who = np.array(["uniform"] * grid.size, dtype=object)
    for label, tab in out["branches"].items():
        H, b = tab["H"], tab["beta_d"]
        if H.size < 2:
            continue
        for i, h in enumerate(grid):  # every branch point crossing h (folds: several)
            idx = np.nonzero((H[:-1] - h) * (H[1:] - h) <= 0)[0]
            for j in idx:
                if H[j + 1] == H[j]:
                    continue
                bb = b[j] + (h - H[j]) * (b[j + 1] - b[j]) / (H[j + 1] - H[j])
                if bb < best[i]:
                    best[i], who[i] = bb, label
    out["selected"] = {"H": grid, "beta_d": best, "state": who}
    return out


def plot_bands(data: dict[str, Any], fig: Any) -> Any:
    ax = fig.subplots()
    Hmax = data["Hmax"]
    ax.axhline(data["beta_d_uniform"], color="k", lw=1.0, label="uniform")
    for label, tab in data["branches"].items():
        H, b, st = tab["H"], tab["beta_d"], tab["stable"]
        line, = ax.plot(H, np.where(st, b, np.nan), lw=2.0, label=f"banded {label} (stable)")
        ax.plot(H, np.where(~st, b, np.nan), lw=1.0, ls="--", color=line.get_color(),
                label=f"banded {label} (unstable/undetermined)")
        ax.plot([tab["H_bifurcation"]], [data["beta_d_uniform"]], "o", color=line.get_color())
    ax.set_xlim(0, Hmax)
    ax.set_xlabel("H")
    ax.set_ylabel(r"$\beta_d$")
    ax.legend(fontsize="small")
    ax.set_title(f"model {data['model']}, " + r"$\bar\nu$" + f" = {data['nu_bar']:g}, e = {data['e']:g}")
    return fig


def bands_A(**kw: Any) -> dict[str, Any]:
    return bands_data("A", **kw)


def bands_B(**kw: Any) -> dict[str, Any]:
    return bands_data("B", **kw)


def bands_C(**kw: Any) -> dict[str, Any]:
    return bands_data("C", **kw)


def bands_D(**kw: Any) -> dict[str, Any]:
    return bands_data("D", **kw)


__all__ = ["bands_A", "bands_B", "bands_C", "bands_D", "bands_data", "fig11_data", "plot_bands",
           "plot_fig11"]

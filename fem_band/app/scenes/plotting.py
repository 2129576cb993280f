"""Plot helpers shared by the scenes (matplotlib, Agg backend; no computation here)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def figure(size: tuple[float, float] = (6.4, 4.8)) -> Any:
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=size)
    return fig


def neutral_lines(x: np.ndarray, y: np.ndarray, z: np.ndarray, level: float = 0.0) -> list[np.ndarray]:
    """Contour lines z = level of z(y_i, x_j) (rows along y) as (N, 2) arrays of (x, y)."""
    import contourpy

    zz = np.ma.masked_invalid(z)
    gen = contourpy.contour_generator(x=np.asarray(x), y=np.asarray(y), z=zz, line_type=contourpy.LineType.Separate)
    return [np.asarray(seg) for seg in gen.lines(level) if len(seg) > 1]


def growth_levels(g: np.ndarray) -> list[float]:
    """Contour levels for a growth-rate field: four positive fractions of the maximum,
    and negative 1-2-5 steps from the scale of the maximum down to the minimum."""
    g = g[np.isfinite(g)]
    gmax, gmin = float(g.max()), float(g.min())
    levels: list[float] = []
    pos = g[g > 0]
    if gmax > 0 and gmax > 20 * float(np.median(pos)):
        # positive rates spanning decades (models C, B^p near their divergence): 1-2-5 steps
        lo = math.floor(math.log10(float(np.percentile(pos, 10))))
        steps = [m * 10.0**k for k in range(lo, lo + 10) for m in (1, 2, 5) if m * 10.0**k < gmax]
        levels += steps[-8:]
    elif gmax > 0:
        levels += [gmax * f for f in (0.25, 0.5, 0.75, 0.95)]
    if gmin < 0:
        s0 = gmax if gmax > 0 else abs(gmin) * 1e-3
        lo = math.floor(math.log10(s0))
        for k in range(lo, lo + 8):
            for m in (1, 2, 5):
                v = -m * 10.0**k
                if v > gmin:
                    levels.append(v)
        levels = [v for v in levels if v >= 0 or v <= -0.9 * s0]
        neg = sorted(v for v in levels if v < 0)
        if len(neg) > 9:  # keep it readable: the nine closest to zero
            drop = set(neg[:-9])
            levels = [v for v in levels if v not in drop]
    return sorted(set(levels))


def _fmt(v: float) -> str:
    if v == 0:
        return "0"
    return f"{v:.1e}".replace("e-0", "e-").replace("e+0", "e")


def phase_diagram(
    ax: Any,
    H: np.ndarray,
    nu: np.ndarray,
    g: np.ndarray,
    *,
    title: str,
    overlay: list[tuple[np.ndarray, np.ndarray, str]] | None = None,
) -> None:
    """Growth-rate contours in the (H, ν) plane, unstable region shaded, the neutral
    contour thick and labelled 0; ``overlay`` = [(H(ν), ν, label)] dashed lines."""
    levels = growth_levels(g)
    finite = np.isfinite(g)
    if np.any(g[finite] > 0):
        ax.contourf(H, nu, np.where(finite, g, np.nan), levels=[0.0, np.inf], colors=["#f6c9b0"])
    import matplotlib.pyplot as plt

    neg = [v for v in levels if v < 0]
    pos = [v for v in levels if v > 0]
    for lv, cmap, span in ((neg, plt.cm.Blues, (1.0, 0.35)), (pos, plt.cm.Reds, (0.45, 1.0))):
        if lv:
            cols = [cmap(x) for x in np.linspace(*span, len(lv))]
            cs = ax.contour(H, nu, g, levels=lv, colors=cols, linewidths=0.8)
            ax.clabel(cs, fmt=_fmt, fontsize=6, inline=True)
    if np.nanmin(g) < 0 < np.nanmax(g):
        c0 = ax.contour(H, nu, g, levels=[0.0], colors="k", linewidths=1.8)
        ax.clabel(c0, fmt=lambda v: "0", fontsize=9, inline=True)
    for hx, ny, lab in overlay or []:
        ax.plot(hx, ny, "k--", lw=0.8, label=lab)
    if overlay:
        ax.legend(loc="lower right", fontsize=7, framealpha=0.8)
    ax.set_xlim(float(H.min()), float(H.max()))
    ax.set_ylim(float(nu.min()), float(nu.max()))
    ax.set_xlabel("$H$")
    ax.set_ylabel(r"$\nu$")
    ax.set_title(title, fontsize=10)


def frequency_diagram(ax: Any, H: np.ndarray, nu: np.ndarray, f: np.ndarray, g: np.ndarray, *, title: str) -> None:
    """Frequency contours of the least-stable mode; the growth-rate neutral contour dashed."""
    fin = f[np.isfinite(f)]
    fmax = float(fin.max()) if fin.size else 0.0
    if fmax > 0:
        levels = list(np.round(np.linspace(0, fmax, 9)[1:-1], 12))
        cs = ax.contour(H, nu, f, levels=levels, cmap="viridis", linewidths=0.8)
        ax.clabel(cs, fmt=lambda v: f"{v:.3g}", fontsize=6, inline=True)
    if np.nanmin(g) < 0 < np.nanmax(g):
        c0 = ax.contour(H, nu, g, levels=[0.0], colors="k", linewidths=1.4, linestyles="--")
        ax.clabel(c0, fmt=lambda v: "0", fontsize=8, inline=True)
    ax.set_xlim(float(H.min()), float(H.max()))
    ax.set_ylim(float(nu.min()), float(nu.max()))
    ax.set_xlabel("$H$")
    ax.set_ylabel(r"$\nu$")
    ax.set_title(title, fontsize=10)


__all__ = ["figure", "frequency_diagram", "growth_levels", "neutral_lines", "phase_diagram"]

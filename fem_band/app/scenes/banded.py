"""Scenes of banded steady states (docs/physics.md §6, §7): fig 11 and the bifurcation diagrams bands-A..D.

They go through the same engine as the stability scenes: each is a
:class:`~fem_band.app.scenes.requests.Request` whose points -- the gaps of fig. 11,
the branches (mode, member of the pair) of a diagram -- are dealt over the MPI
ranks (each rank continues its own states on COMM_SELF) and whose result is
cached under a key that includes the source digest of everything it runs
(:func:`~fem_band.app.scenes.engine.route_digest` ``"banded"``: the banded
package, the physics, the FEM route). Results are plain arrays, so the cache and
the scene's ``.npz`` hold no pickles.

The banded package (and with it dolfinx) is imported only when a state is
computed, so registering these scenes costs nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from fem_band.app.scenes.engine import Context, model_of, route_digest
from fem_band.app.scenes.registry import Scene, register
from fem_band.app.scenes.requests import Request
from fem_band.core.errors import ConvergenceError, InputError

#: bifurcation diagrams computed with adaptive refinement at the full level (B: the interior
#: layer at ν_f below the fold is not resolved by the graded meshes; docs, banded section)
ADAPTIVE_SCENES = ("B",)
#: the profile columns stored per state of fig. 11
PROFILE_FIELDS = ("y", "nu", "T", "u")
#: the branch-table columns stored per branch of a diagram (fem_band.banded.api.branch_table)
BRANCH_COLUMNS = ("H", "beta_d", "stable", "growth_rate", "resolved", "beta_d_change", "cells")


def mesh_for(ctx: Context) -> str | None:
    """The banded mesh of a grid level (None: the banded package's default)."""
    return "wall12" if ctx.level == "coarse" else None


class BandedRequest(Request):
    """What the banded requests share: they always run the FEM steady solver
    (``ctx.method`` and ``--degree/--cells`` choose the eigen-solver of the
    stability scenes, not this), and their key digests the banded sources."""

    fixed_method = "fem (banded steady states)"

    def inputs(self, ctx: Context) -> dict[str, Any]:
        d = super().inputs(ctx)
        d["route_source"] = route_digest("banded")
        return d

    def resolution(self, ctx: Context) -> dict[str, Any]:
        return {"mesh": getattr(self, "mesh", None) or "default", "adapt": bool(getattr(self, "adapt", False))}


@dataclass(frozen=True)
class BandedProfiles(BandedRequest):
    """Banded profiles ν(y), T(y), u(y) of mode ``mode`` at the gaps ``H`` (ν̄ fixed), each
    continued from the bifurcation point on its own, with its resolution verdict."""

    nu: float = 0.5
    H: tuple[float, ...] = ()
    mode: int = 1
    mesh: str | None = None
    adapt: bool = False

    quantity = "banded-profiles"

    def points(self, ctx: Context) -> int:
        return len(self.H)

    def point_order(self, n: int) -> np.ndarray:
        """Largest gap first (the longest continuation)."""
        return np.argsort(-np.asarray(self.H), kind="stable")

    def solve_point(self, i: int, ctx: Context) -> dict[str, Any]:
        from fem_band.banded.api import banded_state

        st, br = banded_state(
            model_of_request(self), self.nu, self.H[i], self.e, mode=self.mode, mesh=self.mesh, adapt=self.adapt
        )
        prof = st.disc.evaluator.profile(st.z, H=st.H)
        rs = st.resolution_summary()
        lead = st.leading_eigenvalue
        return {
            "profile": {k: np.asarray(prof[k], dtype=float) for k in PROFILE_FIELDS},
            "beta_d": st.beta_d,
            "beta_d_uniform": st.beta_d_uniform,
            "stable": bool(st.stable),
            "leading_eigenvalue": np.nan if lead is None else float(lead.real),
            "nu_max": st.nu_max,
            "T_min": st.T_min,
            "resolved": bool(rs["resolved"]),
            "beta_d_change": np.nan if rs["beta_d_change"] is None else float(rs["beta_d_change"]),
            "cells": int(st.cells),
            "H_bifurcation": bifurcation_gap(br),
        }

    def assemble(self, results: list[Any], ctx: Context) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {"H": np.asarray(self.H, dtype=float)}
        for name in ("beta_d", "leading_eigenvalue", "nu_max", "T_min", "beta_d_change", "H_bifurcation"):
            out[name] = np.asarray([r[name] for r in results], dtype=float)
        for name in ("stable", "resolved"):
            out[name] = np.asarray([r[name] for r in results], dtype=bool)
        out["cells"] = np.asarray([r["cells"] for r in results], dtype=int)
        out["beta_d_uniform"] = np.asarray(results[-1]["beta_d_uniform"], dtype=float)
        for i, r in enumerate(results):
            for k in PROFILE_FIELDS:
                out[f"{k}_{i}"] = r["profile"][k]
        return out


@dataclass(frozen=True)
class BandedBranches(BandedRequest):
    """Bifurcation diagram β_d(H) of the banded branches of ``modes`` beside uniform shear.

    One point per branch: (n, +1) for odd n (the partner is the mirror image),
    (n, ±1) for even n, every n whose closed-form H_n lies below ``Hmax``; a mode
    that never bifurcates at ν̄ is one point that records why. Per branch: the
    columns :data:`BRANCH_COLUMNS` (NaN growth where the eigen-solver did not
    converge), folds, why it stopped, its bifurcation gap and unresolved states.
    ``selected_*``: at each H of a common grid, the state of lowest β_d.
    """

    nu: float = 0.5
    Hmax: float = 125.0
    modes: tuple[int, ...] = (1, 2)
    mesh: str | None = None
    adapt: bool = False

    quantity = "banded-branches"

    def _neutral(self) -> np.ndarray:
        from fem_band.physics.uniform import neutral_gap

        model = model_of_request(self)
        return np.asarray([float(neutral_gap(model, self.nu, self.e, n)) for n in self.modes])

    def _branches(self) -> list[tuple[int, int]]:
        """(n, sign) of every point; sign 0: mode n never bifurcates (recorded as an error)."""
        pts: list[tuple[int, int]] = []
        for n, hn in zip(self.modes, self._neutral()):
            if not np.isfinite(hn):
                pts.append((n, 0))
            elif hn < self.Hmax:
                pts += [(n, s) for s in ((1,) if n % 2 else (1, -1))]
        return pts

    def points(self, ctx: Context) -> int:
        return len(self._branches())

    @staticmethod
    def label(n: int, sign: int) -> str:
        return f"n={n}" + ("" if n % 2 or sign == 0 else f",{'+' if sign > 0 else '-'}")

    def solve_point(self, i: int, ctx: Context) -> tuple[str, str, Any]:
        from fem_band.banded.api import banded_branch, branch_table, problem

        n, sign = self._branches()[i]
        label = self.label(n, sign)
        if sign == 0:
            try:
                problem(model_of_request(self), self.e, self.mesh, adapt=self.adapt).check(self.nu, n)
            except InputError as exc:
                return ("error", label, str(exc))
            return ("error", label, f"mode {n} has no finite closed-form neutral gap")
        try:
            br = banded_branch(
                model_of_request(self), self.nu, self.Hmax, self.e, mode=n, sign=sign, mesh=self.mesh, adapt=self.adapt
            )
        except ConvergenceError as exc:
            return ("error", label, str(exc))
        tab = branch_table(br)
        cols = {k: np.asarray(tab[k]) for k in BRANCH_COLUMNS}
        cols["folds"] = np.asarray(br.folds, dtype=float)
        cols["H_bifurcation"] = np.asarray(bifurcation_gap(br), dtype=float)
        cols["unresolved"] = np.asarray(int(br.unresolved))
        cols["stopped"] = np.asarray(str(br.stopped))
        return ("ok", label, cols)

    def assemble(self, results: list[Any], ctx: Context) -> dict[str, np.ndarray]:
        from fem_band.physics.uniform import beta_d

        bu = float(beta_d(model_of_request(self), self.nu, self.e))
        out: dict[str, np.ndarray] = {
            "beta_d_uniform": np.asarray(bu),
            "modes": np.asarray(self.modes, dtype=int),
            "H_neutral": self._neutral(),
        }
        labels, err_labels, err_msgs = [], [], []
        for kind, label, val in results:
            if kind == "error":
                err_labels.append(label)
                err_msgs.append(val)
                continue
            labels.append(label)
            for k, v in val.items():
                out[f"{label}:{k}"] = v
        out["labels"] = np.asarray(labels, dtype=str)
        out["error_labels"] = np.asarray(err_labels, dtype=str)
        out["error_messages"] = np.asarray(err_msgs, dtype=str)
        grid, best, who = lowest_beta_d(bu, self.Hmax, {lab: (out[f"{lab}:H"], out[f"{lab}:beta_d"]) for lab in labels})
        out["selected_H"], out["selected_beta_d"], out["selected_state"] = grid, best, who
        return out

    def closed(self, ctx: Context) -> dict[str, np.ndarray]:  # no branch below Hmax
        return self.assemble([], ctx)


def bifurcation_gap(br: Any) -> float:
    """H of the branch's bifurcation point (NaN if the branch records none)."""
    return math.nan if br.bifurcation is None else float(br.bifurcation.H)


def model_of_request(req: Request) -> Any:
    return model_of(req.model, req.params)


def lowest_beta_d(
    bu: float, Hmax: float, branches: dict[str, tuple[np.ndarray, np.ndarray]]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """At each H of 400 points in [1, Hmax]: the lowest β_d among uniform shear (``bu``)
    and every branch point crossing H (folds: several), and whose it is."""
    grid = np.linspace(1.0, Hmax, 400)
    best = np.full(grid.size, bu)
    who = np.array(["uniform"] * grid.size, dtype=object)
    for label, (H, b) in branches.items():
        if H.size < 2:
            continue
        for i, h in enumerate(grid):
            idx = np.nonzero((H[:-1] - h) * (H[1:] - h) <= 0)[0]
            for j in idx:
                if H[j + 1] == H[j]:
                    continue
                bb = b[j] + (h - H[j]) * (b[j + 1] - b[j]) / (H[j + 1] - H[j])
                if bb < best[i]:
                    best[i], who[i] = bb, label
    return grid, best, np.asarray(who, dtype=str)


# ------------------------------------------------------------------ plots and key numbers
def plot_fig11(fig: Any, data: dict[str, Any], ctx: Context) -> Any:
    d = data["profiles"]
    axs = fig.subplots(1, 3)
    for i, H in enumerate(d["H"]):
        for ax, k in zip(axs, ("nu", "T", "u")):
            (ax.semilogy if k == "T" else ax.plot)(d[f"y_{i}"], d[f"{k}_{i}"], label=f"H = {H:g}")
    for ax, lab in zip(axs, (r"$\nu$", r"$T$", r"$u$")):
        ax.set_xlabel("y")
        ax.set_ylabel(lab)
    req = FIG11
    axs[0].axhline(req.nu, color="0.6", lw=0.8, ls=":")
    axs[0].legend(fontsize="small")
    fig.suptitle(
        f"model {req.model}, " + r"$\bar\nu$" + f" = {req.nu:g}, e = {req.e:g}: banded steady states (mode {req.mode})"
    )
    return fig


def fig11_keys(data: dict[str, Any], ctx: Context) -> dict[str, Any]:
    d = data["profiles"]
    return {
        "H": [float(x) for x in d["H"]],
        "beta_d": [float(x) for x in d["beta_d"]],
        "beta_d_uniform": float(d["beta_d_uniform"]),
        "H_bifurcation": float(d["H_bifurcation"][-1]),
        "nu_max": [float(x) for x in d["nu_max"]],
        "T_min": [float(x) for x in d["T_min"]],
        "stable": [bool(x) for x in d["stable"]],
        "resolved": [bool(x) for x in d["resolved"]],
        "beta_d_change": [float(x) for x in d["beta_d_change"]],
        "cells": [int(x) for x in d["cells"]],
        "mesh": mesh_for(ctx) or "default",
    }


def plot_bands(fig: Any, data: dict[str, Any], ctx: Context) -> Any:
    d = data["branches"]
    ax = fig.subplots()
    bu = float(d["beta_d_uniform"])
    ax.axhline(bu, color="k", lw=1.0, label="uniform")
    for label in d["labels"]:
        H, b, st = d[f"{label}:H"], d[f"{label}:beta_d"], d[f"{label}:stable"]
        (line,) = ax.plot(H, np.where(st, b, np.nan), lw=2.0, label=f"banded {label} (stable)")
        ax.plot(
            H,
            np.where(~st, b, np.nan),
            lw=1.0,
            ls="--",
            color=line.get_color(),
            label=f"banded {label} (unstable/undetermined)",
        )
        ax.plot([float(d[f"{label}:H_bifurcation"])], [bu], "o", color=line.get_color())
    Hmax = float(d["selected_H"][-1])
    ax.set_xlim(0, Hmax)
    ax.set_xlabel("H")
    ax.set_ylabel(r"$\beta_d$")
    ax.legend(fontsize="small")
    ax.set_title(f"model {data['model']}, " + r"$\bar\nu$" + f" = {data['nu']:g}, e = {data['e']:g}")
    return fig


def bands_keys(data: dict[str, Any], ctx: Context) -> dict[str, Any]:
    d = data["branches"]
    keys: dict[str, Any] = {
        "beta_d_uniform": float(d["beta_d_uniform"]),
        "H_neutral": {str(int(n)): float(h) for n, h in zip(d["modes"], d["H_neutral"])},
        "errors": {str(a): str(b) for a, b in zip(d["error_labels"], d["error_messages"])},
        "lowest_beta_d_states": list(dict.fromkeys(str(s) for s in d["selected_state"])),
    }
    for label in d["labels"]:
        b = np.asarray(d[f"{label}:beta_d"], dtype=float)
        keys[f"branch {label}"] = {
            "H_bifurcation": float(d[f"{label}:H_bifurcation"]),
            "H_end": float(d[f"{label}:H"][-1]),
            "beta_d_min": float(np.nanmin(b)) if b.size else None,
            "folds": [float(x) for x in d[f"{label}:folds"]],
            "stopped": str(d[f"{label}:stopped"]),
            "states": int(b.size),
            "unresolved_states": int(d[f"{label}:unresolved"]),
            "max_beta_d_change": float(np.nanmax(d[f"{label}:beta_d_change"])) if b.size else None,
            "max_cells": int(np.max(d[f"{label}:cells"])) if b.size else None,
        }
    return keys


# ------------------------------------------------------------------ registration
#: fig. 11 of the paper: model A, ν̄ = 0.5, e = 0.9, H = 50, 75, 125, mode 1
FIG11 = BandedProfiles("A", 0.9, nu=0.5, H=(50.0, 75.0, 125.0), mode=1)


def fig11_requests(ctx: Context) -> dict[str, Request]:
    from dataclasses import replace

    return {"profiles": replace(FIG11, mesh=mesh_for(ctx))}


def bands_requests(model: str) -> Any:
    def requests(ctx: Context) -> dict[str, Request]:
        # adaptive at the full level only: the coarse preview (wall12, Hmax = 60) stays cheap
        # (B adaptive there: ~35 s) and its unresolved states are counted in the key numbers
        adapt = model in ADAPTIVE_SCENES and ctx.level != "coarse"
        Hmax = 60.0 if ctx.level == "coarse" else 125.0
        return {
            "branches": BandedBranches(model, 0.9, nu=0.5, Hmax=Hmax, modes=(1, 2), mesh=mesh_for(ctx), adapt=adapt)
        }

    return requests


def _with_meta(model: str, plot: Any) -> Any:
    return lambda fig, data, ctx: plot(fig, {**data, "model": model, "nu": 0.5, "e": 0.9}, ctx)


def register_scenes() -> None:
    """Add fig11 and bands-A..D to the registry."""
    register(
        Scene(
            "fig11",
            "Model A, ν̄ = 0.5, e = 0.9: banded steady profiles ν(y), T(y), u(y) at "
            "H = 50, 75, 125 (mode n = 1), from the bifurcation point by continuation.",
            plot_fig11,
            fig11_keys,
            requests=fig11_requests,
            size=(11.0, 3.8),
            tags=("banded",),
        )
    )
    for model in ("A", "B", "C", "D"):
        register(
            Scene(
                f"bands-{model}",
                f"Model {model}, ν̄ = 0.5, e = 0.9: bifurcation diagram β_d(H) of the banded "
                "branches n = 1, 2 beside uniform shear (solid: stable, dashed: unstable or "
                "undetermined); the key numbers say which state has the lowest β_d.",
                _with_meta(model, plot_bands),
                bands_keys,
                requests=bands_requests(model),
                size=(7.0, 4.8),
                tags=("banded",),
            )
        )


register_scenes()

__all__ = [
    "ADAPTIVE_SCENES",
    "BandedBranches",
    "BandedProfiles",
    "FIG11",
    "bands_keys",
    "fig11_keys",
    "lowest_beta_d",
    "mesh_for",
    "plot_bands",
    "plot_fig11",
    "register_scenes",
]

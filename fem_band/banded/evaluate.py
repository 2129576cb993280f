"""Numpy evaluation of a steady solution z = (s dofs, π, σ) on its mesh.

The fields (ν, T, u_y, the reconstructed velocity u, the energy balance, ...) at
reference points of every cell from basix tabulation and the numpy laws:
independent of dolfinx's point evaluation and of the UFL forms, so that the
diagnostics of a state check the forms rather than repeat them.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from fem_band.banded.steady import SteadySolver
from fem_band.core.errors import InputError
from fem_band.physics.transport import reduced_steady, reduced_temperature_slope


# ------------------------------------------------------------------ evaluation
def _cell_dofs(V: Any) -> np.ndarray:
    """(cells, dofs per cell) dof indices of V (a sub-space's are its parent's indices)."""
    ncell = V.mesh.topology.index_map(1).size_local
    dm = V.dofmaps(0) if callable(getattr(V, "dofmaps", None)) else V.dofmap
    return np.array([dm.cell_dofs(k) for k in range(ncell)])


def _basix_element(V: Any) -> Any:
    ue = V.ufl_element()
    return ue.basix_element if hasattr(ue, "basix_element") else ue


class Evaluator:
    """Evaluate the fields of a solver vector z = (s dofs, π, σ) at reference points of
    every cell (numpy, from basix tabulation; the laws from
    :func:`fem_band.physics.transport.reduced_steady` with the numpy backend):
    independent of dolfinx's point evaluation and of the UFL forms.

    ν = ν_lim sigmoid(s), T = P/f1(ν), u_y = S/μ, and the velocity
    u(y) = −1/2 + ∫_{−1/2}^{y} S/μ dy' by Gauss–Legendre quadrature of ``nquad``
    points on [cell start, y] (default 2p + 8, more than the forms' 3p + 2 degree
    rule: u(1/2) = 1/2 is then a check of the forms' quadrature, not an identity).
    The same primitive gives the integrated energy balance
    E(y) = q(y) − ∫_{−1/2}^{y} (D − μ u_y²) dy', q = κ T_y the heat flux: zero for
    an exact steady state with adiabatic walls.
    """

    def __init__(self, S: SteadySolver, nquad: int | None = None):
        self.S = S
        coord = S._coords[0]
        self.element = _basix_element(S.W)
        self.dofs = _cell_dofs(S.W)
        self.x0 = coord[self.dofs[:, 0]]
        self.h = coord[self.dofs[:, 1]] - self.x0
        if np.any(self.h <= 0):
            raise InputError("mesh cells must run in the +y direction (vertex 0 below vertex 1)")
        self.order = np.argsort(self.x0)
        tg, wg = np.polynomial.legendre.leggauss(int(nquad or 2 * S.degree + 8))
        self._tg, self._wg = 0.5 * (tg + 1.0), 0.5 * wg

    def _pointwise(self, z: np.ndarray, xi: np.ndarray, H: float) -> dict[str, np.ndarray]:
        """Fields at reference points xi of every cell: arrays (cells ascending, len(xi))."""
        S, o = self.S, self.order
        xi = np.asarray(xi, dtype=float)
        tab = self.element.tabulate(1, xi[:, None])[:, :, :, 0]
        c = z[self.dofs[o]]
        s = c @ tab[0].T
        s_y = (c @ tab[1].T) / self.h[o][:, None]
        P, Sh = float(np.exp(z[S.N])), float(np.exp(z[S.N + 1]))
        nu = S.nu_of(s)
        nu_y = nu * (1.0 - nu / S.nu_lim) * s_y
        e = float(S.e.value)
        red = reduced_steady(S.model, nu, P, Sh, H, e)
        T, u_y = red.T, red.u_y
        mu, kappa, D = red.laws.mu, red.laws.kappa, red.laws.D
        T_y = reduced_temperature_slope(S.model, nu, P, e) * nu_y
        y = self.x0[o][:, None] + xi[None, :] * self.h[o][:, None]
        return {
            "y": y,
            "s": s,
            "s_y": s_y,
            "nu": nu,
            "nu_y": nu_y,
            "T": T,
            "theta": np.log(T),
            "theta_y": T_y / T,
            "u_y": u_y,
            "p": red.laws.p,
            "stress": mu * u_y,
            "q": kappa * T_y,
            "source": D - mu * u_y**2,
            "D": D,
        }

    def _primitive(self, z: np.ndarray, xi: np.ndarray, H: float, keys: tuple[str, ...]) -> dict[str, np.ndarray]:
        """∫_{−1/2}^{y} g dy' at the points xi of every cell, for g = each field in ``keys``."""
        xi = np.asarray(xi, dtype=float)
        pts = (xi[:, None] * self._tg[None, :]).ravel()
        return self._integrate(self._pointwise(z, np.concatenate([pts, self._tg]), H), xi, keys)

    def _integrate(self, g: dict[str, np.ndarray], xi: np.ndarray, keys: tuple[str, ...]) -> dict[str, np.ndarray]:
        h = self.h[self.order][:, None]
        k, ng = xi.size, self._tg.size
        out = {}
        for key in keys:
            vals = g[key]
            part = h * xi[None, :] * (vals[:, : k * ng].reshape(-1, k, ng) @ self._wg)
            full = h[:, 0] * (vals[:, k * ng :] @ self._wg)
            start = np.concatenate([[0.0], np.cumsum(full)[:-1]])
            out[key] = start[:, None] + part
        return out

    def primitive(
        self,
        z: np.ndarray,
        xi: np.ndarray,
        integrand: Callable[[dict[str, np.ndarray]], np.ndarray],
        H: float | None = None,
    ) -> np.ndarray:
        """∫_{−1/2}^{y} integrand(fields) dy' at the points xi of every cell (flat, ascending),
        ``integrand`` mapping the dict of :meth:`at`'s pointwise fields to values."""
        H = self.S.H if H is None else float(H)
        xi = np.asarray(xi, dtype=float)
        pts = np.concatenate([(xi[:, None] * self._tg[None, :]).ravel(), self._tg])
        g = self._pointwise(z, pts, H)
        g["user"] = integrand(g)
        return self._integrate(g, xi, ("user",))["user"].ravel()

    def at(self, z: np.ndarray, xi: np.ndarray, H: float | None = None) -> dict[str, np.ndarray]:
        """Fields at reference points xi ∈ [0, 1] of every cell, cells in ascending y (flat)."""
        H = self.S.H if H is None else float(H)
        g = self._pointwise(z, xi, H)
        prim = self._primitive(z, xi, H, ("u_y", "source"))
        g["u"] = -0.5 + prim["u_y"]
        g["energy_balance"] = g["q"] - prim["source"]
        return {key: v.ravel() for key, v in g.items()}

    def wall_velocity(self, z: np.ndarray, H: float | None = None) -> tuple[float, float]:
        """u(−1/2), u(1/2) of the reconstruction (exactly −1/2 at the first wall)."""
        g = self.at(z, np.array([0.0, 1.0]), H)
        return float(g["u"][0]), float(g["u"][-1])

    def profile(self, z: np.ndarray, per_cell: int | None = None, H: float | None = None) -> dict[str, np.ndarray]:
        """Fields on ascending points (per_cell equispaced per cell, shared vertices once)."""
        k = per_cell or 2 * self.S.degree
        xi = np.linspace(0.0, 1.0, k + 1)
        g = self.at(z, xi, H)
        ncell = self.h.size
        keep = np.ones(ncell * (k + 1), dtype=bool)
        keep[(k + 1) * np.arange(1, ncell)] = False  # first point of every cell but the first
        return {key: v[keep] for key, v in g.items()}

    def on_space(self, z: np.ndarray, V: Any, name: str, H: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(dof indices, values) of field ``name`` interpolated into the (sub-)space V of
        the same mesh: the fields evaluated at V's nodes, cell by cell."""
        dofs, pts = self.nodes_of(V)
        return dofs.ravel(), self._at_cells(z, pts, H)[name].ravel()

    def nodes_of(self, V: Any) -> tuple[np.ndarray, np.ndarray]:
        """Where :meth:`on_space` evaluates for the (sub-)space V of the same mesh: its
        (cells in ascending y, dofs per cell) dof indices and its reference nodes."""
        return _cell_dofs(V)[self.order], _basix_element(V).points[:, 0]

    def on_nodes(
        self, z: np.ndarray, targets: list[tuple[np.ndarray, np.ndarray, str]], H: float | None = None
    ) -> list[np.ndarray]:
        """The values :meth:`on_space` gives for several (dofs, nodes, field) of
        :meth:`nodes_of`, the fields evaluated once per distinct set of nodes (the same
        arrays as one :meth:`on_space` call each: ν into P_{p−1}, u and T into P_p cost
        two evaluations instead of three)."""
        done: dict[bytes, dict[str, np.ndarray]] = {}
        out = []
        for _, pts, name in targets:
            key = pts.tobytes()
            if key not in done:
                done[key] = self._at_cells(z, pts, H)
            out.append(done[key][name].ravel())
        return out

    def _at_cells(self, z: np.ndarray, xi: np.ndarray, H: float | None) -> dict[str, np.ndarray]:
        H = self.S.H if H is None else float(H)
        g = self._pointwise(z, xi, H)
        g["u"] = -0.5 + self._primitive(z, xi, H, ("u_y",))["u_y"]
        return g


def _gauss_evaluator(S: SteadySolver, npts: int | None = None) -> Callable[..., dict[str, np.ndarray]]:
    """Fields at Gauss points of every cell, with quadrature weights ("w")."""
    ev = Evaluator(S)
    npts = npts or (S.degree + 4)
    xg, wg = np.polynomial.legendre.leggauss(npts)
    xi = 0.5 * (xg + 1.0)
    w = (np.abs(ev.h[ev.order])[:, None] * (0.5 * wg)[None, :]).ravel()

    def evaluate(z: np.ndarray, H: float | None = None) -> dict[str, np.ndarray]:
        g = ev.at(z, xi, H)
        g["w"] = w
        return g

    return evaluate


__all__ = ["Evaluator"]

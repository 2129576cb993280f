"""The FEM base state's home, shared by the y-only solver (:mod:`.eigen`) and the
k_x solver (:mod:`.kx`): the mixed space on one mesh and degree, the base
Function U0 = (ν0, u0, v0, T0)(y), the gap H and restitution e as
``fem.Constant`` (so a new base state or gap never recompiles a form), the dof
:class:`~.spaces.Layout`, the rate scales of a base state and the diagonal
similarity of the pencil.

Both solvers differentiate the same residual about this U0
(:mod:`fem_band.physics.forms`); they differ only in what they build from it (the
bordered real pencil at k_x = 0, the four k_x matrices). Written once here, so
the two cannot drift apart: a uniform state is written into U0 in one way, a
banded Function is checked in one way, and the scales are one function.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fem_band.core.compat import PETSc, dolfinx
from fem_band.core.errors import InputError
from fem_band.physics.models import Model
from fem_band.physics.transport import transport_laws
from fem_band.physics.uniform import UniformState, accumulation_rate
from fem_band.spectra.fem.resolution import check_degree
from fem_band.spectra.fem.spaces import Layout, mixed_space_element

fem = dolfinx.fem


def scales(layout: Layout, H: float, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Row and column scales of the pencil's diagonal similarity (docs/physics.md §2)
    for gap H and base temperature scale T: ν' rows/columns 1, momentum rows × H with
    u', v' = U/H, energy rows × 1/T with T' = T Θ; 1 on the Dirichlet dofs."""
    R, S = np.ones(layout.size), np.ones(layout.size)
    for c, (rs, cs) in enumerate(((1.0, 1.0), (H, 1 / H), (H, 1 / H), (1 / T, T))):
        R[layout.dofs[c]] = rs
        S[layout.dofs[c]] = cs
    R[layout.dirichlet] = 1.0
    S[layout.dirichlet] = 1.0
    return R, S


class BaseSpace:
    """The mixed space (ν, u, v, T) of ``degree`` on ``mesh``, the base Function
    ``U0``, the constants ``H`` and ``e``, the ``layout`` and the quadrature degree
    of the stability forms; after :meth:`set_uniform` or :meth:`set_function`,
    ``rate_scale`` (μ0 π²/ν0, the rate of the n = 1 shear mode) and
    ``accumulation`` (the largest local ω∞ = −ν p_ν/(ζ + μ), which bounds the
    continuous part of the spectrum)."""

    def __init__(self, model: Model, mesh: Any, degree: int):
        self.model = model
        self.mesh = mesh
        self.degree = check_degree(degree)
        self.cells = int(mesh.topology.index_map(1).size_local)
        self.V = fem.functionspace(mesh, mixed_space_element(mesh, self.degree))
        self.U0 = fem.Function(self.V, name="base")
        self.H = fem.Constant(mesh, np.asarray(1.0, dtype=PETSc.ScalarType))
        self.e = fem.Constant(mesh, np.asarray(0.9, dtype=PETSc.ScalarType))
        self.quadrature_degree = 3 * self.degree + 2
        self.layout = Layout.of(self.V)
        self.rate_scale = 1.0
        self.accumulation: float | None = None
        self.uniform = False

    def set_uniform(self, state: UniformState) -> None:
        """U0 = uniform shear (ν̄, u = y, v = 0, T0) of ``state``, with its H and e."""
        if state.model is not self.model and state.model != self.model:
            raise InputError(f"model = {state.model.name} differs from the solver's {self.model.name}")
        lay, U0 = self.layout, self.U0
        vals = (
            np.full(lay.coords[0].size, state.nu),
            lay.coords[1].copy(),
            np.zeros(lay.coords[2].size),
            np.full(lay.coords[3].size, state.T0),
        )
        for dofs, v in zip(lay.dofs, vals):
            U0.x.array[dofs] = v
        self.H.value = state.H  # type: ignore[assignment]
        self.e.value = state.e  # type: ignore[assignment]
        mu0 = float(transport_laws(self.model, state.nu, state.T0, state.H, state.e).mu)
        self.rate_scale = mu0 * np.pi**2 / state.nu
        self.accumulation = float(accumulation_rate(self.model, state.nu, state.e))
        self.uniform = True

    def set_function(self, U: Any, H: float, e: float) -> None:
        """U0 = any steady x-invariant Function on this space (e.g. a banded state);
        T and ν must be positive everywhere."""
        if U.x.array.size != self.U0.x.array.size:
            raise InputError("base state: its space differs from the solver's (mesh or degree)")
        self.U0.x.array[:] = U.x.array
        self.H.value = float(H)  # type: ignore[assignment]
        self.e.value = float(e)  # type: ignore[assignment]
        nu = self.U0.x.array[self.layout.dofs[0]]
        T = self.U0.x.array[self.layout.dofs[3]]
        if np.any(T <= 0) or np.any(nu <= 0):
            raise InputError("base state: T and nu must be positive everywhere")
        mu = np.asarray(transport_laws(self.model, nu, np.mean(T), float(H), float(e)).mu)
        self.rate_scale = float(np.mean(mu) * np.pi**2 / np.mean(nu))
        # ω∞ is local, −ν p_ν/(ζ + μ) at each y (H- and T-independent): its
        # largest value bounds the accumulating part of the spectrum
        self.accumulation = float(np.max(accumulation_rate(self.model, nu, float(e))))
        self.uniform = False

    def temperature_scale(self) -> float:
        """The base temperature scale of the pencil's similarity: the mean of T0's dofs."""
        return float(np.mean(self.U0.x.array[self.layout.dofs[3]]))

    def scales(self) -> tuple[np.ndarray, np.ndarray]:
        """:func:`scales` of the current base state (its H and temperature scale)."""
        return scales(self.layout, float(self.H.value), self.temperature_scale())


__all__ = ["BaseSpace", "scales"]

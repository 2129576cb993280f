"""A steady end state, polished and judged: steady SNES, stability, nearest steady branch.

The time stepper's final (ν, u, v, θ) is mapped onto the steady solver's variables
on the same mesh: ν ∈ P_{p−1} is interpolated into P_p (exact) and s = logit(ν/ν_lim)
taken at its nodes; P = ∫ p dy and S = ∫ μ u_y dy (the gap averages of the two
quantities that are constant on a steady state) start π = ln P, σ = ln S. Newton
(:class:`fem_band.banded.steady.SteadySolver`) then converges to the steady state
the flow approached, and :meth:`BandedProblem.state` gives its diagnostics,
resolution verdict and leading eigenvalue (the eigen-solver about the banded
base state, as the continuation does).

Distance from the nearest steady branch: the banded state of the final mode n
and each sign (continued from its bifurcation point on the same mesh, by
:func:`fem_band.banded.api.banded_state`), max |ν_polished − ν_branch| over the
nodes; a branch that does not reach H is reported as absent, with the reason.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fem_band.banded.api import banded_state
from fem_band.banded.problem import BandedProblem
from fem_band.banded.state import BandedState
from fem_band.core.compat import dolfinx
from fem_band.core.errors import ConvergenceError, InputError
from fem_band.dynamics.problem import FlowProblem, scalar

fem = dolfinx.fem


@dataclass
class Polished:
    state: BandedState
    branches: list[dict[str, Any]] = field(default_factory=list)  #: per sign: distance or why absent

    @property
    def distance(self) -> float | None:
        d = [b["distance"] for b in self.branches if b.get("distance") is not None]
        return min(d) if d else None


class Polisher:
    """Steady SNES + stability on the time stepper's own mesh and degree."""

    def __init__(self, pb: FlowProblem):
        self.pb = pb
        self.banded = BandedProblem(pb.model, e=pb.e_value, mesh=pb.mesh, degree=pb.degree)

    def start(self, x: np.ndarray) -> np.ndarray:
        """The steady solver's z = (s, ln P, ln S) of the time stepper's state x."""
        pb, S = self.pb, self.banded.steady
        V0, dofs = pb.sub[0]
        nu = fem.Function(V0)
        nu.x.array[:] = x[dofs]
        nuW = fem.Function(S.W)
        nuW.interpolate(nu)
        snap_P, snap_S = self._averages(x)
        z = np.empty(S.N + S.NGLOBAL)
        z[: S.N] = S.s_of(nuW.x.array)
        z[S.N], z[S.N + 1] = np.log(snap_P), np.log(snap_S)
        return z

    def _averages(self, x: np.ndarray) -> tuple[float, float]:
        pb = self.pb
        pb.bind()  # the compiled forms may be shared with another problem (FlowForms)
        pb.U.x.array[:] = x
        return scalar(pb._pressure), scalar(pb._stress)

    def polish(self, x: np.ndarray, n: int, branches: bool = True) -> Polished:
        pb, bp = self.pb, self.banded
        S = bp.steady
        S.set_parameters(H=pb.H_value, nu_bar=pb.nu_bar)
        z, info = S.solve(self.start(x))
        st = bp.state(z, pb.H_value, pb.nu_bar, max(n, 1), info.iterations, info.residual_norm)
        out = Polished(st)
        if branches and n >= 1:
            _, nu_f = S.field(z)
            for sign in (1, -1):
                try:
                    bs, _ = banded_state(
                        pb.model,
                        pb.nu_bar,
                        pb.H_value,
                        pb.e_value,
                        mode=n,
                        sign=sign,
                        mesh=pb.mesh_name,
                        degree=pb.degree,
                        stability=False,
                    )
                except (InputError, ConvergenceError) as exc:
                    out.branches.append({"mode": n, "sign": sign, "distance": None, "why": str(exc)})
                    continue
                Sb = bs.disc.steady
                _, sb = Sb.field(bs.z)
                dist = float(np.max(np.abs(S.nu_of(nu_f) - Sb.nu_of(sb)))) if sb.size == nu_f.size else None
                out.branches.append(
                    {
                        "mode": n,
                        "sign": sign,
                        "distance": dist,
                        "beta_d": bs.beta_d,
                        "nu_min": bs.nu_min,
                        "nu_max": bs.nu_max,
                    }
                )
        return out


__all__ = ["Polished", "Polisher"]

"""The periodic strip on the prism surface (fem_band.dynamics2d.geometry): a periodic
Helmholtz problem converges at the optimal rate, and the x-derivatives are the flat ones."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("dolfinx")

import ufl  # noqa: E402

from fem_band.core.compat import dolfinx  # noqa: E402
from fem_band.core.errors import InputError  # noqa: E402
from fem_band.dynamics2d.geometry import PeriodicStrip  # noqa: E402
from fem_band.spectra.fem.spaces import field_element  # noqa: E402

fem = dolfinx.fem
L = 3.0


def exact(S: PeriodicStrip, X: np.ndarray) -> np.ndarray:
    """cos(2πx/L + 0.3) cos(π(y + ½)): periodic in x, zero normal derivative at the walls."""
    x, y = S.flat(X.T)
    return np.cos(2 * np.pi * x / L + 0.3) * np.cos(np.pi * (y + 0.5))


def helmholtz_error(p: int, n: int) -> float:
    """L2 error of −Δu + u = f on an n × 2n mesh of Q_p (the exact u above)."""
    S = PeriodicStrip(L, 2 * n, np.linspace(-0.5, 0.5, n + 1))
    V = fem.functionspace(S.mesh, field_element(S.mesh, p))
    W = fem.functionspace(S.mesh, ("Lagrange", p + 3))
    ue = fem.Function(W)
    ue.interpolate(lambda X: exact(S, X))
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    lam = 1 + (2 * np.pi / L) ** 2 + np.pi**2
    A = fem.assemble_matrix(fem.form((S.dx(u) * S.dx(v) + S.dy(u) * S.dy(v) + u * v) * ufl.dx)).to_scipy()
    b = fem.assemble_vector(fem.form(lam * ue * v * ufl.dx)).array
    import scipy.sparse.linalg as spla

    uh = fem.Function(V)
    uh.x.array[:] = spla.spsolve(A.tocsc(), b)
    return float(np.sqrt(fem.assemble_scalar(fem.form((uh - ue) ** 2 * ufl.dx))))


@pytest.mark.parametrize("p", [2, 3])
def test_periodic_helmholtz_converges_at_the_optimal_rate(p: int) -> None:
    # measured: Q2 rates 2.976, 2.995; Q3 3.982, 3.995
    e = [helmholtz_error(p, n) for n in (4, 8, 16)]
    rates = np.log2(np.array(e[:-1]) / np.array(e[1:]))
    assert abs(rates[-1] - (p + 1)) < 0.03, rates


def test_strip_is_isometric_to_the_flat_periodic_strip() -> None:
    S = PeriodicStrip(L, 7, np.linspace(-0.5, 0.5, 4))
    assert abs(S.area() - L) < 1e-13 * L
    X = S.mesh.geometry.x
    x, y = S.flat(X)
    # the nodes sit at x = i L/7 exactly, y on the given nodes
    assert np.allclose(np.sort(np.unique(np.round(x, 12))), np.arange(7) * L / 7, atol=1e-12)
    assert np.allclose(np.unique(np.round(y, 12)), np.linspace(-0.5, 0.5, 4), atol=1e-12)
    # ∂x of the interpolated linear-in-x function x·(seam-free part) is 1 away from the seam
    V = fem.functionspace(S.mesh, ("Lagrange", 2))
    f = fem.Function(V)
    f.interpolate(lambda Z: np.sin(2 * np.pi * S.flat(Z.T)[0] / L))
    # ∫ (∂x f)² = (2π/L)² ∫ cos² = (2π/L)² L/2 to interpolation error; ∫ ∂y f = 0
    val = fem.assemble_scalar(fem.form(S.dx(f) ** 2 * ufl.dx))
    assert abs(val - (2 * np.pi / L) ** 2 * L / 2) < 2e-2 * val
    assert abs(fem.assemble_scalar(fem.form(S.dy(f) ** 2 * ufl.dx))) < 1e-20


def test_strong_x_form_with_edge_jumps_is_the_weak_form() -> None:
    """−∫ u_xx v (cell-wise) + ∫_edges {v} [[u_x n_x]] = ∫ u_x v_x, to rounding: how the
    residual's strong-in-x second derivatives are completed (fem_band.dynamics2d.problem)."""
    S = PeriodicStrip(L, 6, np.linspace(-0.5, 0.5, 4))
    V = fem.functionspace(S.mesh, field_element(S.mesh, 3))
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    nx = S.n_x()
    weak = fem.assemble_matrix(fem.form(S.dx(u) * S.dx(v) * ufl.dx)).to_scipy()
    strong = fem.assemble_matrix(
        fem.form(-S.dx(S.dx(u)) * v * ufl.dx + ufl.avg(v) * (S.dx(u)("+") * nx("+") + S.dx(u)("-") * nx("-")) * ufl.dS)
    ).to_scipy()
    assert abs(weak - strong).max() < 1e-13 * abs(weak).max()
    # the same on the edges across x only (the measure the residual uses)
    only = fem.assemble_matrix(
        fem.form(
            -S.dx(S.dx(u)) * v * ufl.dx
            + ufl.avg(v) * (S.dx(u)("+") * nx("+") + S.dx(u)("-") * nx("-")) * S.dS_across_x()
        )
    ).to_scipy()
    assert abs(weak - only).max() < 1e-13 * abs(weak).max()
    # without the edge terms it is not (the cell-wise u_xx misses the jumps of u_x)
    cellwise = fem.assemble_matrix(fem.form(-S.dx(S.dx(u)) * v * ufl.dx)).to_scipy()
    assert abs(weak - cellwise).max() > 0.1 * abs(weak).max()


def test_bad_strip() -> None:
    with pytest.raises(InputError, match="Lx"):
        PeriodicStrip(-1.0, 4, np.linspace(-0.5, 0.5, 3))
    with pytest.raises(InputError, match="cells along x"):
        PeriodicStrip(1.0, 2, np.linspace(-0.5, 0.5, 3))

"""The UFL forms of physics/forms.py: the steady reduced residual is the energy row of
the one residual. Needs dolfinx (skipped without it)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("dolfinx")

import ufl  # noqa: E402

from fem_band.core.compat import MPI, PETSc, dolfinx  # noqa: E402
from fem_band.physics.forms import residual, steady_reduced_residual  # noqa: E402
from fem_band.physics.models import UFL, get_model  # noqa: E402


@pytest.mark.parametrize("model", ["A", "C"])
def test_steady_reduced_residual_is_the_energy_row_of_the_residual(model: str) -> None:
    """Truth: :func:`residual` itself, energy row only, with T = P/f1(ν), v = 0 and a
    placeholder velocity whose gradient is replaced by S/μ (ufl.replace); both
    assembled on a non-uniform ν profile agree to 1e-14 of the rows' scale."""
    m = get_model(model)
    fem = dolfinx.fem
    msh = dolfinx.mesh.create_interval(MPI.COMM_SELF, 8, [-0.5, 0.5])
    W = fem.functionspace(msh, ("Lagrange", 3))
    s = fem.Function(W)
    s.interpolate(lambda x: 0.3 + 0.8 * np.cos(np.pi * (x[0] + 0.5)))
    r = ufl.TestFunction(W)
    H, e = fem.Constant(msh, PETSc.ScalarType(40.0)), fem.Constant(msh, PETSc.ScalarType(0.9))
    P, S = fem.Constant(msh, PETSc.ScalarType(2e-4)), fem.Constant(msh, PETSc.ScalarType(6e-5))
    nu = m.nu_limit / (1.0 + ufl.exp(-s))
    qdeg = 11
    F_reduced = steady_reduced_residual(m, nu, P, S, r, H, e, qdeg)

    T = P / m.f1(nu, e, UFL)
    mu = m.f2(nu, e, UFL) * ufl.sqrt(T) / H
    zero = fem.Constant(msh, PETSc.ScalarType(0.0))
    u_ph = fem.Function(fem.functionspace(msh, ("Lagrange", 1)))
    F_full = residual(m, (nu, u_ph, zero, T), None, (zero * r, zero * r, zero * r, r), H, e, qdeg)
    F_full = ufl.replace(F_full, {ufl.grad(u_ph): ufl.as_vector([S / mu])})

    def vec(form: ufl.Form) -> np.ndarray:
        return fem.assemble_vector(fem.form(form)).array.copy()

    a, b = vec(F_reduced), vec(F_full)
    scale = np.abs(b).max()
    assert scale > 0
    assert np.abs(a - b).max() <= 1e-14 * scale

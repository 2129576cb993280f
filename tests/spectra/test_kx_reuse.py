"""What the k_x solver reuses must not change its numbers: the forms compiled once
per (model, degree) and bound to another mesh assemble the same matrices, bit for
bit, as forms derived and compiled on that mesh; polishing only the reported modes
(and those a polish could move into the list) reports the same values, bit for
bit, as polishing every listed one (docs/kx.md, "Speed")."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("dolfinx")

from fem_band.core.compat import dolfinx  # noqa: E402
from fem_band.physics.forms import stability_forms_kx  # noqa: E402
from fem_band.physics.uniform import UniformState  # noqa: E402
from fem_band.spectra.fem import kx as fkx  # noqa: E402


def test_bound_forms_assemble_what_own_forms_do() -> None:
    """A solver on a second mesh (its forms bound from the first one's template)
    against fem.form of the forms derived on its own space."""
    st = UniformState("A", 0.5, 40.0, 0.9)
    fkx.KxSolver("A", cells=5, degree=4)  # makes (or reuses) the template on another mesh
    S = fkx.KxSolver("A", cells=7, degree=4)
    S.set_uniform(st)
    own = stability_forms_kx(S.model, S.U0, S.H, S.e, S.base.quadrature_degree)
    for bound, f in zip(S._forms, own):
        M = dolfinx.fem.assemble_matrix(bound).to_scipy()
        N = dolfinx.fem.assemble_matrix(dolfinx.fem.form(f)).to_scipy()
        assert np.array_equal(M.indptr, N.indptr) and np.array_equal(M.indices, N.indices)
        assert np.array_equal(M.data, N.data)


@pytest.mark.parametrize(("H", "kx", "nev"), [(50.0, 1.0, 1), (50.0, 1e-3, 2), (150.0, 1.0, 1), (20.0, 0.0, 1)])
def test_polishing_only_the_reported_modes_changes_nothing(H: float, kx: float, nev: int) -> None:
    st = UniformState("A", 0.5, H, 0.9)
    S = fkx.KxSolver("A", cells=12)
    S.set_uniform(st)
    some = S.solve(kx, nev).values
    S._to_polish = lambda listed, n: [True] * len(listed)  # type: ignore[method-assign]
    every = S.solve(kx, nev).values
    assert some.size == every.size == nev
    assert some.tobytes() == every.tobytes()

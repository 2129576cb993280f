"""The batched k_x entry ``dispatch.kx_column`` (one FEM solver and one assembly for
a column of k) and the k_x probe's standard-form Ritz values.

Truth: the Chebyshev k_x route (no shared code; at k = 0 its y-only problem), 1e-8
relative as tests/spectra/test_kx.py;
the probe's eigenvalues equal the generalised problem's to 1e-10 relative.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("dolfinx")

from fem_band.core.errors import InputError  # noqa: E402
from fem_band.physics.models import get_model  # noqa: E402
from fem_band.physics.uniform import UniformState  # noqa: E402
from fem_band.spectra import chebyshev_kx  # noqa: E402
from fem_band.spectra.dispatch import kx_column  # noqa: E402
from fem_band.spectra.fem import kx as fkx  # noqa: E402

A50 = UniformState(get_model("A"), 0.5, 50.0, 0.9)


def nearest_rel(values: np.ndarray, ref: np.ndarray) -> float:
    return max(min(abs(v - r) for r in ref) / abs(v) for v in values)


def test_column_agrees_with_chebyshev_and_the_one_shot_route() -> None:
    ks = [0.0, 0.5, 1.0]
    col = kx_column(A50, ks, 4, "fem", cells=16)
    assert all(s is not None and len(s.modes) == 4 for s in col)
    for k, s in zip(ks, col, strict=True):
        assert s is not None
        ref = chebyshev_kx.spectrum(A50, k, 8, N=64).values  # at k = 0: route 2's y-only problem
        assert nearest_rel(s.values, ref) <= 1e-8, k
    # the chebyshev column is the dispatcher's per-k route
    ch = kx_column(A50, [1.0], 2, "chebyshev", N=64)[0]
    assert ch is not None and nearest_rel(ch.values, chebyshev_kx.spectrum(A50, 1.0, 2, N=64).values) == 0.0


def test_column_refuses_before_building() -> None:
    with pytest.raises(InputError, match="kx up to"):
        kx_column(A50, [0.0, 1e6], 1, "fem")
    with pytest.raises(InputError, match="analytic"):
        kx_column(A50, [1.0], 1, "analytic")
    with pytest.raises(InputError, match="N = 48 applies to method chebyshev only"):
        kx_column(A50, [1.0], 1, "fem", N=48)


def test_probe_standard_form_equals_the_generalised_ritz_values() -> None:
    S = fkx.KxSolver("A", cells=12)
    S.set_uniform(A50)
    for k in (0.3, 2.0):
        L, B = S.pencil(k)
        a = S.probe(L, B)  # V^T L(k) V against V^T B V, QZ (scan.ritz_values)
        b = S.probe(L, B, k)  # recombined per-state projections, Cholesky + standard eigenvalues
        assert a.size == b.size and a.size > 10
        assert nearest_rel(b, a) <= 1e-10 and nearest_rel(a, b) <= 1e-10

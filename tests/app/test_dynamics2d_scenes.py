"""The 2D-flow scenes (issue 22): registered, and the k_x peak of the scan. Their tiny-strip
renders (and the dilute scene's numbers against an independent k_x solve, its cache hit) are
in tests/app/test_scenes.py, which shares one render per scene."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("dolfinx")

from fem_band.app.scenes import dynamics2d as d2  # noqa: E402
from fem_band.app.scenes.registry import scene_names  # noqa: E402


def test_the_2d_scenes_are_registered() -> None:
    assert set(d2.CASES) <= set(scene_names())


def test_peak_kx_is_the_vertex_of_the_parabola_in_log_k() -> None:
    """Growth −(ln k − ln k0)² sampled on a log grid: the vertex k0 (to 3 digits) — not the
    best grid point; at an end of the grid, that end."""
    ks = np.logspace(-3, math.log10(2e-2), 9)
    k0 = 4.17e-3
    scan = {"kx": ks, "growth": -((np.log(ks) - math.log(k0)) ** 2)}
    assert d2.peak_kx(scan) == k0 and not np.any(np.isclose(ks, k0, rtol=1e-3))
    assert d2.peak_kx({"kx": ks, "growth": -ks}) == float(f"{ks[0]:.3g}")


def test_a_users_petsc_option_is_part_of_the_scene_key() -> None:
    """The scene sets ts_bdf_order only where the user has not (a user's value wins): a run
    under -fem_band_dyn2d_ts_bdf_order 2 must not be cached under the key of the scene's own
    BDF4 (a later plain run would be served the BDF2 result). Options of other prefixes
    and none at all give the plain key."""
    from fem_band.app.scenes.cache import key_of
    from fem_band.core.compat import PETSc
    from fem_band.dynamics2d.api import PREFIX

    name = "dynamics2d-bands-A"
    opts = PETSc.Options()
    assert not opts.hasName(PREFIX + "ts_bdf_order")
    plain = key_of(d2.cache_inputs(name, "coarse"))
    opts.setValue(PREFIX + "ts_bdf_order", 2)
    try:
        mine = key_of(d2.cache_inputs(name, "coarse"))
        assert d2.user_options() == {PREFIX + "ts_bdf_order": "2"}
    finally:
        opts.delValue(PREFIX + "ts_bdf_order")
    assert mine != plain and key_of(d2.cache_inputs(name, "coarse")) == plain

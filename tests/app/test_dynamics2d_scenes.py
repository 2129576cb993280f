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


def _imported_modules(path, pkg):
    """The fem_band source files ``path`` imports (``import``/``from`` anywhere in it)."""
    import ast

    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        names = []
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("fem_band"):
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names if a.name.startswith("fem_band")]
        for n in names:
            p = pkg.joinpath(*n.split(".")[1:])
            for f in (p / "__init__.py", p.with_suffix(".py")):
                if f.is_file():
                    out.add(f)
    return out


def test_the_dynamics2d_digest_covers_every_module_its_run_imports() -> None:
    """The scenes' cache key holds route_digest("dynamics2d"): every fem_band module the run
    imports, transitively, must be in it, or a change there (e.g. the y nodes of
    banded.meshes, the 1D band polish of banded.api) serves a stale result. The scene layer
    itself (app/) and docstring-only package __init__ files are not computation."""
    import ast
    from pathlib import Path

    from fem_band.app.scenes.engine import source_files

    pkg = Path(d2.__file__).resolve().parents[2]
    covered = set(source_files("dynamics2d"))
    seen, todo, missing = set(), [Path(d2.__file__).resolve()], set()
    while todo:
        f = todo.pop()
        if f in seen:
            continue
        seen.add(f)
        for m in _imported_modules(f, pkg):
            rel = m.relative_to(pkg).as_posix()
            if rel.startswith("app/"):
                continue
            if m.name == "__init__.py" and not any(
                isinstance(n, (ast.Import, ast.ImportFrom)) for n in ast.walk(ast.parse(m.read_text()))
            ):
                continue
            todo.append(m)
            if m not in covered:
                missing.add(rel)
    assert not missing, f"modules the dynamics2d scenes run but route_digest does not cover: {sorted(missing)}"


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

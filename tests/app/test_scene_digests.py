"""Every scene route's source digest covers what that route's code imports.

A scene's cache key holds ``route_digest(route)``: a module the route runs but the digest
does not cover could change without the key changing, and a stale result would be
served. The check is static (every ``import``/``from fem_band…`` anywhere in a file,
function-level ones included) and transitive, from the files the route lists; the
command-line layer (``app/``) is outside computation and not followed (a route's own scene
module, e.g. ``app/scenes/dynamics2d.py``, is in its list, so what the scene runs is covered).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from fem_band.app.scenes import engine
from fem_band.app.scenes.engine import ROUTE_SOURCES, source_files

PKG = Path(engine.__file__).resolve().parents[2]


def imported(path: Path) -> set[Path]:
    """The fem_band source files ``path`` imports."""
    out: set[Path] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        names: list[str] = []
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("fem_band"):
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names if a.name.startswith("fem_band")]
        for n in names:
            p = PKG.joinpath(*n.split(".")[1:])
            out |= {f for f in (p / "__init__.py", p.with_suffix(".py")) if f.is_file()}
    return out


@pytest.mark.parametrize("route", sorted(ROUTE_SOURCES))
def test_a_routes_digest_covers_every_module_its_sources_import(route: str) -> None:
    """Before: every route missed spectra/dispatch.py and spectra/chebyshev_kx.py (the
    engine's resolution check imports dispatch, which imports every route), the
    analytic and chebyshev routes missed the whole FEM route; the k_x scenes had no
    digest at all."""
    covered = set(source_files(route))
    seen: set[Path] = set()
    todo = list(covered)
    missing: set[str] = set()
    while todo:
        f = todo.pop()
        if f in seen:
            continue
        seen.add(f)
        for m in imported(f):
            rel = m.relative_to(PKG).as_posix()
            if rel.startswith("app/"):
                continue
            todo.append(m)
            if m not in covered:
                missing.add(rel)
    assert not missing, f"route {route}: imported but not in its digest: {sorted(missing)}"


def test_the_kx_scenes_key_changes_with_the_kx_code(monkeypatch: pytest.MonkeyPatch) -> None:
    """The k_x scenes' cache key follows spectra/fem/kx.py and banded/kx.py."""
    kx = {str(f.relative_to(PKG)) for f in source_files("kx")}
    assert {"spectra/fem/kx.py", "spectra/chebyshev_kx.py", "banded/kx.py", "app/scenes/kx.py"} <= kx
    before = engine.route_digest("kx")
    target = PKG / "spectra" / "fem" / "kx.py"
    real = Path.read_bytes
    monkeypatch.setattr(engine, "_DIGEST", {})
    monkeypatch.setattr(Path, "read_bytes", lambda p: real(p) + (b"# edited" if p == target else b""))
    assert engine.route_digest("kx") != before


def test_the_kx_scenes_cache_key_holds_the_kx_digest(monkeypatch: pytest.MonkeyPatch) -> None:
    """The key a k_x scene stores under changes when the k_x code changes (it held only the
    version and the inputs)."""
    from fem_band.app.scenes import kx as scene_kx

    saved: list[str] = []

    class Cache:
        def load(self, quantity: str, name: str, key: str) -> None:
            return None

        def save(self, quantity: str, name: str, key: str, data: object) -> None:
            saved.append(key)

    class Comm:
        def bcast(self, value: object, root: int = 0) -> object:
            return value

    class Ctx:
        root = True
        cache = Cache()
        comm = Comm()

    scene_kx._cached(Ctx(), "kx-test", {"k": 1}, lambda: {})
    target = PKG / "banded" / "kx.py"
    real = Path.read_bytes
    monkeypatch.setattr(engine, "_DIGEST", {})
    monkeypatch.setattr(Path, "read_bytes", lambda p: real(p) + (b"# edited" if p == target else b""))
    scene_kx._cached(Ctx(), "kx-test", {"k": 1}, lambda: {})
    assert len(saved) == 2 and saved[0] != saved[1]

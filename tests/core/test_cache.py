"""The one memo-table type (fem_band.core.cache): bounded, least recently used
evicted first, every evicted, replaced or cleared value released."""

from __future__ import annotations

import pytest

from fem_band.core import cache
from fem_band.core.cache import BOUNDS, MESH_BUDGET, Memo, release_all


class Held:
    """A value with a release hook that counts its calls."""

    def __init__(self, name: str):
        self.name, self.released = name, 0

    def release(self) -> None:
        self.released += 1


def test_every_bound_is_stated_once_and_the_mesh_tables_fit_the_budget() -> None:
    assert sum(n * meshes for n, meshes in BOUNDS.values()) <= MESH_BUDGET
    with pytest.raises(KeyError, match="no bound"):
        Memo("a table nobody declared")


def test_bound_evicts_least_recently_used_and_releases_each_once() -> None:
    t: Memo[str, Held] = Memo("landau-solvers")
    n = t.maxsize
    assert n == BOUNDS["landau-solvers"][0]
    vals = [Held(f"v{i}") for i in range(n + 2)]
    for i, v in enumerate(vals[:n]):
        t[f"k{i}"] = v
    assert t["k0"] is vals[0]  # k0 is now the most recently used: k1, k2 go first
    t[f"k{n}"], t[f"k{n + 1}"] = vals[n], vals[n + 1]
    assert len(t) == n
    assert [v.released for v in vals] == [0, 1, 1] + [0] * (n - 1)
    assert "k0" in t and "k1" not in t and "k2" not in t


def test_replace_remake_clear_and_release_all() -> None:
    t: Memo[str, Held] = Memo("landau-solvers")
    a, b = Held("a"), Held("b")
    t["x"] = a
    t["x"] = a  # the same value again: not released
    assert a.released == 0
    t["x"] = b  # replaced: the old one released
    assert a.released == 1 and t["x"] is b
    c = t.get_or_make("x", lambda: Held("c"), valid=lambda v: v.name == "c")  # not valid: remade
    assert c.name == "c" and b.released == 1 and t["x"] is c
    assert t.get_or_make("x", lambda: Held("d")) is c  # present and valid: kept
    other: Memo[str, Held] = Memo("scene-models")
    d = Held("d")
    other["y"] = d
    release_all()
    assert len(t) == 0 and len(other) == 0 and c.released == 1 and d.released == 1
    assert a.released == 1  # released once only, however often it left


def test_unhashable_keys_are_made_and_not_kept() -> None:
    t: Memo[object, Held] = Memo("landau-solvers")
    made = [t.get_or_make([1, 2], lambda: Held("u")) for _ in range(2)]  # a list: unhashable
    assert made[0] is not made[1] and len(t) == 0
    assert [1, 2] not in t


def test_values_without_a_hook_are_dropped_quietly() -> None:
    t: Memo[int, int] = Memo("scene-digests")
    for i in range(t.maxsize + 3):
        t[i] = i
    assert list(t) == list(range(3, t.maxsize + 3))
    cache.release(object())  # no release(): nothing to do


def test_evicted_fem_solver_has_its_petsc_objects_destroyed(monkeypatch: pytest.MonkeyPatch) -> None:
    """The cache of the y-only FEM solvers (bounded to 2 here): an evicted solver's
    SLEPc EPS and PETSc matrices are destroyed at eviction, not at garbage collection."""
    pytest.importorskip("dolfinx")
    from fem_band.physics.uniform import UniformState
    from fem_band.spectra.fem import eigen as E

    E._SOLVERS.clear()
    monkeypatch.setattr(E._SOLVERS, "maxsize", 2)
    held = []
    for cells in (3, 4, 5):
        s = E.solver_for("A", degree=2, cells=cells)
        s.spectrum(UniformState("A", 0.5, 5.0, 0.9), 1, label=False)
        r = s.disc.slepc
        held.append((s, r._eps, r._mats))
        assert r._eps.handle != 0 and all(m.handle != 0 for m in r._mats)
    assert len(E._SOLVERS) == 2
    first, eps, mats = held[0]
    assert first.disc.slepc._eps is None and eps.handle == 0 and all(m.handle == 0 for m in mats)
    for _s, eps, mats in held[1:]:  # the two kept: alive
        assert eps.handle != 0 and all(m.handle != 0 for m in mats)
    E._SOLVERS.clear()
    assert all(eps.handle == 0 for _, eps, _ in held)

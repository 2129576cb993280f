"""The process-global memo tables of the package: one bounded type, one budget.

Solvers are cached so that their forms compile once per process; each cached FEM
solver holds a dolfinx mesh and its spaces, and every dolfinx mesh duplicates MPI
communicators, of which MPICH has only 2048 per process (measured: about 550
meshes kept alive exhaust them, tests/spectra/test_fem_contract.py). So every
table is bounded, the bounds of all of them are stated here in one place
(:data:`BOUNDS`: entries, and meshes one entry may keep alive), and the tables
together keep at most :data:`MESH_BUDGET` meshes: entries times meshes per entry,
summed (a banded problem keeps several discretisations, each with its mesh).
Memory follows the same bound: each mesh's problem is at most the size guard's
160 000 unknowns (spectra/fem/resolution.py), so the tables hold at most
MESH_BUDGET such problems.

:class:`Memo` is a least-recently-used mapping (the ``collections.OrderedDict``
idiom of ``functools.lru_cache``, which has no eviction hook). An evicted or
cleared value's ``release()`` is called if it has one, so its PETSc/SLEPc objects
are destroyed at once, not whenever the garbage collector gets to them.
:func:`release_all` empties every table (e.g. between scenes, or in tests).
"""

from __future__ import annotations

import weakref
from collections import OrderedDict
from collections.abc import Callable, Hashable, Iterator, MutableMapping
from typing import Any, TypeVar

K = TypeVar("K", bound=Hashable)
V = TypeVar("V")

#: MPI communicators one process may hold (MPICH's limit; Open MPI's is larger)
COMMUNICATOR_LIMIT = 2048
#: meshes all mesh-holding tables together may keep alive: under a fifth of the
#: ~550 meshes that exhaust the communicators, leaving the rest to what is running
MESH_BUDGET = 108

#: every table: (entries kept, meshes one entry may keep alive). One place, so the
#: sum is seen at once and checked against MESH_BUDGET when a table is made.
BOUNDS: dict[str, tuple[int, int]] = {
    "uniform-solvers": (16, 1),  # spectra.fem.eigen.solver_for (a fixed-mesh solver: one mesh)
    "kx-solvers": (14, 1),  # spectra.fem.kx.solver_for
    "kx-templates": (2, 1),  # spectra.fem.kx: compiled forms, bound to the first mesh's coefficients
    # banded.api.problem: each keeps up to banded.discretisation.DISC_CACHE + 2 discretisations
    # (the least recently used, the base, the one kept), each with its own mesh
    "banded-problems": (4, 8),
    "banded-kx-solvers": (4, 1),  # banded.kx.solver_about: adaptive runs visit many meshes
    "landau-solvers": (4, 1),  # banded.landau.solver_for
    "hopf-solvers": (4, 1),  # banded.hopf.hopf_solver_for
    "steady-templates": (4, 1),  # banded.steady: compiled forms, bound to the first mesh's coefficients
    "fold-templates": (4, 1),  # banded.fold: likewise
    # app.scenes.engine.scene_grid_solver: the scenes' tail-rule solver, its ladder's last meshes
    "scene-solvers": (1, 8),
    "scene-models": (64, 0),  # app.scenes.engine.model_of: one model instance per (name, params)
    "scene-digests": (16, 0),  # app.scenes.engine.route_digest: one per route
    "scene-references": (32, 0),  # app.scenes.requests: analytic reference arrays per request
    "bench-fem": (14, 1),  # bench.stress: one model's solvers (per cells) at a time
    "flow-forms": (2, 1),  # dynamics.problem: the time stepper's compiled forms per (model, mesh nodes, degree)
}
assert sum(n * meshes for n, meshes in BOUNDS.values()) <= MESH_BUDGET, "memo tables exceed MESH_BUDGET"

_TABLES: list[weakref.ref[Memo[Any, Any]]] = []  # a Mapping is unhashable: no WeakSet


def release(value: Any) -> None:
    """The release hook: ``value.release()`` where the value has one."""
    hook = getattr(value, "release", None)
    if callable(hook):
        hook()


class Memo(MutableMapping[K, V]):
    """A process-global memo table of :data:`BOUNDS` ``[name]`` entries, least recently
    used evicted first, each evicted, replaced or cleared value released
    (:func:`release`)."""

    def __init__(self, name: str):
        if name not in BOUNDS:
            raise KeyError(f"memo table {name!r} has no bound in fem_band.core.cache.BOUNDS")
        self.name = name
        self.maxsize = BOUNDS[name][0]
        self._data: OrderedDict[K, V] = OrderedDict()
        _TABLES[:] = [r for r in _TABLES if r() is not None] + [weakref.ref(self)]

    def __getitem__(self, key: K) -> V:
        value = self._data[key]
        self._data.move_to_end(key)
        return value

    def __setitem__(self, key: K, value: V) -> None:
        old = self._data.pop(key, None)
        self._data[key] = value
        if old is not None and old is not value:
            release(old)
        while len(self._data) > self.maxsize:
            _, gone = self._data.popitem(last=False)
            release(gone)

    def __delitem__(self, key: K) -> None:
        release(self._data.pop(key))

    def __iter__(self) -> Iterator[K]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __contains__(self, key: object) -> bool:
        try:
            return key in self._data
        except TypeError:
            return False

    def clear(self) -> None:
        """Empty the table, releasing every value."""
        while self._data:
            _, gone = self._data.popitem(last=False)
            release(gone)

    def get_or_make(self, key: Any, make: Callable[[], V], valid: Callable[[V], bool] | None = None) -> V:
        """The value of ``key``, made (and kept) when absent or not ``valid``; an
        unhashable key (a user model without value hashing) is made and not kept."""
        try:
            value = self[key]
        except KeyError:
            pass
        except TypeError:
            return make()
        else:
            if valid is None or valid(value):
                return value
        value = make()
        self[key] = value
        return value


def release_all() -> None:
    """Empty every memo table of the process, releasing what they hold."""
    for ref in list(_TABLES):
        table = ref()
        if table is not None:
            table.clear()


__all__ = ["BOUNDS", "COMMUNICATOR_LIMIT", "MESH_BUDGET", "Memo", "release", "release_all"]

"""The meshes a cached banded problem keeps alive fit what fem_band.core.cache states
for its table: the communicator budget counts meshes, not entries."""

from __future__ import annotations

import numpy as np

from fem_band.banded.discretisation import DISC_CACHE
from fem_band.banded.problem import BandedProblem
from fem_band.core.cache import BOUNDS


def test_a_cached_problem_keeps_no_more_meshes_than_its_table_states() -> None:
    pb = BandedProblem("A", e=0.9)
    keep = pb.base
    for i in range(DISC_CACHE + 3):  # an adaptive run: each new mesh refines the last (kept)
        keep = pb.discretisation(np.linspace(-0.5, 0.5, 9 + i), keep=keep)
    held = {id(d.mesh) for d in pb._discs.values()}
    assert len(held) == DISC_CACHE + 2  # the LRU ones, the base and the kept one
    assert len(held) <= BOUNDS["banded-problems"][1]

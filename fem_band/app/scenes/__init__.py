"""Scenes: every figure of the paper (docs/physics.md §7) from one command.

* :mod:`.registry` -- scenes by name (declared as data; reserved names for banded states);
* :mod:`.engine`   -- computes declared quantities only, cached, in parallel under MPI;
* :mod:`.catalog`  -- the figures: requests, plots, key numbers;
* :mod:`.render`   -- PNG/PDF/NPZ/JSON per scene and index.html;
* :mod:`.cli`      -- ``fem-band scene``.

Importing this package imports neither dolfinx nor mpi4py.
"""

from fem_band.app.scenes.registry import RESERVED, Scene, get_scene, register, register_custom, scene_names

__all__ = ["RESERVED", "Scene", "get_scene", "register", "register_custom", "scene_names"]

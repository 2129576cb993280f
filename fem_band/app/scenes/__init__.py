"""Scenes: every figure of the paper (docs/physics.md §7) from one command.

Layers (each imports only those below it; import-linter contract in pyproject.toml):

* :mod:`.render`   -- PNG/PDF/NPZ/JSON per scene and index.html (imports the scene modules);
* :mod:`.catalog`  -- the stability figures: requests, plots, key numbers;
  :mod:`.banded`   -- the banded-state figures (fig11, bands-A..D), same engine;
* :mod:`.engine`   -- computes declared quantities only, cached, dealt over MPI ranks;
* :mod:`.registry` -- scenes by name; :mod:`.cache` -- the verified on-disk cache;
  :mod:`.parallel` -- the communicator; :mod:`.plotting` -- shared drawing helpers.

The command line is ``fem_band.app.cli.scenes`` (``fem-band scene``).

Importing this package imports neither dolfinx nor mpi4py.
"""

from fem_band.app.scenes.registry import Scene, get_scene, register, register_custom, scene_names

__all__ = ["Scene", "get_scene", "register", "register_custom", "scene_names"]

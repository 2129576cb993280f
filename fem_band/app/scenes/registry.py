"""The scene registry: every figure of docs/physics.md §7 by name.

A scene is data: a caption, a function ``requests(ctx) -> {label: Request}``
declaring what to compute (the engine computes, caches and parallelises it),
``plot(fig, data, ctx)`` drawing the computed arrays, and
``key_numbers(data, ctx) -> dict`` for the JSON. A scene that needs work the
engine does not know (e.g. banded steady states) gives ``compute(ctx) ->
{label: {name: array}}`` instead of ``requests`` (run on every rank; return the
data on rank 0, None elsewhere) -- see :func:`register_custom`.

Reserved names (figures whose computation lives elsewhere) are listed by
``--list`` and skipped by ``all`` until something registers them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from fem_band.core.errors import InputError


@dataclass
class Scene:
    name: str
    caption: str
    plot: Callable[..., None]
    key_numbers: Callable[..., dict[str, Any]]
    requests: Callable[..., dict[str, Any]] | None = None
    compute: Callable[..., Any] | None = None
    stability: bool = False  #: records the deviation from the analytical route
    size: tuple[float, float] = (6.4, 4.8)
    tags: tuple[str, ...] = field(default=())


_SCENES: dict[str, Scene] = {}

#: Names reserved for figures that need banded states (fem_band.banded).
RESERVED: dict[str, str] = {
    "fig11": "model A, nu = 0.5: banded steady profiles nu(y), T(y), u(y) at H = 50, 75, 125 (n = 1)",
    "bands-A": "banded steady states of model A",
    "bands-B": "banded steady states of model B",
    "bands-C": "banded steady states of model C",
    "bands-D": "banded steady states of model D",
}


def register(scene: Scene) -> Scene:
    """Add (or replace) a scene; a reserved name becomes a real scene."""
    if (scene.requests is None) == (scene.compute is None):
        raise InputError(f"scene {scene.name}: give exactly one of requests, compute")
    _SCENES[scene.name] = scene
    return scene


def register_custom(
    name: str,
    caption: str,
    compute: Callable[..., Any],
    plot: Callable[..., None],
    key_numbers: Callable[..., dict[str, Any]] | None = None,
    size: tuple[float, float] = (6.4, 4.8),
) -> Scene:
    """Register a scene from a data function and a plot function.

    ``compute(ctx)`` returns ``{label: {name: numpy array}}`` on rank 0 (None on
    other ranks; use ``ctx.comm``, ``ctx.cache`` as needed); ``plot(fig, data,
    ctx)`` draws it; ``key_numbers(data, ctx)`` returns JSON-able numbers.
    """
    return register(Scene(name, caption, plot, key_numbers or (lambda data, ctx: {}), compute=compute, size=size))


def get_scene(name: str) -> Scene:
    _load_catalog()
    if name in _SCENES:
        return _SCENES[name]
    if name in RESERVED:
        raise InputError(
            f"scene = {name!r} is reserved ({RESERVED[name]}) but not available yet: it needs fem_band.banded"
        )
    raise InputError(f"scene = {name!r} is not one of: {', '.join(all_names())}, all")


def scene_names() -> list[str]:
    """Registered scenes in figure order."""
    _load_catalog()
    return sorted(_SCENES, key=_order)


def all_names() -> list[str]:
    """Registered and reserved names, in figure order."""
    _load_catalog()
    return sorted(set(_SCENES) | set(RESERVED), key=_order)


def _order(name: str) -> tuple[int, int, str]:
    import re

    m = re.match(r"fig(\d+)([a-z]?)$", name)
    if m:
        return (0, int(m.group(1)), m.group(2))
    return (1, 0, name)


_LOADED = False


def _load_catalog() -> None:
    global _LOADED
    if not _LOADED:
        _LOADED = True
        from fem_band.app.scenes import catalog  # noqa: F401  (registers the figures)

        try:  # banded scenes, when that package provides them
            import importlib

            importlib.import_module("fem_band.app.scenes.banded")
        except ModuleNotFoundError as exc:
            if exc.name not in ("fem_band.banded", "fem_band.app.scenes.banded"):
                raise
        from fem_band.app.scenes import kx  # noqa: F401  (streamwise-varying perturbations, docs/kx.md)


__all__ = ["RESERVED", "Scene", "all_names", "get_scene", "register", "register_custom", "scene_names"]

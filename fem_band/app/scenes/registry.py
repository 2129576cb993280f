"""The scene registry: every figure of docs/physics.md §7 by name.

A scene is data: a caption, a function ``requests(ctx) -> {label: Request}``
declaring what to compute (the engine computes, caches and parallelises it),
``plot(fig, data, ctx)`` drawing the computed arrays, and
``key_numbers(data, ctx) -> dict`` for the JSON. A scene that needs work the
engine does not know gives ``compute(ctx) -> {label: {name: array}}`` instead of
``requests`` (run on every rank; return the data on rank 0, None elsewhere) --
see :func:`register_custom`.

This module is the bottom of the scenes: it imports none of them. The modules
that define scenes (:mod:`.catalog`, :mod:`.banded`) register into it when
imported; :mod:`.render` imports both, so whoever renders sees every scene.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fem_band.core.errors import InputError


def exact(v: Any) -> str:
    """A number as its shortest round-trip repr (``float(exact(x)) == x``), anything else
    as str: scene and file names (``phase-…``, ``landau-map-…``) are as exact as the cache
    keys (which write floats by repr), so two inputs that differ get two names
    (``0.9000000001`` is not ``0.9``)."""
    if isinstance(v, (float, int, np.floating, np.integer)) and not isinstance(v, bool):
        return repr(float(v))
    return str(v)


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


def register(scene: Scene) -> Scene:
    """Add (or replace) a scene."""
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
    if name in _SCENES:
        return _SCENES[name]
    raise InputError(f"scene = {name!r} is not one of: {', '.join(scene_names())}, all")


def scene_names() -> list[str]:
    """Registered scenes in figure order."""
    return sorted(_SCENES, key=_order)


def _order(name: str) -> tuple[int, int, str]:
    import re

    m = re.match(r"fig(\d+)([a-z]?)$", name)
    if m:
        return (0, int(m.group(1)), m.group(2))
    return (1, 0, name)


__all__ = ["Scene", "exact", "get_scene", "register", "register_custom", "scene_names"]

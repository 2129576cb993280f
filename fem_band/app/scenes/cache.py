"""On-disk cache of scene quantities: one .npz per (quantity, model, inputs-hash).

The key of an entry is the SHA-256 of a canonical JSON of *every* input of the
quantity (request kind, model and its parameters, e, grids, method and
resolution where the quantity depends on them, package and engine versions),
so re-rendering after a style change recomputes nothing and changing one input
recomputes only the quantities that depend on it. Location: ``$FEM_BAND_CACHE``
or ``~/.cache/fem_band``. Hits and misses are counted in :data:`STATS` (and
written to every scene's JSON), so a test can assert that a render was served
from the cache.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

#: Bump when the engine changes what a quantity means (invalidates old entries).
ENGINE_VERSION = 4

STATS: dict[str, int] = {"hits": 0, "misses": 0}


def default_dir() -> Path:
    """``$FEM_BAND_CACHE`` or ``~/.cache/fem_band``."""
    env = os.environ.get("FEM_BAND_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "fem_band"


def canonical(obj: Any) -> Any:
    """JSON-able canonical form: arrays become (dtype, shape, sha256 of bytes)
    plus their values when small; floats are written by repr (exact)."""
    if isinstance(obj, np.ndarray):
        a = np.ascontiguousarray(obj)
        return {"array": str(a.dtype), "shape": list(a.shape), "sha256": hashlib.sha256(a.tobytes()).hexdigest()}
    if isinstance(obj, dict):
        return {str(k): canonical(v) for k, v in sorted(obj.items())}
    if isinstance(obj, (list, tuple)):
        return [canonical(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return repr(float(obj))
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if obj is None or isinstance(obj, (str, int, bool)):
        return obj
    return repr(obj)


def key_of(inputs: dict[str, Any]) -> str:
    """SHA-256 hex digest of the canonical JSON of ``inputs``."""
    text = json.dumps(canonical(inputs), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


class Cache:
    """A directory of ``<quantity>-<model>-<hash>.npz`` files (``enabled=False``: never hits)."""

    def __init__(self, root: Path | str | None = None, enabled: bool = True):
        self.root = Path(root) if root is not None else default_dir()
        self.enabled = enabled

    def path(self, quantity: str, model: str, key: str) -> Path:
        safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in f"{quantity}-{model}")
        return self.root / f"{safe}-{key[:24]}.npz"

    def load(self, quantity: str, model: str, key: str) -> dict[str, np.ndarray] | None:
        """The stored arrays, or None (a miss; an unreadable file is a miss)."""
        if not self.enabled:
            return None
        p = self.path(quantity, model, key)
        if not p.exists():
            return None
        try:
            with np.load(p, allow_pickle=False) as z:
                if str(z["__key__"]) != key:
                    return None
                return {k: z[k] for k in z.files if k != "__key__"}
        except (OSError, ValueError, KeyError):
            return None

    def save(self, quantity: str, model: str, key: str, data: dict[str, np.ndarray]) -> None:
        """Atomic write (temporary file + rename), so readers never see half a file."""
        if not self.enabled:
            return
        self.root.mkdir(parents=True, exist_ok=True)
        p = self.path(quantity, model, key)
        fd, tmp = tempfile.mkstemp(dir=self.root, suffix=".tmp.npz")
        os.close(fd)
        try:
            np.savez(tmp, __key__=np.array(key), **{k: np.asarray(v) for k, v in data.items()})
            os.replace(tmp, p)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)


__all__ = ["Cache", "ENGINE_VERSION", "STATS", "canonical", "default_dir", "key_of"]

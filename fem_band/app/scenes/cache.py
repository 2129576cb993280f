"""On-disk cache of scene quantities: one .npz per (quantity, model, inputs-hash).

The key of an entry is the SHA-256 of a canonical JSON of *every* input of the
quantity (request kind, model and its parameters, e, grids, method and
resolution where the quantity depends on them, the source digest of the code it
runs), so re-rendering after a style change recomputes nothing and changing one
input -- or one line of the code behind it -- recomputes only the quantities
that depend on it. Location: ``$FEM_BAND_CACHE`` or ``~/.cache/fem_band``.

The cache is optional and never trusted blindly:

* every entry stores the SHA-256 of its content (:func:`content_digest`) beside
  its key; a read that fails (truncated file, flipped bit, not a zip) or whose
  digest disagrees is a miss, said once on stderr, and the entry is recomputed
  and rewritten;
* writes go to a temporary file in the same directory and are moved into place
  by ``os.replace`` (atomic on POSIX), so a reader -- or a second process
  rendering the same scene -- sees the old entry, the new one, or none, never
  half a file;
* a directory that cannot be created or written (a file in its place, no
  permission, read-only) is said once on stderr and the render goes on without
  storing.

Hits, misses and damaged entries are counted in :data:`STATS` (and written to
every scene's JSON), so a test can assert that a render was served from the cache.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

#: Bump when the engine changes what a quantity means (invalidates old entries).
ENGINE_VERSION = 5

STATS: dict[str, int] = {"hits": 0, "misses": 0, "damaged": 0}

#: Reserved member names of an entry (the content's names must not start with "__").
_KEY, _DIGEST = "__key__", "__digest__"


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


def content_digest(key: str, data: dict[str, np.ndarray]) -> str:
    """SHA-256 of the key and of every array (name, dtype, shape, bytes), in name order."""
    h = hashlib.sha256(key.encode())
    for name in sorted(data):
        a = np.ascontiguousarray(data[name])
        h.update(f"\0{name}\0{a.dtype.str}\0{a.shape}\0".encode())
        h.update(a.tobytes())
    return h.hexdigest()


class Cache:
    """A directory of ``<quantity>-<model>-<hash>.npz`` files (``enabled=False``: never hits).

    ``warn`` receives the one-line notices (damaged entry, directory not
    writable); by default they go to stderr, each kind once per Cache.
    """

    def __init__(self, root: Path | str | None = None, enabled: bool = True, warn: Any = None):
        self.root = Path(root) if root is not None else default_dir()
        self.enabled = enabled
        self.writable = True  #: False after a failed write: later saves are skipped
        self._warn = warn if warn is not None else _stderr
        self._said: set[str] = set()

    def path(self, quantity: str, model: str, key: str) -> Path:
        safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in f"{quantity}-{model}")
        return self.root / f"{safe}-{key[:24]}.npz"

    def _notice(self, kind: str, text: str) -> None:
        if kind not in self._said:
            self._said.add(kind)
            self._warn(text)

    def load(self, quantity: str, model: str, key: str) -> dict[str, np.ndarray] | None:
        """The stored arrays, or None: a miss. A damaged entry (unreadable, or its
        content digest disagrees) is a miss too, said once on stderr and removed."""
        if not self.enabled:
            return None
        p = self.path(quantity, model, key)
        try:
            if not p.is_file():
                return None
        except OSError:
            return None
        try:
            with np.load(p, allow_pickle=False) as z:
                if _KEY not in z.files or _DIGEST not in z.files:
                    raise ValueError("no key or digest")
                if str(z[_KEY]) != key:
                    return None  # a 24-hex-digit prefix collision: another entry, not damage
                data = {k: z[k] for k in z.files if k not in (_KEY, _DIGEST)}  # in stored order
                stored = str(z[_DIGEST])
        except Exception:  # noqa: BLE001 -- BadZipFile, EOFError, zlib.error, OSError, ValueError...
            self._damaged(p)
            return None
        if content_digest(key, data) != stored:
            self._damaged(p)
            return None
        return data

    def _damaged(self, p: Path) -> None:
        STATS["damaged"] += 1
        self._notice(
            "damaged", f"fem-band: warning: cache entry {p} is damaged (unreadable or digest mismatch); recomputing it"
        )
        try:
            p.unlink()
        except OSError:
            pass

    def save(self, quantity: str, model: str, key: str, data: dict[str, np.ndarray]) -> bool:
        """Store ``data`` atomically (temporary file + ``os.replace``) with its content
        digest; True if stored. A failure (directory not creatable or not writable,
        disk full) warns once and leaves the render going."""
        if not self.enabled or not self.writable:
            return False
        arrays = {k: np.asarray(v) for k, v in data.items()}
        bad = [k for k in arrays if k.startswith("__")]
        if bad:
            raise ValueError(f"cache content names must not start with '__': {bad}")
        p = self.path(quantity, model, key)
        tmp: str | None = None
        try:
            self.root.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=self.root, prefix=f".{p.stem}.", suffix=".tmp")
            members: dict[str, Any] = {_KEY: np.array(key), _DIGEST: np.array(content_digest(key, arrays)), **arrays}
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, **members)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, p)
            tmp = None
            return True
        except OSError as exc:
            self.writable = False
            self._notice(
                "unwritable",
                f"fem-band: warning: cache directory {self.root} is not writable "
                f"({exc.strerror or type(exc).__name__}); going on without caching",
            )
            return False
        finally:
            if tmp is not None:
                try:
                    os.unlink(tmp)
                except OSError:
                    pass


def _stderr(text: str) -> None:
    sys.stderr.write(text + "\n")


__all__ = ["Cache", "ENGINE_VERSION", "STATS", "canonical", "content_digest", "default_dir", "key_of"]

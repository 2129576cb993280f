"""Meshes of the gap y ∈ [−1/2, 1/2], selected by name.

A name is either a file ``meshes/<name>.json`` of the repository (made by
``meshes/make_meshes.py``: node coordinates, or a grading rule) or a rule
spelled in the name itself:

* ``uniform<N>``        N equal cells;
* ``wall<N>[-<a>]``     N cells graded towards both walls by the map
  y = (1 − a) ξ + a sin(πξ)/2 of the uniform ξ-nodes (a ∈ [0, 1), default 0.9;
  the wall cell is (1 − a) times the uniform one). Banded states of mode 1
  put the crystalline, steep zone at one wall, its symmetric partner at the
  other: the grading is symmetric so both are resolved alike.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np

from fem_band.core.errors import InputError
from fem_band.spectra.fem.resolution import BANDED_DEGREE, BANDED_MESH, check_size

#: Mesh used when none is named (fem_band.spectra.fem.resolution decides it; the
#: convergence study: docs/measurements.md §7).
DEFAULT_MESH = BANDED_MESH
MESH_DIR = Path(__file__).resolve().parents[2] / "meshes"


def wall_nodes(cells: int, a: float = 0.9) -> np.ndarray:
    """Node coordinates of the symmetric wall-graded mesh (ascending, exact ±1/2 ends)."""
    if not 0.0 <= a < 1.0:
        raise InputError(f"grading a = {a} is outside the allowed range [0, 1)")
    xi = np.linspace(-0.5, 0.5, int(cells) + 1)
    y = (1.0 - a) * xi + a * 0.5 * np.sin(np.pi * xi)
    y[0], y[-1] = -0.5, 0.5
    return y


#: A mesh name: letters, digits, "_", "-", "." (no path: ``--mesh ../x`` never reads outside MESH_DIR).
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")


def mesh_nodes(name: str) -> np.ndarray:
    """The ascending node coordinates of the mesh called ``name``: a rule
    (uniform<N>, wall<N>[-<a>], N >= 1 cells) or a file MESH_DIR/<name>.json
    holding {"nodes": [...]} or {"cells": N, "a": a}. Anything else, including a
    malformed file, is an InputError naming the mesh."""
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise InputError(
            f"mesh = {name!r} is not a mesh name (letters, digits, _ - .): a file of {MESH_DIR} "
            "or uniform<N>, wall<N>[-<a>]"
        )
    m = re.fullmatch(r"uniform(\d+)", name)
    if m:
        cells = _cells(name, m.group(1))
        check_size(cells, BANDED_DEGREE, f"mesh = {name!r} ({cells} cells at degree {BANDED_DEGREE})")
        return np.linspace(-0.5, 0.5, cells + 1)
    m = re.fullmatch(r"wall(\d+)(?:-([0-9.]+))?", name)
    if m:
        try:
            a = float(m.group(2)) if m.group(2) else 0.9
        except ValueError:
            raise InputError(f"mesh = {name!r}: grading a = {m.group(2)!r} is not a number in [0, 1)") from None
        cells = _cells(name, m.group(1))
        check_size(cells, BANDED_DEGREE, f"mesh = {name!r} ({cells} cells at degree {BANDED_DEGREE})")
        return wall_nodes(cells, a)
    path = MESH_DIR / f"{name}.json"
    if path.is_file():
        try:
            spec = json.loads(path.read_text())
            if "nodes" in spec:
                y = np.asarray(spec["nodes"], dtype=float)
            else:
                y = wall_nodes(_cells(name, spec["cells"]), float(spec.get("a", 0.9)))
        except InputError:
            raise
        except (OSError, ValueError, TypeError, KeyError, AttributeError) as exc:
            raise InputError(
                f"mesh = {name!r}: {path.name} is not a mesh file ({{'nodes': [...]}} or {{'cells': N, 'a': a}}): "
                f"{type(exc).__name__}"
            ) from None
        if y.ndim != 1 or y.size < 2 or not np.all(np.diff(y) > 0) or y[0] != -0.5 or y[-1] != 0.5:
            raise InputError(f"mesh {name}: nodes must ascend strictly from -0.5 to 0.5")
        check_size(y.size - 1, BANDED_DEGREE, f"mesh = {name!r} ({y.size - 1} cells at degree {BANDED_DEGREE})")
        return y
    raise InputError(f"mesh = {name!r} is not a file in {MESH_DIR} nor of the form uniform<N>, wall<N>[-<a>]")


def _cells(name: str, value: Any) -> int:
    """The cell count of a mesh rule or file: an integer >= 1."""
    try:
        cells = int(value)
    except (TypeError, ValueError):
        cells = 0
    if isinstance(value, bool) or cells < 1 or (isinstance(value, float) and value != cells):
        raise InputError(f"mesh = {name!r}: cells = {value!r} is outside the allowed range (an integer >= 1)")
    return cells


def load_mesh(name: str, comm: Any = None) -> Any:
    """A dolfinx interval mesh with the nodes of ``name``."""
    return mesh_from_nodes(mesh_nodes(name), comm)


def mesh_from_nodes(y: np.ndarray, comm: Any = None) -> Any:
    """A dolfinx interval mesh with the ascending node coordinates y (y[0] = −1/2, y[-1] = 1/2)."""
    from fem_band.spectra.fem.spaces import interval_mesh

    y = np.asarray(y, dtype=float)
    if y.ndim != 1 or y.size < 2 or not np.all(np.diff(y) > 0) or y[0] != -0.5 or y[-1] != 0.5:
        raise InputError("mesh nodes must ascend strictly from -0.5 to 0.5")
    cells = y.size - 1
    xi = np.linspace(-0.5, 0.5, cells + 1)
    return interval_mesh(cells, comm, grading=lambda x: np.interp(x, xi, y))


__all__ = ["DEFAULT_MESH", "MESH_DIR", "load_mesh", "mesh_from_nodes", "mesh_nodes", "wall_nodes"]

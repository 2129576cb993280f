#!/usr/bin/env python3
"""Write the graded meshes of the banded-state solver (fem_band.banded) as JSON node lists.

    python meshes/make_meshes.py            # (re)writes the meshes/*.json below

Each file is {"name", "cells", "rule", "a", "nodes"}: ascending node coordinates
of y ∈ [−1/2, 1/2] from the symmetric wall grading y = (1 − a) ξ + a sin(πξ)/2 of
uniform ξ (the wall cell is (1 − a) times a uniform cell). Mode-1 banded states
carry their crystalline zone at one wall and the symmetric partner at the other,
so both walls are refined alike. fem_band.banded.meshes.load_mesh(name) reads
these files. A name of the form uniform<N> or wall<N>[-<a>] is built from its
rule and never read from a file, so only meshes that the rule names cannot
spell are written here (wall48-strong is wall48-0.98 under a file name).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
MESHES = {"wall48-strong": (48, 0.98)}


def wall_nodes(cells: int, a: float) -> np.ndarray:
    xi = np.linspace(-0.5, 0.5, cells + 1)
    y = (1.0 - a) * xi + a * 0.5 * np.sin(np.pi * xi)
    y[0], y[-1] = -0.5, 0.5
    return y


def main() -> None:
    for name, (cells, a) in MESHES.items():
        y = wall_nodes(cells, a)
        spec = {"name": name, "cells": cells, "rule": "wall", "a": a,
                "nodes": [float(v) for v in y]}
        (HERE / f"{name}.json").write_text(json.dumps(spec, indent=1) + "\n")
        print(f"{name}: {cells} cells, wall cell {y[1] - y[0]:.3e}, centre cell "
              f"{y[cells // 2 + 1] - y[cells // 2]:.3e}")


if __name__ == "__main__":
    main()

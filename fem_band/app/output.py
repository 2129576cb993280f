"""Profile files of banded states: CSV (y, ν, T, u, u_y) and XDMF (ParaView).

The XDMF file holds a P1 mesh whose nodes are the sampling points of the
profile (2p per cell), with the fields ν, T, u as P1 functions, so it opens in
ParaView without any higher-order support.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

COLUMNS = ("y", "nu", "T", "u", "u_y")


def write_csv(path: str | Path, prof: dict[str, np.ndarray], header: str = "") -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = np.column_stack([prof[c] for c in COLUMNS])
    hdr = (header + "\n" if header else "") + ",".join(COLUMNS)
    np.savetxt(path, data, delimiter=",", header=hdr, comments="# ", fmt="%.16e")
    return path


def write_xdmf(path: str | Path, prof: dict[str, np.ndarray]) -> Path:
    """P1 fields ν, T, u on the profile's points, one XDMF (+ .h5) file."""
    from fem_band.core.compat import MPI, dolfinx
    from fem_band.spectra.fem.spaces import interval_mesh

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    y = np.asarray(prof["y"], dtype=float)
    cells = y.size - 1
    xi = np.linspace(-0.5, 0.5, cells + 1)
    msh = interval_mesh(cells, MPI.COMM_SELF, grading=lambda x: np.interp(x, xi, y))
    V = dolfinx.fem.functionspace(msh, ("Lagrange", 1))
    xc = V.tabulate_dof_coordinates()[:, 0]
    funcs = []
    for name in ("nu", "T", "u"):
        f = dolfinx.fem.Function(V, name=name)
        f.x.array[:] = np.interp(xc, y, prof[name])
        funcs.append(f)
    with dolfinx.io.XDMFFile(MPI.COMM_SELF, str(path), "w") as xf:
        xf.write_mesh(msh)
        for f in funcs:
            xf.write_function(f)
    return path


def write_profile(prefix: str | Path, prof: dict[str, np.ndarray], header: str = "") -> dict[str, str]:
    """Both files, ``prefix``.csv and ``prefix``.xdmf; returns their paths."""
    p = str(prefix)
    out: dict[str, Any] = {"csv": str(write_csv(p + ".csv", prof, header))}
    out["xdmf"] = str(write_xdmf(p + ".xdmf", prof))
    return out


__all__ = ["write_csv", "write_profile", "write_xdmf"]

"""Output files: where they may go, and the profile files of banded states.

:func:`writable_dir` and :func:`writable_prefix` check, *before* any
computation, that an output place can be written (the directory can be
created, a file can be made in it, nothing of the wrong kind is in the way);
otherwise :class:`~fem_band.core.errors.InputError` names the parameter (exit 2),
instead of a traceback after minutes of work.

Profiles: CSV (y, ν, T, u, u_y) and XDMF (ParaView). The XDMF file holds a P1
mesh whose nodes are the sampling points of the profile (2p per cell), with
the fields ν, T, u as P1 functions, so it opens in ParaView without any
higher-order support.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from fem_band.core.errors import InputError

COLUMNS = ("y", "nu", "T", "u", "u_y")


def _reason(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def _dir_problem(p: Path) -> str | None:
    """Why directory ``p`` cannot take new files (created if missing), or None."""
    try:
        p.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        return f"{p} is not a directory (a file is in its place)"
    except OSError as exc:
        return f"cannot create the directory {p} ({_reason(exc)})"
    try:
        fd, tmp = tempfile.mkstemp(dir=p, prefix=".fem_band-probe-")
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        return f"cannot write into the directory {p} ({_reason(exc)})"
    return None


def writable_dir(path: str | Path, param: str) -> Path:
    """``path`` as a directory that exists and takes new files (created if missing),
    else InputError naming ``param``. Probed by creating and removing a temporary
    file, so it holds for root, read-only mounts and ACLs alike."""
    p = Path(path)
    why = _dir_problem(p)
    if why:
        raise InputError(f"{param} = {str(path)!r}: {why}")
    return p


@contextmanager
def output_dir(path: str | Path, param: str) -> Iterator[Path]:
    """:func:`writable_dir` for the length of a computation: the directories it had to
    create are removed again (while still empty) if the computation fails, so a
    failed run leaves no empty output directory behind."""
    p = Path(path)
    made = [q for q in (p, *p.parents) if not q.exists()]  # deepest first
    d = writable_dir(p, param)
    try:
        yield d
    except BaseException:
        for q in made:
            try:
                q.rmdir()
            except OSError:  # not empty (or not ours any more): keep it and its parents
                break
        raise


def writable_prefix(prefix: str | Path, param: str, suffixes: tuple[str, ...]) -> Path:
    """A file prefix whose files ``prefix + suffix`` can be written (their directory
    takes new files; none of them is a directory), else InputError naming ``param``."""
    p = Path(prefix)
    if not p.name or str(prefix).endswith(("/", os.sep)):
        raise InputError(f"{param} = {str(prefix)!r} names a directory, not a file prefix")
    why = _dir_problem(p.parent)
    for suf in suffixes:
        f = Path(str(p) + suf)
        if why:
            break
        if f.is_dir():
            why = f"{f} is a directory"
        elif f.exists() and not os.access(f, os.W_OK):
            why = f"{f} exists and is not writable"
    if why:
        raise InputError(f"{param} = {str(prefix)!r}: {why}")
    return p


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


def write_profile(
    prefix: str | Path, prof: dict[str, np.ndarray], header: str = "", param: str = "--out"
) -> dict[str, str]:
    """Both files, ``prefix``.csv and ``prefix``.xdmf; returns their paths. A write that
    fails all the same (the place changed since :func:`writable_prefix`, disk full)
    is an InputError naming ``param``."""
    p = str(prefix)
    try:
        out: dict[str, Any] = {"csv": str(write_csv(p + ".csv", prof, header))}
        out["xdmf"] = str(write_xdmf(p + ".xdmf", prof))
    except OSError as exc:
        raise InputError(f"{param} = {p!r}: cannot write the profile ({_reason(exc)})") from None
    return out


__all__ = ["writable_dir", "writable_prefix", "write_csv", "write_profile", "write_xdmf"]

"""One entry point to the three routes for the spectrum of uniform shear, at
k_x = 0 and k_x ≠ 0.

``spectrum(state, nev, method=..., kx=0)`` dispatches to route 1 (analytic,
y-only), route 2 (Chebyshev collocation; :mod:`.chebyshev_kx` at k_x ≠ 0) or
route 3 (FEM + SLEPc, the default; :mod:`.fem.kx` at k_x ≠ 0). The command line
(``eig``, ``eig --kx``), the scenes and the API all come through here: one
method switch, one wording of the checks. The routes are independent
implementations; the tests make them agree.

``kx_column(state, kxs, nev, method=...)`` is the batched entry of a k scan of
one uniform state (the k_x scenes' columns, the bench's maps): route 3 solves
every k on one mesh and one assembly (L(k) = A0 + i k A1 − k² A2 recombined,
the leader of each k the shift hint of the next), where ``spectrum(..., kx=)``
per k would build the two meshes of its resolution check at every point.
"""

from __future__ import annotations

from typing import Any

from fem_band.core.errors import InputError
from fem_band.physics.uniform import UniformState
from fem_band.spectra.result import Spectrum

METHODS = ("fem", "chebyshev", "analytic")
#: the resolution parameters each method takes
RESOLUTION = {"fem": ("degree", "cells"), "chebyshev": ("N",), "analytic": ()}


def check_resolution(method: str, **resolution: Any) -> dict[str, Any]:
    """The method checked and the resolution parameters that are not None, each
    one the method takes (else InputError, one wording for the CLI, scenes, API)."""
    if method not in METHODS:
        raise InputError(f"method = {method!r} is not one of: {', '.join(METHODS)}")
    res = {k: v for k, v in resolution.items() if v is not None}
    for name, value in res.items():
        if name not in RESOLUTION[method]:
            own = next((m for m, names in RESOLUTION.items() if name in names), None)
            where = f"method {own} only" if own else "no method"
            raise InputError(f"{name} = {value} applies to {where}, not {method}")
    return res


def spectrum(
    state: UniformState,
    nev: int = 6,
    method: str = "fem",
    *,
    kx: float | None = None,
    vectors: bool = False,
    **resolution: Any,
) -> Spectrum:
    """The ``nev`` leading eigenvalues of ``state`` by ``method`` at the streamwise
    wavenumber ``kx`` (units of 1/gap; None: the y-only problem, as k_x = 0 but
    by the y-only routes).

    ``resolution``: ``degree``/``cells`` for fem, ``N`` for chebyshev (None
    values mean the route's default). ``vectors`` asks for eigenfunctions
    (not available from the analytic route, whose eigenfunctions are
    cos/sin(nπ(y+1/2)) by construction).
    """
    res = check_resolution(method, **resolution)
    if kx is not None:
        return _spectrum_kx(state, nev, method, float(kx), vectors, res)
    if method == "analytic":
        from fem_band.spectra import analytic

        return analytic.spectrum(state, nev)
    if method == "chebyshev":
        from fem_band.spectra import chebyshev

        # with the N + 8 cross-check: route 2 alone cannot tell its rounding
        return chebyshev.spectrum(state, nev, vectors=vectors, crosscheck=8, **res)
    if method == "fem":
        from fem_band.spectra import fem

        return fem.spectrum(state, nev, vectors=vectors, **res)
    raise InputError(f"method = {method!r} is not one of: {', '.join(METHODS)}")  # pragma: no cover


def _spectrum_kx(state: UniformState, nev: int, method: str, kx: float, vectors: bool, res: dict[str, Any]) -> Spectrum:
    """k_x given: route 2 or 3 at k_x (the analytic route is y-only)."""
    if method == "analytic":
        raise InputError(f"kx = {kx:g} applies to methods fem and chebyshev only, not analytic (a y-only route)")
    if method == "chebyshev":
        from fem_band.spectra import chebyshev_kx

        return chebyshev_kx.spectrum(state, kx, nev, vectors=vectors, **res)
    from fem_band.spectra.fem import kx as fkx

    return fkx.spectrum(state, kx, nev, vectors=vectors, **res)


def kx_column(
    state: UniformState, kxs: Any, nev: int = 2, method: str = "fem", **resolution: Any
) -> list[Spectrum | None]:
    """The spectra of ``state`` at every wavenumber of ``kxs`` (units of 1/gap), in
    their order; None where the route did not converge (ConvergenceError).

    ``method`` "fem": one k_x solver on one mesh for all k, ``degree`` (default
    :data:`~.fem.resolution.DEFAULT_DEGREE`) and ``cells`` (default the k_x policy's
    cells for the largest |k|, :func:`~.fem.resolution.kx_cells`), refused by the
    size guard before anything is built; the four matrices are assembled once
    for the column, and each k's leader is the shift hint of the next (continuation
    in k; dropped at k = 0 and after a failure). No two-resolution check per k:
    the column's mesh is the caller's choice of resolution (the scenes', the
    bench's). ``method`` "chebyshev": :func:`spectrum` per k (``N``, or the route's
    search). The analytic route is y-only (InputError)."""
    import numpy as np

    from fem_band.core.errors import ConvergenceError

    res = check_resolution(method, **resolution)
    ks = [float(k) for k in np.atleast_1d(np.asarray(kxs, dtype=float))]
    if method == "analytic":
        raise InputError("kx applies to methods fem and chebyshev only, not analytic (a y-only route)")
    out: list[Spectrum | None] = []
    if method == "chebyshev":
        for k in ks:
            try:
                out.append(spectrum(state, nev, "chebyshev", kx=k, **res))
            except ConvergenceError:
                out.append(None)
        return out
    from fem_band.spectra.fem import kx as fkx
    from fem_band.spectra.fem.resolution import DEFAULT_DEGREE, check_size, kx_cells

    kmax = max((abs(k) for k in ks), default=0.0)
    degree = res.get("degree") or DEFAULT_DEGREE
    cells = res.get("cells") or kx_cells(state.H, state.e, kmax, degree)
    check_size(
        cells, degree, f"H = {state.H:g}, kx up to {kmax:g} needs {cells} cells at degree {degree}"
    )  # before anything is built
    S = fkx.solver_for(state.model, degree=degree, cells=cells)
    S.set_uniform(state)
    hint = None
    for k in ks:
        try:
            sp = S.solve(k, nev, hint=hint)
        except ConvergenceError:
            out.append(None)
            hint = None
            continue
        out.append(sp)
        hint = sp.modes[0].value if k != 0.0 and sp.modes else None  # continuation in k
    return out


__all__ = ["METHODS", "RESOLUTION", "check_resolution", "kx_column", "spectrum"]

"""One entry point to the three routes for the spectrum of uniform shear.

``spectrum(state, nev, method=...)`` dispatches to route 1 (analytic), route 2
(Chebyshev collocation) or route 3 (FEM + SLEPc, the default). The routes are
independent implementations; the tests make them agree.
"""

from __future__ import annotations

from typing import Any

from fem_band.core.errors import InputError
from fem_band.physics.uniform import UniformState
from fem_band.spectra.result import Spectrum

METHODS = ("fem", "chebyshev", "analytic")


def spectrum(
    state: UniformState, nev: int = 6, method: str = "fem", *, vectors: bool = False, **resolution: Any
) -> Spectrum:
    """The ``nev`` leading eigenvalues of ``state`` by ``method``.

    ``resolution``: ``degree``/``cells`` for fem, ``N`` for chebyshev (None
    values mean the route's default). ``vectors`` asks for eigenfunctions
    (not available from the analytic route, whose eigenfunctions are
    cos/sin(nπ(y+1/2)) by construction).
    """
    res = {k: v for k, v in resolution.items() if v is not None}
    if method == "analytic":
        from fem_band.spectra import analytic

        if res:
            raise InputError(f"resolution {sorted(res)} does not apply to method analytic")
        return analytic.spectrum(state, nev)
    if method == "chebyshev":
        from fem_band.spectra import chebyshev

        unknown = set(res) - {"N"}
        if unknown:
            raise InputError(f"resolution {sorted(unknown)} does not apply to method chebyshev (use N)")
        # with the N + 8 cross-check: route 2 alone cannot tell its rounding
        return chebyshev.spectrum(state, nev, vectors=vectors, crosscheck=8, **res)
    if method == "fem":
        from fem_band.spectra import fem

        unknown = set(res) - {"degree", "cells"}
        if unknown:
            raise InputError(f"resolution {sorted(unknown)} does not apply to method fem (use degree, cells)")
        return fem.spectrum(state, nev, vectors=vectors, **res)
    raise InputError(f"method = {method!r} is not one of: {', '.join(METHODS)}")


__all__ = ["METHODS", "spectrum"]

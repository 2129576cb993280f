"""Nonlinear shear-banded steady states (SPEC §6): steady solver, branch switching,
pseudo-arclength continuation, stability of banded states, graded meshes, CLI, scene data.

Importing this package imports dolfinx (through :mod:`fem_band.compat`)."""

from typing import Any, Callable, Iterable

#: mesh and degree options timed by ``fem-band bench`` (β_d error vs time)
BENCH_OPTIONS: tuple[tuple[str, int], ...] = (("wall8", 6), ("wall12", 6), ("wall16", 6), ("wall24", 6),
                                              ("wall24", 4), ("wall24", 8), ("uniform24", 6))


def bench_cases(H: float = 125.0, options: Iterable[tuple[str, int]] = BENCH_OPTIONS,
                reference: tuple[str, int] = ("wall48", 8)) -> list[tuple[str, Callable[[], float], float]]:
    """The bench hook: ``(label, run, beta_ref)`` per mesh/degree option, where
    ``run()`` computes β_d of model A, ν̄ = 0.5, e = 0.9 at gap ``H`` (the whole
    continuation from H_1, no stability) and ``beta_ref`` is β_d on the
    ``reference`` (finest) mesh and degree."""
    from .api import banded_state

    def run_for(mesh: str, degree: int) -> Callable[[], float]:
        return lambda: float(banded_state("A", 0.5, H, 0.9, mesh=mesh, degree=degree,
                                          stability=False)[0].beta_d)

    ref = run_for(*reference)()
    return [(f"{m}, degree {p}, H = {H:g}", run_for(m, p), ref) for m, p in options]

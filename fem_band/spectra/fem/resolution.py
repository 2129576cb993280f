"""One resolution policy: the degree and cells of every FEM discretisation of the
package, and the size guard that refuses a problem too large for the machine.

Uses (the measurements behind each rule are in ``docs/methods-fem.md``):

* the uniform-state spectrum (``fem-band eig``, :func:`fem_band.spectra.fem.spectrum`,
  a :class:`~fem_band.spectra.fem.eigen.StabilitySolver` without a fixed mesh):
  degree :data:`DEFAULT_DEGREE`, cells by the a-posteriori tail rule (first mesh
  :func:`start_cells`, refined by :func:`refined_cells` until the eigenvector tails
  of the reported modes are at most :data:`TAIL_TARGET`); the a-priori
  :func:`default_cells` (grown with H) at other degrees and for the k_x route,
  ``evolve`` and the Landau expansion;
* the scenes' growth-rate grids: degree :data:`SCENE_DEGREE`, per point the first
  of :data:`CELL_BUCKETS` with ≥ 2 n cells whose predicted error meets the scene's
  target relative to the point's |ω| (:func:`cells_for_point`);
* the banded steady states and their stability: degree :data:`BANDED_DEGREE` on
  the mesh :data:`BANDED_MESH`;
* perturbations varying along the flow (k_x ≠ 0, :mod:`fem_band.spectra.fem.kx`):
  the uniform-state cells, and at least :data:`KX_NODES_PER_K` nodes per unit of
  |k_x| (:func:`kx_cells`), checked together with the finer mesh of the
  two-resolution check (:func:`kx_resolution`); a state on a fixed mesh (a
  banded state) is scanned up to :func:`resolvable_kx`.

Every FEM path checks its degree with :func:`check_degree` and its size with
:func:`check_size` before anything is built.

This module needs numpy only (no dolfinx), so the command line and the scenes can
decide a resolution, and refuse one, before the FEM stack is imported.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from fem_band.core.errors import InputError

#: uniform-state spectrum: degree 8, cells from :func:`default_cells`
DEFAULT_DEGREE = 8
#: the fewest cells of the uniform-state rule (and of a solver built without a gap)
DEFAULT_CELLS = 8
#: scenes: the degree their cell buckets were measured at
SCENE_DEGREE = 6
#: scenes: meshes per grid point, the first with ≥ 2 n_analytic(point) cells whose
#: predicted error meets the scene's target (:func:`cells_for_point`)
CELL_BUCKETS = (20, 40, 80, 160)
#: scenes: the absolute error of a mode-n eigenvalue on c cells at degree 6 is at most
#: SCENE_ERROR_CONSTANT (n/c)^12 (measured over the phase diagrams of nine models in
#: docs/methods-fem.md: at most 1.6e-6, median 6e-8)
SCENE_ERROR_CONSTANT = 2e-6
#: scenes: the predicted error must be this many times below the target
SCENE_ERROR_MARGIN = 10.0
CELLS_RULE = (
    "first of (20, 40, 80, 160) cells c >= 2 n with 2e-6 (n/c)^12 <= |w| target / 10, "
    "n and w the analytical least-stable mode number and eigenvalue of the point, degree 6"
)
#: banded steady states (and the stability of a banded state): degree 6 …
BANDED_DEGREE = 6
#: … on 24 cells graded towards both walls (:mod:`fem_band.banded.meshes`)
BANDED_MESH = "wall24"

#: environment variable that raises (or lowers) the size guard's limit
MAX_DOFS_ENV = "FEM_BAND_MAX_DOFS"
#: default limit on the unknowns of one FEM pencil (bordered mixed space): every
#: pencil of the stress grid (≤ 5000 cells at degree 8) fits; the memory measured
#: per unknown and the accuracy beyond it are in docs/methods-fem.md
DEFAULT_MAX_DOFS = 160_000
#: allowed polynomial degrees of every FEM discretisation
DEGREE_RANGE = (2, 10)
#: k_x ≠ 0: nodes (cells × degree) per unit of |k_x| (the modes' y-structure sharpens
#: with k; measured: A ν = 0.5 H = 50 k = 5 needs 16 cells at degree 8, 2.5 cells per unit k)
KX_NODES_PER_K = 20.0
#: k_x ≠ 0: the fewest cells at degree 8 (fewer at higher degree, more at lower)
KX_MIN_CELLS = 12
#: k_x ≠ 0: the second mesh of the two-resolution check has this many times the cells
KX_REFINE = 1.5


@dataclass(frozen=True)
class Resolution:
    """Degree and cells of one FEM discretisation of the gap."""

    degree: int
    cells: int

    @property
    def dofs(self) -> int:
        return pencil_dofs(self.cells, self.degree)


def check_degree(degree: int) -> int:
    """The degree as an int in :data:`DEGREE_RANGE`, else InputError (exit 2)."""
    lo, hi = DEGREE_RANGE
    if isinstance(degree, bool) or int(degree) != degree or not lo <= int(degree) <= hi:
        raise InputError(f"degree = {degree} is outside the allowed range [{lo}, {hi}]")
    return int(degree)


def default_cells(H: float, e: float = 0.9, degree: int = DEFAULT_DEGREE) -> int:
    """Cells of the uniform-state default for gap H and restitution e at ``degree``.

    The leading modes sit at a fixed k/H, so their mode number grows ∝ H, more
    slowly as e → 1: with s = H (1 − e²)^{1/4}, degree ≥ 8 takes
    max(8, ⌈0.35 s⌉) cells; degree 6 and 7 max(20, ⌈s/2⌉); below 6 that rule
    with the cells scaled by 6/degree (the same number of nodes; not measured).
    """
    scale = float(H) * max(1.0 - float(e) ** 2, 0.0) ** 0.25
    p = int(degree)
    if p >= 8:
        return int(max(DEFAULT_CELLS, math.ceil(0.35 * scale)))
    cells = max(20, math.ceil(scale / 2.0))
    return int(cells if p >= 6 else math.ceil(cells * 6 / p))


#: uniform-state spectrum at degree 8: the largest tail (:meth:`~.labels.ModeShapes.tails`)
#: of the reported modes accepted; above it the mesh is refined (measured over the
#: phase diagrams of 13 models against route 1 in docs/methods-fem.md: every complete
#: solve with its largest tail at most 5e-6 had all reported modes within 8.2e-12)
TAIL_TARGET = 5e-6
#: how the tail falls with the cells at degree 8: ∝ cells^-TAIL_DECAY (measured 6.7-6.8;
#: the part beyond degree p − 1 of the P_{p−1} density field goes as h^{p−1})
TAIL_DECAY = 6.5
#: the first mesh of the uniform-state rule at degree 8: max(TAIL_START_CELLS,
#: ⌈min(TAIL_START_SCALE s, TAIL_START_LARGE[0] + TAIL_START_LARGE[1] s)⌉), i.e. 0.1 s up
#: to s = 250 and 0.05 s more per unit of s beyond (the need per unit s falls at large gaps)
TAIL_START_CELLS = 9
TAIL_START_SCALE = 0.1
TAIL_START_LARGE = (12.5, 0.05)
#: refinements of one uniform state at most (each predicted from the tail of the last)
TAIL_REFINEMENTS = 8
#: scenes: the tail rule at the scenes' relative target 1e-8 (100 times the CLI's 1e-10):
#: the calibration of docs/measurements.md §19 gave worst err6 1.9e-10 over the complete
#: solves with their largest tail at most 2e-5 (50 times below the scenes' target)
SCENE_TAIL_TARGET = 2e-5
#: scenes: the meshes of the tail rule are rounded up to this ladder (ratio ~1.25 from
#: the rule's floor of 9 cells), so a grid of a thousand gaps builds a dozen
#: discretisations, not one per gap (each costs ~0.5 s of form processing; measured in
#: docs/measurements.md §22); beyond its top the cells are the rule's own
SCENE_CELL_LADDER = (9, 12, 15, 19, 24, 30, 38, 48, 60, 75, 94, 118, 148, 185, 231, 289, 361, 451, 564)
SCENE_TAIL_RULE = (
    "degree 8, the uniform-state tail rule (first mesh max(9, ceil(0.1 s)), s = H (1 - e^2)^(1/4), "
    "refined until the eigenvector tails of the reported modes are at most 2e-5), "
    "cells rounded up to (9, 12, 15, 19, 24, 30, 38, 48, 60, 75, 94, 118, 148, 185, 231, 289, 361, 451, 564)"
)


def tail_rule(degree: int) -> bool:
    """Whether the uniform-state spectrum at ``degree`` follows the a-posteriori tail
    rule (:func:`start_cells`, :func:`refined_cells`): degree 8, where it was measured;
    other degrees keep the a-priori :func:`default_cells`."""
    return int(degree) == DEFAULT_DEGREE


def start_cells(H: float, e: float, degree: int = DEFAULT_DEGREE) -> int:
    """The first mesh of a uniform-state spectrum: at degree 8 max(9, ⌈0.1 s⌉) with
    s = H (1 − e²)^{1/4} up to s = 250, 12.5 + 0.05 s beyond (the cheapest starts
    measured: most states need one solve, below ~12 cells a solve costs about the same
    whatever the cells, and at large gaps the need per unit s is mostly below 0.1);
    :func:`default_cells` at any other degree."""
    if not tail_rule(degree):
        return default_cells(H, e, degree)
    scale = float(H) * max(1.0 - float(e) ** 2, 0.0) ** 0.25
    a, b = TAIL_START_LARGE
    return int(max(TAIL_START_CELLS, math.ceil(min(TAIL_START_SCALE * scale, a + b * scale))))


def on_ladder(cells: int, ladder: tuple[int, ...] = (), degree: int | None = None) -> int:
    """``cells`` rounded up to the first rung of ``ladder`` at or above it (the cells
    themselves beyond its top, or without a ladder). With ``degree``, never to a rung
    beyond the size guard (:func:`fits`): the rounding is there to reuse meshes, it must
    not refuse a mesh that fits (the cells themselves then, judged by the guard)."""
    rung = next((int(c) for c in ladder if c >= cells), int(cells))
    if degree is not None and rung > cells and not fits(rung, degree):
        return int(cells)
    return rung


def refined_cells(
    cells: int, tails: list[float], degree: int = DEFAULT_DEGREE, target: float = TAIL_TARGET
) -> int | None:
    """The next mesh of a uniform-state spectrum solved on ``cells`` cells whose reported
    modes have the eigenvector tails ``tails``; None when the largest is at most
    ``target`` (:data:`TAIL_TARGET`: resolved), when nothing was reported, or off the tail
    rule's degree. The next cells are predicted from the tail's decay ∝ cells^-TAIL_DECAY,
    at least one more."""
    if not tail_rule(degree) or not tails:
        return None
    worst = max(float(t) for t in tails)
    if worst <= target:
        return None
    c = int(cells)
    return int(max(c + 1, math.ceil(c * (worst / target) ** (1.0 / TAIL_DECAY))))


def uniform_resolution(H: float, e: float, degree: int | None = None, cells: int | None = None) -> Resolution:
    """The resolution of a uniform-state spectrum: the given degree and cells, the
    defaults where None; refused (InputError) beyond the size guard."""
    p = DEFAULT_DEGREE if degree is None else int(degree)
    if cells is None:
        c = default_cells(H, e, p)
        check_size(c, p, f"H = {H:g} (e = {e:g}) needs {c} cells at degree {p}")
    else:
        c = int(cells)
        check_size(c, p, f"cells = {c} at degree {p}")
    return Resolution(p, c)


def kx_cells(H: float, e: float, kx: float, degree: int = DEFAULT_DEGREE) -> int:
    """Cells at k_x: the uniform-state cells for H (the y length scale of the
    leading modes, ∝ 1/H), and at least :data:`KX_NODES_PER_K` nodes per unit of
    |k_x| (the length scale 1/k_x), at least :data:`KX_MIN_CELLS` × 8/degree."""
    p = check_degree(degree)
    k = abs(float(kx))
    return int(max(default_cells(H, e, p), math.ceil(KX_MIN_CELLS * 8 / p), math.ceil(KX_NODES_PER_K * k / p)))


def kx_resolution(
    H: float, e: float, kx: float, degree: int | None = None, cells: int | None = None
) -> tuple[Resolution, Resolution]:
    """The resolution of a uniform-state spectrum at k_x and the finer one of its
    two-resolution check (:data:`KX_REFINE` × the cells), both refused
    (InputError) beyond the size guard before anything is built."""
    p = DEFAULT_DEGREE if degree is None else check_degree(degree)
    if cells is None:
        c = kx_cells(H, e, kx, p)
        what = f"H = {H:g}, kx = {kx:g} (e = {e:g}) needs {c} cells at degree {p}"
    else:
        c = int(cells)
        what = f"cells = {c} at degree {p}"
    fine = int(math.ceil(KX_REFINE * c))
    check_size(c, p, what)
    check_size(fine, p, f"{what} (and {fine} for its resolution check)")
    return Resolution(p, c), Resolution(p, fine)


def resolvable_kx(cells: int, degree: int) -> float:
    """The largest |k_x| a fixed mesh of ``cells`` cells at ``degree`` can represent:
    cells × degree, the largest y-wavenumber of the y-only rule (π nodes per
    wavelength, ``resolvable_modes``); a scan beyond it is refused. (The default
    meshes of :func:`kx_cells` are finer: :data:`KX_NODES_PER_K` nodes per unit k.)"""
    return float(int(cells) * int(degree))


def cells_for_mode(n: int) -> int:
    """The scenes' mesh for a point whose least-stable mode number is n, by its
    wavelength alone: the first bucket with ≥ 2 n cells."""
    for c in CELL_BUCKETS:
        if c >= 2 * n:
            return c
    return CELL_BUCKETS[-1]


def scene_error(n: int, cells: int, degree: int = SCENE_DEGREE) -> float:
    """The predicted absolute error of the mode-n eigenvalue on ``cells`` cells:
    :data:`SCENE_ERROR_CONSTANT` (n/cells)^(2 degree) (measured at degree 6)."""
    return SCENE_ERROR_CONSTANT * (max(int(n), 0) / int(cells)) ** (2 * int(degree))


def cells_for_point(n: int, omega: complex, target: float, degree: int = SCENE_DEGREE) -> int:
    """The scenes' mesh for a point whose least-stable mode is n with eigenvalue ω:
    the first bucket of :func:`cells_for_mode` or above whose predicted error
    (:func:`scene_error`) is :data:`SCENE_ERROR_MARGIN` times below ``target``·|ω|
    (the scenes' target is relative); the largest bucket if none is.

    The wavelength alone (2 n cells) left 1.28e-8 at B_d, ν = 0.4406, H = 242
    (n = 10, |ω| = 1.3e-3, 20 cells): the absolute error of mode n is set by n/c,
    and a slowly growing mode needs a smaller one."""
    need = float(target) * abs(complex(omega)) / SCENE_ERROR_MARGIN
    for c in CELL_BUCKETS:
        if c >= 2 * n and scene_error(n, c, degree) <= need:
            return c
    return CELL_BUCKETS[-1]


def pencil_dofs(cells: int, degree: int) -> int:
    """Unknowns of the bordered pencil: P_{p−1} ν + 3 P_p fields + the border."""
    return int(cells) * (4 * int(degree) - 1) + 4 + 1


#: The largest limit ``FEM_BAND_MAX_DOFS`` may set (far beyond any memory: 8 kB per unknown).
MAX_DOFS_LIMIT = 10**15


def max_dofs() -> int:
    """The size guard's limit: ``$FEM_BAND_MAX_DOFS`` or :data:`DEFAULT_MAX_DOFS`.

    The value must be an integer in [1, :data:`MAX_DOFS_LIMIT`] (``4e6`` is one);
    anything else (``inf``, ``1e400``, ``nan``, negative, fractional, text) is
    refused naming the variable and that range (InputError, exit 2)."""
    raw = os.environ.get(MAX_DOFS_ENV)
    if raw is None or raw.strip() == "":
        return DEFAULT_MAX_DOFS
    try:
        x = float(raw)
    except ValueError:
        x = math.nan
    if not (math.isfinite(x) and x == math.floor(x) and 1 <= x <= MAX_DOFS_LIMIT):
        raise InputError(
            f"{MAX_DOFS_ENV} = {raw!r} is outside the allowed range: an integer in [1, {MAX_DOFS_LIMIT:.0e}]"
        )
    return int(x)


def fits(cells: int, degree: int) -> bool:
    """Whether a discretisation of ``cells`` cells at ``degree`` is within the size guard
    (:func:`check_size` would accept it)."""
    return pencil_dofs(cells, degree) <= max_dofs()


def check_size(cells: int, degree: int, what: str) -> int:
    """Refuse (InputError, exit 2) a discretisation whose pencil would exceed
    :func:`max_dofs` unknowns; return its unknowns otherwise. ``what`` names the
    parameter that set the size."""
    dofs = pencil_dofs(cells, degree)
    limit = max_dofs()
    if dofs > limit:
        raise InputError(
            f"{what}: {dofs} unknowns exceed the allowed range of at most {limit} unknowns "
            f"(raise it with the environment variable {MAX_DOFS_ENV}; about 8 kB of memory per unknown, "
            f"see docs/methods-fem.md)"
        )
    return dofs


__all__ = [
    "BANDED_DEGREE",
    "BANDED_MESH",
    "CELLS_RULE",
    "CELL_BUCKETS",
    "DEFAULT_CELLS",
    "DEFAULT_DEGREE",
    "DEFAULT_MAX_DOFS",
    "DEGREE_RANGE",
    "KX_MIN_CELLS",
    "KX_NODES_PER_K",
    "KX_REFINE",
    "MAX_DOFS_ENV",
    "MAX_DOFS_LIMIT",
    "Resolution",
    "SCENE_DEGREE",
    "SCENE_ERROR_CONSTANT",
    "SCENE_ERROR_MARGIN",
    "SCENE_CELL_LADDER",
    "SCENE_TAIL_RULE",
    "SCENE_TAIL_TARGET",
    "TAIL_DECAY",
    "TAIL_REFINEMENTS",
    "TAIL_START_CELLS",
    "TAIL_START_LARGE",
    "TAIL_START_SCALE",
    "TAIL_TARGET",
    "cells_for_mode",
    "cells_for_point",
    "check_degree",
    "check_size",
    "default_cells",
    "kx_cells",
    "kx_resolution",
    "fits",
    "max_dofs",
    "on_ladder",
    "pencil_dofs",
    "resolvable_kx",
    "refined_cells",
    "scene_error",
    "start_cells",
    "tail_rule",
    "uniform_resolution",
]

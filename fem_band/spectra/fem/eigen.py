"""Route 3: the linear stability of a base state by FEM + SLEPc shift-and-invert.

The operator pair (a, b) comes from differentiating the one residual
(:func:`fem_band.physics.forms.stability_forms`); :class:`StabilitySolver`
reads top to bottom, each step in its own module:

1. the pencil: assembled, Dirichlet rows set, scaled, bordered with the mass
   constraint (:mod:`.pencil`, an immutable :class:`~.pencil.Pencil`);
2. the first shift from the low-mode Ritz probe or the mode-number scan
   (:mod:`.scan`, :mod:`.shift`);
3. SLEPc at that shift, re-targeted until accepted (:mod:`.sinvert`, :mod:`.shift`);
4. artefacts dropped, the list cut at the accumulation point (:mod:`.labels`);
5. the polish (:mod:`.polish`);
6. labels and eigenfunctions of the reported modes (:mod:`.labels`);
7. the a-posteriori checks (:mod:`.checks`).

One :class:`Discretisation` compiles the forms once for a (model, mesh, degree);
base states (uniform or any Function) and H, e change without recompiling. A
:class:`StabilitySolver` made without ``cells`` or ``mesh`` resolves every
uniform state as ``fem-band eig`` does (:mod:`.resolution`), keeping the last
few discretisations; with ``cells`` or ``mesh`` it keeps that one. The SLEPc
object has options prefix ``fem_band_`` (``-fem_band_eps_type``, …). Methods
and measurements: docs/methods-fem.md.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np
import ufl

from fem_band.core.cache import BOUNDS, Memo
from fem_band.core.compat import PETSc, dolfinx
from fem_band.core.errors import ConvergenceError, InputError
from fem_band.physics.forms import stability_forms
from fem_band.physics.models import Model, get_model
from fem_band.physics.uniform import UniformState
from fem_band.spectra.fem import checks
from fem_band.spectra.fem.base import BaseSpace
from fem_band.spectra.fem.checks import ROUNDING_SLACK, CheckSettings
from fem_band.spectra.fem.labels import ModeShapes
from fem_band.spectra.fem.pencil import Pencil, PencilAssembler
from fem_band.spectra.fem.polish import POLISHED_SHARE, PolishSettings, RayleighQuotient, polish_modes
from fem_band.spectra.fem.resolution import (
    DEFAULT_CELLS,
    DEFAULT_DEGREE,
    TAIL_REFINEMENTS,
    TAIL_TARGET,
    check_degree,
    check_size,
    default_cells,
    on_ladder,
    refined_cells,
    start_cells,
    tail_rule,
    uniform_resolution,
)
from fem_band.spectra.fem.scan import ScanResult, projection_for
from fem_band.spectra.fem.shift import Shift, ShiftSettings, first_shift, next_shift
from fem_band.spectra.fem.sinvert import Eigs, RealShiftSolver, SlepcSettings, solve_complex_shift
from fem_band.spectra.fem.spaces import FIELDS, Layout, field_element, interval_mesh, mixed_space_element
from fem_band.spectra.result import Mode, Spectrum, count_holes, cut_at_accumulation, kind_of

fem = dolfinx.fem

#: discretisations kept by one solver that resolves each state itself, and
#: solvers kept by :func:`solver_for`: each holds a mesh and its spaces, whose
#: MPI communicators are finite (MPICH: 2048 per process)
KEEP_DISCRETISATIONS = 4
KEEP_SOLVERS = BOUNDS["uniform-solvers"][0]

_FLAT = {
    "shift": {f.name: f.name for f in fields(ShiftSettings)},
    "slepc": {f.name: f.name for f in fields(SlepcSettings)},
    "polish": {"polish": "enabled", "polish_steps": "steps", "polish_above": "above", "polish_max_dofs": "max_dofs"},
    "checks": {
        "artefact_tol": "artefact_tol",
        "cond_tol": "cond_tol",
        "scan_tol": "leader_tol",
        "leader_tol": "leader_tol",
    },
}


@dataclass(frozen=True)
class EigenSettings:
    """Every setting of route 3, grouped by what it tunes: the shift search
    (:class:`~.shift.ShiftSettings`), SLEPc (:class:`~.sinvert.SlepcSettings`), the
    polish (:class:`~.polish.PolishSettings`), the checks
    (:class:`~.checks.CheckSettings`); ``mass_constraint=False`` drops the border
    (diagnostics only: the neutral mass mode then appears). :meth:`of` takes the
    individual settings by name, e.g. ``EigenSettings.of(target=0.2, polish=False)``."""

    shift: ShiftSettings = field(default_factory=ShiftSettings)
    slepc: SlepcSettings = field(default_factory=SlepcSettings)
    polish: PolishSettings = field(default_factory=PolishSettings)
    checks: CheckSettings = field(default_factory=CheckSettings)
    mass_constraint: bool = True

    @classmethod
    def of(cls, **flat: Any) -> EigenSettings:
        """Settings from individual names (``target``, ``tol``, ``polish``,
        ``polish_steps``, ``cond_tol``, ``mass_constraint``, …)."""
        out = cls()
        for name, value in flat.items():
            if name == "mass_constraint":
                out = replace(out, mass_constraint=bool(value))
                continue
            group = next((g for g, names in _FLAT.items() if name in names), None)
            if group is None:
                raise InputError(f"setting {name!r} is not one of: {', '.join(sorted(_all_names()))}")
            out = replace(out, **{group: replace(getattr(out, group), **{_FLAT[group][name]: value})})
        return out


def _all_names() -> set[str]:
    return {n for names in _FLAT.values() for n in names} | {"mass_constraint"}


class Discretisation:
    """The forms of one model on one mesh and degree, compiled once, and what is
    built from them: the pencil's assembler, the Rayleigh quotient of the polish,
    mode shapes, the cos/sin projections and the real-shift SLEPc solver."""

    def __init__(self, model: Model, mesh: Any, degree: int, settings: EigenSettings, prefix: str):
        #: the space, base Function, H/e constants and layout shared with the k_x solver
        self.base = BaseSpace(model, mesh, degree)
        self.mesh, self.degree, self.cells = mesh, self.base.degree, self.base.cells
        self.V, self.U0, self.H, self.e = self.base.V, self.base.U0, self.base.H, self.base.e
        self.quadrature_degree = self.base.quadrature_degree
        a, b = stability_forms(model, self.U0, self.H, self.e, self.quadrature_degree)
        self.a, self.b = fem.form(a), fem.form(b)
        self.layout = self.base.layout
        r = fem.form(ufl.TestFunction(self.V)[0] * ufl.dx)
        self.assembler = PencilAssembler(self.a, self.b, r, self.layout, settings.mass_constraint)
        self.rq = RayleighQuotient(a, b, self.V)
        self.shapes = ModeShapes(self.layout, max(4, self.cells * self.degree // 2), settings.checks.artefact_tol)
        size = self.layout.size + 1 if settings.mass_constraint else self.layout.size
        self.projection = projection_for(self.layout, size)
        self.slepc = RealShiftSolver(prefix, settings.slepc)

    def resolvable_modes(self) -> int:
        """Largest mode number this mesh represents (π nodes per wavelength)."""
        return int(self.cells * self.degree / np.pi)

    def release(self) -> None:
        self.slepc.release()


class StabilitySolver:
    """Linear stability of base states of one model.

    ``cells`` or ``mesh`` given: that one mesh at ``degree`` for every base state.
    Neither: :meth:`spectrum` gives each uniform state the resolution ``fem-band eig``
    gives it (the tail rule, :func:`resolved_spectrum`; the last
    :data:`KEEP_DISCRETISATIONS` discretisations are kept), starting from
    :data:`DEFAULT_CELLS` before the first state. ``tail_target`` and ``ladder`` tune
    that rule (the scenes: a looser target for their looser accuracy target, meshes
    rounded up to a ladder so that a grid of gaps reuses a few discretisations; the
    ladder's rungs are all kept)."""

    def __init__(
        self,
        model: Model | str,
        *,
        cells: int | None = None,
        degree: int = DEFAULT_DEGREE,
        mesh: Any = None,
        settings: EigenSettings | None = None,
        prefix: str = "fem_band_",
        tail_target: float = TAIL_TARGET,
        ladder: tuple[int, ...] = (),
        keep: int = KEEP_DISCRETISATIONS,
    ):
        self.model = get_model(model)
        #: the tail rule's target and mesh ladder (adaptive solvers only)
        self.tail_target, self.ladder = float(tail_target), tuple(int(c) for c in ladder)
        #: discretisations kept by an adaptive solver (least recently used dropped)
        self.keep = max(1, int(keep))
        self.degree = check_degree(degree)
        self.settings = settings or EigenSettings()
        self.prefix = prefix
        #: True: the mesh follows each uniform state's resolution need
        self.adaptive = mesh is None and cells is None
        if mesh is None:
            c = DEFAULT_CELLS if cells is None else int(cells)
            if c < 1:
                raise InputError(f"cells = {cells} is outside the allowed range cells >= 1")
            check_size(c, self.degree, f"cells = {c} at degree {self.degree}")
            mesh = interval_mesh(c)
        self._discs: OrderedDict[int, Discretisation] = OrderedDict()
        self.disc = Discretisation(self.model, mesh, self.degree, self.settings, prefix)
        self._discs[self.disc.cells] = self.disc
        self.nassemble = 0
        self.rate_scale = 1.0
        self.accumulation: float | None = None
        self.uniform = False

    # the current discretisation's objects (a fixed-mesh solver has only one)
    @property
    def mesh(self) -> Any:
        return self.disc.mesh

    @property
    def cells(self) -> int:
        return self.disc.cells

    @property
    def V(self) -> Any:
        return self.disc.V

    @property
    def U0(self) -> Any:
        return self.disc.U0

    @property
    def H(self) -> Any:
        return self.disc.H

    @property
    def e(self) -> Any:
        return self.disc.e

    @property
    def layout(self) -> Layout:
        return self.disc.layout

    @property
    def quadrature_degree(self) -> int:
        return self.disc.quadrature_degree

    # ------------------------------------------------------------ base states
    def _resolve(self, state: UniformState) -> None:
        """An adaptive solver's first discretisation for ``state`` (:func:`~.resolution.start_cells`)."""
        cells = on_ladder(start_cells(state.H, state.e, self.degree), self.ladder, self.degree)
        check_size(cells, self.degree, f"H = {state.H:g} (e = {state.e:g}) needs {cells} cells at degree {self.degree}")
        self._use_cells(cells)

    def _use_cells(self, cells: int) -> None:
        """Make the discretisation on ``cells`` cells current (made or reused)."""
        disc = self._discs.get(cells)
        if disc is None:
            disc = Discretisation(self.model, interval_mesh(cells), self.degree, self.settings, self.prefix)
            self._discs[cells] = disc
            while len(self._discs) > self.keep:
                _, old = self._discs.popitem(last=False)
                old.release()
        self._discs.move_to_end(cells)
        self.disc = disc

    def set_uniform(self, state: UniformState) -> None:
        """Base state = uniform shear (ν̄, u = y, v = 0, T0) of ``state``."""
        if state.model is not self.model and state.model != self.model:
            raise InputError(f"model = {state.model.name} differs from the solver's {self.model.name}")
        if self.adaptive:
            self._resolve(state)
        self.disc.base.set_uniform(state)
        self._rates_of(self.disc.base)

    def set_base(self, U: Any, H: float, e: float) -> None:
        """Base state = any steady Function on this solver's space (e.g. a banded state)."""
        self.disc.base.set_function(U, H, e)
        self._rates_of(self.disc.base)

    def _rates_of(self, base: BaseSpace) -> None:
        self.rate_scale, self.accumulation, self.uniform = base.rate_scale, base.accumulation, base.uniform

    # ------------------------------------------------------------------ pencil
    def pencil(self) -> Pencil:
        """The bordered, scaled pencil of the current base state."""
        T = self.disc.base.temperature_scale()
        self.nassemble += 1
        return self.disc.assembler.assemble(float(self.H.value), T)

    # ------------------------------------------------------------------- solve
    def spectrum(self, state: UniformState, nev: int = 6, **kw: Any) -> Spectrum:
        """Leading eigenvalues of the uniform state ``state`` (forms are reused). An
        adaptive solver refines its mesh until the reported modes are resolved
        (:func:`resolved_spectrum`), as ``fem-band eig`` does."""
        self.set_uniform(state)
        if not self.adaptive:
            return self.solve(nev, **kw)

        def solve_at(cells: int, trial: bool) -> Spectrum:
            if cells != self.cells:
                self._use_cells(cells)
                self.disc.base.set_uniform(state)
                self._rates_of(self.disc.base)
            return self.solve(nev, trial=trial, **kw)

        return resolved_spectrum(state, self.degree, solve_at, self.cells, target=self.tail_target, ladder=self.ladder)

    def solve(self, nev: int = 6, *, vectors: bool = False, label: bool = True, trial: bool = False) -> Spectrum:
        """The ``nev`` leading eigenvalues (largest real part first) of the current base state.

        ``trial``: a mesh of the uniform-state rule that may be refined; when its
        reported modes' tails call for a finer mesh (:func:`~.resolution.refined_cells`)
        the solve stops before the polish, labels and checks, and returns no modes,
        only ``info["tails"]`` and ``info["trial"] = True`` (the finer mesh's solve
        does them)."""
        if int(nev) < 1:
            raise InputError(f"nev = {nev} is outside the allowed range nev >= 1")
        nev = int(nev)
        s, disc, what = self.settings, self.disc, f"model {self.model.name}"
        pencil = self.pencil()
        # 2. the first shift (a user's -<prefix>eps_target is where the search starts)
        key = f"{self.prefix}eps_target"
        user = PETSc.Options().hasName(key)
        target = float(PETSc.Options().getReal(key)) if user else s.shift.target
        probe = disc.projection.probe(pencil.A, pencil.B, s.shift.probe_modes) if s.shift.probe_modes > 0 else -np.inf
        scan = None if user else self.mode_scan(pencil)
        shift = first_shift(s.shift, target, probe, scan, self.rate_scale)
        # 3. SLEPc, re-targeted until every resolved eigenvalue lies left of the shift
        try:
            while True:
                eigs = self._eigs(pencil, nev, shift, what)
                tails = disc.shapes.tails(np.array([x for _, x in eigs.pairs]).T, pencil.col_scale)
                flags = list(tails > s.checks.artefact_tol)
                resolved = [w.real for (w, _), bad in zip(eigs.pairs, flags) if not bad]
                if not resolved:
                    break
                moved = next_shift(shift, max(resolved), eigs.stopped_short, s.shift, self.rate_scale, what)
                if moved is None:
                    break
                shift = moved
        except BaseException:
            self.release()  # a failed solve leaves nothing half set up for the next one
            raise
        # 4. resolved modes, cut at the accumulation point
        kept: list[tuple[complex, np.ndarray]] = []
        kept_tails: list[float] = []
        dropped = 0
        for (w, x), bad, t in zip(eigs.pairs, flags, tails):
            if len(kept) == nev + 2:
                break
            if bad:
                dropped += 1
                continue
            kept.append((w, x))  # pairs come sorted, largest real part first
            kept_tails.append(float(t))
        modes = [Mode(w, None, kind_of(w)) for w, _ in kept]
        tail_of = {id(x): t for (_, x), t in zip(kept, kept_tails)}  # by eigenvector: the polish makes new Modes
        unresolved = [w for (w, _), bad in zip(eigs.pairs, flags) if bad]
        cut, acc = cut_at_accumulation(modes, nev, self.accumulation, unresolved)
        vecs = {id(m): x for m, (_, x) in zip(modes, kept)}  # cut returns the same objects
        # nothing resolved to report: the best-resolved dropped pair stands for the mesh
        unresolved_tail = float(min(tails)) if not cut and len(tails) else None
        if trial:
            cut_tails = [tail_of[id(vecs[id(m)])] for m in cut]
            indicator = resolution_indicator(cut_tails, unresolved_tail)
            if refined_cells(self.cells, indicator, self.degree, self.tail_target) is not None:
                info = {"cells": self.cells, "tails": cut_tails, "unresolved_tail": unresolved_tail, "trial": True}
                return Spectrum("fem", [], nev, info=info)
        # 5. the polish
        warnings: list[str] = []
        cond = pencil.rounding
        polished: list[tuple[float, float]] = []
        polish = self.polish_fits(pencil)
        if polish:
            cut, polished, polish_warnings = polish_modes(
                cut,
                vecs,
                [w for w, _ in eigs.pairs],
                pencil,
                disc.rq,
                self.layout.dirichlet,
                s.polish,
                s.checks.cond_tol,
                self.rate_scale,
            )
            warnings += polish_warnings
        # 6. labels and eigenfunctions only for the modes reported
        modes = [
            Mode(
                m.value,
                disc.shapes.label(vecs[id(m)], pencil.col_scale) if label else None,
                m.kind,
                disc.shapes.fields(vecs[id(m)]) if vectors else None,
            )
            for m in cut
        ]
        mode_tails = [tail_of[id(vecs[id(m)])] for m in cut]  # the resolution indicator of each reported mode
        holes = count_holes(modes, unresolved, self.accumulation)
        # 7. the a-posteriori checks
        warnings += self._checks(eigs, scan, probe, modes, acc, cond, polish)
        return Spectrum(
            "fem",
            modes,
            nev,
            accumulation=acc,
            holes=holes,
            warnings=warnings,
            info={
                "degree": self.degree,
                "cells": self.cells,
                "converged_pairs": eigs.nconv,
                "dropped": dropped,
                "dofs": pencil.size,
                "target": shift.target,
                "retargets": shift.retargets,
                "rate_scale": self.rate_scale,
                "probe": probe,
                "target_imag": shift.imag,
                "scan": None
                if scan is None
                else {"value": scan.value, "n": scan.n, "evaluations": scan.evaluations, "spacing": scan.spacing},
                "polish_change": max((c for c, _ in polished), default=0.0),
                "polish_spread": max((d for _, d in polished), default=0.0),
                "eps_type": eigs.eps_type,
                "tails": mode_tails,
                "unresolved_tail": unresolved_tail,
                "rounding": cond,
            },
        )

    def _eigs(self, pencil: Pencil, nev: int, shift: Shift, what: str) -> Eigs:
        """SLEPc at ``shift`` (real or complex); no finite eigenvalue is an error."""
        s = self.settings.slepc
        if shift.complex:
            sigma = complex(shift.target, shift.imag)
            eigs = solve_complex_shift(pencil, sigma, nev + s.complex_extra, s, self.prefix, what)
        else:
            eigs = self.disc.slepc.solve(pencil, nev, shift.target, what)
        if not eigs.pairs:
            raise ConvergenceError(f"SLEPc converged no finite eigenvalue ({what})")
        return eigs

    def _checks(
        self,
        eigs: Eigs,
        scan: ScanResult | None,
        probe: float,
        modes: list[Mode],
        acc: float | None,
        cond: float,
        polished: bool,
    ) -> list[str]:
        """The a-posteriori warnings (:mod:`.checks`), in the order: scan, SLEPc
        stopped short, probe, rounding of an unpolished leader."""
        c = self.settings.checks
        lead = modes[0].value.real if modes else -np.inf
        found = []
        if scan is not None:
            found.append(
                checks.missed_leader(
                    f"the mode scan (n = {scan.n})", scan.value, lead, c.leader_tol, ROUNDING_SLACK * cond
                )
            )
        found.append(checks.stopped_short(eigs))
        if self.uniform:
            # near a neutral point |w| means nothing: a floor of 1e-9 of the rate scale
            lead_or_acc = modes[0].value.real if modes else (acc if acc is not None else -np.inf)
            floor = 1e-9 * abs(self.rate_scale) + ROUNDING_SLACK * cond
            found.append(checks.missed_leader("the low-mode Ritz probe", probe, lead_or_acc, c.leader_tol, floor))
        if not polished:
            found.append(checks.rounding(modes, cond, c.cond_tol))
        return [w for w in found if w is not None]

    # ------------------------------------------------------------ shift inputs
    def mode_scan(self, pencil: Pencil) -> ScanResult | None:
        """The mode-number scan of the pencil, or None where it does not apply: a
        non-uniform base state (Fourier modes are not its eigenvectors), scan_modes
        = 0, or a mesh resolving fewer than scan_modes mode numbers."""
        s = self.settings.shift
        nres = self.disc.resolvable_modes()
        if not self.uniform or s.scan_modes <= 0 or nres < s.scan_modes:
            return None
        return self.disc.projection.scan(pencil.A, pencil.B, nres, ratio=s.scan_ratio)

    def polish_fits(self, pencil: Pencil) -> bool:
        """Whether the polish runs: enabled and the pencil no larger than its limit."""
        p = self.settings.polish
        return bool(p.enabled and pencil.size <= p.max_dofs)

    def resolvable_modes(self) -> int:
        return self.disc.resolvable_modes()

    # --------------------------------------------------------------- lifetime
    def release(self) -> None:
        """Destroy the PETSc/SLEPc objects kept between solves (made anew on demand)."""
        for disc in self._discs.values():
            disc.release()

    def __del__(self) -> None:  # pragma: no cover - interpreter shutdown order varies
        try:
            self.release()
        except Exception:
            pass


def resolution_indicator(tails: list[float], unresolved_tail: float | None) -> list[float]:
    """The tails the tail rule judges: those of the reported modes; where none was
    reported because every pair SLEPc found was dropped as unresolved (a first mesh far
    below the need), the smallest tail among those pairs (measured: D, ν = 0.705,
    e = 0.9, H = 2000 on 79 cells reported nothing; it needs ~520)."""
    if tails:
        return list(tails)
    return [] if unresolved_tail is None else [float(unresolved_tail)]


def resolved_spectrum(
    state: UniformState,
    degree: int,
    solve_at: Callable[[int, bool], Spectrum],
    first: int,
    *,
    target: float = TAIL_TARGET,
    ladder: tuple[int, ...] = (),
) -> Spectrum:
    """The uniform-state rule: the spectrum on ``first`` cells, then on the meshes
    :func:`~.resolution.refined_cells` predicts from the eigenvector tails of the
    reported modes, until their largest tail is at most ``target``
    (:data:`~.resolution.TAIL_TARGET`; each mesh rounded up to ``ladder``), at most
    :data:`~.resolution.TAIL_REFINEMENTS` times; each mesh refused beyond the size guard. ``solve_at(cells, trial)``: a
    trial solve that needs refinement stops before the polish (``solve``'s
    ``trial``). ``info["refinement"]`` records the cells tried and the largest tail."""
    cells, tried = int(first), [int(first)]
    sp = solve_at(cells, True)
    for k in range(TAIL_REFINEMENTS):
        nxt = refined_cells(
            cells, resolution_indicator(sp.info["tails"], sp.info.get("unresolved_tail")), degree, target
        )
        if nxt is None:
            break
        nxt = on_ladder(nxt, ladder, degree)  # a rung beyond the size guard is not taken
        check_size(nxt, degree, f"H = {state.H:g} (e = {state.e:g}) needs {nxt} cells at degree {degree}")
        cells = nxt
        tried.append(cells)
        sp = solve_at(cells, k + 1 < TAIL_REFINEMENTS)  # the last one allowed is solved in full
    sp.info["refinement"] = {"cells_tried": tried, "tail": max(sp.info["tails"], default=0.0)}
    return sp


def spectrum(
    state: UniformState, nev: int = 6, *, degree: int | None = None, cells: int | None = None, vectors: bool = False
) -> Spectrum:
    """One-shot FEM spectrum of a uniform state: on ``cells`` cells when given, else by
    the uniform-state rule (:func:`resolved_spectrum`; :func:`~.resolution.default_cells`
    off degree 8). Solvers are cached per (model, degree, cells) (:func:`solver_for`).
    The size guard judges the meshes that are built: on the tail rule, its first mesh
    and each refinement (not the a-priori :func:`~.resolution.default_cells`, which the
    rule does not use)."""
    p = DEFAULT_DEGREE if degree is None else int(degree)
    if cells is not None or not tail_rule(p):
        res = uniform_resolution(state.H, state.e, p, cells)
        return solver_for(state.model, degree=res.degree, cells=res.cells).spectrum(state, nev, vectors=vectors)
    first = start_cells(state.H, state.e, p)
    check_size(first, p, f"H = {state.H:g} (e = {state.e:g}) needs {first} cells at degree {p}")
    return resolved_spectrum(
        state,
        p,
        lambda c, trial: solver_for(state.model, degree=p, cells=c).spectrum(state, nev, vectors=vectors, trial=trial),
        first,
    )


#: the solvers of :func:`solver_for` (bounded, evicted ones released: fem_band.core.cache)
_SOLVERS: Memo[tuple[Any, int, int, EigenSettings | None], StabilitySolver] = Memo("uniform-solvers")


def solver_for(
    model: Model | str,
    *,
    degree: int = DEFAULT_DEGREE,
    cells: int = DEFAULT_CELLS,
    settings: EigenSettings | None = None,
) -> StabilitySolver:
    """A cached solver per (model, degree, cells, settings): forms compile once per
    process (the scenes and the CLI use it too). The last :data:`KEEP_SOLVERS` are
    kept; older ones are released, so a sweep over any number of gaps holds a
    bounded number of meshes."""
    m = get_model(model)
    key = (m, int(degree), int(cells), settings)
    return _SOLVERS.get_or_make(key, lambda: StabilitySolver(m, degree=degree, cells=cells, settings=settings))


__all__ = [
    "DEFAULT_CELLS",
    "DEFAULT_DEGREE",
    "FIELDS",
    "POLISHED_SHARE",
    "ROUNDING_SLACK",
    "CheckSettings",
    "Discretisation",
    "EigenSettings",
    "PolishSettings",
    "ShiftSettings",
    "SlepcSettings",
    "StabilitySolver",
    "resolution_indicator",
    "resolved_spectrum",
    "default_cells",
    "field_element",
    "interval_mesh",
    "mixed_space_element",
    "solver_for",
    "spectrum",
]

"""Workload "kx": perturbations varying along the flow (k_x ≠ 0), the FEM k_x route
against the Chebyshev k_x route (:mod:`fem_band.spectra.chebyshev_kx`) side by side.

Two kinds of ratio (goal 1 each, issue #20):

* **Points** (the four states of docs/kx.md): six leading eigenvalues of one
  uniform state at one k. Each route at its *cheapest resolution that meets*
  :data:`TARGET` (relative error of all six against the truth), chosen from a
  ladder (FEM cells :data:`FEM_CELLS` at degree 8, Chebyshev N :data:`CHEB_N`)
  before the timing; then timed per point in CPU seconds of this process
  (:func:`cpu_median`, the workload's one timer), median of ``repeats``: FEM
  ``KxSolver.spectrum`` (set the base state, assemble the four matrices, locate,
  solve, polish; the solver and its compiled forms made once, as in a sweep),
  Chebyshev ``chebyshev_kx.spectrum`` at that N (build, dense solve, polish; no
  N search). Truth: Chebyshev k_x at N = :data:`TRUTH_N` (ten leaders), checked
  against the FEM at :data:`CHECK_CELLS` cells (degree 8) — the two routes share
  no code (import-linter's independence contract); the check's deviation is in
  the note, and a truth the fine FEM does not confirm to :data:`TARGET` is said.
* **Map**: the leading ω on a (k_x, H) grid of model A, ν = 0.5, e = 0.9
  (:func:`map_grid`: k = 0, logarithmic from 1e-4 to 0.1, linear to 3; H from 5
  to 150), 64 × 64 (quick: 8 × 8). FEM through the batched dispatcher entry
  :func:`fem_band.spectra.dispatch.kx_column` (one solver, one assembly per H,
  :func:`map_cells`: a scale of the k_x policy's cells for k ≤ 3, the smallest of
  :data:`MAP_CELL_SCALES` meeting :data:`TARGET` on the sample, as for the peer's
  N, and agreeing with the policy's cells to :data:`AGREE` on the whole k columns
  of the sample's gaps), every cost included (meshes, compiled forms from the JIT cache, assembly);
  the peer the same dispatcher entry with
  method chebyshev at the smallest N of :data:`MAP_N` that meets :data:`TARGET`
  on the sample. Accuracy: the leader at :data:`MAP_SAMPLE` points of the grid
  against Chebyshev N = :data:`TRUTH_N`. The full map's peer is timed on every
  :data:`PEER_STRIDE`-th H column and scaled (stated in the note). The issue's
  absolute goal (64 × 64 in ≤ 60 s serial) is a second ratio against 60 s, and
  ``mpirun -n 2`` of the same map (a subprocess, columns dealt round-robin,
  gathered on rank 0) must give the serial numbers bit for bit: its verdict and
  time are in the notes; a map that differs is reported as an error of inf. Both
  FEM maps run in fresh processes (:func:`_map_run`; the time is the map's own
  CPU seconds, interpreter start and imports excluded; the mpirun note gives
  its wall seconds); the peer's map is CPU seconds of the bench's process.

``python -m fem_band.bench.workloads.kx --map NK NH --out FILE`` computes the FEM
map over the ranks of COMM_WORLD and writes it (rank 0) with rank 0's CPU seconds and the
wall seconds of the map.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from fem_band.bench.ratios import Log, Ratio

#: (model, ν, H, k_x) of docs/kx.md's table
POINTS = (("A", 0.5, 50.0, 1.0), ("A", 0.5, 50.0, 5.0), ("Ad", 0.1, 100.0, 2.0), ("A", 0.5, 150.0, 1.0))
E = 0.9
NEV = 6
#: the accuracy both routes must reach (relative, every leader): errors below it count as equal
TARGET = 1e-10
#: the truth's Chebyshev N and the FEM cells (degree 8) of its check
TRUTH_N = 160
CHECK_CELLS = 48
#: resolution ladders: the cheapest that meets TARGET is timed
FEM_CELLS = (8, 10, 12, 16, 20, 24, 28, 32, 40, 48)
CHEB_N = (24, 32, 40, 48, 56, 64, 80, 96, 112, 128)
#: the map's peer: Chebyshev N candidates, and the stride of the full map's timed columns
MAP_N = (32, 40, 48, 56, 64, 80, 96)
PEER_STRIDE = 8
#: the map's accuracy sample: (k index, H index) as fractions of the grid
MAP_SAMPLE = (
    (0, 0),
    (1, 0),
    (0.5, 0.5),
    (1, 1),
    (0, 1),
    (0.25, 1),
    (0.75, 0.25),
    (0.1, 0.6),
    (0.4, 0.4),
    (1, 0.4),
    (0.6, 0.8),
    (1, 0.7),
)
#: the FEM map's cells per gap: scale × the k_x policy's cells for k ≤ 3 (at least
#: MAP_MIN_CELLS), the smallest scale meeting TARGET on the sample (as the peer's N)
#: whose whole k columns at the sample's gaps agree with the policy's to AGREE
MAP_CELL_SCALES = (0.5, 0.6, 0.7, 0.85, 1.0)
#: ... and agreeing with the policy's cells to this on the whole k columns of the sample's gaps
AGREE = TARGET / 10
MAP_MIN_CELLS = 8
#: the issue's absolute goal for the 64 × 64 map, serial, seconds
MAP_GOAL_SECONDS = 60.0


def _state(model: str, nu: float, H: float) -> Any:
    from fem_band.physics.models import get_model
    from fem_band.physics.uniform import UniformState

    return UniformState(get_model(model), nu, H, E)


def rel_error(values: np.ndarray, truth: np.ndarray) -> float:
    """Largest over ``values`` of the relative distance to the nearest truth value
    (inf if fewer than asked were reported)."""
    if values.size == 0:
        return float("inf")
    return float(max(np.min(np.abs(truth - v)) / abs(v) for v in values))


def cpu_median(f: Any, repeats: int = 1) -> tuple[float, Any]:
    """(median CPU seconds of this process over ``repeats`` calls of ``f``, the last
    result): the one timer of this workload (points, the map's peer, the map
    process). CPU, not wall, time: on a shared machine the wall clock shows the
    load as well as the work (each process runs one thread)."""
    ts, out = [], None
    for _ in range(max(1, repeats)):
        t = time.process_time()
        out = f()
        ts.append(time.process_time() - t)
    return float(np.median(ts)), out


def _ratio(name: str, fem: tuple[float, float], peer: tuple[str, float, float], truth: str, note: str) -> Ratio:
    """A Ratio of this workload: fem (seconds, error), peer (name, seconds, error),
    goal 1 and the error floor TARGET."""
    return Ratio(
        workload=name,
        fem_seconds=fem[0],
        fem_error=fem[1],
        peer=peer[0],
        peer_seconds=peer[1],
        peer_error=peer[2],
        goal=1.0,
        error_floor=TARGET,
        truth=truth,
        note=note,
    )


# ------------------------------------------------------------------ points
def _fem_point(state: Any, k: float, cells: int) -> np.ndarray:
    from fem_band.spectra.fem.kx import solver_for

    return solver_for(state.model, degree=8, cells=cells).spectrum(state, k, NEV).values


def _cheb_point(state: Any, k: float, N: int) -> np.ndarray:
    from fem_band.spectra import chebyshev_kx

    return chebyshev_kx.spectrum(state, k, NEV, N=N).values


def _cheapest(ladder: tuple[int, ...], run: Any, truth: np.ndarray) -> tuple[int, float]:
    """The first resolution of ``ladder`` whose six leaders meet TARGET (else the last),
    and its error."""
    err = float("inf")
    for r in ladder:
        try:
            v = run(r)
        except Exception:  # a resolution the route refuses or cannot converge at: not cheapest
            continue
        err = rel_error(v, truth) if v.size >= NEV else float("inf")
        if err <= TARGET:
            return r, err
    return ladder[-1], err


def point_ratio(model: str, nu: float, H: float, k: float, quick: bool, repeats: int, log: Log) -> Ratio:
    """One docs/kx.md point: FEM vs Chebyshev k_x at their cheapest resolutions meeting TARGET."""
    from fem_band.spectra import chebyshev_kx

    st = _state(model, nu, H)
    truth = chebyshev_kx.spectrum(st, k, NEV + 4, N=TRUTH_N).values
    check = rel_error(_fem_point(st, k, CHECK_CELLS), truth)
    cells, _ = _cheapest(FEM_CELLS, lambda c: _fem_point(st, k, c), truth)
    N, _ = _cheapest(CHEB_N, lambda n: _cheb_point(st, k, n), truth)
    _fem_point(st, k, cells)  # warm: solver and forms exist, as in a sweep
    tf, vf = cpu_median(lambda: _fem_point(st, k, cells), repeats)
    tc, vc = cpu_median(lambda: _cheb_point(st, k, N), repeats)
    ef, ec = rel_error(vf, truth), rel_error(vc, truth)
    name = f"kx point {model} ν {nu:g} H {H:g} k {k:g}"
    log(f"bench: {name}: FEM {cells} cells {tf:.3f} s ({ef:.1e}), Chebyshev N {N} {tc:.3f} s ({ec:.1e})")
    truth_note = f"Chebyshev k_x N {TRUTH_N} (ten leaders); FEM at {CHECK_CELLS} cells agrees to {check:.1e}"
    if not check <= TARGET:
        truth_note += f" — NOT within the target {TARGET:.0e}: the truth is in doubt"
    return _ratio(
        name,
        (tf, ef),
        (f"Chebyshev k_x N {N}", tc, ec),
        truth_note,
        f"six leaders, each route at its cheapest resolution meeting {TARGET:.0e} (FEM degree 8, {cells} cells); "
        f"CPU seconds, median of {max(1, repeats)}",
    )


# --------------------------------------------------------------------- map
def map_grid(n_k: int, n_H: int) -> tuple[np.ndarray, np.ndarray]:
    """The map's k grid (k = 0, about a quarter logarithmic in [1e-4, 0.1], the rest
    linear to 3) and H grid (linear, 5 to 150)."""
    n_log = max(1, (n_k - 1) // 4)
    n_lin = n_k - 1 - n_log
    ks = np.concatenate([[0.0], np.logspace(-4, -1, n_log), np.linspace(0.1, 3.0, n_lin + 1)[1:]])
    return ks, np.linspace(5.0, 150.0, n_H)


def _column(H: float, ks: np.ndarray, method: str, **res: Any) -> np.ndarray:
    """The leader at every k of one H, as Re ω + i |Im ω|: uniform shear's spectrum is
    closed under conjugation ((x, y) → (−x, −y), docs/kx.md), so which of a travelling
    pair a route lists first is not part of the answer."""
    from fem_band.spectra.dispatch import kx_column

    spectra = kx_column(_state("A", 0.5, float(H)), ks, 1, method, **res)
    w = np.array([s.modes[0].value if s is not None and s.modes else np.nan + 0j for s in spectra])
    return w.real + 1j * np.abs(w.imag)


def map_cells(H: float, scale: float) -> int:
    """The FEM map's cells at gap H (degree 8): ``scale`` × the k_x policy's cells
    for the map's largest k (3), at least :data:`MAP_MIN_CELLS`."""
    from fem_band.spectra.fem.resolution import kx_cells

    return max(MAP_MIN_CELLS, int(np.ceil(scale * kx_cells(float(H), E, 3.0))))


def fem_map(n_k: int, n_H: int, comm: Any = None, scale: float = 1.0) -> np.ndarray | None:
    """The FEM map (rows H, columns k) at :func:`map_cells` (``scale``), columns dealt
    round-robin over ``comm``'s ranks and gathered on rank 0 (None on the others)."""
    ks, Hs = map_grid(n_k, n_H)
    rank, size = (0, 1) if comm is None else (comm.rank, comm.size)
    mine = [(i, _column(H, ks, "fem", cells=map_cells(H, scale))) for i, H in enumerate(Hs) if i % size == rank]
    parts = [mine] if comm is None else comm.gather(mine, root=0)
    if rank != 0:
        return None
    out = np.full((n_H, n_k), np.nan + 0j)
    for part in parts:
        for i, row in part:
            out[i] = row
    return out


def _worst(errors: list[float]) -> float:
    """The largest error; inf if any is not finite (``max`` would skip a NaN)."""
    return float(max(errors)) if errors and np.all(np.isfinite(errors)) else float("inf")


def _sample(n_k: int, n_H: int) -> list[tuple[int, int]]:
    pts = {(round(a * (n_k - 1)), round(b * (n_H - 1))) for a, b in MAP_SAMPLE}
    return sorted(pts)


def _mpirun() -> str | None:
    cand = Path(sys.executable).parent / "mpirun"
    if cand.exists():
        return str(cand)
    from shutil import which

    return which("mpirun")


def _map_run(n_k: int, n_H: int, ranks: int, log: Log, scale: float) -> tuple[np.ndarray | None, float, float, str]:
    """The FEM map by a fresh ``python -m fem_band.bench.workloads.kx --map`` process
    (``ranks`` > 1: under ``mpirun -n ranks``): the map, the CPU seconds (rank 0's)
    and wall seconds it reports for the map itself (interpreter start and imports
    excluded; meshes, forms and solves included), and why not."""
    pre: list[str] = []
    if ranks > 1:
        mpirun = _mpirun()
        if mpirun is None:
            return None, float("nan"), float("nan"), "no mpirun found"
        pre = [mpirun, "-n", str(ranks)]
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "map.npy"
        cmd = [*pre, sys.executable, "-m", "fem_band.bench.workloads.kx"]
        cmd += ["--map", str(n_k), str(n_H), "--cell-scale", repr(scale), "--out", str(out)]
        log(f"bench: kx map {n_k} x {n_H}, FEM, {ranks} rank(s) (subprocess)")
        r = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ))
        if r.returncode != 0 or not out.exists():
            tail = (r.stderr.strip().splitlines() or ["no output"])[-1]
            return (
                None,
                float("nan"),
                float("nan"),
                f"{' '.join(pre) or 'serial'} failed (status {r.returncode}: {tail})",
            )
        rep = json.loads(r.stdout.strip().splitlines()[-1])
        return np.load(out), float(rep["seconds"]), float(rep["wall"]), ""


def map_ratios(quick: bool, repeats: int, log: Log) -> list[Ratio]:
    """The (k_x, H) map: FEM vs Chebyshev k_x, and the FEM against the 60 s goal."""
    from fem_band.spectra import chebyshev_kx

    n = 8 if quick else 64
    ks, Hs = map_grid(n, n)
    sample = _sample(n, n)
    truth = {}
    for i, j in sample:
        w = chebyshev_kx.spectrum(_state("A", 0.5, float(Hs[j])), float(ks[i]), 2, N=TRUTH_N).values[0]
        truth[i, j] = complex(w.real, abs(w.imag))

    # serial and mpirun -n 2 each in a fresh process: the same command, so the same history
    # (in the bench's own process, after the point workloads, the serial map differed
    # from mpirun's by 3.3e-15 on 2026-12-21: see docs/kx.md)
    # the FEM's cells: the smallest scale of the k_x policy meeting TARGET on the sample
    def fem_sample(scale: float) -> float:
        return _worst(
            [
                abs(_column(Hs[j], np.array([ks[i]]), "fem", cells=map_cells(Hs[j], scale))[0] - truth[i, j])
                / abs(truth[i, j])
                for i, j in sample
            ]
        )

    # ... and whose whole k columns at the sample's gaps agree with the policy's (scale 1)
    # to AGREE: the sample alone let 0.5 through on 2026-12-21 (8 x 8: 4.3e-11 on the
    # sample, 1.5e-9 at H 67.1, k 2.52 with 8 cells, off the sample); agreement to TARGET
    # itself let 0.6 through with 1.0e-10 there (10 cells)
    gaps = sorted({j for _, j in sample})
    policy = {j: _column(Hs[j], ks, "fem", cells=map_cells(Hs[j], 1.0)) for j in gaps}

    def columns_agree(scale: float) -> bool:
        for j in gaps:
            w = _column(Hs[j], ks, "fem", cells=map_cells(Hs[j], scale))
            if not np.all(np.isfinite(w)) or _worst(list(np.abs(w - policy[j]) / np.abs(policy[j]))) > AGREE:
                return False
        return True

    scale = MAP_CELL_SCALES[-1]
    for cand in MAP_CELL_SCALES:
        if fem_sample(cand) <= TARGET and columns_agree(cand):
            scale = cand
            break
    log(f"bench: kx map, FEM cells {scale:g} x the k_x policy's (at least {MAP_MIN_CELLS})")
    W0, tf, _, why0 = _map_run(n, n, 1, log, scale)
    if W0 is None:
        raise RuntimeError(f"bench kx: the serial FEM map did not run: {why0}")
    W = W0

    def err(M: np.ndarray, cols: list[int] | None = None) -> float:
        """Largest relative error at the sample points; inf if any point of the map (of
        ``cols``) has no answer (a failed point is not an answer)."""
        rows = M if cols is None else M[cols]
        pts = [(i, j) for i, j in sample if cols is None or j in cols]
        if not pts or not np.all(np.isfinite(rows)):
            return float("inf")
        return _worst([abs(M[j, i] - truth[i, j]) / abs(truth[i, j]) for i, j in pts])

    ef = err(W)
    # the truth checked by the FEM at CHECK_CELLS (the routes share no code)
    check = _worst(
        [
            abs(_column(Hs[j], np.array([ks[i]]), "fem", cells=CHECK_CELLS)[0] - truth[i, j]) / abs(truth[i, j])
            for i, j in sample
        ]
    )
    # the peer's N: the smallest meeting TARGET on the sample and answering every k of the
    # two extreme gaps (the largest H needs the largest N)
    N, ec_sample = MAP_N[-1], float("inf")
    for cand in MAP_N:
        e = _worst(
            [
                abs(_column(Hs[j], np.array([ks[i]]), "chebyshev", N=cand)[0] - truth[i, j]) / abs(truth[i, j])
                for i, j in sample
            ]
        )
        ec_sample = e
        if e <= TARGET and all(np.all(np.isfinite(_column(Hs[j], ks, "chebyshev", N=cand))) for j in (0, n - 1)):
            N = cand
            break
    stride = 1 if quick else PEER_STRIDE
    cols = list(range(0, n, stride))
    log(f"bench: kx map, Chebyshev N {N} on {len(cols)} of {n} columns")
    C = np.full_like(W, np.nan)

    def peer_map() -> None:
        for j in cols:
            C[j] = _column(Hs[j], ks, "chebyshev", N=N)

    tc = cpu_median(peer_map)[0] * n / len(cols)
    ec = _worst([err(C, cols), ec_sample]) if stride > 1 else err(C)
    fails = int(np.count_nonzero(~np.isfinite(W))), int(np.count_nonzero(~np.isfinite(C[cols])))
    M2, _, t2, why = _map_run(n, n, 2, log, scale)
    same = M2 is not None and M2.shape == W.shape and M2.tobytes() == W.tobytes()
    if M2 is None:
        mpi_note = f"mpirun -n 2: not run ({why})"
    elif same:
        mpi_note = f"mpirun -n 2: bit-identical to the serial map ({t2:.1f} s wall)"
    else:
        diff = float(np.nanmax(np.abs(M2 - W))) if M2.shape == W.shape else float("nan")
        mpi_note = f"mpirun -n 2: DIFFERS from the serial map (max |Δω| {diff:.1e}; {t2:.1f} s wall)"
    name = f"kx map {n}x{n} A ν 0.5 (k ≤ 3, H 5–150)"
    truth_note = (
        f"leader at {len(sample)} grid points vs Chebyshev k_x N {TRUTH_N}; "
        f"FEM at {CHECK_CELLS} cells agrees to {check:.1e}"
    )
    scaled = "" if stride == 1 else f"; peer timed on {len(cols)} of {n} H columns and scaled by {n / len(cols):g}"
    fem_err = ef if (same or M2 is None) else float("inf")
    log(f"bench: {name}: FEM {tf:.1f} s ({ef:.1e}), Chebyshev N {N} {tc:.1f} s ({ec:.1e}); {mpi_note}")
    verdict = "met" if tf <= MAP_GOAL_SECONDS and n == 64 else "not met" if n == 64 else "quick map: not judged"
    return [
        _ratio(
            name,
            (tf, fem_err),
            (f"Chebyshev k_x N {N} map", tc, ec),
            truth_note,
            f"points without an answer: FEM {fails[0]}, Chebyshev {fails[1]}; CPU seconds; FEM serial (a fresh "
            f"process, its map's own CPU seconds) through dispatch.kx_column (one assembly per H, "
            f"every cost included; cells {scale:g} x the k_x policy's, at least {MAP_MIN_CELLS}, the smallest of "
            f"{MAP_CELL_SCALES} meeting {TARGET:.0e} on the sample and agreeing with the policy's cells to {AGREE:.0e} on "
            f"the sample gaps' whole columns){scaled}; absolute goal {MAP_GOAL_SECONDS:g} s for 64 x 64 serial: {verdict}; "
            f"{mpi_note}",
        ),
        _ratio(
            f"{name} vs the 60 s goal",
            (tf * (64 * 64) / (n * n), fem_err),
            ("the issue's goal: 64 x 64 in 60 s serial", MAP_GOAL_SECONDS, float("inf")),
            truth_note,
            ("measured at 64 x 64" if n == 64 else f"quick: the {n} x {n} map's time scaled by 4096/{n * n}")
            + f"; {mpi_note}",
        ),
    ]


def measure(quick: bool, repeats: int, log: Log) -> list[Ratio]:
    """The four docs/kx.md points, then the map."""
    out = [point_ratio(*p, quick=quick, repeats=repeats, log=log) for p in POINTS]
    return out + map_ratios(quick, repeats, log)


def _main(argv: list[str]) -> int:
    """``--map NK NH --out FILE``: the FEM map over COMM_WORLD's ranks, written by rank 0."""
    import argparse

    from fem_band.core.compat import MPI

    p = argparse.ArgumentParser(prog="python -m fem_band.bench.workloads.kx")
    p.add_argument("--map", nargs=2, type=int, required=True, metavar=("NK", "NH"))
    p.add_argument("--cell-scale", type=float, default=1.0, help="FEM cells: this x the k_x policy's (map_cells)")
    p.add_argument("--out", required=True)
    a = p.parse_args(argv)
    import fem_band.spectra.fem.kx  # noqa: F401  (the FEM stack's imports, outside the timing)

    comm = MPI.COMM_WORLD
    wall = time.perf_counter()
    cpu, W = cpu_median(lambda: fem_map(a.map[0], a.map[1], comm if comm.size > 1 else None, a.cell_scale))
    if comm.rank == 0 and W is not None:
        np.save(a.out, W)
        print(json.dumps({"seconds": cpu, "wall": time.perf_counter() - wall, "ranks": comm.size}))
    return 0


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))

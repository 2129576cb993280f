"""Workload ``scenes``: a cold-cache ``fem-band scene`` run at the default grid level,
this tree against the baseline commit, side by side (issue 20: "scene all in ≤ half
of today's time", measured on a representative subset).

Both sides run the same command, ``python -m fem_band scene NAME --out D --cache-dir
C --quiet`` with a new, empty scene cache C (cold: every point solved; the FFCx JIT
cache is shared and warm for both), as subprocesses of the same interpreter, one
after the other per repeat (fem, peer, fem, peer, …: the load of a shared machine
falls on both alike). The fem side has this package's tree first on PYTHONPATH, the
peer a ``git worktree add --detach`` of :data:`BASELINE` in a temporary directory
(removed afterwards). The time is the CPU time of the subprocesses (user + system,
``resource.getrusage(RUSAGE_CHILDREN)``: wall clock on a shared machine measures the
other jobs), the median of the repeats of each side; the wall times are in the note.

Errors, against the same truth: each scene's own accuracy record, the largest
relative deviation of its eigen-solver grids from the analytical route
(``accuracy.<grid>.max_rel_eigenvalue`` in the scene's JSON), the larger over the
scenes of the run. The largest relative deviation between the two runs' grids
(growth + i frequency, point by point) is in the note. Errors at or below the
scenes' target (1e-8) count as equal: that is what a scene promises.
"""

from __future__ import annotations

import json
import math
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from fem_band.bench.ratios import Log, Ratio

#: the commit the ratio is measured against (issue 20's "today")
BASELINE = "d10aa6d"
#: the scenes of a run: one phase diagram (quick), and a second model
QUICK_SCENES = ("phase-Bd",)
FULL_SCENES = ("phase-Bd", "fig5")
#: issue 20: a scene run in at most half the baseline's time
GOAL = 0.5
#: the scenes' own accuracy target (engine.ACCURACY_TARGET): below it errors are equal
ERROR_FLOOR = 1e-8
#: a subprocess that runs longer than this is stopped (a hang, not a verdict)
TIMEOUT_S = 3600


def repo_root() -> Path:
    """The git checkout this package is imported from (its parent directory)."""
    return Path(__file__).resolve().parents[3]


def baseline_tree(where: Path) -> Path:
    """A detached worktree of :data:`BASELINE` under ``where`` (git worktree add)."""
    tree = where / "baseline"
    subprocess.run(
        ["git", "-C", str(repo_root()), "worktree", "add", "--detach", "--quiet", str(tree), BASELINE],
        check=True,
        capture_output=True,
        text=True,
    )
    return tree


def remove_tree(tree: Path) -> None:
    subprocess.run(
        ["git", "-C", str(repo_root()), "worktree", "remove", "--force", str(tree)], capture_output=True, text=True
    )


def _children_cpu() -> float:
    """CPU seconds (user + system) of this process's finished children so far."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run_scenes(tree: Path, scenes: tuple[str, ...], work: Path) -> tuple[float, float, dict[str, Any]]:
    """CPU and wall seconds of one cold-cache run of ``scenes`` with ``tree`` first on the
    path, and {scene: (JSON record, NPZ arrays)}. Exit 0 and 3 (a scene that misses its
    target writes its files) both count as runs; anything else raises."""
    if work.exists():
        shutil.rmtree(work)
    out, cache = work / "out", work / "cache"
    env = dict(os.environ, PYTHONPATH=str(tree) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env.pop("FEM_BAND_CACHE", None)
    t = cpu = 0.0
    for name in scenes:
        argv = [sys.executable, "-m", "fem_band", "scene", name, "--out", str(out), "--cache-dir", str(cache)]
        t0, c0 = time.perf_counter(), _children_cpu()
        r = subprocess.run([*argv, "--quiet"], env=env, capture_output=True, text=True, timeout=TIMEOUT_S, cwd=tree)
        t += time.perf_counter() - t0
        cpu += _children_cpu() - c0
        if r.returncode not in (0, 3):
            last = r.stderr.strip().splitlines()[-1] if r.stderr.strip() else f"exit {r.returncode}"
            raise RuntimeError(f"scene {name} on {tree}: {last}")
    got = {}
    for name in scenes:
        rec = json.loads((out / f"{name}.json").read_text())
        with np.load(out / f"{name}.npz") as z:
            got[name] = (rec, {k: z[k] for k in z.files})
    return cpu, t, got


def own_error(got: dict[str, Any]) -> float:
    """The largest deviation from the analytical route over the scenes' grids."""
    errs = [
        float(a["max_rel_eigenvalue"])
        for rec, _ in got.values()
        for a in (rec.get("accuracy") or {}).values()
        if a.get("max_rel_eigenvalue") is not None
    ]
    return max(errs) if errs else math.nan


def run_deviation(a: dict[str, Any], b: dict[str, Any]) -> float:
    """The largest relative deviation between two runs' grids (growth + i frequency)."""
    worst = 0.0
    for name, (_, x) in a.items():
        y = b[name][1]
        for k in x:
            if not k.endswith("__growth") or k not in y:
                continue
            grid = k[: -len("__growth")]
            wa = x[k] + 1j * x[grid + "__frequency"]
            wb = y[k] + 1j * y[grid + "__frequency"]
            ok = np.isfinite(wa) & np.isfinite(wb)
            if ok.any():
                scale = np.maximum(np.abs(wb[ok]), 1e-300)
                worst = max(worst, float(np.max(np.abs(wa[ok] - wb[ok]) / scale)))
    return worst


def measure(quick: bool, repeats: int, log: Log) -> list[Ratio]:
    scenes = QUICK_SCENES if quick else FULL_SCENES
    with tempfile.TemporaryDirectory(prefix="fem_band_scenes_bench_") as d:
        where = Path(d)
        peer_tree = baseline_tree(where)
        try:
            fem_t, peer_t, fem_w, peer_w = [], [], [], []
            fem_got: dict[str, Any] = {}
            peer_got: dict[str, Any] = {}
            for r in range(max(1, repeats)):
                log(f"bench: scenes {', '.join(scenes)} (cold cache), this tree, repeat {r + 1}")
                c, t, fem_got = run_scenes(repo_root(), scenes, where / "fem")
                fem_t.append(c)
                fem_w.append(t)
                log(f"bench: scenes {', '.join(scenes)} (cold cache), baseline {BASELINE}, repeat {r + 1}")
                c, t, peer_got = run_scenes(peer_tree, scenes, where / "peer")
                peer_t.append(c)
                peer_w.append(t)
        finally:
            remove_tree(peer_tree)
    between = run_deviation(fem_got, peer_got)
    return [
        Ratio(
            workload=f"scenes {'+'.join(scenes)} (default level, cold cache)",
            fem_seconds=statistics.median(fem_t),
            fem_error=own_error(fem_got),
            peer=f"the same scenes on {BASELINE}",
            peer_seconds=statistics.median(peer_t),
            peer_error=own_error(peer_got),
            goal=GOAL,
            error_floor=ERROR_FLOOR,
            truth="each run's own accuracy record: largest relative deviation of its grids from the analytical route",
            note=f"largest relative deviation between the two runs' grids {between:.1e}; "
            f"CPU {', '.join(f'{x:.1f}' for x in fem_t)} s vs {', '.join(f'{x:.1f}' for x in peer_t)} s (median); "
            f"wall {', '.join(f'{x:.1f}' for x in fem_w)} s vs {', '.join(f'{x:.1f}' for x in peer_w)} s",
        )
    ]


__all__ = ["BASELINE", "FULL_SCENES", "QUICK_SCENES", "measure", "own_error", "run_deviation", "run_scenes"]

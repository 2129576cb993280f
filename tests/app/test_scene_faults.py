"""Fault tests of the scene cache and of the output places (issue 12, items 6, 7, 10).

* a damaged cache entry (truncated, bit-flipped, not a zip, content changed
  behind a stale digest) is a miss: said once on stderr, recomputed, rewritten;
* concurrent writers of one entry never leave a reader a damaged file;
* a cache directory that cannot be written warns once and the render goes on;
* an output place that cannot be written is exit 2 naming the parameter,
  before any computation;
* a scene that misses its accuracy target exits 3 with one line on stderr.

These run as root here, where chmod does not stop a write: unwritable places
are made with a regular file where a directory is expected, and "read-only"
(EACCES/EROFS) is simulated by making the temporary-file call fail.
"""

from __future__ import annotations

import errno
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from fem_band.app.cli.main import main
from fem_band.app.cli.scenes import verdict
from fem_band.app.scenes.cache import STATS, Cache, content_digest
from fem_band.core.errors import InputError

KEY = "ab" * 32
DATA = {"x": np.linspace(0.0, 1.0, 2000), "n": np.arange(7), "s": np.asarray(["uniform", "n=1"])}


def _entry(tmp: Path) -> tuple[Cache, Path, list[str]]:
    said: list[str] = []
    c = Cache(tmp, warn=said.append)
    assert c.save("q", "A", KEY, DATA)
    return c, c.path("q", "A", KEY), said


def _same(a: dict, b: dict) -> bool:
    return sorted(a) == sorted(b) and all(np.array_equal(a[k], b[k]) for k in a)


def test_entry_round_trip_carries_a_content_digest(tmp_path):
    c, p, said = _entry(tmp_path)
    assert _same(c.load("q", "A", KEY), DATA) and said == []
    with np.load(p) as z:
        assert str(z["__digest__"]) == content_digest(KEY, DATA)
    # the digest covers names, dtypes and bytes: each change gives another digest
    assert content_digest(KEY, {**DATA, "n": DATA["n"].astype(float)}) != content_digest(KEY, DATA)
    assert content_digest(KEY, {"y": DATA["x"], "n": DATA["n"], "s": DATA["s"]}) != content_digest(KEY, DATA)
    assert not list(tmp_path.glob("*.tmp")) and not list(tmp_path.glob(".*"))  # no temporary left


def _truncate(p: Path) -> None:
    b = p.read_bytes()
    p.write_bytes(b[: len(b) // 2])


def _flip(p: Path) -> None:
    b = bytearray(p.read_bytes())
    b[len(b) // 3] ^= 0x10  # inside the stored float array
    p.write_bytes(bytes(b))


def _garbage(p: Path) -> None:
    p.write_bytes(b"not a zip file at all")


def _empty(p: Path) -> None:
    p.write_bytes(b"")


def _stale_digest(p: Path) -> None:
    """A well-formed npz whose content changed but whose digest did not."""
    with np.load(p) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["x"] = arrays["x"].copy()
    arrays["x"][5] += 1e-12
    with open(p, "wb") as fh:
        np.savez(fh, **arrays)


def _no_digest(p: Path) -> None:
    """An entry written by the previous engine (key, no digest)."""
    with open(p, "wb") as fh:
        np.savez(fh, __key__=np.array(KEY), **DATA)


@pytest.mark.parametrize("damage", [_truncate, _flip, _garbage, _empty, _stale_digest, _no_digest])
def test_damaged_entry_is_a_miss_said_once_and_removed(tmp_path, damage):
    c, p, said = _entry(tmp_path)
    damage(p)
    before = STATS["damaged"]
    assert c.load("q", "A", KEY) is None
    assert STATS["damaged"] == before + 1
    assert len(said) == 1 and "damaged" in said[0] and str(p) in said[0]
    assert not p.exists()
    # rewritten, it is good again; a second damaged entry is not said again (once per cache)
    assert c.save("q", "A", KEY, DATA) and _same(c.load("q", "A", KEY), DATA)
    damage(p)
    assert c.load("q", "A", KEY) is None and len(said) == 1


@pytest.mark.parametrize("damage", [_truncate, _flip])
def test_scene_fig1_recovers_from_a_damaged_entry(tmp_path, damage, capsys):
    """`fem-band scene fig1` after its cache entry was damaged: exit 0, one warning
    line, the same arrays as the first render, and a good entry again."""
    cache = tmp_path / "cache"
    argv = ["scene", "fig1", "--resolution", "coarse", "--method", "analytic", "--quiet", "--cache-dir", str(cache)]
    assert main(argv + ["--out", str(tmp_path / "a")]) == 0
    entries = sorted(cache.glob("*.npz"))
    assert entries
    for p in entries:
        damage(p)
    capsys.readouterr()
    assert main(argv + ["--out", str(tmp_path / "b")]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "damaged" in err[0] and "Traceback" not in err[0]
    a, b = np.load(tmp_path / "a" / "fig1.npz"), np.load(tmp_path / "b" / "fig1.npz")
    assert sorted(a.files) == sorted(b.files)
    assert all(np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f") for k in a.files)
    assert main(argv + ["--out", str(tmp_path / "c")]) == 0  # served from the rewritten entries
    assert capsys.readouterr().err == ""
    import json

    rec = json.loads((tmp_path / "c" / "fig1.json").read_text())
    assert rec["cache"]["misses"] == 0 and rec["cache"]["hits"] > 0


_WRITER = """
import os, sys, numpy as np
from fem_band.app.scenes.cache import Cache
c = Cache(sys.argv[1])
x = np.full(200000, float(sys.argv[2]))
for i in range(int(sys.argv[3])):  # until the reader has seen enough (a bound, not a clock)
    assert c.save("q", "A", "cd" * 32, {"x": x, "i": np.asarray(i)})
    if os.path.exists(sys.argv[4]):
        break
"""


def test_concurrent_writers_never_leave_a_damaged_entry(tmp_path):
    """Two processes rewrite one entry while this one reads it: every read is a miss
    (not yet written) or a whole entry of one writer, never a damaged one. The
    writers go on until this reader has seen both of them (a stop file), so the
    reads overlap the writes however the machine schedules them."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    cache, stop = tmp_path / "cache", tmp_path / "stop"
    procs = [
        subprocess.Popen([sys.executable, "-c", _WRITER, str(cache), str(v), "100000", str(stop)], env=env)
        for v in (1.0, 2.0)
    ]
    said: list[str] = []
    c = Cache(cache, warn=said.append)
    seen = set()
    reads_after = 0
    while any(p.poll() is None for p in procs):
        d = c.load("q", "A", "cd" * 32)
        if d is not None:
            u = np.unique(d["x"])
            assert u.size == 1 and u[0] in (1.0, 2.0)
            seen.add(float(u[0]))
        if seen == {1.0, 2.0}:
            reads_after += 1
            if reads_after >= 20:  # twenty more reads while both still write, then stop them
                stop.touch()
    assert [p.returncode for p in procs] == [0, 0]
    assert said == [], said
    assert c.load("q", "A", "cd" * 32) is not None
    assert not [f for f in cache.iterdir() if f.suffix != ".npz"]  # no temporaries left behind
    assert seen == {1.0, 2.0}  # the reader did see both writers' entries while they were being replaced


def test_two_processes_render_the_same_scene(tmp_path):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    base = [sys.executable, "-m", "fem_band", "scene", "fig9", "--method", "analytic", "--quiet"]
    base += ["--resolution", "coarse", "--cache-dir", str(tmp_path / "cache")]
    procs = [
        subprocess.Popen(base + ["--out", str(tmp_path / t)], env=env, stderr=subprocess.PIPE, text=True)
        for t in ("a", "b")
    ]
    errs = [p.communicate(timeout=300)[1] for p in procs]
    assert [p.returncode for p in procs] == [0, 0] and errs == ["", ""], errs
    said: list[str] = []
    c = Cache(tmp_path / "cache", warn=said.append)
    for p in (tmp_path / "cache").glob("*.npz"):
        quantity, model = p.stem.split("-")[:2]
        with np.load(p) as z:
            key = str(z["__key__"])
        assert c.load(quantity, model, key) is not None
    assert said == []


# ------------------------------------------------------------------ unwritable places
@pytest.fixture
def a_file(tmp_path) -> Path:
    f = tmp_path / "file.txt"
    f.write_text("a regular file\n")
    return f


def test_cache_dir_that_cannot_be_created_warns_once_and_the_render_goes_on(tmp_path, a_file, capsys):
    for cache_dir in (a_file / "sub", a_file):  # under a file; a file in its place
        out = tmp_path / f"out-{cache_dir.name}"
        argv = ["scene", "fig8", "--resolution", "coarse", "--quiet", "--cache-dir", str(cache_dir)]
        assert main(argv + ["--out", str(out)]) == 0
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "cache directory" in err[0] and "not writable" in err[0], err
        assert (out / "fig8.png").stat().st_size > 0
    assert a_file.read_text() == "a regular file\n"


def test_read_only_cache_dir_warns_and_goes_on(tmp_path, monkeypatch):
    """Read-only simulated (root ignores chmod): creating the temporary file fails with EROFS."""

    def refuse(*a, **k):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS))

    said: list[str] = []
    c = Cache(tmp_path / "ro", warn=said.append)
    monkeypatch.setattr(tempfile, "mkstemp", refuse)
    assert c.save("q", "A", KEY, DATA) is False and c.save("q", "A", KEY, DATA) is False
    assert len(said) == 1 and "read-only" in said[0].lower() and not c.writable
    assert c.load("q", "A", KEY) is None


@pytest.mark.parametrize("where", ["under-file", "is-file"])
def test_scene_out_unwritable_is_exit_2_before_computing(tmp_path, a_file, where, capsys):
    out = a_file / "sub" if where == "under-file" else a_file
    cache = tmp_path / "cache"
    code = main(["scene", "fig2a", "--resolution", "coarse", "--out", str(out), "--cache-dir", str(cache)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--out" in err[0] and "Traceback" not in err[0], err
    assert not cache.exists()  # nothing was computed (no cache entry written)


def test_read_only_out_is_exit_2(tmp_path, monkeypatch, capsys):
    """Read-only --out simulated: the probe file cannot be created (EACCES)."""

    def refuse(*a, **k):
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES))

    monkeypatch.setattr(tempfile, "mkstemp", refuse)
    code = main(["scene", "fig8", "--out", str(tmp_path / "ro"), "--no-cache"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--out" in err[0] and "Permission denied" in err[0], err


def test_band_out_unwritable_is_exit_2_before_computing_and_no_json(tmp_path, a_file, monkeypatch, capsys):
    if not _have_fem():
        pytest.skip("dolfinx/petsc4py/slepc4py not importable")
    import fem_band.banded.api as api

    def never(*a, **k):
        raise AssertionError("computed before checking --out")

    monkeypatch.setattr(api, "banded_state", never)
    for out in (a_file / "sub" / "p", f"{tmp_path}/"):  # under a file; a directory, not a prefix
        code = main(["band", "--model", "A", "--nu", "0.5", "--H", "50", "--out", str(out), "--json"])
        cap = capsys.readouterr()
        err = cap.err.strip().splitlines()
        assert code == 2 and cap.out == "" and len(err) == 1 and "--out" in err[0], (code, cap)
    (tmp_path / "q.csv").mkdir()  # a directory where a profile file goes
    code = main(["band", "--model", "A", "--nu", "0.5", "--H", "50", "--out", str(tmp_path / "q"), "--json"])
    cap = capsys.readouterr()
    assert code == 2 and cap.out == "" and "q.csv" in cap.err


def test_writable_dir_names_the_parameter(tmp_path, a_file):
    from fem_band.app.output import writable_dir

    assert writable_dir(tmp_path / "new" / "deep", "--out").is_dir()
    for bad in (a_file, a_file / "x"):
        with pytest.raises(InputError, match="--out"):
            writable_dir(bad, "--out")


# ------------------------------------------------------------------ untrustworthy scenes
def _have_fem() -> bool:
    try:
        import fem_band.core.compat  # noqa: F401
    except ImportError:
        return False
    return True


@pytest.mark.skipif(not _have_fem(), reason="dolfinx/petsc4py/slepc4py not importable")
def test_scene_missing_its_target_exits_3_and_says_so(tmp_path, capsys):
    """Issue 12 #10: fig2a on one cell of degree 2 is off by O(1e3): exit 3, one line."""
    argv = ["scene", "fig2a", "--resolution", "coarse", "--cells", "1", "--degree", "2", "--quiet"]
    code = main(argv + ["--out", str(tmp_path / "o"), "--cache-dir", str(tmp_path / "c")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 3 and len(err) == 1, err
    assert "fig2a misses its accuracy target" in err[0] and "points flagged" in err[0]
    assert (tmp_path / "o" / "fig2a.json").exists()  # the files are written, the status says not to trust them


def test_verdict_lines():
    ok = {"scene": "s", "accuracy": {"grid": {"points": 10, "meets_target": True, "target_rel": 1e-8}}}
    assert verdict(ok) == ("", False)
    flagged = {
        "scene": "fig1",
        "accuracy": {"grid": {"points": 840, "meets_target": True, "flagged_points": 3, "failed_points": 0}},
    }
    line, bad = verdict(flagged)
    assert (
        not bad
        and line == "fem-band: scene fig1 meets its accuracy target, but grid: 3 of 840 points flagged by the solver"
    )
    missed = {
        "scene": "fig2a",
        "accuracy": {
            "line": {
                "points": 24,
                "meets_target": False,
                "max_rel_eigenvalue": 5252.0,
                "target_rel": 1e-8,
                "flagged_points": 24,
                "failed_points": 0,
            },
            "check:x": {"points": 3, "max_abs_growth": 1e-12},  # neutral checks carry no target
        },
    }
    line, bad = verdict(missed)
    assert bad and "5.25e+03 > target 1e-08" in line and "24 of 24 points flagged" in line
    assert len(line.splitlines()) == 1


def test_verdict_counts_unresolved_banded_states():
    rec = {
        "scene": "bands-B",
        "accuracy": {},
        "key_numbers": {"branch n=1": {"states": 30, "unresolved_states": 4}, "branch n=2,+": {"states": 9}},
    }
    line, bad = verdict(rec)
    assert not bad and line == "fem-band: scene bands-B note: branch n=1: 4 of 30 states not resolved to 1e-9 in beta_d"
    line, bad = verdict({"scene": "fig11", "key_numbers": {"resolved": [True, False, True]}})
    assert not bad and "1 of 3 states not resolved" in line
    assert verdict({"scene": "fig11", "key_numbers": {"resolved": [True, True]}}) == ("", False)


# ------------------------------------------------------------------ a failing point under MPI
_FAILING = """
import sys
from dataclasses import dataclass
import numpy as np
from fem_band.app.scenes.cache import Cache
from fem_band.app.scenes.engine import Context, compute
from fem_band.app.scenes.requests import Request
from fem_band.app.scenes.parallel import world
from fem_band.core.errors import ConvergenceError

@dataclass(frozen=True)
class Failing(Request):
    quantity = "failing"
    def points(self, ctx):
        return 4
    def solve_point(self, i, ctx):
        if i == 3:
            raise ConvergenceError("point 3 did not converge")
        return float(i)
    def assemble(self, results, ctx):
        return {"x": np.asarray(results)}

comm = world(need_fem=False)
ctx = Context(method="analytic", comm=comm, cache=Cache(enabled=False), progress=False)
try:
    compute(Failing("A"), ctx)
    said = "returned"
except ConvergenceError as exc:
    said = f"raised {exc}"
with open(f"{sys.argv[1]}/rank{comm.rank}", "w") as fh:  # one file per rank: stdout lines interleave
    fh.write(said)
"""


def test_a_failing_point_stops_every_rank_with_its_error(tmp_path):
    """Point 3 (rank 1 of 2) fails: both ranks raise the same ConvergenceError
    (before, rank 0 would wait in the gather forever); serially the same."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    mpirun = Path(sys.executable).parent / "mpirun"
    runs = {1: [sys.executable, "-c", _FAILING]}
    if mpirun.exists():
        runs[2] = [str(mpirun), "-n", "2", sys.executable, "-c", _FAILING]
    for ranks, cmd in runs.items():
        d = tmp_path / f"n{ranks}"
        d.mkdir()
        r = subprocess.run(cmd + [str(d)], env=env, capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
        said = {f.name: f.read_text() for f in d.iterdir()}
        assert said == {f"rank{k}": "raised point 3 did not converge" for k in range(ranks)}, said


def test_write_profile_that_fails_late_is_an_input_error(a_file):
    """The place went bad after the up-front check: still exit 2 (InputError), no traceback."""
    from fem_band.app.output import COLUMNS, write_profile

    prof = {k: np.linspace(0.0, 1.0, 5) for k in COLUMNS}
    with pytest.raises(InputError, match="--out"):
        write_profile(a_file / "p", prof)

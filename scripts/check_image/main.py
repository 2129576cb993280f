"""The check: the base root (cached), an overlay with the project steps, the tests and the CMD run in it."""

from __future__ import annotations

import argparse
import fcntl
import os
import shlex
import shutil
import signal
import sys
import time
from pathlib import Path

from . import __doc__ as _PACKAGE_DOC
from .build import build_base, prune
from .errors import CheckError
from .host import kill_processes_in, log, unmount_all
from .recipe import BuildState, Recipe
from .root import Root, run_host
from .settings import MPI_CHECK

#: The build context: the repository this checker is part of (scripts/check_image/main.py).
REPOSITORY = Path(__file__).resolve().parents[2]


class Interrupted(KeyboardInterrupt):
    """SIGTERM/SIGHUP turned into an exception, so the clean-up still runs."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"signal {signum}")
        self.signum = signum


def _raise_on_signal(signum, _frame):
    raise Interrupted(signum)


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(
        description=_PACKAGE_DOC.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--rebuild", action="store_true", help="ignore a cached base root")
    ap.add_argument("--keep", action="store_true", help="keep this run's overlay (upper dir)")
    ap.add_argument("--run-cmd", action="store_true", help="also run the image's CMD (the main job)")
    ap.add_argument("--no-tests", action="store_true", help="skip the command (default scripts/run-tests)")
    ap.add_argument("--shell", action="store_true", help="open bash in the root as the image user")
    ap.add_argument("command", nargs="*", help="command as for `docker run IMAGE ...`")
    opts = ap.parse_args(argv)

    if os.geteuid() != 0:
        print("check-image: needs root (debootstrap, chroot, mount)", file=sys.stderr)
        return 2
    for s in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(s, _raise_on_signal)

    context = REPOSITORY
    recipe = Recipe(context, context / "Dockerfile")
    cache = Path(os.environ.get("FEM_BAND_IMAGE_CACHE", "/var/cache/fem_band-image"))
    cache.mkdir(parents=True, exist_ok=True)
    timings: list[tuple[str, float]] = []
    t_all = time.monotonic()
    lock = open(cache / "lock", "w")
    log(f"waiting for the lock on {cache}") if _locked(lock) else None
    fcntl.flock(lock, fcntl.LOCK_EX)

    run_dir = cache / f"run-{os.getpid()}"
    root: Root | None = None
    rc = 1
    try:
        # Mounts left by a run that was killed outright (SIGKILL, power loss).
        for stale in cache.glob("run-*"):
            kill_processes_in(stale / "merged")
            unmount_all(stale)
            shutil.rmtree(stale, ignore_errors=True)
        t0 = time.monotonic()
        key = recipe.base_key()
        base = cache / key
        if opts.rebuild and base.exists():
            unmount_all(base)
            shutil.rmtree(base)
        if (base / "root").is_dir():
            log(f"base root {key} is cached at {base}: replaying only the project steps")
            os.utime(base)
        else:
            log(f"building base root {key} (steps 1..{recipe.split} of the Dockerfile)")
            t0 = time.monotonic()
            build_base(recipe, cache, key, timings)
            timings.append(("base root in all", time.monotonic() - t0))
        prune(cache, {key})
        timings.append(("cache key and look-up", time.monotonic() - t0))

        # The container: an overlay on the cached base, like a Docker layer.
        for sub in ("upper", "work", "merged"):
            (run_dir / sub).mkdir(parents=True)
        run_host(
            [
                "mount",
                "-t",
                "overlay",
                "overlay",
                "-o",
                f"lowerdir={base / 'root'},upperdir={run_dir / 'upper'},workdir={run_dir / 'work'}",
                str(run_dir / "merged"),
            ]
        )
        root = Root(run_dir / "merged")
        root.mount()
        state = BuildState()
        recipe.replay(recipe.instructions[: recipe.split], state, None, timings)
        t0 = time.monotonic()
        recipe.replay(recipe.instructions[recipe.split :], state, root, timings)
        timings.append(("project steps", time.monotonic() - t0))
        if state.user in ("root", "0") or state.user.startswith(("root:", "0:")):
            raise CheckError("the image runs as root: add a USER with a non-root user")

        failures = []
        # MPI as the image user: two ranks must see a world of size 2.
        t0 = time.monotonic()
        # Rank 0 alone prints (the ranks' lines would interleave): size and the
        # sum of one per rank, which a real 2-process world makes "2 2".
        p = root.run(
            ["mpirun", "-n", "2", "python3", "-c", MPI_CHECK],
            user=state.user,
            workdir=state.workdir,
            env=state.env,
            check=False,
            capture=True,
        )
        lines = p.stdout.split()
        log(f"mpirun -n 2 as {state.user}: exit {p.returncode}, printed {lines}")
        timings.append(("mpirun -n 2 check", time.monotonic() - t0))
        if p.stderr.strip():
            sys.stderr.write(p.stderr[-3000:])
        if p.returncode != 0 or lines != ["2", "2"]:
            failures.append("mpirun -n 2")

        if opts.shell:
            root.run(["bash"], user=state.user, workdir=state.workdir, env=state.env, check=False)
        if not opts.no_tests:
            command = opts.command or ["scripts/run-tests"]
            argv_run = (state.entrypoint or []) + command
            log(f"running {shlex.join(command)} as {state.user} in {state.workdir}")
            t0 = time.monotonic()
            p = root.run(argv_run, user=state.user, workdir=state.workdir, env=state.env, check=False)
            timings.append((shlex.join(command), time.monotonic() - t0))
            if p.returncode != 0:
                failures.append(f"{shlex.join(command)} (exit {p.returncode})")
        if opts.run_cmd:
            if not state.cmd:
                raise CheckError("the Dockerfile has no CMD")
            argv_run = (state.entrypoint or []) + state.cmd
            log(f"running the CMD {shlex.join(state.cmd)}")
            t0 = time.monotonic()
            p = root.run(argv_run, user=state.user, workdir=state.workdir, env=state.env, check=False)
            timings.append(("CMD " + shlex.join(state.cmd), time.monotonic() - t0))
            if p.returncode != 0:
                failures.append(f"CMD {shlex.join(state.cmd)} (exit {p.returncode})")
        rc = 1 if failures else 0
        if failures:
            log("FAILED: " + "; ".join(failures))
    except CheckError as exc:
        log(f"FAILED: {exc}")
        rc = 1
    except KeyboardInterrupt as exc:
        log(f"interrupted ({exc or 'SIGINT'})")
        rc = 128 + getattr(exc, "signum", signal.SIGINT)
    finally:
        t0 = time.monotonic()
        if root is not None:
            root.unmount()
        unmount_all(run_dir)
        if run_dir.exists() and not opts.keep:
            shutil.rmtree(run_dir, ignore_errors=True)
        elif run_dir.exists():
            log(f"kept this run's layer at {run_dir / 'upper'}")
        timings.append(("unmount and clean up", time.monotonic() - t0))
        timings.append(("total", time.monotonic() - t_all))
        for name, sec in timings:
            log(f"time  {sec:8.1f} s  {name}")
        lock.close()
    log("OK" if rc == 0 else f"exit {rc}")
    return rc


def _locked(lock) -> bool:
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    fcntl.flock(lock, fcntl.LOCK_UN)
    return False

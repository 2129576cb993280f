"""The base root: apt sources, debootstrap and the base steps into the layer cache, pruning old roots."""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
from pathlib import Path

from .errors import CheckError
from .host import ensure_debootstrap, host_debian_uris, log, unmount_all
from .recipe import BuildState, Recipe
from .root import Root


def write_apt_sources(root: Path, suite: str, mirror: str, security: str | None) -> None:
    """The deb822 sources of Debian's official image, with the host's mirror."""
    text = (
        f"Types: deb\nURIs: {mirror}\nSuites: {suite} {suite}-updates\nComponents: main\n"
        "Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg\n"
    )
    if security and suite not in ("sid", "unstable"):
        text += (
            f"\nTypes: deb\nURIs: {security}\nSuites: {suite}-security\nComponents: main\n"
            "Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg\n"
        )
    d = root / "etc/apt/sources.list.d"
    d.mkdir(parents=True, exist_ok=True)
    (d / "debian.sources").write_text(text)
    old = root / "etc/apt/sources.list"
    if old.exists():
        old.unlink()


def build_base(recipe: Recipe, cache: Path, key: str, timings: list[tuple[str, float]]) -> Path:
    """Debootstrap and replay the base steps into cache/key/root (atomically)."""
    final = cache / key
    staging = cache / f"{key}.tmp"
    if staging.exists():
        unmount_all(staging)
        shutil.rmtree(staging)
    staging.mkdir(parents=True)
    rootdir = staging / "root"
    state = BuildState()
    recipe.replay(recipe.instructions[:1], state, None, timings)
    if state.suite is None:
        raise CheckError("the Dockerfile does not begin with FROM debian:<suite>")
    mirror, security = host_debian_uris()
    ensure_debootstrap()
    log(f"debootstrap --variant=minbase {state.suite} from the host's mirror {mirror}")
    t0 = time.monotonic()
    logf = staging / "debootstrap.log"
    with open(logf, "w") as fh:
        rc = subprocess.run(
            ["debootstrap", "--variant=minbase", state.suite, str(rootdir), mirror], stdout=fh, stderr=subprocess.STDOUT
        ).returncode
    unmount_all(staging)  # debootstrap leaves mounts behind when it fails
    if rc != 0:
        sys.stderr.write(logf.read_text()[-4000:])
        raise CheckError(f"debootstrap failed ({rc}); log: {logf}")
    timings.append(("debootstrap", time.monotonic() - t0))
    write_apt_sources(rootdir, state.suite, mirror, security)
    root = Root(rootdir)
    try:
        root.mount()
        steps_log = staging / "steps.log"
        log(f"base steps' output: {final / steps_log.name}")
        recipe.replay(recipe.instructions[1 : recipe.split], state, root, timings, steps_log)
    finally:
        root.unmount()
    for name in ("resolv.conf", "hosts"):
        (rootdir / "etc" / name).unlink(missing_ok=True)
    (staging / "key.txt").write_text(f"{key}\n{recipe.dockerfile}\n")
    staging.rename(final)
    return final


def prune(cache: Path, keep: set[str]) -> None:
    """Keep the two newest base roots (and the one in use), delete older ones."""
    bases = sorted(
        (
            p
            for p in cache.iterdir()
            if p.is_dir() and (p / "root").is_dir() and not p.name.endswith(".tmp") and not p.name.startswith("run-")
        ),
        key=lambda p: p.stat().st_mtime,
        reverse=True,
    )
    for p in bases[2:]:
        if p.name not in keep:
            log(f"removing old base root {p}")
            unmount_all(p)
            shutil.rmtree(p, ignore_errors=True)

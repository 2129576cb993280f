"""Host helpers: log lines, the host's Debian mirror, debootstrap, mounts and processes under a root."""

from __future__ import annotations

import glob
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

from .errors import CheckError
from .settings import DEBIAN_SUITES


def log(msg: str) -> None:
    print(f"check-image: {msg}", file=sys.stderr, flush=True)


def host_debian_uris(files: list[str] | None = None) -> tuple[str, str | None]:
    """(main mirror URI, security URI or None) named by the host's apt sources.

    Only entries for a Debian suite count (a third-party repository on the host
    is skipped); $FEM_BAND_DEBIAN_MIRROR / _SECURITY_MIRROR override.
    """
    env_main = os.environ.get("FEM_BAND_DEBIAN_MIRROR")
    env_sec = os.environ.get("FEM_BAND_DEBIAN_SECURITY_MIRROR")
    entries: list[tuple[str, list[str]]] = []  # (uri, suites)
    if files is None:
        files = ["/etc/apt/sources.list"] + sorted(glob.glob("/etc/apt/sources.list.d/*"))
    for f in files:
        try:
            text = Path(f).read_text()
        except OSError:
            continue
        if f.endswith(".sources"):
            for stanza in re.split(r"\n\s*\n", text):
                fields: dict[str, str] = {}
                for line in stanza.splitlines():
                    if line.startswith("#") or ":" not in line:
                        continue
                    k, _, v = line.partition(":")
                    fields[k.strip().lower()] = v.strip()
                if "deb" in fields.get("types", "").split() and fields.get("enabled", "yes") != "no":
                    for uri in fields.get("uris", "").split():
                        entries.append((uri, fields.get("suites", "").split()))
        elif f.endswith(".list"):
            for line in text.splitlines():
                line = re.sub(r"\[[^\]]*\]", " ", line.split("#", 1)[0]).split()
                if len(line) >= 3 and line[0] == "deb":
                    entries.append((line[1], [line[2]]))
    main = sec = None
    for uri, suites in entries:
        base = {s.split("-")[0].split("/")[0] for s in suites}
        if not base & DEBIAN_SUITES:
            continue
        if uri.rstrip("/").endswith("-security") or any("security" in s for s in suites):
            sec = sec or uri
        else:
            main = main or uri
    main = env_main or main
    sec = env_sec or sec
    if not main:
        raise CheckError("no Debian mirror in the host's apt sources; set FEM_BAND_DEBIAN_MIRROR")
    return main, sec


def ensure_debootstrap() -> None:
    if shutil.which("debootstrap"):
        return
    log("installing debootstrap with apt-get")
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    subprocess.run(["apt-get", "update", "-qq"], check=True, env=env)
    subprocess.run(["apt-get", "install", "-y", "-qq", "debootstrap"], check=True, env=env)


def mounts_under(path: Path) -> list[str]:
    """Mount points at or below path, deepest first (from /proc/self/mountinfo)."""
    prefix = str(path.resolve())
    found = []
    with open("/proc/self/mountinfo") as fh:
        for line in fh:
            mp = line.split()[4].encode().decode("unicode_escape")
            if mp == prefix or mp.startswith(prefix + "/"):
                found.append(mp)
    return sorted(found, key=lambda p: p.count("/"), reverse=True)


def unmount_all(path: Path) -> None:
    """Undo every mount below path (lazily if busy)."""
    for _ in range(3):
        mps = mounts_under(path)
        if not mps:
            return
        for mp in mps:
            if subprocess.run(["umount", mp], stderr=subprocess.DEVNULL).returncode != 0:
                subprocess.run(["umount", "-l", mp], stderr=subprocess.DEVNULL)
    left = mounts_under(path)
    if left:
        log(f"WARNING: could not unmount {left}")


def kill_processes_in(root: Path) -> None:
    """End processes this check started inside root (chroot'ed there), by pid."""
    target = str(root.resolve())
    for _ in range(2):
        pids = []
        for d in glob.glob("/proc/[0-9]*"):
            try:
                r = os.readlink(f"{d}/root")
            except OSError:
                continue
            if r == target or r.startswith(target + "/"):
                pids.append(int(os.path.basename(d)))
        if not pids:
            return
        for pid in pids:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        time.sleep(0.5)

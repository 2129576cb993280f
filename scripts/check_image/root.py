"""The root: a Debian root folder with the kernel file systems a container has; running commands in it."""

from __future__ import annotations

import os
import shlex
import shutil
import stat
import subprocess
import sys
from pathlib import Path

from .errors import CheckError
from .host import kill_processes_in, unmount_all
from .settings import DEFAULT_PATH, PASS_THROUGH_ENV


class Root:
    """A Debian root folder with the kernel file systems a container has."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.mounted = False

    def mount(self) -> None:
        p = self.path
        for sub in ("proc", "sys", "dev", "dev/pts", "dev/shm", "tmp"):
            (p / sub).mkdir(parents=True, exist_ok=True)
        self.mounted = True  # from here on, unmount_all cleans up
        run_host(["mount", "-t", "proc", "proc", str(p / "proc")])
        run_host(["mount", "-t", "sysfs", "-o", "ro,nosuid,nodev,noexec", "sysfs", str(p / "sys")])
        # A private /dev like a container's: tmpfs with the usual nodes.
        run_host(["mount", "-t", "tmpfs", "-o", "nosuid,mode=755,size=65536k", "tmpfs", str(p / "dev")])
        for name, major, minor in (
            ("null", 1, 3),
            ("zero", 1, 5),
            ("full", 1, 7),
            ("random", 1, 8),
            ("urandom", 1, 9),
            ("tty", 5, 0),
        ):
            node = p / "dev" / name
            os.mknod(node, 0o666 | stat.S_IFCHR, os.makedev(major, minor))
            os.chmod(node, 0o666)
        for sub in ("pts", "shm"):
            (p / "dev" / sub).mkdir()
        for link, target in (
            ("fd", "/proc/self/fd"),
            ("stdin", "/proc/self/fd/0"),
            ("stdout", "/proc/self/fd/1"),
            ("stderr", "/proc/self/fd/2"),
            ("ptmx", "pts/ptmx"),
        ):
            os.symlink(target, p / "dev" / link)
        run_host(["mount", "-t", "devpts", "-o", "newinstance,ptmxmode=0666,mode=620", "devpts", str(p / "dev/pts")])
        run_host(["mount", "-t", "tmpfs", "-o", "nosuid,nodev,mode=1777,size=4g", "shm", str(p / "dev/shm")])
        # Name resolution for apt inside (docker bind-mounts the host's file too).
        etc = p / "etc"
        for name in ("resolv.conf", "hosts"):
            dst = etc / name
            if dst.is_symlink() or dst.exists():
                dst.unlink()
            try:
                shutil.copyfile(f"/etc/{name}", dst)
            except OSError:
                pass

    def unmount(self) -> None:
        if self.mounted:
            kill_processes_in(self.path)
            unmount_all(self.path)
            self.mounted = False

    def lookup_user(self, spec: str) -> tuple[int, int, list[int], str]:
        """USER value -> (uid, gid, supplementary gids, home) from the root's files."""
        user, _, group = spec.partition(":")
        passwd = [ln.split(":") for ln in (self.path / "etc/passwd").read_text().splitlines() if ln]
        groups = [ln.split(":") for ln in (self.path / "etc/group").read_text().splitlines() if ln]
        ent = next((e for e in passwd if e[0] == user or e[2] == user), None)
        if ent is None:
            if not user.isdigit():
                raise CheckError(f"USER {spec}: no such user in the image")
            uid, gid, home, name = int(user), int(user), "/", user
        else:
            uid, gid, home, name = int(ent[2]), int(ent[3]), ent[5], ent[0]
        if group:
            g = next((e for e in groups if e[0] == group or e[2] == group), None)
            if g is None and not group.isdigit():
                raise CheckError(f"USER {spec}: no such group in the image")
            gid = int(g[2]) if g else int(group)
        supp = sorted({gid} | {int(g[2]) for g in groups if len(g) > 3 and name in g[3].split(",")})
        return uid, gid, supp, home

    def run(
        self,
        argv: list[str],
        *,
        user: str,
        workdir: str,
        env: dict[str, str],
        check: bool = True,
        capture: bool = False,
        logfile: Path | None = None,
    ) -> subprocess.CompletedProcess[str]:
        """Run argv inside the root as user in workdir with exactly env (like docker).

        With logfile, the output goes there (its tail is shown on failure)."""
        uid, gid, supp, home = self.lookup_user(user)
        full_env = {"PATH": DEFAULT_PATH, "HOSTNAME": "fem-band-check", "HOME": home}
        full_env.update({k: os.environ[k] for k in PASS_THROUGH_ENV if k in os.environ})
        full_env.update(env)
        wd = self.path / workdir.lstrip("/")
        wd.mkdir(parents=True, exist_ok=True)
        root = str(self.path)

        def enter() -> None:
            os.chroot(root)
            os.chdir(workdir)
            os.setgroups(supp)
            os.setgid(gid)
            os.setuid(uid)

        exe = argv[0]
        if "/" not in exe:
            for d in full_env["PATH"].split(":"):
                cand = self.path / d.lstrip("/") / exe
                if cand.is_file() and os.access(cand, os.X_OK):
                    exe = f"{d}/{exe}"
                    break
        if logfile is not None:
            with open(logfile, "a") as fh:
                fh.write(f"\n$ {shlex.join(argv)}\n")
                fh.flush()
                proc = subprocess.run(
                    [exe, *argv[1:]], env=full_env, preexec_fn=enter, text=True, stdout=fh, stderr=subprocess.STDOUT
                )
            if proc.returncode != 0:
                sys.stderr.write(logfile.read_text()[-6000:])
        else:
            proc = subprocess.run([exe, *argv[1:]], env=full_env, preexec_fn=enter, text=True, capture_output=capture)
        if check and proc.returncode != 0:
            raise CheckError(f"{shlex.join(argv)} exited with {proc.returncode}")
        return proc


def run_host(argv: list[str], **kw) -> None:
    subprocess.run(argv, check=True, **kw)

"""Replaying the Dockerfile: the build state a RUN sees, the recipe split at the base layer, its cache key."""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

from .dockerfile import Instruction, parse_dockerfile, parse_env_args, parse_exec_or_shell, split_flags, substitute
from .dockerignore import DockerIgnore
from .errors import CheckError
from .host import log
from .root import Root
from .settings import RECIPE_VERSION


@dataclass
class BuildState:
    """What the instructions so far left: the image config a RUN sees."""

    env: dict[str, str] = field(default_factory=dict)
    args: dict[str, str] = field(default_factory=dict)
    user: str = "root"
    workdir: str = "/"
    cmd: list[str] | None = None
    entrypoint: list[str] | None = None
    suite: str | None = None

    def run_env(self) -> dict[str, str]:
        merged = dict(self.args)
        merged.update(self.env)
        return merged


class Recipe:
    """The Dockerfile, the context and .dockerignore, split at the base layer."""

    def __init__(self, context: Path, dockerfile: Path) -> None:
        self.context = context
        self.dockerfile = dockerfile
        self.instructions = parse_dockerfile(dockerfile.read_text())
        di = context / ".dockerignore"
        self.ignore = DockerIgnore(di.read_text() if di.exists() else "")
        if not self.instructions or self.instructions[0].keyword != "FROM":
            raise CheckError("the Dockerfile must start with FROM")
        self.split = len(self.instructions)
        for i, ins in enumerate(self.instructions):
            if ins.keyword in ("COPY", "ADD"):
                _, words = split_flags(ins.args)
                if any(os.path.normpath(s) in (".", "/") for s in words[:-1]):
                    self.split = i
                    break

    def context_files(self, src: str) -> list[Path]:
        """Files under one COPY source, .dockerignore applied, sorted."""
        base = (self.context / src).resolve()
        ctx = self.context.resolve()
        if base != ctx and ctx not in base.parents:
            raise CheckError(f"COPY source {src} is outside the build context")
        if not base.exists():
            raise CheckError(f"COPY source {src} does not exist")
        if base.is_file() or base.is_symlink():
            return [base]
        out = []
        for dirpath, dirnames, filenames in os.walk(base):
            rel_dir = os.path.relpath(dirpath, ctx)
            keep = []
            for d in sorted(dirnames):
                rel = os.path.normpath(os.path.join(rel_dir, d))
                full = Path(dirpath) / d
                if self.ignore.ignored(rel):
                    continue
                if full.is_symlink():
                    out.append(full)
                else:
                    keep.append(d)
            dirnames[:] = keep
            for f in sorted(filenames):
                rel = os.path.normpath(os.path.join(rel_dir, f))
                if not self.ignore.ignored(rel):
                    out.append(Path(dirpath) / f)
        return sorted(out)

    def base_key(self) -> str:
        """Hash of the base steps and of every file they copy."""
        h = hashlib.sha256()
        h.update(f"check-image {RECIPE_VERSION}\n".encode())
        for ins in self.instructions[: self.split]:
            h.update(ins.text.encode() + b"\n")
            if ins.keyword in ("COPY", "ADD"):
                _, words = split_flags(ins.args)
                for src in words[:-1]:
                    for f in self.context_files(src):
                        rel = os.path.relpath(f, self.context.resolve())
                        h.update(f"{rel} {oct(f.lstat().st_mode)}\n".encode())
                        h.update(os.readlink(f).encode() if f.is_symlink() else f.read_bytes())
        return h.hexdigest()[:16]

    def copy(self, ins: Instruction, state: BuildState, root: Root) -> None:
        flags, words = split_flags(ins.args)
        if len(words) < 2:
            raise CheckError(f"line {ins.lineno}: COPY needs a source and a destination")
        if "from" in flags:
            raise CheckError(f"line {ins.lineno}: COPY --from is not supported")
        srcs = [substitute(s, state.run_env()) for s in words[:-1]]
        dest = substitute(words[-1], state.run_env())
        if not dest.startswith("/"):
            dest = os.path.join(state.workdir, dest)
        dest_is_dir = words[-1].endswith("/") or len(srcs) > 1
        owner = None
        if "chown" in flags:
            uid, gid, _, _ = root.lookup_user(flags["chown"])
            owner = (uid, gid)
        made: list[Path] = []
        for src in srcs:
            base = (self.context / src).resolve()
            target_root = root.path / dest.lstrip("/")
            if base.is_dir():
                target_root.mkdir(parents=True, exist_ok=True)
                made.append(target_root)
                for f in self.context_files(src):
                    rel = os.path.relpath(f, base)
                    t = target_root / rel
                    t.parent.mkdir(parents=True, exist_ok=True)
                    # Folders on the way keep their context modes, as docker does.
                    p = f.parent
                    while p != base and base in p.parents:
                        tp = target_root / os.path.relpath(p, base)
                        shutil.copystat(p, tp, follow_symlinks=False)
                        p = p.parent
                    if t.is_symlink() or t.exists():
                        if t.is_dir() and not t.is_symlink():
                            shutil.rmtree(t)
                        else:
                            t.unlink()
                    if f.is_symlink():
                        os.symlink(os.readlink(f), t)
                    else:
                        shutil.copy2(f, t)
                    made.append(t)
            else:
                if dest_is_dir or target_root.is_dir():
                    target_root.mkdir(parents=True, exist_ok=True)
                    t = target_root / base.name
                else:
                    target_root.parent.mkdir(parents=True, exist_ok=True)
                    t = target_root
                shutil.copy2(base, t)
                made.append(t)
        if owner:
            for t in made:
                for p in [t] + (list(t.rglob("*")) if t.is_dir() and not t.is_symlink() else []):
                    os.lchown(p, *owner)

    def replay(
        self,
        instructions: list[Instruction],
        state: BuildState,
        root: Root | None,
        timings: list[tuple[str, float]],
        logfile: Path | None = None,
    ) -> None:
        """Apply instructions; with root None only the config (ENV, USER...) is updated.

        RUN output goes to logfile when given (the base build: apt is verbose)."""
        for ins in instructions:
            kw = ins.keyword
            t0 = time.monotonic()
            if kw == "FROM":
                m = re.fullmatch(
                    r"(?:docker\.io/)?(?:library/)?debian:([a-z]+)(?:-slim)?(?:\s+AS\s+\S+)?", ins.args.strip(), re.I
                )
                if not m:
                    raise CheckError(f"line {ins.lineno}: only FROM debian:<suite> is supported, not {ins.args}")
                state.suite = m.group(1)
                continue
            if kw == "ARG":
                for k, v in parse_env_args(ins.args, state.run_env()):
                    state.args.setdefault(k, v)
                continue
            if kw == "ENV":
                for k, v in parse_env_args(ins.args, state.run_env()):
                    state.env[k] = v
                continue
            if kw in ("LABEL", "EXPOSE", "VOLUME", "STOPSIGNAL", "HEALTHCHECK", "MAINTAINER"):
                continue
            if kw == "USER":
                state.user = substitute(ins.args.strip(), state.run_env())
                continue
            if kw == "WORKDIR":
                wd = substitute(ins.args.strip(), state.run_env())
                state.workdir = os.path.normpath(os.path.join(state.workdir, wd))
                if root:
                    (root.path / state.workdir.lstrip("/")).mkdir(parents=True, exist_ok=True)
                continue
            if kw == "CMD":
                state.cmd = parse_exec_or_shell(ins.args)
                continue
            if kw == "ENTRYPOINT":
                state.entrypoint = parse_exec_or_shell(ins.args)
                continue
            if kw not in ("RUN", "COPY", "ADD"):
                raise CheckError(f"line {ins.lineno}: {kw} is not supported by check-image")
            if root is None:
                continue
            short = ins.text if len(ins.text) < 100 else ins.text[:97] + "..."
            log(f"step (line {ins.lineno}): {short}")
            if kw == "RUN":
                if ins.args.lstrip().startswith("--"):
                    raise CheckError(f"line {ins.lineno}: RUN flags are not supported")
                argv = parse_exec_or_shell(ins.args)
                root.run(argv, user=state.user, workdir=state.workdir, env=state.run_env(), logfile=logfile)
            elif kw == "COPY":
                self.copy(ins, state, root)
            else:
                raise CheckError(f"line {ins.lineno}: use COPY, not ADD")
            timings.append((f"line {ins.lineno} {kw}", time.monotonic() - t0))

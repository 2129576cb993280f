"""Dockerfile parsing: instructions, variable substitution, ENV/ARG, exec or shell form, flags."""

from __future__ import annotations

import json
import re
import shlex
from dataclasses import dataclass

from .errors import CheckError


@dataclass
class Instruction:
    """One Dockerfile instruction after continuation lines are joined."""

    lineno: int
    keyword: str  # upper case
    args: str  # raw text after the keyword
    text: str  # the joined line, for messages and the cache key


def parse_dockerfile(text: str) -> list[Instruction]:
    """Split a Dockerfile into instructions (backslash continuation, '#' comments)."""
    out: list[Instruction] = []
    buf: list[str] = []
    start = 0
    for n, raw in enumerate(text.splitlines(), 1):
        line = raw.rstrip()
        stripped = line.lstrip()
        if stripped.startswith("#"):
            continue  # comments are dropped, inside continuations too
        if not buf:
            if not stripped:
                continue
            start = n
        elif not stripped:
            continue  # empty lines inside a continuation are ignored
        if line.endswith("\\"):
            buf.append(line[:-1])
            continue
        buf.append(line)
        joined = " ".join(part.strip() for part in buf).strip()
        buf = []
        kw, _, rest = joined.partition(" ")
        out.append(Instruction(start, kw.upper(), rest.strip(), joined))
    if buf:
        raise CheckError("Dockerfile ends inside a continuation line")
    return out


def substitute(value: str, env: dict[str, str]) -> str:
    """Docker's $VAR / ${VAR} / ${VAR:-default} substitution (no escapes)."""

    def repl(m: re.Match[str]) -> str:
        name = m.group(1) or m.group(2)
        default = m.group(4)
        val = env.get(name, "")
        if default is not None and not val:
            return substitute(default, env)
        return val

    return re.sub(r"\$(?:([A-Za-z_][A-Za-z0-9_]*)|\{([A-Za-z_][A-Za-z0-9_]*)(:-([^}]*))?\})", repl, value)


def parse_env_args(args: str, env: dict[str, str]) -> list[tuple[str, str]]:
    """ENV/ARG: `k=v k2="v 2"` or the legacy `k v`."""
    words = shlex.split(args, posix=True)
    if words and "=" not in words[0]:
        if len(words) < 2:
            return [(words[0], "")]  # ARG NAME with no default
        return [(words[0], substitute(args.split(None, 1)[1].strip(), env))]
    pairs = []
    for w in words:
        k, _, v = w.partition("=")
        pairs.append((k, substitute(v, env)))
    return pairs


def parse_exec_or_shell(args: str) -> list[str]:
    """CMD/ENTRYPOINT/RUN argument: JSON exec form, else `/bin/sh -c args`."""
    s = args.strip()
    if s.startswith("["):
        try:
            val = json.loads(s)
        except json.JSONDecodeError:
            pass
        else:
            if isinstance(val, list) and all(isinstance(x, str) for x in val):
                return val
    return ["/bin/sh", "-c", s]


def split_flags(args: str) -> tuple[dict[str, str], list[str]]:
    """COPY [--flag=value ...] src... dest -> ({flag: value}, [src..., dest])."""
    s = args.strip()
    if s.startswith("["):
        words = json.loads(s)
        return {}, words
    words = shlex.split(s)
    flags = {}
    while words and words[0].startswith("--"):
        k, _, v = words.pop(0)[2:].partition("=")
        flags[k] = v
    return flags, words

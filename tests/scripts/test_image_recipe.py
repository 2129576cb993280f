"""The Docker image recipe (Dockerfile, docker/, .dockerignore) and its checker.

scripts/check-image replays the Dockerfile in a debootstrapped Debian root;
these tests pin what the recipe promises (Debian 13, Debian's FEM stack from
one shared package list, no PyPI, a non-root user, the main job as CMD) and
the parts of the checker that decide what is tested (Dockerfile parsing,
.dockerignore, the base-layer cache key, the host mirror). They run in the
venv and inside the image root alike. The last test launches two MPI ranks
with the launcher of the running stack (mpich in the venv, Open MPI on Debian).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

# scripts/ is on the path (pytest's pythonpath, pyproject.toml): the checker is the package check_image
from check_image.dockerfile import parse_dockerfile, parse_env_args, parse_exec_or_shell, split_flags, substitute
from check_image.dockerignore import DockerIgnore
from check_image.errors import CheckError
from check_image.host import host_debian_uris
from check_image.recipe import BuildState, Recipe

ROOT = Path(__file__).resolve().parents[2]


def _final_state():
    recipe = Recipe(ROOT, ROOT / "Dockerfile")
    state = BuildState()
    recipe.replay(recipe.instructions, state, None, [])
    return recipe, state


def _packages() -> list[str]:
    lines = (ROOT / "docker/debian-packages.txt").read_text().splitlines()
    return [ln.split("#", 1)[0].strip() for ln in lines if ln.split("#", 1)[0].strip()]


# --- the recipe ------------------------------------------------------------
def test_recipe_is_debian13_non_root_main_job() -> None:
    recipe, state = _final_state()
    assert state.suite == "trixie"
    assert state.user not in ("", "root", "0")
    assert state.env["FEM_BAND_SYSTEM_PYTHON"] == "/usr/bin/python3"
    assert state.cmd == ["scripts/run-main"]
    assert state.entrypoint is None  # so `docker run IMAGE scripts/run-tests` runs the suite
    assert state.workdir == "/opt/fem_band"
    assert (ROOT / state.cmd[0]).is_file() and os.access(ROOT / state.cmd[0], os.X_OK)


def test_dockerfile_installs_the_shared_list_and_the_shared_script() -> None:
    recipe, _ = _final_state()
    texts = [i.text for i in recipe.instructions]
    copy_list = [t for t in texts if t.startswith("COPY") and "docker/debian-packages.txt" in t]
    assert len(copy_list) == 1
    assert any(t.startswith("RUN") and "xargs apt-get install" in t and "--no-install-recommends" in t for t in texts)
    assert any(t.startswith("RUN") and "docker/install-project.sh" in t for t in texts)
    # The list is copied before the project, so the package layer is cached apart.
    assert texts.index(copy_list[0]) < recipe.split
    install = (ROOT / "docker/install-project.sh").read_text()
    for flag in ("--no-index", "--no-deps", "--no-build-isolation"):
        assert flag in install  # never PyPI's PETSc stack


def test_package_list_covers_the_project_dependencies() -> None:
    pkgs = _packages()
    assert len(pkgs) == len(set(pkgs)), "duplicate package names"
    for p in pkgs:
        assert re.fullmatch(r"[a-z0-9][a-z0-9+.-]+", p), p
    for must in (
        "python3-dolfinx-real",
        "python3-petsc4py-real",
        "python3-slepc4py-real",
        "python3-mpi4py",
        "openmpi-bin",
        "python3-pip",
        "python3-setuptools",
    ):
        assert must in pkgs
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    wanted = list(meta["dependencies"])
    for key, extra in meta.get("optional-dependencies", {}).items():
        if key != "dev":  # the quality tools run in the venv only (scripts/lint)
            wanted += extra
    debian_name = {"dolfinx-solver-real": "python3-dolfinx-real"}
    for req in wanted:
        name = re.split(r"[ ;<>=!~\[]", req, maxsplit=1)[0].lower()
        assert debian_name.get(name, f"python3-{name}") in pkgs, f"no Debian package for {req}"


def test_context_sends_the_project_and_not_the_venv() -> None:
    recipe = Recipe(ROOT, ROOT / "Dockerfile")
    rel = {str(p.relative_to(ROOT)) for p in recipe.context_files(".")}
    for needed in (
        "pyproject.toml",
        "scripts/run-tests",
        "scripts/run-main",
        "scripts/env.sh",
        "docker/install-project.sh",
        "fem_band/core/compat.py",
    ):
        assert needed in rel
    for r in rel:
        parts = Path(r).parts
        assert parts[0] not in (".git", ".pytest_cache", ".hypothesis")
        assert not parts[0].startswith(".venv")  # .venv, .venv-<peer>: hundreds of MB
        assert "__pycache__" not in parts and not r.endswith(".pyc")
        assert not any(p.endswith(".egg-info") for p in parts)


# --- the checker's parsing -------------------------------------------------
def test_parse_dockerfile_joins_continuations_and_drops_comments() -> None:
    text = "# top\nFROM debian:trixie\n\nRUN a \\\n# inside\n  && b \\\n\n  && c\nenv X=1\n"
    ins = parse_dockerfile(text)
    assert [(i.lineno, i.keyword) for i in ins] == [(2, "FROM"), (4, "RUN"), (9, "ENV")]
    assert ins[1].args == "a && b && c"
    with pytest.raises(CheckError):
        parse_dockerfile("RUN a \\\n")


def test_env_forms_and_substitution() -> None:
    env = {"A": "1"}
    assert parse_env_args('X=$A Y="two words" Z=${A}b', env) == [("X", "1"), ("Y", "two words"), ("Z", "1b")]
    assert parse_env_args("LEGACY some value", env) == [("LEGACY", "some value")]
    assert substitute("${NOPE:-dflt}/$A", env) == "dflt/1"
    assert parse_exec_or_shell('["scripts/run-main", "--x"]') == ["scripts/run-main", "--x"]
    assert parse_exec_or_shell("echo hi") == ["/bin/sh", "-c", "echo hi"]
    assert split_flags("--chown=u:g a b /d/") == ({"chown": "u:g"}, ["a", "b", "/d/"])


def test_dockerignore_matches_like_docker() -> None:
    ign = DockerIgnore("# c\n.git\n**/__pycache__\n*.md\n!README.md\ntemp?\n/build\n")
    assert ign.ignored(".git") and ign.ignored(".git/HEAD")
    assert ign.ignored("__pycache__/x.pyc") and ign.ignored("a/b/__pycache__")
    assert ign.ignored("NOTES.md") and not ign.ignored("README.md")
    assert not ign.ignored("docs/NOTES.md")  # '*' does not cross '/'
    assert ign.ignored("temp1") and not ign.ignored("temp12")
    assert ign.ignored("build/x") and not ign.ignored("src/build")
    assert not ign.ignored("fem_band/compat.py")


def _context_copy(tmp: Path) -> Path:
    ctx = tmp / "ctx"
    ctx.mkdir()
    for rel in ("Dockerfile", ".dockerignore", "docker", "pyproject.toml"):
        src = ROOT / rel
        (shutil.copytree if src.is_dir() else shutil.copy2)(src, ctx / rel)
    return ctx


def test_base_key_follows_the_package_list_not_the_project(tmp_path: Path) -> None:
    ctx = _context_copy(tmp_path)
    key = Recipe(ctx, ctx / "Dockerfile").base_key()
    (ctx / "pyproject.toml").write_text("changed\n")  # project file: copied after the base
    assert Recipe(ctx, ctx / "Dockerfile").base_key() == key
    with open(ctx / "docker/debian-packages.txt", "a") as fh:
        fh.write("python3-extra\n")
    key2 = Recipe(ctx, ctx / "Dockerfile").base_key()
    assert key2 != key
    df = ctx / "Dockerfile"
    df.write_text(df.read_text().replace("LANG=C.UTF-8", "LANG=C"))
    assert Recipe(ctx, df).base_key() not in (key, key2)


def test_host_mirror_is_read_from_apt_sources(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("FEM_BAND_DEBIAN_MIRROR", raising=False)
    monkeypatch.delenv("FEM_BAND_DEBIAN_SECURITY_MIRROR", raising=False)
    third = tmp_path / "other.list"
    third.write_text("deb [arch=amd64] http://example.invalid/apt cloud-sdk main\n")
    deb822 = tmp_path / "debian.sources"
    deb822.write_text(
        "Types: deb\nURIs: http://mirror.invalid/debian\nSuites: bookworm bookworm-updates\n"
        "Components: main\n\nTypes: deb\nURIs: http://mirror.invalid/debian-security\n"
        "Suites: bookworm-security\nComponents: main\n"
    )
    assert host_debian_uris([str(third), str(deb822)]) == (
        "http://mirror.invalid/debian",
        "http://mirror.invalid/debian-security",
    )
    with pytest.raises(CheckError):
        host_debian_uris([str(third)])
    monkeypatch.setenv("FEM_BAND_DEBIAN_MIRROR", "http://override.invalid/debian")
    assert host_debian_uris([str(third)])[0] == "http://override.invalid/debian"


# --- MPI with the running stack's launcher -----------------------------------
@pytest.mark.mpi
def test_mpirun_two_ranks_with_this_stack() -> None:
    """$FEM_BAND_BIN/mpirun -n 2 (scripts/env.sh sets it): mpich's in the venv,
    Open MPI's /usr/bin/mpirun on Debian; no extra flags needed on 2 cores as a
    non-root user (Open MPI as root would need OMPI_ALLOW_RUN_AS_ROOT*)."""
    pytest.importorskip("dolfinx")
    bindir = os.environ.get("FEM_BAND_BIN") or os.path.dirname(sys.executable)
    mpirun = Path(bindir) / "mpirun"
    if not mpirun.exists():
        pytest.skip(f"no mpirun beside {sys.executable}")
    env = dict(os.environ)
    if os.geteuid() == 0:  # harmless for mpich, required by Open MPI as root
        env.update(OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    code = (
        "import fem_band.core.compat as c\nw = c.MPI.COMM_WORLD\nn = w.allreduce(w.rank + 1)\n"
        "if w.rank == 0: print(w.size, n)"
    )
    out = subprocess.run(
        [str(mpirun), "-n", "2", sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["2", "3"]  # two ranks, ranks 0 and 1 both counted


def test_the_launcher_runs_the_package_on_this_repository() -> None:
    """scripts/check-image (what .ci/run calls) is a launcher of the package; the
    package's build context is this repository (the one-file checker had it as
    the parent of scripts/)."""
    import check_image.main

    assert check_image.main.REPOSITORY == ROOT and (check_image.main.REPOSITORY / "Dockerfile").is_file()
    r = subprocess.run(  # --help ends before the root check: nothing is built or mounted
        [sys.executable, str(ROOT / "scripts/check-image"), "--help"], capture_output=True, text=True, timeout=600
    )
    assert r.returncode == 0 and r.stdout.startswith("usage: check-image") and "--rebuild" in r.stdout, r.stderr

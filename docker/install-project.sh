#!/bin/sh
# Installs the fem_band source tree at $1 (default: the current folder) into
# the system Python as an editable package, with nothing from PyPI: numpy,
# scipy, dolfinx, petsc4py, slepc4py ... all come from Debian's packages
# (docker/debian-packages.txt). Run as root by the Dockerfile, and so by
# scripts/check-image, which replays the Dockerfile.
set -eu
src="${1:-.}"
owner="${2:-}"
cd "$src"
# --no-index: never reach a package index; --no-deps: Debian provides the
# dependencies; --no-build-isolation: build with Debian's setuptools.
python3 -m pip install --no-index --no-deps --no-build-isolation \
  --break-system-packages --root-user-action=ignore --disable-pip-version-check \
  --quiet -e .
# The package must import on Debian's stack, and pip must agree that every
# declared dependency of the runtime (fem_band's [project] list) is present.
python3 - <<'PY'
import importlib.metadata as md
import re
import fem_band
import fem_band.core.compat as compat
missing = []
for req in md.requires("fem_band") or []:
    if "extra ==" in req:
        continue
    name = re.split(r"[ ;<>=!~\[]", req, maxsplit=1)[0]
    try:
        md.version(name)
    except md.PackageNotFoundError:
        missing.append(name)
if missing:
    raise SystemExit(f"install-project: missing runtime dependencies: {missing}")
# Nothing but fem_band itself may come from outside Debian's packages.
foreign = sorted({d.metadata["Name"] for d in md.distributions()
                  if str(d.locate_file("")).startswith("/usr/local/")} - {"fem_band"})
if foreign:
    raise SystemExit(f"install-project: not from Debian: {foreign}")
print(f"install-project: fem_band from {fem_band.__file__}, dolfinx {compat.dolfinx.__version__}")
PY
if [ -n "$owner" ]; then
  chown -R "$owner" .
fi

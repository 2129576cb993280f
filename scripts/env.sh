# Sourced by scripts/run-main and scripts/run-tests: sets FEM_BAND_PY to the
# Python that runs the project, creating .venv at the repository root on first
# use.
#
# Two stacks are supported:
#   * the default: .venv with the PyPI wheel dolfinx-solver-real (dolfinx 0.11);
#   * FEM_BAND_SYSTEM_PYTHON=/usr/bin/python3 (set by the Docker image): a
#     Python whose dolfinx, petsc4py and slepc4py come from the system
#     (Debian's python3-dolfinx-real, dolfinx 0.9); no venv is made.
set -euo pipefail
FEM_BAND_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export FEM_BAND_ROOT
# One BLAS/OpenMP thread per process: every matrix here is small, and threads
# contending for the shared cores cost 30-100x (measured: a 190x190 LU, a
# 61x121 matvec). A value set by the caller wins.
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-1}" OMP_NUM_THREADS="${OMP_NUM_THREADS:-1}"

find_python() {
  # A Python >= 3.12: on PATH first, then under pyenv's versions folder.
  local c
  for c in python3.13 python3.12 python3 \
           "${PYENV_ROOT:-$HOME/.pyenv}"/versions/3.1[2-9]*/bin/python3; do
    if command -v "$c" >/dev/null 2>&1 &&
       "$c" -c 'import sys, venv; sys.exit(sys.version_info < (3, 12))' 2>/dev/null; then
      command -v "$c"; return 0
    fi
  done
  return 1
}

if [ -n "${FEM_BAND_SYSTEM_PYTHON:-}" ]; then
  FEM_BAND_PY="$FEM_BAND_SYSTEM_PYTHON"
  FEM_BAND_BIN="$(dirname "$FEM_BAND_PY")"
else
  venv="$FEM_BAND_ROOT/.venv"
  stamp="$venv/.fem_band-installed"
  if [ ! -x "$venv/bin/python" ]; then
    py="$(find_python)" || { echo "fem_band: no Python >= 3.12 found (PATH or ~/.pyenv/versions)" >&2; exit 2; }
    echo "fem_band: creating $venv with $py" >&2
    "$py" -m venv "$venv"
  fi
  # (Re)install when pyproject.toml or constraints.txt is newer than the last
  # install; constraints.txt pins the versions CI tested.
  if [ ! -f "$stamp" ] || [ "$FEM_BAND_ROOT/pyproject.toml" -nt "$stamp" ] ||
     [ "$FEM_BAND_ROOT/constraints.txt" -nt "$stamp" ]; then
    echo "fem_band: installing the package and its stack into $venv" >&2
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check \
      -c "$FEM_BAND_ROOT/constraints.txt" -e "$FEM_BAND_ROOT[fem,test,dev]" >&2
    touch "$stamp"
  fi
  FEM_BAND_PY="$venv/bin/python"
  FEM_BAND_BIN="$venv/bin"
fi
export FEM_BAND_PY FEM_BAND_BIN

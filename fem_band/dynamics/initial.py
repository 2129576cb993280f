"""Initial states: uniform shear plus a mode of its spectrum, seeded noise, or a saved state.

``--init`` spellings: ``mode:N`` (``mode:N:-1`` for the other sign), ``noise:SEED``,
``file:PATH`` (an npz with per-field profiles, as written by ``fem-band evolve``:
keys ``y_nu, nu, y_u, u, y_v, v, y_T, T``; or the CSV profile of ``fem-band band``).
"""

from __future__ import annotations

import math
import re
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fem_band.core.errors import InputError
from fem_band.dynamics.problem import FlowProblem
from fem_band.dynamics.spaces import StabilitySolver
from fem_band.spectra.result import Mode, Spectrum, orientation

#: the largest N of ``mode:N`` (the spectrum is solved for N + 3 eigenvalues)
MAX_INIT_MODE = 40
#: the largest noise seed (numpy's generators take any non-negative integer; this keeps it readable)
MAX_SEED = 2**63 - 1
#: a profile file must cover the gap to this distance of each wall
COVER_TOL = 1e-9


def at_most(x: float, digits: int = 6) -> str:
    """x with ``digits`` significant digits, rounded down: a stated upper bound that every
    value just below it really passes (0.0568996821 printed by %g is 0.0569, above it)."""
    text = f"{x:.{digits}g}"
    if float(text) <= x:
        return text
    q = 10.0 ** (math.floor(math.log10(x)) - digits + 1)
    return f"{math.floor(x / q) * q:.{digits}g}"


@dataclass(frozen=True)
class InitSpec:
    kind: str  #: "mode", "noise" or "file"
    mode: int = 1
    sign: int = 1
    seed: int = 0
    path: str = ""


def parse_init(text: str) -> InitSpec:
    """Parse an ``--init`` value (InputError naming the allowed forms otherwise)."""
    m = re.fullmatch(r"mode:(\d+)(?::([+-]?1))?", text)
    if m and 1 <= int(m.group(1)) <= MAX_INIT_MODE:
        return InitSpec("mode", mode=int(m.group(1)), sign=int(m.group(2) or 1))
    if m:
        raise InputError(f"init = {text!r}: mode N is outside the allowed range [1, {MAX_INIT_MODE}]")
    m = re.fullmatch(r"noise:(\d+)", text)
    if m and int(m.group(1)) <= MAX_SEED:
        return InitSpec("noise", seed=int(m.group(1)))
    if m:
        raise InputError(f"init = {text!r}: SEED is outside the allowed range [0, {MAX_SEED}]")
    if text.startswith("file:") and len(text) > 5:
        return InitSpec("file", path=text[5:])
    raise InputError(f"init = {text!r} is not one of: mode:N[:+1|-1] (N >= 1), noise:SEED (SEED >= 0), file:PATH")


def uniform_spectrum(pb: FlowProblem, nev: int = 6) -> Spectrum:
    """Leading eigenpairs of uniform shear by the FEM eigen-solver on the time stepper's own
    mesh and degree (so its pencil is the linearisation of the time stepper)."""
    E = StabilitySolver(pb.model, degree=pb.degree, mesh=pb.mesh)
    spec = E.spectrum(pb.uniform, nev, vectors=True)
    E.release()
    return spec


def perturbation(pb: FlowProblem, mode: Mode, amplitude: float, sign: int = 1) -> np.ndarray:
    """Uniform shear + sign·amplitude·Re(X̂) of an eigenvector normalised to max |ν'| = 1
    (T' enters θ as T'/T0)."""
    if mode.vector is None:
        raise InputError("the eigen-solver returned no eigenvector")
    x0 = pb.uniform_vector()
    # sign +1: the density part's cos(nπ(y + 1/2)) coefficient is positive, as for
    # the banded branches' --sign (the eigenvector's own sign is arbitrary)
    y_nu, f_nu = mode.vector["nu"]
    a = float(sign) * float(amplitude) * (orientation(y_nu, f_nu, mode.n) if mode.n is not None else 1.0)
    fields: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for name, i in (("nu", 0), ("u", 1), ("v", 2)):
        y, f = mode.vector[name]
        fields[name] = (y, pb.field(x0, i)[1] + a * np.real(f))
    y, f = mode.vector["T"]
    T0 = pb.uniform.T0
    fields["theta"] = (y, np.log(T0) + a * np.real(f) / T0)
    return pb.set_fields(x0, fields)


def noise(pb: FlowProblem, amplitude: float, seed: int) -> np.ndarray:
    """Uniform shear + seeded Gaussian noise on the ν nodes, of zero mass, scaled to
    max |ν'| = amplitude."""
    x0 = pb.uniform_vector()
    rng = np.random.default_rng(int(seed))
    d = np.zeros(pb.size)
    d[pb.nu_dofs()] = rng.standard_normal(pb.nu_dofs().size)
    d[pb.nu_dofs()] -= pb.mass(d)  # the gap has length 1; constants lie in the ν space
    d *= float(amplitude) / np.abs(d).max()
    return x0 + d


def load_state(pb: FlowProblem, path: str, param: str = "init") -> np.ndarray:
    """A saved state interpolated onto this mesh: an npz of per-field profiles (written by
    ``fem-band evolve``: keys y_nu, nu, y_u, u, y_v, v, y_T, T) or the CSV of
    ``fem-band band`` (columns y, nu, T, u, u_y; v = 0). Profiles on other nodes are
    interpolated linearly and ν then shifted by a constant to the mass ν̄ of this run
    (constants lie in the ν space); a file with a ν outside (0, ν_lim), or whose mean
    density differs from ν̄ by more than 1e-3 relative, is refused. Every refusal names
    ``param``, the option that gave the file (``init``; ``base`` for a 2D base state)."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{param} = file:{path}: no such file")
    prof = read_profiles(p, f"{param} = file:{path}")
    nu = prof["nu"][1]
    if not (np.all(nu > 0) and np.all(nu < pb.nu_lim)):  # before the mean: it is what is wrong
        raise InputError(
            f"{param} = file:{path}: nu in [{nu.min():.6g}, {nu.max():.6g}] is outside the allowed range "
            f"(0, {at_most(pb.nu_lim)}) of model {pb.model.name}"
        )
    x = pb.set_fields(pb.uniform_vector(), prof)
    x[pb.wall_dofs] = pb.wall_values
    m = pb.mass(x)
    if not abs(m - pb.nu_bar) <= 1e-3 * pb.nu_bar:
        raise InputError(f"{param} = file:{path}: its mean density {m:.12g} differs from nu = {pb.nu_bar:g}")
    x[pb.nu_dofs()] += pb.nu_bar - m
    pb.check_state(x, f"{param} = file:{path}")
    return x


_NPZ_KEYS = "an npz with 1-D float arrays y_nu, nu, y_u, u, y_v, v, y_T, T (as fem-band evolve writes) or a band CSV"


def read_profiles(p: Path, what: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The (y, values) per field of a state file, each checked: 1-D finite floats, as many
    values as y, at least 2, y strictly increasing and covering the gap [−1/2, 1/2] (to
    :data:`COVER_TOL`), ν inside (0, ν_lim) is checked later on the mesh, T > 0; anything
    else is an InputError naming the file (a truncated npz, a .npy, 2-D, 0-d, empty or
    string arrays, a profile of part of the gap)."""
    try:
        if p.suffix == ".csv":
            cols = np.loadtxt(p, delimiter=",", comments="#", ndmin=2)
            if cols.shape[1] < 4:
                raise ValueError(f"{cols.shape[1]} columns, expected y, nu, T, u[, u_y]")
            y = cols[:, 0]
            raw: dict[str, tuple[Any, Any]] = {
                "nu": (y, cols[:, 1]),
                "T": (y, cols[:, 2]),
                "u": (y, cols[:, 3]),
                "v": (y, 0.0 * y),
            }
        else:
            loaded = np.load(p, allow_pickle=False)
            if not isinstance(loaded, np.lib.npyio.NpzFile):  # a .npy holds one bare array
                raise ValueError("a bare array, not an npz archive")
            with loaded as d:
                raw = {k: (d[f"y_{k}"], d[k]) for k in ("nu", "u", "v", "T")}
    except (KeyError, ValueError, OSError, IndexError, EOFError, TypeError, zipfile.BadZipFile) as exc:
        text = " ".join(str(exc).split()) or type(exc).__name__
        raise InputError(f"{what}: not {_NPZ_KEYS} ({text[:200]})") from None
    prof: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for k, (yk, fk) in raw.items():
        if np.iscomplexobj(yk) or np.iscomplexobj(fk):  # a cast to float would drop the imaginary part
            raise InputError(f"{what}: {k} has complex values (a state is real)")
        try:
            ya, fa = np.asarray(yk, dtype=float), np.asarray(fk, dtype=float)
        except (ValueError, TypeError):
            raise InputError(f"{what}: {k} is not an array of numbers") from None
        if ya.ndim != 1 or fa.ndim != 1 or ya.size != fa.size or ya.size < 2:
            raise InputError(
                f"{what}: {k} needs 1-D arrays y_{k} and {k} of equal length >= 2 (got shapes {ya.shape}, {fa.shape})"
            )
        if not (np.all(np.isfinite(ya)) and np.all(np.isfinite(fa))):
            raise InputError(f"{what}: {k} has values that are not finite")
        if np.any(np.diff(ya) <= 0):
            raise InputError(f"{what}: y_{k} is not strictly increasing")
        if ya[0] > -0.5 + COVER_TOL or ya[-1] < 0.5 - COVER_TOL:
            raise InputError(
                f"{what}: {k} covers y in [{ya[0]:g}, {ya[-1]:g}], not the whole gap [-0.5, 0.5] "
                f"(a profile is not extended beyond its ends)"
            )
        if k == "T" and np.any(fa <= 0):
            raise InputError(f"{what}: T must be > 0 everywhere")
        prof[k] = (ya, fa)
    return prof


def save_state(pb: FlowProblem, x: np.ndarray, path: str | Path) -> None:
    """Write the per-field profiles of x (the format :func:`load_state` reads)."""
    out: dict[str, np.ndarray] = {}
    for name, i in (("nu", 0), ("u", 1), ("v", 2), ("T", 3)):
        y, f = pb.field(x, i)
        out[f"y_{name}"], out[name] = y, (np.exp(f) if name == "T" else f)
    np.savez(path, **out)  # type: ignore[arg-type]


def initial_state(pb: FlowProblem, spec: InitSpec, amplitude: float, spectrum: Spectrum | None) -> np.ndarray:
    if spec.kind == "mode":
        modes = [m for m in (spectrum.modes if spectrum else []) if m.n == spec.mode]
        if not modes:
            found = sorted({m.n for m in (spectrum.modes if spectrum else []) if m.n is not None and m.n >= 1})
            raise InputError(
                f"init = mode:{spec.mode}: no mode {spec.mode} among the leading eigenvalues of uniform shear "
                f"(modes found: {', '.join(map(str, found)) or 'none'}; "
                f"the others lie further down, beyond the accumulation point or are not resolved: use one of "
                f"those, noise:SEED or file:PATH)"
            )
        return perturbation(pb, modes[0], amplitude, spec.sign)
    if spec.kind == "noise":
        return noise(pb, amplitude, spec.seed)
    return load_state(pb, spec.path)


__all__ = [
    "InitSpec",
    "at_most",
    "initial_state",
    "load_state",
    "noise",
    "parse_init",
    "perturbation",
    "save_state",
    "uniform_spectrum",
]

"""Initial data of the 2D flow: a base state (uniform or x-invariant from a file)
plus a k_x eigenmode of it, seeded noise, or nothing.

``--base``: ``uniform``, ``file:PATH`` (the band CSV of ``fem-band band`` or the
npz of ``fem-band evolve``, read by :func:`fem_band.dynamics.initial.load_state`
on the 1D flow of the same y nodes and degree, then extended constantly in x) or
``band:N[:SIGN]`` (the ``band`` solver's state solved on those y nodes: :mod:`.band`).
``--init``: ``mode2d:K[:n]`` — the n-th leading eigenmode (n = 1: largest growth
rate) at k_x = K of the base state, by :class:`fem_band.spectra.fem.kx.KxSolver`
on the same y nodes and degree; K must be a multiple of 2π/L_x — or
``noise:SEED`` (Gaussian noise on the ν nodes, zero mass) or ``none``, or
``state:PATH``: a state evolve2d wrote itself (``final_state.npz``, a checkpoint), on
the same strip and degree, continued from its time.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from fem_band.core.errors import ConvergenceError, InputError
from fem_band.dynamics.initial import load_state
from fem_band.dynamics.problem import FlowProblem
from fem_band.dynamics.spaces import mesh_from_nodes
from fem_band.dynamics2d.analysis import field_weights
from fem_band.dynamics2d.band import band_steady, parse_band
from fem_band.dynamics2d.problem import FlowProblem2D
from fem_band.spectra.fem.kx import KxSettings, KxSolver
from fem_band.spectra.result import Mode


@dataclass(frozen=True)
class Init2D:
    kind: str  #: "mode2d", "noise", "none" or "state"
    kx: float = 0.0
    n: int = 1
    seed: int = 0
    path: str = ""  #: "state": a state file written by evolve2d (api.write_state2d)


def parse_init2d(text: str) -> Init2D:
    m = re.fullmatch(r"mode2d:([-+0-9.eE]+)(?::(\d+))?", text)
    if m:
        try:
            k = float(m.group(1))
        except ValueError:
            k = math.nan
        n = int(m.group(2) or 1)
        if math.isfinite(k) and k != 0 and n >= 1:
            return Init2D("mode2d", kx=k, n=n)
    m = re.fullmatch(r"noise:(\d+)", text)
    if m:
        return Init2D("noise", seed=int(m.group(1)))
    if text == "none":
        return Init2D("none")
    if text.startswith("state:") and len(text) > 6:
        return Init2D("state", path=text[6:])
    raise InputError(
        f"init = {text!r} is not one of: mode2d:K[:n] (K != 0 finite, n >= 1), noise:SEED, none, state:PATH"
    )


def check_base(text: str) -> str:
    if text == "uniform" or (text.startswith("file:") and len(text) > 5) or parse_band(text) is not None:
        return text
    raise InputError(f"base = {text!r} is not one of: uniform, file:PATH, band:N[:SIGN]")


def base_key(text: str) -> str:
    """``text`` as a state file records its base: ``band:N[:SIGN]`` written out as ``band:N:SIGN``
    (``band:1``, ``band:01`` and ``band:1:+1`` are one base), the others as given."""
    spec = parse_band(text)
    return text if spec is None else f"band:{spec.n}:{spec.sign}"


def kx_multiple(kx: float, Lx: float) -> int:
    """m with kx = 2π m / L_x (InputError if kx does not fit the periodic strip)."""
    m = kx * Lx / (2 * math.pi)
    if abs(m - round(m)) > 1e-9 * max(1.0, abs(m)) or round(m) == 0:
        raise InputError(
            f"init: kx = {kx:g} is outside the allowed values: a nonzero multiple of "
            f"2 pi / Lx = {2 * math.pi / Lx:.12g}"
        )
    return int(round(m))


def line_problem(pb: FlowProblem2D) -> FlowProblem:
    """The 1D flow on the strip's y nodes and degree (for files and the k_x base)."""
    return FlowProblem(pb.model, pb.nu_bar, pb.H_value, pb.e_value, mesh=pb.y_mesh, degree=pb.degree)


def base_state(pb: FlowProblem2D, p1: FlowProblem, base: str, info: dict[str, object] | None = None) -> np.ndarray:
    """The x-invariant base as a 2D vector; ``band:N[:SIGN]`` (:mod:`.band`) puts its numbers
    (the band solver's state, the Newton solve on the strip's y nodes) into ``info``."""
    check_base(base)
    if base == "uniform":
        return pb.uniform_vector()
    spec = parse_band(base)
    if spec is not None:
        sb = band_steady(p1, spec)
        if info is not None:
            info.update(sb.summary())
        x1 = sb.x
    else:
        x1 = load_state(p1, base[5:], param="base")
    prof = {name: p1.field(x1, i) for name, i in (("nu", 0), ("u", 1), ("v", 2), ("theta", 3))}
    x = pb.from_profiles(prof)
    x[pb.wall_dofs] = pb.wall_values
    x[pb.nu_dofs()] += pb.nu_bar - pb.mass(x)
    pb.check_state(x, f"base = {base}")
    return x


def kx_solver(pb: FlowProblem2D, x_base: np.ndarray) -> KxSolver:
    """The k_x solver of the base state, on the strip's y nodes and degree."""
    # The 2D run evolves the discrete operator of the strip's own y nodes and degree, so its
    # linear phase follows the discrete eigenpairs there, resolved or not: the per-eigenvector
    # resolution check (which asks whether a pair approximates the continuous one) is off. How
    # well those pairs approximate the continuum is what the refinement tests measure.
    settings = KxSettings(artefact_tol=math.inf)
    E = KxSolver(pb.model, degree=pb.degree, mesh=mesh_from_nodes(pb.strip.y_nodes), settings=settings)
    if np.allclose(x_base, pb.uniform_vector(), rtol=0, atol=0):
        E.set_uniform(pb.uniform)
    else:
        import fem_band.core.compat as compat

        U = compat.dolfinx.fem.Function(E.V)
        for i, (dofs, yi) in enumerate(zip(E.layout.dofs, E.layout.coords)):
            ys, fs = profile(pb, x_base, i)
            U.x.array[dofs] = np.interp(yi, ys, np.exp(fs) if i == 3 else fs)
        E.set_base(U, pb.H_value, pb.e_value)
    return E


def kx_mode(pb: FlowProblem2D, x_base: np.ndarray, kx: float, n: int, E: KxSolver | None = None) -> Mode:
    """The n-th leading eigenmode at kx of the base state, on the strip's y nodes and degree."""
    E = E or kx_solver(pb, x_base)
    spec = E.solve(kx, max(4, n + 2), vectors=True)
    if len(spec.modes) < n:
        raise InputError(f"init = mode2d:{kx:g}:{n}: only {len(spec.modes)} eigenvalues found at kx = {kx:g}")
    return spec.modes[n - 1]


def strip_growth_rate(pb: FlowProblem2D, x_base: np.ndarray, E: KxSolver | None = None) -> float:
    """The largest linear growth rate of the base over the x-harmonics the strip carries
    (k_x = 2π m/L_x, m = 0 … N_x/2): the guard of a steady stop (an unstable base with a
    perturbation too small to have grown yet moves at ≈ this rate times its size, below
    any fixed steady-tol; it must not be called steady)."""
    E = E or kx_solver(pb, x_base)
    rates = []
    for m in range(pb.strip.nx // 2 + 1):
        spec = E.solve(2 * math.pi * m / pb.Lx, 2)
        rates += [float(md.value.real) for md in spec.modes[:1]]
    return max(rates) if rates else math.nan


def profile(pb: FlowProblem2D, x: np.ndarray, i: int) -> tuple[np.ndarray, np.ndarray]:
    """(y, values) of field i of an x-invariant state x (its nodes at x = 0)."""
    xs, ys = pb.xy[i]
    at = np.isclose(xs, 0.0, atol=1e-12 * pb.Lx)
    o = np.argsort(ys[at])
    return ys[at][o], x[pb.sub[i][1]][at][o]


def mode_basis(pb: FlowProblem2D, x_base: np.ndarray, mode: Mode, kx: float) -> tuple[np.ndarray, np.ndarray]:
    """(Re, Im) of X̂(y) e^{i kx x} in the 2D unknowns (θ' = T'/T_base)."""
    assert mode.vector is not None
    out = []
    T_base = np.exp(x_base[pb.sub[3][1]])
    for part in (np.real, np.imag):
        X = np.zeros(pb.size)
        for name, i in (("nu", 0), ("u", 1), ("v", 2), ("T", 3)):
            y, f = mode.vector[name]
            f = np.asarray(f, dtype=complex)
            xs, ys = pb.xy[i]
            g = (np.interp(ys, y, f.real) + 1j * np.interp(ys, y, f.imag)) * np.exp(1j * kx * xs)
            X[pb.sub[i][1]] = part(g) / (T_base if i == 3 else 1.0)
        out.append(X)
    return out[0], out[1]


#: inverse iterations at most, and the relative residual ‖A v − λ B v‖/‖A v‖ they must reach
PROJECTION_ITERATIONS = 60
PROJECTION_RESIDUAL = 1e-11
#: least weighted cosine between the 2D eigenvector and the interpolated k_x mode it came from
PROJECTION_COSINE = 0.9


@dataclass(frozen=True)
class DiscreteMode:
    """The eigenpair of the 2D operator (linearised about the base) nearest the k_x mode:
    ``value`` ω₂ (X' ∝ e^{ω₂ t}), ``basis`` (Re, Im) of its eigenvector, phased and scaled to
    match the interpolated X̂(y) e^{i k x} in weighted least squares, ``cosine`` their weighted
    cosine, ``iterations`` and ``residual`` of the inverse iteration."""

    value: complex
    basis: tuple[np.ndarray, np.ndarray]
    cosine: float
    iterations: int
    residual: float


def discrete_mode(
    pb: FlowProblem2D, x_base: np.ndarray, mode: Mode, basis: tuple[np.ndarray, np.ndarray]
) -> DiscreteMode:
    """The projection of the k_x mode onto the 2D operator's own eigenvector.

    The k_x mode interpolated into the strip (``basis``: X̂(y) e^{ikx} at the nodes) is not an
    eigenvector of the 2D discrete operator: it differs from the nearest one by the
    x-interpolation error, O((k h)^{p+1}), and that difference is a mixture of the operator's
    other eigenvectors at the same Bloch wavenumber — the other physical modes and the intra-cell
    ones of ν, which has no x-diffusion. Each decays at its own rate and bends ln|z| along the fit
    window. Started from the eigenvector itself, the linear phase is one exponential and the
    measured rate is the 2D operator's eigenvalue ω₂ up to the time stepper's and the fit's
    error; ω₂ − ω (the k_x solver's) is the x-discretisation error alone.

    Shift-invert inverse iteration on −∂F/∂U v = ω ∂F/∂U̇ v (the Jacobian of the time-stepping
    residual at the steady base; the wall rows are identity rows in the first and zero in the
    second, so the eigenvector has zero wall values) at the shift ω of the k_x solver, started
    from the interpolated mode. ConvergenceError (exit 3) if it does not reach
    ``PROJECTION_RESIDUAL`` or lands on a vector unlike the mode (weighted cosine below
    ``PROJECTION_COSINE``)."""
    import scipy.sparse.linalg as sla

    zero = np.zeros(pb.size)
    J0 = pb.jacobian(x_base, zero, 0.0).tocsc()
    B = (pb.jacobian(x_base, zero, 1.0).tocsc() - J0).tocsc()
    A = -J0
    sigma = complex(mode.value)
    g = basis[0] + 1j * basis[1]
    w = field_weights(pb, *basis)
    try:
        lu = sla.splu((A - sigma * B).astype(complex).tocsc())
    except RuntimeError as err:  # exactly singular: the shift is an eigenvalue of the 2D operator to rounding
        raise ConvergenceError(f"init: the 2D operator is singular at the k_x mode's shift {sigma:.6g}") from err
    v = g / np.linalg.norm(w * g)
    lam, res, it = sigma, math.inf, 0
    while it < PROJECTION_ITERATIONS:
        it += 1
        v = lu.solve(B @ v)
        v /= np.linalg.norm(w * v)
        Av, Bv = A @ v, B @ v
        lam = complex(np.vdot(Bv, Av) / np.vdot(Bv, Bv))
        res = float(np.linalg.norm(Av - lam * Bv) / max(np.linalg.norm(Av), 1e-300))
        if res <= PROJECTION_RESIDUAL:
            break
    if res > PROJECTION_RESIDUAL:
        raise ConvergenceError(
            f"init: the 2D eigenvector of the k_x mode did not converge ({it} inverse iterations, residual {res:.2g})"
        )
    c = complex(np.vdot(w * v, w * g) / np.vdot(w * v, w * v))  # least-squares phase and scale onto g
    v = c * v
    cosine = float(abs(np.vdot(w * v, w * g)) / (np.linalg.norm(w * v) * np.linalg.norm(w * g)))
    if cosine < PROJECTION_COSINE:
        raise ConvergenceError(
            f"init: the 2D eigenvalue nearest the k_x mode ({lam:.6g}) has an eigenvector unlike the mode "
            f"(weighted cosine {cosine:.3g} < {PROJECTION_COSINE}): the strip does not resolve the mode"
        )
    return DiscreteMode(lam, (v.real.copy(), v.imag.copy()), cosine, it, res)


def zero_crossings(y: np.ndarray, f: np.ndarray) -> int:
    """Sign changes of a real profile along y (values below 1e-6 of its largest ignored)."""
    g = np.asarray(f)[np.argsort(y)]
    s = np.sign(g[np.abs(g) > 1e-6 * np.abs(g).max()])
    return int(np.sum(s[1:] != s[:-1]))


#: least max |ν'| / max |X'| of the k_x = 0 mode that ``y_mode`` adds (a density mode: ~1 at
#: uniform A ν 0.5 H 50 and 150; a thermal mode: ~1e-15)
Y_MODE_DENSITY_SHARE = 1e-6


def y_only_direction(pb: FlowProblem2D, x_base: np.ndarray, E: KxSolver) -> tuple[Mode, np.ndarray, int]:
    """The leading x-invariant (k_x = 0) eigenmode of the base as a 2D direction: (its mode,
    the real vector normalised to max |ν'| = 1, its mode number n = zero crossings of ν̂).

    An eigenvector of a real eigenvalue is real up to a phase: it is turned by the phase of
    its largest ν entry and its real part taken; the sign is that of the 1D convention
    (:func:`fem_band.spectra.result.orientation`: a non-negative cos(nπ(y + ½)) coefficient
    of ν̂), so ``y_mode`` names the same member of a pair as ``evolve --init mode:n``."""
    from fem_band.spectra.result import orientation

    mode = kx_mode(pb, x_base, 0.0, 1, E)
    if abs(mode.value.imag) > 1e-12 * max(1.0, abs(mode.value)):
        raise InputError(
            f"y_mode: the leading k_x = 0 mode of the base is travelling ({mode.value:.6g}); "
            "the allowed case is a real (stationary) leading mode"
        )
    Br, Bi = mode_basis(pb, x_base, mode, 0.0)
    g = Br + 1j * Bi
    nu = pb.nu_dofs()
    # normalised to max |ν'| = 1, a mode without a density part would be rounding noise blown up
    # (y-stable bases: the leading k_x = 0 mode of dilute uniform A, ν 0.05 H 20, is a thermal one,
    # |ν'| 4e-15 of |θ'|, whose "unit" direction put θ' ~ 1e14 into the start; measured)
    share = float(np.abs(g[nu]).max() / max(np.abs(g).max(), 1e-300))
    if share < Y_MODE_DENSITY_SHARE:
        raise InputError(
            f"y_mode: the leading k_x = 0 mode of the base ({mode.value.real:.6g}) has no density part "
            f"(max |nu'| is {share:.2g} of its largest field); the allowed case is a leading mode with "
            f"max |nu'| >= {Y_MODE_DENSITY_SHARE:g} of it"
        )
    g = g * np.exp(-1j * np.angle(g[nu][np.argmax(np.abs(g[nu]))]))
    d = g.real / np.abs(g.real[nu]).max()
    ys, fs = profile(pb, d, 0)
    n = zero_crossings(ys, fs)
    return mode, d * orientation(ys, fs, max(n, 1)), n


def noise2d(pb: FlowProblem2D, x_base: np.ndarray, amplitude: float, seed: int) -> np.ndarray:
    rng = np.random.default_rng(int(seed))
    d = np.zeros(pb.size)
    d[pb.nu_dofs()] = rng.standard_normal(pb.nu_dofs().size)
    d[pb.nu_dofs()] -= pb.mass(d)
    d *= float(amplitude) / np.abs(d).max()
    return x_base + d


__all__ = [
    "DiscreteMode",
    "Init2D",
    "base_state",
    "check_base",
    "discrete_mode",
    "kx_mode",
    "kx_solver",
    "kx_multiple",
    "line_problem",
    "mode_basis",
    "noise2d",
    "parse_init2d",
    "profile",
    "strip_growth_rate",
    "y_only_direction",
    "zero_crossings",
]

"""``--base band:N[:SIGN]`` (fem_band.dynamics2d.band): the band solver's state solved on the
strip's y nodes and degree, against the band solver's own state (its β_d converging to it under
y-refinement, its sign, its mass), a steady state of the 2D strip, and bad N/SIGN refused."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("dolfinx")

from fem_band.core.errors import InputError  # noqa: E402
from fem_band.dynamics.problem import FlowProblem  # noqa: E402
from fem_band.dynamics2d.band import BandSpec, band_steady, parse_band  # noqa: E402
from fem_band.dynamics2d.initial import base_state, line_problem  # noqa: E402
from fem_band.dynamics2d.problem import FlowProblem2D  # noqa: E402


def test_band_base_converges_to_the_band_solvers_state_under_y_refinement() -> None:
    """Banded A, ν̄ 0.5, H 50, n = 1 (the band solver: wall24, degree 6, β_d 0.26719856475).
    Measured relative β_d differences: uniform8 Q3 1.2e-6, uniform8 Q4 2.7e-9, uniform16 Q4
    1.2e-12 (the discretisation error of the time stepper's equations, ≈ order 11 in h at Q4);
    the Newton residual at rounding (≤ 1.5e-17) and the mass ν̄ exactly."""
    rel = []
    for mesh, degree in (("uniform8", 3), ("uniform8", 4), ("uniform16", 4)):
        p1 = FlowProblem("A", 0.5, 50.0, 0.9, mesh=mesh, degree=degree)
        sb = band_steady(p1, BandSpec(1, 1))
        assert sb.residual <= 1e-15
        assert abs(p1.mass(sb.x) - 0.5) <= 1e-14
        assert abs(p1.beta_d(sb.x) - sb.beta_d) == 0.0
        rel.append(abs(sb.beta_d / sb.beta_d_band - 1))
        y, nu = p1.field(sb.x, 0)
        assert abs(nu.max() - sb.nu_max_band) <= 1e-3 and abs(nu.min() - sb.nu_min_band) <= 1e-3
    assert rel[0] <= 5e-6 and rel[1] <= 1e-8 and rel[2] <= 1e-11
    assert rel[1] <= 1e-2 * rel[0] and rel[2] <= 1e-2 * rel[1]


def test_band_base_sign_picks_the_member_of_the_pair() -> None:
    """n = 2 at H 150: sign −1 is the dense core (the cos(2π(y + ½)) coefficient of ν − ν̄
    negative: dilute at both walls), sign +1 its mirror; the same β_d (measured 3.7e-5 from the
    band solver's on uniform8 Q4)."""
    p1 = FlowProblem("A", 0.5, 150.0, 0.9, mesh="uniform8", degree=4)
    amp, bd = {}, {}
    for sign in (1, -1):
        sb = band_steady(p1, BandSpec(2, sign))
        y, nu = p1.field(sb.x, 0)
        amp[sign] = 2 * np.trapezoid((nu - 0.5) * np.cos(2 * np.pi * (y + 0.5)), y)
        bd[sign] = sb.beta_d
        assert abs(sb.beta_d / sb.beta_d_band - 1) <= 1e-4
    assert amp[-1] < -0.3 and amp[1] > 0.3 and abs(amp[1] + amp[-1]) <= 1e-8
    assert abs(bd[1] - bd[-1]) <= 1e-12


def test_band_base_extended_in_x_is_steady_on_the_strip() -> None:
    """The 2D residual at rest at the extended base is at rounding; the band solver's state
    merely interpolated onto the same nodes (what a band CSV as ``file:`` base gives) is not,
    by many orders: its relaxation is what made a probe from the CSV take hundreds of tiny
    steps (docs/dynamics2d.md)."""
    pb = FlowProblem2D("A", 0.5, 150.0, 0.9, Lx=np.pi, nx=3, y_mesh="uniform8", degree=4)
    p1 = line_problem(pb)
    info: dict[str, object] = {}
    x = base_state(pb, p1, "band:2:-1", info)
    assert info["band"] == 2 and info["sign"] == -1
    zero = np.zeros(pb.size)
    r_band = float(np.max(np.abs(pb.residual(x, zero))))
    from fem_band.banded.api import banded_state

    st, _ = banded_state("A", 0.5, 150.0, 0.9, mode=2, sign=-1, stability=False)
    prof = st.profile()
    y = np.asarray(prof["y"])
    xi = pb.from_profiles({"nu": (y, prof["nu"]), "u": (y, prof["u"]), "T": (y, prof["T"])})
    xi[pb.wall_dofs] = pb.wall_values
    r_interp = float(np.max(np.abs(pb.residual(xi, zero))))
    assert r_band <= 1e-16 and r_interp >= 1e4 * r_band


@pytest.mark.parametrize("text", ["band:0", "band:101", "band:2:2", "band:2:0", "band:x", "band:", "band:2:-1:3"])
def test_bad_band_spec_names_the_base(text: str) -> None:
    with pytest.raises(InputError, match="base = "):
        parse_band(text)


def test_band_spec_defaults_to_sign_plus_one() -> None:
    assert parse_band("band:3") == BandSpec(3, 1) and parse_band("band:2:-1") == BandSpec(2, -1)
    assert parse_band("uniform") is None


def test_cli_band_base_reports_its_band_in_the_json() -> None:
    """The command line takes ``--base band:1`` (sign +1) and reports the band solver's numbers
    and the solved base's (≈ 4 s: H 50, N_x 3 × uniform8, Q3, t ≤ 1)."""
    import json
    import subprocess
    import sys

    r = subprocess.run(
        [sys.executable, "-m", "fem_band", "evolve2d", "--model", "A", "--nu", "0.5", "--H", "50", "--Lx", "1570.8"]
        + ["--cells", "3", "8", "--degree", "3", "--base", "band:1", "--init", "none", "--t-end", "1", "--json"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    b = json.loads(r.stdout)["base_band"]
    assert b["band"] == 1 and b["sign"] == 1 and b["steady_residual"] <= 1e-15
    assert abs(b["beta_d"] / b["beta_d_band_solver"] - 1) <= 5e-6  # measured 1.2e-6 (uniform8, Q3)


def test_band_base_just_above_H_N_is_not_the_uniform_state_in_disguise() -> None:
    """A, ν̄ 0.5, H 37.21 (H_1 = 37.2061): the band solver's state there had a ν range of 1e-12
    (the uniform shear, not the band of range ≈ 0.008 that √(H − H_1) scaling from H 37.25, range
    0.027, predicts; the continuation's guess at its target is fixed since, test_banded's
    test_a_band_just_above_its_pitchfork_is_the_band_not_uniform_shear). The base must not be
    that uniform state under the band's name: either a band (ν range ≥ 1e-3) or a
    ConvergenceError saying the state is uniform shear (it was 'did not converge', the Newton
    steps stalling at 1e-10 on the near-singular Jacobian)."""
    from fem_band.core.errors import ConvergenceError

    p1 = FlowProblem("A", 0.5, 37.21, 0.9, mesh="uniform8", degree=3)
    try:
        sb = band_steady(p1, BandSpec(1, 1))
    except ConvergenceError as err:
        assert "base = band:1:1" in str(err) and "uniform shear" in str(err)
    else:
        _, nu = p1.field(sb.x, 0)
        assert nu.max() - nu.min() >= 1e-3


@pytest.mark.parametrize("text", ["band:\u0661", "band:\uff12", "band:1:-\u0661"])
def test_band_spec_digits_are_ascii(text: str) -> None:
    """Unicode decimal digits (Arabic-Indic one, fullwidth two) matched the pattern's \\d and int() read them."""
    with pytest.raises(InputError, match="base = "):
        parse_band(text)


def test_state_file_continued_about_another_base_is_refused(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """A state file of a run about the uniform base, continued with ``--base band:1``: the base sets
    the integrator's scaling and the reported perturbation and k_x, so the continuation is another
    run; it was accepted silently. Refused before anything is built, one InputError naming base."""
    from fem_band.dynamics.integrator import Settings
    from fem_band.dynamics2d.api import evolve2d

    strip = {"Lx": 2 * np.pi, "nx": 3, "y_mesh": "uniform3", "degree": 2}
    f = tmp_path / "s.npz"
    evolve2d("A", 0.5, 150, **strip, init="noise:0", amplitude=1e-3, settings=Settings(t_end=0.1), checkpoint=f)
    with pytest.raises(InputError, match=r"base = 'band:1' is not the base of init = state:.*'uniform'"):
        evolve2d("A", 0.5, 150, **strip, base="band:1", init=f"state:{f}", settings=Settings(t_end=1.0))


def test_base_key_writes_one_band_one_way() -> None:
    from fem_band.dynamics2d.initial import base_key

    assert base_key("band:1") == base_key("band:01") == base_key("band:1:+1") == "band:1:1"
    assert base_key("band:2:-1") == "band:2:-1" and base_key("uniform") == "uniform"


def test_cli_band_base_beyond_the_density_limit_is_one_line_naming_base() -> None:
    """B, ν̄ 0.5, H 50: the band solver's branch of mode 1 ends at the limit density (fold at
    H 15.47, last state at H 4.58) before H 50: exit 3, one line, naming the base it was for
    (it was the band solver's line alone, which says nothing of --base)."""
    import subprocess
    import sys

    r = subprocess.run(
        [sys.executable, "-m", "fem_band", "evolve2d", "--model", "B", "--nu", "0.5", "--H", "50", "--Lx", "3"]
        + ["--cells", "3", "8", "--degree", "3", "--base", "band:1", "--init", "none", "--t-end", "1"],
        capture_output=True,
        text=True,
    )
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 3 and len(lines) == 1, r.stderr
    assert "base = band:1:1" in lines[0] and "limit density" in lines[0]

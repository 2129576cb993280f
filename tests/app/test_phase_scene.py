"""``fem-band scene phase`` for any model, the two-lobe and Loose–Hess scenes.

The phase diagram of a model defined here (not in the library) renders through
the CLI; its grid is checked against the analytical route point by point
(FEM, 1e-8 relative, the scenes' target) and its neutral contour against the
closed-form H_1(ν) (5.1).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from fem_band.app.cli.main import main
from fem_band.app.scenes import paper
from fem_band.app.scenes.cache import Cache
from fem_band.app.scenes.engine import Context
from fem_band.app.scenes.render import render
from fem_band.physics.models import Model, get_model, register
from fem_band.physics.uniform import critical_densities, neutral_gap

SP = math.sqrt(math.pi)


@register("test_phase_soft", "test model for scene phase: A with chi = (1-7nu/16)/(1-nu/0.86)^1.9")
class PhaseSoft(Model):
    """Model A's structure with a softer contact value, diverging at 0.86."""

    nu_limit = 0.86

    def chi(self, nu):
        return (1.0 - 7.0 * nu / 16.0) / (1.0 - nu / 0.86) ** 1.9

    def f1(self, nu, e, xp):
        return nu + 2 * nu**2 * self.chi(nu)

    def f2(self, nu, e, xp):
        c = self.chi(nu)
        return SP / (8 * c) + SP / 4 * nu + SP / 8 * (1 + 8 / math.pi) * nu**2 * c

    def f3(self, nu, e, xp):
        return 2 / SP * nu**2 * self.chi(nu)

    def f4(self, nu, e, xp):
        c = self.chi(nu)
        return SP / (2 * c) + 1.5 * SP * nu + SP * (2 / math.pi + 9 / 8) * nu**2 * c

    def f5(self, nu, e, xp):
        return 4 / SP * (1 - e**2) * nu**2 * self.chi(nu)


def _cli(tmp: Path, *argv: str) -> None:
    code = main(["scene", *argv, "--resolution", "coarse", "--out", str(tmp), "--no-cache", "--quiet"])
    assert code == 0


def test_phase_of_a_user_model_renders_and_matches_the_closed_form(tmp_path: Path) -> None:
    _cli(tmp_path, "phase", "--model", "test_phase_soft", "--method", "fem")
    name = "phase-test_phase_soft"
    for ext in ("png", "pdf", "npz", "json"):
        assert (tmp_path / f"{name}.{ext}").stat().st_size > 0
    rec = json.loads((tmp_path / f"{name}.json").read_text())
    acc = rec["accuracy"]["grid"]
    assert acc["points"] == 120 and acc["max_rel_eigenvalue"] <= 1e-8 and acc["failed_points"] == 0
    k = rec["key_numbers"]
    assert k["nu_cr"] == pytest.approx(critical_densities("test_phase_soft", 0.9), abs=1e-12)
    # unstable exactly where H > H_1(ν) (closed form; mode n becomes unstable at n H_1 > H_1),
    # checked at every grid point more than 2 % away from the neutral curve
    with np.load(tmp_path / f"{name}.npz") as z:
        nu, H, G = z["grid__nu"], z["grid__H"], z["grid__growth"]
    h1 = neutral_gap("test_phase_soft", nu, 0.9, 1)[:, None] * np.ones_like(H)[None, :]
    want = np.where(np.isfinite(h1), H[None, :] > h1, False)
    far = ~np.isfinite(h1) | (np.abs(H[None, :] - h1) > 0.02 * h1)
    assert far.sum() > 100 and np.array_equal((G > 0)[far], want[far])
    assert want.any() and (~want).any()
    assert k["instability"] == "stationary" and k["travelling_unstable_points"] == 0
    assert rec["inputs"]["grid"]["model"] == "test_phase_soft"
    assert rec["inputs"]["grid"]["nu"]["max"] < get_model("test_phase_soft").nu_limit


def test_phase_marks_travelling_regions_and_takes_e_and_params(tmp_path: Path) -> None:
    """A_d is unstable to travelling waves at low ν (fig3a); e and --param reach the grid."""
    _cli(tmp_path, "phase", "--model", "Ad", "--e", "0.8", "--param", "nu_max=0.85", "--method", "analytic")
    rec = json.loads((tmp_path / "phase-Ad-e0.8-nu_max=0.85.json").read_text())
    k = rec["key_numbers"]
    assert k["e"] == 0.8 and rec["inputs"]["grid"]["e"] == 0.8
    assert rec["inputs"]["grid"]["params"] == [["nu_max", 0.85]]
    assert k["travelling_unstable_points"] > 0 and k["travelling_unstable_nu_range"][0] < 0.2


def test_phase_names_are_as_exact_as_the_cache_keys(tmp_path: Path) -> None:
    """Issue 23 D2: e = 0.9000000001 was named phase-A-e0.9 and overwrote the e = 0.9 files."""
    assert paper.phase_name("A", 0.9) == "phase-A"
    assert paper.phase_name("A", 0.9000000001) == "phase-A-e0.9000000001"
    assert paper.phase_name("A", 0.8, (("nu_max", 0.85000000000000009),)) == "phase-A-e0.8-nu_max=0.8500000000000001"
    rng = np.random.default_rng(23)
    for e in rng.uniform(0.0, 1.0, 200):  # every float round-trips through its name
        assert float(paper.phase_name("A", float(e)).removeprefix("phase-A-e")) == e
    _cli(tmp_path, "phase", "--model", "A", "--method", "analytic")
    _cli(tmp_path, "phase", "--model", "A", "--e", "0.9000000001", "--method", "analytic")
    ours = json.loads((tmp_path / "phase-A.json").read_text())
    near = json.loads((tmp_path / "phase-A-e0.9000000001.json").read_text())
    assert ours["key_numbers"]["e"] == 0.9 and near["key_numbers"]["e"] == 0.9000000001
    assert ours["inputs"]["grid"]["e"] == 0.9 and "e = 0.9000000001" in near["caption"]


@pytest.mark.parametrize(
    "argv, word",
    [
        (["phase"], "model"),
        (["phase", "--model", "nope"], "model"),
        (["phase", "--model", "A", "--param", "bogus=1"], "bogus"),
        (["fig1", "--model", "A"], "phase only"),
        (["phase", "--model", "A", "--e", "1.5"], "e"),
    ],
)
def test_bad_phase_input_is_one_line_exit_2(argv, word, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    try:
        code = main(["scene", *argv, "--out", str(tmp_path)])
    except SystemExit as exc:  # argparse's own range check
        code = exc.code
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and word in err and "Traceback" not in err


def _ctx(tmp: Path) -> Context:
    return Context(method="analytic", level="coarse", cache=Cache(tmp / "cache", enabled=False), progress=False)


def test_gallery_lists_the_omitted_diagrams_and_the_paper_scenes() -> None:
    from fem_band.app.scenes.registry import scene_names

    names = set(scene_names())
    assert {f"phase-{m}" for m in paper.GALLERY} | {"two-lobe", "loose-hess"} <= names
    assert set(paper.GALLERY) == {"A0", "B", "D", "Bd", "Bkd"}


def test_two_lobe_scene_shows_two_lobes(tmp_path: Path) -> None:
    rec = render("two-lobe", _ctx(tmp_path), tmp_path)
    t = rec["key_numbers"]["two_lobes"]
    assert 71.0 < t["H1_peak"] < 72.5 and abs(t["nu_at_H1_peak"] - 0.7) < 0.01
    assert t["H1_at_nu_f_minus_0.02"] < 46 and t["H1_at_nu_f_plus_0.02"] < 46
    assert t["unstable_nu_runs_on_grid_at_H"]["runs"] == 2  # the grid column near H = 55: two lobes


def test_loose_hess_scene_n1_is_the_dynamic_friction_criterion(tmp_path: Path) -> None:
    rec = render("loose-hess", _ctx(tmp_path), tmp_path)
    for m in paper.LH_MODELS:
        k = rec["key_numbers"]["models"][m]
        assert k["nu_cr_at_n"]["1"] == pytest.approx(critical_densities(m, 0.9), abs=1e-10)
        assert k["n1_max_abs_difference"] <= 1e-10


def test_travelling_pair_of_c_and_d_grows_on_three_routes(tmp_path: Path) -> None:
    """docs/findings.md §1: the n = 1 travelling pair of C (ν = 0.70, H = 100) and D
    (ν = 0.709, H = 200) grows; Chebyshev and FEM give the analytical eigenvalue to 1e-10
    relative; the stationary mode still leads; the large-H onset is d(ν) = 0 of (3.12)."""
    ctx = Context(method="fem", level="coarse", cache=Cache(tmp_path / "c", enabled=False), progress=False)
    k = render("travelling-CD", ctx, tmp_path)["key_numbers"]
    for m, onset in (("C", 0.69809), ("D", 0.70586)):
        c = k[m]["check"]
        assert c["analytic"][0] > 0 and c["analytic"][1] > 0
        assert c["chebyshev_rel_deviation"] <= 1e-10 and c["fem_rel_deviation"] <= 1e-10
        assert c["leading_growth_stationary"] > 10 * c["analytic"][0]
        assert abs(k[m]["threshold_nu_large_H"] - onset) < 1e-5
        t = k[m]["threshold_nu_at_H"]
        assert t["100"] > t["200"] > t["1000"] > k[m]["threshold_nu_large_H"]  # falls with H towards it


@pytest.mark.parametrize("model, H, lo, hi", [("C", 100.0, 0.69858, 0.70988), ("D", 100.0, 0.70699, 0.70919)])
def test_travelling_pair_grows_in_a_window_whose_top_tends_to_nu_mu(model: str, H: float, lo: float, hi: float) -> None:
    """Issue 18 #8: the pair grows for lo < ν < hi, not above a density: Re ω of the
    analytical pair changes sign at both edges (the pair complex on both sides), and
    the upper edge approaches ν_μ = nu_limit as H grows."""
    a = paper.travelling_threshold(model, H)
    b = paper.travelling_upper_edge(model, H, a)
    assert abs(a - lo) < 5e-6 and abs(b - hi) < 5e-6
    for x, sign in ((a - 1e-7, -1), (a + 1e-7, 1), (b - 1e-7, 1), (b + 1e-7, -1)):
        w = paper.travelling_pair(model, x, H)
        assert w is not None and np.sign(w.real) == sign
    lim = get_model(model).nu_limit
    gaps = [lim - paper.travelling_upper_edge(model, h, paper.travelling_threshold(model, h)) for h in (100, 200, 1000)]
    assert 0 < gaps[2] < gaps[1] < gaps[0] and gaps[2] < 1e-5

"""The literate example ``examples/tour.py`` (the README's tour as code) runs and
its own checks hold: every cell asserts against the analytical route, a closed
form or a number the README prints, so a change that moves one of those numbers
fails here."""

from __future__ import annotations

import runpy
from pathlib import Path

import pytest

TOUR = Path(__file__).resolve().parents[2] / "examples" / "tour.py"


def test_the_tour_runs_and_checks_itself(tmp_path, monkeypatch, capsys):
    pytest.importorskip("dolfinx")
    monkeypatch.setenv("FEM_BAND_TOUR_OUT", str(tmp_path))
    runpy.run_path(str(TOUR), run_name="__main__")
    out = capsys.readouterr().out
    assert out.rstrip().endswith(f"tour done; files in {tmp_path}")
    assert (tmp_path / "band.csv").is_file() and (tmp_path / "scenes" / "fig8.json").is_file()


def test_the_tour_is_a_percent_script():
    """jupytext's percent format: a header naming it, then cells opened by ``# %%``."""
    text = TOUR.read_text()
    assert "format_name: percent" in text.split("# ---")[1]
    assert text.count("\n# %% [markdown]") >= 6 and text.count("\n# %%\n") >= 6

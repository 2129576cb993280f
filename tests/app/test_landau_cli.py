"""``fem-band landau``: the JSON contract, the text output, bad input (exit 2)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

pytest.importorskip("dolfinx")

ENV = {**os.environ, "PYTHONWARNINGS": "ignore"}
POINT = ("--model", "A", "--nu", "0.5", "--H", "37.3")


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "fem_band", "landau", *args], capture_output=True, text=True, env=ENV, timeout=300
    )


def test_json_is_one_object_with_the_issue_keys_and_the_api_values() -> None:
    from fem_band.banded.landau import landau

    r = run(*POINT, "--order", "5", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    for key in ("c", "b", "a3", "a5"):
        assert set(out[key]) == {"real", "imag"} and out[key]["imag"] == 0.0
    for key in ("kind", "amplitude_equilibrium", "amplitude_threshold", "nu_deviation_predicted", "H_fold_predicted"):
        assert key in out
    assert out["kind"] == "supercritical" and out["complete"] is True and "cos(n pi" in out["convention"]
    api = landau("A", 0.5, 37.3, order=5)
    assert out["a3"]["real"] == pytest.approx(api.a3, rel=1e-12)
    assert out["nu_deviation_predicted"] == pytest.approx(api.nu_deviation_predicted, rel=1e-12)


def test_text_output_names_the_kind_and_the_coefficients() -> None:
    r = run(*POINT)
    assert r.returncode == 0, r.stderr
    assert "bifurcation: supercritical" in r.stdout and "a3 = " in r.stdout and "convention:" in r.stdout


@pytest.mark.parametrize(
    "argv,needle",
    [
        ((*POINT, "--order", "4"), "order = 4"),
        ((*POINT, "--order", "7"), "order = 7"),
        ((*POINT, "--mode", "0"), "mode = 0"),
        (("--model", "A", "--nu", "0.5", "--H", "-1"), "H = -1"),
        (("--model", "A", "--nu", "1.2", "--H", "40"), "nu"),
        ((*POINT, "--degree", "1"), "degree = 1"),
    ],
)
def test_bad_input_gives_one_line_and_exit_2(argv: tuple[str, ...], needle: str) -> None:
    r = run(*argv)
    assert r.returncode == 2 and needle in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr and r.stdout == ""


@pytest.mark.parametrize("order", ["2", "4", "7", "x", "4.5", "nan"])
def test_order_refusal_states_the_allowed_values_not_a_range(order: str) -> None:
    """4 lies in [3, 5] but is refused: the message must name the two allowed values; so
    must it for a value that is no integer (it said "in the allowed range (-inf, inf)")."""
    r = run(*POINT, "--order", order)
    assert r.returncode == 2 and f"order = {order} is not one of: 3, 5" in r.stderr, r.stderr
    assert "[3, 5]" not in r.stderr and len(r.stderr.strip().splitlines()) == 1 and r.stdout == ""


def test_the_command_lines_orders_are_the_expansions() -> None:
    from fem_band.app.cli import landau as cli
    from fem_band.banded.landau import ORDERS

    assert cli.ORDERS == ORDERS

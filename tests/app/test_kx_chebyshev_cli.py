"""``eig --kx K --method chebyshev`` (issues 18 and 23): the automatic N search finishes complete
at the issue's point, and a k_x beyond the route's reach is one line and exit 2."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

ENV = {**os.environ, "PYTHONWARNINGS": "ignore"}
DILUTE = ("--model", "A", "--nu", "0.05", "--H", "5")


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "fem_band", *args], capture_output=True, text=True, env=ENV, timeout=300
    )


def test_auto_n_at_the_issue_point_is_complete() -> None:
    """Issue 18: it ran 310 s to N = 400 and came back incomplete; now N = 48, 72 and complete,
    the leader 8.1553157e-4 (explicit N = 48: the same to 1e-8) labelled stationary."""
    r = run("eig", *DILUTE, "--kx", "0.1", "--nev", "4", "--method", "chebyshev", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["complete"] and out["resolution"]["N_tried"] == [48, 72]
    lead = out["eigenvalues"][0]
    assert abs(lead["real"] - 8.1553157e-4) <= 1e-8 * 8.1553157e-4 + 5e-15 and lead["kind"] == "stationary"


@pytest.mark.parametrize("kx", ["1e6", "1e300", "5900"])
def test_kx_beyond_reach_is_one_line_and_exit_2(kx: str) -> None:
    """Issue 23 H6/T1: minutes, or an OverflowError; now the range of k_x at this state."""
    r = run("eig", *DILUTE, "--kx", kx, "--nev", "4", "--method", "chebyshev")
    assert r.returncode == 2, (r.returncode, r.stderr[-500:])
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr and r.stdout == ""
    assert f"kx = {float(kx):g} " in r.stderr and "|kx| <= 2631 " in r.stderr

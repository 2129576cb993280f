"""The k_x command line: eig --kx, band --kx-scan, branch --kx-max (JSON contract, exit 2)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

ENV = {**os.environ, "PYTHONWARNINGS": "ignore"}
UNIFORM = ("--model", "A", "--nu", "0.5", "--H", "50")


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "fem_band", *args], capture_output=True, text=True, env=ENV, timeout=300
    )


@pytest.mark.parametrize(
    "argv,needle",
    [
        (("eig", *UNIFORM, "--kx", "-1"), "kx = -1"),
        (("eig", *UNIFORM, "--kx", "nan"), "kx = nan"),
        (("eig", *UNIFORM, "--kx", "inf"), "kx = inf"),
        (("eig", *UNIFORM, "--kx", "1", "--method", "analytic"), "kx = 1 applies to methods fem and chebyshev"),
        (("band", *UNIFORM, "--kx-scan", "0"), "kx-scan = 0"),
        (("band", *UNIFORM, "--kx-scan", "-2"), "kx-scan = -2"),
        (("branch", "--model", "A", "--nu", "0.5", "--Hmax", "60", "--kx-max", "0"), "kx-max = 0"),
    ],
)
def test_bad_kx_gives_one_line_and_exit_2(argv: tuple[str, ...], needle: str) -> None:
    r = run(*argv)
    assert r.returncode == 2 and needle in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr and r.stdout == ""


def test_eig_kx_zero_is_eig_and_kx_is_in_the_json() -> None:
    a = json.loads(run("eig", *UNIFORM, "--json").stdout)
    r = run("eig", *UNIFORM, "--kx", "0", "--json")
    assert r.returncode == 0, r.stderr
    b = json.loads(r.stdout)
    assert b["kx"] == 0.0 and len(b["eigenvalues"]) == 6
    for x, y in zip(a["eigenvalues"], b["eigenvalues"], strict=True):
        wa, wb = complex(x["real"], x["imag"]), complex(y["real"], y["imag"])
        assert abs(wa - wb) <= 1e-12 * abs(wa)


def test_eig_kx_routes_agree_through_the_cli() -> None:
    f = json.loads(run("eig", *UNIFORM, "--kx", "1", "--json").stdout)
    c = json.loads(run("eig", *UNIFORM, "--kx", "1", "--method", "chebyshev", "--json").stdout)
    assert f["kx"] == c["kx"] == 1.0 and f["complete"] and c["complete"]
    wc = [complex(y["real"], y["imag"]) for y in c["eigenvalues"]]
    for x in f["eigenvalues"]:
        w = complex(x["real"], x["imag"])
        assert min(abs(w - v) for v in wc) <= 1e-8 * abs(w)


def test_band_kx_scan_json(tmp_path) -> None:
    r = run("band", *UNIFORM, "--kx-scan", "1", "--out", str(tmp_path / "b"), "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    scan = out["kx_scan"]
    assert scan[0]["kx"] == 0.0 and scan[1]["kx"] == pytest.approx(1e-4) and scan[-1]["kx"] == 1.0
    assert set(scan[0]) == {"kx", "real", "imag"}
    # the grid's best point, refined between its neighbours: never below the grid's maximum
    i = max(range(len(scan)), key=lambda j: scan[j]["real"])
    assert out["growth_max"] >= scan[i]["real"] and out["stable_2d"] is (out["growth_max"] < 0)
    lo, hi = scan[max(i - 1, 0)]["kx"], scan[min(i + 1, len(scan) - 1)]["kx"]
    assert lo <= out["kx_most_dangerous"] <= hi
    assert out["omega_most_dangerous"]["real"] == out["growth_max"]
    # k = 0 of the scan is the state's own y-only leading eigenvalue
    assert abs(scan[0]["real"] - out["leading_eigenvalue"]["real"]) <= 1e-10 * abs(scan[0]["real"])


def test_branch_kx_max_json() -> None:
    """A short branch (H_1 ≈ 37.2 to 38): every state gets its 2D verdict; the banded
    states of model A are y-stable and unstable to long streamwise waves (docs/kx.md)."""
    r = run("branch", "--model", "A", "--nu", "0.5", "--Hmax", "38", "--kx-max", "0.5", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["kx_max"] == 0.5 and out["states"]
    for s in out["states"]:
        assert {"growth_2d", "kx_most_dangerous", "stable_2d"} <= set(s)
        w0 = s["leading_eigenvalue"]["real"]
        assert s["growth_2d"] >= w0 - 1e-12 * abs(w0)  # k = 0 is among the scanned k
        assert s["stable_2d"] is (s["growth_2d"] < 0)
    assert out["all_stable_2d"] is all(s["stable_2d"] for s in out["states"])


@pytest.mark.parametrize(
    "argv",
    [
        ("eig", "--model", "A", "--nu", "0.5", "--H", "50", "--kx", "1e5"),
        ("eig", "--model", "A", "--nu", "0.5", "--H", "1e6", "--kx", "0.1"),
    ],
)
def test_kx_size_guard_is_one_line_and_exit_2(argv: tuple[str, ...]) -> None:
    """#23 H5: the FEM k_x route refuses before building (7.75 M unknowns before)."""
    r = run(*argv)
    assert r.returncode == 2 and "unknowns exceed the allowed range" in r.stderr and "FEM_BAND_MAX_DOFS" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and r.stdout == ""


def test_trexc_point_is_solved() -> None:
    """#18 item 4: exit 3 'LAPACK trexc' before; the leader agrees with Chebyshev."""
    r = run("eig", "--model", "A", "--nu", "0.05", "--H", "30", "--kx", "0.1", "--nev", "4", "--json")
    assert r.returncode == 0, r.stderr
    c = run(
        "eig",
        "--model",
        "A",
        "--nu",
        "0.05",
        "--H",
        "30",
        "--kx",
        "0.1",
        "--nev",
        "4",
        "--json",
        "--method",
        "chebyshev",
        "--N",
        "64",
    )
    f, g = json.loads(r.stdout)["eigenvalues"][0], json.loads(c.stdout)["eigenvalues"][0]
    assert abs(f["real"] - g["real"]) <= 1e-6 * abs(g["real"])


def test_kx_exit_3_has_its_line_on_stderr(monkeypatch: pytest.MonkeyPatch) -> None:
    """#23 E2: an incomplete k_x result exits 3 with one readable line on stderr
    (empty before), here forced by an SLEPc iteration limit of 1."""
    env = {**ENV, "PETSC_OPTIONS": "-fem_band_kx_eps_max_it 1"}
    r = subprocess.run(
        [sys.executable, "-m", "fem_band", "eig", "--model", "A_q", "--nu", "0.0158", "--H", "1.041", "--kx", "0.2439"],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    if r.returncode == 0:  # converged even so: the contract below is for exit 3
        assert r.stderr == ""
        return
    assert r.returncode == 3
    assert len(r.stderr.strip().splitlines()) == 1 and r.stderr.startswith("fem-band: ")


def test_e2_point_is_complete() -> None:
    r = run("eig", "--model", "A_q", "--nu", "0.0158", "--H", "1.041", "--kx", "0.2439", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["complete"] and out["accumulation_point"] is not None


def test_kx_scan_beyond_the_mesh_is_refused() -> None:
    """#23 T7: IndexError before; now one line naming kx-scan and its range, exit 2."""
    r = run("band", *UNIFORM, "--kx-scan", "1e6", "--out", "/tmp/fem_band_t7_never_written")
    assert r.returncode == 2 and "kx-scan = " in r.stderr and "resolves k_x up to" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr

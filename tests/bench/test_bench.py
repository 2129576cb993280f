"""The benchmark package: error metric, reports, targets, the Dedalus peer and the
memory probe (the scaled dispersion relation it uses is tested in tests/spectra/test_quartic.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fem_band.bench import measure as M
from fem_band.bench import report as R


def test_error_metric_counts_missed_eigenvalues() -> None:
    ref = np.array([1e-3, -0.01, -0.1 + 0.5j, -0.1 - 0.5j, -0.2, -0.3])
    e = M.errors(ref * (1 + 1e-9), ref)
    assert e["err_lead"] == pytest.approx(1e-9, rel=1e-6) and e["err6"] == pytest.approx(1e-9, rel=1e-6)
    missing = np.delete(ref, 1)
    e2 = M.errors(missing, ref)
    assert e2["err_lead"] == 0.0 and e2["err6"] > 0.5
    assert M.errors(np.array([]), ref)["err_lead"] == float("inf")


def _synthetic() -> dict:
    from fem_band.spectra.fem.eigen import default_cells

    recs = []
    for m, nu, H in M.POINTS:
        c0 = default_cells(H, M.E, 6)  # the default mesh of the point at degree 6 (20 or 34 cells)
        for p, c, err, t in ((6, c0, 1e-12, 0.04), (6, 5, 1e-12, 0.01), (2, 5, 1e-4, 0.005)):
            tt = {"median": t, "min": t, "max": t, "repeats": 3, "spread": 0.0}
            recs.append(
                {
                    "method": "fem",
                    "resolution": f"p={p},cells={c}",
                    "degree": p,
                    "cells": c,
                    "model": m,
                    "nu": nu,
                    "H": H,
                    "e": 0.9,
                    "err_lead": err,
                    "err6": err,
                    "t_cold": tt,
                    "t_amortised": tt,
                    "default": c == c0 and p == 6,
                }
            )
        tt = {"median": 0.02, "min": 0.02, "max": 0.02, "repeats": 3, "spread": 0.0}
        recs.append(
            {
                "method": "chebyshev",
                "resolution": "N=20",
                "N": 20,
                "model": m,
                "nu": nu,
                "H": H,
                "err_lead": 1e-13,
                "err6": 1e-2,
                "t_amortised": tt,
            }
        )
        t32 = {"median": 0.03, "min": 0.03, "max": 0.03, "repeats": 3, "spread": 0.0}
        recs.append(
            {
                "method": "chebyshev",
                "resolution": "N=32",
                "N": 32,
                "model": m,
                "nu": nu,
                "H": H,
                "err_lead": 1e-13,
                "err6": 1e-13,
                "t_amortised": t32,
            }
        )
        slow = {"median": 0.1, "min": 0.1, "max": 0.1, "repeats": 3, "spread": 0.0}
        recs.append(
            {
                "method": "dedalus-sparse",
                "resolution": "N=32",
                "N": 32,
                "model": m,
                "nu": nu,
                "H": H,
                "err_lead": 1e-13,
                "err6": 1e-13,
                "t_resolve": tt,
                "t_cold": slow,
            }
        )
        recs.append(
            {
                "method": "dedalus-sparse-sweep",
                "resolution": "N=32",
                "N": 32,
                "model": m,
                "nu": nu,
                "H": H,
                "err_lead": 1e-13,
                "err6": 1e-13,
                "t_amortised": slow,
                "t_resolve": tt,
                "t_cold": slow,
            }
        )
    return {"machine": R.machine(), "repeats": 3, "quick": True, "points": [list(p) for p in M.POINTS], "records": recs}


def test_targets_and_recommendation_from_records() -> None:
    pytest.importorskip("dolfinx")
    from fem_band.bench.cli import recommend, targets

    res = _synthetic()
    tg, rec = targets(res["records"], 6)
    v = {t["target"]: t["verdict"] for t in tg}
    assert any("FEM default" in k and val == "met" for k, val in v.items())
    # the target is the sweep mode: 0.04 s vs 0.1 s per point, ratio 0.4 <= 0.5
    sweep = [t for t in tg if "Dedalus sparse (sweep" in t["target"]]
    assert len(sweep) == 3 and all(t["verdict"] == "met" and "= 0.40" in t["measured"] for t in sweep)
    # the warm re-solve of identical matrices is context, not a verdict: 0.04 / 0.02 = 2, would miss by 4x
    warm = [t for t in tg if "Dedalus sparse (warm" in t["target"]]
    assert len(warm) == 3 and all("context" in t["target"] and "would miss by 4.0×" in t["verdict"] for t in warm)
    # context at equal accuracy of all 6: Chebyshev N = 32 (err6 1e-13 <= the FEM's 1e-12), 0.04 / 0.03
    eq = [t for t in tg if "cheapest Chebyshev N" in t["target"]]
    assert len(eq) == 3 and all("N=32" in t["measured"] and "= 1.33" in t["measured"] for t in eq)
    assert "degree 6, 5 cells" in recommend([r for r in res["records"] if r["method"] == "fem"], 6)
    # a slower sweep peer: the target is missed and says by how much (0.04 / 0.02 = 2 -> 4x)
    for r in res["records"]:
        if r["method"] == "dedalus-sparse-sweep":
            r["t_amortised"] = r["t_resolve"]
    tg2, _ = targets(res["records"], 6)
    sweep2 = [t for t in tg2 if "Dedalus sparse (sweep" in t["target"]]
    assert sweep2 and all(t["verdict"].startswith("MISSED") and "4.0×" in t["verdict"] for t in sweep2)
    # without sweep records (an old run) the target is not measured, not silently met
    tg3, _ = targets([r for r in res["records"] if r["method"] != "dedalus-sparse-sweep"], 6)
    assert all(t["verdict"] == "n/a" for t in tg3 if "Dedalus sparse (sweep" in t["target"])


def _stat(t: float) -> dict:
    return {"median": t, "min": t, "max": t, "repeats": 2}


def test_peer_sweep_records_from_a_peer_result() -> None:
    """The records of one peer result (as dedalus_peer.py writes it; no Dedalus needed):
    the sweep mode carries the per-point time, the sparse modes only the re-solve of the
    same matrices and the cold time, and the agreement of the sweep with the sparse run."""
    ref = np.array([0.0119, -0.0087, -0.13, -0.2, -0.3, -0.4])
    pair = lambda v: [[z.real, z.imag] for z in v]  # noqa: E731
    rec = {
        "label": ["C", 0.6, 30.0],
        "N": 32,
        "dense": pair(ref),
        "sparse": pair(ref * (1 + 1e-12)),
        "sweep": pair(ref * (1 + 2e-12)),
        "oracle": pair(ref),
        "oracle_sweep": pair(ref * (1 - 1e-12)),
        "mass_filtered_dense": 1,
        "mass_filtered_sparse": 1,
        "mass_filtered_sweep": 1,
        "t_build": _stat(0.05),
        "t_dense": _stat(0.02),
        "t_dense_warm": _stat(0.01),
        "t_sparse": _stat(0.03),
        "t_sparse_warm": _stat(0.005),
        "t_oracle": _stat(0.03),
        "t_oracle_warm": _stat(0.004),
        "t_sweep": _stat(0.07),
        "t_sweep_rebuild": _stat(0.06),
        "t_oracle_sweep": _stat(0.065),
        "sweep_points": 5,
        "sweep_leading_others": [[0.0117, 0.0], [0.0121, 0.0]],
        "sparse_k": 14,
        "target": 0.1,
        "oracle_target": [0.0219, 0.0],
    }
    out = {r["method"]: r for r in M.peer_records(rec, ref, {"N": 32}, sweep_refs=[0.0117, 0.0121])}
    assert set(out) == {
        "dedalus-dense",
        "dedalus-sparse",
        "dedalus-sparse-oracle",
        "dedalus-sparse-sweep",
        "dedalus-sparse-oracle-sweep",
    }
    sw = out["dedalus-sparse-sweep"]
    assert sw["t_amortised"]["median"] == 0.07 and sw["t_rebuild"]["median"] == 0.06
    assert sw["t_resolve"]["median"] == 0.005 and sw["t_cold"]["median"] == pytest.approx(0.08)
    assert sw["err_lead"] == pytest.approx(2e-12, rel=1e-3)
    assert sw["vs_sparse"] == pytest.approx(1e-12, rel=1e-3)  # same discretisation as dedalus-sparse
    assert sw["sweep_others_err_lead"] == 0.0 and sw["sweep_others_moved"] > 0.01
    assert out["dedalus-sparse-oracle-sweep"]["t_amortised"]["median"] == 0.065
    # a re-solve of identical matrices is no sweep point: the plain sparse modes have no per-point time
    assert "t_amortised" not in out["dedalus-sparse"] and "t_amortised" not in out["dedalus-sparse-oracle"]
    assert out["dedalus-sparse"]["t_resolve"]["median"] == 0.005
    # dense per point = rebuild + dense re-solve, said so
    assert out["dedalus-dense"]["t_amortised"]["median"] == pytest.approx(0.07)
    assert "rebuild" in out["dedalus-dense"]["t_amortised_note"]
    # an old peer result without the sweep: no sweep record, no per-point time for dense
    old = {k: v for k, v in rec.items() if not k.startswith(("sweep", "t_sweep", "oracle_sweep", "t_oracle_sweep"))}
    out_old = {r["method"]: r for r in M.peer_records(old, ref, {"N": 32})}
    assert "dedalus-sparse-sweep" not in out_old and "t_amortised" not in out_old["dedalus-dense"]


def test_report_outputs(tmp_path) -> None:
    pytest.importorskip("dolfinx")
    res = _synthetic()
    res["targets"] = [{"target": "x", "measured": "y", "verdict": "met"}]
    R.write_json_csv(res, tmp_path)
    R.pareto_plot(res, tmp_path)
    md = R.markdown(res)
    assert (tmp_path / "pareto.png").stat().st_size > 1000
    assert json.loads((tmp_path / "bench.json").read_text())["records"][0]["method"] == "fem"
    assert (tmp_path / "bench.csv").read_text().splitlines()[0].startswith("method")
    from fem_band.spectra.fem.eigen import default_cells

    rows = sum(md.count(f"| fem | p=6,cells={c} |") for c in {default_cells(H, M.E, 6) for _, _, H in M.POINTS})
    assert rows == 3 and "| x | y | met |" in md


def test_dedalus_absent_is_said_clearly(tmp_path) -> None:
    recs = M.dedalus_records([20], 1, venv=str(tmp_path / "none"))
    assert recs == [{"method": "dedalus", "skipped": recs[0]["skipped"]}]
    assert "scripts/bench-setup-dedalus" in recs[0]["skipped"]


@pytest.mark.skipif(M.dedalus_python() is None, reason="Dedalus venv absent (scripts/bench-setup-dedalus)")
def test_dedalus_peer_solves_the_same_problem() -> None:
    recs = M.dedalus_records([32], 1, points=[("C", 0.6, 30.0)])
    by = {r["method"]: r for r in recs}
    assert "error" not in by["dedalus-dense"], by["dedalus-dense"]
    # the peer, fed fem_band's coefficients, reproduces the analytic spectrum
    assert by["dedalus-dense"]["err6"] < 1e-8
    assert by["dedalus-sparse"]["err_lead"] < 1e-8
    assert by["dedalus-dense"]["mass_filtered"] == 1  # the mass mode was there and removed
    # the sweep mode (constant coefficient fields, matrices rebuilt per point) is the same
    # discretisation: same eigenvalues as the new-problem sparse solve, to rounding
    sw = by["dedalus-sparse-sweep"]
    assert sw["err6"] < 1e-8 and sw["vs_sparse"] < 1e-10
    # and the rebuild uses the new values: at ν(1 ± 1e-3, 2e-3) the leading eigenvalue
    # moved (> 1e-3 relative) and matches those points' own analytic reference
    assert sw["sweep_others_moved"] > 1e-3 and sw["sweep_others_err_lead"] < 1e-8
    assert by["dedalus-sparse-oracle-sweep"]["vs_sparse"] < 1e-10


def test_banded_hook_measures_beta_d_error_vs_time(monkeypatch) -> None:
    """The hook times banded states per mesh/degree option against a finer
    reference; a light configuration here (the bench runs BENCH_OPTIONS at H = 125)."""
    pytest.importorskip("dolfinx")
    cases = M.bench_cases(H=45.0, options=[("wall8", 6), ("wall12", 6)], reference=("wall24", 6))
    recs = M.banded_records(1, cases)
    assert [r["method"] for r in recs] == ["banded", "banded"]
    assert all(r["t_amortised"]["median"] > 0 for r in recs)
    assert recs[1]["err_lead"] < recs[0]["err_lead"] < 1e-4  # finer option, smaller error
    assert recs[1]["err_lead"] < 1e-8


def test_memory_probe_runs_in_a_subprocess() -> None:
    pytest.importorskip("dolfinx")
    rec = M.memory_record(2, 2, degree=3, cells=4)
    assert "error" not in rec, rec
    assert rec["points"] == 4 and 20 < rec["peak_rss_mb"] < 2000 and rec["extrapolated"]


def test_cli_registers_bench() -> None:
    from fem_band.app.cli.main import build_parser
    from fem_band.bench import cli

    args = build_parser(extra=(cli,)).parse_args(["bench", "--quick", "--json", "--out", "x"])
    assert args.quick and args.json and args.out == "x" and callable(args.func)


def test_sections_and_bad_section_name(tmp_path, capsys, monkeypatch) -> None:
    from fem_band.bench.cli import section_of
    from fem_band.launcher import main

    assert [section_of(m) for m in ("fem", "fem-fresh-jit", "dedalus-sparse-oracle", "analytic-scaled", "grid")] == [
        "fem",
        "fem",
        "dedalus",
        "analytic",
        "grid",
    ]
    monkeypatch.setenv("FEM_BAND_BENCH_CHILD", "1")  # no re-exec in the test process
    assert main(["bench", "--sections", "fem,nonsense", "--out", str(tmp_path)]) == 2
    assert "sections" in capsys.readouterr().err


def test_dedalus_peer_reads_the_transport_coefficients() -> None:
    """The peer's equation coefficients are the fields of physics.transport's
    UniformCoefficients (as measure.py sends them, JSON floats): at H = 1 they are the
    H-free linear coefficients of every route (exact: sums of the same numbers)."""
    from fem_band.bench import dedalus_peer
    from fem_band.physics.models import get_model
    from fem_band.physics.transport import linear_coefficients, uniform_coefficients

    coef = {k: float(v) for k, v in uniform_coefficients(get_model("A"), 0.5, 1.0, 0.9).as_dict().items()}
    p = dedalus_peer._param_values(json.loads(json.dumps(coef)))
    L = linear_coefficients(get_model("A"), 0.5, 0.9)
    assert set(p) == set(dedalus_peer.PARAMS)
    assert p["n0"] == 0.5 and p["mu0"] == L.mu and p["kappa0"] == L.kappa and p["p_nu"] == L.p_nu
    assert p["zm"] == L.visc and p["q_T"] == L.src_theta
    assert p["q_nu"] == pytest.approx(L.src_nu * L.tau, rel=1e-15)

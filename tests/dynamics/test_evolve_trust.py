"""``fem-band evolve`` as trustworthy as the core (issues 18 item 6, 23): the measured rate
at the default settings, the steady test near unstable uniform shear, bounded retries,
steps and memory, the vacuum stop, bad files and options, outputs written once and
atomically, rank 0 under mpirun, the resolved linear rate, the mode-2 sign."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from fem_band.core.compat import PETSc
from fem_band.core.errors import ConvergenceError, InputError
from fem_band.dynamics import api
from fem_band.dynamics.api import evolve
from fem_band.dynamics.initial import initial_state, load_state, parse_init, perturbation, uniform_spectrum
from fem_band.dynamics.integrator import ROWS, Integrator, Settings
from fem_band.dynamics.problem import FlowProblem
from fem_band.dynamics.series import Thinned

ENV = {**os.environ, "PYTHONWARNINGS": "ignore"}
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
A = ["--model", "A", "--nu", "0.5", "--H", "50"]
SMALL = ["--mesh", "wall8", "--degree", "4", "--no-branches"]


def cli(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "fem_band", "evolve", *args],
        capture_output=True,
        text=True,
        env={**ENV, "PYTHONPATH": ROOT, **(env or {})},
        timeout=600,
    )


def one_line(r: subprocess.CompletedProcess, code: int, *words: str) -> None:
    lines = r.stderr.strip().splitlines()
    assert r.returncode == code, r.stderr
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    for w in words:
        assert w in lines[0], lines[0]


def options(prefix: str, **values: Any) -> str:
    opts = PETSc.Options(prefix)
    for k, v in values.items():
        opts.setValue(k, v)
    return prefix


# ------------------------------------------------------------- #18 item 6
def test_default_settings_measure_the_linear_rate_to_1e_4() -> None:
    """Model A, ν̄ 0.5, H 50 from 1e-6 × mode 1 at the DEFAULT settings (BDF2, tol 1e-8):
    the fitted rate is the time stepper's own eigenvalue to ≤ 1e-4 relative (measured
    2.0e-5; it was 1.9e-2 with tolerances fixed relative to the O(1) state), within the
    reported error estimate; and the reported linear rate (resolution policy's mesh) is the
    analytic dispersion relation's to ≤ 1e-8 (an independent route)."""
    from fem_band.physics.uniform import UniformState
    from fem_band.spectra import analytic

    s = evolve("A", 0.5, 50.0, 0.9, amplitude=1e-6, settings=Settings(t_end=8000.0), polish=False).summary
    lam = s.growth_rate_linear_mesh
    assert s.growth_rate_measured is not None and s.growth_rate_error is not None
    assert abs(s.growth_rate_measured - lam) <= 1e-4 * lam
    assert abs(s.growth_rate_measured - lam) <= s.growth_rate_error
    exact = next(m for m in analytic.spectrum(UniformState("A", 0.5, 50.0, 0.9), 6).modes if m.n == 1)
    assert abs(s.growth_rate_linear - exact.value.real) <= 1e-8 * exact.value.real


def test_linear_rate_uses_the_resolution_policy_at_H_1000() -> None:
    """At H 1000 the time stepper's wall24 mesh is 1.6e-4 off; growth_rate_linear comes from
    the resolution policy's mesh and is the analytic value to ≤ 1e-8 relative."""
    from fem_band.physics.uniform import UniformState
    from fem_band.spectra import analytic

    s = evolve("A", 0.5, 1000.0, 0.9, init="noise:1", settings=Settings(t_end=1e-3), polish=False).summary
    exact = analytic.spectrum(UniformState("A", 0.5, 1000.0, 0.9), 6).modes
    ref = next(m for m in exact if m.n == s.mode_linear)
    assert abs(s.growth_rate_linear - ref.value.real) <= 1e-8 * abs(ref.value.real)
    assert abs(s.growth_rate_linear_mesh - ref.value.real) > 1e-6 * abs(ref.value.real)  # the fixed mesh's error
    assert s.linear_resolution["complete"] and s.linear_resolution["found"]


# ------------------------------------------------------------- #23 S4
def test_steady_test_waits_for_the_perturbation_to_grow() -> None:
    """From 1e-7 × mode 1 (A, ν̄ 0.5, H 50, unstable) ‖U̇‖∞ ≈ ω·1e-7 = 3e-11 is below
    steady_tol 1e-9 from the first step; the run must not stop 'steady' (it did at
    t = 2e-4): it runs to t_end and the perturbation grows at the eigenvalue's rate."""
    s = evolve("A", 0.5, 50.0, 0.9, amplitude=1e-7, settings=Settings(t_end=3000.0), polish=False).summary
    assert s.final_state == "t_end" and s.t_final == pytest.approx(3000.0, rel=1e-12)
    assert abs(s.growth_rate_measured - s.growth_rate_linear_mesh) <= 1e-4 * s.growth_rate_linear_mesh


def test_stable_uniform_shear_is_still_found_steady() -> None:
    """Uniform shear stable (ν̄ 0.2): a decaying perturbation ends 'steady' (the guard applies
    only where uniform shear is unstable)."""
    s = evolve("A", 0.2, 20.0, 0.9, amplitude=1e-3, mesh="wall8", degree=4, polish=False).summary
    assert s.growth_rate_linear < 0 and s.final_state == "steady" and s.t_final < 1e6


# ------------------------------------------------------------- #23 H1-H3
def test_t_end_below_the_least_step_is_refused() -> None:
    with pytest.raises(InputError, match="t-end"):
        Settings(t_end=1e-200)


@pytest.mark.parametrize("opt", ["snes_max_it", "pc_type"])
def test_a_step_that_cannot_be_made_ends_in_bounded_time(opt: str) -> None:
    """Newton never converging (-snes_max_it 0, or no preconditioner) made TS retry with a
    step shrinking to 0 for ever; now each step is retried at most MAX_REJECTIONS times and
    the run stops with ConvergenceError naming the reason."""
    pb = FlowProblem("A", 0.5, 50.0, 0.9, mesh="wall8", degree=4)
    x0 = perturbation(pb, uniform_spectrum(pb, 4).modes[0], 1e-3)
    value = 0 if opt == "snes_max_it" else "none"
    prefix = options(f"t_nogo_{opt}_", **{opt: value})
    with pytest.raises(ConvergenceError, match="cannot go on"):
        Integrator(pb, Settings(t_end=100.0), prefix=prefix).run(x0)


def test_cli_no_newton_is_exit_3_one_line() -> None:
    r = cli(*A, *SMALL, "--t-end", "100", "--out", "/tmp/unused-evolve", "--petsc", "-fem_band_dyn_snes_max_it 0")
    one_line(r, 3, "cannot go on")


def test_vacuum_is_a_physical_end_state() -> None:
    """The dilute band emptying (ν_min → 0) stops the run as 'vacuum', like the density
    limit: Losert, ν̄ 0.45, H 60 used to retry with dt = 0 for ever at ν_min = 1.5e-15."""
    s = evolve("Losert", 0.45, 60.0, 0.9, mesh="wall12", degree=4, branches=False).summary
    assert s.final_state == "vacuum" and "vacuum" in s.stop_message and s.complete
    assert s.nu_min <= 1e-3 * 0.65 and s.mass_error <= 1e-12


# ------------------------------------------------------------- #23 H4
def test_thinned_record_is_bounded_and_even() -> None:
    """10^5 offers into capacity 64: at most 64 kept, the first always, evenly spaced."""
    b = Thinned(64)
    for i in range(100_000):
        b.offer(i)
        assert len(b) <= 64
    kept = b.items()
    assert kept[0] == 0 and len(kept) >= 32
    assert len(set(np.diff(kept))) == 1 and np.diff(kept)[0] == b.stride


def test_trajectory_memory_is_bounded_as_steps_grow() -> None:
    """2000 fixed steps with room for 16 rows and 8 states: what is kept stays within that
    (+ the last state), whatever the number of steps (it kept all 2001 before)."""
    pb = FlowProblem("A", 0.2, 20.0, 0.9, mesh="wall8", degree=3)
    x0 = perturbation(pb, uniform_spectrum(pb, 4).modes[0], 1e-3)
    prefix = options("t_mem_", ts_adapt_type="none")
    tr = Integrator(pb, Settings(t_end=2000.0, dt0=1.0, rows=16, frames=8, steady_tol=1e-300), prefix=prefix).run(x0)
    assert tr.steps == 2000 and tr.info["rows_offered"] == 2001
    assert tr.rows.shape[0] <= 17 and tr.X.shape[0] <= 9
    assert tr.t[0] == 0.0 and tr.t[-1] == pytest.approx(2000.0) and np.all(tr.x_end == tr.X[-1])
    assert Settings().rows == ROWS


# ------------------------------------------------------------- #23 H7
def test_size_guard_uses_the_actual_degree() -> None:
    r = cli(*A, "--degree", "10", "--t-end", "1", env={"FEM_BAND_MAX_DOFS": "600"})
    one_line(r, 2, "degree = 10", "unknowns")


# ------------------------------------------------------------- #23 T3-T5, T8
def _npz(path: Any, **arrays: Any) -> str:
    np.savez(path, **arrays)
    return str(path)


@pytest.fixture(scope="module")
def small_pb() -> FlowProblem:
    return FlowProblem("A", 0.5, 50.0, 0.9, mesh="wall8", degree=4)


def test_bad_state_files_are_input_errors(tmp_path: Any, small_pb: FlowProblem) -> None:
    y = np.linspace(-0.5, 0.5, 11)
    good = {"y_nu": y, "nu": 0.5 + 0 * y, "y_u": y, "u": y, "y_v": y, "v": 0 * y, "y_T": y, "T": 1e-3 + 0 * y}
    full = tmp_path / "good.npz"
    _npz(full, **good)
    raw = full.read_bytes()
    (tmp_path / "trunc.npz").write_bytes(raw[: len(raw) // 2])
    np.save(tmp_path / "bare.npy", y)
    cases = {
        "trunc.npz": None,
        "bare.npy": None,
        "twod.npz": {**good, "nu": np.ones((11, 2))},
        "short.npz": {**good, "nu": 0.5 + 0 * y[:5]},
        "empty.npz": {**good, "y_nu": np.array([]), "nu": np.array([])},
        "zerod.npz": {**good, "nu": np.array(0.5)},
        "text.npz": {**good, "nu": np.array(["a"] * 11)},
        "part.npz": {**good, "y_nu": np.linspace(0.4, 0.5, 11)},
        "nokey.npz": {k: v for k, v in good.items() if k != "T"},
    }
    assert np.all(np.isfinite(load_state(small_pb, str(full))))  # the good one loads
    for name, arrays in cases.items():
        path = tmp_path / name
        if arrays is not None:
            _npz(path, **arrays)
        with pytest.raises(InputError, match="init = file:"):
            load_state(small_pb, str(path))
        with pytest.raises(InputError, match="^base = file:") as err:  # the option that gave the file
            load_state(small_pb, str(path), param="base")
        assert "init" not in str(err.value)


def test_cli_truncated_file_is_exit_2(tmp_path: Any) -> None:
    (tmp_path / "t.npz").write_bytes(b"PK\x03\x04 truncated")
    one_line(cli(*A, "--init", f"file:{tmp_path / 't.npz'}", "--out", str(tmp_path / "o" / "p")), 2, "init")
    assert not (tmp_path / "o").exists()  # the failed run removed the directories it had created


@pytest.mark.parametrize("text", ["mode:99999999999999999999", "mode:41", "noise:99999999999999999999999"])
def test_huge_init_numbers_are_input_errors(text: str) -> None:
    with pytest.raises(InputError, match="allowed range"):
        parse_init(text)


def test_cli_huge_mode_exit_2() -> None:
    one_line(cli(*A, "--init", "mode:99999999999999999999"), 2, "init")


def test_out_is_checked_before_computing(tmp_path: Any, monkeypatch: Any) -> None:
    """--out a file, below a file, or with final_state.npz / series.xdmf a directory: exit 2
    naming out, before any computing (evolve is never called)."""
    from fem_band.app.cli.main import main

    def boom(*_a: Any, **_k: Any) -> None:
        raise AssertionError("computed before checking --out")

    monkeypatch.setattr(api, "evolve", boom)
    f = tmp_path / "afile"
    f.write_text("x")
    blocked = tmp_path / "blocked"
    (blocked / "final_state.npz").mkdir(parents=True)
    blocked2 = tmp_path / "blocked2"
    (blocked2 / "series.xdmf").mkdir(parents=True)
    for out in (f, f / "sub", blocked, blocked2):
        assert main(["evolve", *A, "--out", str(out)]) == 2


# ------------------------------------------------------------- #23 T6
@pytest.mark.parametrize("key, value", [("ts_type", "foo"), ("ts_type", "euler"), ("ts_bdf_order", 9)])
def test_unusable_ts_options_are_input_errors(key: str, value: Any, small_pb: FlowProblem) -> None:
    prefix = options(f"t_badts_{key}_{value}_", **{key: value})
    with pytest.raises(InputError, match="petsc"):
        Integrator(small_pb, Settings(t_end=1.0), prefix=prefix).run(small_pb.uniform_vector())


def test_unknown_factor_package_is_an_input_error(small_pb: FlowProblem) -> None:
    """A -pc_factor_mat_solver_type this PETSc build lacks fails at the first factorisation,
    inside the time stepping: an InputError naming the option (exit 2), not a PETSc traceback."""
    prefix = options("t_badlu_", pc_factor_mat_solver_type="nosuchpkg")
    with pytest.raises(InputError, match="pc_factor_mat_solver_type = nosuchpkg"):
        Integrator(small_pb, Settings(t_end=1.0), prefix=prefix).run(small_pb.uniform_vector())


def test_cli_unknown_ts_type_exit_2(tmp_path: Any) -> None:
    one_line(cli(*A, *SMALL, "--out", str(tmp_path / "o"), "--petsc", "-fem_band_dyn_ts_type foo"), 2, "petsc")


# ------------------------------------------------------------- #23 D1
def _run_small(tmp_path: Any) -> api.Run:
    s_ = Settings(t_end=50.0, rows=16, frames=8)  # few frames: the XDMF writes cost ~40 ms each
    return evolve("A", 0.2, 20.0, 0.9, mesh="wall8", degree=3, settings=s_, polish=False)


def test_outputs_are_replaced_as_a_set(tmp_path: Any, monkeypatch: Any) -> None:
    """A failure or Ctrl-C while the files are written leaves the previous run's files as
    they were (no mix) and no temporary directory; a path is returned only once written."""
    run = _run_small(tmp_path)
    out = tmp_path / "o"
    files = api.write_outputs(run, out)
    before = {n: (out / n).read_bytes() for n in api.FILES}
    assert set(files) == {"npz", "xdmf", "final_state"}
    real = api._write_all

    for exc in (OSError(28, "No space left on device"), KeyboardInterrupt()):

        def partial(r: Any, d: Any, *a: Any, exc: BaseException = exc) -> None:
            real(r, d, *a)
            (d / "series.xdmf").unlink()
            raise exc

        monkeypatch.setattr(api, "_write_all", partial)
        with pytest.raises(InputError if isinstance(exc, OSError) else KeyboardInterrupt):
            api.write_outputs(run, out)
        assert {n: (out / n).read_bytes() for n in api.FILES} == before
        assert sorted(p.name for p in out.iterdir()) == sorted(api.FILES)


# ------------------------------------------------------------- #23 "Also"
def test_max_steps_is_incomplete_exit_3(tmp_path: Any) -> None:
    r = cli(*A, *SMALL, "--max-steps", "5", "--out", str(tmp_path / "o"), "--json")
    one_line(r, 3, "max-steps = 5")
    out = json.loads(r.stdout)
    assert out["final_state"] == "max_steps" and out["complete"] is False and out["steps"] == 5


def test_noise_and_file_inits_claim_no_linear_rate() -> None:
    s = evolve("A", 0.5, 50.0, 0.9, init="noise:3", mesh="wall8", degree=4, settings=Settings(t_end=50.0)).summary
    assert s.growth_rate_measured is None and s.growth_rate_error is None and "noise" in s.growth_rate_why_none


# ------------------------------------------------------------- #19 item 3
def test_summary_is_frozen_and_its_as_dict_is_the_json(tmp_path: Any) -> None:
    r = cli("--model", "A", "--nu", "0.2", "--H", "20", *SMALL, "--t-end", "10", "--out", str(tmp_path / "o"), "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    fields = {f.name for f in dataclasses.fields(api.Summary)}
    assert set(out) == fields | {"series_npz", "series_xdmf", "final_state_npz", "wall_time"}
    s = _run_small(tmp_path).summary
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.steps = 0  # type: ignore[misc]


# ------------------------------------------------------------- #18 item 8
def test_mode_2_sign_convention() -> None:
    """mode:2 (+1) puts the density excess at both walls, mode:2:-1 in the centre."""
    pb = FlowProblem("A", 0.5, 100.0, 0.9, mesh="wall12", degree=4)
    m2 = next(m for m in uniform_spectrum(pb, 6).modes if m.n == 2)
    for sign in (1, -1):
        y, nu = pb.field(perturbation(pb, m2, 1e-3, sign), 0)
        walls, centre = nu[[0, -1]] - 0.5, np.interp(0.0, y, nu) - 0.5
        assert np.all(sign * walls > 0) and sign * centre < 0


# ------------------------------------------------------------- #23 E1
MPIEXEC = os.path.join(os.path.dirname(sys.executable), "mpiexec")


@pytest.mark.skipif(not os.path.exists(MPIEXEC), reason="no mpiexec beside the interpreter")
def test_mpirun_two_ranks_one_json_files_once(tmp_path: Any) -> None:
    """Rank 0 runs and writes, rank 1 waits for its status: one JSON, exit 0, whole files."""
    out = tmp_path / "o"
    argv = ["evolve", "--model", "A", "--nu", "0.5", "--H", "50", *SMALL, "--t-end", "200", "--out", str(out)]
    r = subprocess.run(
        [MPIEXEC, "-n", "2", sys.executable, "-m", "fem_band", *argv, "--json"],
        capture_output=True,
        text=True,
        env={**ENV, "PYTHONPATH": ROOT},
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    obj = json.loads(r.stdout)
    assert obj["final_state"] == "t_end"
    assert sorted(p.name for p in out.iterdir()) == sorted(api.FILES)
    assert np.load(out / "series.npz")["t"][-1] == pytest.approx(200.0)
    # bad input: rank 0 writes its one line before the other rank exits with the same status
    r = subprocess.run(
        [MPIEXEC, "-n", "2", sys.executable, "-m", "fem_band", *argv, "--init", "mode:77"],
        capture_output=True,
        text=True,
        env={**ENV, "PYTHONPATH": ROOT},
        timeout=600,
    )
    ours = [ln for ln in r.stderr.splitlines() if ln.startswith("fem-band")]
    assert r.returncode == 2 and r.stdout == "" and len(ours) == 1 and "init" in ours[0], r.stderr


# ------------------------------------------------------------- #23 property tests
@settings(max_examples=6, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(
    nu=st.sampled_from([0.2, 0.35, 0.5]),
    H=st.sampled_from([15.0, 30.0]),
    amplitude=st.sampled_from([1e-8, 1e-5, 1e-2]),
    init=st.sampled_from(["mode:1", "mode:2:-1", "noise:2"]),
    max_steps=st.integers(5, 150),
    t_end=st.sampled_from([1e-6, 50.0, 1e5]),
)
@example(nu=0.5, H=30.0, amplitude=1e-5, init="mode:1", max_steps=150, t_end=1e5)  # a rate is claimed
def test_property_any_accepted_run_ends_bounded_with_a_reason(
    nu: float, H: float, amplitude: float, init: str, max_steps: int, t_end: float
) -> None:
    """Any accepted input ends within max_steps accepted steps and bounded records, with a
    stated reason; a claimed linear rate matches the time stepper's eigenvalue within its
    error estimate."""
    s_ = Settings(t_end=t_end, max_steps=max_steps, rows=32, frames=8)
    try:
        run = evolve("A", nu, H, 0.9, init=init, amplitude=amplitude, settings=s_, mesh="wall8", degree=3, polish=False)
    except ConvergenceError as exc:  # a stated reason, one line
        assert str(exc) and "\n" not in str(exc)
        return
    s, tr = run.summary, run.trajectory
    assert s.final_state in ("t_end", "steady", "limit", "vacuum", "max_steps") and s.stop_message
    assert s.complete == (s.final_state != "max_steps")
    assert s.steps <= max_steps and tr.rows.shape[0] <= 33 and tr.X.shape[0] <= 9
    if s.final_state == "max_steps":
        assert s.t_final < t_end
    if s.growth_rate_measured is not None:
        assert init.startswith("mode") and s.growth_rate_error is not None
        assert abs(s.growth_rate_measured - s.growth_rate_linear_mesh) <= s.growth_rate_error
    else:
        assert s.growth_rate_why_none


# ------------------------------------------------------------- review-2
@pytest.mark.parametrize(
    "key, value", [("ts_max_time", 0.5), ("ts_max_steps", 5), ("ts_max_reject", 3), ("ts_init_time", 1.0)]
)
def test_ts_options_that_move_the_stop_are_refused(key: str, value: Any, small_pb: FlowProblem) -> None:
    """-ts_max_time 0.5 with t_end 10 was reported as "t reached t_end = 10", complete, at
    t = 0.5; -ts_max_steps 5 as "stopped at max-steps = 200000": the stop and its report
    must come from the same settings, so such options are an InputError naming petsc."""
    prefix = options(f"t_own_{key}_", **{key: value})
    with pytest.raises(InputError, match=f"petsc = -{prefix}{key}"):
        Integrator(small_pb, Settings(t_end=10.0), prefix=prefix).run(small_pb.uniform_vector())


def test_cli_ts_max_time_is_exit_2(tmp_path: Any) -> None:
    r = cli(*A, *SMALL, "--t-end", "10", "--out", str(tmp_path / "o"), "--petsc=-fem_band_dyn_ts_max_time 0.5")
    one_line(r, 2, "petsc", "--t-end")
    assert not (tmp_path / "o" / "series.npz").exists()


def test_cli_json_stdout_stays_one_object_with_a_ts_monitor(tmp_path: Any) -> None:
    """--json with --petsc=-fem_band_dyn_ts_monitor printed PETSc's "0 TS dt ..." lines on
    stdout before the JSON; they go to stderr, stdout is exactly one JSON object."""
    r = cli(*A, *SMALL, "--t-end", "0.1", "--json", "--out", str(tmp_path / "o"), "--petsc=-fem_band_dyn_ts_monitor")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["final_state"] == "t_end"
    assert "TS dt" in r.stderr


def test_file_density_out_of_range_or_complex_is_named(tmp_path: Any, small_pb: FlowProblem) -> None:
    """A file with ν < 0 or ν ≥ ν_lim at one node was refused for its mean density ("its mean
    density 0.29 differs from nu"), which hides what is wrong; complex values were cast to
    float with a warning, dropping the imaginary part, and run. Each is an InputError naming
    the actual fault."""
    y = np.linspace(-0.5, 0.5, 41)
    good = {"y_nu": y, "nu": 0.5 + 0 * y, "y_u": y, "u": y, "y_v": y, "y_T": y, "v": 0 * y, "T": 1e-3 + 0 * y}
    for name, nu, words in (
        ("neg", np.where(np.arange(41) == 5, -0.1, 0.5), "outside the allowed range (0, 0.906899)"),
        ("above", np.where(np.arange(41) == 5, 0.95, 0.5), "outside the allowed range (0, 0.906899)"),
        ("cplx", (0.5 + 0 * y) + 1j, "complex"),
    ):
        path = tmp_path / f"{name}.npz"
        _npz(path, **{**good, "nu": nu})
        with pytest.raises(InputError, match="init = file:") as exc:
            load_state(small_pb, str(path))
        assert words in str(exc.value)


def test_mode_not_in_the_spectrum_names_what_is() -> None:
    """At ν̄ 0.02, H 20 uniform shear has one eigenvalue (n = 0) above the accumulation point
    (fem-band eig): the default mode:1 was refused without saying what exists or what to use."""
    pb = FlowProblem("A", 0.02, 20.0, 0.9, mesh="wall8", degree=4)
    spec = uniform_spectrum(pb, 6)
    assert not [m for m in spec.modes if m.n == 1]
    with pytest.raises(InputError, match=r"init = mode:1: .*modes found: .*noise:SEED"):
        initial_state(pb, parse_init("mode:1"), 1e-3, spec)


def test_tol_below_the_rounding_floor_is_refused(small_pb: FlowProblem) -> None:
    """--tol 1e-300 was inside the stated range (0, 1) and ended in a PETSc traceback (TS's
    weighted error norm overflows): the range is [ROUNDING_FLOOR, 1), the same in the library
    and on the command line, and its lower end itself runs."""
    from fem_band.dynamics.integrator import ROUNDING_FLOOR

    with pytest.raises(InputError, match=r"tol = 1e-300 is outside the allowed range \[1e-14, 1\)"):
        Settings(tol=1e-300)
    one_line(cli(*A, *SMALL, "--tol", "1e-300", "--out", "/tmp/unused-evolve"), 2, "tol", "[1e-14, 1)")
    x0 = small_pb.uniform_vector()
    x0[small_pb.nu_dofs()] += 1e-3 * np.cos(np.pi * (small_pb.coords[0] + 0.5))
    tr = Integrator(small_pb, Settings(t_end=0.05, tol=ROUNDING_FLOOR)).run(x0)
    assert tr.reason == "t_end"


def test_amplitude_bound_stated_is_one_that_passes() -> None:
    """At A, ν̄ 0.85 the room is ν_lim − ν̄ = 0.0568996821…, stated by %g as (0, 0.0569): an
    amplitude of 0.05689999, inside the stated range, was refused. The bound stated is
    rounded down; just below it is accepted, just above the true room refused."""
    import re

    pb = FlowProblem("A", 0.85, 20.0, 0.9, mesh="wall8", degree=4)
    room = pb.nu_lim - pb.nu_bar
    with pytest.raises(InputError) as exc:
        api.check_amplitude(pb, 0.05689999)
    m = re.search(r"allowed range \(0, ([0-9.e+-]+)\)", str(exc.value))
    assert m is not None, str(exc.value)
    bound = float(m.group(1))
    assert room * (1 - 1e-5) < bound <= room
    api.check_amplitude(pb, bound * (1 - 1e-12))  # just inside the stated range: accepted
    pb3 = FlowProblem("A", 0.3, 20.0, 0.9, mesh="wall8", degree=4)
    with pytest.raises(InputError, match=r"allowed range \(0, 0\.3\) \(nu must stay in \(0, 0\.906899\)\)"):
        api.check_amplitude(pb3, 0.3)


def test_zero_user_ts_tolerances_are_refused(small_pb: FlowProblem) -> None:
    """-ts_rtol 0 -ts_atol 0 ran with no error control at all (PETSc skips components whose
    tolerance is 0: 11 steps to t = 1 where tol 1e-8 takes 26) and was reported as tol 1e-8."""
    prefix = options("t_zero_tols_", ts_rtol=0.0, ts_atol=0.0)
    x0 = small_pb.uniform_vector()
    x0[small_pb.nu_dofs()] += 1e-3 * np.cos(np.pi * (small_pb.coords[0] + 0.5))
    with pytest.raises(InputError, match="ts_rtol and .*ts_atol are both 0"):
        Integrator(small_pb, Settings(t_end=1.0), prefix=prefix).run(x0)


def test_file_start_reports_its_own_amplitude(tmp_path: Any) -> None:
    """From file:, --amplitude plays no part, yet the run reported it (init file:X (0.001) for a
    file with a 2e-2 perturbation). The summary carries the start's own max |ν − ν̄|."""
    y = np.linspace(-0.5, 0.5, 201)
    path = _npz(
        tmp_path / "s.npz",
        y_nu=y, nu=0.5 + 0.02 * np.cos(np.pi * (y + 0.5)), y_u=y, u=y, y_v=y, v=0 * y, y_T=y, T=1e-3 + 0 * y,
    )  # fmt: skip
    run = evolve("A", 0.5, 50.0, init=f"file:{path}", settings=Settings(t_end=1e-3), mesh="wall8", degree=4)
    assert abs(run.summary.amplitude - 0.02) < 1e-4

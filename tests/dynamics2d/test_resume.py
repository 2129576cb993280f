"""A 2D run continued from a state file it wrote (``init = state:PATH``) and the periodic
checkpoint: the continued run is the unbroken one to the TS tolerance, keeps the mass and
the x-shift equivariance, and a file of another strip is refused."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("dolfinx")

from fem_band.core.errors import InputError  # noqa: E402
from fem_band.dynamics.integrator import Settings  # noqa: E402
from fem_band.dynamics2d import api  # noqa: E402
from fem_band.dynamics2d.api import evolve2d, read_state2d, write_state2d  # noqa: E402

#: uniform A ν 0.5 H 150 with its k_x = 1 mode (growing at 0.0125) on a 3 × uniform3, Q2 strip
STRIP: dict[str, Any] = {"Lx": 2 * math.pi, "nx": 3, "y_mesh": "uniform3", "degree": 2}
TOL = 1e-9
MPIEXEC = os.path.join(os.path.dirname(sys.executable), "mpiexec")


def run(init: str, t_end: float, **kw: Any) -> api.Run2D:
    return evolve2d("A", 0.5, 150, **STRIP, init=init, amplitude=1e-2, settings=Settings(t_end=t_end, tol=TOL), **kw)


def shifted_dofs(pb: Any) -> np.ndarray:
    """p with x[p] the state x shifted by one cell (L_x/N_x) along x: the mesh is invariant under it."""
    h = pb.Lx / pb.strip.nx
    p = np.empty(pb.size, dtype=int)
    for i in range(4):
        xs, ys = pb.xy[i]
        dofs = pb.sub[i][1]
        key = {(_wrap(a, pb.Lx), round(float(b), 9)): d for a, b, d in zip(xs, ys, dofs)}
        p[dofs] = [key[(_wrap(a + h, pb.Lx), round(float(b), 9))] for a, b in zip(xs, ys)]
    return p


def _wrap(x: float, L: float) -> float:
    v = round(float(np.mod(x, L)), 9)
    return 0.0 if math.isclose(v, L) else v


def test_a_run_continued_from_its_state_file_is_the_unbroken_run(tmp_path: Path) -> None:
    """t 0 → 20 in one run against 0 → 10, then 10 → 20 from the first half's file: the same
    state to the TS tolerance (the restart only resets BDF's history). Measured max-norm gaps
    0.90, 0.80, 0.75 × tol at tol 1e-8, 1e-9, 1e-10 — against 7.8e-7, 1.7e-7, 3.4e-8 for the
    unbroken run's own error (against tol 1e-12): the restart adds < 1 % to it. Also the mass of
    the start to rounding, and a continuation from the half-time state shifted by one cell ends
    shifted by one cell (to 1e-9 of the perturbation, as the unbroken shift test)."""
    full = run("mode2d:1", 20.0)
    half_file = tmp_path / "half.npz"
    half = run("mode2d:1", 10.0, checkpoint=half_file)
    st = read_state2d(half_file, "A", 0.5, 150, 0.9, **STRIP)
    assert st.t == pytest.approx(10.0) and np.array_equal(st.x, half.trajectory.x_end)
    cont = run(f"state:{half_file}", 20.0)
    s = cont.summary
    assert s["t_start"] == pytest.approx(10.0) and s["t_final"] == pytest.approx(20.0)
    assert cont.trajectory.frames_t[0] == pytest.approx(10.0)
    pb = full.problem
    pert = np.abs(full.trajectory.x_end - full.x_base).max()
    assert pert > 1e-2  # the wave grew: a real comparison
    gap = np.abs(cont.trajectory.x_end - full.trajectory.x_end).max()
    assert gap <= 2 * TOL, gap
    m0 = pb.mass(full.trajectory.X[0])
    assert abs(pb.mass(cont.trajectory.x_end) - m0) <= 1e-13 * abs(m0)
    assert s["mass_error"] <= 1e-13
    p = shifted_dofs(pb)
    moved_file = write_state2d(tmp_path / "moved.npz", pb, st.t, st.x[p], st.dt)
    moved = run(f"state:{moved_file}", 20.0)
    assert np.abs(moved.trajectory.x_end - cont.trajectory.x_end[p]).max() <= 1e-9 * pert


def test_the_checkpoint_is_written_every_k_steps_and_at_the_end(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    written: list[float] = []
    real = api.write_state2d

    def spy(path: Any, pb: Any, t: float, x: np.ndarray, dt: float, base: str | None = None) -> Path:
        written.append(t)
        return real(path, pb, t, x, dt, base=base)

    monkeypatch.setattr(api, "write_state2d", spy)
    r = run("mode2d:1", 5.0, checkpoint=tmp_path / "ck.npz", checkpoint_every=4)
    steps = r.trajectory.steps
    assert len(written) == steps // 4 + 1 and written[-1] == r.trajectory.t_end
    assert not [q for q in tmp_path.iterdir() if q.name.startswith(".")]  # renamed, no temporary left


def test_a_state_file_of_another_strip_is_refused(tmp_path: Path) -> None:
    f = tmp_path / "s.npz"
    run("mode2d:1", 0.5, checkpoint=f)
    with pytest.raises(InputError, match=r"state:.* was written for nx = 3, this run has nx = 4"):
        evolve2d("A", 0.5, 150, **dict(STRIP, nx=4), init=f"state:{f}", settings=Settings(t_end=1.0))
    with pytest.raises(InputError, match=r"written for H = 150.0, this run has H = 50.0"):
        evolve2d("A", 0.5, 50, **STRIP, init=f"state:{f}", settings=Settings(t_end=1.0))
    with pytest.raises(InputError, match=r"t-end = 0.2 is outside the allowed range"):
        evolve2d("A", 0.5, 150, **STRIP, init=f"state:{f}", settings=Settings(t_end=0.2))
    with pytest.raises(InputError, match=r"state:.* is not a state file"):
        evolve2d("A", 0.5, 150, **STRIP, init=f"state:{__file__}", settings=Settings(t_end=1.0))
    r = subprocess.run(
        [sys.executable, "-m", "fem_band", "evolve2d", "--model", "A", "--nu", "0.5", "--H", "150",
         "--Lx", repr(STRIP["Lx"]), "--cells", "4", "3", "--degree", "2", "--init", f"state:{f}", "--t-end", "1"],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "nx = 4" in lines[0] and "Traceback" not in r.stderr, r.stderr


def test_a_state_file_of_other_model_parameters_is_refused(tmp_path: Path) -> None:
    """Model A with ``nu_max`` overridden is another model under the same name: its state is
    not continued silently by the default A (nor the reverse)."""
    from fem_band.physics.models import get_model

    f = tmp_path / "s.npz"
    run("mode2d:1", 0.5, checkpoint=f)
    other = get_model("A", nu_max=0.8)
    with pytest.raises(InputError, match=r"state:.* was written for model_params = .*nu_max"):
        evolve2d(other, 0.5, 150, **STRIP, init=f"state:{f}", settings=Settings(t_end=1.0))


@pytest.mark.parametrize("what", ["truncated", "npy", "nan", "points"])
def test_a_broken_state_file_is_one_input_error(tmp_path: Path, what: str) -> None:
    """A truncated file, a bare .npy array, a NaN state and ν nodes of another shape: InputError,
    never a traceback."""
    f = tmp_path / "s.npz"
    run("mode2d:1", 0.5, checkpoint=f)
    bad = tmp_path / "bad.npz"
    if what == "truncated":
        data = f.read_bytes()
        bad.write_bytes(data[: len(data) // 2])
    elif what == "npy":
        with open(bad, "wb") as fh:
            np.save(fh, np.zeros(3))
    else:
        with np.load(f) as z:
            d = {k: z[k] for k in z.files}
        if what == "nan":
            d["x"] = d["x"].copy()
            d["x"][0] = np.nan
        else:  # its ν nodes cut short (the record says this strip)
            d["points_nu"] = d["points_nu"][:-1]
        np.savez(bad, **d)
    with pytest.raises(InputError, match=r"state:.*(not a state file|non-finite|another strip)"):
        evolve2d("A", 0.5, 150, **STRIP, init=f"state:{bad}", settings=Settings(t_end=1.0))


@pytest.mark.parametrize("k", ["0", "-1", "1e10", "2.5"])
def test_checkpoint_every_outside_its_range_is_one_line(tmp_path: Path, k: str) -> None:
    r = subprocess.run(
        [sys.executable, "-m", "fem_band", "evolve2d", "--model", "A", "--nu", "0.5", "--H", "150",
         "--cells", "3", "3", "--degree", "2", "--t-end", "1", "--out", str(tmp_path), "--checkpoint-every", k],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "checkpoint-every" in lines[0], r.stderr


def test_a_failing_run_leaves_its_last_accepted_state_as_checkpoint(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A run that stops with ConvergenceError (exit 3) still writes its last accepted state to
    the checkpoint (the periodic ones may be up to K steps older), and the error goes on. The
    failure is made after a real run to t-end whose every step was accepted, so the last
    accepted state is known: that run's end state, bit for bit."""
    from fem_band.core.errors import ConvergenceError

    ends: list[Any] = []

    class Failing(api.Integrator):
        def run(self, *a: Any, **kw: Any) -> Any:
            tr = super().run(*a, **kw)
            ends.append(tr)
            raise ConvergenceError(f"time stepping cannot go on at t = {tr.t_end:.6g}")

    monkeypatch.setattr(api, "Integrator", Failing)
    f = tmp_path / "ck.npz"
    with pytest.raises(ConvergenceError):
        run("mode2d:1", 0.5, checkpoint=f, checkpoint_every=10**6)
    st = read_state2d(f, "A", 0.5, 150, 0.9, **STRIP)
    assert st.t == ends[0].t_end and np.array_equal(st.x, ends[0].x_end)


def test_the_amplitude_is_not_used_nor_checked_nor_reported_for_a_state_start(tmp_path: Path) -> None:
    """``amplitude`` makes no start from a file: a dilute strip (ν̄ 5e-4, room below the default
    1e-3) goes on from its file with the default amplitude, and the JSON's amplitude is None."""
    f = tmp_path / "s.npz"
    kw: dict[str, Any] = dict(STRIP, init="noise:1", settings=Settings(t_end=0.2, tol=TOL))
    evolve2d("A", 5e-4, 150, amplitude=1e-5, checkpoint=f, **kw)
    kw.update(init=f"state:{f}", settings=Settings(t_end=0.4, tol=TOL))
    s = evolve2d("A", 5e-4, 150, **kw).summary
    assert s["amplitude"] is None and s["t_start"] == pytest.approx(0.2) and s["t_final"] == pytest.approx(0.4)


@pytest.mark.skipif(not os.path.exists(MPIEXEC), reason="no mpiexec beside the interpreter")
def test_checkpoint_every_under_mpi_is_one_line_naming_it(tmp_path: Path) -> None:
    """Refused before the output directory is made: one line naming --checkpoint-every, exit 2
    (fem_band's lines; the MPI launcher may add its own about the exit status)."""
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    out = tmp_path / "o"
    r = subprocess.run(
        [MPIEXEC, "-n", "2", sys.executable, "-m", "fem_band", "evolve2d", "--model", "A", "--nu", "0.5",
         "--H", "150", "--kx", "1", "--cells", "4", "3", "--degree", "2", "--t-end", "1", "--out", str(out),
         "--checkpoint-every", "5"],
        capture_output=True, text=True, timeout=600, env={**os.environ, "PYTHONPATH": root},
    )  # fmt: skip
    # ours: the launcher's own lines (OpenMPI's prterun reports a rank's non-zero exit) are not fem_band's
    ours = [ln for ln in r.stderr.splitlines() if ln.startswith("fem-band")]
    assert r.returncode == 2 and len(ours) == 1 and "checkpoint-every" in ours[0], r.stderr
    assert not out.exists()

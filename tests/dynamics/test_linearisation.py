"""The time stepper's own linearisation (fem_band.dynamics.linearisation): its eigenpairs are
the FEM eigen-solver's on the same mesh (SLEPc on the pencil of stability_forms, in T', a
second route sharing only the residual form), and a mode it cannot confirm is refused."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fem_band.core.errors import InputError
from fem_band.dynamics.initial import uniform_spectrum
from fem_band.dynamics.linearisation import stepper_spectrum
from fem_band.dynamics.problem import FlowProblem
from fem_band.dynamics.spaces import linear_resolution, resolved_spectrum
from fem_band.spectra.result import Mode, Spectrum


def _reference(pb: FlowProblem) -> Spectrum:
    return resolved_spectrum(pb.uniform, 6, linear_resolution(pb.H_value, pb.e_value), vectors=True)


def test_eigenpairs_are_the_eigen_solvers_on_the_same_mesh() -> None:
    """Model B, ν̄ 0.5, H 20 on wall8, degree 4 (stationary n = 1–4 and a travelling pair):
    eigenvalues agree with SLEPc's on the same mesh to ≤ 1e-11 relative and eigenvectors
    (normalised max |ν'| = 1, sign aligned) to ≤ 1e-10 of each field's size (measured 4e-14 and
    9e-13); the labels are the reference's."""
    pb = FlowProblem("B", 0.5, 20.0, 0.9, mesh="wall8", degree=4)
    ss = stepper_spectrum(pb, _reference(pb))
    us = uniform_spectrum(pb, 8)
    assert len(ss.modes) == 6 and {m.kind for m in ss.modes} == {"stationary", "travelling"}
    for m in ss.modes:
        u = min((q for q in us.modes if q.n == m.n), key=lambda q: abs(q.value - m.value))
        assert abs(m.value - u.value) <= 1e-11 * abs(u.value)
        assert m.vector is not None and u.vector is not None
        sign = np.sign(np.real(np.vdot(u.vector["nu"][1], m.vector["nu"][1])))
        for k in ("nu", "u", "v", "T"):
            ref = np.asarray(u.vector[k][1])
            assert np.array_equal(m.vector[k][0], u.vector[k][0])
            assert np.max(np.abs(sign * np.asarray(m.vector[k][1]) - ref)) <= 1e-10 * np.max(np.abs(ref))


def test_a_mode_not_confirmed_is_refused() -> None:
    """A reference eigenvalue a third of the way from mode 1's to mode 2's: the iteration finds
    mode 1's eigenvalue 0.3 of the gap away, beyond NEAREST_SHARE (0.1): an InputError naming the
    mesh, not another mode passed off as that one."""
    pb = FlowProblem("A", 0.5, 50.0, 0.9, mesh="wall8", degree=4)
    ref = _reference(pb)
    m1, m2 = (next(m for m in ref.modes if m.n == n and m.kind == "stationary") for n in (1, 2))
    fake = Spectrum("fem", [Mode(m1.value + 0.3 * (m2.value - m1.value), 1, "stationary"), m2], 2)
    with pytest.raises(InputError, match=r"mesh = 'wall8' at degree = 4 does not resolve mode 1"):
        stepper_spectrum(pb, fake, {0})
    assert stepper_spectrum(pb, Spectrum("fem", [m1, m2], 2), {0}).modes[0].n == 1


def test_problems_sharing_compiled_forms_keep_their_own_parameters() -> None:
    """Two problems on one (model, mesh, degree) share the compiled forms (FlowForms, kept per
    process) but not H and e: uniform shear is an exact steady state of each one's own residual
    (its T0 depends on H) after the other has assembled, and a residual is bit for bit the same
    before and after the other's use."""
    from fem_band.core.cache import release_all

    release_all()
    pb1 = FlowProblem("A", 0.5, 50.0, 0.9, mesh="wall8", degree=4)
    pb2 = FlowProblem("A", 0.5, 20.0, 0.8, mesh="wall8", degree=4)
    assert pb1.U is pb2.U and pb1.H is pb2.H  # shared
    x = pb1.uniform_vector()
    x[pb1.nu_dofs()] += 1e-3 * np.cos(np.pi * (pb1.coords[0] + 0.5))
    zero = np.zeros(pb1.size)
    r1 = pb1.residual(x, zero)
    for pb, other in ((pb1, pb2), (pb2, pb1)):
        other.residual(other.uniform_vector(), zero)
        other.jacobian_values(other.uniform_vector(), zero, 1.0)
        assert np.max(np.abs(pb.residual(pb.uniform_vector(), zero))) <= 1e-13
        assert np.max(np.abs(other.residual(pb.uniform_vector(), zero))) > 1e-6  # the other H is not steady
    other_beta = pb2.beta_d(pb2.uniform_vector())
    assert np.array_equal(pb1.residual(x, zero), r1)
    assert pb1.beta_d(pb1.uniform_vector()) != other_beta


def test_a_pure_temperature_mode_is_identified_by_its_temperature_profile() -> None:
    """A ν̄ 0.5, H 2 on wall8, degree 4: uniform shear's leading mode is n = 0, a pure
    temperature mode (the reference's ν' is rounding, 2e-14 of its T' after the eigen-solver's
    max |ν'| = 1 normalisation). Its density profiles correlated only 0.12, so the leader was
    refused ("does not resolve mode 0") and ``evolve`` of stable uniform shear with it: it is
    confirmed by its T' profile and its eigenvalue is SLEPc's on the same mesh to ≤ 1e-9 relative
    (measured 6.0e-11: the inverse iteration stops at a residual of 1e-11 of the rounding scale,
    which for this mode's large T' is looser than for the density modes above)."""
    pb = FlowProblem("A", 0.5, 2.0, 0.9, mesh="wall8", degree=4)
    ref = _reference(pb)
    assert ref.modes[0].n == 0
    ss = stepper_spectrum(pb, ref, {0})
    lead = ss.modes[0]
    assert lead.n == 0
    u = min((q for q in uniform_spectrum(pb, 4).modes if q.n == 0), key=lambda q: abs(q.value - lead.value))
    assert abs(lead.value - u.value) <= 1e-9 * abs(u.value)


def test_the_polishers_averages_use_their_own_problems_parameters() -> None:
    """The polisher's start (P = ∫p, S = ∫μu_y of the final state, outcome.Polisher) assembles
    the shared forms too: after another problem on the same (model, mesh, degree) at another
    e and H has assembled, its averages are bit for bit those computed right after its own
    residual (they were the other problem's: the constants were not bound)."""
    from fem_band.core.cache import release_all
    from fem_band.dynamics.outcome import Polisher

    release_all()
    pb1 = FlowProblem("A", 0.5, 50.0, 0.9, mesh="wall8", degree=4)
    pb2 = FlowProblem("A", 0.5, 20.0, 0.5, mesh="wall8", degree=4)
    x = pb1.uniform_vector()
    x[pb1.nu_dofs()] += 1e-3 * np.cos(np.pi * (pb1.coords[0] + 0.5))
    pol = Polisher(pb1)
    pb1.residual(x, np.zeros(pb1.size))
    own = pol._averages(x)
    pb2.residual(pb2.uniform_vector(), np.zeros(pb2.size))
    assert pol._averages(x) == own


def test_a_mesh_file_rewritten_in_the_process_is_another_mesh(tmp_path, monkeypatch) -> None:
    """The compiled forms are kept per (model, mesh nodes, degree): a mesh file of the same
    name rewritten with other nodes (same cell count) gives a problem on the new nodes (by
    name, the first file's forms and nodes were reused: a silent run on the old mesh)."""
    from fem_band.banded import meshes

    monkeypatch.setattr(meshes, "MESH_DIR", tmp_path)
    a = np.linspace(-0.5, 0.5, 9)
    b = 0.5 * np.sin(np.pi * a)  # the same 8 cells, clustered at the walls
    (tmp_path / "mine.json").write_text(json.dumps({"nodes": a.tolist()}))
    pa = FlowProblem("A", 0.5, 20.0, 0.9, mesh="mine", degree=4)
    (tmp_path / "mine.json").write_text(json.dumps({"nodes": b.tolist()}))
    pb = FlowProblem("A", 0.5, 20.0, 0.9, mesh="mine", degree=4)
    assert np.array_equal(pa.nodes, a) and np.allclose(pb.nodes, b, rtol=0, atol=1e-15)
    assert not np.allclose(pa.coords[0], pb.coords[0])

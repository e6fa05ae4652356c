"""Simulation options: kinematically driven joints, user trajectories, initial state."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from flexmm.control.system import build_system
from flexmm.dynamics.simulate import initial_perturbation, simulate
from flexmm.dynamics.system import SystemOptions
from flexmm.dynamics.trajectory import CallableTrajectory, PointToPoint, SampledTrajectory


def test_prescribed_joints_need_the_rigid_inverse_dynamics_torques(paper_spec):
    """Joints driven exactly along the command on a locked vehicle: the holding torques are
    the fixed-base inverse dynamics RNEA(q_cmd, qd_cmd, qdd_cmd)."""
    exact = dataclasses.replace(  # matrices formed at every step: the physics alone
        paper_spec, simulation=dataclasses.replace(paper_spec.simulation, term_step=0.0)
    )
    system = build_system(exact, SystemOptions(locked=True), controller=None)
    result = simulate(system, step=2e-3)
    model = system.models.fixed
    data = model.createData()
    assert np.all(result.tip_error < 1e-12)
    for k in range(0, len(result.t), 97):
        q, qd, qdd = system.trajectory(result.t[k])
        expected = pin.rnea(model, data, q, qd, qdd)
        np.testing.assert_allclose(result.joint_torque[k], expected, rtol=1e-9, atol=1e-9)


def test_sampled_and_callable_commands_reproduce_the_point_to_point_run(paper_spec):
    m = paper_spec.motion
    p2p = PointToPoint(m.pose_a, m.pose_b, m.duration, m.profile)
    t = np.linspace(0.0, m.duration, 501)
    sampled = SampledTrajectory(t, np.array([p2p(s)[0] for s in t]))
    callable_ = CallableTrajectory(lambda s: p2p(s)[0], m.duration, 3)
    runs = [
        simulate(build_system(paper_spec, SystemOptions(locked=True), trajectory=tr), step=2e-3)
        for tr in (p2p, sampled, callable_)
    ]
    for other in runs[1:]:
        assert other.max_tip_error == pytest.approx(runs[0].max_tip_error, rel=0.02)
        np.testing.assert_allclose(other.peak_joint_torque, runs[0].peak_joint_torque, rtol=1e-3)


def test_initial_state_isstatic_equilibrium(s1_system, paper_spec):
    """S1 starts at rest: with gravity feed-forward on a locked vehicle the rigid arm needs
    no deviation (x₀ = 0); without it, joints sag by g(q)/Kp."""
    np.testing.assert_allclose(initial_perturbation(s1_system), 0.0, atol=1e-12)
    s2 = build_system(paper_spec, SystemOptions(locked=True, feedforward="none"))
    x0 = initial_perturbation(s2)
    gravity = s1_system.controller.feedforward(0.0, s1_system.nominal.command(0.0))
    # first-order sag: K x0 = −g with K = Kp + ∂g/∂q ≈ Kp
    np.testing.assert_allclose(x0, -gravity / s2.controller.kp, rtol=0.05, atol=1e-9)


def test_step_outside_the_manoeuvre_is_refused(s1_system):
    with pytest.raises(ValueError, match="step"):
        simulate(s1_system, step=0.0)
    with pytest.raises(ValueError, match="step"):
        simulate(s1_system, step=100.0)


def test_the_batched_kinematics_give_the_per_step_pinocchio_run(monkeypatch):
    """A model with a joint type `flexmm.model.batched_kinematics` does not cover keeps
    Pinocchio's per-step calls (gravity in the links' frames, q_nom ⊕ x, the tip's forward
    kinematics): the same run as the batched path, to round-off."""
    from flexmm.dynamics import perturbation
    from flexmm.dynamics import simulate as simulate_module
    from flexmm.studies.cases import case_system

    batched = simulate(case_system("S5"))
    monkeypatch.setattr(perturbation, "supports", lambda model: False)
    monkeypatch.setattr(simulate_module, "supports", lambda model: False)
    system = case_system("S5")
    assert system.perturbation._link_frames is None  # the per-instant path
    per_step = simulate(system)
    for name in ("tip_error", "tip_position", "q", "vehicle_pose", "joint_torque"):
        ours, theirs = getattr(batched, name), getattr(per_step, name)
        assert np.abs(ours - theirs).max() <= 1e-12 * np.abs(theirs).max(), name
    coordinates = per_step.extra["coordinates"]
    scale = np.abs(coordinates).max()
    assert np.abs(batched.extra["coordinates"] - coordinates).max() <= 1e-12 * scale


def test_the_run_metadata_holds_the_spec_as_asdict_gives_it(s1_system):
    """The metadata's spec is the spec's fields, recursively, as JSON values: what
    ``dataclasses.asdict`` gives (converted to JSON types), without its deep copy."""
    import dataclasses
    import json

    from flexmm.dynamics.simulate import run_metadata

    def plain(value):
        if isinstance(value, dict):
            return {str(k): plain(v) for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [plain(v) for v in value]
        return str(value) if hasattr(value, "__fspath__") else value

    meta = run_metadata(s1_system, "perturbation", 2e-3)
    expected = plain(dataclasses.asdict(s1_system.spec))
    if s1_system.spec.model.urdf_text is not None:
        expected["model"]["urdf_text"] = None
    assert json.dumps(meta["spec"], sort_keys=True) == json.dumps(expected, sort_keys=True)


def test_a_run_streamed_to_disk_is_the_held_run_bit_for_bit(suspension_system, tmp_path):
    """``out``: the outputs go to the results folder as the run goes; the result, and the
    folder loaded again, are the in-memory run's, every array to the bit."""
    from flexmm.results import SimulationResult

    held = simulate(suspension_system, step=2e-3)
    streamed = simulate(suspension_system, step=2e-3, out=tmp_path / "run")
    assert list(streamed.arrays()) == list(held.arrays())
    assert "coordinates" in held.extra and "tip_error_vehicle_frame" in held.extra
    for result in (streamed, SimulationResult.load(tmp_path / "run")):
        for name, array in held.arrays().items():
            assert np.array_equal(result.arrays()[name], array), name
        assert result.metadata_dict() == held.metadata_dict()
    assert held.vehicle_pose.any() and held.max_tip_error > 0


def test_a_streamed_run_that_fails_leaves_no_result(suspension_system, tmp_path, monkeypatch):
    """A run refused at its end (here its validity check) commits nothing: the folder it
    would have made is not there, and no temporary file is left in its parent."""
    from flexmm.dynamics import simulate as simulate_module
    from flexmm.errors import ValidityError

    def refuse(*args, **kwargs):
        raise ValidityError("refused for the test")

    monkeypatch.setattr(simulate_module, "check_validity", refuse)
    with pytest.raises(ValidityError, match="refused for the test"):
        simulate(suspension_system, step=2e-3, out=tmp_path / "run")
    assert list(tmp_path.iterdir()) == []


def test_a_results_path_that_is_a_file_is_refused_before_the_run(s1_system, tmp_path, monkeypatch):
    """``out`` is checked before any term is formed; the file is left as it was."""
    from flexmm.results import ResultsError

    path = tmp_path / "taken"
    path.write_text("not a results folder")
    calls = []
    history = s1_system.perturbation.history
    monkeypatch.setattr(
        s1_system.perturbation, "history", lambda times: calls.append(times) or history(times)
    )
    with pytest.raises(ResultsError, match="taken: cannot save results, path exists"):
        simulate(s1_system, out=path)
    assert calls == [] and path.read_text() == "not a results folder"

"""Case S5L: a wheel lifts; reported in the result, after a save/load and by the CLI; the
linear springs would have pulled the ground instead."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from flexmm.cli import main
from flexmm.control.system import build_system
from flexmm.dynamics.nonlinear import SuspensionForce, lift_off_events
from flexmm.dynamics.reference import simulate_reference
from flexmm.dynamics.simulate import simulate
from flexmm.dynamics.system import SystemOptions
from flexmm.model.corner_law import CornerLaw
from flexmm.model.nonlinear_suspension import NonlinearCorners
from flexmm.model.paper_arm import HEAVY_PAYLOAD_MASS, heavy_payload_urdf_path, paper_arm
from flexmm.model.urdf_generator import arm_urdf_string
from flexmm.results import SimulationResult
from flexmm.studies.cases import CASES, case_spec, case_system, run_case


def test_committed_heavy_payload_urdf_equals_generator_output():
    assert heavy_payload_urdf_path().read_text() == arm_urdf_string(paper_arm(HEAVY_PAYLOAD_MASS))


@pytest.fixture(scope="module")
def runs():
    return run_case("S5L"), run_case("S5L", linear_suspension=True)


def test_a_rear_wheel_lifts_and_touches_down_again(runs):
    result, _ = runs
    assert CASES["S5L"].suspension_law == CornerLaw(exact_geometry=True)
    events = lift_off_events(result)
    assert len(events) == 1
    (event,) = events
    assert (event.corner, event.name) == (2, "rear_right")
    assert 0.5 < event.lift_off_s < event.touch_down_s < result.t[-1]
    normal = result.extra["corner_normal_force"]
    assert normal.shape == (len(result.t), 4) and (normal >= 0).all()
    lifted = (result.t >= event.lift_off_s) & (result.t < event.touch_down_s)
    assert not normal[lifted, 2].any() and (normal[~lifted, 2] > 0).all()
    contact = result.metadata["corner_contact"]
    assert [c["name"] for c in contact] == ["front_left", "rear_left", "rear_right", "front_right"]
    assert contact[2]["min_normal_force_N"] == 0.0
    np.testing.assert_allclose([c["max_normal_force_N"] for c in contact], normal.max(axis=0))


def test_the_law_alone_changes_nothing_until_a_wheel_nears_lifting(runs):
    """With the law's correction only (no exact geometry) and until the rear-right wheel is
    within the contact ramp of lifting, the law is the linear spring: the correction is
    exactly zero and the run is the linear path's to round-off."""
    _, linear = runs
    system = case_system("S5L")
    spec = dataclasses.replace(
        system.spec,
        suspension=dataclasses.replace(system.spec.suspension, nonlinear=CornerLaw()),
    )
    # the law alone, on linearised springs, rocks the vehicle 0.28 rad off its path, beyond
    # the linear model's range (docs/cases.md): this checks the law, not a result
    result = simulate(
        dataclasses.replace(system, plant=dataclasses.replace(system.plant, spec=spec)),
        validity="off",
    )
    normal = result.extra["corner_normal_force"]
    first = int(np.argmax(normal[:, 2] < system.suspension.corner_stiffness[2] * 0.002))
    assert first > 0 and lift_off_events(result)[0].corner == 2
    same = np.abs(result.tip_error[:first] - linear.tip_error[:first]).max()
    assert same < 1e-9 * linear.max_tip_error


def test_the_linear_springs_pull_the_ground_instead(runs):
    result, linear = runs
    assert "corner_normal_force" not in linear.extra and not lift_off_events(linear)
    system = case_system("S5L", linear_suspension=True)
    rot, pos, _ = system.nominal.vehicle_motion(linear.t)
    spring = SuspensionForce(
        NonlinearCorners(system.suspension, CornerLaw.linear()),
        rot,
        pos,
        system.perturbation.layout.vehicle,
    )
    normal = spring.normal_forces(linear.extra["coordinates"])
    assert normal[:, 2].min() < 0  # tension: the spring holds the wheel down
    assert (normal[:, [0, 1, 3]] > 0).all()
    # without that pull the vehicle rolls further and the tip strays further
    assert result.max_tip_error > linear.max_tip_error


def test_events_survive_save_and_load(runs, tmp_path):
    result, _ = runs
    result.save(tmp_path / "s5l")
    assert lift_off_events(SimulationResult.load(tmp_path / "s5l")) == lift_off_events(result)


def test_a_lift_off_run_streamed_to_disk_records_its_corner_forces(runs, tmp_path):
    """The contact record (a whole-run array the nonlinear term makes at the end) goes into
    the streamed folder too; every array is the in-memory run's."""
    held, _ = runs
    streamed = simulate(case_system("S5L"), name=held.metadata["case"], out=tmp_path / "s5l")
    assert "corner_normal_force" in streamed.extra
    assert list(streamed.arrays()) == list(held.arrays())
    for name, array in held.arrays().items():
        assert np.array_equal(streamed.arrays()[name], array), name
    assert lift_off_events(streamed) == lift_off_events(held)


def test_cli_run_prints_the_lift_off(tmp_path, capsys):
    assert main(["run", "S5L", "--out", str(tmp_path), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "wheel lift-off: 1" in out
    assert "corner 2 (rear_right): lifted 0.6" in out


def test_rigid_s5l_follows_the_nonlinear_aba_reference_with_the_law(paper_spec):
    """Rigid links, the same law in the fully nonlinear ABA reference (exact corner
    geometry): with exact geometry the perturbation method's tip-error history is within 5 %
    of it (the linear path on the linear springs: 9 %), both see the rear-right wheel lift
    near 0.65 s; the law's correction alone, on linearised springs, strays much further."""
    spec = case_spec(CASES["S5L"], paper_spec)
    system = build_system(spec, SystemOptions(locked=False))
    pert, ref = simulate(system), simulate_reference(system, step=5e-4)
    corners = NonlinearCorners(system.suspension, spec.suspension.nonlinear)

    def lifted(result):
        rotations = np.array([pin.exp3(w) for w in result.vehicle_pose[:, 3:]])
        normal = corners.normal_forces_many(rotations, result.vehicle_pose[:, :3])
        return result.t[normal[:, 2] <= 0]

    def spread(result):
        return np.abs(result.tip_error - ref.tip_error).max() / ref.max_tip_error

    assert spread(pert) < 0.05
    assert pert.max_tip_error == pytest.approx(ref.max_tip_error, rel=0.02)
    assert abs(lifted(pert)[0] - lifted(ref)[0]) < 0.03
    assert [e.corner for e in lift_off_events(pert)] == [2]
    alone = dataclasses.replace(
        spec, suspension=dataclasses.replace(spec.suspension, nonlinear=CornerLaw())
    )
    assert spread(simulate(build_system(alone, SystemOptions(locked=False)))) > 3 * spread(pert)

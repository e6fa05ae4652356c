"""Beyond the paper: model-based compensation of the vehicle's tilt and the links' sag in
the command, with the measured vehicle rocking fed back through inverse kinematics."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from flexmm.control.compensation import VehicleFeedbackPD, compensated_command
from flexmm.dynamics.simulate import simulate
from flexmm.dynamics.system import build_system, with_controller
from flexmm.dynamics.trajectory import PointToPoint
from flexmm.scenarios import calibrated_spec


@pytest.fixture(scope="module")
def s5(paper_spec):
    spec = calibrated_spec(paper_spec, "reported_errors")
    m = spec.motion
    reference = PointToPoint(m.pose_a, m.pose_b, m.duration, m.profile)

    def build(trajectory):
        with warnings.catch_warnings():  # corrected commands may exceed the URDF's rate limits
            warnings.simplefilter("ignore")
            return build_system(
                spec, locked=False, flexible=True, trajectory=trajectory, reference=reference
            )

    baseline = simulate(build(reference))
    command, report = compensated_command(build, reference)
    system = build(command)
    compensated = simulate(system)
    feedback = with_controller(system, VehicleFeedbackPD.from_pd(system.controller, system.nominal))
    both = simulate(feedback)
    return baseline, report, compensated, both


def test_newton_on_the_static_tip_error_converges(s5):
    _, report, _, _ = s5
    assert report.residuals[-1] < 2e-3  # m
    assert report.residuals[-1] < report.residuals[-2] < report.residuals[-3]


def test_the_tip_target_stays_the_original_command(s5):
    """The target is the rigid tip of the original command with the vehicle at the run's
    initial equilibrium, which the corrected start pose moves (and tilts) slightly: the
    target path moves by less than 0.2 mm, an order below what is left of the error."""
    baseline, _, compensated, both = s5
    for run in (compensated, both):
        shift = np.linalg.norm(run.tip_position_cmd - baseline.tip_position_cmd, axis=1)
        assert shift.max() < 2e-4


def test_compensation_and_vehicle_feedback_cut_s5_tenfold(s5):
    """S5 (reported_errors): 104 mm uncompensated; the corrected command removes the slow
    tilt and the sag, the fed-back rocking the rest: at least 10x, below 5 mm (2.0 mm)."""
    baseline, _, compensated, both = s5
    print(
        f"S5 max tip error: {1e3 * baseline.max_tip_error:.1f} mm, compensated command "
        f"{1e3 * compensated.max_tip_error:.1f} mm, + vehicle feedback "
        f"{1e3 * both.max_tip_error:.2f} mm; peak torques "
        f"{np.round(both.peak_joint_torque, 1)} N·m"
    )
    assert compensated.max_tip_error < baseline.max_tip_error
    assert both.max_tip_error < baseline.max_tip_error / 10
    assert both.max_tip_error < 5e-3


def test_the_flexible_sag_fed_forward_recovers_most_of_s4(paper_spec):
    """S4 (locked, reported_errors): 12 mm with the rigid gravity feed-forward; with the
    static sag of the flexible model compensated in the command, what is left is about the
    dynamic flexing of S3 (1.9 mm)."""
    spec = calibrated_spec(paper_spec, "reported_errors")
    m = spec.motion
    reference = PointToPoint(m.pose_a, m.pose_b, m.duration, m.profile)

    def build(trajectory):
        return build_system(
            spec, locked=True, flexible=True, trajectory=trajectory, reference=reference
        )

    s4 = simulate(build(reference)).max_tip_error
    command, _ = compensated_command(build, reference)
    fed_forward = simulate(build(command)).max_tip_error
    s3 = simulate(build_system(spec, locked=True, gravity=False, flexible=True)).max_tip_error
    assert fed_forward < s4 / 4
    assert fed_forward == pytest.approx(s3, rel=0.25)

"""Beyond the paper: model-based compensation of the vehicle's tilt and the links' sag in
the command, with the measured vehicle rocking fed back through inverse kinematics."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from flexmm.control.sensor import SensorModel
from flexmm.control.stability import closed_loop_spectrum
from flexmm.control.system import build_system
from flexmm.control.vehicle_feedback import VehicleFeedbackPD
from flexmm.dynamics.simulate import simulate
from flexmm.dynamics.system import SystemOptions, close_loop
from flexmm.dynamics.trajectory import PointToPoint
from flexmm.errors import FlexmmWarning
from flexmm.planner import TOLERANCE, CompensatedCommand, compensated_command
from flexmm.studies.cases import calibrated_spec


@pytest.fixture(scope="module")
def s5(paper_spec):
    spec = calibrated_spec(paper_spec, "reported_errors")
    m = spec.motion
    reference = PointToPoint(m.pose_a, m.pose_b, m.duration, m.profile)

    def build(trajectory):
        with warnings.catch_warnings():  # corrected commands may exceed the URDF's rate limits
            warnings.simplefilter("ignore")
            return build_system(
                spec,
                SystemOptions(locked=False, flexible=True),
                trajectory=trajectory,
                reference=reference,
            )

    baseline = simulate(build(reference))
    planned = compensated_command(build, reference)
    command, report = planned.trajectory, planned.report
    system = build(command)
    compensated = simulate(system)
    feedback = close_loop(system.plant, VehicleFeedbackPD.factory())
    both = simulate(feedback)
    return baseline, report, compensated, both, system, (build, reference, planned)


def test_newton_on_the_static_tip_error_converges_to_its_tolerance(s5):
    report = s5[1]
    assert report.converged
    assert report.residuals[-1] <= TOLERANCE  # 1 pm
    assert report.residuals[-1] < report.residuals[-2] < report.residuals[-3]


def test_the_plan_is_the_solution_of_the_static_tip_error_not_where_passes_stopped(s5):
    """Started from another correction (the plan's own, 1 % larger), the planner comes back
    to the same command: to 1e-10 rad, the solution of e(δ) = 0 the plan converged to."""
    build, reference, planned = s5[-1]
    start = CompensatedCommand(
        planned.trajectory, planned.report, planned.times, 1.01 * planned.delta, planned.jacobians
    )
    again = compensated_command(build, reference, start=start)
    assert again.report.converged and len(again.report.residuals) > 2  # it had work to do
    assert np.abs(again.delta - planned.delta).max() < 1e-10
    assert np.abs(planned.delta).max() > 1e-3  # a correction that is there


def test_a_plan_that_does_not_converge_says_so(s5):
    build, reference, _ = s5[-1]
    with pytest.warns(FlexmmWarning, match="did not converge"):
        planned = compensated_command(build, reference, max_iterations=1)
    assert not planned.report.converged and len(planned.report.residuals) == 2


def test_the_tip_target_stays_the_original_command(s5):
    """The target is the rigid tip of the original command with the vehicle at the run's
    initial equilibrium, which the corrected start pose moves (and tilts) slightly: the
    target path moves by less than 0.2 mm, an order below what is left of the error."""
    baseline, _, compensated, both, *_ = s5
    for run in (compensated, both):
        shift = np.linalg.norm(run.tip_position_cmd - baseline.tip_position_cmd, axis=1)
        assert shift.max() < 2e-4


def test_compensation_and_vehicle_feedback_cut_s5_tenfold(s5):
    """S5 (reported_errors): 104 mm uncompensated; the corrected command removes the slow
    tilt and the sag, the fed-back rocking the rest: at least 10x, below 5 mm (3.7 mm)."""
    baseline, _, compensated, both, *_ = s5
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
    static sag of the flexible model compensated in the command, what is left is the
    dynamic flexing of S3: the tip-error history equals S3's (gravity off) to 3 % of its
    peak (0.09 of 3.06 mm), and what the feed-forward took away is most of S4 (11.5 mm).

    S3 is a quarter of S4 since link 1's twist is modelled (issue 18: joint 1's acceleration
    torque through the twist and the joint spring, dynamic flexing that no static
    feed-forward removes), so the residual is compared with S3 itself, not with S4 / 4."""
    spec = calibrated_spec(paper_spec, "reported_errors")
    m = spec.motion
    reference = PointToPoint(m.pose_a, m.pose_b, m.duration, m.profile)

    def build(trajectory):
        return build_system(
            spec,
            SystemOptions(locked=True, flexible=True),
            trajectory=trajectory,
            reference=reference,
        )

    def error(result):
        return result.tip_position - result.tip_position_cmd

    s4 = simulate(build(reference))
    command = compensated_command(build, reference).trajectory
    fed_forward = simulate(build(command))
    s3 = simulate(build_system(spec, SystemOptions(locked=True, gravity=False, flexible=True)))
    left = np.linalg.norm(error(fed_forward) - error(s3), axis=1).max()
    removed = np.linalg.norm(error(s4) - error(fed_forward), axis=1).max()
    print(
        f"S4 {1e3 * s4.max_tip_error:.3f} mm, fed forward {1e3 * fed_forward.max_tip_error:.3f}"
        f" mm, S3 {1e3 * s3.max_tip_error:.3f} mm; history vs S3 {1e3 * left:.3f} mm, "
        f"removed {1e3 * removed:.3f} mm"
    )
    assert left < 0.05 * s3.max_tip_error
    assert fed_forward.max_tip_error == pytest.approx(s3.max_tip_error, rel=0.05)
    assert removed > 0.9 * s4.max_tip_error


def test_the_vehicle_feedback_keeps_the_closed_loop_stable(s5):
    """With the default λ² the frozen-time closed loop is stable along the whole path and at
    rest at pose B; with λ² = 1e-3 m² (larger IK gains near the straight arm) it is not."""
    system = s5[4]
    good = close_loop(system.plant, VehicleFeedbackPD.factory())
    assert closed_loop_spectrum(good, spacing=0.02).stable
    aggressive = VehicleFeedbackPD.factory(damping=1e-3)
    rest = closed_loop_spectrum(close_loop(system.plant, aggressive), times=np.array([3.0]))
    assert not rest.stable


def test_an_ideal_imu_gives_the_plain_feedback_bit_for_bit(s5):
    """The sensor path (states, gains through `sensor_feedback`) with an ideal sensor has no
    states and reproduces the plain gains exactly."""
    both, system = s5[3], s5[4]
    ideal = VehicleFeedbackPD.factory(sensor=SensorModel())
    again = simulate(close_loop(system.plant, ideal))
    assert np.array_equal(again.tip_error, both.tip_error)
    assert np.array_equal(again.joint_torque, both.joint_torque)


def test_a_slower_imu_leaves_more_error(s5):
    """Bandwidth 50 → 10 Hz, then 10 ms of delay on top: each costs tip error, none
    destabilises the loop."""
    both, system = s5[3], s5[4]
    errors = []
    for sensor in (
        SensorModel(bandwidth=50.0),
        SensorModel(bandwidth=10.0),
        SensorModel(bandwidth=10.0, delay=0.01),
    ):
        ctrl = VehicleFeedbackPD.factory(sensor=sensor)
        run = close_loop(system.plant, ctrl)
        errors.append(simulate(run, step=1e-3).max_tip_error)
        assert closed_loop_spectrum(run, times=np.array([3.0])).stable
    print("IMU 50 Hz, 10 Hz, 10 Hz + 10 ms:", [f"{1e3 * e:.2f} mm" for e in errors])
    assert both.max_tip_error < errors[0] < errors[1] < errors[2] < 5 * both.max_tip_error


def test_a_noisy_imu_run_is_reproducible_bit_for_bit_and_carries_its_sensor(s5):
    """Seeded noise: the same seed gives the same run bit for bit, another seed another;
    the run's metadata carries the sensor's settings."""
    system = s5[4]
    runs = []
    for seed in (0, 0, 1):
        sensor = SensorModel(bandwidth=20.0, noise=1e-4, seed=seed)
        ctrl = VehicleFeedbackPD.factory(sensor=sensor)
        runs.append(simulate(close_loop(system.plant, ctrl), step=1e-3))
    assert np.array_equal(runs[0].tip_error, runs[1].tip_error)
    assert np.array_equal(runs[0].joint_torque, runs[1].joint_torque)
    assert not np.array_equal(runs[0].joint_torque, runs[2].joint_torque)
    settings = runs[0].metadata["controller"]
    assert settings["type"] == "VehicleFeedbackPD"
    assert settings["sensor"]["noise"] == 1e-4 and settings["sensor"]["seed"] == 0
    assert runs[0].metadata["corrected_command"] is True


def test_a_noisy_imu_run_streamed_to_disk_keeps_its_sensor_states(s5, tmp_path):
    """The sensor's states are written beside the coordinates as the run goes, the same
    bits as the in-memory run's."""
    ctrl = VehicleFeedbackPD.factory(sensor=SensorModel(bandwidth=20.0, noise=1e-4, seed=3))
    system = close_loop(s5[4].plant, ctrl)
    held = simulate(system, step=1e-3)
    streamed = simulate(system, step=1e-3, out=tmp_path / "imu")
    assert held.extra["sensor_states"].shape[1] > 0
    assert list(streamed.arrays()) == list(held.arrays())
    for name, array in held.arrays().items():
        assert np.array_equal(streamed.arrays()[name], array), name


def test_a_slow_sensor_acts_as_its_lag_on_the_feedback(s5):
    """At the rocking's low frequencies a Butterworth low-pass is a delay of √2/ω_c and the
    Padé delay a delay τ: the tip error's departure from the ideal sensor's run is
    proportional to the lag — halved when the bandwidth doubles, doubled with the delay,
    and equal between 100 Hz (2.25 ms) and 2 ms up to their ratio."""
    system = s5[4]
    step = 2.5e-4  # resolves the 100 Hz filter and the 2 ms Padé states (ωh ≤ 0.43)

    def departure(sensor):
        ctrl = VehicleFeedbackPD.factory(sensor=sensor)
        return simulate(close_loop(system.plant, ctrl), step=step).tip_error

    ideal = departure(None)
    d = {
        key: np.abs(departure(sensor) - ideal).max()
        for key, sensor in {
            "50 Hz": SensorModel(bandwidth=50.0),
            "100 Hz": SensorModel(bandwidth=100.0),
            "2 ms": SensorModel(delay=0.002),
            "4 ms": SensorModel(delay=0.004),
        }.items()
    }
    print({k: f"{1e3 * v:.4f} mm" for k, v in d.items()})
    assert d["50 Hz"] / d["100 Hz"] == pytest.approx(2.0, rel=0.02)
    assert d["4 ms"] / d["2 ms"] == pytest.approx(2.0, rel=0.02)
    lag_100hz = np.sqrt(2) / (2 * np.pi * 100.0)
    assert d["100 Hz"] / d["2 ms"] == pytest.approx(lag_100hz / 0.002, rel=0.02)

"""check_joint_limits: a command that leaves the URDF's joint limits warns or raises."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import flexmm
from flexmm.errors import FlexmmWarning, SpecError
from flexmm.model.joint_limits import JointLimitViolation, check_joint_limits

PI = math.pi


def _check(models, trajectory, t_end=3.0, **kwargs):
    return check_joint_limits(models, trajectory, t_end, **kwargs)


def test_the_papers_motion_is_within_limits_and_silent(paper_spec, paper_models):
    m = paper_spec.motion
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        found = _check(paper_models, flexmm.PointToPoint(m.pose_a, m.pose_b, m.duration))
    assert found == ()


def test_a_pose_at_the_limit_itself_is_within_limits(paper_models):
    trajectory = flexmm.PointToPoint((0.0, 0.0, 0.0), (PI, -PI, 0.0), 2.5)
    assert _check(paper_models, trajectory, velocity=False) == ()


def test_an_end_pose_beyond_the_limit_warns_naming_joint_time_and_limits(paper_models):
    trajectory = flexmm.PointToPoint((0.0, 0.0, 0.0), (0.0, 0.0, 4.0), 2.5)
    with pytest.warns(FlexmmWarning) as record:
        found = _check(paper_models, trajectory)
    assert [(v.joint, v.kind) for v in found] == [("joint3", "position")]
    violation = found[0]
    assert isinstance(violation, JointLimitViolation)
    assert 0.0 < violation.time < 2.5
    assert violation.worst == pytest.approx(4.0)
    assert violation.worst_time == pytest.approx(2.5)
    assert (violation.lower, violation.upper) == pytest.approx((-PI, PI))
    text = str(record[0].message)
    assert "joint 'joint3'" in text and "3.14159" in text and "reaching 4" in text


def test_action_raise_gives_a_spec_error_naming_source_and_key(paper_models):
    trajectory = flexmm.PointToPoint((-4.0, 0.0, 0.0), (0.0, 0.0, 0.0), 2.5)
    with pytest.raises(SpecError) as info:
        _check(paper_models, trajectory, action="raise", source="robot.toml", key="motion")
    assert info.value.file == "robot.toml"
    assert info.value.key == "motion"
    assert "joint 'joint1'" in str(info.value)
    assert "t = 0 s" in str(info.value)


def test_a_fast_command_exceeds_the_velocity_limit(paper_models):
    # a quintic over 0.5 s peaks at 1.875 × 3 / 0.5 = 11.25 rad/s against the URDF's 3 rad/s
    trajectory = flexmm.PointToPoint((0.0, 0.0, 0.0), (0.0, 3.0, 0.0), 0.5)
    with pytest.warns(FlexmmWarning, match="joint2.*rate"):
        found = _check(paper_models, trajectory)
    assert [(v.joint, v.kind) for v in found] == [("joint2", "velocity")]
    assert found[0].worst == pytest.approx(11.25, rel=1e-3)
    assert _check(paper_models, trajectory, velocity=False) == ()


def test_an_overshoot_between_samples_of_a_spline_is_found(paper_models):
    # every sample is inside [−π, π]; the clamped spline through them overshoots to 3.1437
    times = [0.0, 1.0, 1.05, 2.0]
    positions = [[0.0, 0.0, 0.0], [0.0, 0.0, 3.138], [0.0, 0.0, 3.138], [0.0, 0.0, 0.0]]
    trajectory = flexmm.SampledTrajectory(times, positions)
    assert max(abs(q) for row in positions for q in row) < PI
    with pytest.warns(FlexmmWarning, match="joint3"):
        found = _check(paper_models, trajectory, velocity=False)
    assert found[0].worst > PI


def test_a_callable_command_is_sampled_too(paper_models):
    trajectory = flexmm.CallableTrajectory(lambda t: np.array([0.0, 0.0, 2.0 * t]), 2.0, 3)
    with pytest.warns(FlexmmWarning):
        found = _check(paper_models, trajectory, t_end=2.0)
    assert found[0].time == pytest.approx(PI / 2.0, abs=2e-3)


def test_a_non_finite_command_is_always_an_error(paper_models):
    class Broken(flexmm.dynamics.trajectory.JointTrajectory):
        n_joints = 3
        duration = 1.0

        def __call__(self, t):
            q = np.array([0.0, 0.0, math.nan if t > 0.5 else 0.0])
            return q, np.zeros(3), np.zeros(3)

    with pytest.raises(SpecError, match="finite joint angles"):
        _check(paper_models, Broken(), t_end=1.0)


@pytest.mark.parametrize(
    ("kwargs", "t_end", "key"),
    [
        ({"action": "ignore"}, 3.0, "action"),
        ({"action": True}, 3.0, "action"),
        ({}, 0.0, "t_end"),
        ({}, -1.0, "t_end"),
        ({}, math.nan, "t_end"),
        ({}, True, "t_end"),
    ],
)
def test_bad_arguments_are_spec_errors(paper_models, kwargs, t_end, key):
    trajectory = flexmm.PointToPoint((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 2.5)
    with pytest.raises(SpecError) as info:
        check_joint_limits(paper_models, trajectory, t_end, **kwargs)
    assert info.value.key == key


def test_a_command_for_other_joints_is_a_spec_error(paper_models):
    with pytest.raises(SpecError, match="3 joints"):
        _check(paper_models, flexmm.PointToPoint((0.0,), (1.0,), 1.0))


def test_every_violation_is_reported_once_in_one_warning(paper_models):
    trajectory = flexmm.PointToPoint((0.0, 0.0, 0.0), (4.0, -4.0, 4.0), 1.0)
    with pytest.warns(FlexmmWarning) as record:
        found = _check(paper_models, trajectory)
    assert len(record) == 1
    assert {(v.joint, v.kind) for v in found} == {
        (j, k) for j in ("joint1", "joint2", "joint3") for k in ("position", "velocity")
    }


def test_the_check_samples_the_integration_grid_when_given_its_step(paper_models):
    calls = []

    def command(t):
        calls.append(np.size(t))
        t = np.asarray(t, dtype=float)
        return np.stack([0.0 * t, 0.0 * t, 4.0 * np.clip(t / 2.5, 0, 1)], axis=-1)

    trajectory = flexmm.CallableTrajectory(command, 2.5, 3, vectorised=True)
    with pytest.warns(FlexmmWarning):
        found = _check(paper_models, trajectory, step=2e-3)
    assert calls == [1501] * 3  # 3 s on a 2 ms grid, one vectorised call (and two for rates)
    assert found[0].time == pytest.approx(1.964, abs=1e-12)  # first grid time past 2.5 π/4
    with pytest.raises(SpecError, match="step"):
        _check(paper_models, trajectory, step=-1.0)


def test_a_long_grid_is_checked_in_chunks_with_the_same_violations(paper_models, monkeypatch):
    """The command is sampled a chunk of the grid at a time (no whole-run arrays on a long
    run): the first time outside, the worst value and its time are those of one pass."""
    import flexmm.model.joint_limits as joint_limits

    trajectory = flexmm.PointToPoint((0.0, 0.0, 0.0), (4.0, -4.0, 4.0), 1.0)
    with pytest.warns(FlexmmWarning):
        whole = _check(paper_models, trajectory, step=2e-3)
    monkeypatch.setattr(joint_limits, "_CHUNK", 7)
    with pytest.warns(FlexmmWarning):
        chunked = _check(paper_models, trajectory, step=2e-3)
    assert chunked == whole and len(whole) == 6


@pytest.mark.parametrize(
    ("t_end", "duration", "step"),
    [
        (300.0, 2.5, 2e-3),  # the end of the motion on the grid
        (300.0, 131.071, 2e-3),  # between the first two chunks (65,536 samples each)
        (300.0, 131.072, 2e-3),  # the second chunk's first sample
        (200.0, 2.5003, 1e-3),  # off the grid, inside a chunk
        (3.0, 2.0, None),  # every millisecond
        (300.0, 150.00001, None),  # 100,001 samples at most
    ],
)
def test_the_sampled_times_come_in_chunks_of_the_whole_grid(t_end, duration, step):
    """Chunk by chunk (no array of a long run's grid), the times are the whole grid's with
    the end of the motion merged in: the same floats, in order, none twice."""
    from flexmm.model import joint_limits

    chunks = list(joint_limits._time_chunks(t_end, duration, step))
    if step is not None:
        grid = np.arange(max(1, round(t_end / step)) + 1) * step
    else:
        count = min(
            max(math.ceil(t_end / joint_limits._SAMPLE_STEP), 100), joint_limits._MAX_SAMPLES
        )
        grid = np.linspace(0.0, t_end, count + 1)
    assert np.array_equal(np.concatenate(chunks), np.union1d(grid, [duration]))
    assert all(len(chunk) <= joint_limits._CHUNK + 1 for chunk in chunks)

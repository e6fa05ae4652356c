"""Commanded trajectories: end conditions and derivatives."""

from __future__ import annotations

import numpy as np
import pytest

from flexmm.dynamics.trajectory import CallableTrajectory, PointToPoint, SampledTrajectory
from flexmm.errors import SpecError


@pytest.mark.parametrize("profile", ["quintic", "cycloidal", "cubic"])
def test_point_to_point_ends_and_derivatives(profile):
    traj = PointToPoint((0.0, 1.0), (2.0, -1.0), 2.5, profile)
    q0, qd0, _ = traj(0.0)
    q1, qd1, qdd1 = traj(3.0)
    np.testing.assert_allclose(q0, [0.0, 1.0])
    np.testing.assert_allclose(q1, [2.0, -1.0])
    np.testing.assert_allclose(qd0, 0.0, atol=1e-15)
    np.testing.assert_allclose(qd1, 0.0)
    np.testing.assert_allclose(qdd1, 0.0)
    h = 1e-6
    for t in (0.3, 1.1, 2.2):
        _q, qd, qdd = traj(t)
        np.testing.assert_allclose(qd, (traj(t + h)[0] - traj(t - h)[0]) / (2 * h), atol=1e-7)
        np.testing.assert_allclose(qdd, (traj(t + h)[1] - traj(t - h)[1]) / (2 * h), atol=1e-6)


def test_quintic_peak_acceleration_is_the_textbook_value():
    """Minimum jerk: peak acceleration 10/√3 Δ/T² at τ = (3 − √3)/6."""
    traj = PointToPoint((0.0,), (1.0,), 2.0, "quintic")
    tau = (3 - np.sqrt(3)) / 6
    assert traj(tau * 2.0)[2][0] == pytest.approx(10 / np.sqrt(3) / 4.0, rel=1e-12)


def test_sampled_trajectory_interpolates_and_holds():
    t = np.linspace(0, 2, 21)
    q = np.column_stack([np.sin(t), t**2])
    traj = SampledTrajectory(t, q)
    np.testing.assert_allclose(traj(1.0)[0], [np.sin(1.0), 1.0], atol=1e-3)
    np.testing.assert_allclose(traj(5.0)[0], q[-1])
    np.testing.assert_allclose(traj(5.0)[1], 0.0)
    with pytest.raises(SpecError, match="increasing"):
        SampledTrajectory(t[::-1], q)


def test_callable_trajectory_differentiates_positions():
    traj = CallableTrajectory(lambda t: np.array([np.sin(3 * t)]), 2.0, 1)
    _q, qd, qdd = traj(0.4)
    assert qd[0] == pytest.approx(3 * np.cos(1.2), rel=1e-8)
    assert qdd[0] == pytest.approx(-9 * np.sin(1.2), rel=1e-4)


def test_bad_duration_is_refused():
    with pytest.raises(SpecError, match="duration"):
        PointToPoint((0.0,), (1.0,), 0.0)

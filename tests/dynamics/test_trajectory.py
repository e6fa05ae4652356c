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


def test_vectorised_callable_equals_the_scalar_one_and_calls_once():
    calls = []

    def wave(t):
        calls.append(np.ndim(t))
        t = np.asarray(t, dtype=float)
        return np.stack([np.sin(t), 0.5 * np.cos(2 * t)], axis=-1)

    times = np.linspace(0.0, 2.0, 41)
    scalar = CallableTrajectory(wave, 2.0, 2)
    vector = CallableTrajectory(wave, 2.0, 2, vectorised=True)
    expected = scalar.many(times)
    calls.clear()
    got = vector.many(times)
    assert calls == [1, 1, 1]  # q(t), q(t + h), q(t − h): one call each for all times
    for a, b in zip(got, expected, strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    q, qd, _ = vector(1.0)
    np.testing.assert_allclose(qd, [np.cos(1.0), -np.sin(2.0)], atol=1e-8)
    np.testing.assert_allclose(q, wave(1.0), atol=0)


def test_vectorised_callable_with_rates_and_a_non_finite_value():
    def full(t):
        t = np.asarray(t, dtype=float)[:, None]
        return t**2, 2 * t, 2 + 0 * t

    traj = CallableTrajectory(full, 1.0, 1, vectorised=True)
    _, qd, qdd = traj.many(np.array([0.0, 0.5]))
    np.testing.assert_array_equal(qd[:, 0], [0.0, 1.0])
    np.testing.assert_array_equal(qdd[:, 0], [2.0, 2.0])
    bad = CallableTrajectory(lambda t: np.where(t > 0, t, np.nan)[:, None], 1.0, 1, vectorised=True)
    with pytest.raises(SpecError, match="finite joint values"):
        bad.many(np.array([1.0, -1.0]))

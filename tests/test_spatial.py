"""The SE(3) exponential's right Jacobian: Pinocchio's where Pinocchio is accurate, and
free of its round-off at the small angles of a vehicle rocking on its suspension."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from flexmm.spatial import exp6_right_jacobian, exp6_right_jacobian_many


def _twist(rng, angle):
    xi = rng.standard_normal(6)
    xi[3:] *= angle / np.linalg.norm(xi[3:])
    return xi


@pytest.mark.parametrize("angle", (0.2, 0.3, 1.0, 2.5))
def test_equals_pinocchio_where_pinocchio_is_accurate(angle):
    rng = np.random.default_rng(3)
    for _ in range(10):
        xi = _twist(rng, angle)
        np.testing.assert_allclose(exp6_right_jacobian(xi), pin.Jexp6(xi), atol=2e-14)


@pytest.mark.parametrize("angle", (1e-7, 4e-4, 1e-2, 0.25, 0.7))
def test_it_is_the_derivative_of_the_exponential(angle):
    """exp(ξ + δ) = exp(ξ) exp(J_r δ): the matrix logarithm of exp(ξ)⁻¹ exp(ξ + δ), by
    central differences (Pinocchio's log6 is accurate for the ~1e-6 angles it is given)."""
    rng = np.random.default_rng(5)
    xi = _twist(rng, angle) * np.array([0.01, 0.01, 0.01, 1, 1, 1])
    base = pin.exp6(xi)
    eps = 1e-6
    fd = np.zeros((6, 6))
    for c in range(6):
        d = np.zeros(6)
        d[c] = eps
        plus = pin.log6(base.actInv(pin.exp6(xi + d))).vector
        minus = pin.log6(base.actInv(pin.exp6(xi - d))).vector
        fd[:, c] = (plus - minus) / (2 * eps)
    np.testing.assert_allclose(exp6_right_jacobian(xi), fd, atol=1e-8)


def test_no_round_off_noise_at_the_rocking_angles():
    """At the 4e-4 rad of case S5L's vehicle, a 1e-14 change of the twist moved Pinocchio's
    translation-rotation block by ~1e-9 (its closed form loses eps / θ⁴), noise above the
    Newton tolerance once multiplied by the vehicle's weight. Here it moves by round-off."""
    xi = np.array([-5.05e-04, 9.55e-04, -1.09e-02, -2.02e-04, -3.81e-04, 8.35e-05])
    rng = np.random.default_rng(7)
    stack = exp6_right_jacobian_many(xi + 1e-14 * rng.standard_normal((30, 6)))
    assert stack.std(axis=0).max() < 1e-13


def test_continuous_where_the_series_hands_over():
    rng = np.random.default_rng(9)
    xi = _twist(rng, 1.0)
    below = exp6_right_jacobian(xi * (0.25 - 1e-12))
    above = exp6_right_jacobian(xi * (0.25 + 1e-12))
    np.testing.assert_allclose(below, above, atol=1e-12)


def test_cross_many_is_numpys_cross_bit_for_bit():
    from flexmm.spatial import cross_many

    rng = np.random.default_rng(2)
    a, b = rng.standard_normal((5, 4, 3)), rng.standard_normal((4, 3))
    assert np.array_equal(cross_many(a, b), np.cross(a, b))


def test_quaternion_rotations_are_pinocchios_bit_for_bit():
    from flexmm.spatial import quaternion_rotations

    rng = np.random.default_rng(6)
    xyzquat = rng.standard_normal((200, 7))
    xyzquat[:100, 3:] /= np.linalg.norm(xyzquat[:100, 3:], axis=1, keepdims=True)
    theirs = np.array([pin.XYZQUATToSE3(q).rotation for q in xyzquat])
    assert np.array_equal(quaternion_rotations(xyzquat[:, 3:]), theirs)

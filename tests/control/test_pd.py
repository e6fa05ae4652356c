"""PD design on the rigid model and the rigid-model feed-forward."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from flexmm.dynamics.controller import JointCommand


def test_gains_give_each_joint_the_bandwidth_and_damping(s1_system, paper_spec):
    """Kp = J ω², Kd = 2 ζ J ω with J the fixed-base inertia diagonal at the design pose:
    each joint alone is a 10 Hz, ζ = 0.707 second-order system."""
    ctrl = s1_system.controller
    models = s1_system.models
    q = models.configuration(True, paper_spec.pose(paper_spec.control.design_pose))
    mass = pin.crba(models.fixed, models.fixed.createData(), q)
    j = np.diag(np.triu(mass) + np.triu(mass, 1).T)
    omega = np.sqrt(ctrl.kp / j)
    np.testing.assert_allclose(omega / (2 * np.pi), 10.0, rtol=1e-12)
    np.testing.assert_allclose(ctrl.kd / (2 * j * omega), 0.707, rtol=1e-12)


def test_gravity_feedforward_is_the_fixed_base_static_torque(s1_system):
    ctrl = s1_system.controller
    q = np.radians([20.0, 10.0, -30.0])
    tau = ctrl.feedforward(0.0, JointCommand(q, np.zeros(3), np.zeros(3)))
    # joint 3 holds link 3 + payload: m g r cos(θ2 + θ3) summed (independent hand value)
    c = np.cos(np.radians(-20.0))
    expected_j3 = 9.81 * (11.1 * 0.375 + 25.0 * 0.75) * c
    assert tau[2] == pytest.approx(expected_j3, rel=1e-12)
    assert tau[0] == pytest.approx(0.0, abs=1e-9)

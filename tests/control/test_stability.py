"""The frozen-time closed-loop spectrum against an independent assembly, and the bisection
for a critical parameter."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from flexmm.control.stability import closed_loop_spectrum, critical_value
from flexmm.control.system import build_system
from flexmm.dynamics.system import SystemOptions
from flexmm.dynamics.trajectory import PointToPoint


@pytest.fixture(scope="module")
def held_at_b(paper_spec):
    b = paper_spec.motion.pose_b
    return build_system(paper_spec, SystemOptions(locked=True), trajectory=PointToPoint(b, b, 0.2))


def test_the_spectrum_of_the_pd_held_arm_is_that_of_crba_and_the_gains(held_at_b):
    """Held at rest, the closed loop is M θ̈ + Kd θ̇ + (Kp + ∂g/∂q) θ = 0 with M = CRBA:
    the eigenvalues of its state matrix, assembled here from Pinocchio directly."""
    system = held_at_b
    model = system.models.fixed
    data = model.createData()
    q = system.models.configuration(True, np.asarray(system.spec.motion.pose_b))
    mass = pin.crba(model, data, q)
    mass = np.triu(mass) + np.triu(mass, 1).T
    gravity = np.zeros((model.nv, model.nv))
    for i in range(model.nv):
        dq = np.zeros(model.nv)
        dq[i] = 1e-7
        gravity[:, i] = (
            pin.computeGeneralizedGravity(model, data, pin.integrate(model, q, dq)).copy()
            - pin.computeGeneralizedGravity(model, data, pin.integrate(model, q, -dq)).copy()
        ) / 2e-7
    kp, kd = np.diag(system.controller.kp), np.diag(system.controller.kd)
    n = model.nv
    state = np.block(
        [
            [np.zeros((n, n)), np.eye(n)],
            [-np.linalg.solve(mass, kp + gravity), -np.linalg.solve(mass, kd)],
        ]
    )
    expected = np.linalg.eigvals(state)
    spectrum = closed_loop_spectrum(system)
    assert spectrum.stable
    assert spectrum.max_real.max() == pytest.approx(expected.real.max(), rel=1e-6)
    assert spectrum.max_real.min() == pytest.approx(expected.real.max(), rel=1e-6)  # at rest
    worst = expected[np.argmax(expected.real)]
    assert spectrum.worst_frequency == pytest.approx(abs(worst.imag) / (2 * np.pi), rel=1e-6)
    # each joint alone would be a 10 Hz, ζ = 0.707 oscillator: decay ζω = 44.4 s⁻¹ at most
    assert spectrum.margin <= 0.707 * 2 * np.pi * 10.0 * 1.001


def test_critical_value_checks_its_bracket(held_at_b):
    with pytest.raises(ValueError, match="still stable"):
        critical_value(lambda _: held_at_b, 0.0, 1.0)


def test_a_prescribed_system_has_no_closed_loop(paper_spec):
    with pytest.raises(ValueError, match="controller"):
        closed_loop_spectrum(build_system(paper_spec, SystemOptions(locked=True), controller=None))

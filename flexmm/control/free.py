"""Free joints: no actuator torque at all (for free-motion and energy checks)."""

from __future__ import annotations

import numpy as np

from flexmm.dynamics.controller import Controller, JointCommand, MeasuredState
from flexmm.dynamics.coordinates import CoordinateLayout

__all__ = ["FreeJoints"]


class FreeJoints(Controller):
    """τ = 0 on every joint: the arm moves freely about its nominal motion."""

    def __init__(self, n_joints: int):
        self.n_joints = int(n_joints)

    def feedforward(self, t: float, command: JointCommand) -> np.ndarray:
        return np.zeros(self.n_joints)

    def gains(self, t: float, layout: CoordinateLayout) -> tuple[np.ndarray, np.ndarray]:
        zero = np.zeros((self.n_joints, layout.size))
        return zero, zero.copy()

    def torque(self, t: float, command: JointCommand, state: MeasuredState) -> np.ndarray:
        return np.zeros(self.n_joints)

"""The controller interface: what the integrator needs from any joint controller.

A controller gives actuator torques (N·m, one per arm joint) of the form

    τ(t) = τ_ff(t) − G_q(t) x − G_v(t) ẋ

on the perturbation coordinates x (vehicle, joint deviations, elastic), which is what the
linear perturbation equations can carry: G_q adds to K, G_v to C and τ_ff to F, in the rows
of the actuated joints. For the nonlinear reference the same controller maps a measured
state to torques with `torque`. New controllers subclass `Controller`; the integrator does
not change.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from flexmm.dynamics.coordinates import CoordinateLayout

if TYPE_CHECKING:  # the hooks' argument types; these modules import this one
    from flexmm.dynamics.nonlinear import NonlinearForce
    from flexmm.dynamics.perturbation import PerturbationModel

__all__ = ["Controller", "JointCommand", "MeasuredState", "SensorFeedback"]


@dataclass(frozen=True)
class JointCommand:
    """Commanded joint angles, rates and accelerations at one instant (rad, rad/s, rad/s²)."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


@dataclass(frozen=True)
class MeasuredState:
    """What sensors report at one instant of a nonlinear simulation.

    Attributes:
        q, qd: actual joint angles (rad) and rates (rad/s).
        vehicle_deviation: vehicle pose deviation from its nominal pose, (6,) twist in
            the vehicle frame (m, rad); zeros when locked.
        vehicle_twist: vehicle twist in its own frame (m/s, rad/s).
    """

    q: np.ndarray
    qd: np.ndarray
    vehicle_deviation: np.ndarray
    vehicle_twist: np.ndarray


@dataclass(frozen=True)
class SensorFeedback:
    """The controller's sensor terms on the augmented coordinates (x, z): x the n
    perturbation coordinates, z the s sensor states appended after them.

    Attributes:
        names: the s states' names.
        mass, damping, stiffness: (s, s) the filters' own terms (constant).
        input_stiffness: (N, s, n) the filters' coupling to x (−B S).
        force: (N, s) the filters' forcing by the nominal signal (B y₀).
        gain_q, gain_v: (N, joints, n + s) torque per unit augmented coordinate and rate.
        feedforward: (N, joints) torque from the nominal signal, N·m.
    """

    names: tuple[str, ...]
    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    input_stiffness: np.ndarray
    force: np.ndarray
    gain_q: np.ndarray
    gain_v: np.ndarray
    feedforward: np.ndarray

    @property
    def size(self) -> int:
        return len(self.names)


class Controller(ABC):
    """Base class of joint controllers (see module docstring)."""

    @abstractmethod
    def feedforward(self, t: float, command: JointCommand) -> np.ndarray:
        """τ_ff(t), N·m."""

    @abstractmethod
    def gains(self, t: float, layout: CoordinateLayout) -> tuple[np.ndarray, np.ndarray]:
        """(G_q, G_v), each (n_joints, layout.size): torque per unit perturbation."""

    def feedforward_many(
        self, times: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray
    ) -> np.ndarray:
        """τ_ff at every time (commands as (N, joints) arrays) -> (N, joints)."""
        return np.array(
            [
                self.feedforward(float(t), JointCommand(q[k], qd[k], qdd[k]))
                for k, t in enumerate(times)
            ]
        )

    def gains_many(
        self, times: np.ndarray, layout: CoordinateLayout
    ) -> tuple[np.ndarray, np.ndarray]:
        """(G_q, G_v) at every time -> (N, joints, layout.size) each."""
        pairs = [self.gains(float(t), layout) for t in times]
        return np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])

    def sensor_terms(
        self, perturbation: PerturbationModel, times: np.ndarray
    ) -> SensorFeedback | None:
        """The sensors' states and their gains at ``times``, appended after the perturbation
        coordinates; None: no sensor states. ``perturbation`` is the plant's equations
        (their layout and nominal motion give the measured signals)."""
        return None

    def sensor_noise(self, times: np.ndarray, n_coordinates: int) -> np.ndarray | None:
        """(N, s) noise forcing of the sensor states on the integration grid; None: none."""
        return None

    def nonlinear_force(
        self, perturbation: PerturbationModel, times: np.ndarray
    ) -> NonlinearForce | None:
        """A nonlinear force of the controller's own (e.g. a sensor's range limit) on the
        integration grid ``times``, on the closed-loop equations ``perturbation``; None:
        none."""
        return None

    def torque(self, t: float, command: JointCommand, state: MeasuredState) -> np.ndarray:
        """Torques from a measured nonlinear state; default: the linear law on the joint
        deviations and the vehicle deviation."""
        layout = CoordinateLayout.rigid(tuple(f"j{i}" for i in range(len(state.q))), locked=False)
        g_q, g_v = self.gains(t, layout)
        x = np.concatenate([state.vehicle_deviation, state.q - command.q])
        xd = np.concatenate([state.vehicle_twist, state.qd - command.qd])
        return self.feedforward(t, command) - g_q @ x - g_v @ xd

"""Vehicle-rocking feedback: the measured vehicle deviation fed back through the arm's
inverse kinematics, on top of the paper's PD + gravity feed-forward.

The correction of the joint command is Δθ = −g J_θ⁺ J_ξ ξ, ξ the vehicle's deviation from
its nominal pose (an IMU and a height sensor), J_θ and J_ξ the rigid tip Jacobians w.r.t.
the joints and the vehicle twist at the nominal configuration, J_θ⁺ their damped
least-squares inverse. The PD torque then carries −Kp Δθ and −Kd Δθ̇ terms on the vehicle
coordinates. With a `SensorModel`, the vehicle deviation reaches the controller through the
sensor's states (`flexmm.control.sensor`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import cast

import numpy as np
import pinocchio as pin

from flexmm.control.pd import PDController, pd_tangent, spec_pd
from flexmm.control.sensor import SaturationForce, SensorModel, sensor_feedback
from flexmm.control.tip_kinematics import damped_inverse
from flexmm.dynamics.controller import JointCommand, MeasuredState, SensorFeedback
from flexmm.dynamics.coordinates import CoordinateLayout
from flexmm.dynamics.nominal import NominalMotion
from flexmm.dynamics.perturbation import PerturbationModel
from flexmm.dynamics.sensitivity import ControllerTangent, PlantTangent
from flexmm.dynamics.system import ControllerFactory, Plant
from flexmm.errors import FlexmmError, ModelError

__all__ = ["VehicleFeedbackPD", "vehicle_feedback_tangent"]


@dataclass(frozen=True)
class VehicleFeedbackPD(PDController):
    """PD + feed-forward with the measured vehicle rocking fed back: the joint command is
    corrected by Δθ = −J_θ⁺ J_ξ ξ, ξ the vehicle's deviation from its nominal pose (as an
    IMU and a height sensor give it) and J_θ, J_ξ the rigid tip Jacobians w.r.t. the joints
    and the vehicle twist at the nominal configuration; so the PD torque gains −Kp Δθ and
    −Kd Δθ̇ terms on the vehicle coordinates (the rate of J neglected).

    Attributes:
        nominal: the nominal motion the Jacobians are taken along.
        gain: fraction of the correction applied (1: full).
        damping: λ² of the damped least-squares inverse of J_θ, m².
        sensor: the IMU/height sensor's bandwidth, delay, noise and range (None: ideal,
            the feedback is then plain gains on the vehicle coordinates); its states join
            the perturbation coordinates (`flexmm.control.sensor`).
    """

    nominal: NominalMotion | None = field(default=None, repr=False, compare=False)
    gain: float = 1.0
    # m²: λ² of the damped least squares. Pose B (the straight arm) is singular, and the
    # smaller λ² the larger the IK gains near it: with 1e-3 m² S5's closed loop is unstable
    # at rest at B (Re λ = +0.4/s); 5e-3 m² is the round value that keeps the frozen-time
    # closed loop stable along the whole path (docs/reproduction, "Beyond the paper").
    damping: float = 5e-3
    sensor: SensorModel | None = None

    def _corrections(self, times: np.ndarray) -> np.ndarray:
        """(N, joints, 6) ∂Δθ/∂ξ = −g J_θ⁺ J_ξ at ``times``, the rigid tip Jacobians at the
        nominal configuration (damped least squares: pose B, the straight arm, is
        singular)."""
        nominal = self.nominal
        if nominal is None:
            raise FlexmmError("VehicleFeedbackPD needs the nominal motion (use from_pd)")
        model = nominal.model
        data = model.createData()
        tip = nominal.models.tip_frame(nominal.locked)
        configurations = nominal.configurations(np.asarray(times, dtype=float))
        jacobians = np.zeros((len(configurations), 3, model.nv))
        for k, q in enumerate(configurations):
            pin.computeJointJacobians(model, data, q)
            pin.updateFramePlacements(model, data)
            jacobians[k] = pin.getFrameJacobian(model, data, tip, pin.LOCAL_WORLD_ALIGNED)[:3]
        inverse = damped_inverse(jacobians[:, :, nominal.arm_v], self.damping)
        return cast(np.ndarray, -self.gain * inverse @ jacobians[:, :, :6])

    def gains(self, t: float, layout: CoordinateLayout) -> tuple[np.ndarray, np.ndarray]:
        g_q, g_v = self.gains_many(np.array([t]), layout)
        return g_q[0], g_v[0]

    def gains_many(
        self, times: np.ndarray, layout: CoordinateLayout
    ) -> tuple[np.ndarray, np.ndarray]:
        pd_q, pd_v = PDController.gains(self, 0.0, layout)  # the PD's, constant
        g_q = np.repeat(pd_q[None], len(times), axis=0)
        g_v = np.repeat(pd_v[None], len(times), axis=0)
        if len(layout.vehicle) == 6 and self.sensor is None:
            correction = self._corrections(times)
            g_q[:, :, layout.vehicle] -= self.kp[None, :, None] * correction
            g_v[:, :, layout.vehicle] -= self.kd[None, :, None] * correction
        return g_q, g_v

    def _sensor_inputs(
        self, perturbation: PerturbationModel, times: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(S, G_u, G_u') of the vehicle deviation ξ = S x read by the sensor."""
        layout = perturbation.layout
        correction = self._corrections(times)
        selection = np.zeros((len(times), 6, layout.size))
        selection[:, np.arange(6), layout.vehicle] = 1.0
        return selection, -self.kp[None, :, None] * correction, -self.kd[None, :, None] * correction

    def sensor_terms(
        self, perturbation: PerturbationModel, times: np.ndarray
    ) -> SensorFeedback | None:
        if self.sensor is None or len(perturbation.layout.vehicle) != 6:
            return None
        selection, gain, rate_gain = self._sensor_inputs(perturbation, times)
        zero = np.zeros((len(times), 6))
        return sensor_feedback(self.sensor, selection, zero, zero, gain, rate_gain, "imu")

    def sensor_noise(self, times: np.ndarray, n_coordinates: int) -> np.ndarray | None:
        if self.sensor is None:
            return None
        noise = self.sensor.noise_samples(times, 6)
        if not noise.any():
            return None
        return cast(np.ndarray, noise @ self.sensor.input_matrix(6).T)

    def nonlinear_force(
        self, perturbation: PerturbationModel, times: np.ndarray
    ) -> SaturationForce | None:
        if self.sensor is None or self.sensor.range is None or perturbation.nominal.locked:
            return None
        pert = perturbation
        selection, _, _ = self._sensor_inputs(pert, times)
        b = self.sensor.input_matrix(6)
        n = pert.size
        signal = self.sensor.noise_samples(times, 6)
        return SaturationForce(
            np.arange(n, n + b.shape[0]), b, selection, signal, self.sensor.range, n + b.shape[0]
        )

    def torque(self, t: float, command: JointCommand, state: MeasuredState) -> np.ndarray:
        if self.sensor is not None:
            raise FlexmmError(
                "the nonlinear rigid reference has no sensor dynamics; simulate a "
                "VehicleFeedbackPD with a sensor by the perturbation method"
            )
        correction = self._corrections(np.array([t]))[0]
        offset = correction @ state.vehicle_deviation
        rate = correction @ state.vehicle_twist
        return cast(
            np.ndarray,
            (
                self.feedforward(t, command)
                + self.kp * (command.q + offset - state.q)
                + self.kd * (command.qd + rate - state.qd)
            ),
        )

    @classmethod
    def from_pd(
        cls,
        pd: PDController,
        nominal: NominalMotion,
        gain: float = 1.0,
        damping: float = 5e-3,
        sensor: SensorModel | None = None,
    ) -> VehicleFeedbackPD:
        fields = {f.name: getattr(pd, f.name) for f in dataclasses.fields(pd) if f.init}
        return cls(**fields, nominal=nominal, gain=gain, damping=damping, sensor=sensor)

    @classmethod
    def factory(
        cls, gain: float = 1.0, damping: float = 5e-3, sensor: SensorModel | None = None
    ) -> ControllerFactory:
        """A `ControllerFactory`: the vehicle feedback on the plant's sidecar PD (`spec_pd`),
        its Jacobians along the plant's nominal motion."""

        def make(plant: Plant) -> VehicleFeedbackPD:
            return cls.from_pd(spec_pd(plant), plant.nominal, gain, damping, sensor)

        return make


def vehicle_feedback_tangent(
    controller: VehicleFeedbackPD,
    plant: Plant,
    tangent: PlantTangent,
    d_bandwidth: float = 0.0,
) -> ControllerTangent:
    """The derivative of the vehicle feedback (ideal sensor) on ``plant`` along a design
    direction (``tangent``, d f_b Hz per unit).

    Its gains are the PD's with −Kp C(t), −Kd C(t) on the vehicle coordinates, C = −g J_θ⁺ J_ξ
    at the nominal configuration, so dG = dG_PD − (dKp C + Kp dC) (and Kd likewise). C moves
    with the design only through the nominal path (the Jacobians are kinematic): dC is the
    stencil of C along the moved paths of ``tangent``'s nominal parts, the vehicle's and a
    re-planned command's (locked, or nothing of the path moving: dC = 0).
    """
    if controller.sensor is not None:
        raise ModelError(
            "design sensitivities: the vehicle feedback through a sensor model is not "
            "differentiated (its sensor states)"
        )
    base = pd_tangent(controller, plant, tangent, d_bandwidth)
    layout = plant.perturbation.layout
    if len(layout.vehicle) != 6:  # a locked vehicle: the plain PD
        return base
    rows = np.arange(len(controller.kp))
    d_kp = base.gain_q[rows, layout.joints]
    d_kd = base.gain_v[rows, layout.joints]
    moved = [pair for part in tangent.nominal_parts() for pair in part.nominals()]

    def varying(times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        correction = controller._corrections(times)
        d_correction = np.zeros_like(correction)
        for nominal, weight in moved:
            d_correction += weight * dataclasses.replace(controller, nominal=nominal)._corrections(
                times
            )
        gain_q = np.zeros((len(times), len(rows), layout.size))
        gain_v = np.zeros_like(gain_q)
        gain_q[:, :, layout.vehicle] = -(
            d_kp[None, :, None] * correction + controller.kp[None, :, None] * d_correction
        )
        gain_v[:, :, layout.vehicle] = -(
            d_kd[None, :, None] * correction + controller.kd[None, :, None] * d_correction
        )
        return gain_q, gain_v

    return dataclasses.replace(base, varying=varying)

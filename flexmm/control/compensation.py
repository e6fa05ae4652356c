"""Model-based compensation of the vehicle's tilt and the links' sag in the joint command.

The paper's gravity feed-forward, from a fixed-base rigid model, cannot offset the links
bending under gravity nor the vehicle tilting on its suspension (S4, S5). Both are quasi-
static and predictable from the model, so the joint command can be corrected ahead of time.
Along the manoeuvre, the static response of the perturbation equations with the nominal
configuration held at rest, x_s(t) = K(t)⁻¹ F(t) (the links' sag under gravity and the
static joint error, the vehicle on its equilibrium path), moves the tip by e(t); the
command is corrected by damped least squares, θ ← θ − J⁺ e, with J the effective Jacobian
of that static tip (by finite differences: moving the arm also moves the vehicle's
equilibrium), and the correction is iterated (Newton's method on the static tip error).
The controller keeps its PD + gravity feed-forward structure; only its command changes.
With `VehicleFeedbackPD` the measured vehicle rocking beyond the quasi-static path is fed
back through the same inverse kinematics.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from scipy.interpolate import CubicSpline

from flexmm.control.base import JointCommand, MeasuredState
from flexmm.control.pd import PDController
from flexmm.control.sensor import SaturationForce, SensorModel, sensor_feedback
from flexmm.control.tip_kinematics import damped_inverse
from flexmm.dynamics.coordinates import CoordinateLayout
from flexmm.dynamics.trajectory import JointTrajectory
from flexmm.errors import FlexmmError

__all__ = [
    "CompensationReport",
    "CorrectedTrajectory",
    "VehicleFeedbackPD",
    "compensated_command",
]


class CorrectedTrajectory(JointTrajectory):
    """``reference(t) + Δ(t)``, Δ a C² cubic spline through samples with zero end slopes
    (the correction holds still at the start and the end)."""

    def __init__(self, reference: JointTrajectory, times: np.ndarray, delta: np.ndarray):
        self.reference = reference
        self.duration = reference.duration
        self.n_joints = reference.n_joints
        self._t1 = float(times[-1])
        self._spline = CubicSpline(times, delta, axis=0, bc_type="clamped")

    def __call__(self, t: float):
        q, qd, qdd = self.many(np.array([t]))
        return q[0], qd[0], qdd[0]

    def many(self, times):
        times = np.asarray(times, dtype=float)
        q, qd, qdd = self.reference.many(times)
        clipped = np.clip(times, 0.0, self._t1)
        inside = ((times >= 0.0) & (times <= self._t1))[:, None]
        return (
            q + self._spline(clipped),
            qd + inside * self._spline(clipped, 1),
            qdd + inside * self._spline(clipped, 2),
        )


def _tip_jacobian(model, data, q, frame):
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    return pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)[:3]


def compensated_command(
    build,
    reference: JointTrajectory,
    *,
    iterations: int = 4,
    sample_step: float = 0.02,
    damping: float = 1e-4,
):
    """A `CorrectedTrajectory` whose quasi-static tip follows ``reference``'s rigid tip.

    Args:
        build: ``build(trajectory) -> RobotSystem`` (the robot as it will be simulated:
            flexible links, suspension, controller), called once a pass.
        reference: the command whose rigid forward kinematics (vehicle at its initial
            equilibrium) is the tip's target.
        iterations: correction passes (the tip error of the quasi-static response falls by
            one to two orders a pass here).
        sample_step: spacing of the correction's samples, s.
        damping: λ² of the damped least squares, m² (keeps the step bounded near
            singular poses).

    Returns:
        (trajectory, report): the corrected command and the quasi-static tip error (m)
        left after each pass.
    """
    system = build(reference)
    t_end = system.t_end
    times = np.linspace(0.0, t_end, max(4, int(np.ceil(t_end / sample_step)) + 1))
    delta = np.zeros((len(times), reference.n_joints))
    residuals = []
    target = None
    trajectory = reference
    epsilon = 1e-4  # rad: finite-difference step of the effective Jacobian
    for _ in range(iterations):
        if target is None:
            target = _quasi_static_tips(system, times, reference, rigid=True)
        tips, _ = _quasi_static_tips(system, times, trajectory, rigid=False)
        error = tips - target
        residuals.append(float(np.linalg.norm(error, axis=1).max()))
        # The effective Jacobian of the quasi-static tip: moving the arm also moves the
        # vehicle's equilibrium (its centre of mass shifts), which the rigid Jacobian misses
        # and which makes a plain fixed point diverge on a soft suspension.
        jacobians = np.zeros((len(times), 3, reference.n_joints))
        for j in range(reference.n_joints):
            shifted = delta.copy()
            shifted[:, j] += epsilon
            moved = CorrectedTrajectory(reference, times, shifted)
            tips_j, _ = _quasi_static_tips(build(moved), times, moved, rigid=False)
            jacobians[:, :, j] = (tips_j - tips) / epsilon
        for k in range(len(times)):
            jac = jacobians[k]
            delta[k] -= jac.T @ np.linalg.solve(jac @ jac.T + damping * np.eye(3), error[k])
        trajectory = CorrectedTrajectory(reference, times, delta)
        system = build(trajectory)
    tips, _ = _quasi_static_tips(system, times, trajectory, rigid=False)
    residuals.append(float(np.linalg.norm(tips - target, axis=1).max()))
    return trajectory, CompensationReport(tuple(residuals))


@dataclass(frozen=True)
class CompensationReport:
    """Quasi-static tip error (m) before each correction pass and after the last."""

    residuals: tuple[float, ...]


def _quasi_static_tips(system, times, trajectory, *, rigid: bool):
    """Tip positions (world) of the quasi-static response x_qs = K⁻¹F at ``times`` and the
    rigid tip Jacobians w.r.t. the arm joints; ``rigid``: the rigid forward kinematics of
    ``trajectory`` with the vehicle at its initial equilibrium (the target)."""
    pert = system.perturbation
    model = pert.model
    data = model.createData()
    models = system.models
    locked = system.locked
    tip = models.tip_frame(locked)
    arm_v = models.arm_v(locked)
    q_nom = system.nominal.configurations(times)
    if rigid:
        base = None if locked else q_nom[0][:7]
        joints = trajectory.many(times)[0]
        out = np.zeros((len(times), 3))
        for k in range(len(times)):
            pin.framesForwardKinematics(model, data, models.configuration(locked, joints[k], base))
            out[k] = data.oMf[tip].translation
        return out
    history = pert.history(times, static=True)
    tips = np.zeros((len(times), 3))
    jacobians = np.zeros((len(times), 3, len(arm_v)))
    # The vehicle's quasi-static motion is its nominal path already; solving its soft
    # suspension against the arm's inertial loads would make it respond to dynamics it
    # cannot follow, so only the arm's coordinates take the quasi-static response.
    size = history.K.shape[1]  # with a controller's sensor states after the coordinates
    free = np.ones(size, dtype=bool)
    free[pert.layout.vehicle] = False
    for k in range(len(times)):
        x = np.zeros(size)
        x[free] = np.linalg.solve(history.K[k][np.ix_(free, free)], history.F[k][free])
        q = pin.integrate(model, q_nom[k], pert.pinocchio_displacement(x[: pert.size]))
        pin.framesForwardKinematics(model, data, q)
        tips[k] = data.oMf[tip].translation
        jacobians[k] = _tip_jacobian(model, data, q_nom[k], tip)[:, arm_v]
    return tips, jacobians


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

    nominal: object = field(default=None, repr=False, compare=False)
    gain: float = 1.0
    # m²: λ² of the damped least squares. Pose B (the straight arm) is singular, and the
    # smaller λ² the larger the IK gains near it: with 1e-3 m² S5's closed loop is unstable
    # at rest at B (Re λ = +0.4/s); 5e-3 m² is the round value that keeps the frozen-time
    # closed loop stable along the whole path (docs/reproduction, "Beyond the paper").
    damping: float = 5e-3
    sensor: SensorModel | None = None

    def _corrections(self, times) -> np.ndarray:
        """(N, joints, 6) ∂Δθ/∂ξ = −g J_θ⁺ J_ξ at ``times``, the rigid tip Jacobians at the
        nominal configuration (damped least squares: pose B, the straight arm, is
        singular)."""
        nominal = self.nominal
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
        return -self.gain * inverse @ jacobians[:, :, :6]

    def gains(self, t: float, layout: CoordinateLayout) -> tuple[np.ndarray, np.ndarray]:
        g_q, g_v = self.gains_many(np.array([t]), layout)
        return g_q[0], g_v[0]

    def gains_many(self, times, layout: CoordinateLayout) -> tuple[np.ndarray, np.ndarray]:
        pd_q, pd_v = PDController.gains(self, 0.0, layout)  # the PD's, constant
        g_q = np.repeat(pd_q[None], len(times), axis=0)
        g_v = np.repeat(pd_v[None], len(times), axis=0)
        if len(layout.vehicle) == 6 and self.sensor is None:
            correction = self._corrections(times)
            g_q[:, :, layout.vehicle] -= self.kp[None, :, None] * correction
            g_v[:, :, layout.vehicle] -= self.kd[None, :, None] * correction
        return g_q, g_v

    def _sensor_inputs(self, perturbation, times):
        """(S, G_u, G_u') of the vehicle deviation ξ = S x read by the sensor."""
        layout = perturbation.layout
        correction = self._corrections(times)
        selection = np.zeros((len(times), 6, layout.size))
        selection[:, np.arange(6), layout.vehicle] = 1.0
        return selection, -self.kp[None, :, None] * correction, -self.kd[None, :, None] * correction

    def sensor_terms(self, perturbation, times):
        if self.sensor is None or len(perturbation.layout.vehicle) != 6:
            return None
        selection, gain, rate_gain = self._sensor_inputs(perturbation, times)
        zero = np.zeros((len(times), 6))
        return sensor_feedback(self.sensor, selection, zero, zero, gain, rate_gain, "imu")

    def sensor_noise(self, times, n_coordinates: int):
        if self.sensor is None:
            return None
        noise = self.sensor.noise_samples(times, 6)
        if not noise.any():
            return None
        return noise @ self.sensor.input_matrix(6).T

    def nonlinear_force(self, system, times):
        if self.sensor is None or self.sensor.range is None or system.locked:
            return None
        pert = system.perturbation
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
        return (
            self.feedforward(t, command)
            + self.kp * (command.q + offset - state.q)
            + self.kd * (command.qd + rate - state.qd)
        )

    @classmethod
    def from_pd(
        cls,
        pd: PDController,
        nominal,
        gain: float = 1.0,
        damping: float = 5e-3,
        sensor: SensorModel | None = None,
    ) -> VehicleFeedbackPD:
        fields = {f.name: getattr(pd, f.name) for f in dataclasses.fields(pd) if f.init}
        return cls(**fields, nominal=nominal, gain=gain, damping=damping, sensor=sensor)

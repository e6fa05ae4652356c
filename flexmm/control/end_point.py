"""End-point feedback: a measured tip position corrects the joint PD.

The sensor (fixed in the world, e.g. a laser tracker or a camera on the target) measures the
tip error e = p_tip − p_target (world frame, m) through a `SensorModel` (bandwidth, delay,
noise, range). Two laws, both on top of the joint PD + gravity feed-forward:

* ``"dls"``: the joint command is shifted by Δθ = −g J⁺ u, J⁺ = Jᵀ(JJᵀ + λ²I)⁻¹ the damped
  least-squares inverse of the rigid tip Jacobian w.r.t. the arm joints at the nominal
  configuration, so τ = τ_ff + Kp(θ_cmd + Δθ − θ) + Kd(θ̇_cmd + Δθ̇ − θ̇);
* ``"transpose"``: a Cartesian spring-damper at the tip through the Jacobian transpose,
  τ = τ_ff + Kp(θ_cmd − θ) + Kd(θ̇_cmd − θ̇) − Jᵀ(k_x u + c_x u̇).

u is the sensor's reading of e; linearised about the nominal motion e = e₀(t) + J_x(t) x,
J_x the tip's sensitivity to every perturbation coordinate (vehicle, joints, elastic), so
the loop closes through the flexible links and the suspension (non-collocated: the gain
is limited by the links' and the vehicle's modes — `flexmm.control.stability`). The rate of
J is neglected in Δθ̇.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from flexmm.control.pd import PDController, spec_pd
from flexmm.control.sensor import SaturationForce, SensorModel, sensor_feedback
from flexmm.control.tip_kinematics import damped_inverse, nominal_tip
from flexmm.dynamics.controller import JointCommand, MeasuredState
from flexmm.dynamics.perturbation import PerturbationModel
from flexmm.dynamics.system import ControllerFactory, Plant
from flexmm.dynamics.trajectory import JointTrajectory
from flexmm.errors import FlexmmError

__all__ = ["END_POINT_LAWS", "EndPointFeedbackPD"]

END_POINT_LAWS = ("dls", "transpose")


@dataclass(frozen=True)
class EndPointFeedbackPD(PDController):
    """Joint PD + feed-forward with the measured tip error fed back (module docstring).

    Attributes:
        nominal: the nominal motion (Jacobians and e₀ are taken along it).
        target: the command whose rigid forward kinematics, vehicle at its initial nominal
            pose, is the tip's target (the uncorrected command).
        law: "dls" or "transpose".
        gain: g of the "dls" law (dimensionless; 1 doubles the joint stiffness seen at the
            tip of a rigid arm).
        tip_stiffness, tip_damping: k_x (N/m) and c_x (N·s/m) of the "transpose" law.
        damping: λ² of the damped least squares, m².
        sensor: the end-point sensor.
        inner: a controller on the same PD whose gains replace the plain PD's (e.g. a
            `VehicleFeedbackPD` with an ideal sensor), so that both loops act together.
    """

    nominal: object = field(default=None, repr=False, compare=False)
    target: object = field(default=None, repr=False, compare=False)
    law: str = "dls"
    gain: float = 0.0
    tip_stiffness: float = 0.0
    tip_damping: float = 0.0
    damping: float = 5e-3  # m²: as VehicleFeedbackPD (pose B, the straight arm, is singular)
    sensor: SensorModel = field(default_factory=SensorModel)
    inner: PDController | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.law not in END_POINT_LAWS:
            raise ValueError(f"end-point law must be one of {END_POINT_LAWS}, got {self.law!r}")
        for name in ("gain", "tip_stiffness", "tip_damping", "damping"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"end-point {name} must be >= 0, got {value}")
        if self.nominal is None or self.target is None:
            raise ValueError("EndPointFeedbackPD needs the nominal motion and the target command")
        if self.inner is not None and getattr(self.inner, "sensor", None) is not None:
            raise ValueError("the inner controller of an end-point loop must read ideal sensors")

    def gains(self, t, layout):
        return super().gains(t, layout) if self.inner is None else self.inner.gains(t, layout)

    def gains_many(self, times, layout):
        if self.inner is None:
            return super().gains_many(times, layout)
        return self.inner.gains_many(times, layout)

    def _signals(self, perturbation, times):
        """(S, e₀, ė₀, G_u, G_u') at ``times``."""
        tip = nominal_tip(perturbation, times)
        target, target_rate = _target_tip(perturbation, self._pd(), self.target, times)
        if self.law == "dls":
            inverse = damped_inverse(tip.arm_jacobian, self.damping)
            gain = self.gain * self.kp[None, :, None] * inverse
            rate_gain = self.gain * self.kd[None, :, None] * inverse
        else:
            transpose = tip.arm_jacobian.transpose(0, 2, 1)
            gain = self.tip_stiffness * transpose
            rate_gain = self.tip_damping * transpose
        return tip.jacobian, tip.position - target, tip.velocity - target_rate, gain, rate_gain

    def sensor_terms(self, perturbation, times):
        s, e0, e0_rate, gain, rate_gain = self._signals(perturbation, times)
        return sensor_feedback(self.sensor, s, e0, e0_rate, gain, rate_gain, "tip_sensor")

    def sensor_noise(self, times, n_coordinates: int):
        noise = self.sensor.noise_samples(times, 3)
        if not noise.any():
            return None
        return noise @ self.sensor.input_matrix(3).T

    def nonlinear_force(self, perturbation: PerturbationModel, times: np.ndarray):
        if self.sensor.range is None:
            return None
        pert = perturbation
        s, e0, _, _, _ = self._signals(pert, times)
        signal = e0 + self.sensor.noise_samples(times, 3)
        b = self.sensor.input_matrix(3)
        n = pert.size
        rows = np.arange(n, n + b.shape[0])
        return SaturationForce(rows, b, s, signal, self.sensor.range, n + b.shape[0])

    def torque(self, t: float, command: JointCommand, state: MeasuredState) -> np.ndarray:
        raise FlexmmError(
            "end-point feedback needs the tip measurement, which the nonlinear rigid "
            "reference does not model; simulate it by the perturbation method"
        )

    def _pd(self) -> PDController:
        """The joint PD alone (its gains and feed-forward)."""
        fields = {f.name: getattr(self, f.name) for f in dataclasses.fields(PDController)}
        return PDController(**{k: v for k, v in fields.items() if k != "_data"})

    @classmethod
    def from_pd(cls, pd: PDController, nominal, target, **options) -> EndPointFeedbackPD:
        """The end-point controller on ``pd``'s gains and feed-forward."""
        fields = {f.name: getattr(pd, f.name) for f in dataclasses.fields(pd) if f.init}
        return cls(**fields, nominal=nominal, target=target, **options)

    @classmethod
    def factory(cls, target: JointTrajectory | None = None, **options) -> ControllerFactory:
        """A `ControllerFactory`: the end-point loop on the plant's sidecar PD (`spec_pd`),
        its target ``target`` (default: the plant's tip reference, the uncorrected command);
        ``options``: the loop's fields (law, gain, tip_stiffness, sensor, inner...). An
        ``inner`` given as a factory is made for the same plant."""

        def make(plant: Plant) -> EndPointFeedbackPD:
            settings = dict(options)
            inner = settings.get("inner")
            if inner is not None and not isinstance(inner, PDController):
                settings["inner"] = inner(plant)
            aim = plant.tip_reference if target is None else target
            return cls.from_pd(spec_pd(plant), plant.nominal, aim, **settings)

        return make


def _target_tip(perturbation, pd: PDController, target, times):
    """The target tip (world, m) and its velocity (m/s): rigid forward kinematics of the
    target command, elastic joints at rest, the vehicle where it sits at t = 0 under the
    joint PD (its nominal pose ⊕ the static vehicle deviation of K(0) x₀ = F(0)), which is
    the reference the reported tip error uses (`result_from_configurations`)."""
    nominal = perturbation.nominal
    model = nominal.model
    data = model.createData()
    models, locked = nominal.models, nominal.locked
    tip = models.tip_frame(locked)
    arm_v = models.arm_v(locked)
    base = None
    if not locked:
        held = PerturbationModel(nominal, perturbation.suspension, pd, perturbation.setup).history(
            np.array([0.0])
        )
        rest = np.linalg.solve(held.K[0], held.F[0])
        vehicle = np.zeros(model.nv)
        vehicle[:6] = rest[perturbation.layout.vehicle]
        q0 = nominal.configurations(np.array([0.0]))[0]
        base = pin.integrate(model, q0, vehicle)[:7]
    q_cmd, qd_cmd, _ = target.many(np.asarray(times, dtype=float))
    position = np.zeros((len(times), 3))
    velocity = np.zeros((len(times), 3))
    v = np.zeros(model.nv)
    for k in range(len(times)):
        v[arm_v] = qd_cmd[k]
        pin.forwardKinematics(model, data, models.configuration(locked, q_cmd[k], base), v)
        position[k] = pin.updateFramePlacement(model, data, tip).translation
        velocity[k] = pin.getFrameVelocity(model, data, tip, pin.LOCAL_WORLD_ALIGNED).linear
    return position, velocity

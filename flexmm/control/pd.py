"""Joint PD control designed on the rigid model, with rigid-model feed-forward (paper §3).

Gains per joint i (bandwidth f_b, damping ratio ζ, J_i the i-th diagonal entry of the
fixed-base rigid joint-space inertia at the design pose):

    Kp_i = J_i (2π f_b)²,   Kd_i = 2 ζ J_i (2π f_b)

so each joint, alone, is a second-order system of natural frequency f_b and damping ζ.
Feed-forward from the fixed-base rigid model (Pinocchio): gravity g(q_cmd) (the paper's
choice), none, or the full inverse dynamics RNEA(q_cmd, qd_cmd, qdd_cmd).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import cast

import numpy as np
import pinocchio as pin

from flexmm.dynamics.controller import Controller, JointCommand, MeasuredState
from flexmm.dynamics.coordinates import CoordinateLayout
from flexmm.dynamics.sensitivity import ControllerTangent, PlantTangent
from flexmm.dynamics.system import Plant, command_pose
from flexmm.dynamics.trajectory import JointTrajectory
from flexmm.errors import SpecError
from flexmm.model.robot import RobotModels, write_joints
from flexmm.model.spec import ControlSpec

__all__ = ["PDController", "design_pd", "pd_tangent", "spec_pd"]


@dataclass(frozen=True)
class PDController(Controller):
    """τ = τ_ff(q_cmd, ...) + Kp (q_cmd − q) + Kd (qd_cmd − qd), per joint.

    Attributes:
        kp: (n,) N·m/rad; kd: (n,) N·m·s/rad.
        feedforward_kind: "gravity", "none" or "inverse_dynamics".
        rigid_model: the fixed-base Pinocchio model used for feed-forward.
        arm_q, arm_v: arm joint indices in that model's q and v.
        continuous: per joint, True for a continuous joint ((cos θ, sin θ) at arm_q and
            arm_q + 1 in q).
    """

    kp: np.ndarray
    kd: np.ndarray
    feedforward_kind: str
    rigid_model: pin.Model = field(repr=False, compare=False)
    arm_q: np.ndarray = field(repr=False, compare=False)
    arm_v: np.ndarray = field(repr=False, compare=False)
    continuous: np.ndarray = field(repr=False, compare=False)
    _data: pin.Data = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_data", self.rigid_model.createData())

    def feedforward(self, t: float, command: JointCommand) -> np.ndarray:
        if self.feedforward_kind == "none":
            return np.zeros(len(self.kp))
        model, data = self.rigid_model, self._data
        q = pin.neutral(model)
        write_joints(q, self.arm_q, self.continuous, command.q)
        if self.feedforward_kind == "gravity":
            tau = pin.computeGeneralizedGravity(model, data, q)
        else:
            v = np.zeros(model.nv)
            a = np.zeros(model.nv)
            v[self.arm_v] = command.qd
            a[self.arm_v] = command.qdd
            tau = pin.rnea(model, data, q, v, a)
        return np.array(tau[self.arm_v])

    def gains(self, t: float, layout: CoordinateLayout) -> tuple[np.ndarray, np.ndarray]:
        n = len(self.kp)
        g_q = np.zeros((n, layout.size))
        g_v = np.zeros((n, layout.size))
        g_q[np.arange(n), layout.joints] = self.kp
        g_v[np.arange(n), layout.joints] = self.kd
        return g_q, g_v

    def gains_many(
        self, times: np.ndarray, layout: CoordinateLayout
    ) -> tuple[np.ndarray, np.ndarray]:
        g_q, g_v = self.gains(0.0, layout)  # constant gains
        count = len(times)
        return np.broadcast_to(g_q, (count, *g_q.shape)), np.broadcast_to(g_v, (count, *g_v.shape))

    def torque(self, t: float, command: JointCommand, state: MeasuredState) -> np.ndarray:
        return cast(
            np.ndarray,
            (
                self.feedforward(t, command)
                + self.kp * (command.q - state.q)
                + self.kd * (command.qd - state.qd)
            ),
        )


def design_pd(spec: ControlSpec, models: RobotModels, design_joints: np.ndarray) -> PDController:
    """PD gains from the fixed-base rigid inertia at ``design_joints`` (rad)."""
    model = models.fixed
    data = model.createData()
    q = models.configuration(True, design_joints)
    inertia = pin.crba(model, data, q)
    inertia = np.triu(inertia) + np.triu(inertia, 1).T
    j = np.diag(inertia)[models.arm_v_fixed]
    if np.any(j <= 0):
        raise SpecError("<control>", "control.design_pose", "a pose with positive joint inertia")
    omega = 2 * np.pi * spec.bandwidth
    return PDController(
        kp=j * omega**2,
        kd=2 * spec.damping_ratio * j * omega,
        feedforward_kind=spec.feedforward,
        rigid_model=model,
        arm_q=models.arm_q_fixed,
        arm_v=models.arm_v_fixed,
        continuous=models.continuous,
    )


def pd_tangent(
    controller: PDController,
    plant: Plant,
    tangent: PlantTangent,
    d_bandwidth: float = 0.0,
) -> ControllerTangent:
    """The derivative of the sidecar's PD (`spec_pd`) on ``plant`` along a design direction:
    its links' inertias (``tangent``, the rigid models with π + s π̇) and d f_b (Hz per unit).

    Kp = J ω², Kd = 2ζ J ω (ω = 2π f_b) with J linear in the inertias, so
    dKp = dJ ω² + 2 J ω dω, dKd = 2ζ (dJ ω + J dω); the feed-forward (gravity or inverse
    dynamics of the command) is linear in them too: d τ_ff = (τ_ff(π + s π̇) − τ_ff(π)) / s.
    """
    spec = plant.spec.control
    layout = plant.perturbation.layout
    omega = 2 * np.pi * spec.bandwidth
    d_omega = 2 * np.pi * d_bandwidth
    d_j = np.zeros(len(controller.kp))
    moved: PDController | None = None
    if tangent.rigid_models is not None:
        # the rigid models as simulated (gravity included), with π + s π̇
        moved = design_pd(spec, tangent.rigid_models, plant.pose(spec.design_pose))
        j = controller.kp / omega**2
        d_j = (moved.kp / omega**2 - j) / tangent.scale
    j = controller.kp / omega**2
    d_kp = d_j * omega**2 + 2 * j * omega * d_omega
    d_kd = 2 * spec.damping_ratio * (d_j * omega + j * d_omega)
    n = len(controller.kp)
    gain_q = np.zeros((n, layout.size))
    gain_v = np.zeros((n, layout.size))
    trajectory = plant.trajectory
    # a re-planned command (tangent.command): the PD designed at its pose and its
    # feed-forward along it, by the command's stencil
    replanned: list[tuple[PDController, JointTrajectory, float]] = []
    if tangent.command is not None:
        for command, weight in tangent.command.trajectories():
            pose = command_pose(plant.spec, command, spec.design_pose)
            pd = design_pd(spec, plant.rigid_models, pose)
            replanned.append((pd, command, weight))
            d_kp += weight * pd.kp
            d_kd += weight * pd.kd
    gain_q[np.arange(n), layout.joints] = d_kp
    gain_v[np.arange(n), layout.joints] = d_kd

    def feedforward(times: np.ndarray) -> np.ndarray:
        out = np.zeros((len(times), n))
        if controller.feedforward_kind == "none":
            return out
        if moved is not None:
            commands = trajectory.many(times)
            out += (
                moved.feedforward_many(times, *commands)
                - controller.feedforward_many(times, *commands)
            ) / tangent.scale
        for pd, command, weight in replanned:
            out += weight * np.asarray(pd.feedforward_many(times, *command.many(times)))
        return out

    return ControllerTangent(gain_q, gain_v, feedforward)


def spec_pd(plant: Plant) -> PDController:
    """The sidecar's ``[control]`` PD (paper §3), a `ControllerFactory`: gains from the
    fixed-base rigid inertia at ``control.design_pose``, feed-forward from the rigid models
    as simulated (gravity off when the run has none)."""
    spec = plant.spec
    return design_pd(spec.control, plant.rigid_models, plant.pose(spec.control.design_pose))

"""Static equilibria of the rigid robot.

* `vehicle_equilibrium`: the vehicle's six equations at rest, gravity against the
  suspension, arm held at given joint angles (joint torques are internal):
  g_base(q(ξ)) − Q_susp(M(ξ)) = 0 with q(ξ) = q_ref ⊕ ξ.
* `controlled_equilibrium`: all equations at rest with the joints held by a controller,
  g(q) = [Q_susp; τ_ctrl(q)] — the initial state of the nonlinear reference.

Both by Newton's method with the exact tangent ∂g/∂q (Pinocchio) plus the suspension's and
the controller's.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from flexmm.dynamics.controller import Controller, JointCommand, MeasuredState
from flexmm.errors import DivergenceError
from flexmm.model.robot import RobotModels
from flexmm.model.suspension import Suspension, SuspensionForce

__all__ = ["controlled_equilibrium", "vehicle_equilibrium"]


def vehicle_equilibrium(
    models: RobotModels,
    suspension: Suspension,
    joints: np.ndarray,
    *,
    q_start: np.ndarray | None = None,
    tol: float = 1e-11,
    max_iter: int = 50,
) -> np.ndarray:
    """Floating-base configuration (nq) of static equilibrium with the arm at ``joints``;
    ``q_start`` (nq) is the first guess of the vehicle pose (reference pose if None)."""
    model = models.floating
    data = model.createData()
    q = models.configuration(False, joints, None if q_start is None else q_start[:7])

    def residual_at(q: np.ndarray) -> tuple[np.ndarray, float]:
        gravity = pin.computeGeneralizedGravity(model, data, q)[:6]
        wrench = suspension.wrench(pin.XYZQUATToSE3(q[:7]), np.zeros(6))
        return gravity - wrench, float(np.abs(gravity).max())

    residual, weight = residual_at(q)
    scale = max(1.0, weight)  # converged relative to the weight carried, whatever the guess
    for iteration in range(max_iter):
        # Converged: one Newton step more takes the error from the tolerance to round-off,
        # so that the rest is a smooth function of the robot (not of where Newton stopped):
        # the design sensitivities difference it (`flexmm.dynamics.sensitivity`).
        converged = bool(np.abs(residual).max() <= tol * scale)
        dg_dq = pin.computeGeneralizedGravityDerivatives(model, data, q)
        tangent = np.asarray(dg_dq)[:6, :6] + suspension.stiffness_at(pin.XYZQUATToSE3(q[:7]))
        try:
            delta = -np.linalg.solve(tangent, residual)
        except np.linalg.LinAlgError as exc:
            raise DivergenceError(
                0.0,
                iteration,
                "vehicle pose",
                float(np.abs(residual).max()),
                "the vehicle has no stable rest on its suspension (it tips over): the "
                "suspension is too soft to carry the robot",
                what="vehicle equilibrium (Newton)",
            ) from exc
        step = np.zeros(model.nv)
        step[:6] = delta
        # Far from the rest a full step can overshoot to a tilt where gravity overturns the
        # springs and Newton runs away (soft tilt: small corner footprints): the step is
        # halved until the residual falls.
        length = 1.0
        while True:
            trial = pin.integrate(model, q, length * step)
            trial_residual, weight = residual_at(trial)
            falls = np.linalg.norm(trial_residual) < np.linalg.norm(residual)
            if converged or falls or length <= 2.0**-20:
                break
            length /= 2
        q, residual = trial, trial_residual
        scale = max(scale, weight)
        # the step at round-off: as converged as it can be
        if converged or length * float(np.abs(delta).max()) < 1e-13:
            return np.asarray(q, dtype=float)
    raise DivergenceError(
        0.0,
        max_iter,
        "vehicle pose",
        float(np.abs(residual).max()),
        "the suspension may be too soft to carry the robot (or its targets unreachable)",
        what="vehicle equilibrium (Newton)",
    )


def controlled_equilibrium(
    models: RobotModels,
    locked: bool,
    suspension: SuspensionForce | None,
    controller: Controller,
    command: JointCommand,
    q_start: np.ndarray,
    *,
    tol: float = 1e-11,
    max_iter: int = 50,
) -> np.ndarray:
    """Configuration (nq) where gravity, suspension and controller balance at rest."""
    model = models.model(locked)
    data = model.createData()
    arm_v = models.arm_v(locked)
    q: np.ndarray = q_start.copy()
    zero_j = np.zeros(models.n_joints)
    residual = np.zeros(model.nv)
    scale = 1.0
    for _ in range(max_iter):
        generalized = np.zeros(model.nv)
        tangent = np.array(pin.computeGeneralizedGravityDerivatives(model, data, q))
        gravity = pin.computeGeneralizedGravity(model, data, q)
        if not locked:
            assert suspension is not None  # the floating vehicle sits on its suspension
            placement = pin.XYZQUATToSE3(q[:7])
            generalized[:6] = suspension.wrench(placement, np.zeros(6))
            tangent[:6, :6] += suspension.stiffness_at(placement)
        joints = models.joint_values(locked, q, near=command.q)
        state = MeasuredState(joints, zero_j, np.zeros(6), np.zeros(6))
        generalized[arm_v] = controller.torque(0.0, command, state)
        # d τ_ctrl / d q_joint by central differences: the controller is a black box here.
        h = 1e-7
        for k, iv in enumerate(arm_v):
            qp = joints.copy()
            qm = joints.copy()
            qp[k] += h
            qm[k] -= h
            tp = controller.torque(
                0.0, command, MeasuredState(qp, zero_j, np.zeros(6), np.zeros(6))
            )
            tm = controller.torque(
                0.0, command, MeasuredState(qm, zero_j, np.zeros(6), np.zeros(6))
            )
            tangent[arm_v, iv] -= (tp - tm) / (2 * h)
        residual = gravity - generalized
        scale = max(scale, float(np.abs(gravity).max()))
        if np.abs(residual).max() <= tol * scale:
            return q
        q = pin.integrate(model, q, -np.linalg.solve(tangent, residual))
    raise DivergenceError(
        0.0,
        max_iter,
        "static equilibrium",
        float(np.abs(residual).max()),
        "the controller or suspension cannot hold the robot at rest",
    )

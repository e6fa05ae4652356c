"""A planner that corrects the joint command for the vehicle's tilt and the links' sag.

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

Use::

    planned = compensated_command(lambda command: build_system(spec, options, command), reference)
    system = build_system(spec, options, planned.trajectory)

Each pass builds the system ``joints + 1`` times (the effective Jacobian by finite
differences), so a pass costs that many system builds.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.interpolate import CubicSpline

from flexmm.dynamics.system import RobotSystem
from flexmm.dynamics.trajectory import JointTrajectory

__all__ = ["CompensatedCommand", "CompensationReport", "CorrectedTrajectory", "compensated_command"]


class CorrectedTrajectory(JointTrajectory):
    """``reference(t) + Δ(t)``, Δ a C² cubic spline through samples with zero end slopes
    (the correction holds still at the start and the end)."""

    n_joints: int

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
    build: Callable[[JointTrajectory], RobotSystem],
    reference: JointTrajectory,
    *,
    iterations: int = 4,
    sample_step: float = 0.02,
    damping: float = 1e-4,
) -> CompensatedCommand:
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
        the corrected command and the quasi-static tip error (m) left after each pass.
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
    return CompensatedCommand(trajectory, CompensationReport(tuple(residuals)))


@dataclass(frozen=True)
class CompensationReport:
    """Quasi-static tip error (m) before each correction pass and after the last."""

    residuals: tuple[float, ...]


@dataclass(frozen=True)
class CompensatedCommand:
    """What `compensated_command` plans: the corrected command and how well it converged."""

    trajectory: JointTrajectory  # a CorrectedTrajectory (the reference after no pass)
    report: CompensationReport


def _quasi_static_tips(
    system: RobotSystem, times: np.ndarray, trajectory: JointTrajectory, *, rigid: bool
):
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

"""Nominal motion: where every body would be if the robot followed its command exactly.

The nominal configuration is the arm on its commanded joint trajectory and the vehicle on
its nominal path: either stationary at a given pose, or — the default for a vehicle on its
suspension — the quasi-static path: at each instant the static equilibrium of the rigid
robot with the arm at the commanded angles (`QuasiStaticVehiclePath`). The paper gives
every body, the vehicle included, a nominal motion; taking the quasi-static one leaves
only the dynamic rocking to the perturbation coordinates, so the slow tilt of the vehicle
under the moving arm (several degrees) is not linearised. `NominalMotion` evaluates
the Pinocchio configuration, velocity and acceleration along it, and the compatibility
matrices of the bodies: B_i(t), the Jacobian of body i's frame (vehicle frame twist for the
vehicle, joint frames for the links; LOCAL, i.e. in the body's own frame) with respect to
the perturbation coordinates, and its time derivative Ḃ_i along the nominal motion.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from flexmm.control.base import JointCommand
from flexmm.dynamics.trajectory import JointTrajectory
from flexmm.errors import ModelError
from flexmm.model.robot import RobotModels

__all__ = ["NominalMotion"]


class QuasiStaticVehiclePath:
    """Vehicle pose of static equilibrium along the command, with its rates.

    The equilibrium (`vehicle_equilibrium`, arm at the commanded angles) is solved on a grid
    of spacing ``h`` over [0, t_end] and written as M(t) = M₀ exp(ξ(t)); ξ is interpolated
    by a C² cubic spline, and the vehicle-frame twist and acceleration follow exactly from
    it: V = J_exp(ξ) ξ̇, A = J_exp(ξ) ξ̈ + (d/dt J_exp(ξ)) ξ̇. The spline's O(h⁴) error
    (h = 5 ms: below 1e-9 m here) is far below the perturbations the path leaves.
    """

    def __init__(
        self,
        models: RobotModels,
        suspension,
        trajectory: JointTrajectory,
        t_end: float,
        h: float = 5e-3,
    ):
        from scipy.interpolate import CubicSpline

        from flexmm.dynamics.equilibrium import vehicle_equilibrium

        n = max(4, int(np.ceil(t_end / h)) + 1)
        times = np.linspace(0.0, max(t_end, h), n)
        q = vehicle_equilibrium(models, suspension, trajectory(0.0)[0])
        self._m0 = pin.XYZQUATToSE3(q[:7])
        xi = np.zeros((n, 6))
        for k, t in enumerate(times):
            q = vehicle_equilibrium(models, suspension, trajectory(t)[0], q_start=q)
            xi[k] = pin.log6(self._m0.actInv(pin.XYZQUATToSE3(q[:7]))).vector
        self._t_end = times[-1]
        self._spline = CubicSpline(times, xi, axis=0)
        self._delta = 1e-5

    def _xi(self, t: float, order: int = 0) -> np.ndarray:
        return self._spline(min(max(t, 0.0), self._t_end), order)

    def pose(self, t: float) -> np.ndarray:
        """Equilibrium configuration (7: xyz + quaternion) at time t."""
        return pin.SE3ToXYZQUAT(self._m0 * pin.exp6(self._xi(t)))

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(pose 7, twist 6, acceleration 6) at time t, vehicle frame."""
        xi = self._xi(t)
        if t < 0.0 or t > self._t_end:
            return self.pose(t), np.zeros(6), np.zeros(6)
        xid, xidd = self._xi(t, 1), self._xi(t, 2)
        d = self._delta
        jac_rate = (pin.Jexp6(self._xi(t + d)) - pin.Jexp6(self._xi(t - d))) / (2 * d)
        jac = pin.Jexp6(xi)
        return self.pose(t), jac @ xid, jac @ xidd + jac_rate @ xid


class NominalMotion:
    """Commanded motion of all bodies (see module docstring).

    Args:
        models: the robot's Pinocchio models.
        locked: use the fixed-base model (vehicle welded at its reference pose).
        trajectory: commanded joint motion.
        vehicle_pose: nominal vehicle configuration (xyz + quaternion, world frame) for the
            floating model; the reference pose when None.
        vehicle_path: a moving nominal vehicle ``t -> (pose 7, twist 6, acceleration 6)``
            (e.g. `QuasiStaticVehiclePath`); overrides ``vehicle_pose``.
    """

    def __init__(
        self,
        models: RobotModels,
        locked: bool,
        trajectory: JointTrajectory,
        vehicle_pose: np.ndarray | None = None,
        vehicle_path=None,
    ):
        if trajectory.n_joints != models.n_joints:
            raise ModelError(
                f"trajectory has {trajectory.n_joints} joints, the robot {models.n_joints}"
            )
        self.models = models
        self.locked = locked
        self.model = models.model(locked)
        self.data = self.model.createData()
        self.trajectory = trajectory
        self.arm_q = models.arm_q(locked)
        self.arm_v = models.arm_v(locked)
        self._base = models.configuration(locked, np.zeros(models.n_joints), vehicle_pose)
        self.vehicle_path = None if locked else vehicle_path

    @property
    def nv(self) -> int:
        return self.model.nv

    def command(self, t: float) -> JointCommand:
        q, qd, qdd = self.trajectory(t)
        return JointCommand(q, qd, qdd)

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Nominal (q, v, a) of the Pinocchio model at time t."""
        cmd = self.command(t)
        q = self._base.copy()
        q[self.arm_q] = cmd.q
        v = np.zeros(self.nv)
        a = np.zeros(self.nv)
        v[self.arm_v] = cmd.qd
        a[self.arm_v] = cmd.qdd
        if self.vehicle_path is not None:
            q[:7], v[:6], a[:6] = self.vehicle_path(t)
        return q, v, a

    def vehicle_placement(self, t: float = 0.0) -> pin.SE3:
        """Nominal vehicle placement in the world at time t (identity when locked)."""
        if self.locked:
            return pin.SE3.Identity()
        if self.vehicle_path is not None:
            return pin.XYZQUATToSE3(self.vehicle_path.pose(t))
        return pin.XYZQUATToSE3(self._base[:7])

    def vehicle_twist(self, t: float) -> np.ndarray:
        """Nominal vehicle twist in its own frame at time t (m/s, rad/s)."""
        if self.vehicle_path is None:
            return np.zeros(6)
        return self.vehicle_path(t)[1]

    def compatibility(self, t: float, joint_id: int) -> tuple[np.ndarray, np.ndarray]:
        """(B_i, Ḃ_i) of the body moved by Pinocchio joint ``joint_id`` at time t.

        B_i (6 x nv) maps perturbation rates to the body's twist in its own frame (linear,
        angular); Ḃ_i = dB_i/dt along the nominal motion.
        """
        q, v, _ = self.state(t)
        pin.computeJointJacobians(self.model, self.data, q)
        jac = pin.getJointJacobian(self.model, self.data, joint_id, pin.LOCAL).copy()
        pin.computeJointJacobiansTimeVariation(self.model, self.data, q, v)
        rate = pin.getJointJacobianTimeVariation(self.model, self.data, joint_id, pin.LOCAL)
        return jac, rate.copy()

    def point_compatibility(
        self, t: float, joint_id: int, point: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(B, Ḃ, B̈) of a material point of the body of ``joint_id`` (``point`` in that
        body's frame, m), world axes.

        With x = x_nom(t) + B(t) q the point's acceleration is ẍ_nom + B̈ q + 2Ḃ q̇ + B q̈
        (paper eqs. 3–4), so Ḃ = ½ ∂ẍ/∂q̇ and B̈ = ∂ẍ/∂q at the nominal motion, taken here
        from Pinocchio's analytical derivatives of the classical acceleration.
        """
        q, v, a = self.state(t)
        pin.computeForwardKinematicsDerivatives(self.model, self.data, q, v, a)
        placement = pin.SE3(np.eye(3), np.asarray(point, dtype=float))
        _v_dq, a_dq, a_dv, a_da = pin.getPointClassicAccelerationDerivatives(
            self.model, self.data, joint_id, placement, pin.LOCAL_WORLD_ALIGNED
        )
        return np.array(a_da), 0.5 * np.array(a_dv), np.array(a_dq)

    def body_inertia(self, joint_id: int) -> np.ndarray:
        """M̄_i: 6x6 spatial inertia of the body of joint ``joint_id`` in its own frame."""
        return self.model.inertias[joint_id].matrix()

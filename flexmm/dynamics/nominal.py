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

import itertools
from typing import cast

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from flexmm.dynamics.controller import JointCommand
from flexmm.dynamics.trajectory import JointTrajectory
from flexmm.errors import ModelError
from flexmm.model.batched_kinematics import eigen_quaternion_sign, floating_integrate
from flexmm.model.robot import RobotModels
from flexmm.model.suspension import Suspension
from flexmm.spatial import exp6_right_jacobian_many, quaternion_rotations

__all__ = ["NominalMotion"]


class QuasiStaticVehiclePath:
    """Vehicle pose of static equilibrium along the command, with its rates.

    The equilibrium (`vehicle_equilibrium`, arm at the commanded angles) is solved on a grid
    of spacing ``h`` and written as M(t) = M₀ exp(ξ(t)); ξ is interpolated by a cubic
    spline on each smooth piece of the command (its derivatives jump where the motion
    stops), and the vehicle-frame twist and acceleration follow exactly from it:
    V = J_exp(ξ) ξ̇, A = J_exp(ξ) ξ̈ + (d/dt J_exp(ξ)) ξ̇. The spline's O(h⁴) error (h = 10 ms:
    S5's tip error changes by 1e-5 relative against a 1 ms grid) is far below the
    perturbations the path leaves.
    """

    def __init__(
        self,
        models: RobotModels,
        suspension: Suspension,
        trajectory: JointTrajectory,
        t_end: float,
        h: float = 0.01,
    ):
        from scipy.interpolate import CubicSpline, PPoly

        from flexmm.dynamics.equilibrium import vehicle_equilibrium

        t_end = max(t_end, h)
        duration = trajectory.duration
        edges = [0.0, *([duration] if 0 < duration < t_end else []), t_end]
        q = vehicle_equilibrium(models, suspension, trajectory(0.0)[0])
        self._m0 = pin.XYZQUATToSE3(q[:7])
        self._q0 = pin.SE3ToXYZQUAT(self._m0)
        pieces = []
        for lo, hi in itertools.pairwise(edges):
            # after the motion the command holds still, and so does the equilibrium
            count = 4 if lo >= duration else max(4, int(np.ceil((hi - lo) / h)) + 1)
            times = np.linspace(lo, hi, count)
            joints = trajectory.many(times)[0]
            xi = np.zeros((len(times), 6))
            for k in range(len(times)):
                if k >= 2:  # linear predictor: Newton then needs about one iteration
                    guess = self._m0 * pin.exp6(2 * xi[k - 1] - xi[k - 2])
                    q[:7] = pin.SE3ToXYZQUAT(guess)
                q = vehicle_equilibrium(models, suspension, joints[k], q_start=q)
                xi[k] = pin.log6(self._m0.actInv(pin.XYZQUATToSE3(q[:7]))).vector
            pieces.append(CubicSpline(times, xi, axis=0))
        spline = pieces[0]
        for piece in pieces[1:]:
            spline = PPoly(
                np.concatenate([spline.c, piece.c], axis=1), np.concatenate([spline.x, piece.x[1:]])
            )
        self._t_end = t_end
        self._spline = spline
        self._delta = 1e-5

    def pose(self, t: float) -> np.ndarray:
        """Equilibrium configuration (7: xyz + quaternion) at time t."""
        return cast(np.ndarray, self.poses(np.array([t]))[0])

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(pose 7, twist 6, acceleration 6) at time t, vehicle frame."""
        poses, twists, accels = self.many(np.array([t]))
        return poses[0], twists[0], accels[0]

    def poses(self, times: np.ndarray) -> np.ndarray:
        """Poses (N, 7: xyz + quaternion) at every time."""
        return self._poses(self._spline(np.clip(np.asarray(times, dtype=float), 0.0, self._t_end)))

    def _poses(self, xi: np.ndarray) -> np.ndarray:
        # M₀ exp₆(ξ) for every row at once (pin.SE3ToXYZQUAT(M₀ * pin.exp6(ξ)) a row was
        # 5 µs), the quaternion's sign the one Eigen's matrix conversion gives
        poses = floating_integrate(np.broadcast_to(self._q0, (len(xi), 7)), xi)
        poses[:, 3:] *= eigen_quaternion_sign(poses[:, 3:])[:, None]
        return poses

    def many(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Poses (N, 7), twists (N, 6) and accelerations (N, 6) at every time."""
        times = np.asarray(times, dtype=float)
        clipped = np.clip(times, 0.0, self._t_end)
        xi = self._spline(clipped)
        poses = self._poses(xi)
        xid, xidd = self._spline(clipped, 1), self._spline(clipped, 2)
        d = self._delta
        xi_plus = self._spline(np.clip(clipped + d, 0.0, self._t_end))
        xi_minus = self._spline(np.clip(clipped - d, 0.0, self._t_end))
        # one batched call for the three stacks (the per-call cost dominates for one instant,
        # as the nonlinear reference asks at every RK4 stage)
        count = len(times)
        stacked = exp6_right_jacobian_many(np.concatenate([xi, xi_plus, xi_minus]))
        jac = stacked[:count]
        jac_rate = (stacked[count : 2 * count] - stacked[2 * count :]) / (2 * d)
        # V = J_r(ξ) ξ̇ and its rate J_r ξ̈ + J̇_r ξ̇, all instants at once (a product an
        # instant was 3 µs); at rest before the start and after the end
        twists = (jac @ xid[:, :, None])[:, :, 0]
        accels = (jac @ xidd[:, :, None] + jac_rate @ xid[:, :, None])[:, :, 0]
        outside = (times < 0.0) | (times > self._t_end)
        twists[outside] = 0.0
        accels[outside] = 0.0
        return poses, twists, accels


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
        vehicle_path: QuasiStaticVehiclePath | None = None,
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
        self.arm_v = models.arm_v(locked)
        self._base = models.configuration(locked, np.zeros(models.n_joints), vehicle_pose)
        self.vehicle_path = None if locked else vehicle_path
        # the vehicle path at the last times asked (`_path_many`)
        self._last_path: tuple[object, np.ndarray, tuple[np.ndarray, ...]] | None = None

    def _path_many(self, times: np.ndarray) -> tuple[np.ndarray, ...]:
        """``vehicle_path.many(times)``, read-only, kept for the same times once more: the
        terms ask it twice at the same instants (`states`, `vehicle_motion`), at ~20 µs an
        instant."""
        assert self.vehicle_path is not None
        last = self._last_path
        if last is not None and last[0] is self.vehicle_path and np.array_equal(last[1], times):
            return last[2]
        out = tuple(self.vehicle_path.many(times))
        for array in out:
            array.setflags(write=False)
        self._last_path = (self.vehicle_path, times.copy(), out)
        return out

    @property
    def nv(self) -> int:
        return cast(int, self.model.nv)

    def command(self, t: float) -> JointCommand:
        q, qd, qdd = self.trajectory(t)
        return JointCommand(q, qd, qdd)

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Nominal (q, v, a) of the Pinocchio model at time t."""
        q, v, a = self.states(np.array([t]))
        return q[0], v[0], a[0]

    def configurations(self, times: np.ndarray) -> np.ndarray:
        """Nominal Pinocchio configurations (N, nq) at every time."""
        times = np.asarray(times, dtype=float)
        q = np.tile(self._base, (len(times), 1))
        self.models.set_joints(self.locked, q, self.trajectory.many(times)[0])
        if self.vehicle_path is not None:
            q[:, :7] = self.vehicle_path.poses(times)
        return q

    def states(self, times: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Nominal (q, v, a) at every time: arrays (N, nq), (N, nv), (N, nv)."""
        times = np.asarray(times, dtype=float)
        cmd_q, cmd_qd, cmd_qdd = self.trajectory.many(times)
        q = np.tile(self._base, (len(times), 1))
        v = np.zeros((len(times), self.nv))
        a = np.zeros((len(times), self.nv))
        self.models.set_joints(self.locked, q, cmd_q)
        v[:, self.arm_v] = cmd_qd
        a[:, self.arm_v] = cmd_qdd
        if self.vehicle_path is not None:
            q[:, :7], v[:, :6], a[:, :6] = self._path_many(times)
        return q, v, a

    def vehicle_placement(self, t: float = 0.0) -> pin.SE3:
        """Nominal vehicle placement in the world at time t (identity when locked)."""
        if self.locked:
            return pin.SE3.Identity()
        if self.vehicle_path is not None:
            return pin.XYZQUATToSE3(self.vehicle_path.pose(t))
        return pin.XYZQUATToSE3(self._base[:7])

    def vehicle_motion(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Nominal vehicle rotations (N, 3, 3), positions (N, 3) and twists (N, 6)."""
        count = len(times)
        if self.vehicle_path is None:
            placement = self.vehicle_placement()
            return (
                np.broadcast_to(placement.rotation, (count, 3, 3)),
                np.broadcast_to(placement.translation, (count, 3)),
                np.zeros((count, 6)),
            )
        poses, twists, _ = self._path_many(np.asarray(times, dtype=float))
        rotations = quaternion_rotations(poses[:, 3:])
        return rotations, poses[:, :3], twists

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

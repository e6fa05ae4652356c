"""The tip along the nominal motion, and its sensitivity to the perturbation coordinates.

For perturbation coordinates x the tip moves, to first order, by δp = J(t) x with
J = J_tip(q_n(t)) E: J_tip the tip frame's Jacobian (world-aligned, m per unit tangent
displacement, Pinocchio) at the nominal configuration and E the map from x to the
tangent displacement of Pinocchio's configuration (`PerturbationModel.pinocchio_displacement`;
modal coordinates do not move the distal interfaces, so they have no column).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import numpy as np
import pinocchio as pin

from flexmm.dynamics.perturbation import PerturbationModel

__all__ = ["NominalTip", "damped_inverse", "nominal_tip"]


@dataclass(frozen=True)
class NominalTip:
    """The nominal tip at N times (world frame, SI).

    Attributes:
        position, velocity: (N, 3) m, m/s.
        jacobian: (N, 3, n) δp per perturbation coordinate.
        arm_jacobian: (N, 3, joints) δp per arm-joint angle (the columns of the arm joints).
    """

    position: np.ndarray
    velocity: np.ndarray
    jacobian: np.ndarray
    arm_jacobian: np.ndarray


def nominal_tip(perturbation: PerturbationModel, times: np.ndarray) -> NominalTip:
    """`NominalTip` of ``perturbation``'s nominal motion at ``times`` (s)."""
    nominal = perturbation.nominal
    model = perturbation.model
    data = model.createData()
    tip = nominal.models.tip_frame(nominal.locked)
    q, v, _ = nominal.states(np.asarray(times, dtype=float))
    count, nv, layout = len(q), model.nv, perturbation.layout
    position = np.zeros((count, 3))
    velocity = np.zeros((count, 3))
    jacobian = np.zeros((count, 3, layout.size))
    full = np.zeros((3, perturbation.n_full))
    for k in range(count):
        pin.forwardKinematics(model, data, q[k], v[k])
        pin.computeJointJacobians(model, data, q[k])
        pin.updateFramePlacements(model, data)
        position[k] = data.oMf[tip].translation
        velocity[k] = pin.getFrameVelocity(model, data, tip, pin.LOCAL_WORLD_ALIGNED).linear
        full[:, :nv] = pin.getFrameJacobian(model, data, tip, pin.LOCAL_WORLD_ALIGNED)[:3]
        jacobian[k] = full[:, perturbation.kept]
    return NominalTip(position, velocity, jacobian, jacobian[:, :, layout.joints])


def damped_inverse(jacobian: np.ndarray, damping: float) -> np.ndarray:
    """Damped least-squares inverse Jᵀ(J Jᵀ + λ² I)⁻¹ of a stack (N, 3, joints) -> (N,
    joints, 3); λ² = ``damping`` (m²) keeps it bounded at singular poses."""
    jjt = jacobian @ jacobian.transpose(0, 2, 1) + damping * np.eye(jacobian.shape[1])
    return cast(np.ndarray, jacobian.transpose(0, 2, 1) @ np.linalg.inv(jjt))

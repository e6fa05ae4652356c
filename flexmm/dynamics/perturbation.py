"""The perturbation equations ``M(t) q'' + C(t) q' + K(t) q = F(t)`` (paper eq. 1).

q are the perturbation coordinates (`CoordinateLayout`): the vehicle's pose deviation and the
joint deviations from the command. The rigid multibody part is the exact linearisation of
the rigid-body equations τ = RNEA(q, v, a) about the nominal motion (q_n, v_n, a_n):

    M = ∂τ/∂a = Σ_i B_iᵀ M̄_i B_i                 (paper eq. 2; equals CRBA)
    C = ∂τ/∂v                                    (the 2 Bᵀ M̄ Ḃ velocity coupling, eq. 3)
    K = ∂τ/∂q                                    (the Bᵀ M̄ B̈ terms in θ̇θ̇ and θ̈ of eq. 4,
                                                  and the second-order kinematics under the
                                                  nominal loads: gravity tilt, etc.)
    F = −RNEA(q_n, v_n, a_n)                     (−Σ Bᵀ M̄ ẍ_nom + gravity)

all from Pinocchio's analytical RNEA derivatives (Carpentier & Mansard 2018). The suspension
adds its tangent stiffness at the nominal vehicle pose (springs with their preload), its
damping and its wrench; a controller adds G_q to K, G_v to C and τ_ff to F in the joint rows.
Further bodies (flexible links) add coordinates and terms the same way.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from flexmm.control.base import Controller
from flexmm.dynamics.coordinates import CoordinateLayout
from flexmm.dynamics.nominal import NominalMotion
from flexmm.model.suspension import Suspension

__all__ = ["LinearTerms", "PerturbationModel"]


@dataclass(frozen=True)
class LinearTerms:
    """M, C, K (n x n) and F (n) of the perturbation equations at one instant (SI)."""

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    F: np.ndarray


class PerturbationModel:
    """Assembles `LinearTerms` of the rigid robot along its nominal motion.

    Args:
        nominal: the nominal motion.
        suspension: the vehicle's suspension (None when locked).
        controller: joint controller, or None when the joints are driven kinematically.
    """

    def __init__(
        self,
        nominal: NominalMotion,
        suspension: Suspension | None,
        controller: Controller | None,
    ):
        self.nominal = nominal
        self.model = nominal.model
        self.data = self.model.createData()
        self.layout = CoordinateLayout.rigid(nominal.models.joint_names, nominal.locked)
        self.suspension = None if nominal.locked else suspension
        self.controller = controller

    def suspension_terms(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(K, C, F) of the suspension at the nominal vehicle pose and twist at time t."""
        n = self.layout.size
        stiffness, damping, force = np.zeros((n, n)), np.zeros((n, n)), np.zeros(n)
        if self.suspension is not None:
            placement = self.nominal.vehicle_placement(t)
            v = self.layout.vehicle
            stiffness[np.ix_(v, v)] = self.suspension.stiffness_at(placement)
            damping[np.ix_(v, v)] = self.suspension.damping
            force[v] = self.suspension.wrench(placement, self.nominal.vehicle_twist(t))
        return stiffness, damping, force

    @property
    def size(self) -> int:
        return self.layout.size

    def rigid_terms(self, t: float) -> LinearTerms:
        """The rigid multibody part alone (no suspension, no controller)."""
        q, v, a = self.nominal.state(t)
        dtau_dq, dtau_dv, dtau_da = pin.computeRNEADerivatives(self.model, self.data, q, v, a)
        mass = np.triu(dtau_da) + np.triu(dtau_da, 1).T
        tau = pin.rnea(self.model, self.data, q, v, a)
        return LinearTerms(mass, np.array(dtau_dv), np.array(dtau_dq), -np.array(tau))

    def terms(self, t: float) -> LinearTerms:
        """Every term at time t."""
        rigid = self.rigid_terms(t)
        k_susp, c_susp, f_susp = self.suspension_terms(t)
        damping = rigid.C + c_susp
        stiffness = rigid.K + k_susp
        force = rigid.F + f_susp
        if self.controller is not None:
            g_q, g_v = self.controller.gains(t, self.layout)
            rows = self.layout.joints
            stiffness[rows] += g_q
            damping[rows] += g_v
            force[rows] += self.controller.feedforward(t, self.nominal.command(t))
        return LinearTerms(rigid.M, damping, stiffness, force)

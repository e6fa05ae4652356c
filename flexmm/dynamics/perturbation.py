"""The perturbation equations ``M(t) q'' + C(t) q' + K(t) q = F(t)`` (paper eq. 1).

q are the perturbation coordinates (`CoordinateLayout`): the vehicle's pose deviation, the
joint deviations from the command and, with flexible links, their elastic coordinates. The
rigid multibody part is the exact linearisation of the rigid-body equations
τ = RNEA(q, v, a) of the Pinocchio model about the nominal motion (q_n, v_n, a_n):

    M = ∂τ/∂a = Σ_i B_iᵀ M̄_i B_i                 (paper eq. 2; equals CRBA)
    C = ∂τ/∂v                                    (the 2 Bᵀ M̄ Ḃ velocity coupling, eq. 3)
    K = ∂τ/∂q                                    (the Bᵀ M̄ B̈ terms in θ̇θ̇ and θ̈ of eq. 4,
                                                  and the second-order kinematics under the
                                                  nominal loads: gravity tilt, etc.)
    F = −RNEA(q_n, v_n, a_n)                     (−Σ Bᵀ M̄ ẍ_nom + gravity)

from Pinocchio's analytical RNEA derivatives (Carpentier & Mansard 2018). Flexible links
add their elastic terms (`flexmm.dynamics.flexible`); their elastic joints in the Pinocchio
model carry the deflections to the downstream bodies. The suspension adds its tangent
stiffness at the nominal vehicle pose (springs with their preload), its damping and its
wrench; a controller adds G_q to K, G_v to C and τ_ff to F in the joint rows. Coordinates
held rigid (elastic-joint DOFs that are not Craig-Bampton boundary DOFs) are removed by
the selection P: the equations solved are Pᵀ(·)P.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from flexmm.control.base import Controller
from flexmm.dynamics.coordinates import CoordinateLayout
from flexmm.dynamics.flexible import FlexibleLink, LinkKinematics, flexible_link_terms
from flexmm.dynamics.nominal import NominalMotion
from flexmm.model.suspension import Suspension, skew

__all__ = ["FlexibleAttachment", "LinearTerms", "PerturbationModel"]


@dataclass(frozen=True)
class LinearTerms:
    """M, C, K (n x n) and F (n) of the perturbation equations at one instant (SI)."""

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    F: np.ndarray


@dataclass(frozen=True)
class FlexibleAttachment:
    """Where a flexible link sits in the Pinocchio model and the coordinate vector.

    Attributes:
        link: its invariants.
        joint_id: Pinocchio joint that moves the link.
        elastic_joint_id: Pinocchio joint at its distal interface.
        eta: indices of η (Ψ's columns) in the full coordinate vector.
    """

    link: FlexibleLink
    joint_id: int
    elastic_joint_id: int
    eta: np.ndarray


class PerturbationModel:
    """Assembles `LinearTerms` along the nominal motion.

    Args:
        nominal: the nominal motion.
        suspension: the vehicle's suspension (None when locked).
        controller: joint controller, or None when the joints are driven kinematically.
        flexible: flexible links (empty for a rigid robot).
        layout: the coordinate layout (default: the rigid one).
        kept: indices of the full coordinates (Pinocchio velocity coordinates, then modal
            coordinates) that are perturbation coordinates (default: all).
        n_full: size of the full coordinate vector (default: the model's nv).
    """

    def __init__(
        self,
        nominal: NominalMotion,
        suspension: Suspension | None,
        controller: Controller | None,
        flexible: Sequence[FlexibleAttachment] = (),
        layout: CoordinateLayout | None = None,
        kept: np.ndarray | None = None,
        n_full: int | None = None,
    ):
        self.nominal = nominal
        self.model = nominal.model
        self.data = self.model.createData()
        self._kin_data = self.model.createData()
        self.layout = layout or CoordinateLayout.rigid(nominal.models.joint_names, nominal.locked)
        self.n_full = self.model.nv if n_full is None else int(n_full)
        self.kept = np.arange(self.n_full) if kept is None else np.asarray(kept, dtype=int)
        self.suspension = None if nominal.locked else suspension
        self.controller = controller
        self.flexible = tuple(flexible)
        self._gravity = np.array(self.model.gravity.linear)
        # velocity indices of the 6-DOF joints (vehicle, elastic joints)
        self._six_dof = [j.idx_v + np.arange(6) for j in self.model.joints[1:] if j.nv == 6]

    @property
    def size(self) -> int:
        return self.layout.size

    def expand(self, x: np.ndarray) -> np.ndarray:
        """Full coordinates (Pinocchio velocity coordinates, modal) from perturbation ones."""
        out = np.zeros(self.n_full)
        out[self.kept] = x
        return out

    def pinocchio_displacement(self, x: np.ndarray) -> np.ndarray:
        """The tangent displacement (nv) of the Pinocchio configuration for coordinates x."""
        return self.expand(x)[: self.model.nv]

    def _full_rigid(self, t: float):
        q, v, a = self.nominal.state(t)
        dtau_dq, dtau_dv, dtau_da = pin.computeRNEADerivatives(self.model, self.data, q, v, a)
        nv, n = self.model.nv, self.n_full
        mass, damping, stiffness, force = (
            np.zeros((n, n)),
            np.zeros((n, n)),
            np.zeros((n, n)),
            np.zeros(n),
        )
        mass[:nv, :nv] = np.triu(dtau_da) + np.triu(dtau_da, 1).T
        damping[:nv, :nv] = dtau_dv
        stiffness[:nv, :nv] = dtau_dq
        force[:nv] = -pin.rnea(self.model, self.data, q, v, a)
        return (q, v, a), mass, damping, stiffness, force

    def _select(self, mass, damping, stiffness, force) -> LinearTerms:
        k = self.kept
        return LinearTerms(
            mass[np.ix_(k, k)], damping[np.ix_(k, k)], stiffness[np.ix_(k, k)], force[k]
        )

    def rigid_terms(self, t: float) -> LinearTerms:
        """The rigid multibody part alone (no flexible links, suspension or controller)."""
        _, *terms = self._full_rigid(t)
        return self._select(*terms)

    def link_kinematics(self, t: float, state=None) -> list[LinkKinematics]:
        """Nominal kinematics of each flexible link's frame at time t (after `_full_rigid`
        has run RNEA at the same instant, so that the interface forces are current)."""
        q, v, a = self.nominal.state(t) if state is None else state
        model, data = self.model, self._kin_data
        pin.computeForwardKinematicsDerivatives(model, data, q, v, a)
        out = []
        for item in self.flexible:
            jid = item.joint_id
            v_dq, a_dq, a_dv, a_da = pin.getJointAccelerationDerivatives(
                model, data, jid, pin.LOCAL
            )
            out.append(
                LinkKinematics(
                    jacobian=np.array(a_da),
                    twist=data.v[jid].vector.copy(),
                    acceleration=data.a[jid].vector.copy(),
                    twist_dq=np.array(v_dq),
                    accel_dq=np.array(a_dq),
                    accel_dv=np.array(a_dv),
                    gravity=data.oMi[jid].rotation.T @ self._gravity,
                    interface_wrench=-self.data.f[item.elastic_joint_id].vector.copy(),
                )
            )
        return out

    def suspension_terms(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(K, C, F) of the suspension (full coordinates) at the nominal vehicle pose and
        twist at time t."""
        n = self.n_full
        stiffness, damping, force = np.zeros((n, n)), np.zeros((n, n)), np.zeros(n)
        if self.suspension is not None:
            placement = self.nominal.vehicle_placement(t)
            v = np.arange(6)
            stiffness[np.ix_(v, v)] = self.suspension.stiffness_at(placement)
            damping[np.ix_(v, v)] = self.suspension.damping
            force[v] = self.suspension.wrench(placement, self.nominal.vehicle_twist(t))
        return stiffness, damping, force

    def _structural_full(self, t: float):
        state, mass, damping, stiffness, force = self._full_rigid(t)
        self._rigid_force = force.copy()
        if self.flexible:
            for item, kin in zip(self.flexible, self.link_kinematics(t, state), strict=True):
                m, c, k, f = flexible_link_terms(item.link, kin, item.eta, self.n_full)
                mass += m
                damping += c
                stiffness += k
                force += f
        return mass, damping, stiffness, force

    def structural_terms(self, t: float) -> LinearTerms:
        """Rigid multibody and flexible-link terms (no suspension, no controller)."""
        return self._select(*self._structural_full(t))

    def _exponential_coordinates(self, stiffness: np.ndarray, force: np.ndarray) -> None:
        """Make the 6-DOF joints' coordinates exponential coordinates, in place.

        Pinocchio linearises the wrench of a 6-DOF joint at q ⊕ δ; the equations of
        Lagrange in the exponential coordinates δ are J_r(δ)ᵀ times those, and
        J_r(δ) = I − ½ ad_δ adds −½ ad_δᵀ R to the linear terms, R the nominal residual
        wrench (= −F on that joint). This term is antisymmetric and of the order of the
        joint's load times δ; with it, K is symmetric about a conservative nominal motion
        and the free undamped system conserves ½ q̇ᵀMq̇ + ½ qᵀKq − Fᵀq exactly.
        """
        for rows in self._six_dof:
            # full wrench, held-rigid components included: their reactions are generalised
            # forces along δ, not wrenches, so Jᵣᵀ does not act on them
            f, m = force[rows[:3]], force[rows[3:]]
            block = np.zeros((6, 6))
            block[:3, 3:] = skew(f)
            block[3:, :3] = skew(f)
            block[3:, 3:] = skew(m)
            stiffness[np.ix_(rows, rows)] += 0.5 * block

    def terms(self, t: float) -> LinearTerms:
        """Every term at time t."""
        mass, damping, stiffness, force = self._structural_full(t)
        k_susp, c_susp, f_susp = self.suspension_terms(t)
        force += f_susp
        # the wrenches on the 6-DOF joints: rigid bodies and suspension (the flexible links'
        # terms are already linearised in their own vector-space coordinates η)
        self._exponential_coordinates(stiffness, self._rigid_force + f_susp)
        structural = self._select(mass, damping + c_susp, stiffness + k_susp, force)
        damping, stiffness, force = structural.C, structural.K, structural.F
        if self.controller is not None:
            g_q, g_v = self.controller.gains(t, self.layout)
            rows = self.layout.joints
            stiffness[rows] += g_q
            damping[rows] += g_v
            force[rows] += self.controller.feedforward(t, self.nominal.command(t))
        return LinearTerms(structural.M, damping, stiffness, force)

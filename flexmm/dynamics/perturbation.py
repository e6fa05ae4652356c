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

import itertools
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from flexmm.dynamics.controller import Controller, SensorFeedback
from flexmm.dynamics.coordinates import CoordinateLayout
from flexmm.dynamics.flexible import LinkKinematics, flexible_link_terms
from flexmm.dynamics.flexible_setup import FlexibleAttachment, FlexibleSetup
from flexmm.dynamics.nominal import NominalMotion
from flexmm.model.batched_kinematics import JointFrameVectors, supports
from flexmm.model.suspension import Suspension
from flexmm.spatial import exponential_block_many

__all__ = ["LinearTerms", "PerturbationModel", "TermHistory"]


@dataclass(frozen=True)
class LinearTerms:
    """M, C, K (n x n) and F (n) of the perturbation equations at one instant (SI)."""

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    F: np.ndarray


@dataclass(frozen=True)
class TermHistory:
    """The perturbation equations at a stack of instants.

    Attributes:
        t: (N,) s. M, C, K: (N, n, n); F: (N, n) (controller included).
        feedforward: (N, joints) controller feed-forward torques, N·m.
        gain_q, gain_v: (N, joints, n) controller gains on the coordinates.
    """

    t: np.ndarray
    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    F: np.ndarray
    feedforward: np.ndarray
    gain_q: np.ndarray
    gain_v: np.ndarray

    def rows(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The rows ``rows`` of M, C, K, (N, len(rows), n) each."""
        return self.M[:, rows], self.C[:, rows], self.K[:, rows]

    def resampled(self, times: np.ndarray, breaks: tuple[float, ...] = ()) -> TermHistory:
        """The terms at ``times`` by C² cubic interpolation of these samples, piece by piece
        between ``breaks`` (where the command's derivatives jump, e.g. the end of the
        motion), each piece's ends among the samples."""
        times = np.asarray(times, dtype=float)
        edges = [self.t[0], *[b for b in breaks if self.t[0] < b < self.t[-1]], self.t[-1]]
        names = ("M", "C", "K", "F", "feedforward", "gain_q", "gain_v")
        fields, varying = {}, []
        for name in names:
            samples = getattr(self, name)
            if np.all(samples == samples[:1]):  # constant (e.g. PD gains): no interpolation
                fields[name] = np.broadcast_to(samples[:1], (len(times), *samples.shape[1:]))
            else:
                varying.append(name)
        if not varying:  # a system held still: nothing to interpolate
            return TermHistory(times, **fields)
        # one spline a piece for all varying fields together, flattened side by side
        stacked = np.concatenate(
            [getattr(self, n).reshape(len(self.t), -1) for n in varying], axis=1
        )
        from scipy.interpolate import CubicSpline, interp1d  # (scipy.optimize with it: 19.5 MB)

        out = np.empty((len(times), stacked.shape[1]))
        for lo, hi in itertools.pairwise(edges):
            inside = (self.t >= lo - 1e-12) & (self.t <= hi + 1e-12)
            wanted = (times >= lo - 1e-12) & (times <= hi + 1e-12)
            if inside.sum() < 2:
                raise ValueError(f"term samples do not cover [{lo}, {hi}] s")
            if inside.sum() < 4:
                spline = interp1d(self.t[inside], stacked[inside], axis=0)
            else:
                spline = CubicSpline(self.t[inside], stacked[inside], axis=0)
            out[wanted] = spline(times[wanted])
        start = 0
        for name in varying:
            shape = getattr(self, name).shape[1:]
            size = int(np.prod(shape))
            fields[name] = out[:, start : start + size].reshape(len(times), *shape)
            start += size
        return TermHistory(times, **fields)


class PerturbationModel:
    """Assembles `LinearTerms` along the nominal motion.

    Args:
        nominal: the nominal motion.
        suspension: the vehicle's suspension (None when locked).
        controller: joint controller, or None when the joints are driven kinematically.
        flexible: the flexible links' setup (None for a rigid robot: the coordinates are
            then Pinocchio's velocity vector, the rigid layout).
    """

    def __init__(
        self,
        nominal: NominalMotion,
        suspension: Suspension | None,
        controller: Controller | None,
        flexible: FlexibleSetup | None = None,
        *,
        geometric_stiffening: bool = True,
    ):
        self.nominal = nominal
        self.geometric_stiffening = bool(geometric_stiffening)
        self.model = nominal.model
        self.data = self.model.createData()
        self._kin_data = self.model.createData()
        self.setup = flexible
        if flexible is None:
            self.layout = CoordinateLayout.rigid(nominal.models.joint_names, nominal.locked)
            self.n_full = self.model.nv
            self.kept = np.arange(self.n_full)
            self.flexible: tuple[FlexibleAttachment, ...] = ()
        else:
            self.layout = flexible.layout
            self.n_full = int(flexible.n_full)
            self.kept = np.asarray(flexible.kept, dtype=int)
            self.flexible = tuple(flexible.attachments)
        self.suspension = None if nominal.locked else suspension
        self.controller = controller
        self._gravity = np.array(self.model.gravity.linear)
        # gravity in each flexible link's joint frame, for all instants at once, where the
        # joints allow (`batched_kinematics`; 7 µs an instant a link through ``kin.oMi``)
        self._link_frames = (
            JointFrameVectors(self.model, [item.joint_id for item in self.flexible])
            if supports(self.model)
            else None
        )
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

    def _rigid_many(
        self,
        states: tuple[np.ndarray, np.ndarray, np.ndarray],
        other_model: pin.Model | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[LinkKinematics]]:
        """Full-coordinate rigid terms (N stacked) and the flexible links' kinematics;
        ``other_model``: another Pinocchio model of the same joints, e.g. with other inertias (the
        terms are linear in them: `flexmm.dynamics.sensitivity`)."""
        q, v, a = states
        count, nv, n = len(q), self.model.nv, self.n_full
        mass = np.zeros((count, n, n))
        damping = np.zeros((count, n, n))
        stiffness = np.zeros((count, n, n))
        force = np.zeros((count, n))
        model, data, kin = self.model, self.data, self._kin_data
        if other_model is not None:
            model, data, kin = other_model, other_model.createData(), other_model.createData()
        # (``other_model`` has the same joints: the same frames)
        frames = self._link_frames
        ids = [(item.joint_id, item.elastic_joint_id) for item in self.flexible]
        links = len(ids)
        # each flexible link's ∂V/∂q, ∂A/∂q, ∂A/∂q̇, J (link frame), twist, acceleration,
        # interface wrench and gravity, instant by instant
        derivatives = np.empty((4, links, count, 6, nv))
        twists, accelerations, wrenches = (np.empty((links, count, 6)) for _ in range(3))
        gravity = np.empty((links, count, 3))
        forces = data.f
        for k in range(count):
            # (on ``kin``: its forward pass leaves the joints' kinematics derivatives as
            # computeForwardKinematicsDerivatives does, the same bits, tested; ``data`` then
            # holds RNEA's own forces, in the joints' frames)
            dtau_dq, dtau_dv, dtau_da = pin.computeRNEADerivatives(model, kin, q[k], v[k], a[k])
            mass[k, :nv, :nv] = dtau_da
            damping[k, :nv, :nv] = dtau_dv
            stiffness[k, :nv, :nv] = dtau_dq
            force[k, :nv] = pin.rnea(model, data, q[k], v[k], a[k])
            for link, (jid, elastic) in enumerate(ids):
                derivatives[:, link, k] = pin.getJointAccelerationDerivatives(
                    model, kin, jid, pin.LOCAL
                )
                if frames is None:
                    gravity[link, k] = kin.oMi[jid].rotation.T @ self._gravity
                wrenches[link, k] = forces[elastic].vector
        # each link's twist J v and acceleration (∂V/∂q) v + J a, the time derivative of
        # V = J v in the link frame (Pinocchio's kin.v and kin.a to 2e-15, tested), for
        # all instants at once: reading kin.v[jid].vector was 4 µs an instant a link
        for link in range(links):
            twist_dq, jacobian = derivatives[0, link], derivatives[3, link]
            np.einsum("kij,kj->ki", jacobian, v, out=twists[link])
            np.einsum("kij,kj->ki", twist_dq, v, out=accelerations[link])
            accelerations[link] += np.einsum("kij,kj->ki", jacobian, a)
        rigid_rows = force[:, :nv]
        np.negative(rigid_rows, out=rigid_rows)  # −τ of the nominal motion
        np.negative(wrenches, out=wrenches)  # on the link, from the bodies beyond it
        if frames is not None:
            gravity[...] = frames.in_joint_frames(q, self._gravity)
        # Pinocchio fills the upper triangle of ∂τ/∂a (the mass matrix) only
        rigid = mass[:, :nv, :nv]
        upper = np.triu(rigid)
        rigid[...] = upper + np.triu(upper, 1).transpose(0, 2, 1)
        kinematics = [
            LinkKinematics(
                jacobian=derivatives[3, link],
                twist=twists[link],
                acceleration=accelerations[link],
                twist_dq=derivatives[0, link],
                accel_dq=derivatives[1, link],
                accel_dv=derivatives[2, link],
                gravity=gravity[link],
                interface_wrench=wrenches[link],
            )
            for link in range(links)
        ]
        return mass, damping, stiffness, force, kinematics

    def _structural_many(
        self, states: tuple[np.ndarray, np.ndarray, np.ndarray]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        mass, damping, stiffness, force, kinematics = self._rigid_many(states)
        rigid_force = force.copy()
        for item, kin in zip(self.flexible, kinematics, strict=True):
            flexible_link_terms(
                item.link,
                kin,
                item.eta,
                self.n_full,
                self.geometric_stiffening,
                out=(mass, damping, stiffness, force),
            )
        return mass, damping, stiffness, force, rigid_force

    def _select(
        self, mass: np.ndarray, damping: np.ndarray, stiffness: np.ndarray, force: np.ndarray
    ) -> LinearTerms:
        k = self.kept
        if len(k) == self.n_full and np.array_equal(k, np.arange(self.n_full)):
            return LinearTerms(mass, damping, stiffness, force)

        def rows_columns(matrix: np.ndarray) -> np.ndarray:
            # (``take`` twice keeps a sample's matrix contiguous: an index pair puts the
            # instants last in memory, and every later pass over the stack then strides)
            return matrix.take(k, axis=1).take(k, axis=2)

        return LinearTerms(
            rows_columns(mass), rows_columns(damping), rows_columns(stiffness), force[:, k]
        )

    @staticmethod
    def _first(terms: LinearTerms) -> LinearTerms:
        return LinearTerms(terms.M[0], terms.C[0], terms.K[0], terms.F[0])

    def rigid_terms(self, t: float) -> LinearTerms:
        """The rigid multibody part alone (no flexible links, suspension or controller)."""
        mass, damping, stiffness, force, _ = self._rigid_many(self.nominal.states([t]))
        return self._first(self._select(mass, damping, stiffness, force))

    def _suspension_many(
        self, times: np.ndarray, static: bool = False
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(K, C, F) of the suspension on the vehicle's six coordinates (the first six of
        the full vector): (N, 6, 6), (N, 6, 6), (N, 6). Only with a suspension."""
        assert self.suspension is not None
        count = len(times)
        rotations, positions, twists = self.nominal.vehicle_motion(times)
        if static:
            twists = np.zeros_like(twists)
        stiffness = self.suspension.stiffness_many(rotations, positions)
        damping = np.broadcast_to(self.suspension.damping, (count, 6, 6))
        force = self.suspension.wrench_many(rotations, positions, twists)
        return stiffness, damping, force

    def suspension_terms(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(K, C, F) of the suspension (full coordinates) at the nominal vehicle pose and
        twist at time t."""
        n = self.n_full
        stiffness, damping, force = np.zeros((n, n)), np.zeros((n, n)), np.zeros(n)
        if self.suspension is not None:
            block_k, block_c, block_f = self._suspension_many(np.array([t]))
            stiffness[:6, :6], damping[:6, :6], force[:6] = block_k[0], block_c[0], block_f[0]
        return stiffness, damping, force

    def structural_terms(self, t: float) -> LinearTerms:
        """Rigid multibody and flexible-link terms (no suspension, no controller)."""
        mass, damping, stiffness, force, _ = self._structural_many(self.nominal.states([t]))
        return self._first(self._select(mass, damping, stiffness, force))

    def _exponential_coordinates(self, stiffness: np.ndarray, force: np.ndarray) -> None:
        """Make the 6-DOF joints' coordinates exponential coordinates, in place.

        Pinocchio linearises the wrench of a 6-DOF joint at q ⊕ δ; the equations of
        Lagrange in the exponential coordinates δ are J_r(δ)ᵀ times those, and
        J_r(δ) = I − ½ ad_δ adds −½ ad_δᵀ R to the linear terms, R the nominal residual
        wrench of the rigid bodies and the suspension (= −F on that joint); stacks of
        full-coordinate arrays. This term is antisymmetric and of the order of the
        joint's load times δ; with it, K is symmetric about a conservative nominal motion
        and the free undamped system conserves ½ q̇ᵀMq̇ + ½ qᵀKq − Fᵀq exactly.
        """
        for rows in self._six_dof:
            stiffness[:, rows[:, None], rows] += 0.5 * exponential_block_many(force[:, rows])

    def history(self, times: np.ndarray, *, static: bool = False) -> TermHistory:
        """Every term at every time, stacked (the nominal motion does not depend on the
        perturbation, so all of it can be formed before integrating). ``static``: the
        nominal configurations held at rest (velocities and accelerations zero), e.g. for
        the quasi-static response to gravity along the path."""
        times = np.asarray(times, dtype=float)
        states = self.nominal.states(times)
        if static:
            states = (states[0], np.zeros_like(states[1]), np.zeros_like(states[2]))
        mass, damping, stiffness, force, rigid_force = self._structural_many(states)
        if self.suspension is not None:
            k_susp, c_susp, f_susp = self._suspension_many(times, static=static)
            force[:, :6] += f_susp
            rigid_force[:, :6] += f_susp
        # the wrenches on the 6-DOF joints: rigid bodies and suspension (the flexible links'
        # terms are already linearised in their own vector-space coordinates η)
        self._exponential_coordinates(stiffness, rigid_force)
        if self.suspension is not None:
            damping[:, :6, :6] += c_susp
            stiffness[:, :6, :6] += k_susp
        terms = self._select(mass, damping, stiffness, force)
        stiffness, damping, force = terms.K, terms.C, terms.F
        nj = len(self.layout.joints)
        feedforward = np.zeros((len(times), nj))
        gain_q = np.zeros((len(times), nj, self.size))
        gain_v = np.zeros((len(times), nj, self.size))
        mass = terms.M
        if self.controller is not None:
            commands = self.nominal.trajectory.many(times)
            feedforward = self.controller.feedforward_many(times, *commands)
            gain_q, gain_v = self.controller.gains_many(times, self.layout)
            sensors = self.controller.sensor_terms(self, times)
            if sensors is not None:
                mass, damping, stiffness, force, gain_q, gain_v = _with_sensor_states(
                    sensors, mass, damping, stiffness, force, gain_q, gain_v
                )
                feedforward = feedforward + sensors.feedforward
            rows = self.layout.joints
            stiffness[:, rows] += gain_q
            damping[:, rows] += gain_v
            force[:, rows] += feedforward
        return TermHistory(times, mass, damping, stiffness, force, feedforward, gain_q, gain_v)

    def terms(self, t: float) -> LinearTerms:
        """Every term at time t."""
        h = self.history(np.array([t]))
        return LinearTerms(h.M[0], h.C[0], h.K[0], h.F[0])


def _with_sensor_states(
    sensors: SensorFeedback,
    mass: np.ndarray,
    damping: np.ndarray,
    stiffness: np.ndarray,
    force: np.ndarray,
    gain_q: np.ndarray,
    gain_v: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The terms on the augmented coordinates (x, z), z the sensors' states: their filters'
    rows z'' + A₁z' + A₀z − B S x = B y₀, and the controller's gains on z (added to the joint
    rows by the caller)."""
    count, n = force.shape
    s = sensors.size

    def grown(matrix: np.ndarray, own: np.ndarray) -> np.ndarray:
        out = np.zeros((count, n + s, n + s))
        out[:, :n, :n] = matrix
        out[:, n:, n:] = own
        return out

    mass, damping = grown(mass, sensors.mass), grown(damping, sensors.damping)
    stiffness = grown(stiffness, sensors.stiffness)
    stiffness[:, n:, :n] = sensors.input_stiffness
    grown_force = np.zeros((count, n + s))
    grown_force[:, :n] = force
    grown_force[:, n:] = sensors.force
    joints = gain_q.shape[1]
    g_q = np.zeros((count, joints, n + s))
    g_v = np.zeros((count, joints, n + s))
    g_q[:, :, :n] = gain_q
    g_v[:, :, :n] = gain_v
    return mass, damping, stiffness, grown_force, g_q + sensors.gain_q, g_v + sensors.gain_v

"""Pinocchio's configuration integration and a frame's forward kinematics over a stack of
configurations at once (NumPy, vectorised over the stack): a run's outputs need them at
every step, where one Pinocchio call a step costs ~10 µs of Python each.

The joints URDF produces are covered: revolute (``JointModelRX/RY/RZ``,
``JointModelRevoluteUnaligned``), continuous (``JointModelRUBX/RUBY/RUBZ``,
``JointModelRevoluteUnboundedUnaligned``: q = (cos θ, sin θ)), prismatic (``JointModelPX/PY/PZ``,
``JointModelPrismaticUnaligned``) and floating (``JointModelFreeFlyer``: q = (p, quaternion
x, y, z, w), v = (linear, angular) in the joint's frame). `supports` tells whether a model
has only these; the callers keep Pinocchio's own functions for any other.

* `integrate_many` is ``pin.integrate``: q ⊕ v = q + v for a one-coordinate joint; a
  continuous joint's (cos, sin) rotated by v; a floating joint M₁ = M₀ exp₆(v) (Pinocchio's
  SE(3) integration), its quaternion q₀ ⊗ (sin(θ/2) ω/θ, cos(θ/2)) normalised.
* `FrameTranslations` is ``pin.forwardKinematics`` + ``pin.updateFramePlacement(...)
  .translation``: the frame's point carried from the frame to the world through each joint
  of its chain, p ← t_i + R_i (t(q_i) + R(q_i) p) (``jointPlacement`` (R_i, t_i), the joint's
  motion R(q_i), t(q_i)), from the frame down to the root.

Both equal Pinocchio's to round-off (tested for every joint type on random placements).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from flexmm.spatial import cross_many

__all__ = [
    "FrameTranslations",
    "Integrator",
    "JointFrameVectors",
    "eigen_quaternion_sign",
    "floating_integrate",
    "integrate_many",
    "supports",
]

_AXES = ("X", "Y", "Z")
_KINDS = {
    **{f"JointModelR{a}": "revolute" for a in _AXES},
    "JointModelRevoluteUnaligned": "revolute",
    **{f"JointModelRUB{a}": "continuous" for a in _AXES},
    "JointModelRevoluteUnboundedUnaligned": "continuous",
    **{f"JointModelP{a}": "prismatic" for a in _AXES},
    "JointModelPrismaticUnaligned": "prismatic",
    "JointModelFreeFlyer": "floating",
}
# below this rotation angle (rad) exp's coefficients come from their Taylor series (to θ⁶:
# truncation < 1e-17 at 0.01), above it from the closed forms (cancellation ≤ eps/θ² ≈ 2e-12
# relative at 0.01, on a term that is itself θ² of the result)
_SERIES_ANGLE = 1e-2


@dataclass(frozen=True)
class _Joint:
    kind: str  # "revolute", "continuous", "prismatic" or "floating"
    q: int  # first index in q
    v: int  # first index in v
    axis: np.ndarray  # (3,) unit axis (revolute, continuous, prismatic)
    rotation: np.ndarray  # (3, 3) the joint's placement in its parent joint's frame
    translation: np.ndarray  # (3,)


def _kind(joint: pin.JointModel) -> str | None:
    return _KINDS.get(joint.shortname())


def _axis(model: pin.Model, index: int) -> np.ndarray:
    """The unit axis of a one-coordinate joint, from its motion subspace S (linear, angular):
    the angular part for a revolute joint, the linear part for a prismatic one."""
    joint = model.joints[index]
    data = joint.createData()
    joint.calc(data, pin.neutral(model))
    subspace = np.asarray(data.S, dtype=float).reshape(-1)
    axis: np.ndarray = subspace[:3] if _kind(joint) == "prismatic" else subspace[3:]
    unit: np.ndarray = axis / float(np.linalg.norm(axis))
    return unit


def supports(model: pin.Model) -> bool:
    """True when every joint of ``model`` is one of the types this module covers."""
    return all(_kind(joint) is not None for joint in list(model.joints)[1:])


def _joints(model: pin.Model) -> list[_Joint]:
    joints = []
    for i, joint in enumerate(model.joints):
        if i == 0:
            continue
        kind = _kind(joint)
        if kind is None:
            raise ValueError(f"joint '{model.names[i]}' ({joint.shortname()}) is not covered")
        placement = model.jointPlacements[i]
        joints.append(
            _Joint(
                kind,
                joint.idx_q,
                joint.idx_v,
                np.zeros(3) if kind == "floating" else _axis(model, i),
                np.array(placement.rotation),
                np.array(placement.translation),
            )
        )
    return joints


def _chain(model: pin.Model, joint: int) -> list[_Joint]:
    """The joints from ``joint`` (id) down to the root, that joint first."""
    joints = _joints(model)
    chain = []
    while joint > 0:
        chain.append(joints[joint - 1])
        joint = model.parents[joint]
    return chain


class Integrator:
    """``pin.integrate(model, q[k], v[k])`` for every k (module docstring): ``integrate(q,
    v)``, (N, nq) ⊕ (N, nv) → (N, nq); the model's joints read once."""

    def __init__(self, model: pin.Model):
        self.joints = _joints(model)

    def integrate(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        out = np.array(q)
        for joint in self.joints:
            i, j = joint.q, joint.v
            if joint.kind in ("revolute", "prismatic"):
                out[:, i] = q[:, i] + v[:, j]
            elif joint.kind == "continuous":
                c, s = q[:, i], q[:, i + 1]
                cv, sv = np.cos(v[:, j]), np.sin(v[:, j])
                new_c, new_s = cv * c - sv * s, sv * c + cv * s
                # Pinocchio's first-order renormalisation of (cos, sin)
                scale = (3 - (new_c * new_c + new_s * new_s)) / 2
                out[:, i], out[:, i + 1] = new_c * scale, new_s * scale
            else:
                out[:, i : i + 7] = floating_integrate(q[:, i : i + 7], v[:, j : j + 6])
        return out


def integrate_many(model: pin.Model, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``pin.integrate(model, q[k], v[k])`` for every k: (N, nq) ⊕ (N, nv) → (N, nq)."""
    return Integrator(model).integrate(q, v)


def floating_integrate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """M₀ exp₆(v) (``pin.integrate`` of a free-flyer; ``M₀ * pin.exp6(v)`` as (p, quaternion))
    of floating-joint configurations (N, 7) and twists (N, 6) (linear, angular, in the joint
    frame): p₁ = p₀ + R₀ V(ω) v_lin, V = I + a [ω]× + b [ω]×²,
    a = (1 − cos θ)/θ², b = (θ − sin θ)/θ³; quaternion q₀ ⊗ exp(ω/2), normalised."""
    linear, omega = v[:, :3], v[:, 3:]
    theta = np.linalg.norm(omega, axis=1)
    t2 = theta * theta
    small = theta < _SERIES_ANGLE
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 0.5 - t2 / 24 + t2 * t2 / 720, (1 - np.cos(safe)) / (safe * safe))
    b = np.where(small, 1 / 6 - t2 / 120 + t2 * t2 / 5040, (safe - np.sin(safe)) / safe**3)
    cross = cross_many(omega, linear)
    moved = linear + a[:, None] * cross + b[:, None] * cross_many(omega, cross)
    out = np.empty_like(q)
    out[:, :3] = q[:, :3] + rotate(q[:, 3:7], moved)
    half = 0.5 * theta
    # sin(θ/2)/θ → 1/2 − θ²/48 as θ → 0
    sinc = np.where(small, 0.5 - t2 / 48 + t2 * t2 / 3840, np.sin(half) / safe)
    step = np.concatenate([omega * sinc[:, None], np.cos(half)[:, None]], axis=1)
    product = _quaternion_product(q[:, 3:7], step)
    norm2 = np.einsum("ij,ij->i", product, product)
    out[:, 3:7] = product * ((3 - norm2) / 2)[:, None]  # Pinocchio's first-order normalise
    return out


def eigen_quaternion_sign(quaternions: np.ndarray) -> np.ndarray:
    """±1 (N,): the sign that makes each quaternion (N, 4), (x, y, z, w), the one Eigen's
    rotation-matrix conversion returns for its rotation (``pin.SE3ToXYZQUAT``): w > 0
    where the matrix's trace 4w² − 1 (unit q) is positive; else the component of the largest
    diagonal entry, m_ii = 2(q_i² + w²) − 1, positive (ties to the first, as Eigen)."""
    x2, y2, z2, w2 = (quaternions[:, k] ** 2 for k in range(4))
    i = np.where(y2 > x2, 1, 0)
    i = np.where(z2 > np.where(i == 1, y2, x2), 2, i)
    rows = np.arange(len(quaternions))
    lead = np.where(4 * w2 - (x2 + y2 + z2 + w2) > 0, quaternions[:, 3], quaternions[rows, i])
    return np.where(lead < 0, -1.0, 1.0)


def _quaternion_product(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """p ⊗ q of quaternions (N, 4), (x, y, z, w)."""
    pv, pw = p[:, :3], p[:, 3:]
    qv, qw = q[:, :3], q[:, 3:]
    vector = pw * qv + qw * pv + cross_many(pv, qv)
    scalar = pw * qw - np.einsum("ij,ij->i", pv, qv)[:, None]
    return np.concatenate([vector, scalar], axis=1)


def rotate(quaternions: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """R(q) p for quaternions (N, 4), (x, y, z, w), and vectors (N, 3), with R(q) the
    rotation matrix of a unit quaternion (Eigen's ``toRotationMatrix``, unnormalised)."""
    u, w = quaternions[:, :3], quaternions[:, 3:]
    twice = 2 * cross_many(u, vectors)
    rotated: np.ndarray = vectors + w * twice + cross_many(u, twice)
    return rotated


class FrameTranslations:
    """World position of the frame ``frame`` (id) of ``model`` over stacks of
    configurations (module docstring): ``translations(q)``, q (N, nq) → (N, 3), metres."""

    def __init__(self, model: pin.Model, frame: int):
        placement = model.frames[frame]
        self.point = np.array(placement.placement.translation)
        self.chain = _chain(model, placement.parentJoint)  # frame to root

    def translations(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        point = np.broadcast_to(self.point, (len(q), 3)).copy()
        for joint in self.chain:
            i = joint.q
            if joint.kind == "revolute":
                point = _rodrigues(joint.axis, np.cos(q[:, i]), np.sin(q[:, i]), point)
            elif joint.kind == "continuous":
                point = _rodrigues(joint.axis, q[:, i], q[:, i + 1], point)
            elif joint.kind == "prismatic":
                point += q[:, i, None] * joint.axis
            else:
                point = q[:, i : i + 3] + rotate(q[:, i + 3 : i + 7], point)
            point = point @ joint.rotation.T
            point += joint.translation
        out: np.ndarray = point
        return out


class JointFrameVectors:
    """A world-frame vector in the frames of the joints ``joints`` (ids) of ``model`` over
    stacks of configurations: ``in_joint_frames(q, w)`` = R_j(q)ᵀ w for each joint j, R_j
    the joint frame's world rotation (Pinocchio's ``data.oMi[j].rotation`` after forward
    kinematics), q (N, nq) → (joints, N, 3). The vector is carried from the world through
    each joint of a chain, root first: w ← R(q_i)ᵀ R_iᵀ w; a joint the chains share is
    passed once (an arm's links: 6 joint passes instead of 12 for the paper's three)."""

    def __init__(self, model: pin.Model, joints: Sequence[int]):
        self.joints = [int(j) for j in joints]
        every = _joints(model)
        on_chains: set[int] = set()
        for joint in self.joints:
            while joint > 0 and joint not in on_chains:
                on_chains.add(joint)
                joint = model.parents[joint]
        # a parent's id is below its children's (Pinocchio's depth-first order): ascending
        # ids pass each chain root first
        self.order = [(j, int(model.parents[j]), every[j - 1]) for j in sorted(on_chains)]

    def in_joint_frames(self, q: np.ndarray, vector: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        at = {0: np.broadcast_to(np.asarray(vector, dtype=float), (len(q), 3))}
        for index, parent, joint in self.order:
            w = at[parent] @ joint.rotation  # R_iᵀ w, row by row
            i = joint.q
            if joint.kind == "revolute":
                w = _rodrigues(joint.axis, np.cos(q[:, i]), -np.sin(q[:, i]), w)
            elif joint.kind == "continuous":
                w = _rodrigues(joint.axis, q[:, i], -q[:, i + 1], w)
            elif joint.kind == "floating":
                conjugate = q[:, i + 3 : i + 7] * np.array([-1.0, -1.0, -1.0, 1.0])
                w = rotate(conjugate, w)
            at[index] = w
        return np.array([at[j] for j in self.joints]).reshape(len(self.joints), len(q), 3)


def _rodrigues(axis: np.ndarray, c: np.ndarray, s: np.ndarray, p: np.ndarray) -> np.ndarray:
    """R p for the rotation about the unit ``axis`` with cos, sin (N,): p c + (k × p) s +
    k (k·p)(1 − c)."""
    along = (p @ axis)[:, None] * axis
    rotated: np.ndarray = (
        p * c[:, None] + cross_many(axis, p) * s[:, None] + along * (1 - c)[:, None]
    )
    return rotated

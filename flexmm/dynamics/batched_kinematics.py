"""Forward kinematics of many configurations at once (numpy, one pass over the joints).

The outputs of a run need, at every step, the perturbed configuration q_n(t) ⊕ x(t) and the
placement of the payload frame in it: Pinocchio does one configuration a call. Here each
joint of the frame's support chain is applied to all configurations together,

    ⁰M_i = ⁰M_λ(i) · M_i^{joint placement} · X_i(q_i),   ⁰M_f = ⁰M_{parent} · M_f,

with X_i the joint's motion (rotation about its axis, translation along it, or the free
flyer's pose) and q ⊕ δ as Pinocchio's ``integrate`` does it (q + δ for revolute and
prismatic joints; M · exp6(δ) for a free flyer, δ = (v, ω) in its local frame). The
result equals Pinocchio's to round-off (tested); a joint type not listed here makes the
functions fall back to Pinocchio one configuration at a time.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

__all__ = ["frame_translations", "integrate_many"]

_AXES = {"X": 0, "Y": 1, "Z": 2}


def _skew(w: np.ndarray) -> np.ndarray:
    out = np.zeros((*w.shape[:-1], 3, 3))
    out[..., 0, 1], out[..., 0, 2] = -w[..., 2], w[..., 1]
    out[..., 1, 0], out[..., 1, 2] = w[..., 2], -w[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -w[..., 1], w[..., 0]
    return out


def _axis_rotation(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotations (N, 3, 3) about a unit axis by angles (N,) (Rodrigues)."""
    k = _skew(np.broadcast_to(axis, (len(angle), 3)))
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + s * k + (1 - c) * (k @ k)


def _quaternion_rotation(quat: np.ndarray) -> np.ndarray:
    """Rotation matrices of unit quaternions (N, 4), (x, y, z, w)."""
    x, y, z, w = quat.T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=1,
    )


def _kind(joint) -> tuple[str, np.ndarray | None]:
    name = joint.shortname()
    for prefix, kind in (("JointModelR", "revolute"), ("JointModelP", "prismatic")):
        if name.startswith(prefix) and name[len(prefix) :] in _AXES:
            axis = np.zeros(3)
            axis[_AXES[name[len(prefix) :]]] = 1.0
            return kind, axis
    if name == "JointModelRevoluteUnaligned":
        return "revolute", np.asarray(joint.extract().axis, dtype=float)
    if name == "JointModelPrismaticUnaligned":
        return "prismatic", np.asarray(joint.extract().axis, dtype=float)
    if name == "JointModelFreeFlyer":
        return "free", None
    return "other", None


def _supported(model, joints) -> bool:
    return all(_kind(model.joints[j])[0] != "other" for j in joints)


def integrate_many(model, q: np.ndarray, dv: np.ndarray) -> np.ndarray:
    """``pin.integrate(model, q[k], dv[k])`` for every k: (N, nq)."""
    q = np.asarray(q, dtype=float)
    dv = np.asarray(dv, dtype=float)
    if not _supported(model, range(1, model.njoints)):
        return np.array([pin.integrate(model, a, b) for a, b in zip(q, dv, strict=True)])
    out = q.copy()
    for joint in model.joints[1:]:
        kind, _ = _kind(joint)
        iq, iv = joint.idx_q, joint.idx_v
        if kind in ("revolute", "prismatic"):
            out[:, iq] += dv[:, iv]
            continue
        # free flyer: M · exp6(v, ω)
        v, w = dv[:, iv : iv + 3], dv[:, iv + 3 : iv + 6]
        theta = np.linalg.norm(w, axis=1)
        small = theta < 1e-4
        t2 = theta * theta
        safe = np.where(small, 1.0, theta)
        half_sin = np.where(small, 0.5 - t2 / 48, np.sin(theta / 2) / safe)
        dq = np.concatenate([w * half_sin[:, None], np.cos(theta / 2)[:, None]], axis=1)
        # V(ω) v = v + b ω×v + c ω×(ω×v)
        b = np.where(small, 0.5 - t2 / 24, (1 - np.cos(theta)) / (safe * safe))
        c = np.where(small, 1 / 6 - t2 / 120, (theta - np.sin(theta)) / (safe * safe * safe))
        wxv = np.cross(w, v)
        local = v + b[:, None] * wxv + c[:, None] * np.cross(w, wxv)
        base = q[:, iq + 3 : iq + 7]
        rotation = _quaternion_rotation(base)
        out[:, iq : iq + 3] = q[:, iq : iq + 3] + np.einsum("nij,nj->ni", rotation, local)
        quat = _hamilton(base, dq)
        out[:, iq + 3 : iq + 7] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    return out


def _hamilton(p: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Quaternion products p ⊗ r, (x, y, z, w) each (N, 4)."""
    pv, pw = p[:, :3], p[:, 3:]
    rv, rw = r[:, :3], r[:, 3:]
    vec = pw * rv + rw * pv + np.cross(pv, rv)
    scalar = pw * rw - np.sum(pv * rv, axis=1, keepdims=True)
    return np.concatenate([vec, scalar], axis=1)


def frame_translations(model, q: np.ndarray, frame_id: int) -> np.ndarray:
    """World position (N, 3) of frame ``frame_id`` in every configuration q (N, nq)."""
    q = np.asarray(q, dtype=float)
    frame = model.frames[frame_id]
    chain = [j for j in model.supports[frame.parentJoint] if j > 0]
    if not _supported(model, chain):
        data = model.createData()
        out = np.empty((len(q), 3))
        for k, row in enumerate(q):
            pin.forwardKinematics(model, data, row)
            out[k] = pin.updateFramePlacement(model, data, frame_id).translation
        return out
    count = len(q)
    rotation = np.broadcast_to(np.eye(3), (count, 3, 3))
    position = np.zeros((count, 3))
    for j in chain:
        joint = model.joints[j]
        placed = model.jointPlacements[j]
        # ⁰M_λ · M_placement
        position = position + rotation @ placed.translation
        rotation = rotation @ placed.rotation
        kind, axis = _kind(joint)
        iq = joint.idx_q
        if kind == "revolute":
            rotation = rotation @ _axis_rotation(axis, q[:, iq])
        elif kind == "prismatic":
            position = position + (rotation @ axis) * q[:, iq, None]
        else:  # free flyer
            position = position + np.einsum("nij,nj->ni", rotation, q[:, iq : iq + 3])
            rotation = rotation @ _quaternion_rotation(q[:, iq + 3 : iq + 7])
    return position + rotation @ frame.placement.translation

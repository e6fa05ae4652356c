"""Pinocchio models of a robot described by a URDF and its sidecar spec.

Two models are built from the same URDF:

* ``floating``: the vehicle (URDF root link) on a free-flyer joint, the arm's joints after
  it. Its velocity vector is ``[vehicle twist in the vehicle frame (linear, angular); joint
  rates]``: the vehicle's six perturbation coordinates are translations along and small
  rotations about the vehicle's own axes, as in the paper.
* ``fixed``: the same robot with the vehicle welded to the world at its reference pose. It
  is the locked-suspension model and the controller's "simple fixed-base rigid model".
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from flexmm.errors import ModelError
from flexmm.model.spec import RobotSpec
from flexmm.model.urdf_check import check_urdf

__all__ = ["RobotModels", "build_models", "is_prismatic", "write_joints"]

#: Pinocchio's prismatic joint models (axis along x, y, z, or any).
_PRISMATIC = ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned")


def is_prismatic(joint: pin.JointModel) -> bool:
    """Whether a Pinocchio joint model is prismatic (its value in m)."""
    return joint.shortname() in _PRISMATIC


def write_joints(q: np.ndarray, idx: np.ndarray, continuous: np.ndarray, joints: ArrayLike) -> None:
    """Write joint values ``joints`` (..., n; rad or m) into configurations ``q`` (..., nq)
    at the q indices ``idx``, in place: θ for a 1-coordinate joint, (cos θ, sin θ) for a
    continuous one (``continuous``: per joint)."""
    joints = np.asarray(joints, dtype=float)
    if not continuous.any():
        q[..., idx] = joints
        return
    c = continuous
    q[..., idx[~c]] = joints[..., ~c]
    q[..., idx[c]] = np.cos(joints[..., c])
    q[..., idx[c] + 1] = np.sin(joints[..., c])


@dataclass(frozen=True)
class RobotModels:
    """Pinocchio models of one robot and the indices flexmm needs in them.

    Attributes:
        floating, fixed: the two Pinocchio models (see module docstring).
        joint_names: the actuated arm joints, base to tip.
        tip_frame_floating, tip_frame_fixed: frame ids of the tip (payload) frame.
        vehicle_frame_floating: frame id of the vehicle's body frame in ``floating``.
        arm_q_floating, arm_v_floating: indices of the arm joints in q and v of ``floating``.
        arm_q_fixed, arm_v_fixed: the same in ``fixed``.
        continuous: per arm joint, True for a continuous joint. Pinocchio gives it two
            position coordinates (cos θ, sin θ) at ``arm_q`` and ``arm_q + 1`` and one
            velocity: nq ≠ nv. Joint angles in and out of flexmm are θ (`set_joints`,
            `joint_values`); the perturbation coordinates are velocities, so they are the
            same for every joint type.
        prismatic: per arm joint, True for a prismatic joint (its value in m, not rad).
    """

    floating: pin.Model
    fixed: pin.Model
    joint_names: tuple[str, ...]
    tip_frame_floating: int
    tip_frame_fixed: int
    arm_q_floating: np.ndarray
    arm_v_floating: np.ndarray
    arm_q_fixed: np.ndarray
    arm_v_fixed: np.ndarray
    continuous: np.ndarray
    prismatic: np.ndarray

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    def set_joints(self, locked: bool, q: np.ndarray, joints: ArrayLike) -> None:
        """Write the arm's joint values ``joints`` (..., n_joints; rad or m) into the
        configurations ``q`` (..., nq), in place: θ for a 1-coordinate joint, (cos θ,
        sin θ) for a continuous one (`write_joints`)."""
        write_joints(q, self.arm_q(locked), self.continuous, joints)

    def joint_values(
        self, locked: bool, q: np.ndarray, near: ArrayLike | None = None
    ) -> np.ndarray:
        """The arm's joint values (..., n_joints; rad or m) in configurations ``q`` (...,
        nq). A continuous joint's angle atan2(sin θ, cos θ) is taken within π of ``near``
        (e.g. the command), so that it does not jump by 2π; in (−π, π] without it."""
        idx = self.arm_q(locked)
        values = np.array(q[..., idx], dtype=float)
        c = self.continuous
        if c.any():
            angle = np.arctan2(q[..., idx[c] + 1], q[..., idx[c]])
            if near is not None:
                centre = np.asarray(near, dtype=float)[..., c]
                angle = centre + np.angle(np.exp(1j * (angle - centre)))
            values[..., c] = angle
        return values

    def model(self, locked: bool) -> pin.Model:
        return self.fixed if locked else self.floating

    def tip_frame(self, locked: bool) -> int:
        return self.tip_frame_fixed if locked else self.tip_frame_floating

    def arm_q(self, locked: bool) -> np.ndarray:
        return self.arm_q_fixed if locked else self.arm_q_floating

    def arm_v(self, locked: bool) -> np.ndarray:
        return self.arm_v_fixed if locked else self.arm_v_floating

    def with_gravity(self, gravity: ArrayLike) -> RobotModels:
        """The same robot with the gravity vector ``gravity`` (m/s², world frame): copies
        of the two models, not a new URDF parse."""
        copies = []
        for model in (self.floating, self.fixed):
            copy = model.copy()
            copy.gravity.linear = np.array(gravity, dtype=float)
            copies.append(copy)
        return dataclasses.replace(self, floating=copies[0], fixed=copies[1])

    def with_link_inertias(
        self, changes: Mapping[str, tuple[pin.Inertia, pin.Inertia]]
    ) -> RobotModels:
        """The same robot with links' inertias changed: ``{link: (old, new)}`` in the link's
        frame. Pinocchio merges a link into its joint's body with whatever is fixed to it,
        and spatial inertias add, so each joint's body gets new − old, carried to the joint
        frame (copies of the two models)."""
        copies = []
        for model in (self.floating, self.fixed):
            copy = model.copy()
            for link, (old, new) in changes.items():
                if not copy.existFrame(link, pin.BODY):
                    raise ModelError(f"link '{link}' has no body frame in the Pinocchio model")
                frame = copy.frames[copy.getFrameId(link, pin.BODY)]
                joint = frame.parentJoint
                placement = frame.placement
                params = (
                    copy.inertias[joint].toDynamicParameters()
                    + placement.act(new).toDynamicParameters()
                    - placement.act(old).toDynamicParameters()
                )
                copy.inertias[joint] = pin.Inertia.FromDynamicParameters(params)
            copies.append(copy)
        return dataclasses.replace(self, floating=copies[0], fixed=copies[1])

    def configuration(
        self, locked: bool, joints: np.ndarray, base: np.ndarray | None = None
    ) -> np.ndarray:
        """Pinocchio configuration with the arm at ``joints`` (rad) and, for the floating
        model, the vehicle at ``base`` (7-vector xyz + quaternion; reference pose if None)."""
        model = self.model(locked)
        q = pin.neutral(model)
        if not locked and base is not None:
            q[:7] = base
        self.set_joints(locked, q, joints)
        return cast(np.ndarray, q)


def _indices(
    model: pin.Model, names: Sequence[str], urdf: str | Path
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q and v indices of the arm joints, and which are continuous (nq 2, nv 1)."""
    q_idx, v_idx, continuous = [], [], []
    for name in names:
        if not model.existJointName(name):
            raise ModelError(f"{urdf}: joint '{name}' not found in the Pinocchio model")
        joint = model.joints[model.getJointId(name)]
        if joint.nv != 1 or joint.nq not in (1, 2):
            raise ModelError(
                f"{urdf}: joint '{name}' has {joint.nq} position and {joint.nv} velocity "
                "coordinates; an arm joint is revolute, continuous or prismatic (1 DOF)"
            )
        q_idx.append(joint.idx_q)
        v_idx.append(joint.idx_v)
        continuous.append(joint.nq == 2)
    return np.array(q_idx, dtype=int), np.array(v_idx, dtype=int), np.array(continuous, bool)


def _check_actuated(model: pin.Model, names: Sequence[str], urdf: str | Path, n_base: int) -> None:
    extra = [
        model.names[j]
        for j in range(1, model.njoints)
        if model.names[j] not in names
        and model.joints[j].nv > 0
        and j > n_base
        and not model.names[j].endswith("__elastic")
    ]
    if extra:
        raise ModelError(
            f"{urdf}: movable joints {extra} are neither in model.arm_joints nor held; list "
            "each either in model.arm_joints (actuated, base to tip) or in model.held_joints "
            "= {name = value} (held at the value, rad or m; `flexmm init` writes both)"
        )


def build_models(spec: RobotSpec, urdf_text: str | None = None) -> RobotModels:
    """Load the spec's URDF (or ``urdf_text``, an edited version of it) into the
    floating-base and fixed-base Pinocchio models.

    The URDF is first checked by `flexmm.model.urdf_check.check_urdf` (safe XML, a tree,
    physical inertials...): Pinocchio never sees a file that would give wrong dynamics.
    ``urdf_text`` may hold flexmm's own elastic joints (``<link>__elastic``, floating, whose
    distal bodies may be massless).
    """
    urdf = str(spec.model.urdf)
    if urdf_text is None and spec.model.urdf_text is not None:
        urdf_text = spec.model.urdf_text  # an arm mounted in memory: checked as parsed
        check_urdf(spec.model.urdf, text=urdf_text, warn=False)
    elif urdf_text is None:
        check_urdf(spec.model.urdf, warn=False)  # its warnings were given as the spec was read
    else:
        elastic = {f"{f.link}__elastic" for f in spec.flexible}
        check_urdf(
            spec.model.urdf,
            text=urdf_text,
            extra_joint_types=("floating",),
            check_meshes=False,  # checked in the original file; the text is flexmm's edit
            massless_bodies=elastic,
            warn=False,
        )
    try:
        if urdf_text is None:
            floating = pin.buildModelFromUrdf(urdf, pin.JointModelFreeFlyer())
            fixed = pin.buildModelFromUrdf(urdf)
        else:
            floating = pin.buildModelFromXML(urdf_text, pin.JointModelFreeFlyer())
            fixed = pin.buildModelFromXML(urdf_text)
    except Exception as exc:  # Pinocchio raises ValueError/RuntimeError for bad URDFs
        raise ModelError(f"{urdf}: Pinocchio could not load it ({exc})") from exc
    for model in (floating, fixed):
        model.gravity.linear = np.array(spec.model.gravity, dtype=float)
    names = spec.model.arm_joints
    _check_actuated(floating, names, urdf, n_base=1)
    _check_actuated(fixed, names, urdf, n_base=0)
    q_fl, v_fl, continuous = _indices(floating, names, urdf)
    q_fx, v_fx, _ = _indices(fixed, names, urdf)
    prismatic = np.array([is_prismatic(fixed.joints[fixed.getJointId(n)]) for n in names], bool)
    tip = spec.model.tip_link
    if not floating.existFrame(tip, pin.BODY):
        raise ModelError(f"{urdf}: tip link '{tip}' has no frame in the Pinocchio model")
    for model in (floating, fixed):
        for j in range(1, model.njoints):
            if model.inertias[j].mass <= 0.0 and not model.names[j].endswith("__elastic"):
                raise ModelError(
                    f"{urdf}: body of joint '{model.names[j]}' has no mass (missing <inertial>?)"
                )
    return RobotModels(
        floating=floating,
        fixed=fixed,
        joint_names=tuple(names),
        tip_frame_floating=floating.getFrameId(tip, pin.BODY),  # a joint may share the name
        tip_frame_fixed=fixed.getFrameId(tip, pin.BODY),
        arm_q_floating=q_fl,
        arm_v_floating=v_fl,
        arm_q_fixed=q_fx,
        arm_v_fixed=v_fx,
        continuous=continuous,
        prismatic=prismatic,
    )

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
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from flexmm.errors import ModelError
from flexmm.model.spec import RobotSpec
from flexmm.model.urdf_check import check_urdf

__all__ = ["RobotModels", "build_models"]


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

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    def model(self, locked: bool) -> pin.Model:
        return self.fixed if locked else self.floating

    def tip_frame(self, locked: bool) -> int:
        return self.tip_frame_fixed if locked else self.tip_frame_floating

    def arm_q(self, locked: bool) -> np.ndarray:
        return self.arm_q_fixed if locked else self.arm_q_floating

    def arm_v(self, locked: bool) -> np.ndarray:
        return self.arm_v_fixed if locked else self.arm_v_floating

    def with_gravity(self, gravity) -> RobotModels:
        """The same robot with the gravity vector ``gravity`` (m/s², world frame): copies
        of the two models, not a new URDF parse."""
        copies = []
        for model in (self.floating, self.fixed):
            copy = model.copy()
            copy.gravity.linear = np.array(gravity, dtype=float)
            copies.append(copy)
        return dataclasses.replace(self, floating=copies[0], fixed=copies[1])

    def configuration(self, locked: bool, joints: np.ndarray, base: np.ndarray | None = None):
        """Pinocchio configuration with the arm at ``joints`` (rad) and, for the floating
        model, the vehicle at ``base`` (7-vector xyz + quaternion; reference pose if None)."""
        model = self.model(locked)
        q = pin.neutral(model)
        if not locked and base is not None:
            q[:7] = base
        q[self.arm_q(locked)] = joints
        return q


def _indices(model: pin.Model, names, urdf) -> tuple[np.ndarray, np.ndarray]:
    q_idx, v_idx = [], []
    for name in names:
        if not model.existJointName(name):
            raise ModelError(f"{urdf}: joint '{name}' not found in the Pinocchio model")
        joint = model.joints[model.getJointId(name)]
        if joint.nq != 1 or joint.nv != 1:
            raise ModelError(f"{urdf}: joint '{name}' is not a 1-DOF revolute joint")
        q_idx.append(joint.idx_q)
        v_idx.append(joint.idx_v)
    return np.array(q_idx), np.array(v_idx)


def _check_actuated(model: pin.Model, names, urdf, n_base: int) -> None:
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
            f"{urdf}: movable joints {extra} are not listed in model.arm_joints; list them or "
            "make them fixed in the URDF"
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
        check_urdf(spec.model.urdf, text=urdf_text)
    elif urdf_text is None:
        check_urdf(spec.model.urdf)
    else:
        elastic = {f"{f.link}__elastic" for f in spec.flexible}
        check_urdf(
            spec.model.urdf,
            text=urdf_text,
            extra_joint_types=("floating",),
            check_meshes=False,  # checked in the original file; the text is flexmm's edit
            massless_bodies=elastic,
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
    q_fl, v_fl = _indices(floating, names, urdf)
    q_fx, v_fx = _indices(fixed, names, urdf)
    tip = spec.model.tip_link
    if not floating.existFrame(tip):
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
        tip_frame_floating=floating.getFrameId(tip),
        tip_frame_fixed=fixed.getFrameId(tip),
        arm_q_floating=q_fl,
        arm_v_floating=v_fl,
        arm_q_fixed=q_fx,
        arm_v_fixed=v_fx,
    )

"""Joints held still: a gripper's fingers, a torso, a mobile base's wheels, another limb.

A held joint is a movable URDF joint that flexmm does not actuate or simulate: it is
replaced by a fixed joint at its held value, ``origin · motion(value)``, with
motion(θ) = Rot(axis, θ) for a revolute or continuous joint and Trans(axis · d) for a
prismatic one. Its child's mass then moves with its parent as in a locked drive, which is
what a held joint is in the paper's terms (an arm with one body more). The edit is made on
the URDF text, in memory, so Pinocchio, the URDF checks and the playback all see the
same robot.

Values are SI: rad for revolute and continuous joints, m for prismatic ones. The
neutral value (`neutral_value`) is 0, moved inside the joint's limits when 0 is outside.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from flexmm.errors import ModelError
from flexmm.model.urdf_reader import read_urdf, urdf_text

if TYPE_CHECKING:  # the robots come from `read_urdf`, which imports yourdfpy on first use
    import yourdfpy

__all__ = ["HELD_JOINT_TYPES", "held_urdf", "neutral_value"]

#: URDF joint types a spec may hold.
HELD_JOINT_TYPES = ("revolute", "continuous", "prismatic")


def _limits(joint: yourdfpy.Joint) -> tuple[float, float] | None:
    """(lower, upper) of a limited joint (a missing bound is 0, as URDF has it); None for a
    continuous or unlimited one."""
    if joint.type == "continuous" or joint.limit is None:
        return None
    lower = joint.limit.lower if joint.limit.lower is not None else 0.0
    upper = joint.limit.upper if joint.limit.upper is not None else 0.0
    return float(lower), float(upper)


def neutral_value(joint: yourdfpy.Joint) -> float:
    """The joint's neutral value: 0, clipped into its limits (rad or m)."""
    limits = _limits(joint)
    return 0.0 if limits is None else float(np.clip(0.0, *limits))


def _motion(joint: yourdfpy.Joint, value: float) -> np.ndarray:
    """Homogeneous transform of the joint's motion by ``value`` about/along its axis."""
    axis = np.asarray(joint.axis if joint.axis is not None else (1.0, 0.0, 0.0), dtype=float)
    axis = axis / np.linalg.norm(axis)
    out = np.eye(4)
    if joint.type == "prismatic":
        out[:3, 3] = axis * value
    else:
        out[:3, :3] = pin.exp3(axis * value)
    return out


def held_urdf(urdf: Path, text: str | None, values: Mapping[str, float]) -> str:
    """URDF text of ``urdf`` (or ``text``, with meshes resolved from ``urdf``) with each
    joint named in ``values`` fixed at its value (rad or m).

    Raises:
        ModelError: a name that is not a joint, a joint that is not revolute, continuous or
            prismatic, a value outside the joint's limits. The message names the joint.
    """
    robot = read_urdf(urdf, text, warn=False)
    joints = {joint.name: joint for joint in robot.joints}
    edited = []
    for joint in robot.joints:
        if joint.name not in values:
            edited.append(joint)
            continue
        value = float(values[joint.name])
        if joint.type not in HELD_JOINT_TYPES:
            raise ModelError(
                f"{urdf}: joint '{joint.name}' is {joint.type}; only "
                f"{', '.join(HELD_JOINT_TYPES)} joints can be held"
            )
        limits = _limits(joint)
        if limits is not None:
            lower, upper = limits
            if not lower - 1e-12 <= value <= upper + 1e-12:
                unit = "m" if joint.type == "prismatic" else "rad"
                raise ModelError(
                    f"{urdf}: joint '{joint.name}' held at {value:g} {unit}, outside its "
                    f"limits [{lower:g}, {upper:g}] {unit}"
                )
        origin = joint.origin if joint.origin is not None else np.eye(4)
        edited.append(
            replace(
                joint,
                type="fixed",
                origin=origin @ _motion(joint, value),
                axis=None,
                limit=None,
                dynamics=None,
                mimic=None,
                calibration=None,
                safety_controller=None,
            )
        )
    unknown = sorted(set(values) - set(joints))
    if unknown:
        raise ModelError(
            f"{urdf}: held joints {unknown} are not joints of the URDF "
            f"(joints: {', '.join(sorted(joints))})"
        )
    return urdf_text(replace(robot, joints=edited))

"""Prepare a URDF for flexible links: a 6-DOF elastic joint at each flexible link's tip.

For every flexible link L the deflection of its distal interface (the point where its
child joint, or the tip, is attached) must move everything downstream. The URDF is edited
(with yourdfpy) so that

    L ─ L__elastic (floating, at the distal interface, axes of L) ─ L__distal ─ children

The floating joint's six coordinates (translation, small rotation of the interface in L's
axes) are the Craig-Bampton boundary coordinates of L's distal node: Pinocchio then carries
the upstream deflection to every downstream body exactly — these are the paper's
compatibility matrices B_i. L keeps its URDF inertial, which is the rigid part of its FE
body's kinetic energy (the FE body is tuned to the same mass properties).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from flexmm.errors import ModelError
from flexmm.model.urdf_reader import read_urdf, urdf_text

if TYPE_CHECKING:  # imported on first use (`flexmm.model.urdf_reader`)
    import yourdfpy

__all__ = ["FlexibleInterface", "elastic_joint_name", "flexible_interface", "flexible_urdf"]


def elastic_joint_name(link: str) -> str:
    return f"{link}__elastic"


@dataclass(frozen=True)
class FlexibleInterface:
    """Geometry of one flexible link in its own (URDF link) frame.

    Attributes:
        link: URDF link name.
        parent_joint: the joint that moves the link (its proximal interface, at the origin).
        distal: position of the distal interface in the link frame, m.
        distal_children: joints re-attached after the elastic joint.
    """

    link: str
    parent_joint: str
    distal: np.ndarray
    distal_children: tuple[str, ...]


def flexible_interface(
    robot: yourdfpy.Robot, link: str, urdf: Path, tip_link: str
) -> FlexibleInterface:
    """The interface geometry of ``link`` as a flexible link of ``robot``, or a ModelError
    saying why it cannot be one (not moved by one actuated joint, more than one movable
    child, items away from its distal end, zero length, no inertial)."""
    parents = [j for j in robot.joints if j.child == link]
    if len(parents) != 1 or parents[0].type not in ("revolute", "continuous", "prismatic"):
        raise ModelError(f"{urdf}: flexible link '{link}' must be moved by one actuated joint")
    children = [j for j in robot.joints if j.parent == link]
    movable = [j for j in children if j.type != "fixed"]
    if len(movable) > 1:
        raise ModelError(
            f"{urdf}: flexible link '{link}' has {len(movable)} child joints "
            f"({', '.join(j.name for j in movable)}); a flexible link may carry one"
        )
    if movable:
        distal = np.asarray(movable[0].origin, dtype=float)[:3, 3]
    else:
        tips = [j for j in children if j.child == tip_link]
        if not tips:
            raise ModelError(
                f"{urdf}: flexible link '{link}' has no child joint and does not carry the tip "
                f"'{tip_link}': its distal interface is undefined"
            )
        distal = np.asarray(tips[0].origin, dtype=float)[:3, 3]
    if np.linalg.norm(distal) < 1e-6:
        raise ModelError(
            f"{urdf}: flexible link '{link}' has zero length (distal interface at its joint)"
        )
    at_tip: list[yourdfpy.Joint] = []
    elsewhere: list[yourdfpy.Joint] = []
    for j in children:
        pos = np.asarray(j.origin, dtype=float)[:3, 3]
        (at_tip if np.linalg.norm(pos - distal) < 1e-9 else elsewhere).append(j)
    if elsewhere:
        raise ModelError(
            f"{urdf}: flexible link '{link}' carries {', '.join(j.name for j in elsewhere)} "
            "away from its distal interface; attach items at the link's end"
        )
    if link != tip_link and robot.links and _inertial(robot, link) is None:
        raise ModelError(f"{urdf}: flexible link '{link}' has no <inertial>")
    return FlexibleInterface(link, parents[0].name, distal, tuple(j.name for j in at_tip))


def _inertial(robot: yourdfpy.URDF, link: str) -> yourdfpy.Inertial | None:
    for item in robot.links:
        if item.name == link:
            return item.inertial
    return None


def flexible_urdf(
    urdf: str | Path, links: tuple[str, ...], tip_link: str, text: str | None = None
) -> tuple[str, tuple[FlexibleInterface, ...]]:
    """The URDF text (of the file ``urdf``, or ``text``) with elastic joints for ``links``
    and each link's interface geometry."""
    urdf = Path(urdf)
    robot = read_urdf(urdf, text, warn=False)  # checked, with its warnings, when first read
    import yourdfpy  # imported by `read_urdf` on first use

    names = {link.name for link in robot.links}
    interfaces = []
    for link in links:
        if link not in names:
            raise ModelError(f"{urdf}: flexible link '{link}' is not a link of the URDF")
        interface = flexible_interface(robot, link, urdf, tip_link)
        interfaces.append(interface)
        shift = np.eye(4)
        shift[:3, 3] = interface.distal
        distal_link = f"{link}__distal"
        robot.links.append(yourdfpy.Link(name=distal_link))
        for joint in robot.joints:
            if joint.name in interface.distal_children:
                joint.parent = distal_link
                joint.origin = np.linalg.inv(shift) @ np.asarray(joint.origin, dtype=float)
        robot.joints.append(
            yourdfpy.Joint(
                name=elastic_joint_name(link),
                type="floating",
                parent=link,
                child=distal_link,
                origin=shift,
            )
        )
    return urdf_text(robot), tuple(interfaces)

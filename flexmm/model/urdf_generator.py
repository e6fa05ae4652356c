"""Write the URDF of an `ArmDescription` with yourdfpy.

Layout of the generated robot (all joints between consecutive links):

    vehicle (root) ─ joint1 ─ link1 ─ joint2 ─ link2 ─ ... ─ linkN ─ <tip>_joint (fixed) ─ <tip>
       └─ actuator_1 (fixed)     └─ actuator_2 (fixed) ...

URDF link i's frame is DH frame i-1 rotated by θ_i (the frame right after joint i); the
joint-independent factor Trans_z(d) Trans_x(a) Rot_x(α) of DH row i becomes the origin of
joint i+1 (or of the tip's fixed joint), so the chain of URDF transforms is exactly the
product of the DH matrices.

yourdfpy is imported where it is first used, not with this module (it imports trimesh and
networkx at its top: `flexmm.model.urdf_reader`).
"""

from __future__ import annotations

import functools
import os
from pathlib import Path
from typing import TYPE_CHECKING, cast

import numpy as np
from lxml import etree
from numpy.typing import ArrayLike

from flexmm.model.arm_description import ArmDescription, MassProperties
from flexmm.model.dh import dh_fixed_part
from flexmm.model.urdf_reader import load_yourdfpy

if TYPE_CHECKING:
    import yourdfpy

__all__ = ["arm_urdf_string", "write_arm_urdf"]

_COLOURS = {
    "grey": (0.6, 0.6, 0.65, 1.0),
    "orange": (0.95, 0.55, 0.1, 1.0),
    "blue": (0.2, 0.4, 0.8, 1.0),
}


@functools.cache
def _material(name: str) -> yourdfpy.Material:
    """The named material of `_COLOURS` (one object each, shared by every robot written)."""
    import yourdfpy  # on first use (module docstring)

    return yourdfpy.Material(name=name, color=yourdfpy.Color(rgba=np.array(_COLOURS[name])))


def _translation(xyz: ArrayLike) -> np.ndarray:
    out = np.eye(4)
    out[:3, 3] = xyz
    return out


def _rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    out = np.eye(4)
    out[:2, :2] = [[c, -s], [s, c]]
    return out


def _clean(matrix: np.ndarray) -> np.ndarray:
    """Round-off below 1e-12 set to zero so the file reads cleanly and stays stable."""
    out = np.array(matrix, dtype=float)
    out[np.abs(out) < 1e-12] = 0.0
    return out


def _inertial(props: MassProperties, frame_in_link: np.ndarray) -> yourdfpy.Inertial:
    """Inertial of a body given in a frame placed at ``frame_in_link`` of the URDF link."""
    import yourdfpy  # on first use (module docstring)

    origin = frame_in_link @ _translation(props.com)
    # Rounded to 12 decimals so that 2/5·m·r² prints as 0.08, not 0.08000000000000002.
    return yourdfpy.Inertial(
        origin=_clean(origin),
        mass=float(props.mass),
        inertia=np.round(_clean(props.inertia_matrix), 12),
    )


def _tube_visual(
    name: str,
    frame_in_link: np.ndarray,
    props: MassProperties,
    axis: ArrayLike,
    length: float,
    radius: float,
) -> yourdfpy.Visual:
    import yourdfpy  # on first use (module docstring)

    axis = np.asarray(axis, dtype=float)
    # A URDF cylinder lies along its own z axis: rotate z onto the tube axis.
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(z, axis)
    c = float(z @ axis)
    if np.linalg.norm(v) < 1e-12:
        rot = np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    else:
        vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
        rot = np.eye(3) + vx + vx @ vx / (1 + c)
    local = _translation(props.com)
    local[:3, :3] = rot
    return yourdfpy.Visual(
        name=f"{name}_tube",
        origin=_clean(frame_in_link @ local),
        geometry=yourdfpy.Geometry(cylinder=yourdfpy.Cylinder(radius=radius, length=length)),
        material=_material("grey"),
    )


def _sphere_visual(
    name: str, origin: np.ndarray, radius: float, material: yourdfpy.Material
) -> yourdfpy.Visual:
    import yourdfpy  # on first use (module docstring)

    return yourdfpy.Visual(
        name=f"{name}_shape",
        origin=_clean(origin),
        geometry=yourdfpy.Geometry(sphere=yourdfpy.Sphere(radius=radius)),
        material=material,
    )


def _build_robot(arm: ArmDescription) -> yourdfpy.Robot:
    import yourdfpy  # on first use (module docstring)

    n = len(arm.dh)
    # Placement of DH frame i inside URDF link i (link 0 = vehicle, arm base at the mount).
    dh_in_link = [_translation(arm.mount_xyz)] + [dh_fixed_part(row) for row in arm.dh]
    links = [
        yourdfpy.Link(
            name=arm.vehicle_name,
            inertial=_inertial(arm.vehicle, np.eye(4)),
            visuals=[
                yourdfpy.Visual(
                    name=f"{arm.vehicle_name}_box",
                    origin=np.eye(4),
                    geometry=yourdfpy.Geometry(box=yourdfpy.Box(size=np.array(arm.vehicle_size))),
                    material=_material("blue"),
                )
            ],
        )
    ]
    joints = []
    for i in range(n):
        row = arm.dh[i]
        links.append(
            yourdfpy.Link(
                name=arm.link_names[i],
                inertial=_inertial(arm.links[i], dh_in_link[i + 1]),
                visuals=[
                    _tube_visual(
                        arm.link_names[i],
                        dh_in_link[i + 1],
                        arm.links[i],
                        arm.link_axes[i],
                        arm.link_lengths[i],
                        arm.link_radius,
                    )
                ],
            )
        )
        parent = arm.vehicle_name if i == 0 else arm.link_names[i - 1]
        joints.append(
            yourdfpy.Joint(
                name=arm.joint_names[i],
                type="revolute",
                parent=parent,
                child=arm.link_names[i],
                origin=_clean(dh_in_link[i] @ _rot_z(row.theta_offset)),
                axis=np.array([0.0, 0.0, 1.0]),
                limit=yourdfpy.Limit(
                    effort=arm.effort_limit,
                    velocity=arm.velocity_limit,
                    lower=-arm.joint_limit,
                    upper=arm.joint_limit,
                ),
            )
        )
    owners = [arm.vehicle_name, *arm.link_names]
    for item in arm.attachments:
        place = dh_in_link[item.frame] @ _translation(item.properties.com)
        centred = MassProperties(item.properties.mass, (0.0, 0.0, 0.0), item.properties.inertia)
        links.append(
            yourdfpy.Link(
                name=item.name,
                inertial=_inertial(centred, np.eye(4)),
                visuals=[
                    _sphere_visual(item.name, np.eye(4), item.visual_radius, _material("orange"))
                ],
            )
        )
        joints.append(
            yourdfpy.Joint(
                name=f"{item.name}_joint",
                type="fixed",
                parent=owners[item.frame],
                child=item.name,
                origin=_clean(place),
            )
        )
    tip_origin = dh_in_link[arm.tip_frame] @ _translation(arm.tip_xyz)
    payload = next((a for a in arm.attachments if a.name == arm.tip_name), None)
    if payload is None:
        links.append(yourdfpy.Link(name=arm.tip_name))
        joints.append(
            yourdfpy.Joint(
                name=f"{arm.tip_name}_joint",
                type="fixed",
                parent=arm.link_names[arm.tip_frame - 1],
                child=arm.tip_name,
                origin=_clean(tip_origin),
            )
        )
    return yourdfpy.Robot(
        name=arm.name, links=links, joints=joints, materials=[_material(name) for name in _COLOURS]
    )


def arm_urdf_string(arm: ArmDescription) -> str:
    """The URDF text of ``arm`` (deterministic: the same description gives the same bytes)."""
    load_yourdfpy()  # on first use (module docstring)
    import yourdfpy

    urdf = yourdfpy.URDF(robot=_build_robot(arm), build_scene_graph=False, load_meshes=False)
    # yourdfpy's write_xml_string drops its keyword arguments; pretty-print the tree here.
    text = etree.tostring(
        urdf.write_xml(), pretty_print=True, xml_declaration=True, encoding="utf-8"
    ).decode()
    return cast(str, text if text.endswith("\n") else text + "\n")


def write_arm_urdf(arm: ArmDescription, path: str | os.PathLike[str]) -> Path:
    """Write the URDF of ``arm`` to ``path`` atomically; returns the path."""
    from flexmm.io import write_file_atomically

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = arm_urdf_string(arm).encode()
    return write_file_atomically(path, lambda stream: stream.write(text))

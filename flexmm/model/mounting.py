"""Put any URDF arm on a vehicle: the arm's file (a path, or an example-robot-data name),
a box-shaped vehicle body from the sidecar, one fixed joint between them — combined with
yourdfpy into one URDF whose root is the vehicle, in memory (`mounted_urdf` returns its
text; the spec keeps it as ``model.urdf_text``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from flexmm.errors import ModelError
from flexmm.model.urdf_reader import read_urdf, urdf_text

__all__ = ["VehicleBody", "arm_urdf_path", "mounted_urdf"]


@dataclass(frozen=True)
class VehicleBody:
    """The vehicle an arm is mounted on.

    Attributes:
        mass: kg; inertia: principal inertias about its centre of mass (its frame's axes),
            kg·m²; size: box drawn for it, m; mount_xyz, mount_rpy: placement of the arm's
            root link in the vehicle frame (origin at the vehicle's centre of mass), m, rad.
        name: URDF name of the vehicle link.
    """

    mass: float
    inertia: tuple[float, float, float]
    size: tuple[float, float, float]
    mount_xyz: tuple[float, float, float]
    mount_rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    name: str = "vehicle"


def arm_urdf_path(arm: str, base: Path) -> Path:
    """The URDF file of ``arm``: a path (relative to ``base``) or an example-robot-data
    robot name such as "ur5" or "panda"."""
    candidate = (base / arm).resolve()
    if candidate.is_file():
        return candidate
    try:
        from example_robot_data import robots_loader
    except ImportError as exc:  # pragma: no cover - a dependency of flexmm
        raise ModelError(f"arm '{arm}': not a file and example-robot-data is missing") from exc
    loaders = robots_loader.ROBOTS
    if arm not in loaders:
        raise ModelError(
            f"arm '{arm}': neither a URDF file under {base} nor an example-robot-data robot "
            f"(known: {', '.join(sorted(loaders))})"
        )
    loader = loaders[arm]
    # example-robot-data's table maps "ur3" to its UR5 loader: the loader class named after
    # the robot, when there is one, is the robot's own
    named = {c.__name__.lower(): c for c in vars(robots_loader).values() if isinstance(c, type)}
    own = named.get(arm.replace("_", "").lower() + "loader")
    if own is not None and issubclass(own, robots_loader.RobotLoader):
        loader = own
    path = Path(loader().df_path).resolve()
    if path.suffix != ".urdf" or not path.is_file():
        raise ModelError(f"arm '{arm}': example-robot-data gives {path}, not a URDF file")
    return path


def _origin(xyz: ArrayLike, rpy: ArrayLike) -> np.ndarray:
    cr, cp, cy = np.cos(rpy)
    sr, sp, sy = np.sin(rpy)
    out = np.eye(4)
    out[:3, :3] = [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
    out[:3, 3] = xyz
    return out


def mounted_urdf(arm_urdf: Path, vehicle: VehicleBody) -> str:
    """URDF text of the arm of ``arm_urdf`` fixed on ``vehicle`` (the new root link)."""
    robot = read_urdf(arm_urdf)
    import yourdfpy  # imported by `read_urdf` on first use

    names = {link.name for link in robot.links}
    roots = sorted(names - {joint.child for joint in robot.joints})
    if len(roots) != 1:
        raise ModelError(f"{arm_urdf}: expected one root link, found {roots}")
    if vehicle.name in names:
        raise ModelError(f"{arm_urdf}: already has a link named '{vehicle.name}' (the vehicle)")
    ixx, iyy, izz = vehicle.inertia
    body = yourdfpy.Link(
        name=vehicle.name,
        inertial=yourdfpy.Inertial(
            origin=np.eye(4),
            mass=float(vehicle.mass),
            inertia=np.diag([ixx, iyy, izz]).astype(float),
        ),
        visuals=[
            yourdfpy.Visual(
                name=f"{vehicle.name}_box",
                origin=np.eye(4),
                geometry=yourdfpy.Geometry(box=yourdfpy.Box(size=np.array(vehicle.size, float))),
                material=yourdfpy.Material(
                    name="vehicle_blue", color=yourdfpy.Color(rgba=np.array([0.2, 0.4, 0.8, 1]))
                ),
            )
        ],
    )
    mount = yourdfpy.Joint(
        name=f"{vehicle.name}_mount",
        type="fixed",
        parent=vehicle.name,
        child=roots[0],
        origin=_origin(vehicle.mount_xyz, vehicle.mount_rpy),
    )
    combined = yourdfpy.Robot(
        name=f"{robot.name}_on_{vehicle.name}",
        links=[body, *robot.links],
        joints=[mount, *robot.joints],
        materials=list(robot.materials),
    )
    return urdf_text(combined)

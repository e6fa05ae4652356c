"""A serial arm on a vehicle described in code: DH table plus mass properties.

This is the single source of truth for the paper's robot; `flexmm.model.urdf_generator`
turns it into a URDF (vehicle as the root link, the arm mounted on it, a payload frame at
the tip) so the rest of flexmm sees an ordinary URDF.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from flexmm.errors import ModelError
from flexmm.model.dh import DHRow

__all__ = ["ArmDescription", "Attachment", "MassProperties", "solid_sphere"]


@dataclass(frozen=True)
class MassProperties:
    """Mass, centre of mass and inertia of a rigid body.

    Attributes:
        mass: kg.
        com: centre of mass in the owning frame, m.
        inertia: 3x3 inertia tensor about the centre of mass, axes of the owning frame, kg·m².
    """

    mass: float
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: tuple[tuple[float, float, float], ...] = ((0.0, 0, 0), (0, 0.0, 0), (0, 0, 0.0))

    def __post_init__(self) -> None:
        if not (np.isfinite(self.mass) and self.mass > 0.0):
            raise ModelError(f"mass must be positive and finite, got {self.mass!r}")
        inertia = np.asarray(self.inertia, dtype=float)
        if inertia.shape != (3, 3) or not np.all(np.isfinite(inertia)):
            raise ModelError(f"inertia must be a finite 3x3 matrix, got {self.inertia!r}")
        if not np.allclose(inertia, inertia.T, atol=1e-12):
            raise ModelError(f"inertia must be symmetric, got {self.inertia!r}")
        eig = np.linalg.eigvalsh(inertia)
        if eig.min() < -1e-12:
            raise ModelError(f"inertia must be positive semi-definite, eigenvalues {eig}")

    @property
    def inertia_matrix(self) -> np.ndarray:
        return np.array(self.inertia, dtype=float)

    @classmethod
    def principal(
        cls, mass: float, ixx: float, iyy: float, izz: float, com: Iterable[float] = (0.0, 0.0, 0.0)
    ) -> MassProperties:
        """Body whose principal axes are the owning frame's axes."""
        centre = cast("tuple[float, float, float]", tuple(float(c) for c in com))
        return cls(mass, centre, ((ixx, 0, 0), (0, iyy, 0), (0, 0, izz)))


def solid_sphere(
    mass: float, radius: float, com: Iterable[float] = (0.0, 0.0, 0.0)
) -> MassProperties:
    """Solid sphere: I = 2/5 m r² about every axis through its centre."""
    i = 0.4 * mass * radius**2
    return MassProperties.principal(mass, i, i, i, com)


@dataclass(frozen=True)
class Attachment:
    """A rigid item (actuator, payload) fixed to a frame of the arm.

    Attributes:
        name: URDF link name of the item.
        frame: 0 for the arm's base (mount) frame on the vehicle, i for DH frame i.
        properties: mass properties; ``com`` is the item's centre in that frame, m.
        visual_radius: radius of the sphere drawn for it, m.
    """

    name: str
    frame: int
    properties: MassProperties
    visual_radius: float = 0.1


@dataclass(frozen=True)
class ArmDescription:
    """A serial arm of revolute joints mounted on a rigid vehicle.

    Attributes:
        name: robot name.
        dh: DH rows, one per joint (standard convention, see `flexmm.model.dh`).
        joint_names: URDF joint names, one per row.
        link_names: URDF link names, one per row (link i is moved by joint i).
        links: mass properties of link i, in DH frame i.
        link_lengths: length drawn and meshed for each link, m.
        link_radius: outer radius of the link tubes, m.
        link_axes: unit vector of each link's tube axis in DH frame i, pointing from the
            joint towards the distal end is ``-axis`` … the tube spans from
            ``com - axis L/2`` to ``com + axis L/2``.
        attachments: actuators and payload.
        vehicle_name: URDF name of the root link.
        vehicle: vehicle mass properties in the vehicle frame (origin at its centre of mass).
        vehicle_size: box size drawn for the vehicle, m.
        mount_xyz: position of the arm's base frame (joint 1) in the vehicle frame, m.
        tip_name: name of the payload (tip) link/frame.
        tip_frame: DH frame the tip is fixed to; tip_xyz: its position in that frame, m.
        joint_limit: ± limit of every joint, rad; effort_limit N·m; velocity_limit rad/s.
    """

    name: str
    dh: tuple[DHRow, ...]
    joint_names: tuple[str, ...]
    link_names: tuple[str, ...]
    links: tuple[MassProperties, ...]
    link_lengths: tuple[float, ...]
    link_radius: float
    link_axes: tuple[tuple[float, float, float], ...]
    attachments: tuple[Attachment, ...]
    vehicle_name: str
    vehicle: MassProperties
    vehicle_size: tuple[float, float, float]
    mount_xyz: tuple[float, float, float]
    tip_name: str
    tip_frame: int
    tip_xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    joint_limit: float = np.pi
    effort_limit: float = 5000.0
    velocity_limit: float = 3.0
    notes: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        n = len(self.dh)
        for name in ("joint_names", "link_names", "links", "link_lengths", "link_axes"):
            if len(getattr(self, name)) != n:
                raise ModelError(
                    f"arm '{self.name}': '{name}' has {len(getattr(self, name))} entries, "
                    f"expected one per DH row ({n})"
                )
        for item in self.attachments:
            if not 0 <= item.frame <= n:
                raise ModelError(
                    f"arm '{self.name}': attachment '{item.name}' on frame {item.frame}, "
                    f"expected 0..{n}"
                )
        if not 1 <= self.tip_frame <= n:
            raise ModelError(f"arm '{self.name}': tip frame {self.tip_frame}, expected 1..{n}")
        if min(self.link_lengths) <= 0 or self.link_radius <= 0:
            raise ModelError(f"arm '{self.name}': link lengths and radius must be positive")

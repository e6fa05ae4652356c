"""Layout of the perturbation coordinates q of ``M q'' + C q' + K q = F``."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["VEHICLE_NAMES", "CoordinateLayout"]

VEHICLE_NAMES = ("vehicle_x", "vehicle_y", "vehicle_z", "vehicle_rx", "vehicle_ry", "vehicle_rz")


@dataclass(frozen=True)
class CoordinateLayout:
    """Names and roles of the perturbation coordinates.

    The vehicle's six (translations along and rotations about its own axes, m and rad)
    come first when the suspension is not locked, then the Pinocchio velocity coordinates of
    the arm (joint deviations from the command, rad, and the elastic joints of flexible
    links), then the modal coordinates of the flexible links.

    Attributes:
        names: one name per coordinate.
        vehicle: indices of the vehicle's six coordinates (empty when locked).
        joints: indices of the joint deviations, in arm-joint order.
        elastic: indices of the elastic coordinates (boundary and modal).
    """

    names: tuple[str, ...]
    vehicle: np.ndarray
    joints: np.ndarray
    elastic: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))

    @property
    def size(self) -> int:
        return len(self.names)

    @classmethod
    def rigid(cls, joint_names: tuple[str, ...], locked: bool) -> CoordinateLayout:
        vehicle = () if locked else VEHICLE_NAMES
        names = tuple(vehicle) + tuple(joint_names)
        nv = len(vehicle)
        return cls(names, np.arange(nv), np.arange(nv, nv + len(joint_names)))

    def index(self, name: str) -> int:
        return self.names.index(name)

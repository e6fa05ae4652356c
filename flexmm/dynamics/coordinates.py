"""Layout of the perturbation coordinates q of ``M q'' + C q' + K q = F``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["CoordinateLayout"]

VEHICLE_NAMES = ("vehicle_x", "vehicle_y", "vehicle_z", "vehicle_rx", "vehicle_ry", "vehicle_rz")


@dataclass(frozen=True)
class CoordinateLayout:
    """Names and roles of the perturbation coordinates.

    The vehicle's six (translations along and rotations about its own axes, m and rad)
    come first when the suspension is not locked, then the joint-angle deviations from the
    command (rad), then any elastic coordinates.

    Attributes:
        names: one name per coordinate.
        vehicle: indices of the vehicle's six coordinates (empty when locked).
        joints: indices of the joint deviations, in arm-joint order.
    """

    names: tuple[str, ...]
    vehicle: np.ndarray
    joints: np.ndarray

    @property
    def size(self) -> int:
        return len(self.names)

    @classmethod
    def rigid(cls, joint_names: tuple[str, ...], locked: bool) -> CoordinateLayout:
        vehicle = () if locked else VEHICLE_NAMES
        names = tuple(vehicle) + tuple(joint_names)
        nv = len(vehicle)
        return cls(names, np.arange(nv), np.arange(nv, nv + len(joint_names)))

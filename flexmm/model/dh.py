"""Denavit-Hartenberg description of a serial arm (standard, distal convention).

The homogeneous transform of row i is (Craig 2005, eq. 3.6, standard/distal form)

    T_i(θ) = Rot_z(θ + θ_offset) · Trans_z(d) · Trans_x(a) · Rot_x(α)

so that the frame of link i sits at the distal end of link i, with z_i along the axis of
joint i+1. The paper writes the nominal motion of every body with these 4x4 matrices; flexmm
generates a URDF from the same table so that DH and URDF stay one source of truth.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np

from flexmm.errors import ModelError

__all__ = ["DHRow", "dh_chain", "dh_fixed_part", "dh_transform"]


@dataclass(frozen=True)
class DHRow:
    """One row of a standard DH table.

    Attributes:
        d: offset along the previous z axis, m.
        a: length along the new x axis, m.
        alpha: twist about the new x axis, rad.
        theta_offset: constant added to the joint angle, rad.
    """

    d: float
    a: float
    alpha: float
    theta_offset: float = 0.0

    def __post_init__(self) -> None:
        for name in ("d", "a", "alpha", "theta_offset"):
            value = getattr(self, name)
            if not np.isfinite(value):
                raise ModelError(f"DH row: '{name}' must be finite, got {value!r}")


def _rot_z(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def dh_fixed_part(row: DHRow) -> np.ndarray:
    """The joint-independent factor Trans_z(d) · Trans_x(a) · Rot_x(α) of a DH row (4x4)."""
    c, s = np.cos(row.alpha), np.sin(row.alpha)
    return np.array(
        [[1.0, 0, 0, row.a], [0, c, -s, 0], [0, s, c, row.d], [0, 0, 0, 1.0]],
    )


def dh_transform(row: DHRow, theta: float) -> np.ndarray:
    """T_i(θ) of one DH row, a 4x4 homogeneous transform from frame i-1 to frame i."""
    return cast(np.ndarray, _rot_z(theta + row.theta_offset) @ dh_fixed_part(row))


def dh_chain(rows: Sequence[DHRow], thetas: Sequence[float]) -> list[np.ndarray]:
    """Placements of frames 1..n in frame 0: [T_1, T_1 T_2, ..., T_1 ⋯ T_n]."""
    if len(rows) != len(thetas):
        raise ModelError(f"DH chain: {len(rows)} rows but {len(thetas)} joint angles")
    out = []
    placement = np.eye(4)
    for row, theta in zip(rows, thetas, strict=False):
        placement = placement @ dh_transform(row, theta)
        out.append(placement)
    return out

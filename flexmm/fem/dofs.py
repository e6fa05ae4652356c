"""Degrees of freedom of an FE node: three translations then three small rotations.

Every node of every element and body carries six DOFs in the order `DOF_NAMES`,
translations in metres, rotations in radians, along the axes of the body frame.
"""

from __future__ import annotations

from flexmm.errors import ModelError

__all__ = ["DOFS_PER_NODE", "DOF_NAMES", "dof_offset"]

DOF_NAMES: tuple[str, ...] = ("ux", "uy", "uz", "rx", "ry", "rz")
DOFS_PER_NODE = 6


def dof_offset(name: str) -> int:
    """Position (0..5) of the DOF called ``name`` inside a node's block."""
    try:
        return DOF_NAMES.index(name)
    except ValueError:
        raise ModelError(f"unknown DOF name {name!r}: expected one of {DOF_NAMES}") from None

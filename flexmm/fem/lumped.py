"""Lumped mass with a full inertia tensor about its own centre, offset from its node.

A rigid item of mass m, inertia I_c about its centre, centre at r from the node (body
frame).  Its velocity is v + ω × r = v − [r]× ω, so the kinetic energy
½ m |v − [r]× ω|² + ½ ωᵀ I_c ω gives the 6x6 nodal mass matrix
M = [[m I, −m [r]×], [m [r]×, I_c − m [r]× [r]×]] (Craig & Kurdila, "Fundamentals of
Structural Dynamics", 2nd ed., Wiley 2006).  Units: kg, kg·m², m.
"""

from __future__ import annotations

from collections.abc import Hashable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from flexmm.errors import ModelError
from flexmm.fem.dofs import DOF_NAMES, DOFS_PER_NODE
from flexmm.fem.rigid_body import skew
from flexmm.fem.validation import (
    require_finite,
    require_finite_vector,
    require_symmetric_matrix,
)

__all__ = ["LumpedMass", "lumped_mass_matrix"]


@dataclass(frozen=True, eq=False)
class LumpedMass:
    """Rigid mass attached to one node.

    Attributes:
        node: label of the node it is attached to.
        mass: m, kg.
        inertia: 3x3 inertia about the item's own centre, body axes, kg·m² (default 0).
        offset: centre of the item relative to the node, body frame, m (default 0).
        correction: ``True`` for a mass-property tuning correction, which may be
            non-physical (negative mass or inertia); a physical item (the default) must have
            m ≥ 0 and principal moments satisfying the triangle inequality.
    """

    dof_names: ClassVar[tuple[str, ...]] = DOF_NAMES
    dofs_per_node: ClassVar[int] = DOFS_PER_NODE

    node: Hashable
    mass: float
    inertia: ArrayLike = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    offset: ArrayLike = (0.0, 0.0, 0.0)
    correction: bool = False

    def __post_init__(self) -> None:
        label = f"lumped mass at node {self.node!r}"
        mass = require_finite(self.mass, f"{label} mass", "kg")
        inertia = require_symmetric_matrix(self.inertia, 3, f"{label} inertia")
        offset = require_finite_vector(self.offset, 3, f"{label} offset", "m")
        if not self.correction:
            if mass < 0.0:
                raise ModelError(f"{label} mass must be >= 0 kg, got {mass!r}")
            moments = np.linalg.eigvalsh(inertia)
            tolerance = 1e-12 * max(float(moments.max()), 0.0)
            if moments.min() < -tolerance or moments[0] + moments[1] < moments[2] - tolerance:
                raise ModelError(
                    f"{label} inertia has principal moments {moments.tolist()} kg·m²: a rigid "
                    "body needs them >= 0 with I1 + I2 >= I3 (pass correction=True for a "
                    "tuning correction)"
                )
        inertia.setflags(write=False)
        offset.setflags(write=False)
        object.__setattr__(self, "mass", mass)
        object.__setattr__(self, "inertia", inertia)
        object.__setattr__(self, "offset", offset)

    def mass_matrix(self) -> np.ndarray:
        """6x6 mass matrix at the node, body frame (see module docstring)."""
        return lumped_mass_matrix(self.mass, self.inertia, self.offset)


def lumped_mass_matrix(mass: float, inertia: ArrayLike, offset: ArrayLike) -> np.ndarray:
    """[[m I, −m [r]×], [m [r]×, I_c − m [r]× [r]×]] for a rigid item at offset r (m)."""
    r = skew(offset)
    matrix = np.zeros((6, 6))
    matrix[:3, :3] = mass * np.eye(3)
    matrix[:3, 3:] = -mass * r
    matrix[3:, :3] = mass * r
    matrix[3:, 3:] = np.asarray(inertia, dtype=float) - mass * r @ r
    return matrix

"""Mass properties (mass, centre of mass, inertia about it) of an FE body from its mass matrix.

With Φ_rb the rigid-body modes about the body-frame origin (translations x, y, z, rotations
about x, y, z), M_rigid = Φ_rbᵀ M Φ_rb = [[m I, −m [c]×], [m [c]×, I_o]] and
I_c = I_o + m [c]× [c]× (parallel-axis theorem); Craig & Kurdila, "Fundamentals of Structural
Dynamics", 2nd ed., Wiley 2006.  Units: kg, m, kg·m², body frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from flexmm.errors import ModelError
from flexmm.fem.rigid_body import skew, unskew
from flexmm.fem.validation import require_finite_vector, require_symmetric_matrix

__all__ = ["MassProperties", "mass_properties_from_matrix", "mass_properties_from_rigid_mass"]


@dataclass(frozen=True, eq=False)
class MassProperties:
    """Rigid-body mass properties in the body frame.

    Attributes:
        mass: kg.
        center_of_mass: m, body frame.
        inertia: 3x3 inertia tensor about the centre of mass, body axes, kg·m².
    """

    mass: float
    center_of_mass: np.ndarray
    inertia: np.ndarray

    def __post_init__(self) -> None:
        mass = float(self.mass)
        if not (np.isfinite(mass) and mass > 0.0):
            raise ModelError(f"mass must be positive and finite, got {self.mass!r} kg")
        com = require_finite_vector(self.center_of_mass, 3, "center_of_mass", "m")
        inertia = require_symmetric_matrix(self.inertia, 3, "inertia about the centre of mass")
        com.setflags(write=False)
        inertia.setflags(write=False)
        object.__setattr__(self, "mass", mass)
        object.__setattr__(self, "center_of_mass", com)
        object.__setattr__(self, "inertia", inertia)

    @classmethod
    def principal(
        cls,
        mass: float,
        ixx: float,
        iyy: float,
        izz: float,
        center_of_mass: ArrayLike = (0.0, 0.0, 0.0),
    ) -> MassProperties:
        """Body whose principal axes are the body-frame axes (kg, kg·m², m)."""
        return cls(mass, np.asarray(center_of_mass, dtype=float), np.diag([ixx, iyy, izz]))

    def inertia_about(self, point: ArrayLike) -> np.ndarray:
        """Inertia about ``point`` (body frame, m): I_c + m (|d|² I − d dᵀ), d = c − point."""
        d = self.center_of_mass - np.asarray(point, dtype=float)
        return self.inertia + self.mass * (d @ d * np.eye(3) - np.outer(d, d))

    def rigid_mass_matrix(self, origin: ArrayLike = (0.0, 0.0, 0.0)) -> np.ndarray:
        """6x6 rigid-body mass matrix for translations and rotations about ``origin``."""
        c = skew(self.center_of_mass - np.asarray(origin, dtype=float))
        matrix = np.zeros((6, 6))
        matrix[:3, :3] = self.mass * np.eye(3)
        matrix[:3, 3:] = -self.mass * c
        matrix[3:, :3] = self.mass * c
        matrix[3:, 3:] = self.inertia - self.mass * c @ c
        return matrix


def mass_properties_from_rigid_mass(rigid_mass: ArrayLike) -> MassProperties:
    """Mass properties from a 6x6 rigid-body mass matrix about the body-frame origin."""
    matrix = np.asarray(rigid_mass, dtype=float)
    mass = float(np.trace(matrix[:3, :3]) / 3.0)
    if not (np.isfinite(mass) and mass > 0.0):
        raise ModelError(f"body mass must be positive, got {mass!r} kg: the body has no mass")
    com = unskew(matrix[3:, :3]) / mass
    c = skew(com)
    inertia = matrix[3:, 3:] + mass * c @ c
    return MassProperties(mass, com, 0.5 * (inertia + inertia.T))


def mass_properties_from_matrix(mass_matrix, rigid_modes: np.ndarray) -> MassProperties:
    """Mass properties from a mass matrix and its rigid-body modes about the origin.

    ``rigid_modes`` (n, 6) must be the motions of the model's coordinates under unit
    translations and rotations about the body-frame origin; M_rigid = Φᵀ M Φ.
    """
    rigid_mass = rigid_modes.T @ (mass_matrix @ rigid_modes)
    return mass_properties_from_rigid_mass(0.5 * (rigid_mass + rigid_mass.T))

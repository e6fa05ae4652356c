"""Six-DOF spring and dashpot between two nodes, e.g. a joint shaft or a bearing.

The spring acts at a point p (default: midway between its nodes).  Each node's small motion
is carried rigidly to p, u(p) = u + θ × (p − x), and the spring resists the relative motion
δ = (u_b(p) − u_a(p), θ_b − θ_a) expressed in its own axes: f = k δ_local, energy ½ δᵀ k δ.
This keeps the six rigid-body motions free of strain even for non-coincident nodes (the
rigid-link transformation of Cook, Malkus, Plesha & Witt, "Concepts and Applications of
Finite Element Analysis", 4th ed., Wiley 2002).  Units: N/m and N·m/rad (stiffness),
N·s/m and N·m·s/rad (damping).
"""

from __future__ import annotations

from collections.abc import Hashable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from flexmm.errors import ModelError
from flexmm.fem.dofs import DOF_NAMES, DOFS_PER_NODE
from flexmm.fem.rigid_body import rigid_transport
from flexmm.fem.validation import require_finite_vector, require_symmetric_matrix

__all__ = ["Spring", "spring_matrix"]


@dataclass(frozen=True, eq=False)
class Spring:
    """Spring-dashpot between two nodes of an FE body.

    Attributes:
        nodes: labels of node a and node b.
        stiffness: 6 diagonal values or a symmetric positive semi-definite 6x6 matrix in the
            spring axes, DOF order ``ux, uy, uz, rx, ry, rz`` (N/m, N·m/rad).
        damping: the same for the dashpot (N·s/m, N·m·s/rad); ``None`` for none.
        axes: 3x3 matrix whose rows are the spring's x, y, z axes in the body frame
            (``None``: the body axes).
        location: point p where the spring acts, body frame (m); ``None``: the midpoint.
    """

    dof_names: ClassVar[tuple[str, ...]] = DOF_NAMES
    dofs_per_node: ClassVar[int] = DOFS_PER_NODE

    nodes: tuple[Hashable, Hashable]
    stiffness: ArrayLike
    damping: ArrayLike | None = None
    axes: ArrayLike | None = None
    location: ArrayLike | None = None

    def __post_init__(self) -> None:
        if not (isinstance(self.nodes, tuple | list) and len(self.nodes) == 2):
            raise ModelError(f"spring nodes must be two node labels, got {self.nodes!r}")
        object.__setattr__(self, "nodes", tuple(self.nodes))
        if self.nodes[0] == self.nodes[1]:
            raise ModelError(f"spring {self.nodes!r} connects node {self.nodes[0]!r} to itself")
        label = f"spring {self.nodes!r}"
        object.__setattr__(self, "stiffness", _spring_matrix(self.stiffness, f"{label} stiffness"))
        if self.damping is None:
            object.__setattr__(self, "damping", _frozen(np.zeros((6, 6))))
        else:
            object.__setattr__(self, "damping", _spring_matrix(self.damping, f"{label} damping"))
        axes = np.eye(3) if self.axes is None else np.asarray(self.axes, dtype=float)
        if (
            axes.shape != (3, 3)
            or not np.all(np.isfinite(axes))
            or np.abs(axes @ axes.T - np.eye(3)).max() > 1e-9
            or np.linalg.det(axes) < 0.0
        ):
            raise ModelError(
                f"{label} axes must be a rotation matrix (orthonormal rows, determinant +1), "
                f"got {np.asarray(self.axes).tolist()!r}"
            )
        object.__setattr__(self, "axes", _frozen(axes))
        if self.location is not None:
            location = require_finite_vector(self.location, 3, f"{label} location", "m")
            object.__setattr__(self, "location", _frozen(location))

    @property
    def connects(self) -> bool:
        """True when the spring has some stiffness, i.e. it ties its two nodes together."""
        return bool(np.any(self.stiffness))

    def stiffness_matrix(self, start: ArrayLike, end: ArrayLike) -> np.ndarray:
        """12x12 body-frame stiffness for node positions ``start``, ``end`` (m)."""
        return spring_matrix(self.stiffness, start, end, self.axes, self.location)

    def damping_matrix(self, start: ArrayLike, end: ArrayLike) -> np.ndarray:
        """12x12 body-frame damping for node positions ``start``, ``end`` (m)."""
        assert self.damping is not None  # __post_init__ sets zeros for "no dashpot"
        return spring_matrix(self.damping, start, end, self.axes, self.location)


def spring_matrix(
    local: ArrayLike,
    start: ArrayLike,
    end: ArrayLike,
    axes: ArrayLike | None = None,
    location: ArrayLike | None = None,
) -> np.ndarray:
    """Body-frame 12x12 matrix Bᵀ Λᵀ k Λ B of a 6x6 spring matrix ``local`` (spring axes).

    B = [−S(p − x_a), S(p − x_b)] carries nodal motions to the point p, S(r) = [[I, −[r]×],
    [0, I]]; Λ = diag(axes, axes) turns body-frame motion into spring axes.
    """
    x_a = np.asarray(start, dtype=float)
    x_b = np.asarray(end, dtype=float)
    point = 0.5 * (x_a + x_b) if location is None else np.asarray(location, dtype=float)
    rotation = np.eye(3) if axes is None else np.asarray(axes, dtype=float)
    to_local = np.zeros((6, 6))
    to_local[:3, :3] = rotation
    to_local[3:, 3:] = rotation
    relative = np.hstack([-rigid_transport(point - x_a), rigid_transport(point - x_b)])
    strain = to_local @ relative
    return strain.T @ np.asarray(local, dtype=float) @ strain


def _spring_matrix(value: ArrayLike, quantity: str) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.shape == (6,):
        require_finite_vector(array, 6, quantity)
        array = np.diag(array)
    matrix = require_symmetric_matrix(array, 6, quantity)
    eigenvalues = np.linalg.eigvalsh(matrix)
    if np.any(np.diag(matrix) < 0.0) or eigenvalues.min() < -1e-12 * max(eigenvalues.max(), 0.0):
        raise ModelError(
            f"{quantity} must be positive semi-definite (a passive element), "
            f"got eigenvalues {eigenvalues.tolist()}"
        )
    return _frozen(matrix)


def _frozen(array: np.ndarray) -> np.ndarray:
    array = np.array(array, dtype=float)
    array.setflags(write=False)
    return array

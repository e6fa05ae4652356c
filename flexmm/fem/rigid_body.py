"""Rigid-body kinematics of FE nodes: skew matrices, transport of small motions, rigid modes.

A small rigid motion (translation t of the reference point, rotation θ) moves a point at
position x by u = t + θ × (x − o) = t − [x − o]× θ and rotates it by θ.  Vectors are in the
body frame, metres and radians.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from flexmm.fem.dofs import DOFS_PER_NODE

__all__ = ["rigid_body_modes", "rigid_transport", "skew", "unskew"]


def skew(vector: ArrayLike) -> np.ndarray:
    """Cross-product matrix [v]× with [v]× w = v × w (works on stacks ``(..., 3)``)."""
    v = np.asarray(vector, dtype=float)
    out = np.zeros((*v.shape[:-1], 3, 3))
    out[..., 0, 1] = -v[..., 2]
    out[..., 0, 2] = v[..., 1]
    out[..., 1, 0] = v[..., 2]
    out[..., 1, 2] = -v[..., 0]
    out[..., 2, 0] = -v[..., 1]
    out[..., 2, 1] = v[..., 0]
    return out


def unskew(matrix: ArrayLike) -> np.ndarray:
    """Vector of the skew-symmetric part of a 3x3 matrix (inverse of `skew`)."""
    s = np.asarray(matrix, dtype=float)
    a = 0.5 * (s - s.T)
    return np.array([a[2, 1], a[0, 2], a[1, 0]])


def rigid_transport(offset: ArrayLike) -> np.ndarray:
    """6x6 map from a node's (u, θ) to the motion of a point rigidly attached at ``offset``.

    [[I, −[r]×], [0, I]]: the point moves by u + θ × r and rotates by θ.
    """
    transport = np.eye(6)
    transport[:3, 3:] = -skew(offset)
    return transport


def rigid_body_modes(positions: ArrayLike, origin: ArrayLike = (0.0, 0.0, 0.0)) -> np.ndarray:
    """Rigid-body mode matrix Φ_rb, shape ``(6 n, 6)``, of nodes at ``positions`` ``(n, 3)``.

    Columns are unit translations along x, y, z then unit rotations about x, y, z through
    ``origin`` (body frame, metres).
    """
    x = np.asarray(positions, dtype=float).reshape(-1, 3) - np.asarray(origin, dtype=float)
    n = x.shape[0]
    modes = np.zeros((n, DOFS_PER_NODE, 6))
    modes[:, :3, :3] = np.eye(3)
    modes[:, 3:, 3:] = np.eye(3)
    modes[:, :3, 3:] = -skew(x)
    return modes.reshape(n * DOFS_PER_NODE, 6)

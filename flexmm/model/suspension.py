"""Vehicle suspension: the wrench the ground exerts on the vehicle through its springs.

Two force laws, both written for the floating-base coordinates of `flexmm.model.robot`
(vehicle pose M = (R, p) relative to its unloaded reference pose, twist in the vehicle
frame), both returning the generalised force on those six coordinates (force then moment,
in the vehicle frame):

* corner springs (``corners`` given): at each corner point r_c (vehicle frame) a linear
  spring with stiffness diag(kx, ky, kz) in the *world* axes acts on the corner's world
  displacement d_c = p + R r_c − r_c. The force keeps its world direction when the vehicle
  tilts (a tyre's contact force stays normal to the ground), so the spring preload produces
  the restoring part of the tilt stiffness exactly as the real vehicle does.
* explicit 6x6 matrices: a wrench −K ξ on ξ = log₆(M) (translation, rotation in the vehicle
  frame).

Damping in both: −C V with V the vehicle twist in its own frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, cast

import numpy as np
import pinocchio as pin

from flexmm.spatial import skew, skew_many

__all__ = ["Suspension", "SuspensionForce"]


class SuspensionForce(Protocol):
    """What the equilibrium and the nonlinear reference need of a suspension: its wrench
    and tangent stiffness (a `Suspension` or a `NonlinearCorners` drop-in)."""

    def wrench(self, placement: pin.SE3, twist: np.ndarray) -> np.ndarray: ...

    def stiffness_at(self, placement: pin.SE3) -> np.ndarray: ...


@dataclass(frozen=True)
class Suspension:
    """A linear suspension between the vehicle and the ground.

    Attributes:
        damping: 6x6 damping on the vehicle twist (vehicle frame), N·s/m, N·m·s/rad.
        corners: (n, 3) spring points in the vehicle frame, m (None for the matrix law).
        corner_stiffness: (3,) kx, ky, kz of every corner spring, world axes, N/m.
        stiffness: 6x6 for the matrix law (None for corners), N/m, N·m/rad.
    """

    damping: np.ndarray
    corners: np.ndarray | None = None
    corner_stiffness: np.ndarray | None = None
    stiffness: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name in ("damping", "corners", "corner_stiffness", "stiffness"):
            value = getattr(self, name)
            if value is not None:
                value = np.array(value, dtype=float)
                value.setflags(write=False)
                object.__setattr__(self, name, value)

    def wrench(self, placement: pin.SE3, twist: np.ndarray) -> np.ndarray:
        """Generalised force on the vehicle coordinates (force, moment; vehicle frame)."""
        return cast(
            np.ndarray,
            self.wrench_many(
                placement.rotation[None],
                placement.translation[None],
                np.asarray(twist, dtype=float)[None],
            )[0],
        )

    def wrench_many(
        self, rotations: np.ndarray, positions: np.ndarray, twists: np.ndarray
    ) -> np.ndarray:
        """`wrench` for a stack of poses (N, 3, 3), (N, 3) and twists (N, 6) -> (N, 6)."""
        out = -twists @ self.damping.T
        if self.corners is None:
            xi = np.array(
                [pin.log6(pin.SE3(r, p)).vector for r, p in zip(rotations, positions, strict=True)]
            )
            return cast(np.ndarray, out - xi @ self._matrix_stiffness.T)
        f_local = self._corner_forces(rotations, positions)  # (N, corners, 3)
        out[:, :3] += f_local.sum(axis=1)
        out[:, 3:] += np.einsum("cij,ncj->ni", self._corner_skews, f_local)
        return cast(np.ndarray, out)

    def _corner_forces(self, rotations: np.ndarray, positions: np.ndarray) -> np.ndarray:
        """Spring forces at the corners, vehicle axes: (N, corners, 3)."""
        corners, stiffness = self._corner_springs
        moved = positions[:, None, :] + np.einsum("nij,cj->nci", rotations, corners) - corners
        forces: np.ndarray = np.einsum("nji,ncj->nci", rotations, -stiffness * moved)
        return forces

    @property
    def _corner_springs(self) -> tuple[np.ndarray, np.ndarray]:
        """(corners, corner_stiffness) of the corner law."""
        assert self.corners is not None and self.corner_stiffness is not None  # corner law
        return self.corners, self.corner_stiffness

    @property
    def _matrix_stiffness(self) -> np.ndarray:
        """``stiffness`` of the matrix law."""
        assert self.stiffness is not None  # matrix law (no corners)
        return self.stiffness

    @property
    def _corner_skews(self) -> np.ndarray:
        return np.array([skew(r) for r in self._corner_springs[0]])

    def stiffness_at(self, placement: pin.SE3) -> np.ndarray:
        """Tangent stiffness K = −∂wrench/∂ξ at ``placement`` (ξ a twist in the vehicle frame,
        M' = M exp(ξ)), including the preload term of the corner springs."""
        return cast(
            np.ndarray,
            self.stiffness_many(placement.rotation[None], placement.translation[None])[0],
        )

    def stiffness_many(self, rotations: np.ndarray, positions: np.ndarray) -> np.ndarray:
        """`stiffness_at` for a stack of poses -> (N, 6, 6)."""
        count = len(rotations)
        if self.corners is None:
            return np.array(
                [
                    self._matrix_stiffness @ pin.Jlog6(pin.SE3(r, p))
                    for r, p in zip(rotations, positions, strict=True)
                ]
            )
        k_local = np.einsum(
            "nji,j,njk->nik", rotations, self._corner_springs[1], rotations
        )  # Rᵀ diag(k) R
        f_local = self._corner_forces(rotations, positions)
        skews = self._corner_skews  # (corners, 3, 3)
        # δf_local = −K_l (δp − r̃ δθ) + f̃_local δθ  (world-fixed force, rotating frame)
        d_force = np.zeros((count, len(skews), 3, 6))
        d_force[..., :3] = -k_local[:, None]
        d_force[..., 3:] = np.einsum("nij,cjk->ncik", k_local, skews) + skew_many(
            f_local.reshape(-1, 3)
        ).reshape(count, -1, 3, 3)
        out = np.zeros((count, 6, 6))
        out[:, :3] = -d_force.sum(axis=1)
        out[:, 3:] = -np.einsum("cij,ncjk->nik", skews, d_force)
        return out

    def linear_stiffness(self) -> np.ndarray:
        """6x6 stiffness about the unloaded reference pose (no preload), N/m, N·m/rad."""
        return self.stiffness_at(pin.SE3.Identity())

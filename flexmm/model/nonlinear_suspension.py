"""The nonlinear corner law on the suspension's geometry: the wrench it adds to the linear
corner springs, and its tangent.

At vehicle pose M = (R, p) (relative to the unloaded reference pose, world frame) corner c
(point r_c, vehicle frame) is displaced by d_c = p + R r_c − r_c (world). The law
(`flexmm.model.corner_law.CornerLaw`) adds the world force Δf_c(d_c) to the linear spring
−k∘d_c; on the vehicle's coordinates (force then moment, vehicle frame) this is the wrench

    ΔW = Σ_c [Rᵀ Δf_c ; r_c × Rᵀ Δf_c].

Its tangent for M' = M exp(ξ) (ξ a twist in the vehicle frame, translation then rotation),
exact: δd_c = R (δv − r̃_c δθ) and, the force keeping its world direction, δ(Rᵀ Δf_c) =
Rᵀ D_c δd_c + (Rᵀ Δf_c)~ δθ, D_c = ∂Δf_c/∂d_c — the same geometry as
`Suspension.stiffness_many`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import numpy as np
import pinocchio as pin

from flexmm.model.corner_law import CornerLaw
from flexmm.model.suspension import Suspension
from flexmm.spatial import skew, skew_many

__all__ = ["NonlinearCorners", "corner_names"]


def corner_names(corners: np.ndarray) -> tuple[str, ...]:
    """A name for each corner from its position in the vehicle frame: front/rear by the sign
    of x (x forward), left/right by the sign of y (y to the left); "centre" on an axis."""
    names = []
    for x, y, _ in np.asarray(corners, dtype=float):
        along = "front" if x > 0 else "rear" if x < 0 else "centre"
        across = "left" if y > 0 else "right" if y < 0 else "centre"
        names.append(f"{along}_{across}")
    return tuple(names)


@dataclass(frozen=True)
class NonlinearCorners:
    """A corner-spring suspension with a nonlinear corner law.

    Attributes:
        suspension: the designed linear corner springs (corners, kx ky kz, damping).
        law: the corner law, stiffnesses as ratios of the designed k_z.
    """

    suspension: Suspension
    law: CornerLaw

    def __post_init__(self) -> None:
        if self.suspension.corners is None:
            raise ValueError("a nonlinear corner law needs the corner-spring suspension")

    @property
    def _corners(self) -> np.ndarray:
        corners = self.suspension.corners
        assert corners is not None  # checked in __post_init__
        return corners

    @property
    def _corner_stiffness(self) -> np.ndarray:
        stiffness = self.suspension.corner_stiffness
        assert stiffness is not None  # a corner-spring suspension
        return stiffness

    @property
    def names(self) -> tuple[str, ...]:
        return corner_names(self._corners)

    def displacements(self, rotations: np.ndarray, positions: np.ndarray) -> np.ndarray:
        """World displacements d_c (N, corners, 3), m, of poses (N, 3, 3), (N, 3)."""
        corners = self._corners
        return cast(
            np.ndarray,
            positions[:, None, :] + np.einsum("nij,cj->nci", rotations, corners) - corners,
        )

    def normal_forces_many(self, rotations: np.ndarray, positions: np.ndarray) -> np.ndarray:
        """Vertical ground force of the law at each corner (N, corners), N (≥ 0 with
        lift-off)."""
        d = self.displacements(rotations, positions)
        return self.law.normal_force(-d[..., 2], self._corner_stiffness[2])[0]

    def wrench(self, placement: pin.SE3, twist: np.ndarray) -> np.ndarray:
        """The whole suspension wrench with the law (force, moment; vehicle frame): the
        linear springs' and dampers' `Suspension.wrench` plus ΔW; a drop-in for
        `Suspension.wrench` (e.g. in the nonlinear ABA reference)."""
        rot, pos = placement.rotation[None], placement.translation[None]
        return cast(
            np.ndarray,
            self.suspension.wrench(placement, twist) + self.correction_many(rot, pos)[0][0],
        )

    def stiffness_at(self, placement: pin.SE3) -> np.ndarray:
        """Tangent stiffness −∂wrench/∂ξ with the law (M' = M exp(ξ)); a drop-in for
        `Suspension.stiffness_at`."""
        rot, pos = placement.rotation[None], placement.translation[None]
        return cast(
            np.ndarray,
            self.suspension.stiffness_at(placement) - self.correction_many(rot, pos)[1][0],
        )

    def correction_many(
        self, rotations: np.ndarray, positions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(ΔW (N, 6), ∂ΔW/∂ξ (N, 6, 6), normal forces (N, corners)) at a stack of poses."""
        count = len(rotations)
        corners = self._corners
        d = self.displacements(rotations, positions)
        df_world, d_world, normal = self.law.correction_world(d, self._corner_stiffness)
        f_local = np.einsum("nji,ncj->nci", rotations, df_world)  # Rᵀ Δf
        skews = np.array([skew(r) for r in corners])  # (corners, 3, 3)
        wrench = np.zeros((count, 6))
        wrench[:, :3] = f_local.sum(axis=1)
        wrench[:, 3:] = np.einsum("cij,ncj->ni", skews, f_local)
        d_local = np.einsum("nji,ncjk,nkl->ncil", rotations, d_world, rotations)  # Rᵀ D R
        d_force = np.zeros((count, len(corners), 3, 6))
        d_force[..., :3] = d_local
        d_force[..., 3:] = -np.einsum("ncij,cjk->ncik", d_local, skews) + skew_many(
            f_local.reshape(-1, 3)
        ).reshape(count, -1, 3, 3)
        jacobian = np.zeros((count, 6, 6))
        jacobian[:, :3] = d_force.sum(axis=1)
        jacobian[:, 3:] = np.einsum("cij,ncjk->nik", skews, d_force)
        return wrench, jacobian, normal

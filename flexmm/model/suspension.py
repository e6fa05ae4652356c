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

import numpy as np
import pinocchio as pin

__all__ = ["Suspension", "skew"]


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrix: skew(a) @ b = a × b."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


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
        out = -self.damping @ np.asarray(twist)
        if self.corners is None:
            return out - self.stiffness @ pin.log6(placement).vector
        rot, pos = placement.rotation, placement.translation
        k = self.corner_stiffness
        for r in self.corners:
            f_world = -k * (pos + rot @ r - r)
            f_local = rot.T @ f_world
            out[:3] += f_local
            out[3:] += np.cross(r, f_local)
        return out

    def stiffness_at(self, placement: pin.SE3) -> np.ndarray:
        """Tangent stiffness K = −∂wrench/∂ξ at ``placement`` (ξ a twist in the vehicle frame,
        M' = M exp(ξ)), including the preload term of the corner springs."""
        if self.corners is None:
            return self.stiffness @ pin.Jlog6(placement)
        rot, pos = placement.rotation, placement.translation
        out = np.zeros((6, 6))
        k_local = rot.T @ np.diag(self.corner_stiffness) @ rot
        for r in self.corners:
            f_local = rot.T @ (-self.corner_stiffness * (pos + rot @ r - r))
            # δf_local = −K_l (δp − r̃ δθ) + f̃_local δθ  (world-fixed force, rotating frame)
            d_force = np.hstack([-k_local, k_local @ skew(r) + skew(f_local)])
            out[:3] -= d_force
            out[3:] -= skew(r) @ d_force
        return out

    def linear_stiffness(self) -> np.ndarray:
        """6x6 stiffness about the unloaded reference pose (no preload), N/m, N·m/rad."""
        return self.stiffness_at(pin.SE3.Identity())

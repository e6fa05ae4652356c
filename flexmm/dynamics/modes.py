"""Natural frequencies of the robot at a pose: joints clamped or held by the controller,
vehicle locked or on its suspension.

At a pose the nominal motion is at rest; the perturbation equations there are
M q'' + C q' + K q = F with constant matrices, and the natural modes are the eigenvalues of
the state matrix [[0, I], [−M⁻¹K, −M⁻¹C]] (undamped: C omitted), on the coordinates left
free.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from flexmm.dynamics.system import RobotSystem

__all__ = ["NaturalFrequencies", "natural_frequencies"]


@dataclass(frozen=True)
class NaturalFrequencies:
    """Natural frequencies at a pose.

    Attributes:
        frequencies_hz: undamped natural frequencies, ascending, Hz.
        dominant: for each, the coordinate with the largest kinetic-energy share.
        damping_ratios: of the damped modes (same order), when damping was included.
        joints: "clamped" or "controlled"; t: the instant of the nominal motion, s.
    """

    frequencies_hz: np.ndarray
    dominant: tuple[str, ...]
    damping_ratios: np.ndarray
    joints: str
    t: float

    @property
    def lowest_hz(self) -> float:
        return float(self.frequencies_hz[0])


def natural_frequencies(
    system: RobotSystem, *, t: float = 0.0, joints: str = "clamped"
) -> NaturalFrequencies:
    """Modes of ``system`` about its nominal configuration at time ``t``.

    Args:
        joints: "clamped" (joint deviations held at zero: the structure alone) or
            "controlled" (held by the controller's gains).
    """
    if joints not in ("clamped", "controlled"):
        raise ValueError(f"joints must be 'clamped' or 'controlled', got {joints!r}")
    pert = system.perturbation
    terms = pert.terms(t) if joints == "controlled" else pert.structural_terms(t)
    layout = pert.layout
    free = np.arange(layout.size)
    if joints == "clamped":
        free = np.setdiff1d(free, layout.joints)
    stiffness = terms.K[np.ix_(free, free)]
    if joints == "clamped" and pert.suspension is not None:
        k_susp, _, _ = pert.suspension_terms(t)
        stiffness = stiffness + k_susp[np.ix_(pert.kept, pert.kept)][np.ix_(free, free)]
    mass = terms.M[np.ix_(free, free)]
    stiffness = 0.5 * (stiffness + stiffness.T)
    eigval, modes = scipy.linalg.eigh(stiffness, mass)
    order = np.argsort(eigval)
    eigval, modes = eigval[order], modes[:, order]
    share = modes * (mass @ modes)
    names = tuple(layout.names[free[int(np.argmax(share[:, i]))]] for i in range(len(free)))
    damping = terms.C[np.ix_(free, free)]
    if joints == "clamped" and pert.suspension is not None:
        _, c_susp, _ = pert.suspension_terms(t)
        damping = damping + c_susp[np.ix_(pert.kept, pert.kept)][np.ix_(free, free)]
    zeta = np.array(
        [
            (modes[:, i] @ damping @ modes[:, i]) / (2 * np.sqrt(max(eigval[i], 1e-300)))
            for i in range(len(free))
        ]
    )
    return NaturalFrequencies(
        np.sqrt(np.maximum(eigval, 0.0)) / (2 * np.pi), names, zeta, joints, t
    )

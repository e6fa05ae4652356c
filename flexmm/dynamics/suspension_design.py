"""Design of the suspension from the paper's targets.

The paper chooses the suspension "to give the rigid-body model, with its 25 kg payload, a
natural frequency of 1.5 Hz in the Z direction and 10 Hz in the X and Y directions" and a
damping ratio of 0.65 in all directions. Here the rigid model is the whole robot (vehicle,
arm locked at the design pose, payload) on its corner springs, linearised about its static
equilibrium — including gravity's tilt (geometric) stiffness and the springs' preload, so
the frequencies are those the simulation will actually show. The three corner stiffnesses
kx, ky, kz are found by Newton's method (on log f against log k) so that the X-, Y- and
Z-dominated modes (largest share of kinetic energy in that translation) hit their targets;
the rotational frequencies then follow from the corner geometry and are reported.

Damping is modal: C = M Φ diag(2 ζ ω_i) Φᵀ M with Φ the mass-normalised modes, which gives
exactly ζ in each of the six rigid-body modes.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import scipy.linalg

from flexmm.dynamics.equilibrium import vehicle_equilibrium
from flexmm.errors import FlexmmError, FlexmmWarning
from flexmm.model.robot import RobotModels
from flexmm.model.spec import SuspensionSpec
from flexmm.model.suspension import Suspension

__all__ = ["SuspensionDesign", "design_suspension", "rigid_vehicle_modes"]

_AXES = ("x", "y", "z")


@dataclass(frozen=True)
class SuspensionDesign:
    """A designed suspension and what it achieves.

    Attributes:
        suspension: the force law.
        equilibrium: floating-base configuration of static equilibrium at the design pose.
        frequencies: the six rigid-body natural frequencies at the design pose, Hz.
        dominant: for each mode, the coordinate with the largest kinetic-energy share
            ("x", "y", "z", "rx", "ry", "rz").
        iterations: how many scaling passes the targets took.
    """

    suspension: Suspension
    equilibrium: np.ndarray
    frequencies: np.ndarray
    dominant: tuple[str, ...]
    iterations: int

    def frequency_of(self, coordinate: str) -> float:
        return float(self.frequencies[self.dominant.index(coordinate)])


def rigid_vehicle_modes(
    models: RobotModels, suspension: Suspension, q_equilibrium: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Modes of the rigid robot, arm locked, on its suspension at ``q_equilibrium``.

    Returns (frequencies Hz ascending, mass-normalised mode matrix 6x6, M_bb, K_bb).
    """
    model = models.floating
    data = model.createData()
    mass = pin.crba(model, data, q_equilibrium)[:6, :6]
    mass = np.triu(mass) + np.triu(mass, 1).T
    placement = pin.XYZQUATToSE3(q_equilibrium[:7])
    stiffness = pin.computeGeneralizedGravityDerivatives(model, data, q_equilibrium)[
        :6, :6
    ] + suspension.stiffness_at(placement)
    # A conservative system at equilibrium has a symmetric tangent stiffness; the round-off
    # asymmetry is removed so that the eigenproblem is the symmetric-definite one.
    stiffness = 0.5 * (stiffness + stiffness.T)
    eigval, modes = scipy.linalg.eigh(stiffness, mass)
    if eigval.min() <= 0:
        raise FlexmmError(
            "the vehicle is unstable on its suspension (tilt stiffness below gravity's "
            f"overturning stiffness; eigenvalues {eigval})"
        )
    return np.sqrt(eigval) / (2 * np.pi), modes, mass, stiffness


def _dominant(modes: np.ndarray, mass: np.ndarray) -> tuple[str, ...]:
    names = ("x", "y", "z", "rx", "ry", "rz")
    share = modes * (mass @ modes)  # kinetic energy share per coordinate and mode
    return tuple(names[int(np.argmax(share[:, i]))] for i in range(modes.shape[1]))


def design_suspension(
    spec: SuspensionSpec, models: RobotModels, design_joints: np.ndarray, *, tol: float = 1e-9
) -> SuspensionDesign:
    """Suspension meeting ``spec`` for the robot with the arm at ``design_joints`` (rad)."""

    if spec.model == "matrices":
        assert spec.damping is not None  # given with the matrices (checked by the spec)
        placeholder = Suspension(damping=spec.damping, stiffness=spec.stiffness)
        q_eq = vehicle_equilibrium(models, placeholder, design_joints)
        freqs, modes, mass, _ = rigid_vehicle_modes(models, placeholder, q_eq)
        return SuspensionDesign(placeholder, q_eq, freqs, _dominant(modes, mass), 0)

    corners = np.array(spec.corners, dtype=float)
    targets = np.array([spec.frequency_x, spec.frequency_y, spec.frequency_z])
    data = models.floating.createData()
    total_mass = pin.computeTotalMass(models.floating, data)
    zero_damping = np.zeros((6, 6))

    def evaluate(
        k: np.ndarray,
    ) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, tuple[str, ...]]]:
        trial = Suspension(damping=zero_damping, corners=corners, corner_stiffness=k)
        q_eq = vehicle_equilibrium(models, trial, design_joints)
        freqs, modes, mass, _ = rigid_vehicle_modes(models, trial, q_eq)
        dominant = _dominant(modes, mass)
        for axis in _AXES:
            if axis not in dominant:
                raise FlexmmError(
                    f"suspension design: no mode is dominated by translation {axis}; the corner "
                    "geometry couples the directions too strongly for frequency targets"
                )
        achieved = np.array([freqs[dominant.index(axis)] for axis in _AXES])
        return achieved, (q_eq, freqs, modes, mass, dominant)

    # Newton's method on log f(log k): the three targets are nearly decoupled, but not
    # quite (the arm's mass couples X and Y through the tilt), so the Jacobian is formed.
    log_k = np.log(total_mass * (2 * np.pi * targets) ** 2 / len(corners))
    best = None
    for iteration in range(1, 40):
        achieved, state = evaluate(np.exp(log_k))
        residual = np.log(achieved / targets)
        if best is None or np.abs(residual).max() < np.abs(best[1]).max():
            best = (log_k, residual, achieved, state)
        if np.all(np.abs(residual) < tol):
            break
        if iteration >= 12 and np.abs(best[1]).max() < 0.01:
            # Near-equal X and Y targets on a light arm: the two modes couple and split, so
            # both cannot be met exactly; the closest design, within 1 %, is kept and said.
            log_k, residual, achieved, state = best
            warnings.warn(
                f"suspension targets met to {100 * np.abs(residual).max():.2g} %: the X and Y "
                f"modes couple ({achieved[0]:.4g}, {achieved[1]:.4g}, {achieved[2]:.4g} Hz)",
                FlexmmWarning,
                stacklevel=2,
            )
            break
        jacobian = np.zeros((3, 3))
        for c in range(3):
            step = np.zeros(3)
            step[c] = 1e-4
            jacobian[:, c] = (np.log(evaluate(np.exp(log_k + step))[0] / targets) - residual) / 1e-4
        log_k = log_k - np.clip(np.linalg.solve(jacobian, residual), -1.0, 1.0)
    else:
        raise FlexmmError(f"suspension design did not converge: {achieved} Hz vs {targets} Hz")
    k = np.exp(log_k)
    q_eq, freqs, modes, mass, dominant = state
    omega = 2 * np.pi * freqs
    damping = mass @ modes @ np.diag(2 * spec.damping_ratio * omega) @ modes.T @ mass
    damping = 0.5 * (damping + damping.T)
    suspension = Suspension(damping=damping, corners=corners, corner_stiffness=k)
    return SuspensionDesign(suspension, q_eq, freqs, dominant, iteration)

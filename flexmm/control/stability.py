"""Stability of the closed loop, from the linearised equations frozen along the motion.

At each instant t the perturbation equations M ẍ + C ẋ + K x = F (controller, sensor
states and suspension included) have the state matrix

    A(t) = [[0, I], [−M⁻¹K, −M⁻¹C]],

whose eigenvalues λ give the closed loop's modes with the motion frozen at t. The loop is
judged stable when every Re λ < 0 at every sampled instant; the largest Re λ (s⁻¹) is the
growth rate of the least stable mode. Frozen-time eigenvalues are exact for the settle phase
after the motion (the equations are then constant) and a close guide while the motion's
coefficients vary slowly against the modes (here over seconds, the modes ≥ 1 Hz).
`critical_value` finds, by bisection, the gain or delay at which the loop turns unstable.
Nonlinear terms are left out: the spectrum is that of the loop with its sensors within
range and its wheels on the ground (the linear springs).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from flexmm.dynamics.system import RobotSystem
from flexmm.results import SimulationResult

__all__ = ["ClosedLoopSpectrum", "closed_loop_spectrum", "critical_value", "modal_growth_rate"]


@dataclass(frozen=True)
class ClosedLoopSpectrum:
    """Closed-loop eigenvalues along the motion.

    Attributes:
        times: (N,) s, the instants analysed.
        max_real: (N,) s⁻¹, the largest real part of the eigenvalues at each instant.
        worst_eigenvalue: the eigenvalue with the largest real part overall, s⁻¹.
        worst_time: when it occurs, s.
    """

    times: np.ndarray
    max_real: np.ndarray
    worst_eigenvalue: complex
    worst_time: float

    @property
    def stable(self) -> bool:
        return bool(self.max_real.max() < 0.0)

    @property
    def margin(self) -> float:
        """Decay rate of the least stable mode, s⁻¹ (negative: its growth rate)."""
        return float(-self.max_real.max())

    @property
    def worst_frequency(self) -> float:
        """Frequency of the least stable mode, Hz."""
        return abs(self.worst_eigenvalue.imag) / (2 * np.pi)


def closed_loop_spectrum(
    system: RobotSystem, times: np.ndarray | None = None, spacing: float = 0.05
) -> ClosedLoopSpectrum:
    """`ClosedLoopSpectrum` of ``system`` (a `RobotSystem` with a controller) at ``times``
    (default: every ``spacing`` s over the run, the end included)."""
    if system.controller is None:
        raise ValueError("closed-loop stability needs a controller (joints not prescribed)")
    if times is None:
        times = np.linspace(0.0, system.t_end, max(2, int(np.ceil(system.t_end / spacing)) + 1))
    history = system.perturbation.history(np.asarray(times, dtype=float))
    count, n = history.F.shape
    state = np.zeros((count, 2 * n, 2 * n))
    state[:, :n, n:] = np.eye(n)
    inverse = np.linalg.inv(history.M)
    state[:, n:, :n] = -inverse @ history.K
    state[:, n:, n:] = -inverse @ history.C
    eigenvalues = np.linalg.eigvals(state)
    real = eigenvalues.real
    worst_k = int(np.argmax(real.max(axis=1)))
    worst = eigenvalues[worst_k, int(np.argmax(real[worst_k]))]
    return ClosedLoopSpectrum(
        np.asarray(times, dtype=float), real.max(axis=1), complex(worst), float(times[worst_k])
    )


def critical_value(
    build: Callable[[float], RobotSystem],
    low: float,
    high: float,
    *,
    tolerance: float = 0.01,
    times: np.ndarray | None = None,
) -> float:
    """The parameter value (e.g. a gain or a delay) at which the closed loop turns unstable.

    Args:
        build: ``build(value) -> RobotSystem``.
        low, high: a stable and an unstable value (checked).
        tolerance: relative width of the final bracket.
        times: instants analysed (default: `closed_loop_spectrum`'s).

    Returns:
        The bracket's midpoint, stable below and unstable above to ``tolerance``.
    """
    if not closed_loop_spectrum(build(low), times).stable:
        raise ValueError(f"the closed loop is already unstable at the low value {low}")
    if closed_loop_spectrum(build(high), times).stable:
        raise ValueError(f"the closed loop is still stable at the high value {high}")
    while high - low > tolerance * high:
        middle = 0.5 * (low + high)
        if closed_loop_spectrum(build(middle), times).stable:
            low = middle
        else:
            high = middle
    return 0.5 * (low + high)


def modal_growth_rate(
    system: RobotSystem, result: SimulationResult, window: float = 1.5
) -> tuple[float, float]:
    """Growth rate (s⁻¹) of the least stable closed-loop mode in a run's settle phase, where
    the equations are constant: the state's departure from rest z = (x − x_s, ẋ) projected
    on that mode's left eigenvector w, |w·z(t)| ∝ e^{Re λ t}, its logarithm fitted over the
    last ``window`` seconds. Returns (measured rate, Re λ)."""
    history = system.perturbation.history(np.array([system.t_end]))
    m, c, k, f = history.M[0], history.C[0], history.K[0], history.F[0]
    n = len(f)
    state = np.block(
        [[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(m, k), -np.linalg.solve(m, c)]]
    )
    values, vectors = np.linalg.eig(state)
    worst = int(np.argmax(values.real))
    left = np.linalg.inv(vectors)[worst]
    rest = np.linalg.solve(k, f)
    extra = result.extra
    none = np.zeros((len(result.t), 0))
    x = np.hstack([extra["coordinates"], extra.get("sensor_states", none)])
    v = np.hstack([extra["coordinate_rates"], extra.get("sensor_state_rates", none)])
    inside = result.t >= system.t_end - window
    amplitude = np.abs(np.hstack([x - rest, v])[inside] @ left)
    return float(np.polyfit(result.t[inside], np.log(amplitude), 1)[0]), float(values[worst].real)

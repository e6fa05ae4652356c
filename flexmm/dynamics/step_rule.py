"""Is a time step fine enough for a system? The documented rule behind ``--step``.

Newmark's average-acceleration rule is unconditionally stable: a coarse step never blows
up, it silently gives a wrong answer. Its period error for a mode of frequency f at step h
is (2π f h)²/12 (Hughes, *The Finite Element Method*, §9.3). So a step is checked against

* the run's length: at least `MIN_STEPS_PER_RUN` steps over it;
* the modes the run excites: the retained natural frequencies of the equations at t = 0 up
  to `EXCITED_BANDWIDTH_FACTOR` × the control bandwidth (the manoeuvre's and the
  controller's frequency content). The highest of them, f_r, needs at least
  `MIN_STEPS_PER_PERIOD` steps a period (h ≤ 1/(4 f_r): period error ≤ 21 %); fewer than
  `GOOD_STEPS_PER_PERIOD` (period error > 3.3 %) is a warning. Modes above the cut-off
  (axial and torsional interface modes at kHz) are integrated stably without being
  resolved: the slow loads excite them quasi-statically.

The paper's six-DOF model at the sidecar's 2 ms step: f_r = 33.1 Hz (S5), 15 steps a period.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from flexmm.dynamics.system import RobotSystem
from flexmm.errors import FlexmmWarning

__all__ = [
    "EXCITED_BANDWIDTH_FACTOR",
    "GOOD_STEPS_PER_PERIOD",
    "MIN_STEPS_PER_PERIOD",
    "MIN_STEPS_PER_RUN",
    "StepLimits",
    "check_step",
    "step_limits",
]

MIN_STEPS_PER_RUN = 20
EXCITED_BANDWIDTH_FACTOR = 10.0
MIN_STEPS_PER_PERIOD = 4
GOOD_STEPS_PER_PERIOD = 10


@dataclass(frozen=True)
class StepLimits:
    """What the rule allows for one system.

    Attributes:
        t_end: the run's length, s.
        resolved_frequency_hz: f_r, the highest retained natural frequency at t = 0 up to the
            cut-off, Hz (0 when there is none).
        cutoff_hz: the cut-off, `EXCITED_BANDWIDTH_FACTOR` × the control bandwidth, Hz.
        max_step: the largest step allowed, s.
        good_step: the largest step with at least `GOOD_STEPS_PER_PERIOD` a period of f_r, s.
    """

    t_end: float
    resolved_frequency_hz: float
    cutoff_hz: float
    max_step: float
    good_step: float


def step_limits(system: RobotSystem) -> StepLimits:
    """The `StepLimits` of ``system`` (one eigenvalue problem of its equations at t = 0)."""
    history = system.perturbation.history(np.array([0.0]))
    eigenvalues = scipy.linalg.eigvals(history.K[0], history.M[0])
    finite = eigenvalues[np.isfinite(eigenvalues)]
    frequencies = np.sqrt(np.abs(finite.real)) / (2.0 * math.pi)
    cutoff = EXCITED_BANDWIDTH_FACTOR * system.spec.control.bandwidth
    excited = frequencies[frequencies <= cutoff]
    f_r = float(excited.max()) if excited.size else 0.0
    by_run = system.t_end / MIN_STEPS_PER_RUN
    by_mode = math.inf if f_r == 0.0 else 1.0 / (MIN_STEPS_PER_PERIOD * f_r)
    good = math.inf if f_r == 0.0 else 1.0 / (GOOD_STEPS_PER_PERIOD * f_r)
    return StepLimits(system.t_end, f_r, cutoff, min(by_run, by_mode), min(by_run, good))


def check_step(system: RobotSystem, step: float, name: str = "step") -> StepLimits:
    """Check ``step`` (s) against the rule for ``system``; ``name`` is what the messages call
    it (e.g. ``"--step"``).

    Raises:
        ValueError: ``step`` is not a positive finite number, or larger than the rule allows
            (the message gives the largest allowed step and why).

    Warns:
        FlexmmWarning: fewer than `GOOD_STEPS_PER_PERIOD` steps a period of f_r.
    """
    if not (isinstance(step, (int, float)) and math.isfinite(step) and step > 0):
        raise ValueError(f"{name} {step!r}: expected a positive finite time step in seconds")
    limits = step_limits(system)
    by_run = limits.t_end / MIN_STEPS_PER_RUN
    if step > by_run:
        raise ValueError(
            f"{name} {step:g} s: expected at most {by_run:.3g} s, {MIN_STEPS_PER_RUN} steps "
            f"over the run's {limits.t_end:g} s"
        )
    if step > limits.max_step:
        raise ValueError(
            f"{name} {step:g} s: expected at most {limits.max_step:.3g} s, "
            f"{MIN_STEPS_PER_PERIOD} steps a period of the model's "
            f"{limits.resolved_frequency_hz:.3g} Hz mode (the highest it retains below "
            f"{limits.cutoff_hz:g} Hz)"
        )
    if step > limits.good_step:
        warnings.warn(
            f"{name} {step:g} s resolves the {limits.resolved_frequency_hz:.3g} Hz mode with "
            f"{1.0 / (step * limits.resolved_frequency_hz):.1f} steps a period (period error "
            f"{(2 * math.pi * limits.resolved_frequency_hz * step) ** 2 / 12:.1%}); "
            f"{limits.good_step:.3g} s or less gives {GOOD_STEPS_PER_PERIOD}",
            FlexmmWarning,
            stacklevel=2,
        )
    return limits

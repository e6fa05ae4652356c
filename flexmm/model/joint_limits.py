"""Does a commanded joint trajectory stay within the URDF's joint limits?

flexmm's equations do not enforce joint limits (the arm is PD-controlled along its command),
so a command that leaves them gives a result for a robot that cannot move that way.
`check_joint_limits` samples the command and warns (`FlexmmWarning`) or raises (`SpecError`)
when a joint angle leaves the URDF's ``<limit lower upper>`` or its rate exceeds
``<limit velocity>``.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from flexmm.errors import FlexmmWarning, SpecError
from flexmm.model.robot import RobotModels

__all__ = [
    "ACTIONS",
    "UNLIMITED",
    "JointLimitViolation",
    "check_joint_limits",
]

#: What `check_joint_limits` does on a violation.
ACTIONS = ("warn", "raise")

_SAMPLE_STEP = 1e-3  # s
_MAX_SAMPLES = 100_000
# samples of the command formed at a time: no arrays of a long run's whole grid
_CHUNK = 1 << 16
UNLIMITED = 1e300  # Pinocchio's "no limit" is the largest float


@dataclass(frozen=True)
class JointLimitViolation:
    """Where a command leaves a joint's limits.

    Attributes:
        joint: joint name.
        kind: "position" (rad or m) or "velocity" (rad/s or m/s).
        time: first sampled time outside the limits, s.
        worst: the value farthest outside the limits, at ``worst_time`` (s).
        lower, upper: the limits (velocity: −limit, +limit).
    """

    joint: str
    kind: str
    time: float
    worst: float
    worst_time: float
    lower: float
    upper: float

    def describe(self) -> str:
        """One line naming the joint, the value, the time and the limits."""
        quantity = "angle" if self.kind == "position" else "rate"
        return (
            f"joint '{self.joint}': commanded {quantity} leaves [{self.lower:.6g}, "
            f"{self.upper:.6g}] from t = {self.time:.4g} s, reaching {self.worst:.6g} at "
            f"t = {self.worst_time:.4g} s"
        )


def _time_chunks(t_end: float, duration: float, step: float | None = None) -> Iterator[np.ndarray]:
    """The sampled times in increasing order, `_CHUNK` at a time: the integration grid of
    ``step`` (what the run will see of the command), or without it every `_SAMPLE_STEP`
    (at most `_MAX_SAMPLES`); the end of the motion, ``duration``, added where it falls.
    No array of the whole grid: a long run's is 8 bytes a step, and merging the end of the
    motion into it took four copies (29 MB at peak for 30 minutes at 2 ms, measured)."""
    if step is not None:
        count = max(1, round(t_end / step)) + 1

        def rows(lo: int, hi: int) -> np.ndarray:
            return np.arange(lo, hi) * step  # each the whole grid's np.arange(count) * step

    else:
        count = min(max(math.ceil(t_end / _SAMPLE_STEP), 100), _MAX_SAMPLES) + 1
        grid = np.linspace(0.0, t_end, count)

        def rows(lo: int, hi: int) -> np.ndarray:
            return grid[lo:hi]

    last = -math.inf  # the previous chunk's last time
    for lo in range(0, count, _CHUNK):
        chunk = rows(lo, min(lo + _CHUNK, count))
        if 0.0 < duration < t_end and last < duration <= chunk[-1]:
            chunk = np.union1d(chunk, [duration])
        last = float(chunk[-1])
        yield chunk


class _Trajectory(Protocol):
    """What is sampled: ``trajectory(t) -> (q, qd, qdd)`` (a
    `flexmm.dynamics.trajectory.JointTrajectory`, whose ``many`` is used when present)."""

    def __call__(self, t: float, /) -> Sequence[Any]: ...


def _sample(trajectory: _Trajectory, times: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Angles and rates (len(times), n); vectorised when the trajectory has ``many``."""
    many = getattr(trajectory, "many", None)
    if callable(many):
        q, qd, _ = many(times)
        q = np.asarray(q, dtype=float).reshape(times.size, n)
        qd = np.asarray(qd, dtype=float).reshape(times.size, n)
        return q, qd
    q = np.empty((times.size, n))
    qd = np.empty((times.size, n))
    for k, t in enumerate(times):
        sample = trajectory(float(t))
        q[k] = np.asarray(sample[0], dtype=float).reshape(n)
        qd[k] = np.asarray(sample[1], dtype=float).reshape(n)
    return q, qd


@dataclass
class _Check:
    """One joint's position or rate against its limits, over the chunks of samples: the
    first sample outside them and the one farthest outside (the first of equals)."""

    name: str
    kind: str
    column: int
    lower: float
    upper: float
    first: float | None = None  # time, s
    excess: float = -math.inf
    worst: float = math.nan
    worst_time: float = math.nan

    def add(self, times: np.ndarray, values: np.ndarray) -> None:
        tol = 1e-9 * (1.0 + max(abs(self.lower), abs(self.upper)))
        excess = np.maximum(values - self.upper, self.lower - values)
        outside = excess > tol
        if not np.any(outside):
            return
        if self.first is None:
            self.first = float(times[int(np.argmax(outside))])
        k = int(np.argmax(excess))
        if excess[k] > self.excess:
            self.excess, self.worst, self.worst_time = excess[k], values[k], times[k]

    def violation(self) -> JointLimitViolation | None:
        if self.first is None:
            return None
        return JointLimitViolation(
            self.name,
            self.kind,
            self.first,
            float(self.worst),
            float(self.worst_time),
            self.lower,
            self.upper,
        )


def check_joint_limits(
    models: RobotModels,
    trajectory: _Trajectory,
    t_end: float,
    *,
    action: str = "warn",
    velocity: bool = True,
    source: str = "<trajectory>",
    key: str = "trajectory",
    step: float | None = None,
) -> tuple[JointLimitViolation, ...]:
    """Sample ``trajectory`` (a `JointTrajectory`) on [0, ``t_end``] s on the integration
    grid of ``step`` (s), or without it every millisecond (at most 100 001 samples), the end
    of the motion included either way, against the URDF limits in
    ``models`` (Pinocchio's position limits and, if ``velocity``, velocity limits; a joint
    without a finite limit, or with a velocity limit of 0, is not checked).

    Args:
        action: "warn" issues one `FlexmmWarning` listing every violation; "raise" raises
            `SpecError` (file ``source``, key ``key``).
        source, key: where the command came from, for the messages (e.g. the spec file and
            ``"motion"``).

    Returns:
        The violations, first per joint and kind (empty when the command is within limits).

    Raises:
        SpecError: bad arguments, a non-finite command, or (``action="raise"``) a violation.
    """
    if action not in ACTIONS:
        raise SpecError(source, "action", "one of " + ", ".join(map(repr, ACTIONS)), action)
    if (
        isinstance(t_end, bool)
        or not isinstance(t_end, (int, float))
        or not (math.isfinite(t_end) and t_end > 0)
    ):
        raise SpecError(source, "t_end", "a positive, finite time (s)", t_end)
    n = models.n_joints
    if getattr(trajectory, "n_joints", n) != n:
        raise SpecError(
            source, key, f"a command of the {n} joints {list(models.joint_names)}", trajectory
        )
    if step is not None and not (
        isinstance(step, (int, float)) and math.isfinite(step) and 0 < step <= t_end
    ):
        raise SpecError(source, "step", f"a step in (0, {t_end}] s", step)
    model = models.fixed
    lower = np.asarray(model.lowerPositionLimit)[models.arm_q_fixed]
    upper = np.asarray(model.upperPositionLimit)[models.arm_q_fixed]
    rate = np.asarray(model.velocityLimit)[models.arm_v_fixed]
    checks = []
    for i, name in enumerate(models.joint_names):
        lo, hi = float(lower[i]), float(upper[i])
        if models.continuous[i]:  # no position limit: Pinocchio's (cos, sin) bounds
            lo, hi = -math.inf, math.inf
        if math.isfinite(lo) and math.isfinite(hi) and max(abs(lo), abs(hi)) < UNLIMITED:
            checks.append(_Check(name, "position", i, lo, hi))
        limit = float(rate[i])
        if velocity and math.isfinite(limit) and 0.0 < limit < UNLIMITED:
            checks.append(_Check(name, "velocity", i, -limit, limit))

    duration = float(getattr(trajectory, "duration", 0.0))
    for chunk in _time_chunks(float(t_end), duration, step):
        q, qd = _sample(trajectory, chunk, n)
        bad = ~(np.isfinite(q).all(axis=1) & np.isfinite(qd).all(axis=1))
        if np.any(bad):
            t = chunk[int(np.argmax(bad))]
            raise SpecError(source, key, f"finite joint angles and rates at t = {t:.6g} s")
        for check in checks:
            values = q if check.kind == "position" else qd
            check.add(chunk, values[:, check.column])
    found = [hit for hit in (check.violation() for check in checks) if hit is not None]
    if found:
        text = "; ".join(v.describe() for v in found)
        if action == "raise":
            raise SpecError(source, key, "a command within the URDF joint limits", text)
        warnings.warn(
            f"{source}: the command leaves the URDF joint limits: {text}",
            FlexmmWarning,
            stacklevel=2,
        )
    return tuple(found)

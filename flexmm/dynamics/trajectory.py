"""Commanded joint trajectories: point-to-point profiles, samples or any callable.

Every trajectory is called as ``traj(t) -> (q, qd, qdd)`` (rad, rad/s, rad/s²), and holds
its end values after its duration.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from flexmm.errors import SpecError

__all__ = [
    "CallableTrajectory",
    "JointTrajectory",
    "PointToPoint",
    "SampledTrajectory",
    "profile_function",
]


def profile_function(
    name: str,
) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Normalised profile s(τ), s'(τ), s''(τ) on τ ∈ [0, 1] with s(0) = 0, s(1) = 1.

    * quintic (minimum jerk, Flash & Hogan 1985): s = 10τ³ − 15τ⁴ + 6τ⁵, zero velocity and
      acceleration at both ends — the default, so the nominal motion starts from rest
      without a jump in joint torque;
    * cycloidal: s = τ − sin(2πτ)/(2π), zero velocity and acceleration at both ends;
    * cubic: s = 3τ² − 2τ³, zero end velocities only (acceleration jumps at the ends).
    """
    if name == "quintic":
        return lambda s: (
            s**3 * (10 - 15 * s + 6 * s * s),
            30 * s * s * (1 - s) ** 2,
            60 * s * (1 - s) * (1 - 2 * s),
        )
    if name == "cycloidal":
        w = 2 * np.pi
        return lambda s: (s - np.sin(w * s) / w, 1 - np.cos(w * s), w * np.sin(w * s))
    if name == "cubic":
        return lambda s: (s * s * (3 - 2 * s), 6 * s * (1 - s), 6 - 12 * s)
    raise SpecError("<trajectory>", "motion.profile", "quintic, cycloidal or cubic", name)


class JointTrajectory:
    """Base class: ``__call__(t)`` returns (q, qd, qdd) of the commanded joint motion."""

    duration: float
    if TYPE_CHECKING:  # read-only here: a property of `PointToPoint`, an attribute elsewhere

        @property
        def n_joints(self) -> int: ...

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError

    def many(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, qd, qdd) at every time, arrays (N, n_joints)."""
        rows = [self(float(t)) for t in times]
        q, qd, qdd = (np.array([r[k] for r in rows]) for k in range(3))
        return q, qd, qdd


@dataclass(frozen=True)
class PointToPoint(JointTrajectory):
    """q(t) = q_A + (q_B − q_A) s(t/T) for t in [0, T], held at q_B afterwards."""

    start: tuple[float, ...]
    end: tuple[float, ...]
    duration: float
    profile: str = "quintic"
    _shape: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]] = field(
        init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        if len(self.start) != len(self.end):
            raise SpecError(
                "<trajectory>", "motion.pose_b", f"{len(self.start)} joint angles", self.end
            )
        if not (np.isfinite(self.duration) and self.duration > 0):
            raise SpecError(
                "<trajectory>", "motion.duration", "a positive number of seconds", self.duration
            )
        object.__setattr__(self, "_shape", profile_function(self.profile))

    @property
    def n_joints(self) -> int:
        return len(self.start)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        q, qd, qdd = self.many(np.array([t]))
        return q[0], qd[0], qdd[0]

    def many(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        times = np.asarray(times, dtype=float)
        a = np.asarray(self.start, dtype=float)
        delta = np.asarray(self.end, dtype=float) - a
        tau = np.clip(times / self.duration, 0.0, 1.0)
        s, ds, dds = (
            np.broadcast_to(np.asarray(x, dtype=float), tau.shape) for x in self._shape(tau)
        )
        moving = (times >= 0.0) & (times <= self.duration)
        ds = np.where(moving, ds, 0.0)
        dds = np.where(moving, dds, 0.0)
        return (
            a + np.outer(s, delta),
            np.outer(ds, delta) / self.duration,
            np.outer(dds, delta) / self.duration**2,
        )


class SampledTrajectory(JointTrajectory):
    """A trajectory through samples (t_k, q_k), interpolated by a C² cubic spline with zero
    end velocities (clamped), held at the last sample afterwards.

    Args:
        times: strictly increasing sample times, s.
        positions: (n_samples, n_joints) joint angles, rad.
    """

    n_joints: int

    def __init__(self, times: npt.ArrayLike, positions: npt.ArrayLike):
        sample_times = np.asarray(times, dtype=float)
        angles = np.atleast_2d(np.asarray(positions, dtype=float))
        if angles.shape[0] != sample_times.shape[0] and angles.shape[1] == sample_times.shape[0]:
            angles = angles.T
        if sample_times.ndim != 1 or sample_times.size < 2 or angles.shape[0] != sample_times.size:
            raise SpecError(
                "<trajectory>",
                "samples",
                "times (n,) and positions (n, joints)",
                (sample_times.shape, angles.shape),
            )
        if not np.all(np.diff(sample_times) > 0) or not np.all(np.isfinite(angles)):
            raise SpecError(
                "<trajectory>", "samples", "strictly increasing times and finite positions"
            )
        self._t0, self._t1 = sample_times[0], sample_times[-1]
        self.duration = float(sample_times[-1])
        self.n_joints = angles.shape[1]
        # imported where used: scipy.interpolate brings scipy.optimize (19.5 MB resident)
        from scipy.interpolate import CubicSpline

        self._spline = CubicSpline(sample_times, angles, axis=0, bc_type="clamped")

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        tc = min(max(t, self._t0), self._t1)
        q = self._spline(tc)
        if t < self._t0 or t > self._t1:
            zero = np.zeros(self.n_joints)
            return q, zero, zero
        return q, self._spline(tc, 1), self._spline(tc, 2)


class CallableTrajectory(JointTrajectory):
    """Wrap a user function ``f(t) -> q`` or ``f(t) -> (q, qd, qdd)``.

    When only q is returned, the rates come from central differences with step ``h``
    (s), accurate to O(h²): q̇ ≈ (q(t+h) − q(t−h))/2h, q̈ ≈ (q(t+h) − 2q(t) + q(t−h))/h².

    ``vectorised=True`` declares that ``f`` takes an array of times (N,) and returns arrays
    (N, n_joints) (or a tuple of three such), so `many` calls it once (three times with the
    differences) instead of once per instant.
    """

    n_joints: int

    def __init__(
        self,
        function: Callable[..., Any],
        duration: float,
        n_joints: int,
        h: float = 1e-5,
        *,
        vectorised: bool = False,
    ):
        self._f = function
        self.duration = float(duration)
        self.n_joints = int(n_joints)
        self._h = h
        self.vectorised = bool(vectorised)

    def _q(self, t: float) -> np.ndarray:
        out = self._f(t)
        if isinstance(out, tuple):
            out = out[0]
        return np.asarray(out, dtype=float).reshape(self.n_joints)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self.vectorised:
            q, qd, qdd = self.many(np.array([float(t)]))
            return q[0], qd[0], qdd[0]
        out = self._f(t)
        if isinstance(out, tuple) and len(out) == 3:
            q, qd, qdd = (np.asarray(x, dtype=float).reshape(self.n_joints) for x in out)
        else:
            h = self._h
            q = self._q(t)
            qp, qm = self._q(t + h), self._q(t - h)
            qd = (qp - qm) / (2 * h)
            qdd = (qp - 2 * q + qm) / (h * h)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd)) and np.all(np.isfinite(qdd))):
            raise SpecError("<trajectory>", "trajectory", f"finite joint values at t = {t} s")
        return q, qd, qdd

    def many(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if not self.vectorised:
            return super().many(times)
        times = np.asarray(times, dtype=float)
        shape = (times.size, self.n_joints)

        def angles(at: np.ndarray) -> tuple[Any, np.ndarray]:
            out = self._f(at)
            return out, np.asarray(out[0] if isinstance(out, tuple) else out, dtype=float)

        out, q = angles(times)
        if isinstance(out, tuple) and len(out) == 3:
            q, qd, qdd = (np.asarray(x, dtype=float).reshape(shape) for x in out)
        else:
            h = self._h
            q = q.reshape(shape)
            qp = angles(times + h)[1].reshape(shape)
            qm = angles(times - h)[1].reshape(shape)
            qd = (qp - qm) / (2 * h)
            qdd = (qp - 2 * q + qm) / (h * h)
        finite = np.isfinite(q).all(axis=1) & np.isfinite(qd).all(axis=1)
        finite &= np.isfinite(qdd).all(axis=1)
        if not finite.all():
            t = float(times[int(np.argmin(finite))])
            raise SpecError("<trajectory>", "trajectory", f"finite joint values at t = {t} s")
        return q, qd, qdd

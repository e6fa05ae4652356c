"""Sensors with finite bandwidth, delay, noise and range, as states of the perturbation
equations.

A measured signal y (m channels: the vehicle's pose deviation, the tip error) reaches the
controller through, per channel,

* a low-pass filter of bandwidth ω_c (second-order Butterworth, ζ = 1/√2):
  w'' + √2 ω_c w' + ω_c² w = ω_c² y;
* a delay τ, as its second-order Padé approximant
  e^{−sτ} ≈ (1 − sτ/2 + s²τ²/12) / (1 + sτ/2 + s²τ²/12):
  z'' + (6/τ) z' + (12/τ²) z = (12/τ²) w,   u = w − τ z'
  (so u' = w' − (12/τ)(w − z) + 6 z', z'' eliminated with its own equation).

Both are second-order systems, so their states join the perturbation coordinates with unit
mass, and the controller's torque −G_u u − G_u' u' becomes gains on the augmented
coordinates (`SensorFeedback`). Noise (white, Gaussian, sampled and held at ``noise_rate``,
seeded) enters the filter's input; the range limit saturates that input to a ball of radius
``range`` (a sensor that reports its edge when the target leaves its field), a nonlinear
term solved by the integrator's Newton iteration (`SaturationForce`). Noise and range need a
bandwidth: the rate the controller uses is the filtered signal's derivative.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexmm.dynamics.controller import SensorFeedback

__all__ = ["SaturationForce", "SensorModel", "sensor_feedback"]


@dataclass(frozen=True)
class SensorModel:
    """What stands between a measured quantity and the controller.

    Attributes:
        bandwidth: low-pass cut-off, Hz (None: no filter).
        delay: transport delay, s (0: none).
        noise: standard deviation of the measurement noise, in the signal's units (m, rad);
            a scalar or one per channel.
        noise_rate: rate at which noise samples are drawn and held, Hz.
        seed: seed of the noise generator (the same seed gives the same noise bit for bit).
        range: radius of the ball the sensor can report, in the signal's units (None:
            unlimited); beyond it the reading stays on the ball's surface.
    """

    bandwidth: float | None = None
    delay: float = 0.0
    noise: float | tuple[float, ...] = 0.0
    noise_rate: float = 1000.0
    seed: int = 0
    range: float | None = None

    def __post_init__(self) -> None:
        if self.bandwidth is not None and not (
            math.isfinite(self.bandwidth) and self.bandwidth > 0
        ):
            raise ValueError(f"sensor bandwidth must be positive (Hz), got {self.bandwidth}")
        if not (math.isfinite(self.delay) and self.delay >= 0):
            raise ValueError(f"sensor delay must be >= 0 s, got {self.delay}")
        noise = np.atleast_1d(np.asarray(self.noise, dtype=float))
        if not (np.isfinite(noise).all() and (noise >= 0).all()):
            raise ValueError(f"sensor noise must be >= 0, got {self.noise}")
        if not (math.isfinite(self.noise_rate) and self.noise_rate > 0):
            raise ValueError(f"sensor noise_rate must be positive (Hz), got {self.noise_rate}")
        if self.range is not None and not (math.isfinite(self.range) and self.range > 0):
            raise ValueError(f"sensor range must be positive, got {self.range}")
        if self.bandwidth is None and (noise.any() or self.range is not None):
            raise ValueError(
                "sensor noise and range need a bandwidth: the controller's rate is the "
                "filtered signal's derivative (give bandwidth in Hz)"
            )

    @property
    def ideal(self) -> bool:
        return self.bandwidth is None and self.delay == 0.0

    def channel(self) -> _Channel:
        """The second-order realisation of one channel (see module docstring)."""
        if self.ideal:
            return _Channel(np.zeros((0, 0)), np.zeros((0, 0)), np.zeros(0), cy=1.0, dyd=1.0)
        if self.delay == 0.0:
            w = 2 * np.pi * self.bandwidth
            return _Channel(
                a1=np.array([[math.sqrt(2) * w]]),
                a0=np.array([[w * w]]),
                b=np.array([w * w]),
                c0=np.array([1.0]),
                d1=np.array([1.0]),
            )
        tau = self.delay
        p1, p0 = 6 / tau, 12 / tau**2
        if self.bandwidth is None:
            return _Channel(
                a1=np.array([[p1]]),
                a0=np.array([[p0]]),
                b=np.array([p0]),
                c1=np.array([-tau]),
                cy=1.0,
                d0=np.array([12 / tau]),
                d1=np.array([6.0]),
                dy=-12 / tau,
                dyd=1.0,
            )
        w = 2 * np.pi * self.bandwidth
        return _Channel(
            a1=np.diag([math.sqrt(2) * w, p1]),
            a0=np.array([[w * w, 0.0], [-p0, p0]]),
            b=np.array([w * w, 0.0]),
            c0=np.array([1.0, 0.0]),
            c1=np.array([0.0, -tau]),
            d0=np.array([-12 / tau, 12 / tau]),
            d1=np.array([1.0, 6.0]),
        )

    def input_matrix(self, channels: int) -> np.ndarray:
        """B (states, channels): how ``channels`` measured signals drive the states, channel
        by channel (each channel's states together)."""
        return np.kron(np.eye(channels), self.channel().b[:, None])

    def highest_frequency(self) -> float:
        """The fastest natural frequency of the sensor's states, rad/s (0 when ideal): the
        step must resolve it."""
        a0 = self.channel().a0
        return float(np.sqrt(np.abs(np.linalg.eigvals(a0))).max()) if a0.size else 0.0

    def noise_samples(self, times: np.ndarray, channels: int) -> np.ndarray:
        """Noise at ``times`` (N, channels): samples drawn at ``noise_rate`` and held."""
        sigma = np.broadcast_to(np.atleast_1d(np.asarray(self.noise, dtype=float)), (channels,))
        times = np.asarray(times, dtype=float)
        if not sigma.any():
            return np.zeros((len(times), channels))
        index = np.floor(times * self.noise_rate + 1e-9).astype(int)
        draws = np.random.default_rng(self.seed).standard_normal((int(index.max()) + 1, channels))
        return draws[index] * sigma


@dataclass(frozen=True)
class _Channel:
    """One channel's filter z'' + a1 z' + a0 z = b y and its outputs
    u = c0·z + c1·z' + cy y,  u' = d0·z + d1·z' + dy y + dyd y'."""

    a1: np.ndarray
    a0: np.ndarray
    b: np.ndarray
    c0: np.ndarray | None = None
    c1: np.ndarray | None = None
    cy: float = 0.0
    d0: np.ndarray | None = None
    d1: np.ndarray | None = None
    dy: float = 0.0
    dyd: float = 0.0

    def vector(self, name: str) -> np.ndarray:
        value = getattr(self, name)
        return np.zeros(len(self.b)) if value is None else value


def sensor_feedback(
    sensor: SensorModel,
    measurement: np.ndarray,
    nominal_signal: np.ndarray,
    nominal_rate: np.ndarray,
    gain: np.ndarray,
    rate_gain: np.ndarray,
    label: str,
) -> SensorFeedback:
    """The terms of τ = −G_u u − G_u' u', u the sensor's output for the signal
    y = S x + y₀ (linearised about the nominal motion, y' = S x' + y₀', the rate of S
    neglected).

    Args:
        sensor: the sensor.
        measurement: (N, m, n) S, signal per perturbation coordinate.
        nominal_signal, nominal_rate: (N, m) y₀ and y₀'.
        gain, rate_gain: (N, joints, m) G_u, G_u'.
        label: prefix of the states' names.
    """
    count, m, n = measurement.shape
    ch = sensor.channel()
    sc = len(ch.b)
    eye = np.eye(m)
    big = {name: np.kron(eye, ch.vector(name)[None, :]) for name in ("c0", "c1", "d0", "d1")}
    b = sensor.input_matrix(m)
    s = m * sc
    joints = gain.shape[1]
    gain_q = np.zeros((count, joints, n + s))
    gain_v = np.zeros((count, joints, n + s))
    position = ch.cy * gain + ch.dy * rate_gain  # on y
    gain_q[:, :, :n] = position @ measurement
    gain_v[:, :, :n] = ch.dyd * rate_gain @ measurement
    if s:
        gain_q[:, :, n:] = gain @ big["c0"] + rate_gain @ big["d0"]
        gain_v[:, :, n:] = gain @ big["c1"] + rate_gain @ big["d1"]
    feedforward = -np.einsum("njm,nm->nj", position, nominal_signal) - ch.dyd * np.einsum(
        "njm,nm->nj", rate_gain, nominal_rate
    )
    names = tuple(f"{label}{c}_{j}" for c in range(m) for j in range(sc))
    return SensorFeedback(
        names=names,
        mass=np.eye(s),
        damping=np.kron(eye, ch.a1),
        stiffness=np.kron(eye, ch.a0),
        input_stiffness=-np.einsum("sm,nmk->nsk", b, measurement),
        force=nominal_signal @ b.T,
        gain_q=gain_q,
        gain_v=gain_v,
        feedforward=feedforward,
    )


@dataclass(frozen=True)
class SaturationForce:
    """The range limit as a nonlinear force on the sensor states: the filters see sat(y)
    instead of y, so f_z = B (sat(y) − y), y = S_k x + y₀_k + n_k, sat the radial clip to
    the ball of radius r; ∂f/∂x = B (D sat(y) − I) S_k, with D sat = I inside and
    (r/|y|)(I − ŷŷᵀ) outside (a Newton Jacobian exact everywhere but on the sphere).

    Attributes:
        rows: indices of the sensor states in the augmented coordinates.
        input: (s, m) B.
        measurement: (N, m, n) S on the integration grid; signal: (N, m) y₀ + noise.
        radius: r.
        size: number of augmented coordinates.
    """

    rows: np.ndarray
    input: np.ndarray
    measurement: np.ndarray
    signal: np.ndarray
    radius: float
    size: int

    def force(self, k: int, x: np.ndarray, v: np.ndarray):
        s_k = self.measurement[k]
        n = s_k.shape[1]
        y = s_k @ x[:n] + self.signal[k]
        norm = float(np.linalg.norm(y))
        f = np.zeros(self.size)
        if norm <= self.radius:
            return f, None, None
        unit = y / norm
        f[self.rows] = self.input @ (y * (self.radius / norm - 1.0))
        slope = (self.radius / norm) * (np.eye(len(y)) - np.outer(unit, unit)) - np.eye(len(y))
        jac = np.zeros((self.size, self.size))
        jac[np.ix_(self.rows, np.arange(n))] = self.input @ slope @ s_k
        return f, jac, None

    def saturated(self, x: np.ndarray) -> np.ndarray:
        """(N,) True where the signal was beyond the range, for states x (N, ≥ n)."""
        n = self.measurement.shape[2]
        y = np.einsum("nmk,nk->nm", self.measurement, x[:, :n]) + self.signal
        return np.linalg.norm(y, axis=1) > self.radius

    def report(self, times: np.ndarray, x: np.ndarray) -> tuple[dict, dict]:
        """What a run records of the range: ``sensor_out_of_range`` (N,) and, in the
        metadata, the range, the time spent beyond it and its first and last instants."""
        out = self.saturated(x)
        step = float(times[1] - times[0]) if len(times) > 1 else 0.0
        info = {
            "range_m": self.radius,
            "time_out_of_range_s": float(out.sum() * step),
            "first_out_s": float(times[out][0]) if out.any() else None,
            "last_out_s": float(times[out][-1]) if out.any() else None,
        }
        return {"sensor_out_of_range": out}, {"sensor_range": info}

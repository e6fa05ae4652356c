"""Nonlinear force law of one suspension corner: progressive spring, bump stop, tyre lift-off.

The corner's vertical (world z) force is written on its compression δ (m, positive
compressed), δ = −d_z, d_c = p + R r_c − r_c the corner's world displacement from the
unloaded reference pose (so the static compression is preload / k_z):

    N(δ) = k_z φ(δ),   φ(δ) = ∫₀^δ r(s) ds + r_b max(0, δ − δ_b)

with r(s) the stiffness ratio of the piecewise-linear segment containing s (segment i
between ``breakpoints[i-1]`` and ``breakpoints[i]``), r_b, δ_b the bump stop's extra
stiffness ratio and travel. Every stiffness is a ratio of the designed corner k_z: the
suspension design (`flexmm.dynamics.suspension_design`) sets the scale from the frequency
targets, the law only its shape. With ``lift_off`` the tyre cannot pull the ground,
N = max(0, k_z φ(δ)), and a wheel off the ground has no lateral force either (no contact,
no friction): the lateral springs −k_x d_x, −k_y d_y are scaled by
s(δ) = clip(δ / δ_ramp, 0, 1), the contact patch building up over the first ``contact_ramp``
of compression (which keeps the lateral force continuous at touch-down, so Newton's method
converges there; ``contact_ramp = 0`` is the plain on/off switch).

The linear limit (no breakpoints, ratio 1, no bump stop, no lift-off: `CornerLaw.linear`)
gives exactly k_z δ and −k d, so its correction to the linear springs is exactly zero.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexmm.errors import SpecError

__all__ = ["SPEC_KEY", "CornerLaw"]

#: Dotted key of the law in a sidecar; SpecErrors name its fields under it.
SPEC_KEY = "vehicle.suspension.nonlinear"
#: Largest stiffness ratio and travel accepted: beyond, the steps of any integrator fail.
MAX_RATIO = 1e6
MAX_TRAVEL = 100.0


@dataclass(frozen=True)
class CornerLaw:
    """Shape of the vertical corner force, stiffnesses as ratios of the designed k_z.

    Attributes:
        breakpoints: compressions where the spring's stiffness changes, m, strictly
            increasing (any sign: below zero is the tension side). Default none: the
            designed linear spring (its k_z is what the frequency targets ask for).
        stiffness_ratios: stiffness of each segment / k_z, one more than the breakpoints,
            each > 0. Default (1.0,): the designed spring.
        bump_stop_travel: compression at which the bump stop engages, m (> 0), or None.
            Default None: the paper's suspension has none, and its travel can only come
            from the vehicle's geometry.
        bump_stop_ratio: the bump stop's extra stiffness / k_z (> 0). Default 10: rubber or
            polyurethane bump stops are about an order of magnitude stiffer than the road
            spring they back up.
        lift_off: the tyre cannot pull the ground (N ≥ 0; lateral forces vanish with it).
            Default True: a wheel pushes on the ground, it cannot hold on to it.
        contact_ramp: compression over which the lateral forces build up after touch-down,
            m (≥ 0). Default 2 mm: a tyre's contact patch forms over its first millimetres
            of deflection; it is small against the static compression of a 1.5 Hz
            suspension (g/ω² ≈ 0.11 m mean), so only the instants of lift-off see it.
        exact_geometry: how the law enters the perturbation equations
            (`flexmm.dynamics.nonlinear.SuspensionForce`). False: its correction to the
            linear springs is added to their linearisation about the nominal vehicle path,
            exactly zero in the linear range. True: the springs' whole wrench is evaluated at
            the actual pose (their own second-order geometry included). Default False: the
            linear path's results where no wheel is near lifting; True is for a vehicle that
            strays far (≈ 0.1 rad) from its quasi-static path, e.g. case S5L.
    """

    breakpoints: tuple[float, ...] = ()
    stiffness_ratios: tuple[float, ...] = (1.0,)
    bump_stop_travel: float | None = None
    bump_stop_ratio: float = 10.0
    lift_off: bool = True
    contact_ramp: float = 0.002
    exact_geometry: bool = False

    def __post_init__(self) -> None:
        def fail(name, expected, got):
            return SpecError("<spec>", f"{SPEC_KEY}.{name}", expected, got)

        def finite(name, value):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise fail(name, "a number", value)
            if not math.isfinite(value):
                raise fail(name, "a finite number", value)
            return float(value)

        breakpoints = tuple(finite(f"breakpoints[{i}]", b) for i, b in enumerate(self.breakpoints))
        ratios = tuple(
            finite(f"stiffness_ratios[{i}]", r) for i, r in enumerate(self.stiffness_ratios)
        )
        for i, b in enumerate(breakpoints):
            if abs(b) > MAX_TRAVEL:
                raise fail(f"breakpoints[{i}]", f"a compression within ±{MAX_TRAVEL:g} m", b)
        for i in range(1, len(breakpoints)):
            if breakpoints[i] <= breakpoints[i - 1]:
                raise fail("breakpoints", "strictly increasing compressions (m)", breakpoints)
        if len(ratios) != len(breakpoints) + 1:
            raise fail(
                "stiffness_ratios",
                f"{len(breakpoints) + 1} ratios (one more than the {len(breakpoints)} breakpoints)",
                ratios,
            )
        for i, r in enumerate(ratios):
            if not 0 < r <= MAX_RATIO:
                raise fail(f"stiffness_ratios[{i}]", f"a ratio > 0 and ≤ {MAX_RATIO:g}", r)
        if self.bump_stop_travel is not None:
            travel = finite("bump_stop_travel", self.bump_stop_travel)
            if not 0 < travel <= MAX_TRAVEL:
                raise fail("bump_stop_travel", f"a compression > 0 and ≤ {MAX_TRAVEL:g} m", travel)
            object.__setattr__(self, "bump_stop_travel", travel)
        bump = finite("bump_stop_ratio", self.bump_stop_ratio)
        if not 0 < bump <= MAX_RATIO:
            raise fail("bump_stop_ratio", f"a ratio > 0 and ≤ {MAX_RATIO:g}", bump)
        ramp = finite("contact_ramp", self.contact_ramp)
        if not 0 <= ramp <= MAX_TRAVEL:
            raise fail("contact_ramp", f"a compression ≥ 0 and ≤ {MAX_TRAVEL:g} m", ramp)
        if not isinstance(self.lift_off, bool):
            raise fail("lift_off", "true or false", self.lift_off)
        if not isinstance(self.exact_geometry, bool):
            raise fail("exact_geometry", "true or false", self.exact_geometry)
        object.__setattr__(self, "breakpoints", breakpoints)
        object.__setattr__(self, "stiffness_ratios", ratios)
        object.__setattr__(self, "bump_stop_ratio", bump)
        object.__setattr__(self, "contact_ramp", ramp)

    @classmethod
    def linear(cls) -> CornerLaw:
        """The linear limit: exactly the designed springs k_z δ and −k d."""
        return cls(lift_off=False)

    @property
    def is_linear(self) -> bool:
        return (
            not self.breakpoints
            and self.stiffness_ratios == (1.0,)
            and self.bump_stop_travel is None
            and not self.lift_off
            and not self.exact_geometry
        )

    def shape(self, delta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """φ(δ) (m) and φ'(δ) (-), δ the compression in m (any array shape); φ(0) = 0."""
        delta = np.asarray(delta, dtype=float)
        ratios = self.stiffness_ratios
        value = ratios[0] * delta
        slope = np.full_like(delta, ratios[0])
        for b, lo, hi in zip(self.breakpoints, ratios[:-1], ratios[1:], strict=True):
            value = value + (hi - lo) * (np.maximum(delta - b, 0.0) - max(-b, 0.0))
            slope = slope + (hi - lo) * (delta > b)
        if self.bump_stop_travel is not None:
            value = value + self.bump_stop_ratio * np.maximum(delta - self.bump_stop_travel, 0.0)
            slope = slope + self.bump_stop_ratio * (delta > self.bump_stop_travel)
        return value, slope

    def normal_force(self, delta: np.ndarray, k_z: float) -> tuple[np.ndarray, np.ndarray]:
        """Vertical ground force N (N, upwards on the vehicle) and dN/dδ (N/m) at
        compression δ (m) for the designed corner stiffness ``k_z`` (N/m)."""
        value, slope = self.shape(delta)
        force, stiffness = k_z * value, k_z * slope
        if self.lift_off:
            off = force <= 0.0
            force = np.where(off, 0.0, force)
            stiffness = np.where(off, 0.0, stiffness)
        return force, stiffness

    def contact(self, delta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Lateral contact factor s(δ) ∈ [0, 1] and ds/dδ (1/m)."""
        delta = np.asarray(delta, dtype=float)
        if not self.lift_off:
            return np.ones_like(delta), np.zeros_like(delta)
        if self.contact_ramp == 0.0:
            return (delta > 0).astype(float), np.zeros_like(delta)
        scale = delta / self.contact_ramp
        inside = (scale > 0) & (scale < 1)
        return np.clip(scale, 0.0, 1.0), np.where(inside, 1.0 / self.contact_ramp, 0.0)

    def correction_world(
        self, displacement: np.ndarray, stiffness: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What the law adds to the linear springs −k∘d, world axes.

        Args:
            displacement: (..., 3) corner displacements d from the unloaded reference, m.
            stiffness: (3,) designed kx, ky, kz, N/m.

        Returns:
            (Δf (..., 3) N, ∂Δf/∂d (..., 3, 3) N/m, N (...) the vertical ground force, N);
            Δf = f_law − (−k∘d) is exactly zero in the linear limit.
        """
        d = np.asarray(displacement, dtype=float)
        k = np.asarray(stiffness, dtype=float)
        delta = -d[..., 2]
        normal, normal_slope = self.normal_force(delta, k[2])
        s, s_slope = self.contact(delta)
        correction = np.zeros(d.shape)
        jacobian = np.zeros((*d.shape, 3))
        for axis in (0, 1):
            # −k d s − (−k d) = k d (1 − s); ∂/∂d_z through δ = −d_z
            correction[..., axis] = k[axis] * d[..., axis] * (1.0 - s)
            jacobian[..., axis, axis] = k[axis] * (1.0 - s)
            jacobian[..., axis, 2] = k[axis] * d[..., axis] * s_slope
        # N − (−k_z d_z) = N − k_z δ ; ∂/∂d_z = −dN/dδ + k_z
        correction[..., 2] = normal - k[2] * delta
        jacobian[..., 2, 2] = k[2] - normal_slope
        return correction, jacobian, normal

"""Small spatial-algebra helpers shared by the suspension, the flexible links and the
perturbation equations (motion and force vectors ordered linear, then angular)."""

from __future__ import annotations

import numpy as np

__all__ = [
    "cross_many",
    "exp6_right_jacobian",
    "exp6_right_jacobian_many",
    "exponential_block_many",
    "force_cross_many",
    "quaternion_rotations",
    "skew",
    "skew_many",
]


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrix: skew(a) @ b = a × b."""
    return skew_many(np.asarray(v, dtype=float))


def cross_many(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b over stacks (..., 3) (broadcast), the formula ``np.cross`` evaluates (the same
    bits) without its per-call axis handling (~10 µs: it dominated small stacks)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def quaternion_rotations(quaternions: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) of quaternions (N, 4) in Pinocchio's order (x, y, z, w),
    unnormalised as given: Eigen's ``Quaternion::toRotationMatrix``, term by term in its
    order, so the same bits as ``pin.XYZQUATToSE3(q).rotation`` (tested) without a call
    per row."""
    x, y, z, w = (quaternions[:, k] for k in range(4))
    tx, ty, tz = 2 * x, 2 * y, 2 * z
    twx, twy, twz = tx * w, ty * w, tz * w
    txx, txy, txz = tx * x, ty * x, tz * x
    tyy, tyz, tzz = ty * y, tz * y, tz * z
    out = np.empty((len(quaternions), 3, 3))
    out[:, 0, 0], out[:, 0, 1], out[:, 0, 2] = 1 - (tyy + tzz), txy - twz, txz + twy
    out[:, 1, 0], out[:, 1, 1], out[:, 1, 2] = txy + twz, 1 - (txx + tzz), tyz - twx
    out[:, 2, 0], out[:, 2, 1], out[:, 2, 2] = txz - twy, tyz + twx, 1 - (txx + tyy)
    return out


def skew_many(v: np.ndarray) -> np.ndarray:
    """Cross-product matrices of a stack of vectors (..., 3) -> (..., 3, 3)."""
    out = np.zeros((*v.shape[:-1], 3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def force_cross_many(twist: np.ndarray) -> np.ndarray:
    """Matrices of f ↦ V ×* f = (ω × f, v × f + ω × m) for twists V = (v, ω), (N, 6)."""
    out = np.zeros((twist.shape[0], 6, 6))
    w = skew_many(twist[:, 3:])
    out[:, :3, :3] = w
    out[:, 3:, :3] = skew_many(twist[:, :3])
    out[:, 3:, 3:] = w
    return out


def exponential_block_many(wrenches: np.ndarray) -> np.ndarray:
    """[[0, f̃], [f̃, m̃]] of wrenches (N, 6) = (f, m) -> (N, 6, 6): ∂(ad_ξᵀ W)/∂ξ, the term
    the exponential coordinates of a 6-DOF joint add to its linearisation (times ½)."""
    out = np.zeros((len(wrenches), 6, 6))
    fx = skew_many(wrenches[:, :3])
    out[:, :3, 3:] = fx
    out[:, 3:, :3] = fx
    out[:, 3:, 3:] = skew_many(wrenches[:, 3:])
    return out


# Below this rotation angle (rad) the coefficients of the exponential's Jacobian are taken
# from their Taylor series (to θ⁸: truncation < 1e-17 at 0.25), above it from the closed
# forms (whose cancellation costs at most eps / θ⁴ ≈ 6e-14 relative at 0.25).
_SERIES_ANGLE = 0.25


def _jacobian_coefficients(theta: np.ndarray) -> tuple[np.ndarray, ...]:
    """a = (1 − cos θ)/θ², b = (θ − sin θ)/θ³, c = (θ² + 2 cos θ − 2)/(2θ⁴),
    d = (2θ − 3 sin θ + θ cos θ)/(2θ⁵), accurate for every θ ≥ 0."""
    t2 = theta * theta
    small = theta < _SERIES_ANGLE
    # Taylor series, θ⁰ … θ⁸ (coefficients (−1)ᵏ/(2k+2)!, (−1)ᵏ/(2k+3)!, (−1)ᵏ/(2k+4)!,
    # (−1)ᵏ (k+1)/(2k+5)!)
    series = [
        (1 / 2, -1 / 24, 1 / 720, -1 / 40320, 1 / 3628800),
        (1 / 6, -1 / 120, 1 / 5040, -1 / 362880, 1 / 39916800),
        (1 / 24, -1 / 720, 1 / 40320, -1 / 3628800, 1 / 479001600),
        (1 / 120, -2 / 5040, 3 / 362880, -4 / 39916800, 5 / 6227020800),
    ]
    out = []
    safe = np.where(small, 1.0, theta)
    sin, cos = np.sin(safe), np.cos(safe)
    closed = [
        (1 - cos) / safe**2,
        (safe - sin) / safe**3,
        (safe**2 + 2 * cos - 2) / (2 * safe**4),
        (2 * safe - 3 * sin + safe * cos) / (2 * safe**5),
    ]
    for terms, exact in zip(series, closed, strict=True):
        value = np.zeros_like(theta)
        for coefficient in reversed(terms):
            value = value * t2 + coefficient
        out.append(np.where(small, value, exact))
    return tuple(out)


def exp6_right_jacobian_many(xi: np.ndarray) -> np.ndarray:
    """Right Jacobians J_r of the SE(3) exponential at a stack of twists ξ = (v, ω), (N, 6)
    -> (N, 6, 6): exp(ξ + δ) = exp(ξ) exp(J_r(ξ) δ) to first order (what ``pin.Jexp6``
    returns). Accurate to round-off at every angle: Pinocchio's closed form loses about
    eps / θ⁴ in its translation-rotation block for small θ (1e-8 relative at θ ≈ 4e-4, the
    vehicle's rocking), noise that Newton iterations on the suspension cannot get below.

    J_r(v, ω) = [[R(ω), Q(−v, −ω)], [0, R(ω)]], R(ω) = I − a ω̂ + b ω̂², and
    Q(ρ, φ) = ½ρ̂ + b (φ̂ρ̂ + ρ̂φ̂ + φ̂ρ̂φ̂) + c (φ̂φ̂ρ̂ + ρ̂φ̂φ̂ − 3 φ̂ρ̂φ̂)
    + d (φ̂ρ̂φ̂φ̂ + φ̂φ̂ρ̂φ̂) (Barfoot, State Estimation for Robotics, eq. 7.86), a … d of
    `_jacobian_coefficients`."""
    xi = np.asarray(xi, dtype=float)
    theta = np.linalg.norm(xi[:, 3:], axis=1)
    a, b, c, d = (x[:, None, None] for x in _jacobian_coefficients(theta))
    w = skew_many(xi[:, 3:])
    w2 = w @ w
    rot = np.eye(3) - a * w + b * w2
    r, p = -skew_many(xi[:, :3]), -w  # Q at (−v, −ω)
    p2 = p @ p
    prp = p @ r @ p
    q = (
        0.5 * r
        + b * (p @ r + r @ p + prp)
        + c * (p2 @ r + r @ p2 - 3 * prp)
        + d * (prp @ p + p @ prp)
    )
    out = np.zeros((len(xi), 6, 6))
    out[:, :3, :3] = rot
    out[:, 3:, 3:] = rot
    out[:, :3, 3:] = q
    return out


def exp6_right_jacobian(xi: np.ndarray) -> np.ndarray:
    """`exp6_right_jacobian_many` of one twist (6,) -> (6, 6)."""
    return exp6_right_jacobian_many(np.asarray(xi, dtype=float)[None])[0]

"""Small spatial-algebra helpers shared by the suspension, the flexible links and the
perturbation equations (motion and force vectors ordered linear, then angular)."""

from __future__ import annotations

import numpy as np

__all__ = ["exponential_block_many", "force_cross_many", "skew", "skew_many"]


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrix: skew(a) @ b = a × b."""
    return skew_many(np.asarray(v, dtype=float))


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

"""Checks of user input for the FE library: each failure names the quantity and what was expected.

Raised as `flexmm.errors.ModelError`, never as ``assert`` (asserts vanish under ``python -O``).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from flexmm.errors import ModelError

__all__ = [
    "require_finite",
    "require_finite_vector",
    "require_non_negative",
    "require_positive",
    "require_symmetric_matrix",
]


def require_positive(value: float, quantity: str, unit: str = "") -> float:
    """Return ``value`` as a float if it is finite and > 0, else raise `ModelError`."""
    number = _as_float(value, quantity)
    if not (math.isfinite(number) and number > 0.0):
        raise ModelError(f"{quantity} must be positive and finite{_unit(unit)}, got {value!r}")
    return number


def require_non_negative(value: float, quantity: str, unit: str = "") -> float:
    """Return ``value`` as a float if it is finite and >= 0, else raise `ModelError`."""
    number = _as_float(value, quantity)
    if not (math.isfinite(number) and number >= 0.0):
        raise ModelError(f"{quantity} must be >= 0 and finite{_unit(unit)}, got {value!r}")
    return number


def require_finite(value: float, quantity: str, unit: str = "") -> float:
    """Return ``value`` as a float if it is finite, else raise `ModelError`."""
    number = _as_float(value, quantity)
    if not math.isfinite(number):
        raise ModelError(f"{quantity} must be finite{_unit(unit)}, got {value!r}")
    return number


def require_finite_vector(value: ArrayLike, size: int, quantity: str, unit: str = "") -> np.ndarray:
    """Return ``value`` as a float array of shape ``(size,)`` with finite entries."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ModelError(f"{quantity} must be {size} numbers{_unit(unit)}, got {value!r}") from exc
    if array.shape != (size,) or not np.all(np.isfinite(array)):
        raise ModelError(f"{quantity} must be {size} finite numbers{_unit(unit)}, got {value!r}")
    return array


def require_symmetric_matrix(value: ArrayLike, size: int, quantity: str) -> np.ndarray:
    """Return ``value`` as a finite symmetric ``(size, size)`` float array."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ModelError(f"{quantity} must be a {size}x{size} matrix, got {value!r}") from exc
    if array.shape != (size, size) or not np.all(np.isfinite(array)):
        raise ModelError(f"{quantity} must be a finite {size}x{size} matrix, got {value!r}")
    scale = max(float(np.abs(array).max()), np.finfo(float).tiny)
    if np.abs(array - array.T).max() > 1e-12 * scale:
        raise ModelError(f"{quantity} must be symmetric, got {array.tolist()!r}")
    return 0.5 * (array + array.T)


def _as_float(value: float, quantity: str) -> float:
    if isinstance(value, bool):
        raise ModelError(f"{quantity} must be a number, got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError) as exc:
        raise ModelError(f"{quantity} must be a number, got {value!r}") from exc


def _unit(unit: str) -> str:
    return f" (in {unit})" if unit else ""

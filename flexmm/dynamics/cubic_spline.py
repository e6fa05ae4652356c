"""The C² cubic spline with not-a-knot ends (scipy's ``CubicSpline`` default), by its
slopes at the knots: the interpolant of the streaming engine's term samples
(`flexmm.dynamics.streaming`).

On [x_i, x_{i+1}] the spline is the cubic Hermite interpolant of the values y_i, y_{i+1}
and the slopes s_i, s_{i+1}; the slopes solve the tridiagonal system of C² continuity
(`not_a_knot_slopes`, de Boor, *A Practical Guide to Splines*, ch. IV), compiled
(``kernels/_flexmm_spline.pyx``) with a NumPy fallback. Equal to scipy's ``CubicSpline``
to round-off (tested); computed here because the engine needs the slopes of a window of
knots for ~10^4 columns at a time, which scipy solves column block by column block with a
per-call overhead. scipy's own spline is used for fewer than four samples (imported there:
``scipy.interpolate`` brings ``scipy.optimize``, 19.5 MB resident).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

try:
    from _flexmm_spline import not_a_knot_slopes as _compiled_slopes
except ImportError:  # pragma: no cover - only an unbuilt source tree: the NumPy solve below
    _compiled_slopes = None

__all__ = [
    "cubic_pieces",
    "knot_slopes",
    "not_a_knot_coefficients",
    "not_a_knot_slopes",
]

#: Elements of the column chunks of a spline fit (kept in cache).
_CHUNK = 32768


def knot_slopes(x: np.ndarray, y: np.ndarray, knots: tuple[int, int]) -> np.ndarray:
    """The spline's slopes (k1 − k0 + 1, columns) at the knots k0 .. k1: `not_a_knot_slopes`
    from four samples, scipy's ``CubicSpline`` (a line or a parabola) below."""
    k0, k1 = knots
    if len(x) >= 4:
        return not_a_knot_slopes(x, y, knots)
    from scipy.interpolate import CubicSpline  # (module docstring: imported where used)

    slopes: np.ndarray = CubicSpline(x, y, axis=0)(x[k0 : k1 + 1], 1)
    return slopes


def not_a_knot_coefficients(
    x: np.ndarray,
    y: np.ndarray,
    intervals: tuple[int, int] | None = None,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Coefficients (intervals, 4, columns) of the C² cubic spline with not-a-knot ends
    through (x_i, y_i), x (m,) increasing, y (m, columns), m ≥ 4: on [x_i, x_{i+1}],
    y = c₀ d³ + c₁ d² + c₂ d + c₃, d = x − x_i (the slopes by `not_a_knot_slopes`).

    ``intervals`` (i0, i1): only the intervals i0 .. i1 − 1 (default all), written into
    ``out`` (i1 − i0, 4, columns) if given."""
    m = len(x)
    i0, i1 = (0, m - 1) if intervals is None else intervals
    if out is None:
        out = np.empty((i1 - i0, 4, y.shape[1]))
    if m < 4:
        from scipy.interpolate import CubicSpline

        spline = CubicSpline(x, y, axis=0)
        out[...] = np.moveaxis(spline.c, 0, 1)[i0:i1]
        return out
    return cubic_pieces(x, y, not_a_knot_slopes(x, y, (i0, i1)), i0, out)


#: Most knots for which the NumPy fallback's slopes are one product with the dense map W
#: (s = W y, BLAS: ~20× faster than the banded solve on a window of 40 knots and 10^5
#: columns); the banded solve, O(m) a column instead of O(m²), above (measured: equal near
#: 200).
DENSE_SLOPES = 200


def not_a_knot_slopes(
    x: np.ndarray, y: np.ndarray, knots: tuple[int, int] | None = None
) -> np.ndarray:
    """Slopes (k1 − k0 + 1, columns) at the knots k0 .. k1 (default all) of the C² cubic
    spline with not-a-knot ends through (x_i, y_i), x (m,) increasing, y (m, columns),
    m ≥ 4. They solve the tridiagonal system of C² continuity (scipy's ``CubicSpline``, the
    same equations),
    dx_i s_{i−1} + 2(dx_{i−1} + dx_i) s_i + dx_{i−1} s_{i+1} = 3(dx_i δ_{i−1} + dx_{i−1} δ_i),
    δ the chord slopes, with a continuous third derivative at x_1 and x_{m−2}.

    Solved by the compiled elimination (``kernels/_flexmm_spline.pyx``, built with the march:
    O(m) a column, 1.3-12× faster than the NumPy solves, measured on windows of 18-1501
    knots). Without it, NumPy: the slopes are linear in y, s = W y, so up to `DENSE_SLOPES`
    knots W (m × m) is solved once and applied as one product; above, one banded solve for
    all columns, a few columns at a time (kept in cache)."""
    m = len(x)
    k0, k1 = (0, m - 1) if knots is None else knots
    if _compiled_slopes is not None:
        out = np.empty((k1 - k0 + 1, y.shape[1]))
        _compiled_slopes(
            np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(y, dtype=float), k0, k1, out
        )
        return out
    if m <= DENSE_SLOPES:
        slopes: np.ndarray = _slope_map(x)[k0 : k1 + 1] @ y
        return slopes
    return _banded_slopes(x, y, (k0, k1))


def _banded_slopes(x: np.ndarray, y: np.ndarray, knots: tuple[int, int]) -> np.ndarray:
    """`not_a_knot_slopes` by scipy's banded solve (LAPACK), a few columns at a time."""
    m = len(x)
    k0, k1 = knots
    band = _band(x)
    inv_dx = (1 / np.diff(x))[:, None]
    out = np.empty((k1 - k0 + 1, y.shape[1]))
    width = max(64, _CHUNK // m)
    for lo in range(0, y.shape[1], width):
        hi = min(lo + width, y.shape[1])
        chord = np.diff(y[:, lo:hi], axis=0)
        chord *= inv_dx
        rhs = _slope_rhs(x, chord)
        solved = scipy.linalg.solve_banded((1, 1), band, rhs, overwrite_b=True, check_finite=False)
        out[:, lo:hi] = solved[k0 : k1 + 1]
    return out


def _slope_rhs(x: np.ndarray, chord: np.ndarray) -> np.ndarray:
    """The not-a-knot slope system's right-hand side (m, columns) from the chord slopes
    δ_i = (y_{i+1} − y_i) / dx_i (m − 1, columns): 3(dx_i δ_{i−1} + dx_{i−1} δ_i) inside, the
    not-a-knot conditions' at the ends."""
    dx = np.diff(x)
    d0, d1 = x[2] - x[0], x[-1] - x[-3]
    rhs = np.empty((len(x), chord.shape[1]))
    rhs[1:-1] = 3 * (dx[1:, None] * chord[:-1] + dx[:-1, None] * chord[1:])
    rhs[0] = ((dx[0] + 2 * d0) * dx[1] * chord[0] + dx[0] ** 2 * chord[1]) / d0
    rhs[-1] = (dx[-1] ** 2 * chord[-2] + (2 * d1 + dx[-1]) * dx[-2] * chord[-1]) / d1
    return rhs


def _band(x: np.ndarray) -> np.ndarray:
    """The not-a-knot slope system's matrix in banded storage (3, m)."""
    m = len(x)
    dx = np.diff(x)
    band = np.zeros((3, m))
    band[1, 1:-1] = 2 * (dx[:-1] + dx[1:])
    band[0, 2:] = dx[:-1]
    band[2, :-2] = dx[1:]
    d0, d1 = x[2] - x[0], x[-1] - x[-3]
    band[1, 0], band[0, 1] = dx[1], d0
    band[1, -1], band[2, -2] = dx[-2], d1
    return band


def _slope_map(x: np.ndarray) -> np.ndarray:
    """W (m × m): the not-a-knot spline's slopes at the knots x are W y (m ≥ 4)."""
    m = len(x)
    dx = np.diff(x)
    # the right-hand side's map from y: chords δ_i = (y_{i+1} − y_i) / dx_i
    chord = np.zeros((m - 1, m))
    index = np.arange(m - 1)
    chord[index, index + 1] = 1 / dx
    chord[index, index] = -1 / dx
    slopes: np.ndarray = scipy.linalg.solve_banded(
        (1, 1), _band(x), _slope_rhs(x, chord), overwrite_b=True, check_finite=False
    )
    return slopes


def cubic_pieces(
    x: np.ndarray, y: np.ndarray, slope: np.ndarray, first: int, out: np.ndarray
) -> np.ndarray:
    """The cubic's coefficients (4 a piece: c₀ d³ + c₁ d² + c₂ d + c₃) of the ``len(out)``
    intervals from knot ``first`` into ``out``, from the samples y and the slopes
    ``slope`` at the knots first .. first + len(out) (Hermite form; elementwise, a few
    columns at a time)."""
    i0, i1 = first, first + len(out)
    inv_dx = (1 / np.diff(x)[i0:i1])[:, None]
    width = max(64, _CHUNK // (i1 - i0 + 1))
    for lo in range(0, y.shape[1], width):
        hi = min(lo + width, y.shape[1])
        part = y[:, lo:hi]
        s = slope[:, lo:hi]
        chord = np.subtract(part[i0 + 1 : i1 + 1], part[i0:i1])
        chord *= inv_dx
        t = s[:-1] + s[1:]
        t -= 2 * chord
        t *= inv_dx
        np.multiply(t, inv_dx, out=out[:, 0, lo:hi])
        np.subtract(chord, s[:-1], out=out[:, 1, lo:hi])
        out[:, 1, lo:hi] *= inv_dx
        out[:, 1, lo:hi] -= t
        out[:, 2, lo:hi] = s[:-1]
        out[:, 3, lo:hi] = part[i0:i1]
    return out

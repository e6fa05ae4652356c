# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""The compiled slopes of flexmm's term splines (Cython; the Python side and the equations
are ``flexmm.dynamics.streaming.not_a_knot_slopes``).

A top-level extension module, as ``_flexmm_newmark`` is (a test run from the source tree
still imports the copy that ``pip install`` built).
"""

import numpy as np

#: Entries of the work array solved together (knots x columns, 512 kB), up to
#: `MOST_COLUMNS` columns at a time, at least 32: it stays in cache between the forward and
#: the backward sweep (measured: 512 columns ~2x faster than 64 on 40 knots).
CHUNK = 65536
MOST_COLUMNS = 512


def not_a_knot_slopes(
    const double[::1] x,
    const double[:, ::1] y,
    Py_ssize_t k0,
    Py_ssize_t k1,
    double[:, ::1] out,
):
    """Writes into ``out`` (k1 - k0 + 1, columns) the slopes at the knots k0 .. k1 of the C2
    cubic spline with not-a-knot ends through (x_i, y_i), x (m,) increasing, y (m, columns),
    m >= 4: the tridiagonal system

        dx_i s_{i-1} + 2 (dx_{i-1} + dx_i) s_i + dx_{i-1} s_{i+1} = 3 (dx_i d_{i-1} + dx_{i-1} d_i)

    (d the chord slopes) with the not-a-knot rows at both ends, solved by elimination
    without pivoting (Thomas). The interior rows are strictly diagonally dominant; the first
    row's elimination multiplier is dx_1 / dx_1 = 1 and the last row's pivot stays positive
    (0.46 dx on even knots), the same elimination as LAPACK's partial pivoting takes
    (scipy's ``CubicSpline``), so the same accuracy. Columns are solved CHUNK at a time, in a
    fixed order: the same bits every run."""
    cdef Py_ssize_t m = x.shape[0], columns = y.shape[1]
    if m < 4 or y.shape[0] != m:
        raise ValueError("not_a_knot_slopes: needs m >= 4 knots and y of m rows")
    if not (0 <= k0 <= k1 < m) or out.shape[0] != k1 - k0 + 1 or out.shape[1] != columns:
        raise ValueError("not_a_knot_slopes: inconsistent knots or output shape")
    dx_array = np.diff(np.asarray(x))
    if not np.all(dx_array > 0):
        raise ValueError("not_a_knot_slopes: the knots must increase")
    cdef double[::1] dx = dx_array
    cdef double[::1] inv_dx = 1.0 / dx_array
    # the eliminated upper diagonal and each row's reciprocal pivot (the same for every column)
    upper_array = np.empty(m)
    pivot_array = np.empty(m)
    cdef double[::1] upper = upper_array, pivot = pivot_array
    cdef double d0 = x[2] - x[0], d1 = x[m - 1] - x[m - 3]
    cdef double a, b, c
    cdef Py_ssize_t i, j, lo, hi, width
    pivot[0] = 1.0 / dx[1]
    upper[0] = d0 * pivot[0]
    for i in range(1, m):
        if i < m - 1:
            a, b, c = dx[i], 2.0 * (dx[i - 1] + dx[i]), dx[i - 1]
        else:
            a, b, c = d1, dx[m - 3], 0.0
        pivot[i] = 1.0 / (b - a * upper[i - 1])
        upper[i] = c * pivot[i]
    cdef Py_ssize_t block = max(1, min(columns, MOST_COLUMNS, max(32, CHUNK // m)))
    work_array = np.empty((m, block))
    chord_array = np.empty((2, block))
    cdef double[:, ::1] work = work_array
    cdef double[:, ::1] chords = chord_array
    cdef double e0 = (dx[0] + 2.0 * d0) * dx[1] / d0, e1 = dx[0] * dx[0] / d0
    cdef double f0 = dx[m - 2] * dx[m - 2] / d1, f1 = (2.0 * d1 + dx[m - 2]) * dx[m - 3] / d1
    cdef double p, wl, wr, r
    cdef double* row
    cdef const double* before
    cdef double* left
    cdef double* right
    cdef double* swap
    cdef const double* y0
    cdef const double* source
    cdef const double* y1
    with nogil:
        lo = 0
        while lo < columns:
            hi = min(lo + block, columns)
            width = hi - lo
            # forward sweep: each row's right-hand side from the chord slopes (each chord
            # formed once, kept for the next row), eliminated; row i needs d_{i-1}, d_i
            # (row 0: d_0, d_1; the last: d_{m-3}, d_{m-2})
            left, right = &chords[0, 0], &chords[1, 0]
            y0, y1 = &y[0, lo], &y[1, lo]
            r = inv_dx[0]
            for j in range(width):
                left[j] = (y1[j] - y0[j]) * r
            for i in range(1, m - 1):
                y0, y1 = &y[i, lo], &y[i + 1, lo]
                r = inv_dx[i]
                for j in range(width):
                    right[j] = (y1[j] - y0[j]) * r
                if i == 1:
                    row, p = &work[0, 0], pivot[0]
                    for j in range(width):
                        row[j] = (e0 * left[j] + e1 * right[j]) * p
                row, before, p = &work[i, 0], &work[i - 1, 0], pivot[i]
                wl, wr, a = 3.0 * dx[i], 3.0 * dx[i - 1], dx[i]
                for j in range(width):
                    row[j] = (wl * left[j] + wr * right[j] - a * before[j]) * p
                if i == m - 2:
                    row, before, p = &work[m - 1, 0], &work[m - 2, 0], pivot[m - 1]
                    for j in range(width):
                        row[j] = (f0 * left[j] + f1 * right[j] - d1 * before[j]) * p
                swap = left
                left = right
                right = swap
            # backward sweep, the knots k0 .. k1 written straight into ``out``
            for i in range(m - 1, -1, -1):
                row = &work[i, 0] if i > k1 else &out[i - k0, lo]
                if i == m - 1:
                    if i == k1:  # the last knot wanted: its slope is the eliminated row's
                        source = &work[i, 0]
                        for j in range(width):
                            row[j] = source[j]
                    before = row
                    continue
                c = upper[i]
                source = &work[i, 0]
                for j in range(width):
                    row[j] = source[j] - c * before[j]
                before = row
                if i == k0:
                    break
            lo = hi

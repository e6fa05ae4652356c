# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""The compiled inner loop of flexmm's streaming Newmark march (Cython; the Python side and
the method are in ``flexmm/dynamics/newmark_kernel.py``).

A top-level extension module, so that a test run from the source tree (``python -m pytest``
puts the tree first on ``sys.path``) still imports the compiled copy that ``pip install``
built.
"""

from libc.math cimport fabs

import numpy as np

#: Relative size of the last correction at which a step's acceleration is taken as exact.
TOLERANCE = 1e-13
cdef double TOLERANCE_C = TOLERANCE


cdef inline void _blend(
    double* out,
    const double* y0,
    const double* s0,
    const double* y1,
    const double* s1,
    const double[::1] w,
    Py_ssize_t size,
) noexcept nogil:
    """out = w0 Y_i + w1 Y'_i + w2 Y_{i+1} + w3 Y'_{i+1} over ``size`` entries (a knot a
    step, w = (1, 0, 0, 0): only Y_i read)."""
    cdef Py_ssize_t k
    cdef double w0 = w[0], w1 = w[1], w2 = w[2], w3 = w[3]
    if w1 == 0.0 and w2 == 0.0 and w3 == 0.0:
        for k in range(size):
            out[k] = w0 * y0[k]
        return
    for k in range(size):
        out[k] = w0 * y0[k] + w1 * s0[k] + w2 * y1[k] + w3 * s1[k]


cdef inline double _dot(const double* a, const double* b, Py_ssize_t n) noexcept nogil:
    """a . b with four running sums (independent chains the compiler can keep in one
    vector register; their order is fixed by this code, so the same bits every run)."""
    cdef double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0
    cdef Py_ssize_t k = 0
    while k + 4 <= n:
        s0 += a[k] * b[k]
        s1 += a[k + 1] * b[k + 1]
        s2 += a[k + 2] * b[k + 2]
        s3 += a[k + 3] * b[k + 3]
        k += 4
    while k < n:
        s0 += a[k] * b[k]
        k += 1
    return (s0 + s1) + (s2 + s3)


cdef inline double _dot_single(const float* a, const float* b, Py_ssize_t n) noexcept nogil:
    """a . b in single precision with eight running sums in a fixed order; for the
    preconditioner's product, whose rounding only slows the iteration."""
    cdef float s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0, s4 = 0.0, s5 = 0.0, s6 = 0.0, s7 = 0.0
    cdef Py_ssize_t k = 0
    while k + 8 <= n:
        s0 += a[k] * b[k]
        s1 += a[k + 1] * b[k + 1]
        s2 += a[k + 2] * b[k + 2]
        s3 += a[k + 3] * b[k + 3]
        s4 += a[k + 4] * b[k + 4]
        s5 += a[k + 5] * b[k + 5]
        s6 += a[k + 6] * b[k + 6]
        s7 += a[k + 7] * b[k + 7]
        k += 8
    while k < n:
        s0 += a[k] * b[k]
        k += 1
    return ((s0 + s1) + (s2 + s3)) + ((s4 + s5) + (s6 + s7))


cdef inline double _row_dot(
    const double* row,
    const double* x,
    const Py_ssize_t[:, ::1] segments,
    Py_ssize_t s0,
    Py_ssize_t s1,
) noexcept nogil:
    """Σ over the row's segments s0 .. s1 − 1 of row[c0:c1] . x[c0:c1] (the entries outside
    them are zero at every knot: never read), segment by segment in order."""
    cdef double total = 0.0
    cdef Py_ssize_t s, c0
    for s in range(s0, s1):
        c0 = segments[s, 0]
        total += _dot(row + c0, x + c0, segments[s, 1] - c0)
    return total


cdef inline double _row_damping_stiffness(
    const double* c0,
    const double* c0s,
    const double* c1,
    const double* c1s,
    const double* k0,
    const double* k0s,
    const double* k1,
    const double* k1s,
    const double* vp,
    const double* xp,
    const double[::1] w,
    const Py_ssize_t[:, ::1] segments,
    Py_ssize_t s0,
    Py_ssize_t s1,
) noexcept nogil:
    """Σ_p w_p (C_p ṽ + K_p x̃) of one row (C_p, K_p the row's values and slopes at the
    piece's two knots) over the row's segments, in one pass: each entry's eight terms
    summed first, then into two running sums (even and odd entries) in a fixed order."""
    cdef double w0 = w[0], w1 = w[1], w2 = w[2], w3 = w[3]
    cdef double even = 0.0, odd = 0.0, v, x
    cdef Py_ssize_t s, k, c1_
    for s in range(s0, s1):
        k = segments[s, 0]
        c1_ = segments[s, 1]
        while k + 2 <= c1_:
            v = vp[k]
            x = xp[k]
            even += (
                w0 * (c0[k] * v + k0[k] * x) + w1 * (c0s[k] * v + k0s[k] * x)
            ) + (w2 * (c1[k] * v + k1[k] * x) + w3 * (c1s[k] * v + k1s[k] * x))
            v = vp[k + 1]
            x = xp[k + 1]
            odd += (
                w0 * (c0[k + 1] * v + k0[k + 1] * x) + w1 * (c0s[k + 1] * v + k0s[k + 1] * x)
            ) + (w2 * (c1[k + 1] * v + k1[k + 1] * x) + w3 * (c1s[k + 1] * v + k1s[k + 1] * x))
            k += 2
        if k < c1_:
            v = vp[k]
            x = xp[k]
            even += (
                w0 * (c0[k] * v + k0[k] * x) + w1 * (c0s[k] * v + k0s[k] * x)
            ) + (w2 * (c1[k] * v + k1[k] * x) + w3 * (c1s[k] * v + k1s[k] * x))
    return even + odd


def march_pieces(
    tuple matrices,
    const Py_ssize_t[::1] row_start,
    const Py_ssize_t[:, ::1] segments,
    const Py_ssize_t[::1] piece,
    const double[:, ::1] weights,
    const double[:, ::1] force,
    const float[:, :, ::1] inverses,
    const Py_ssize_t[::1] owner,
    double[:, ::1] state,
    double h,
    Py_ssize_t first,
    Py_ssize_t max_iter,
    tuple out,
):
    """Steps ``first`` .. of a block; see ``flexmm.dynamics.newmark_kernel.march_pieces``.
    Returns -1 when the block is done, else the step whose iteration did not converge."""
    cdef const double[:, :, ::1] e_y = matrices[0]
    cdef const double[:, :, ::1] e_s = matrices[1]
    cdef const double[:, :, ::1] c_y = matrices[2]
    cdef const double[:, :, ::1] c_s = matrices[3]
    cdef const double[:, :, ::1] k_y = matrices[4]
    cdef const double[:, :, ::1] k_s = matrices[5]
    cdef double[:, ::1] xs = out[0]
    cdef double[:, ::1] vs = out[1]
    cdef double[:, ::1] accs = out[2]
    cdef Py_ssize_t steps = force.shape[0], n = force.shape[1]
    cdef Py_ssize_t knots = e_y.shape[0]
    # the shapes the loop relies on (it reads without bounds checks)
    if (
        state.shape[0] != 4 or state.shape[1] != n or piece.shape[0] != steps
        or weights.shape[0] != steps or weights.shape[1] != 4
        or xs.shape[0] != steps or vs.shape[0] != steps or accs.shape[0] != steps
        or xs.shape[1] != n or vs.shape[1] != n or accs.shape[1] != n
        or inverses.shape[1] != n or inverses.shape[2] != n
    ):
        raise ValueError("march_pieces: inconsistent shapes")
    for matrix in matrices:
        if matrix.shape != (knots, n, n):
            raise ValueError("march_pieces: inconsistent matrices at the knots")
    cdef Py_ssize_t j, q, row, it, i, s, off
    if row_start.shape[0] != n + 1 or row_start[0] != 0 or row_start[n] != segments.shape[0]:
        raise ValueError("march_pieces: inconsistent row segments")
    for row in range(n):
        if row_start[row + 1] < row_start[row]:
            raise ValueError("march_pieces: inconsistent row segments")
    for s in range(segments.shape[0]):
        if segments.shape[1] != 2 or segments[s, 0] < 0 or segments[s, 1] <= segments[s, 0] or segments[s, 1] > n:
            raise ValueError("march_pieces: a row segment is out of range")
    for j in range(first, steps):
        i = piece[j]
        if i < 0 or i >= knots or owner[i] < 0 or owner[i] >= inverses.shape[0]:
            raise ValueError("march_pieces: a step's piece is out of range")
        if i + 1 >= knots and (weights[j, 1] != 0.0 or weights[j, 2] != 0.0 or weights[j, 3] != 0.0):
            raise ValueError("march_pieces: a step's piece has no next knot")
    effective_array = np.empty((n, n))
    work_array = np.empty((7, n))
    cdef double[:, ::1] effective = effective_array
    cdef double[:, ::1] work = work_array
    cdef double[::1] xp = work[0], vp = work[1], rhs = work[2], trial = work[3]
    cdef double[::1] residual = work[4], delta = work[5]
    cdef double[::1] x = state[0], v = state[1], a = state[2], before = state[3]
    cdef double gh = 0.5 * h, bh2 = 0.25 * h * h
    cdef double c1 = 0.25 * h * h  # (1/2 - beta) h^2
    cdef double c2 = 0.5 * h  # (1 - gamma) h
    cdef double weight, change, largest, tolerance
    cdef bint converged
    cdef const float* inverse
    single_array = np.empty(n, dtype=np.float32)
    cdef float[::1] single = single_array
    cdef Py_ssize_t last
    with nogil:
        for j in range(first, steps):
            i = piece[j]
            last = i + 1 if i + 1 < knots else i  # (a knot a step: its next is not read)
            for row in range(n):
                for s in range(row_start[row], row_start[row + 1]):
                    off = row * n + segments[s, 0]
                    _blend(
                        &effective[0, 0] + off, &e_y[i, 0, 0] + off, &e_s[i, 0, 0] + off,
                        &e_y[last, 0, 0] + off, &e_s[last, 0, 0] + off, weights[j],
                        segments[s, 1] - segments[s, 0],
                    )
            for q in range(n):
                xp[q] = x[q] + h * v[q] + c1 * a[q]
                vp[q] = v[q] + c2 * a[q]
            # r = F - C v~ - K x~, C and K applied from their knots' rows (never formed)
            for q in range(n):
                rhs[q] = force[j, q]
            if weights[j, 1] == 0.0 and weights[j, 2] == 0.0 and weights[j, 3] == 0.0:
                # a knot a step: only its values (w0) are read
                for row in range(n):
                    off = row * n
                    rhs[row] -= weights[j, 0] * (
                        _row_dot(&c_y[i, 0, 0] + off, &vp[0], segments, row_start[row], row_start[row + 1])
                        + _row_dot(&k_y[i, 0, 0] + off, &xp[0], segments, row_start[row], row_start[row + 1])
                    )
            else:
                for row in range(n):
                    off = row * n
                    rhs[row] -= _row_damping_stiffness(
                        &c_y[i, 0, 0] + off, &c_s[i, 0, 0] + off,
                        &c_y[last, 0, 0] + off, &c_s[last, 0, 0] + off,
                        &k_y[i, 0, 0] + off, &k_s[i, 0, 0] + off,
                        &k_y[last, 0, 0] + off, &k_s[last, 0, 0] + off,
                        &vp[0], &xp[0], weights[j], segments, row_start[row], row_start[row + 1],
                    )
            for q in range(n):
                trial[q] = 2.0 * a[q] - before[q]
            tolerance = -1.0
            converged = False
            inverse = &inverses[owner[i], 0, 0]
            for it in range(max_iter):
                for row in range(n):
                    residual[row] = rhs[row] - _row_dot(
                        &effective[row, 0], &trial[0], segments, row_start[row], row_start[row + 1]
                    )
                for row in range(n):
                    single[row] = <float>residual[row]
                for row in range(n):
                    delta[row] = _dot_single(inverse + row * n, &single[0], n)
                largest = 0.0
                change = 0.0
                for row in range(n):
                    trial[row] += delta[row]
                    if fabs(delta[row]) > change:
                        change = fabs(delta[row])
                    if fabs(trial[row]) > largest:
                        largest = fabs(trial[row])
                if tolerance < 0.0:
                    tolerance = TOLERANCE_C * largest
                # NaN compares false: a diverging run goes on, and is located by the caller
                if not change > tolerance:
                    converged = True
                    break
            if not converged:
                with gil:
                    return j
            for q in range(n):
                before[q] = a[q]
                a[q] = trial[q]
                v[q] = vp[q] + gh * trial[q]
                x[q] = xp[q] + bh2 * trial[q]
                xs[j, q] = x[q]
                vs[j, q] = v[q]
                accs[j, q] = trial[q]
    return -1


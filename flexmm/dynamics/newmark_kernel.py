"""The compiled inner loop of the streaming Newmark march (numba): one step at a time on
piecewise-polynomial terms, with the effective matrix inverted once per piece.

Newmark's average-acceleration method (β = 1/4, γ = 1/2; `flexmm.dynamics.streaming`)
solves at each step

    E_k a_k = r_k = F_k − C_k ṽ − K_k x̃,   E = M + γh C + βh² K,

with M, C, K given on pieces (the term intervals of the spline, or one piece a step when the
terms are formed at every step): on piece i at d = t − t_i, X(t) = Σ_p X_ip d^(D−1−p)
(Horner's rule; D = 4 for the cubic spline, D = 1 for terms formed at every step). E_k and r_k
are evaluated from the pieces in the loop, so no matrix of every step is ever formed.

Each step's acceleration is the fixed point of a ← a + P_i (r_k − E_k a), P_i = E⁻¹ at the
middle of piece i (inverted and condition-checked by the caller), started from the
extrapolation 2a_{k−1} − a_{k−2} and iterated to ‖Δa‖∞ ≤ `TOLERANCE` ‖a‖∞: E_k differs from the
middle's E by the terms' change over half a term interval, so each iteration gains one to
two digits and the result is the exact Newmark step to round-off. Cost per step O(n²)
instead of O(n³). A step that has not converged after ``max_iter`` iterations is handed
back (the caller solves it directly and goes on).

Compiled with numba (``cache=True``: compiled once per installation, then loaded); the loop
is the method's whole per-step cost, which NumPy pays ~1 µs a call for.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["TOLERANCE", "march_pieces"]

#: Relative size of the last correction at which a step's acceleration is taken as exact.
TOLERANCE = 1e-13


@numba.njit(cache=True, nogil=True)
def march_pieces(
    matrices: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    piece: np.ndarray,
    weights: np.ndarray,
    force: np.ndarray,
    inverses: np.ndarray,
    owner: np.ndarray,
    state: np.ndarray,
    h: float,
    first: int,
    max_iter: int,
    out: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> int:  # pragma: no cover - compiled (its Python source runs only under NUMBA_DISABLE_JIT)
    """Steps ``first`` .. of a block (module docstring), writing x, v, a into ``out`` (three
    (steps, n) arrays) and advancing ``state`` (4, n): x, v, a of the last step done and the
    acceleration of the step before it. Returns −1 when the block is done, else the step
    whose iteration did not converge (``state`` is then that of the step before it).

    Args:
        matrices: E, E′, C, C′, K, K′: (knots, n, n) each, the values and slopes at the
            knots, every matrix transposed (column c of X is X[c]: each inner loop is then
            an axpy over contiguous memory, which the compiler vectorises without
            reordering a sum).
        piece, weights: (steps,) and (steps, 4): step k lies on the piece from knot
            i = piece[k] to i + 1, where X = w₀ X_i + w₁ X′_i + w₂ X_{i+1} + w₃ X′_{i+1}
            (the cubic Hermite basis; a zero weight's knot is not read).
        force: (steps, n) F at the steps.
        inverses, owner: (m, n, n) E⁻¹ (transposed) at a few pieces' middles; piece i
            iterates with inverses[owner[i]].
    """
    e_y, e_s, c_y, c_s, k_y, k_s = matrices
    xs, vs, accs = out
    gh = 0.5 * h
    bh2 = 0.25 * h * h
    c1 = 0.25 * h * h  # (1/2 − β) h²
    c2 = 0.5 * h  # (1 − γ) h
    steps, n = force.shape
    x, v, a, before = state[0], state[1], state[2], state[3]
    effective = np.empty((n, n))
    xp = np.empty(n)
    vp = np.empty(n)
    rhs = np.empty(n)
    trial = np.empty(n)
    residual = np.empty(n)
    delta = np.empty(n)
    for j in range(first, steps):
        i = piece[j]
        w = weights[j]
        _blend(effective, e_y, e_s, i, w)
        for q in range(n):
            xp[q] = x[q] + h * v[q] + c1 * a[q]
            vp[q] = v[q] + c2 * a[q]
        # r = F − C ṽ − K x̃, C and K applied knot by knot (never formed)
        rhs[:] = force[j]
        for p in range(4):
            if w[p] == 0.0:
                continue
            knot = i + p // 2
            damping = c_y[knot] if p % 2 == 0 else c_s[knot]
            stiffness = k_y[knot] if p % 2 == 0 else k_s[knot]
            for col in range(n):
                vc = w[p] * vp[col]
                xc = w[p] * xp[col]
                for row in range(n):
                    rhs[row] -= damping[col, row] * vc + stiffness[col, row] * xc
        for q in range(n):
            trial[q] = 2.0 * a[q] - before[q]
        inverse = inverses[owner[i]]
        tolerance = -1.0
        converged = False
        for _ in range(max_iter):
            residual[:] = rhs
            for col in range(n):
                tc = trial[col]
                for row in range(n):
                    residual[row] -= effective[col, row] * tc
            delta[:] = 0.0
            for col in range(n):
                rc = residual[col]
                for row in range(n):
                    delta[row] += inverse[col, row] * rc
            largest = 0.0
            change = 0.0
            for row in range(n):
                trial[row] += delta[row]
                change = max(change, abs(delta[row]))
                largest = max(largest, abs(trial[row]))
            if tolerance < 0.0:
                tolerance = TOLERANCE * largest
            # NaN compares false: a diverging run goes on, and is located by the caller
            if not change > tolerance:
                converged = True
                break
        if not converged:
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


@numba.njit(cache=True, nogil=True)
def _blend(
    out: np.ndarray, values: np.ndarray, slopes: np.ndarray, i: int, w: np.ndarray
) -> None:  # pragma: no cover - compiled
    """out = w₀ Y_i + w₁ Y′_i + w₂ Y_{i+1} + w₃ Y′_{i+1} (a knot a step: w = (1, 0, 0, 0),
    only Y_i read)."""
    n = out.shape[0]
    if w[1] == 0.0 and w[2] == 0.0 and w[3] == 0.0:
        for col in range(n):
            for row in range(n):
                out[col, row] = w[0] * values[i, col, row]
        return
    y0, s0, y1, s1 = values[i], slopes[i], values[i + 1], slopes[i + 1]
    for col in range(n):
        for row in range(n):
            out[col, row] = (
                w[0] * y0[col, row]
                + w[1] * s0[col, row]
                + w[2] * y1[col, row]
                + w[3] * s1[col, row]
            )

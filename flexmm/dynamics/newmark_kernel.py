"""The compiled inner loop of the streaming Newmark march: one step at a time on the
terms' spline, with the effective matrix inverted once per term interval.

Newmark's average-acceleration method (β = 1/4, γ = 1/2; `flexmm.dynamics.streaming`)
solves at each step

    E_k a_k = r_k = F_k − C_k ṽ − K_k x̃,   E = M + γh C + βh² K,

with E, C, K given by their values and slopes at the knots of the terms' spline (its cubic
Hermite form; a knot a step when the terms are formed at every step): E_k is evaluated at
the step from its piece's two knots, and C ṽ, K x̃ are applied knot by knot, in the loop, so
no matrix of every step is ever formed.

Each step's acceleration is the fixed point of a ← a + P_i (r_k − E_k a), P_i = E⁻¹ at the
middle of a piece (inverted and condition-checked by the caller; held, and applied, in
single precision: it only preconditions the iteration, whose residual r_k − E_k a is formed
in double precision, so the fixed point is the same, on half the bytes), started from the
extrapolation 2a_{k−1} − a_{k−2} and iterated to ‖Δa‖∞ ≤ 1e-13 ‖a‖∞
(``_flexmm_newmark.TOLERANCE``). E_k differs from P_i⁻¹ by the terms' change over half a
term interval, so each iteration gains one to two digits and the result is the exact
Newmark step to round-off. Cost per step O(n²) instead of O(n³). A step that has not
converged after ``max_iter`` iterations is handed back (the caller solves it directly and
goes on).

The loop is compiled (Cython, ``kernels/_flexmm_newmark.pyx``, built by ``pip install``
into the top-level module ``_flexmm_newmark``): it is the method's whole per-step cost, of
which NumPy would pay ~1 µs a call, a few dozen calls a step. `COMPILED` says whether it
is there; without it (a source tree nobody built) the march falls back on its NumPy solver,
with a warning.

Inputs, each C-contiguous float64 unless said (the compiled loop checks their shapes):

* ``matrices``: E, E′, C, C′, K, K′, (knots, n, n) each: the values and slopes at the
  knots (rows contiguous: each inner loop is a dot product over a row, with four running
  sums in a fixed order, so the same bits every run);
* ``row_start`` (n + 1,) and ``segments`` (count, 2) intp (`row_segments`): row i's
  entries that may be non-zero lie in the column spans segments[s] = (c₀, c₁),
  s = row_start[i] .. row_start[i + 1] − 1, in every matrix at every knot; only those are
  read (a refined arm's links couple only through the rigid coordinates: 44 % of the
  entries at 208 coordinates);
* ``piece`` (steps,) intp and ``weights`` (steps, 4): step k lies on the piece from knot
  i = piece[k] to i + 1, where X = w₀ X_i + w₁ X′_i + w₂ X_{i+1} + w₃ X′_{i+1} (the cubic
  Hermite basis; a zero weight's knot is not read);
* ``force`` (steps, n): F at the steps;
* ``inverses`` (m, n, n) float32, ``owner`` (pieces,) intp: E⁻¹ at a few pieces' middles;
  piece i iterates with inverses[owner[i]];
* ``state`` (4, n): x, v, a of the last step done and the acceleration before it, advanced
  in place; ``h`` the step, ``first`` the first step to do, ``max_iter`` the iterations
  before a step is handed back;
* ``out``: (xs, vs, accs), (steps, n) each, written.

It returns −1 when the block is done, else the step whose iteration did not converge
(``state`` is then that of the step before it).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["COMPILED", "march_pieces", "row_segments"]

#: Zeros between two non-zero spans of a row up to which they are read as one span: a
#: cache line of float64 (reading it costs no more than a span's start).
GAP = 8

march_pieces: Callable[..., int] | None
try:
    import _flexmm_newmark
except ImportError:  # pragma: no cover - only an unbuilt source tree
    march_pieces = None
else:
    march_pieces = _flexmm_newmark.march_pieces

#: Whether the compiled loop is installed.
COMPILED = march_pieces is not None


def row_segments(nonzero: np.ndarray, gap: int = GAP) -> tuple[np.ndarray, np.ndarray]:
    """(row_start, segments) of the boolean pattern ``nonzero`` (n, n): each row's runs of
    possibly non-zero columns [c₀, c₁), runs at most ``gap`` zeros apart joined; a row
    with none gets one column (the loop reads at least one entry a row: a zero)."""
    nonzero = np.asarray(nonzero, dtype=bool)
    n = nonzero.shape[0]
    if nonzero.shape != (n, n):
        raise ValueError(f"row_segments: a square pattern is needed, got {nonzero.shape}")
    padded = np.zeros((n, n + 2), dtype=np.int8)
    padded[:, 1:-1] = nonzero
    padded[~nonzero.any(axis=1), 1] = 1  # (an empty row: its first column)
    edges = np.diff(padded, axis=1)
    rows, starts = np.nonzero(edges == 1)  # row by row, in order: the runs' starts ...
    _, ends = np.nonzero(edges == -1)  # ... and their ends, run for run
    # a run joins the one before it when in the same row at most ``gap`` zeros after it
    joined = np.zeros(len(rows), dtype=bool)
    joined[1:] = (rows[1:] == rows[:-1]) & (starts[1:] - ends[:-1] <= gap)
    first = ~joined
    last = np.append(first[1:], True)
    segments = np.stack([starts[first], ends[last]], axis=1).astype(np.intp)
    row_start = np.zeros(n + 1, dtype=np.intp)
    np.cumsum(np.bincount(rows[first], minlength=n), out=row_start[1:])
    return row_start, segments

"""Streaming integration of ``M(t) x'' + C(t) x' + K(t) x = F(t)``: memory flat in
simulated time.

The terms are formed at the term samples (every ``simulation.term_step``) a window at a
time, their spline formed, the steps of a block of the integration grid integrated on it,
the block's outputs handed to a sink, and the block dropped. Nothing of size "steps x n²"
ever exists, not even for a block: the march reads the matrices at the knots.

Interpolation. The samples are those of `flexmm.dynamics.simulate` (a piece from the start
to the end of the motion, one after it): each piece is interpolated by the C² cubic spline
through its samples (not-a-knot, `flexmm.dynamics.cubic_spline`). A window of samples is fitted
around the intervals it serves, with ``pad`` samples beyond them on each side; a C² cubic
spline's dependence on a sample decays by 2 − √3 ≈ 0.268 a knot, so a window's spline
differs from the spline through the whole piece by 0.268^pad (2e-6 for pad = 10) times the
interpolation error itself (the two splines differ only through their end conditions, which
both satisfy to that error), and is that spline when the window holds the whole piece. The
matrices E = M + γh C + βh² K, C and K are kept as their values and slopes at the knots
(the spline's cubic Hermite form, `BlockTerms`); F, the feed-forward and the gains are
evaluated at every step.

Integration. Newmark's average-acceleration method (β = 1/4, γ = 1/2): each step solves

    E_{k+1} a_{k+1} = F_{k+1} − C_{k+1} ṽ − K_{k+1} x̃,   E = M + γ h C + β h² K,
    x̃ = x_k + h v_k + (1/2 − β) h² a_k,   ṽ = v_k + (1 − γ) h a_k,
    v_{k+1} = ṽ + γ h a_{k+1},   x_{k+1} = x̃ + β h² a_{k+1}.

Two ways of solving it, equal to round-off (tested):

* ``refined`` (the default): E inverted once per term interval (or per few intervals for
  large systems), at an interval's middle, and each step's acceleration found by the
  iteration a ← a + E_j⁻¹ (r − E_k a) to ‖Δa‖∞ ≤ 1e-13 ‖a‖∞, E_k and r evaluated at the
  step from the knots, in a compiled loop (`flexmm.dynamics.newmark_kernel`). A step whose
  iteration does not converge in ``MAX_REFINE`` iterations is solved directly. Cost per
  step O(n²) instead of O(n³), and no matrix of every step formed;
* ``direct`` (the reference it is tested against): E_k⁻¹ for every step of a block at once
  (batched, with a condition check), and the step as one product with its transition
  matrix, z_{k+1} = T_k z_k + b_k on z = (x, v, a).

With nonlinear terms f(x, v) each step is Newton-iterated as in
`flexmm.dynamics.integrator` (its module docstring), block by block.
"""

from __future__ import annotations

import dataclasses
import itertools
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar, cast

import numpy as np

from flexmm.dynamics.cubic_spline import cubic_pieces, knot_slopes
from flexmm.dynamics.integrator import (
    _check_divergence,
    _inverse,
    _sum_forces,
    newton_step,
    prescribed_reaction,
)
from flexmm.dynamics.newmark_kernel import COMPILED, march_pieces, row_segments
from flexmm.dynamics.nonlinear import NonlinearForce
from flexmm.dynamics.perturbation import TermHistory
from flexmm.errors import DivergenceError, FlexmmWarning

__all__ = ["Block", "BlockTerms", "TermStream", "march"]

#: Steps a piece × this = coordinates an inverse of E serves one piece for (`_refined`).
_STRIDE_DIVISOR = 4
#: Bytes the NumPy solvers' matrices at every step may take (`_chunks`).
_MATRIX_BYTES = 16e6
_NOT_BUILT = (
    "flexmm's compiled march (_flexmm_newmark) is not built: install flexmm with pip "
    "(pip install -e . in a source tree), which compiles it"
)
#: Iterations of the refined solve before a step is solved directly.
MAX_REFINE = 40
_FIELDS = ("M", "C", "K", "F", "feedforward", "gain_q", "gain_v")
_VECTORS = ("F", "feedforward", "gain_q", "gain_v")  # fields interpolated at every step
_T = TypeVar("_T")
# (x, v, a) of the free coordinates; a block's (M, C, K, F) on them
_State = tuple[np.ndarray, np.ndarray, np.ndarray]
_Matrices = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


@dataclass(frozen=True)
class Block:
    """Integrated grid steps ``start`` .. ``start + len(t) − 1`` and their terms.

    Attributes:
        start: index of the first step on the integration grid.
        terms: the terms at these steps (``terms.t`` their times).
        x, v, a: (steps, n) coordinates, rates, accelerations.
        reaction: (steps, n) forces holding the prescribed coordinates (zero elsewhere).
        nonlinear_force: (steps, n) Σ f (None without nonlinear terms).
        newton_iterations: (steps,) (None without nonlinear terms).
    """

    start: int
    terms: BlockTerms
    x: np.ndarray
    v: np.ndarray
    a: np.ndarray
    reaction: np.ndarray
    nonlinear_force: np.ndarray | None = None
    newton_iterations: np.ndarray | None = None


@dataclass(frozen=True)
class BlockTerms:
    """The terms on a block of grid steps ``t``: F, the feed-forward and the gains at every
    step; the matrices E = M + γh C + βh² K, C and K on the pieces between knots, as their
    values and slopes at the knots (cubic Hermite form, which the compiled march reads:
    `flexmm.dynamics.newmark_kernel`). Step k lies
    on the piece from knot ``piece[k]`` to the next, where
    X = w₀ X_i + w₁ X′_i + w₂ X_{i+1} + w₃ X′_{i+1} with w = ``weights[k]``; terms formed at
    every step are a knot a step with w = (1, 0, 0, 0). `matrices` and `rows` evaluate M, C,
    K at every step (M as E − γh C − βh² K).

    Attributes:
        t: (steps,) s. piece: (steps,) int. weights: (steps, 4).
        matrices_at_knots: E, E′, C, C′, K, K′, (knots, n, n) each.
        widths: (pieces,) the pieces' widths, s; None: a knot a step (`at_steps`).
        h: the step, s (E's γh and βh²).
        F: (steps, n). feedforward: (steps, joints). gain_q, gain_v: (steps, joints, n).
        nonzero: (n, n) bool: the entries that may be non-zero in any matrix at any knot
            (the march reads only those).
    """

    t: np.ndarray
    piece: np.ndarray
    weights: np.ndarray
    matrices_at_knots: tuple[np.ndarray, ...]
    widths: np.ndarray | None
    h: float
    F: np.ndarray
    feedforward: np.ndarray
    gain_q: np.ndarray
    gain_v: np.ndarray
    nonzero: np.ndarray

    @classmethod
    def at_steps(cls, terms: TermHistory, h: float) -> BlockTerms:
        """Terms formed at every step: a knot a step."""
        steps = len(terms.t)
        gh, bh2, _, _ = _coefficients(h)
        effective = terms.M + gh * terms.C
        effective += bh2 * terms.K
        matrices = [np.ascontiguousarray(x) for x in (effective, terms.C, terms.K)]
        nonzero = _nonzero((terms.M, terms.C, terms.K))
        weights = np.zeros((steps, 4))
        weights[:, 0] = 1.0
        knots = tuple(x for matrix in matrices for x in (matrix, matrix))  # (slopes unread)
        return cls(
            terms.t,
            np.arange(steps, dtype=np.int64),
            weights,
            knots,
            None,
            h,
            terms.F,
            terms.feedforward,
            terms.gain_q,
            terms.gain_v,
            nonzero,
        )

    def with_force(self, force: np.ndarray) -> BlockTerms:
        """The same terms with F replaced (e.g. sensor noise added)."""
        return dataclasses.replace(self, F=force)

    @property
    def pieces(self) -> int:
        """The pieces between the knots (a knot a step: one a step)."""
        knots = len(self.matrices_at_knots[0])
        return knots if self.widths is None else knots - 1

    def middle(self, pieces: np.ndarray) -> np.ndarray:
        """E at the middle of the pieces ``pieces`` (len, n, n): the Hermite form at ½,
        ½ (E_i + E_{i+1}) + w/8 (E′_i − E′_{i+1}) (a knot a step: E there)."""
        values, slopes = self.matrices_at_knots[:2]
        pieces = np.asarray(pieces)
        if self.widths is None:
            return cast(np.ndarray, values[pieces])
        here: np.ndarray | slice = pieces
        after: np.ndarray | slice = pieces + 1
        first, count = (int(pieces[0]), len(pieces)) if len(pieces) else (0, 0)
        if count and np.array_equal(pieces, np.arange(first, first + count)):
            # consecutive pieces (an inverse a piece): views, not four indexed copies
            here, after = slice(first, first + count), slice(first + 1, first + 1 + count)
        quarter_half = 0.25 * (0.5 * self.widths[here, None, None])
        # the same operations as 0.5 (E_i + E_{i+1}) + q (E'_i − E'_{i+1}), in place: two
        # temporaries of the pieces' matrices, not five
        out: np.ndarray = np.add(values[here], values[after])
        out *= 0.5
        change = np.subtract(slopes[here], slopes[after])
        change *= quarter_half
        out += change
        return out

    def _evaluate(self, index: int, rows: np.ndarray | slice, steps: slice) -> np.ndarray:
        """Matrix ``index`` (0 E, 1 C, 2 K), its rows ``rows``, at the steps ``steps``:
        (steps, len(rows), n)."""
        values, slopes = self.matrices_at_knots[2 * index : 2 * index + 2]
        piece, weights = self.piece[steps], self.weights[steps]
        last = len(values) - 1
        out: np.ndarray | None = None
        for p, source in enumerate((values, slopes, values, slopes)):
            weight = weights[:, p]
            if not weight.any():
                continue
            knot = np.minimum(piece + p // 2, last)
            term = weight[:, None, None] * source[:, rows][knot]  # the rows at the knots first
            out = term if out is None else out + term
        assert out is not None  # w₀ or w₂ is never zero on a whole block
        return out

    def matrices(self, steps: slice = slice(None)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """M, C, K (steps, n, n) at the steps ``steps``."""
        return self._mass_damping_stiffness(slice(None), steps)

    def effective(self, steps: slice) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """E, C, K (steps, n, n) at the steps ``steps``, as the march reads them."""
        e, c, k = (self._evaluate(i, slice(None), steps) for i in range(3))
        return e, c, k

    def rows(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The rows ``rows`` of M, C, K (steps, len(rows), n) at every step."""
        return self._mass_damping_stiffness(rows, slice(None))

    def _mass_damping_stiffness(
        self, rows: np.ndarray | slice, steps: slice
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        gh, bh2, _, _ = _coefficients(self.h)
        effective, damping, stiffness = (self._evaluate(i, rows, steps) for i in range(3))
        mass = effective - gh * damping
        mass -= bh2 * stiffness
        return mass, damping, stiffness


def _nonzero(matrices: Sequence[np.ndarray]) -> np.ndarray:
    """(n, n) bool: the entries non-zero in any of the stacks ``matrices`` (..., n, n) at any
    sample. A spline's values and slopes are linear in its samples, so an entry zero at
    every sample is zero in them too (and NaN counts as non-zero)."""
    out = np.zeros(matrices[0].shape[-2:], dtype=bool)
    for matrix in matrices:
        out |= (matrix != 0).reshape(-1, *out.shape).any(axis=0)
    return out


def _horner(pieces: np.ndarray, piece: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """Σ_p X_p d^(D−1−p) at each step: ``pieces`` (pieces, D, ...), step k on ``piece[k]``
    at d = ``offset[k]``; (steps, ...)."""
    shape = (len(piece),) + (1,) * (pieces.ndim - 2)
    d = offset.reshape(shape)
    out = np.array(pieces[piece, 0])
    for p in range(1, pieces.shape[1]):
        out *= d
        out += pieces[piece, p]
    return out


def _hermite(d: np.ndarray, width: np.ndarray) -> np.ndarray:
    """The cubic Hermite basis (N, 4) at d ∈ [0, width] of a piece of ``width``: weights of
    the values and slopes at its two ends (y_i, y′_i, y_{i+1}, y′_{i+1})."""
    t = d / width
    t2, t3 = t * t, t * t * t
    return np.stack(
        [1 - 3 * t2 + 2 * t3, width * (t - 2 * t2 + t3), 3 * t2 - 2 * t3, width * (t3 - t2)],
        axis=1,
    )


class TermStream:
    """The terms on consecutive blocks of the integration grid ``times``.

    Args:
        history: ``history(times) -> TermHistory`` (e.g. `PerturbationModel.history`).
        times: the uniform integration grid, s.
        term_step: the term samples' spacing, s (≤ the step: formed at every step).
        duration: end of the commanded motion, s (a break of the interpolation).
        noise: (steps, s) forcing added to the last s rows of F (sensor noise), or None.
        budget: bytes a window of samples or a block of steps may take (about).
        pad: samples beyond a window's intervals on each side.
        first: ``history(times[:1])`` if the caller has formed it (it sizes the windows;
            otherwise formed here: a call's fixed cost is ~5 ms for S5).
    """

    def __init__(
        self,
        history: Callable[[np.ndarray], TermHistory],
        times: np.ndarray,
        term_step: float,
        duration: float,
        *,
        noise: np.ndarray | None = None,
        budget: float = 12e6,
        pad: int = 10,
        first: TermHistory | None = None,
    ):
        self.history = history
        self.times = np.asarray(times, dtype=float)
        self.step = float(self.times[1] - self.times[0])
        self.term_step = float(term_step)
        self.duration = float(duration)
        self.noise = noise
        self.budget = float(budget)
        self.pad = int(pad)
        # bytes of a field at one instant (`_field_bytes`)
        self._per_sample: dict[str, int] | None = None
        if first is not None:
            self._per_sample = {f: getattr(first, f).nbytes for f in _FIELDS}

    def _field_bytes(self) -> dict[str, int]:
        """Bytes of each field at one instant (that instant formed once)."""
        if self._per_sample is None:
            first = self.history(self.times[:1])
            self._per_sample = {f: getattr(first, f).nbytes for f in _FIELDS}
        return self._per_sample

    def _sample_bytes(self) -> float:
        return float(sum(self._field_bytes().values()))

    def _max_steps(self, *, interpolated: bool) -> int:
        """Steps a block: terms formed at every step hold every step's matrices (a block's
        terms and the solver's copies: ~4 instants' worth); interpolated ones only the
        vectors and gains at every step (the march's x, v, a and reactions beside them: ~8
        vectors' worth), the matrices at the knots."""
        if not interpolated:
            per_step = 4 * self._sample_bytes()
        else:
            size = self._field_bytes()
            per_step = 8 * (sum(size[f] for f in _VECTORS) + 3 * size["F"])
        return int(max(16, min(4096, self.budget // per_step)))

    def blocks(self) -> Iterator[tuple[int, BlockTerms]]:
        """(first grid index, terms) of consecutive blocks covering the whole grid."""
        n = len(self.times)
        if self.term_step <= self.step:
            size = self._max_steps(interpolated=False)
            for start in range(0, n, size):
                terms = BlockTerms.at_steps(
                    self.history(self.times[start : start + size]), self.step
                )
                yield start, self._noisy(start, terms)
            return
        t_end = self.times[-1]
        edges = [0.0, *([self.duration] if 0 < self.duration < t_end else []), t_end]
        pieces = list(itertools.pairwise(edges))
        for p, (lo, hi) in enumerate(pieces):
            knots = np.linspace(lo, hi, max(4, int(np.ceil((hi - lo) / self.term_step)) + 1))
            # the grid times of this piece: a break belongs to the later piece
            first = int(np.searchsorted(self.times, lo - 1e-12, side="left"))
            if p + 1 < len(pieces):
                stop = int(np.searchsorted(self.times, hi - 1e-12, side="left"))
            else:
                stop = n
            yield from self._piece(knots, first, stop)

    def _piece(self, knots: np.ndarray, first: int, stop: int) -> Iterator[tuple[int, BlockTerms]]:
        m = len(knots) - 1  # intervals
        per_sample = self._sample_bytes()
        # the samples, their stack and the spline's four coefficients: ~6 instants' worth
        # (sized when every interval's coefficients were held at once; kept, since the
        # windows shape the fit: `_Interpolant` now holds the slopes, a quarter of them)
        window = int(max(4 * self.pad, self.budget // (6 * per_sample)))
        if window >= m + 1:  # the whole piece at once: the spline through all its samples
            core = [(0, m)]
        else:
            width = max(1, window - 2 * self.pad - 1)
            core = [(i, min(i + width, m)) for i in range(0, m, width)]
        max_steps = self._max_steps(interpolated=True)
        buffer: TermHistory | None = None
        b0 = 0  # the samples b0 .. b0 + len(buffer.t) − 1, kept for overlaps
        for i0, i1 in core:
            j0, j1 = max(0, i0 - self.pad), min(m, i1 + self.pad)
            if buffer is None:
                buffer, b0 = self.history(knots[j0 : j1 + 1]), j0
            else:
                b1 = b0 + len(buffer.t) - 1
                kept = _rows(buffer, slice(j0 - b0, j1 - b0 + 1))
                if j1 > b1:
                    # the overlap copied out: the last window's samples go before the new
                    # ones are formed
                    kept, buffer = _rows(kept, slice(None), copy=True), None
                    kept = _stack((kept, self.history(knots[b1 + 1 : j1 + 1])))
                buffer, b0 = kept, j0
            lo = first if i0 == 0 else int(np.searchsorted(self.times, knots[i0] - 1e-12))
            hi = stop if i1 == m else int(np.searchsorted(self.times, knots[i1] - 1e-12))
            hi = min(hi, stop)
            interpolate = _Interpolant(buffer, self.step, (i0 - j0, i1 - j0))
            for start in range(lo, hi, max_steps):
                end = min(start + max_steps, hi)
                yield start, self._noisy(start, interpolate(self.times[start:end]))
            del interpolate  # before the next window's samples and spline: never two at once

    def _noisy(self, start: int, terms: BlockTerms) -> BlockTerms:
        if self.noise is None:
            return terms
        noise = self.noise[start : start + len(terms.t)]
        force = np.array(terms.F)
        force[:, force.shape[1] - noise.shape[1] :] += noise
        return terms.with_force(force)


def _rows(history: TermHistory, rows: slice, *, copy: bool = False) -> TermHistory:
    """The samples ``rows`` of ``history``: views, or with ``copy`` their own arrays."""
    take = np.array if copy else np.asarray
    return TermHistory(*(take(getattr(history, f)[rows]) for f in ("t", *_FIELDS)))


def _stack(rows: Sequence[TermHistory]) -> TermHistory:
    return TermHistory(
        *(np.concatenate([getattr(row, f) for row in rows]) for f in ("t", *_FIELDS))
    )


class _Interpolant:
    """The C² cubic spline (not-a-knot) through a window of samples (as
    `TermHistory.resampled` does for a piece). ``core`` (i0, i1): the intervals it is
    evaluated on (default all), the others only shape the fit; ``h``: the step (E's γh
    and βh²).

    The matrices E = M + γh C + βh² K, C and K are kept as their values and slopes at the
    core's knots (`BlockTerms`), which the march
    reads directly. The vectors and gains that vary over the window are fitted together,
    their slopes kept, and their four coefficients formed only for the block of steps that
    needs them (`__call__`); a vector constant over the window is broadcast."""

    def __init__(self, samples: TermHistory, h: float, core: tuple[int, int] | None = None):
        self.count = len(samples.t)
        self.h = float(h)
        i0, i1 = (0, self.count - 1) if core is None else core
        self.core = (i0, i1)
        self.all_knots = np.asarray(samples.t, dtype=float)
        self.knots = self.all_knots[i0 : i1 + 1]
        gh, bh2, _, _ = _coefficients(self.h)
        self.nonzero = _nonzero((samples.M, samples.C, samples.K))
        # in C order, a sample's matrix contiguous (as `PerturbationModel.history` forms
        # them; a caller's may not be): the march reads them row by row
        effective = np.multiply(samples.C, gh, order="C")
        effective += samples.M
        effective += bh2 * samples.K
        self.matrices: list[np.ndarray] = []
        for given in (effective, samples.C, samples.K):
            matrix = np.ascontiguousarray(given)
            flat = matrix.reshape(self.count, -1)
            self.matrices += [
                matrix[i0 : i1 + 1],
                knot_slopes(self.all_knots, flat, (i0, i1)).reshape(-1, *matrix.shape[1:]),
            ]
        del effective
        self.constant: dict[str, np.ndarray] = {}
        self.varying: list[str] = []
        for name in _VECTORS:
            values = getattr(samples, name)
            if np.all(values == values[:1]):
                self.constant[name] = values[:1]
            else:
                self.varying.append(name)
        self.shapes = {name: getattr(samples, name).shape[1:] for name in _VECTORS}
        self.sizes = [int(np.prod(self.shapes[name])) for name in self.varying]
        # each varying vector's samples (count, size) and slopes at the core's knots
        self.values = [
            getattr(samples, name).reshape(self.count, size)
            for name, size in zip(self.varying, self.sizes, strict=True)
        ]
        self.slopes = [knot_slopes(self.all_knots, v, (i0, i1)) for v in self.values]

    def __call__(self, times: np.ndarray) -> BlockTerms:
        """The terms on the sorted ``times`` (`BlockTerms`)."""
        knots = self.knots
        index = np.clip(np.searchsorted(knots, times, side="right") - 1, 0, len(knots) - 2)
        first, last = int(index[0]), int(index[-1])
        offset = times - knots[index]
        widths = np.diff(knots)
        weights = _hermite(offset, widths[index])
        # the matrices at the block's knots first .. last + 1 (views)
        at_knots = tuple(x[first : last + 2] for x in self.matrices)
        fields = {
            name: np.broadcast_to(value, (len(times), *self.shapes[name]))
            for name, value in self.constant.items()
        }
        if self.varying:
            coef = np.empty((last + 1 - first, 4, sum(self.sizes)))
            start = 0
            for values, slopes, size in zip(self.values, self.slopes, self.sizes, strict=True):
                part = coef[:, :, start : start + size]
                cubic_pieces(
                    self.all_knots, values, slopes[first : last + 2], self.core[0] + first, part
                )
                start += size
            out = _horner(coef, index - first, offset)
            start = 0
            for name, size in zip(self.varying, self.sizes, strict=True):
                fields[name] = out[:, start : start + size].reshape(len(times), *self.shapes[name])
                start += size
        return BlockTerms(
            times,
            (index - first).astype(np.int64),
            weights,
            at_knots,
            widths[first : last + 1],
            self.h,
            fields["F"],
            fields["feedforward"],
            fields["gain_q"],
            fields["gain_v"],
            self.nonzero,
        )


def march(
    blocks: Iterator[tuple[int, BlockTerms | TermHistory]],
    x0: np.ndarray,
    v0: np.ndarray,
    sink: Callable[[Block], None],
    step: float,
    *,
    prescribed: np.ndarray | None = None,
    bound: float = 1e6,
    names: tuple[str, ...] | None = None,
    progress: Callable[[float], None] | None = None,
    total_steps: int | None = None,
    nonlinear: Sequence[NonlinearForce] = (),
    tol: float = 1e-10,
    max_iter: int = 30,
    solver: str = "auto",
    runaway: Callable[[int, np.ndarray, np.ndarray], None] | None = None,
) -> None:
    """Integrate block by block with the fixed ``step`` h (module docstring), handing each
    integrated `Block` to ``sink``; the first block starts at t = 0 with
    M(0) a₀ = F − C v₀ − K x₀ (+ Σ f). ``blocks`` yields (first grid step, terms), the terms
    as `BlockTerms` (`TermStream.blocks`) or a `TermHistory` at every step.

    Args:
        solver: "refined" (`flexmm.dynamics.newmark_kernel`: E inverted once per term
            interval, compiled), "direct" (E_k⁻¹ at every step, batched NumPy: the reference
            it is tested against, 3-10× slower) or "auto" ("refined"; "direct", with a
            warning, where the compiled loop was not built).
        total_steps: grid steps of the run, for ``progress``.
        runaway: ``runaway(start, times, x)`` on each integrated block before the absolute
            ``bound`` check: raises a `DivergenceError` for a state that is absurd relative
            to the system (e.g. `flexmm.dynamics.validity.first_runaway`), at its first step.

    Raises:
        DivergenceError: as `flexmm.dynamics.integrator.integrate_history`.
    """
    x0 = np.asarray(x0, dtype=float)
    v0 = np.asarray(v0, dtype=float)
    h = float(step)
    n = len(x0)
    fixed = np.zeros(n, dtype=bool)
    if prescribed is not None:
        fixed[np.asarray(prescribed, dtype=int)] = True
    free = np.flatnonzero(~fixed)
    nonlinear = tuple(nonlinear)
    if solver not in ("direct", "refined", "auto"):
        raise ValueError(f"solver must be 'direct', 'refined' or 'auto', got {solver!r}")
    if solver != "direct" and not COMPILED:  # pragma: no cover - only an unbuilt tree
        if solver == "refined":
            raise ModuleNotFoundError(_NOT_BUILT)
        warnings.warn(f"{_NOT_BUILT}; using the NumPy march", FlexmmWarning, stacklevel=2)
    solver = "refined" if COMPILED and solver != "direct" else "direct"
    state: _State | None = None  # (x, v, a) of the free coordinates at the last step
    before: np.ndarray | None = None  # the free accelerations a step before the last
    # a window's pattern and its free rows' segments (`row_segments`), for its blocks
    pattern: tuple[np.ndarray, tuple[np.ndarray, np.ndarray]] | None = None
    for start, given in blocks:
        terms = BlockTerms.at_steps(given, h) if isinstance(given, TermHistory) else given
        count = len(terms.t)
        x, v, a = np.zeros((count, n)), np.zeros((count, n)), np.zeros((count, n))
        forces: np.ndarray | None = None
        iterations: np.ndarray | None = None
        if nonlinear:
            forces = np.zeros((count, n))
            iterations = np.zeros(count, dtype=int)
        if free.size:
            f = terms.F if free.size == n else terms.F[:, free]
            first = 0
            if state is None:  # t = 0
                xf, vf = x0[free], v0[free]
                total = np.zeros(n)
                if forces is not None:  # nonlinear terms
                    full_x, full_v = np.zeros(n), np.zeros(n)
                    full_x[free], full_v[free] = xf, vf
                    total, _, _ = _sum_forces(nonlinear, 0, full_x, full_v)
                    forces[0] = total
                m0, c0, k0 = (_free(matrix[0], free) for matrix in terms.matrices(slice(0, 1)))
                inv0 = _inverse(m0[None], terms.t[:1])[0]  # the first block starts at 0
                a0 = inv0 @ (f[0] + total[free] - c0 @ vf - k0 @ xf)
                x[0, free], v[0, free], a[0, free] = xf, vf, a0
                state = (xf.copy(), vf.copy(), a0)
                first = 1
            if first < count:
                if solver == "direct" or forces is not None:  # NumPy, matrices at steps
                    xs, vs, accs = (np.empty((count - first, free.size)) for _ in range(3))
                    for lo, hi in _chunks(first, count, free.size):
                        part, done = slice(lo, hi), slice(lo - first, hi - first)
                        mass, damping, stiffness = (_free(x, free) for x in terms.matrices(part))
                        matrices = (mass, damping, stiffness, f[part])
                        if forces is not None and iterations is not None:  # nonlinear terms
                            xs[done], vs[done], accs[done], forces[part], iterations[part] = (
                                _newton(
                                    matrices,
                                    state,
                                    free,
                                    n,
                                    nonlinear,
                                    terms.t[part],
                                    start + lo,
                                    h,
                                    (tol, max_iter, names),
                                )
                            )
                        else:
                            xs[done], vs[done], accs[done] = _on_grid(
                                start + lo, _direct, matrices, state, terms.t[part], h
                            )
                        state = (xs[done][-1], vs[done][-1], accs[done][-1])
                else:
                    if pattern is None or pattern[0] is not terms.nonzero:
                        pattern = (terms.nonzero, row_segments(_free(terms.nonzero, free)))
                    xs, vs, accs, before = _on_grid(
                        start, _refined, terms, free, f, first, state, before, h, pattern[1]
                    )
                x[first:, free], v[first:, free], a[first:, free] = xs, vs, accs
                state = (xs[-1].copy(), vs[-1].copy(), accs[-1].copy())
            del f  # (a copy of the free rows: the block's terms are dropped below)
            if runaway is not None:
                runaway(start, terms.t, x)
            _on_grid(start, _check_divergence, x, v, terms.t, bound, names)
        reaction = prescribed_reaction(terms, x, v, a, fixed, forces)
        sink(Block(start, terms, x, v, a, reaction, forces, iterations))
        # this block's terms go before the next block is formed, not while it is
        del terms, given
        if progress is not None and total_steps:
            progress(min(1.0, (start + count - 1) / total_steps))


def _chunks(first: int, count: int, size: int) -> Iterator[tuple[int, int]]:
    """Spans of the steps first .. count − 1 whose three matrices at every step (and the
    solver's copies of them) take at most `_MATRIX_BYTES`."""
    rows = max(1, int(_MATRIX_BYTES // (6 * 8 * size * size)))
    for lo in range(first, count, rows):
        yield lo, min(lo + rows, count)


def _free(matrix: np.ndarray, free: np.ndarray) -> np.ndarray:
    """The free rows and columns of ``matrix`` (..., n, n); itself when all are free."""
    if free.size == matrix.shape[-1]:
        return matrix
    return matrix[..., free[:, None], free]


def _inverses(effective: np.ndarray, times: np.ndarray) -> np.ndarray:
    """`flexmm.dynamics.integrator._inverse` (batched, condition-checked), a failure located
    at its own matrix (a batched inverse that fails does not say which)."""
    try:
        return _inverse(effective, times)
    except DivergenceError as error:
        for k in range(len(effective)):
            try:
                _inverse(effective[k : k + 1], times[k : k + 1])
            except DivergenceError as single:
                raise DivergenceError(
                    single.time, k, single.coordinate, single.norm, single.hint
                ) from None
        raise error from None


def _on_grid(offset: int, function: Callable[..., _T], *args: Any) -> _T:
    """``function(*args)``, a `DivergenceError`'s step counted on the integration grid (the
    block's steps start at ``offset``)."""
    try:
        return function(*args)
    except DivergenceError as error:
        raise DivergenceError(
            error.time, error.step + offset, error.coordinate, error.norm, error.hint, error.what
        ) from None


def _coefficients(h: float) -> tuple[float, float, float, float]:
    beta, gamma = 0.25, 0.5
    return gamma * h, beta * h * h, (0.5 - beta) * h * h, (1 - gamma) * h


def _direct(
    matrices: _Matrices, state: _State, times: np.ndarray, h: float, sub: int = 32
) -> _State:
    """Batched S_k = E_k⁻¹, G_k = S_k [K_k C_k] and g_k = S_k F_k, and the step as one product
    a step on the predictor p = (x̃, ṽ) of the next step: a_k = g_k − G_k p_{k−1},
    x_k = x̃ + βh² a_k, v_k = ṽ + γh a_k and
    p_k = (x̃ + h ṽ + (βh² + γh² + (½ − β)h²) a_k, ṽ + (γh + (1 − γ)h) a_k), i.e.
    (p_k, 1, a_k) = T_k (p_{k−1}, 1) with T_k (3n + 1) × (2n + 1); ``sub`` steps at a time
    (cache-sized)."""
    m, c, k, f = matrices
    gh, bh2, c1, c2 = _coefficients(h)
    l1, l2 = bh2 + h * gh + c1, gh + c2
    steps, nf = f.shape
    np2 = 2 * nf
    rone, ra = np2, slice(np2 + 1, 3 * nf + 1)
    rx, rv = slice(0, nf), slice(nf, np2)
    # p_k without its a_k share, (x̃ + h ṽ, ṽ): 3n entries of T_k, by their flat indices
    diagonal = np.arange(nf)
    rows = np.concatenate([diagonal, diagonal, nf + diagonal])
    columns = np.concatenate([diagonal, nf + diagonal, nf + diagonal])
    flat = rows * (np2 + 1) + columns
    shift = np.concatenate([np.ones(nf), np.full(nf, h), np.ones(nf)])
    x, v, a = state
    out = np.empty((steps + 1, 3 * nf + 1))  # rows (p, 1, a); row 0 the predictor of state
    out[0, rx] = x + h * v + c1 * a
    out[0, rv] = v + c2 * a
    out[0, rone] = 1.0
    size = min(sub, steps)
    buffer = np.zeros((size, 3 * nf + 1, np2 + 1))
    buffer[:, rone, -1] = 1.0
    effective = np.empty((size, nf, nf))
    scratch = np.empty((size, nf, nf))
    negative = np.empty((size, nf, np2 + 1))  # −[K C], F
    for lo in range(0, steps, sub):
        hi = min(lo + sub, steps)
        s = hi - lo
        transition, e, neg = buffer[:s], effective[:s], negative[:s]
        np.multiply(c[lo:hi], gh, out=e)
        e += m[lo:hi]
        e += np.multiply(k[lo:hi], bh2, out=scratch[:s])
        inverse = _on_grid(lo, _inverses, e, times[lo:hi])
        np.negative(k[lo:hi], out=neg[:, :, rx])
        np.negative(c[lo:hi], out=neg[:, :, rv])
        neg[:, :, -1] = f[lo:hi]
        new = transition[:, ra]
        np.matmul(inverse, neg, out=new)  # a_k = (−G_k, g_k) (p_{k−1}, 1)
        np.multiply(new, l1, out=transition[:, rx])
        np.multiply(new, l2, out=transition[:, rv])
        transition.reshape(s, -1)[:, flat] += shift
        with np.errstate(over="ignore", invalid="ignore"):  # divergence is located later
            for j in range(lo, hi):
                np.matmul(transition[j - lo], out[j, : np2 + 1], out=out[j + 1])
    with np.errstate(over="ignore", invalid="ignore"):
        accs = out[1:, ra]
        xs = out[:-1, rx] + bh2 * accs
        vs = out[:-1, rv] + gh * accs
    return xs, vs, np.ascontiguousarray(accs)


def _refined(
    terms: BlockTerms,
    free: np.ndarray,
    force: np.ndarray,
    first: int,
    state: _State,
    before: np.ndarray | None,
    h: float,
    segments: tuple[np.ndarray, np.ndarray],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Steps ``first`` .. of the block by `flexmm.dynamics.newmark_kernel.march_pieces`
    (``segments``: its (row_start, segments) on the free coordinates): E
    inverted (condition-checked) at the middle of every ``stride``-th piece, each step
    iterated to the exact Newmark step; a step whose iteration does not converge is solved
    directly. Returns x, v, a of those steps and the acceleration before the last. A
    `DivergenceError` counts its step in the block.

    An inverse costs ~n³ and a step's iteration ~20 n², so from n = 2 × `_STRIDE_DIVISOR` ×
    steps a piece (80 coordinates at 10 steps a piece) an inverse serves several pieces
    (``stride`` = n // (`_STRIDE_DIVISOR` × steps a piece)): the iteration then starts a
    little farther from E_k, for fewer n³ inverses (the march alone, measured: 1.11 s with
    stride 5 at 208 coordinates against 1.29 s with stride 1; 0.21 against 0.25 s at 99,
    stride 2 against 1)."""
    e_y, e_s, c_y, c_s, k_y, k_s = (
        np.ascontiguousarray(_free(x, free)) for x in terms.matrices_at_knots
    )
    at_knots = (e_y, e_s, c_y, c_s, k_y, k_s)
    steps, nf = force.shape
    pieces = terms.pieces
    stride = max(1, nf // max(1, _STRIDE_DIVISOR * steps // max(1, pieces)))
    owner = (np.arange(pieces) // stride).astype(np.intp)
    centres = np.minimum(np.arange(0, pieces, stride) + stride // 2, pieces - 1)
    # each centre piece's first step of the block (a failure is reported there)
    starts = np.minimum(np.searchsorted(terms.piece, centres), steps - 1)
    try:
        # single precision: P only preconditions the iteration, whose fixed point is the
        # exact step (half the bytes of its product, the step's largest read)
        inverses = np.ascontiguousarray(
            _inverses(_free(terms.middle(centres), free), terms.t[starts]), dtype=np.float32
        )
    except DivergenceError as error:
        step = int(starts[error.step])
        raise DivergenceError(
            float(terms.t[step]), step, error.coordinate, error.norm, error.hint
        ) from None
    xs, vs, accs = (np.empty((steps, nf)) for _ in range(3))
    x, v, a = state
    # x, v, a of the last step and the acceleration before it (none at t = 0: a itself)
    work = np.stack([x, v, a, a if before is None else before])
    force = np.ascontiguousarray(force)
    piece = np.ascontiguousarray(terms.piece, dtype=np.intp)
    weights = np.ascontiguousarray(terms.weights, dtype=float)
    gh, bh2, c1, c2 = _coefficients(h)
    assert march_pieces is not None  # (`march` chose this solver only when it is built)
    row_start, spans = segments
    j = first
    while True:
        j = march_pieces(
            at_knots, row_start, spans, piece, weights, force, inverses, owner, work, h, j,
            MAX_REFINE, (xs, vs, accs),
        )  # fmt: skip
        if j < 0:
            break
        # not converged (the terms change fast over this piece): this step solved directly
        x, v, a = work[0], work[1], work[2]
        x_pred = x + h * v + c1 * a
        v_pred = v + c2 * a
        effective, damping, stiffness = (
            _free(matrix[0], free) for matrix in terms.effective(slice(j, j + 1))
        )
        inverse = _on_grid(j, _inverses, effective[None], terms.t[j : j + 1])[0]
        new = inverse @ (force[j] - damping @ v_pred - stiffness @ x_pred)
        work[3] = a
        work[2] = new
        work[1] = v_pred + gh * new
        work[0] = x_pred + bh2 * new
        xs[j], vs[j], accs[j] = work[0], work[1], work[2]
        j += 1
    return xs[first:], vs[first:], accs[first:], work[3].copy()


def _newton(
    matrices: _Matrices,
    state: _State,
    free: np.ndarray,
    n: int,
    nonlinear: Sequence[NonlinearForce],
    times: np.ndarray,
    first_step: int,
    h: float,
    options: tuple[float, int, tuple[str, ...] | None],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Newton-Newmark over a block (as `flexmm.dynamics.integrator._march_newton`)."""
    m, c, k, f = matrices
    tol, max_iter, names = options
    gh, bh2, c1, c2 = _coefficients(h)
    steps = len(times)
    effective = m + gh * c + bh2 * k
    inverse = _on_grid(first_step, _inverses, effective, times)
    xs, vs, accs = (np.empty((steps, len(free))) for _ in range(3))
    forces = np.zeros((steps, n))
    iterations = np.zeros(steps, dtype=int)
    x_old, v_old, a_old = state
    work = (np.zeros(n), np.zeros(n))
    for j in range(steps):
        step = first_step + j
        x_pred = x_old + h * v_old + c1 * a_old
        v_pred = v_old + c2 * a_old
        xf, vf, a, total, it = newton_step(
            (m[j], c[j], k[j], f[j], effective[j], inverse[j]),
            (x_pred, v_pred, a_old),
            free,
            work,
            nonlinear,
            (step, float(times[j]), names),
            (bh2, gh, tol, max_iter),
        )
        iterations[j] = it
        xs[j], vs[j], accs[j] = xf, vf, a
        forces[j] = total
        x_old, v_old, a_old = xf, vf, a
    return xs, vs, accs, forces, iterations

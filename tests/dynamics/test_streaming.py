"""The streaming engine (flexmm.dynamics.streaming): windowed interpolation, block-by-block
march and the refined solve give the same run as the whole-history path to round-off."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicHermiteSpline

from flexmm.dynamics.integrator import integrate_history
from flexmm.dynamics.simulate import simulate, static_equilibrium, term_history
from flexmm.dynamics.streaming import TermStream, march
from flexmm.studies.cases import case_system


@pytest.fixture(scope="module")
def s5():
    return case_system("S5")


def _run(system, *, budget=24e6, solver="auto"):
    step = system.spec.simulation.step
    times = np.arange(round(system.t_end / step) + 1) * step
    pert = system.perturbation
    stream = TermStream(
        pert.history,
        times,
        system.spec.simulation.term_step,
        system.trajectory.duration,
        budget=budget,
    )
    x0 = static_equilibrium(pert.history(times[:1]), system)
    x = np.zeros((len(times), len(x0)))
    starts = []

    def sink(block):
        starts.append(block.start)
        x[block.start : block.start + len(block.terms.t)] = block.x

    march(stream.blocks(), x0, np.zeros_like(x0), sink, step, solver=solver)
    return times, x, starts


def test_streamed_blocks_reproduce_the_whole_history_march(s5):
    step = s5.spec.simulation.step
    times = np.arange(round(s5.t_end / step) + 1) * step
    history = term_history(s5, times, step)
    x0 = static_equilibrium(history, s5)
    whole = integrate_history(history, x0, np.zeros_like(x0))
    # a small budget: windows of ~40 samples (spline windows, not the whole piece) and
    # blocks of 16 steps
    _, x, starts = _run(s5, budget=200e3)
    assert len(starts) > 20
    scale = np.abs(whole.x).max()
    assert np.abs(x - whole.x).max() / scale < 1e-10


def test_refined_solve_equals_the_direct_one(s5):
    _, direct, _ = _run(s5, solver="direct")
    _, refined, _ = _run(s5, solver="refined")
    assert np.abs(refined - direct).max() / np.abs(direct).max() < 1e-10


def test_simulate_is_reproducible_bit_for_bit(s5):
    a, b = simulate(s5), simulate(s5)
    assert np.array_equal(a.extra["coordinates"], b.extra["coordinates"])
    assert np.array_equal(a.tip_error, b.tip_error)
    assert np.array_equal(a.joint_torque, b.joint_torque)


@pytest.mark.parametrize("solver", ["direct", "refined"])
def test_a_singular_system_matrix_is_reported_at_its_grid_step(solver):
    from flexmm.dynamics.perturbation import TermHistory
    from flexmm.errors import DivergenceError

    steps, n = 40, 2
    times = np.arange(steps) * 1e-3
    mass = np.broadcast_to(np.eye(n), (steps, n, n)).copy()
    mass[27] = 0.0  # no mass, no stiffness: E = 0 at step 27
    zero = np.zeros((steps, n, n))
    force = np.zeros((steps, n))

    def blocks():
        for start in range(0, steps, 16):
            sl = slice(start, start + 16)
            yield (
                start,
                TermHistory(times[sl], mass[sl], zero[sl], zero[sl], force[sl], *[None] * 3),
            )

    with pytest.raises(DivergenceError) as info:
        march(blocks(), np.zeros(n), np.zeros(n), lambda b: None, 1e-3, solver=solver)
    assert info.value.step == 27
    assert info.value.time == pytest.approx(0.027)


def test_the_compiled_march_is_built():
    """CI must run the compiled loop, not the NumPy fallback (pip install builds it)."""
    from flexmm.dynamics import newmark_kernel

    assert newmark_kernel.COMPILED, "kernels/_flexmm_newmark.pyx was not built (pip install .)"


def test_without_the_compiled_loop_the_march_warns_and_uses_numpy(s5, monkeypatch):
    from flexmm.dynamics import streaming
    from flexmm.errors import FlexmmWarning

    _, reference, _ = _run(s5, solver="direct")
    monkeypatch.setattr(streaming, "COMPILED", False)
    with pytest.warns(FlexmmWarning, match="not built"):
        _, fallback, _ = _run(s5)
    assert np.array_equal(fallback, reference)
    with pytest.raises(ModuleNotFoundError, match="pip install"):
        _run(s5, solver="refined")


def test_e_at_the_middle_of_its_pieces_is_the_hermite_form_at_one_half(s5):
    """`BlockTerms.middle`, whose E the preconditioner inverts, is the knots' cubic Hermite
    interpolant at each piece's middle (scipy's CubicHermiteSpline), for consecutive pieces
    (read as views), every third piece and pieces in any order (read by index)."""
    step = s5.spec.simulation.step
    times = np.arange(round(s5.t_end / step) + 1) * step
    stream = TermStream(
        s5.perturbation.history, times, s5.spec.simulation.term_step, s5.trajectory.duration
    )
    for _, terms in stream.blocks():
        values, slopes = terms.matrices_at_knots[:2]
        knots = np.concatenate([[0.0], np.cumsum(terms.widths)])
        spline = CubicHermiteSpline(knots, values, slopes, axis=0)
        pieces = terms.pieces
        for chosen in (np.arange(pieces), np.arange(0, pieces, 3), np.arange(pieces)[::-1]):
            theirs = spline(knots[chosen] + 0.5 * terms.widths[chosen])
            ours = terms.middle(chosen)
            assert np.abs(ours - theirs).max() <= 1e-12 * np.abs(theirs).max()


def test_block_terms_are_the_terms_spline_at_every_step(s5):
    """The knots' Hermite form (BlockTerms) evaluates to the not-a-knot spline through the
    samples (scipy's CubicSpline, TermHistory.resampled) at every step of a block."""
    step = s5.spec.simulation.step
    times = np.arange(round(s5.t_end / step) + 1) * step
    history = term_history(s5, times, step)
    stream = TermStream(
        s5.perturbation.history,
        times,
        s5.spec.simulation.term_step,
        s5.trajectory.duration,
        budget=200e3,  # windows shorter than the piece: the pads' effect is inside the bound
    )
    worst = 0.0
    for start, terms in stream.blocks():
        rows = slice(start, start + len(terms.t))
        for ours, theirs in zip(terms.matrices(), (history.M, history.C, history.K), strict=True):
            scale = np.abs(theirs[rows]).max()
            worst = max(worst, np.abs(ours - theirs[rows]).max() / scale)
        assert np.abs(terms.F - history.F[rows]).max() <= 1e-9 * np.abs(history.F).max()
    assert worst < 1e-9


@pytest.fixture(scope="module")
def refined_arm():
    """The paper's arm refined (15 modes, 16 elements a link; 72 coordinates): its links
    couple only through the rigid coordinates, so most entries of M, C, K are zero at every
    instant."""
    import dataclasses

    from flexmm.control.system import build_system
    from flexmm.dynamics.system import SystemOptions
    from flexmm.model.paper_arm import paper_spec_path
    from flexmm.model.spec import load_spec
    from flexmm.studies.cases import calibrated_spec

    spec = calibrated_spec(load_spec(paper_spec_path()), "reported_errors")
    flexible = tuple(dataclasses.replace(f, normal_modes=15, elements=16) for f in spec.flexible)
    spec = dataclasses.replace(spec, flexible=flexible)
    return build_system(spec, SystemOptions(locked=False, flexible=True))


def test_the_refined_solve_reading_only_the_non_zero_entries_equals_the_direct_one(
    refined_arm,
):
    from flexmm.dynamics.streaming import _nonzero

    history = refined_arm.perturbation.history(np.linspace(0.0, refined_arm.t_end, 30))
    assert _nonzero((history.M, history.C, history.K)).mean() < 0.75  # the skips are tested
    _, direct, _ = _run(refined_arm, solver="direct")
    _, refined, _ = _run(refined_arm, solver="refined")
    assert np.abs(refined - direct).max() / np.abs(direct).max() < 1e-10


def test_an_entry_non_zero_at_one_sample_of_a_window_is_read():
    """The pattern is the union over every sample of the window (a pad sample's entry
    shapes the slopes at the core's knots), not over the knots a block reads."""
    from flexmm.dynamics.perturbation import TermHistory
    from flexmm.dynamics.streaming import _Interpolant

    count, n = 12, 3
    t = np.linspace(0.0, 1.0, count)
    mass = np.broadcast_to(np.eye(n), (count, n, n)).copy()
    zero = np.zeros((count, n, n))
    mass[0, 0, 2] = 1e-3  # at the first (pad) sample only
    samples = TermHistory(
        t,
        mass,
        zero,
        zero,
        np.zeros((count, n)),
        np.zeros((count, 1)),
        *[np.zeros((count, 1, n))] * 2,
    )
    spline = _Interpolant(samples, 1e-3, core=(4, 8))
    assert spline.nonzero[0, 2] and not spline.nonzero[0, 1]
    e_slopes = spline.matrices[1]
    assert np.abs(e_slopes[:, 0, 2]).max() > 0  # (the core's slopes do carry it)


def test_row_segments_are_each_rows_non_zero_runs_joined_across_short_gaps():
    from flexmm.dynamics.newmark_kernel import row_segments

    rng = np.random.default_rng(5)
    for _ in range(100):
        n = int(rng.integers(1, 30))
        pattern = rng.random((n, n)) < rng.random()
        gap = int(rng.integers(0, 5))
        row_start, segments = row_segments(pattern, gap)
        assert row_start[0] == 0 and row_start[-1] == len(segments)
        for i in range(n):
            spans = segments[row_start[i] : row_start[i + 1]]
            covered = np.zeros(n, dtype=bool)
            for c0, c1 in spans:
                covered[c0:c1] = True
            assert len(spans) >= 1
            assert np.all(covered[pattern[i]])  # every non-zero entry is read
            assert np.all(spans[1:, 0] - spans[:-1, 1] > gap)  # runs farther apart
            for c0, c1 in spans:  # each span starts and ends on a non-zero (or is a zero)
                if pattern[i].any():
                    assert pattern[i, c0] and pattern[i, c1 - 1]


def test_the_compiled_loop_refuses_segments_out_of_range():
    from flexmm.dynamics.newmark_kernel import march_pieces

    n, knots, steps = 2, 2, 3
    matrices = tuple(np.ones((knots, n, n)) for _ in range(6))
    args = (
        np.zeros(steps, dtype=np.intp),
        np.tile([1.0, 0, 0, 0], (steps, 1)),
        np.zeros((steps, n)),
        np.ones((1, n, n), dtype=np.float32),
        np.zeros(1, dtype=np.intp),
        np.zeros((4, n)),
        1e-3,
        0,
        10,
        tuple(np.zeros((steps, n)) for _ in range(3)),
    )
    row_start = np.array([0, 1, 2], dtype=np.intp)
    with pytest.raises(ValueError, match="segment"):
        march_pieces(matrices, row_start, np.array([[0, 3], [0, 2]], dtype=np.intp), *args)
    with pytest.raises(ValueError, match="segments"):
        march_pieces(
            matrices,
            np.array([0, 2, 1], dtype=np.intp),
            np.array([[0, 2], [0, 2]], dtype=np.intp),
            *args,
        )

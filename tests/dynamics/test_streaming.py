"""The streaming engine (flexmm.dynamics.streaming): windowed interpolation, block-by-block
march and the refined solve give the same run as the whole-history path to round-off."""

from __future__ import annotations

import numpy as np
import pytest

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


def test_not_a_knot_coefficients_are_scipys_spline():
    from scipy.interpolate import CubicSpline

    from flexmm.dynamics.streaming import not_a_knot_coefficients

    rng = np.random.default_rng(3)
    x = np.sort(rng.uniform(0, 2, 9))
    y = rng.standard_normal((9, 5))
    ours = not_a_knot_coefficients(x, y)
    theirs = np.moveaxis(CubicSpline(x, y, axis=0).c, 0, 1)
    assert np.abs(ours - theirs).max() < 1e-11 * np.abs(theirs).max()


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

"""Newmark average acceleration: order of convergence, stability, divergence detection."""

from __future__ import annotations

import numpy as np
import pytest

from flexmm.dynamics.integrator import integrate_newmark
from flexmm.dynamics.perturbation import LinearTerms
from flexmm.dynamics.simulate import initial_perturbation
from flexmm.errors import DivergenceError


def _forced_oscillator(t):
    m, k, c = 2.0, 800.0, 0.0
    return LinearTerms(
        np.array([[m]]), np.array([[c]]), np.array([[k]]), np.array([50.0 * np.sin(7.0 * t)])
    )


def _exact(t):
    m, k, f0, w = 2.0, 800.0, 50.0, 7.0
    wn = np.sqrt(k / m)
    amp = f0 / (k - m * w * w)
    return amp * (np.sin(w * t) - (w / wn) * np.sin(wn * t))


def test_newmark_converges_at_second_order_on_a_forced_oscillator():
    errors = []
    for step in (4e-3, 2e-3, 1e-3, 5e-4):
        run = integrate_newmark(_forced_oscillator, np.zeros(1), np.zeros(1), 1.0, step)
        errors.append(np.abs(run.x[:, 0] - _exact(run.t)).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    np.testing.assert_allclose(orders, 2.0, atol=0.1)


def test_newmark_converges_at_second_order_on_the_robot(s1_system):
    """Time-varying M(t), C(t), K(t) of S1: halving the step divides the error by 4."""
    pert = s1_system.perturbation
    x0 = initial_perturbation(s1_system)
    t_end = 1.0
    ref = integrate_newmark(pert.terms, x0, 0 * x0, t_end, 1.25e-4).x[-1]
    errors = [
        np.abs(integrate_newmark(pert.terms, x0, 0 * x0, t_end, h).x[-1] - ref).max()
        for h in (4e-3, 2e-3)
    ]
    assert np.log2(errors[0] / errors[1]) == pytest.approx(2.0, abs=0.25)


def test_newmark_conserves_energy_of_an_undamped_free_oscillator():
    def terms(t):
        return LinearTerms(np.eye(1), np.zeros((1, 1)), np.array([[1e4]]), np.zeros(1))

    run = integrate_newmark(terms, np.array([1e-3]), np.zeros(1), 2.0, 5e-3)
    energy = 0.5 * run.v[:, 0] ** 2 + 0.5 * 1e4 * run.x[:, 0] ** 2
    np.testing.assert_allclose(energy, energy[0], rtol=1e-10)


def test_negative_stiffness_growth_raises_divergence_error_naming_time_and_coordinate():
    def terms(t):
        return LinearTerms(np.eye(2), np.zeros((2, 2)), np.diag([1.0, -1e4]), np.zeros(2))

    with pytest.raises(DivergenceError) as info:
        integrate_newmark(
            terms, np.array([0.0, 1e-3]), np.zeros(2), 10.0, 1e-3, names=("a", "b"), bound=1.0
        )
    assert info.value.coordinate == "b"
    assert 0 < info.value.time < 10.0
    assert "step" in str(info.value)


def test_singular_system_matrix_is_reported():
    def terms(t):
        return LinearTerms(np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)), np.ones(1))

    with pytest.raises(DivergenceError, match="singular"):
        integrate_newmark(terms, np.zeros(1), np.zeros(1), 1.0, 0.1)


def test_prescribed_coordinates_stay_zero_and_report_their_holding_force():
    def terms(t):
        return LinearTerms(
            np.eye(2), np.zeros((2, 2)), np.array([[2.0, -1.0], [-1.0, 2.0]]), np.array([0.0, 1.0])
        )

    run = integrate_newmark(terms, np.zeros(2), np.zeros(2), 1.0, 1e-3, prescribed=[0])
    assert np.all(run.x[:, 0] == 0.0)
    # holding force on coordinate 0 = K[0,1] x1 (its equation with x0 = 0)
    np.testing.assert_allclose(run.constraint_force[:, 0], -run.x[:, 1], atol=1e-12)

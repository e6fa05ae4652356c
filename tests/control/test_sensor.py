"""Sensor dynamics as second-order states: the filter's and the Padé delay's transfer
functions, the rate output, noise, and the range limit's force."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexmm.control.sensor import SaturationForce, SensorModel, sensor_feedback


def transfer(sensor: SensorModel, s: complex) -> tuple[complex, complex]:
    """(u/y, u'/y) of one channel from its second-order realisation, at Laplace s."""
    ch = sensor.channel()
    n = len(ch.b)
    if n == 0:
        return ch.cy, ch.dyd * s
    z = np.linalg.solve(s * s * np.eye(n) + s * ch.a1 + ch.a0, ch.b)
    u = ch.vector("c0") @ z + s * (ch.vector("c1") @ z) + ch.cy
    du = ch.vector("d0") @ z + s * (ch.vector("d1") @ z) + ch.dy + s * ch.dyd
    return complex(u), complex(du)


@pytest.mark.parametrize(
    "sensor",
    [SensorModel(), SensorModel(bandwidth=20.0), SensorModel(delay=0.01), SensorModel(20.0, 0.01)],
    ids=["ideal", "filter", "delay", "filter+delay"],
)
def test_the_rate_output_is_the_derivative_of_the_reading(sensor):
    """u' = d/dt u: the rate output's transfer function is s times the reading's."""
    for s in (2j, 30j, 150j, 5 + 80j):
        u, du = transfer(sensor, s)
        assert abs(du - s * u) < 1e-12 * abs(s * u) + 1e-12


def test_the_filter_is_a_second_order_butterworth():
    """|H| = 1/√2 at the cut-off and −90° phase there; ω_c²/(s² + √2 ω_c s + ω_c²)."""
    sensor = SensorModel(bandwidth=20.0)
    wc = 2 * np.pi * 20.0
    u, _ = transfer(sensor, 1j * wc)
    assert abs(u) == pytest.approx(1 / math.sqrt(2), rel=1e-12)
    assert np.angle(u) == pytest.approx(-np.pi / 2, abs=1e-12)
    for w in (0.1 * wc, 3 * wc):
        expected = wc**2 / ((1j * w) ** 2 + math.sqrt(2) * wc * 1j * w + wc**2)
        assert abs(transfer(sensor, 1j * w)[0] - expected) < 1e-12


def test_the_pade_delay_is_all_pass_with_the_delay_phase():
    """Unit gain at every frequency; phase −ωτ to the (2,2) Padé error, which is below
    1e-3 rad at ωτ = 0.5 and below 0.05 rad at ωτ = 1.5 (closed form of the error:
    (ωτ)⁵/720 at leading order)."""
    tau = 0.01
    for wt, bound in ((0.1, 1e-7), (0.5, 1e-3), (1.5, 0.05)):
        u, _ = transfer(SensorModel(delay=tau), 1j * wt / tau)
        assert abs(u) == pytest.approx(1.0, rel=1e-12)
        error = abs(np.angle(u) + wt)
        assert error < bound
        assert error == pytest.approx(wt**5 / 720, rel=0.2) or wt > 1


def test_noise_is_reproducible_held_and_of_the_given_deviation():
    sensor = SensorModel(bandwidth=50.0, noise=(1e-3, 2e-3), noise_rate=100.0, seed=7)
    times = np.arange(0, 50, 0.002)
    a = sensor.noise_samples(times, 2)
    assert np.array_equal(a, sensor.noise_samples(times, 2))
    assert not np.array_equal(a, SensorModel(50.0, noise=1e-3, seed=8).noise_samples(times, 2))
    held = a[(times * 100 + 1e-9).astype(int) == 7]  # one sample, held for 10 ms
    assert np.all(held == held[0])
    # 5000 independent samples: the deviation's standard error is 1 %
    assert a[:, 0].std() == pytest.approx(1e-3, rel=0.05)
    assert a[:, 1].std() == pytest.approx(2e-3, rel=0.05)


@pytest.mark.parametrize(
    "options",
    [
        {"bandwidth": 0.0},
        {"delay": -1e-3},
        {"noise": 1e-3},  # no bandwidth
        {"bandwidth": 10.0, "range": -1.0},
        {"bandwidth": 10.0, "noise": float("nan")},
    ],
)
def test_bad_sensor_options_are_refused_by_name(options):
    with pytest.raises(ValueError) as error:
        SensorModel(**options)
    assert any(key in str(error.value) for key in options)


def test_an_ideal_sensor_gives_the_plain_gains():
    """No states; the gains on x are G_u S and G_u' S, the feed-forward −G_u y₀ − G_u' ẏ₀."""
    rng = np.random.default_rng(1)
    s, y0, y1 = rng.normal(size=(4, 3, 7)), rng.normal(size=(4, 3)), rng.normal(size=(4, 3))
    g, gd = rng.normal(size=(4, 2, 3)), rng.normal(size=(4, 2, 3))
    terms = sensor_feedback(SensorModel(), s, y0, y1, g, gd, "x")
    assert terms.size == 0
    assert np.allclose(terms.gain_q, g @ s, rtol=0, atol=1e-14)
    assert np.allclose(terms.gain_v, gd @ s, rtol=0, atol=1e-14)
    expected = -np.einsum("njm,nm->nj", g, y0) - np.einsum("njm,nm->nj", gd, y1)
    assert np.allclose(terms.feedforward, expected, rtol=0, atol=1e-14)


def test_the_range_limit_force_and_its_jacobian():
    """f = B(sat(y) − y): zero inside the range; outside, the filter sees the reading on
    the sphere; ∂f/∂x matches central differences."""
    rng = np.random.default_rng(3)
    n, m = 5, 3
    b = np.kron(np.eye(m), np.array([[4.0], [0.0]]))
    measurement = rng.normal(size=(1, m, n))
    force = SaturationForce(np.arange(n, n + 6), b, measurement, np.zeros((1, m)), 0.5, n + 6)
    inside = np.zeros(n + 6)
    inside[:n] = 1e-3 * rng.normal(size=n)
    f, jac, _ = force.force(0, inside, inside)
    assert not f.any() and jac is None
    x = np.zeros(n + 6)
    x[:n] = rng.normal(size=n)
    y = measurement[0] @ x[:n]
    assert np.linalg.norm(y) > 0.5
    f, jac, _ = force.force(0, x, x)
    assert np.allclose(f[n:], b @ (0.5 * y / np.linalg.norm(y) - y), rtol=1e-13, atol=0)
    numeric = np.zeros_like(jac)
    for i in range(n + 6):
        dx = np.zeros(n + 6)
        dx[i] = 1e-6
        numeric[:, i] = (force.force(0, x + dx, x)[0] - force.force(0, x - dx, x)[0]) / 2e-6
    assert np.abs(jac - numeric).max() < 1e-7 * np.abs(jac).max()

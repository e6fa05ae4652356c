"""Nonlinear terms: Newton-iterated Newmark against independent solutions, the suspension
force's tangent, the nonlinear static equilibrium, and the linear limit of S5."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

import flexmm.dynamics.simulate as simulate_module
from flexmm.dynamics.coordinates import VEHICLE_NAMES, CoordinateLayout
from flexmm.dynamics.integrator import integrate_history
from flexmm.dynamics.nonlinear import NonlinearForce, SuspensionForce, nonlinear_forces
from flexmm.dynamics.perturbation import TermHistory
from flexmm.dynamics.simulate import simulate, static_equilibrium
from flexmm.errors import DivergenceError
from flexmm.model.corner_law import CornerLaw
from flexmm.model.nonlinear_suspension import NonlinearCorners
from flexmm.model.suspension import Suspension
from flexmm.studies.cases import case_system


def _history(times, m, c, k, force):
    n = len(times)
    tile = lambda a: np.broadcast_to(np.atleast_2d(a), (n, *np.atleast_2d(a).shape)).copy()  # noqa: E731
    return TermHistory(times, tile(m), tile(c), tile(k), force, None, None, None)


# -- a Duffing oscillator: smooth nonlinearity --------------------------------------------

DUFFING = dict(m=1.0, c=0.1, k=(2 * np.pi) ** 2, k3=400.0, f0=20.0, w=2 * np.pi * 0.8, T=5.0)


class _Duffing:
    """f = −k3 x³ (a hardening spring): at the 0.55 m amplitude reached it is 3 × k x."""

    def force(self, k, x, v):
        k3 = DUFFING["k3"]
        return np.array([-k3 * x[0] ** 3]), np.array([[-3 * k3 * x[0] ** 2]]), None


def _duffing_error(h, reference):
    p = DUFFING
    times = np.arange(round(p["T"] / h) + 1) * h
    history = _history(times, p["m"], p["c"], p["k"], (p["f0"] * np.sin(p["w"] * times))[:, None])
    run = integrate_history(history, np.zeros(1), np.zeros(1), nonlinear=[_Duffing()])
    exact = reference.sol(times)[0]
    return np.abs(run.x[:, 0] - exact).max() / np.abs(exact).max(), run


@pytest.fixture(scope="module")
def duffing_reference():
    p = DUFFING

    def rhs(t, y):
        return [y[1], (p["f0"] * np.sin(p["w"] * t) - p["c"] * y[1] - p["k"] * y[0]
                       - p["k3"] * y[0] ** 3) / p["m"]]  # fmt: skip

    return solve_ivp(
        rhs, (0, p["T"]), [0.0, 0.0], method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True
    )


def test_duffing_against_a_fine_reference_and_second_order(duffing_reference):
    """Newmark's period error is (ωh)²/12 a period: with ω ≈ 18 rad/s (tangent at the
    amplitude) over 5 s, h = 1 ms gives ≈ 2.4e-3 of phase; the error must be below that and
    fall as h² (order 2 ± 0.1)."""
    errors = [_duffing_error(h, duffing_reference)[0] for h in (4e-3, 2e-3, 1e-3)]
    assert errors[-1] < 2.4e-3
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    np.testing.assert_allclose(orders, 2.0, atol=0.1)


def test_newton_does_not_converge_in_too_few_iterations(duffing_reference):
    p = DUFFING
    times = np.arange(501) * 1e-2
    history = _history(times, p["m"], p["c"], p["k"], (p["f0"] * np.sin(p["w"] * times))[:, None])
    with pytest.raises(DivergenceError) as info:
        integrate_history(
            history, np.zeros(1), np.zeros(1), nonlinear=[_Duffing()], max_iter=0, names=("u",)
        )
    assert info.value.what == "Newton-Newmark"
    assert info.value.coordinate == "u"
    assert info.value.time > 0


# -- a mass on a tyre: lift-off and bump stop ----------------------------------------------

TYRE_MASS = 100.0  # kg
TYRE_K = TYRE_MASS * (2 * np.pi * 1.5) ** 2  # the paper's 1.5 Hz vertical suspension
TYRE_C = 0.05 * 2 * np.sqrt(TYRE_K * TYRE_MASS)
TYRE_LAW = CornerLaw(bump_stop_travel=0.2, bump_stop_ratio=10.0, lift_off=True)


class _Tyre:
    """The corner law on a 1-DOF mass (x up from the unloaded spring, δ = −x): correction
    f = N(δ) − k δ to the linear spring."""

    def force(self, k, x, v):
        normal, slope = TYRE_LAW.normal_force(-x[0], TYRE_K)
        return np.array([normal + TYRE_K * x[0]]), np.array([[TYRE_K - slope]]), None


def test_mass_bouncing_off_a_tyre_against_a_fine_reference():
    """Launched at 2.5 m/s from rest on the tyre: it flies 0.21 m above the unloaded length
    (no tension), lands, reaches the bump stop (δ = 0.249 > 0.2 m). Errors against DOP853
    fall as h² through the contact kinks."""
    g = 9.81
    x0, v0, t_end = -TYRE_MASS * g / TYRE_K, 2.5, 3.0

    def rhs(t, y):
        normal, _ = TYRE_LAW.normal_force(-y[0], TYRE_K)
        return [y[1], (normal - TYRE_C * y[1] - TYRE_MASS * g) / TYRE_MASS]

    ref = solve_ivp(
        rhs, (0, t_end), [x0, v0], method="DOP853", rtol=1e-12, atol=1e-13, max_step=1e-3,
        dense_output=True,
    )  # fmt: skip
    errors = []
    for h in (1e-3, 5e-4, 2.5e-4):
        times = np.arange(round(t_end / h) + 1) * h
        history = _history(
            times, TYRE_MASS, TYRE_C, TYRE_K, np.full((len(times), 1), -TYRE_MASS * g)
        )
        run = integrate_history(history, np.array([x0]), np.array([v0]), nonlinear=[_Tyre()])
        exact = ref.sol(times)[0]
        errors.append(np.abs(run.x[:, 0] - exact).max() / np.abs(exact).max())
    assert exact.max() > 0.2 and -exact.min() > TYRE_LAW.bump_stop_travel  # flew and bumped
    # (ωh)²/12 per period, ω = 9.4 rad/s in contact, 10 rad/s on the bump stop, 3 s
    assert errors[0] < 2e-4
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert (orders > 1.8).all()


def test_prescribed_coordinates_with_a_nonlinear_force():
    """Coordinate 1 prescribed: it stays at zero, coordinate 0 moves as if alone, and the
    holding force is its row's M a + C v + K x − F − f."""
    times = np.arange(1001) * 1e-3
    m = np.array([[1.0, 0.2], [0.2, 2.0]])
    c = np.array([[0.3, 0.0], [0.0, 0.5]])
    k = np.array([[40.0, -5.0], [-5.0, 60.0]])
    force = np.column_stack([np.sin(3 * times), np.cos(2 * times)])

    class Coupled:
        def force(self, step, x, v):
            f = np.array([-50.0 * x[0] ** 3, -7.0 * x[0] ** 2])
            return f, np.array([[-150.0 * x[0] ** 2, 0.0], [-14.0 * x[0], 0.0]]), None

    class Alone:
        def force(self, step, x, v):
            return np.array([-50.0 * x[0] ** 3]), np.array([[-150.0 * x[0] ** 2]]), None

    both = integrate_history(
        _history(times, m, c, k, force), np.zeros(2), np.zeros(2), prescribed=[1],
        nonlinear=[Coupled()],
    )  # fmt: skip
    alone = integrate_history(
        _history(times, m[:1, :1], c[:1, :1], k[:1, :1], force[:, :1]),
        np.zeros(1),
        np.zeros(1),
        nonlinear=[Alone()],
    )
    assert not both.x[:, 1].any()
    np.testing.assert_allclose(both.x[:, 0], alone.x[:, 0], rtol=0, atol=1e-14)
    expected = (
        m[1, 0] * both.a[:, 0] + c[1, 0] * both.v[:, 0] + k[1, 0] * both.x[:, 0]
        - force[:, 1] + 7.0 * both.x[:, 0] ** 2
    )  # fmt: skip
    np.testing.assert_allclose(both.constraint_force[:, 1], expected, atol=1e-12)


# -- the suspension force ------------------------------------------------------------------


@pytest.fixture(scope="module")
def s5l():
    return case_system("S5L")


@pytest.fixture(scope="module")
def s5l_correction(s5l):
    """S5L with the law's correction only (``exact_geometry`` off)."""
    spec = dataclasses.replace(
        s5l.spec, suspension=dataclasses.replace(s5l.spec.suspension, nonlinear=CornerLaw())
    )
    return dataclasses.replace(s5l, plant=dataclasses.replace(s5l.plant, spec=spec))


def test_suspension_force_tangent_equals_finite_differences_and_pads(s5l_correction):
    """f = J_r(ξ)ᵀ ΔW(M_nom exp ξ) on the vehicle rows of a history with 2 more coordinates
    than the layout (a controller's internal states), tangent against central differences,
    at a pose that lifts a corner."""
    times = np.linspace(0.0, 1.0, 11)
    (term,) = nonlinear_forces(s5l_correction, times)
    assert isinstance(term, SuspensionForce) and isinstance(term, NonlinearForce)
    n = s5l_correction.perturbation.layout.size + 2
    x = np.zeros(n)
    x[:6] = [0.004, -0.003, 0.02, -0.06, 0.05, 0.01]
    f, jac, jac_v = term.force(6, x, np.zeros(n))
    assert f.shape == (n,) and jac.shape == (n, n) and jac_v is None
    assert f[:6].any() and not f[6:].any() and not jac[6:].any() and not jac[:, 6:].any()
    normal = term.normal_forces(np.tile(x, (11, 1)))[6]
    assert (normal == 0).sum() == 1  # one wheel off the ground
    eps = 1e-7
    fd = np.zeros((6, 6))
    for j in range(6):
        e = np.zeros(n)
        e[j] = eps
        fd[:, j] = (term.force(6, x + e, x * 0)[0][:6] - term.force(6, x - e, x * 0)[0][:6]) / (
            2 * eps
        )
    np.testing.assert_allclose(jac[:6, :6], fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())


def test_suspension_force_is_zero_in_the_linear_range(s5l_correction):
    (term,) = nonlinear_forces(s5l_correction, np.array([0.0, 0.5]))
    n = s5l_correction.perturbation.layout.size
    f, jac, _ = term.force(1, np.full(n, 1e-4), np.zeros(n))
    assert not f.any() and jac is None


def _three_wheel_system():
    """A vehicle on four equal springs at (±a, ±b, 0), loaded by P at (xp, yp) with
    xp/a + yp/b > 1, so that corner (−a, −b) is lifted."""
    a, b, kz = 0.5, 1.0, 1e8
    corners = np.array([[a, b, 0.0], [-a, b, 0.0], [-a, -b, 0.0], [a, -b, 0.0]])
    susp = Suspension(
        damping=np.zeros((6, 6)), corners=corners, corner_stiffness=np.array([1e8, 1e8, kz])
    )
    p, xp, yp = 4000.0, 0.35, 0.5
    load = np.array([0.0, 0.0, -p, -p * yp, p * xp, 0.0])  # (0, 0, −P) at (xp, yp, any z)
    stiffness = susp.stiffness_at(pin.SE3.Identity())
    history = _history(np.array([0.0]), np.eye(6), np.zeros((6, 6)), stiffness, load[None])
    term = SuspensionForce(
        NonlinearCorners(susp, CornerLaw()), np.eye(3)[None], np.zeros((1, 3)), np.arange(6)
    )
    layout = CoordinateLayout(VEHICLE_NAMES, np.arange(6), np.zeros(0, dtype=int))
    system = SimpleNamespace(perturbation=SimpleNamespace(layout=layout), controller=object())
    return history, system, term, (a, b, p, xp, yp)


def teststatic_equilibrium_on_three_wheels_against_the_closed_form():
    """Statically determinate on three wheels: N(−a, b) = P(1 − xp/a)/2,
    N(a, −b) = P(1 − yp/b)/2, N(a, b) = P(xp/a + yp/b)/2, N(−a, −b) = 0. The geometry is
    exact in the law, linearised in K: they differ by O(θ) ≈ 1e-5 here."""
    history, system, term, (a, b, p, xp, yp) = _three_wheel_system()
    x0 = static_equilibrium(history, system, [term])
    normal = term.normal_forces(x0[None])[0]
    expected = p * np.array([(xp / a + yp / b) / 2, (1 - xp / a) / 2, 0.0, (1 - yp / b) / 2])
    assert normal[2] == 0.0
    np.testing.assert_allclose(normal, expected, rtol=1e-4)
    linear = static_equilibrium(history, system)  # the linear springs: tension at corner 2
    lin_normal = NonlinearCorners(term.corners.suspension, CornerLaw.linear())
    assert (
        lin_normal.normal_forces_many(
            pin.exp6(linear[:6]).rotation[None], pin.exp6(linear[:6]).translation[None]
        )[0][2]
        < 0
    )


@pytest.mark.parametrize("exact_geometry", (False, True))
def teststatic_equilibrium_of_a_vehicle_that_tips_over_is_a_divergence_error(exact_geometry):
    """The load beyond the support (xp > a): no rest on the wheels. Newton's method does
    find "rests" of the equations (on the two front wheels, pitched 0.03 rad and held by
    the linearised springs' second-order error; with the exact geometry, turned far over on
    the lateral springs), but a rest on fewer than three wheels is none: the vehicle tips."""
    history, system, term, (a, _, p, xp, yp) = _three_wheel_system()
    if exact_geometry:
        term = SuspensionForce(
            NonlinearCorners(term.corners.suspension, CornerLaw(exact_geometry=True)),
            np.eye(3)[None],
            np.zeros((1, 3)),
            np.arange(6),
        )
    xp = 1.5 * a
    load = np.array([0.0, 0.0, -p, -p * yp, p * xp, 0.0])
    tipping = dataclasses.replace(history, F=load[None])
    with pytest.raises(DivergenceError) as info:
        static_equilibrium(tipping, system, [term])
    assert info.value.what == "static equilibrium (Newton)"
    assert "tips over" in str(info.value)


# -- S5: the linear limit takes the Newton path and gives the linear results ---------------


def test_linear_limit_of_s5_equals_the_linear_path_through_newton(monkeypatch):
    system = case_system("S5")
    linear = simulate(system)
    spec = dataclasses.replace(
        system.spec,
        suspension=dataclasses.replace(system.spec.suspension, nonlinear=CornerLaw.linear()),
    )
    calls = []

    class Spy:
        def __init__(self, inner):
            self.inner = inner

        def force(self, k, x, v):
            calls.append(k)
            return self.inner.force(k, x, v)

        def report(self, times, x):
            return self.inner.report(times, x)

    original = simulate_module.nonlinear_forces
    monkeypatch.setattr(
        simulate_module,
        "nonlinear_forces",
        lambda system, times: [Spy(f) for f in original(system, times)],
    )
    result = simulate(
        dataclasses.replace(system, plant=dataclasses.replace(system.plant, spec=spec))
    )
    steps = len(result.t) - 1
    assert set(range(steps + 1)) <= set(calls)  # every step went through the force
    assert result.metadata["newton"]["total_iterations"] >= steps
    for name, a, b in (
        ("tip_error", result.tip_error, linear.tip_error),
        ("joint_torque", result.joint_torque, linear.joint_torque),
        ("coordinates", result.extra["coordinates"], linear.extra["coordinates"]),
        ("vehicle_pose", result.vehicle_pose, linear.vehicle_pose),
    ):
        assert np.abs(a - b).max() <= 1e-9 * np.abs(b).max(), name
    assert (result.extra["corner_normal_force"] > 0).all()


def test_exact_geometry_force_vanishes_on_the_nominal_path_and_its_tangent(s5l):
    """Exact geometry: f = J_rᵀ W_springs(M_nom exp ξ) − (W₀ − (K_s + ½B(W₀)) ξ) is zero at
    ξ = 0 (to round-off of the preload wrench) and its tangent is its finite difference."""
    assert s5l.spec.suspension.nonlinear.exact_geometry
    times = np.linspace(0.0, 1.0, 11)
    (term,) = nonlinear_forces(s5l, times)
    n = s5l.perturbation.layout.size
    f0, _, _ = term.force(4, np.zeros(n), np.zeros(n))
    assert np.abs(f0).max() < 1e-9 * np.abs(term._w0[4]).max()
    x = np.zeros(n)
    x[:6] = [0.01, -0.004, 0.015, -0.05, 0.08, 0.01]
    f, jac, _ = term.force(4, x, np.zeros(n))
    eps = 1e-7
    fd = np.zeros((6, 6))
    for j in range(6):
        e = np.zeros(n)
        e[j] = eps
        plus, minus = term.force(4, x + e, x * 0)[0], term.force(4, x - e, x * 0)[0]
        fd[:, j] = (plus[:6] - minus[:6]) / (2 * eps)
    np.testing.assert_allclose(jac[:6, :6], fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())
    # the second-order geometry of the springs: small against their tangent times ξ
    k_xi = np.abs(term._k0[4] @ x[:6]).max()
    assert 1e-3 * k_xi < np.abs(f[:6]).max() < 0.5 * k_xi

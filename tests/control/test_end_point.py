"""End-point feedback: its static stiffness against closed forms, its linearised tip error
against the reported one, and its stability limit (predicted, then simulated on both sides).
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pinocchio as pin
import pytest

from flexmm.control.end_point import EndPointFeedbackPD
from flexmm.control.sensor import SensorModel
from flexmm.control.stability import closed_loop_spectrum, critical_value, modal_growth_rate
from flexmm.control.system import build_system
from flexmm.dynamics.simulate import initial_perturbation, simulate
from flexmm.dynamics.system import SystemOptions, close_loop
from flexmm.dynamics.trajectory import PointToPoint
from flexmm.studies.cases import calibrated_spec
from flexmm.studies.control_variants import TIP_STIFFNESS


@pytest.fixture(scope="module")
def held_at_a(paper_spec):
    """The rigid arm on a locked base held at pose A without feed-forward: the PD's
    static error under gravity is what the end-point loop corrects."""
    a = paper_spec.motion.pose_a
    hold = PointToPoint(a, a, 0.2)
    return build_system(paper_spec, SystemOptions(locked=True, feedforward="none"), trajectory=hold)


def gravity_stiffness(model, q):
    """∂g/∂q by central differences of Pinocchio's generalised gravity."""
    data = model.createData()
    out = np.zeros((model.nv, model.nv))
    for i in range(model.nv):
        dq = np.zeros(model.nv)
        dq[i] = 1e-7
        plus = pin.computeGeneralizedGravity(model, data, pin.integrate(model, q, dq)).copy()
        minus = pin.computeGeneralizedGravity(model, data, pin.integrate(model, q, -dq)).copy()
        out[:, i] = (plus - minus) / 2e-7
    return out


def static_pieces(system):
    model = system.models.fixed
    q = system.models.configuration(True, np.asarray(system.spec.motion.pose_a))
    data = model.createData()
    g = pin.computeGeneralizedGravity(model, data, q).copy()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    tip = system.models.tip_frame(True)
    jac = pin.getFrameJacobian(model, data, tip, pin.LOCAL_WORLD_ALIGNED)[:3]
    return g, gravity_stiffness(model, q), jac, np.diag(system.controller.kp)


def close(a, b, tolerance):
    return np.abs(a - b).max() <= tolerance * np.abs(b).max()


def end_point(system, **options):
    return close_loop(system.plant, EndPointFeedbackPD.factory(system.trajectory, **options))


def test_dls_end_point_feedback_divides_the_static_error_by_one_plus_the_gain(held_at_a):
    """At a regular pose with λ → 0, J⁺J = I: the loop shifts the command by −g δθ, so the
    static joint error (G + Kp(1 + g))⁻¹(−g(q)) and the tip error fall as 1/(1 + g)."""
    g, stiffness, jac, kp = static_pieces(held_at_a)
    plain = initial_perturbation(held_at_a)
    assert close(plain, np.linalg.solve(stiffness + kp, -g), 1e-9)
    for gain in (0.5, 2.0):
        x = initial_perturbation(end_point(held_at_a, law="dls", gain=gain, damping=1e-12))
        expected = np.linalg.solve(stiffness + (1 + gain) * kp, -g)
        assert close(x, expected, 1e-8)
        ratio = np.linalg.norm(jac @ x) / np.linalg.norm(jac @ plain)
        print(f"g = {gain}: static tip error x {ratio:.4f}")
        assert ratio == pytest.approx(1 / (1 + gain), rel=0.02)  # G is small against Kp


def test_transpose_end_point_feedback_adds_a_cartesian_spring_at_the_tip(held_at_a):
    """τ = … − Jᵀ k_x e: the joint-space stiffness becomes G + Kp + k_x JᵀJ."""
    g, stiffness, jac, kp = static_pieces(held_at_a)
    k_x = 3e5
    x = initial_perturbation(end_point(held_at_a, law="transpose", tip_stiffness=k_x))
    expected = np.linalg.solve(stiffness + kp + k_x * jac.T @ jac, -g)
    assert close(x, expected, 1e-9)


def test_the_measured_tip_error_is_the_reported_one_to_first_order(held_at_a):
    """The controller's linear reading e₀ + J x equals the tip error the result reports
    (nonlinear forward kinematics) to second order in the joint error (~1e-6 m here)."""
    system = end_point(held_at_a, law="dls", gain=1.0)
    result = simulate(system)
    x = result.extra["coordinates"][0]
    _, _, jac, _ = static_pieces(held_at_a)
    linear = np.linalg.norm(jac @ x)
    assert result.tip_error[0] == pytest.approx(linear, rel=1e-3)


def test_bad_end_point_options_are_refused(held_at_a):
    for options in ({"law": "pinv"}, {"gain": -1.0}, {"tip_stiffness": float("nan")}):
        with pytest.raises(ValueError, match=next(iter(options))):
            end_point(held_at_a, **options)


@pytest.fixture(scope="module")
def s5_long(paper_spec):
    """S5 (reported_errors) with 2 s of settling, so that a growing mode shows."""
    spec = calibrated_spec(paper_spec, "reported_errors")
    spec = dataclasses.replace(spec, motion=dataclasses.replace(spec.motion, settle=2.0))
    return build_system(spec, SystemOptions(locked=False, flexible=True))


def delayed_transpose(system, delay, stiffness=TIP_STIFFNESS):
    return end_point(
        system,
        law="transpose",
        tip_stiffness=stiffness,
        tip_damping=0.01 * stiffness,  # s: the damping's time constant, 10 ms
        sensor=SensorModel(delay=delay),
    )


def test_end_point_feedback_turns_unstable_beyond_the_predicted_delay(s5_long):
    """The control study's tip spring (`TIP_STIFFNESS`, a quarter of the critical stiffness
    without delay) through a delayed measurement (S5, flexible links on the suspension): the
    linearised closed loop at rest at pose B predicts the critical delay (≈ 23 ms here);
    simulated at half of it the least stable mode dies out, at 1.5 times it grows, each at
    the predicted rate."""
    end = np.array([s5_long.t_end])
    critical = critical_value(lambda d: delayed_transpose(s5_long, d), 1e-4, 0.05, times=end)
    print(f"critical delay {1e3 * critical:.2f} ms")
    assert 1e-3 < critical < 0.05
    for factor in (0.5, 1.5):
        system = delayed_transpose(s5_long, factor * critical)
        predicted = closed_loop_spectrum(system, times=end).max_real.max()
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # the step resolves the Padé states
            result = simulate(system, step=5e-4)
        rate, _ = modal_growth_rate(system, result)
        print(f"delay x {factor}: predicted {predicted:+.3f}/s, simulated {rate:+.3f}/s")
        assert (predicted < 0) == (factor < 1)
        assert rate == pytest.approx(predicted, rel=0.05)


def test_end_point_feedback_turns_unstable_beyond_the_predicted_gain(s5_long):
    """The same loop without delay: the non-collocated tip spring destabilises the links'
    and vehicle's modes beyond a stiffness the linearised analysis predicts."""
    end = np.array([s5_long.t_end])
    critical = critical_value(
        lambda k: delayed_transpose(s5_long, 0.0, k), 1e4, 1e8, times=end, tolerance=0.005
    )
    print(f"critical tip stiffness {critical:.3g} N/m")
    for factor, stable in ((0.7, True), (1.3, False)):
        system = delayed_transpose(s5_long, 0.0, factor * critical)
        predicted = closed_loop_spectrum(system, times=end).max_real.max()
        rate, _ = modal_growth_rate(system, simulate(system, step=5e-4))
        print(f"stiffness x {factor}: predicted {predicted:+.3f}/s, simulated {rate:+.3f}/s")
        assert (predicted < 0) == stable
        assert rate == pytest.approx(predicted, rel=0.05)


def test_the_rigid_reference_refuses_a_controller_it_cannot_measure_for(held_at_a):
    """The nonlinear ABA reference has no tip sensor: a clear error, not a wrong run."""
    from flexmm.dynamics.reference import simulate_reference
    from flexmm.errors import FlexmmError

    with pytest.raises(FlexmmError, match="perturbation method"):
        simulate_reference(end_point(held_at_a, law="dls", gain=1.0))


def test_a_range_beyond_the_signal_equals_no_range(s5_long):
    """The range limit through the integrator's Newton iteration, never reached: the run
    equals the batched linear one to 1e-9."""
    unlimited = SensorModel(bandwidth=30.0, noise=1e-4)
    runs = []
    for sensor in (unlimited, dataclasses.replace(unlimited, range=10.0)):
        system = end_point(
            s5_long, law="transpose", tip_stiffness=1e5, tip_damping=1e3, sensor=sensor
        )
        runs.append(simulate(system, step=1e-3))
    linear, newton = runs
    assert "newton" in newton.metadata and "newton" not in linear.metadata
    assert not newton.extra["sensor_out_of_range"].any()
    scale = np.abs(linear.tip_error).max()
    assert np.abs(newton.tip_error - linear.tip_error).max() < 1e-9 * scale
    assert (
        np.abs(newton.joint_torque - linear.joint_torque).max()
        < 1e-9 * np.abs(linear.joint_torque).max()
    )


def test_the_sensor_aims_at_the_reported_target_on_the_suspension(s5_long):
    """On the suspension the target is the planned tip with the vehicle where it sits at
    the start under the joint PD; the reported tip error's target is the vehicle's actual
    start, which the end-point loop itself moves a little (its static joint correction
    shifts the arm's centre of mass): 0.05 mm here, against 0.4 mm for the vehicle's
    nominal (rigid-arm) pose, for a 48 mm error."""
    from flexmm.control.end_point import _target_tip

    system = end_point(s5_long, law="transpose", tip_stiffness=2e5, tip_damping=2e3)
    result = simulate(system)
    target, _ = _target_tip(system.perturbation, s5_long.controller, s5_long.trajectory, result.t)
    assert np.linalg.norm(result.tip_position_cmd - target, axis=1).max() < 1e-4

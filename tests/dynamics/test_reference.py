"""The perturbation method against the nonlinear rigid reference (Pinocchio ABA + RK4)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from flexmm.control.system import build_system
from flexmm.dynamics.reference import simulate_reference
from flexmm.dynamics.simulate import simulate
from flexmm.dynamics.system import SystemOptions


@pytest.fixture(scope="module")
def s1_pair(s1_system):
    return simulate(s1_system), simulate_reference(s1_system, step=5e-4)


@pytest.fixture(scope="module")
def suspension_pair(suspension_system):
    return simulate(suspension_system), simulate_reference(suspension_system, step=5e-4)


def test_s1_tip_error_agrees_with_aba_within_5_percent(s1_pair):
    pert, ref = s1_pair
    assert pert.max_tip_error == pytest.approx(ref.max_tip_error, rel=0.05)


def test_s1_peak_torques_agree_with_aba_within_2_percent(s1_pair):
    pert, ref = s1_pair
    np.testing.assert_allclose(pert.peak_joint_torque, ref.peak_joint_torque, rtol=0.02)


def test_s1_tip_error_history_matches_aba(s1_pair):
    pert, ref = s1_pair
    assert np.abs(pert.tip_error - ref.tip_error).max() < 0.02 * ref.max_tip_error


def test_s2_without_feedforward_agrees_with_aba(paper_spec):
    system = build_system(paper_spec, SystemOptions(locked=True, feedforward="none"))
    pert, ref = simulate(system), simulate_reference(system, step=5e-4)
    assert pert.max_tip_error == pytest.approx(ref.max_tip_error, rel=0.05)
    np.testing.assert_allclose(pert.peak_joint_torque, ref.peak_joint_torque, rtol=0.02)


def test_rigid_robot_on_suspension_agrees_with_aba(suspension_pair):
    """Static tilt and rocking: the vehicle pose and the tip error of the perturbation
    method follow the nonlinear floating-base simulation."""
    pert, ref = suspension_pair
    assert pert.max_tip_error == pytest.approx(ref.max_tip_error, rel=0.02)
    np.testing.assert_allclose(pert.peak_joint_torque, ref.peak_joint_torque, rtol=0.02)
    # The dynamic rocking beyond the quasi-static path reaches 0.03 rad in pitch; what the
    # linear equations miss is second order in it (see the next test), 2-5% of each peak.
    scale = np.abs(ref.vehicle_pose).max(axis=0)
    assert np.all(np.abs(pert.vehicle_pose - ref.vehicle_pose).max(axis=0) < 0.05 * scale)


def test_difference_from_aba_is_the_linearisation_error(paper_spec):
    """Halving the manoeuvre's amplitude shrinks the vehicle-pose difference relative to the
    perturbation by more than 2x: the difference is higher order, not a missing term."""
    a = np.array(paper_spec.motion.pose_a)
    b = np.array(paper_spec.motion.pose_b)
    ratios = []
    for scale in (0.5, 0.25):
        motion = dataclasses.replace(paper_spec.motion, pose_b=tuple(a + scale * (b - a)))
        system = build_system(
            dataclasses.replace(paper_spec, motion=motion), SystemOptions(locked=False)
        )
        pert, ref = simulate(system), simulate_reference(system, step=5e-4)
        diff = np.abs(pert.vehicle_pose - ref.vehicle_pose).max(axis=0)
        ratios.append(diff / np.abs(pert.extra["coordinates"][:, :6]).max(axis=0))
    assert np.all(ratios[1] < 0.5 * ratios[0])


def test_stationary_vehicle_nominal_is_the_cruder_linearisation(paper_spec, suspension_pair):
    """With the vehicle's nominal held at its start equilibrium instead of the quasi-static
    path, the several-degree tilt is linearised and the tip error is off by more: the reason
    the quasi-static nominal is the default."""
    _, ref = suspension_pair
    crude = simulate(
        build_system(paper_spec, SystemOptions(locked=False, vehicle_nominal="stationary"))
    )
    quasi = suspension_pair[0]
    err_crude = abs(crude.max_tip_error / ref.max_tip_error - 1)
    err_quasi = abs(quasi.max_tip_error / ref.max_tip_error - 1)
    assert err_quasi < err_crude
    assert err_crude > 0.05


def test_reference_starts_instatic_equilibrium(s1_pair):
    _, ref = s1_pair
    assert ref.tip_error[0] < 1e-9 + 0.01 * ref.max_tip_error

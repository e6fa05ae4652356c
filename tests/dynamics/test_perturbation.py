"""The perturbation equations of the rigid robot, term by term."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from flexmm.spatial import exp6_right_jacobian_many

TIMES = (0.0, 0.4, 1.1, 1.7, 2.3)


@pytest.mark.parametrize("seed", range(6))
def test_mass_matrix_sum_of_bodies_equals_crba(seed, suspension_system):
    """M = Σ_i B_iᵀ M̄_i B_i (paper eq. 2) equals Pinocchio's CRBA at random configurations,
    relative 1e-9."""
    nominal = suspension_system.nominal
    model = nominal.model
    rng = np.random.default_rng(seed)
    q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    q[:3] = rng.normal(size=3)
    data = model.createData()
    pin.computeJointJacobians(model, data, q)
    mass = np.zeros((model.nv, model.nv))
    for joint in range(1, model.njoints):
        b = pin.getJointJacobian(model, data, joint, pin.LOCAL)
        mass += b.T @ model.inertias[joint].matrix() @ b
    crba = pin.crba(model, model.createData(), q)
    crba = np.triu(crba) + np.triu(crba, 1).T
    np.testing.assert_allclose(mass, crba, rtol=1e-9, atol=1e-9 * np.abs(crba).max())


@pytest.mark.parametrize("t", TIMES)
def test_rigid_block_of_M_equals_crba_along_the_trajectory(t, suspension_system):
    pert = suspension_system.perturbation
    q, _, _ = suspension_system.nominal.state(t)
    crba = pin.crba(pert.model, pert.model.createData(), q)
    crba = np.triu(crba) + np.triu(crba, 1).T
    np.testing.assert_allclose(pert.terms(t).M, crba, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("t", TIMES)
def test_B_dot_equals_finite_difference_of_B_along_the_trajectory(t, suspension_system):
    nominal = suspension_system.nominal
    h = 1e-5
    for joint in range(1, nominal.model.njoints):
        _, rate = nominal.compatibility(t, joint)
        plus, _ = nominal.compatibility(t + h, joint)
        minus, _ = nominal.compatibility(t - h, joint)
        np.testing.assert_allclose(rate, (plus - minus) / (2 * h), atol=1e-7)


@pytest.mark.parametrize("t", (0.3, 1.2, 2.0))
def test_C_and_K_linearise_the_rigid_equations(t, suspension_system):
    """C = ∂τ/∂v and K = ∂τ/∂q: the rigid terms equal central differences of the
    nonlinear inverse dynamics τ = RNEA(q_n ⊕ δq, v_n + δv, a_n) at the nominal."""
    pert = suspension_system.perturbation
    model = pert.model
    q, v, a = suspension_system.nominal.state(t)
    terms = pert.rigid_terms(t)
    eps = 1e-6
    data = model.createData()
    fd_k = np.zeros((model.nv, model.nv))
    fd_c = np.zeros((model.nv, model.nv))
    for k in range(model.nv):
        e = np.zeros(model.nv)
        e[k] = eps
        fd_k[:, k] = (
            pin.rnea(model, data, pin.integrate(model, q, e), v, a)
            - pin.rnea(model, data, pin.integrate(model, q, -e), v, a)
        ) / (2 * eps)
        fd_c[:, k] = (pin.rnea(model, data, q, v + e, a) - pin.rnea(model, data, q, v - e, a)) / (
            2 * eps
        )
    np.testing.assert_allclose(terms.K, fd_k, atol=2e-5 * np.abs(fd_k).max())
    np.testing.assert_allclose(terms.C, fd_c, atol=1e-6 * max(1.0, np.abs(fd_c).max()))
    np.testing.assert_allclose(terms.F, -pin.rnea(model, data, q, v, a), rtol=1e-12)


def test_quasi_static_vehicle_path_has_consistent_rates(suspension_system):
    """The vehicle's nominal twist and acceleration are the derivatives of its pose."""
    path = suspension_system.nominal.vehicle_path
    t, h = 1.3, 1e-4
    pose = [pin.XYZQUATToSE3(path.pose(s)) for s in (t - h, t, t + h)]
    twist = pin.log6(pose[0].actInv(pose[2])).vector / (2 * h)
    np.testing.assert_allclose(path(t)[1], twist, rtol=1e-5, atol=1e-9)
    accel = (path(t + h)[1] - path(t - h)[1]) / (2 * h)
    np.testing.assert_allclose(path(t)[2], accel, rtol=1e-3, atol=1e-7)


def test_the_vehicle_poses_are_the_path_exponential_from_its_first_pose(suspension_system):
    """Batched poses M₀ exp₆(ξ(t)) equal Pinocchio's, row by row, sign of the quaternion
    included (as ``pin.SE3ToXYZQUAT`` gives it)."""
    path = suspension_system.nominal.vehicle_path
    times = np.linspace(-0.1, 3.2, 67)
    xi = path._spline(np.clip(times, 0.0, path._t_end))
    theirs = np.array([pin.SE3ToXYZQUAT(path._m0 * pin.exp6(row)) for row in xi])
    ours = path.poses(times)
    assert np.abs(ours - theirs).max() < 1e-14


def test_the_vehicle_twists_are_the_right_jacobian_products_at_every_instant(suspension_system):
    """Batched V = J_r(ξ) ξ̇ and V̇ = J_r ξ̈ + J̇_r ξ̇ equal the product instant by instant
    (J̇_r by its central difference, as the path forms it), and the vehicle is at rest
    before the start and after the end."""
    path = suspension_system.nominal.vehicle_path
    times = np.linspace(-0.1, 3.2, 67)
    _, twists, accels = path.many(times)
    d = path._delta
    for k, t in enumerate(times):
        if t < 0.0 or t > path._t_end:
            assert not twists[k].any() and not accels[k].any()
            continue
        xi, xid, xidd = (path._spline(t, order) for order in (0, 1, 2))
        jac = exp6_right_jacobian_many(xi[None])[0]
        rate = exp6_right_jacobian_many(
            np.array([path._spline(min(t + d, path._t_end)), path._spline(max(t - d, 0.0))])
        )
        jac_rate = (rate[0] - rate[1]) / (2 * d)
        np.testing.assert_allclose(twists[k], jac @ xid, rtol=0, atol=1e-15)
        np.testing.assert_allclose(accels[k], jac @ xidd + jac_rate @ xid, rtol=0, atol=1e-13)


def test_quasi_static_path_is_in_equilibrium(suspension_system):
    """At each instant the nominal vehicle pose balances gravity with the springs."""
    nominal = suspension_system.nominal
    susp = suspension_system.suspension
    model = nominal.model
    for t in (0.0, 1.25, 2.5):
        q, _, _ = nominal.state(t)
        g = pin.computeGeneralizedGravity(model, model.createData(), q)[:6]
        w = susp.wrench(nominal.vehicle_placement(t), np.zeros(6))
        np.testing.assert_allclose(g, w, atol=1e-6)


def test_controller_adds_gains_in_the_joint_rows(s1_system):
    pert = s1_system.perturbation
    t = 1.0
    with_ctrl = pert.terms(t)
    rigid = pert.rigid_terms(t)
    kp, kd = s1_system.controller.kp, s1_system.controller.kd
    np.testing.assert_allclose(np.diag(with_ctrl.K - rigid.K), kp)
    np.testing.assert_allclose(np.diag(with_ctrl.C - rigid.C), kd)


def test_the_vehicle_path_kept_for_the_terms_is_read_only_and_follows_its_path(
    suspension_system,
):
    """`NominalMotion` keeps the path at the last instants asked (the terms ask twice): a
    caller cannot change it in place, and another path is not answered from it."""
    import copy

    nominal = copy.copy(suspension_system.nominal)
    times = np.linspace(0.0, 2.0, 7)
    *_, twists = nominal.vehicle_motion(times)
    with pytest.raises(ValueError, match="read-only"):
        twists[0, 0] = 1.0
    _, v, _ = nominal.states(times)
    np.testing.assert_array_equal(v[:, :6], twists)

    class Faster:  # the same path at twice the pace
        def __init__(self, path):
            self.path = path

        def many(self, t):
            poses, twist, accel = self.path.many(2 * t)
            return poses, 2 * twist, 4 * accel

    nominal.vehicle_path = Faster(nominal.vehicle_path)
    *_, faster = nominal.vehicle_motion(times)
    np.testing.assert_allclose(faster, 2 * suspension_system.nominal.vehicle_motion(2 * times)[2])

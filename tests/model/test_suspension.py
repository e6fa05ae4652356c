"""Suspension: force law, tangent stiffness, and the paper's frequency targets."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg

from flexmm.dynamics.suspension_design import rigid_vehicle_modes
from flexmm.model.suspension import Suspension


def _corner_suspension():
    corners = np.array(
        [[0.5, 1.0, -0.25], [-0.5, 1.0, -0.25], [-0.5, -1.0, -0.25], [0.5, -1.0, -0.25]]
    )
    return Suspension(
        damping=np.eye(6), corners=corners, corner_stiffness=np.array([4e5, 3e5, 9e3])
    )


@pytest.mark.parametrize("seed", range(3))
def test_tangent_stiffness_equals_finite_difference_of_the_wrench(seed):
    """K = −∂Q/∂ξ, preload included, at a loaded (displaced, tilted) pose."""
    rng = np.random.default_rng(seed)
    susp = _corner_suspension()
    placement = pin.exp6(rng.normal(scale=0.1, size=6))
    eps = 1e-6
    fd = np.zeros((6, 6))
    for k in range(6):
        e = np.zeros(6)
        e[k] = eps
        plus = susp.wrench(placement * pin.exp6(e), np.zeros(6))
        minus = susp.wrench(placement * pin.exp6(-e), np.zeros(6))
        fd[:, k] = -(plus - minus) / (2 * eps)
    np.testing.assert_allclose(susp.stiffness_at(placement), fd, rtol=1e-6, atol=1e-4)


def test_matrix_law_tangent_equals_finite_difference():
    k6 = np.diag([1e5, 2e5, 3e4, 5e4, 6e4, 7e4])
    susp = Suspension(damping=np.zeros((6, 6)), stiffness=k6)
    placement = pin.exp6(np.array([0.01, -0.02, 0.05, 0.03, -0.04, 0.02]))
    eps = 1e-6
    fd = np.column_stack(
        [
            -(
                susp.wrench(placement * pin.exp6(e), np.zeros(6))
                - susp.wrench(placement * pin.exp6(-e), np.zeros(6))
            )
            / (2 * eps)
            for e in np.eye(6) * eps
        ]
    )
    np.testing.assert_allclose(susp.stiffness_at(placement), fd, rtol=1e-6)
    np.testing.assert_allclose(susp.linear_stiffness(), k6)


def test_corner_springs_give_the_classic_6x6_at_the_reference_pose():
    """Unloaded: K_zz = 4 kz, K_rxrx = Σ kz y² + ky z², K_rzrz = Σ kx y² + ky x²."""
    susp = _corner_suspension()
    k = susp.linear_stiffness()
    kx, ky, kz = susp.corner_stiffness
    assert k[2, 2] == pytest.approx(4 * kz)
    assert k[3, 3] == pytest.approx(4 * (kz * 1.0 + ky * 0.0625))
    assert k[5, 5] == pytest.approx(4 * (kx * 1.0 + ky * 0.25))
    np.testing.assert_allclose(k, k.T, atol=1e-9)


def test_rigid_robot_on_suspension_meets_the_papers_frequency_targets(suspension_system):
    """1.5 Hz in Z, 10 Hz in X and Y within 1%, for the rigid vehicle + arm + payload at the
    design pose, linearised at its static equilibrium (gravity tilt stiffness included)."""
    design = suspension_system.suspension_design
    freqs, _, _, _ = rigid_vehicle_modes(
        suspension_system.models, design.suspension, design.equilibrium
    )
    dominant = design.dominant
    assert freqs[dominant.index("z")] == pytest.approx(1.5, rel=0.01)
    assert freqs[dominant.index("x")] == pytest.approx(10.0, rel=0.01)
    assert freqs[dominant.index("y")] == pytest.approx(10.0, rel=0.01)


def test_modal_damping_ratio_is_065_in_all_six_modes(suspension_system):
    design = suspension_system.suspension_design
    _, _modes, mass, stiffness = rigid_vehicle_modes(
        suspension_system.models, design.suspension, design.equilibrium
    )
    n = 6
    state = np.block(
        [
            [np.zeros((n, n)), np.eye(n)],
            [-np.linalg.solve(mass, stiffness), -np.linalg.solve(mass, design.suspension.damping)],
        ]
    )
    eig = scipy.linalg.eigvals(state)
    zeta = -eig.real / np.abs(eig)
    np.testing.assert_allclose(zeta, 0.65, rtol=1e-6)


def test_static_sag_carries_the_weight(suspension_system):
    """At equilibrium the corner springs carry the total weight: Σ kz Δz = m g."""
    design = suspension_system.suspension_design
    susp = design.suspension
    placement = pin.XYZQUATToSE3(design.equilibrium[:7])
    wrench = susp.wrench(placement, np.zeros(6))
    force_world = placement.rotation @ wrench[:3]
    assert force_world[2] == pytest.approx(394.6 * 9.81, rel=1e-9)

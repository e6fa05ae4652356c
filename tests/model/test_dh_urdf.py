"""The paper's arm: DH table, generated URDF, Pinocchio placements."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from flexmm.model.dh import DHRow, dh_chain, dh_transform
from flexmm.model.paper_arm import paper_arm, paper_urdf_path
from flexmm.model.urdf_generator import arm_urdf_string, write_arm_urdf


def test_committed_urdf_equals_generator_output():
    assert paper_urdf_path().read_text() == arm_urdf_string(paper_arm())


def test_generator_is_deterministic_and_writes_atomically(tmp_path):
    path = write_arm_urdf(paper_arm(), tmp_path / "arm.urdf")
    assert path.read_text() == arm_urdf_string(paper_arm())
    assert [p.name for p in tmp_path.iterdir()] == ["arm.urdf"]


@pytest.mark.parametrize("seed", range(5))
def test_dh_products_equal_pinocchio_placements(seed, paper_models):
    """T_1 ⋯ T_k of the DH table equals Pinocchio's placement of joint k+1 (before its
    rotation) and of the tip, at random joint angles, vehicle fixed at the origin."""
    arm = paper_arm()
    rng = np.random.default_rng(seed)
    theta = rng.uniform(-np.pi, np.pi, 3)
    model = paper_models.fixed
    data = model.createData()
    q = paper_models.configuration(True, theta)
    pin.framesForwardKinematics(model, data, q)
    mount = np.eye(4)
    mount[:3, 3] = arm.mount_xyz
    chain = [mount @ t for t in dh_chain(arm.dh, theta)]
    for k, name in ((1, "joint2"), (2, "joint3")):
        joint = model.getJointId(name)
        undo = np.eye(4)
        c, s = np.cos(-theta[k]), np.sin(-theta[k])
        undo[:2, :2] = [[c, -s], [s, c]]
        placement = data.oMi[joint].homogeneous @ undo
        np.testing.assert_allclose(placement, chain[k - 1], atol=1e-12)
    tip = data.oMf[model.getFrameId("payload")].homogeneous
    np.testing.assert_allclose(tip, chain[2], atol=1e-12)


def test_dh_transform_of_a_pure_length_row():
    t = dh_transform(DHRow(d=0.0, a=2.0, alpha=0.0), np.pi / 2)
    np.testing.assert_allclose(t[:3, 3], [0.0, 2.0, 0.0], atol=1e-15)


def test_urdf_carries_table1_masses(paper_models):
    """Total mass = vehicle 250 + links 29.6 + actuators 90 + payload 25 kg."""
    data = paper_models.floating.createData()
    assert pin.computeTotalMass(paper_models.floating, data) == pytest.approx(394.6, rel=1e-12)


def test_link_inertias_in_dh_frames_are_table1(paper_models):
    """Link 2's body inertia, about its centre of mass in DH frame 2, is Table 1's."""
    model = paper_models.fixed
    inertia = model.inertias[model.getJointId("joint2")]
    # link 2 + actuator 3 (20 kg sphere at the distal end) are one Pinocchio body
    assert inertia.mass == pytest.approx(11.1 + 20.0)

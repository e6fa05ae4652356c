"""Batched integration and frame kinematics (flexmm.model.batched_kinematics) equal
Pinocchio's, one configuration at a time, for every joint type URDF produces."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from flexmm.model.batched_kinematics import (
    FrameTranslations,
    JointFrameVectors,
    eigen_quaternion_sign,
    integrate_many,
    supports,
)

_TYPES = [
    pin.JointModelFreeFlyer,
    pin.JointModelRX,
    pin.JointModelRY,
    pin.JointModelRZ,
    lambda: pin.JointModelRevoluteUnaligned(np.array([0.0, 0.6, 0.8])),
    pin.JointModelRUBX,
    pin.JointModelRUBY,
    pin.JointModelRUBZ,
    pin.JointModelRevoluteUnboundedUnaligned,
    pin.JointModelPX,
    pin.JointModelPY,
    pin.JointModelPZ,
    lambda: pin.JointModelPrismaticUnaligned(np.array([0.48, -0.6, 0.64])),
    pin.JointModelFreeFlyer,
    pin.JointModelRZ,
]


def _chain():
    """A serial chain of every covered joint type on random placements, with a tip frame."""
    pin.seed(7)
    model = pin.Model()
    parent = 0
    for k, make in enumerate(_TYPES):
        parent = model.addJoint(parent, make(), pin.SE3.Random(), f"j{k}")
    frame = model.addFrame(pin.Frame("tip", parent, 0, pin.SE3.Random(), pin.FrameType.OP_FRAME))
    return model, frame


def _random(model, rng, count):
    lower, upper = -np.ones(model.nq), np.ones(model.nq)
    qs = np.array([pin.randomConfiguration(model, lower, upper) for _ in range(count)])
    # twists of every size: small perturbations (the series branch) and large ones
    vs = rng.standard_normal((count, model.nv)) * np.geomspace(1e-7, 2.0, count)[:, None]
    return qs, vs


def test_every_urdf_joint_type_is_covered():
    model, _ = _chain()
    assert supports(model)


def test_integrate_many_is_pinocchios_integrate():
    model, _ = _chain()
    rng = np.random.default_rng(3)
    qs, vs = _random(model, rng, 40)
    ours = integrate_many(model, qs, vs)
    theirs = np.array([pin.integrate(model, q, v) for q, v in zip(qs, vs, strict=True)])
    # a quaternion and its negative are the same rotation: compare placements, not signs
    data = model.createData()
    for a, b in zip(ours, theirs, strict=True):
        pin.forwardKinematics(model, data, a)
        first = [m.copy() for m in data.oMi]
        pin.forwardKinematics(model, data, b)
        for m1, m2 in zip(first, data.oMi, strict=True):
            assert np.abs(m1.homogeneous - m2.homogeneous).max() < 1e-12
    one_coordinate = [j.idx_q for j in list(model.joints)[1:] if j.nq == 1]
    assert np.abs(ours[:, one_coordinate] - theirs[:, one_coordinate]).max() < 1e-14


def test_frame_translations_are_pinocchios_forward_kinematics():
    model, frame = _chain()
    rng = np.random.default_rng(4)
    qs, _ = _random(model, rng, 40)
    ours = FrameTranslations(model, frame).translations(qs)
    data = model.createData()
    theirs = []
    for q in qs:
        pin.forwardKinematics(model, data, q)
        theirs.append(pin.updateFramePlacement(model, data, frame).translation.copy())
    assert np.abs(ours - np.array(theirs)).max() < 1e-12


def test_a_joint_type_it_does_not_cover_is_said():
    model = pin.Model()
    model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    assert not supports(model)
    with pytest.raises(ValueError, match="ball"):
        integrate_many(model, pin.neutral(model)[None], np.zeros((1, 3)))


def test_a_world_vector_in_a_joint_frame_is_pinocchios_rotation_transposed():
    model, _ = _chain()
    rng = np.random.default_rng(5)
    qs, _ = _random(model, rng, 30)
    gravity = np.array([0.3, -1.2, -9.81])
    data = model.createData()
    joints = (1, 5, 9, model.njoints - 1)  # on one chain: the passes they share made once
    together = JointFrameVectors(model, joints).in_joint_frames(qs, gravity)
    for joint, ours in zip(joints, together, strict=True):
        theirs = []
        for q in qs:
            pin.forwardKinematics(model, data, q)
            theirs.append(data.oMi[joint].rotation.T @ gravity)
        assert np.abs(ours - np.array(theirs)).max() < 1e-12
        alone = JointFrameVectors(model, [joint]).in_joint_frames(qs, gravity)[0]
        assert np.array_equal(alone, ours)


def test_world_vectors_in_the_frames_of_two_branches_are_pinocchios():
    """Joints on two branches of a tree (a shared trunk passed once)."""
    model = pin.Model()
    rng = np.random.default_rng(6)

    def placement():
        return pin.SE3(pin.exp3(rng.standard_normal(3)), rng.standard_normal(3))

    trunk = model.addJoint(0, pin.JointModelFreeFlyer(), placement(), "trunk")
    left = model.addJoint(trunk, pin.JointModelRZ(), placement(), "left")
    left = model.addJoint(left, pin.JointModelRUBY(), placement(), "left_end")
    right = model.addJoint(trunk, pin.JointModelRX(), placement(), "right")
    qs = np.array(
        [pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq)) for _ in range(7)]
    )
    gravity = np.array([0.0, 0.0, -9.81])
    ours = JointFrameVectors(model, [right, left]).in_joint_frames(qs, gravity)
    data = model.createData()
    for k, q in enumerate(qs):
        pin.forwardKinematics(model, data, q)
        for out, joint in zip(ours, (right, left), strict=True):
            assert np.abs(out[k] - data.oMi[joint].rotation.T @ gravity).max() < 1e-12


def test_the_quaternion_sign_is_eigens_matrix_conversion():
    """q times its sign is the quaternion ``pin.SE3ToXYZQUAT`` returns for q's rotation,
    on rotations of every size (each branch of Eigen's conversion) and both signs."""
    rng = np.random.default_rng(7)
    quaternions = rng.standard_normal((4000, 4))
    quaternions /= np.linalg.norm(quaternions, axis=1)[:, None]
    ours = quaternions * eigen_quaternion_sign(quaternions)[:, None]
    theirs = np.array(
        [pin.SE3ToXYZQUAT(pin.XYZQUATToSE3(np.r_[0.0, 0.0, 0.0, q]))[3:] for q in quaternions]
    )
    assert np.abs(ours - theirs).max() < 1e-12
    assert (quaternions[:, 3] < 0).any() and (4 * quaternions[:, 3] ** 2 - 1 < 0).any()

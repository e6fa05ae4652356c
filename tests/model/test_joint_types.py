"""Every URDF joint type Pinocchio reads: revolute, continuous (nq ≠ nv), prismatic, fixed,
held; floating and planar refused with the reason."""

import numpy as np
import pinocchio as pin
import pytest

import flexmm
from flexmm.dynamics.trajectory import PointToPoint
from flexmm.errors import ModelError, SpecError
from flexmm.model.robot import build_models
from flexmm.model.spec import load_spec


def _urdf(first: str = "revolute", second: str = "revolute", finger: str = "prismatic") -> str:
    """A two-link arm (joint1 about z, joint2 about y) with a one-finger gripper; link
    inertias with products of inertia."""
    limit1 = (
        ""
        if first == "continuous"
        else '<limit effort="200" velocity="10" lower="-20" upper="20"/>'
    )
    limit2 = (
        '<limit effort="200" velocity="10" lower="-0.5" upper="0.5"/>'
        if second == "prismatic"
        else (
            ""
            if second == "continuous"
            else '<limit effort="200" velocity="10" lower="-3" upper="3"/>'
        )
    )
    return f"""<?xml version="1.0"?>
<robot name="two_link">
  <link name="base"><inertial><mass value="5"/>
    <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
  <link name="link1"><inertial><origin xyz="0.02 0.01 0.2" rpy="0.1 0.2 0.3"/><mass value="3"/>
    <inertia ixx="0.05" ixy="0.002" ixz="-0.001" iyy="0.048" iyz="0.003" izz="0.012"/>
  </inertial></link>
  <link name="link2"><inertial><origin xyz="0.25 0 0.01"/><mass value="2"/>
    <inertia ixx="0.003" ixy="0.0005" ixz="0" iyy="0.04" iyz="0" izz="0.04"/></inertial></link>
  <link name="finger"><inertial><mass value="0.3"/>
    <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>
  <link name="tip"/>
  <joint name="joint1" type="{first}"><parent link="base"/><child link="link1"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>{limit1}</joint>
  <joint name="joint2" type="{second}"><parent link="link1"/><child link="link2"/>
    <origin xyz="0 0 0.4"/><axis xyz="0 1 0"/>{limit2}</joint>
  <joint name="tip_joint" type="fixed"><parent link="link2"/><child link="tip"/>
    <origin xyz="0.5 0 0"/></joint>
  <joint name="finger_joint" type="{finger}"><parent link="link2"/><child link="finger"/>
    <origin xyz="0.5 0 0.05" rpy="0 0.3 0"/><axis xyz="0 0 1"/>
    <limit effort="10" velocity="1" lower="0" upper="0.04"/></joint>
</robot>
"""


def _spec(tmp_path, urdf: str, held: str = "finger_joint = 0.03", name: str = "arm"):
    (tmp_path / f"{name}.urdf").write_text(urdf)
    path = tmp_path / f"{name}.toml"
    path.write_text(f"""
[model]
urdf = "{name}.urdf"
vehicle_link = "base"
tip_link = "tip"
arm_joints = ["joint1", "joint2"]
[model.held_joints]
{held}
[vehicle]
locked = true
[control]
bandwidth = 5.0
""")
    return load_spec(path)


def test_a_held_joint_is_the_full_model_at_its_value_crba_and_gravity(tmp_path):
    """The held model's mass matrix and gravity torques equal the full model's arm block
    with the held joint at its value."""
    spec = _spec(tmp_path, _urdf())
    held = build_models(spec).fixed
    full = pin.buildModelFromXML(_urdf())
    assert held.nv == 2 and full.nv == 3
    for joints in ([0.3, -0.7], [2.0, 1.1]):
        q_full = np.array([*joints, 0.03])
        m_full = pin.crba(full, full.createData(), q_full)
        g_full = pin.computeGeneralizedGravity(full, full.createData(), q_full)
        q = np.array(joints)
        m_held = pin.crba(held, held.createData(), q)
        g_held = pin.computeGeneralizedGravity(held, held.createData(), q)
        np.testing.assert_allclose(np.triu(m_held), np.triu(m_full[:2, :2]), rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(g_held, g_full[:2], rtol=1e-12, atol=1e-12)
        data, data_full = held.createData(), full.createData()
        pin.framesForwardKinematics(held, data, q)
        pin.framesForwardKinematics(full, data_full, q_full)
        finger = held.getFrameId("finger", pin.BODY)
        np.testing.assert_allclose(
            data.oMf[finger].homogeneous,
            data_full.oMf[full.getFrameId("finger", pin.BODY)].homogeneous,
            atol=1e-14,
        )


def test_an_unlisted_movable_joint_is_named_with_both_ways_out(tmp_path):
    (tmp_path / "arm.urdf").write_text(_urdf())
    spec = _spec(tmp_path, _urdf(), held="")
    with pytest.raises(ModelError, match=r"finger_joint.*model.held_joints"):
        build_models(spec)


@pytest.mark.parametrize(
    ("held", "key", "words"),
    [
        ("finger_joint = 0.1", "model.held_joints", "outside its limits"),
        ("fingerjoint = 0.0", "model.held_joints.fingerjoint", "finger_joint"),
        ("tip_joint = 0.0", "model.held_joints.tip_joint", "it is fixed"),
        ("joint2 = 0.0", "model.held_joints.joint2", "not also in model.arm_joints"),
    ],
)
def test_bad_held_joints_name_the_key(tmp_path, held, key, words):
    with pytest.raises(SpecError) as info:
        _spec(tmp_path, _urdf(), held=held)
    assert info.value.key == key
    assert words in str(info.value)


def _tip_history(spec, start, end):
    system = flexmm.build_system(
        spec, flexmm.SystemOptions(locked=True), trajectory=PointToPoint(start, end, 1.0)
    )
    return flexmm.simulate(system, step=2e-3)


def test_a_continuous_joint_runs_as_the_same_revolute_joint_across_pi(tmp_path):
    """nq ≠ nv: joint1 continuous ((cos θ, sin θ) in q) and the same joint revolute with
    wide limits give the same run, through θ = π and beyond, where atan2 wraps."""
    revolute = _spec(tmp_path, _urdf("revolute"), name="revolute")
    continuous = _spec(tmp_path, _urdf("continuous"), name="continuous")
    models = build_models(continuous)
    assert models.fixed.nq == 3 and models.fixed.nv == 2
    assert models.continuous.tolist() == [True, False]
    start, end = (2.6, 0.4), (4.2, -0.3)  # 149° to 241°
    a = _tip_history(revolute, start, end)
    b = _tip_history(continuous, start, end)
    assert a.q[:, 0].max() > np.pi + 0.5  # it really crosses π
    np.testing.assert_allclose(b.q, a.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.tip_error, a.tip_error, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.joint_torque, a.joint_torque, rtol=1e-9, atol=1e-9)
    assert a.max_tip_error > 1e-6  # the PD lags: a tip error to compare


def test_joint_values_round_trip_and_follow_the_command_past_pi(tmp_path):
    models = build_models(_spec(tmp_path, _urdf("continuous")))
    joints = np.array([[3.5, 0.2], [-7.0, -0.1]])
    q = np.zeros((2, models.fixed.nq))
    models.set_joints(True, q, joints)
    np.testing.assert_allclose(models.joint_values(True, q, near=joints), joints, atol=1e-14)
    wrapped = models.joint_values(True, q)
    assert np.all(np.abs(wrapped[:, 0]) <= np.pi)


def test_a_prismatic_arm_joint_runs_with_si_poses_and_newton_units(tmp_path):
    spec = _spec(tmp_path, _urdf(second="prismatic"))
    models = build_models(spec)
    assert models.prismatic.tolist() == [False, True]
    result = _tip_history(spec, (0.0, -0.2), (0.5, 0.3))
    assert np.isfinite(result.tip_error).all() and result.max_tip_error > 0
    assert list(result.metadata["prismatic_joints"]) == ["joint2"]
    from flexmm.studies.cases import case_quantities

    quantities = case_quantities(result)
    assert quantities["peak_torque_joint2"][0] == "N"
    assert quantities["peak_torque_joint1"][0] == "N·m"
    deviation = result.metadata["validity"]["joint_deviation_rad"]
    assert deviation["where"] == "joint1"  # the prismatic joint's metres are not radians


def test_degree_poses_are_refused_for_a_prismatic_arm(tmp_path):
    (tmp_path / "arm.urdf").write_text(_urdf(second="prismatic"))
    (tmp_path / "arm.toml").write_text("""
[model]
urdf = "arm.urdf"
vehicle_link = "base"
tip_link = "tip"
arm_joints = ["joint1", "joint2"]
held_joints = {finger_joint = 0.0}
[vehicle]
locked = true
[motion]
pose_a_deg = [0.0, 0.0]
pose_b_deg = [10.0, 0.1]
""")
    with pytest.raises(SpecError) as info:
        load_spec(tmp_path / "arm.toml")
    assert info.value.key == "motion.pose_a_deg" and "motion.pose_a" in str(info.value)


@pytest.mark.parametrize(
    ("kind", "why"), [("floating", "second free body"), ("planar", "unactuated 3-DOF")]
)
def test_floating_and_planar_joints_are_refused_with_the_reason(tmp_path, kind, why):
    urdf = _urdf().replace(
        'name="finger_joint" type="prismatic"', f'name="finger_joint" type="{kind}"'
    )
    with pytest.raises(ModelError, match=why):
        _spec(tmp_path, urdf)


def test_a_continuous_joint_across_pi_agrees_with_the_nonlinear_aba_reference(tmp_path):
    """Pinocchio's ABA integrates (cos θ, sin θ) on the circle; the perturbation method
    linearises about the command: the two tip errors agree to the linearisation's order."""
    spec = _spec(tmp_path, _urdf("continuous"), name="continuous")
    system = flexmm.build_system(
        spec,
        flexmm.SystemOptions(locked=True),
        trajectory=PointToPoint((2.6, 0.4), (4.2, -0.3), 1.0),
    )
    linear = flexmm.simulate(system, step=2e-3)
    reference = flexmm.simulate_reference(system, output_step=2e-3)
    assert reference.q[:, 0].max() > np.pi + 0.5  # the reference crosses π as well
    peak = linear.max_tip_error
    assert abs(reference.max_tip_error - peak) < 0.02 * peak
    np.testing.assert_allclose(reference.tip_error, linear.tip_error, rtol=0, atol=0.05 * peak)

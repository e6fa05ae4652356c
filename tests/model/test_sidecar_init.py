"""`flexmm init`: a first sidecar for any URDF robot, by the rules of
`flexmm.model.sidecar_init`, that reads back as a valid spec."""

import math

import numpy as np
import pytest

from flexmm.cli import main
from flexmm.errors import ModelError
from flexmm.model.robot import build_models
from flexmm.model.sidecar_init import (
    LIMIT_MARGIN,
    TUBE_DENSITY,
    TUBE_INNER_RATIO,
    init_sidecar,
)
from flexmm.model.spec import load_spec


def _write(tmp_path, robot, **options):
    out = tmp_path / f"{robot}.toml"
    draft = init_sidecar(robot, out=out, **options)
    out.write_text(draft.text)
    return draft, load_spec(out)


def test_panda_arm_is_its_seven_joints_fingers_held_tip_at_the_tcp(tmp_path):
    draft, spec = _write(tmp_path, "panda")
    assert draft.arm_joints == tuple(f"panda_joint{i}" for i in range(1, 8))
    assert set(draft.held_joints) == {"panda_finger_joint1", "panda_finger_joint2"}
    assert draft.tip_link == "panda_hand_tcp"
    assert dict(spec.model.held_joints) == {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}
    models = build_models(spec)
    assert models.fixed.nv == 7 and models.floating.nv == 13


def test_a_gripper_joint_is_held_not_an_arm_joint(tmp_path):
    draft, _ = _write(tmp_path, "so100")
    assert "gripper" in draft.held_joints and "gripper" not in draft.arm_joints
    assert len(draft.arm_joints) == 5


def test_the_same_robot_gives_the_same_sidecar_byte_for_byte(tmp_path):
    first = init_sidecar("ur5", out=tmp_path / "a.toml", flexible="all").text
    second = init_sidecar("ur5", out=tmp_path / "a.toml", flexible="all").text
    assert first == second


def _pinocchio_jacobian_sigma(models, joints):
    import pinocchio as pin

    model = models.fixed
    data = model.createData()
    q = models.configuration(True, np.asarray(joints))
    jacobian = pin.computeFrameJacobian(
        model, data, q, models.tip_frame_fixed, pin.LOCAL_WORLD_ALIGNED
    )
    return np.linalg.svd(jacobian, compute_uv=False).min()


@pytest.mark.parametrize("robot", ["ur5", "xarm7", "kinova"])
def test_poses_are_inside_the_limits_margin_and_less_singular_than_zero(tmp_path, robot):
    _, spec = _write(tmp_path, robot, fixed_base=True)
    models = build_models(spec)
    lower = np.asarray(models.fixed.lowerPositionLimit)[models.arm_q_fixed]
    upper = np.asarray(models.fixed.upperPositionLimit)[models.arm_q_fixed]
    for pose in (spec.pose("A"), spec.pose("B")):
        for i, value in enumerate(pose):
            lo, hi = lower[i], upper[i]
            if models.continuous[i] or hi - lo > 2 * math.pi:  # the rule's range: ±π
                lo, hi = -math.pi, math.pi
            span = hi - lo
            assert lo + 0.99 * LIMIT_MARGIN * span <= value <= hi - 0.99 * LIMIT_MARGIN * span
        sigma = _pinocchio_jacobian_sigma(models, pose)
        assert sigma > 1.5 * _pinocchio_jacobian_sigma(models, np.zeros(len(pose)))
        assert sigma > 0.01  # m/rad (or rad/rad): a well-conditioned pose


def test_tubes_carry_the_stated_share_of_the_link_mass(tmp_path):
    draft, spec = _write(tmp_path, "ur5", flexible="all")
    assert draft.flexible == ("upper_arm_link", "forearm_link")
    assert any("wrist_1_link is rigid" in note for note in draft.notes)
    import yourdfpy

    urdf = yourdfpy.URDF.load(str(spec.model.urdf), load_meshes=False, build_scene_graph=False)
    masses = {link.name: link.inertial.mass for link in urdf.robot.links if link.inertial}
    text = draft.text
    for flex in spec.flexible:
        share = float(
            text.split(f"[flexible.{flex.link}]")[0].rsplit("carrying ", 1)[1][:3].rstrip("%")
        )
        length = (
            float(
                text.split(f"[flexible.{flex.link}]")[0]
                .rsplit("an aluminium tube ", 1)[1]
                .split(" mm")[0]
            )
            / 1e3
        )
        area = math.pi / 4 * (flex.outer_diameter**2 - flex.inner_diameter**2)
        assert flex.inner_diameter == pytest.approx(
            TUBE_INNER_RATIO * flex.outer_diameter, rel=1e-3
        )
        assert TUBE_DENSITY * area * length == pytest.approx(
            share / 100 * masses[flex.link], rel=0.02
        )


def test_a_mobile_base_stands_on_its_wheels(tmp_path):
    draft, spec = _write(tmp_path, "tiago_pro", vehicle_link="base_link")
    assert spec.model.vehicle_link == "base_footprint"
    assert draft.arm_joints[0] == "torso_lift_joint"  # prismatic, an arm joint
    assert any("forks" in note for note in draft.notes)
    corners = np.array(spec.suspension.corners)
    assert corners.shape == (4, 3)
    np.testing.assert_allclose(corners[:, 2], 0.0, atol=1e-9)  # on the ground
    assert np.ptp(corners[:, 0]) > 0.3 and np.ptp(corners[:, 1]) > 0.3
    assert spec.motion.pose_a is not None  # SI poses: a prismatic joint


def test_unknown_links_and_contradicting_options_are_named(tmp_path):
    with pytest.raises(ModelError, match="--tip-link 'nope'"):
        init_sidecar("ur5", out=tmp_path / "x.toml", tip_link="nope")
    with pytest.raises(ModelError, match="--vehicle-link 'nope'"):
        init_sidecar("ur5", out=tmp_path / "x.toml", vehicle_link="nope")
    with pytest.raises(ValueError, match="--fixed-base and --vehicle-link"):
        init_sidecar("ur5", out=tmp_path / "x.toml", fixed_base=True, vehicle_link="base_link")
    with pytest.raises(ModelError, match="flexible link 'nope'"):
        init_sidecar("ur5", out=tmp_path / "x.toml", flexible=("nope",))


def test_the_cli_writes_a_sidecar_that_runs(tmp_path, capsys):
    out = tmp_path / "ur10.toml"
    assert main(["init", "ur10", "--fixed-base", "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    spec = load_spec(out)
    assert spec.suspension.locked or spec.model.vehicle_link == "world"
    assert main(["run", "S1", "--spec", str(out), "--out", str(tmp_path / "run")]) == 0
    assert main(["init", "ur10", "--out", str(tmp_path / "x.txt")]) == 2
    before = out.read_text()
    assert main(["init", "ur5", "--out", str(out)]) == 2  # kept, not overwritten
    assert out.read_text() == before
    assert main(["init", "ur5", "--out", str(out), "--force"]) == 0
    assert out.read_text() != before

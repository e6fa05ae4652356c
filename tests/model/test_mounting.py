"""Robot variants: any URDF arm (an example-robot-data UR5 here) on the vehicle, with
flexible links from a hand-written sidecar."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from flexmm.cli import main
from flexmm.control.system import build_system
from flexmm.dynamics.simulate import simulate
from flexmm.dynamics.system import SystemOptions
from flexmm.errors import SpecError
from flexmm.model.mounting import arm_urdf_path
from flexmm.model.paper_arm import models_dir
from flexmm.model.spec import load_spec
from flexmm.results import load_result

UR5 = models_dir() / "ur5_on_vehicle.toml"


@pytest.fixture(scope="module")
def ur5_spec():
    return load_spec(UR5)


def test_the_ur5_is_mounted_on_the_vehicle(ur5_spec):
    model = pin.buildModelFromXML(ur5_spec.model.urdf_text, pin.JointModelFreeFlyer())
    data = model.createData()
    # a free-flyer root keeps the arm's base link mass (a fixed base drops it)
    arm = pin.buildModelFromUrdf(str(arm_urdf_path("ur5", UR5.parent)), pin.JointModelFreeFlyer())
    assert pin.computeTotalMass(model, data) == pytest.approx(
        250.0 + pin.computeTotalMass(arm, arm.createData()), rel=1e-12
    )
    assert model.nv == 6 + 6


@pytest.mark.parametrize("t", (0.0, 1.3))
def test_rigid_block_of_M_equals_crba_of_the_urdf_on_a_free_flyer(ur5_spec, t):
    system = build_system(ur5_spec, SystemOptions(locked=False, flexible=True))
    pert = system.perturbation
    rigid = pin.buildModelFromXML(ur5_spec.model.urdf_text, pin.JointModelFreeFlyer())
    q = system.nominal.state(t)[0]
    q_rigid = pin.neutral(rigid)
    q_rigid[:7] = q[:7]
    for name in ur5_spec.model.arm_joints:
        q_rigid[rigid.joints[rigid.getJointId(name)].idx_q] = q[
            pert.model.joints[pert.model.getJointId(name)].idx_q
        ]
    crba = pin.crba(rigid, rigid.createData(), q_rigid)
    crba = np.triu(crba) + np.triu(crba, 1).T
    rows = np.concatenate([pert.layout.vehicle, pert.layout.joints])
    mass = pert.terms(t).M[np.ix_(rows, rows)]
    np.testing.assert_allclose(mass, crba, rtol=1e-9, atol=1e-12 * np.abs(crba).max())


def test_flexible_ur5_links_carry_the_urdf_mass_properties(ur5_spec):
    system = build_system(ur5_spec, SystemOptions(locked=True, flexible=True))
    for item in system.perturbation.flexible:
        link = item.link
        fe = link.rigid_modes.T @ link.mass_full @ link.rigid_modes
        np.testing.assert_allclose(
            fe, system.perturbation.model.inertias[item.joint_id].matrix(), atol=1e-9
        )
    result = simulate(system)
    assert 0 < result.max_tip_error < 0.05


def test_ur5_variant_runs_from_the_cli(tmp_path, capsys):
    assert main(["run", "S5", "--spec", str(UR5), "--out", str(tmp_path), "--quiet"]) == 0
    result = load_result(tmp_path / "S5")
    assert result.joint_names[0] == "shoulder_pan_joint"
    assert result.max_tip_error > 0
    assert "S5" in capsys.readouterr().out


def test_unknown_arm_names_the_key(tmp_path):
    (tmp_path / "bad.toml").write_text(UR5.read_text().replace('arm = "ur5"', 'arm = "ur55"'))
    with pytest.raises(SpecError, match=r"model\.arm"):
        load_spec(tmp_path / "bad.toml")


def test_an_arm_without_a_vehicle_body_runs_on_a_fixed_base(tmp_path):
    text = UR5.read_text()
    start = text.index("[vehicle.body]")
    end = text.index("[vehicle.suspension]")
    text = text[:start] + text[end:]
    # the UR5 file's root link is "world" (fixed to its base_link)
    text = text.replace('vehicle_link = "vehicle"', 'vehicle_link = "world"')
    text = text.replace("locked = false", "locked = true")
    (tmp_path / "fixed.toml").write_text(text)
    spec = load_spec(tmp_path / "fixed.toml")
    assert spec.model.urdf == arm_urdf_path("ur5", UR5.parent)
    result = simulate(build_system(spec, SystemOptions(flexible=True)))
    assert 0 < result.max_tip_error < 0.05
    assert np.all(result.vehicle_pose == 0.0)


def test_ur3_is_the_ur3s_urdf_not_the_ur5s():
    """example-robot-data's table maps "ur3" to its UR5 loader; the UR3Loader's file wins:
    the UR3's shoulder is 0.1519 m high, the UR5's 0.089159 m."""
    from pathlib import Path

    import yourdfpy

    from flexmm.model.mounting import arm_urdf_path

    path = arm_urdf_path("ur3", Path("."))
    assert path.name == "ur3_robot.urdf"
    robot = yourdfpy.URDF.load(str(path), load_meshes=False, build_scene_graph=False).robot
    lift = next(j for j in robot.joints if j.name == "shoulder_pan_joint")
    assert abs(lift.origin[2, 3] - 0.1519) < 1e-9

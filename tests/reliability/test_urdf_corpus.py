"""URDF campaign: every malformed file of tests/reliability/corpus/ raises a ModelError naming
the file and the link or joint at fault — from `check_urdf`, from the sidecar's URDF read
(`parse_spec`), from `build_models` and from `flexible_urdf` alike — before Pinocchio or
yourdfpy read it; mutated copies of the paper's URDF load or raise a named error.
"""

from __future__ import annotations

import copy
import dataclasses
import warnings
from pathlib import Path

import pinocchio as pin
import pytest
import reliability_campaign as rc
from hypothesis import given

from flexmm.errors import FlexmmWarning, ModelError
from flexmm.model.flexible_urdf import flexible_urdf
from flexmm.model.robot import build_models
from flexmm.model.spec import load_spec, parse_spec
from flexmm.model.urdf_check import SUPPORTED_JOINT_TYPES, check_urdf

CORPUS = Path(__file__).parent / "corpus"

#: file -> fragments its ModelError must contain (besides the file name).
MALFORMED = {
    "not_xml.urdf": ["not well-formed XML"],
    "empty.urdf": ["empty"],
    "truncated.urdf": ["not well-formed XML", "line 12"],
    "binary.urdf": ["not well-formed XML"],
    "no_robot.urdf": ["root element is <model>", "<robot>"],
    "dangling_parent.urdf": ["joint 'joint1'", "parent link 'chassis'"],
    "dangling_child.urdf": ["joint 'payload_joint'", "child link 'tool'"],
    "loop.urdf": ["link 'link1'", "child of two joints", "'joint1'", "'joint3'"],
    "self_loop.urdf": ["joint 'joint2'", "link 'link1' to itself"],
    "cycle.urdf": ["form a loop", "'joint1'", "'joint2'", "'joint3'", "'link1'"],
    "two_roots.urdf": ["one root link", "'vehicle'", "'spare'"],
    "duplicate_link.urdf": ["two links are named 'link1'"],
    "duplicate_joint.urdf": ["two joints are named 'joint1'"],
    "missing_inertial.urdf": ["link 'link1'", "joint 'joint1'", "no mass"],
    "zero_inertia.urdf": ["link 'link1'", "joint 'joint1'", "principal moments of inertia 0"],
    "indefinite_inertia.urdf": ["link 'link1'", "not positive semi-definite"],
    "negative_mass.urdf": ["link 'link1'", "negative mass -10 kg"],
    "nan_mass.urdf": ["link 'link1'", "<mass value>", "finite"],
    "bad_number.urdf": ["joint 'joint1'", "<origin xyz>", "'0 0 abc'"],
    "zero_axis.urdf": ["joint 'joint1'", "<axis xyz> is zero"],
    "missing_limit.urdf": ["joint 'joint1'", "needs <limit"],
    "inverted_limit.urdf": ["joint 'joint1'", "lower 1 is above upper -1"],
    "planar_joint.urdf": ["joint 'joint1'", "a planar joint is an unactuated 3-DOF joint"],
    "unknown_joint_type.urdf": ["joint 'joint1'", "type 'hinge' is not a URDF joint type"],
    "missing_joint_type.urdf": ["joint 'joint1'", "has no type"],
    "unnamed_link.urdf": ["link number 2", "has no name"],
    "mesh_missing.urdf": ["link 'link1'", "meshes/missing.stl", "does not exist"],
    "mesh_outside.urdf": ["link 'link1'", "points outside the model's folder"],
    "mesh_absolute.urdf": ["link 'link1'", "file:///etc/passwd", "outside the model's folder"],
    "mesh_package.urdf": ["link 'link1'", "package://no_such_package", "does not resolve"],
    "mesh_url.urdf": ["link 'link1'", "scheme 'http' is not read"],
    "xacro_unexpanded.urdf": ["xacro", "expand the macros"],
    # hostile XML: tests/reliability/test_hostile_xml.py tries them harder
    "billion_laughs.urdf": ["DOCTYPE"],
    "utf16_laughs.urdf": ["DOCTYPE"],
    "xxe.urdf": ["DOCTYPE"],
    "xxe_parameter.urdf": ["DOCTYPE"],
    "external_dtd.urdf": ["DOCTYPE"],
    "xinclude.urdf": ["XInclude", "is not URDF"],
}
VALID = ("valid.urdf", "valid_mesh.urdf")
WARNS = {"nonphysical_inertia.urdf": ["link 'link1'", "triangle inequality"]}


def test_every_corpus_file_has_an_expected_outcome():
    files = {p.name for p in CORPUS.glob("*.urdf")}
    assert files == set(MALFORMED) | set(VALID) | set(WARNS)


def _spec_for(urdf: Path):
    data = copy.deepcopy(rc.BASE_SPEC)
    data["model"]["urdf"] = str(urdf)
    data["model"]["arm_joints"] = ["joint1"]
    data["motion"]["pose_a_deg"] = [0.0]
    data["motion"]["pose_b_deg"] = [90.0]
    data["control"].pop("effort_limits", None)  # three limits for the paper's three joints
    del data["flexible"]
    return data


def _assert_names(exc: ModelError, path: Path, fragments) -> None:
    text = str(exc)
    assert text.startswith(str(path)), text
    for fragment in fragments:
        assert fragment in text, (fragment, text)
    assert "Traceback" not in text


@pytest.mark.parametrize("name", sorted(MALFORMED))
def test_malformed_urdf_is_a_model_error_naming_file_and_element(name):
    path = CORPUS / name
    with pytest.raises(ModelError) as info:
        check_urdf(path)
    _assert_names(info.value, path, MALFORMED[name])


@pytest.mark.parametrize("name", sorted(MALFORMED))
def test_malformed_urdf_is_refused_by_every_reader(name, paper_spec, monkeypatch):
    """The sidecar's URDF read, build_models and flexible_urdf refuse it the same way, and
    neither Pinocchio nor yourdfpy is ever handed the file."""
    path = CORPUS / name

    def forbidden(*args, **kwargs):
        raise AssertionError("a malformed URDF reached Pinocchio or yourdfpy")

    monkeypatch.setattr(pin, "buildModelFromUrdf", forbidden)
    monkeypatch.setattr(pin, "buildModelFromXML", forbidden)
    monkeypatch.setattr("yourdfpy.URDF.load", forbidden)
    with pytest.raises(ModelError) as info:
        parse_spec(_spec_for(path), rc.SPEC_PATH)
    _assert_names(info.value, path, MALFORMED[name])
    spec = dataclasses.replace(
        paper_spec, model=dataclasses.replace(paper_spec.model, urdf=path.resolve())
    )
    with pytest.raises(ModelError) as info:
        build_models(spec)
    _assert_names(info.value, path.resolve(), MALFORMED[name])
    with pytest.raises(ModelError) as info:
        flexible_urdf(path, ("link1",), "payload")
    _assert_names(info.value, path, MALFORMED[name])


@pytest.mark.parametrize("name", VALID)
def test_valid_corpus_files_pass_and_load_in_pinocchio(name):
    summary = check_urdf(CORPUS / name)
    assert summary.root == "vehicle"
    assert summary.joint_types == {"joint1": "revolute", "payload_joint": "fixed"}
    assert summary.joint("joint1").lower == pytest.approx(-3.14)
    spec = parse_spec(_spec_for(CORPUS / name), rc.SPEC_PATH)
    models = build_models(spec)
    assert models.fixed.nv == 1
    assert models.floating.inertias[2].mass == pytest.approx(15.0)


def test_a_non_physical_inertia_warns_but_loads():
    path = CORPUS / "nonphysical_inertia.urdf"
    with pytest.warns(FlexmmWarning) as record:
        check_urdf(path)
    text = str(record[0].message)
    for fragment in WARNS[path.name]:
        assert fragment in text


def test_the_paper_urdf_passes_silently():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        summary = check_urdf(rc.URDF_PATH)
    assert summary.root == "vehicle"
    assert set(SUPPORTED_JOINT_TYPES) >= set(summary.joint_types.values())


def test_flexmms_own_elastic_joints_pass_the_check(paper_spec):
    text, _ = flexible_urdf(paper_spec.model.urdf, ("link1", "link2", "link3"), "payload")
    models = build_models(paper_spec, text)
    assert models.fixed.nv == 3 + 3 * 6
    with pytest.raises(ModelError, match="a floating joint makes its child a second free body"):
        check_urdf(paper_spec.model.urdf, text=text)


def test_a_missing_urdf_file_is_named():
    path = CORPUS / "no_such_file.urdf"
    with pytest.raises(ModelError, match="does not exist") as info:
        check_urdf(path)
    assert str(path) in str(info.value)


def test_a_long_chain_of_fixed_links_does_not_hit_the_recursion_limit(tmp_path):
    n = 3000
    links = "".join(
        f'<link name="l{i}"><inertial><mass value="1"/>'
        f'<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>'
        for i in range(n)
    )
    joints = "".join(
        f'<joint name="j{i}" type="fixed"><parent link="l{i}"/><child link="l{i + 1}"/></joint>'
        for i in range(n - 1)
    )
    path = tmp_path / "chain.urdf"
    path.write_text(f'<robot name="chain">{links}{joints}</robot>')
    assert check_urdf(path).root == "l0"


@rc.campaign_settings("urdf_mutation")
@given(rc.mutated_urdfs())
def test_mutated_paper_urdfs_load_or_raise_a_named_error(tmp_path_factory, case):
    _, text = case
    folder = tmp_path_factory.getbasetemp() / "urdf_mutation"
    folder.mkdir(exist_ok=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FlexmmWarning)
        outcome = rc.urdf_outcome(text, folder)
    rc.OUTCOMES["urdf_mutation"][outcome] += 1


def test_real_robot_urdfs_are_not_refused_by_mistake():
    """example-robot-data's arms pass; its refusals are real defects of those files."""
    pytest.importorskip("example_robot_data")
    from example_robot_data.robots_loader import getModelPath

    base = Path(getModelPath("ur_description/urdf/ur5_robot.urdf"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FlexmmWarning)
        for relative in (
            "ur_description/urdf/ur5_robot.urdf",
            "panda_description/urdf/panda.urdf",
            "kinova_description/robots/kinova.urdf",
        ):
            path = base / relative
            assert path.is_file(), path
            assert check_urdf(path).joints


def test_load_spec_of_the_paper_still_works():
    assert load_spec(rc.SPEC_PATH).model.arm_joints == ("joint1", "joint2", "joint3")

"""The sidecar reader's manners: depth limits, short echoes, exact wording, typo hints,
optional tables, what a locked vehicle or a user command can leave out, one warning each."""

from __future__ import annotations

import copy
import warnings

import pytest
import tomllib

import flexmm
from flexmm.errors import MISSING, FlexmmWarning, SpecError, shorten
from flexmm.model.paper_arm import models_dir
from flexmm.model.spec import MAX_NESTING, load_spec, parse_spec

PATH = flexmm.paper_spec_path()


@pytest.fixture()
def raw():
    with PATH.open("rb") as handle:
        return tomllib.load(handle)


def error(data) -> SpecError:
    with pytest.raises(SpecError) as info:
        parse_spec(data, PATH)
    return info.value


def test_a_table_header_1000_levels_deep_is_a_spec_error_not_a_recursion_error(raw, tmp_path):
    sidecar = tmp_path / "deep.toml"
    sidecar.write_text(PATH.read_text() + "\n[" + ".".join(["a"] * 1000) + "]\nx = 1\n")
    with pytest.raises(SpecError, match=f"nested at most {MAX_NESTING} deep"):
        load_spec(sidecar)


def test_echoed_values_are_cut_to_about_200_characters(raw):
    data = copy.deepcopy(raw)
    data["model"]["tip_link"] = "x" * 1_000_000
    message = str(error(data))
    assert len(message) < 600 and "(1000002 characters)" in message
    assert shorten("short") == "short"


def test_missing_is_said_only_of_missing_keys(raw, tmp_path):
    del raw["model"]["tip_link"]
    assert str(error(raw)).endswith("(missing)")
    big = tmp_path / "big.toml"
    big.write_bytes(b"# " + b"x" * 2_000_000)
    with pytest.raises(SpecError) as info:
        load_spec(big)
    assert "(missing)" not in str(info.value)
    not_toml = tmp_path / "bad.toml"
    not_toml.write_text("[model\n")
    with pytest.raises(SpecError) as info:
        load_spec(not_toml)
    assert "valid TOML" in str(info.value) and "(missing)" not in str(info.value)


def test_a_misspelt_table_is_named_with_the_nearest_known_one(raw):
    raw["controll"] = raw.pop("control")
    exc = error(raw)
    assert exc.key == "controll" and "did you mean 'control'?" in exc.expected


def test_a_misspelt_key_is_named_with_the_nearest_known_one(raw):
    raw["motion"]["setle"] = 1.0
    exc = error(raw)
    assert exc.key == "motion.setle" and "did you mean 'motion.settle'?" in exc.expected


def test_tables_whose_keys_all_have_defaults_are_optional(raw):
    del raw["control"], raw["simulation"]
    spec = parse_spec(raw, PATH)
    assert spec.control.bandwidth == 10.0 and spec.control.feedforward == "gravity"


def test_a_locked_vehicle_needs_no_suspension(raw):
    raw["vehicle"] = {"locked": True}
    spec = parse_spec(raw, PATH)
    assert spec.suspension.locked and spec.suspension.corners == ()
    flexmm.build_system(spec)  # locked: nothing to design
    with pytest.raises(SpecError, match="corners") as info:  # a run that unlocks it
        flexmm.build_system(spec, flexmm.SystemOptions(locked=False))
    assert info.value.key == "vehicle.suspension.corners" and info.value.got is MISSING


def test_contradicting_locked_keys_are_refused(raw):
    raw["vehicle"]["locked"] = True
    raw["vehicle"]["suspension"]["locked"] = False
    assert error(raw).key == "vehicle.suspension.locked"


def test_a_user_command_needs_no_poses(raw):
    del raw["motion"]["pose_a_deg"], raw["motion"]["pose_b_deg"]
    spec = parse_spec(raw, PATH)
    command = flexmm.PointToPoint((0.0, 0.5, -1.0), (1.0, 0.2, -0.5), 2.0)
    system = flexmm.build_system(spec, flexmm.SystemOptions(locked=False), command)
    assert system.plant.pose("B").tolist() == [1.0, 0.2, -0.5]  # design poses: the command's
    with pytest.raises(SpecError) as info:  # the spec's own A -> B needs them
        flexmm.build_system(spec)
    assert info.value.key == "motion.pose_a_deg"


def test_a_bad_vehicle_body_inertia_is_one_error_naming_the_key(tmp_path):
    text = (models_dir() / "ur5_on_vehicle.toml").read_text()
    assert "inertia = [" in text
    start = text.index("inertia = [")
    end = text.index("]", start) + 1
    sidecar = tmp_path / "bad_body.toml"
    sidecar.write_text(text[:start] + "inertia = [1.0, 1.0, 50.0]" + text[end:])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(SpecError) as info:
            load_spec(sidecar)
    assert info.value.key == "vehicle.body.inertia"
    assert "I1 + I2 ≥ I3" in info.value.expected
    assert not [w for w in caught if issubclass(w.category, FlexmmWarning)]


def test_each_urdf_warning_is_given_once_per_spec(tmp_path):
    """A URDF with a non-physical inertia: one warning when the spec is read, none when the
    same URDF is checked again to build the models."""
    urdf = (PATH.parent / "paper_arm.urdf").read_text()
    marker = '<inertia ixx="1.6"'
    assert marker in urdf
    bad = urdf.replace(marker, '<inertia ixx="0.01"', 1)
    (tmp_path / "paper_arm.urdf").write_text(bad)
    (tmp_path / "paper_arm.toml").write_text(PATH.read_text())
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        spec = load_spec(tmp_path / "paper_arm.toml")
        flexmm.build_system(spec, flexmm.SystemOptions(locked=False))  # models, suspension
    found = [w for w in caught if "triangle inequality" in str(w.message)]
    assert len(found) == 1, [str(w.message) for w in found]

"""The sidecar spec: a valid file loads; every kind of bad value raises a named SpecError."""

from __future__ import annotations

import copy
import sys

import numpy as np
import pytest

from flexmm.errors import SpecError
from flexmm.model.paper_arm import paper_spec_path
from flexmm.model.spec import load_spec, parse_spec

if sys.version_info >= (3, 11):
    import tomllib
else:
    import tomli as tomllib


@pytest.fixture()
def raw():
    with paper_spec_path().open("rb") as handle:
        return tomllib.load(handle)


def _parse(data):
    return parse_spec(data, paper_spec_path())


def test_paper_spec_loads_with_the_papers_values(paper_spec):
    s = paper_spec.suspension
    assert (s.frequency_x, s.frequency_y, s.frequency_z, s.damping_ratio) == (10, 10, 1.5, 0.65)
    assert paper_spec.control.bandwidth == 10.0
    assert paper_spec.control.damping_ratio == 0.707
    assert paper_spec.motion.duration == 2.5
    assert paper_spec.model.arm_joints == ("joint1", "joint2", "joint3")
    assert paper_spec.control.effort_limits == (250.0, 1200.0, 400.0)  # chosen, see the file
    np.testing.assert_allclose(paper_spec.motion.pose_b, np.radians([90, 0, 0]))


def _set(data, path, value):
    node = data
    keys = path.split(".")
    for k in keys[:-1]:
        node = node.setdefault(k, {})
    if value is KeyError:
        del node[keys[-1]]
    else:
        node[keys[-1]] = value


BAD = [
    ("model.urdf", KeyError, "model.urdf", "required"),
    ("model.urdf", "missing.urdf", "model.urdf", "existing URDF"),
    ("model.tip_link", "no_such_link", "model.tip_link", "a link of"),
    ("model.vehicle_link", "link2", "model.vehicle_link", "root link"),
    ("model.arm_joints", ["joint1", "payload_joint"], "model.arm_joints", "revolute"),
    ("model.gravity", [0, 0], "model.gravity", "3 numbers"),
    ("vehicle.suspension.damping_ratio", -0.1, "vehicle.suspension.damping_ratio", "≥ 0"),
    ("vehicle.suspension.frequency_z", 0.0, "vehicle.suspension.frequency_z", "> 0"),
    ("vehicle.suspension.frequency_x", "fast", "vehicle.suspension.frequency_x", "a number"),
    ("vehicle.suspension.frequency_y", float("nan"), "vehicle.suspension.frequency_y", "finite"),
    ("vehicle.suspension.corners", [[0, 0, 0]], "vehicle.suspension.corners", "at least 3"),
    ("vehicle.suspension.model", "magic", "vehicle.suspension.model", "'targets'"),
    ("vehicle.locked", "yes", "vehicle.locked", "true or false"),
    ("control.bandwidth", -10.0, "control.bandwidth", "> 0"),
    ("control.feedforward", "psychic", "control.feedforward", "'gravity'"),
    ("control.effort_limits", [250.0, 1200.0], "control.effort_limits", "3 numbers"),
    ("control.effort_limits", [250.0, 0.0, 400.0], "control.effort_limits[1]", "positive"),
    ("control.effort_limits", [250.0, 1e99, 400.0], "control.effort_limits[1]", "≤ 1e+09"),
    ("motion.pose_a_deg", [0, 0], "motion.pose_a_deg", "3 numbers"),
    ("motion.duration", 0, "motion.duration", "> 0"),
    ("motion.profile", "jerky", "motion.profile", "'quintic'"),
    ("simulation.step", 10.0, "simulation.step", "≤ 2.5"),
    ("control.bandwith", 10.0, "control.bandwith", "no such key"),
    ("flexible.no_such_link", {}, "flexible.no_such_link", "a link of"),
    ("flexible.link2", {"inner_diameter": 0.3}, "flexible.link2.inner_diameter", "less than"),
    ("flexible.link2", {"elements": 0}, "flexible.link2.elements", "integer from 1"),
]


@pytest.mark.parametrize(
    ("path", "value", "key", "expected"), BAD, ids=[f"{b[0]}={b[1]!r}" for b in BAD]
)
def test_bad_value_names_file_key_and_expectation(raw, path, value, key, expected):
    data = copy.deepcopy(raw)
    _set(data, path, value)
    with pytest.raises(SpecError) as info:
        _parse(data)
    err = info.value
    assert err.key == key
    assert expected in err.expected
    assert str(paper_spec_path()) in str(err)


def test_explicit_matrices_must_be_symmetric_positive_definite(raw):
    data = copy.deepcopy(raw)
    data["vehicle"]["suspension"] = {
        "model": "matrices",
        "stiffness": np.eye(6).tolist(),
        "damping": np.eye(6).tolist(),
    }
    assert _parse(data).suspension.stiffness.shape == (6, 6)
    indefinite = np.eye(6)
    indefinite[0, 0] = -1.0
    data["vehicle"]["suspension"]["stiffness"] = indefinite.tolist()
    with pytest.raises(SpecError, match="positive definite"):
        _parse(data)
    asymmetric = np.eye(6)
    asymmetric[0, 1] = 0.5
    data["vehicle"]["suspension"]["stiffness"] = asymmetric.tolist()
    with pytest.raises(SpecError, match="symmetric"):
        _parse(data)
    data["vehicle"]["suspension"]["stiffness"] = [[1.0] * 5] * 6
    with pytest.raises(SpecError, match="6x6"):
        _parse(data)


def test_not_toml_and_missing_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("this is [not toml")
    with pytest.raises(SpecError, match="valid TOML"):
        load_spec(bad)
    with pytest.raises(SpecError, match="existing sidecar"):
        load_spec(tmp_path / "none.toml")


def test_spec_is_frozen(paper_spec):
    with pytest.raises(AttributeError):
        paper_spec.control.bandwidth = 3.0

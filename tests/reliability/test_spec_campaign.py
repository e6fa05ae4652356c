"""Sidecar campaign: mutated copies of models/paper_arm.toml load into a valid spec (and
build into a finite system) or raise a named flexmm error — never anything else.

The generators live in reliability_campaign.py; campaign_summary.py prints their counts.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import reliability_campaign as rc
from hypothesis import given

from flexmm.control.system import build_system
from flexmm.dynamics.system import SystemOptions
from flexmm.errors import FlexmmError, SpecError
from flexmm.model.spec import MAX_SPEC_BYTES, MAX_STEPS, load_spec, parse_spec


def _record(name: str, outcome: str) -> None:
    rc.OUTCOMES[name][outcome] += 1


@rc.campaign_settings("spec_parse")
@given(rc.mutated_specs())
def test_mutated_specs_load_or_raise_a_named_error(case):
    _, data = case
    _record("spec_parse", rc.spec_outcome(data, build=False))


@rc.campaign_settings("spec_build")
@given(rc.mutated_specs(rc.BUILD_PATHS, most=2))
def test_mutated_build_tables_build_a_finite_system_or_raise_a_named_error(case):
    _, data = case
    _record("spec_build", rc.spec_outcome(data, build=True))


@rc.campaign_settings("spec_numbers")
@given(rc.numeric_specs())
def test_extreme_numbers_build_a_finite_system_or_raise_a_named_error(case):
    _, data = case
    _record("spec_numbers", rc.spec_outcome(data, build=True))


@rc.campaign_settings("spec_matrices")
@given(rc.suspension_matrices())
def test_suspension_matrices_build_a_finite_system_or_raise_a_named_error(table):
    data = copy.deepcopy(rc.BASE_SPEC)
    data["vehicle"]["suspension"] = table
    _record("spec_matrices", rc.spec_outcome(data, build=True))


# -- the bugs the campaign found, pinned -------------------------------------------------------


def _with(path: str, value):
    data = copy.deepcopy(rc.BASE_SPEC)
    node = data
    keys = path.split(".")
    for key in keys[:-1]:
        node = node[key]
    node[keys[-1]] = value
    return data


FOUND = [
    # (dotted path, value, key named in the error, fragment of the expectation)
    ("motion.duration", 10**400, "motion.duration", "finite"),  # was OverflowError
    ("model.gravity", [0.0, 0.0, -1e300], "model.gravity[2]", "≥ -1000"),  # was NaN later
    (
        "vehicle.suspension.corners",
        [[1e300, 0, 0], [0, 1e300, 0], [0, 0, 0]],
        "vehicle.suspension.corners[0][0]",
        "≤ 1000",
    ),
    ("vehicle.suspension.frequency_x", 1e-300, "vehicle.suspension.frequency_x", "> 0.01"),
    ("vehicle.suspension.damping_ratio", True, "vehicle.suspension.damping_ratio", "a number"),
    ("control.damping_ratio", False, "control.damping_ratio", "a number"),
    ("motion.pose_b_deg", [1e300, 0.0, 0.0], "motion.pose_b_deg[0]", "≤ 36000"),
    ("simulation.step", 1e-9, "simulation.step", f"at most {MAX_STEPS} steps"),
    ("model.urdf", "paper_arm.urdf\x00.txt", "model.urdf", "without NUL"),
    (
        "vehicle.suspension.corners",
        [[0.5, 1.0, -0.25], [0.5, 1.0, -0.25], [0.5, 1.0, -0.25]],
        "vehicle.suspension.corners",
        "span an area",
    ),
    (
        "vehicle.suspension.corners",
        [[0, 0, 0], [1, 1, 0], [2, 2, 0], [3, 3, 0]],
        "vehicle.suspension.corners",
        "span an area",
    ),
    ("model.arm_joints", ["joint1", "joint2", "ghost"], "model.arm_joints", "not a joint"),
    ("model.tip_link", "Payload", "model.tip_link", "a link of paper_arm.urdf"),
    ("model.vehicle_link", "ghost", "model.vehicle_link", "a link of"),
    ("flexible.ghost", {}, "flexible.ghost", "a link of"),
]


@pytest.mark.parametrize(
    ("path", "value", "key", "expected"), FOUND, ids=[f"{f[0]}={f[1]!r}"[:60] for f in FOUND]
)
def test_found_bad_values_raise_spec_error_naming_file_key_and_expectation(
    path, value, key, expected
):
    with pytest.raises(SpecError) as info:
        parse_spec(_with(path, value), rc.SPEC_PATH)
    assert info.value.key == key
    assert expected in info.value.expected
    assert str(rc.SPEC_PATH) in str(info.value)


def test_suspension_matrix_entries_that_would_overflow_are_refused():
    data = copy.deepcopy(rc.BASE_SPEC)
    data["vehicle"]["suspension"] = {
        "model": "matrices",
        "stiffness": (np.eye(6) * 1e300).tolist(),
        "damping": np.eye(6).tolist(),
    }
    with pytest.raises(SpecError, match=r"stiffness\[0\]\[0\]"):
        parse_spec(data, rc.SPEC_PATH)


@pytest.mark.parametrize(
    "data",
    [[], "model", 3, None],
    ids=["list", "string", "int", "none"],
)
def test_a_document_that_is_not_a_table_is_a_spec_error(data):
    with pytest.raises(SpecError, match="a TOML document"):
        parse_spec(data, rc.SPEC_PATH)


def test_non_string_keys_are_unknown_keys_not_a_type_error():
    data = copy.deepcopy(rc.BASE_SPEC)
    data["control"][1] = 2.0
    data["control"][("a",)] = 2.0
    with pytest.raises(SpecError, match="no such key"):
        parse_spec(data, rc.SPEC_PATH)


@pytest.mark.parametrize(
    ("content", "expected"),
    [
        (b"a = " + b"[" * 100_000 + b"]" * 100_000, "deeply nested"),  # was RecursionError
        (b"x = " + b"{b = " * 3000 + b"1" + b"}" * 3000, "deeply nested"),
        (b"\xff\xfe\x00m\x00o\x00d", "UTF-8"),  # was UnicodeDecodeError
        (b"[model]\nurdf = 'paper_arm.urdf'\x00", "valid TOML"),
        (b"# " + b"x" * (MAX_SPEC_BYTES + 1), "at most"),
    ],
    ids=["nested-arrays", "nested-tables", "utf16", "nul", "huge"],
)
def test_unreadable_sidecar_files_are_spec_errors(tmp_path, content, expected):
    path = tmp_path / "bad.toml"
    path.write_bytes(content)
    with pytest.raises(SpecError, match=expected) as info:
        load_spec(path)
    assert info.value.file == str(path)


def test_a_folder_or_missing_file_as_sidecar_is_a_spec_error(tmp_path):
    for path in (tmp_path, tmp_path / "missing.toml"):
        with pytest.raises(SpecError, match="an existing sidecar"):
            load_spec(path)


def test_huge_frequency_target_builds_a_nearly_locked_vehicle():
    # 1000 Hz in Z: the design's equilibrium Newton stops at its round-off floor (step size)
    # and the stiff suspension behaves nearly as a locked one.
    spec = parse_spec(_with("vehicle.suspension.frequency_z", 1000.0), rc.SPEC_PATH)
    system = build_system(spec, SystemOptions(locked=False))
    rc.check_system(system)
    assert system.suspension_design.frequency_of("z") == pytest.approx(1000.0, rel=1e-6)


def test_a_suspension_too_soft_to_carry_the_robot_gives_a_named_error():
    # 0.5 Hz still carries it: a stable rest, sunk 0.97 m and leaning 10.7° (all six rigid
    # modes real), which the damped Newton steps of the vehicle's equilibrium find; at 0.45
    # Hz there is no stable rest near the targets
    spec = parse_spec(_with("vehicle.suspension.frequency_z", 0.45), rc.SPEC_PATH)
    with pytest.raises(FlexmmError, match="no stable rest"):
        build_system(spec, SystemOptions(locked=False))


def test_the_paper_spec_builds_finite_systems_both_ways():
    spec = load_spec(rc.SPEC_PATH)
    for locked in (True, False):
        rc.check_system(build_system(spec, SystemOptions(locked=locked)))
    assert math.isfinite(spec.simulation.step)

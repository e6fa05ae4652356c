"""``[vehicle.suspension.nonlinear]``: parsed into a `CornerLaw`, absent = linear, refused
where it cannot act; every bad value a SpecError naming the file and key."""

from __future__ import annotations

import copy
import sys

import pytest

from flexmm.errors import SpecError
from flexmm.model.corner_law import CornerLaw
from flexmm.model.paper_arm import paper_spec_path
from flexmm.model.spec import parse_spec

if sys.version_info >= (3, 11):
    import tomllib
else:
    import tomli as tomllib


@pytest.fixture()
def raw():
    with paper_spec_path().open("rb") as handle:
        return tomllib.load(handle)


def _with_law(raw, table):
    data = copy.deepcopy(raw)
    data["vehicle"]["suspension"]["nonlinear"] = table
    return parse_spec(data, paper_spec_path())


def test_absent_table_is_the_linear_suspension(raw):
    assert parse_spec(copy.deepcopy(raw), paper_spec_path()).suspension.nonlinear is None


def test_empty_table_gives_the_defaults(raw):
    assert _with_law(raw, {}).suspension.nonlinear == CornerLaw()


def test_every_key_is_read(raw):
    table = {
        "breakpoints": [0.05, 0.12],
        "stiffness_ratios": [1.0, 1.5, 3.0],
        "bump_stop_travel": 0.15,
        "bump_stop_ratio": 8.0,
        "lift_off": False,
        "contact_ramp": 0.001,
        "exact_geometry": True,
    }
    law = _with_law(raw, table).suspension.nonlinear
    assert law == CornerLaw((0.05, 0.12), (1.0, 1.5, 3.0), 0.15, 8.0, False, 0.001, True)


def test_linear_limit_from_the_spec(raw):
    assert _with_law(raw, {"lift_off": False}).suspension.nonlinear.is_linear


BAD = [
    ({"stiffness_ratios": [-1.0]}, "stiffness_ratios[0]", "> 0"),
    ({"breakpoints": [0.1, 0.0], "stiffness_ratios": [1, 2, 3]}, "breakpoints", "increasing"),
    ({"breakpoints": [0.1]}, "stiffness_ratios", None),  # default ratios fit: accepted below
    ({"breakpoints": [0.1], "stiffness_ratios": [1, 2, 3]}, "stiffness_ratios", "2 ratios"),
    ({"breakpoints": "soft"}, "breakpoints", "a list of numbers"),
    ({"bump_stop_travel": 0.0}, "bump_stop_travel", "> 0"),
    ({"bump_stop_ratio": "hard"}, "bump_stop_ratio", "a number"),
    ({"lift_off": 1}, "lift_off", "true or false"),
    ({"contact_ramp": -0.001}, "contact_ramp", "≥ 0"),
    ({"exact_geometry": "yes"}, "exact_geometry", "true or false"),
    ({"lift_of": True}, "lift_of", "no such key"),
]


@pytest.mark.parametrize(("table", "key", "expected"), BAD, ids=[str(b[0]) for b in BAD])
def test_bad_value_names_file_and_key(raw, table, key, expected):
    if expected is None:  # breakpoints alone: the ratios default to the designed spring
        assert _with_law(raw, table).suspension.nonlinear.stiffness_ratios == (1.0, 1.0)
        return
    with pytest.raises(SpecError) as info:
        _with_law(raw, table)
    assert info.value.key == f"vehicle.suspension.nonlinear.{key}"
    assert info.value.file == str(paper_spec_path())
    assert expected in info.value.expected


def test_not_a_table(raw):
    with pytest.raises(SpecError) as info:
        _with_law(raw, 3.0)
    assert info.value.key == "vehicle.suspension.nonlinear"


def test_refused_for_the_matrix_law(raw):
    data = copy.deepcopy(raw)
    eye = [[float(i == j) * 1e5 for j in range(6)] for i in range(6)]
    data["vehicle"]["suspension"] = {
        "model": "matrices",
        "stiffness": eye,
        "damping": eye,
        "nonlinear": {},
    }
    with pytest.raises(SpecError) as info:
        parse_spec(data, paper_spec_path())
    assert info.value.key == "vehicle.suspension.nonlinear"
    assert "model = 'matrices'" in info.value.expected


@pytest.mark.parametrize("where", ["vehicle", "suspension"])
def test_refused_for_a_locked_vehicle(raw, where):
    data = copy.deepcopy(raw)
    data["vehicle"]["suspension"]["nonlinear"] = {}
    if where == "vehicle":
        data["vehicle"]["locked"] = True
        key = "vehicle.locked"
    else:
        del data["vehicle"]["locked"]  # the suspension's own key says it
        data["vehicle"]["suspension"]["locked"] = True
        key = "vehicle.suspension.nonlinear"
    with pytest.raises(SpecError) as info:
        parse_spec(data, paper_spec_path())
    assert info.value.key == key
    assert "locked" in info.value.expected

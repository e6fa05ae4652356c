"""A sidecar edited by `edit_sidecar` keeps every comment and key it does not set, replaces
the ones it sets (a value over several lines too) and parses to the values set."""

from __future__ import annotations

import tomllib

from flexmm.model.sidecar_edit import edit_sidecar, toml_value

TEXT = """# why the vehicle is what it is
[model]
urdf = "arm.urdf"   # the arm

[flexible.link2]
elements = 10       # chosen: converged to 1e-4
outer_diameter = 0.2
joint_stiffness = [1e9, 1e9,
                   1e9, 2e5, 2e5, 2e5]   # over two lines
damping_ratio = 0.02
"""


def test_set_keys_are_replaced_and_everything_else_is_kept():
    edited = edit_sidecar(
        TEXT,
        {
            "flexible.link2": {"outer_diameter": 0.25, "joint_stiffness": [1.0] * 6},
            "control": {"bandwidth": 12.5},
        },
        "designed",
    )
    data = tomllib.loads(edited)
    assert data["flexible"]["link2"]["outer_diameter"] == 0.25
    assert data["flexible"]["link2"]["joint_stiffness"] == [1.0] * 6
    assert data["flexible"]["link2"]["elements"] == 10
    assert data["control"]["bandwidth"] == 12.5
    for kept in ("# why the vehicle", "# the arm", "# chosen: converged", "damping_ratio = 0.02"):
        assert kept in edited
    assert "over two lines" not in edited  # the old value went whole
    assert edited.count("# designed") == 3


def test_values_round_trip_exactly():
    value = 0.23585605656046427
    assert tomllib.loads(f"x = {toml_value(value)}")["x"] == value
    assert tomllib.loads(f"t = {toml_value({'a': 1.5, 'b': 'x'})}")["t"] == {"a": 1.5, "b": "x"}

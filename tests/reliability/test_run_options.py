"""Run options tried on purpose: steps, durations, mode counts — each a named error."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import reliability_campaign as rc

import flexmm
from flexmm.control.system import build_system
from flexmm.dynamics.system import SystemOptions
from flexmm.errors import FlexmmError, ModelError, SpecError
from flexmm.model.spec import parse_spec

BAD_STEPS = [0.0, -1e-3, math.nan, math.inf, -math.inf, 3.0 + 1e-9, 1e9]


@pytest.mark.parametrize("step", BAD_STEPS, ids=[repr(s) for s in BAD_STEPS])
def test_simulate_refuses_a_step_that_is_not_positive_or_longer_than_the_run(s1_system, step):
    with pytest.raises(ValueError, match=r"simulation\.step.*a step in \(0, 3"):
        flexmm.simulate(s1_system, step=step)


def test_simulate_step_error_is_a_named_flexmm_error(s1_system):
    with pytest.raises(ValueError) as info:
        flexmm.simulate(s1_system, step=0.0)
    assert isinstance(info.value, FlexmmError)
    assert info.value.key == "simulation.step"


def test_simulate_refuses_a_step_needing_too_many_steps(s1_system):
    with pytest.raises(FlexmmError, match="at most"):
        flexmm.simulate(s1_system, step=1e-9)


def test_a_step_equal_to_the_whole_run_is_one_step(s1_system):
    result = flexmm.simulate(s1_system, step=s1_system.t_end)
    assert result.n_samples == 2
    assert np.all(np.isfinite(result.tip_error))


@pytest.mark.parametrize(
    ("value", "expected"),
    [(0.0, "> 0"), (-1e-3, "> 0"), (math.nan, "finite"), (10.0, "≤ 2.5"), ("1ms", "a number")],
)
def test_spec_step_out_of_range_is_a_spec_error(value, expected):
    data = copy.deepcopy(rc.BASE_SPEC)
    data["simulation"]["step"] = value
    with pytest.raises(SpecError) as info:
        parse_spec(data, rc.SPEC_PATH)
    assert info.value.key == "simulation.step"
    assert expected in info.value.expected


@pytest.mark.parametrize("duration", [0.0, -2.5, math.nan, math.inf])
def test_point_to_point_refuses_a_non_positive_duration(duration):
    with pytest.raises(SpecError, match=r"motion\.duration"):
        flexmm.PointToPoint((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), duration)


@pytest.mark.parametrize("duration", [0.0, -2.5, 1e9])
def test_spec_duration_out_of_range_is_a_spec_error(duration):
    data = copy.deepcopy(rc.BASE_SPEC)
    data["motion"]["duration"] = duration
    with pytest.raises(SpecError) as info:
        parse_spec(data, rc.SPEC_PATH)
    assert info.value.key == "motion.duration"


def test_point_to_point_refuses_mismatched_poses():
    with pytest.raises(SpecError, match="3 joint angles"):
        flexmm.PointToPoint((0.0, 0.0, 0.0), (1.0, 0.0), 2.5)


def test_a_trajectory_for_the_wrong_number_of_joints_is_refused(paper_spec):
    with pytest.raises(FlexmmError):
        build_system(
            paper_spec,
            SystemOptions(locked=True),
            trajectory=flexmm.PointToPoint((0.0,), (1.0,), 1.0),
        )


def _flexible(**changes):
    data = copy.deepcopy(rc.BASE_SPEC)
    for link in ("link1", "link2", "link3"):
        data["flexible"][link].update(changes)
    return parse_spec(data, rc.SPEC_PATH)


def test_zero_normal_modes_is_valid_boundary_modes_only():
    system = build_system(_flexible(normal_modes=0), SystemOptions(locked=True, flexible=True))
    names = system.perturbation.layout.names
    assert not any("mode" in name for name in names)
    assert system.perturbation.size == 3 + 6 * 3  # 3 joints, six interface DOFs per link


@pytest.mark.parametrize(("elements", "modes"), [(1, 50), (10, 1000)])
def test_more_modes_than_the_link_has_dofs_is_a_model_error(elements, modes):
    spec = _flexible(elements=elements, normal_modes=modes)
    with pytest.raises(ModelError, match=r"asked for \d+ fixed-interface modes but the interior"):
        build_system(spec, SystemOptions(locked=True, flexible=True))


@pytest.mark.parametrize(
    ("key", "value", "expected"),
    [
        ("normal_modes", -1, "integer from 0"),
        ("normal_modes", 2.5, "an integer"),
        ("normal_modes", True, "an integer"),
        ("elements", 0, "integer from 1"),
        ("boundary_dofs", [], "non-empty list"),
        ("boundary_dofs", ["ux", "spin"], "names from ux"),
        ("joint_stiffness", [1.0] * 5, "6 numbers"),
        ("joint_stiffness", [1.0, 1.0, 1.0, 1.0, 1.0, 0.0], "6 positive"),
    ],
)
def test_bad_flexible_options_are_spec_errors(key, value, expected):
    data = copy.deepcopy(rc.BASE_SPEC)
    data["flexible"]["link2"][key] = value
    with pytest.raises(SpecError) as info:
        parse_spec(data, rc.SPEC_PATH)
    assert info.value.key.startswith(f"flexible.link2.{key}")
    assert expected in info.value.expected


def test_a_flexible_run_without_flexible_links_is_a_spec_error():
    data = copy.deepcopy(rc.BASE_SPEC)
    del data["flexible"]
    with pytest.raises(SpecError, match="flexible"):
        build_system(parse_spec(data, rc.SPEC_PATH), SystemOptions(locked=True, flexible=True))


@pytest.mark.parametrize("scale", [0.0, -1.0, math.nan, math.inf])
def test_a_bad_stiffness_scale_is_a_value_error_naming_it(scale):
    """A Python argument, not a file's key: ValueError, not SpecError."""
    with pytest.raises(ValueError, match="stiffness_scale") as info:
        SystemOptions(locked=True, flexible=True, stiffness_scale=scale)
    assert not isinstance(info.value, SpecError)


@pytest.mark.parametrize(
    ("options", "error"),
    [
        ({"vehicle_nominal": "moving"}, ValueError),
        ({"feedforward": "magic"}, ValueError),
        ({"stiffness_scale": "2"}, TypeError),
    ],
)
def test_bad_system_options_are_python_errors(options, error):
    with pytest.raises(error):
        SystemOptions(**options)


def test_options_rewrite_the_spec_in_one_place(paper_spec):
    """`SystemOptions.apply`: locked, feed-forward, gravity and the stiffness scale, nothing
    else; the original spec is unchanged (frozen)."""
    options = SystemOptions(locked=True, gravity=False, feedforward="none", stiffness_scale=2.0)
    spec = options.apply(paper_spec)
    assert spec.suspension.locked and spec.control.feedforward == "none"
    assert spec.model.gravity == (0.0, 0.0, 0.0)
    for before, after in zip(paper_spec.flexible, spec.flexible, strict=True):
        assert after.youngs_modulus == 2.0 * before.youngs_modulus
    assert spec.motion == paper_spec.motion and spec.simulation == paper_spec.simulation
    assert not paper_spec.suspension.locked and paper_spec.model.gravity[2] == -9.81

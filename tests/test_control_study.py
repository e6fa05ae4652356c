"""Beyond the paper: S5 with each controller — the reduction the issue asks for, the torques
against the actuators' limits, stability, and the report."""

from __future__ import annotations

import json

import numpy as np
import pytest

from flexmm.dynamics.actuators import actuator_check, effort_limits
from flexmm.studies.control import run_control_study
from flexmm.studies.control_report import (
    control_figure,
    control_report,
    control_table,
    lift_off_lines,
)
from flexmm.studies.control_variants import CONTROLLERS, END_POINT_SENSOR


@pytest.fixture(scope="module")
def study(paper_spec):
    return run_control_study(paper_spec)


def test_the_best_controller_cuts_s5_tenfold_below_5_mm_within_the_actuators(study):
    pd = study.row("PD")
    best = study.best
    print(
        f"S5: PD {1e3 * pd.max_tip_error:.1f} mm -> {best.name} {1e3 * best.max_tip_error:.2f} "
        f"mm, torques {np.round(best.actuators.peak)} N·m"
    )
    assert best.max_tip_error < pd.max_tip_error / 10
    assert best.max_tip_error < 5e-3
    assert best.rest_max_real < 0
    assert not best.actuators.exceeded


def test_every_row_is_a_full_run_with_torques_and_stability(study):
    assert study.names == tuple(v.name for v in CONTROLLERS)
    for row in study.rows:
        result = study.results[row.name]
        assert np.isfinite(result.tip_error).all()
        assert row.max_tip_error == result.max_tip_error
        assert np.array_equal(row.actuators.peak, result.peak_joint_torque)
        assert np.isfinite([row.path_max_real, row.rest_max_real, row.growth_bound]).all()
        assert row.growth_bound >= 1.0
        # the frozen-time bound only exceeds 1 where the loop is unstable somewhere
        assert (row.growth_bound > 1.0) == (row.path_max_real > 0)


def test_the_end_point_range_limit_bites_where_the_error_leaves_it(study):
    """The ideal end-point loop leaves ≈ 48 mm, beyond the sensor's 20 mm: the real sensor
    reports its edge, the loop corrects less; the saturated instants are those where the
    reported tip error is beyond the range (up to noise, filter and linearisation)."""
    ideal = study.row("end-point")
    limited = study.row("end-point, sensor")
    assert ideal.max_tip_error > END_POINT_SENSOR.range
    assert limited.out_of_range > 0.5 and limited.max_tip_error > ideal.max_tip_error
    result = study.results["end-point, sensor"]
    beyond = result.tip_error > END_POINT_SENSOR.range
    assert np.mean(beyond != result.extra["sensor_out_of_range"]) < 0.02
    assert result.metadata["sensor_range"]["time_out_of_range_s"] == limited.out_of_range
    assert ideal.out_of_range is None


def test_the_stability_limits_are_confirmed_on_both_sides(study):
    for limit in study.limits:
        for factor, predicted, simulated in zip(
            limit.factors, limit.predicted, limit.simulated, strict=True
        ):
            assert (predicted < 0) == (factor < 1)
            assert simulated == pytest.approx(predicted, rel=0.05)


def test_the_table_json_report_and_figure(study, tmp_path):
    table = "\n".join(control_table(study))
    for row in study.rows:
        assert f"| {row.name} |" in table
    assert "control.effort_limits" in table
    json.dumps(study.as_dicts())
    figure = control_figure(study, tmp_path)
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = "\n".join(control_report(study, figure))
    assert study.best.name in report and figure.name in report


def test_peak_torques_are_checked_against_the_spec_or_urdf_limits(paper_spec, s1_system):
    import dataclasses

    from flexmm.dynamics.simulate import simulate

    limits, source = effort_limits(paper_spec, s1_system.models)
    assert tuple(limits) == paper_spec.control.effort_limits and "control" in source
    result = simulate(s1_system)
    assert actuator_check(s1_system, result).exceeded == ()
    tight = dataclasses.replace(
        paper_spec,
        control=dataclasses.replace(paper_spec.control, effort_limits=(250.0, 500.0, 400.0)),
    )
    check = actuator_check(
        dataclasses.replace(s1_system, plant=dataclasses.replace(s1_system.plant, spec=tight)),
        result,
    )
    assert check.exceeded == ("joint2",)
    assert check.ratio[1] == pytest.approx(result.peak_joint_torque[1] / 500.0)
    urdf = dataclasses.replace(
        paper_spec, control=dataclasses.replace(paper_spec.control, effort_limits=None)
    )
    limits, source = effort_limits(urdf, s1_system.models)
    assert np.all(limits == 5000.0) and "URDF" in source


def test_the_lift_off_case_reports_the_wheel_and_the_linear_springs_tension(study):
    """S5L: one wheel lifts and lands again within the run; the linear springs instead
    pull the ground at that corner over about the same time."""
    lift = study.lift_off
    assert len(lift.events) >= 1
    event = lift.events[0]
    assert 0 < event.lift_off_s < event.touch_down_s < lift.nonlinear.t[-1]
    normal = lift.nonlinear.extra["corner_normal_force"]
    assert normal.min() >= 0.0
    assert lift.linear_min_normal_force[event.corner] < 0
    assert lift.linear_tension_s[event.corner] >= event.touch_down_s - event.lift_off_s
    lines = "\n".join(lift_off_lines(lift))
    assert event.name in lines and f"{event.lift_off_s:.3f}" in lines


def test_the_gain_margin_agrees_with_the_stability_at_rest(study):
    """A loop stable at rest as designed has a gain margin above 1, an unstable one below;
    the loops without an outer loop have none."""
    for row in study.rows:
        if row.gain_margin is None:
            assert row.name in ("PD", "corrected command")
        else:
            assert (row.gain_margin > 1.0) == (row.rest_max_real < 0), row.name

"""Beyond the paper: S5 with each controller — the reduction the issue asks for, the torques
against the actuators' limits, stability, and the report."""

from __future__ import annotations

import json

import numpy as np
import pytest

from flexmm.control_study import (
    CONTROLLERS,
    control_figure,
    control_report,
    control_table,
    run_control_study,
)
from flexmm.model.joint_limits import actuator_check, effort_limits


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


def test_the_end_point_range_limit_bites_only_where_the_error_leaves_it(study):
    """The uncorrected S5 error (≈ 100 mm) leaves the sensor's 50 mm field, which then
    reports its edge: less correction than the ideal sensor; on the corrected command the
    target stays in view."""
    ideal = study.row("end-point")
    limited = study.row("end-point, sensor")
    assert study.results["PD"].tip_error.max() > 0.05
    assert limited.max_tip_error > ideal.max_tip_error
    corrected = study.results["corrected + end-point, sensor"]
    assert corrected.tip_error.max() < 0.05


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
    check = actuator_check(dataclasses.replace(s1_system, spec=tight), result)
    assert check.exceeded == ("joint2",)
    assert check.ratio[1] == pytest.approx(result.peak_joint_torque[1] / 500.0)
    urdf = dataclasses.replace(
        paper_spec, control=dataclasses.replace(paper_spec.control, effort_limits=None)
    )
    limits, source = effort_limits(urdf, s1_system.models)
    assert np.all(limits == 5000.0) and "URDF" in source

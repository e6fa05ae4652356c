"""The paper study and its report: the paper's robot against the paper's numbers, another
robot (the UR5 on the vehicle) against its own rigid and locked cases."""

from __future__ import annotations

import dataclasses
import shutil

import pytest

from flexmm.model.paper_arm import heavy_payload_urdf_path, models_dir, paper_spec_path
from flexmm.model.spec import load_spec, with_urdf
from flexmm.studies.cases import CASES
from flexmm.studies.paper import is_paper_robot, run_paper_study
from flexmm.studies.paper_report import write_report

pytestmark = pytest.mark.filterwarnings("ignore::flexmm.errors.FlexmmWarning")


def _short(spec):
    """``spec`` with a 1.0 s manoeuvre and 0.2 s settling: the whole study in seconds."""
    return dataclasses.replace(
        spec, motion=dataclasses.replace(spec.motion, duration=1.0, settle=0.2)
    )


@pytest.fixture(scope="module")
def ur5_spec():
    return load_spec(models_dir() / "ur5_on_vehicle.toml")


@pytest.fixture(scope="module")
def own_study(ur5_spec):
    return run_paper_study(_short(ur5_spec))


@pytest.fixture(scope="module")
def own_report(own_study, tmp_path_factory):
    return write_report(own_study, tmp_path_factory.mktemp("ur5_report")).read_text()


@pytest.fixture(scope="module")
def paper_report(paper_spec, tmp_path_factory):
    study = run_paper_study(_short(paper_spec))
    return write_report(study, tmp_path_factory.mktemp("paper_report")).read_text()


def test_the_papers_robot_is_its_sidecar_a_copy_or_another_manoeuvre(
    paper_spec, ur5_spec, tmp_path
):
    assert is_paper_robot(paper_spec)
    for name in ("paper_arm.toml", "paper_arm.urdf"):  # a copy elsewhere, URDF beside it
        shutil.copy(models_dir() / name, tmp_path / name)
    copy = load_spec(tmp_path / "paper_arm.toml")
    assert copy.model.urdf != paper_spec.model.urdf and is_paper_robot(copy)
    assert is_paper_robot(_short(paper_spec))  # the manoeuvre is not the robot
    assert not is_paper_robot(ur5_spec)
    assert not is_paper_robot(with_urdf(paper_spec, heavy_payload_urdf_path()))
    stiffer = dataclasses.replace(paper_spec.flexible[0], youngs_modulus=200e9)
    assert not is_paper_robot(
        dataclasses.replace(paper_spec, flexible=(stiffer, *paper_spec.flexible[1:]))
    )
    assert paper_spec_path().is_file()


def test_another_robot_runs_its_own_links_and_no_paper_values(own_study):
    assert list(own_study.lowest_frequency_hz) == ["as_specified"]  # not the paper's two
    assert not own_study.paper_robot
    rows = own_study.rows()
    assert rows and all(row.paper is None for row in rows)
    assert {"S1", "S2", "S5R", "S3 [as_specified]", "S5 [as_specified]"} <= {r.case for r in rows}


def test_another_robot_is_compared_with_its_rigid_and_locked_cases(own_study):
    pairs = {(p.reference_case, p.case, p.quantity): p for p in own_study.self_comparison()}
    res = own_study.results
    s4 = pairs[("S1", "S4 [as_specified]", "max_tip_error")]
    assert s4.varied == "links" and s4.held == "locked vehicle"
    assert s4.reference == pytest.approx(1e3 * res["S1"].max_tip_error, rel=1e-12)
    assert s4.difference == pytest.approx(
        1e3 * (res["S4 [as_specified]"].max_tip_error - res["S1"].max_tip_error), rel=1e-12
    )
    assert pairs[("S5R", "S5 [as_specified]", "vehicle_yaw_swing")].varied == "links"
    assert pairs[("S1", "S5R", "max_tip_error")].varied == "vehicle"
    assert pairs[("S4 [as_specified]", "S5 [as_specified]", "max_tip_error")].varied == "vehicle"
    # S3 has no gravity: its torques do not compare with S1's, its tip error does
    assert [q for (a, b, q) in pairs if b == "S3 [as_specified]"] == ["max_tip_error"]


def test_another_robots_report_names_it_and_has_no_paper_column_or_values(own_report):
    title = own_report.splitlines()[0]
    assert title.startswith("# ur5 (ur5_on_vehicle.toml)") and "paper" not in title
    assert "| paper |" not in own_report and "| flexmm |" not in own_report
    assert "design_rule" not in own_report and "reported_errors" not in own_report
    for case in CASES.values():
        for value in case.paper:
            assert f"{value.value:g} {value.unit}" not in own_report, (case.name, value)
    assert "| rigid | flexible | flexible − rigid |" in own_report
    assert "| locked vehicle | on the suspension | suspension − locked |" in own_report


def test_another_robots_report_holds_the_studys_own_differences(own_study, own_report):
    mm = {name: 1e3 * result.max_tip_error for name, result in own_study.results.items()}
    s1, s4, s5r, s5 = mm["S1"], mm["S4 [as_specified]"], mm["S5R"], mm["S5 [as_specified]"]
    assert (
        f"| locked vehicle | S1 → S4 [as_specified] | max_tip_error | mm | {s1:.4g} | "
        f"{s4:.4g} | {s4 - s1:+.4g} | {s4 / s1:.4g} |"
    ) in own_report
    assert (
        f"| on the suspension | S5R → S5 [as_specified] | max_tip_error | mm | {s5r:.4g} | "
        f"{s5:.4g} | {s5 - s5r:+.4g} |"
    ) in own_report
    assert (
        f"| rigid links | S1 → S5R | max_tip_error | mm | {s1:.4g} | {s5r:.4g} | {s5r - s1:+.4g} |"
    ) in own_report
    assert "control study (`flexmm paper --extended`) is not run for this robot" in own_report


def test_the_papers_robot_report_keeps_its_paper_column(paper_report):
    assert paper_report.startswith("# Reproduction of the paper's results")
    assert "| case | quantity | unit | paper | flexmm |" in paper_report
    assert "| S1 | max_tip_error | mm | 0.25 |" in paper_report
    assert "| S4/S1 [reported_errors] | tip_error_ratio | - | 48 |" in paper_report
    assert "flexible − rigid" not in paper_report

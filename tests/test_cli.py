"""The command line: table, JSON, outputs, exit codes."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from flexmm.cli import main
from flexmm.results import load_result


@pytest.fixture(scope="module")
def paper_json(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    command = ["paper", "--json", "--extended", "--quiet", "--out", str(out)]
    proc = subprocess.run(
        [sys.executable, "-m", "flexmm.cli", *command], capture_output=True, text=True, check=True
    )
    tables = json.loads(proc.stdout)
    return tables["paper"], out, tables["control"]


def test_paper_json_rows_have_the_documented_keys(paper_json):
    rows, _, _ = paper_json
    assert rows
    for row in rows:
        assert set(row) == {"case", "quantity", "unit", "paper", "flexmm"}


def test_paper_prints_s1_and_s2_next_to_the_papers_values(paper_json):
    rows, _, _ = paper_json
    index = {(r["case"], r["quantity"]): r for r in rows}
    assert index[("S1", "max_tip_error")]["paper"] == 0.25
    assert index[("S2", "max_tip_error")]["paper"] == 3.5
    assert index[("S1", "peak_torque_joint1")]["paper"] == 150.0
    assert index[("S1", "peak_torque_joint2")]["paper"] == 900.0
    # S2 (no feed-forward) sags under gravity: larger error than S1
    assert index[("S2", "max_tip_error")]["flexmm"] > 3 * index[("S1", "max_tip_error")]["flexmm"]


def test_paper_prints_both_calibrations_with_ratios_and_frequencies(paper_json):
    rows, _, _ = paper_json
    index = {(r["case"], r["quantity"]): r for r in rows}
    for cal in ("design_rule", "reported_errors"):
        assert index[(f"S4/S1 [{cal}]", "tip_error_ratio")]["paper"] == 48.0
        assert index[(f"S5 [{cal}]", "max_tip_error")]["paper"] == 250.0
        assert (f"S5 [{cal}]", "max_tip_error_vehicle_frame") in index
        assert index[(f"arm [{cal}]", "lowest_natural_frequency")]["flexmm"] > 0
    assert index[("arm [design_rule]", "lowest_natural_frequency")]["flexmm"] == pytest.approx(
        30.0, rel=0.01
    )


def test_paper_writes_results_and_figures(paper_json):
    _, out, _ = paper_json
    for case in ("S1", "S2", "S5R", "S4_reported_errors"):
        result = load_result(out / case)
        assert result.metadata["case"].split(" [")[0] == case.split("_")[0]
    for name in (
        "tip_error_rigid.png",
        "joint_torques_reported_errors.png",
        "vehicle_S5_design_rule.png",
        "tip_error_suspension_reported_errors.png",
    ):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_paper_extended_adds_the_controllers_and_the_lift_off_case(paper_json):
    _, out, control = paper_json
    rows = {r["controller"]: r for r in control}
    pd, best = rows["PD"], rows["corrected + vehicle feedback"]
    assert best["max_tip_error_m"] < pd["max_tip_error_m"] / 10
    assert best["rest_max_real_per_s"] < 0 and best["over_limit"] == []
    # the loops stable alone are unstable together (at the 8e4 N/m tip spring the growth no
    # longer saturates the actuators within the run, as it did at 2e5)
    assert rows["end-point, sensor"]["rest_max_real_per_s"] < 0
    assert rows["corrected + vehicle + end-point, sensor"]["rest_max_real_per_s"] > 0
    for name in ("control_S5_reported_errors.png", "lift_off_S5L.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert load_result(out / "control" / "S5L").metadata["corner_contact"]
    assert load_result(out / "control" / "corrected_+_vehicle_feedback").max_tip_error == (
        pytest.approx(best["max_tip_error_m"], rel=1e-12)
    )


def test_run_writes_results_and_reference(tmp_path, capsys):
    assert main(["run", "S1", "--out", str(tmp_path), "--quiet", "--reference"]) == 0
    assert load_result(tmp_path / "S1").metadata["method"] == "perturbation"
    assert load_result(tmp_path / "S1_ABA").metadata["method"] == "nonlinear_aba_rk4"
    assert "nonlinear ABA reference" in capsys.readouterr().out


def test_bad_spec_exits_2_with_a_message_and_no_traceback(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[model]\nurdf = 'nowhere.urdf'\n")
    assert main(["run", "S1", "--spec", str(bad), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "model.vehicle_link" in err and "required" in err and "Traceback" not in err


def test_unknown_case_exits_2(tmp_path, capsys):
    assert main(["run", "S9", "--out", str(tmp_path), "--quiet"]) == 2
    assert "unknown case" in capsys.readouterr().err


def test_help_lists_the_commands(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert "paper" in out and "run" in out


def test_modes_lists_the_lowest_frequency_first(capsys):
    assert main(["modes", "--count", "3"]) == 0
    out = capsys.readouterr().out
    lines = [
        line
        for line in out.splitlines()
        if line.strip().endswith(("ry", "uz", "ux", "uy", "rx", "rz"))
    ]
    freqs = [float(line.split()[1]) for line in lines]
    assert len(freqs) == 3 and freqs == sorted(freqs)
    assert freqs[0] == pytest.approx(4.75, rel=0.01)  # reported_errors calibration, pose B


def test_run_s5_with_a_controller_reports_its_torques_against_the_limits(tmp_path, capsys):
    name = "corrected + vehicle feedback"
    assert main(["run", "S5", "--controller", name, "--out", str(tmp_path), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert f"controller '{name}'" in out and "joint2" in out and "/ 1200 N·m" in out
    result = load_result(tmp_path / "S5")
    assert result.metadata["controller"]["type"] == "VehicleFeedbackPD"
    assert result.max_tip_error < 5e-3


def test_a_controller_for_another_case_or_an_unknown_one_exits_2(tmp_path, capsys):
    assert main(["run", "S1", "--controller", "end-point", "--out", str(tmp_path)]) == 2
    assert main(["run", "S5", "--controller", "psychic", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "S5" in err and "'psychic'" in err and "corrected + vehicle feedback" in err


def test_every_option_has_help_that_states_its_default():
    """Every option of every command says what it does and what it defaults to."""
    import argparse

    from flexmm.cli import _parser

    parser = _parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    missing = []
    for name, sub in [("flexmm", parser), *commands.choices.items()]:
        for action in sub._actions:
            if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
                continue
            if not action.option_strings:  # a positional argument: no default to state
                assert action.help, (name, action.dest)
                continue
            if not action.help or "default" not in action.help:
                missing.append(f"{name} {action.option_strings[0]}")
    assert not missing, missing


def test_calibrate_writes_files_that_run_accepts(tmp_path, monkeypatch, capsys):
    from flexmm.studies import cases

    monkeypatch.setattr(cases, "calibrate_design_rule", lambda spec: 6.2e11)
    monkeypatch.setattr(cases, "calibrate_reported_errors", lambda spec: 2.46e5)
    fitted_links = []

    def corner_geometry(spec, *, links, progress=None):
        fitted_links.append(links)
        return 0.45

    monkeypatch.setattr(cases, "calibrate_corner_geometry", corner_geometry)
    assert main(["calibrate", "--quiet", "--out", str(tmp_path / "cal")]) == 0
    written = tmp_path / "cal" / "reported_errors.toml"
    assert written.is_file() and str(written) in capsys.readouterr().out
    loaded = cases.load_calibration(written)
    assert loaded.joint_rotational_stiffness == 2.46e5 and loaded.youngs_modulus == 69e9
    # the corner geometry is fitted on the links just calibrated, and written as a third file
    assert fitted_links[0].joint_rotational_stiffness == 2.46e5
    corner = cases.load_calibration(tmp_path / "cal" / "corner_geometry.toml")
    assert corner.corner_scale == 0.45 and corner.joint_rotational_stiffness == 2.46e5
    out = tmp_path / "run"
    assert main(["run", "S4", "--calibration", str(written), "--quiet", "--out", str(out)]) == 0
    assert abs(load_result(out / "S4").max_tip_error - 0.01198) < 5e-5
    assert main(["run", "S4", "--calibration", "nonsense", "--out", str(out)]) == 2


def test_report_writes_into_its_own_folder_by_default():
    from flexmm.cli import _parser

    args = _parser().parse_args(["report"])
    assert args.out == "flexmm-report"


@pytest.fixture()
def short_ur5(tmp_path):
    """The UR5 sidecar with a 1.0 s manoeuvre and 0.2 s settling (the study in seconds)."""
    from flexmm.model.paper_arm import models_dir

    text = (models_dir() / "ur5_on_vehicle.toml").read_text()
    assert "duration = 2.5" in text and "settle = 0.5" in text
    spec = tmp_path / "ur5_short.toml"
    spec.write_text(
        text.replace("duration = 2.5", "duration = 1.0").replace("settle = 0.5", "settle = 0.2")
    )
    return spec


def test_paper_for_another_robot_compares_it_with_itself(short_ur5, tmp_path, capsys):
    out = tmp_path / "json"
    assert main(["paper", "--json", "--quiet", "--spec", str(short_ur5), "--out", str(out)]) == 0
    rows = json.loads(capsys.readouterr().out)
    for row in rows:  # another robot's rows have no "paper" key
        assert set(row) == {"case", "quantity", "unit", "flexmm"}
    cases = {row["case"] for row in rows}
    assert "S4 [as_specified]" in cases and not any("reported_errors" in c for c in cases)
    text = tmp_path / "text"
    assert main(["paper", "--quiet", "--spec", str(short_ur5), "--out", str(text)]) == 0
    printed = capsys.readouterr().out
    assert printed.splitlines()[0].split() == ["case", "quantity", "unit", "flexmm"]
    assert "| rigid | flexible | flexible − rigid |" in printed
    index = {(r["case"], r["quantity"]): r["flexmm"] for r in rows}
    s1, s4 = index[("S1", "max_tip_error")], index[("S4 [as_specified]", "max_tip_error")]
    assert f"| S1 → S4 [as_specified] | max_tip_error | mm | {s1:.4g} | {s4:.4g} |" in printed


def test_paper_extended_for_another_robot_exits_2_before_any_run(short_ur5, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["paper", "--extended", "--spec", str(short_ur5), "--out", str(out)]) == 2
    assert "paper's robot" in capsys.readouterr().err
    assert not (out / "S1").exists()  # refused before the first case ran


def test_report_for_another_robot_names_it_without_the_control_study(short_ur5, tmp_path):
    out = tmp_path / "report"
    assert main(["report", "--quiet", "--spec", str(short_ur5), "--out", str(out)]) == 0
    text = (out / "README.md").read_text()
    assert text.startswith("# ur5 (ur5_short.toml) compared with itself")
    assert "| paper |" not in text and "Beyond the paper" not in text

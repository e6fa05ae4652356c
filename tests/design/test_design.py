"""`flexmm design` finds tubes that meet the bound, and `flexmm run` confirms them as written;
its aggregates bound the true maximum as stated; multi-start keeps the lightest feasible
design on any executor; bad input is refused before any work."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import flexmm
from flexmm.cli import main
from flexmm.design import (
    DesignProblem,
    design_variables,
    ks_aggregate,
    optimise,
    prepared_spec,
)
from flexmm.model.sidecar_edit import edit_sidecar


@pytest.fixture(scope="module")
def sidecar(tmp_path_factory) -> Path:
    """The paper's sidecar with a 2 s manoeuvre and 0.2 s settling (a shorter run), the URDF
    by its absolute path."""
    source = flexmm.paper_spec_path()
    text = edit_sidecar(
        source.read_text(encoding="utf-8"),
        {
            "model": {"urdf": str((source.parent / "paper_arm.urdf").resolve())},
            "motion": {"duration": 2.0, "settle": 0.2},
        },
        "test: a shorter run",
    )
    path = tmp_path_factory.mktemp("spec") / "short.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_the_ks_aggregate_bounds_the_maximum_within_ln_n_over_rho():
    values = np.random.default_rng(1).uniform(0.0, 1.0, 1500)
    aggregate, weights = ks_aggregate(values, 400.0)
    assert values.max() <= aggregate <= values.max() + math.log(values.size) / 400.0
    step = np.zeros_like(values)
    k = int(np.argmax(values))
    step[k] = 1e-7
    slope = (ks_aggregate(values + step, 400.0)[0] - ks_aggregate(values - step, 400.0)[0]) / 2e-7
    assert weights[k] == pytest.approx(slope, rel=1e-6)
    assert weights.sum() == pytest.approx(1.0)


def test_the_design_meets_its_bound_and_flexmm_run_confirms_it_as_written(sidecar, tmp_path):
    bound = 0.0025  # m; the short manoeuvre's baseline is 2.94 mm
    out = tmp_path / "D"
    args = ["design", "--case", "S4", "--max-tip-error", str(bound), "--spec", str(sidecar)]
    args += ["--variables", "link2.outer_diameter", "link2.wall", "--out", str(out), "--quiet"]
    args += ["--no-design-rule"]  # (its own test below)
    assert main(args) == 0
    summary = json.loads((out / "design.json").read_text(encoding="utf-8"))
    assert summary["max_tip_error_m"] <= bound
    # the KS aggregate is conservative by at most its stated gap
    assert summary["max_tip_error_m"] >= bound * (1 - summary["aggregate"]["gap_bound_relative"])
    assert summary["baseline_max_tip_error_m"] > bound
    assert summary["gradient_check"]["max_rel_error"] < 1e-6
    assert summary["step_check"]["relative_change"] < 1e-3  # the step resolves the design
    assert summary["structural_mass_kg"] > summary["baseline_structural_mass_kg"]  # stiffer
    assert summary["design_rule_mass_kg"] is None and summary["design_rule"]["note"] == "not asked"
    assert (out / "tip_error.png").stat().st_size > 1000
    run = tmp_path / "R"
    spec = out / "design.toml"
    assert (
        main(
            [
                "run",
                "S4",
                "--spec",
                str(spec),
                "--calibration",
                "as_specified",
                "--out",
                str(run),
                "--quiet",
            ]
        )
        == 0
    )
    confirmed = flexmm.load_result(run / "S4")
    assert confirmed.max_tip_error <= bound
    assert confirmed.max_tip_error == pytest.approx(summary["max_tip_error_m"], rel=1e-12)
    text = spec.read_text(encoding="utf-8")
    assert "# Damping" in text or "chosen" in text  # the original's reasons are kept
    assert "urdf_tube" in text


def test_a_design_with_the_vehicle_feedback_is_flexmm_runs_with_that_controller(sidecar, tmp_path):
    from flexmm.studies.control import controlled_system

    controller = "vehicle feedback"
    spec = flexmm.load_spec(sidecar)
    baseline = flexmm.simulate(controlled_system(controller, spec, "as_specified")[0])
    bound = 1.05 * baseline.max_tip_error  # lighter tubes within reach
    out = tmp_path / "D"
    args = ["design", "--case", "S5", "--max-tip-error", str(bound), "--spec", str(sidecar)]
    args += ["--variables", "link3.outer_diameter", "link3.wall", "--out", str(out), "--quiet"]
    args += ["--no-design-rule", "--controller", controller]
    assert main(args) == 0
    summary = json.loads((out / "design.json").read_text(encoding="utf-8"))
    assert summary["controller"] == controller
    assert summary["baseline_max_tip_error_m"] == pytest.approx(baseline.max_tip_error, rel=1e-12)
    assert summary["max_tip_error_m"] <= bound
    assert summary["structural_mass_kg"] < summary["baseline_structural_mass_kg"]
    assert summary["gradient_check"]["max_rel_error"] < 1e-6
    designed = flexmm.load_spec(out / "design.toml")
    confirmed = flexmm.simulate(controlled_system(controller, designed, "as_specified")[0])
    assert confirmed.max_tip_error == pytest.approx(summary["max_tip_error_m"], rel=1e-12)


def test_a_design_with_the_best_s5_controller_re_plans_its_command_and_flexmm_run_confirms_it(
    sidecar, tmp_path
):
    """The corrected command with the vehicle feedback: the command is re-planned for every
    design (and differentiated with it), so the design meets its bound as `flexmm run`
    plans and runs it, and its gradients pass the check. (A 1 s manoeuvre, link 3's
    diameter: the paper's tube, D/t = 100, must come down to the buckling bound.)"""
    from flexmm.studies.control import controlled_system

    text = edit_sidecar(
        sidecar.read_text(encoding="utf-8"), {"motion": {"duration": 1.0}}, "test: 1 s"
    )
    short = tmp_path / "one_second.toml"
    short.write_text(text, encoding="utf-8")
    controller = "corrected + vehicle feedback"
    spec = flexmm.load_spec(short)
    baseline = flexmm.simulate(controlled_system(controller, spec, "as_specified")[0])
    bound = 2.0 * baseline.max_tip_error
    out = tmp_path / "D"
    args = ["design", "--case", "S5", "--max-tip-error", str(bound), "--spec", str(short)]
    args += ["--variables", "link3.outer_diameter", "--out", str(out), "--quiet"]
    args += ["--no-design-rule", "--controller", controller]
    assert main(args) == 0
    summary = json.loads((out / "design.json").read_text(encoding="utf-8"))
    assert summary["controller"] == controller
    assert summary["baseline_max_tip_error_m"] == pytest.approx(baseline.max_tip_error, rel=1e-12)
    assert summary["max_tip_error_m"] <= bound
    assert summary["structural_mass_kg"] < summary["baseline_structural_mass_kg"]
    assert summary["gradient_check"]["max_rel_error"] < 1e-6
    designed = flexmm.load_spec(out / "design.toml")
    confirmed = flexmm.simulate(controlled_system(controller, designed, "as_specified")[0])
    assert confirmed.max_tip_error == pytest.approx(summary["max_tip_error_m"], rel=1e-12)


def test_multi_start_on_a_dask_cluster_keeps_the_lightest_feasible_design(sidecar):
    distributed = pytest.importorskip("distributed", reason="extra 'distributed' not installed")
    spec = flexmm.load_spec(sidecar)
    variables = design_variables(spec, ["link2.outer_diameter", "link2.wall"])
    problem = DesignProblem(prepared_spec(spec, variables), "S4", variables, max_tip_error=0.0025)
    import dask

    lines: list[str] = []
    with (  # the workers keep this process's BLAS threads (flexmm.studies.sweep: bit for bit)
        dask.config.set({"distributed.nanny.pre-spawn-environ": {}}),
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        best, starts = optimise(
            problem, starts=2, executor=client.get_executor(), progress=lines.append
        )
    assert [s.start for s in starts] == [0, 1]
    assert len(lines) == 2 and all("done" in line for line in lines)
    feasible = [s for s in starts if s.feasible]
    assert best.structural_mass == pytest.approx(min(s.structural_mass for s in feasible), rel=1e-8)
    alone = optimise(problem, starts=1)[0]  # the first start, in this process: the same numbers
    assert starts[0].values == alone.values


def test_the_frequency_rules_design_meets_its_frequency_with_the_least_mass(sidecar):
    from flexmm.design import lowest_frequency, spec_at

    spec = flexmm.load_spec(sidecar)
    variables = design_variables(spec, ["link2.outer_diameter", "link2.wall"])
    spec = prepared_spec(spec, variables)
    start = lowest_frequency(spec, variables)[0]
    target = 1.05 * start  # within reach of link 2's tube
    problem = DesignProblem(spec, "S4", variables, min_frequency_hz=target)
    best, _ = optimise(problem)
    reached = lowest_frequency(spec_at(problem, best.values), [])[0]
    assert reached == pytest.approx(target, rel=1e-5)  # active: no mass to spare


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--max-tip-error", "-1"], "positive length"),
        (["--max-tip-error", "0.001", "--case", "S5L"], "linear equations"),
        (["--max-tip-error", "0.001", "--case", "S5R"], "flexible case"),
        (["--max-tip-error", "0.001", "--variables", "link9.wall"], "link9"),
        (["--max-tip-error", "0.001", "--variables", "link2.colour"], "unknown design variable"),
        (["--max-tip-error", "0.001", "--controller", "end-point"], "sidecar's PD"),
        (["--max-tip-error", "0.001", "--controller", "vehicle feedback"], "runs case S5"),
    ],
)
def test_bad_input_is_refused_before_any_work(extra, message, tmp_path, capsys):
    try:
        code = main(["design", "--out", str(tmp_path / "D"), *extra])
    except SystemExit as exc:  # argparse's refusal of a malformed value
        code = exc.code
    assert code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "D" / "design.json").exists()

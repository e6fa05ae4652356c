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
from flexmm.studies.cases import CASES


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


def test_a_design_on_the_corrected_command_runs_what_flexmm_run_plans_and_runs(sidecar):
    """The corrected command with the vehicle feedback (the best S5 controller): a design's
    run re-plans the command for its tubes exactly as `flexmm run S5 --controller` does, so
    the run the optimiser constrains is the one `flexmm run` confirms."""
    from flexmm.design.evaluate import evaluate
    from flexmm.studies.control import controlled_system

    controller = "corrected + vehicle feedback"
    (variable,) = design_variables(flexmm.load_spec(sidecar), ["link3.outer_diameter"])
    spec = variable.apply(flexmm.load_spec(sidecar), 0.15)  # a design, not the sidecar's
    run = flexmm.simulate(controlled_system(controller, spec, "as_specified")[0])
    designed = evaluate(spec, CASES["S5"].options, [], controller=controller)
    assert designed.max_tip_error == pytest.approx(run.max_tip_error, rel=1e-12)
    assert np.abs(designed.joint_torque - run.joint_torque).max() < 1e-9 * 700


def test_a_trial_point_whose_run_fails_is_a_violated_point_and_counted(sidecar, monkeypatch):
    """SLSQP's line search may step where a run cannot be made (a corrected command that
    does not converge, a diverging run): that point's run constraints are set a thousand
    times violated, without a gradient, and the start counts it; the start's own run
    still raises."""
    import importlib

    from flexmm.errors import DivergenceError

    # the module (flexmm.design re-exports its function `optimise` under the same name)
    optimise_module = importlib.import_module("flexmm.design.optimise")

    spec = flexmm.load_spec(sidecar)
    variables = design_variables(spec, ["link3.outer_diameter"])
    problem = DesignProblem(prepared_spec(spec, variables), "S4", variables, max_tip_error=1e-3)

    def fails_beyond_start(problem, values, *, derivatives=True):
        if values[0] != problem.start()[0]:
            raise DivergenceError(0.0, 16, "tip", 3.05, what="corrected command (planner)")
        return 1.0, np.ones(1), np.zeros(4), np.zeros((4, 1))

    monkeypatch.setattr(optimise_module, "evaluate_point", fails_beyond_start)
    lines = []
    objective = optimise_module._Objective(problem, problem.start(), lines.append)
    _, _, g, d_g = objective(np.array([0.9]))
    assert objective.failed == 1
    assert g[0] == g[1] == optimise_module.FAILED_CONSTRAINT and not np.any(d_g[:2])
    assert "trial point 1 not run" in lines[0] and "corrected command" in lines[0]
    with pytest.raises(DivergenceError):  # the start's own run is not a trial point
        optimise_module._Objective(problem, 0.9 * problem.start(), None)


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

"""`flexmm design`: the lightest tubes that keep a case's tip error within a bound, checked.

`design_arm` optimises (`flexmm.design.optimise`), then checks the design three ways:

* the design re-simulated by the engine itself (`flexmm.simulate`), its maximum tip error
  and peak torques reported next to the bound and the limits, and again at half the step
  (the step's share of the error: a stiffer design has faster modes);
* the exact gradients at the design against central differences of the same functions
  (Richardson-extrapolated, steps of 1e-4 of each value: `gradient_check`);
* the baseline (the spec's tubes as given) and the paper's design rule (the lightest tubes
  whose lowest natural frequency is 3 × the control bandwidth), both in structural mass.

`write_design` writes ``design.toml`` (the spec's sidecar with the tubes set: `flexmm run`
runs it as written), ``design.json`` (the numbers, the inputs, the checks) and
``tip_error.png`` (the design's tip error against the baseline's), atomically.
"""

from __future__ import annotations

import concurrent.futures
import hashlib
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from flexmm.design.evaluate import KS_RHO, Evaluation, design_system, evaluate, structural_mass
from flexmm.design.optimise import (
    MAX_WALL_RATIO,
    SLENDERNESS_LIMIT,
    DesignProblem,
    StartResult,
    evaluate_point,
    optimise,
    spec_at,
)
from flexmm.design.variables import (
    MANUFACTURING_BOUNDS,
    DesignVariable,
    design_variables,
    prepared_spec,
)
from flexmm.dynamics.simulate import simulate
from flexmm.errors import FlexmmError, SpecError
from flexmm.io import staged_folder, write_file_atomically
from flexmm.model.paper_arm import paper_spec_path
from flexmm.model.sidecar_edit import edit_sidecar
from flexmm.model.spec import RobotSpec, load_spec, load_spec_text
from flexmm.results import SimulationResult
from flexmm.studies.control_variants import controller_variant

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["DesignResult", "design_arm", "gradient_check", "write_design"]

#: Relative step of the central differences of `gradient_check`.
CHECK_STEP = 1e-4
#: The same with a corrected command re-planned at each point: the plans' round-off (the
#: suspension designed to 1e-9, the plan converged to 1e-12 m) over 1e-4 swamps a small
#: derivative (2.7e-4 off for a wall's), and at 3e-3 the tests agree to 4e-8 to 3.5e-7.
CHECK_STEP_PLANNED = 3e-3
#: The design rule: lowest natural frequency at this multiple of the control bandwidth.
RULE_FACTOR = 3.0


@dataclass(frozen=True, eq=False)
class DesignResult:
    """A design and its checks (`design_arm`).

    Attributes:
        problem: what was designed; best: the lightest feasible start; starts: every start.
        evaluation: the case's run and sensitivities at the design.
        simulated: the design re-simulated by `flexmm.simulate`; half_step_max_tip_error:
            its maximum tip error at half the spec's step, m (the step's share of it);
            baseline: the spec's tubes.
        baseline_mass: kg; rule: the design rule's lightest tubes (None: not asked or out
            of reach of the variables); rule_note: which ("reached", or why not).
        gradient_check: `gradient_check` at the design.
        seconds: wall time.
    """

    problem: DesignProblem
    best: StartResult
    starts: tuple[StartResult, ...]
    evaluation: Evaluation
    simulated: SimulationResult
    half_step_max_tip_error: float
    baseline: SimulationResult
    baseline_mass: float
    rule: StartResult | None
    rule_note: str
    gradient_check: dict[str, Any]
    seconds: float

    @property
    def spec(self) -> RobotSpec:
        """The design's spec (the case's changes not applied)."""
        spec = self.problem.spec
        for variable, value in zip(self.problem.variables, self.best.values, strict=True):
            spec = variable.apply(spec, value)
        return spec


def _functions(problem: DesignProblem, values: np.ndarray) -> np.ndarray:
    mass, _, g, _ = evaluate_point(problem, values, derivatives=False)
    return np.concatenate([[mass], g])


def gradient_check(problem: DesignProblem, values: Sequence[float]) -> dict[str, Any]:
    """The exact gradients of the structural mass and of every constraint at ``values``
    against central differences, Richardson-extrapolated ((4 D(h/2) − D(h)) / 3, error
    O(h⁴)) with h = `CHECK_STEP` × each value (`CHECK_STEP_PLANNED` on a corrected
    command). Returns {"max_rel_error": max over the functions of ‖exact − differences‖∞ /
    ‖differences‖∞, "functions": {name: that}, ...}."""
    x = np.asarray(values, dtype=float)
    _, d_mass, g, d_g = evaluate_point(problem, x)
    exact = np.vstack([d_mass, d_g])
    names = ["structural_mass"] + (
        ["tip_error", "peak_torque"] if problem.max_tip_error is not None else ["lowest_frequency"]
    )
    names += [f"geometry_{i}" for i in range(len(g) + 1 - len(names))]
    differences = np.zeros_like(exact)
    relative = (
        CHECK_STEP_PLANNED if controller_variant(problem.controller).corrected else CHECK_STEP
    )
    for i in range(len(x)):
        h = relative * abs(x[i])
        step = np.zeros(len(x))
        estimates = []
        for size in (h, h / 2):
            step[i] = size
            estimates.append(
                (_functions(problem, x + step) - _functions(problem, x - step)) / (2 * size)
            )
        differences[:, i] = (4 * estimates[1] - estimates[0]) / 3
    errors = {}
    for name, a, b in zip(names, exact, differences, strict=True):
        scale = float(np.abs(b).max())
        errors[name] = float(np.abs(a - b).max() / scale) if scale > 0 else float(np.abs(a).max())
    return {
        "max_rel_error": max(errors.values()),
        "functions": errors,
        "method": f"central differences, Richardson-extrapolated, h = {relative:g} x each value",
    }


def design_arm(
    spec: RobotSpec | str | Path | None = None,
    *,
    case: str = "S4",
    max_tip_error: float = 1e-3,
    variables: Sequence[str] = ("tubes",),
    controller: str = "PD",
    starts: int = 1,
    executor: concurrent.futures.Executor | None = None,
    rule: bool = True,
    check: bool = True,
    progress: Callable[[str], None] | None = None,
) -> DesignResult:
    """The lightest design of ``variables`` (`flexmm.design.variables`) whose case ``case``
    keeps its tip error within ``max_tip_error`` (m) and its torques within the actuators'
    limits (`flexmm.design.optimise`), from ``starts`` starts on ``executor``; ``rule``: also
    the design rule's lightest tubes; ``check``: the gradient check at the design.

    ``controller``: the sidecar's PD ("PD") or, on S5, the vehicle feedback ("vehicle
    feedback"), each also on the corrected command ("corrected command", "corrected +
    vehicle feedback"), re-planned for every design and differentiated with it
    (`flexmm.design.evaluate.DIFFERENTIATED_CONTROLLERS`)."""
    began = time.monotonic()
    if spec is None:
        spec = paper_spec_path()
    if not isinstance(spec, RobotSpec):
        spec = load_spec(spec)
    chosen = design_variables(spec, variables)
    prepared = prepared_spec(spec, chosen)
    problem = DesignProblem(
        prepared, case, chosen, max_tip_error=max_tip_error, controller=controller
    )
    say = progress or (lambda line: None)
    names = ", ".join(v.name for v in chosen)
    say(f"designing {names} for {case}, tip error <= {max_tip_error * 1e3:g} mm")
    best, all_starts = optimise(problem, starts=starts, executor=executor, progress=progress)
    design_spec = spec_at(problem, best.values)
    evaluation = evaluate(design_spec, problem.options, problem.variables, controller=controller)
    say("re-simulating the design and the baseline")
    # the command the evaluation ran (a corrected one planned for the design), not planned again
    designed = design_system(design_spec, problem.options, controller, evaluation.command)
    simulated = simulate(designed, name=f"{case} design")
    # the step's share of the design's error: the same run at half the step
    step = designed.spec.simulation.step
    halved = simulate(designed, step=step / 2, name=f"{case} design, half step")
    baseline_spec = spec_at(problem, problem.start())
    baseline = simulate(
        design_system(baseline_spec, problem.options, controller), name=f"{case} baseline"
    )
    # the mass alone: evaluate_point's, without its run and sensitivities
    start = spec_at(problem, problem.start(), clamp=True)
    baseline_mass = float(structural_mass(start, problem.variables)[0])
    rule_result, rule_note = None, "not asked"
    if rule:
        frequency = RULE_FACTOR * prepared.control.bandwidth
        tube_variables = tuple(v for v in chosen if v.kind in ("outer_diameter", "wall"))
        rule_note = "no tube among the design variables"
        if tube_variables:
            say(f"the design rule: lightest tubes with a lowest frequency >= {frequency:g} Hz")
            rule_problem = DesignProblem(prepared, case, tube_variables, min_frequency_hz=frequency)
            try:
                rule_result, _ = optimise(rule_problem, starts=1, progress=progress)
                rule_note = "reached"
            except FlexmmError as exc:  # the rule out of reach of these variables: reported
                rule_note = f"not reached by these variables: {exc}"
                say(f"the design rule: {rule_note}")
    checked: dict[str, Any] = {}
    if check:
        say("checking the gradients at the design against central differences")
        checked = gradient_check(problem, best.values)
    return DesignResult(
        problem=problem,
        best=best,
        starts=tuple(all_starts),
        evaluation=evaluation,
        simulated=simulated,
        half_step_max_tip_error=float(halved.max_tip_error),
        baseline=baseline,
        baseline_mass=baseline_mass,
        rule=rule_result,
        rule_note=rule_note,
        gradient_check=checked,
        seconds=time.monotonic() - began,
    )


def _sidecar_text(result: DesignResult) -> str:
    """The spec's sidecar with the design's values set (module docstring)."""
    problem = result.problem
    source = problem.spec.file
    try:
        text = Path(source).read_text(encoding="utf-8")
    except OSError as exc:
        raise SpecError(
            str(source), "<file>", "the sidecar the design starts from, readable"
        ) from exc
    design = result.spec
    changes: dict[str, dict[str, object]] = {}
    model = problem.spec.model
    if model.arm is None:  # the URDF from the design's folder: its absolute path
        changes["model"] = {"urdf": str(Path(model.urdf).resolve())}
    elif Path(model.arm).suffix.lower() == ".urdf":
        changes["model"] = {"arm": str(Path(model.arm).resolve())}
    designed = {link for v in problem.variables for link in v.links}
    for f in design.flexible:
        if f.link not in designed:
            continue
        table: dict[str, object] = {
            "outer_diameter": f.outer_diameter,
            "inner_diameter": f.inner_diameter,
            "density": f.density,
            "youngs_modulus": f.youngs_modulus,
        }
        assert f.urdf_tube is not None
        table["urdf_tube"] = {
            "outer_diameter": f.urdf_tube[0],
            "inner_diameter": f.urdf_tube[1],
            "density": f.urdf_tube[2],
        }
        if f.joint_stiffness is not None:
            table["joint_stiffness"] = list(f.joint_stiffness)
        changes[f"flexible.{f.link}"] = table
    if any(v.kind == "bandwidth" for v in problem.variables):
        changes["control"] = {"bandwidth": design.control.bandwidth}
    bound = problem.max_tip_error or 0.0
    header = (
        f"# Designed by flexmm design: case {problem.case}, tip error <= {bound * 1e3:g} mm "
        f"(design.json). From {source}; urdf_tube: the tube its URDF's inertials include.\n"
    )
    edited = header + edit_sidecar(text, changes, "flexmm design (design.json)")
    check = load_spec_text(edited, source)  # it parses, and to the design's values
    for f, g in zip(check.flexible, design.flexible, strict=True):
        if (f.outer_diameter, f.inner_diameter, f.urdf_tube) != (
            g.outer_diameter,
            g.inner_diameter,
            g.urdf_tube,
        ):
            raise RuntimeError(f"design.toml does not hold the design of {f.link}")
    return edited


def _start_json(start: StartResult, variables: Sequence[DesignVariable]) -> dict[str, Any]:
    return {
        "start": start.start,
        "initial": dict(zip([v.name for v in variables], start.initial, strict=True)),
        "values": dict(zip([v.name for v in variables], start.values, strict=True)),
        "structural_mass_kg": start.structural_mass,
        "feasible": start.feasible,
        "iterations": start.iterations,
        "evaluations": start.evaluations,
        "failed_trial_points": start.failed,
        "message": start.message,
        "history": [
            {"iteration": i, "structural_mass_kg": m, "worst_constraint": w}
            for i, m, w in start.history
        ],
    }


def design_summary(result: DesignResult) -> dict[str, Any]:
    """design.json's content (`write_design`)."""
    problem = result.problem
    simulated, baseline = result.simulated, result.baseline
    limits = result.evaluation.effort_limits
    steps = len(result.evaluation.times)
    spec_file = Path(problem.spec.file)
    return {
        "case": problem.case,
        "controller": problem.controller,
        "max_tip_error_bound_m": problem.max_tip_error,
        "structural_mass_kg": result.best.structural_mass,
        "baseline_structural_mass_kg": result.baseline_mass,
        "design_rule_mass_kg": None if result.rule is None else result.rule.structural_mass,
        "max_tip_error_m": float(simulated.max_tip_error),
        "baseline_max_tip_error_m": float(baseline.max_tip_error),
        "step_check": {
            "step_s": float(problem.spec.simulation.step),
            "max_tip_error_half_step_m": result.half_step_max_tip_error,
            "relative_change": abs(result.half_step_max_tip_error - simulated.max_tip_error)
            / float(simulated.max_tip_error),
        },
        "peak_joint_torque_nm": [float(v) for v in simulated.peak_joint_torque],
        "effort_limits_nm": [float(v) if math.isfinite(v) else None for v in limits],
        "joints": list(simulated.joint_names),
        "variables": [
            {
                "name": v.name,
                "unit": v.unit,
                "value": value,
                "baseline": base,
                "lower": v.lower,
                "upper": v.upper,
            }
            for v, value, base in zip(
                problem.variables, result.best.values, problem.start(), strict=True
            )
        ],
        "design_rule": {"note": result.rule_note}
        if result.rule is None
        else {
            "note": result.rule_note,
            "min_frequency_hz": RULE_FACTOR * problem.spec.control.bandwidth,
            "values": dict(
                zip(
                    [v.name for v in problem.variables if v.kind in ("outer_diameter", "wall")],
                    result.rule.values,
                    strict=True,
                )
            ),
            "structural_mass_kg": result.rule.structural_mass,
        },
        "iterations": sum(s.iterations for s in result.starts),
        "starts": [_start_json(s, problem.variables) for s in result.starts],
        "gradient_check": result.gradient_check,
        "aggregate": {
            "kind": "Kreisselmeier-Steinhauser",
            "rho": KS_RHO,
            "steps": steps,
            "gap_bound_relative": math.log(2 * steps * max(1, len(limits))) / KS_RHO,
            "statement": "max y <= KS(y) <= max y + ln(N)/rho, y = tip error / bound: the "
            "true maximum lies below the bound, by at most that fraction of it",
        },
        "constraints": {
            "slenderness_limit_d_over_t": SLENDERNESS_LIMIT,
            "max_wall_over_diameter": MAX_WALL_RATIO,
            "manufacturing_bounds": MANUFACTURING_BOUNDS,
        },
        "inputs": {
            "spec": str(spec_file),
            "spec_sha256": hashlib.sha256(spec_file.read_bytes()).hexdigest(),
            "variables": [v.name for v in problem.variables],
        },
        "seconds": result.seconds,
    }


def _figure(result: DesignResult) -> Figure:
    from flexmm.plots import plot_tip_error  # matplotlib, only when a design is written

    fig = plot_tip_error(
        {
            f"design ({result.best.structural_mass:.2f} kg of tubes)": result.simulated,
            f"baseline ({result.baseline_mass:.2f} kg)": result.baseline,
        },
        title=f"{result.problem.case}: tip error of the design and the baseline",
    )
    bound = result.problem.max_tip_error
    if bound is not None:
        fig.axes[0].axhline(bound * 1e3, color="k", linestyle="--", linewidth=0.8, label="bound")
        fig.axes[0].legend(loc="best")
    return fig


def write_design(result: DesignResult, out: str | Path) -> Path:
    """Write design.toml, design.json and tip_error.png into ``out`` (module docstring);
    the folder appears complete or not at all. Returns ``out``."""
    text = _sidecar_text(result)
    summary = json.dumps(design_summary(result), indent=2, default=float)
    from flexmm.plots import save_figure

    figure = _figure(result)
    with staged_folder(out) as stage:
        write_file_atomically(stage / "design.toml", lambda f: f.write(text.encode("utf-8")))
        write_file_atomically(stage / "design.json", lambda f: f.write(summary.encode("utf-8")))
        save_figure(figure, stage / "tip_error.png")  # atomic, like the others
    return Path(out)

"""Command line: a thin layer over the public API.

    flexmm paper [--out DIR] [--json]       the paper's cases, comparison table, figures
                                            (--spec of another robot: compared with itself,
                                            its JSON rows without the "paper" key)
    flexmm run CASE [--out DIR] [--spec FILE] [--model URDF] [--reference] [--html]
    flexmm modes [--pose B] [--joints clamped|controlled] [--base locked|suspension]
    flexmm report [--out flexmm-report]    the reproduction report
    flexmm calibrate                        recompute the three calibrations
    flexmm cases                            list the cases
    flexmm init ROBOT --out FILE [--fixed-base] [--flexible all|LINK,...] [--tip-link LINK]
                [--vehicle-link LINK] [--force]   a first sidecar for any URDF robot
    flexmm design --case S4|S5 --max-tip-error M --out D [--spec FILE] [--variables ...]
                [--starts N]      the lightest tubes within the bound (D/design.toml, .json)

Exit codes: 0 success, 2 bad input, 3 numerical failure, 1 internal error (a bug), 130
interrupted. Errors go to stderr without a traceback unless ``--debug`` (accepted anywhere on
the command line); flexmm's warnings go to stderr as ``flexmm: warning: ...``.
"""

from __future__ import annotations

import _thread
import argparse
import dataclasses
import json
import math
import os
import sys
import threading
import warnings
from pathlib import Path
from typing import Any

# Only the standard library and flexmm's exception tree at import time: numpy, Pinocchio and
# the rest load inside `main`, where an interrupt is answered with exit code 130. Before it
# come only the interpreter's start and these imports (≈ 50 ms).
from flexmm.errors import DivergenceError, FlexmmError, FlexmmWarning, ValidityError

__all__ = ["main"]


def _format_table(rows, paper: bool = True) -> str:
    """The rows as a text table; without ``paper``, no paper column (another robot's)."""
    header: tuple[str, ...] = ("case", "quantity", "unit", "paper", "flexmm")
    lines: list[tuple[str, ...]] = [
        (r.case, r.quantity, r.unit, "—" if r.paper is None else f"{r.paper:g}", f"{r.flexmm:.4g}")
        for r in rows
    ]
    if not paper:
        header = (*header[:3], header[4])
        lines = [(*line[:3], line[4]) for line in lines]
    widths = [max(len(h), *(len(line[i]) for line in lines)) for i, h in enumerate(header)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    out = [fmt.format(*header), fmt.format(*("-" * w for w in widths))]
    out += [fmt.format(*line) for line in lines]
    return "\n".join(out)


def _load(spec_path: str | None, model: str | None):
    from flexmm.model.paper_arm import paper_spec_path
    from flexmm.model.spec import load_spec, with_urdf

    spec = load_spec(spec_path or paper_spec_path())
    return spec if model is None else with_urdf(spec, model)


def _figures(results, out: Path) -> list[Path]:
    from flexmm.plots import (
        plot_joint_torques,
        plot_tip_error,
        plot_vehicle_motion,
        save_figure,
    )

    paths = [
        save_figure(plot_tip_error(results), out / "tip_error.png"),
        save_figure(plot_joint_torques(results), out / "joint_torques.png"),
    ]
    for name, result in results.items():
        if not result.metadata.get("locked", True):
            paths.append(save_figure(plot_vehicle_motion(result), out / f"vehicle_{name}.png"))
    return paths


def _out(path: str) -> Path:
    """``--out`` as a writable folder, checked before any work."""
    from flexmm.io import writable_folder

    try:
        return writable_folder(path)
    except OSError as exc:
        raise FlexmmError(f"--out {path}: {exc}") from None


def _positive_float(text: str, what: str, positive: str) -> float:
    """``text`` as a positive finite number, else an argparse error: "expected {what}" for
    no number, "expected {positive}" for one out of range."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected {positive}, got {text}")
    return value


def _positive_metres(text: str) -> float:
    """argparse type of ``--max-tip-error``: a positive finite length in metres."""
    return _positive_float(text, "a length in metres", "a positive length in metres")


def _positive_count(text: str) -> int:
    """argparse type of ``--starts``: an integer from 1 to 64."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if not 1 <= value <= 64:
        raise argparse.ArgumentTypeError(f"expected 1 to 64 starts, got {value}")
    return value


def _cmd_design(args) -> int:
    from flexmm.design import design_arm, design_summary, write_design
    from flexmm.studies.cases import CASES

    out = _out(args.out)
    spec = _load(args.spec, None)
    if args.case not in CASES:
        raise FlexmmError(f"unknown case '{args.case}' (known: {', '.join(CASES)})")
    case = CASES[args.case]
    if not case.flexible or case.suspension_law is not None:
        raise FlexmmError(
            f"--case {args.case}: flexmm design needs a flexible case on linear equations "
            "(S3, S4 or S5)"
        )
    from flexmm.design.evaluate import check_controller

    controller = "PD" if args.controller.lower() == "pd" else args.controller
    try:  # checked before any work
        check_controller(controller, args.case)
    except ValueError as exc:
        raise FlexmmError(f"--controller: {exc}") from None
    variables = [v for item in args.variables for v in item.split(",") if v] or ["tubes"]
    from flexmm.design import design_variables

    try:  # checked before any work
        design_variables(spec, variables)
    except ValueError as exc:
        raise FlexmmError(f"--variables: {exc}") from None
    progress = None if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True))
    result = design_arm(
        spec,
        case=args.case,
        max_tip_error=args.max_tip_error,
        variables=variables,
        controller=controller,
        starts=args.starts,
        rule=not args.no_design_rule,
        progress=progress,
    )
    write_design(result, out)
    summary = design_summary(result)
    print(f"{args.case} design, tip error <= {args.max_tip_error * 1e3:g} mm:")
    for v in summary["variables"]:
        print(f"  {v['name']:<24} {v['value']:.6g} {v['unit']}  (baseline {v['baseline']:.6g})")
    rule = summary["design_rule_mass_kg"]
    print(
        f"  structural mass {summary['structural_mass_kg']:.3f} kg; baseline (the spec's "
        f"tubes) {summary['baseline_structural_mass_kg']:.3f} kg"
        + ("" if rule is None else f"; the 30 Hz design rule's lightest tubes {rule:.3f} kg")
    )
    print(
        f"  max tip error, re-simulated: {summary['max_tip_error_m'] * 1e3:.4g} mm (baseline "
        f"{summary['baseline_max_tip_error_m'] * 1e3:.4g} mm); gradient check: max relative "
        f"error {summary['gradient_check'].get('max_rel_error', float('nan')):.2e}"
    )
    confirm = "" if controller == "PD" else f" --controller '{controller}'"
    print(
        f"written to {out}: design.toml (flexmm run {args.case} --spec {out / 'design.toml'} "
        f"--calibration as_specified{confirm}), design.json, tip_error.png"
    )
    return 0


def _positive_seconds(text: str) -> float:
    """argparse type of ``--step``: a positive finite number of seconds."""
    return _positive_float(text, "a number of seconds", "a positive finite step in s")


#: Largest playback magnification: 1e6 draws a 1 µm deflection as 1 m already.
MAX_MAGNIFICATION = 1e6


def _magnification(text: str) -> float:
    """argparse type of ``--magnification``: a factor in [1, `MAX_MAGNIFICATION`]."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(value) and 1.0 <= value <= MAX_MAGNIFICATION):
        raise argparse.ArgumentTypeError(
            f"expected a factor from 1 to {MAX_MAGNIFICATION:g}, got {text}"
        )
    return value


def _check_run_length(spec, step: float | None) -> None:
    """``--step`` against the spec's run length (motion + settle), before any work."""
    from flexmm.dynamics.step_rule import MIN_STEPS_PER_RUN

    if step is None:
        return
    t_end = spec.motion.duration + spec.motion.settle
    if step > t_end / MIN_STEPS_PER_RUN:
        raise FlexmmError(
            f"--step {step:g} s: expected at most {t_end / MIN_STEPS_PER_RUN:.3g} s, "
            f"{MIN_STEPS_PER_RUN} steps over the run's {t_end:g} s"
        )


def _progress(quiet: bool):
    from flexmm.dynamics.simulate import Progress

    return lambda name: None if quiet else Progress(name)


def _cmd_paper(args) -> int:
    from flexmm.io import staged_folder
    from flexmm.studies.paper import file_name, is_paper_robot, run_paper_study
    from flexmm.studies.paper_report import paper_figures, self_comparison_table

    out = _out(args.out)
    spec = _load(args.spec, None)
    _check_run_length(spec, args.step)
    paper = is_paper_robot(spec)
    if args.extended and not paper:
        raise FlexmmError(
            f"--extended: the control study is the paper's robot's (its sensors, gains and "
            f"lift-off case S5L are chosen for it), not {spec.file}'s"
        )
    study = run_paper_study(spec, step=args.step, progress=_progress(args.quiet))
    control = _run_control_study(spec, args) if args.extended else None
    with staged_folder(out) as stage:  # every case folder appears complete, or not at all
        for name, result in study.results.items():
            result.save(stage / file_name(name))
        rows = study.rows()
        figures = [out / p.name for p in paper_figures(study, stage)]
        if control is not None:
            figures.extend(out / p.name for p in _save_control_study(control, stage))
    if args.json:
        # another robot's rows have no "paper" key: it is not compared with the paper
        table: list[dict[str, Any]] | dict[str, Any] = [
            {k: v for k, v in dataclasses.asdict(r).items() if paper or k != "paper"} for r in rows
        ]
        if control is not None:
            table = {"paper": table, "control": control.as_dicts()}
        print(json.dumps(table, indent=2))
    else:
        print(_format_table(rows, paper))
        if not paper:
            pairs = study.self_comparison()
            for varied, title in (
                ("links", "rigid vs flexible links"),
                ("vehicle", "locked vs suspension"),
            ):
                print(f"\n{spec.file} against itself, {title}:\n")
                print("\n".join(self_comparison_table(pairs, varied)))
        if control is not None:
            from flexmm.studies.control_report import control_table

            print(f"\nBeyond the paper: S5 [{control.calibration}] with each controller\n")
            print("\n".join(control_table(control)))
            if control.lift_off is not None:
                from flexmm.studies.control_report import lift_off_lines

                print("\n" + "\n".join(lift_off_lines(control.lift_off)))
        print(f"\nresults and figures in {out}/: " + ", ".join(p.name for p in figures))
    return 0


def _run_control_study(spec, args):
    """The controllers on S5 (`flexmm.studies.control`)."""
    from flexmm.studies.control import run_control_study

    return run_control_study(spec, progress=_progress(args.quiet))


def _save_control_study(study, out: Path) -> list[Path]:
    """The control study's runs under out/control/ and its figures in out/."""
    from flexmm.studies.control_report import control_figure, lift_off_figure
    from flexmm.studies.paper import file_name

    for name, result in study.results.items():
        result.save(out / "control" / file_name(name.replace(" ", "_").replace(",", "")))
    figures = [control_figure(study, out)]
    if study.lift_off is not None:
        study.lift_off.nonlinear.save(out / "control" / "S5L")
        study.lift_off.linear.save(out / "control" / "S5L_linear_springs")
        figures.append(lift_off_figure(study.lift_off, out))
    return figures


def _cmd_report(args) -> int:
    from flexmm.io import staged_folder
    from flexmm.studies.control import run_control_study
    from flexmm.studies.paper import is_paper_robot, run_paper_study
    from flexmm.studies.paper_report import write_report

    out = _out(args.out)
    spec = _load(args.spec, None)
    _check_run_length(spec, args.step)
    study = run_paper_study(spec, step=args.step, progress=_progress(args.quiet))
    # the control study is the paper's robot's: another robot's report says it is not run
    control = (
        run_control_study(spec, progress=_progress(args.quiet)) if is_paper_robot(spec) else None
    )
    with staged_folder(out) as stage:
        report = write_report(study, stage, control=control)
    print(f"report written to {out / report.name}")
    return 0


def _calibration(value: str | None, spec):
    """``--calibration``: a name of `flexmm.studies.cases.CALIBRATIONS`, or a calibration
    file (``flexmm calibrate``), or the default for the spec."""
    from flexmm.studies.cases import CALIBRATIONS, load_calibration

    if value is None:
        return _default_calibration(spec)
    if value in CALIBRATIONS:
        return value
    if Path(value).is_file():
        return load_calibration(value)
    raise FlexmmError(
        f"--calibration {value!r}: expected one of {', '.join(CALIBRATIONS)} or a calibration "
        "file written by 'flexmm calibrate'"
    )


def _default_calibration(spec) -> str:
    """reported_errors for the paper's own sidecar, as_specified for any other: a user's
    tubes are run as the user wrote them."""
    from flexmm.studies.paper import is_paper_robot

    return "reported_errors" if is_paper_robot(spec) else "as_specified"


def _cmd_modes(args) -> int:
    from flexmm.control.system import build_system
    from flexmm.dynamics.modes import natural_frequencies
    from flexmm.dynamics.system import SystemOptions
    from flexmm.dynamics.trajectory import PointToPoint
    from flexmm.studies.cases import calibrated_spec

    spec = _load(args.spec, args.model)
    calibration = _calibration(args.calibration, spec)
    if spec.flexible and not args.rigid:
        spec = calibrated_spec(spec, calibration)
    held = tuple(spec.pose(args.pose))
    system = build_system(
        spec,
        SystemOptions(
            locked=args.base == "locked", flexible=bool(spec.flexible) and not args.rigid
        ),
        trajectory=PointToPoint(held, held, 1.0),
    )
    modes = natural_frequencies(system, joints=args.joints)
    print(
        f"natural frequencies at pose {args.pose}, joints {args.joints}, base {args.base}"
        + ("" if args.rigid else f", calibration {getattr(calibration, 'name', calibration)}")
        + ":"
    )
    for k, (f, name) in enumerate(zip(modes.frequencies_hz, modes.dominant, strict=True)):
        if k >= args.count:
            break
        print(f"  {k + 1:3d}  {f:10.3f} Hz   {name}")
    return 0


def _cmd_calibrate(args) -> int:
    from flexmm.studies.cases import (
        CALIBRATIONS,
        calibrate_corner_geometry,
        calibrate_design_rule,
        calibrate_reported_errors,
        write_calibration,
    )

    out = _out(args.out)
    spec = _load(args.spec, None)
    modulus = calibrate_design_rule(spec)
    print(f"design_rule: Young's modulus {modulus:.4g} Pa (lowest frequency 30 Hz)")
    stiffness = calibrate_reported_errors(spec)
    print(f"reported_errors: joint rotational stiffness {stiffness:.4g} N·m/rad (S4 = 12 mm)")
    source = f"flexmm calibrate on {spec.file}"
    reported = dataclasses.replace(
        CALIBRATIONS["reported_errors"], joint_rotational_stiffness=stiffness
    )
    found = [
        ("S4", dataclasses.replace(CALIBRATIONS["design_rule"], youngs_modulus=modulus)),
        ("S4", reported),
    ]
    if spec.suspension.model == "targets" and spec.suspension.corners:
        progress = None if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True))
        scale = calibrate_corner_geometry(spec, links=reported, progress=progress)
        wheelbase, track = spec.suspension.footprint
        print(
            f"corner_geometry: corner footprint x {scale:.5g} (wheelbase {scale * wheelbase:.4g} "
            f"m, track {scale * track:.4g} m; S5 = 250 mm)"
        )
        corner = dataclasses.replace(
            CALIBRATIONS["corner_geometry"],
            joint_rotational_stiffness=stiffness,
            corner_scale=scale,
        )
        found.append(("S5", corner))
    else:
        print("corner_geometry: skipped (the spec's suspension has no corner springs)")
    for case, calibration in found:
        path = write_calibration(calibration, out / f"{calibration.name}.toml", source=source)
        print(f"  written to {path}: flexmm run {case} --spec {spec.file} --calibration {path}")
    return 0


def _cmd_run(args) -> int:
    from flexmm.control.system import build_system
    from flexmm.dynamics.reference import simulate_reference
    from flexmm.dynamics.simulate import Progress, simulate
    from flexmm.dynamics.step_rule import check_step
    from flexmm.io import staged_folder
    from flexmm.studies.cases import CASES, case_system, compare_with_paper

    out = _out(args.out)
    spec = _load(args.spec, args.model)
    if args.case not in CASES:
        raise FlexmmError(f"unknown case '{args.case}' (known: {', '.join(CASES)})")
    case = CASES[args.case]
    calibration = _calibration(args.calibration, spec)
    step = args.step
    if args.controller is None:
        system = case_system(case.name, spec, calibration)
    else:
        from flexmm.studies.control import controlled_system

        if case.name != "S5":
            raise FlexmmError(
                f"--controller runs case S5 (the controllers are S5's), not {case.name}"
            )
        system, variant = controlled_system(args.controller, spec, calibration)
        step = variant.step if step is None else step
    if step is None:
        check_step(system, system.spec.simulation.step, f"{spec.file}: simulation.step")
    else:
        check_step(system, step, "--step")
    with staged_folder(out) as stage:  # the case folder appears complete, or not at all
        progress = None if args.quiet else Progress(f"{case.name} perturbation")
        # streamed into its folder as it runs: a long run's outputs are not held in memory
        results = {
            case.name: simulate(
                system,
                step=step,
                progress=progress,
                name=case.name,
                out=stage / case.name.replace(" ", "_"),
            )
        }
        if args.reference:
            # the reference is rigid: for a flexible case it is the same case with rigid links
            rigid = (
                system
                if not case.flexible
                else build_system(spec, dataclasses.replace(case.options, flexible=False))
            )
            progress = None if args.quiet else Progress(f"{case.name} nonlinear ABA")
            label = f"{case.name} ABA"
            results[label] = simulate_reference(
                rigid, progress=progress, name=f"{case.name}-reference"
            )
            results[label].save(stage / label.replace(" ", "_"))
        figures = _figures(results, stage)
        if args.html:
            from flexmm.viz import save_playback_html

            figures.append(
                save_playback_html(
                    system,
                    results[case.name],
                    stage / f"{case.name}.html",
                    magnification=args.magnification,
                )
            )
        figures = [out / p.name for p in figures]
    from flexmm.studies.paper import is_paper_robot

    paper_robot = is_paper_robot(spec)
    rows = compare_with_paper({case.name: results[case.name]})
    if not paper_robot:  # the paper's numbers are the paper's robot's, not this one's
        rows = [dataclasses.replace(row, paper=None) for row in rows]
    print(_format_table(rows, paper_robot))
    _print_lift_off(results[case.name])
    from flexmm.dynamics.actuators import actuator_check

    check = actuator_check(system, results[case.name])
    who = f"controller '{args.controller}'" if args.controller is not None else case.name
    print(
        f"\n{who}: peak torques "
        + ", ".join(
            f"{j} {p:.4g} / {lim:g} {'N' if prismatic else 'N·m'}"
            for j, p, lim, prismatic in zip(
                check.joints, check.peak, check.limit, system.models.prismatic, strict=True
            )
        )
        + f" ({check.source})"
        + (
            f"; OVER THE ACTUATORS' LIMITS: {', '.join(check.exceeded)}"
            if check.exceeded
            else "; within the actuators' limits"
        )
    )
    validity = results[case.name].metadata.get("validity", {})
    print(f"linearisation: {validity.get('level', 'not measured')}")
    for quantity, m in validity.items():
        if hasattr(m, "get"):  # a measure (the metadata's mappings are read-only views)
            bound = "" if m.get("warn") is None else f" (warn {m['warn']:g}, error {m['error']:g})"
            print(f"  {quantity} {m['value']:.3g}{bound} at {m['where']}: {m['level']}")
    if args.reference:
        ref = results[f"{case.name} ABA"]
        print(
            f"\nnonlinear ABA reference: max tip error {1e3 * ref.max_tip_error:.4g} mm, "
            "peak torques " + ", ".join(f"{t:.4g}" for t in ref.peak_joint_torque) + " N·m"
        )
    print(f"\nresults and figures in {out}/: " + ", ".join(p.name for p in figures))
    return 0


def _print_lift_off(result) -> None:
    """The corner contact of a run with the nonlinear suspension: lift-off events, forces."""
    from flexmm.dynamics.nonlinear import lift_off_events

    contact = result.metadata.get("corner_contact")
    if not contact:
        return
    events = lift_off_events(result)
    print(f"\nwheel lift-off: {len(events) or 'none'}")
    for e in events:
        down = "end of run" if e.touch_down_s is None else f"{e.touch_down_s:.3f} s"
        print(f"  corner {e.corner} ({e.name}): lifted {e.lift_off_s:.3f} s, touched down {down}")
    for c in contact:
        print(
            f"  corner {c['corner']} ({c['name']}): normal force {c['min_normal_force_N']:.0f} "
            f"to {c['max_normal_force_N']:.0f} N"
        )


def _cmd_init(args) -> int:
    from flexmm.io import write_file_atomically
    from flexmm.model.sidecar_init import init_sidecar

    out = Path(args.out)
    if out.suffix != ".toml":
        raise ValueError(f"--out {args.out}: expected a sidecar file name ending in .toml")
    if not out.parent.resolve().is_dir():
        raise ValueError(f"--out {args.out}: the folder {out.parent} does not exist")
    if out.exists() and not args.force:  # a sidecar edited by hand is not overwritten
        raise ValueError(f"--out {args.out}: the file exists (--force replaces it)")
    flexible: tuple[str, ...] | str = ()
    if args.flexible:
        names = tuple(n.strip() for n in args.flexible.split(",") if n.strip())
        flexible = "all" if names == ("all",) else names
    draft = init_sidecar(
        args.robot,
        out=out,
        fixed_base=args.fixed_base,
        flexible=flexible,
        tip_link=args.tip_link,
        vehicle_link=args.vehicle_link,
    )
    write_file_atomically(out, lambda handle: handle.write(draft.text.encode()))
    print(f"wrote {out}: {len(draft.arm_joints)} arm joints ({', '.join(draft.arm_joints)})")
    print(f"  tip link {draft.tip_link}; held joints: {', '.join(draft.held_joints) or 'none'}")
    print(f"  flexible links: {', '.join(draft.flexible) or 'none'}")
    for note in draft.notes:
        print(f"  note: {note}")
    print(f"  run it: flexmm run {'S4' if args.fixed_base else 'S5'} --spec {out}")
    return 0


def _cmd_cases(args) -> int:
    from flexmm.studies.cases import CASES
    from flexmm.studies.control_variants import CONTROLLERS

    for case in CASES.values():
        print(f"{case.name:<5} {case.title}")
    print("\ncontrollers for S5 (flexmm run S5 --controller NAME):")
    for variant in CONTROLLERS:
        print(f"  {variant.name!r}: {variant.description}")
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="flexmm",
        description="Dynamics of mobile manipulators with flexible links and suspension.",
    )
    parser.add_argument(
        "--debug", action="store_true", help="show tracebacks on errors (default: off)"
    )
    sub = parser.add_subparsers(dest="command", required=True)

    paper = sub.add_parser("paper", help="run the paper's cases and compare with its results")
    paper.add_argument("--out", default="flexmm-paper", help="output folder (default: %(default)s)")
    paper.add_argument(
        "--json",
        action="store_true",
        help="print the comparison as JSON, a list of rows (another robot's without the "
        '"paper" key; default: a table)',
    )
    paper.add_argument(
        "--spec",
        default=None,
        help="sidecar TOML; another robot than the paper's is compared with its own rigid "
        "and locked cases (default: the paper's robot)",
    )
    paper.add_argument(
        "--step", type=_positive_seconds, default=None, help="time step, s (default: the spec's)"
    )
    paper.add_argument(
        "--quiet", action="store_true", help="no progress output (default: progress on stderr)"
    )
    paper.add_argument(
        "--extended",
        action="store_true",
        help="also run S5 with the controllers beyond the paper (compensation, vehicle and "
        "end-point feedback), their torques, actuator limits and stability; the paper's robot "
        "only (default: off)",
    )
    paper.set_defaults(func=_cmd_paper)

    run = sub.add_parser("run", help="run one case, save results and figures")
    run.add_argument("case", help="case name, e.g. S1 (see 'flexmm cases')")
    run.add_argument("--out", default="flexmm-run", help="output folder (default: %(default)s)")
    run.add_argument("--spec", default=None, help="sidecar TOML (default: the paper's robot)")
    run.add_argument(
        "--model", default=None, help="URDF replacing the spec's model.urdf (default: the spec's)"
    )
    run.add_argument(
        "--step",
        type=_positive_seconds,
        default=None,
        help="time step, s (default: the spec's; checked against the run's length and the "
        "model's modes, docs/reliability.md)",
    )
    run.add_argument(
        "--reference",
        action="store_true",
        help="also run the nonlinear rigid ABA reference (default: off)",
    )
    run.add_argument(
        "--calibration",
        default=None,
        metavar="NAME|FILE",
        help="for the flexible cases S3-S5: design_rule, reported_errors, as_specified, or a "
        "file written by 'flexmm calibrate' (default: reported_errors for the paper's robot, "
        "as_specified for another spec)",
    )
    run.add_argument(
        "--quiet", action="store_true", help="no progress output (default: progress on stderr)"
    )
    run.add_argument(
        "--controller",
        default=None,
        help="run S5 with a controller beyond the paper, e.g. 'corrected + vehicle feedback' "
        "(see 'flexmm cases'; default: the paper's PD)",
    )
    run.add_argument(
        "--html",
        action="store_true",
        help="also write the 3D playback as one HTML file (meshcat; default: off)",
    )
    run.add_argument(
        "--magnification",
        type=_magnification,
        default=None,
        help=f"deformation magnification in the playback, 1 to {MAX_MAGNIFICATION:g} "
        "(default: automatic)",
    )
    run.set_defaults(func=_cmd_run)

    cases = sub.add_parser("cases", help="list the cases")
    cases.set_defaults(func=_cmd_cases)

    report = sub.add_parser("report", help="regenerate the reproduction report")
    report.add_argument(
        "--out", default="flexmm-report", help="folder of the report (default: %(default)s)"
    )
    report.add_argument(
        "--spec",
        default=None,
        help="sidecar TOML; another robot's report compares it with its own rigid and locked "
        "cases (default: the paper's robot)",
    )
    report.add_argument(
        "--step", type=_positive_seconds, default=None, help="time step, s (default: the spec's)"
    )
    report.add_argument(
        "--quiet", action="store_true", help="no progress output (default: progress on stderr)"
    )
    report.set_defaults(func=_cmd_report)

    modes = sub.add_parser("modes", help="natural frequencies of the arm at a pose")
    modes.add_argument(
        "--pose",
        choices=("A", "B"),
        default="B",
        help="the arm's pose: the start (A) or the end (B) of the motion (default: %(default)s)",
    )
    modes.add_argument(
        "--joints",
        choices=("clamped", "controlled"),
        default="clamped",
        help="joints held rigid, or held by the controller's gains (default: %(default)s)",
    )
    modes.add_argument(
        "--base",
        choices=("locked", "suspension"),
        default="locked",
        help="vehicle welded to the ground, or on its suspension (default: %(default)s)",
    )
    modes.add_argument(
        "--calibration",
        default=None,
        metavar="NAME|FILE",
        help="of the flexible links: design_rule, reported_errors, as_specified, or a file "
        "written by 'flexmm calibrate' (default: reported_errors for the paper's robot, "
        "as_specified for another spec)",
    )
    modes.add_argument("--rigid", action="store_true", help="rigid links (default: flexible)")
    modes.add_argument(
        "--count", type=int, default=10, help="how many frequencies to print (default: %(default)s)"
    )
    modes.add_argument("--spec", default=None, help="sidecar TOML (default: the paper's robot)")
    modes.add_argument(
        "--model", default=None, help="URDF replacing the spec's model.urdf (default: the spec's)"
    )
    modes.set_defaults(func=_cmd_modes)

    init = sub.add_parser("init", help="write a first sidecar for a URDF robot (runs as written)")
    init.add_argument("robot", help="an example-robot-data robot name (e.g. panda) or a URDF file")
    init.add_argument(
        "--out", required=True, help="the sidecar file to write, .toml (default: none, required)"
    )
    init.add_argument(
        "--fixed-base",
        action="store_true",
        help="weld the URDF's root to the ground (default: on the paper's vehicle)",
    )
    init.add_argument(
        "--flexible",
        default="",
        help="'all' or comma-separated link names modelled as aluminium tubes "
        "(default: none, rigid links)",
    )
    init.add_argument(
        "--tip-link", default=None, help="the tip link (default: the end of the longest chain)"
    )
    init.add_argument(
        "--force",
        action="store_true",
        help="replace an existing --out file (default: refuse, keeping it)",
    )
    init.add_argument(
        "--vehicle-link",
        default=None,
        help="the robot's own mobile base as the vehicle, on springs at its wheels "
        "(default: the paper's vehicle)",
    )
    init.set_defaults(func=_cmd_init)

    design = sub.add_parser(
        "design", help="the lightest tubes that keep a case's tip error within a bound"
    )
    design.add_argument("--case", default="S4", help="S3, S4 or S5 (default: %(default)s)")
    design.add_argument(
        "--max-tip-error",
        type=_positive_metres,
        required=True,
        help="the bound on the case's maximum tip error, m (default: none, required)",
    )
    design.add_argument("--spec", default=None, help="sidecar TOML (default: the paper's)")
    design.add_argument(
        "--controller",
        default="pd",
        help="the controller whose run is constrained: 'pd', the sidecar's PD, or on S5 "
        "'vehicle feedback', 'corrected command' or 'corrected + vehicle feedback' (the "
        "command re-planned for each design; default: %(default)s)",
    )
    design.add_argument(
        "--variables",
        nargs="+",
        default=[],
        help="design variables: tubes, LINK.outer_diameter, LINK.wall, LINK.density, "
        "LINK.youngs_modulus, LINK.joint_stiffness, density, youngs_modulus, "
        "control.bandwidth; on the suspension (S5) also vehicle.suspension.frequency_x "
        "(_y, _z), vehicle.suspension.wheelbase, vehicle.suspension.track (default: tubes, "
        "every flexible link's diameter and wall)",
    )
    design.add_argument(
        "--starts",
        type=_positive_count,
        default=1,
        help="optimiser starts, the spec's values then seeded random ones, on a process "
        "pool (default: %(default)s)",
    )
    design.add_argument(
        "--no-design-rule",
        action="store_true",
        help="skip the design rule's lightest tubes (lowest frequency >= 3 x the control "
        "bandwidth), design.json's design_rule_mass_kg (default: computed, one more "
        "optimisation)",
    )
    design.add_argument("--out", required=True, help="output folder (default: none, required)")
    design.add_argument(
        "--quiet", action="store_true", help="no progress output (default: progress on stderr)"
    )
    design.set_defaults(func=_cmd_design)

    calibrate = sub.add_parser(
        "calibrate",
        help="recompute the three calibrations and write them as calibration files",
    )
    calibrate.add_argument("--spec", default=None, help="sidecar TOML (default: the paper's)")
    calibrate.add_argument(
        "--out",
        default="flexmm-calibration",
        help="folder for design_rule.toml, reported_errors.toml and corner_geometry.toml, "
        "which 'flexmm run --calibration FILE' reads (default: %(default)s)",
    )
    calibrate.add_argument(
        "--quiet", action="store_true", help="no progress output (default: progress on stderr)"
    )
    calibrate.set_defaults(func=_cmd_calibrate)
    return parser


#: Exit codes of `main`.
EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT, EXIT_NUMERICAL, EXIT_INTERRUPTED = 0, 1, 2, 3, 130


def _numerical() -> tuple[type[BaseException], ...]:
    """Numerical failures that are not flexmm's own DivergenceError (a singular matrix met
    outside the integrator, an overflow): a computation failed, the input may well be
    valid."""
    import numpy as np

    return (DivergenceError, np.linalg.LinAlgError, FloatingPointError, OverflowError)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    if issubclass(category, FlexmmWarning):
        print(f"flexmm: warning: {message}", file=sys.stderr)
    else:
        sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


def _arguments(argv: list[str] | None) -> list[str]:
    """The arguments with ``--debug`` moved first, so that it may follow the subcommand."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--debug" not in argv:
        return argv
    return ["--debug", *(a for a in argv if a != "--debug")]


def _interrupt_again(hook):
    """``sys.unraisablehook`` for the run: a Ctrl-C that lands in a finaliser or a weakref
    callback (run by the garbage collector at any moment) cannot propagate there; Python
    would print "Exception ignored ... KeyboardInterrupt" and go on. It is delivered again
    instead, from a thread, once the callback has returned (delivered from here, it would be
    raised inside this hook), so that the interrupt reaches `main` where it is answered."""

    def handle(unraisable) -> None:
        if unraisable.exc_type is not None and issubclass(unraisable.exc_type, KeyboardInterrupt):
            later = threading.Timer(0.01, _thread.interrupt_main)  # after this hook returns
            later.daemon = True
            later.start()
            return
        hook(unraisable)

    return handle


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (see the module docstring). Ctrl-C at
    any moment, the heavy imports included, ends with "flexmm: interrupted" and 130."""
    previous = sys.unraisablehook
    sys.unraisablehook = _interrupt_again(previous)
    try:
        return _main(argv)
    except KeyboardInterrupt:
        if "--debug" in (sys.argv[1:] if argv is None else argv):
            raise
        print("flexmm: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        sys.unraisablehook = previous


def _main(argv: list[str] | None) -> int:
    args = _parser().parse_args(_arguments(argv))
    numerical = _numerical()
    with warnings.catch_warnings():
        warnings.showwarning = _show_warning
        try:
            try:
                return args.func(args)
            except Exception as exc:
                if _caused_by_interrupt(exc):  # `main` answers it
                    raise KeyboardInterrupt from exc
                raise
        except ValidityError as exc:
            if args.debug:
                raise
            print(f"flexmm: not a result: {exc}", file=sys.stderr)
            return EXIT_NUMERICAL
        except numerical as exc:
            if args.debug:
                raise
            print(f"flexmm: numerical failure: {exc}", file=sys.stderr)
            return EXIT_NUMERICAL
        except (FlexmmError, ValueError, OSError) as exc:
            if args.debug:
                raise
            print(f"flexmm: error: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
        except MemoryError:
            if args.debug:
                raise
            print(
                "flexmm: numerical failure: out of memory (a smaller problem or a larger "
                "step may fit)",
                file=sys.stderr,
            )
            return EXIT_NUMERICAL
        except Exception as exc:  # KeyboardInterrupt is not one: `main` answers it
            if args.debug:
                raise
            print(
                f"flexmm: internal error: {type(exc).__name__}: {exc} (this is a bug in flexmm; "
                "run again with --debug for the traceback and report it)",
                file=sys.stderr,
            )
            return EXIT_INTERNAL


def _caused_by_interrupt(error: BaseException) -> bool:
    """Whether a Ctrl-C is among the causes of ``error``: an extension module whose
    initialisation it cut short raises ``ImportError: initialization failed`` from it
    (pybind11's, e.g. scipy.optimize's HiGHS during the heavy imports)."""
    seen: set[int] = set()
    cause: BaseException | None = error
    while cause is not None and id(cause) not in seen:
        if isinstance(cause, KeyboardInterrupt):
            return True
        seen.add(id(cause))
        cause = cause.__cause__ or cause.__context__
    return False


def run() -> None:
    """The ``flexmm`` program: `main`, then exit with its code. After an interrupt the
    process ends at once (``os._exit``): its output is already written or removed, and a
    second Ctrl-C during the interpreter's shutdown would otherwise print a traceback and
    end the process by the signal instead of with 130."""
    code = main()
    if code == EXIT_INTERRUPTED:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":  # pragma: no cover
    run()

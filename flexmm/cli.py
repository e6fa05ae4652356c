"""Command line: a thin layer over the public API.

    flexmm paper [--out DIR] [--json]       the paper's cases, comparison table, figures
    flexmm run CASE [--out DIR] [--spec FILE] [--model URDF] [--reference]
    flexmm cases                            list the cases

Exit codes: 0 success, 2 bad input, 3 numerical failure. Errors go to stderr without a
traceback unless ``--debug``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

from flexmm.errors import DivergenceError, FlexmmError
from flexmm.model.paper_arm import paper_spec_path
from flexmm.model.spec import load_spec

__all__ = ["main"]


def _format_table(rows) -> str:
    header = ("case", "quantity", "unit", "paper", "flexmm")
    lines = [
        (r.case, r.quantity, r.unit, "—" if r.paper is None else f"{r.paper:g}", f"{r.flexmm:.4g}")
        for r in rows
    ]
    widths = [max(len(h), *(len(line[i]) for line in lines)) for i, h in enumerate(header)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    out = [fmt.format(*header), fmt.format(*("-" * w for w in widths))]
    out += [fmt.format(*line) for line in lines]
    return "\n".join(out)


def _load(spec_path: str | None, model: str | None):
    spec = load_spec(spec_path or paper_spec_path())
    if model is not None:
        urdf = Path(model).resolve()
        spec = dataclasses.replace(spec, model=dataclasses.replace(spec.model, urdf=urdf))
        from flexmm.model.spec import _urdf_names  # validates the new URDF file

        _urdf_names(urdf, str(spec.file))
    return spec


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


def _cmd_paper(args) -> int:
    from flexmm.dynamics.simulate import Progress
    from flexmm.scenarios import CASES, compare_with_paper, run_case

    spec = _load(args.spec, None)
    out = Path(args.out)
    results = {}
    for name in CASES:
        progress = None if args.quiet else Progress(f"{name}: {CASES[name].title[:20]}")
        results[name] = run_case(name, spec, step=args.step, progress=progress)
        results[name].save(out / name)
    rows = compare_with_paper(results)
    figures = _figures(results, out)
    if args.json:
        print(json.dumps([dataclasses.asdict(r) for r in rows], indent=2))
    else:
        print(_format_table(rows))
        print(f"\nresults and figures in {out}/: " + ", ".join(p.name for p in figures))
    return 0


def _cmd_run(args) -> int:
    from flexmm.dynamics.reference import simulate_reference
    from flexmm.dynamics.simulate import Progress, simulate
    from flexmm.dynamics.system import build_system
    from flexmm.scenarios import CASES, compare_with_paper

    spec = _load(args.spec, args.model)
    if args.case not in CASES:
        raise FlexmmError(f"unknown case '{args.case}' (known: {', '.join(CASES)})")
    case = CASES[args.case]
    system = build_system(
        spec, locked=case.locked, gravity=case.gravity, feedforward=case.feedforward
    )
    progress = None if args.quiet else Progress(f"{case.name} perturbation")
    results = {case.name: simulate(system, step=args.step, progress=progress, name=case.name)}
    if args.reference:
        progress = None if args.quiet else Progress(f"{case.name} nonlinear ABA")
        results[f"{case.name} ABA"] = simulate_reference(
            system, progress=progress, name=f"{case.name}-reference"
        )
    out = Path(args.out)
    for label, result in results.items():
        result.save(out / label.replace(" ", "_"))
    figures = _figures(results, out)
    print(_format_table(compare_with_paper({case.name: results[case.name]})))
    if args.reference:
        ref = results[f"{case.name} ABA"]
        print(
            f"\nnonlinear ABA reference: max tip error {1e3 * ref.max_tip_error:.4g} mm, "
            "peak torques " + ", ".join(f"{t:.4g}" for t in ref.peak_joint_torque) + " N·m"
        )
    print(f"\nresults and figures in {out}/: " + ", ".join(p.name for p in figures))
    return 0


def _cmd_cases(args) -> int:
    from flexmm.scenarios import CASES

    for case in CASES.values():
        print(f"{case.name:<5} {case.title}")
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="flexmm",
        description="Dynamics of mobile manipulators with flexible links and suspension.",
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", required=True)

    paper = sub.add_parser("paper", help="run the paper's cases and compare with its results")
    paper.add_argument("--out", default="flexmm-paper", help="output folder (default: %(default)s)")
    paper.add_argument("--json", action="store_true", help="print the comparison as JSON")
    paper.add_argument("--spec", default=None, help="sidecar TOML (default: the paper's robot)")
    paper.add_argument("--step", type=float, default=None, help="time step, s")
    paper.add_argument("--quiet", action="store_true", help="no progress output")
    paper.set_defaults(func=_cmd_paper)

    run = sub.add_parser("run", help="run one case, save results and figures")
    run.add_argument("case", help="case name, e.g. S1 (see 'flexmm cases')")
    run.add_argument("--out", default="flexmm-run", help="output folder (default: %(default)s)")
    run.add_argument("--spec", default=None, help="sidecar TOML (default: the paper's robot)")
    run.add_argument("--model", default=None, help="URDF replacing the spec's model.urdf")
    run.add_argument("--step", type=float, default=None, help="time step, s")
    run.add_argument(
        "--reference", action="store_true", help="also run the nonlinear rigid ABA reference"
    )
    run.add_argument("--quiet", action="store_true", help="no progress output")
    run.set_defaults(func=_cmd_run)

    cases = sub.add_parser("cases", help="list the cases")
    cases.set_defaults(func=_cmd_cases)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return args.func(args)
    except DivergenceError as exc:
        if args.debug:
            raise
        print(f"flexmm: numerical failure: {exc}", file=sys.stderr)
        return 3
    except (FlexmmError, ValueError, OSError) as exc:
        if args.debug:
            raise
        print(f"flexmm: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

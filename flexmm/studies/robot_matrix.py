"""The robot matrix: every serial arm of example-robot-data through ``flexmm init`` with
``--flexible all``, on the paper's vehicle (S5 with ``--html``) and on a fixed base (S4),
plus one robot on its own mobile base. `docs/robots.md` is its table::

    python -m flexmm.studies.robot_matrix --out docs/robots.md

Each row records what a new user would see: the exit code of ``flexmm run``, the largest
tip error (finite, or the run's error message), the lowest natural frequency of the
flexible arm (joints clamped, base locked, at pose B: the quantity of the paper's 30 Hz
rule) and the wall time of the run.
"""

from __future__ import annotations

import contextlib
import math
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

from flexmm.errors import FlexmmError

__all__ = [
    "MATRIX_ROBOTS",
    "MOBILE_BASE",
    "MatrixRow",
    "matrix_document",
    "matrix_markdown",
    "robot_matrix",
]

#: The serial arms of example-robot-data (issue 12's list).
MATRIX_ROBOTS = (
    "ur3",
    "ur5",
    "ur10",
    "panda",
    "kinova",
    "xarm7",
    "z1",
    "so100",
    "so101",
    "bravo7_no_ee",
    "talos_arm",
)
#: Work done in this process rather than a new one (reading a spec, frequencies): one row at
#: a time when rows run in threads.
_IN_PROCESS = threading.Lock()
#: A robot with its own mobile base, and its base link.
MOBILE_BASE = ("tiago_pro", "base_link")


@dataclass(frozen=True)
class MatrixRow:
    """One robot in one setup.

    Attributes:
        robot: example-robot-data name.
        setup: "vehicle" (S5 on the paper's vehicle, with the 3D playback), "fixed" (S4 on
            a fixed base) or "own base" (S5 on the robot's own mobile base).
        case: the case run.
        exit_code: of ``flexmm run`` (0 success, 2 bad input, 3 numerical failure).
        max_tip_error_mm: largest tip error, mm (None when the run failed).
        lowest_hz: lowest natural frequency of the flexible arm, Hz (None without one).
        run_s: wall time of ``flexmm run``, s.
        flexible: the links init made flexible.
        message: the run's error message, or "".
        notes: what init said of its choices (links left rigid and why).
        warnings: the warnings init and the run gave (a first sidecar should give none).
    """

    robot: str
    setup: str
    case: str
    exit_code: int
    max_tip_error_mm: float | None
    lowest_hz: float | None
    run_s: float
    flexible: tuple[str, ...]
    message: str = ""
    notes: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()


def _run(argv: list[str]) -> tuple[int, str, float, tuple[str, ...], tuple[str, ...]]:
    """``flexmm ARGV`` in a new process, as a user runs it: (exit code, its last error
    line, wall time in s, the "note:" lines it printed, its warnings)."""
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "flexmm.cli", *argv], capture_output=True, text=True, check=False
    )
    seconds = time.perf_counter() - start
    lines = [line for line in done.stderr.splitlines() if line.startswith("flexmm: ")]
    failures = [line for line in lines if not line.startswith("flexmm: warning")]
    notes = tuple(
        line.strip().removeprefix("note: ")
        for line in done.stdout.splitlines()
        if line.strip().startswith("note: ")
    )
    warned = tuple(line for line in lines if line.startswith("flexmm: warning"))
    return done.returncode, (failures or [""])[-1], seconds, notes, warned


def matrix_row(robot: str, setup: str, folder: Path, vehicle_link: str | None = None) -> MatrixRow:
    """Run ``robot`` in ``setup`` in ``folder`` as a user would from the command line:
    ``flexmm init`` then ``flexmm run``."""
    from flexmm.model.spec import load_spec
    from flexmm.results import load_result
    from flexmm.studies.cases import lowest_frequency

    folder.mkdir(parents=True, exist_ok=True)
    name = f"{robot}-{setup.replace(' ', '_')}"
    sidecar = folder / f"{name}.toml"
    case = "S4" if setup == "fixed" else "S5"
    init = ["init", robot, "--flexible", "all", "--out", str(sidecar), "--force"]
    if setup == "fixed":
        init.append("--fixed-base")
    if vehicle_link is not None:
        init += ["--vehicle-link", vehicle_link]
    code, message, _, notes, init_warnings = _run(init)
    if code != 0:
        return MatrixRow(robot, setup, case, code, None, None, 0.0, (), f"init: {message}")
    with _IN_PROCESS:
        spec = load_spec(sidecar)
    flexible = tuple(f.link for f in spec.flexible)
    out = folder / name
    argv = ["run", case, "--spec", str(sidecar), "--out", str(out), "--quiet"]
    if setup != "fixed":
        argv.append("--html")
    code, message, seconds, _, run_warnings = _run(argv)
    tip = None
    if code == 0:
        with _IN_PROCESS:
            tip = 1e3 * float(load_result(out / case).max_tip_error)
    lowest = None
    if flexible:
        # in this process: one at a time (warnings filters and BLAS are process-wide)
        with _IN_PROCESS, contextlib.suppress(FlexmmError):
            lowest = lowest_frequency(spec)
    return MatrixRow(
        robot,
        setup,
        case,
        code,
        tip,
        lowest,
        seconds,
        flexible,
        message,
        notes,
        init_warnings + run_warnings,
    )


def robot_matrix(
    folder: Path,
    robots: Iterable[str] = MATRIX_ROBOTS,
    *,
    mobile_base: tuple[str, str] | None = MOBILE_BASE,
    progress: Callable[[MatrixRow], None] | None = None,
    workers: int = 1,
) -> tuple[MatrixRow, ...]:
    """Every robot on the vehicle and on a fixed base, then the mobile base robot, in that
    order. ``workers``: rows run at once (each is its own processes; more than one makes
    the run times of a row longer than alone, so `docs/robots.md` is measured with 1)."""
    jobs: list[tuple[str, str, str | None]] = [
        (robot, setup, None) for robot in robots for setup in ("vehicle", "fixed")
    ]
    if mobile_base is not None:
        jobs.append((mobile_base[0], "own base", mobile_base[1]))

    def run(job: tuple[str, str, str | None]) -> MatrixRow:
        row = matrix_row(job[0], job[1], Path(folder), job[2])
        if progress is not None:
            progress(row)
        return row

    if workers <= 1:
        return tuple(run(job) for job in jobs)
    from concurrent.futures import ThreadPoolExecutor  # threads wait on the processes

    with ThreadPoolExecutor(max_workers=workers) as pool:
        return tuple(pool.map(run, jobs))


def _number(value: float | None, fmt: str) -> str:
    return "—" if value is None or not math.isfinite(value) else format(value, fmt)


def matrix_markdown(rows: Iterable[MatrixRow]) -> str:
    """The matrix as a Markdown table."""
    lines = [
        "| robot | setup | case | exit | max tip error (mm) | lowest frequency (Hz) "
        "| run (s) | flexible links | message |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        lines.append(
            f"| {row.robot} | {row.setup} | {row.case} | {row.exit_code} "
            f"| {_number(row.max_tip_error_mm, '.4g')} | {_number(row.lowest_hz, '.3g')} "
            f"| {row.run_s:.1f} | {', '.join(row.flexible) or 'none'} "
            f"| {row.message.replace('|', '/')} |"
        )
    return "\n".join(lines) + "\n"


def matrix_document(rows: Iterable[MatrixRow], machine: str) -> str:
    """`docs/robots.md`: the table, what was run, and init's notes per robot."""
    rows = tuple(rows)
    lines = [
        "# Robots",
        "",
        "Every serial arm of example-robot-data, and one robot on its own mobile base, as a",
        "new user runs them:",
        "",
        "```bash",
        "flexmm init ROBOT --flexible all --out ROBOT.toml && "
        "flexmm run S5 --spec ROBOT.toml --html",
        "flexmm init ROBOT --flexible all --fixed-base --out ROBOT.toml && "
        "flexmm run S4 --spec ROBOT.toml",
        f"flexmm init {MOBILE_BASE[0]} --vehicle-link {MOBILE_BASE[1]} --flexible all "
        f"--out {MOBILE_BASE[0]}.toml && flexmm run S5 --spec {MOBILE_BASE[0]}.toml --html",
        "```",
        "",
        "The rules `flexmm init` follows (arm joints, held joints, tip, poses, tubes, vehicle)",
        "are in `flexmm/model/sidecar_init.py`'s docstring. \"vehicle\": S5 on the paper's",
        'vehicle and suspension targets; "fixed": S4 on a fixed base; "own base": S5 on',
        "the robot's own base, on springs at its wheels. The lowest frequency is the flexible",
        "arm's, joints clamped, base locked, at pose B (the quantity of the paper's 30 Hz rule).",
        "Run time: `flexmm run` as a new process, wall clock, including its start and the",
        "playback page. Tip errors are the perturbation model's with aluminium tubes sized by",
        "init's rule, not the robots' real links: they compare arms with each other, they do",
        "not predict a real UR5 or Panda.",
        "",
        machine,
        "",
        matrix_markdown(rows),
        "## Links init left rigid, and why",
        "",
    ]
    seen = set()
    for row in rows:
        if row.robot in seen or not row.notes:
            continue
        seen.add(row.robot)
        lines.append(f"* **{row.robot}**")
        lines += [f"  * {note}" for note in row.notes]
    return "\n".join(lines) + "\n"


def _main(argv: list[str]) -> int:
    import argparse
    import os
    import platform
    import tempfile

    from flexmm.io import write_file_atomically

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=None, help="Markdown file (default: stdout)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as folder:
        rows = robot_matrix(
            Path(folder),
            progress=lambda r: print(
                f"{r.robot:>14} {r.setup:<9} exit {r.exit_code} {r.run_s:5.1f} s", file=sys.stderr
            ),
        )
    machine = (
        f"Measured by `python -m flexmm.studies.robot_matrix --out docs/robots.md` on "
        f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}."
    )
    text = matrix_document(rows, machine)
    if args.out is None:
        print(text)
    else:
        write_file_atomically(args.out, lambda handle: handle.write(text.encode()))
    return 0 if all(r.exit_code == 0 for r in rows) else 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(_main(sys.argv[1:]))

"""Instructions a simulate run executes, counted by valgrind's callgrind: the same count
every run whatever else the machine is doing, where wall and CPU times on these shared
2-core machines move by 1.5x within minutes. With ``--against`` it counts another source
tree (e.g. a git worktree of the last stop, built with ``python setup.py build_ext
--inplace``) the same way and prints the ratio, measured in this one run.

    python benchmarks/bench_instructions.py --case S5 --runs 4
    python benchmarks/bench_instructions.py --case 24x40 --runs 2 --against /tmp/old

Cases: a paper case (S1 ... S5), ``spin`` (the spin-up beam of bench_vs_exudyn.py: 8
elements, 4 modes, 2.5 ms) or ``MxE`` (S5, reported_errors calibration, M modes and E
elements a link, as bench_performance.py's scaling). Each tree is counted by two processes
at once: one that builds the system and simulates it once (imports, build, warm-up), one
that does the same and then ``--runs`` more; their difference over ``--runs`` is one run's
count. Counting slows a run ~50x (S5: ~80 s a tree). Not a timed test: it prints.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

_HERE = Path(__file__).resolve().parent
_TREE = _HERE.parent

# run in the tree under test (its flexmm and its compiled modules first on sys.path)
_DRIVER = """
import os, sys
os.environ["OPENBLAS_NUM_THREADS"] = "1"
sys.path.insert(0, os.getcwd())
import dataclasses
case, runs = sys.argv[1], int(sys.argv[2])
from flexmm.dynamics.simulate import simulate
if case == "spin":
    import pathlib, tempfile
    from flexmm.studies.spin_up import spin_up_system
    system = spin_up_system(pathlib.Path(tempfile.mkdtemp()), 8, 4, 2.5e-3)
elif "x" in case:
    from flexmm.control.system import build_system
    from flexmm.dynamics.system import SystemOptions
    from flexmm.model.paper_arm import paper_spec_path
    from flexmm.model.spec import load_spec
    from flexmm.studies.cases import calibrated_spec
    modes, elements = map(int, case.split("x"))
    spec = calibrated_spec(load_spec(paper_spec_path()), "reported_errors")
    links = tuple(
        dataclasses.replace(f, normal_modes=modes, elements=elements) for f in spec.flexible
    )
    system = build_system(
        dataclasses.replace(spec, flexible=links), SystemOptions(locked=False, flexible=True)
    )
else:
    from flexmm.studies.cases import case_system
    system = case_system(case)
simulate(system)
for _ in range(runs):
    simulate(system)
"""


# one string hash seed for every counted process: with random seeds (Python's default) the
# same tree's count moved by 2 % between runs (461.1 and 470.3 M for S5)
_COUNTED_ENVIRONMENT = {**os.environ, "PYTHONHASHSEED": "0"}


def _summary(path: Path) -> int:
    """The total instruction count callgrind wrote into ``path``."""
    for line in path.read_text().splitlines():
        if line.startswith(("summary:", "totals:")):
            return int(line.split()[1])
    raise RuntimeError(f"{path}: no 'summary:' line (did valgrind finish?)")


def count(tree: Path, case: str, runs: int, folder: Path, tag: str) -> float:
    """Instructions of one simulate run of ``case`` with the flexmm of ``tree``."""
    driver = folder / "driver.py"
    driver.write_text(_DRIVER)
    processes, outputs = [], []
    for extra in (0, runs):
        out = folder / f"callgrind.{tag}.{extra}"
        outputs.append(out)
        command = [
            "valgrind",
            "--tool=callgrind",
            f"--callgrind-out-file={out}",
            "-q",
            sys.executable,
            str(driver),
            case,
            str(extra),
        ]
        processes.append(
            subprocess.Popen(
                command,
                cwd=tree,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
                text=True,
                env=_COUNTED_ENVIRONMENT,
            )
        )
    for process in processes:
        _, err = process.communicate()
        if process.returncode:
            raise RuntimeError(f"{tree}: the counted run failed:\n{err[-2000:]}")
    base, more = (_summary(out) for out in outputs)
    return (more - base) / runs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--case", default="S5", help="S1-S5, spin or MxE (default S5)")
    parser.add_argument("--runs", type=int, default=4, help="counted runs (default 4)")
    parser.add_argument(
        "--against", type=Path, help="another source tree to count the same way (built)"
    )
    args = parser.parse_args()
    if shutil.which("valgrind") is None:
        parser.error("valgrind is not on PATH (Debian: apt-get install valgrind)")
    if args.runs < 1:
        parser.error(f"--runs must be at least 1, got {args.runs}")
    trees = [_TREE] + ([args.against.resolve()] if args.against else [])
    for tree in trees:
        if not (tree / "flexmm" / "__init__.py").is_file():
            parser.error(f"{tree}: not a flexmm source tree (no flexmm/__init__.py)")
    counts = {}
    with tempfile.TemporaryDirectory() as folder:
        for i, tree in enumerate(trees):
            counts[tree] = count(tree, args.case, args.runs, Path(folder), str(i))
            print(
                f"{args.case}: {counts[tree] / 1e6:9.1f} M instructions a simulate run "
                f"({tree}, {args.runs} runs counted)",
                flush=True,
            )
    if args.against:
        ratio = counts[trees[1]] / counts[trees[0]]
        print(f"ratio {trees[1]} / {trees[0]}: {ratio:.3f} (above 1: this tree executes fewer)")


if __name__ == "__main__":
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    main()

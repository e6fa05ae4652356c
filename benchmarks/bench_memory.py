"""Peak memory and wall time of one long S5 run (the streaming engine keeps only a window of
term samples and a block of steps; the outputs are what grows with simulated time, and the
result takes them over without a copy). Run under /usr/bin/time -v for the peak resident set:

    /usr/bin/time -v python benchmarks/bench_memory.py --settle 597.5   # 10 simulated minutes
    /usr/bin/time -v python benchmarks/bench_memory.py --settle 27.5    # 30 s, for linearity

It also prints the peak after the imports and after building the system, and the size of
the result's arrays, the three parts of the peak that are not the engine's working set.

With ``--out FOLDER`` the run streams its outputs into that results folder as it goes
(``simulate(system, out=...)``) instead of holding them, and the peak is then independent
of simulated time:

    /usr/bin/time -v python benchmarks/bench_memory.py --settle 597.5 --out /tmp/s5-10min

Not a timed test: it prints.
"""

from __future__ import annotations

import os

# one BLAS thread: on a shared 2-core machine OpenBLAS's threads wait for each other (a
# 201 x 201 inverse took 0.1 s instead of 2 ms); set OPENBLAS_NUM_THREADS to override
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
import argparse
import dataclasses
import resource
import time

from flexmm.dynamics.simulate import simulate
from flexmm.model.paper_arm import paper_spec_path
from flexmm.model.spec import load_spec
from flexmm.studies.cases import case_system


def _peak_mb() -> float:
    """Peak resident set so far, MB (2**20 bytes; ru_maxrss is in kB on Linux)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


IMPORTED = _peak_mb()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--settle", type=float, default=597.5, help="settling time, s")
    parser.add_argument("--case", default="S5")
    parser.add_argument("--out", help="results folder to stream the outputs into")
    args = parser.parse_args()
    spec = load_spec(paper_spec_path())
    spec = dataclasses.replace(spec, motion=dataclasses.replace(spec.motion, settle=args.settle))
    start = time.perf_counter()
    system = case_system(args.case, spec)
    built = time.perf_counter()
    built_peak = _peak_mb()
    result = simulate(system, out=args.out)
    done = time.perf_counter()
    peak = _peak_mb()
    outputs = sum(array.nbytes for array in result.arrays().values()) / 2**20
    held = "on disk, memory-mapped" if args.out else "in memory"
    print(
        f"{args.case}, {system.t_end:g} s simulated, {len(result.t) - 1} steps: build "
        f"{built - start:.2f} s, simulate {done - built:.2f} s "
        f"(real-time factor {system.t_end / (done - built):.1f}), peak RSS {peak:.0f} MB, "
        f"max tip error {1e3 * result.tip_error.max():.2f} mm"
    )
    print(
        f"  peak RSS after the imports {IMPORTED:.0f} MB, after the build {built_peak:.0f} MB; "
        f"the result's arrays {outputs:.0f} MB ({held})"
    )


if __name__ == "__main__":
    main()

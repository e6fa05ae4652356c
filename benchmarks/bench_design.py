"""Time exact design gradients against central differences, in one process.

Plain script, not a test: ``python benchmarks/bench_design.py [repeats]``.

On S4 of the paper's robot with its six tube variables (each link's outer diameter and wall),
interleaved, median of the repeats:

* the run alone (`flexmm.design.evaluate` without derivatives: build the system, march);
* the run with the exact derivatives of its tip error and torques along all six variables;
* the central differences of the same outputs: 2 × 6 more runs (what a gradient costs
  without sensitivities, to a truncation error of order h², 1e-7 at the usual h).

Printed: the times and the ratios "exact gradient / run" and "central differences / exact
gradient".
"""

from __future__ import annotations

import statistics
import sys
import time

import flexmm
import flexmm.design as design


def main(repeats: int = 3) -> None:
    spec = flexmm.load_spec(flexmm.paper_spec_path())
    variables = design.design_variables(spec, ["tubes"])
    spec = design.prepared_spec(spec, variables)
    s4 = flexmm.SystemOptions(locked=True, flexible=True)

    def run_alone() -> None:
        design.evaluate(spec, s4, variables, derivatives=False)

    def exact() -> None:
        design.evaluate(spec, s4, variables)

    def differences() -> None:
        for v in variables:
            x = v.value(spec)
            for sign in (1.0, -1.0):
                design.evaluate(
                    v.apply(spec, x * (1 + sign * 1e-4)), s4, variables, derivatives=False
                )

    times: dict[str, list[float]] = {"run": [], "exact": [], "differences": []}
    run_alone()  # imports and caches warmed
    for _ in range(repeats):
        for name, function in (("run", run_alone), ("exact", exact), ("differences", differences)):
            start = time.perf_counter()
            function()
            times[name].append(time.perf_counter() - start)
    run, grad, fd = (statistics.median(times[k]) for k in ("run", "exact", "differences"))
    print(f"S4, {len(variables)} tube variables, median of {repeats} interleaved repeats")
    print(f"  run alone                          {run:7.3f} s")
    print(f"  run + exact gradient (6 variables)  {grad:7.3f} s   {grad / run:5.2f} x the run")
    print(
        f"  central differences (12 more runs)  {fd:7.3f} s   {fd / grad:5.2f} x the exact gradient"
    )


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 3)

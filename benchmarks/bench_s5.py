"""S5 (23 coordinates, 2.5 s manoeuvre + 0.5 s settling): wall time of the perturbation
method, its real-time factor, and its ratio to the nonlinear rigid ABA reference of the same
manoeuvre, measured in one run on this machine. Not a timed test: it prints.

    python benchmarks/bench_s5.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import time

from flexmm.dynamics.reference import simulate_reference
from flexmm.dynamics.simulate import simulate
from flexmm.dynamics.system import build_system
from flexmm.model.paper_arm import paper_spec_path
from flexmm.model.spec import load_spec
from flexmm.scenarios import calibrated_spec


def _median_time(function, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    spec = load_spec(paper_spec_path())
    flexible = calibrated_spec(spec, "reported_errors")
    start = time.perf_counter()
    s5 = build_system(flexible, locked=False, flexible=True)
    build = time.perf_counter() - start
    rigid = build_system(spec, locked=False)
    simulated = s5.t_end
    t_s5 = _median_time(lambda: simulate(s5), args.repeats)
    t_rigid = _median_time(lambda: simulate(rigid), args.repeats)
    t_aba = _median_time(lambda: simulate_reference(rigid, step=5e-4), args.repeats)
    print(
        f"S5: {s5.perturbation.size} coordinates, {simulated:.2f} s simulated, step "
        f"{s5.spec.simulation.step * 1e3:.3g} ms, median of {args.repeats}"
    )
    print(f"  build (FE, Craig-Bampton, suspension design)  {build:8.3f} s")
    print(
        f"  S5 perturbation method                        {t_s5:8.3f} s   "
        f"real-time factor {simulated / t_s5:6.2f}"
    )
    print(
        f"  S5R perturbation method (rigid links, 9 DOF)  {t_rigid:8.3f} s   "
        f"real-time factor {simulated / t_rigid:6.2f}"
    )
    print(
        f"  S5R nonlinear ABA + RK4 (0.5 ms)               {t_aba:8.3f} s   "
        f"real-time factor {simulated / t_aba:6.2f}"
    )
    print(f"  ratio S5 perturbation / ABA reference          {t_s5 / t_aba:8.3f}")


if __name__ == "__main__":
    main()

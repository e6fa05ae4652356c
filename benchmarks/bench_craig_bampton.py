"""Time the Craig-Bampton reduction of a straight link against its element count.

Plain script, not a test: ``python benchmarks/bench_craig_bampton.py [repeats]``.

Each row builds the paper's tube link (OD 0.2 m, ID 0.196 m, 0.75 m, aluminium) with n
Timoshenko elements, then times `craig_bampton` with both ends as boundary nodes and 10
fixed-interface modes.  The timed part includes assembly of K and M (the body caches them,
so every repeat reduces a freshly built body).  Reported: the median of the repeats, the ratio
to the previous size, and the first fixed-interface frequency as a sanity check.
Target: the 10 000-element link (60 006 DOFs) reduces in well under 2 s on 2 cores.
"""

from __future__ import annotations

import statistics
import sys
import time

from flexmm.fem import Material, circular_tube, craig_bampton, straight_link

ELEMENT_COUNTS = (10, 100, 1_000, 10_000)
N_MODES = 10


def main(repeats: int = 5) -> None:
    material = Material.from_poisson_ratio(69e9, 0.33, 2700.0, "aluminium 6061")
    tube = circular_tube(0.2, 0.196, material.poisson_ratio)
    print(f"Craig-Bampton, {N_MODES} modes, boundary = both ends; median of {repeats} runs")
    header = ("elements", "DOFs", "build [s]", "reduce [s]", "ratio", "f1 [Hz]")
    widths = (9, 7, 10, 11, 7, 10)
    print(" ".join(f"{title:>{width}}" for title, width in zip(header, widths, strict=True)))
    previous = None
    for n_elements in ELEMENT_COUNTS:
        build_times, reduce_times = [], []
        for _ in range(repeats):
            start = time.perf_counter()
            body = straight_link((0.0, 0.0, 0.0), (0.75, 0.0, 0.0), n_elements, tube, material)
            built = time.perf_counter()
            reduced = craig_bampton(body, ["start", "end"], N_MODES)
            done = time.perf_counter()
            build_times.append(built - start)
            reduce_times.append(done - built)
        build, reduce = statistics.median(build_times), statistics.median(reduce_times)
        ratio = "" if previous is None else f"{reduce / previous:7.1f}"
        first = reduced.fixed_interface_frequencies_hz[0]
        print(
            f"{n_elements:9d} {body.n_dof:7d} {build:10.4f} {reduce:11.4f} {ratio:>7} {first:10.2f}"
        )
        previous = reduce


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5)

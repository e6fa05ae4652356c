"""Performance of flexmm on this machine, all measured in one run (ratios are what count:
these machines are noisy). Not a timed test: it prints.

    python benchmarks/bench_performance.py [--repeats 5] [--sweep 100]

1. S5 (31 coordinates; 2.5 s manoeuvre + 0.5 s settling) wall time, median of repeats, and
   real-time factor; the nonlinear ABA rigid reference of the same manoeuvre and the ratio.
2. Cost split of one S5 run (streaming engine): the terms at the term samples and their
   spline window by window, the compiled Newmark march against the NumPy reference march
   (every step's E inverted), the outputs; against the whole-history engine it replaced
   (every step's terms held at once, then one batched solve).
3. Scaling: wall time vs total coordinates (1, 10, 24 and 60 modes with 10-80 elements a
   link: 23 to ~200 coordinates), real-time factors and the fitted exponent.
4. A sweep of S5 variants (suspension stiffness) on the default process pool.
5. Nonlinear terms: S5 with the nonlinear suspension at its linear limit (the Newton-
   iterated march) against the batched linear march; case S5L (a wheel lifts); S5 with the
   vehicle feedback through the IMU model (12 sensor states) against the ideal feedback.
(Craig-Bampton reduction time vs FE size: benchmarks/bench_craig_bampton.py.)
"""

from __future__ import annotations

import os

# one BLAS thread: on a shared 2-core machine OpenBLAS's threads wait for each other (a
# 201 x 201 inverse took 0.1 s instead of 2 ms); set OPENBLAS_NUM_THREADS to override
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
import argparse
import dataclasses
import statistics
import time

import numpy as np

from flexmm.control.system import build_system
from flexmm.dynamics.integrator import integrate_history
from flexmm.dynamics.reference import simulate_reference
from flexmm.dynamics.simulate import simulate, term_history
from flexmm.dynamics.streaming import TermStream, march
from flexmm.dynamics.system import SystemOptions
from flexmm.model.paper_arm import paper_spec_path
from flexmm.model.spec import load_spec
from flexmm.studies.cases import calibrated_spec, case_system
from flexmm.studies.sweep import Variant, run_sweep


def _median(function, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def _with_modes(spec, modes, elements):
    links = tuple(
        dataclasses.replace(f, normal_modes=modes, elements=elements) for f in spec.flexible
    )
    return dataclasses.replace(spec, flexible=links)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--sweep", type=int, default=100, help="variants in the sweep (0: none)")
    args = parser.parse_args()
    spec = load_spec(paper_spec_path())

    s5 = case_system("S5")
    simulated = s5.t_end
    simulate(s5)  # warm-up
    build = _median(lambda: case_system("S5"), args.repeats)
    t_s5 = _median(lambda: simulate(s5), args.repeats)
    rigid = build_system(spec, SystemOptions(locked=False))
    t_aba = _median(lambda: simulate_reference(rigid, step=5e-4), max(1, args.repeats // 2))
    print(
        f"1. S5, {s5.perturbation.size} coordinates, {simulated:.2f} s simulated, step "
        f"{s5.spec.simulation.step * 1e3:g} ms, median of {args.repeats}"
    )
    print(f"   build (FE, Craig-Bampton, suspension, vehicle path)  {build:7.3f} s")
    print(
        f"   simulate                                             {t_s5:7.3f} s   "
        f"real-time factor {simulated / t_s5:5.1f}"
    )
    print(
        f"   build + simulate                                     {build + t_s5:7.3f} s   "
        f"real-time factor {simulated / (build + t_s5):5.1f}"
    )
    print(
        f"   nonlinear ABA rigid reference (RK4, 0.5 ms)          {t_aba:7.3f} s   "
        f"real-time factor {simulated / t_aba:5.1f}"
    )
    print(f"   ratio ABA / S5 simulate                              {t_aba / t_s5:7.1f}")

    step = s5.spec.simulation.step
    times = np.arange(round(simulated / step) + 1) * step
    x0 = np.zeros(s5.perturbation.size)

    def stream():
        return TermStream(
            s5.perturbation.history,
            times,
            s5.spec.simulation.term_step,
            s5.trajectory.duration,
        )

    blocks = list(stream().blocks())
    t_terms = _median(lambda: list(stream().blocks()), args.repeats)
    t_march = _median(lambda: march(iter(blocks), x0, x0, lambda block: None, step), args.repeats)
    t_direct = _median(
        lambda: march(iter(blocks), x0, x0, lambda block: None, step, solver="direct"),
        args.repeats,
    )

    def whole():
        history = term_history(s5, times, step)
        integrate_history(history, x0, x0)

    t_whole = _median(whole, args.repeats)
    print(f"2. cost split of one S5 run ({len(times) - 1} steps, streaming engine)")
    print(
        f"   terms every {1e3 * s5.spec.simulation.term_step:g} ms and their spline, window "
        f"by window  {t_terms:7.3f} s"
    )
    print(f"   Newmark march (compiled, E inverted a term interval) {t_march:7.3f} s")
    print(f"   Newmark march (NumPy, E_k inverted every step)       {t_direct:7.3f} s")
    print(f"   ratio NumPy / compiled march                         {t_direct / t_march:7.1f}")
    print(
        f"   outputs (forward kinematics, torques, result)        "
        f"{max(t_s5 - t_terms - t_march, 0.0):7.3f} s"
    )
    print(f"   terms + march, streaming                             {t_terms + t_march:7.3f} s")
    print(f"   terms + solve, whole-history engine (before)         {t_whole:7.3f} s")
    print(
        f"   ratio whole-history / streaming                      "
        f"{t_whole / (t_terms + t_march):7.2f}"
    )

    print("3. scaling with the number of coordinates (S5, reported_errors)")
    sizes, walls = [], []
    for modes, elements in ((1, 10), (10, 20), (24, 40), (60, 80)):
        trial = _with_modes(calibrated_spec(spec, "reported_errors"), modes, elements)
        system = build_system(trial, SystemOptions(locked=False, flexible=True))
        simulate(system)
        wall = _median(lambda s=system: simulate(s), max(1, args.repeats // 2))
        sizes.append(system.perturbation.size)
        walls.append(wall)
        print(
            f"   {system.perturbation.size:4d} coordinates ({modes:2d} modes, {elements:2d} "
            f"elements a link)  {wall:7.3f} s   real-time factor {simulated / wall:6.2f}"
        )
    slope = np.polyfit(np.log(sizes), np.log(walls), 1)[0]
    print(f"   fitted exponent: wall time ∝ n^{slope:.2f}")

    if args.sweep:
        variants = [
            Variant(f"fz{i:03d}", {"suspension.frequency_z": 1.3 + 0.4 * i / args.sweep})
            for i in range(args.sweep)
        ]
        start = time.perf_counter()
        outcomes = run_sweep(spec, variants, case="S5", progress=True)
        wall = time.perf_counter() - start
        failed = sum(o.result is None for o in outcomes)
        print(
            f"4. sweep of {args.sweep} S5 variants (frequency_z 1.3-1.7 Hz), default "
            f"process pool: {wall:.1f} s, {failed} failed"
        )

    _nonlinear_and_sensors(spec, args.repeats)


def _nonlinear_and_sensors(spec, repeats: int) -> None:
    from flexmm.control.vehicle_feedback import VehicleFeedbackPD
    from flexmm.dynamics.system import close_loop
    from flexmm.model.corner_law import CornerLaw
    from flexmm.studies.control_variants import IMU_SENSOR

    base = calibrated_spec(spec, "reported_errors")
    linear = build_system(base, SystemOptions(locked=False, flexible=True))
    limit = dataclasses.replace(
        base,
        suspension=dataclasses.replace(base.suspension, nonlinear=CornerLaw(lift_off=False)),
    )
    newton = build_system(limit, SystemOptions(locked=False, flexible=True))
    t_linear = _median(lambda: simulate(linear), repeats)
    t_newton = _median(lambda: simulate(newton), repeats)
    t_s5l = _median(lambda: simulate(case_system("S5L")), max(1, repeats // 2))
    print("5. nonlinear terms and sensor states (S5, reported_errors)")
    print(f"   batched linear march                                 {t_linear:7.3f} s")
    print(f"   Newton-iterated march, nonlinear law at linear limit {t_newton:7.3f} s")
    print(f"   ratio Newton / batched                               {t_newton / t_linear:7.1f}")
    print(f"   S5L (a wheel lifts, exact geometry)                  {t_s5l:7.3f} s")
    ideal = close_loop(linear.plant, VehicleFeedbackPD.factory())
    imu = close_loop(linear.plant, VehicleFeedbackPD.factory(sensor=IMU_SENSOR))
    t_ideal = _median(lambda: simulate(ideal), repeats)
    t_imu = _median(lambda: simulate(imu, step=5e-4), repeats)
    print(f"   vehicle feedback, ideal sensor (2 ms step)           {t_ideal:7.3f} s")
    print(f"   vehicle feedback, IMU model (+12 states, 0.5 ms)     {t_imu:7.3f} s")
    print(f"   ratio IMU / ideal                                    {t_imu / t_ideal:7.1f}")


if __name__ == "__main__":
    main()

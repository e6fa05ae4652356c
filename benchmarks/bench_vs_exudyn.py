"""flexmm against Exudyn on the classic spin-up beam, both in this process. Not a timed
test: it prints the difference of the two tip-deflection histories, both wall times and
their ratio (``pip install -e .[bench]`` brings Exudyn).

    python benchmarks/bench_vs_exudyn.py [--elements 8] [--modes 4] [--step 2.5e-3] [--repeats 3]

Each code's first run (its build and a simulation) is timed, then ``--repeats`` warm
simulations of each, the two codes in turn, whose ratios are taken pair by pair.

The problem (Kane, Ryan & Banerjee 1987; Wu & Haug 1988): a uniform beam, L = 8 m,
EI = 566.7 N m², EA = 5.03e6 N, ρA = 0.2019 kg/m, clamped to a hub of zero radius in the
horizontal plane (no gravity) whose angle follows the spin-up

    θ(t) = Ω_s/T_s (t²/2 + (T_s/2π)² (cos(2πt/T_s) − 1)),   t ≤ T_s,
    θ(t) = Ω_s (t − T_s/2),                                  t > T_s,

T_s = 15 s, Ω_s = 4 rad/s, simulated 30 s. Output: the tip's deflection transverse to the
rotating beam axis, −sin θ x + cos θ y.

* flexmm: the perturbation equations about the prescribed rigid spin (the hub joint driven
  kinematically), the beam an FE body of ``--elements`` 3D Euler-Bernoulli elements reduced
  by Craig-Bampton to its tip interface and ``--modes`` fixed-interface modes, the axial
  load of the spin in K′ (geometric stiffening); Newmark average acceleration, ``--step``.
* Exudyn: ``--elements`` geometrically exact 2D ANCF cable elements (ObjectANCFCable2D,
  fully nonlinear), the root node clamped to the hub by prescribing its position and slope
  (cos θ, sin θ) (set before each step to the step's end value); implicit trapezoidal rule
  (generalized-α with ρ∞ = 1, i.e. Newmark average acceleration), the same step.

flexmm's section is a tube (inner radius half the outer) with these EI, EA and ρA
(R² + r² = 4 EI/EA, E = EA/A, ρ = ρA/A); torsion and out-of-plane bending are not excited.
"""

from __future__ import annotations

import os

# one BLAS thread: on a shared 2-core machine OpenBLAS's threads wait for each other (a
# 201 x 201 inverse took 0.1 s instead of 2 ms); set OPENBLAS_NUM_THREADS to override
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
import argparse
import math
import tempfile
import time
from pathlib import Path

import numpy as np

from flexmm.studies.spin_up import (
    EA,
    EI,
    LENGTH,
    OMEGA_S,
    RHO_A,
    T_END,
    T_S,
    spin,
    spin_up_system,
    tip_deflection,
)

ABSOLUTE_TOLERANCE = 1e-6  # N, Exudyn's Newton (below)


def timed(function, *args):
    """(function(*args), wall seconds)."""
    start = time.perf_counter()
    out = function(*args)
    return out, time.perf_counter() - start


def run_exudyn(elements: int, step: float):
    import exudyn as exu
    from exudyn.itemInterface import (
        CoordinateConstraint,
        MarkerNodeCoordinate,
        NodePoint2DSlope1,
        NodePointGround,
        ObjectANCFCable2D,
        SensorNode,
    )

    start = time.perf_counter()
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    size = LENGTH / elements
    nodes = [
        mbs.AddNode(NodePoint2DSlope1(referenceCoordinates=[i * size, 0.0, 1.0, 0.0]))
        for i in range(elements + 1)
    ]
    for i in range(elements):
        mbs.AddObject(
            ObjectANCFCable2D(
                nodeNumbers=[nodes[i], nodes[i + 1]],
                physicsLength=size,
                physicsMassPerLength=RHO_A,
                physicsBendingStiffness=EI,
                physicsAxialStiffness=EA,
            )
        )
    ground = mbs.AddNode(NodePointGround(referenceCoordinates=[0.0, 0.0, 0.0]))
    fixed = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=ground, coordinate=0))

    # the clamp: root position fixed, root slope (cos θ, sin θ) (displacements from the
    # reference (0, 0, 1, 0)); the slope's two offsets are set once a step, before it, to
    # their values at the time the step reaches (the time Exudyn passes the pre-step
    # function: with θ(t + h) instead the tip lags by Ω h L, 80 mm at 2.5 ms); an offset user
    # function would be called thousands of times a step by the numerical Jacobian
    slope = []
    for coordinate in range(4):
        marker = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=nodes[0], coordinate=coordinate))
        item = mbs.AddObject(CoordinateConstraint(markerNumbers=[fixed, marker], offset=0.0))
        if coordinate >= 2:
            slope.append(item)

    def pre_step(mbs, t):
        theta = float(spin(t)[0])
        mbs.SetObjectParameter(slope[0], "offset", math.cos(theta) - 1.0)
        mbs.SetObjectParameter(slope[1], "offset", math.sin(theta))
        return True

    mbs.SetPreStepUserFunction(pre_step)
    sensor = mbs.AddSensor(
        SensorNode(
            nodeNumber=nodes[-1],
            storeInternal=True,
            outputVariableType=exu.OutputVariableType.Position,
        )
    )
    mbs.Assemble()
    settings = exu.SimulationSettings()
    steps = round(T_END / step)
    settings.timeIntegration.numberOfSteps = steps
    settings.timeIntegration.endTime = T_END
    settings.timeIntegration.verboseMode = 0
    settings.timeIntegration.generalizedAlpha.spectralRadius = 1.0  # trapezoidal (Newmark ½, ¼)
    settings.timeIntegration.newton.useModifiedNewton = True
    # Newton's absolute residual tolerance: the default 1e-10 is below the round-off of
    # residuals of order EA = 5e6 N, so every step failed and was halved (~440 substeps a
    # step); 1e-6 (relative 1e-8 as by default) converges in a few iterations a step
    settings.timeIntegration.newton.absoluteTolerance = ABSOLUTE_TOLERANCE
    settings.solutionSettings.writeSolutionToFile = False
    settings.solutionSettings.sensorsWritePeriod = step
    built = time.perf_counter()
    mbs.SolveDynamic(settings)
    done = time.perf_counter()
    data = mbs.GetSensorStoredData(sensor)
    t, x, y = data[:, 0], data[:, 1], data[:, 2]
    theta = spin(t)[0]
    deflection = -np.sin(theta) * x + np.cos(theta) * y
    return t, deflection, built - start, done - built, 4 * (elements + 1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--elements", type=int, default=8)
    parser.add_argument("--modes", type=int, default=4)
    parser.add_argument("--step", type=float, default=2.5e-3)
    parser.add_argument(
        "--repeats",
        type=int,
        default=3,
        help="warm simulations of each code after its first, alternating (default 3)",
    )
    args = parser.parse_args()
    from flexmm.dynamics.simulate import simulate

    with tempfile.TemporaryDirectory() as folder:
        system, build_f = timed(spin_up_system, Path(folder), args.elements, args.modes, args.step)
        result, wall_f = timed(simulate, system)
        t_e, d_e, build_e, wall_e, n_e = run_exudyn(args.elements, args.step)
        # warm runs of the same systems, the two codes in turn (the machine's speed drifts:
        # a ratio per pair)
        warm_f, warm_e = [], []
        for _ in range(args.repeats):
            warm_f.append(timed(simulate, system)[1])
            warm_e.append(run_exudyn(args.elements, args.step)[3])
    t_f, d_f, n_f = result.t, tip_deflection(result), system.perturbation.size
    d_e_on_f = np.interp(t_f, t_e, d_e)
    difference = np.abs(d_f - d_e_on_f)
    peak = np.abs(d_e).max()
    print(
        f"spin-up beam (Kane, Ryan & Banerjee 1987): L = {LENGTH} m, T_s = {T_S} s, "
        f"Ω_s = {OMEGA_S} rad/s, {T_END} s simulated, step {1e3 * args.step:g} ms "
        f"({round(T_END / args.step)} steps)"
    )
    print(
        f"  flexmm: {args.elements} beam elements, {args.modes} modes, {n_f} coordinates "
        f"(linear perturbation, geometric stiffening)"
    )
    print(f"  Exudyn: {args.elements} ANCF cable elements, {n_e} coordinates (nonlinear)")
    print(
        f"  tip deflection: peak |Exudyn| {1e3 * peak:.2f} mm, max |flexmm − Exudyn| "
        f"{1e3 * difference.max():.3f} mm ({100 * difference.max() / peak:.2f} % of the peak), "
        f"at 15 s {1e3 * np.interp(T_S, t_f, d_f):.2f} vs {1e3 * np.interp(T_S, t_e, d_e):.2f} mm"
    )
    print(f"  flexmm   build {build_f:6.3f} s, simulate {wall_f:6.3f} s (first run)")
    print(f"  Exudyn   build {build_e:6.3f} s, simulate {wall_e:6.3f} s (first run)")
    print(
        f"  ratio Exudyn / flexmm, first runs: simulate {wall_e / wall_f:5.2f}, "
        f"build + simulate {(build_e + wall_e) / (build_f + wall_f):5.2f}"
    )
    if warm_f:
        pairs = np.array(warm_e) / np.array(warm_f)
        print(
            f"  warm runs ({args.repeats} pairs, alternating): flexmm simulate median "
            f"{np.median(warm_f):6.3f} s, Exudyn {np.median(warm_e):6.3f} s; ratio "
            f"Exudyn / flexmm median {np.median(pairs):5.2f} "
            f"(pairs {pairs.min():5.2f}-{pairs.max():5.2f})"
        )


if __name__ == "__main__":
    main()

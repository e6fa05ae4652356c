"""The control study (beyond the paper): how far control takes S5 (flexible links on the
rocking vehicle).

Each controller of `flexmm.studies.control_variants.CONTROLLERS` runs S5 of one calibration;
each row reports the maximum tip error, the peak joint torques against the actuators' limits,
and the closed loop's stability (frozen-time eigenvalues along the motion,
`flexmm.control.stability`). The end-point loop's limits — the delay and the tip stiffness at
which it turns unstable — are predicted by the linearised analysis and checked by simulation
on both sides. The report is `flexmm.studies.control_report`.

Use::

    study = run_control_study(spec)            # every controller, limits, lift-off case
    system, variant = controlled_system("vehicle feedback", spec)
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from flexmm.control.end_point import EndPointFeedbackPD
from flexmm.control.pd import spec_pd
from flexmm.control.sensor import SensorModel
from flexmm.control.stability import closed_loop_spectrum, critical_value, modal_growth_rate
from flexmm.dynamics.actuators import ActuatorCheck, actuator_check
from flexmm.dynamics.nonlinear import lift_off_events
from flexmm.dynamics.simulate import simulate
from flexmm.dynamics.system import (
    Plant,
    RobotSystem,
    SystemOptions,
    build_plant,
    close_loop,
    commanded,
    spec_motion,
)
from flexmm.dynamics.trajectory import JointTrajectory
from flexmm.model.corner_law import CornerLaw
from flexmm.model.nonlinear_suspension import NonlinearCorners, corner_names
from flexmm.model.spec import RobotSpec
from flexmm.planner import CompensatedCommand, compensated_command
from flexmm.results import SimulationResult
from flexmm.studies.cases import Calibration, calibrated_spec, case_system
from flexmm.studies.control_variants import (
    CONTROLLERS,
    TIP_DAMPING_TIME,
    TIP_STIFFNESS,
    ControllerVariant,
    controller_variant,
)

__all__ = [
    "ControlStudy",
    "ControllerRow",
    "LiftOffComparison",
    "StabilityLimit",
    "controlled_system",
    "planned_command",
    "run_control_study",
]


@dataclass(frozen=True)
class ControllerRow:
    """One controller's S5 run.

    Attributes:
        name, description: the variant's.
        max_tip_error: m; max_tip_error_vehicle_frame: m (the arm's own error).
        actuators: peak torques against the actuators' limits.
        path_max_real: largest Re λ of the frozen-time closed loop along the motion, s⁻¹.
        rest_max_real: the same at rest at the end pose (exact there), s⁻¹.
        growth_bound: exp(∫ max(0, Re λ_max) dt), how much the frozen-time analysis lets a
            disturbance grow over the run (1: never).
        out_of_range: time the end-point sensor's target spent beyond its range, s (None:
            no range-limited sensor).
        rest_frequency: frequency of the least stable mode at rest at the end pose, Hz.
        gain_margin: factor on the outer loop's gain (vehicle or end-point feedback) at
            which the loop at rest at the end pose turns unstable (below 1: unstable as
            designed; inf: stable up to 64×; None: no outer loop).
        seconds: wall time of the run (simulation and analysis), s.
    """

    name: str
    description: str
    max_tip_error: float
    max_tip_error_vehicle_frame: float
    actuators: ActuatorCheck
    path_max_real: float
    rest_max_real: float
    growth_bound: float
    seconds: float
    out_of_range: float | None = None
    rest_frequency: float = math.nan
    gain_margin: float | None = None


@dataclass(frozen=True)
class StabilityLimit:
    """A parameter of the end-point loop at which it turns unstable.

    Attributes:
        parameter: "delay" (s) or "tip stiffness" (N/m).
        unit: its unit.
        critical: the predicted critical value (linearised closed loop at rest at pose B).
        factors: the multiples of ``critical`` simulated.
        predicted: Re λ of the least stable mode at each, s⁻¹.
        simulated: the growth rate of that mode in the simulation's settle phase, s⁻¹.
    """

    parameter: str
    unit: str
    critical: float
    factors: tuple[float, ...]
    predicted: tuple[float, ...]
    simulated: tuple[float, ...]


@dataclass(frozen=True)
class LiftOffComparison:
    """Case S5L (a wheel lifts) on the nonlinear suspension and on the linear springs.

    Attributes:
        events: the lift-off events of the nonlinear run.
        nonlinear, linear: the two runs.
        linear_normal_force: (steps, corners) the linear springs' vertical ground force, N.
        linear_min_normal_force: (corners,) the linear springs' smallest vertical ground
            force, N (negative: the spring pulls the ground).
        linear_tension_s: (corners,) how long each linear spring pulls the ground, s.
        corner_names: the corners' names.
    """

    events: tuple
    nonlinear: SimulationResult
    linear: SimulationResult
    linear_normal_force: np.ndarray
    linear_min_normal_force: np.ndarray
    linear_tension_s: np.ndarray
    corner_names: tuple[str, ...]


@dataclass(frozen=True)
class ControlStudy:
    """The study's rows, runs (labelled by the rows' names), stability limits and the
    lift-off case."""

    calibration: str
    rows: tuple[ControllerRow, ...]
    results: dict[str, SimulationResult]
    limits: tuple[StabilityLimit, ...]
    lift_off: LiftOffComparison | None = None

    def row(self, name: str) -> ControllerRow:
        for row in self.rows:
            if row.name == name:
                return row
        raise KeyError(f"no controller {name!r}; the study has " + ", ".join(self.names))

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(r.name for r in self.rows)

    def as_dicts(self) -> list[dict]:
        """The rows, JSON-ready (SI units)."""
        return [
            {
                "controller": r.name,
                "description": r.description,
                "max_tip_error_m": r.max_tip_error,
                "peak_torque_Nm": [float(p) for p in r.actuators.peak],
                "effort_limit_Nm": [float(v) for v in r.actuators.limit],
                "over_limit": list(r.actuators.exceeded),
                "path_max_real_per_s": r.path_max_real,
                "rest_max_real_per_s": r.rest_max_real,
                "gain_margin": None if r.gain_margin is None else float(r.gain_margin),
                "growth_bound": r.growth_bound,
                "out_of_range_s": r.out_of_range,
            }
            for r in self.rows
        ]

    @property
    def best(self) -> ControllerRow:
        """The row with the smallest maximum tip error among those stable at rest."""
        return min((r for r in self.rows if r.rest_max_real < 0), key=lambda r: r.max_tip_error)


_S5 = SystemOptions(locked=False, flexible=True)


def _s5_plant(spec: RobotSpec, trajectory: JointTrajectory, reference: JointTrajectory) -> Plant:
    """S5's plant commanded along ``trajectory``, its tip measured against ``reference``."""
    with warnings.catch_warnings():  # corrected commands may exceed the URDF's rate limit
        warnings.simplefilter("ignore")
        return build_plant(spec, _S5, trajectory, reference=reference)


def _planning_build(
    spec: RobotSpec, reference: JointTrajectory
) -> Callable[[JointTrajectory], RobotSystem]:
    """``build(trajectory) -> RobotSystem``: S5 of ``spec`` with the sidecar's PD, its tip
    measured against ``reference`` (what the planner plans on). The first build makes the
    plant; the others re-command it (`commanded`: the same numbers, the models and FE
    models kept)."""
    built: list[Plant] = []

    def build(trajectory: JointTrajectory) -> RobotSystem:
        if not built:
            built.append(_s5_plant(spec, trajectory, reference))
            return close_loop(built[0], spec_pd)
        with warnings.catch_warnings():  # corrected commands may exceed the URDF's rate limit
            warnings.simplefilter("ignore")
            plant = commanded(built[0], trajectory, reference=reference)
        return close_loop(plant, spec_pd)

    return build


def _s5(spec: RobotSpec, calibration: Calibration | str):
    """S5's spec under ``calibration``, its A → B command (the tip's target) and
    ``build(trajectory) -> RobotSystem`` (the sidecar's PD, for the planner)."""
    spec = calibrated_spec(spec, calibration)
    reference = spec_motion(spec)
    return spec, reference, _planning_build(spec, reference)


def planned_command(spec: RobotSpec, start: CompensatedCommand | None = None) -> CompensatedCommand:
    """S5's corrected command for ``spec`` as it stands (no calibration applied), planned as
    `flexmm run S5 --controller 'corrected command'` plans it, from ``start`` (a plan for a
    nearby design, `flexmm.planner.compensated_command`) when given."""
    reference = spec_motion(spec)
    return compensated_command(_planning_build(spec, reference), reference, start=start)


def _closed(plant: Plant, variant: ControllerVariant, scale: float = 1.0) -> RobotSystem:
    """``plant`` under ``variant``'s controller (its outer loop's gain times ``scale``)."""
    factory = spec_pd if variant.controller is None else variant.controller(scale)
    return close_loop(plant, factory)


def controlled_system(
    name: str, spec: RobotSpec, calibration: Calibration | str = "reported_errors"
) -> tuple[RobotSystem, ControllerVariant]:
    """S5 with the controller ``name`` of `CONTROLLERS` (its command corrected first when
    the variant says so), and the variant (its ``step`` is the one to simulate with).

    Raises:
        ValueError: ``name`` is not a controller of `CONTROLLERS`.
    """
    variant = controller_variant(name)
    spec, reference, build = _s5(spec, calibration)
    command = compensated_command(build, reference).trajectory if variant.corrected else reference
    return _closed(_s5_plant(spec, command, reference), variant), variant


def _growth_bound(spectrum) -> float:
    positive = np.maximum(spectrum.max_real, 0.0)
    return float(math.exp(np.trapezoid(positive, spectrum.times)))


def run_control_study(
    spec: RobotSpec,
    calibration: str = "reported_errors",
    *,
    variants: tuple[ControllerVariant, ...] = CONTROLLERS,
    limits: bool = True,
    lift_off: bool = True,
    progress: Callable[[str], Callable[[float], None] | None] = lambda name: None,
) -> ControlStudy:
    """S5 of ``calibration`` with each controller of ``variants``; with ``limits``, the
    end-point loop's stability limits in delay and tip stiffness; with ``lift_off``, case
    S5L on the nonlinear and on the linear suspension."""
    paper_spec = spec
    spec, reference, build = _s5(spec, calibration)
    plain = _s5_plant(spec, reference, reference)
    corrected = None
    rows, results = [], {}
    for variant in variants:
        start = time.perf_counter()
        if variant.corrected:
            if corrected is None:
                command = compensated_command(build, reference).trajectory
                corrected = _s5_plant(spec, command, reference)
            plant = corrected
        else:
            plant = plain
        system = _closed(plant, variant)
        result = simulate(system, step=variant.step, progress=progress(variant.name), name="S5")
        spectrum = closed_loop_spectrum(system, spacing=0.02)
        rest = closed_loop_spectrum(system, times=np.array([system.t_end]))
        rows.append(
            ControllerRow(
                variant.name,
                variant.description,
                result.max_tip_error,
                float(result.extra["tip_error_vehicle_frame"].max()),
                actuator_check(system, result),
                float(spectrum.max_real.max()),
                float(rest.max_real.max()),
                _growth_bound(spectrum),
                time.perf_counter() - start,
                result.metadata.get("sensor_range", {}).get("time_out_of_range_s"),
                rest.worst_frequency,
                _gain_margin(variant, plant),
            )
        )
        results[variant.name] = result
    found = _stability_limits(spec, reference) if limits else ()
    lifted = _lift_off(paper_spec, calibration, progress) if lift_off else None
    return ControlStudy(calibration, tuple(rows), results, found, lifted)


def _lift_off(spec: RobotSpec, calibration: str, progress) -> LiftOffComparison:
    """S5L both ways; the linear springs' ground forces from the run's vehicle poses (the
    linear law's N_c = −k_z d_c,z, d_c the corner's displacement from the unloaded pose)."""
    runs = {}
    for linear in (False, True):
        system = case_system("S5L", spec, calibration, linear_suspension=linear)
        label = "S5L, linear springs" if linear else "S5L"
        runs[linear] = simulate(system, progress=progress(label), name=label)
    poses = runs[True].vehicle_pose
    rotations = np.array([pin.exp3(pose[3:]) for pose in poses])
    springs = NonlinearCorners(system.suspension, CornerLaw.linear())
    normal = springs.normal_forces_many(rotations, poses[:, :3])
    corners = np.asarray(system.suspension.corners)
    step = float(runs[True].t[1] - runs[True].t[0])
    return LiftOffComparison(
        lift_off_events(runs[False]),
        runs[False],
        runs[True],
        normal,
        normal.min(axis=0),
        (normal < 0).sum(axis=0) * step,
        corner_names(corners),
    )


def _gain_margin(variant: ControllerVariant, plant: Plant) -> float | None:
    """`ControllerRow.gain_margin`: bisection on the outer loop's gain factor between 0
    (the PD alone, stable) and the first of 2, 4, …, 64 that is unstable."""
    if variant.controller is None:
        return None
    end = np.array([plant.t_end])

    def scaled(factor: float) -> RobotSystem:
        return _closed(plant, variant, factor)

    high = 1.0
    while closed_loop_spectrum(scaled(high), times=end).stable:
        high *= 2.0
        if high > 64.0:
            return math.inf
    return critical_value(scaled, 0.0, high, times=end, tolerance=0.01)


def _stability_limits(spec: RobotSpec, reference) -> tuple[StabilityLimit, ...]:
    """The end-point loop (tip spring through Jᵀ, ideal but delayed sensor) on S5 with 2 s
    of settling: critical delay and critical stiffness, each simulated at two multiples."""
    longer = dataclasses.replace(spec, motion=dataclasses.replace(spec.motion, settle=2.0))
    plant = _s5_plant(longer, reference, reference)
    end = np.array([plant.t_end])

    def loop(delay: float, stiffness: float = TIP_STIFFNESS) -> RobotSystem:
        factory = EndPointFeedbackPD.factory(
            reference,
            law="transpose",
            tip_stiffness=stiffness,
            tip_damping=TIP_DAMPING_TIME * stiffness,
            sensor=SensorModel(delay=delay),
        )
        return close_loop(plant, factory)

    out = []
    for parameter, unit, make, low, high, factors in (
        ("delay", "s", loop, 1e-4, 0.05, (0.5, 1.5)),
        ("tip stiffness", "N/m", lambda k: loop(0.0, k), 1e4, 1e8, (0.7, 1.3)),
    ):
        critical = critical_value(make, low, high, times=end, tolerance=0.005)
        predicted, simulated = [], []
        for factor in factors:
            trial = make(factor * critical)
            predicted.append(float(closed_loop_spectrum(trial, times=end).max_real.max()))
            simulated.append(modal_growth_rate(trial, simulate(trial, step=5e-4))[0])
        out.append(
            StabilityLimit(parameter, unit, critical, factors, tuple(predicted), tuple(simulated))
        )
    return tuple(out)

"""Beyond the paper: how far control takes S5 (flexible links on the rocking vehicle).

Each controller of `CONTROLLERS` runs S5 of one calibration; each row reports the maximum
tip error, the peak joint torques against the actuators' limits, and the closed loop's
stability (frozen-time eigenvalues along the motion, `flexmm.control.stability`). The
end-point loop's limits — the delay and the tip stiffness at which it turns unstable — are
predicted by the linearised analysis and checked by simulation on both sides.

The sensors' parameters are chosen, not the paper's (it has no such controllers):

* IMU + height sensor (vehicle pose): 20 Hz bandwidth, 10 ms delay — a MEMS IMU's digital
  low-pass and a 100 Hz pose estimate's latency; noise 0.1 mm and 0.1 mrad (1 σ), a
  fused attitude estimate's and a laser height sensor's resolution.
* End-point sensor (a position-sensitive detector or camera watching a target on the
  payload): 100 Hz bandwidth, 2 ms delay, 0.1 mm noise (1 σ), 20 mm range — the half-width
  of a 40 mm detector; S5's error (≈ 50 mm even with the loop closed) leaves it.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from flexmm.control.compensation import VehicleFeedbackPD, compensated_command
from flexmm.control.end_point import EndPointFeedbackPD
from flexmm.control.sensor import SensorModel
from flexmm.control.stability import closed_loop_spectrum, critical_value, modal_growth_rate
from flexmm.dynamics.nonlinear import lift_off_events
from flexmm.dynamics.simulate import simulate
from flexmm.dynamics.system import RobotSystem, build_system, with_controller
from flexmm.dynamics.trajectory import PointToPoint
from flexmm.errors import SpecError
from flexmm.model.corner_law import CornerLaw
from flexmm.model.joint_limits import ActuatorCheck, actuator_check
from flexmm.model.nonlinear_suspension import NonlinearCorners, corner_names
from flexmm.model.spec import RobotSpec
from flexmm.results import SimulationResult
from flexmm.scenarios import calibrated_spec, case_system

__all__ = [
    "CONTROLLERS",
    "END_POINT_SENSOR",
    "IMU_SENSOR",
    "ControlStudy",
    "ControllerRow",
    "ControllerVariant",
    "LiftOffComparison",
    "StabilityLimit",
    "control_figure",
    "control_table",
    "controlled_system",
    "lift_off_figure",
    "lift_off_lines",
    "run_control_study",
]

IMU_SENSOR = SensorModel(bandwidth=20.0, delay=0.01, noise=(1e-4, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4))
END_POINT_SENSOR = SensorModel(bandwidth=100.0, delay=0.002, noise=1e-4, range=0.02, seed=1)
#: Tip spring of the end-point loop, N/m, and its damping time constant, s: a quarter of
#: the critical stiffness without delay (8.3e5 N/m), so that the loop tolerates 7 ms of delay.
TIP_STIFFNESS = 2e5
TIP_DAMPING_TIME = 0.01
#: λ² (m²) of the vehicle feedback's inverse kinematics in the row that shows what a smaller
#: one does: 2 mm, but the closed loop is unstable at rest at pose B (the default, 5e-3 m²,
#: keeps it stable along the whole path).
AGGRESSIVE_DAMPING = 1e-3


@dataclass(frozen=True)
class ControllerVariant:
    """One controller of the study.

    Attributes:
        name: short label.
        description: what it does.
        corrected: the command is corrected for the predicted static response.
        controller: ``controller(system, reference, scale=1.0) -> Controller`` on the
            system's PD (None: the PD itself); ``scale`` multiplies its outer loop's gain
            (for the gain margin).
        step: time step, s (None: the spec's); sensors' fast states need a finer one.
    """

    name: str
    description: str
    corrected: bool = False
    controller: Callable | None = None
    step: float | None = None


def _vehicle(damping=5e-3, sensor=None):
    def make(system, reference, scale=1.0):
        """``scale`` multiplies the feedback's gain (1: the full correction)."""
        return VehicleFeedbackPD.from_pd(
            system.controller, system.nominal, gain=scale, damping=damping, sensor=sensor
        )

    return make


def _end_point(sensor=None, vehicle=False):
    def make(system, reference, scale=1.0):
        """``scale`` multiplies the tip spring and damper (the end-point loop's gain)."""
        options = {
            "law": "transpose",
            "tip_stiffness": scale * TIP_STIFFNESS,
            "tip_damping": scale * TIP_DAMPING_TIME * TIP_STIFFNESS,
        }
        if sensor is not None:
            options["sensor"] = sensor
        if vehicle:
            options["inner"] = VehicleFeedbackPD.from_pd(system.controller, system.nominal)
        return EndPointFeedbackPD.from_pd(system.controller, system.nominal, reference, **options)

    return make


CONTROLLERS: tuple[ControllerVariant, ...] = (
    ControllerVariant("PD", "the paper's: joint PD + rigid gravity feed-forward"),
    ControllerVariant(
        "corrected command",
        "command corrected for the predicted sag and vehicle tilt (Newton, effective Jacobian)",
        corrected=True,
    ),
    ControllerVariant(
        "vehicle feedback",
        "measured vehicle rocking fed back through DLS IK",
        controller=_vehicle(),
    ),
    ControllerVariant(
        "corrected + vehicle feedback",
        "both (λ² = 5e-3 m²: frozen-time stable along the whole path)",
        corrected=True,
        controller=_vehicle(),
    ),
    ControllerVariant(
        "corrected + vehicle feedback, λ² = 1e-3",
        f"both, λ² = {AGGRESSIVE_DAMPING:g} m²: larger IK gains near the straight arm",
        corrected=True,
        controller=_vehicle(AGGRESSIVE_DAMPING),
    ),
    ControllerVariant(
        "corrected + vehicle feedback, IMU",
        "both, through the IMU (20 Hz, 10 ms, noise)",
        corrected=True,
        controller=_vehicle(sensor=IMU_SENSOR),
        step=5e-4,
    ),
    ControllerVariant(
        "end-point",
        f"tip spring {TIP_STIFFNESS:.0e} N/m through Jᵀ, ideal sensor",
        controller=_end_point(),
    ),
    ControllerVariant(
        "end-point, sensor",
        "the same through the end-point sensor (100 Hz, 2 ms, noise, 20 mm range)",
        controller=_end_point(END_POINT_SENSOR),
        step=2.5e-4,
    ),
    ControllerVariant(
        "corrected + end-point, sensor",
        "corrected command + end-point sensor loop",
        corrected=True,
        controller=_end_point(END_POINT_SENSOR),
        step=2.5e-4,
    ),
    ControllerVariant(
        "corrected + vehicle + end-point, sensor",
        "all three",
        corrected=True,
        controller=_end_point(END_POINT_SENSOR, vehicle=True),
        step=2.5e-4,
    ),
)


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


def _builder(spec: RobotSpec, reference):
    def build(trajectory):
        with warnings.catch_warnings():  # corrected commands may exceed the URDF's rate limit
            warnings.simplefilter("ignore")
            return build_system(
                spec, locked=False, flexible=True, trajectory=trajectory, reference=reference
            )

    return build


def _s5(spec: RobotSpec, calibration: str):
    """S5's spec under ``calibration``, its A → B command (the tip's target) and
    ``build(trajectory) -> RobotSystem``."""
    spec = calibrated_spec(spec, calibration)
    m = spec.motion
    reference = PointToPoint(m.pose_a, m.pose_b, m.duration, m.profile)
    return spec, reference, _builder(spec, reference)


def controlled_system(
    name: str, spec: RobotSpec, calibration: str = "reported_errors"
) -> tuple[RobotSystem, ControllerVariant]:
    """S5 with the controller ``name`` of `CONTROLLERS` (its command corrected first when
    the variant says so), and the variant (its ``step`` is the one to simulate with).

    Raises:
        SpecError: ``name`` is not a controller of `CONTROLLERS`.
    """
    variants = {v.name: v for v in CONTROLLERS}
    if name not in variants:
        raise SpecError(
            "<controllers>", "controller", "one of " + ", ".join(repr(v) for v in variants), name
        )
    variant = variants[name]
    spec, reference, build = _s5(spec, calibration)
    command = compensated_command(build, reference)[0] if variant.corrected else reference
    system = build(command)
    if variant.controller is not None:
        system = with_controller(system, variant.controller(system, reference))
    return system, variant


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
    plain = build(reference)
    corrected = None
    rows, results = [], {}
    for variant in variants:
        start = time.perf_counter()
        if variant.corrected and corrected is None:
            corrected = build(compensated_command(build, reference)[0])
        system = base = corrected if variant.corrected else plain
        if variant.controller is not None:
            system = with_controller(system, variant.controller(system, reference))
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
                _gain_margin(variant, base, reference),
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


def _gain_margin(variant: ControllerVariant, system: RobotSystem, reference) -> float | None:
    """`ControllerRow.gain_margin`: bisection on the outer loop's gain factor between 0
    (the PD alone, stable) and the first of 2, 4, …, 64 that is unstable."""
    if variant.controller is None:
        return None
    end = np.array([system.t_end])

    def scaled(factor: float) -> RobotSystem:
        return with_controller(system, variant.controller(system, reference, scale=factor))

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
    system = _builder(longer, reference)(reference)
    end = np.array([system.t_end])

    def loop(delay: float, stiffness: float = TIP_STIFFNESS) -> RobotSystem:
        ctrl = EndPointFeedbackPD.from_pd(
            system.controller,
            system.nominal,
            reference,
            law="transpose",
            tip_stiffness=stiffness,
            tip_damping=TIP_DAMPING_TIME * stiffness,
            sensor=SensorModel(delay=delay),
        )
        return with_controller(system, ctrl)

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


def control_table(study: ControlStudy) -> list[str]:
    """The rows as Markdown lines."""
    names = study.rows[0].actuators.joints
    lines = [
        "| controller | max tip error [mm] | peak torques [N·m] | over limit | "
        "Re λ max, path / at rest [1/s] | gain margin | growth bound | out of range [s] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in study.rows:
        over = ", ".join(r.actuators.exceeded) or "none"
        lines.append(
            f"| {r.name} | {1e3 * r.max_tip_error:.2f} | "
            + " / ".join(f"{p:.0f}" for p in r.actuators.peak)
            + f" | {over} | {r.path_max_real:+.2f} / {r.rest_max_real:+.2f} | "
            + _margin_text(r.gain_margin)
            + f" | {r.growth_bound:.3g} | "
            + ("—" if r.out_of_range is None else f"{r.out_of_range:.2f}")
            + " |"
        )
    limits = study.rows[0].actuators
    lines += [
        "",
        "Actuator limits ("
        + limits.source
        + "): "
        + ", ".join(f"{j} {v:g} N·m" for j, v in zip(names, limits.limit, strict=True))
        + ".",
    ]
    for lim in study.limits:
        scale = 1e3 if lim.unit == "s" else 1.0
        unit = "ms" if lim.unit == "s" else lim.unit
        runs = "; ".join(
            f"× {f:g}: predicted {p:+.3f}/s, simulated {s:+.3f}/s"
            for f, p, s in zip(lim.factors, lim.predicted, lim.simulated, strict=True)
        )
        lines.append("")
        lines.append(
            f"End-point loop, critical {lim.parameter}: {scale * lim.critical:.4g} {unit} "
            f"(linearised, at rest at pose B); {runs}."
        )
    return lines


def _margin_text(margin: float | None) -> str:
    if margin is None:
        return "—"
    return "> 64" if math.isinf(margin) else f"{margin:.3g}"


def control_figure(study: ControlStudy, out: Path) -> Path:
    """Tip error vs time of S5: the paper's PD against the compensated controllers."""
    from flexmm.plots import plot_tip_error, save_figure

    shown = [n for n in study.names if n in _FIGURE_ROWS] or list(study.names)
    fig = plot_tip_error({n: study.results[n] for n in shown}, log=True)
    ax = fig.axes[0]
    ax.set_title(f"S5 [{study.calibration}]: uncompensated vs compensated")
    fig.set_size_inches(10.0, 4.0)
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize="small")
    return save_figure(fig, Path(out) / f"control_S5_{study.calibration}.png")


def lift_off_figure(lift: LiftOffComparison, out: Path) -> Path:
    """S5L: tip error, and each corner's vertical ground force, nonlinear (solid) vs linear
    springs (dashed)."""
    from matplotlib.figure import Figure

    from flexmm.plots import save_figure

    fig = Figure(figsize=(11, 3.8), layout="constrained")
    tip_ax, force_ax = fig.subplots(1, 2)
    for run, style, label in ((lift.nonlinear, "-", "lift-off"), (lift.linear, "--", "linear")):
        tip_ax.plot(run.t, 1e3 * run.tip_error, style, label=label)
    tip_ax.set_ylabel("Tip error [mm]")
    normal = lift.nonlinear.extra["corner_normal_force"]
    linear = lift.linear_normal_force
    for c, name in enumerate(lift.corner_names):
        (line,) = force_ax.plot(lift.nonlinear.t, normal[:, c], "-", label=name)
        force_ax.plot(lift.linear.t, linear[:, c], "--", color=line.get_color())
    force_ax.axhline(0.0, color="k", linewidth=0.8)
    force_ax.set_ylabel("Ground force [N] (dashed: linear springs)")
    for ax in (tip_ax, force_ax):
        ax.set_xlabel("Time [s]")
        ax.grid(True, alpha=0.3)
        ax.legend()
    fig.suptitle("S5L: a wheel lifts")
    return save_figure(fig, Path(out) / "lift_off_S5L.png")


_FIGURE_ROWS = (
    "PD",
    "corrected command",
    "vehicle feedback",
    "corrected + vehicle feedback",
    "end-point, sensor",
    "corrected + vehicle + end-point, sensor",
)


def control_report(study: ControlStudy, figure: Path) -> list[str]:
    """The reproduction report's section on the controllers (Markdown lines)."""
    rows = {r.name: r for r in study.rows}

    def mm(name: str) -> str:
        return f"{1e3 * rows[name].max_tip_error:.3g} mm" if name in rows else "—"

    pd = rows.get("PD")
    best = study.best
    factor = pd.max_tip_error / best.max_tip_error if pd is not None else math.nan
    delay = next((lim for lim in study.limits if lim.parameter == "delay"), None)
    stiffness = next((lim for lim in study.limits if lim.parameter == "tip stiffness"), None)
    lines = [
        f"## Beyond the paper: controlling S5 [{study.calibration}]",
        "",
        "The paper stops at the vehicle's rocking, which end-point sensing might correct "
        '"provided that the errors are not excessive and that stability problems are '
        "avoided\". Regenerated with `flexmm paper --extended` (or this report). The sensors' "
        "parameters are chosen (`flexmm/control_study.py` says why); torques are checked "
        "against the actuators' limits (`control.effort_limits` in the sidecar); stability "
        "is the largest real part of the frozen-time closed-loop eigenvalues along the "
        "motion and at rest at pose B (exact there), and the growth a disturbance could "
        "have while the frozen-time loop is unstable, exp(∫ max(0, Re λ) dt).",
        "",
        *control_table(study),
        "",
        f"* **Best** (stable at rest): *{best.name}*, {1e3 * best.max_tip_error:.3g} mm, "
        f"{factor:.0f}× below the paper's PD ({mm('PD')}), peak torques "
        + " / ".join(f"{p:.0f}" for p in best.actuators.peak)
        + " N·m"
        + (
            f" — over the limit on {', '.join(best.actuators.exceeded)}."
            if best.actuators.exceeded
            else ", within the actuators' limits."
        )
        + (
            f" Its gain margin is {_margin_text(best.gain_margin)}: the feedback cancels "
            "the rocking, so its gain must be ≈ 1, and over-cancelling feeds the arm's "
            "reaction back into the rocking; the IMU's low-pass raises the margin to "
            f"{_margin_text(rows['corrected + vehicle feedback, IMU'].gain_margin)} for "
            f"{mm('corrected + vehicle feedback, IMU')}, the design to build."
            if "corrected + vehicle feedback, IMU" in rows and best.gain_margin is not None
            else ""
        ),
        f"* **Corrected command** ({mm('corrected command')}): most of S5's error is the "
        "quasi-static tilt of the vehicle as the arm's centre of mass moves and the links' "
        "sag, both predictable; what is left is the vehicle's dynamic rocking (its 1.5 Hz "
        "bounce and pitch), which only feedback removes.",
        f"* **Vehicle feedback alone** ({mm('vehicle feedback')}) corrects only the rocking "
        "beyond the quasi-static path, a small part of the uncorrected error; with the "
        f"corrected command it takes S5 to {mm('corrected + vehicle feedback')}. The "
        f"IMU's 20 Hz, 10 ms and noise cost little ({mm('corrected + vehicle feedback, IMU')})"
        " but the noise raises the torques.",
        "* **The straight arm is singular**: the inverse kinematics' gains grow as 1/(2λ) "
        "there. With λ² = 1e-3 m² the error is smaller "
        f"({mm('corrected + vehicle feedback, λ² = 1e-3')}) but the loop is unstable at "
        "rest at pose B (Re λ > 0 in the table): it would drift away if held. 5e-3 m² keeps "
        "it stable everywhere.",
    ]
    if stiffness is not None and delay is not None:
        lines.append(
            f"* **End-point feedback** ({mm('end-point')} with an ideal sensor) is held back "
            "by stability, the paper's caveat made a number: the tip spring acts on the arm "
            "through the flexible links and the suspension (non-collocated), so it turns "
            f"unstable beyond {stiffness.critical:.3g} N/m; at "
            f"{TIP_STIFFNESS:.0e} N/m a delay beyond {1e3 * delay.critical:.3g} ms destabilises "
            "it. Both limits are predicted by the linearised closed loop and confirmed by "
            "simulation on both sides (the simulated growth rate of the least stable mode "
            f"equals Re λ to {100 * _worst_agreement(study.limits):.2g} %)."
        )
    if "end-point, sensor" in rows and "end-point" in rows:
        limited = rows["end-point, sensor"]
        lines.append(
            f"* **The end-point sensor's range** ({1e3 * END_POINT_SENSOR.range:g} mm): with "
            f"an ideal sensor the loop leaves {mm('end-point')}, beyond the range, so the real "
            f"sensor reports its edge for {limited.out_of_range:.2f} s and corrects less "
            f"({mm('end-point, sensor')}); on the corrected command the target leaves the "
            f"range only briefly ({mm('corrected + end-point, sensor')})."
        )
    if "corrected + vehicle + end-point, sensor" in rows:
        row = rows["corrected + vehicle + end-point, sensor"]
        lines.append(
            "* **Loops that are stable alone can be unstable together**: the tip spring on "
            "top of the vehicle feedback destabilises the arm's lowest flexible mode "
            f"({row.rest_frequency:.1f} Hz in the closed loop; Re λ = "
            f"{row.rest_max_real:+.2f}/s at rest): "
            f"{mm('corrected + vehicle + end-point, sensor')}, and the actuators saturate ("
            + ", ".join(row.actuators.exceeded)
            + "). What is left after the vehicle feedback is the links' dynamic flexing "
            "(S3's), which a non-collocated tip loop cannot take out without exciting it."
        )
    lines += ["", f"![{figure.stem}]({figure.name})", ""]
    if study.lift_off is not None:
        picture = lift_off_figure(study.lift_off, figure.parent)
        lines += [*lift_off_lines(study.lift_off), "", f"![{picture.stem}]({picture.name})", ""]
    return lines


def _worst_agreement(limits: tuple[StabilityLimit, ...]) -> float:
    """Largest |simulated − predicted| / |predicted| of the stability limits' runs."""
    return max(
        abs(s - p) / abs(p)
        for lim in limits
        for p, s in zip(lim.predicted, lim.simulated, strict=True)
    )


def lift_off_lines(lift: LiftOffComparison) -> list[str]:
    """The lift-off case in Markdown lines."""
    events = "; ".join(
        f"{e.name} (corner {e.corner}) lifts at {e.lift_off_s:.3f} s, "
        + ("stays lifted" if e.touch_down_s is None else f"touches down at {e.touch_down_s:.3f} s")
        for e in lift.events
    )
    worst = int(np.argmin(lift.linear_min_normal_force))
    nl, lin = lift.nonlinear, lift.linear
    return [
        "### A wheel lifts (case S5L)",
        "",
        "S5 with a 100 kg payload and a 1.0 s manoeuvre on the nonlinear suspension (tyre "
        "lift-off: no tension, no lateral force off the ground), solved by Newton's method "
        "inside the Newmark step (`flexmm.model.corner_law`; `flexmm run S5L`).",
        "",
        f"* {events or 'no wheel lifts'}.",
        f"* Max tip error {1e3 * nl.max_tip_error:.1f} mm against "
        f"{1e3 * lin.max_tip_error:.1f} mm on the linear springs, which let the "
        f"{lift.corner_names[worst]} spring pull the ground (down to "
        f"{lift.linear_min_normal_force[worst]:.0f} N, for {lift.linear_tension_s[worst]:.3f} s).",
        "* Peak torques "
        + " / ".join(f"{p:.0f}" for p in nl.peak_joint_torque)
        + " N·m (linear springs "
        + " / ".join(f"{p:.0f}" for p in lin.peak_joint_torque)
        + " N·m): the heavier payload takes the arm far beyond the paper's actuators.",
    ]

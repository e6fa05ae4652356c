"""The paper's cases as data, their two calibrations, and their comparison with the paper.

Use::

    result = run_case("S4", calibration="reported_errors")     # one case, simulated
    system = case_system("S5")                                  # built, not simulated
    spec = calibrated_spec(load_spec(paper_spec_path()), "design_rule")
    rows = compare_with_paper({"S1": s1, "S4": s4})

`CASES` holds S1-S5 as the paper defines them, plus S5R (S5 with stiff links) and S5L (S5
pushed until a wheel lifts); `CALIBRATIONS` the two documented choices of the links'
stiffness (the paper's numbers point two ways). What each case is, why each calibration is
chosen and what they give: ``docs/cases.md`` and ``docs/reproduction/README.md``. The
calibration constants below are found by `calibrate_design_rule` and
`calibrate_reported_errors` (``flexmm calibrate``); a test checks they still meet their
targets.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from flexmm.control.system import build_system
from flexmm.dynamics.simulate import simulate
from flexmm.dynamics.system import SystemOptions
from flexmm.errors import MISSING, FlexmmError, SpecError
from flexmm.io import write_file_atomically
from flexmm.model.corner_law import CornerLaw
from flexmm.model.paper_arm import heavy_payload_urdf_path, paper_spec_path, paper_urdf_path
from flexmm.model.spec import RobotSpec, SuspensionSpec, load_spec
from flexmm.results import SimulationResult

__all__ = [
    "CALIBRATIONS",
    "CASES",
    "Calibration",
    "Case",
    "ComparisonRow",
    "PaperValue",
    "calibrate_corner_geometry",
    "calibrate_design_rule",
    "calibrate_reported_errors",
    "calibrated_spec",
    "case_spec",
    "case_system",
    "compare_with_paper",
    "load_calibration",
    "lowest_frequency",
    "run_case",
    "write_calibration",
]

# Found by `calibrate_design_rule` / `calibrate_reported_errors` on models/paper_arm.toml
# (``flexmm calibrate``); tests/test_scenarios.py checks they still meet their targets.
# Refitted (issue 18) on the full six-DOF interfaces: the twist of link 1 about joint 1's
# axis, in series with joint 1's spring, carries joint 1's acceleration torque. The
# bending-only interface gave 5.28e11 Pa (the twist of link 1 with the arm's yaw inertia is
# now the lowest mode, 27.7 Hz at that modulus) and 2.39e5 N·m/rad (S4 12.25 mm with six).
DESIGN_RULE_MODULUS = 6.20e11  # Pa (flexmm calibrate: 6.201e11)
REPORTED_ERRORS_JOINT_STIFFNESS = 2.46e5  # N·m/rad (flexmm calibrate: 2.456e5)
# Found by `calibrate_corner_geometry` (issue 16): the paper gives the vehicle's inertia and
# its suspension's frequencies, not where the springs sit; the 1.0 x 2.0 m box's corners
# are a choice, and this factor on them is the one that gives S5 the paper's 250 mm.
CORNER_GEOMETRY_SCALE = 0.4496  # (flexmm calibrate: 0.44959): wheelbase 0.45 m, track 0.90 m


@dataclass(frozen=True)
class PaperValue:
    """A value the paper reports. quantity: a key of `case_quantities`."""

    quantity: str
    unit: str
    value: float


@dataclass(frozen=True)
class Case:
    """One simulated situation of the paper's study.

    Attributes:
        name: short name ("S1").
        title: one-line description.
        locked: suspension locked.
        gravity: gravity on.
        feedforward: "gravity", "none" or "inverse_dynamics".
        paper: values the paper reports for it.
        flexible: links modelled as FE bodies.
        heavy_payload: the paper's robot with the `HEAVY_PAYLOAD_MASS` payload (the spec's
            URDF replaced by `heavy_payload_urdf_path`).
        duration: the manoeuvre's duration, s (None: the spec's).
        settle: time simulated after the manoeuvre, s (None: the spec's).
        suspension_law: a nonlinear corner law for the suspension (None: the spec's).
    """

    name: str
    title: str
    locked: bool
    gravity: bool
    feedforward: str
    paper: tuple[PaperValue, ...] = ()
    flexible: bool = False
    heavy_payload: bool = False
    duration: float | None = None
    settle: float | None = None
    suspension_law: CornerLaw | None = None

    @property
    def options(self) -> SystemOptions:
        """What the case models (`SystemOptions`): its vehicle, gravity, feed-forward, links."""
        return SystemOptions(
            locked=self.locked,
            gravity=self.gravity,
            feedforward=self.feedforward,
            flexible=self.flexible,
        )


@dataclass(frozen=True)
class Calibration:
    """Values the paper does not give, chosen to meet one of its statements.

    Attributes:
        name: "design_rule" or "reported_errors".
        description: what it honours.
        youngs_modulus: tube modulus of every flexible link, Pa (None: the spec's).
        joint_rotational_stiffness: stiffness of every flexible link's joint about its three
            axes, N·m/rad (None: rigid joints); the joint's translations get
            ``JOINT_TRANSLATIONAL_STIFFNESS``.
        corner_scale: factor on the suspension corners' footprint, wheelbase and track in
            proportion (`SuspensionSpec.with_footprint`; None: the spec's corners).
    """

    name: str
    description: str
    youngs_modulus: float | None = None
    joint_rotational_stiffness: float | None = None
    corner_scale: float | None = None


# Bearings carry the joint's forces with little play: 1e9 N/m (a pair of preloaded angular
# contact bearings of this size is 1e8-1e9 N/m); its rotations are what the calibration sets.
JOINT_TRANSLATIONAL_STIFFNESS = 1e9

CALIBRATIONS: Mapping[str, Calibration] = {
    "as_specified": Calibration("as_specified", "the sidecar's own flexible-link values"),
    "design_rule": Calibration(
        "design_rule",
        "lowest natural frequency (joints clamped, pose B) = 3 x 10 Hz bandwidth",
        youngs_modulus=DESIGN_RULE_MODULUS,
    ),
    "reported_errors": Calibration(
        "reported_errors",
        "S4 maximum tip error = the paper's 12 mm; aluminium tubes on compliant joints",
        youngs_modulus=69e9,
        joint_rotational_stiffness=REPORTED_ERRORS_JOINT_STIFFNESS,
    ),
    "corner_geometry": Calibration(
        "corner_geometry",
        "reported_errors, and the suspension corners' footprint (wheelbase and track in "
        "proportion) scaled so that S5's maximum tip error = the paper's 250 mm",
        youngs_modulus=69e9,
        joint_rotational_stiffness=REPORTED_ERRORS_JOINT_STIFFNESS,
        corner_scale=CORNER_GEOMETRY_SCALE,
    ),
}


#: The table of a calibration file (`write_calibration`, `load_calibration`).
CALIBRATION_TABLE = "calibration"


def write_calibration(calibration: Calibration, path: str | Path, *, source: str = "") -> Path:
    """Write ``calibration`` as a TOML file that `load_calibration` (and ``flexmm run
    --calibration FILE``) reads; ``source`` says where it came from (a comment)."""
    lines = [
        f"# flexmm calibration{': ' + source if source else ''}",
        f"[{CALIBRATION_TABLE}]",
        f"name = {json.dumps(calibration.name)}",
        f"description = {json.dumps(calibration.description)}",
    ]
    if calibration.youngs_modulus is not None:
        lines.append(f"youngs_modulus = {calibration.youngs_modulus!r}  # Pa, every flexible link")
    if calibration.joint_rotational_stiffness is not None:
        lines.append(
            f"joint_rotational_stiffness = {calibration.joint_rotational_stiffness!r}"
            "  # N·m/rad, every flexible link's joint, about its three axes"
        )
    if calibration.corner_scale is not None:
        lines.append(
            f"corner_scale = {calibration.corner_scale!r}"
            "  # factor on the suspension corners' wheelbase and track"
        )
    text = "\n".join(lines) + "\n"
    return write_file_atomically(Path(path), lambda stream: stream.write(text.encode()))


def load_calibration(path: str | Path) -> Calibration:
    """The calibration of a file `write_calibration` wrote.

    Raises:
        SpecError: the file is missing or not TOML, or a key is missing, unknown or not a
            positive number.
    """
    path = Path(path)
    file = str(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise SpecError(file, "<file>", "an existing calibration file", file) from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise SpecError(file, "<file>", f"a TOML calibration file ({exc})") from None
    table = data.get(CALIBRATION_TABLE)
    if not isinstance(table, Mapping):
        raise SpecError(file, CALIBRATION_TABLE, f"a [{CALIBRATION_TABLE}] table", MISSING)
    known = {"name", "description", "youngs_modulus", "joint_rotational_stiffness", "corner_scale"}
    for key in table:
        if key not in known:
            raise SpecError(
                file,
                f"{CALIBRATION_TABLE}.{key}",
                "no such key (known: " + ", ".join(sorted(known)) + ")",
                table[key],
            )
    name = table.get("name", path.stem)
    if not isinstance(name, str) or not name:
        raise SpecError(file, f"{CALIBRATION_TABLE}.name", "a non-empty string", name)
    values: dict[str, float | None] = {}
    for key in ("youngs_modulus", "joint_rotational_stiffness", "corner_scale"):
        value = table.get(key)
        if value is not None and (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            or not (math.isfinite(value) and value > 0)
        ):
            raise SpecError(file, f"{CALIBRATION_TABLE}.{key}", "a positive finite number", value)
        values[key] = None if value is None else float(value)
    return Calibration(
        name,
        str(table.get("description", f"from {path.name}")),
        youngs_modulus=values["youngs_modulus"],
        joint_rotational_stiffness=values["joint_rotational_stiffness"],
        corner_scale=values["corner_scale"],
    )


def calibrated_spec(spec: RobotSpec, calibration: Calibration | str) -> RobotSpec:
    """``spec`` with its flexible links set as ``calibration`` says."""
    if isinstance(calibration, str):
        if calibration not in CALIBRATIONS:
            raise ValueError(
                f"unknown calibration {calibration!r}: expected one of " + ", ".join(CALIBRATIONS)
            )
        calibration = CALIBRATIONS[calibration]
    links = []
    for link in spec.flexible:
        if calibration.youngs_modulus is not None:
            link = dataclasses.replace(link, youngs_modulus=calibration.youngs_modulus)
        if calibration.joint_rotational_stiffness is not None:
            k = calibration.joint_rotational_stiffness
            t = JOINT_TRANSLATIONAL_STIFFNESS
            link = dataclasses.replace(link, joint_stiffness=(t, t, t, k, k, k))
        links.append(link)
    spec = dataclasses.replace(spec, flexible=tuple(links))
    if calibration.corner_scale is not None:
        spec = dataclasses.replace(
            spec, suspension=_footprint_scaled(spec, calibration.corner_scale)
        )
    return spec


def _footprint_scaled(spec: RobotSpec, scale: float) -> SuspensionSpec:
    """The spec's suspension with its corners' footprint scaled by ``scale``."""
    susp = spec.suspension
    if not susp.corners:
        raise SpecError(
            str(spec.file),
            "vehicle.suspension.corners",
            "corner points for a calibration that scales them",
            MISSING,
        )
    wheelbase, track = susp.footprint
    return susp.with_footprint(scale * wheelbase, scale * track)


def lowest_frequency(spec: RobotSpec, pose: str = "B") -> float:
    """Lowest natural frequency (Hz) of the flexible arm, joints clamped, base locked,
    holding ``pose``."""
    from flexmm.dynamics.modes import natural_frequencies
    from flexmm.dynamics.trajectory import PointToPoint

    held = tuple(spec.pose(pose))
    system = build_system(
        spec, SystemOptions(locked=True, flexible=True), trajectory=PointToPoint(held, held, 1.0)
    )
    return natural_frequencies(system).lowest_hz


def _secant_log(function, target, x0, x1, tol=1e-3, max_iter=30):
    """Solve function(x) = target for x > 0 by the secant method in log x, log f."""
    f0, f1 = np.log(function(x0)), np.log(function(x1))
    goal = np.log(target)
    l0, l1 = np.log(x0), np.log(x1)
    for _ in range(max_iter):
        if abs(f1 - goal) < tol:
            return float(np.exp(l1))
        l0, l1 = l1, l1 + (goal - f1) * (l1 - l0) / (f1 - f0)
        f0, f1 = f1, np.log(function(np.exp(l1)))
    raise FlexmmError(f"calibration did not converge (last {np.exp(f1)} vs {target})")


def calibrate_design_rule(spec: RobotSpec, target_hz: float = 30.0) -> float:
    """Young's modulus (Pa) giving the arm a lowest natural frequency of ``target_hz``."""

    def frequency(modulus):
        cal = Calibration("trial", "", youngs_modulus=modulus)
        return lowest_frequency(calibrated_spec(spec, cal))

    return _secant_log(frequency, target_hz, 69e9, 300e9)


def calibrate_reported_errors(spec: RobotSpec, target_m: float = 0.012) -> float:
    """Joint rotational stiffness (N·m/rad) giving S4 a maximum tip error of ``target_m``."""

    def s4_error(stiffness):
        cal = Calibration("trial", "", youngs_modulus=69e9, joint_rotational_stiffness=stiffness)
        system = build_system(calibrated_spec(spec, cal), SystemOptions(locked=True, flexible=True))
        return simulate(system).max_tip_error

    # the error falls as the joints stiffen: solve in 1/k so the secant sees a rising curve
    inverse = _secant_log(lambda c: s4_error(1.0 / c), target_m, 1 / 3e5, 1 / 2e5)
    return 1.0 / inverse


def calibrate_corner_geometry(
    spec: RobotSpec,
    target_m: float = 0.25,
    *,
    links: Calibration | str = "reported_errors",
    tol: float = 1e-4,
    max_iter: int = 20,
    progress: Callable[[str], None] | None = None,
) -> float:
    """The factor c on the suspension corners' footprint (wheelbase and track in proportion,
    the links as the calibration ``links`` sets them) that gives S5 a maximum tip error of
    ``target_m``.

    Newton's method on target / e_max = 1 in u = c², with the exact derivative of the run
    (`flexmm.dynamics.sensitivity`: the suspension redesigned for its targets on the moved
    corners, the vehicle's rest and path with it): d e_max / dc is the derivative of the
    error at its peak step (a kink of the maximum is not met in practice: the peak is one
    step's). The error is mostly the vehicle's tilt, 1/e ~ k_tilt − k_gravity with the
    springs' tilt stiffness k_tilt ∝ c², so 1/e is nearly linear in u: Newton's steps land
    close, where in c or ln c they overshoot towards the tipping limit. Converged when
    |ln e_max − ln target| < ``tol``."""
    from flexmm.control.tangent import controller_tangent
    from flexmm.dynamics.sensitivity import SensitivityRun, SuspensionDirection, plant_tangent

    base = calibrated_spec(spec, links)
    case = CASES["S5"]
    # u = c² bracketed: at u_small the error is above the target (or the vehicle has no rest
    # on its springs), at u_large below; Newton's step is taken inside the bracket, else the
    # bracket is halved
    u, u_small, u_large = 1.0, 0.0, math.inf
    for _ in range(max_iter):
        scale = math.sqrt(u)
        trial = dataclasses.replace(base, suspension=_footprint_scaled(base, scale))
        try:
            system = build_system(case_spec(case, trial), case.options)
        except FlexmmError as exc:  # the suspension cannot carry the robot on these corners
            if progress is not None:
                progress(f"corner_geometry: scale {scale:.6g}: {str(exc).splitlines()[0]}")
            u_small = u
            u = 0.5 * (u_small + u_large) if math.isfinite(u_large) else 2.0 * u
            continue
        run = SensitivityRun(system)
        peak = int(np.argmax(run.tip_error))
        error = float(run.tip_error[peak])
        if progress is not None:
            progress(f"corner_geometry: scale {scale:.6g}, S5 max tip error {error * 1e3:.4g} mm")
        if abs(math.log(error / target_m)) < tol:
            return scale
        if error > target_m:
            u_small = u
        else:
            u_large = u
        suspension = system.spec.suspension
        wheelbase, track = suspension.footprint

        def scaled(t: float, s=suspension, b=wheelbase, w=track) -> SuspensionSpec:
            return s.with_footprint(b * (1 + t), w * (1 + t))  # t: relative change of the scale

        moved = SuspensionDirection(scaled, 1.0)
        tangent = plant_tangent(system.plant, {}, moved)
        assert system.controller is not None
        controller = controller_tangent(system.controller, system.plant, tangent)
        d_error = float(run.derivative(tangent, controller).tip_error[peak])  # per ln c
        # g(u) = target / e − 1: dg/du = −target/e² · de/d ln c / (2u)
        slope = -target_m / error**2 * d_error / (2 * u)
        proposal = u - (target_m / error - 1.0) / slope if slope != 0 else math.nan
        if math.isfinite(proposal) and u_small < proposal < u_large:
            u = proposal
        else:
            u = 0.5 * (u_small + u_large) if math.isfinite(u_large) else 2.0 * u
    raise FlexmmError(
        f"corner_geometry calibration did not converge in {max_iter} steps "
        f"(last scale {math.sqrt(u):.6g})"
    )


CASES: Mapping[str, Case] = {
    "S1": Case(
        "S1",
        "rigid links, locked suspension, gravity feed-forward",
        True,
        True,
        "gravity",
        (
            PaperValue("max_tip_error", "mm", 0.25),
            PaperValue("peak_torque_joint1", "N·m", 150.0),
            PaperValue("peak_torque_joint2", "N·m", 900.0),
        ),
    ),
    "S2": Case(
        "S2",
        "rigid links, locked suspension, no feed-forward",
        True,
        True,
        "none",
        (PaperValue("max_tip_error", "mm", 3.5),),
    ),
    "S3": Case(
        "S3",
        "flexible links, locked suspension, no gravity",
        True,
        False,
        "gravity",
        (PaperValue("max_tip_error", "mm", 2.25),),
        flexible=True,
    ),
    "S4": Case(
        "S4",
        "flexible links, locked suspension, gravity feed-forward",
        True,
        True,
        "gravity",
        (PaperValue("max_tip_error", "mm", 12.0),),
        flexible=True,
    ),
    "S5": Case(
        "S5",
        "flexible links on the suspension, gravity feed-forward",
        False,
        True,
        "gravity",
        (
            PaperValue("max_tip_error", "mm", 250.0),
            PaperValue("peak_torque_joint1", "N·m", 250.0),
            PaperValue("peak_torque_joint2", "N·m", 1200.0),
            PaperValue("vehicle_yaw_swing", "deg", 0.014),
        ),
        flexible=True,
    ),
    "S5R": Case(
        "S5R",
        "rigid links on the suspension, gravity feed-forward",
        False,
        True,
        "gravity",
    ),
    "S5L": Case(
        "S5L",
        "S5 with 100 kg payload, 1.0 s manoeuvre, nonlinear suspension with tyre lift-off "
        "(a wheel lifts)",
        False,
        True,
        "gravity",
        flexible=True,
        heavy_payload=True,
        duration=1.0,
        settle=1.0,
        suspension_law=CornerLaw(exact_geometry=True),
    ),
}

_UNITS = {
    "max_tip_error": ("mm", 1e3),
    "max_tip_error_vehicle_frame": ("mm", 1e3),
    "vehicle_translation_swing": ("mm", 1e3),
    "vehicle_rotation_swing": ("deg", 180 / math.pi),
    "vehicle_yaw_swing": ("deg", 180 / math.pi),
}


def case_quantities(result: SimulationResult) -> dict[str, tuple[str, float]]:
    """The reported quantities of a result: name -> (unit, value in that unit)."""
    out = {
        "max_tip_error": ("mm", 1e3 * result.max_tip_error),
    }
    if "tip_error_vehicle_frame" in result.extra:
        out["max_tip_error_vehicle_frame"] = (
            "mm",
            1e3 * float(result.extra["tip_error_vehicle_frame"].max()),
        )
    prismatic = set(result.metadata.get("prismatic_joints", ()))
    for name, peak in zip(result.joint_names, result.peak_joint_torque, strict=False):
        out[f"peak_torque_{name}"] = ("N" if name in prismatic else "N·m", float(peak))
    if not result.metadata.get("locked", True):
        pose = result.vehicle_pose
        # swings (largest − smallest over the run) of the pose relative to the unloaded
        # vehicle: how far the vehicle moves, whatever its static tilt
        swing = pose.max(axis=0) - pose.min(axis=0)
        out["vehicle_translation_swing"] = ("mm", 1e3 * float(max(swing[:3])))
        out["vehicle_rotation_swing"] = ("deg", math.degrees(float(max(swing[3:5]))))
        out["vehicle_yaw_swing"] = ("deg", math.degrees(float(swing[5])))
    return out


@dataclass(frozen=True)
class ComparisonRow:
    """One line of the comparison table (``paper`` is None where the paper gives nothing)."""

    case: str
    quantity: str
    unit: str
    paper: float | None
    flexmm: float


def compare_with_paper(results: Mapping[str, SimulationResult]) -> list[ComparisonRow]:
    """Rows case × quantity for every quantity of every result, the paper's value beside."""
    rows = []
    for name, result in results.items():
        case = name.split(" [")[0]  # "S4 [reported_errors]" is case S4
        reported = {p.quantity: p.value for p in CASES[case].paper} if case in CASES else {}
        for quantity, (unit, value) in case_quantities(result).items():
            rows.append(ComparisonRow(name, quantity, unit, reported.get(quantity), value))
    return rows


def case_spec(case: Case, spec: RobotSpec, *, linear_suspension: bool = False) -> RobotSpec:
    """``spec`` changed as ``case`` says (payload, duration, suspension law);
    ``linear_suspension`` drops any nonlinear corner law (the linear springs instead)."""
    if case.heavy_payload:
        if spec.model.urdf.resolve() != paper_urdf_path().resolve():
            raise SpecError(
                str(spec.file),
                "model.urdf",
                f"the paper's robot for case {case.name} (its payload is made heavier)",
                str(spec.model.urdf),
            )
        spec = dataclasses.replace(
            spec, model=dataclasses.replace(spec.model, urdf=heavy_payload_urdf_path())
        )
    for name in ("duration", "settle"):
        if getattr(case, name) is not None:
            spec = dataclasses.replace(
                spec, motion=dataclasses.replace(spec.motion, **{name: getattr(case, name)})
            )
    law = None if linear_suspension else (case.suspension_law or spec.suspension.nonlinear)
    if law is not spec.suspension.nonlinear:
        spec = dataclasses.replace(
            spec, suspension=dataclasses.replace(spec.suspension, nonlinear=law)
        )
    return spec


def case_system(
    name: str,
    spec: RobotSpec | str | Path | None = None,
    calibration: Calibration | str = "reported_errors",
    *,
    linear_suspension: bool = False,
):
    """The `RobotSystem` of case ``name`` (flexible cases with ``calibration``);
    ``linear_suspension``: the case on the linear corner springs, any nonlinear law dropped."""
    if name not in CASES:
        raise ValueError(f"unknown case {name!r}: expected one of " + ", ".join(CASES))
    case = CASES[name]
    if spec is None:
        spec = paper_spec_path()
    if not isinstance(spec, RobotSpec):
        spec = load_spec(spec)
    spec = case_spec(case, spec, linear_suspension=linear_suspension)
    if case.flexible:
        spec = calibrated_spec(spec, calibration)
    return build_system(spec, case.options)


def run_case(
    name: str,
    spec: RobotSpec | str | Path | None = None,
    *,
    calibration: Calibration | str = "reported_errors",
    step: float | None = None,
    progress: Callable[[float], None] | None = None,
    linear_suspension: bool = False,
) -> SimulationResult:
    """Simulate case ``name`` (a key of `CASES`) for ``spec`` (the paper's robot if None);
    flexible cases use ``calibration`` (a key of `CALIBRATIONS`); ``linear_suspension``
    runs it on the linear corner springs (any nonlinear law dropped)."""
    system = case_system(name, spec, calibration, linear_suspension=linear_suspension)
    label = f"{name} [{calibration}]" if CASES[name].flexible else name
    result = simulate(system, step=step, progress=progress, name=label)
    return result

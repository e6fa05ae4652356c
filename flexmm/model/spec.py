"""The sidecar spec: what a URDF cannot say, parsed into frozen, typed dataclasses.

A sidecar is a TOML file next to the URDF. Every key is checked: a missing key (without a
default), a wrong type, an out-of-range value, an unknown key (a typo) or a link/joint name
that the URDF does not have raises `SpecError` naming the file, the dotted key and what was
expected. Units are SI except angles of poses, given in degrees (key suffix ``_deg``).
"""

from __future__ import annotations

import difflib
import math
import sys
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from flexmm.errors import MISSING, ModelError, SpecError, shorten
from flexmm.model.corner_law import CornerLaw
from flexmm.model.held_joints import HELD_JOINT_TYPES, held_urdf
from flexmm.model.urdf_check import check_urdf

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

__all__ = [
    "ControlSpec",
    "FlexibleLinkSpec",
    "ModelSpec",
    "MotionSpec",
    "RobotSpec",
    "SimulationSpec",
    "SuspensionSpec",
    "load_spec",
    "parse_spec",
    "with_urdf",
]

FEEDFORWARD_KINDS = ("gravity", "none", "inverse_dynamics")
PROFILES = ("quintic", "cycloidal", "cubic")
INTEGRATORS = ("newmark",)

#: Largest sidecar read, bytes (the paper's is 3 kB).
MAX_SPEC_BYTES = 1024 * 1024
#: Most integration steps a spec may ask for, (duration + settle) / step: the integrator keeps
#: the whole history (four arrays of steps × coordinates), ~0.7 GB for 23 coordinates.
MAX_STEPS = 1_000_000
#: Bounds that keep every later computation finite: |gravity| m/s², |corner coordinate| m,
#: |suspension matrix entry| SI, |pose angle| degrees (100 turns).
MAX_GRAVITY = 1000.0
MAX_CORNER = 1000.0
MAX_MATRIX_ENTRY = 1e15
MAX_POSE_DEG = 36000.0
#: Largest actuator torque limit, N·m (the largest industrial joint drives are ~1e5 N·m).
MAX_EFFORT = 1e9
#: Lowest suspension target frequency and PD bandwidth, Hz (below it a suspension would sag
#: by kilometres, PD gains J (2π f)² underflow towards zero).
MIN_FREQUENCY = 0.01


@dataclass(frozen=True)
class ModelSpec:
    """Which URDF, and the roles of its links and joints.

    Attributes:
        urdf: path of the URDF file (resolved relative to the sidecar); with ``model.arm``,
            the arm's own URDF file (its meshes are resolved from it).
        vehicle_link: root link of the URDF, the vehicle body.
        tip_link: link whose origin is the payload point (the "tip").
        arm_joints: the actuated joints (revolute, continuous or prismatic), base to tip.
        held_joints: (name, value) of the movable joints held still at a value (rad, or m
            for a prismatic joint), in the URDF's order: gripper fingers, a torso, wheels
            (`flexmm.model.held_joints`); they are fixed joints in ``urdf_text``.
        gravity: gravity acceleration in the world frame, m/s².
        arm: with ``model.arm``, the arm mounted on ``vehicle.body`` (an example-robot-data
            name or a URDF path).
        urdf_text: the URDF flexmm uses when it is not the file's: with ``model.arm`` and
            ``vehicle.body``, the combined URDF (vehicle body + arm); with held joints, the
            URDF with them fixed. Built in memory: nothing is written while a spec is parsed.
    """

    urdf: Path
    vehicle_link: str
    tip_link: str
    arm_joints: tuple[str, ...]
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    arm: str | None = None
    urdf_text: str | None = field(default=None, repr=False)
    held_joints: tuple[tuple[str, float], ...] = ()


@dataclass(frozen=True)
class SuspensionSpec:
    """Vehicle suspension: linear springs and dampers between vehicle and ground.

    ``model = "targets"``: corner springs (one per corner point, stiffnesses kx, ky, kz in
    the world axes, equal at every corner) scaled so that the rigid vehicle + arm + payload
    at ``design_pose`` has the X-, Y- and Z-dominated natural frequencies given; damping is
    modal, ``damping_ratio`` in every one of the six rigid-body modes.
    ``model = "matrices"``: explicit 6x6 stiffness (N/m, N·m/rad) and damping matrices on the
    vehicle's pose deviation (translation then rotation, vehicle frame).
    A ``[vehicle.suspension.nonlinear]`` table (corner springs only, not with a locked
    vehicle) gives the corners a nonlinear vertical law (`flexmm.model.corner_law`): its
    keys are the fields of `CornerLaw`; absent, the suspension is linear.

    Attributes:
        locked: vehicle welded to the ground (no suspension DOF).
        model: "targets" or "matrices".
        frequency_x, frequency_y, frequency_z: target frequencies, Hz.
        damping_ratio: modal damping ratio of the six rigid-body modes.
        corners: spring attachment points in the vehicle frame, m.
        design_pose: "A" or "B", the arm pose at which the targets hold.
        stiffness, damping: 6x6 matrices for ``model = "matrices"``.
        nonlinear: the corner law, or None for the linear springs.
    """

    locked: bool = False
    model: str = "targets"
    frequency_x: float = 10.0
    frequency_y: float = 10.0
    frequency_z: float = 1.5
    damping_ratio: float = 0.65
    corners: tuple[tuple[float, float, float], ...] = ()
    design_pose: str = "A"
    stiffness: np.ndarray | None = field(default=None, compare=False)
    damping: np.ndarray | None = field(default=None, compare=False)
    nonlinear: CornerLaw | None = None

    @property
    def footprint(self) -> tuple[float, float]:
        """(wheelbase, track): the corners' extent along the vehicle's x and y axes, m."""
        xy = np.array(self.corners, dtype=float).reshape(-1, 3)[:, :2]
        if len(xy) == 0:
            raise ModelError("the suspension has no corners (a footprint needs them)")
        extent = xy.max(axis=0) - xy.min(axis=0)
        return float(extent[0]), float(extent[1])

    def with_footprint(self, wheelbase: float, track: float) -> SuspensionSpec:
        """The suspension with its corners moved so that their footprint (`footprint`) is
        ``wheelbase`` x ``track`` (m): x and y scaled about the footprint's centre, heights
        kept."""
        corners = np.array(self.corners, dtype=float)
        now = self.footprint
        for axis, (new, old) in enumerate(zip((wheelbase, track), now, strict=True)):
            if not (math.isfinite(new) and new > 0):
                raise ValueError(f"a footprint of positive finite size, m: got {new!r}")
            if old <= 0:
                raise ModelError("the corners span no footprint along the vehicle's x or y")
            centre = 0.5 * (corners[:, axis].max() + corners[:, axis].min())
            corners[:, axis] = centre + (corners[:, axis] - centre) * (new / old)
        moved = tuple((float(x), float(y), float(z)) for x, y, z in corners)
        return replace(self, corners=moved)


@dataclass(frozen=True)
class ControlSpec:
    """Joint control: PD designed on the rigid model plus feed-forward.

    ``Kp = J (2π f_b)²``, ``Kd = 2 ζ J (2π f_b)`` with ``J`` the diagonal of the fixed-base
    rigid joint-space inertia at ``design_pose``.

    Attributes:
        bandwidth: f_b, Hz.
        damping_ratio: ζ.
        feedforward: "gravity" (fixed-base rigid model, the paper's), "none" or
            "inverse_dynamics" (full rigid inverse dynamics of the command).
        design_pose: "A" or "B".
        effort_limits: the actuators' torque limits, N·m, one per arm joint (None: the
            URDF's ``<limit effort>``); runs report the peak torque against them.
    """

    bandwidth: float = 10.0
    damping_ratio: float = 0.707
    feedforward: str = "gravity"
    design_pose: str = "A"
    effort_limits: tuple[float, ...] | None = None


@dataclass(frozen=True)
class MotionSpec:
    """The commanded point-to-point motion A → B.

    Attributes:
        pose_a, pose_b: joint angles of the arm joints, rad (None when the sidecar gives
            none: the run must then be given its own command).
        duration: time of the motion, s.
        profile: "quintic" (minimum jerk), "cycloidal" or "cubic".
        settle: time simulated after the motion ends, s.
    """

    pose_a: tuple[float, ...] | None
    pose_b: tuple[float, ...] | None
    duration: float = 2.5
    profile: str = "quintic"
    settle: float = 0.5


@dataclass(frozen=True)
class SimulationSpec:
    """Integration options.

    Attributes:
        step: fixed time step, s.
        integrator: "newmark" (average acceleration).
        term_step: interval at which M, C, K, F are formed, s; in between they are
            interpolated (cubic). 0 forms them at every step. The default, 20 ms, samples
            the manoeuvre's smooth variation (seconds) densely; the interpolation changes
            the results by < 1e-6 relative (tests/dynamics/test_speed_paths.py).
    """

    step: float = 1e-3
    integrator: str = "newmark"
    term_step: float = 0.02


@dataclass(frozen=True)
class FlexibleLinkSpec:
    """A link to be modelled as a finite-element tube (used by the flexible dynamics).

    Attributes:
        link: URDF link name.
        elements: number of beam elements.
        normal_modes: fixed-interface normal modes kept by Craig-Bampton.
        outer_diameter, inner_diameter: tube section, m.
        youngs_modulus: Pa; poisson_ratio: -; density: kg/m³.
        damping_ratio: modal structural damping ratio.
        tube_start, tube_end: where the tube runs in the link frame, m (default: from the
            joint to the distal interface); ends away from an interface are joined to it
            by a rigid offset (an elbow offset such as a UR5's).
        boundary_dofs: DOFs of the distal interface kept as Craig-Bampton constraint modes
            (default all six; a DOF left out is not followed by the bodies beyond the
            interface, see `flexmm.dynamics.interface_participation`), names from ux uy uz
            rx ry rz in the link axes.
        joint_stiffness: 6 stiffnesses (N/m ×3, N·m/rad ×3, link axes) of the joint's shaft
            and bearings between the joint and the tube, or None for a rigid joint.
        urdf_tube: (outer diameter m, inner diameter m, density kg/m³) of the tube the URDF
            link's inertial includes. The rest of the link (its inertial minus that tube,
            tuned onto it: motors, cables, bolts) is its nonstructural part, which stays
            when the tube changes, so the link's mass properties follow its tube, in every
            model (rigid ones too; `flexmm.dynamics.flexible.link_mass_properties`). None:
            the URDF inertial is the link's whatever its tube (the tube is tuned to it).
    """

    link: str
    elements: int = 10
    normal_modes: int = 2
    outer_diameter: float = 0.2
    inner_diameter: float = 0.196
    youngs_modulus: float = 69e9
    poisson_ratio: float = 0.33
    density: float = 2700.0
    damping_ratio: float = 0.02
    boundary_dofs: tuple[str, ...] = ("ux", "uy", "uz", "rx", "ry", "rz")
    joint_stiffness: tuple[float, ...] | None = None
    tube_start: tuple[float, float, float] | None = None
    tube_end: tuple[float, float, float] | None = None
    urdf_tube: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class RobotSpec:
    """Everything flexmm needs besides the URDF's own content."""

    file: Path
    model: ModelSpec
    suspension: SuspensionSpec
    control: ControlSpec
    motion: MotionSpec
    simulation: SimulationSpec
    flexible: tuple[FlexibleLinkSpec, ...] = ()

    def pose(self, name: str) -> np.ndarray:
        """Joint angles of pose "A" or "B", rad.

        Raises:
            SpecError: the sidecar gives no such pose (``motion.pose_a_deg`` /
                ``pose_b_deg``).
        """
        value = self.motion.pose_a if name == "A" else self.motion.pose_b
        if value is None:
            key = "motion.pose_a_deg" if name == "A" else "motion.pose_b_deg"
            raise SpecError(
                str(self.file),
                key,
                f"pose {name} (the A → B command or a design pose uses it)",
                MISSING,
            )
        return np.array(value)

    @property
    def has_poses(self) -> bool:
        return self.motion.pose_a is not None and self.motion.pose_b is not None


class _Table:
    """A TOML table with the file and key path it came from, for precise errors."""

    def __init__(self, file: str, data: Mapping[str, Any], prefix: str = ""):
        self.file = file
        self.data = data
        self.prefix = prefix
        self.used: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.prefix}{name}"

    def fail(self, name: str, expected: str, got: object = None) -> SpecError:
        return SpecError(self.file, self.key(name), expected, got)

    def has(self, name: str) -> bool:
        return name in self.data

    def raw(self, name: str, default: Any = ...) -> Any:
        self.used.add(name)
        if name not in self.data:
            if default is ...:
                raise self.fail(name, "a value (the key is required)", MISSING)
            return default
        return self.data[name]

    def table(self, name: str, required: bool = True) -> _Table:
        if required and name not in self.data:
            raise self.fail(name, f"a [{self.key(name)}] table{self._near(name)}", MISSING)
        value = self.raw(name, {})
        if not isinstance(value, Mapping):
            raise self.fail(name, "a table", value)
        return _Table(self.file, value, f"{self.key(name)}.")

    def _near(self, name: str, known: Iterable[str] | None = None) -> str:
        """ ", did you mean 'x'?" for the closest key (present ones, or ``known``)."""
        pool = [str(k) for k in (self.data if known is None else known) if str(k) != name]
        close = difflib.get_close_matches(name, pool, n=1, cutoff=0.75)
        return f"; '{self.key(close[0])}' is there: a typo?" if close else ""

    def number(
        self,
        name: str,
        default: Any = ...,
        *,
        low: float | None = None,
        high: float | None = None,
        low_open: bool = False,
    ) -> float:
        value = self.raw(name, default)
        return self._check_number(name, value, low, high, low_open)

    def _check_number(
        self, name: str, value: object, low: float | None, high: float | None, low_open: bool
    ) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(name, "a number", value)
        try:
            value = float(value)
        except OverflowError:  # an integer beyond the float range
            raise self.fail(name, "a finite number", value) from None
        if not math.isfinite(value):
            raise self.fail(name, "a finite number", value)
        bound = []
        if low is not None:
            bound.append(f"{'>' if low_open else '≥'} {low:g}")
        if high is not None:
            bound.append(f"≤ {high:g}")
        if (low is not None and (value < low or (low_open and value == low))) or (
            high is not None and value > high
        ):
            raise self.fail(name, "a number " + " and ".join(bound), value)
        return value

    def integer(self, name: str, default: Any = ..., *, low: int = 0, high: int = 10**6) -> int:
        value = self.raw(name, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(name, "an integer", value)
        if not low <= value <= high:
            raise self.fail(name, f"an integer from {low} to {high}", value)
        return int(value)

    def boolean(self, name: str, default: Any = ...) -> bool:
        value = self.raw(name, default)
        if not isinstance(value, bool):
            raise self.fail(name, "true or false", value)
        return value

    def string(self, name: str, default: Any = ..., choices: tuple[str, ...] = ()) -> str:
        value = self.raw(name, default)
        if not isinstance(value, str) or not value:
            raise self.fail(name, "a non-empty string", value)
        if choices and value not in choices:
            raise self.fail(name, "one of " + ", ".join(repr(c) for c in choices), value)
        return value

    def numbers(
        self,
        name: str,
        default: Any = ...,
        *,
        length: int | None = None,
        bound: float | None = None,
    ) -> tuple[Any, ...]:  # Any: callers know the length they asked for
        """A list of numbers; ``bound`` limits each one's magnitude."""
        value = self.raw(name, default)
        if not isinstance(value, (list, tuple)):
            raise self.fail(name, "a list of numbers", value)
        if length is not None and len(value) != length:
            raise self.fail(name, f"a list of {length} numbers", value)
        low = None if bound is None else -bound
        return tuple(
            self._check_number(f"{name}[{i}]", v, low, bound, False) for i, v in enumerate(value)
        )

    def matrix(self, name: str, shape: tuple[int, int], *, bound: float) -> np.ndarray:
        """A matrix of numbers of magnitude at most ``bound``."""
        value = self.raw(name)
        expected = f"a {shape[0]}x{shape[1]} matrix (list of {shape[0]} rows of {shape[1]} numbers)"
        if not isinstance(value, (list, tuple)) or len(value) != shape[0]:
            raise self.fail(name, expected, value)
        rows = []
        for i, row in enumerate(value):
            if not isinstance(row, (list, tuple)) or len(row) != shape[1]:
                raise self.fail(name, expected, value)
            rows.append(
                [
                    self._check_number(f"{name}[{i}][{j}]", v, -bound, bound, False)
                    for j, v in enumerate(row)
                ]
            )
        return np.array(rows, dtype=float)

    def strings(self, name: str, default: Any = ...) -> tuple[str, ...]:
        value = self.raw(name, default)
        if not isinstance(value, (list, tuple)) or not value:
            raise self.fail(name, "a non-empty list of names", value)
        for v in value:
            if not isinstance(v, str) or not v:
                raise self.fail(name, "a non-empty list of names", value)
        if len(set(value)) != len(value):
            raise self.fail(name, "names without repetition", value)
        return tuple(value)

    def finish(self) -> None:
        """Refuse keys nobody asked for: a typo must not be silently ignored; the nearest
        known key is suggested."""
        unknown = sorted(set(self.data) - self.used, key=str)
        if unknown:
            name = str(unknown[0])
            close = difflib.get_close_matches(name, sorted(self.used), n=1, cutoff=0.6)
            hint = f"did you mean '{self.key(close[0])}'? " if close else ""
            value = self.data[unknown[0]]
            raise SpecError(
                self.file,
                self.key(name),
                f"no such key ({hint}known: " + ", ".join(sorted(self.used)) + ")",
                "a table" if isinstance(value, Mapping) else value,
            )


def _check_spd(table: _Table, name: str, matrix: np.ndarray, *, semi: bool) -> None:
    if not np.allclose(matrix, matrix.T, rtol=1e-9, atol=1e-9 * np.abs(matrix).max()):
        raise table.fail(name, "a symmetric matrix", matrix.tolist())
    eig = np.linalg.eigvalsh(0.5 * (matrix + matrix.T))
    tol = 1e-12 * max(1.0, np.abs(eig).max())
    if (semi and eig.min() < -tol) or (not semi and eig.min() <= tol):
        kind = "positive semi-definite" if semi else "positive definite"
        raise table.fail(name, f"a {kind} matrix (eigenvalues {eig.round(6).tolist()})")


def _effort_limits(c: _Table, n: int) -> tuple[float, ...] | None:
    """``control.effort_limits``: n positive torques, N·m (absent: the URDF's)."""
    if not c.has("effort_limits"):
        return None
    values = c.numbers("effort_limits", length=n, bound=MAX_EFFORT)
    for i, value in enumerate(values):
        if value <= 0:
            raise c.fail(f"effort_limits[{i}]", "a positive torque, N·m", value)
    return values


def _suspension(t: _Table, vehicle_locked: bool | None) -> SuspensionSpec:
    """``[vehicle.suspension]``; a locked vehicle (``vehicle.locked`` or its own ``locked``)
    needs no corners, targets or matrices: a run that unlocks it must give them."""
    locked = t.boolean("locked", False if vehicle_locked is None else vehicle_locked)
    if vehicle_locked is not None and locked != vehicle_locked:
        raise t.fail("locked", f"the same as vehicle.locked ({vehicle_locked}), or absent", locked)
    model = t.string("model", "targets", ("targets", "matrices"))
    if locked and not any(t.has(k) for k in ("corners", "stiffness", "damping")):
        for key in ("frequency_x", "frequency_y", "frequency_z", "damping_ratio", "design_pose"):
            t.raw(key, None)
        t.used.update({"corners", "stiffness", "damping", "nonlinear"})
        if t.has("nonlinear"):
            raise t.fail("nonlinear", "no nonlinear suspension on a locked vehicle", "a table")
        t.finish()
        return SuspensionSpec(locked=True, model=model)
    damping_ratio = t.number("damping_ratio", 0.65, low=0.0, high=5.0)
    design_pose = t.string("design_pose", "A", ("A", "B"))
    if model == "targets":
        # Bounds: below 0.01 Hz a spring carrying the robot would sag by kilometres.
        fx = t.number("frequency_x", 10.0, low=MIN_FREQUENCY, high=1000.0, low_open=True)
        fy = t.number("frequency_y", 10.0, low=MIN_FREQUENCY, high=1000.0, low_open=True)
        fz = t.number("frequency_z", 1.5, low=MIN_FREQUENCY, high=1000.0, low_open=True)
        raw = t.raw("corners")
        if not isinstance(raw, (list, tuple)) or len(raw) < 3:
            raise t.fail("corners", "a list of at least 3 points [x, y, z] (m)", raw)
        corners = tuple(
            t.numbers(f"corners[{i}]", c, length=3, bound=MAX_CORNER) for i, c in enumerate(raw)
        )
        xy = np.array(corners)[:, :2]
        if np.linalg.matrix_rank(xy - xy.mean(axis=0), tol=1e-6) < 2:
            raise t.fail("corners", "points that span an area in the vehicle's x-y plane", raw)
        nonlinear = _corner_law(t.table("nonlinear"), locked) if t.has("nonlinear") else None
        t.used.add("nonlinear")
        t.finish()
        return SuspensionSpec(
            locked, model, fx, fy, fz, damping_ratio, corners, design_pose, nonlinear=nonlinear
        )
    if t.has("nonlinear"):
        raise t.fail(
            "nonlinear",
            "no nonlinear corner law with model = 'matrices' (the law acts on corner springs; "
            "use model = 'targets' with corners)",
            "a table",
        )
    stiffness = t.matrix("stiffness", (6, 6), bound=MAX_MATRIX_ENTRY)
    damping = t.matrix("damping", (6, 6), bound=MAX_MATRIX_ENTRY)
    _check_spd(t, "stiffness", stiffness, semi=False)
    _check_spd(t, "damping", damping, semi=True)
    stiffness.setflags(write=False)
    damping.setflags(write=False)
    t.finish()
    return SuspensionSpec(
        locked,
        model,
        damping_ratio=damping_ratio,
        design_pose=design_pose,
        stiffness=stiffness,
        damping=damping,
    )


def _corner_law(t: _Table, locked: bool) -> CornerLaw:
    """``[vehicle.suspension.nonlinear]``: the keys of `CornerLaw`, its defaults."""
    if locked:
        raise SpecError(
            t.file,
            t.prefix.rstrip("."),
            "no nonlinear suspension on a locked vehicle (it has no suspension DOF)",
            "a table",
        )
    default = CornerLaw()
    breakpoints = t.numbers("breakpoints", list(default.breakpoints), bound=1e300)
    ratios = t.numbers("stiffness_ratios", list(default.stiffness_ratios) * (len(breakpoints) + 1))
    travel = t.number("bump_stop_travel") if t.has("bump_stop_travel") else None
    t.used.add("bump_stop_travel")
    try:
        law = CornerLaw(
            breakpoints=breakpoints,
            stiffness_ratios=ratios,
            bump_stop_travel=travel,
            bump_stop_ratio=t.number("bump_stop_ratio", default.bump_stop_ratio),
            lift_off=t.boolean("lift_off", default.lift_off),
            contact_ramp=t.number("contact_ramp", default.contact_ramp),
            exact_geometry=t.boolean("exact_geometry", default.exact_geometry),
        )
    except SpecError as exc:  # the law names its key; the file is the spec's
        raise SpecError(t.file, exc.key, exc.expected, exc.got) from None
    t.finish()
    return law


def _flexible(t: _Table, link: str) -> FlexibleLinkSpec:
    out = FlexibleLinkSpec(
        link=link,
        elements=t.integer("elements", 10, low=1, high=100_000),
        normal_modes=t.integer("normal_modes", 2, low=0, high=1000),
        outer_diameter=t.number("outer_diameter", 0.2, low=0.0, high=100.0, low_open=True),
        inner_diameter=t.number("inner_diameter", 0.196, low=0.0, high=100.0),
        youngs_modulus=t.number("youngs_modulus", 69e9, low=0.0, high=1e13, low_open=True),
        poisson_ratio=t.number("poisson_ratio", 0.33, low=-0.99, high=0.5),
        density=t.number("density", 2700.0, low=0.0, high=1e6, low_open=True),
        damping_ratio=t.number("damping_ratio", 0.02, low=0.0, high=1.0),
        boundary_dofs=t.strings("boundary_dofs", ["ux", "uy", "uz", "rx", "ry", "rz"]),
        joint_stiffness=None,
    )
    for name in out.boundary_dofs:
        if name not in ("ux", "uy", "uz", "rx", "ry", "rz"):
            raise t.fail("boundary_dofs", "names from ux, uy, uz, rx, ry, rz", name)
    for key in ("tube_start", "tube_end"):
        if t.has(key):
            change: dict[str, Any] = {key: t.numbers(key, length=3)}
            out = replace(out, **change)
        else:
            t.used.add(key)
    if t.has("urdf_tube"):
        tube = t.table("urdf_tube")
        outer = tube.number("outer_diameter", low=0.0, high=100.0, low_open=True)
        inner = tube.number("inner_diameter", low=0.0, high=100.0)
        if inner >= outer:
            raise tube.fail("inner_diameter", f"less than outer_diameter ({outer:g} m)", inner)
        density = tube.number("density", low=0.0, high=1e6, low_open=True)
        tube.finish()
        out = replace(out, urdf_tube=(outer, inner, density))
    else:
        t.used.add("urdf_tube")
    if t.has("joint_stiffness"):
        values = t.numbers("joint_stiffness", length=6)
        if min(values) <= 0:
            raise t.fail("joint_stiffness", "6 positive stiffnesses (N/m, N·m/rad)", values)
        out = replace(out, joint_stiffness=values)
    else:
        t.used.add("joint_stiffness")
    if out.inner_diameter >= out.outer_diameter:
        raise t.fail(
            "inner_diameter",
            f"less than outer_diameter ({out.outer_diameter:g} m)",
            out.inner_diameter,
        )
    t.finish()
    return out


def _urdf_names(
    urdf: Path, file: str, text: str | None = None
) -> tuple[set[str], dict[str, str], str]:
    """Link names, joint types by name and the root link of a URDF (the file, or ``text``
    whose meshes are the file's), after the safe checks of
    `flexmm.model.urdf_check.check_urdf` (ModelError naming the file and element at fault)."""
    if not urdf.is_file():
        raise SpecError(file, "model.urdf", "an existing URDF file", str(urdf))
    # a mounted text's links were checked, with their warnings, as the arm's file was read
    summary = check_urdf(urdf, text=text, warn=text is None)
    return set(summary.links), summary.joint_types, summary.root


#: URDF joint types an arm joint may have (`flexmm.model.robot` builds them).
ARM_JOINT_TYPES = ("revolute", "continuous", "prismatic")


def _held_joints(
    m: _Table, joints: Mapping[str, str], arm_joints: tuple[str, ...]
) -> tuple[tuple[str, float], ...]:
    """model.held_joints: {joint = value} (rad, or m for a prismatic joint), checked
    against the URDF's joint types; the values' limits are checked by `held_urdf`."""
    t = m.table("held_joints", required=False)
    held = []
    for name in list(t.data):
        kind = joints.get(name)
        if kind is None:
            raise t.fail(name, f"a joint of the URDF{t._near(name, joints)}", name)
        if kind not in HELD_JOINT_TYPES:
            raise t.fail(name, f"a movable joint ({', '.join(HELD_JOINT_TYPES)}); it is {kind}")
        if name in arm_joints:
            raise t.fail(name, "a joint that is not also in model.arm_joints", name)
        held.append((name, t.number(name, low=-1e6, high=1e6)))
    t.finish()
    return tuple(held)


def with_urdf(spec: RobotSpec, urdf: str | Path) -> RobotSpec:
    """``spec`` with its URDF replaced by the file ``urdf`` (a mounted arm's text dropped),
    checked as the spec's own is: safe XML, a tree, meshes inside their folders, and the
    spec's vehicle link, tip link and arm joints among its names.

    Raises:
        SpecError: ``urdf`` is not a file, or lacks one of the spec's names.
        ModelError: the URDF itself is malformed.
    """
    path = Path(urdf).resolve()
    links, joints, _ = _urdf_names(path, str(path))
    missing = [
        name for name in (spec.model.vehicle_link, spec.model.tip_link) if name not in links
    ] + [name for name in spec.model.arm_joints if name not in joints]
    if missing:
        raise SpecError(
            str(path),
            "model.urdf",
            f"a URDF with the spec's links and joints ({', '.join(missing)} missing)",
            path.name,
        )
    text = None
    if spec.model.held_joints:  # the new file's joints are held as the spec holds them
        try:
            text = held_urdf(path, None, dict(spec.model.held_joints))
        except ModelError as exc:
            raise SpecError(
                str(path), "model.held_joints", f"joints held within their limits ({exc})"
            ) from exc
    model = replace(spec.model, urdf=path, urdf_text=text)
    return replace(spec, model=model)


def _arm_urdf(m: _Table, top: _Table, arm: str, base: Path, file: str) -> tuple[Path, str | None]:
    """The URDF file of ``model.arm`` and, when ``vehicle.body`` is given, the text of the
    arm mounted on it (`flexmm.model.mounting.mounted_urdf`, in memory)."""
    from flexmm.model.mounting import VehicleBody, arm_urdf_path, mounted_urdf

    try:
        path = arm_urdf_path(arm, base)
    except ModelError as exc:
        raise m.fail(
            "arm", f"an existing URDF file or an example-robot-data robot ({exc})", arm
        ) from exc
    vehicle = top.data.get("vehicle", {})
    if not isinstance(vehicle, Mapping) or "body" not in vehicle:
        return path, None
    b = (
        _Table(file, vehicle["body"], "vehicle.body.")
        if isinstance(vehicle["body"], Mapping)
        else None
    )
    if b is None:
        raise SpecError(file, "vehicle.body", "a table", vehicle["body"])
    inertia = b.numbers("inertia", length=3)
    if min(inertia) <= 0:
        raise b.fail("inertia", "3 positive principal inertias (kg·m²)", list(inertia))
    low, mid, high = sorted(inertia)
    if low + mid < high * (1 - 1e-9):
        raise b.fail(
            "inertia",
            "3 principal inertias of a real body (each at most the sum of the other two: "
            "I1 + I2 ≥ I3, kg·m²)",
            list(inertia),
        )
    size = b.numbers("size", length=3)
    if min(size) <= 0:
        raise b.fail("size", "3 positive box dimensions (m)", list(size))
    body = VehicleBody(
        mass=b.number("mass", low=0.0, high=1e7, low_open=True),
        inertia=inertia,
        size=size,
        mount_xyz=b.numbers("mount_xyz", length=3),
        mount_rpy=b.numbers("mount_rpy", [0.0, 0.0, 0.0], length=3),
        name=b.string("name", "vehicle"),
    )
    b.finish()
    return path, mounted_urdf(path, body)


#: Deepest nesting of tables and arrays a sidecar may have (the deepest key flexmm reads,
#: vehicle.suspension.corners[i][j], is 5 levels down).
MAX_NESTING = 16


def _check_nesting(data: Mapping[str, Any], file: str) -> None:
    """Refuse tables or arrays nested deeper than `MAX_NESTING` (walked without recursion:
    a 1000-deep table header must give a SpecError, not a RecursionError)."""
    stack: list[tuple[Any, str, int]] = [(data, "", 0)]
    while stack:
        value, path, depth = stack.pop()
        if depth > MAX_NESTING:
            raise SpecError(
                file,
                shorten(path.lstrip("."), 120),
                f"tables and arrays nested at most {MAX_NESTING} deep",
                f"more than {MAX_NESTING} levels",
            )
        if isinstance(value, Mapping):
            stack.extend((v, f"{path}.{k}", depth + 1) for k, v in value.items())
        elif isinstance(value, (list, tuple)):
            stack.extend((v, f"{path}[{i}]", depth + 1) for i, v in enumerate(value))


def parse_spec(data: Mapping[str, Any], file: str | Path = "<spec>") -> RobotSpec:
    """Build a `RobotSpec` from already-parsed TOML data; relative paths are taken from
    the folder of ``file``."""
    file = str(file)
    if not isinstance(data, Mapping):
        raise SpecError(file, "<file>", "a TOML document (a table of tables)", type(data).__name__)
    _check_nesting(data, file)
    base = Path(file).parent if file != "<spec>" else Path.cwd()
    top = _Table(file, data)
    m = top.table("model")
    arm = None
    urdf_text = None
    if m.has("arm"):
        if m.has("urdf"):
            raise m.fail("urdf", "either model.urdf or model.arm, not both", data["model"]["urdf"])
        arm = m.string("arm")
        arm_path, urdf_text = _arm_urdf(m, top, arm, base, file)
        urdf_name = str(arm_path)
    else:
        urdf_name = m.string("urdf")
    if "\x00" in urdf_name:
        raise m.fail("urdf", "a file path (without NUL characters)", urdf_name)
    try:
        urdf = (base / urdf_name).resolve()
    except (OSError, RuntimeError) as exc:  # e.g. a symlink loop
        raise m.fail("urdf", f"a resolvable file path ({exc})", urdf_name) from exc
    vehicle_link, tip_link = m.string("vehicle_link"), m.string("tip_link")
    arm_joints = m.strings("arm_joints")
    gravity = m.numbers("gravity", [0.0, 0.0, -9.81], length=3, bound=MAX_GRAVITY)
    links, joints, root = _urdf_names(urdf, file, urdf_text)
    held = _held_joints(m, joints, arm_joints)
    if held:
        try:
            urdf_text = held_urdf(urdf, urdf_text, dict(held))
        except ModelError as exc:
            raise m.fail("held_joints", f"joints held within their limits ({exc})") from exc
        links, joints, root = _urdf_names(urdf, file, urdf_text)
    model = ModelSpec(
        urdf=urdf,
        vehicle_link=vehicle_link,
        tip_link=tip_link,
        arm_joints=arm_joints,
        gravity=gravity,
        arm=arm,
        urdf_text=urdf_text,
        held_joints=held,
    )
    m.finish()
    if model.vehicle_link not in links:
        raise m.fail(
            "vehicle_link",
            f"a link of {urdf.name} ({', '.join(sorted(links))})",
            model.vehicle_link,
        )
    if model.vehicle_link != root:
        raise m.fail("vehicle_link", f"the URDF's root link '{root}'", model.vehicle_link)
    if model.tip_link not in links:
        raise m.fail(
            "tip_link", f"a link of {urdf.name} ({', '.join(sorted(links))})", model.tip_link
        )
    for name in model.arm_joints:
        if joints.get(name) not in ARM_JOINT_TYPES:
            movable = sorted(k for k, v in joints.items() if v in ARM_JOINT_TYPES)
            raise m.fail(
                "arm_joints",
                f"revolute, continuous or prismatic joints of {urdf.name} "
                f"({', '.join(movable)}); '{name}' is {joints.get(name, 'not a joint')}",
                list(model.arm_joints),
            )
    n = len(model.arm_joints)
    prismatic = [name for name in model.arm_joints if joints[name] == "prismatic"]

    vehicle = top.table("vehicle", required=False)
    vehicle.used.add("body")  # read with model.arm (`_arm_urdf`)
    if arm is None and vehicle.has("body"):
        raise vehicle.fail(
            "body", "no vehicle.body unless model.arm names an arm to mount", "a table"
        )
    vehicle_locked = vehicle.boolean("locked") if vehicle.has("locked") else None
    vehicle.used.add("locked")
    sus = vehicle.data.get("suspension")
    if vehicle_locked and isinstance(sus, Mapping) and isinstance(sus.get("nonlinear"), Mapping):
        raise vehicle.fail(
            "locked",
            "false with a [vehicle.suspension.nonlinear] table (a locked vehicle has no "
            "suspension for the law to act on)",
            vehicle_locked,
        )
    suspension = _suspension(
        vehicle.table("suspension", required=not vehicle_locked), vehicle_locked
    )
    vehicle.finish()

    c = top.table("control", required=False)  # every key has a default
    control = ControlSpec(
        bandwidth=c.number("bandwidth", 10.0, low=MIN_FREQUENCY, high=1000.0, low_open=True),
        damping_ratio=c.number("damping_ratio", 0.707, low=0.0, high=10.0, low_open=True),
        feedforward=c.string("feedforward", "gravity", FEEDFORWARD_KINDS),
        design_pose=c.string("design_pose", "A", ("A", "B")),
        effort_limits=_effort_limits(c, n),
    )
    c.finish()

    mo = top.table("motion", required=False)  # poses only for the A → B command

    def pose(key: str) -> tuple[float, ...] | None:
        """motion.pose_X (SI: rad, m for prismatic joints) or motion.pose_X_deg (degrees,
        for arms without prismatic joints)."""
        deg = f"{key}_deg"
        mo.used.update((key, deg))
        if mo.has(key) and mo.has(deg):
            raise mo.fail(deg, f"either motion.{key} (rad, m) or motion.{deg}, not both")
        if mo.has(key):
            return mo.numbers(key, length=n, bound=math.radians(MAX_POSE_DEG))
        if not mo.has(deg):
            return None
        if prismatic:
            raise mo.fail(
                deg,
                f"motion.{key} in SI units (rad, and m for the prismatic joints "
                f"{', '.join(prismatic)}) instead: a prismatic joint has no degrees",
            )
        return tuple(math.radians(v) for v in mo.numbers(deg, length=n, bound=MAX_POSE_DEG))

    motion = MotionSpec(
        pose_a=pose("pose_a"),
        pose_b=pose("pose_b"),
        duration=mo.number("duration", 2.5, low=0.0, high=3600.0, low_open=True),
        profile=mo.string("profile", "quintic", PROFILES),
        settle=mo.number("settle", 0.5, low=0.0, high=3600.0),
    )
    mo.finish()

    s = top.table("simulation", required=False)
    simulation = SimulationSpec(
        step=s.number("step", 1e-3, low=0.0, high=motion.duration, low_open=True),
        integrator=s.string("integrator", "newmark", INTEGRATORS),
        term_step=s.number("term_step", 0.02, low=0.0, high=motion.duration),
    )
    span = motion.duration + motion.settle
    if span / simulation.step > MAX_STEPS:
        raise s.fail(
            "step",
            f"at most {MAX_STEPS} steps over duration + settle = {span:g} s, "
            f"i.e. a step ≥ {span / MAX_STEPS:.3g} s",
            simulation.step,
        )
    s.finish()

    f = top.table("flexible", required=False)
    flexible = []
    for link in list(f.data):
        if link not in links:
            raise f.fail(link, f"a link of {urdf.name} ({', '.join(sorted(links))})", link)
        flexible.append(_flexible(f.table(link), link))
    f.finish()
    top.finish()
    return RobotSpec(Path(file), model, suspension, control, motion, simulation, tuple(flexible))


def load_spec(path: str | Path) -> RobotSpec:
    """Read and validate a sidecar TOML file (at most `MAX_SPEC_BYTES`, UTF-8)."""
    path = Path(path)
    if not path.is_file():
        raise SpecError(str(path), "<file>", "an existing sidecar TOML file", str(path))
    try:
        with path.open("rb") as handle:
            raw = handle.read(MAX_SPEC_BYTES + 1)
    except OSError as exc:
        raise SpecError(str(path), "<file>", f"a readable file ({exc.strerror or exc})") from exc
    if len(raw) > MAX_SPEC_BYTES:
        raise SpecError(str(path), "<file>", f"a sidecar of at most {MAX_SPEC_BYTES} bytes")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SpecError(str(path), "<file>", f"UTF-8 text ({exc})") from exc
    return load_spec_text(text, path)


def load_spec_text(text: str, path: str | Path) -> RobotSpec:
    """Read and validate sidecar TOML ``text`` as if it were the file ``path`` (relative
    paths are taken from its folder)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(str(path), "<file>", f"valid TOML ({exc})") from exc
    except RecursionError as exc:  # tomllib recurses once per nested array or inline table
        raise SpecError(str(path), "<file>", "valid TOML without deeply nested values") from exc
    return parse_spec(data, path)

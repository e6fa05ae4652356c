"""Simulation by the perturbation method, and the conversion of any run to a result.

`simulate` starts from the static equilibrium of the perturbation equations at t = 0
(K(0) x₀ = F(0), the nominal motion being at rest then; with nonlinear terms f, e.g. the
nonlinear suspension, K(0) x₀ − F(0) − f(x₀, 0) = 0 by Newton's method), integrates them
with Newmark's method (Newton-iterated with nonlinear terms) and evaluates the outputs with
the nonlinear kinematics of the perturbed configuration q_n(t) ⊕ x(t).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import itertools
import os
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import fields, is_dataclass
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import IO, Any, Protocol, runtime_checkable

import numpy as np
import pinocchio as pin
import scipy.linalg

from flexmm.dynamics.controller import MeasuredState
from flexmm.dynamics.nonlinear import NonlinearForce, nonlinear_forces
from flexmm.dynamics.perturbation import TermHistory
from flexmm.dynamics.streaming import Block, TermStream, march
from flexmm.dynamics.system import RobotSystem
from flexmm.dynamics.validity import (
    RUNAWAY_FACTOR,
    THRESHOLDS,
    VALIDITY_MODES,
    ValidityTracker,
    check_validity,
    linearisation_validity,
)
from flexmm.errors import DivergenceError, FlexmmWarning, SpecError
from flexmm.model.batched_kinematics import FrameTranslations, Integrator, supports
from flexmm.model.spec import MAX_STEPS
from flexmm.results import ARRAY_FIELDS, ResultWriter, SimulationResult
from flexmm.spatial import quaternion_rotations

__all__ = [
    "Progress",
    "result_from_configurations",
    "run_metadata",
    "simulate",
    "static_equilibrium",
    "term_history",
]


@runtime_checkable
class _PDGains(Protocol):
    """What the metadata records of a PD-type controller (`flexmm.control.pd.PDController`
    and its subclasses; dynamics does not import control)."""

    kp: np.ndarray
    kd: np.ndarray
    feedforward_kind: str


class Progress:
    """Progress of one run on stderr, fit for where it goes.

    On a terminal, a live bar redrawn in place: ``label [#####.....] 50%``. In a log (not a
    terminal), a few timestamped lines: one when the run is done, with its wall time, and
    one every `LOG_INTERVAL` seconds of a long run, so that ``flexmm paper`` writes a line a
    case instead of a line a quarter. ``--quiet`` passes no `Progress` at all.
    """

    #: Seconds between two lines of a long run in a log.
    LOG_INTERVAL = 30.0

    def __init__(self, label: str, stream: IO[str] | None = None, width: int = 30):
        self.label = label
        self.stream = stream or sys.stderr
        self.width = width
        self._shown = -1
        self._start = time.monotonic()
        self._last_line = self._start
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def __call__(self, fraction: float) -> None:
        percent = int(100 * fraction)
        if percent == self._shown:
            return
        self._shown = percent
        if self._tty:
            filled = int(self.width * fraction)
            bar = "#" * filled + "." * (self.width - filled)
            end = "\n" if percent >= 100 else ""
            self.stream.write(f"\r{self.label:<28} [{bar}] {percent:3d}%{end}")
        else:
            now = time.monotonic()
            stamp = time.strftime("%H:%M:%S")
            if percent >= 100:
                self.stream.write(f"{stamp} {self.label}: done in {now - self._start:.1f} s\n")
            elif now - self._last_line >= self.LOG_INTERVAL:
                self.stream.write(f"{stamp} {self.label}: {percent}%\n")
            else:
                return
            self._last_line = now
        self.stream.flush()


def _jsonable(value: Any) -> Any:
    if is_dataclass(value) and not isinstance(value, type):
        # field by field (what ``asdict`` gives, without its deep copy: 4 ms for a spec)
        return {f.name: _jsonable(getattr(value, f.name)) for f in fields(value)}
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    return value


def _sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@functools.cache
def _version(name: str) -> str:
    try:
        return importlib_metadata.version(name)
    except importlib_metadata.PackageNotFoundError:
        return "unknown"


def run_metadata(system: RobotSystem, method: str, step: float, **extra: Any) -> dict[str, Any]:
    """Every input of a run, JSON-ready: spec, files and their hashes, options, versions."""
    spec = system.spec
    meta: dict[str, Any] = {
        "method": method,
        "step_s": step,
        "t_end_s": system.t_end,
        "locked": system.locked,
        "gravity": system.gravity,
        "prescribed_joints": system.controller is None,
        # their values are m and their efforts N, not rad and N·m
        "prismatic_joints": [
            name
            for name, prismatic in zip(
                system.models.joint_names, system.models.prismatic, strict=False
            )
            if prismatic
        ],
        "spec": _jsonable(spec),
        "spec_sha256": _sha256(spec.file) if Path(spec.file).is_file() else None,
        "urdf_sha256": _sha256(spec.model.urdf),
        "options": _jsonable(system.options),
        "versions": {name: _version(name) for name in ("flexmm", "pin", "numpy", "scipy")},
    }
    controller = system.controller
    if isinstance(controller, _PDGains):
        meta["controller"] = {
            "type": type(controller).__name__,
            "kp_Nm_per_rad": _jsonable(controller.kp),
            "kd_Nms_per_rad": _jsonable(controller.kd),
            "feedforward": controller.feedforward_kind,
            **_controller_settings(controller),
        }
    if system.reference is not None:
        meta["corrected_command"] = True  # the tip target is the reference command's
    design = system.suspension_design
    if design is not None:
        susp = design.suspension
        meta["suspension"] = {
            "frequencies_Hz": _jsonable(design.frequencies),
            "dominant": list(design.dominant),
            "corner_stiffness_N_per_m": _jsonable(susp.corner_stiffness),
            "damping": _jsonable(susp.damping),
            "linear_stiffness": _jsonable(susp.linear_stiffness()),
            "nominal_vehicle_pose": _jsonable(system.nominal.vehicle_placement().homogeneous),
        }
    text = spec.model.urdf_text
    if text is not None:  # a mounted arm: the combined URDF by its hash, not its 30 kB
        meta["spec"]["model"]["urdf_text"] = None
        meta["mounted_urdf_sha256"] = hashlib.sha256(text.encode()).hexdigest()
    meta.update(_jsonable(extra))
    return meta


def _controller_settings(controller: object) -> dict[str, Any]:
    """A dataclass controller's own settings beyond the PD's (feedback gains, λ², the
    sensor's bandwidth, delay, noise, range and seed), the ones that define it."""
    if not is_dataclass(controller):
        return {}
    skip = {"kp", "kd", "feedforward_kind"}
    out = {
        f.name: _jsonable(getattr(controller, f.name))
        for f in fields(controller)
        if f.compare and f.init and f.name not in skip
    }
    inner = getattr(controller, "inner", None)
    if inner is not None:
        out["inner"] = {"type": type(inner).__name__, **_controller_settings(inner)}
    return out


def _rotation_vectors(quaternions: np.ndarray) -> np.ndarray:
    """Rotation vectors (log₃, rad) of unit quaternions (N, 4), (x, y, z, w)."""
    q = quaternions * np.where(quaternions[:, 3:] < 0, -1.0, 1.0)  # w ≥ 0: angle ≤ π
    sine = np.linalg.norm(q[:, :3], axis=1)
    angle = 2 * np.arctan2(sine, q[:, 3])
    # angle / sin(angle/2) → 2 as the angle → 0
    scale = np.where(sine > 1e-12, angle / np.where(sine > 1e-12, sine, 1.0), 2.0)
    return np.asarray(q[:, :3] * scale[:, None], dtype=float)


def result_from_configurations(
    system: RobotSystem,
    times: np.ndarray,
    configurations: np.ndarray,
    joint_torque: np.ndarray,
    metadata: dict[str, Any],
    extra: dict[str, np.ndarray] | None = None,
) -> SimulationResult:
    """Outputs of a run given the actual Pinocchio configurations (n, nq) over time.

    The commanded tip is the rigid forward kinematics of the commanded joint angles with the
    vehicle at its initial (t = 0) pose; ``tip_error_vehicle_frame`` (in ``extra``) uses the
    vehicle's actual pose at each instant instead, i.e. the arm's own error. ``extra``'s
    arrays have a row a sample.
    """
    arrays = _HeldArrays(len(times))
    outputs = _Outputs(system, times, arrays)
    outputs.add(0, configurations)
    arrays.hold("joint_torque", np.array(joint_torque, dtype=float))  # copies: the result's
    for name, value in (extra or {}).items():
        arrays.hold(name, np.array(value))
    return arrays.commit(system.models.joint_names, metadata)


class _HeldArrays:
    """A run's arrays held in memory, a row a sample, filled block by block: the in-memory
    counterpart of `flexmm.results.ResultWriter` (same methods), whose arrays the result
    takes over without a copy."""

    def __init__(self, samples: int):
        self.samples = samples
        self.arrays: dict[str, np.ndarray] = {}

    def __enter__(self) -> _HeldArrays:
        return self

    def __exit__(self, *exc_info: object) -> None:
        pass

    def declare(self, name: str, row_shape: tuple[int, ...] = ()) -> None:
        self.arrays[name] = np.zeros((self.samples, *row_shape))

    def write(self, start: int, **rows: np.ndarray) -> None:
        for name, value in rows.items():
            self.arrays[name][start : start + len(value)] = value

    def hold(self, name: str, values: np.ndarray) -> None:
        """An array known whole, held as it is (the result takes it over)."""
        self.arrays[name] = values

    def read(self, name: str) -> np.ndarray:
        return self.arrays[name]

    def commit(self, joint_names: tuple[str, ...], metadata: dict[str, Any]) -> SimulationResult:
        fields = {name: self.arrays.pop(name) for name in ARRAY_FIELDS}
        # nothing else holds these arrays: the result takes them over (no second copy)
        return SimulationResult._adopt(
            **fields, joint_names=joint_names, extra=self.arrays, metadata=metadata
        )


_Arrays = _HeldArrays | ResultWriter


class _Outputs:
    """The kinematic outputs of a run, computed block by block (`add`) and written into the
    run's arrays (`_HeldArrays`, or a `ResultWriter` streaming to disk): the actual tip
    (forward kinematics of the actual configuration), the commanded one (rigid forward
    kinematics of the (reference) command, elastic joints at rest, vehicle at its pose at
    t = 0), their distance, the vehicle's pose and the tip error in the vehicle frame."""

    def __init__(self, system: RobotSystem, times: np.ndarray, arrays: _Arrays):
        self.system = system
        models = system.models
        locked = system.locked
        self.model = models.model(locked)
        self.data = self.model.createData()
        self.tip = models.tip_frame(locked)
        self.models, self.locked = models, locked
        # the tip at every step of a block at once, where the model's joints allow
        self.tips = FrameTranslations(self.model, self.tip) if supports(self.model) else None
        self.times = times
        self.arrays = arrays
        target = system.trajectory if system.reference is None else system.reference
        # the (reference) command's configuration at t = 0, vehicle at its reference pose
        self.q_ref = models.configuration(locked, target.many(times[:1])[0][0])
        nj = models.n_joints
        arrays.hold("t", times)  # the grid itself (held: no second 8 bytes a step)
        for name, row in (
            ("q_cmd", (nj,)),
            ("q", (nj,)),
            ("tip_position", (3,)),
            ("tip_position_cmd", (3,)),
            ("tip_error", ()),
            ("vehicle_pose", (6,)),
            ("tip_error_vehicle_frame", ()),  # |actual − commanded tip carried by the vehicle|
        ):
            arrays.declare(name, row)
        # the vehicle's rotation and position at t = 0 (None: locked, or not yet added)
        self.origin: tuple[np.ndarray, np.ndarray] | None = None

    def add(self, start: int, configurations: np.ndarray) -> None:
        """The outputs at steps start .. start + len(configurations) − 1."""
        model, data, tip = self.model, self.data, self.tip
        count = len(configurations)
        times = self.times[start : start + count]
        system = self.system
        q_cmd = system.trajectory.many(times)[0]  # (only read: the arrays' write copies it)
        q_target = q_cmd if system.reference is None else system.reference.many(times)[0]
        # rigid forward kinematics of the (reference) command: elastic joints at rest
        commanded = np.tile(self.q_ref, (count, 1))
        self.models.set_joints(self.locked, commanded, q_target)
        if self.tips is not None:
            tip_actual = self.tips.translations(configurations)
            tip_local_cmd = self.tips.translations(commanded)
        else:
            tip_actual, tip_local_cmd = np.zeros((count, 3)), np.zeros((count, 3))
            for j, (q, q_commanded) in enumerate(zip(configurations, commanded, strict=True)):
                pin.forwardKinematics(model, data, q)
                tip_actual[j] = pin.updateFramePlacement(model, data, tip).translation
                pin.forwardKinematics(model, data, q_commanded)
                tip_local_cmd[j] = pin.updateFramePlacement(model, data, tip).translation
        arm = self.models.joint_values(self.locked, configurations, near=q_cmd)
        vehicle_pose = np.zeros((count, 6))
        if self.locked:
            tip_vehicle = tip_cmd = tip_local_cmd  # the vehicle stays at its reference pose
        else:
            base = np.array(configurations[:, :7])  # position, quaternion (x, y, z, w)
            rotations = quaternion_rotations(base[:, 3:7])
            positions = base[:, :3]
            vehicle_pose[:, :3] = positions
            vehicle_pose[:, 3:] = _rotation_vectors(base[:, 3:7])
            tip_vehicle = np.einsum("nij,nj->ni", rotations, tip_local_cmd) + positions
            if start == 0:
                self.origin = (rotations[0], positions[0])
            if self.origin is None:
                raise RuntimeError("_Outputs.add: the first block must start at step 0")
            rotation, position = self.origin  # carried by the vehicle's pose at t = 0
            tip_cmd = tip_local_cmd @ rotation.T
            tip_cmd += position
        self.arrays.write(
            start,
            q_cmd=q_cmd,
            q=arm,
            tip_position=tip_actual,
            tip_position_cmd=tip_cmd,
            tip_error=np.linalg.norm(tip_actual - tip_cmd, axis=1),
            vehicle_pose=vehicle_pose,
            tip_error_vehicle_frame=np.linalg.norm(tip_actual - tip_vehicle, axis=1),
        )


def initial_perturbation(system: RobotSystem) -> np.ndarray:
    """Static equilibrium of the perturbation equations at t = 0: K(0) x₀ = F(0) (with the
    system's nonlinear terms f: K(0) x₀ − F(0) − f(x₀, 0) = 0)."""
    times = np.array([0.0])
    return static_equilibrium(
        system.perturbation.history(times), system, nonlinear_forces(system, times)
    )


def simulate(
    system: RobotSystem,
    *,
    step: float | None = None,
    progress: Callable[[float], None] | None = None,
    name: str = "run",
    validity: str = "error",
    out: str | os.PathLike[str] | None = None,
) -> SimulationResult:
    """Integrate the perturbation equations of ``system`` and return its outputs.

    With ``out``, a results folder, the outputs are written into it as the run goes
    (`flexmm.results.ResultWriter`: committed as `SimulationResult.save` would, only once
    the run is complete and checked) instead of being held in memory, so that memory does
    not grow with simulated time at all; the result returned reads its arrays from the
    folder, memory-mapped. The numbers are the same bits either way.

    Every run measures how small its perturbation stayed (`flexmm.dynamics.validity`:
    elastic rotations, deflection over link length, vehicle rotation, joint deviation),
    records it in ``metadata["validity"]`` and, with ``validity="error"`` (the default),
    warns beyond the warn thresholds and raises `ValidityError` beyond the error thresholds;
    ``"warn"`` only warns and ``"off"`` only records (for studies beyond them on purpose). A
    run whose measure passes `flexmm.dynamics.validity.RUNAWAY_FACTOR` × its error
    threshold is stopped at that step with a `DivergenceError`, whatever ``validity`` says.

    The nominal motion does not depend on the perturbation, so M, C, K and F are formed at
    the term samples ahead of the march, a window at a time, interpolated block by block and
    the block integrated by Newmark's average-acceleration method
    (`flexmm.dynamics.streaming`); the coordinates, torques and kinematic outputs are
    written as each block is done, so memory does not grow with simulated time beyond the
    outputs themselves. The system's nonlinear terms
    (`flexmm.dynamics.nonlinear.nonlinear_forces`) are iterated by Newton's method at every
    step; with the nonlinear suspension the result carries
    ``extra["corner_normal_force"]`` (steps, corners; vertical ground force, N) and
    ``metadata["corner_contact"]`` (each corner's max/min normal force and lift-off events,
    read by `flexmm.dynamics.nonlinear.lift_off_events`).
    """
    if validity not in VALIDITY_MODES:
        raise ValueError(f"validity must be one of {VALIDITY_MODES}, got {validity!r}")
    step = system.spec.simulation.step if step is None else float(step)
    if not (np.isfinite(step) and 0 < step <= system.t_end):
        raise SpecError(
            str(system.spec.file), "simulation.step", f"a step in (0, {system.t_end}] s", step
        )
    if system.t_end / step > MAX_STEPS:
        raise SpecError(
            str(system.spec.file),
            "simulation.step",
            f"at most {MAX_STEPS} steps over {system.t_end:g} s",
            step,
        )
    times = np.arange(max(1, round(system.t_end / step)) + 1) * step
    _check_sensor_step(system, step)
    arrays: _Arrays = _HeldArrays(len(times)) if out is None else ResultWriter(out, len(times))
    with arrays:  # a writer not committed (an error, an interrupt) leaves ``out`` as it was
        return _integrate(system, times, step, arrays, progress, name, validity)


def _integrate(
    system: RobotSystem,
    times: np.ndarray,
    step: float,
    arrays: _Arrays,
    progress: Callable[[float], None] | None,
    name: str,
    validity: str,
) -> SimulationResult:
    """`simulate`'s run on the grid ``times`` (s), its outputs written into ``arrays``."""
    pert = system.perturbation
    layout = pert.layout
    first = pert.history(times[:1])
    noise = None
    if system.controller is not None:
        noise = system.controller.sensor_noise(times, first.F.shape[1])
    stream = TermStream(
        pert.history,
        times,
        system.spec.simulation.term_step,
        system.trajectory.duration,
        noise=noise,
        first=first,
    )
    if noise is not None:
        first = _with_noise(first, noise[:1])
    nonlinear = nonlinear_forces(system, times)
    x0 = static_equilibrium(first, system, nonlinear)
    prescribed = layout.joints if system.controller is None else None
    n = layout.size
    names = layout.names + tuple(f"sensor_state_{i}" for i in range(len(x0) - n))
    sink = _RunSink(system, times, len(x0), arrays, newton=bool(nonlinear))
    tracker = ValidityTracker(system)
    march(
        stream.blocks(),
        x0,
        np.zeros_like(x0),
        sink,
        step,
        prescribed=prescribed,
        names=names,
        progress=progress,
        total_steps=len(times) - 1,
        nonlinear=nonlinear,
        runaway=lambda start, t, x: _stop_runaway(system, tracker, start, t, x),
    )
    if progress is not None and len(times) == 1:  # pragma: no cover - one instant only
        progress(1.0)
    meta = run_metadata(system, "perturbation", step, case=name)
    # the march measured each block as it came; a run it did not march (every coordinate
    # prescribed) is measured here
    report = (
        tracker.report()
        if tracker.steps == len(times)
        else linearisation_validity(system, times, sink.states())
    )
    meta["validity"] = report.as_dict()
    check_validity(report, validity, source=name)
    if nonlinear:
        meta["newton"] = {
            "terms": [type(term).__name__ for term in nonlinear],
            "max_iterations": int(sink.iterations.max()),
            "total_iterations": int(sink.iterations.sum()),
        }
    for term in nonlinear:
        record = getattr(term, "report", None)
        if callable(record):  # what the term records of the run, e.g. the corner contact
            records, info = record(times, sink.states())
            for key, value in records.items():
                arrays.hold(key, np.array(value))  # its own copy
            meta.update(_jsonable(info))
    return arrays.commit(system.models.joint_names, meta)


class _RunSink:
    """Writes each integrated block of `flexmm.dynamics.streaming.march` into the run's
    arrays as it comes: coordinates and rates (and the controller's sensor states), joint
    torques (the prescribed joints' holding forces, or the controller's
    τ_ff − G_q x − G_v v) and the kinematic outputs (forward kinematics of q_n(t) ⊕ x(t));
    the block's terms are then dropped."""

    def __init__(
        self, system: RobotSystem, times: np.ndarray, size: int, arrays: _Arrays, *, newton: bool
    ):
        self.system = system
        self.pert = system.perturbation
        self.arrays = arrays
        # Newton iterations a step, only with nonlinear terms (``newton``): not in the result
        self.iterations = np.zeros(len(times) if newton else 0, dtype=int)
        self.outputs = _Outputs(system, times, arrays)
        n = self.pert.layout.size
        self.n, self.sensors = n, size - n
        arrays.declare("joint_torque", (len(self.pert.layout.joints),))
        arrays.declare("coordinates", (n,))
        arrays.declare("coordinate_rates", (n,))
        if self.sensors:
            arrays.declare("sensor_states", (self.sensors,))
            arrays.declare("sensor_state_rates", (self.sensors,))
        # q_nom(t) ⊕ x(t) at every step of a block at once, where the model's joints allow
        self.integrator = Integrator(self.pert.model) if supports(self.pert.model) else None

    def states(self) -> np.ndarray:
        """The state x (steps, coordinates + sensor states) of the steps written so far."""
        coordinates = self.arrays.read("coordinates")
        if not self.sensors:
            return coordinates
        return np.hstack([coordinates, self.arrays.read("sensor_states")])

    def __call__(self, block: Block) -> None:
        start = block.start
        stop = start + len(block.terms.t)
        terms = block.terms
        if self.system.controller is None:
            torques = block.reaction[:, self.pert.layout.joints]
        else:
            torques = (
                terms.feedforward
                - np.einsum("njc,nc->nj", terms.gain_q, block.x)
                - np.einsum("njc,nc->nj", terms.gain_v, block.v)
            )
        n = self.n
        rows = {
            "joint_torque": torques,
            "coordinates": block.x[:, :n],
            "coordinate_rates": block.v[:, :n],
        }
        if self.sensors:
            rows.update(sensor_states=block.x[:, n:], sensor_state_rates=block.v[:, n:])
        self.arrays.write(start, **rows)
        if block.newton_iterations is not None:
            self.iterations[start:stop] = block.newton_iterations
        pert = self.pert
        model = pert.model
        nominal_q = self.system.nominal.configurations(terms.t)
        full = np.zeros((len(terms.t), pert.n_full))
        full[:, pert.kept] = block.x[:, : pert.size]
        if self.integrator is not None:
            configurations = self.integrator.integrate(nominal_q, full[:, : model.nv])
        else:
            configurations = np.array(
                [pin.integrate(model, nominal_q[k], full[k, : model.nv]) for k in range(len(full))]
            )
        self.outputs.add(start, configurations)


def _stop_runaway(
    system: RobotSystem, tracker: ValidityTracker, start: int, times: np.ndarray, x: np.ndarray
) -> None:
    """The block's measures into ``tracker``, and a `DivergenceError` at its first step
    (grid step ``start`` + k) where the run left the linear model by `RUNAWAY_FACTOR` × an
    error threshold."""
    runaway = tracker.add(times, x)
    if runaway is not None:
        k, quantity, where, value = runaway
        raise DivergenceError(
            float(times[k]), start + k, where, value, _runaway_hint(system, quantity, value)
        )


def _runaway_hint(system: RobotSystem, quantity: str, value: float) -> str:
    """What a run that ran away most likely met: by the quantity and by what drove it."""
    limit = RUNAWAY_FACTOR * THRESHOLDS[quantity][1]
    head = f"{quantity} {value:.3g}, beyond {limit:g} ({RUNAWAY_FACTOR:g}× its error threshold)"
    if system.controller is None and not system.options.geometric_stiffening:
        return (
            f"{head}: the joints are prescribed and geometric stiffening is off: a spinning "
            "link softens under its centrifugal term and runs away above its first frequency "
            "(SystemOptions(geometric_stiffening=True))"
        )
    cause = {
        "elastic_rotation_rad": "the flexible links are far too soft for this motion's loads "
        "(their youngs_modulus, tube sections and joint_stiffness)",
        "deflection_over_length": "the flexible links are far too soft for this motion's loads "
        "(their youngs_modulus, tube sections and joint_stiffness)",
        "vehicle_rotation_rad": "the suspension is far too soft for the arm's loads (its "
        "frequency targets or matrices)",
        "joint_deviation_rad": "the joints do not follow the command",
    }[quantity]
    if system.controller is None:
        return f"{head}: {cause}; the joints are prescribed, so no controller is at fault"
    return (
        f"{head}: {cause}, or the closed loop is unstable (controller gains, sensor delay: "
        "flexmm.control.stability.closed_loop_spectrum)"
    )


def _with_noise(history: TermHistory, noise: np.ndarray) -> TermHistory:
    force = np.array(history.F)
    force[:, force.shape[1] - noise.shape[1] :] += noise
    return dataclasses.replace(history, F=force)


def _check_sensor_step(system: RobotSystem, step: float) -> None:
    """Warn when the step cannot resolve the controller's sensor filter (Newmark's period
    error grows as (ωh)²/12: 2 % at ωh = 0.5)."""
    sensor = getattr(system.controller, "sensor", None)
    if sensor is None:
        return
    omega = sensor.highest_frequency()
    if omega * step > 0.5:
        warnings.warn(
            f"the sensor's fastest state ({omega / (2 * np.pi):.0f} Hz) is poorly resolved by "
            f"the step {step:g} s (ωh = {omega * step:.2f} > 0.5); use a step below "
            f"{0.5 / omega:.2g} s",
            FlexmmWarning,
            stacklevel=3,
        )


def term_history(
    system: RobotSystem,
    times: np.ndarray,
    step: float,
    history: Callable[[np.ndarray], TermHistory] | None = None,
) -> TermHistory:
    """M, C, K, F at every step, whole-run arrays: formed directly when
    ``simulation.term_step`` is not larger than the step, otherwise formed at the term
    samples and interpolated (not-a-knot cubic, piecewise between the start and end of the
    motion, where the command's higher derivatives jump), as the streaming engine does
    window by window. ``history``: what forms them at given times (default the system's
    `PerturbationModel.history`; e.g. their derivatives, `flexmm.dynamics.sensitivity`)."""
    term_step = system.spec.simulation.term_step
    history = system.perturbation.history if history is None else history
    if term_step <= step:
        return history(times)
    duration = system.trajectory.duration
    edges = [0.0, *([duration] if 0 < duration < times[-1] else []), times[-1]]
    samples = np.unique(
        np.concatenate(
            [
                np.linspace(lo, hi, max(4, int(np.ceil((hi - lo) / term_step)) + 1))
                for lo, hi in itertools.pairwise(edges)
            ]
        )
    )
    return history(samples).resampled(times, breaks=tuple(edges[1:-1]))


def static_equilibrium(
    history: TermHistory,
    system: RobotSystem,
    nonlinear: Sequence[NonlinearForce] = (),
    tol: float = 1e-10,
    max_iter: int = 50,
) -> np.ndarray:
    """K(0) x₀ = F(0) on the coordinates that are not prescribed; with nonlinear terms,
    K(0) x₀ − F(0) − Σ f(x₀, 0) = 0 by Newton's method from the linear solution (tangent
    K − Σ ∂f/∂x), converged when the residual is ≤ ``tol`` × the force scale."""
    layout = system.perturbation.layout
    n = history.K.shape[1]  # the coordinates and any sensor states after them
    free = np.ones(n, dtype=bool)
    if system.controller is None:
        free[layout.joints] = False
    x0 = np.zeros(n)
    if not free.any():
        return x0
    stiffness = history.K[0][np.ix_(free, free)]
    if np.linalg.cond(stiffness) > 1e14:
        raise DivergenceError(
            0.0,
            0,
            "static equilibrium",
            float("inf"),
            "the stiffness at t = 0 is singular: nothing holds a coordinate",
        )
    x0[free] = scipy.linalg.solve(stiffness, history.F[0][free])
    if not nonlinear:
        return x0
    zero = np.zeros(n)
    residual = np.zeros(int(free.sum()))
    for iteration in range(max_iter + 1):
        total = np.zeros(n)
        tangent = stiffness.copy()
        for term in nonlinear:
            f, d_x, _ = term.force(0, x0, zero)
            total += f
            if d_x is not None:
                tangent -= d_x[np.ix_(free, free)]
        k_x, load = stiffness @ x0[free], history.F[0][free]
        residual = k_x - load - total[free]
        scale = max(float(np.abs(k_x).max()), float(np.abs(load).max()), 1e-300)
        if not np.isfinite(residual).all():
            break
        if float(np.abs(residual).max()) <= tol * scale:
            for term in nonlinear:
                check = getattr(term, "rest_problem", None)
                problem = None if check is None else check(x0)
                if problem is not None:
                    raise DivergenceError(
                        0.0,
                        iteration,
                        "static equilibrium",
                        float(np.abs(x0).max()),
                        problem,
                        what="static equilibrium (Newton)",
                    )
            return x0
        if iteration < max_iter:
            try:
                x0[free] -= scipy.linalg.solve(tangent, residual)
            except (np.linalg.LinAlgError, scipy.linalg.LinAlgError):
                break  # a singular tangent: nothing holds the vehicle in some direction
    raise DivergenceError(
        0.0,
        max_iter,
        "static equilibrium",
        float(np.abs(residual).max()),
        "Newton's method on the nonlinear static equilibrium did not converge (the vehicle "
        "may tip over: too few wheels on the ground to carry it)",
        what="static equilibrium (Newton)",
    )


def measured_state(
    system: RobotSystem, t: float, q: np.ndarray, v: np.ndarray, command: np.ndarray
) -> MeasuredState:
    """What the joint sensors and an IMU would report in configuration (q, v) at time t;
    the vehicle deviation is taken from its nominal pose at t, like the perturbation
    coordinates. A continuous joint's angle is read within π of ``command`` (the joint
    command at t, rad or m), as an encoder counting turns would."""
    models = system.models
    arm_v = models.arm_v(system.locked)
    joints = models.joint_values(system.locked, q, near=command)
    if system.locked:
        deviation = np.zeros(6)
        twist = np.zeros(6)
    else:
        nominal = system.nominal.vehicle_placement(t)
        deviation = pin.log6(nominal.actInv(pin.XYZQUATToSE3(q[:7]))).vector
        twist = v[:6] - system.nominal.vehicle_twist(t)
    return MeasuredState(joints, v[arm_v], deviation, twist)

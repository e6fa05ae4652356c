"""The plant and the closed loop: everything one simulation needs, built once from a spec.

A system is built in two steps, each done once:

* `build_plant(spec, options, trajectory)`: the spec with the run's `SystemOptions` applied
  (in `SystemOptions.apply`, the one place a run's options rewrite the spec), the Pinocchio
  models, the flexible links, the designed suspension, the nominal motion and the plant's
  perturbation equations (no controller);
* `close_loop(plant, controller)`: a controller made by a `ControllerFactory` from the plant
  (it may read the plant's nominal motion and equations), and the closed-loop equations.

``flexmm.build_system`` (`flexmm.control.system`) does both, with the sidecar's PD as the
default controller. Several controllers on one plant (stability studies, gain margins) share
the plant: `close_loop` is cheap.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from flexmm.dynamics.controller import Controller
from flexmm.dynamics.equilibrium import vehicle_equilibrium
from flexmm.dynamics.flexible_setup import FlexibleSetup, flexible_setup, tube_inertia_changes
from flexmm.dynamics.interface_participation import check_dropped_interface_dofs
from flexmm.dynamics.nominal import NominalMotion, QuasiStaticVehiclePath
from flexmm.dynamics.perturbation import PerturbationModel
from flexmm.dynamics.suspension_design import SuspensionDesign, design_suspension
from flexmm.dynamics.trajectory import JointTrajectory, PointToPoint
from flexmm.errors import MISSING, SpecError
from flexmm.model.joint_limits import check_joint_limits
from flexmm.model.robot import RobotModels, build_models
from flexmm.model.spec import FEEDFORWARD_KINDS, FlexibleLinkSpec, RobotSpec
from flexmm.model.suspension import Suspension

__all__ = [
    "VEHICLE_NOMINAL_KINDS",
    "ControllerFactory",
    "Plant",
    "RobotSystem",
    "SystemOptions",
    "build_plant",
    "close_loop",
    "command_pose",
    "commanded",
    "spec_motion",
    "vehicle_motion",
]

#: How the vehicle's nominal motion is taken: its static equilibrium along the command, or
#: its equilibrium at t = 0 held still.
VEHICLE_NOMINAL_KINDS = ("quasi_static", "stationary")


@dataclass(frozen=True)
class SystemOptions:
    """How one run treats the robot of a spec (the cases S1-S5 differ only in these).

    Attributes:
        locked: vehicle welded to the ground (None: the spec's ``vehicle.locked``).
        gravity: False switches gravity off in the simulated models (and with it the gravity
            feed-forward); the suspension is still designed with gravity on (it is hardware).
        feedforward: the PD's feed-forward kind (None: the spec's ``control.feedforward``).
        vehicle_nominal: one of `VEHICLE_NOMINAL_KINDS`.
        flexible: model the spec's ``[flexible.*]`` links as reduced FE bodies.
        stiffness_scale: multiplies the flexible links' Young's moduli and joint stiffnesses
            (a large value gives the stiff-link limit).
        geometric_stiffening: the flexible links' stiffening K′ by their nominal axial loads
            (paper eq. 4); on by default and for every result, off only for a study of what it
            does.

    Raises:
        ValueError: a value outside its documented range.
    """

    locked: bool | None = None
    gravity: bool = True
    feedforward: str | None = None
    vehicle_nominal: str = "quasi_static"
    flexible: bool = False
    stiffness_scale: float = 1.0
    geometric_stiffening: bool = True

    def __post_init__(self) -> None:
        if self.vehicle_nominal not in VEHICLE_NOMINAL_KINDS:
            raise ValueError(
                f"vehicle_nominal must be one of {VEHICLE_NOMINAL_KINDS}, got "
                f"{self.vehicle_nominal!r}"
            )
        if self.feedforward is not None and self.feedforward not in FEEDFORWARD_KINDS:
            raise ValueError(
                f"feedforward must be one of {FEEDFORWARD_KINDS}, got {self.feedforward!r}"
            )
        scale = self.stiffness_scale
        if isinstance(scale, bool) or not isinstance(scale, (int, float)):
            raise TypeError(f"stiffness_scale must be a number, got {scale!r}")
        if not (math.isfinite(scale) and scale > 0):
            raise ValueError(f"stiffness_scale must be a positive finite factor, got {scale!r}")

    def apply(self, spec: RobotSpec) -> RobotSpec:
        """``spec`` as this run simulates it: locked, feed-forward, gravity and the links'
        stiffness scale written into it (the only place a run's options change a spec)."""
        suspension, control, model = spec.suspension, spec.control, spec.model
        if self.locked is not None:
            suspension = dataclasses.replace(suspension, locked=bool(self.locked))
        if self.feedforward is not None:
            control = dataclasses.replace(control, feedforward=self.feedforward)
        if not self.gravity:
            model = dataclasses.replace(model, gravity=(0.0, 0.0, 0.0))
        flexible = spec.flexible
        if self.stiffness_scale != 1.0:
            flexible = tuple(_scaled(link, self.stiffness_scale) for link in flexible)
        return dataclasses.replace(
            spec, suspension=suspension, control=control, model=model, flexible=flexible
        )


def _scaled(link: FlexibleLinkSpec, scale: float) -> FlexibleLinkSpec:
    joint = link.joint_stiffness
    return dataclasses.replace(
        link,
        youngs_modulus=link.youngs_modulus * scale,
        joint_stiffness=None if joint is None else tuple(k * scale for k in joint),
    )


@dataclass(frozen=True)
class Plant:
    """The robot without its controller: models, command, suspension and equations.

    Attributes:
        spec: the spec as simulated (`SystemOptions.apply` done).
        options: the run's options.
        models: Pinocchio models as simulated (with elastic joints when flexible).
        rigid_models: the rigid robot's models as simulated (the controller's "simple
            fixed-base rigid model"; gravity as simulated).
        hardware: the rigid robot's models with gravity on (what the suspension is
            designed for and the joint limits are checked on).
        trajectory: the commanded joint motion.
        reference: the command the tip error is measured against, when ``trajectory`` is a
            corrected one (None: ``trajectory``).
        suspension_design: the designed suspension (None when locked).
        flexible: the flexible links' setup (None for a rigid robot).
        nominal: the nominal motion; perturbation: the plant's equations (no controller).
        t_end: simulated time, s.
    """

    spec: RobotSpec
    options: SystemOptions
    models: RobotModels
    rigid_models: RobotModels
    hardware: RobotModels
    trajectory: JointTrajectory
    reference: JointTrajectory | None
    suspension_design: SuspensionDesign | None
    flexible: FlexibleSetup | None
    nominal: NominalMotion
    perturbation: PerturbationModel
    t_end: float

    @property
    def locked(self) -> bool:
        return self.spec.suspension.locked

    @property
    def gravity(self) -> bool:
        return self.options.gravity

    @property
    def suspension(self) -> Suspension | None:
        return None if self.suspension_design is None else self.suspension_design.suspension

    @property
    def tip_reference(self) -> JointTrajectory:
        """The command whose rigid forward kinematics is the tip's target."""
        return self.trajectory if self.reference is None else self.reference

    def pose(self, name: str) -> np.ndarray:
        """Pose "A" or "B" (rad): the sidecar's, else the command's start or end."""
        return command_pose(self.spec, self.trajectory, name)

    @property
    def designed_suspension(self) -> tuple[np.ndarray, SuspensionDesign] | None:
        """(the pose it was designed at, the suspension design), `vehicle_motion`'s
        ``designed`` for another command of this plant (None when locked)."""
        if self.suspension_design is None:
            return None
        return self.pose(self.spec.suspension.design_pose), self.suspension_design


def spec_motion(spec: RobotSpec) -> PointToPoint:
    """The spec's A → B motion (its poses, duration and profile): a plant's command unless
    another is given, and a corrected command's tip target."""
    m = spec.motion
    return PointToPoint(tuple(spec.pose("A")), tuple(spec.pose("B")), m.duration, m.profile)


def command_pose(spec: RobotSpec, trajectory: JointTrajectory, name: str) -> np.ndarray:
    """Pose "A" or "B" (rad) of ``spec`` commanded along ``trajectory``: the sidecar's, else
    the command's start or end."""
    value = spec.motion.pose_a if name == "A" else spec.motion.pose_b
    if value is not None:
        return np.array(value)
    return np.asarray(trajectory(0.0 if name == "A" else trajectory.duration)[0], dtype=float)


#: Makes a controller for a plant (the plant's nominal motion and equations are there to be
#: read, e.g. for Jacobians along the path); `close_loop` calls it once.
ControllerFactory = Callable[[Plant], Controller]


@dataclass(frozen=True)
class RobotSystem:
    """A robot ready to simulate: its plant, its controller and the closed-loop equations.

    Attributes:
        plant: the robot without its controller.
        controller: the joint controller (None when the joints are prescribed).
        perturbation: the closed-loop perturbation equations.
    """

    plant: Plant
    controller: Controller | None
    perturbation: PerturbationModel

    # The plant's fields, read through the system (what simulate and the outputs use).
    @property
    def spec(self) -> RobotSpec:
        return self.plant.spec

    @property
    def options(self) -> SystemOptions:
        return self.plant.options

    @property
    def models(self) -> RobotModels:
        return self.plant.models

    @property
    def locked(self) -> bool:
        return self.plant.locked

    @property
    def gravity(self) -> bool:
        return self.plant.gravity

    @property
    def trajectory(self) -> JointTrajectory:
        return self.plant.trajectory

    @property
    def reference(self) -> JointTrajectory | None:
        return self.plant.reference

    @property
    def suspension_design(self) -> SuspensionDesign | None:
        return self.plant.suspension_design

    @property
    def suspension(self) -> Suspension | None:
        return self.plant.suspension

    @property
    def nominal(self) -> NominalMotion:
        return self.plant.nominal

    @property
    def t_end(self) -> float:
        return self.plant.t_end

    @property
    def tip_reference(self) -> JointTrajectory:
        return self.plant.tip_reference


def build_plant(
    spec: RobotSpec,
    options: SystemOptions | None = None,
    trajectory: JointTrajectory | None = None,
    *,
    reference: JointTrajectory | None = None,
) -> Plant:
    """The plant of ``spec`` under ``options``, commanded along ``trajectory`` (default: the
    spec's A → B motion); ``reference``: the command the tip error is measured against when
    ``trajectory`` is a corrected one.

    A flexible link that keeps fewer than its six interface DOFs gets the participation
    check of `flexmm.dynamics.interface_participation` along this motion: a `FlexmmWarning`
    names every dropped DOF that carries 1 % or more of the tip deflection."""
    options = SystemOptions() if options is None else options
    hardware_spec = dataclasses.replace(options, gravity=True).apply(spec)
    spec = options.apply(spec)
    locked = spec.suspension.locked
    hardware = build_models(hardware_spec)
    changes = tube_inertia_changes(spec)
    if changes:  # links whose mass follows their tube (urdf_tube), in the rigid models too
        hardware = hardware.with_link_inertias(changes)
    rigid_models = hardware if options.gravity else hardware.with_gravity(spec.model.gravity)
    flexible = flexible_setup(spec, locked) if options.flexible else None
    models = rigid_models if flexible is None else flexible.models
    if trajectory is None:
        trajectory = spec_motion(spec)
    return _commanded(
        spec, options, hardware, rigid_models, models, flexible, trajectory, reference
    )


def commanded(
    plant: Plant, trajectory: JointTrajectory, *, reference: JointTrajectory | None = None
) -> Plant:
    """``plant`` commanded along ``trajectory`` (its tip measured against ``reference``):
    what `build_plant` of the plant's spec gives, the same numbers, with the plant's models,
    the flexible links' FE models and (at the same design pose) its suspension design
    reused: only the command's part is built again (joint-limit check, vehicle rest and
    path, equations). A planner's builds."""
    return _commanded(
        plant.spec,
        plant.options,
        plant.hardware,
        plant.rigid_models,
        plant.models,
        plant.flexible,
        trajectory,
        reference,
        plant.designed_suspension,
    )


def _commanded(
    spec: RobotSpec,
    options: SystemOptions,
    hardware: RobotModels,
    rigid_models: RobotModels,
    models: RobotModels,
    flexible: FlexibleSetup | None,
    trajectory: JointTrajectory,
    reference: JointTrajectory | None,
    designed: tuple[np.ndarray, SuspensionDesign] | None = None,
) -> Plant:
    """The plant of ``spec`` (options applied) on its built models, along ``trajectory``
    (``designed``: `vehicle_motion`'s)."""
    locked = spec.suspension.locked
    t_end = trajectory.duration + spec.motion.settle
    step = spec.simulation.step  # the limits are checked on the integration grid
    check_joint_limits(
        hardware,
        trajectory,
        t_end,
        source=str(spec.file),
        key="motion",
        step=step if 0 < step <= t_end else None,
    )
    design, vehicle_pose, vehicle_path = vehicle_motion(
        spec, options, hardware, models, trajectory, t_end, designed
    )
    nominal = NominalMotion(models, locked, trajectory, vehicle_pose, vehicle_path)
    suspension = None if design is None else design.suspension
    plant = Plant(
        spec=spec,
        options=options,
        models=models,
        rigid_models=rigid_models,
        hardware=hardware,
        trajectory=trajectory,
        reference=reference,
        suspension_design=design,
        flexible=flexible,
        nominal=nominal,
        perturbation=PerturbationModel(
            nominal,
            suspension,
            None,
            flexible,
            geometric_stiffening=options.geometric_stiffening,
        ),
        t_end=t_end,
    )
    if flexible is not None:
        # a link keeping fewer than six interface DOFs: warn for each dropped one that
        # carries >= 1 % of the tip deflection along this motion (issue 18)
        check_dropped_interface_dofs(plant)
    return plant


def vehicle_motion(
    spec: RobotSpec,
    options: SystemOptions,
    hardware: RobotModels,
    models: RobotModels,
    trajectory: JointTrajectory,
    t_end: float,
    designed: tuple[np.ndarray, SuspensionDesign] | None = None,
) -> tuple[SuspensionDesign | None, np.ndarray | None, QuasiStaticVehiclePath | None]:
    """The vehicle's part of a plant (all None when locked): the suspension designed on the
    rigid ``hardware`` models (gravity on: it is hardware), the vehicle's rest at t = 0
    (XYZQUAT) and, for ``options.vehicle_nominal == "quasi_static"``, its path of static
    equilibrium along the command, on ``models`` (as simulated). ``designed``: (pose, the
    design of this spec's suspension at that pose), reused when the command's design pose is
    that pose (the design is a function of the pose alone).

    Raises:
        SpecError: a suspension by targets without corner points.
    """
    if spec.suspension.locked:
        return None, None, None
    susp = spec.suspension
    if susp.model == "targets" and not susp.corners:
        raise SpecError(
            str(spec.file),
            "vehicle.suspension.corners",
            "corner points [x, y, z] (m) for a run on the suspension (the sidecar's "
            "vehicle is locked and gives none)",
            MISSING,
        )
    pose = command_pose(spec, trajectory, susp.design_pose)
    if designed is not None and np.array_equal(designed[0], pose):
        design = designed[1]
    else:
        design = design_suspension(susp, hardware, pose)
    vehicle_pose = vehicle_equilibrium(models, design.suspension, trajectory(0.0)[0])[:7]
    vehicle_path = None
    if options.vehicle_nominal == "quasi_static":
        vehicle_path = QuasiStaticVehiclePath(models, design.suspension, trajectory, t_end)
    return design, vehicle_pose, vehicle_path


def close_loop(plant: Plant, controller: ControllerFactory | None) -> RobotSystem:
    """``plant`` under the controller ``controller(plant)``; None: the joints are driven
    kinematically along the command (prescribed, no controller)."""
    made = None if controller is None else controller(plant)
    if made is not None and not isinstance(made, Controller):
        raise TypeError(
            f"a controller factory must return a flexmm Controller, got {type(made).__name__}"
        )
    perturbation = PerturbationModel(
        plant.nominal,
        plant.suspension,
        made,
        plant.flexible,
        geometric_stiffening=plant.options.geometric_stiffening,
    )
    return RobotSystem(plant, made, perturbation)

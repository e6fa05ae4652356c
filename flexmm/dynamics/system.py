"""Everything one simulation needs, built once from a spec and the case's options."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from flexmm.control.base import Controller
from flexmm.control.pd import design_pd
from flexmm.dynamics.equilibrium import vehicle_equilibrium
from flexmm.dynamics.flexible_setup import flexible_setup
from flexmm.dynamics.interface_participation import check_dropped_interface_dofs
from flexmm.dynamics.nominal import NominalMotion, QuasiStaticVehiclePath
from flexmm.dynamics.perturbation import PerturbationModel
from flexmm.dynamics.trajectory import JointTrajectory, PointToPoint
from flexmm.errors import SpecError
from flexmm.model.joint_limits import check_joint_limits
from flexmm.model.robot import RobotModels, build_models
from flexmm.model.spec import FEEDFORWARD_KINDS, RobotSpec
from flexmm.model.suspension_design import SuspensionDesign, design_suspension

__all__ = ["RobotSystem", "build_system", "with_controller"]


@dataclass(frozen=True)
class RobotSystem:
    """A robot ready to simulate: models, command, suspension, controller, equations.

    Attributes:
        spec: the (possibly modified) spec it was built from.
        models: Pinocchio models (gravity as simulated).
        locked: vehicle welded to the ground.
        gravity: gravity on.
        trajectory: the commanded joint motion.
        suspension_design: the designed suspension (None when locked).
        controller: the joint controller (None when joints are prescribed).
        nominal: nominal motion; perturbation: the assembled equations.
        t_end: simulated time, s.
    """

    spec: RobotSpec
    models: RobotModels
    locked: bool
    gravity: bool
    trajectory: JointTrajectory
    suspension_design: SuspensionDesign | None
    controller: Controller | None
    nominal: NominalMotion
    perturbation: PerturbationModel
    t_end: float
    reference: JointTrajectory | None = None

    @property
    def tip_reference(self) -> JointTrajectory:
        """The command whose rigid forward kinematics is the tip's target: ``reference`` when
        the controller is given a corrected command (compensation), else the command."""
        return self.trajectory if self.reference is None else self.reference

    @property
    def suspension(self):
        return None if self.suspension_design is None else self.suspension_design.suspension


def build_system(
    spec: RobotSpec,
    *,
    locked: bool | None = None,
    gravity: bool = True,
    feedforward: str | None = None,
    trajectory: JointTrajectory | None = None,
    controller: Controller | None = None,
    prescribed: bool = False,
    vehicle_nominal: str = "quasi_static",
    flexible: bool = False,
    stiffness_scale: float = 1.0,
    reference: JointTrajectory | None = None,
) -> RobotSystem:
    """Build a `RobotSystem`.

    Args:
        spec: the robot's sidecar spec.
        locked: override ``spec.suspension.locked``.
        gravity: False switches gravity off (and with it the gravity feed-forward).
        feedforward: override ``spec.control.feedforward``.
        trajectory: a commanded joint trajectory instead of the spec's A → B motion.
        controller: a controller instead of the spec's PD.
        prescribed: drive the joints kinematically along the command (no controller).
        vehicle_nominal: "quasi_static" (the vehicle's nominal motion is its static
            equilibrium along the command) or "stationary" (its equilibrium at t = 0).
        flexible: model the spec's ``[flexible.*]`` links as FE bodies.
        stiffness_scale: multiplies the flexible links' Young's moduli and joint
            stiffnesses (a large value gives the stiff-link limit).
        reference: the command the tip error is measured against when ``trajectory`` is a
            corrected one (default: ``trajectory``).

    A flexible link that keeps fewer than its six interface DOFs gets the participation
    check of `flexmm.dynamics.interface_participation` along this motion: a `FlexmmWarning`
    names every dropped DOF that carries 1 % or more of the tip deflection.
    """
    if vehicle_nominal not in ("quasi_static", "stationary"):
        raise SpecError(
            str(spec.file), "vehicle_nominal", "'quasi_static' or 'stationary'", vehicle_nominal
        )
    locked = spec.suspension.locked if locked is None else bool(locked)
    if feedforward is not None:
        if feedforward not in FEEDFORWARD_KINDS:
            raise SpecError(
                str(spec.file),
                "control.feedforward",
                "one of " + ", ".join(FEEDFORWARD_KINDS),
                feedforward,
            )
        spec = dataclasses.replace(
            spec, control=dataclasses.replace(spec.control, feedforward=feedforward)
        )
    hardware = build_models(spec)
    if not gravity:
        spec = dataclasses.replace(
            spec, model=dataclasses.replace(spec.model, gravity=(0.0, 0.0, 0.0))
        )
    rigid_models = build_models(spec) if not gravity else hardware
    models = rigid_models
    attachments, layout, kept, n_full = (), None, None, None
    if flexible:
        if not spec.flexible:
            raise SpecError(
                str(spec.file),
                "flexible",
                "at least one [flexible.<link>] table for a flexible-link run",
            )
        models, attachments, layout, kept, n_full = flexible_setup(spec, locked, stiffness_scale)
    if trajectory is None:
        m = spec.motion
        trajectory = PointToPoint(m.pose_a, m.pose_b, m.duration, m.profile)
    t_end = trajectory.duration + spec.motion.settle
    check_joint_limits(hardware, trajectory, t_end, source=str(spec.file), key="motion")
    start = trajectory(0.0)[0]
    design = None
    vehicle_pose = None
    vehicle_path = None
    if not locked:
        # The suspension is hardware: designed with gravity on, whatever the case simulates.
        design = design_suspension(
            spec.suspension, hardware, spec.pose(spec.suspension.design_pose)
        )
        vehicle_pose = vehicle_equilibrium(models, design.suspension, start)[:7]
        if vehicle_nominal == "quasi_static":
            vehicle_path = QuasiStaticVehiclePath(models, design.suspension, trajectory, t_end)
    if controller is None and not prescribed:
        controller = design_pd(spec.control, rigid_models, spec.pose(spec.control.design_pose))
    if prescribed:
        controller = None
    nominal = NominalMotion(models, locked, trajectory, vehicle_pose, vehicle_path)
    perturbation = PerturbationModel(
        nominal,
        None if design is None else design.suspension,
        controller,
        attachments,
        layout,
        kept,
        n_full,
    )
    system = RobotSystem(
        spec,
        models,
        locked,
        gravity,
        trajectory,
        design,
        controller,
        nominal,
        perturbation,
        t_end,
        reference,
    )
    if flexible:
        # a link keeping fewer than six interface DOFs: warn for each dropped one that
        # carries >= 1 % of the tip deflection along this motion (issue 18)
        check_dropped_interface_dofs(system)
    return system


def with_controller(system: RobotSystem, controller: Controller) -> RobotSystem:
    """``system`` with another controller (same nominal motion, bodies and suspension); for
    controllers built from the system itself, e.g. `flexmm.control.compensation`."""
    old = system.perturbation
    perturbation = PerturbationModel(
        old.nominal,
        system.suspension,
        controller,
        old.flexible,
        old.layout,
        old.kept,
        old.n_full,
    )
    return dataclasses.replace(system, controller=controller, perturbation=perturbation)

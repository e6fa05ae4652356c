"""One design point: a case's run and its exact sensitivities, the tubes' mass, and the smooth
aggregates the optimiser constrains.

The maximum of the tip error over the run is not differentiable where its peak moves from
one step to another; the constraint is its Kreisselmeier-Steinhauser aggregate

    KS_ρ(y) = max y + (1/ρ) ln Σ_k exp(ρ (y_k − max y)),    max y ≤ KS_ρ(y) ≤ max y + ln N / ρ,

of y = e/M (M the bound): KS ≤ 1 guarantees max e ≤ M, and at an active constraint the true
maximum lies within ln N / ρ of the bound (`KS_RHO` = 400: 1.8 % for the 1,500 steps of S4;
stated in every result). The peak torques likewise: y = ±τ_j / τ_max,j for every joint and
step (smooth, no |·|). Its gradient is Σ_k w_k dy_k/dp, w the softmax weights.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from flexmm.control.pd import spec_pd
from flexmm.control.system import build_system
from flexmm.control.tangent import controller_tangent
from flexmm.design.variables import DesignVariable
from flexmm.dynamics.actuators import effort_limits
from flexmm.dynamics.flexible_setup import FlexibleSetup, flexible_setup
from flexmm.dynamics.sensitivity import (
    NominalTangent,
    SensitivityRun,
    command_tangent,
    lowest_frequency_tangent,
    plant_tangent,
)
from flexmm.dynamics.system import RobotSystem, SystemOptions, spec_motion
from flexmm.dynamics.trajectory import JointTrajectory, PointToPoint
from flexmm.errors import DivergenceError, FlexmmWarning
from flexmm.model.spec import RobotSpec
from flexmm.planner import TOLERANCE, CompensatedCommand
from flexmm.studies.control import planned_command
from flexmm.studies.control_variants import ControllerVariant, controller_variant

__all__ = [
    "COMMAND_STEP",
    "DIFFERENTIATED_CONTROLLERS",
    "KS_RHO",
    "Evaluation",
    "design_system",
    "evaluate",
    "ks_aggregate",
    "lowest_frequency",
    "structural_mass",
    "tube_mass",
]

#: ρ of the KS aggregates (module docstring).
KS_RHO = 400.0


def ks_aggregate(values: np.ndarray, rho: float = KS_RHO) -> tuple[float, np.ndarray]:
    """KS_ρ of ``values`` (any shape) and its weights ∂KS/∂values (same shape, sum 1)."""
    flat = np.asarray(values, dtype=float).ravel()
    top = float(flat.max())
    weights = np.exp(rho * (flat - top))
    total = float(weights.sum())
    return top + math.log(total) / rho, (weights / total).reshape(np.shape(values))


def tube_mass(
    spec: RobotSpec, lengths: dict[str, float], variables: Sequence[DesignVariable]
) -> tuple[float, np.ndarray]:
    """Σ ρ A L of the flexible links' tubes (kg; A = π (D² − d²)/4, L their FE length) and
    its derivative along each variable (kg per unit)."""
    total = 0.0
    gradient = np.zeros(len(variables))
    for f in spec.flexible:
        area = math.pi * (f.outer_diameter**2 - f.inner_diameter**2) / 4
        length = lengths[f.link]
        total += f.density * area * length
        for i, variable in enumerate(variables):
            seed = variable.seeds().links.get(f.link)
            if seed is None:
                continue
            d_area = (
                math.pi
                / 2
                * (f.outer_diameter * seed.outer_diameter - f.inner_diameter * seed.inner_diameter)
            )
            gradient[i] += length * (f.density * d_area + seed.density * area)
    return total, gradient


@dataclass(frozen=True, eq=False)
class Evaluation:
    """A case's outputs at one design and their derivatives (P variables).

    Attributes:
        values: the variables' values (SI).
        structural_mass: the tubes' mass, kg; d_structural_mass: (P,).
        times: (N,) s; tip_error: (N,) m; d_tip_error: (N, P).
        joint_torque: (N, J) N·m; d_joint_torque: (N, J, P); effort_limits: (J,).
        tube_lengths: {link: m}.
        command: the command the run followed when it was given or planned (a corrected
            one), None: the spec's A → B motion.
    """

    values: np.ndarray
    structural_mass: float
    d_structural_mass: np.ndarray
    times: np.ndarray
    tip_error: np.ndarray
    d_tip_error: np.ndarray
    joint_torque: np.ndarray
    d_joint_torque: np.ndarray
    effort_limits: np.ndarray
    tube_lengths: dict[str, float]
    command: JointTrajectory | None = None

    @property
    def max_tip_error(self) -> float:
        return float(self.tip_error.max())

    def tip_constraint(self, bound: float) -> tuple[float, np.ndarray]:
        """KS(e / bound) − 1 (≤ 0: within the bound) and its gradient (P,)."""
        value, weights = ks_aggregate(self.tip_error / bound)
        return value - 1.0, weights @ self.d_tip_error / bound

    def torque_constraint(self) -> tuple[float, np.ndarray]:
        """KS(±τ / τ_max) − 1 over joints with a finite limit (≤ 0: within the limits)."""
        finite = np.isfinite(self.effort_limits)
        if not finite.any():
            return -1.0, np.zeros(len(self.values))
        limits = self.effort_limits[finite]
        tau = self.joint_torque[:, finite] / limits
        d_tau = self.d_joint_torque[:, finite] / limits[None, :, None]
        value, weights = ks_aggregate(np.stack([tau, -tau]))
        gradient = np.einsum("kj,kjp->p", weights[0], d_tau) - np.einsum(
            "kj,kjp->p", weights[1], d_tau
        )
        return value - 1.0, gradient


def _lengths(setup: FlexibleSetup | None) -> dict[str, float]:
    """Each flexible link's tube length (its beams'), m."""
    assert setup is not None
    return {
        item.link.name: float(item.link.body.beam_geometry.lengths.sum())
        for item in setup.attachments
    }


#: The controllers of `flexmm.studies.control_variants.CONTROLLERS` that have a
#: derivative: the feedback laws of `flexmm.control.tangent` (the sidecar's PD, the vehicle
#: feedback on an ideal sensor), each also on the corrected command re-planned for the
#: design (`flexmm.studies.control.planned_command`; its derivative by the stencil of
#: `COMMAND_STEP`). The end-point loop and the sensor models have none.
DIFFERENTIATED_CONTROLLERS = (
    "PD",
    "vehicle feedback",
    "corrected command",
    "corrected + vehicle feedback",
)
#: t of a re-planned command's stencil, relative to the variable's value, as the vehicle's
#: (`flexmm.dynamics.sensitivity.VEHICLE_STEP`): a plan converges to 1e-12 m
#: (`flexmm.planner.TOLERANCE`) on a suspension designed to 1e-9, whose round-off over t is
#: ~3e-7 relative; at t = 1e-2 the stencil's truncation, O(t⁴), put the torques' derivative
#: 2e-6 off on S5 (suspension frequency_z), at 3e-3 it is below 1e-7.
COMMAND_STEP = 3e-3


def check_controller(controller: str, case: str | None = None) -> None:
    """Raises ValueError unless ``controller`` is one of `DIFFERENTIATED_CONTROLLERS` and,
    beyond the PD, ``case`` (when given) is S5, where the controllers act (as `flexmm run`)."""
    if controller not in DIFFERENTIATED_CONTROLLERS:
        raise ValueError(
            f"controller {controller!r} is not differentiated: flexmm design differentiates "
            "the sidecar's PD ('PD') and, on S5, 'vehicle feedback', 'corrected command' and "
            "'corrected + vehicle feedback'; not the end-point loop or the sensor models"
        )
    if case is not None and controller != "PD" and case != "S5":
        raise ValueError(f"controller {controller!r} runs case S5 (as flexmm run), not {case}")


def _variant(controller: str, options: SystemOptions) -> ControllerVariant:
    """The variant of a differentiated ``controller``; a corrected one on the suspension
    (its command is planned for S5)."""
    check_controller(controller)
    variant = controller_variant(controller)
    if variant.corrected and options.locked:
        raise ValueError(f"controller {controller!r} runs case S5 (on the suspension)")
    return variant


def design_system(
    spec: RobotSpec,
    options: SystemOptions,
    controller: str = "PD",
    command: JointTrajectory | None = None,
) -> RobotSystem:
    """The system a design runs: ``spec`` under ``options`` with the controller ``controller``
    (a name of `DIFFERENTIATED_CONTROLLERS`), commanded along ``command`` (None: the spec's
    A → B motion, or the corrected command planned for ``spec`` when ``controller`` says
    so), its tip measured against A → B."""
    variant = _variant(controller, options)
    factory = spec_pd if variant.controller is None else variant.controller(1.0)
    if command is None and variant.corrected:
        command = planned_command(spec).trajectory
    if command is None:
        return build_system(spec, options, controller=factory)
    with warnings.catch_warnings():  # a corrected command may exceed the URDF's rate limit
        warnings.simplefilter("ignore")
        return build_system(spec, options, command, controller=factory, reference=spec_motion(spec))


def evaluate(
    spec: RobotSpec,
    options: SystemOptions,
    variables: Sequence[DesignVariable],
    *,
    derivatives: bool = True,
    controller: str = "PD",
    command: JointTrajectory | None = None,
) -> Evaluation:
    """The run of ``spec`` under ``options`` (`design_system`: ``controller`` along
    ``command``) with the exact derivatives of its tip error and joint torques along every
    variable (`flexmm.dynamics.sensitivity`; without ``derivatives`` they are left zero: the
    run alone).

    A corrected ``controller`` (without ``command``) re-plans the command for the design,
    and its derivative includes the command's: the command re-planned at v + j t for the
    stencil's offsets (t = `COMMAND_STEP` |v|, each plan started from the design's own) and
    the plant along each (`flexmm.dynamics.sensitivity.command_tangent`). A ``command``
    given is held fixed: its own dependence on the design is not differentiated."""
    plan = None
    if command is None and _variant(controller, options).corrected:
        plan = _converged(planned_command, spec)
        command = plan.trajectory
    system = design_system(spec, options, controller, command)
    run = SensitivityRun(system)
    count, joints = run.joint_torque.shape
    d_tip = np.zeros((count, len(variables)))
    d_torque = np.zeros((count, joints, len(variables)))
    for i, variable in enumerate(variables if derivatives else ()):
        seeds = variable.seeds()
        tangent = plant_tangent(
            system.plant, seeds.links, variable.suspension_direction(system.spec)
        )
        if plan is not None:
            tangent = dataclasses.replace(
                tangent, command=_command_part(spec, variable, system, plan)
            )
        assert system.controller is not None
        d_controller = controller_tangent(system.controller, system.plant, tangent, seeds.bandwidth)
        sensitivity = run.derivative(tangent, d_controller)
        d_tip[:, i] = sensitivity.tip_error
        d_torque[:, :, i] = sensitivity.joint_torque
    lengths = _lengths(system.plant.flexible)
    mass, d_mass = tube_mass(spec, lengths, variables)
    limits, _ = effort_limits(system.spec, system.models)
    return Evaluation(
        values=np.array([v.value(spec) for v in variables]),
        structural_mass=mass,
        d_structural_mass=d_mass,
        times=run.times,
        tip_error=run.tip_error,
        d_tip_error=d_tip,
        joint_torque=run.joint_torque,
        d_joint_torque=d_torque,
        effort_limits=np.asarray(limits, dtype=float),
        tube_lengths=lengths,
        command=command,
    )


def _converged(plan: Callable[..., CompensatedCommand], *args, **kwargs) -> CompensatedCommand:
    """``plan(*args, **kwargs)``, a corrected command that converged.

    Raises:
        DivergenceError: it did not (the design is then no point to differentiate)."""
    with warnings.catch_warnings():  # its warning becomes the error
        warnings.simplefilter("ignore", FlexmmWarning)
        planned = plan(*args, **kwargs)
    if not planned.report.converged:
        residuals = planned.report.residuals
        raise DivergenceError(
            0.0,
            len(residuals) - 1,
            "tip",
            residuals[-1],
            hint="the corrected command's quasi-static tip error stays above "
            f"{TOLERANCE:g} m (flexmm.planner) for this design",
            what="corrected command (planner)",
        )
    return planned


def _command_part(
    spec: RobotSpec,
    variable: DesignVariable,
    system: RobotSystem,
    plan: CompensatedCommand,
) -> NominalTangent:
    """The part of ``variable``'s direction through the command re-planned for the design
    (`evaluate`)."""
    value = variable.value(spec)
    step = COMMAND_STEP * (abs(value) if value != 0 else 1.0)
    # each plan starts from a linear extrapolation of the ones before it (O(t²) off, where
    # the design's own plan is O(t) off): +1 from 0, then +2, −1 and −2
    plans = {0: plan}
    for offset, (a, b) in ((1, (0, 0)), (2, (1, 0)), (-1, (0, 1)), (-2, (-1, 0))):
        guess = 2 * plans[a].delta - plans[b].delta if a != b else plan.delta
        start = dataclasses.replace(plan, delta=guess)
        moved = variable.apply(spec, value + offset * step)
        plans[offset] = _converged(planned_command, moved, start=start)

    def replanned(t: float) -> JointTrajectory:
        return plans[round(t / step)].trajectory

    return command_tangent(system.plant, replanned, step)


def structural_mass(
    spec: RobotSpec, variables: Sequence[DesignVariable]
) -> tuple[float, np.ndarray]:
    """The tubes' mass (kg) and its derivative along every variable, without a run."""
    return tube_mass(spec, _lengths(flexible_setup(spec, True)), variables)


def lowest_frequency(
    spec: RobotSpec, variables: Sequence[DesignVariable], pose: str = "B"
) -> tuple[float, np.ndarray, float]:
    """The arm's lowest natural frequency (Hz; joints clamped, vehicle locked, holding
    ``pose``: `flexmm.studies.cases.lowest_frequency`), its derivative along every variable
    and its relative gap to the next mode."""
    held = tuple(spec.pose(pose))
    system = build_system(
        spec, SystemOptions(locked=True, flexible=True), trajectory=PointToPoint(held, held, 1.0)
    )
    tangents = [plant_tangent(system.plant, v.seeds().links) for v in variables]
    return lowest_frequency_tangent(system, tangents)

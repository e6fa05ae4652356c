"""Exact design sensitivities of a run: forward sensitivities of the discrete march.

For a design parameter p every step of the run's Newmark march (average acceleration,
`flexmm.dynamics.streaming`) is differentiated, with ẏ = dy/dp:

    E_{k+1} ȧ_{k+1} = Ḟ − Ṁ a − Ċ v − K̇ x − C (ṽ̇) − K (x̃̇),   E = M + γ h C + β h² K,

x, v, a the run's own state at step k + 1 and x̃, ṽ its predictors; the start is
K(0) ẋ₀ = Ḟ(0) − K̇(0) x₀ (the static equilibrium) and M(0) ȧ₀ = Ḟ − Ṁ a₀ − K̇ x₀ − K ẋ₀.
The effective matrix is the march's own, so this is the derivative of the discrete march
itself, exact to round-off (no step size, no truncation). The terms' derivatives are exact
too:

* the rigid multibody terms (RNEA and its derivatives, the interface wrenches; paper eqs.
  2-4) are linear in each body's ten inertial parameters π: Ṫ = (T(π + s π̇) − T(π)) / s
  holds for any s; s π̇ is a tenth of π, so the difference loses no digits;
* the flexible links' terms by complex step through `flexible_link_terms` with the links'
  complex invariants (`flexmm.dynamics.flexible.link_tangent`, `flexmm.fem.tangent`);
* the controller's gains and feed-forward (`ControllerTangent`, made by the controller's
  own module, e.g. `flexmm.control.pd.pd_tangent`);
* interpolated between the term samples by the same splines (they are linear in the
  samples).

The outputs: the tip error e_k = |p(q_k) − p_cmd,k| of the perturbed configuration
q_k = q_n,k ⊕ x_k has ė_k = u_kᵀ J_tip(q_k) J_⊕(q_n,k, x_k) ẋ_k (u the error's direction,
J_⊕ Pinocchio's dIntegrate), the joint torques τ = τ_ff − G_q x − G_v v have
τ̇ = τ̇_ff − Ġ_q x − G_q ẋ − Ġ_v v − G_v v̇.

On the suspension the vehicle's part of the plant moves with the design too: the suspension
is designed for the robot's mass (its corner springs meet the frequency targets, to 1e-9
relative) and the vehicle's nominal path is its static equilibrium along the command (Newton
to round-off). Both are solutions of nonlinear equations, and the terms depend on the path through
Pinocchio's kinematics and dynamics, so this part is the one not differentiated
analytically: the terms T(p, vehicle(p + t)) of the plant with the links at the design
and the vehicle (suspension design, rest, path) rebuilt at p + t are differentiated in t by
the fourth-order central stencil (−T₂ + 8T₁ − 8T₋₁ + T₋₂) / 12t, t = `VEHICLE_STEP` of the
parameter's scale, and so is the tip error's dependence on the nominal path (`NominalTangent`).
The stencil's truncation is O(t⁴) (~1e-10 relative at t = 3e-3) and its round-off the
suspension design's tolerance over t (1e-9 / 3e-3 ≈ 3e-7): below the 1e-6 the tests ask
against central differences of whole runs. (At t = 1e-3 that round-off, 1e-6, showed: a
corrected command's smaller tip error put the derivative 1.7e-6 off.) A command re-planned
for the design is differentiated by the same stencil (`command_tangent`). The march's
derivative stays exact.

Scope: a controller without sensor states, linear terms only, gravity on when the vehicle is
on its suspension.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import scipy.linalg

from flexmm.dynamics.flexible import (
    LinkKinematics,
    LinkSeed,
    LinkTangent,
    flexible_link_terms,
    link_tangent,
)
from flexmm.dynamics.nominal import NominalMotion
from flexmm.dynamics.nonlinear import nonlinear_forces
from flexmm.dynamics.perturbation import PerturbationModel, TermHistory
from flexmm.dynamics.simulate import result_from_configurations, static_equilibrium, term_history
from flexmm.dynamics.suspension_design import SuspensionDesign
from flexmm.dynamics.system import Plant, RobotSystem, vehicle_motion
from flexmm.dynamics.trajectory import JointTrajectory
from flexmm.errors import DivergenceError, ModelError
from flexmm.fem.tangent import COMPLEX_STEP, imag_part
from flexmm.model.robot import RobotModels
from flexmm.model.spec import RobotSpec, SuspensionSpec
from flexmm.spatial import skew

__all__ = [
    "VEHICLE_STEP",
    "ControllerTangent",
    "MarchSensitivity",
    "NominalTangent",
    "PlantTangent",
    "SensitivityRun",
    "SuspensionDirection",
    "command_tangent",
    "dynamic_parameters",
    "lowest_frequency_tangent",
    "plant_tangent",
    "structural_tangent",
]

# Newmark's average-acceleration method (as the streaming engine)
_BETA, _GAMMA = 0.25, 0.5
# s π̇ is this fraction of π (the inertial parameters' finite difference, exact by linearity)
_INERTIA_STEP = 0.1
#: t of the vehicle's stencil, relative to the parameter's scale (module docstring)
VEHICLE_STEP = 3e-3
# the fourth-order central stencil of a first derivative: offsets (in t) and weights (× 1/t)
_STENCIL = ((-2.0, 1.0 / 12.0), (-1.0, -8.0 / 12.0), (1.0, 8.0 / 12.0), (2.0, -1.0 / 12.0))


def dynamic_parameters(rigid_mass: np.ndarray) -> np.ndarray:
    """Pinocchio's ten inertial parameters [m, m c, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz] (about
    the frame's origin) of a 6x6 rigid-body mass matrix about that origin (translations
    first, `flexmm.fem.mass_properties`); linear, so a derivative maps to a derivative."""
    mass = np.trace(rigid_mass[:3, :3]) / 3.0
    first = rigid_mass[3:, :3]  # m [c]×
    moment = (
        np.array([first[2, 1] - first[1, 2], first[0, 2] - first[2, 0], first[1, 0] - first[0, 1]])
        / 2.0
    )
    i = 0.5 * (rigid_mass[3:, 3:] + rigid_mass[3:, 3:].T)
    return np.array([mass, *moment, i[0, 0], i[0, 1], i[1, 1], i[0, 2], i[1, 2], i[2, 2]])


@dataclass(frozen=True)
class SuspensionDirection:
    """A design direction of the suspension itself (a frequency target, the corners).

    Attributes:
        at: ``t -> SuspensionSpec`` of the design moved by t along the direction (t in the
            parameter's unit; ``at(0)`` is the plant's).
        scale: the parameter's magnitude, in its unit (the stencil's t is `VEHICLE_STEP` of
            it).
    """

    at: Callable[[float], SuspensionSpec]
    scale: float


@dataclass(frozen=True, eq=False)
class NominalTangent:
    """A part of a plant's derivative through its nominal motion, by the stencil (module
    docstring): the plant's equations (no controller) rebuilt at p + j t for the stencil's
    offsets j, with the links as designed and either the vehicle (suspension design, rest,
    path) moved with the design (`vehicle_tangent`) or the command re-planned for it
    (`command_tangent`).

    Attributes:
        perturbations: the plant's equations at each offset; step: t.
    """

    perturbations: tuple[PerturbationModel, ...]
    step: float

    def terms(self, times: np.ndarray) -> tuple[np.ndarray, ...]:
        """This part of d(M, C, K, F) of the plant's (selected) terms at ``times``."""
        out: list[np.ndarray] | None = None
        for pert, (_, weight) in zip(self.perturbations, _STENCIL, strict=True):
            h = pert.history(times)
            parts = [weight / self.step * a for a in (h.M, h.C, h.K, h.F)]
            out = parts if out is None else [a + b for a, b in zip(out, parts, strict=True)]
        assert out is not None
        return tuple(out)

    def nominals(self) -> tuple[tuple[NominalMotion, float], ...]:
        """Each offset's nominal motion with its weight (× 1/t)."""
        return tuple(
            (pert.nominal, weight / self.step)
            for pert, (_, weight) in zip(self.perturbations, _STENCIL, strict=True)
        )

    def trajectories(self) -> tuple[tuple[JointTrajectory, float], ...]:
        """Each offset's command with its weight (× 1/t)."""
        return tuple((nominal.trajectory, weight) for nominal, weight in self.nominals())


@dataclass(frozen=True, eq=False)
class PlantTangent:
    """A plant's derivative along one design direction.

    Attributes:
        links: per flexible attachment, its `LinkTangent` (None: the link does not change).
        models: the flexible (or rigid) models with π + s π̇ for the links whose inertia
            changes (None: no inertia changes); rigid_models: the same of the rigid models.
        scale: s.
        vehicle: the vehicle's part on the suspension (None: locked, or nothing of the
            vehicle moves).
        command: the part through a command re-planned for the design (`command_tangent`;
            None: the command is the design's own, held).
    """

    links: tuple[LinkTangent | None, ...]
    models: RobotModels | None
    rigid_models: RobotModels | None
    scale: float
    vehicle: NominalTangent | None = None
    command: NominalTangent | None = None

    def nominal_parts(self) -> tuple[NominalTangent, ...]:
        """The parts through the nominal motion (the vehicle's, the command's)."""
        return tuple(part for part in (self.vehicle, self.command) if part is not None)


def _inertia_scale(changes: Mapping[str, tuple[pin.Inertia, np.ndarray]]) -> float:
    """The smallest |π| / |dπ| of the links' inertial parameters π and their derivatives dπ
    (``{link: (inertia, dπ)}``): the parameter change that is of the size of a link's."""
    return float(
        min(
            np.linalg.norm(i.toDynamicParameters()) / np.linalg.norm(d) for i, d in changes.values()
        )
    )


def vehicle_tangent(
    plant: Plant,
    inertias: Mapping[str, tuple[pin.Inertia, np.ndarray]],
    suspension: SuspensionDirection | None = None,
) -> NominalTangent | None:
    """The vehicle's part (`NominalTangent`) of the direction that moves the links' inertial
    parameters by ``inertias`` ``{link: (inertia, dπ)}`` and the suspension by
    ``suspension``; None when locked or when neither is given."""
    if plant.locked or (not inertias and suspension is None):
        return None
    if not plant.gravity:
        raise ModelError(
            "design sensitivities on the suspension need gravity on (the suspension is "
            "designed and loaded by it)"
        )
    scales = [_inertia_scale(inertias)] if inertias else []
    if suspension is not None:
        scales.append(abs(suspension.scale))
    step = VEHICLE_STEP * min(scales)
    spec = plant.spec
    perturbations = []
    for offset, _ in _STENCIL:
        t = offset * step
        moved = {
            link: (
                inertia,
                pin.Inertia.FromDynamicParameters(inertia.toDynamicParameters() + t * d),
            )
            for link, (inertia, d) in inertias.items()
        }
        hardware = plant.rigid_models.with_link_inertias(moved) if moved else plant.rigid_models
        models = plant.models.with_link_inertias(moved) if moved else plant.models
        moved_spec = spec
        if suspension is not None:
            moved_spec = dataclasses.replace(spec, suspension=suspension.at(t))
        perturbations.append(
            _plant_equations(plant, moved_spec, hardware, models, plant.trajectory)
        )
    return NominalTangent(tuple(perturbations), float(step))


def _plant_equations(
    plant: Plant,
    spec: RobotSpec,
    hardware: RobotModels,
    models: RobotModels,
    trajectory: JointTrajectory,
    designed: tuple[np.ndarray, SuspensionDesign] | None = None,
) -> PerturbationModel:
    """The equations of ``plant`` (on the suspension) with its vehicle's part (suspension
    design, rest, path) rebuilt from ``spec`` on the ``hardware`` and ``models`` given,
    commanded along ``trajectory``; the links' FE models are the plant's (``designed``:
    `flexmm.dynamics.system.vehicle_motion`'s)."""
    design, pose, path = vehicle_motion(
        spec, plant.options, hardware, models, trajectory, plant.t_end, designed
    )
    assert design is not None  # on the suspension
    nominal = NominalMotion(plant.models, False, trajectory, pose, path)
    return PerturbationModel(
        nominal,
        design.suspension,
        None,
        plant.flexible,
        geometric_stiffening=plant.options.geometric_stiffening,
    )


def command_tangent(
    plant: Plant, replanned: Callable[[float], JointTrajectory], step: float
) -> NominalTangent:
    """The part of a design direction through a command re-planned for the design: the
    plant as designed commanded along ``replanned(j t)``, the command re-planned for the
    design moved by j t (in the parameter's unit) for the stencil's offsets j, t ``step``.

    With the plant at p + j t replanned, d/dp = ∂/∂p (the command held: the other parts of
    `PlantTangent`) + this part, ∂/∂command · dcommand/dp, by the same fourth-order stencil
    as the vehicle's.

    Raises:
        ModelError: a locked vehicle (the corrected command acts on the suspension: S5)."""
    if plant.locked:
        raise ModelError("a re-planned command's derivative is taken on the suspension (S5)")
    spec, hardware, models = plant.spec, plant.hardware, plant.models
    designed = plant.designed_suspension  # reused where a command keeps its design pose
    return NominalTangent(
        tuple(
            _plant_equations(plant, spec, hardware, models, replanned(offset * step), designed)
            for offset, _ in _STENCIL
        ),
        float(step),
    )


def plant_tangent(
    plant: Plant,
    seeds: Mapping[str, LinkSeed],
    suspension: SuspensionDirection | None = None,
) -> PlantTangent:
    """The plant's derivative for the flexible links' seeds ``{link: LinkSeed}`` (links not
    named do not change) and, on the suspension, the suspension's own direction."""
    if suspension is not None and plant.locked:
        raise ModelError("a suspension design parameter needs a run on the suspension")
    setup = plant.flexible
    names = set() if setup is None else {item.link.name for item in setup.attachments}
    unknown = sorted(set(seeds) - names)
    if unknown:
        raise ModelError(
            f"design parameters of {unknown}: not flexible links of this run (flexible: "
            f"{sorted(names) or 'none'})"
        )
    if setup is None:
        return PlantTangent((), None, None, 1.0, vehicle_tangent(plant, {}, suspension))
    tangents: list[LinkTangent | None] = []
    changes: dict[str, tuple[pin.Inertia, np.ndarray]] = {}
    for item in setup.attachments:
        seed = seeds.get(item.link.name)
        if seed is None:
            tangents.append(None)
            continue
        tangent = link_tangent(item.link, seed)
        tangents.append(tangent)
        d_params = dynamic_parameters(tangent.rigid_mass)
        if np.any(d_params):
            props = item.link.body.mass_properties()
            inertia = pin.Inertia(props.mass, props.center_of_mass, props.inertia)
            changes[item.link.name] = (inertia, d_params)
    vehicle = vehicle_tangent(plant, changes, suspension)
    if not changes:
        return PlantTangent(tuple(tangents), None, None, 1.0, vehicle)
    scale = _INERTIA_STEP * _inertia_scale(changes)
    moved = {
        link: (
            inertia,
            pin.Inertia.FromDynamicParameters(inertia.toDynamicParameters() + scale * d),
        )
        for link, (inertia, d) in changes.items()
    }
    return PlantTangent(
        tuple(tangents),
        plant.models.with_link_inertias(moved),
        plant.rigid_models.with_link_inertias(moved),
        float(scale),
        vehicle,
    )


@dataclass(frozen=True, eq=False)
class ControllerTangent:
    """The derivative of a controller's terms along one design direction.

    Attributes:
        gain_q, gain_v: (joints, n) d G_q, d G_v (their constant part).
        feedforward: ``times -> (N, joints)`` d τ_ff, N·m per unit of the parameter.
        varying: ``times -> (N, joints, n) × 2``, the time-varying part of d G_q, d G_v
            (gains along the nominal path, as the vehicle feedback's); None: none.
    """

    gain_q: np.ndarray
    gain_v: np.ndarray
    feedforward: Callable[[np.ndarray], np.ndarray]
    varying: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None


_Rigid = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[LinkKinematics]]


def _plant_terms_tangent(
    system: RobotSystem,
    tangent: PlantTangent,
    times: np.ndarray,
    *,
    structural: bool = False,
    rigid: Callable[[np.ndarray], _Rigid] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """d(M, C, K, F) of the plant's terms (full coordinates, no controller) at ``times``;
    ``structural``: rigid and flexible links only (`PerturbationModel.structural_terms`);
    ``rigid(times)``: the plant's own rigid terms there (the same for every direction)."""
    pert = system.perturbation
    states = pert.nominal.states(times)
    if rigid is None:
        mass, damping, stiffness, force, kinematics = pert._rigid_many(states)
    else:
        mass, damping, stiffness, force, kinematics = rigid(times)
    count, n = force.shape
    d = [
        np.zeros((count, n, n)),
        np.zeros((count, n, n)),
        np.zeros((count, n, n)),
        np.zeros((count, n)),
    ]
    wrenches = [np.zeros_like(kin.interface_wrench) for kin in kinematics]
    if tangent.models is not None:
        moved = pert._rigid_many(states, tangent.models.model(system.locked))
        for i in range(4):
            d[i] = (moved[i] - (mass, damping, stiffness, force)[i]) / tangent.scale
        wrenches = [
            (b.interface_wrench - a.interface_wrench) / tangent.scale
            for a, b in zip(kinematics, moved[4], strict=True)
        ]
    d_rigid_force = d[3].copy()
    h = COMPLEX_STEP
    for item, kin, link_t, wrench in zip(
        pert.flexible, kinematics, tangent.links, wrenches, strict=True
    ):
        if link_t is None and not np.any(wrench):
            continue
        link = item.link if link_t is None else link_t.link
        complex_kin = dataclasses.replace(
            kin, interface_wrench=kin.interface_wrench + 1j * h * wrench
        )
        terms = flexible_link_terms(
            link, complex_kin, item.eta, pert.n_full, pert.geometric_stiffening
        )
        for i in range(4):
            d[i] += imag_part(terms[i])
    if not structural:  # the exponential coordinates: linear in the wrench
        pert._exponential_coordinates(d[2], d_rigid_force)
    return d[0], d[1], d[2], d[3]


def _select(system: RobotSystem, d: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
    """The perturbation coordinates' rows and columns (`PerturbationModel._select`)."""
    terms = system.perturbation._select(*d)
    return terms.M, terms.C, terms.K, terms.F


def structural_tangent(
    system: RobotSystem, tangent: PlantTangent, t: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """d M and d K of ``system``'s structural terms (rigid bodies and flexible links, no
    controller: `PerturbationModel.structural_terms`) at time t, perturbation coordinates."""
    d = _plant_terms_tangent(system, tangent, np.array([t]), structural=True)
    mass, _, stiffness, _ = _select(system, d)
    return mass[0], stiffness[0]


def _history_tangent(
    system: RobotSystem,
    tangent: PlantTangent,
    controller: ControllerTangent | None,
    rigid: Callable[[np.ndarray], _Rigid] | None = None,
) -> Callable[[np.ndarray], TermHistory]:
    layout = system.perturbation.layout
    rows = layout.joints
    nj = len(rows)

    def history(times: np.ndarray) -> TermHistory:
        times = np.asarray(times, dtype=float)
        count = len(times)
        mass, damping, stiffness, force = _select(
            system, _plant_terms_tangent(system, tangent, times, rigid=rigid)
        )
        for nominal_part in tangent.nominal_parts():
            for total, part in zip(
                (mass, damping, stiffness, force), nominal_part.terms(times), strict=True
            ):
                total += part
        feedforward = np.zeros((count, nj))
        gain_q = np.zeros((count, nj, layout.size))
        gain_v = np.zeros((count, nj, layout.size))
        if controller is not None:
            feedforward = np.asarray(controller.feedforward(times), dtype=float)
            gain_q = np.broadcast_to(controller.gain_q, gain_q.shape).copy()
            gain_v = np.broadcast_to(controller.gain_v, gain_v.shape).copy()
            if controller.varying is not None:
                varying_q, varying_v = controller.varying(times)
                gain_q += varying_q
                gain_v += varying_v
            stiffness[:, rows] += gain_q
            damping[:, rows] += gain_v
            force[:, rows] += feedforward
        return TermHistory(times, mass, damping, stiffness, force, feedforward, gain_q, gain_v)

    return history


@dataclass(frozen=True)
class MarchSensitivity:
    """The derivatives of a run's outputs along one design direction.

    Attributes:
        x, v: (steps, n) d coordinates, d rates; tip_error: (steps,) m per unit;
        joint_torque: (steps, joints) N·m (or N) per unit.
    """

    x: np.ndarray
    v: np.ndarray
    tip_error: np.ndarray
    joint_torque: np.ndarray


class SensitivityRun:
    """A run of ``system`` marched as the engine marches it, ready to differentiate.

    Holds the terms at every step and the effective inverses, so each design direction
    costs its terms' derivatives and one march of products (module docstring).

    Attributes:
        times: the integration grid, s; x, v, a: (steps, n) the run's state.
        tip_error: (steps,) m; joint_torque: (steps, joints) N·m (or N).
    """

    def __init__(self, system: RobotSystem, step: float | None = None):
        if system.controller is None:
            raise ModelError("design sensitivities need a controller (the joints are prescribed)")
        if system.controller.sensor_terms(system.perturbation, np.zeros(1)) is not None:
            raise ModelError(
                "design sensitivities: a controller with sensor states is not supported"
            )
        if nonlinear_forces(system, np.zeros(1)):
            raise ModelError(
                "design sensitivities are of the linear equations: a nonlinear suspension "
                "law or controller term is not supported (vehicle.suspension.nonlinear)"
            )
        self.system = system
        self.step = float(system.spec.simulation.step if step is None else step)
        h = self.step
        self.times = np.arange(max(1, round(system.t_end / h)) + 1) * h
        self.terms = term_history(system, self.times, h)
        first = system.perturbation.history(self.times[:1])
        x0 = static_equilibrium(first, system)
        terms = self.terms
        effective = terms.M + (_GAMMA * h) * terms.C + (_BETA * h * h) * terms.K
        self._inverse = np.linalg.inv(effective)
        with np.errstate(over="ignore", invalid="ignore"):  # a diverging run: raised below
            self.x, self.v, self.a = self._march(
                x0[:, None], np.zeros((len(x0), 1)), terms.F[:, :, None], first_mass=terms.M[0]
            )
        self.x, self.v, self.a = self.x[:, :, 0], self.v[:, :, 0], self.a[:, :, 0]
        if not np.isfinite(self.x).all():
            step = int(np.argmax(~np.isfinite(self.x).all(axis=1)))
            raise DivergenceError(
                float(self.times[step]),
                step,
                int(np.argmax(~np.isfinite(self.x[step]))),
                float("inf"),
                hint="the linear equations of this design are unstable (its run diverges)",
            )
        self.joint_torque = (
            terms.feedforward
            - np.einsum("njc,nc->nj", terms.gain_q, self.x)
            - np.einsum("njc,nc->nj", terms.gain_v, self.v)
        )
        self.tip_error, self._tip_directions, self._tip_rows, self._tip_start_rows = self._tip()
        self._rigid_cache: dict[bytes, _Rigid] = {}

    def _rigid(self, times: np.ndarray) -> _Rigid:
        """The plant's rigid terms at ``times`` (the term samples: the same for every
        direction, formed once)."""
        key = np.asarray(times, dtype=float).tobytes()
        if key not in self._rigid_cache:
            pert = self.system.perturbation
            self._rigid_cache[key] = pert._rigid_many(pert.nominal.states(times))
        return self._rigid_cache[key]

    def _march(
        self,
        x0: np.ndarray,
        v0: np.ndarray,
        loads: np.ndarray,
        first_mass: np.ndarray,
        operator: Callable[[int], np.ndarray] | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Newmark's march of M a + C v + K x = f_k − operator(k) for (n, P) columns (the
        operator: the derivative's Ṁ a + Ċ v + K̇ x at the run's own state of step k)."""
        terms, h = self.terms, self.step
        gh, bh2, c1, c2 = _GAMMA * h, _BETA * h * h, (0.5 - _BETA) * h * h, (1 - _GAMMA) * h
        steps = len(self.times)
        shape = (steps, *x0.shape)
        xs, vs, accs = np.zeros(shape), np.zeros(shape), np.zeros(shape)
        x, v = x0, v0
        rhs = loads[0] - terms.C[0] @ v - terms.K[0] @ x
        if operator is not None:
            rhs = rhs - operator(0)
        a = scipy.linalg.solve(first_mass, rhs)
        xs[0], vs[0], accs[0] = x, v, a
        for k in range(1, steps):
            x_pred = x + h * v + c1 * a
            v_pred = v + c2 * a
            rhs = loads[k] - terms.C[k] @ v_pred - terms.K[k] @ x_pred
            if operator is not None:
                rhs = rhs - operator(k)
            a = self._inverse[k] @ rhs
            v = v_pred + gh * a
            x = x_pred + bh2 * a
            xs[k], vs[k], accs[k] = x, v, a
        return xs, vs, accs

    def _configurations(self, nominal: np.ndarray, x: np.ndarray) -> np.ndarray:
        """q_k = q_n,k ⊕ S x_k (steps, nq) of nominal configurations and coordinates."""
        pert = self.system.perturbation
        model = pert.model
        select = np.zeros((pert.n_full, pert.size))
        select[pert.kept, np.arange(pert.size)] = 1.0
        deltas = x @ select[: model.nv].T
        return np.array([pin.integrate(model, q, d) for q, d in zip(nominal, deltas, strict=True)])

    def _tips(self, configurations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The engine's actual and commanded tips (steps, 3 each), world frame, m
        (`flexmm.dynamics.simulate.result_from_configurations`), of ``configurations``."""
        torque = np.zeros((len(self.times), self.system.models.n_joints))
        result = result_from_configurations(self.system, self.times, configurations, torque, {})
        return result.tip_position, result.tip_position_cmd

    def _tip_vectors(self, nominal: np.ndarray) -> np.ndarray:
        """The tip error vector, actual − commanded tip (steps, 3), world frame, m, of the
        run's coordinates about ``nominal`` configurations (steps, nq)."""
        actual, commanded = self._tips(self._configurations(nominal, self.x))
        return np.asarray(actual - commanded, dtype=float)

    def _tip(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The tip error (steps,), its directions u_k (steps, 3), its rows u_kᵀ J_tip J_⊕ S
        (steps, n) on x_k and, on the suspension, its rows on x₀ (the commanded tip rides on
        the vehicle's pose at t = 0: c_k = R₀ l_k + p₀, dc_k = R₀ (dv₀ − [l_k]× dω₀), (dv₀,
        dω₀) the base's local twist)."""
        system = self.system
        pert = system.perturbation
        model = pert.model
        data = model.createData()
        tip = system.models.tip_frame(system.locked)
        nominal = system.nominal.configurations(self.times)
        configurations = self._configurations(nominal, self.x)
        actual, commanded = self._tips(configurations)
        vectors = actual - commanded
        errors = np.linalg.norm(vectors, axis=1)
        directions = vectors / np.where(errors > 0.0, errors, 1.0)[:, None]
        nv = model.nv
        select = np.zeros((pert.n_full, pert.size))
        select[pert.kept, np.arange(pert.size)] = 1.0
        select = select[:nv]
        rows = np.zeros((len(self.times), pert.size))
        start_rows = np.zeros((len(self.times), pert.size))
        start_map = None
        if not system.locked:  # the base's twist at t = 0 per unit of x₀ (6, n)
            delta = select @ self.x[0]
            start_map = (pin.dIntegrate(model, nominal[0], delta, pin.ARG1) @ select)[:6]
            origin = pin.XYZQUATToSE3(configurations[0][:7])
            local = (commanded - origin.translation) @ origin.rotation  # l_k = R₀ᵀ (c_k − p₀)
        for k, q in enumerate(configurations):
            if errors[k] <= 0.0:
                continue
            u = directions[k]
            jacobian = pin.computeFrameJacobian(model, data, q, tip, pin.LOCAL_WORLD_ALIGNED)[:3]
            j_int = pin.dIntegrate(model, nominal[k], select @ self.x[k], pin.ARG1)
            rows[k] = u @ jacobian @ j_int @ select
            if start_map is not None:
                carried = origin.rotation @ np.hstack([np.eye(3), -skew(local[k])])
                start_rows[k] = -u @ carried @ start_map
        return errors, directions, rows, start_rows

    def derivative(
        self, tangent: PlantTangent, controller: ControllerTangent | None
    ) -> MarchSensitivity:
        """The run's outputs' derivatives along one direction (module docstring)."""
        history = _history_tangent(self.system, tangent, controller, self._rigid)
        d = term_history(self.system, self.times, self.step, history)
        x0 = self.x[0]
        # the static equilibrium K(0) ẋ₀ = Ḟ(0) − K̇(0) x₀ (at the sample t = 0, as the run)
        first = self.system.perturbation.history(self.times[:1])
        d_first = history(self.times[:1])
        dx0 = scipy.linalg.solve(first.K[0], d_first.F[0] - d_first.K[0] @ x0)
        xs, vs, accs = self.x, self.v, self.a

        def operator(k: int) -> np.ndarray:  # Ṁ a + Ċ v + K̇ x at the run's step k
            return np.asarray(d.M[k] @ accs[k] + d.C[k] @ vs[k] + d.K[k] @ xs[k])[:, None]

        dxs, dvs, _ = self._march(
            dx0[:, None], np.zeros((len(x0), 1)), d.F[:, :, None], self.terms.M[0], operator
        )
        dx, dv = dxs[:, :, 0], dvs[:, :, 0]
        terms = self.terms
        torque = (
            d.feedforward
            - np.einsum("njc,nc->nj", d.gain_q, self.x)
            - np.einsum("njc,nc->nj", terms.gain_q, dx)
            - np.einsum("njc,nc->nj", d.gain_v, self.v)
            - np.einsum("njc,nc->nj", terms.gain_v, dv)
        )
        tip = np.einsum("kn,kn->k", self._tip_rows, dx) + self._tip_start_rows @ dx[0]
        parts = tangent.nominal_parts()
        if parts:  # the nominal path's part, at the run's x
            # the stencil of the error vector, projected on u_k: the vector is smooth in the
            # design where its norm is not (an error passing near zero)
            times = self.times
            moved = np.zeros((len(times), 3))
            for part in parts:
                for nominal, weight in part.nominals():
                    moved += weight * self._tip_vectors(nominal.configurations(times))
            tip += np.einsum("ki,ki->k", self._tip_directions, moved)
        return MarchSensitivity(dx, dv, tip, torque)


def lowest_frequency_tangent(
    system: RobotSystem, tangents: list[PlantTangent], t: float = 0.0
) -> tuple[float, np.ndarray, float]:
    """The lowest natural frequency (Hz, joints clamped: `flexmm.natural_frequencies`) of
    ``system`` at time t, its derivative along each tangent (Hz per unit), and the gap to
    the next one (relative): dλ = φᵀ (dK − λ dM) φ, φᵀ M φ = 1, f = √λ / 2π. A repeated
    lowest frequency (gap ~ 0) has no derivative; the caller sees the gap."""
    pert = system.perturbation
    terms = pert.structural_terms(t)
    free = np.setdiff1d(np.arange(pert.layout.size), pert.layout.joints)
    grid = np.ix_(free, free)
    mass = terms.M[grid]
    stiffness = 0.5 * (terms.K[grid] + terms.K[grid].T)
    values, modes = scipy.linalg.eigh(stiffness, mass)
    lam, phi = values[0], modes[:, 0]
    frequency = float(np.sqrt(lam) / (2 * np.pi))
    out = np.zeros(len(tangents))
    for i, tangent in enumerate(tangents):
        d_mass, d_stiffness = structural_tangent(system, tangent, t)
        d_k = 0.5 * (d_stiffness[grid] + d_stiffness[grid].T)
        d_lam = phi @ (d_k - lam * d_mass[grid]) @ phi
        out[i] = d_lam / (8 * np.pi**2 * frequency)
    gap = float((values[1] - lam) / lam) if len(values) > 1 else float("inf")
    return frequency, out, gap

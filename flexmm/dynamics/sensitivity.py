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

Scope: a locked vehicle (on the suspension the vehicle's nominal path moves with the design,
a dependence not differentiated here: refused with that reason), a controller without
sensor states, linear terms only.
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
from flexmm.dynamics.perturbation import TermHistory
from flexmm.dynamics.simulate import static_equilibrium, term_history
from flexmm.dynamics.system import Plant, RobotSystem
from flexmm.errors import ModelError
from flexmm.fem.tangent import COMPLEX_STEP, imag_part
from flexmm.model.robot import RobotModels

__all__ = [
    "ControllerTangent",
    "MarchSensitivity",
    "PlantTangent",
    "SensitivityRun",
    "dynamic_parameters",
    "lowest_frequency_tangent",
    "plant_tangent",
    "structural_tangent",
]

# Newmark's average-acceleration method (as the streaming engine)
_BETA, _GAMMA = 0.25, 0.5
# s π̇ is this fraction of π (the inertial parameters' finite difference, exact by linearity)
_INERTIA_STEP = 0.1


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


@dataclass(frozen=True, eq=False)
class PlantTangent:
    """A plant's derivative along one design direction.

    Attributes:
        links: per flexible attachment, its `LinkTangent` (None: the link does not change).
        models: the flexible (or rigid) models with π + s π̇ for the links whose inertia
            changes (None: no inertia changes); rigid_models: the same of the rigid models.
        scale: s.
    """

    links: tuple[LinkTangent | None, ...]
    models: RobotModels | None
    rigid_models: RobotModels | None
    scale: float


def _refuse(plant: Plant) -> None:
    if not plant.locked:
        raise ModelError(
            "design sensitivities need a locked vehicle: on the suspension the vehicle's "
            "nominal path (its equilibrium along the motion) moves with the design, a "
            "dependence flexmm does not differentiate"
        )


def plant_tangent(plant: Plant, seeds: Mapping[str, LinkSeed]) -> PlantTangent:
    """The plant's derivative for the flexible links' seeds ``{link: LinkSeed}`` (links not
    named do not change)."""
    _refuse(plant)
    setup = plant.flexible
    names = set() if setup is None else {item.link.name for item in setup.attachments}
    unknown = sorted(set(seeds) - names)
    if unknown:
        raise ModelError(
            f"design parameters of {unknown}: not flexible links of this run (flexible: "
            f"{sorted(names) or 'none'})"
        )
    if setup is None:
        return PlantTangent((), None, None, 1.0)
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
    if not changes:
        return PlantTangent(tuple(tangents), None, None, 1.0)
    scale = _INERTIA_STEP * min(
        np.linalg.norm(i.toDynamicParameters()) / np.linalg.norm(d) for i, d in changes.values()
    )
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
    )


@dataclass(frozen=True, eq=False)
class ControllerTangent:
    """The derivative of a controller's terms along one design direction.

    Attributes:
        gain_q, gain_v: (joints, n) d G_q, d G_v (constant gains).
        feedforward: ``times -> (N, joints)`` d τ_ff, N·m per unit of the parameter.
    """

    gain_q: np.ndarray
    gain_v: np.ndarray
    feedforward: Callable[[np.ndarray], np.ndarray]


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
        moved = pert._rigid_many(states, tangent.models.model(True))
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
        feedforward = np.zeros((count, nj))
        gain_q = np.zeros((count, nj, layout.size))
        gain_v = np.zeros((count, nj, layout.size))
        if controller is not None:
            feedforward = np.asarray(controller.feedforward(times), dtype=float)
            gain_q = np.broadcast_to(controller.gain_q, gain_q.shape).copy()
            gain_v = np.broadcast_to(controller.gain_v, gain_v.shape).copy()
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
        _refuse(system.plant)
        if system.controller is None:
            raise ModelError("design sensitivities need a controller (the joints are prescribed)")
        if system.controller.sensor_terms(system.perturbation, np.zeros(1)) is not None:
            raise ModelError(
                "design sensitivities: a controller with sensor states is not supported"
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
        self.x, self.v, self.a = self._march(
            x0[:, None], np.zeros((len(x0), 1)), terms.F[:, :, None], first_mass=terms.M[0]
        )
        self.x, self.v, self.a = self.x[:, :, 0], self.v[:, :, 0], self.a[:, :, 0]
        self.joint_torque = (
            terms.feedforward
            - np.einsum("njc,nc->nj", terms.gain_q, self.x)
            - np.einsum("njc,nc->nj", terms.gain_v, self.v)
        )
        self.tip_error, self._tip_rows = self._tip()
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

    def _tip(self) -> tuple[np.ndarray, np.ndarray]:
        """The tip error (steps,) and its rows u_kᵀ J_tip J_⊕ S (steps, n)."""
        system = self.system
        pert = system.perturbation
        models, model = system.models, pert.model
        data = model.createData()
        tip = models.tip_frame(True)
        nominal = system.nominal.configurations(self.times)
        target = system.tip_reference.many(self.times)[0]
        q_ref = models.configuration(True, target[0])
        nv = model.nv
        select = np.zeros((pert.n_full, pert.size))
        select[pert.kept, np.arange(pert.size)] = 1.0
        select = select[:nv]
        errors = np.zeros(len(self.times))
        rows = np.zeros((len(self.times), pert.size))
        for k in range(len(self.times)):
            models.set_joints(True, q_ref, target[k])
            pin.forwardKinematics(model, data, q_ref)
            commanded = pin.updateFramePlacement(model, data, tip).translation.copy()
            delta = select @ self.x[k]
            q = pin.integrate(model, nominal[k], delta)
            jacobian = pin.computeFrameJacobian(model, data, q, tip, pin.LOCAL_WORLD_ALIGNED)[:3]
            actual = data.oMf[tip].translation
            error = actual - commanded
            errors[k] = np.linalg.norm(error)
            if errors[k] > 0.0:
                j_int = pin.dIntegrate(model, nominal[k], delta, pin.ARG1)
                rows[k] = (error / errors[k]) @ jacobian @ j_int @ select
        return errors, rows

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
        return MarchSensitivity(dx, dv, np.einsum("kn,kn->k", self._tip_rows, dx), torque)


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

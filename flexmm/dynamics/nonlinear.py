"""Nonlinear terms of the perturbation equations, and the corner-contact report.

The perturbation equations stay M(t) x'' + C(t) x' + K(t) x = F(t) + Σ f(x, x'): every
nonlinear term is an extra generalised force f on ALL coordinates of the term history
(n = history.M.shape[1], which may exceed the layout's size when a controller appends
internal states) with its Jacobians ∂f/∂x, ∂f/∂v, evaluated at step k of the integration
grid. `flexmm.dynamics.integrator.integrate_history` iterates them by Newton's method.
A term may also have ``report(times, x) -> (extra arrays, metadata)``: what a run records
of it (`flexmm.dynamics.simulate.simulate` adds both to the result), and
``rest_problem(x) -> str | None``: why a static rest x that Newton's method found is no rest
(None: it is one), checked by the static equilibrium before a run starts.

`SuspensionForce` is the nonlinear corner law (`flexmm.model.corner_law`): the linear
corner springs stay in K(t), F(t) (their tangent about the nominal, quasi-static vehicle
path); the law adds the correction

    f(x) = J_r(ξ)ᵀ ΔW(M_nom(t) exp(ξ)),   ξ = x[layout.vehicle],

ΔW = W_law − W_linear the corner wrench it adds (`NonlinearCorners.correction_many`, exact
geometry, force then moment in the vehicle frame), J_r = Jexp6 the right Jacobian of the
exponential (the vehicle coordinates are exponential coordinates, whose generalised force
is J_rᵀ W). ∂f/∂x = J_rᵀ (∂ΔW/∂ε) J_r + (∂J_rᵀ/∂ξ) ΔW: ΔW's tangent ∂ΔW/∂ε (for
M exp(ε)) analytically, J_r's variation by central differences (ε = 1e-6, only where
ΔW ≠ 0). In the linear range f and ∂f/∂x are exactly zero.

With ``CornerLaw.exact_geometry`` the springs' whole wrench is taken at the actual pose
instead, and what K(t), F(t) hold of them is taken back out:

    f(x) = J_r(ξ)ᵀ (W_linear + ΔW)(M_nom exp ξ) − (W₀ − (K_s + ½ B(W₀)) ξ),

W₀, K_s the springs' wrench and tangent at the nominal pose, B(W₀) the exponential-coordinate
term `PerturbationModel` adds to K. f is then not zero in the linear range (it is the
springs' own second-order geometry, large when the vehicle strays ~0.1 rad from its
quasi-static path: the stiff 10 Hz lateral springs sit 0.25 m below the vehicle frame), and
it is zero (to round-off) on the nominal path.

The damping stays the linear 6x6 on the vehicle twist: a lifted wheel keeps its share of
damping (the modal 6x6 has no corner attribution) — a limitation of this model.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, cast, runtime_checkable

import numpy as np
import pinocchio as pin

from flexmm.errors import SpecError
from flexmm.model.nonlinear_suspension import NonlinearCorners, corner_names
from flexmm.spatial import exp6_right_jacobian, exp6_right_jacobian_many, exponential_block_many

if TYPE_CHECKING:  # argument types only; system imports this module
    from flexmm.dynamics.system import RobotSystem
    from flexmm.results import SimulationResult

__all__ = [
    "CornerContact",
    "LiftOffEvent",
    "NonlinearForce",
    "SuspensionForce",
    "corner_contact",
    "lift_off_events",
    "nonlinear_forces",
]


@runtime_checkable
class NonlinearForce(Protocol):
    """An extra generalised force on the perturbation equations."""

    def force(
        self, k: int, x: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """Extra generalised force f and its Jacobians (∂f/∂x, ∂f/∂v; None = zero) at step k
        of the integration grid, on ALL coordinates of the history (n = history.M.shape[1])."""


class SuspensionForce:
    """The nonlinear corner law's correction to the linear springs (module docstring).

    Args:
        corners: the designed corner springs and the law.
        rotations, positions: nominal vehicle pose at every step (N, 3, 3), (N, 3), world.
        vehicle: indices of the vehicle's six coordinates in x.
        eps: step of the central differences of J_r, rad or m.
    """

    def __init__(
        self,
        corners: NonlinearCorners,
        rotations: np.ndarray,
        positions: np.ndarray,
        vehicle: np.ndarray,
        eps: float = 1e-6,
    ):
        self.corners = corners
        self.rotations = np.asarray(rotations, dtype=float)
        self.positions = np.asarray(positions, dtype=float)
        self.vehicle = np.asarray(vehicle, dtype=int)
        self.eps = eps
        self.exact = corners.law.exact_geometry
        if self.exact:
            # what K(t), F(t) carry of the springs: W₀ − (K_s + ½ B(W₀)) ξ at the nominal pose
            # (B the exponential-coordinate block of `PerturbationModel`)
            susp = corners.suspension
            count = len(self.rotations)
            self._w0 = susp.wrench_many(self.rotations, self.positions, np.zeros((count, 6)))
            self._k0 = susp.stiffness_many(
                self.rotations, self.positions
            ) + 0.5 * exponential_block_many(self._w0)

    def poses(self, xi: np.ndarray, steps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Actual poses M_nom(t_k) exp(ξ_k): rotations (N, 3, 3), positions (N, 3)."""
        moves = [pin.exp6(row) for row in np.asarray(xi, dtype=float)]
        rot = np.array([m.rotation for m in moves])
        pos = np.array([m.translation for m in moves])
        base_r, base_p = self.rotations[steps], self.positions[steps]
        return base_r @ rot, base_p + np.einsum("nij,nj->ni", base_r, pos)

    def wrench(self, k: int, xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(ΔW (6), ∂ΔW/∂ξ (6, 6)) at step k and vehicle coordinates ξ."""
        rot, pos = self.poses(xi[None], np.array([k]))
        wrench, jacobian, _ = self.corners.correction_many(rot, pos)
        return wrench[0], jacobian[0]

    def force(
        self, k: int, x: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        xi = np.asarray(x, dtype=float)[self.vehicle]
        wrench, jacobian = self.wrench(k, xi)
        n = len(x)
        f = np.zeros(n)
        if not self.exact and not wrench.any() and not jacobian.any():
            return f, None, None
        if self.exact:  # the linear springs' exact wrench at the actual pose as well
            rot, pos = self.poses(xi[None], np.array([k]))
            placement = pin.SE3(rot[0], pos[0])
            susp = self.corners.suspension
            wrench = wrench + susp.wrench(placement, np.zeros(6))
            jacobian = jacobian - susp.stiffness_at(placement)
        # J_r to round-off (not pin.Jexp6: its noise at the rocking's small angles, 1e-8
        # relative times the vehicle's weight, is above Newton's tolerance)
        j_r = exp6_right_jacobian(xi)
        rows = self.vehicle
        f[rows] = j_r.T @ wrench
        d_f = j_r.T @ jacobian @ j_r  # exp(ξ + dξ) = exp(ξ) exp(J_r dξ)
        if wrench.any():
            steps = self.eps * np.eye(6)
            rates = (
                exp6_right_jacobian_many(xi + steps) - exp6_right_jacobian_many(xi - steps)
            ) / (2 * self.eps)
            d_f += np.einsum("cji,j->ic", rates, wrench)
        if self.exact:  # minus what the linear terms already hold
            f[rows] -= self._w0[k] - self._k0[k] @ xi
            d_f += self._k0[k]
        jac = np.zeros((n, n))
        jac[np.ix_(rows, rows)] = d_f
        return f, jac, None

    def report(
        self, times: np.ndarray, x: np.ndarray
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """What a run records of this term (the optional ``report`` of a nonlinear term,
        called by `flexmm.dynamics.simulate.simulate`): the extra array
        ``corner_normal_force`` (steps, corners; N) and the metadata ``corner_contact``
        (each corner's normal-force range and lift-off events)."""
        normal = self.normal_forces(x)
        corners = self.corners.suspension.corners
        assert corners is not None  # a NonlinearCorners has corner springs
        contact = corner_contact(times, normal, corners)
        return {"corner_normal_force": normal}, {"corner_contact": list(contact)}

    def rest_problem(self, x: np.ndarray) -> str | None:
        """A static rest needs three wheels on the ground: on two (or none) a rigid vehicle
        has no support polygon and tips over. Newton's method may still find such a "rest",
        held by what the springs' linearisation or their lateral stiffness makes of a large
        tilt (a vehicle pivoting 0.03 rad about its front axle, rear corners 3 cm up),
        outside the model; the optional hook of the module docstring."""
        normal = self.normal_forces(np.asarray(x, dtype=float)[None])[0]
        on_ground = int((normal > 0).sum())
        if on_ground >= 3:
            return None
        names = corner_names(np.asarray(self.corners._corners))
        lifted = ", ".join(n for n, f in zip(names, normal, strict=True) if f <= 0)
        return (
            f"only {on_ground} of the {len(normal)} wheels carry load at the static rest "
            f"Newton's method found (lifted: {lifted}): the vehicle tips over"
        )

    def normal_forces(self, x: np.ndarray) -> np.ndarray:
        """Vertical ground force at each corner (steps, corners), N, along a run's
        coordinates x (steps, n)."""
        xi = np.asarray(x, dtype=float)[:, self.vehicle]
        rot, pos = self.poses(xi, np.arange(len(xi)))
        return self.corners.normal_forces_many(rot, pos)


def nonlinear_forces(system: RobotSystem, times: np.ndarray) -> list[NonlinearForce]:
    """The system's nonlinear terms on `times`: the nonlinear suspension (when the spec asks)
    and the controller's own (`Controller.nonlinear_force`), if it has one.

    A spec's nonlinear law is ignored when the system is built locked (``locked=True``
    overriding the spec): there is no suspension for it to act on."""
    forces: list[NonlinearForce] = []
    law = system.spec.suspension.nonlinear
    suspension = system.suspension
    if law is not None and not system.locked and suspension is not None:
        if suspension.corners is None:
            raise SpecError(
                str(system.spec.file),
                "vehicle.suspension.nonlinear",
                "corner springs (model = 'targets') for a nonlinear corner law",
                "model = 'matrices'",
            )
        rotations, positions, _ = system.nominal.vehicle_motion(np.asarray(times, dtype=float))
        forces.append(
            SuspensionForce(
                NonlinearCorners(suspension, law),
                rotations,
                positions,
                system.perturbation.layout.vehicle,
            )
        )
    if system.controller is not None:
        extra = system.controller.nonlinear_force(system.perturbation, times)
        if extra is not None:
            forces.append(extra)
    return forces


@dataclass(frozen=True)
class LiftOffEvent:
    """A wheel off the ground.

    Attributes:
        corner: corner index (order of ``vehicle.suspension.corners``).
        name: e.g. "rear_right" (sign of the corner's x, y in the vehicle frame).
        lift_off_s: first sample with no ground force, s.
        touch_down_s: first sample in contact again, s (None: still lifted at the end).
    """

    corner: int
    name: str
    lift_off_s: float
    touch_down_s: float | None


@dataclass(frozen=True)
class CornerContact:
    """One corner's ground contact over a run: max and min normal force (N), its events."""

    corner: int
    name: str
    position_m: tuple[float, float, float]
    max_normal_force_N: float
    min_normal_force_N: float
    events: tuple[LiftOffEvent, ...]


def corner_contact(
    times: np.ndarray, normal: np.ndarray, corners: np.ndarray
) -> tuple[CornerContact, ...]:
    """Contact summary of every corner from its normal force history (steps, corners), N;
    a corner is lifted where its force is ≤ 0."""
    names = corner_names(corners)
    out = []
    for c, name in enumerate(names):
        lifted = normal[:, c] <= 0.0
        events = []
        k = 0
        while k < len(times):
            if not lifted[k]:
                k += 1
                continue
            start = k
            while k < len(times) and lifted[k]:
                k += 1
            events.append(
                LiftOffEvent(
                    c, name, float(times[start]), None if k >= len(times) else float(times[k])
                )
            )
        out.append(
            CornerContact(
                c,
                name,
                cast("tuple[float, float, float]", tuple(float(v) for v in corners[c])),
                float(normal[:, c].max()),
                float(normal[:, c].min()),
                tuple(events),
            )
        )
    return tuple(out)


def lift_off_events(result: SimulationResult) -> tuple[LiftOffEvent, ...]:
    """The lift-off events recorded in a result's metadata (``corner_contact``), in time
    order; empty for a run without a nonlinear suspension."""
    contact = result.metadata.get("corner_contact")
    if not contact:
        return ()
    events = [
        LiftOffEvent(
            int(e["corner"]),
            str(e["name"]),
            float(e["lift_off_s"]),
            None if e["touch_down_s"] is None else float(e["touch_down_s"]),
        )
        for corner in contact
        for e in corner["events"]
    ]
    return tuple(sorted(events, key=lambda e: (e.lift_off_s, e.corner)))

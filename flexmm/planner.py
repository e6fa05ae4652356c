"""A planner that corrects the joint command for the vehicle's tilt and the links' sag.

The paper's gravity feed-forward, from a fixed-base rigid model, cannot offset the links
bending under gravity nor the vehicle tilting on its suspension (S4, S5). Both are quasi-
static and predictable from the model, so the joint command can be corrected ahead of time.
Along the manoeuvre, the static response of the perturbation equations with the nominal
configuration held at rest, x_s(t) = K(t)⁻¹ F(t) (the links' sag under gravity and the
static joint error, the vehicle on its equilibrium path), moves the tip by e(t); the
command is corrected by damped least squares, θ ← θ − J⁺ e, with J the effective Jacobian
of that static tip (by finite differences: moving the arm also moves the vehicle's
equilibrium), and the correction is iterated to convergence (Newton's method on the static
tip error, to `TOLERANCE`). The controller keeps its PD + gravity feed-forward structure;
only its command changes.

Use::

    planned = compensated_command(lambda command: build_system(spec, options, command), reference)
    system = build_system(spec, options, planned.trajectory)

A pass with fresh effective Jacobians (finite differences) builds the system ``joints + 1``
times, a chord pass (Jacobians kept) once; the paper's robot converges to 1 pm in 11-12
passes, the first few fresh (the error grows before it falls), then chord passes that each
cut it 20-30x (the effective Jacobian shifts every sample alike, where the true one couples
them through the spline and the start pose). ``build`` may re-command one plant
(`flexmm.dynamics.system.commanded`) rather than build it anew.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from flexmm.dynamics.system import RobotSystem
from flexmm.dynamics.trajectory import JointTrajectory
from flexmm.errors import FlexmmWarning

__all__ = [
    "DAMPING_ERROR",
    "TOLERANCE",
    "CompensatedCommand",
    "CompensationReport",
    "CorrectedTrajectory",
    "compensated_command",
]

#: The quasi-static tip error (m) at which a plan has converged: 1 pm, above the round-off
#: of the quasi-static tips (the paper's robot reaches 1e-13 to 2e-15 m a pass later), and
#: small enough that a plan re-planned for a design moved by 0.3 % differs from it smoothly
#: (the stencil of `flexmm.design.evaluate.COMMAND_STEP` then agrees with central
#: differences of whole runs to 4e-8 to 3.5e-7).
TOLERANCE = 1e-12
#: Below this quasi-static tip error (m) the damping falls as |e|²: the damped steps keep
#: large corrections bounded near the straight arm, and within a millimetre the steps are
#: Newton's own (with fresh Jacobians each pass the paper's robot took 8 passes to 1e-12 m
#: this way, 10 with a fixed λ² = 1e-4 m²).
DAMPING_ERROR = 1e-3
#: rad (m for a prismatic joint): the forward difference of the effective Jacobians; its
#: truncation (~1e-4 relative) slows Newton's convergence a little and does not move the
#: solution of e(δ) = 0.
JACOBIAN_STEP = 1e-4
# A pass whose error grows beyond this factor is halved, up to this many times (a far
# design's first Newton steps can overshoot into a diverging iteration; the paper's robot's
# first pass grows its error 1.7x, and then converges, so it is left as it is).
_GROWTH = 2.0
_HALVINGS = 5


class CorrectedTrajectory(JointTrajectory):
    """``reference(t) + Δ(t)``, Δ a C² cubic spline through samples with zero end slopes
    (the correction holds still at the start and the end)."""

    n_joints: int

    def __init__(self, reference: JointTrajectory, times: np.ndarray, delta: np.ndarray):
        self.reference = reference
        self.duration = reference.duration
        self.n_joints = reference.n_joints
        self._t1 = float(times[-1])
        # imported where used: scipy.interpolate brings scipy.optimize (19.5 MB resident)
        from scipy.interpolate import CubicSpline

        self._spline = CubicSpline(times, delta, axis=0, bc_type="clamped")

    def __call__(self, t: float):
        q, qd, qdd = self.many(np.array([t]))
        return q[0], qd[0], qdd[0]

    def many(self, times):
        times = np.asarray(times, dtype=float)
        q, qd, qdd = self.reference.many(times)
        clipped = np.clip(times, 0.0, self._t1)
        inside = ((times >= 0.0) & (times <= self._t1))[:, None]
        return (
            q + self._spline(clipped),
            qd + inside * self._spline(clipped, 1),
            qdd + inside * self._spline(clipped, 2),
        )


def _tip_jacobian(model, data, q, frame):
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    return pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)[:3]


def compensated_command(
    build: Callable[[JointTrajectory], RobotSystem],
    reference: JointTrajectory,
    *,
    tolerance: float = TOLERANCE,
    max_iterations: int = 16,
    sample_step: float = 0.02,
    damping: float = 1e-4,
    start: CompensatedCommand | None = None,
) -> CompensatedCommand:
    """A `CorrectedTrajectory` whose quasi-static tip follows ``reference``'s rigid tip.

    Newton's method on the quasi-static tip error e(δ) at the samples, iterated until
    max_k |e_k| ≤ ``tolerance``: the plan is then the solution of e(δ) = 0 (with, for an arm
    of more than three joints, δ in the row space of the effective Jacobian: the least
    correction), not the end of a fixed number of passes, so it moves smoothly with the
    design it is planned for (what `flexmm.design` differentiates).

    Args:
        build: ``build(trajectory) -> RobotSystem`` (the robot as it will be simulated:
            flexible links, suspension, controller), called once a pass and once per joint
            for each effective Jacobian.
        reference: the command whose rigid forward kinematics (vehicle at its initial
            equilibrium) is the tip's target.
        tolerance: the quasi-static tip error (m) at which the plan has converged.
        max_iterations: passes before giving up (with a `FlexmmWarning`).
        sample_step: spacing of the correction's samples, s.
        damping: λ² of the damped least squares while the error is large, m² (keeps the
            step bounded near singular poses); it falls as |e_k|² below `DAMPING_ERROR`, so
            the last passes are Newton's full steps.
        start: a plan to start from (the same ``reference`` and grid, e.g. planned for a
            nearby design), its effective Jacobians included.

    An arm of three joints (J square: the solution of e(δ) = 0 is J's alone) reuses the
    last effective Jacobians while a pass cuts the error tenfold or more (a chord
    iteration, one build a pass); any other arm forms them afresh each pass (its least
    correction is defined by the Jacobian at the solution).

    Returns:
        the corrected command, its samples and effective Jacobians, and the quasi-static
        tip error (m) before each pass and after the last.
    """
    if not (tolerance > 0 and math.isfinite(tolerance)):
        raise ValueError(f"tolerance must be a positive distance in m, got {tolerance!r}")
    system = build(reference)
    t_end = system.t_end
    times = np.linspace(0.0, t_end, max(4, int(np.ceil(t_end / sample_step)) + 1))
    joints = reference.n_joints
    square = joints == 3
    delta = np.zeros((len(times), joints))
    jacobians = None
    trajectory: JointTrajectory = reference
    if start is not None:
        if start.times.shape != times.shape or not np.array_equal(start.times, times):
            raise ValueError("start: a plan on another sample grid (another duration or step)")
        delta = start.delta.copy()
        jacobians = start.jacobians if square else None
        trajectory = CorrectedTrajectory(reference, times, delta)
        system = build(trajectory)
    error = _static_error(system, times, trajectory, reference)
    residuals: list[float] = []
    converged = False
    for _ in range(max_iterations + 1):
        norms = np.linalg.norm(error, axis=1)
        residuals.append(float(norms.max()))
        if residuals[-1] <= tolerance:
            converged = True
            break
        if len(residuals) > max_iterations:
            break
        # a chord pass that did not cut the error tenfold: fresh Jacobians from here on
        if jacobians is not None and len(residuals) > 1 and residuals[-1] > 0.1 * residuals[-2]:
            jacobians = None
        if jacobians is None or not square:
            jacobians = _effective_jacobians(build, reference, times, delta, error)
        lam = damping * np.minimum(1.0, (norms / DAMPING_ERROR) ** 2)
        moved = delta.copy()
        for k in range(len(times)):
            jac = jacobians[k]
            # lstsq: an arm of fewer than three joints has a singular J Jᵀ once λ² → 0
            normal = jac @ jac.T + lam[k] * np.eye(3)
            moved[k] -= jac.T @ np.linalg.lstsq(normal, error[k], rcond=None)[0]
            if joints > 3:  # the least correction: δ's part in the Jacobian's null space off
                null = np.linalg.svd(jac)[2][3:]
                moved[k] -= null.T @ (null @ moved[k])
        step = moved - delta
        for halving in range(_HALVINGS + 1):
            trajectory = CorrectedTrajectory(reference, times, delta + step)
            trial = _static_error(build(trajectory), times, trajectory, reference)
            grown = np.linalg.norm(trial, axis=1).max()
            if grown <= _GROWTH * residuals[-1] or halving == _HALVINGS:
                break  # (not grown: NaN fails the test above, and the step is halved)
            step = 0.5 * step
        delta, error = delta + step, trial
    if not converged:
        warnings.warn(
            f"the corrected command did not converge: the quasi-static tip error is "
            f"{residuals[-1]:.3g} m after {len(residuals) - 1} passes (tolerance "
            f"{tolerance:g} m); the command is the last pass's",
            FlexmmWarning,
            stacklevel=2,
        )
    return CompensatedCommand(
        trajectory,
        CompensationReport(tuple(residuals), converged),
        times,
        delta,
        jacobians
        if jacobians is not None
        else _effective_jacobians(build, reference, times, delta, error),
    )


def _effective_jacobians(
    build: Callable[[JointTrajectory], RobotSystem],
    reference: JointTrajectory,
    times: np.ndarray,
    delta: np.ndarray,
    error: np.ndarray,
) -> np.ndarray:
    """(samples, 3, joints) effective Jacobians of the quasi-static tip error at the
    correction ``delta`` (its error ``error``, `_static_error`), by forward differences of
    `JACOBIAN_STEP` per joint: moving the arm also moves the vehicle's equilibrium (its
    centre of mass shifts), which the rigid Jacobian misses and which makes a plain fixed
    point diverge on a soft suspension."""
    jacobians = np.zeros((len(times), 3, reference.n_joints))
    for j in range(reference.n_joints):
        shifted = delta.copy()
        shifted[:, j] += JACOBIAN_STEP
        moved = CorrectedTrajectory(reference, times, shifted)
        moved_error = _static_error(build(moved), times, moved, reference)
        jacobians[:, :, j] = (moved_error - error) / JACOBIAN_STEP
    return jacobians


@dataclass(frozen=True)
class CompensationReport:
    """Quasi-static tip error (m) before each correction pass and after the last, and
    whether it reached the tolerance."""

    residuals: tuple[float, ...]
    converged: bool


@dataclass(frozen=True, eq=False)
class CompensatedCommand:
    """What `compensated_command` plans.

    Attributes:
        trajectory: the corrected command (the reference itself when no pass was needed).
        report: how well it converged.
        times: (samples,) the correction's sample times, s; delta: (samples, joints) the
            correction there, rad (or m); jacobians: (samples, 3, joints) the effective
            Jacobians of the last pass, m per rad (a later plan's start).
    """

    trajectory: JointTrajectory
    report: CompensationReport
    times: np.ndarray
    delta: np.ndarray
    jacobians: np.ndarray


def _static_error(
    system: RobotSystem, times: np.ndarray, trajectory: JointTrajectory, reference: JointTrajectory
) -> np.ndarray:
    """(samples, 3) the quasi-static tip of ``system`` (commanded along ``trajectory``) less
    its target, the rigid tip of ``reference`` with the vehicle at the run's initial
    equilibrium (what the run's tip error is measured against), world frame, m."""
    tips, _ = _quasi_static_tips(system, times, trajectory, rigid=False)
    return tips - _quasi_static_tips(system, times, reference, rigid=True)


def _quasi_static_tips(
    system: RobotSystem, times: np.ndarray, trajectory: JointTrajectory, *, rigid: bool
):
    """Tip positions (world) of the quasi-static response x_qs = K⁻¹F at ``times`` and the
    rigid tip Jacobians w.r.t. the arm joints; ``rigid``: the rigid forward kinematics of
    ``trajectory`` with the vehicle at its initial equilibrium (the target)."""
    pert = system.perturbation
    model = pert.model
    data = model.createData()
    models = system.models
    locked = system.locked
    tip = models.tip_frame(locked)
    arm_v = models.arm_v(locked)
    q_nom = system.nominal.configurations(times)
    if rigid:
        base = None if locked else q_nom[0][:7]
        joints = trajectory.many(times)[0]
        out = np.zeros((len(times), 3))
        for k in range(len(times)):
            pin.framesForwardKinematics(model, data, models.configuration(locked, joints[k], base))
            out[k] = data.oMf[tip].translation
        return out
    history = pert.history(times, static=True)
    tips = np.zeros((len(times), 3))
    jacobians = np.zeros((len(times), 3, len(arm_v)))
    # The vehicle's quasi-static motion is its nominal path already; solving its soft
    # suspension against the arm's inertial loads would make it respond to dynamics it
    # cannot follow, so only the arm's coordinates take the quasi-static response.
    size = history.K.shape[1]  # with a controller's sensor states after the coordinates
    free = np.ones(size, dtype=bool)
    free[pert.layout.vehicle] = False
    for k in range(len(times)):
        x = np.zeros(size)
        x[free] = np.linalg.solve(history.K[k][np.ix_(free, free)], history.F[k][free])
        q = pin.integrate(model, q_nom[k], pert.pinocchio_displacement(x[: pert.size]))
        pin.framesForwardKinematics(model, data, q)
        tips[k] = data.oMf[tip].translation
        jacobians[k] = _tip_jacobian(model, data, q_nom[k], tip)[:, arm_v]
    return tips, jacobians

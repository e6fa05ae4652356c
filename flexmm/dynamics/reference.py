"""The nonlinear rigid reference: the same robot, controller and command, integrated fully
nonlinearly with Pinocchio's articulated-body algorithm (ABA).

State (q, v) of the Pinocchio model (floating base on the suspension, or fixed base when
locked); accelerations a = ABA(q, v, τ) with τ = [suspension wrench; controller torques],
the suspension wrench with the spec's nonlinear corner law when it has one.
Classical RK4 with the configuration advanced on the Lie group by ``pinocchio.integrate``;
the default step (0.2 ms) is far below the fastest time constant (the 10 Hz servo and
suspension), so the step error is negligible against the perturbation method's. It starts
from the nonlinear static equilibrium under gravity with the controller holding the start
pose.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import cast

import numpy as np
import pinocchio as pin

from flexmm.dynamics.equilibrium import controlled_equilibrium
from flexmm.dynamics.simulate import measured_state, result_from_configurations, run_metadata
from flexmm.dynamics.system import RobotSystem
from flexmm.errors import DivergenceError, FlexmmError
from flexmm.model.nonlinear_suspension import NonlinearCorners
from flexmm.model.suspension import SuspensionForce
from flexmm.results import SimulationResult

__all__ = ["simulate_reference"]


def simulate_reference(
    system: RobotSystem,
    *,
    step: float = 2e-4,
    output_step: float | None = None,
    progress: Callable[[float], None] | None = None,
    name: str = "reference",
) -> SimulationResult:
    """Simulate ``system`` nonlinearly (ABA + RK4); outputs every ``output_step`` s
    (default: the spec's step)."""
    if system.controller is None:
        raise FlexmmError("the nonlinear reference needs a controller (joints not prescribed)")
    output_step = system.spec.simulation.step if output_step is None else output_step
    every = max(1, round(output_step / step))
    model = system.nominal.model
    data = model.createData()
    models = system.models
    arm_v = models.arm_v(system.locked)
    linear = system.suspension
    law = system.spec.suspension.nonlinear
    suspension: SuspensionForce | None = linear
    if linear is not None and law is not None:  # the corner law, exact, as in simulate
        suspension = NonlinearCorners(linear, law)
    controller = system.controller
    trajectory = system.trajectory

    def torques(t: float, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q_cmd, qd_cmd, qdd_cmd = trajectory(t)
        from flexmm.dynamics.controller import JointCommand

        tau_joint = controller.torque(
            t, JointCommand(q_cmd, qd_cmd, qdd_cmd), measured_state(system, t, q, v, q_cmd)
        )
        tau = np.zeros(model.nv)
        tau[arm_v] = tau_joint
        if suspension is not None:
            tau[:6] = suspension.wrench(pin.XYZQUATToSE3(q[:7]), v[:6])
        return tau, tau_joint

    def accel(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return cast(np.ndarray, pin.aba(model, data, q, v, torques(t, q, v)[0]))

    q0_guess, _, _ = system.nominal.state(0.0)
    q = controlled_equilibrium(
        models, system.locked, suspension, controller, system.nominal.command(0.0), q0_guess
    )
    v = np.zeros(model.nv)
    n_steps = round(system.t_end / step)
    times, configs, joint_torques = [], [], []
    for k in range(n_steps + 1):
        t = k * step
        if k % every == 0:
            times.append(t)
            configs.append(q.copy())
            joint_torques.append(torques(t, q, v)[1])
        if k == n_steps:
            break
        h = step
        k1v, k1a = v, accel(t, q, v)
        q2 = pin.integrate(model, q, 0.5 * h * k1v)
        k2v = v + 0.5 * h * k1a
        k2a = accel(t + 0.5 * h, q2, k2v)
        q3 = pin.integrate(model, q, 0.5 * h * k2v)
        k3v = v + 0.5 * h * k2a
        k3a = accel(t + 0.5 * h, q3, k3v)
        q4 = pin.integrate(model, q, h * k3v)
        k4v = v + h * k3a
        k4a = accel(t + h, q4, k4v)
        q = pin.integrate(model, q, h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v))
        v = v + h / 6 * (k1a + 2 * k2a + 2 * k3a + k4a)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise DivergenceError(t + h, k + 1, "state", float("nan"), "reduce the reference step")
        if progress is not None and k % 50 == 0:
            progress(k / n_steps)
    if progress is not None:
        progress(1.0)
    meta = run_metadata(system, "nonlinear_aba_rk4", step, case=name, output_step_s=output_step)
    return result_from_configurations(
        system, np.array(times), np.array(configs), np.array(joint_torques), meta
    )

"""Where every body is over a simulation: the input of playback and of any drawing.

`body_motion` turns a `SimulationResult` of a `RobotSystem` back into world placements of
every URDF link (through Pinocchio's forward kinematics of the perturbed configuration
q_n(t) ⊕ x(t)), the commanded ("ghost") placements, and, for each flexible link, the world
positions of its FE nodes with the elastic displacement Ψη magnified.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from flexmm.dynamics.system import RobotSystem
from flexmm.results import SimulationResult

__all__ = ["BodyMotion", "body_motion"]


@dataclass(frozen=True)
class BodyMotion:
    """World motion of the robot's bodies at the sampled instants.

    Attributes:
        t: (N,) s.
        frames: URDF link names drawn (every link of the model).
        placements: (N, frames, 4, 4) world placements of the links, actual motion.
        commanded: (N, frames, 4, 4) the same for the commanded rigid motion (vehicle at
            its initial pose, elastic joints at rest).
        flexible_nodes: link name -> (N, nodes, 3) world positions of its FE nodes, the
            elastic displacements multiplied by ``magnification``.
        tip: (N, 3) payload point, world, m (actual, not magnified).
        magnification: the factor applied to the elastic displacements.
    """

    t: np.ndarray
    frames: tuple[str, ...]
    placements: np.ndarray
    commanded: np.ndarray
    flexible_nodes: dict[str, np.ndarray]
    tip: np.ndarray
    magnification: float


def body_motion(
    system: RobotSystem, result: SimulationResult, *, magnification: float = 1.0, every: int = 1
) -> BodyMotion:
    """Body motion of ``result`` (a perturbation-method result of ``system``), every
    ``every``-th sample."""
    if "coordinates" not in result.extra:
        raise ValueError("the result has no 'coordinates' (not a perturbation-method run)")
    pert = system.perturbation
    model = pert.model
    data = model.createData()
    locked = system.locked
    models = system.models
    index = np.arange(0, len(result.t), max(1, int(every)))
    times = result.t[index]
    coordinates = np.asarray(result.extra["coordinates"])[index]
    nominal_q = system.nominal.configurations(times)
    frame_ids = [i for i, f in enumerate(model.frames) if f.type == pin.FrameType.BODY]
    names = tuple(model.frames[i].name for i in frame_ids)
    placements = np.zeros((len(times), len(frame_ids), 4, 4))
    commanded = np.zeros_like(placements)
    tip = np.zeros((len(times), 3))
    tip_frame = models.tip_frame(locked)
    flexible = {
        item.link.name: np.zeros((len(times), item.link.body.n_nodes, 3)) for item in pert.flexible
    }
    base0 = None
    for k in range(len(times)):
        full = pert.expand(coordinates[k])
        q = pin.integrate(model, nominal_q[k], full[: model.nv])
        if base0 is None and not locked:
            base0 = q[:7].copy()
        pin.framesForwardKinematics(model, data, q)
        for j, fid in enumerate(frame_ids):
            placements[k, j] = data.oMf[fid].homogeneous
        tip[k] = data.oMf[tip_frame].translation
        for item in pert.flexible:
            link = item.link
            u = link.psi @ full[item.eta]
            nodes = link.body.node_positions + magnification * u.reshape(-1, 6)[:, :3]
            world = data.oMi[item.joint_id]
            flexible[link.name][k] = nodes @ world.rotation.T + world.translation
        cmd = system.trajectory(float(times[k]))[0]
        q_cmd = models.configuration(locked, cmd, None if locked else base0)
        pin.framesForwardKinematics(model, data, q_cmd)
        for j, fid in enumerate(frame_ids):
            commanded[k, j] = data.oMf[fid].homogeneous
    return BodyMotion(times, names, placements, commanded, flexible, tip, float(magnification))

"""Building a closed-loop system: the plant of a spec and a controller made for it.

Use::

    system = build_system(spec)                                   # the sidecar's PD
    system = build_system(spec, SystemOptions(locked=True, flexible=True))
    system = build_system(spec, controller=None)                  # joints prescribed
    system = build_system(spec, controller=lambda plant: FreeJoints(plant.models.n_joints))

A controller is given as a factory (`ControllerFactory`, plant → controller), so that a
controller built from the plant (its nominal motion, its equations) is made once, for the
system it runs in.
"""

from __future__ import annotations

from flexmm.control.pd import spec_pd
from flexmm.dynamics.system import (
    ControllerFactory,
    RobotSystem,
    SystemOptions,
    build_plant,
    close_loop,
)
from flexmm.dynamics.trajectory import JointTrajectory
from flexmm.model.spec import RobotSpec

__all__ = ["build_system"]


def build_system(
    spec: RobotSpec,
    options: SystemOptions | None = None,
    trajectory: JointTrajectory | None = None,
    *,
    controller: ControllerFactory | None = spec_pd,
    reference: JointTrajectory | None = None,
) -> RobotSystem:
    """The robot of ``spec`` under ``options`` (default `SystemOptions()`), commanded along
    ``trajectory`` (default: the spec's A → B motion), closed by ``controller(plant)``
    (default: the sidecar's PD, `spec_pd`; None: joints prescribed along the command).
    ``reference``: the command the tip error is measured against when ``trajectory`` is a
    corrected one."""
    plant = build_plant(spec, options, trajectory, reference=reference)
    return close_loop(plant, controller)

"""Actuator limits: the peak joint torques of a run against what the drives can deliver.

`effort_limits` reads the limits (the sidecar's ``control.effort_limits``, else the URDF's
``<limit effort>``); `actuator_check` compares a run's peak |τ| per joint with them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexmm.dynamics.system import RobotSystem
from flexmm.model.joint_limits import UNLIMITED
from flexmm.model.robot import RobotModels
from flexmm.model.spec import RobotSpec
from flexmm.results import SimulationResult

__all__ = ["ActuatorCheck", "actuator_check", "effort_limits"]


@dataclass(frozen=True)
class ActuatorCheck:
    """Peak joint torques of a run against the actuators' limits.

    Attributes:
        joints: joint names.
        peak: (n,) largest |torque| of the run, N·m.
        limit: (n,) the actuators' limits, N·m (inf: none given).
        source: where the limits come from ("spec control.effort_limits" or the URDF).
    """

    joints: tuple[str, ...]
    peak: np.ndarray
    limit: np.ndarray
    source: str

    @property
    def ratio(self) -> np.ndarray:
        """peak / limit per joint (above 1: the actuator saturates)."""
        return self.peak / self.limit

    @property
    def exceeded(self) -> tuple[str, ...]:
        """Joints whose peak torque exceeds their limit."""
        return tuple(j for j, r in zip(self.joints, self.ratio, strict=True) if r > 1.0)


def effort_limits(spec: RobotSpec, models: RobotModels) -> tuple[np.ndarray, str]:
    """The arm's actuator torque limits, N·m, and their source: the spec's
    ``control.effort_limits`` when given, else the URDF's ``<limit effort>`` (inf where the
    URDF gives none)."""
    if spec.control.effort_limits is not None:
        return np.array(spec.control.effort_limits, dtype=float), "control.effort_limits"
    limits = np.array(models.fixed.effortLimit)[models.arm_v_fixed]
    limits = np.where((limits <= 0) | (limits >= UNLIMITED), np.inf, limits)
    return limits, f"URDF {spec.model.urdf.name} <limit effort>"


def actuator_check(system: RobotSystem, result: SimulationResult) -> ActuatorCheck:
    """`ActuatorCheck` of ``result`` (a run of ``system``)."""
    limits, source = effort_limits(system.spec, system.models)
    return ActuatorCheck(
        tuple(system.models.joint_names), np.asarray(result.peak_joint_torque), limits, source
    )

"""The controllers of the control study (beyond the paper): what each one is.

Each `ControllerVariant` of `CONTROLLERS` is the paper's PD, a corrected command
(`flexmm.planner`), an outer loop (vehicle feedback, end-point feedback) on the same PD, or a
combination; `flexmm.studies.control` runs them on S5.

The sensors' parameters are chosen, not the paper's (it has no such controllers):

* IMU + height sensor (vehicle pose): 20 Hz bandwidth, 10 ms delay — a MEMS IMU's digital
  low-pass and a 100 Hz pose estimate's latency; noise 0.1 mm and 0.1 mrad (1 σ), a
  fused attitude estimate's and a laser height sensor's resolution.
* End-point sensor (a position-sensitive detector or camera watching a target on the
  payload): 100 Hz bandwidth, 2 ms delay, 0.1 mm noise (1 σ), 20 mm range — the half-width
  of a 40 mm detector; S5's error leaves it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from flexmm.control.end_point import EndPointFeedbackPD
from flexmm.control.sensor import SensorModel
from flexmm.control.vehicle_feedback import VehicleFeedbackPD
from flexmm.dynamics.system import ControllerFactory

__all__ = [
    "AGGRESSIVE_DAMPING",
    "CONTROLLERS",
    "END_POINT_SENSOR",
    "IMU_SENSOR",
    "TIP_DAMPING_TIME",
    "TIP_STIFFNESS",
    "ControllerVariant",
    "controller_variant",
]

IMU_SENSOR = SensorModel(bandwidth=20.0, delay=0.01, noise=(1e-4, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4))
END_POINT_SENSOR = SensorModel(bandwidth=100.0, delay=0.002, noise=1e-4, range=0.02, seed=1)
#: Tip spring of the end-point loop, N/m, and its damping time constant, s: a quarter of
#: the critical stiffness without delay (3.25e5 N/m on S5 at rest at pose B, reported_errors;
#: 8.3e5 before link 1's twist was modelled, issue 18), so that the loop tolerates 23 ms of
#: delay (the end-point sensor's is 2 ms; at the former 2e5 N/m the critical delay is 3.4 ms
#: and the loop through the sensor is unstable at rest).
TIP_STIFFNESS = 8e4
TIP_DAMPING_TIME = 0.01
#: λ² (m²) of the vehicle feedback's inverse kinematics in the row that shows what a smaller
#: one does: 2 mm, but the closed loop is unstable at rest at pose B (the default, 5e-3 m²,
#: keeps it stable along the whole path).
AGGRESSIVE_DAMPING = 1e-3


@dataclass(frozen=True)
class ControllerVariant:
    """One controller of the study.

    Attributes:
        name: short label.
        description: what it does.
        corrected: the command is corrected for the predicted static response.
        controller: ``controller(scale) -> ControllerFactory``, the outer loop on the
            sidecar's PD with its gain multiplied by ``scale`` (1: as designed; other
            values for the gain margin); None: the PD itself.
        step: time step, s (None: the spec's); sensors' fast states need a finer one.
    """

    name: str
    description: str
    corrected: bool = False
    controller: Callable[[float], ControllerFactory] | None = None
    step: float | None = None


def _vehicle(damping: float = 5e-3, sensor: SensorModel | None = None):
    def make(scale: float = 1.0) -> ControllerFactory:
        """``scale`` multiplies the feedback's gain (1: the full correction)."""
        return VehicleFeedbackPD.factory(gain=scale, damping=damping, sensor=sensor)

    return make


def _end_point(sensor: SensorModel | None = None, vehicle: bool = False):
    def make(scale: float = 1.0) -> ControllerFactory:
        """``scale`` multiplies the tip spring and damper (the end-point loop's gain)."""
        options: dict[str, Any] = {
            "law": "transpose",
            "tip_stiffness": scale * TIP_STIFFNESS,
            "tip_damping": scale * TIP_DAMPING_TIME * TIP_STIFFNESS,
        }
        if sensor is not None:
            options["sensor"] = sensor
        if vehicle:
            options["inner"] = VehicleFeedbackPD.factory()
        # the target: the plant's tip reference, the uncorrected command
        return EndPointFeedbackPD.factory(**options)

    return make


CONTROLLERS: tuple[ControllerVariant, ...] = (
    ControllerVariant("PD", "the paper's: joint PD + rigid gravity feed-forward"),
    ControllerVariant(
        "corrected command",
        "command corrected for the predicted sag and vehicle tilt (Newton, effective Jacobian)",
        corrected=True,
    ),
    ControllerVariant(
        "vehicle feedback",
        "measured vehicle rocking fed back through DLS IK",
        controller=_vehicle(),
    ),
    ControllerVariant(
        "corrected + vehicle feedback",
        "both (λ² = 5e-3 m²: frozen-time stable along the whole path)",
        corrected=True,
        controller=_vehicle(),
    ),
    ControllerVariant(
        "corrected + vehicle feedback, λ² = 1e-3",
        f"both, λ² = {AGGRESSIVE_DAMPING:g} m²: larger IK gains near the straight arm",
        corrected=True,
        controller=_vehicle(AGGRESSIVE_DAMPING),
    ),
    ControllerVariant(
        "corrected + vehicle feedback, IMU",
        "both, through the IMU (20 Hz, 10 ms, noise)",
        corrected=True,
        controller=_vehicle(sensor=IMU_SENSOR),
        step=5e-4,
    ),
    ControllerVariant(
        "end-point",
        f"tip spring {TIP_STIFFNESS:.0e} N/m through Jᵀ, ideal sensor",
        controller=_end_point(),
    ),
    ControllerVariant(
        "end-point, sensor",
        "the same through the end-point sensor (100 Hz, 2 ms, noise, 20 mm range)",
        controller=_end_point(END_POINT_SENSOR),
        step=2.5e-4,
    ),
    ControllerVariant(
        "corrected + end-point, sensor",
        "corrected command + end-point sensor loop",
        corrected=True,
        controller=_end_point(END_POINT_SENSOR),
        step=2.5e-4,
    ),
    ControllerVariant(
        "corrected + vehicle + end-point, sensor",
        "all three",
        corrected=True,
        controller=_end_point(END_POINT_SENSOR, vehicle=True),
        step=2.5e-4,
    ),
)


def controller_variant(name: str) -> ControllerVariant:
    """The variant ``name`` of `CONTROLLERS`.

    Raises:
        ValueError: ``name`` is not one of them.
    """
    variants = {v.name: v for v in CONTROLLERS}
    if name not in variants:
        raise ValueError(
            f"unknown controller {name!r}: expected one of " + ", ".join(repr(v) for v in variants)
        )
    return variants[name]

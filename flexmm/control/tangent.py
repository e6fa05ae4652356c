"""The derivative of a run's controller along a design direction, for the controllers that
have one: the sidecar's PD (`flexmm.control.pd.pd_tangent`) and the vehicle feedback on an
ideal sensor (`flexmm.control.vehicle_feedback.vehicle_feedback_tangent`)."""

from __future__ import annotations

from flexmm.control.pd import PDController, pd_tangent
from flexmm.control.vehicle_feedback import VehicleFeedbackPD, vehicle_feedback_tangent
from flexmm.dynamics.controller import Controller
from flexmm.dynamics.sensitivity import ControllerTangent, PlantTangent
from flexmm.dynamics.system import Plant
from flexmm.errors import ModelError

__all__ = ["controller_tangent"]


def controller_tangent(
    controller: Controller, plant: Plant, tangent: PlantTangent, d_bandwidth: float = 0.0
) -> ControllerTangent:
    """d(gains, feed-forward) of ``controller`` on ``plant`` along ``tangent`` and d f_b (Hz
    per unit).

    Raises:
        ModelError: a controller without a derivative (the end-point loop, a sensor model).
    """
    # exact types: the end-point loop subclasses the PD, and its tip spring has no tangent
    if type(controller) is PDController:
        return pd_tangent(controller, plant, tangent, d_bandwidth)
    if type(controller) is VehicleFeedbackPD:
        return vehicle_feedback_tangent(controller, plant, tangent, d_bandwidth)
    raise ModelError(
        f"design sensitivities: the controller {type(controller).__name__} is not "
        "differentiated (the sidecar's PD and the vehicle feedback on an ideal sensor are)"
    )

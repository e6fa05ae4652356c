"""flexmm: dynamics of mobile robotic manipulators with flexible links and suspension.

The building blocks, in the order a user meets them::

    spec = flexmm.load_spec(flexmm.paper_spec_path())              # URDF + sidecar
    draft = flexmm.init_sidecar("panda", out="panda.toml")         # or any robot's first one
    options = flexmm.SystemOptions(locked=True, flexible=True)     # what this run models
    system = flexmm.build_system(spec, options)                    # the sidecar's PD
    result = flexmm.simulate(system)                               # perturbation method
    reference = flexmm.simulate_reference(system)                  # nonlinear ABA check
    result.save("out/S4")

Controllers are given to `build_system` as factories (plant → controller), e.g.
``controller=flexmm.VehicleFeedbackPD.factory()``. The paper's cases, its report, the
control study and sweeps are in `flexmm.studies`; design with exact sensitivities in
`flexmm.design`; figures in `flexmm.plots`; 3D playback in `flexmm.viz`; finite elements and
Craig-Bampton in `flexmm.fem`. These load on first use:
``import flexmm`` loads neither matplotlib nor meshcat.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from flexmm import design, fem, plots, studies, viz  # noqa: F401  (loaded on first use)
    from flexmm.control.end_point import EndPointFeedbackPD
    from flexmm.control.pd import PDController, spec_pd
    from flexmm.control.sensor import SensorModel
    from flexmm.control.system import build_system
    from flexmm.control.vehicle_feedback import VehicleFeedbackPD
    from flexmm.dynamics.controller import Controller
    from flexmm.dynamics.modes import natural_frequencies
    from flexmm.dynamics.reference import simulate_reference
    from flexmm.dynamics.simulate import simulate
    from flexmm.dynamics.system import Plant, RobotSystem, SystemOptions, build_plant, close_loop
    from flexmm.dynamics.trajectory import CallableTrajectory, PointToPoint, SampledTrajectory
    from flexmm.errors import DivergenceError, FlexmmError, FlexmmWarning, ModelError, SpecError
    from flexmm.model.paper_arm import paper_spec_path
    from flexmm.model.robot import build_models
    from flexmm.model.sidecar_init import init_sidecar
    from flexmm.model.spec import RobotSpec, load_spec
    from flexmm.results import SimulationResult, load_result

__version__ = "0.1.0"

# Where each public name is defined. Everything loads on first use (PEP 562), so that
# ``import flexmm.cli`` is instant and an interrupt during the heavy imports (Pinocchio,
# scipy) reaches the command line's handler.
_WHERE = {
    "CallableTrajectory": "flexmm.dynamics.trajectory",
    "Controller": "flexmm.dynamics.controller",
    "DivergenceError": "flexmm.errors",
    "EndPointFeedbackPD": "flexmm.control.end_point",
    "FlexmmError": "flexmm.errors",
    "FlexmmWarning": "flexmm.errors",
    "ModelError": "flexmm.errors",
    "PDController": "flexmm.control.pd",
    "Plant": "flexmm.dynamics.system",
    "PointToPoint": "flexmm.dynamics.trajectory",
    "RobotSpec": "flexmm.model.spec",
    "RobotSystem": "flexmm.dynamics.system",
    "SampledTrajectory": "flexmm.dynamics.trajectory",
    "SensorModel": "flexmm.control.sensor",
    "SimulationResult": "flexmm.results",
    "SpecError": "flexmm.errors",
    "SystemOptions": "flexmm.dynamics.system",
    "VehicleFeedbackPD": "flexmm.control.vehicle_feedback",
    "build_models": "flexmm.model.robot",
    "build_plant": "flexmm.dynamics.system",
    "build_system": "flexmm.control.system",
    "close_loop": "flexmm.dynamics.system",
    "load_result": "flexmm.results",
    "load_spec": "flexmm.model.spec",
    "init_sidecar": "flexmm.model.sidecar_init",
    "natural_frequencies": "flexmm.dynamics.modes",
    "paper_spec_path": "flexmm.model.paper_arm",
    "simulate": "flexmm.dynamics.simulate",
    "simulate_reference": "flexmm.dynamics.reference",
    "spec_pd": "flexmm.control.pd",
}

__all__ = [
    "CallableTrajectory",
    "Controller",
    "DivergenceError",
    "EndPointFeedbackPD",
    "FlexmmError",
    "FlexmmWarning",
    "ModelError",
    "PDController",
    "Plant",
    "PointToPoint",
    "RobotSpec",
    "RobotSystem",
    "SampledTrajectory",
    "SensorModel",
    "SimulationResult",
    "SpecError",
    "SystemOptions",
    "VehicleFeedbackPD",
    "build_models",
    "build_plant",
    "build_system",
    "close_loop",
    "init_sidecar",
    "load_result",
    "load_spec",
    "natural_frequencies",
    "paper_spec_path",
    "simulate",
    "simulate_reference",
    "spec_pd",
]

# Subpackages loaded on first use (`flexmm.studies.run_case(...)` after `import flexmm`):
# plots and viz bring matplotlib and meshcat, which a simulation does not need.
_LAZY = ("design", "fem", "plots", "studies", "viz")


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        value = getattr(importlib.import_module(_WHERE[name]), name)
        globals()[name] = value  # later look-ups skip this function
        return value
    if name in _LAZY:
        return importlib.import_module(f"flexmm.{name}")
    raise AttributeError(f"module 'flexmm' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_WHERE, *_LAZY])

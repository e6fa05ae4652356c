"""flexmm: dynamics of mobile robotic manipulators with flexible links and suspension.

The public API, in the order a user meets it::

    spec = flexmm.load_spec(flexmm.paper_spec_path())      # URDF + sidecar
    system = flexmm.build_system(spec, locked=True)        # models, command, control
    result = flexmm.simulate(system)                       # perturbation method
    reference = flexmm.simulate_reference(system)          # nonlinear ABA cross-check
    result.save("out/S1"); flexmm.plot_tip_error({"S1": result})
    s4 = flexmm.run_case("S4", calibration="reported_errors")  # flexible links
    control = flexmm.run_control_study(spec)               # S5 with each controller
"""

from flexmm.control.base import Controller, JointCommand, MeasuredState
from flexmm.control.compensation import VehicleFeedbackPD, compensated_command
from flexmm.control.end_point import EndPointFeedbackPD
from flexmm.control.free import FreeJoints
from flexmm.control.pd import PDController, design_pd
from flexmm.control.sensor import SensorModel
from flexmm.control.stability import ClosedLoopSpectrum, closed_loop_spectrum, critical_value
from flexmm.control_study import ControlStudy, controlled_system, run_control_study
from flexmm.dynamics.modes import NaturalFrequencies, natural_frequencies
from flexmm.dynamics.reference import simulate_reference
from flexmm.dynamics.simulate import simulate
from flexmm.dynamics.system import RobotSystem, build_system, with_controller
from flexmm.dynamics.trajectory import CallableTrajectory, PointToPoint, SampledTrajectory
from flexmm.errors import DivergenceError, FlexmmError, ModelError, SpecError
from flexmm.model.joint_limits import ActuatorCheck, actuator_check
from flexmm.model.paper_arm import paper_arm, paper_spec_path, paper_urdf_path
from flexmm.model.robot import RobotModels, build_models
from flexmm.model.spec import RobotSpec, load_spec
from flexmm.model.suspension import Suspension
from flexmm.model.suspension_design import design_suspension
from flexmm.model.urdf_generator import write_arm_urdf
from flexmm.paper_study import PaperStudy, run_paper_study, write_report
from flexmm.plots import plot_joint_angles, plot_joint_torques, plot_tip_error, plot_vehicle_motion
from flexmm.results import ResultsError, SimulationResult, load_result
from flexmm.scenarios import CALIBRATIONS, CASES, calibrated_spec, compare_with_paper, run_case

__version__ = "0.1.0"

__all__ = [
    "CALIBRATIONS",
    "CASES",
    "ActuatorCheck",
    "CallableTrajectory",
    "ClosedLoopSpectrum",
    "ControlStudy",
    "Controller",
    "DivergenceError",
    "EndPointFeedbackPD",
    "FlexmmError",
    "FreeJoints",
    "JointCommand",
    "MeasuredState",
    "ModelError",
    "NaturalFrequencies",
    "PDController",
    "PaperStudy",
    "PointToPoint",
    "ResultsError",
    "RobotModels",
    "RobotSpec",
    "RobotSystem",
    "SampledTrajectory",
    "SensorModel",
    "SimulationResult",
    "SpecError",
    "Suspension",
    "VehicleFeedbackPD",
    "actuator_check",
    "build_models",
    "build_system",
    "calibrated_spec",
    "closed_loop_spectrum",
    "compare_with_paper",
    "compensated_command",
    "controlled_system",
    "critical_value",
    "design_pd",
    "design_suspension",
    "load_result",
    "load_spec",
    "natural_frequencies",
    "paper_arm",
    "paper_spec_path",
    "paper_urdf_path",
    "plot_joint_angles",
    "plot_joint_torques",
    "plot_tip_error",
    "plot_vehicle_motion",
    "run_case",
    "run_control_study",
    "run_paper_study",
    "simulate",
    "simulate_reference",
    "with_controller",
    "write_arm_urdf",
    "write_report",
]

"""Design sensitivities are the exact derivatives of the discrete march: every kind of design
parameter's derivative of the tip error and the joint torques equals central differences of
the run itself (Richardson-extrapolated) to 1e-6 relative, on a locked vehicle and on the
suspension (its frequency targets and corner footprint too), and the lowest frequency's."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

import flexmm
from flexmm.control.pd import pd_tangent
from flexmm.design import design_variables, prepared_spec
from flexmm.design.evaluate import evaluate, lowest_frequency
from flexmm.dynamics.flexible import LinkSeed
from flexmm.dynamics.sensitivity import SensitivityRun, dynamic_parameters, plant_tangent
from flexmm.dynamics.system import SystemOptions
from flexmm.errors import ModelError
from flexmm.studies.cases import calibrated_spec
from flexmm.studies.control import planned_command

S4 = SystemOptions(locked=True, flexible=True)
S5 = SystemOptions(locked=False, flexible=True)


def _short(spec):
    """The paper's manoeuvre in 1 s with 0.2 s settling: the same physics, a third the steps."""
    motion = dataclasses.replace(spec.motion, duration=1.0, settle=0.2)
    return dataclasses.replace(spec, motion=motion)


@pytest.fixture(scope="module")
def paper():
    return _short(flexmm.load_spec(flexmm.paper_spec_path()))


@pytest.fixture(scope="module")
def compliant(paper):
    """The reported_errors calibration: compliant joints (for their stiffness)."""
    return calibrated_spec(paper, "reported_errors")


def _richardson(function, x, h):
    """(4 D(h/2) − D(h)) / 3 of the central differences D: error O(h⁴)."""
    d = [(function(x + s) - function(x - s)) / (2 * s) for s in (h, h / 2)]
    return (4 * d[1] - d[0]) / 3


def _relative(a, b):
    return float(np.abs(a - b).max() / np.abs(b).max())


def _exact_and_differences(spec, variable, options, relative_step, **run):
    """The exact derivatives of the run of ``spec`` (`evaluate`, with ``run``'s controller
    and command) along ``variable``, and central differences of the run itself
    (Richardson-extrapolated) at ``relative_step`` of the variable: (the evaluation, the
    tip error's differences, the joint torques' differences, flattened)."""
    exact = evaluate(spec, options, [variable], **run)

    def outputs(value):
        changed = evaluate(
            variable.apply(spec, value), options, [variable], derivatives=False, **run
        )
        return np.concatenate([changed.tip_error, changed.joint_torque.ravel()])

    x = variable.value(spec)
    differences = _richardson(outputs, x, relative_step * x)
    n = len(exact.tip_error)
    return exact, differences[:n], differences[n:]


@pytest.mark.parametrize("options", [S4, S5], ids=["locked", "on the suspension"])
def test_the_sensitivity_run_is_the_engines_run(paper, options):
    system = flexmm.build_system(paper, options)
    run = SensitivityRun(system)
    result = flexmm.simulate(system)
    assert _relative(run.tip_error, result.tip_error) < 1e-12
    assert _relative(run.joint_torque, result.joint_torque) < 1e-12


@pytest.mark.parametrize(
    ("name", "fixture", "relative_step"),
    [
        ("link2.outer_diameter", "paper", 1e-4),
        ("link1.wall", "paper", 1e-4),
        ("link3.wall", "paper", 1e-4),
        ("density", "paper", 1e-4),
        ("youngs_modulus", "paper", 1e-4),
        ("link2.joint_stiffness", "compliant", 1e-4),
        ("control.bandwidth", "paper", 1e-4),
    ],
)
def test_each_parameters_derivative_equals_central_differences(
    name, fixture, relative_step, request
):
    spec = request.getfixturevalue(fixture)
    (variable,) = design_variables(spec, [name])
    spec = prepared_spec(spec, [variable])
    exact, d_tip, d_torque = _exact_and_differences(spec, variable, S4, relative_step)
    assert _relative(exact.d_tip_error[:, 0], d_tip) < 1e-6
    assert _relative(exact.d_joint_torque[:, :, 0].ravel(), d_torque) < 1e-6
    assert np.abs(exact.d_tip_error).max() > 0  # a derivative that is there


def test_the_lowest_frequencys_derivative_equals_central_differences(compliant):
    variables = design_variables(compliant, ["link2.outer_diameter", "link1.joint_stiffness"])
    spec = prepared_spec(compliant, variables)
    _, exact, gap = lowest_frequency(spec, variables)
    assert gap > 1e-3  # a simple lowest mode: it has a derivative
    for i, variable in enumerate(variables):
        x = variable.value(spec)
        d = _richardson(
            lambda v, var=variable: lowest_frequency(var.apply(spec, v), [])[0], x, 1e-4 * x
        )
        assert exact[i] == pytest.approx(d, rel=1e-6)


def test_a_links_mass_follows_its_tube_and_the_rest_stays(paper):
    spec = prepared_spec(paper, design_variables(paper, ["tubes"]))
    same = flexmm.simulate(flexmm.build_system(spec, S4))
    tuned = flexmm.simulate(flexmm.build_system(paper, S4))
    assert _relative(same.tip_error, tuned.tip_error) < 1e-12  # the sidecar's own tube: as before
    link2 = next(f for f in spec.flexible if f.link == "link2")
    bigger = dataclasses.replace(link2, outer_diameter=0.25, inner_diameter=0.24)
    changed = dataclasses.replace(
        spec, flexible=tuple(bigger if f.link == "link2" else f for f in spec.flexible)
    )
    model = flexmm.build_system(changed, S4).plant.rigid_models.fixed
    before = flexmm.build_system(spec, S4).plant.rigid_models.fixed
    joint = model.getJointId("joint2")
    area = np.pi / 4 * (0.25**2 - 0.24**2) - np.pi / 4 * (0.2**2 - 0.196**2)
    assert model.inertias[joint].mass - before.inertias[joint].mass == pytest.approx(
        2700.0 * area * 0.75, rel=1e-12
    )


def test_dynamic_parameters_of_a_rigid_mass_matrix_are_pinocchios():
    from flexmm.fem import MassProperties

    props = MassProperties(3.0, np.array([0.1, -0.2, 0.3]), np.diag([0.5, 0.7, 0.9]))
    inertia = pin.Inertia(props.mass, props.center_of_mass, props.inertia)
    np.testing.assert_allclose(
        dynamic_parameters(props.rigid_mass_matrix()), inertia.toDynamicParameters(), atol=1e-14
    )


@pytest.mark.parametrize(
    "name",
    [
        "link1.wall",
        "density",
        "vehicle.suspension.frequency_z",
        "vehicle.suspension.frequency_x",
        "vehicle.suspension.track",
    ],
)
def test_on_the_suspension_each_derivative_equals_central_differences(name, paper):
    """The vehicle's part (suspension design, rest and path rebuilt: a fourth-order stencil)
    included. The whole run's outputs carry ~1e-9 relative of noise in the links' mass (the
    vehicle's Newton solves), so the differences take a 1 % step, whose Richardson
    extrapolation is accurate to O(h⁴) = 1e-8 (at 0.1 % the noise gives 1e-6)."""
    (variable,) = design_variables(paper, [name])
    spec = prepared_spec(paper, [variable])
    exact, d_tip, d_torque = _exact_and_differences(spec, variable, S5, 1e-2)
    assert _relative(exact.d_tip_error[:, 0], d_tip) < 1e-6
    assert _relative(exact.d_joint_torque[:, :, 0].ravel(), d_torque) < 1e-6
    assert np.abs(exact.d_tip_error).max() > 0


@pytest.mark.parametrize(
    "name", ["link2.wall", "vehicle.suspension.frequency_x", "control.bandwidth"]
)
def test_the_vehicle_feedbacks_derivative_equals_central_differences(name, paper):
    """The vehicle feedback's gains ride on the nominal path (its rigid tip Jacobians there),
    which moves with the design: their derivative comes by the vehicle's stencil, and the
    PD gains' by the gain law."""
    (variable,) = design_variables(paper, [name])
    spec = prepared_spec(paper, [variable])
    exact, d_tip, d_torque = _exact_and_differences(
        spec, variable, S5, 1e-2, controller="vehicle feedback"
    )
    assert _relative(exact.d_tip_error[:, 0], d_tip) < 1e-6
    assert _relative(exact.d_joint_torque[:, :, 0].ravel(), d_torque) < 1e-6


def test_on_a_corrected_command_held_fixed_the_derivative_equals_central_differences(paper):
    """The corrected command takes the tip error near zero at places, where its norm has a
    kink that central differences of the norm cannot resolve at a finite step (the
    derivative itself projects the smooth error vector): the tip error is compared where it
    is at least a tenth of its maximum, the torques everywhere."""
    from flexmm.studies.control import controlled_system

    (variable,) = design_variables(paper, ["link3.outer_diameter"])
    spec = prepared_spec(paper, [variable])
    # the command `flexmm run S5 --controller 'corrected command'` plans for these tubes
    command = controlled_system("corrected command", spec, "as_specified")[0].plant.trajectory
    controller = "vehicle feedback"  # on the corrected command: the best S5 controller
    exact, d_tip, d_torque = _exact_and_differences(
        spec, variable, S5, 3e-3, controller=controller, command=command
    )
    plain = evaluate(spec, S5, [], controller=controller)
    assert exact.max_tip_error < 0.5 * plain.max_tip_error  # the command does correct
    away = exact.tip_error > 0.1 * exact.max_tip_error
    assert away.mean() > 0.8
    assert _relative(exact.d_tip_error[away, 0], d_tip[away]) < 1e-6
    assert _relative(exact.d_joint_torque[:, :, 0].ravel(), d_torque) < 1e-6


@pytest.mark.parametrize("name", ["link3.outer_diameter", "vehicle.suspension.frequency_z"])
def test_through_the_command_replanned_for_the_design_the_derivative_equals_differences(
    name, paper
):
    """The best S5 controller, the corrected command with the vehicle feedback, re-plans
    its command for every design: the derivative takes the plan's own dependence on the
    design (the command re-planned by the stencil, `command_tangent`), and equals central
    differences of the whole pipeline, planner included, to 1e-6. Without it the tip
    error's derivative would be several times off (the command's part dominates)."""
    (variable,) = design_variables(paper, [name])
    spec = prepared_spec(paper, [variable])
    controller = "corrected + vehicle feedback"
    exact, d_tip, d_torque = _exact_and_differences(spec, variable, S5, 3e-3, controller=controller)
    away = exact.tip_error > 0.1 * exact.max_tip_error  # the norm's kinks near zero left out
    assert away.mean() > 0.8
    assert _relative(exact.d_tip_error[away, 0], d_tip[away]) < 1e-6
    assert _relative(exact.d_joint_torque[:, :, 0].ravel(), d_torque) < 1e-6
    # the same command held fixed: its derivative misses the plan's part, by far
    command = planned_command(spec).trajectory
    held = evaluate(spec, S5, [variable], controller="vehicle feedback", command=command)
    assert np.array_equal(held.tip_error, exact.tip_error)  # the same run
    assert _relative(held.d_tip_error[away, 0], d_tip[away]) > 0.1


def test_a_controller_without_a_derivative_is_refused(paper):
    from flexmm.control.tangent import controller_tangent
    from flexmm.studies.control_variants import controller_variant

    (variable,) = design_variables(paper, ["link2.wall"])
    spec = prepared_spec(paper, [variable])
    factory = controller_variant("end-point").controller(1.0)
    system = flexmm.build_system(spec, S5, controller=factory)
    tangent = plant_tangent(system.plant, variable.seeds().links)
    with pytest.raises(ModelError, match="EndPointFeedbackPD is not differentiated"):
        controller_tangent(system.controller, system.plant, tangent)
    with pytest.raises(ValueError, match="not differentiated"):
        evaluate(spec, S5, [variable], controller="end-point")


def test_a_suspension_parameter_of_a_locked_run_is_refused(paper):
    system = flexmm.build_system(paper, S4)
    (variable,) = design_variables(paper, ["vehicle.suspension.frequency_z"])
    with pytest.raises(ModelError, match="on the suspension"):
        plant_tangent(system.plant, {}, variable.suspension_direction(system.spec))


def test_on_the_suspension_without_gravity_sensitivities_are_refused(paper):
    system = flexmm.build_system(paper, SystemOptions(locked=False, flexible=True, gravity=False))
    (variable,) = design_variables(paper, ["vehicle.suspension.frequency_z"])
    with pytest.raises(ModelError, match="gravity"):
        plant_tangent(system.plant, {}, variable.suspension_direction(system.spec))


def test_a_tube_seed_needs_a_link_whose_mass_follows_its_tube(paper):
    system = flexmm.build_system(paper, S4)  # no urdf_tube: tuned to the URDF's inertia
    with pytest.raises(ModelError, match="urdf_tube"):
        plant_tangent(system.plant, {"link2": LinkSeed(outer_diameter=1.0)})


def test_the_pd_tangent_of_the_bandwidth_is_the_gain_law(paper):
    system = flexmm.build_system(paper, S4)
    tangent = plant_tangent(system.plant, {})
    d = pd_tangent(system.controller, system.plant, tangent, d_bandwidth=1.0)
    omega = 2 * np.pi * paper.control.bandwidth
    kp = system.controller.kp
    rows = system.perturbation.layout.joints
    np.testing.assert_allclose(d.gain_q[np.arange(len(kp)), rows], 2 * kp / omega * 2 * np.pi)

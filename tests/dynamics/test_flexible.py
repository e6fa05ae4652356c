"""Flexible links in the perturbation equations: consistency, energy, stiffening, statics."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg

from flexmm.control.free import FreeJoints
from flexmm.control.system import build_system
from flexmm.dynamics.integrator import integrate_newmark
from flexmm.dynamics.simulate import initial_perturbation, simulate
from flexmm.dynamics.system import SystemOptions
from flexmm.dynamics.trajectory import CallableTrajectory, PointToPoint
from flexmm.fem import FEBody, LumpedMass, solve_static


@pytest.fixture(scope="module")
def flexible_s4(paper_spec):
    return build_system(paper_spec, SystemOptions(locked=True, flexible=True))


def _undamped(spec, links=None):
    flexible = tuple(
        dataclasses.replace(f, damping_ratio=0.0)
        for f in spec.flexible
        if links is None or f.link in links
    )
    return dataclasses.replace(spec, flexible=flexible)


def test_paper_model_has_31_coordinates(paper_spec):
    """6 vehicle, 3 joints, 22 elastic: all six interface DOFs of the three links and the
    first bending pair of fixed-interface modes on links 2 and 3 (the paper's 23 counted
    bending DOFs and one mode a link)."""
    system = build_system(paper_spec, SystemOptions(locked=False, flexible=True))
    layout = system.perturbation.layout
    assert layout.size == 31
    assert len(layout.vehicle) == 6 and len(layout.joints) == 3 and len(layout.elastic) == 22


def test_fe_links_carry_the_urdf_mass_properties(flexible_s4):
    """Sᵀ M̄ S of each tuned FE link equals the link's spatial inertia in Pinocchio."""
    model = flexible_s4.perturbation.model
    for item in flexible_s4.perturbation.flexible:
        link = item.link
        fe = link.rigid_modes.T @ link.mass_full @ link.rigid_modes
        np.testing.assert_allclose(fe, model.inertias[item.joint_id].matrix(), atol=1e-10)


@pytest.mark.parametrize("t", (0.0, 1.3))
def test_rigid_block_of_M_still_equals_crba(t, flexible_s4, s1_system):
    pert = flexible_s4.perturbation
    rigid = s1_system.perturbation
    joints = pert.layout.joints
    mass = pert.terms(t).M[np.ix_(joints, joints)]
    q, _, _ = rigid.nominal.state(t)
    crba = pin.crba(rigid.model, rigid.model.createData(), q)
    crba = np.triu(crba) + np.triu(crba, 1).T
    np.testing.assert_allclose(mass, crba, rtol=1e-9, atol=1e-12 * np.abs(crba).max())


def test_stiff_links_turn_s4_into_s1(paper_spec):
    stiff = simulate(
        build_system(paper_spec, SystemOptions(locked=True, flexible=True, stiffness_scale=1e4))
    )
    rigid = simulate(build_system(paper_spec, SystemOptions(locked=True)))
    assert stiff.max_tip_error == pytest.approx(rigid.max_tip_error, rel=0.02)
    np.testing.assert_allclose(stiff.peak_joint_torque, rigid.peak_joint_torque, rtol=0.01)


@pytest.mark.parametrize("t", (0.4, 1.6))
def test_B_dot_of_the_flexible_model_equals_finite_difference(t, flexible_s4):
    nominal = flexible_s4.nominal
    h = 1e-5
    for item in flexible_s4.perturbation.flexible:
        for joint in (item.joint_id, item.elastic_joint_id):
            _, rate = nominal.compatibility(t, joint)
            plus, _ = nominal.compatibility(t + h, joint)
            minus, _ = nominal.compatibility(t - h, joint)
            np.testing.assert_allclose(rate, (plus - minus) / (2 * h), atol=1e-7)


def _spinning(spec, rate, t_end=3.0):
    return CallableTrajectory(
        lambda t: (np.array([rate * t, 0.0, 0.0]), np.array([rate, 0.0, 0.0]), np.zeros(3)),
        t_end,
        3,
    )


def test_free_undamped_motion_conserves_the_energy_the_equations_imply(paper_spec):
    """No gravity, base locked, joints free, links flexible and undamped, the straight arm
    spinning at 2 rad/s about joint 1, started deflected: the linear equations are
    gyroscopic (C = −Cᵀ, K = Kᵀ, constant), so E = ½ẋᵀMẋ + ½xᵀKx − Fᵀx is conserved."""
    spec = _undamped(paper_spec)
    system = build_system(
        spec,
        SystemOptions(locked=True, gravity=False, flexible=True),
        trajectory=_spinning(spec, 2.0),
        controller=lambda plant: FreeJoints(3),
    )
    pert = system.perturbation
    terms = pert.terms(0.0)
    assert np.abs(terms.C + terms.C.T).max() < 1e-9 * np.abs(terms.C).max()
    assert np.abs(terms.K - terms.K.T).max() < 1e-12 * np.abs(terms.K).max()
    # deflected start: link 3's tip pushed sideways and down by a 200 N load
    load = np.zeros(pert.size)
    load[pert.layout.index("link3.uy")] = 200.0
    load[pert.layout.index("link3.uz")] = -200.0
    free = pert.layout.elastic
    x0 = np.zeros(pert.size)
    x0[free] = np.linalg.solve(terms.K[np.ix_(free, free)], (terms.F + load)[free])
    run = integrate_newmark(pert.terms, x0, np.zeros_like(x0), 2.0, 1e-3)
    energy = np.array(
        [
            0.5 * v @ terms.M @ v + 0.5 * x @ terms.K @ x - terms.F @ x
            for x, v in zip(run.x, run.v, strict=True)
        ]
    )
    kinetic = np.array([0.5 * v @ terms.M @ v for v in run.v])
    assert kinetic.max() > 0.1 * abs(energy[0] - energy.min())  # it really moves
    assert np.abs(energy - energy[0]).max() < 1e-3 * kinetic.max()


def _single_link_spec(tmp_path, paper_spec, length=1.0):
    """A uniform steel tube cantilevered from a vertical spin axis (Southwell's problem)."""
    from flexmm.fem import Material, circular_tube, straight_link

    od, id_ = 0.03, 0.026
    steel = Material.from_poisson_ratio(210e9, 0.3, 7850.0)
    body = straight_link((0, 0, 0), (length, 0, 0), 20, circular_tube(od, id_, 0.3), steel)
    props = body.mass_properties()
    inertia = [[float(v) for v in row] for row in props.inertia]
    com_x, mass = float(props.center_of_mass[0]), float(props.mass)
    urdf = f"""<?xml version="1.0"?>
<robot name="spinner">
  <link name="hub"><inertial><origin xyz="0 0 0"/><mass value="10"/>
    <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <link name="beam"><inertial><origin xyz="{com_x!r} 0 0"/>
    <mass value="{mass!r}"/>
    <inertia ixx="{inertia[0][0]!r}" ixy="0" ixz="0" iyy="{inertia[1][1]!r}" iyz="0"
             izz="{inertia[2][2]!r}"/></inertial></link>
  <link name="tip"/>
  <joint name="spin" type="revolute"><parent link="hub"/><child link="beam"/>
    <origin xyz="0 0 0"/><axis xyz="0 0 1"/>
    <limit effort="100" velocity="100" lower="-1000" upper="1000"/></joint>
  <joint name="tip_joint" type="fixed"><parent link="beam"/><child link="tip"/>
    <origin xyz="{length} 0 0"/></joint>
</robot>
"""
    (tmp_path / "spinner.urdf").write_text(urdf)
    (tmp_path / "spinner.toml").write_text(f"""
[model]
urdf = "spinner.urdf"
vehicle_link = "hub"
tip_link = "tip"
arm_joints = ["spin"]
gravity = [0.0, 0.0, 0.0]
[vehicle]
locked = true
[vehicle.suspension]
corners = [[1, 1, 0], [-1, 1, 0], [0, -1, 0]]
[control]
[motion]
pose_a_deg = [0.0]
pose_b_deg = [0.0]
[flexible.beam]
elements = 20
normal_modes = 6
outer_diameter = {od}
inner_diameter = {id_}
youngs_modulus = 210e9
poisson_ratio = 0.3
density = 7850.0
damping_ratio = 0.0
""")
    from flexmm.model.spec import load_spec

    return load_spec(tmp_path / "spinner.toml")


def _elastic_frequencies(system, t=0.5):
    """Natural frequencies (Hz) and mode shapes of the elastic coordinates, joints held."""
    terms = system.perturbation.terms(t)
    e = system.perturbation.layout.elastic
    m, c, k = (a[np.ix_(e, e)] for a in (terms.M, terms.C, terms.K))
    n = len(e)
    state = np.block(
        [[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(m, k), -np.linalg.solve(m, c)]]
    )
    values, vectors = scipy.linalg.eig(state)
    keep = values.imag > 1e-6
    order = np.argsort(values.imag[keep])
    return values.imag[keep][order] / (2 * np.pi), vectors[:n, keep][:, order]


def _first_bending(system, names, t=0.5):
    freqs, shapes = _elastic_frequencies(system, t)
    layout = system.perturbation.layout
    out = {}
    for direction in ("uy", "uz"):
        index = next(i for i, e in enumerate(layout.elastic) if names[e].endswith(direction))
        share = np.abs(shapes[index]) / np.abs(shapes).max(axis=0)
        out[direction] = freqs[np.argmax(share > 0.5)]
    return out


def test_spinning_cantilever_stiffens_as_southwell_says(tmp_path, paper_spec):
    """Out of the plane of rotation ω² = ω₀² + K Ω² with Southwell's K ≈ 1.193 for the first
    mode of a uniform cantilever (zero hub radius); in the plane the centrifugal softening
    takes one Ω² away, K − 1 ≈ 0.193."""
    spec = _single_link_spec(tmp_path, paper_spec)
    names = None
    base = None
    results = {}
    for rate in (0.0, 60.0, 120.0):
        traj = CallableTrajectory(
            lambda t, r=rate: (np.array([r * t]), np.array([r]), np.zeros(1)), 1.0, 1
        )
        system = build_system(
            spec, SystemOptions(locked=True, flexible=True), trajectory=traj, controller=None
        )
        names = system.perturbation.layout.names
        results[rate] = _first_bending(system, names)
        if rate == 0.0:
            base = results[rate]
    for rate in (60.0, 120.0):
        omega_hz = rate / (2 * np.pi)
        out_of_plane = (results[rate]["uz"] ** 2 - base["uz"] ** 2) / omega_hz**2
        in_plane = (results[rate]["uy"] ** 2 - base["uy"] ** 2) / omega_hz**2
        assert out_of_plane == pytest.approx(1.193, rel=0.05)
        # in the plane: the same stiffening less the centrifugal softening Ω²
        assert in_plane == pytest.approx(out_of_plane - 1.0, abs=0.01)
    assert results[120.0]["uz"] > results[60.0]["uz"] > base["uz"]


def test_horizontal_arm_sags_as_the_full_fe_model_says(paper_spec):
    """Links 2 and 3 flexible (four fixed-interface modes each), joints rigid, arm straight
    and horizontal: the tip sag of the perturbation model equals a static solution of one
    unreduced FE model of both links with actuator 3 and the payload as lumped masses."""
    flexible = tuple(
        dataclasses.replace(f, normal_modes=4, boundary_dofs=("ux", "uy", "uz", "rx", "ry", "rz"))
        for f in paper_spec.flexible
        if f.link != "link1"
    )
    spec = dataclasses.replace(paper_spec, flexible=flexible)
    pose = np.radians([90.0, 0.0, 0.0])
    hold = PointToPoint(tuple(pose), tuple(pose), 1.0)
    system = build_system(
        spec, SystemOptions(locked=True, flexible=True), trajectory=hold, controller=None
    )
    pert = system.perturbation
    x0 = initial_perturbation(system)
    model = pert.model
    data = model.createData()
    q_n, _, _ = system.nominal.state(0.0)
    tip = system.models.tip_frame(True)
    pin.framesForwardKinematics(model, data, q_n)
    nominal_tip = data.oMf[tip].translation.copy()
    pin.framesForwardKinematics(
        model, data, pin.integrate(model, q_n, pert.pinocchio_displacement(x0))
    )
    sag = data.oMf[tip].translation - nominal_tip

    # the same two tuned links as one unreduced FE body, in link 2's frame
    link2, link3 = (item.link for item in pert.flexible)
    offset = link2.interface.distal
    labels = [("l2", n) for n in link2.body.node_labels]
    labels += [("l3", n) for n in link3.body.node_labels if n != "start"]
    positions = np.vstack([link2.body.node_positions, link3.body.node_positions[1:] + offset])

    def rename(body, tag):
        def node(n):
            return ("l2", "end") if (tag == "l3" and n == "start") else (tag, n)

        elements = [
            dataclasses.replace(e, nodes=tuple(node(n) for n in e.nodes)) for e in body.elements
        ]
        lumped = [dataclasses.replace(m, node=node(m.node)) for m in body.lumped_masses]
        return elements, lumped

    e2, m2 = rename(link2.body, "l2")
    e3, m3 = rename(link3.body, "l3")
    extra = [
        LumpedMass(("l2", "end"), 20.0, 0.08 * np.eye(3)),
        LumpedMass(("l3", "end"), 25.0, 0.1 * np.eye(3)),
    ]
    arm = FEBody(tuple(labels), positions, tuple(e2 + e3), tuple(m2 + m3 + extra), "arm")
    rotation = data.oMi[model.getJointId("joint2")].rotation
    gravity_local = rotation.T @ np.array([0.0, 0.0, -9.81])
    load = arm.mass_matrix() @ (arm.rigid_body_modes()[:, :3] @ gravity_local)
    static = solve_static(arm, load, clamped=[("l2", "start")])
    tip_fe = static.displacement[arm.dof_indices(("l3", "end"))[:3]]
    expected = rotation @ tip_fe
    assert sag[2] < 0
    print(f"tip sag: perturbation {sag} m, full FE {expected} m")
    np.testing.assert_allclose(sag, expected, rtol=0.01, atol=1e-3 * abs(expected[2]))


@pytest.mark.parametrize("t", (0.4, 1.1, 1.9))
def test_B_dot_and_B_ddot_of_material_points_equal_finite_differences(t, flexible_s4):
    """For points of the links and the payload, Ḃ and B̈ (from Pinocchio's acceleration
    derivatives, as the equations use them) equal the first and second time differences of
    B = ∂x/∂q along the nominal trajectory."""
    nominal = flexible_s4.nominal
    model = nominal.model
    h = 1e-4
    points = [
        (model.getJointId("joint2"), np.array([0.4, 0.0, 0.0])),
        (model.getJointId("joint3"), np.array([0.75, 0.0, 0.0])),
        (model.getJointId("link3__elastic"), np.zeros(3)),
    ]
    for joint, point in points:
        b, b_dot, b_ddot = nominal.point_compatibility(t, joint, point)
        plus = nominal.point_compatibility(t + h, joint, point)[0]
        minus = nominal.point_compatibility(t - h, joint, point)[0]
        np.testing.assert_allclose(b_dot, (plus - minus) / (2 * h), atol=1e-6)
        np.testing.assert_allclose(b_ddot, (plus - 2 * b + minus) / h**2, atol=1e-4)


def test_rnea_derivatives_leave_the_kinematics_derivatives_of_the_forward_pass(flexible_s4):
    """The link terms read each joint's kinematics derivatives from the data of
    computeRNEADerivatives (`PerturbationModel._rigid_many`): they are those of
    computeForwardKinematicsDerivatives, bit for bit, at random states."""
    pert = flexible_s4.perturbation
    model = pert.model
    rng = np.random.default_rng(4)
    for _ in range(3):
        q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
        v, a = rng.standard_normal(model.nv), rng.standard_normal(model.nv)
        rnea, kinematics = model.createData(), model.createData()
        pin.computeRNEADerivatives(model, rnea, q, v, a)
        pin.computeForwardKinematicsDerivatives(model, kinematics, q, v, a)
        for item in pert.flexible:
            j = item.joint_id
            ours = pin.getJointAccelerationDerivatives(model, rnea, j, pin.LOCAL)
            theirs = pin.getJointAccelerationDerivatives(model, kinematics, j, pin.LOCAL)
            for x, y in zip(ours, theirs, strict=True):
                assert np.array_equal(x, y)
            assert np.array_equal(rnea.v[j].vector, kinematics.v[j].vector)
            assert np.array_equal(rnea.a[j].vector, kinematics.a[j].vector)


def test_the_links_twists_and_accelerations_are_the_jacobians_products(flexible_s4):
    """`PerturbationModel._rigid_many` forms each link's twist as J v and its acceleration
    as (∂V/∂q) v + J a, the time derivative of V = J v in the link frame: Pinocchio's own
    twist and acceleration of the joint, to round-off, at random states."""
    pert = flexible_s4.perturbation
    model = pert.model
    rng = np.random.default_rng(5)
    count = 6
    q = np.array(
        [
            pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
            for _ in range(count)
        ]
    )
    v, a = rng.standard_normal((2, count, model.nv))
    *_, kinematics = pert._rigid_many((q, v, a))
    data = model.createData()
    for k in range(count):
        pin.forwardKinematics(model, data, q[k], v[k], a[k])
        for item, link in zip(pert.flexible, kinematics, strict=True):
            twist, acceleration = data.v[item.joint_id].vector, data.a[item.joint_id].vector
            assert np.abs(link.twist[k] - twist).max() <= 1e-14 * np.abs(twist).max()
            assert (
                np.abs(link.acceleration[k] - acceleration).max()
                <= 1e-14 * np.abs(acceleration).max()
            )


@pytest.mark.parametrize("eta", [[1, 2, 3, 7, 8], [5, 4, 9], list(range(0, 40, 2))])
def test_adding_by_runs_of_coordinates_equals_an_indexed_update(eta):
    """`flexible_link_terms` adds its blocks run by run of η (views) or, for many scattered
    runs, by one indexed update: both are total[:, R, C] += values."""
    from flexmm.dynamics.flexible import _add, _runs

    rng = np.random.default_rng(len(eta))
    eta = np.array(eta)
    rigid = np.arange(3)
    total = rng.standard_normal((4, 41, 41))
    expected = total.copy()
    for rows, columns in ((rigid, eta), (eta, rigid), (eta, eta)):
        values = rng.standard_normal((4, len(rows), len(columns)))
        expected[:, rows[:, None], columns] += values
        _add(total, _runs(rows), _runs(columns), values)
    assert np.array_equal(total, expected)
    starts = [0, *np.flatnonzero(np.diff(eta) != 1) + 1]
    for (local, full), start in zip(_runs(eta), starts, strict=True):
        assert local.start == start and np.array_equal(eta[local], np.arange(full.start, full.stop))

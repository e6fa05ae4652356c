"""Mass tuning from any valid inertia: exact whenever a physical correction exists, every
correction positive semidefinite, the closest one and a warning otherwise."""

from __future__ import annotations

import warnings
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

from flexmm.dynamics.flexible import build_flexible_link
from flexmm.errors import FlexmmWarning
from flexmm.fem import (
    Beam,
    FEBody,
    LumpedMass,
    MassProperties,
    Material,
    circular_tube,
    is_positive_definite,
    straight_link,
    tune_mass_properties,
)
from flexmm.model.flexible_urdf import FlexibleInterface, flexible_urdf
from flexmm.model.spec import FlexibleLinkSpec

ALUMINIUM = Material.from_poisson_ratio(69e9, 0.33, 2700.0, "aluminium 6061")
PAPER_TUBE = circular_tube(0.2, 0.196, ALUMINIUM.poisson_ratio)  # the paper's links
R_SQ = (0.1**2 + 0.098**2) / 2  # I_p/A of the paper tube, m²


def paper_link_2(n_elements: int = 40) -> FEBody:
    return straight_link((-0.75, 0, 0), (0, 0, 0), n_elements, PAPER_TUBE, ALUMINIUM)


def tube_mass(length: float) -> float:
    return ALUMINIUM.density * PAPER_TUBE.area * length


def tuned_silently(body, target, name=None):
    with warnings.catch_warnings():
        warnings.simplefilter("error", FlexmmWarning)
        return tune_mass_properties(body, target, name=name)


def assert_matches(tuned, target, rtol=1e-9):
    """The tuned body (from its assembled mass matrix) has the target's mass properties."""
    final = tuned.body.mass_properties()
    assert final.mass == pytest.approx(target.mass, rel=rtol)
    size = np.ptp(tuned.body.node_positions, axis=0).max()
    np.testing.assert_allclose(
        final.center_of_mass, target.center_of_mass, rtol=0, atol=rtol * size
    )
    error = np.linalg.norm(final.inertia - target.inertia) / np.linalg.norm(target.inertia)
    assert error < rtol
    assert tuned.report.reached and tuned.report.warning is None


def assert_corrections_physical(tuned):
    """Every added mass ≥ 0, every lumped inertia ⪰ 0, the nonstructural mass keeps a
    polar inertia ≥ 0 on every beam, and the mass matrix is positive definite."""
    report = tuned.report
    assert report.nonstructural_mass_per_length >= 0.0
    assert report.com_correction_mass >= 0.0
    for item in tuned.body.lumped_masses:
        if item.correction:
            assert item.mass >= 0.0
            moments = np.linalg.eigvalsh(item.inertia)
            assert moments.min() >= -1e-15 * max(abs(moments).max(), 1e-300)
    for beam in (e for e in tuned.body.elements if isinstance(e, Beam)):
        section = beam.section
        nonstructural_polar = (
            beam.nonstructural_mass_per_length * section.polar_second_moment / section.area
            + beam.nonstructural_polar_inertia_per_length
        )
        assert nonstructural_polar >= -1e-12 * beam.material.density * section.polar_second_moment
    assert is_positive_definite(tuned.body.mass_matrix())
    assert np.linalg.eigvalsh(tuned.body.mass_matrix().toarray()).min() > 0.0


# --- any reachable target is matched exactly ----------------------------------------------


def _physical_additions(rng, bare: FEBody) -> MassProperties:
    """The mass properties of ``bare`` plus a random physical correction: a uniform μ ≥ 0, a
    polar inertia per length j ≥ −μ I_p/A, point masses and rigid items (triangle-inequality
    inertias in rotated frames) anywhere around it, and a massless inertia ⪰ 0."""
    size = np.ptp(bare.node_positions, axis=0).max()
    section = bare.elements[0].section
    mu = rng.uniform(0.0, 20.0)
    j = rng.uniform(-mu * section.polar_second_moment / section.area, 0.05)
    lumps = []
    for _ in range(rng.integers(1, 4)):
        node = bare.node_labels[rng.integers(bare.n_nodes)]
        lumps.append(LumpedMass(node, rng.uniform(0.0, 5.0), offset=rng.normal(0, 0.3 * size, 3)))
    for _ in range(rng.integers(1, 3)):
        node = bare.node_labels[rng.integers(bare.n_nodes)]
        a, b = rng.uniform(0.01, 0.5, 2)
        moments = np.array([a, b, rng.uniform(abs(a - b), a + b)])  # I1 + I2 >= I3
        rotation = Rotation.random(random_state=rng).as_matrix()
        lumps.append(
            LumpedMass(
                node,
                rng.uniform(0.0, 5.0),
                rotation @ np.diag(moments) @ rotation.T,
                rng.normal(0, 0.3 * size, 3),
            )
        )
    rotation = Rotation.random(random_state=rng).as_matrix()
    massless = rotation @ np.diag(rng.uniform(0.0, 0.2, 3)) @ rotation.T
    lumps.append(LumpedMass(bare.node_labels[0], 0.0, massless, correction=True))
    loaded = bare.with_items(
        elements=[
            replace(e, nonstructural_mass_per_length=mu, nonstructural_polar_inertia_per_length=j)
            for e in bare.elements
        ],
        lumped_masses=lumps,
    )
    return loaded.mass_properties()


@pytest.mark.parametrize("seed", range(12))
def test_a_target_some_physical_correction_reaches_is_matched_exactly(seed):
    rng = np.random.default_rng(seed)
    start = rng.normal(0, 0.3, 3)
    end = start + Rotation.random(random_state=rng).apply([rng.uniform(0.2, 1.5), 0, 0])
    outer = rng.uniform(0.03, 0.2)
    section = circular_tube(outer, outer * rng.uniform(0.8, 0.98), 0.33)
    bare = straight_link(start, end, int(rng.integers(2, 30)), section, ALUMINIUM)
    target = _physical_additions(rng, bare)
    # a valid URDF inertia: products of inertia about the tube axis, triangle inequality
    moments = np.linalg.eigvalsh(target.inertia)
    assert moments[0] + moments[1] >= moments[2]
    axis = (end - start) / np.linalg.norm(end - start)
    transverse = np.linalg.svd(np.eye(3) - np.outer(axis, axis))[0][:, :2]
    assert np.abs(axis @ target.inertia @ transverse).max() > 1e-3 * moments[2]
    tuned = tuned_silently(bare, target)
    assert_matches(tuned, target)
    assert_corrections_physical(tuned)


def test_products_of_inertia_about_the_axis_are_met_by_the_schur_complement_polar_inertia():
    # Paper link 2 with a product I_xy = 0.2 kg·m² between the axis (x) and y.  A tube of
    # the link's mass smeared has axial m r² (r² = I_p/A) and transverse m L²/12 + m r²/2,
    # so G = I − those; G − j P ⪰ 0 with P = L e_x e_xᵀ needs j L ≤ G_xx − G_xy²/G_yy, and
    # the least-squares j L = G_xx would leave the lumped inertia [[0, .2], [.2, G_yy]] < 0.
    inertia = np.array([[0.3, 0.2, 0.0], [0.2, 4.8, 0.0], [0.0, 0.0, 4.8]])
    target = MassProperties(11.1, np.array([-0.375, 0.0, 0.0]), inertia)
    tuned = tuned_silently(paper_link_2(), target)
    assert_matches(tuned, target)
    assert_corrections_physical(tuned)
    g_xx = 0.3 - 11.1 * R_SQ
    g_yy = 4.8 - 11.1 * (0.75**2 / 12 + R_SQ / 2)
    report = tuned.report
    assert report.nonstructural_polar_inertia_per_length * 0.75 == pytest.approx(
        g_xx - 0.2**2 / g_yy, rel=1e-9
    )
    assert report.com_correction_mass == 0.0
    moments = np.linalg.eigvalsh(report.lumped_inertia)
    assert moments[0] == pytest.approx(0.0, abs=1e-12)  # on the cone's boundary
    np.testing.assert_allclose(moments[1:], sorted([g_yy, g_yy + 0.2**2 / g_yy]), rtol=1e-9)
    assert np.linalg.eigvalsh([[0.0, 0.2], [0.2, g_yy]]).min() < 0.0


def test_a_target_below_the_smeared_tube_is_reached_by_concentrating_the_added_mass():
    # Transverse 0.3 kg·m² is below 11.1 kg smeared over 0.75 m (0.52 kg·m²), above the bare
    # tube's 0.13: the added mass goes partly into a point at the centre of mass, the
    # smallest such point, μ L (L²/12 + r²/2) = 0.3 − m0 (L²/12 + r²/2).
    target = MassProperties.principal(11.1, 0.1, 0.3, 0.3, center_of_mass=(-0.375, 0, 0))
    tuned = tuned_silently(paper_link_2(40), target)
    assert_matches(tuned, target)
    assert_corrections_physical(tuned)
    per_kg = 0.75**2 / 12 + R_SQ / 2
    smeared = (0.3 - tube_mass(0.75) * per_kg) / per_kg
    report = tuned.report
    assert report.nonstructural_mass_per_length * 0.75 == pytest.approx(smeared, rel=1e-9)
    assert report.com_correction_mass == pytest.approx(11.1 - tube_mass(0.75) - smeared, rel=1e-9)
    np.testing.assert_allclose(report.com_correction_position, (-0.375, 0, 0), atol=1e-12)


# --- out of reach: the closest physical correction and a warning -------------------------


def test_a_target_below_the_bare_tube_warns_with_the_residual_and_stays_positive_definite():
    # The bare tube alone has m0 (L²/12 + r²/2) = 0.1304 kg·m² across its axis: 0.1 is out of
    # reach; the closest puts all the added mass at the centre of mass and keeps the excess.
    target = MassProperties.principal(11.1, 0.1, 0.1, 0.1, center_of_mass=(-0.375, 0, 0))
    with pytest.warns(FlexmmWarning) as record:
        tuned = tune_mass_properties(paper_link_2(40), target, name="link 2")
    text = str(record[0].message)
    alone = tube_mass(0.75) * (0.75**2 / 12 + R_SQ / 2)
    excess = np.sqrt(2) * (alone - 0.1)
    relative = excess / np.linalg.norm(target.inertia)
    for fragment in (
        "'link 2'",
        f"{excess:.4g} kg·m²",
        f"{relative:.2e} of ‖I_link‖_F",
        f"{alone:.4g} kg·m² in the FE link, 0.1 kg·m² in the link",
        "tube of OD 200 mm, wall 2 mm",
        "use a thinner or smaller tube, or a lower density",
    ):
        assert fragment in text, (fragment, text)
    report = tuned.report
    assert not report.reached and report.warning == text
    assert "TARGET NOT REACHED" in report.summary()
    assert report.inertia_residual == pytest.approx(relative, rel=1e-9)
    np.testing.assert_allclose(
        report.inertia_error, np.diag([0.0, alone - 0.1, alone - 0.1]), atol=1e-12
    )
    assert report.com_correction_mass == pytest.approx(11.1 - tube_mass(0.75), rel=1e-12)
    assert report.mass_residual < 1e-12 and report.com_residual < 1e-12
    assert_corrections_physical(tuned)


def test_an_axial_target_below_the_tube_wall_warns_with_the_tubes_axial_inertia():
    # The wall's own axial inertia ρ I_p L = m0 r² = 0.02469 kg·m² cannot be lowered: the
    # nonstructural mass goes to the axis (its polar inertia 0) and the link's 0.01 is missed.
    target = MassProperties.principal(11.1, 0.01, 4.8, 4.8, center_of_mass=(-0.375, 0, 0))
    with pytest.warns(FlexmmWarning, match="link 2") as record:
        tuned = tune_mass_properties(paper_link_2(), target, name="link 2")
    wall = tube_mass(0.75) * R_SQ
    text = str(record[0].message)
    assert f"already has an axial inertia of {wall:.4g} kg·m² about it" in text
    assert "above the link's 0.01 kg·m²" in text and "the tube axis" in text
    report = tuned.report
    assert report.final.inertia[0, 0] == pytest.approx(wall, rel=1e-9)
    np.testing.assert_allclose(report.final.inertia[1:, 1:], np.diag([4.8, 4.8]), rtol=1e-12)
    assert report.nonstructural_polar_inertia_per_length == pytest.approx(
        -report.nonstructural_mass_per_length * R_SQ, rel=1e-12
    )
    assert_corrections_physical(tuned)


def test_a_link_lighter_than_its_tube_warns_about_the_mass():
    target = MassProperties.principal(2.0, 0.1, 4.8, 4.8, center_of_mass=(-0.375, 0, 0))
    with pytest.warns(FlexmmWarning) as record:
        tuned = tune_mass_properties(paper_link_2(), target, name="link 2")
    text = str(record[0].message)
    assert f"weighs {tube_mass(0.75):.4g} kg, more than the link's 2 kg" in text
    report = tuned.report
    assert report.final.mass == pytest.approx(tube_mass(0.75), rel=1e-12)
    assert report.nonstructural_mass_per_length == 0.0 and report.com_correction_mass == 0.0
    assert report.mass_residual == pytest.approx(tube_mass(0.75) / 2.0 - 1.0, rel=1e-12)
    np.testing.assert_allclose(report.final.inertia[1:, 1:], np.diag([4.8, 4.8]), rtol=1e-12)
    assert_corrections_physical(tuned)


# --- URDF inertias ------------------------------------------------------------------------


def _robot_links(robot: str):
    """(link, tube end, URDF inertia) of every link of an example-robot-data arm whose next
    joint is at least 1 cm away (the tube runs from the joint to it)."""
    robots_loader = pytest.importorskip("example_robot_data.robots_loader")
    model = pin.buildModelFromUrdf(robots_loader.ROBOTS[robot]().df_path)
    for joint in range(1, model.njoints):
        children = [k for k in range(1, model.njoints) if model.parents[k] == joint]
        if children and np.linalg.norm(model.jointPlacements[children[0]].translation) > 0.01:
            inertia = model.inertias[joint]
            target = MassProperties(
                inertia.mass, np.array(inertia.lever), np.array(inertia.inertia)
            )
            yield model.names[joint], model.jointPlacements[children[0]].translation, target


@pytest.mark.parametrize("robot", ["xarm7", "z1"])
def test_xarm7_and_z1_links_are_tuned_exactly_with_a_tube_sized_as_the_link(robot):
    # A 40 x 1.5 mm aluminium tube from each joint to the next (3 to 15 % of the link's
    # mass). Their inertias have products about the tube axis: the least-squares axial
    # split leaves an indefinite lumped inertia on some (the failure this replaces).
    section = circular_tube(0.04, 0.037, 0.33)
    indefinite = 0
    links = list(_robot_links(robot))
    assert len(links) >= 4
    for joint, end, target in links:
        bare = straight_link((0, 0, 0), end, 10, section, ALUMINIUM, name=joint)
        tuned = tuned_silently(bare, target, name=f"{robot} {joint}")
        assert_matches(tuned, target)
        assert_corrections_physical(tuned)
        report = tuned.report
        pattern = np.linalg.norm(end) * np.outer(end, end) / (end @ end)
        gap = report.lumped_inertia + report.nonstructural_polar_inertia_per_length * pattern
        least_squares = np.sum(gap * pattern) / np.sum(pattern**2)
        indefinite += np.linalg.eigvalsh(gap - least_squares * pattern).min() < -1e-9
    assert indefinite >= 1


def _panda_link_2(**tube) -> tuple:
    robots_loader = pytest.importorskip("example_robot_data.robots_loader")
    urdf = robots_loader.ROBOTS["panda"]().df_path
    _, (interface,) = flexible_urdf(urdf, ("panda_link2",), "panda_link8")
    model = pin.buildModelFromUrdf(urdf)
    spec = FlexibleLinkSpec(link="panda_link2", **tube)
    return spec, interface, model.inertias[model.getJointId("panda_joint2")]


def test_panda_link_2_made_flexible_matches_its_urdf_inertia():
    # Its inertia has products of 0.01 kg·m² across the tube axis and a centre of mass
    # 13 cm from the tube's middle: tuned exactly, through the call site.
    spec, interface, inertia = _panda_link_2(outer_diameter=0.03, inner_diameter=0.028)
    with warnings.catch_warnings():
        warnings.simplefilter("error", FlexmmWarning)
        link = build_flexible_link(spec, interface, inertia)
    final = link.body.mass_properties()
    assert final.mass == pytest.approx(inertia.mass, rel=1e-9)
    np.testing.assert_allclose(final.center_of_mass, inertia.lever, rtol=0, atol=1e-9)
    np.testing.assert_allclose(final.inertia, inertia.inertia, rtol=0, atol=1e-9 * 0.04)
    assert link.tuning.reached
    assert np.linalg.eigvalsh(link.mass_full).min() > 0.0


def test_panda_link_2_in_the_default_tube_warns_that_the_tube_is_heavier_than_the_link():
    # The default tube (the paper's, 200 x 2 mm) weighs 1.06 kg over 0.316 m, the link 0.647.
    spec, interface, inertia = _panda_link_2()
    with pytest.warns(FlexmmWarning, match="mass tuning") as record:
        link = build_flexible_link(spec, interface, inertia)
    (text,) = [str(r.message) for r in record if "mass tuning" in str(r.message)]
    mass = 2700 * circular_tube(0.2, 0.196).area * 0.316
    for fragment in (
        "'panda_link2'",
        f"weighs {mass:.4g} kg, more than the link's {inertia.mass:.4g} kg",
        "use a thinner or smaller tube, or a lower density",
        "inertia residual",
    ):
        assert fragment in text, (fragment, text)
    assert not link.tuning.reached
    assert np.linalg.eigvalsh(link.mass_full).min() > 0.0


URDF_ROTATED_INERTIAL = """<?xml version="1.0"?>
<robot name="rotated">
  <link name="base"><inertial><mass value="1"/>
    <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <link name="arm"><inertial>
    <origin xyz="0.31 0.02 -0.015" rpy="0.4 -0.7 1.1"/><mass value="4.2"/>
    <inertia ixx="0.012" ixy="0.003" ixz="-0.002" iyy="0.16" iyz="0.001" izz="0.158"/>
  </inertial></link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="arm"/>
    <axis xyz="0 0 1"/><limit effort="100" velocity="1" lower="-3" upper="3"/></joint>
</robot>
"""


def test_a_urdf_inertial_frame_rotated_against_the_link_is_matched_in_the_link_frame():
    model = pin.buildModelFromXML(URDF_ROTATED_INERTIAL)
    joint = model.getJointId("shoulder")
    inertia = model.inertias[joint]
    rotation = Rotation.from_euler("xyz", [0.4, -0.7, 1.1]).as_matrix()  # URDF rpy
    in_inertial_frame = np.array(
        [[0.012, 0.003, -0.002], [0.003, 0.16, 0.001], [-0.002, 0.001, 0.158]]
    )
    expected = rotation @ in_inertial_frame @ rotation.T  # about the centre of mass, link axes
    spec = FlexibleLinkSpec(link="arm", outer_diameter=0.04, inner_diameter=0.036)
    interface = FlexibleInterface("arm", "shoulder", np.array([0.6, 0.0, 0.0]), ())
    with warnings.catch_warnings():
        warnings.simplefilter("error", FlexmmWarning)
        link = build_flexible_link(spec, interface, inertia)
    final = link.body.mass_properties()
    assert final.mass == pytest.approx(4.2, rel=1e-12)
    np.testing.assert_allclose(final.center_of_mass, [0.31, 0.02, -0.015], atol=1e-12)
    np.testing.assert_allclose(final.inertia, expected, rtol=0, atol=1e-12)
    assert np.abs(expected[0, 1:]).max() > 0.01  # products about the tube axis (x)

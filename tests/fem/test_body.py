"""FE body: assembly, mass properties, straight links, mass-property tuning, bad input."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from flexmm.errors import ModelError
from flexmm.fem import (
    Beam,
    FEBody,
    LumpedMass,
    MassProperties,
    Material,
    Spring,
    circular_tube,
    is_positive_definite,
    nodal_load_vector,
    solve_static,
    straight_link,
    tune_mass_properties,
)

# Material not given by the paper: aluminium 6061 is this test's choice.
ALUMINIUM = Material.from_poisson_ratio(69e9, 0.33, 2700.0, "aluminium 6061")
PAPER_TUBE = circular_tube(0.2, 0.196, ALUMINIUM.poisson_ratio)

# The paper's Table 1 (kg; kg·m² about the link's centre of mass, link frame), with the link
# frames of flexmm.model.paper_arm: the tube ends at the frame origin, centre at mid-length.
TABLE_1 = {
    "link 1": dict(mass=7.4, inertia=(1.6, 0.2, 1.6), start=(0.0, -0.5, 0.0)),
    "link 2": dict(mass=11.1, inertia=(0.1, 4.8, 4.8), start=(-0.75, 0.0, 0.0)),
    "link 3": dict(mass=11.1, inertia=(0.2, 4.7, 4.7), start=(-0.75, 0.0, 0.0)),
}


def paper_link(name: str, n_elements: int = 10) -> FEBody:
    return straight_link(TABLE_1[name]["start"], (0, 0, 0), n_elements, PAPER_TUBE, ALUMINIUM)


def table_1_target(name: str) -> MassProperties:
    row = TABLE_1[name]
    return MassProperties.principal(row["mass"], *row["inertia"], 0.5 * np.array(row["start"]))


def frame_body() -> FEBody:
    """An L-shaped frame of two tubes, a bearing spring and an offset lumped mass."""
    nodes = {
        "a": (0, 0, 0),
        "b": (0.4, 0, 0),
        "c": (0.8, 0, 0),
        "c2": (0.8, 0, 0),
        "d": (0.8, 0.5, 0.1),
    }
    elements = [
        Beam(("a", "b"), PAPER_TUBE, ALUMINIUM),
        Beam(("b", "c"), PAPER_TUBE, ALUMINIUM, nonstructural_mass_per_length=2.0),
        Spring(("c", "c2"), (1e8, 1e8, 1e8, 1e6, 1e6, 1e5)),
        Beam(("c2", "d"), PAPER_TUBE, ALUMINIUM, reference_y=(1, 0, 0)),
    ]
    lumped = [LumpedMass("d", 1.5, np.diag([0.01, 0.02, 0.03]), offset=(0.0, 0.05, 0.0))]
    return FEBody.from_nodes(nodes, elements, lumped, name="frame")


# --- assembly -----------------------------------------------------------------------------


def test_assembled_matrices_are_the_sum_of_the_element_matrices():
    body = frame_body()
    stiffness = np.zeros((body.n_dof, body.n_dof))
    mass = np.zeros_like(stiffness)
    for element in body.elements:
        dofs = np.concatenate([body.dof_indices(label) for label in element.nodes])
        start, end = (body.node_position(label) for label in element.nodes)
        if isinstance(element, Beam):
            stiffness[np.ix_(dofs, dofs)] += element.stiffness(start, end)
            mass[np.ix_(dofs, dofs)] += element.mass(start, end)
        else:
            stiffness[np.ix_(dofs, dofs)] += element.stiffness_matrix(start, end)
    for item in body.lumped_masses:
        dofs = body.dof_indices(item.node)
        mass[np.ix_(dofs, dofs)] += item.mass_matrix()
    np.testing.assert_allclose(body.stiffness_matrix().toarray(), stiffness, rtol=1e-13, atol=1e-3)
    np.testing.assert_allclose(body.mass_matrix().toarray(), mass, rtol=1e-13, atol=1e-15)


def test_free_body_stiffness_has_exactly_six_zero_modes_and_mass_is_positive_definite():
    body = frame_body()
    stiffness = body.stiffness_matrix().toarray()
    mass = body.mass_matrix().toarray()
    np.testing.assert_allclose(stiffness, stiffness.T, atol=1e-12 * np.abs(stiffness).max())
    eigenvalues = np.linalg.eigvalsh(stiffness)
    assert np.sum(np.abs(eigenvalues) < 1e-10 * eigenvalues.max()) == 6
    rigid = body.rigid_body_modes()
    assert np.linalg.norm(stiffness @ rigid) < 1e-10 * eigenvalues.max() * np.linalg.norm(rigid)
    assert np.linalg.eigvalsh(mass).min() > 0.0


def test_straight_link_nodes_and_labels():
    link = straight_link(
        (0, 0, 0), (0, 0.5, 0), 5, PAPER_TUBE, ALUMINIUM, start_node="j1", end_node="j2"
    )
    assert link.node_labels == ("j1", 1, 2, 3, 4, "j2")
    np.testing.assert_allclose(link.node_position(3), (0, 0.3, 0))
    assert len(link.elements) == 5
    assert link.n_dof == 36


def test_axial_forces_of_a_bar_under_tension_equal_the_applied_load():
    link = straight_link((0, 0, 0), (0.3, 0.4, 0), 6, PAPER_TUBE, ALUMINIUM)
    axis = np.array([0.6, 0.8, 0.0])
    load = 2e4 * axis
    solution = solve_static(
        link, nodal_load_vector(link, {"end": (*load, 0, 0, 0)}), clamped=["start"]
    )
    np.testing.assert_allclose(link.beam_axial_forces(solution.displacement), 2e4, rtol=1e-10)


# --- mass properties ----------------------------------------------------------------------


def test_mass_properties_of_a_tilted_tube_equal_the_closed_forms():
    direction = Rotation.from_euler("xyz", [0.3, -0.7, 1.1]).apply([1.0, 0.0, 0.0])
    start, length, extra = np.array([0.2, -0.1, 0.4]), 0.9, 3.0
    link = straight_link(
        start,
        start + length * direction,
        7,
        PAPER_TUBE,
        ALUMINIUM,
        nonstructural_mass_per_length=extra,
    )
    properties = link.mass_properties()
    density = ALUMINIUM.density + extra / PAPER_TUBE.area  # nonstructural mass smeared
    mass = density * PAPER_TUBE.area * length
    axial = density * PAPER_TUBE.polar_second_moment * length
    transverse = mass * length**2 / 12 + density * PAPER_TUBE.second_moment_y * length
    expected = transverse * np.eye(3) + (axial - transverse) * np.outer(direction, direction)
    assert properties.mass == pytest.approx(mass, rel=1e-13)
    np.testing.assert_allclose(
        properties.center_of_mass, start + 0.5 * length * direction, rtol=1e-13
    )
    np.testing.assert_allclose(properties.inertia, expected, rtol=1e-12, atol=1e-14)


def test_mass_properties_add_up_over_parts_by_the_parallel_axis_theorem():
    body = frame_body()
    whole = body.mass_properties()
    parts = [
        FEBody.from_nodes(
            {label: body.node_position(label) for label in element.nodes}, [element]
        ).mass_properties()
        for element in body.elements
        if isinstance(element, Beam)
    ]
    parts += [
        FEBody.from_nodes(
            {item.node: body.node_position(item.node)}, lumped_masses=[item]
        ).mass_properties()
        for item in body.lumped_masses
    ]
    mass = sum(p.mass for p in parts)
    centre = sum(p.mass * p.center_of_mass for p in parts) / mass
    inertia = sum(p.inertia_about(centre) for p in parts)
    assert whole.mass == pytest.approx(mass, rel=1e-14)
    np.testing.assert_allclose(whole.center_of_mass, centre, rtol=1e-13)
    np.testing.assert_allclose(whole.inertia, inertia, rtol=1e-12)


# --- tuning to the paper's Table 1 --------------------------------------------------------


@pytest.mark.parametrize("name", sorted(TABLE_1))
def test_paper_links_tuned_from_the_paper_tube_have_the_table_1_mass_properties(name):
    link = paper_link(name)
    target = table_1_target(name)
    tuned = tune_mass_properties(link, target)
    final = tuned.body.mass_properties()
    assert final.mass == pytest.approx(target.mass, rel=1e-12)
    np.testing.assert_allclose(final.center_of_mass, target.center_of_mass, rtol=0, atol=1e-12)
    np.testing.assert_allclose(final.inertia, target.inertia, rtol=0, atol=1e-12 * 4.8)
    report = tuned.report
    assert report.mass_residual < 1e-12 and report.com_residual < 1e-12
    assert report.inertia_residual < 1e-12
    # The tuning made a new body; the bare tube is untouched.
    assert tuned.body is not link
    assert link.mass_properties().mass == pytest.approx(
        ALUMINIUM.density * PAPER_TUBE.area * _length(name)
    )
    # The tuned mass matrix stays positive definite, negative corrections or not.
    assert np.linalg.eigvalsh(tuned.body.mass_matrix().toarray()).min() > 0.0


@pytest.mark.parametrize("name", sorted(TABLE_1))
def test_tuning_report_states_the_nonstructural_mass_and_inertia_correction(name):
    link = paper_link(name)
    target = table_1_target(name)
    report = tune_mass_properties(link, target).report
    length = _length(name)
    tube_mass = ALUMINIUM.density * PAPER_TUBE.area * length
    assert report.nonstructural_mass_per_length == pytest.approx((target.mass - tube_mass) / length)
    assert report.com_correction_mass == 0.0  # Table 1's centre of mass is the tube's
    # The tube carrying the link's mass has axial inertia m (r_o² + r_i²)/2.
    axis = int(np.argmin(TABLE_1[name]["inertia"]))
    wall_inertia = target.mass * (0.1**2 + 0.098**2) / 2
    axial_target = TABLE_1[name]["inertia"][axis]
    assert report.nonstructural_polar_inertia_per_length * length == pytest.approx(
        axial_target - wall_inertia, rel=1e-9
    )
    # What is left goes into a lumped inertia at the centre of mass, about the other axes:
    # the target minus the smeared tube's m L²/12 + m (r_o² + r_i²)/4.
    assert report.lumped_inertia[axis, axis] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(report.lumped_inertia_position, target.center_of_mass)
    tube_transverse = target.mass * length**2 / 12 + wall_inertia / 2
    for other in {0, 1, 2} - {axis}:
        assert report.lumped_inertia[other, other] == pytest.approx(
            TABLE_1[name]["inertia"][other] - tube_transverse, rel=1e-9
        )


def test_link_2_axial_inertia_is_below_the_tube_wall_so_the_report_flags_a_negative_correction():
    report = tune_mass_properties(paper_link("link 2"), table_1_target("link 2")).report
    assert not report.is_physical
    assert len(report.negative_corrections) == 1
    assert "polar inertia per length" in report.negative_corrections[0]
    assert report.nonstructural_polar_inertia_per_length < 0.0
    assert "NEGATIVE" in report.summary()
    for name in ("link 1", "link 3"):
        assert tune_mass_properties(paper_link(name), table_1_target(name)).report.is_physical


def test_link_2_tuned_mass_matrix_stays_positive_definite_even_on_a_fine_mesh():
    # A negative axial inertia lumped at one node would make this mesh's mass indefinite.
    tuned = tune_mass_properties(paper_link("link 2", 40), table_1_target("link 2"))
    assert np.linalg.eigvalsh(tuned.body.mass_matrix().toarray()).min() > 0.0


def test_a_negative_axial_inertia_lumped_at_one_node_would_make_a_fine_mesh_indefinite():
    # Why the axial correction is distributed: lumped at the middle node instead, the same
    # −0.0088 kg·m² gives the same mass properties but exceeds that node's own share of the
    # torsional inertia on a 2000-element mesh.
    tuned = tune_mass_properties(paper_link("link 2", 2000), table_1_target("link 2")).body
    assert is_positive_definite(tuned.mass_matrix())  # the sparse LDLᵀ-inertia check
    axial_gap = -0.0088026
    lumped_instead = tuned.with_items(
        elements=[replace(e, nonstructural_polar_inertia_per_length=0.0) for e in tuned.elements],
        lumped_masses=[
            *tuned.lumped_masses,
            LumpedMass(1000, 0.0, np.diag([axial_gap, 0.0, 0.0]), correction=True),
        ],
    )
    same = lumped_instead.mass_properties()
    np.testing.assert_allclose(same.inertia, tuned.mass_properties().inertia, atol=1e-6)
    assert not is_positive_definite(lumped_instead.mass_matrix())


def test_tuning_moves_the_centre_of_mass_with_a_point_mass_when_asked_to():
    link = paper_link("link 3")
    target = MassProperties.principal(11.1, 0.2, 4.7, 4.7, center_of_mass=(-0.30, 0.01, 0.0))
    tuned = tune_mass_properties(link, target)
    final = tuned.body.mass_properties()
    np.testing.assert_allclose(final.center_of_mass, target.center_of_mass, atol=1e-12)
    np.testing.assert_allclose(final.inertia, target.inertia, atol=1e-11)
    assert final.mass == pytest.approx(11.1, rel=1e-12)
    assert tuned.report.com_correction_mass > 0.0
    assert tuned.report.com_correction_position is not None


def test_tuning_a_body_without_beams_is_refused():
    body = FEBody.from_nodes({"n": (0, 0, 0)}, lumped_masses=[LumpedMass("n", 1.0)])
    with pytest.raises(ModelError, match="needs beams"):
        tune_mass_properties(body, MassProperties.principal(2.0, 1, 1, 1))


# --- bad input ----------------------------------------------------------------------------


def test_element_on_a_missing_node_is_refused_naming_the_node():
    with pytest.raises(ModelError, match="node 'c' is not in the body"):
        FEBody.from_nodes(
            {"a": (0, 0, 0), "b": (1, 0, 0)}, [Beam(("a", "c"), PAPER_TUBE, ALUMINIUM)]
        )


def test_repeated_node_label_is_refused():
    with pytest.raises(ModelError, match="repeated"):
        FEBody(("a", "a"), np.zeros((2, 3)))


def test_lookup_of_an_unknown_node_or_dof_is_refused():
    link = paper_link("link 1", 2)
    with pytest.raises(ModelError, match="node 'tip' is not in the body"):
        link.dof_indices("tip")
    with pytest.raises(ModelError, match="unknown DOF name 'uw'"):
        link.dof_indices("start", ["uw"])


def test_wrong_number_of_axial_forces_is_refused():
    link = paper_link("link 1", 4)
    with pytest.raises(ModelError, match="one per beam"):
        link.geometric_stiffness_matrix(np.ones(3))


@pytest.mark.parametrize("count", [0, -3, 2.5])
def test_straight_link_needs_a_positive_integer_element_count(count):
    with pytest.raises(ModelError, match="n_elements"):
        straight_link((0, 0, 0), (1, 0, 0), count, PAPER_TUBE, ALUMINIUM)


def test_straight_link_of_zero_length_is_refused():
    with pytest.raises(ModelError, match="length 0 m"):
        straight_link((1, 2, 3), (1, 2, 3), 3, PAPER_TUBE, ALUMINIUM)


def _length(name: str) -> float:
    return float(np.linalg.norm(TABLE_1[name]["start"]))

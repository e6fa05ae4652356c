"""Craig-Bampton reduction: exactness, convergence from above, mass properties, layout."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from flexmm.errors import ModelError
from flexmm.fem import (
    DOF_NAMES,
    Beam,
    FEBody,
    LumpedMass,
    Material,
    buckling_modes,
    circular_tube,
    craig_bampton,
    craig_bampton_diagnostics,
    natural_modes,
    nodal_load_vector,
    solve_static,
    straight_link,
)

ALUMINIUM = Material.from_poisson_ratio(69e9, 0.33, 2700.0, "aluminium 6061")
TUBE = circular_tube(0.2, 0.196, ALUMINIUM.poisson_ratio)
LENGTH = 0.75


def link(n_elements: int = 20, **kwargs) -> FEBody:
    """The paper's tube, 0.75 m, along a skew direction so every DOF couples."""
    direction = np.array([0.6, 0.0, 0.8])
    return straight_link(
        (0.1, 0.2, 0.3), (0.1, 0.2, 0.3) + LENGTH * direction, n_elements, TUBE, ALUMINIUM, **kwargs
    )


def link_with_tip_item() -> FEBody:
    body = link()
    return body.with_items(
        lumped_masses=[LumpedMass(10, 3.0, np.diag([0.02, 0.03, 0.04]), (0.05, 0, 0))]
    )


def test_static_response_to_boundary_loads_is_exact():
    body = link_with_tip_item()
    reduced = craig_bampton(body, ["start", "end"], 4)
    wrench = np.array([120.0, -340.0, 560.0, 12.0, -7.0, 30.0])
    full = solve_static(body, nodal_load_vector(body, {"end": wrench}), clamped=["start"])
    red = solve_static(reduced, nodal_load_vector(reduced, {"end": wrench}), clamped=["start"])
    scale = np.abs(full.displacement).max()
    # Every node, interior ones included, is recovered to round-off.
    np.testing.assert_allclose(
        reduced.expand(red.displacement), full.displacement, rtol=0, atol=1e-10 * scale
    )
    np.testing.assert_allclose(
        reduced.nodal_displacement(red.displacement, "end"),
        full.displacement[body.dof_indices("end")],
        rtol=1e-10,
    )
    assert np.abs(red.displacement[reduced.modal_coordinates]).max() < 1e-10 * scale


def test_rigid_body_motions_are_represented_exactly_by_the_constraint_modes():
    body = link_with_tip_item()
    reduced = craig_bampton(body, ["start", "end"], 5)
    rigid_full = body.rigid_body_modes(origin=(0.3, -0.2, 0.5))
    rigid_reduced = reduced.rigid_body_modes(origin=(0.3, -0.2, 0.5))
    np.testing.assert_allclose(reduced.expand(rigid_reduced), rigid_full, rtol=0, atol=1e-10)
    assert np.abs(rigid_reduced[reduced.modal_coordinates]).max() == 0.0
    # ... and cost no strain energy in the reduced model.
    energy = rigid_reduced.T @ reduced.reduced_stiffness @ rigid_reduced
    assert np.abs(energy).max() < 1e-9 * np.abs(reduced.reduced_stiffness).max()


def test_mass_properties_are_those_of_the_full_model():
    body = link_with_tip_item()
    reduced = craig_bampton(body, ["start", "end"], 3)
    full, red = body.mass_properties(), reduced.mass_properties()
    assert red.mass == pytest.approx(full.mass, rel=1e-12)
    np.testing.assert_allclose(red.center_of_mass, full.center_of_mass, rtol=1e-12)
    np.testing.assert_allclose(
        red.inertia, full.inertia, rtol=1e-12, atol=1e-12 * np.abs(full.inertia).max()
    )


@pytest.mark.parametrize(
    ("clamped", "count"), [((), 12), (("start",), 6)], ids=["free-free", "clamped at start"]
)
def test_frequencies_converge_to_the_full_models_from_above_as_modes_are_added(clamped, count):
    body = link_with_tip_item()
    full = natural_modes(body, count, clamped=clamped).frequencies_hz
    previous = None
    for n_modes in range(0, 13, 2):
        reduced = craig_bampton(body, ["start", "end"], n_modes)
        frequencies = natural_modes(reduced, count, clamped=clamped).frequencies_hz
        assert np.all(frequencies >= full * (1 - 1e-9))
        if previous is not None:
            assert np.all(frequencies <= previous * (1 + 1e-9))
        previous = frequencies
    # With 12 fixed-interface modes the compared frequencies are within 1 %.
    elastic = full > 0
    assert np.all(previous[elastic] / full[elastic] - 1 < 1e-2)


def test_fixed_interface_modes_are_the_clamped_clamped_beam_modes():
    body = link(200, shear=False, rotary_inertia=False)
    reduced = craig_bampton(body, ["start", "end"], 3)
    torsion, bending = (
        reduced.fixed_interface_frequencies_hz[0],
        reduced.fixed_interface_frequencies_hz[1:],
    )
    # Torsion of a clamped-clamped circular shaft: f = sqrt(G/ρ) / (2L); linear torsion
    # elements overestimate it by (π h/L)²/24 = 1.03e-5 with h = L/200.
    exact_torsion = np.sqrt(ALUMINIUM.shear_modulus / ALUMINIUM.density) / (2 * LENGTH)
    assert torsion / exact_torsion - 1 == pytest.approx((np.pi / 200) ** 2 / 24, rel=0.01)
    # Bending, a degenerate pair for the round tube: βL from 1 − cos βL cosh βL = 0 (4.7300).
    beta_l = brentq(lambda x: 1 - np.cos(x) * np.cosh(x), 4.0, 5.0)
    ei = ALUMINIUM.youngs_modulus * TUBE.second_moment_y
    frequency = beta_l**2 * np.sqrt(ei / (ALUMINIUM.density * TUBE.area * LENGTH**4)) / (2 * np.pi)
    np.testing.assert_allclose(bending, frequency, rtol=1e-6)


def test_sparse_and_dense_eigensolvers_give_the_same_reduction():
    body = link(60)
    dense = craig_bampton(body, ["start", "end"], 6, method="dense")
    sparse = craig_bampton(body, ["start", "end"], 6, method="sparse")
    np.testing.assert_allclose(
        sparse.fixed_interface_frequencies_hz, dense.fixed_interface_frequencies_hz, rtol=1e-10
    )
    # Modes of a symmetric tube come in degenerate pairs, so compare the subspaces they span.
    dense_modes = dense.transformation[:, dense.modal_coordinates]
    sparse_modes = sparse.transformation[:, sparse.modal_coordinates]
    projection = dense_modes @ np.linalg.lstsq(dense_modes, sparse_modes, rcond=None)[0]
    np.testing.assert_allclose(projection, sparse_modes, atol=1e-8 * np.abs(sparse_modes).max())


def test_reduced_coordinate_layout_says_which_coordinate_is_what():
    body = link(8)
    reduced = craig_bampton(body, {"start": DOF_NAMES, "end": ("ux", "uy", "uz")}, 3)
    assert reduced.n_boundary == 9
    assert reduced.n_modes == 3
    assert reduced.boundary_nodes == ("start", "end")
    kinds = [(c.kind, c.node, c.dof, c.mode) for c in reduced.layout]
    assert kinds[:6] == [("boundary", "start", dof, None) for dof in DOF_NAMES]
    assert kinds[6:9] == [("boundary", "end", dof, None) for dof in ("ux", "uy", "uz")]
    assert kinds[9:] == [("modal", None, None, j) for j in range(3)]
    np.testing.assert_array_equal(reduced.dof_indices("end", ["uy"]), [7])
    np.testing.assert_array_equal(
        reduced.boundary_dofs,
        np.concatenate([body.dof_indices("start"), body.dof_indices("end", ["ux", "uy", "uz"])]),
    )
    # The end's rotations are interior now: they are not reduced coordinates.
    with pytest.raises(ModelError, match="not kept as boundary coordinates"):
        reduced.dof_indices("end", ["rz"])
    with pytest.raises(ModelError, match="not a boundary node"):
        reduced.dof_indices(3)


def test_partial_boundary_is_exact_for_loads_on_its_kept_dofs():
    body = link(12)
    reduced = craig_bampton(body, {"start": DOF_NAMES, "end": ("ux", "uy", "uz")}, 4)
    force = np.array([100.0, -200.0, 50.0, 0.0, 0.0, 0.0])
    full = solve_static(body, nodal_load_vector(body, {"end": force}), clamped=["start"])
    red = solve_static(
        reduced, reduced.project_load(nodal_load_vector(body, {"end": force})), clamped=["start"]
    )
    np.testing.assert_allclose(
        reduced.expand(red.displacement),
        full.displacement,
        atol=1e-10 * np.abs(full.displacement).max(),
    )
    # Recovery of any node, e.g. the interior node 6.
    np.testing.assert_allclose(
        reduced.nodal_displacement(red.displacement, 6),
        full.displacement[body.dof_indices(6)],
        atol=1e-10 * np.abs(full.displacement).max(),
    )


def test_reduced_geometric_stiffness_gives_the_full_models_buckling_load():
    body = link(20, shear=False)
    reduced = craig_bampton(body, ["start", "end"], 6)
    full = buckling_modes(body, body.geometric_stiffness_matrix(-1.0), 1, clamped=["start"])
    red = buckling_modes(reduced, reduced.geometric_stiffness_matrix(-1.0), 1, clamped=["start"])
    # A tip-loaded cantilever buckles mostly in its static (constraint-mode) shape.
    assert red.load_factors[0] >= full.load_factors[0] * (1 - 1e-9)
    assert red.load_factors[0] == pytest.approx(full.load_factors[0], rel=1e-3)


def test_diagnostics_compare_frequencies_and_report_captured_effective_mass():
    body = link_with_tip_item()
    few = craig_bampton_diagnostics(craig_bampton(body, ["start", "end"], 2), 8)
    many = craig_bampton_diagnostics(craig_bampton(body, ["start", "end"], 12), 8)
    assert few.n_rigid == 6
    assert np.all(few.relative_errors >= -1e-9)
    assert np.all(many.relative_errors <= few.relative_errors + 1e-12)
    assert np.all((0.0 <= few.captured_mass_fraction) & (few.captured_mass_fraction <= 1.0))
    assert np.all(many.captured_mass_fraction >= few.captured_mass_fraction - 1e-12)
    assert many.effective_modal_masses.shape == (12, 6)
    assert "captured effective mass" in many.summary()
    clamped = craig_bampton_diagnostics(
        craig_bampton(body, ["start", "end"], 6), 4, clamped=["start"]
    )
    assert clamped.n_rigid == 0 and clamped.clamped_nodes == ("start",)


def test_asking_for_more_modes_than_interior_dofs_is_refused():
    body = link(2)  # 18 DOFs, 6 interior
    with pytest.raises(ModelError, match="interior has only 6 DOFs"):
        craig_bampton(body, ["start", "end"], 7)


def test_a_boundary_that_leaves_a_rigid_motion_free_is_refused():
    body = link(4)
    with pytest.raises(ModelError, match="rigid-body motion"):
        craig_bampton(body, {"start": ("ux", "uy", "uz")}, 2)


def test_a_floating_part_not_held_by_the_boundary_is_refused():
    body = FEBody.from_nodes(
        {"a": (0, 0, 0), "b": (1, 0, 0), "c": (2, 0, 0), "d": (3, 0, 0)},
        [Beam(("a", "b"), TUBE, ALUMINIUM), Beam(("c", "d"), TUBE, ALUMINIUM)],
    )
    with pytest.raises(ModelError, match="every connected part"):
        craig_bampton(body, ["a", "b"], 1)


@pytest.mark.parametrize(
    ("boundary", "n_modes", "message"),
    [
        (["start", "tip"], 2, "node 'tip' is not in the body"),
        ({"start": ("ux", "ux")}, 2, "listed twice"),
        (["start", "end"], -1, "n_modes must be an integer >= 0"),
        ([], 2, "no boundary node"),
    ],
)
def test_bad_reduction_input_is_refused(boundary, n_modes, message):
    with pytest.raises(ModelError, match=message):
        craig_bampton(link(4), boundary, n_modes)


def _cantilever_modes(section, n_modes, recwarn=None):
    body = straight_link((0, 0, 0), (LENGTH, 0, 0), 20, section, ALUMINIUM)
    return craig_bampton(body, {"start": DOF_NAMES, "end": DOF_NAMES}, n_modes)


def test_a_degenerate_pair_is_never_split_and_the_rounding_is_said():
    """A round tube's bending modes come in equal-frequency pairs (the two planes): asking
    for one keeps both, with a FlexmmWarning; asking for the pair is silent."""
    from flexmm.errors import FlexmmWarning

    with pytest.warns(FlexmmWarning, match="degenerate group") as record:
        reduced = _cantilever_modes(TUBE, 1)
    assert len(record) == 1 and "2 modes kept" in str(record[0].message)
    f = reduced.fixed_interface_frequencies_hz
    assert f.size == 2 and abs(f[1] - f[0]) <= 1e-6 * f[0]
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert _cantilever_modes(TUBE, 2).fixed_interface_frequencies_hz.size == 2


def test_a_whole_pair_spans_both_bending_planes():
    """The kept pair's shapes together move the mid node in y and in z (a split pair would
    keep one arbitrary mix, coupling the planes)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reduced = _cantilever_modes(TUBE, 1)
    body = reduced.body
    middle = body.node_labels[len(body.node_labels) // 2]
    mid = body.dof_indices(middle, ("uy", "uz"))
    shapes = reduced.transformation[mid][:, reduced.modal_coordinates]
    assert np.linalg.matrix_rank(shapes, tol=1e-9 * np.abs(shapes).max()) == 2


def test_distinct_modes_are_kept_as_asked_bit_for_bit():
    """A rectangular section has distinct y and z bending frequencies: one mode is one mode,
    the same one as before the rule."""
    import warnings

    from flexmm.fem import generic_section

    section = generic_section(1e-3, 2e-7, 8e-7, 3e-7, 0.85, 0.85)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        reduced = _cantilever_modes(section, 1)
    assert reduced.fixed_interface_frequencies_hz.size == 1

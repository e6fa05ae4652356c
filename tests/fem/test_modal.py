"""Natural modes of full and reduced bodies: free-free rigid modes, supports, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from flexmm.errors import ModelError
from flexmm.fem import (
    FEBody,
    Material,
    circular_tube,
    craig_bampton,
    generic_section,
    natural_modes,
    straight_link,
)

STEEL = Material.from_poisson_ratio(210e9, 0.3, 7850.0, "steel")
SECTION = generic_section(1e-3, 5e-7, 2e-7, 3e-7)
LENGTH = 2.0
TUBE = circular_tube(0.2, 0.196, 0.33)
ALUMINIUM = Material.from_poisson_ratio(69e9, 0.33, 2700.0)


def beam(n_elements: int = 12) -> FEBody:
    return straight_link(
        (0, 0, 0), (LENGTH, 0, 0), n_elements, SECTION, STEEL, shear=False, rotary_inertia=False
    )


def test_free_free_body_has_six_exactly_zero_rigid_modes_first():
    body = beam()
    modes = natural_modes(body, 10)
    assert modes.n_rigid == 6
    np.testing.assert_array_equal(modes.frequencies_hz[:6], 0.0)
    assert modes.frequencies_hz[6] > 0.0
    # The six rigid shapes span the rigid-body motions.
    rigid = body.rigid_body_modes()
    shapes = modes.shapes[:, :6]
    coefficients = np.linalg.lstsq(shapes, rigid, rcond=None)[0]
    np.testing.assert_allclose(shapes @ coefficients, rigid, atol=1e-12)


def test_mode_shapes_are_mass_orthonormal_and_diagonalise_the_stiffness():
    body = beam()
    for clamped in ((), ("start",)):
        modes = natural_modes(body, 10, clamped=clamped)
        mass = modes.shapes.T @ body.mass_matrix() @ modes.shapes
        stiffness = modes.shapes.T @ body.stiffness_matrix() @ modes.shapes
        np.testing.assert_allclose(mass, np.eye(10), atol=1e-10)
        scale = modes.angular_frequencies.max() ** 2
        np.testing.assert_allclose(
            stiffness, np.diag(modes.angular_frequencies**2), atol=1e-9 * scale
        )


def test_first_free_free_bending_frequency_matches_the_closed_form():
    body = beam(20)
    in_plane = {label: ("ux", "uz", "rx", "ry") for label in body.node_labels}
    modes = natural_modes(body, 3, fixed=in_plane)
    # Only the x-y plane is free: one rigid translation (uy) and one rotation (rz) are left.
    assert modes.n_rigid == 2
    beta_l = brentq(lambda x: 1 - np.cos(x) * np.cosh(x), 4.0, 5.0)  # 4.7300
    ei = STEEL.youngs_modulus * SECTION.second_moment_z
    omega = beta_l**2 * np.sqrt(ei / (STEEL.density * SECTION.area * LENGTH**4))
    assert modes.angular_frequencies[2] == pytest.approx(omega, rel=1e-5)


def test_clamped_node_shapes_vanish_on_its_dofs():
    body = beam()
    modes = natural_modes(body, 4, clamped=["start"])
    assert modes.n_rigid == 0
    np.testing.assert_array_equal(modes.shapes[body.dof_indices("start")], 0.0)


def test_a_pinned_node_leaves_the_three_rotations_about_it_free():
    body = beam()
    modes = natural_modes(body, 5, fixed={"start": ("ux", "uy", "uz")})
    assert modes.n_rigid == 3
    np.testing.assert_array_equal(modes.frequencies_hz[:3], 0.0)
    assert modes.frequencies_hz[3] > 0.0


def test_sparse_and_dense_eigensolvers_agree():
    body = straight_link((0, 0, 0), (0.75, 0, 0), 120, TUBE, ALUMINIUM)
    for clamped in ((), ("start",)):
        dense = natural_modes(body, 12, clamped=clamped, method="dense")
        sparse = natural_modes(body, 12, clamped=clamped, method="sparse")
        np.testing.assert_allclose(
            sparse.frequencies_hz, dense.frequencies_hz, rtol=1e-9, atol=1e-9
        )


def test_reduced_model_modes_with_a_clamped_boundary_node():
    body = straight_link((0, 0, 0), (0.75, 0, 0), 40, TUBE, ALUMINIUM)
    reduced = craig_bampton(body, ["start", "end"], 10)
    full = natural_modes(body, 4, clamped=["start"])
    red = natural_modes(reduced, 4, clamped=["start"])
    assert np.all(red.frequencies_hz >= full.frequencies_hz * (1 - 1e-9))
    np.testing.assert_allclose(red.frequencies_hz, full.frequencies_hz, rtol=2e-3)
    # Reduced shapes live in the reduced coordinates; expanded they are body motions.
    assert red.shapes.shape == (reduced.n_dof, 4)
    assert reduced.expand(red.shapes).shape == (body.n_dof, 4)


def test_asking_for_more_modes_than_free_dofs_is_refused():
    body = beam(2)
    with pytest.raises(ModelError, match="only 12 free DOFs"):
        natural_modes(body, 13, clamped=["start"])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"clamped": ["tip"]}, "node 'tip' is not in the body"),
        ({"fixed": {"start": ("ux", "theta")}}, "unknown DOF name 'theta'"),
    ],
)
def test_unknown_supports_are_refused(kwargs, message):
    with pytest.raises(ModelError, match=message):
        natural_modes(beam(2), 2, **kwargs)


@pytest.mark.parametrize("count", [0, -1, 1.5])
def test_mode_count_must_be_a_positive_integer(count):
    with pytest.raises(ModelError, match="n_modes must be an integer"):
        natural_modes(beam(2), count)


def test_prestressed_free_body_is_refused():
    body = beam(4)
    with pytest.raises(ModelError, match="rigid-body motion"):
        natural_modes(body, 2, geometric_stiffness=body.geometric_stiffness_matrix(100.0))

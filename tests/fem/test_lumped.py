"""Lumped mass with inertia and offset: kinetic energy of the rigid item, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flexmm.errors import ModelError
from flexmm.fem import FEBody, LumpedMass

vectors = st.tuples(*[st.floats(-1, 1)] * 3).map(np.array)


@settings(max_examples=50, deadline=None)
@given(
    points=st.lists(st.tuples(st.floats(0.1, 5.0), vectors), min_size=1, max_size=5),
    offset=vectors,
    velocity=vectors,
    angular_velocity=vectors,
)
def test_nodal_mass_matrix_gives_the_kinetic_energy_of_the_point_masses(
    points, offset, velocity, angular_velocity
):
    masses = np.array([m for m, _ in points])
    positions = np.array([p for _, p in points])
    mass = masses.sum()
    centre = masses @ positions / mass
    relative = positions - centre
    inertia = sum(
        m * (d @ d * np.eye(3) - np.outer(d, d)) for m, d in zip(masses, relative, strict=True)
    )
    item = LumpedMass("node", mass, inertia, offset)
    generalised_velocity = np.concatenate([velocity, angular_velocity])
    energy = 0.5 * generalised_velocity @ item.mass_matrix() @ generalised_velocity
    # Each point mass, at offset + d from the node, moves with v + ω × (offset + d).
    point_velocities = velocity + np.cross(angular_velocity, offset + relative)
    expected = 0.5 * np.sum(masses * np.sum(point_velocities**2, axis=1))
    assert energy == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_nodal_mass_matrix_has_the_rigid_body_blocks_with_the_right_signs():
    r = np.array([0.1, -0.2, 0.3])
    skew = np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])
    inertia = np.diag([0.2, 0.3, 0.4])
    matrix = LumpedMass(0, 2.0, inertia, r).mass_matrix()
    np.testing.assert_allclose(matrix[:3, :3], 2.0 * np.eye(3))
    np.testing.assert_allclose(matrix[:3, 3:], -2.0 * skew)
    np.testing.assert_allclose(matrix[3:, :3], 2.0 * skew)
    np.testing.assert_allclose(matrix[3:, 3:], inertia - 2.0 * skew @ skew)
    assert np.linalg.eigvalsh(matrix).min() > 0.0


def test_offset_item_moves_the_centre_of_mass_and_keeps_its_own_inertia():
    inertia = np.array([[0.5, 0.01, 0.0], [0.01, 0.4, 0.02], [0.0, 0.02, 0.3]])
    item = LumpedMass("n", 3.0, inertia, offset=(0.0, 0.5, 0.0))
    body = FEBody.from_nodes({"n": (1.0, 0.0, 0.0)}, lumped_masses=[item])
    properties = body.mass_properties()
    assert properties.mass == pytest.approx(3.0)
    np.testing.assert_allclose(properties.center_of_mass, [1.0, 0.5, 0.0], atol=1e-15)
    np.testing.assert_allclose(properties.inertia, inertia, atol=1e-14)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"mass": -1.0}, "mass must be >= 0"),
        ({"mass": float("inf")}, "mass must be finite"),
        ({"mass": 1.0, "inertia": np.diag([1.0, 1.0, 3.0])}, "triangle|I1 \\+ I2 >= I3"),
        ({"mass": 1.0, "inertia": np.diag([-1.0, 1.0, 1.0])}, "principal moments"),
        ({"mass": 1.0, "inertia": [[1, 0.5, 0], [0, 1, 0], [0, 0, 1]]}, "symmetric"),
        ({"mass": 1.0, "offset": (0.0, 1.0)}, "offset must be 3 finite numbers"),
    ],
)
def test_non_physical_lumped_mass_is_refused(kwargs, message):
    with pytest.raises(ModelError, match=message):
        LumpedMass("n", **kwargs)


def test_a_tuning_correction_may_be_negative_when_flagged_as_such():
    correction = LumpedMass("n", 0.0, np.diag([-0.01, 1.0, 1.0]), correction=True)
    assert correction.mass_matrix()[3, 3] == pytest.approx(-0.01)

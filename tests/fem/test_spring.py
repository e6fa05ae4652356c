"""Six-DOF spring-dashpot: rigid-body invariance, orientation, series behaviour, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from flexmm.errors import ModelError
from flexmm.fem import (
    FEBody,
    Material,
    Spring,
    generic_section,
    nodal_load_vector,
    rigid_body_modes,
    solve_static,
    straight_link,
)

STIFFNESS = (1e6, 2e6, 3e6, 4e4, 5e4, 6e4)  # N/m and N·m/rad


@settings(max_examples=40, deadline=None)
@given(
    start=st.tuples(*[st.floats(-1, 1)] * 3),
    end=st.tuples(*[st.floats(-1, 1)] * 3),
    quaternion=st.tuples(*[st.floats(-1, 1)] * 4).filter(lambda q: np.linalg.norm(q) > 0.1),
    coincident=st.booleans(),
)
def test_spring_has_exactly_the_six_rigid_body_motions_as_zero_modes(
    start, end, quaternion, coincident
):
    axes = Rotation.from_quat(quaternion).as_matrix()
    x_a = np.array(start)
    x_b = x_a if coincident else np.array(end)
    spring = Spring(("a", "b"), STIFFNESS, axes=axes)
    stiffness = spring.stiffness_matrix(x_a, x_b)
    np.testing.assert_allclose(stiffness, stiffness.T, atol=1e-9 * np.abs(stiffness).max())
    eigenvalues = np.linalg.eigvalsh(stiffness)
    scale = eigenvalues.max()
    assert eigenvalues.min() > -1e-9 * scale
    assert np.sum(eigenvalues < 1e-9 * scale) == 6
    rigid = rigid_body_modes(np.vstack([x_a, x_b]))
    assert np.linalg.norm(stiffness @ rigid) < 1e-9 * scale * np.linalg.norm(rigid)


def test_spring_acts_along_its_own_axes():
    axes = Rotation.from_euler("z", 30, degrees=True).as_matrix().T  # rows = spring axes
    spring = Spring(("a", "b"), STIFFNESS, axes=axes)
    stiffness = spring.stiffness_matrix(np.zeros(3), np.zeros(3))
    # Node b moved by 1 mm along the spring's own y axis: restoring force k_y along that axis.
    displacement = np.zeros(12)
    displacement[6:9] = 1e-3 * axes[1]
    force_on_b = (stiffness @ displacement)[6:9]
    np.testing.assert_allclose(force_on_b, STIFFNESS[1] * 1e-3 * axes[1], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose((stiffness @ displacement)[0:3], -force_on_b, rtol=1e-12)


def test_diagonal_and_full_stiffness_give_the_same_element():
    diagonal = Spring(("a", "b"), STIFFNESS).stiffness_matrix((0, 0, 0), (0.1, 0, 0))
    full = Spring(("a", "b"), np.diag(STIFFNESS)).stiffness_matrix((0, 0, 0), (0.1, 0, 0))
    np.testing.assert_array_equal(diagonal, full)


def test_root_spring_adds_its_compliance_to_a_cantilever_in_series():
    material = Material(200e9, 80e9, 7800.0)
    section = generic_section(1e-3, 2e-7, 2e-7, 1e-7)
    length, load = 1.0, 100.0
    k_translation, k_rotation = 1e6, 2e4
    link = straight_link((0, 0, 0), (length, 0, 0), 4, section, material, shear=False)
    nodes = {"ground": (0.0, 0.0, 0.0)}
    nodes.update(zip(link.node_labels, link.node_positions, strict=True))
    spring = Spring(("ground", "start"), [1e9, k_translation, 1e9, 1e9, 1e9, k_rotation])
    body = FEBody.from_nodes(nodes, (*link.elements, spring))
    loads = nodal_load_vector(body, {"end": (0, load, 0, 0, 0, 0)})
    tip = solve_static(body, loads, clamped=["ground"]).displacement
    ei = material.youngs_modulus * section.second_moment_z
    expected = load * length**3 / (3 * ei) + load / k_translation + load * length**2 / k_rotation
    assert tip[body.dof_indices("end", ["uy"])[0]] == pytest.approx(expected, rel=1e-10)


def test_dashpot_damping_is_assembled_like_the_stiffness():
    damping = (10.0, 20.0, 30.0, 1.0, 2.0, 3.0)
    spring = Spring(("a", "b"), STIFFNESS, damping=damping)
    body = FEBody.from_nodes({"a": (0, 0, 0), "b": (0, 0, 0.2)}, [spring])
    expected = Spring(("a", "b"), damping).stiffness_matrix((0, 0, 0), (0, 0, 0.2))
    np.testing.assert_allclose(body.damping_matrix().toarray(), expected, rtol=1e-14)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"stiffness": (1, 1, 1, 1, 1, -1)}, "positive semi-definite"),
        ({"stiffness": np.triu(np.ones((6, 6)))}, "must be symmetric"),
        ({"stiffness": (1, 1, 1)}, "6x6 matrix"),
        ({"stiffness": STIFFNESS, "axes": 2 * np.eye(3)}, "rotation matrix"),
        ({"stiffness": STIFFNESS, "axes": np.diag([1.0, 1.0, -1.0])}, "rotation matrix"),
        ({"stiffness": STIFFNESS, "damping": (0, 0, 0, 0, 0, -1)}, "damping must be positive"),
    ],
)
def test_bad_spring_input_is_refused(kwargs, message):
    with pytest.raises(ModelError, match=message):
        Spring(("a", "b"), **kwargs)


def test_spring_from_a_node_to_itself_is_refused():
    with pytest.raises(ModelError, match="to itself"):
        Spring(("a", "a"), STIFFNESS)

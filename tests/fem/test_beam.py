"""3D Timoshenko beam: element matrices, and cantilever/column closed forms."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from flexmm.errors import ModelError
from flexmm.fem import (
    Beam,
    FEBody,
    LumpedMass,
    Material,
    buckling_modes,
    circular_tube,
    generic_section,
    line_load_vector,
    natural_modes,
    nodal_load_vector,
    rectangle,
    rigid_body_modes,
    solve_static,
    straight_link,
)

STEEL = Material.from_poisson_ratio(210e9, 0.3, 7850.0, "steel")
# A = 1e-3 m², I_z = 2e-7 m⁴ (x-y plane bending), I_y = 5e-7 m⁴, J = 3e-7 m⁴.
SLENDER = generic_section(1e-3, 5e-7, 2e-7, 3e-7, 0.85, 0.85, name="slender")
LENGTH = 2.0
EI_Z = STEEL.youngs_modulus * SLENDER.second_moment_z
MASS_PER_LENGTH = STEEL.density * SLENDER.area

SECTIONS = {
    "slender": SLENDER,
    "tube": circular_tube(0.2, 0.196, 0.33),
    "thick rectangle": rectangle(0.2, 0.1, 0.3),
}


def cantilever_roots(count: int) -> np.ndarray:
    """βL with 1 + cos βL cosh βL = 0 (clamped-free beam)."""
    brackets = [(1.0, 3.0), (4.0, 5.0), (7.0, 8.5), (10.0, 12.0)][:count]
    return np.array([brentq(lambda x: 1 + np.cos(x) * np.cosh(x), a, b) for a, b in brackets])


def in_xy_plane(body: FEBody) -> dict:
    """Fixed DOFs that leave only x-y plane bending (uy, rz) free at every node."""
    return {label: ("ux", "uz", "rx", "ry") for label in body.node_labels}


def euler_bernoulli_cantilever(n_elements: int) -> FEBody:
    """Classical Euler-Bernoulli beam: no shear deformation, no rotary inertia."""
    return straight_link(
        (0, 0, 0), (LENGTH, 0, 0), n_elements, SLENDER, STEEL, shear=False, rotary_inertia=False
    )


def tip_dof(body: FEBody, dof: str) -> int:
    return int(body.dof_indices("end", [dof])[0])


# --- element matrices ---------------------------------------------------------------------


@pytest.mark.parametrize("shear", [True, False])
@pytest.mark.parametrize("section", SECTIONS.values(), ids=SECTIONS.keys())
def test_element_matrices_are_symmetric_mass_positive_definite(section, shear):
    beam = Beam(("a", "b"), section, STEEL, shear=shear, nonstructural_mass_per_length=1.5)
    start, end = np.array([0.1, -0.2, 0.3]), np.array([0.5, 0.4, -0.1])
    stiffness, mass = beam.stiffness(start, end), beam.mass(start, end)
    geometric = beam.geometric_stiffness(start, end, 1e4)
    for matrix in (stiffness, mass, geometric):
        np.testing.assert_allclose(matrix, matrix.T, rtol=0, atol=1e-12 * np.abs(matrix).max())
    assert np.linalg.eigvalsh(mass).min() > 0.0


unit_vectors = st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)).filter(
    lambda v: np.linalg.norm(v) > 0.1
)


@settings(max_examples=40, deadline=None)
@given(
    start=st.tuples(*[st.floats(-2, 2)] * 3),
    direction=unit_vectors,
    length=st.floats(0.05, 3.0),
    reference=unit_vectors,
    shear=st.booleans(),
    section_name=st.sampled_from(sorted(SECTIONS)),
)
def test_stiffness_has_exactly_the_six_rigid_body_motions_as_zero_modes(
    start, direction, length, reference, shear, section_name
):
    axis = np.array(direction) / np.linalg.norm(direction)
    if np.linalg.norm(np.cross(axis, reference)) < 0.05 * np.linalg.norm(reference):
        reference = None  # parallel to the axis: the default reference is tested then
    beam = Beam(("a", "b"), SECTIONS[section_name], STEEL, reference_y=reference, shear=shear)
    x_a = np.array(start)
    x_b = x_a + length * axis
    stiffness = beam.stiffness(x_a, x_b)
    eigenvalues, vectors = np.linalg.eigh(stiffness)
    scale = eigenvalues.max()
    assert np.sum(np.abs(eigenvalues) < 1e-9 * scale) == 6
    assert eigenvalues[6] > 1e-9 * scale
    rigid = rigid_body_modes(np.vstack([x_a, x_b]))
    # The null space is exactly the span of the rigid-body motions.
    null_space = vectors[:, :6]
    residual = rigid - null_space @ (null_space.T @ rigid)
    assert np.linalg.norm(residual) < 1e-8 * np.linalg.norm(rigid)
    assert np.linalg.norm(stiffness @ rigid) < 1e-9 * scale * np.linalg.norm(rigid)


def test_body_frame_matrices_are_the_rotated_element_matrices():
    beam = Beam(("a", "b"), SECTIONS["thick rectangle"], STEEL, reference_y=(0.0, 0.0, 1.0))
    start, end = np.zeros(3), np.array([0.0, 1.0, 0.0])
    frame = beam.frame(start, end)
    # Local x along body y, local y along body z, local z = x × y along body x.
    np.testing.assert_allclose(frame.rotation, [[0, 1, 0], [0, 0, 1], [1, 0, 0]], atol=1e-15)
    transform = np.kron(np.eye(4), frame.rotation)
    np.testing.assert_allclose(
        beam.stiffness(start, end),
        transform.T @ beam.local_stiffness(1.0) @ transform,
        rtol=1e-13,
        atol=1e-6,
    )


def _timoshenko_shape_functions(xi: float, length: float, phi: float):
    """Interdependent interpolation (Friedman & Kosmatka 1993) of v and θ on (v1, θ1, v2, θ2)."""
    c = 1.0 / (1.0 + phi)
    v = c * np.array(
        [
            2 * xi**3 - 3 * xi**2 - phi * xi + 1 + phi,
            length * (xi**3 - (2 + phi / 2) * xi**2 + (1 + phi / 2) * xi),
            -2 * xi**3 + 3 * xi**2 + phi * xi,
            length * (xi**3 - (1 - phi / 2) * xi**2 - (phi / 2) * xi),
        ]
    )
    dv = (
        c
        * np.array(
            [
                6 * xi**2 - 6 * xi - phi,
                length * (3 * xi**2 - (4 + phi) * xi + 1 + phi / 2),
                -6 * xi**2 + 6 * xi + phi,
                length * (3 * xi**2 - (2 - phi) * xi - phi / 2),
            ]
        )
        / length
    )
    theta = c * np.array(
        [
            6 * (xi**2 - xi) / length,
            3 * xi**2 - (4 + phi) * xi + 1 + phi,
            -6 * (xi**2 - xi) / length,
            3 * xi**2 - (2 - phi) * xi,
        ]
    )
    dtheta = (
        c
        * np.array(
            [
                6 * (2 * xi - 1) / length,
                6 * xi - (4 + phi),
                -6 * (2 * xi - 1) / length,
                6 * xi - (2 - phi),
            ]
        )
        / length
    )
    return v, dv, theta, dtheta


def test_bending_matrices_are_the_energy_integrals_of_the_timoshenko_shape_functions():
    section = SECTIONS["thick rectangle"]
    length = 0.3
    beam = Beam(("a", "b"), section, STEEL)
    ei = STEEL.youngs_modulus * section.second_moment_z
    kga = section.shear_coefficient_y * STEEL.shear_modulus * section.area
    phi = 12 * ei / (kga * length**2)
    assert phi > 0.5  # a thick beam: the shear terms matter
    rho_a = STEEL.density * section.area
    rho_i = STEEL.density * section.second_moment_z
    points, weights = np.polynomial.legendre.leggauss(8)
    stiffness = np.zeros((4, 4))
    mass = np.zeros((4, 4))
    for point, weight in zip(points, weights, strict=True):
        xi = 0.5 * (point + 1.0)
        v, dv, theta, dtheta = _timoshenko_shape_functions(xi, length, phi)
        shear_strain = dv - theta
        dx = 0.5 * weight * length
        stiffness += dx * (
            ei * np.outer(dtheta, dtheta) + kga * np.outer(shear_strain, shear_strain)
        )
        mass += dx * (rho_a * np.outer(v, v) + rho_i * np.outer(theta, theta))
    xy_plane = [1, 5, 7, 11]
    np.testing.assert_allclose(
        beam.local_stiffness(length)[np.ix_(xy_plane, xy_plane)], stiffness, rtol=1e-12, atol=1e-3
    )
    np.testing.assert_allclose(
        beam.local_mass(length)[np.ix_(xy_plane, xy_plane)], mass, rtol=1e-12, atol=1e-15
    )


def test_timoshenko_element_tends_to_euler_bernoulli_as_the_shear_parameter_vanishes():
    euler = Beam(("a", "b"), SLENDER, STEEL, shear=False)
    timoshenko = Beam(("a", "b"), SLENDER, STEEL, shear=True)
    shear_rigidity = 0.85 * STEEL.shear_modulus * SLENDER.area
    node_b = slice(6, 12)
    for length in (0.3, 3.0, 30.0):
        phi = 12 * EI_Z / (shear_rigidity * length**2)
        # Tip compliance of one clamped element: L³/3EI (+ L/κGA), relative excess Φ/4.
        compliance_eb = np.linalg.inv(euler.local_stiffness(length)[node_b, node_b])[1, 1]
        compliance_t = np.linalg.inv(timoshenko.local_stiffness(length)[node_b, node_b])[1, 1]
        assert compliance_eb == pytest.approx(length**3 / (3 * EI_Z), rel=1e-10)
        assert compliance_t / compliance_eb - 1.0 == pytest.approx(phi / 4, rel=1e-8)


def test_default_local_y_is_body_y_for_a_beam_along_x_and_a_parallel_reference_is_refused():
    frame = Beam(("a", "b"), SLENDER, STEEL).frame((0, 0, 0), (2, 0, 0))
    np.testing.assert_allclose(frame.rotation, np.eye(3), atol=1e-15)
    with pytest.raises(ModelError, match="parallel to the beam axis"):
        Beam(("a", "b"), SLENDER, STEEL, reference_y=(3, 0, 0)).frame((0, 0, 0), (2, 0, 0))


def test_beam_with_coincident_nodes_is_refused():
    with pytest.raises(ModelError, match="length 0 m"):
        FEBody.from_nodes({"a": (1, 1, 1), "b": (1, 1, 1)}, [Beam(("a", "b"), SLENDER, STEEL)])


def test_too_negative_nonstructural_mass_is_refused():
    with pytest.raises(ModelError, match="mass per length"):
        Beam(("a", "b"), SLENDER, STEEL, nonstructural_mass_per_length=-MASS_PER_LENGTH)


# --- cantilever closed forms --------------------------------------------------------------


def test_cantilever_first_three_bending_frequencies_match_euler_bernoulli():
    body = euler_bernoulli_cantilever(10)
    modes = natural_modes(body, 3, clamped=["start"], fixed=in_xy_plane(body))
    omega = cantilever_roots(3) ** 2 * np.sqrt(EI_Z / (MASS_PER_LENGTH * LENGTH**4))
    errors = modes.angular_frequencies / omega - 1.0
    assert np.all(np.abs(errors) < 0.005)
    # Consistent mass converges from above (Rayleigh-Ritz).
    assert np.all(errors > 0.0)


def test_thick_pinned_pinned_beam_matches_the_timoshenko_frequency_equation():
    # Simply supported Timoshenko beam, w = W sin kx, ψ = Ψ cos kx with k = nπ/L:
    # ρA ρI ω⁴ − (κGA ρI k² + ρA EI k² + ρA κGA) ω² + κGA EI k⁴ = 0 (lower root).
    section = SECTIONS["thick rectangle"]
    length = 1.0
    body = straight_link((0, 0, 0), (length, 0, 0), 40, section, STEEL)
    supports = in_xy_plane(body)
    supports["start"] += ("uy",)
    supports["end"] += ("uy",)
    modes = natural_modes(body, 3, fixed=supports)
    ei = STEEL.youngs_modulus * section.second_moment_z
    kga = section.shear_coefficient_y * STEEL.shear_modulus * section.area
    rho_a = STEEL.density * section.area
    rho_i = STEEL.density * section.second_moment_z
    for n, omega in enumerate(modes.angular_frequencies, start=1):
        k = n * np.pi / length
        a, b, c = (
            rho_a * rho_i,
            kga * rho_i * k**2 + rho_a * ei * k**2 + rho_a * kga,
            kga * ei * k**4,
        )
        expected = np.sqrt((b - np.sqrt(b**2 - 4 * a * c)) / (2 * a))
        # From above (Rayleigh-Ritz); the element's own Φ_e = 12EI/(κGA L_e²) grows as the
        # mesh is refined, so convergence is only O(h²) here: 40 elements for 0.1 %.
        assert expected < omega < expected * (1 + 1e-3)
        assert omega < k**2 * np.sqrt(ei / rho_a)  # shear and rotary inertia lower it


def test_frequency_error_converges_with_the_fourth_power_of_the_element_size():
    counts = np.array([4, 8, 16, 32])
    omega = cantilever_roots(2)[1] ** 2 * np.sqrt(EI_Z / (MASS_PER_LENGTH * LENGTH**4))
    errors = []
    for n in counts:
        body = euler_bernoulli_cantilever(int(n))
        modes = natural_modes(body, 2, clamped=["start"], fixed=in_xy_plane(body))
        errors.append(modes.angular_frequencies[1] / omega - 1.0)
    slope = -np.polyfit(np.log(counts), np.log(errors), 1)[0]
    assert 3.7 < slope < 4.3


def test_cantilever_tip_deflection_under_a_tip_load_is_pl3_over_3ei():
    body = euler_bernoulli_cantilever(10)
    load = 250.0
    solution = solve_static(
        body, nodal_load_vector(body, {"end": (0, load, 0, 0, 0, 0)}), clamped=["start"]
    )
    expected = load * LENGTH**3 / (3 * EI_Z)
    assert solution.displacement[tip_dof(body, "uy")] == pytest.approx(expected, rel=1e-3)
    # Cubic Hermite elements are nodally exact for end loads: far better than the 0.1 %.
    assert solution.displacement[tip_dof(body, "uy")] == pytest.approx(expected, rel=1e-10)


def test_cantilever_tip_deflection_under_a_uniform_load_is_wl4_over_8ei():
    body = euler_bernoulli_cantilever(10)
    w = 120.0
    solution = solve_static(body, line_load_vector(body, (0.0, w, 0.0)), clamped=["start"])
    expected = w * LENGTH**4 / (8 * EI_Z)
    assert solution.displacement[tip_dof(body, "uy")] == pytest.approx(expected, rel=1e-3)
    assert solution.displacement[tip_dof(body, "rz")] == pytest.approx(
        w * LENGTH**3 / (6 * EI_Z), rel=1e-3
    )
    # The reaction balances the total load.
    assert solution.reactions[body.dof_indices("start", ["uy"])[0]] == pytest.approx(-w * LENGTH)


def test_cantilever_twist_under_a_tip_torque_is_tl_over_gj():
    body = euler_bernoulli_cantilever(7)
    torque = 40.0
    solution = solve_static(
        body, nodal_load_vector(body, {"end": (0, 0, 0, torque, 0, 0)}), clamped=["start"]
    )
    expected = torque * LENGTH / (STEEL.shear_modulus * SLENDER.torsion_constant)
    assert solution.displacement[tip_dof(body, "rx")] == pytest.approx(expected, rel=1e-12)


def test_thick_short_cantilever_adds_the_timoshenko_shear_deflection():
    section = rectangle(0.2, 0.2, STEEL.poisson_ratio)
    length, load = 0.5, 1e5
    body = straight_link((0, 0, 0), (length, 0, 0), 4, section, STEEL)
    euler = straight_link((0, 0, 0), (length, 0, 0), 4, section, STEEL, shear=False)
    loads = nodal_load_vector(body, {"end": (0, load, 0, 0, 0, 0)})
    tip = solve_static(body, loads, clamped=["start"]).displacement[tip_dof(body, "uy")]
    tip_euler = solve_static(euler, loads, clamped=["start"]).displacement[tip_dof(body, "uy")]
    ei = STEEL.youngs_modulus * section.second_moment_z
    shear_rigidity = section.shear_coefficient_y * STEEL.shear_modulus * section.area
    bending = load * length**3 / (3 * ei)
    assert tip == pytest.approx(bending + load * length / shear_rigidity, rel=1e-10)
    assert tip_euler == pytest.approx(bending, rel=1e-10)
    assert tip / tip_euler > 1.05  # the shear part is not negligible for L/h = 2.5


def test_cantilever_with_a_tip_mass_matches_the_frequency_equation():
    mass_ratio = 0.5
    body = euler_bernoulli_cantilever(20)
    tip_mass = LumpedMass("end", mass_ratio * MASS_PER_LENGTH * LENGTH)
    body = body.with_items(lumped_masses=[tip_mass])
    modes = natural_modes(body, 1, clamped=["start"], fixed=in_xy_plane(body))

    def frequency_equation(x):
        return (
            1
            + np.cos(x) * np.cosh(x)
            + mass_ratio * x * (np.cos(x) * np.sinh(x) - np.sin(x) * np.cosh(x))
        )

    beta_l = brentq(frequency_equation, 0.1, 1.8751)
    omega = beta_l**2 * np.sqrt(EI_Z / (MASS_PER_LENGTH * LENGTH**4))
    assert modes.angular_frequencies[0] == pytest.approx(omega, rel=1e-5)


# --- geometric stiffness -------------------------------------------------------------------


def test_cantilever_column_buckles_at_the_euler_load():
    body = euler_bernoulli_cantilever(10)
    unit_compression = body.geometric_stiffness_matrix(-1.0)
    result = buckling_modes(body, unit_compression, 1, clamped=["start"], fixed=in_xy_plane(body))
    euler_load = np.pi**2 * EI_Z / (4 * LENGTH**2)
    assert result.load_factors[0] == pytest.approx(euler_load, rel=0.005)
    assert result.load_factors[0] >= euler_load  # cubic shape functions bound it from above


def test_pinned_pinned_column_buckles_at_pi2_ei_over_l2_in_its_weak_plane():
    body = euler_bernoulli_cantilever(10)
    supports = {"start": ("ux", "uy", "uz", "rx"), "end": ("uy", "uz")}
    result = buckling_modes(body, body.geometric_stiffness_matrix(-1.0), 2, fixed=supports)
    weak = np.pi**2 * EI_Z / LENGTH**2
    strong = np.pi**2 * STEEL.youngs_modulus * SLENDER.second_moment_y / LENGTH**2
    np.testing.assert_allclose(result.load_factors, [weak, strong], rtol=1e-4)


def test_compressed_cantilever_tip_deflection_matches_the_beam_column_closed_form():
    body = euler_bernoulli_cantilever(20)
    lateral = 10.0
    for fraction in (0.3, 0.8):
        compression = fraction * np.pi**2 * EI_Z / (4 * LENGTH**2)
        solution = solve_static(
            body,
            nodal_load_vector(body, {"end": (0, lateral, 0, 0, 0, 0)}),
            clamped=["start"],
            geometric_stiffness=body.geometric_stiffness_matrix(-compression),
        )
        k = np.sqrt(compression / EI_Z)
        expected = lateral * (np.tan(k * LENGTH) - k * LENGTH) / (k**3 * EI_Z)
        assert solution.displacement[tip_dof(body, "uy")] == pytest.approx(expected, rel=1e-5)


def test_southwell_plot_of_the_compressed_cantilever_gives_the_euler_load():
    body = euler_bernoulli_cantilever(10)
    euler_load = np.pi**2 * EI_Z / (4 * LENGTH**2)
    loads = nodal_load_vector(body, {"end": (0, 1.0, 0, 0, 0, 0)})

    def tip(compression):
        solution = solve_static(
            body,
            loads,
            clamped=["start"],
            geometric_stiffness=body.geometric_stiffness_matrix(-compression),
        )
        return solution.displacement[tip_dof(body, "uy")]

    compressions = np.linspace(0.1, 0.6, 6) * euler_load
    extra = np.array([tip(p) for p in compressions]) - tip(0.0)
    # Southwell: Δ/P = Δ/P_cr + δ0/P_cr, a straight line of slope 1/P_cr.
    slope = np.polyfit(extra, extra / compressions, 1)[0]
    assert 1.0 / slope == pytest.approx(euler_load, rel=0.005)


def test_tension_raises_the_pinned_pinned_frequency_as_the_string_term_says():
    # ω² = ω0² (1 + N/P_E) exactly for Euler-Bernoulli: buckling and vibration share sin(πx/L).
    body = euler_bernoulli_cantilever(20)
    supports = in_xy_plane(body)
    supports["start"] += ("uy",)
    supports["end"] += ("uy",)
    euler_load = np.pi**2 * EI_Z / LENGTH**2
    omega_0 = (np.pi / LENGTH) ** 2 * np.sqrt(EI_Z / MASS_PER_LENGTH)
    for axial_force in (-0.5 * euler_load, 0.5 * euler_load, 2.0 * euler_load):
        modes = natural_modes(
            body,
            1,
            fixed=supports,
            geometric_stiffness=body.geometric_stiffness_matrix(axial_force),
        )
        expected = omega_0 * np.sqrt(1.0 + axial_force / euler_load)
        assert modes.angular_frequencies[0] == pytest.approx(expected, rel=1e-4)

"""The FE tangents are exact: the complex step through the section and beam formulas gives
their closed-form derivatives, the Craig-Bampton transformation's derivative equals central
differences of the reduction (for distinct modes, and for a round tube's repeated pairs
through the span it keeps), and the modal damping's derivative is defined for repeated
frequencies."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from flexmm.fem import DOF_NAMES, Material, circular_tube, craig_bampton, rectangle, straight_link
from flexmm.fem.beam import beam_properties
from flexmm.fem.section import tube_section_numbers
from flexmm.fem.tangent import (
    COMPLEX_STEP,
    craig_bampton_tangent,
    imag_part,
    modal_damping_tangent,
    tube_properties,
)

ALUMINIUM = Material.from_poisson_ratio(69e9, 0.33, 2700.0)


def _tube(outer=0.2, inner=0.196, elements=8):
    section = circular_tube(outer, inner, poisson_ratio=0.33)
    return straight_link([0, 0, 0], [0.75, 0, 0], elements, section, ALUMINIUM)


def test_tube_properties_by_the_shared_formulas_equal_the_sections():
    body = _tube()
    ours = tube_properties(body, 0.2, 0.196, 69e9, 0.33, 2700.0)
    theirs = beam_properties(list(body.elements))
    for name in ("axial_rigidity", "bending_rigidity_y", "shear_rigidity_z", "polar_inertia"):
        np.testing.assert_allclose(getattr(ours, name), getattr(theirs, name), rtol=1e-15)


def test_the_complex_step_gives_the_sections_closed_form_derivatives():
    outer, inner = 0.2, 0.196
    area, second, _ = tube_section_numbers(outer + 1j * COMPLEX_STEP, inner, 0.33)
    assert imag_part(area) == pytest.approx(np.pi * outer / 2, rel=1e-15)
    assert imag_part(second) == pytest.approx(np.pi * outer**3 / 16, rel=1e-15)


def _aligned(reference: np.ndarray, other: np.ndarray) -> np.ndarray:
    """``other``'s columns with the signs of ``reference``'s (a mode's sign is free)."""
    signs = np.sign(np.einsum("ij,ij->j", reference, other))
    return other * signs


def test_the_transformations_derivative_equals_central_differences_for_distinct_modes():
    # a rectangular bar: its two bending planes have distinct frequencies
    def body(width):
        section = rectangle(width, 0.05, poisson_ratio=0.33)
        return straight_link([0, 0, 0], [0.8, 0, 0], 8, section, ALUMINIUM)

    width, h = 0.03, 1e-6
    boundary = {"start": DOF_NAMES, "end": DOF_NAMES}
    reduced = craig_bampton(body(width), boundary, 4)
    d_k = (body(width + h).stiffness_matrix() - body(width - h).stiffness_matrix()) / (2 * h)
    d_m = (body(width + h).mass_matrix() - body(width - h).mass_matrix()) / (2 * h)
    exact = craig_bampton_tangent(reduced, d_k, d_m)
    t = reduced.transformation
    plus = _aligned(t, craig_bampton(body(width + h), boundary, 4).transformation)
    minus = _aligned(t, craig_bampton(body(width - h), boundary, 4).transformation)
    differences = (plus - minus) / (2 * h)
    assert np.abs(exact - differences).max() < 1e-6 * np.abs(differences).max()


def test_a_repeated_pairs_derivative_keeps_the_span_the_reduction_keeps():
    # a round tube: each bending pair is one frequency, the solver's basis of it arbitrary;
    # what the reduced model depends on is span(T): its M-orthogonal projector Π = T T⁺
    def projector(t, m):
        return t @ np.linalg.solve(t.T @ m @ t, t.T @ m)

    h = 1e-7
    boundary = {"start": DOF_NAMES, "end": DOF_NAMES}
    reduced = craig_bampton(_tube(), boundary, 5)
    bodies = {s: _tube(0.2 + s, 0.196 + s) for s in (h, -h)}
    d_k = (bodies[h].stiffness_matrix() - bodies[-h].stiffness_matrix()) / (2 * h)
    d_m = ((bodies[h].mass_matrix() - bodies[-h].mass_matrix()) / (2 * h)).toarray()
    exact = craig_bampton_tangent(reduced, d_k, d_m)
    m = reduced.body.mass_matrix().toarray()
    t = reduced.transformation
    step = 1e-6  # along the derivative: Π(T + ε dT, M + ε dM)
    ours = (
        projector(t + step * exact, m + step * d_m) - projector(t - step * exact, m - step * d_m)
    ) / (2 * step)
    theirs = {
        s: projector(craig_bampton(b, boundary, 5).transformation, b.mass_matrix().toarray())
        for s, b in bodies.items()
    }
    differences = (theirs[h] - theirs[-h]) / (2 * h)
    assert np.abs(ours - differences).max() < 1e-5 * np.abs(differences).max()


def _damping(mass, stiffness, zeta):
    """C = M Φ diag(2ζω) Φᵀ M, as `flexmm.dynamics.flexible.build_flexible_link` forms it."""
    values, modes = scipy.linalg.eigh(stiffness, mass)
    return mass @ modes @ np.diag(2 * zeta * np.sqrt(values)) @ modes.T @ mass


def test_the_modal_dampings_derivative_is_defined_for_repeated_frequencies():
    rng = np.random.default_rng(3)
    q, _ = np.linalg.qr(rng.normal(size=(5, 5)))
    mass = q @ np.diag([1.0, 2.0, 3.0, 2.5, 1.5]) @ q.T
    # K = M^½ diag(ω²) M^½ with a repeated ω²: two modes of one frequency
    root = q @ np.diag(np.sqrt([1.0, 2.0, 3.0, 2.5, 1.5])) @ q.T
    stiffness = root @ np.diag([4.0, 4.0, 9.0, 16.0, 25.0]) @ root
    d_mass = rng.normal(size=(5, 5))
    d_mass = 0.1 * (d_mass + d_mass.T)
    d_stiffness = rng.normal(size=(5, 5))
    d_stiffness = d_stiffness + d_stiffness.T
    exact = modal_damping_tangent(mass, stiffness, d_mass, d_stiffness, 0.02)
    h = 1e-6
    differences = (
        _damping(mass + h * d_mass, stiffness + h * d_stiffness, 0.02)
        - _damping(mass - h * d_mass, stiffness - h * d_stiffness, 0.02)
    ) / (2 * h)
    assert np.abs(exact - differences).max() < 1e-7 * np.abs(differences).max()

"""Sections and materials: closed-form properties, Cowper's shear coefficients, bad input."""

from __future__ import annotations

import math

import pytest

from flexmm.errors import ModelError
from flexmm.fem import (
    Beam,
    Material,
    Section,
    circular_tube,
    cowper_hollow_circle,
    cowper_rectangle,
    cowper_thin_walled_tube,
    generic_section,
    rectangle,
    solid_circle,
    thin_walled_tube,
)

PAPER_OD, PAPER_ID = 0.2, 0.196  # m, the paper's link tube


def test_paper_tube_area_and_second_moments_are_the_annulus_closed_forms():
    tube = circular_tube(PAPER_OD, PAPER_ID)
    assert tube.area == pytest.approx(math.pi * (PAPER_OD**2 - PAPER_ID**2) / 4, rel=1e-15)
    second_moment = math.pi * (PAPER_OD**4 - PAPER_ID**4) / 64
    assert tube.second_moment_y == pytest.approx(second_moment, rel=1e-15)
    assert tube.second_moment_z == tube.second_moment_y
    assert tube.torsion_constant == pytest.approx(2 * second_moment, rel=1e-15)
    assert tube.polar_second_moment == pytest.approx(2 * second_moment, rel=1e-15)
    assert tube.area == pytest.approx(1.2440706908e-3, rel=1e-9)


def test_thin_walled_tube_agrees_with_the_thick_walled_one_to_second_order_in_the_wall():
    thick = circular_tube(PAPER_OD, PAPER_ID)
    thin = thin_walled_tube(PAPER_OD, PAPER_ID)
    wall_ratio = (PAPER_OD - PAPER_ID) / (PAPER_OD + PAPER_ID)  # t / (2 r_mean)
    assert thin.area == pytest.approx(thick.area, rel=1e-14)  # exact for the area
    for name in ("second_moment_y", "torsion_constant"):
        relative = abs(getattr(thin, name) / getattr(thick, name) - 1.0)
        assert 0.0 < relative < wall_ratio**2
    assert thin.shear_coefficient_y == pytest.approx(thick.shear_coefficient_y, rel=1e-3)


def test_solid_circle_properties():
    d = 0.05
    bar = solid_circle(d)
    assert bar.area == pytest.approx(math.pi * d**2 / 4)
    assert bar.second_moment_z == pytest.approx(math.pi * d**4 / 64)
    assert bar.torsion_constant == pytest.approx(math.pi * d**4 / 32)


def test_rectangle_second_moments_and_torsion_constant():
    section = rectangle(0.04, 0.1)
    assert section.second_moment_y == pytest.approx(0.04 * 0.1**3 / 12)
    assert section.second_moment_z == pytest.approx(0.1 * 0.04**3 / 12)
    # Saint-Venant torsion of a square: J = 0.1406 a⁴ (Timoshenko & Goodier, Table 4).
    assert rectangle(0.1, 0.1).torsion_constant == pytest.approx(0.1406 * 0.1**4, rel=0.005)
    # A thin strip: J → a c³/3.
    assert rectangle(1.0, 0.001).torsion_constant == pytest.approx(0.001**3 / 3, rel=1e-3)


@pytest.mark.parametrize(
    ("coefficient", "expected"),
    [
        (cowper_hollow_circle(0.3, 0.0), 6 * 1.3 / (7 + 6 * 0.3)),  # solid circle, 0.886
        (cowper_thin_walled_tube(0.3), 2 * 1.3 / (4 + 3 * 0.3)),  # thin tube, 0.531
        (cowper_rectangle(0.3), 10 * 1.3 / (12 + 11 * 0.3)),  # rectangle, 0.850
    ],
)
def test_cowper_shear_coefficients(coefficient, expected):
    assert coefficient == pytest.approx(expected, rel=1e-15)


def test_cowper_hollow_circle_tends_to_the_thin_tube_as_the_wall_vanishes():
    assert cowper_hollow_circle(0.33, 0.999999) == pytest.approx(
        cowper_thin_walled_tube(0.33), rel=1e-9
    )


def test_generic_section_defaults_polar_moment_and_neglects_unknown_shear():
    section = generic_section(1e-3, 2e-7, 3e-7, 1e-7)
    assert section.polar_second_moment == pytest.approx(5e-7)
    material = Material(200e9, 80e9, 7800.0)
    with_shear = Beam(("a", "b"), section, material, shear=True).local_stiffness(0.1)
    without = Beam(("a", "b"), section, material, shear=False).local_stiffness(0.1)
    assert (with_shear == without).all()  # no κ given: shear-rigid, stated in the docs


def test_material_from_poisson_ratio():
    aluminium = Material.from_poisson_ratio(69e9, 0.33, 2700.0, "Al 6061")
    assert aluminium.shear_modulus == pytest.approx(69e9 / 2.66)
    assert aluminium.poisson_ratio == pytest.approx(0.33)


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: circular_tube(0.2, 0.2), "inner_diameter .* must be smaller than outer"),
        (lambda: circular_tube(0.2, 0.25), "inner_diameter .* must be smaller than outer"),
        (lambda: circular_tube(-0.2, 0.1), "outer_diameter must be positive"),
        (lambda: circular_tube(0.2, 0.0), "inner_diameter must be positive"),
        (lambda: solid_circle(0.0), "diameter must be positive"),
        (lambda: rectangle(0.1, -1.0), "height_z must be positive"),
        (lambda: Section(0.0, 1e-6, 1e-6, 1e-6), "area must be positive"),
        (lambda: Section(1e-3, 1e-6, float("nan"), 1e-6), "second_moment_z must be positive"),
        (lambda: Section(1e-3, 1e-6, 1e-6, 1e-6, -0.5), "shear_coefficient_y must be positive"),
        (lambda: Material(0.0, 26e9, 2700.0), "youngs_modulus must be positive"),
        (lambda: Material(69e9, 26e9, -1.0), "density must be positive"),
        (lambda: Material.from_poisson_ratio(69e9, 0.5, 2700.0), "poisson_ratio must lie"),
    ],
)
def test_bad_section_and_material_input_is_refused_with_the_quantity_named(build, message):
    with pytest.raises(ModelError, match=message):
        build()

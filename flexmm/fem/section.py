"""Beam cross-sections: area, second moments, torsion constant and shear coefficients.

Axes are the beam's element frame: x along the beam, y and z the section's principal axes.
``second_moment_y`` (I_y) resists bending in the x-z plane, ``second_moment_z`` (I_z) bending
in the x-y plane.  Shear coefficients κ follow Cowper (1966), "The shear coefficient in
Timoshenko's beam theory", J. Appl. Mech. 33, 335-340, Table 1; they depend (weakly) on
Poisson's ratio ν.  Sections are doubly symmetric (shear centre on the centroid).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from flexmm.errors import ModelError
from flexmm.fem.validation import require_finite, require_positive

__all__ = [
    "Section",
    "circular_tube",
    "cowper_hollow_circle",
    "cowper_rectangle",
    "cowper_thin_walled_tube",
    "generic_section",
    "rectangle",
    "solid_circle",
    "thin_walled_tube",
    "tube_section_numbers",
]


@dataclass(frozen=True)
class Section:
    """Cross-section properties in the element frame, SI units.

    Attributes:
        area: A, m².
        second_moment_y: I_y about the local y axis, m⁴.
        second_moment_z: I_z about the local z axis, m⁴.
        torsion_constant: J (Saint-Venant), m⁴; equals the polar moment only for circles.
        shear_coefficient_y: κ_y for shear along local y (bending in the x-y plane);
            ``None`` means shear-rigid in that plane (Euler-Bernoulli).
        shear_coefficient_z: κ_z for shear along local z (bending in the x-z plane).
        polar_moment: I_p = ∫ r² dA for the torsional mass, m⁴; ``None`` means I_y + I_z.
        name: free text, for reports.
    """

    area: float
    second_moment_y: float
    second_moment_z: float
    torsion_constant: float
    shear_coefficient_y: float | None = None
    shear_coefficient_z: float | None = None
    polar_moment: float | None = None
    name: str = ""

    def __post_init__(self) -> None:
        label = f"section {self.name!r}" if self.name else "section"
        for field_name, unit in (
            ("area", "m^2"),
            ("second_moment_y", "m^4"),
            ("second_moment_z", "m^4"),
            ("torsion_constant", "m^4"),
        ):
            value = require_positive(getattr(self, field_name), f"{label} {field_name}", unit)
            object.__setattr__(self, field_name, value)
        for field_name in ("shear_coefficient_y", "shear_coefficient_z", "polar_moment"):
            if getattr(self, field_name) is not None:
                value = require_positive(getattr(self, field_name), f"{label} {field_name}")
                object.__setattr__(self, field_name, value)

    @property
    def polar_second_moment(self) -> float:
        """I_p used for the torsional (polar) mass, m⁴."""
        if self.polar_moment is None:
            return self.second_moment_y + self.second_moment_z
        return self.polar_moment


def generic_section(
    area: float,
    second_moment_y: float,
    second_moment_z: float,
    torsion_constant: float,
    shear_coefficient_y: float | None = None,
    shear_coefficient_z: float | None = None,
    polar_moment: float | None = None,
    name: str = "generic",
) -> Section:
    """Section given by its properties (A in m², I_y, I_z, J in m⁴; κ optional)."""
    return Section(
        area,
        second_moment_y,
        second_moment_z,
        torsion_constant,
        shear_coefficient_y,
        shear_coefficient_z,
        polar_moment,
        name,
    )


def circular_tube(
    outer_diameter: float, inner_diameter: float, poisson_ratio: float = 0.3
) -> Section:
    """Thick-walled circular tube, exact for any wall thickness (metres).

    A = π (D² − d²)/4, I_y = I_z = π (D⁴ − d⁴)/64, J = I_p = 2 I_y;
    κ from Cowper's hollow-circle formula (`cowper_hollow_circle`).
    """
    outer, inner = _tube_diameters(outer_diameter, inner_diameter)
    area, second_moment, kappa = tube_section_numbers(outer, inner, _poisson(poisson_ratio))
    return Section(
        area,
        second_moment,
        second_moment,
        2.0 * second_moment,
        kappa,
        kappa,
        2.0 * second_moment,
        name=f"circular tube OD {outer:g} m ID {inner:g} m",
    )


def tube_section_numbers(outer: Any, inner: Any, poisson_ratio: float) -> tuple[Any, Any, Any]:
    """(A, I, κ) of a thick-walled round tube, by the formulas of `circular_tube`, for
    checked numbers (m; I = I_y = I_z, J = I_p = 2 I). Plain arithmetic, so complex
    diameters give its complex-step derivatives (`flexmm.fem.tangent`)."""
    area = math.pi * (outer**2 - inner**2) / 4.0
    second_moment = math.pi * (outer**4 - inner**4) / 64.0
    return area, second_moment, _cowper_hollow(poisson_ratio, (inner / outer) ** 2)


def thin_walled_tube(
    outer_diameter: float, inner_diameter: float, poisson_ratio: float = 0.3
) -> Section:
    """Thin-walled circular tube: properties of the mid-wall circle (metres).

    With mean radius r and wall t: A = 2π r t, I_y = I_z = π r³ t, J = I_p = 2π r³ t,
    κ = 2 (1 + ν)/(4 + 3ν) (Cowper's thin-walled tube).  Accurate to O((t/r)²).
    """
    outer, inner = _tube_diameters(outer_diameter, inner_diameter)
    radius = (outer + inner) / 4.0
    wall = (outer - inner) / 2.0
    second_moment = math.pi * radius**3 * wall
    kappa = cowper_thin_walled_tube(poisson_ratio)
    return Section(
        2.0 * math.pi * radius * wall,
        second_moment,
        second_moment,
        2.0 * second_moment,
        kappa,
        kappa,
        2.0 * second_moment,
        name=f"thin-walled tube OD {outer:g} m ID {inner:g} m",
    )


def solid_circle(diameter: float, poisson_ratio: float = 0.3) -> Section:
    """Solid circle of ``diameter`` (m): I = π D⁴/64, J = I_p = π D⁴/32, κ = 6(1+ν)/(7+6ν)."""
    d = require_positive(diameter, "solid circle diameter", "m")
    second_moment = math.pi * d**4 / 64.0
    kappa = cowper_hollow_circle(poisson_ratio, 0.0)
    return Section(
        math.pi * d**2 / 4.0,
        second_moment,
        second_moment,
        2.0 * second_moment,
        kappa,
        kappa,
        2.0 * second_moment,
        name=f"solid circle D {d:g} m",
    )


def rectangle(width_y: float, height_z: float, poisson_ratio: float = 0.3) -> Section:
    """Solid rectangle, ``width_y`` along local y and ``height_z`` along local z (m).

    I_y = b h³/12, I_z = h b³/12; J = a c³ [1/3 − 0.21 (c/a)(1 − c⁴/(12 a⁴))] with a ≥ c the
    long and short sides (Roark's Formulas, 7th ed., Table 10.7, case 4, error < 0.5 %);
    κ = 10(1+ν)/(12+11ν) in both directions (Cowper).
    """
    b = require_positive(width_y, "rectangle width_y", "m")
    h = require_positive(height_z, "rectangle height_z", "m")
    long_side, short_side = max(b, h), min(b, h)
    ratio = short_side / long_side
    torsion = long_side * short_side**3 * (1.0 / 3.0 - 0.21 * ratio * (1.0 - ratio**4 / 12.0))
    kappa = cowper_rectangle(poisson_ratio)
    return Section(
        b * h,
        b * h**3 / 12.0,
        h * b**3 / 12.0,
        torsion,
        kappa,
        kappa,
        None,
        name=f"rectangle {b:g} m x {h:g} m",
    )


def cowper_hollow_circle(poisson_ratio: float, diameter_ratio: float) -> float:
    """Cowper's κ of a hollow circle with m = d_inner/d_outer (0 gives the solid circle).

    κ = 6 (1 + ν)(1 + m²)² / ((7 + 6ν)(1 + m²)² + (20 + 12ν) m²); m → 1 gives the thin tube.
    """
    nu = _poisson(poisson_ratio)
    return float(_cowper_hollow(nu, require_finite(diameter_ratio, "diameter ratio") ** 2))


def _cowper_hollow(nu: float, m2: Any) -> Any:
    return (
        6.0
        * (1.0 + nu)
        * (1.0 + m2) ** 2
        / ((7.0 + 6.0 * nu) * (1.0 + m2) ** 2 + (20.0 + 12.0 * nu) * m2)
    )


def cowper_thin_walled_tube(poisson_ratio: float) -> float:
    """Cowper's κ of a thin-walled round tube: 2 (1 + ν)/(4 + 3ν)."""
    nu = _poisson(poisson_ratio)
    return 2.0 * (1.0 + nu) / (4.0 + 3.0 * nu)


def cowper_rectangle(poisson_ratio: float) -> float:
    """Cowper's κ of a solid rectangle: 10 (1 + ν)/(12 + 11ν)."""
    nu = _poisson(poisson_ratio)
    return 10.0 * (1.0 + nu) / (12.0 + 11.0 * nu)


def _tube_diameters(outer_diameter: float, inner_diameter: float) -> tuple[float, float]:
    outer = require_positive(outer_diameter, "tube outer_diameter", "m")
    inner = require_positive(inner_diameter, "tube inner_diameter", "m")
    if inner >= outer:
        raise ModelError(
            f"tube inner_diameter ({inner:g} m) must be smaller than outer_diameter "
            f"({outer:g} m); use solid_circle for a solid bar"
        )
    return outer, inner


def _poisson(poisson_ratio: float) -> float:
    nu = require_finite(poisson_ratio, "poisson_ratio")
    if not -1.0 < nu < 0.5:
        raise ModelError(f"poisson_ratio must lie in (-1, 0.5), got {poisson_ratio!r}")
    return nu

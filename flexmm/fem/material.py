"""Linear elastic isotropic materials for beams, SI units."""

from __future__ import annotations

from dataclasses import dataclass

from flexmm.errors import ModelError
from flexmm.fem.validation import require_finite, require_positive

__all__ = ["Material"]


@dataclass(frozen=True)
class Material:
    """Linear elastic material of a beam.

    Attributes:
        youngs_modulus: E, Pa.
        shear_modulus: G, Pa (for an isotropic material G = E / (2 (1 + ν))).
        density: ρ, kg/m³.
        name: free text, for reports.
    """

    youngs_modulus: float
    shear_modulus: float
    density: float
    name: str = ""

    def __post_init__(self) -> None:
        label = f"material {self.name!r}" if self.name else "material"
        for field_name, unit in (
            ("youngs_modulus", "Pa"),
            ("shear_modulus", "Pa"),
            ("density", "kg/m^3"),
        ):
            value = require_positive(getattr(self, field_name), f"{label} {field_name}", unit)
            object.__setattr__(self, field_name, value)

    @classmethod
    def from_poisson_ratio(
        cls, youngs_modulus: float, poisson_ratio: float, density: float, name: str = ""
    ) -> Material:
        """Isotropic material from E (Pa), ν (−1 < ν < 0.5) and ρ (kg/m³): G = E / (2 (1 + ν))."""
        nu = require_finite(poisson_ratio, "poisson_ratio")
        if not -1.0 < nu < 0.5:
            raise ModelError(
                f"material {name!r} poisson_ratio must lie in (-1, 0.5) for an isotropic "
                f"solid, got {poisson_ratio!r}"
            )
        e = require_positive(youngs_modulus, f"material {name!r} youngs_modulus", "Pa")
        return cls(e, e / (2.0 * (1.0 + nu)), density, name)

    @property
    def poisson_ratio(self) -> float:
        """ν = E / (2 G) − 1 (meaningful for an isotropic material)."""
        return self.youngs_modulus / (2.0 * self.shear_modulus) - 1.0

"""Design variables: what `flexmm.design` may change in a spec, in SI units, with bounds.

A variable is named like a sidecar key: ``LINK.outer_diameter`` and ``LINK.wall`` (the
link's tube; the other stays when one changes), ``LINK.density`` and
``LINK.youngs_modulus`` (its material; ``density`` and ``youngs_modulus`` alone: every
flexible link's), ``LINK.joint_stiffness`` (the rotational stiffness of the link's joint
about its three axes, N·m/rad; its translations stay) and ``control.bandwidth`` (the PD's,
Hz). ``tubes`` stands for every flexible link's outer diameter and wall. On the suspension:
``vehicle.suspension.frequency_x`` (``_y``, ``_z``), its frequency targets (Hz), and
``vehicle.suspension.wheelbase`` and ``vehicle.suspension.track``, the corners' extent along
the vehicle's x and y axes (m; the corners move about the footprint's centre,
`SuspensionSpec.with_footprint`).

A link whose tube is designed carries its nonstructural part (`urdf_tube`): `prepared_spec`
takes the sidecar's tube as the one the URDF link's inertial includes, so the link's mass
follows its tube and the rest (motors, bolts, cables) stays.

Manufacturing bounds (chosen, stated here and in ``design.json``): outer diameters 20-300
mm and walls 1-15 mm, about the range of seamless drawn and extruded round aluminium tubes
sold from stock, and a wall at most a quarter of the diameter (a tube, not a bar).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, cast

from flexmm.dynamics.flexible import LinkSeed
from flexmm.dynamics.sensitivity import SuspensionDirection
from flexmm.errors import SpecError
from flexmm.model.spec import FlexibleLinkSpec, RobotSpec, SuspensionSpec

__all__ = [
    "MANUFACTURING_BOUNDS",
    "DesignVariable",
    "Seeds",
    "design_variables",
    "prepared_spec",
]

#: (lower, upper) of each kind of variable, SI (module docstring for the tubes'; the others:
#: the range of structural metals and composites, joint drives from a soft harmonic gear to
#: a stiff cycloidal one, and bandwidths a joint servo reaches).
MANUFACTURING_BOUNDS: dict[str, tuple[float, float]] = {
    "outer_diameter": (0.020, 0.300),  # m
    "wall": (0.001, 0.015),  # m
    "density": (1500.0, 8000.0),  # kg/m³ (CFRP to steel)
    "youngs_modulus": (4e10, 4e11),  # Pa (magnesium to high-modulus CFRP)
    "joint_stiffness": (1e4, 1e8),  # N·m/rad
    "bandwidth": (1.0, 50.0),  # Hz
    "frequency": (0.5, 30.0),  # Hz (a soft ride 0.5-2 Hz to stiff solid tyres' tens of Hz)
    "footprint": (0.2, 5.0),  # m (a hand truck's axle to a lorry's wheelbase)
}
_UNITS = {
    "outer_diameter": "m",
    "wall": "m",
    "density": "kg/m³",
    "youngs_modulus": "Pa",
    "joint_stiffness": "N·m/rad",
    "bandwidth": "Hz",
    "frequency": "Hz",
    "footprint": "m",
}
_SUSPENSION = {
    "vehicle.suspension.frequency_x": "frequency",
    "vehicle.suspension.frequency_y": "frequency",
    "vehicle.suspension.frequency_z": "frequency",
    "vehicle.suspension.wheelbase": "footprint",
    "vehicle.suspension.track": "footprint",
}
_LINK_KINDS = ("outer_diameter", "wall", "density", "youngs_modulus", "joint_stiffness")


@dataclass(frozen=True)
class Seeds:
    """A variable's direction: the flexible links' seeds and the bandwidth's (per unit)."""

    links: dict[str, LinkSeed] = field(default_factory=dict)
    bandwidth: float = 0.0


@dataclass(frozen=True)
class DesignVariable:
    """One design variable.

    Attributes:
        name: e.g. "link2.outer_diameter", "density", "control.bandwidth".
        kind: one of `MANUFACTURING_BOUNDS`' keys.
        links: the flexible links it changes (empty for the bandwidth and the suspension).
        lower, upper: its bounds (SI).
    """

    name: str
    kind: str
    links: tuple[str, ...]
    lower: float
    upper: float

    @property
    def unit(self) -> str:
        return _UNITS[self.kind]

    def value(self, spec: RobotSpec) -> float:
        """Its value in ``spec`` (the first link's for a material variable of all links)."""
        if self.kind == "bandwidth":
            return spec.control.bandwidth
        if self.kind == "frequency":
            return float(getattr(spec.suspension, self._key))
        if self.kind == "footprint":
            return spec.suspension.footprint[("wheelbase", "track").index(self._key)]
        link = _link(spec, self.links[0])
        if self.kind == "outer_diameter":
            return link.outer_diameter
        if self.kind == "wall":
            return 0.5 * (link.outer_diameter - link.inner_diameter)
        if self.kind == "joint_stiffness":
            assert link.joint_stiffness is not None  # checked by design_variables
            return float(link.joint_stiffness[3])
        return float(getattr(link, self.kind))

    def apply(self, spec: RobotSpec, value: float) -> RobotSpec:
        """``spec`` with this variable at ``value``."""
        if self.kind == "bandwidth":
            return dataclasses.replace(
                spec, control=dataclasses.replace(spec.control, bandwidth=float(value))
            )
        if self.kind in ("frequency", "footprint"):
            return dataclasses.replace(spec, suspension=self._suspension_at(spec, float(value)))
        links = []
        for f in spec.flexible:
            if f.link in self.links:
                f = _set(f, self.kind, float(value))
            links.append(f)
        return dataclasses.replace(spec, flexible=tuple(links))

    @property
    def _key(self) -> str:
        return self.name.rpartition(".")[2]

    def _suspension_at(self, spec: RobotSpec, value: float) -> SuspensionSpec:
        susp = spec.suspension
        if self.kind == "frequency":
            return dataclasses.replace(susp, **cast(dict[str, Any], {self._key: value}))
        wheelbase, track = susp.footprint
        if self._key == "wheelbase":
            return susp.with_footprint(value, track)
        return susp.with_footprint(wheelbase, value)

    def suspension_direction(self, spec: RobotSpec) -> SuspensionDirection | None:
        """The suspension's direction of a unit change (None: not a suspension variable)."""
        if self.kind not in ("frequency", "footprint"):
            return None
        value = self.value(spec)
        return SuspensionDirection(lambda t: self._suspension_at(spec, value + t), value)

    def seeds(self) -> Seeds:
        """The direction of a unit change of this variable (the links' and the bandwidth's;
        a suspension variable's: `suspension_direction`)."""
        if self.kind in ("frequency", "footprint"):
            return Seeds()
        if self.kind == "bandwidth":
            return Seeds(bandwidth=1.0)
        seed = {
            "outer_diameter": LinkSeed(outer_diameter=1.0, inner_diameter=1.0),  # wall stays
            "wall": LinkSeed(inner_diameter=-2.0),  # the outer diameter stays
            "density": LinkSeed(density=1.0),
            "youngs_modulus": LinkSeed(youngs_modulus=1.0),
            "joint_stiffness": LinkSeed(joint_stiffness=(0.0, 0.0, 0.0, 1.0, 1.0, 1.0)),
        }[self.kind]
        return Seeds({link: seed for link in self.links})


def _link(spec: RobotSpec, name: str) -> FlexibleLinkSpec:
    for f in spec.flexible:
        if f.link == name:
            return f
    raise SpecError(
        str(spec.file),
        f"flexible.{name}",
        "a flexible link to design (flexible: "
        + (", ".join(f.link for f in spec.flexible) or "none")
        + ")",
    )


def _set(link: FlexibleLinkSpec, kind: str, value: float) -> FlexibleLinkSpec:
    if kind == "outer_diameter":
        wall = 0.5 * (link.outer_diameter - link.inner_diameter)
        return dataclasses.replace(link, outer_diameter=value, inner_diameter=value - 2 * wall)
    if kind == "wall":
        return dataclasses.replace(link, inner_diameter=link.outer_diameter - 2 * value)
    if kind == "joint_stiffness":
        assert link.joint_stiffness is not None
        k = link.joint_stiffness
        return dataclasses.replace(link, joint_stiffness=(k[0], k[1], k[2], value, value, value))
    return dataclasses.replace(link, **cast(dict[str, Any], {kind: value}))


def design_variables(
    spec: RobotSpec, names: Iterable[str] = ("tubes",)
) -> tuple[DesignVariable, ...]:
    """The variables ``names`` (module docstring) of ``spec``, checked against it.

    Raises:
        SpecError: a name that is no variable, a link that is not flexible, a joint
            stiffness of a link with a rigid joint.
    """
    out: list[DesignVariable] = []
    flexible = [f.link for f in spec.flexible]
    for name in names:
        if name == "tubes":
            if not flexible:
                raise SpecError(str(spec.file), "flexible", "flexible links whose tubes to design")
            for link in flexible:
                out += [_variable(spec, f"{link}.{kind}") for kind in ("outer_diameter", "wall")]
        else:
            out.append(_variable(spec, name))
    names_seen = [v.name for v in out]
    if len(set(names_seen)) != len(names_seen):
        raise ValueError(f"design variables listed twice: {names_seen}")
    return tuple(out)


def _variable(spec: RobotSpec, name: str) -> DesignVariable:
    known = (
        "tubes, control.bandwidth, density, youngs_modulus, LINK.outer_diameter, LINK.wall, "
        "LINK.density, LINK.youngs_modulus, LINK.joint_stiffness, " + ", ".join(_SUSPENSION)
    )
    if name in _SUSPENSION:
        susp = spec.suspension
        if susp.model != "targets" or not susp.corners:
            raise SpecError(
                str(spec.file),
                "vehicle.suspension",
                f"a suspension by frequency targets on corners for the variable {name} "
                f"(model = {susp.model!r}, {len(susp.corners)} corners)",
            )
        kind = _SUSPENSION[name]
        if kind == "footprint":
            size = susp.footprint[("wheelbase", "track").index(name.rpartition(".")[2])]
            if size <= 0:
                raise SpecError(
                    str(spec.file),
                    "vehicle.suspension.corners",
                    f"corners spread along the vehicle's axis of {name}",
                )
        return DesignVariable(name, kind, (), *MANUFACTURING_BOUNDS[kind])
    if name == "control.bandwidth":
        return DesignVariable(name, "bandwidth", (), *MANUFACTURING_BOUNDS["bandwidth"])
    if name in ("density", "youngs_modulus"):
        links = tuple(f.link for f in spec.flexible)
        if not links:
            raise SpecError(str(spec.file), "flexible", f"flexible links for the variable {name}")
        return DesignVariable(name, name, links, *MANUFACTURING_BOUNDS[name])
    link, _, kind = name.rpartition(".")
    if not link or kind not in _LINK_KINDS:
        raise ValueError(f"unknown design variable {name!r}: expected one of {known}")
    spec_link = _link(spec, link)
    if kind == "joint_stiffness" and spec_link.joint_stiffness is None:
        raise SpecError(
            str(spec.file),
            f"flexible.{link}.joint_stiffness",
            "a compliant joint (6 stiffnesses) for the variable " + name,
        )
    return DesignVariable(name, kind, (link,), *MANUFACTURING_BOUNDS[kind])


def prepared_spec(spec: RobotSpec, variables: Sequence[DesignVariable]) -> RobotSpec:
    """``spec`` with every link whose tube or density is designed carrying its
    nonstructural part: ``urdf_tube`` set to its own tube where it has none (the URDF
    link's inertial is taken to include the sidecar's tube)."""
    designed = {
        link
        for v in variables
        if v.kind in ("outer_diameter", "wall", "density")
        for link in v.links
    }
    links = []
    for f in spec.flexible:
        if f.link in designed and f.urdf_tube is None:
            f = dataclasses.replace(f, urdf_tube=(f.outer_diameter, f.inner_diameter, f.density))
        links.append(f)
    return dataclasses.replace(spec, flexible=tuple(links))

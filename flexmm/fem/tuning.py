"""Tune an FE body's mass properties to a rigid link's (mass, centre of mass, inertia).

Never silent: the tuned body is a new object and every correction is in the report.

1. Mass: a nonstructural mass per length μ on every beam (smeared like the material) carries
   the missing mass Δm = m_target − m_body.
2. Centre of mass, if it is still off by u = c_target − c: a point mass m_c is moved out of the
   nonstructural mass to the body's extreme point p along u (p = c_L + a û, c_L the length
   centroid of the beams), m_c = m_target |u| / a; μ = (Δm − m_c)/L.
3. Inertia about the target centre of mass, ΔI = I_target − I: the part along the beam axes,
   ΔI ≈ Δj Σ L_e a_e a_eᵀ (least squares), becomes a nonstructural polar inertia per length
   Δj; the remainder is a lumped inertia at the target centre of mass.

Why the axial part is distributed: a tube of the link's mass already has the axial inertia
m r² of its wall; when the target is below that (link 2 of the paper), the correction is
negative.  Lumped at one node, a negative inertia makes the mass matrix indefinite as soon
as the mesh is fine (it exceeds that node's own share); spread along the axis it only lowers
the polar inertia per length, which stays positive, and the mass matrix stays positive
definite (checked, `ModelError` otherwise).  Negative corrections are listed in the report.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from flexmm.errors import ModelError
from flexmm.fem.beam import Beam
from flexmm.fem.body import FEBody
from flexmm.fem.lumped import LumpedMass
from flexmm.fem.mass_properties import MassProperties
from flexmm.fem.solvers import is_positive_definite

__all__ = ["MassTuningReport", "TunedBody", "tune_mass_properties"]


@dataclass(frozen=True, eq=False)
class MassTuningReport:
    """What `tune_mass_properties` added, and how close the result is to the target.

    Attributes:
        target: the requested mass properties (body frame).
        initial: the body's before tuning.
        final: the tuned body's (from its assembled mass matrix).
        nonstructural_mass_per_length: μ added to every beam, kg/m.
        nonstructural_polar_inertia_per_length: Δj added to every beam, kg·m²/m.
        com_correction_mass: point mass moved to fix the centre of mass, kg (0: none).
        com_correction_position: where it sits, body frame, m (``None``: none).
        lumped_inertia: inertia correction about the target centre of mass, kg·m².
        lumped_inertia_position: the target centre of mass, m.
        negative_corrections: one sentence per negative (non-physical) correction.
        mass_residual: |m − m_target| / m_target.
        com_residual: |c − c_target|, m.
        inertia_residual: ‖I − I_target‖ / ‖I_target‖ (Frobenius), about the centre of mass.
    """

    target: MassProperties
    initial: MassProperties
    final: MassProperties
    nonstructural_mass_per_length: float
    nonstructural_polar_inertia_per_length: float
    com_correction_mass: float
    com_correction_position: np.ndarray | None
    lumped_inertia: np.ndarray
    lumped_inertia_position: np.ndarray
    negative_corrections: tuple[str, ...]
    mass_residual: float
    com_residual: float
    inertia_residual: float

    @property
    def is_physical(self) -> bool:
        """True when no correction is negative."""
        return not self.negative_corrections

    def summary(self) -> str:
        """Human-readable account of the tuning."""
        lines = [
            f"mass {self.initial.mass:.6g} -> {self.final.mass:.6g} kg "
            f"(target {self.target.mass:.6g})",
            f"nonstructural mass per length: {self.nonstructural_mass_per_length:+.6g} kg/m",
            "nonstructural polar inertia per length: "
            f"{self.nonstructural_polar_inertia_per_length:+.6g} kg·m²/m",
            f"centre-of-mass correction mass: {self.com_correction_mass:.6g} kg",
            "lumped inertia at the centre of mass (kg·m²): "
            + np.array2string(self.lumped_inertia, precision=6, suppress_small=True),
            f"residuals: mass {self.mass_residual:.2e}, centre of mass {self.com_residual:.2e} m, "
            f"inertia {self.inertia_residual:.2e}",
        ]
        lines += [f"NEGATIVE: {text}" for text in self.negative_corrections] or [
            "all corrections physical (non-negative)"
        ]
        return "\n".join(lines)


@dataclass(frozen=True, eq=False)
class TunedBody:
    """A new body with tuned mass properties, and the report of what was done."""

    body: FEBody
    report: MassTuningReport


def tune_mass_properties(
    body: FEBody, target: MassProperties, name: str | None = None
) -> TunedBody:
    """A copy of ``body`` whose mass, centre of mass and inertia equal ``target``'s.

    See the module docstring for the three steps.  Raises `ModelError` if the body has no
    beams to carry the nonstructural mass, or if the corrections would make the mass matrix
    indefinite.
    """
    if not isinstance(target, MassProperties):
        raise ModelError(f"target must be MassProperties, got {type(target).__name__}")
    geometry = body.beam_geometry
    if geometry.lengths.size == 0:
        raise ModelError(f"mass tuning of {body.name!r} needs beams to carry nonstructural mass")
    initial = body.mass_properties()
    lengths = geometry.lengths
    total_length = float(lengths.sum())
    midpoints = 0.5 * (
        body.node_positions[geometry.node_indices[:, 0]]
        + body.node_positions[geometry.node_indices[:, 1]]
    )
    length_centroid = lengths @ midpoints / total_length
    added_mass = target.mass - initial.mass

    # Step 2 first, as it decides how much of Δm the nonstructural mass keeps.
    com_if_smeared = (
        initial.mass * initial.center_of_mass + added_mass * length_centroid
    ) / target.mass
    offset = target.center_of_mass - com_if_smeared
    size = max(float(np.ptp(body.node_positions, axis=0).max()), 1e-300)
    com_mass, com_position = 0.0, None
    if np.linalg.norm(offset) > 1e-12 * size:
        direction = offset / np.linalg.norm(offset)
        reach = float(((body.node_positions - length_centroid) @ direction).max())
        if reach <= 1e-9 * size:
            raise ModelError(
                f"mass tuning of {body.name!r}: the target centre of mass lies outside the body "
                "in a direction no node reaches"
            )
        com_mass = target.mass * float(np.linalg.norm(offset)) / reach
        com_position = length_centroid + reach * direction
    nonstructural_mass = (added_mass - com_mass) / total_length

    lumps = list(body.lumped_masses)
    if com_mass and com_position is not None:
        lumps.append(_lump_at(body, com_position, com_mass, np.zeros((3, 3))))
    with_mass = body.with_items(
        elements=_add_to_beams(body, nonstructural_mass, 0.0), lumped_masses=lumps
    )
    inertia_gap = target.inertia - with_mass.mass_properties().inertia_about(target.center_of_mass)

    axes = geometry.rotations[:, 0, :]
    axial_pattern = np.einsum("e,ei,ej->ij", lengths, axes, axes)
    polar_inertia = float(np.sum(inertia_gap * axial_pattern) / np.sum(axial_pattern**2))
    lumped_inertia = inertia_gap - polar_inertia * axial_pattern
    lumped_inertia = 0.5 * (lumped_inertia + lumped_inertia.T)
    if np.abs(lumped_inertia).max() > 1e-14 * max(np.abs(target.inertia).max(), 1e-300):
        lumps.append(_lump_at(body, target.center_of_mass, 0.0, lumped_inertia))
    else:
        lumped_inertia = np.zeros((3, 3))
    try:
        elements = _add_to_beams(body, nonstructural_mass, polar_inertia)
    except ModelError as exc:
        raise ModelError(
            f"mass tuning of {body.name!r}: the axial inertia target is unreachable, {exc}"
        ) from None
    tuned = body.with_items(
        elements=elements, lumped_masses=lumps, name=name or f"{body.name} (mass-tuned)"
    )
    if not is_positive_definite(tuned.mass_matrix()):
        raise ModelError(
            f"mass tuning of {body.name!r}: the corrections make the mass matrix indefinite "
            f"(lumped inertia {lumped_inertia.tolist()} kg·m²); the target is not reachable "
            "with this body"
        )
    final = tuned.mass_properties()
    report = MassTuningReport(
        target=target,
        initial=initial,
        final=final,
        nonstructural_mass_per_length=nonstructural_mass,
        nonstructural_polar_inertia_per_length=polar_inertia,
        com_correction_mass=com_mass,
        com_correction_position=com_position,
        lumped_inertia=lumped_inertia,
        lumped_inertia_position=np.array(target.center_of_mass),
        negative_corrections=_negative_corrections(
            nonstructural_mass, polar_inertia, lumped_inertia
        ),
        mass_residual=abs(final.mass - target.mass) / target.mass,
        com_residual=float(np.linalg.norm(final.center_of_mass - target.center_of_mass)),
        inertia_residual=float(
            np.linalg.norm(final.inertia - target.inertia)
            / max(np.linalg.norm(target.inertia), 1e-300)
        ),
    )
    return TunedBody(tuned, report)


def _add_to_beams(body: FEBody, mass_per_length: float, polar_per_length: float) -> tuple:
    return tuple(
        replace(
            element,
            nonstructural_mass_per_length=element.nonstructural_mass_per_length + mass_per_length,
            nonstructural_polar_inertia_per_length=element.nonstructural_polar_inertia_per_length
            + polar_per_length,
        )
        if isinstance(element, Beam)
        else element
        for element in body.elements
    )


def _lump_at(body: FEBody, position: np.ndarray, mass: float, inertia: np.ndarray) -> LumpedMass:
    # Attached to the nearest node through an offset, so no node needs to sit at the point.
    nearest = int(np.argmin(np.linalg.norm(body.node_positions - position, axis=1)))
    return LumpedMass(
        body.node_labels[nearest],
        mass,
        inertia,
        position - body.node_positions[nearest],
        correction=True,
    )


def _negative_corrections(
    mass_per_length: float, polar_per_length: float, lumped_inertia: np.ndarray
) -> tuple[str, ...]:
    notes = []
    if mass_per_length < 0.0:
        notes.append(
            f"nonstructural mass per length {mass_per_length:.6g} kg/m < 0: the target mass is "
            "below the bare beams' mass"
        )
    if polar_per_length < 0.0:
        notes.append(
            f"polar inertia per length {polar_per_length:.6g} kg·m²/m < 0: the target axial "
            "inertia is below that of the beams carrying the target mass (m r² of the wall)"
        )
    moments = np.linalg.eigvalsh(lumped_inertia)
    if moments.min() < -1e-12 * max(abs(moments).max(), 1e-300):
        notes.append(
            f"lumped inertia correction has negative principal moment(s) {moments.tolist()} kg·m²"
        )
    elif moments[0] + moments[1] < moments[2] * (1.0 - 1e-12):
        notes.append(
            f"lumped inertia correction {moments.tolist()} kg·m² violates the triangle "
            "inequality I1 + I2 >= I3 of a rigid body"
        )
    return tuple(notes)

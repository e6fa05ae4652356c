"""Tune an FE body's mass properties to a rigid link's (mass, centre of mass, inertia).

Never silent: the tuned body is a new object and every correction is in the report.

What the tuning may add (each term keeps the mass matrix positive definite by construction,
nothing is checked after the fact):

- μ ≥ 0, a nonstructural mass per length on every beam, smeared like the material (it adds
  μ/A times the section's second moments to the rotary and polar inertia);
- j, a nonstructural polar inertia per length on every beam, negative allowed down to
  j ≥ j_min = −μ min_e (I_p/A)_e: the nonstructural mass keeps a polar inertia per length
  μ I_p/A + j ≥ 0 (it may sit nearer the axis than the wall, not below it), and every beam
  at least its material's ρ I_p;
- m_c ≥ 0, one point mass at p;
- J ⪰ 0, a lumped inertia without mass at the target centre of mass.

With m0, c0 the bare body's mass and centre of mass, I0(c) its inertia about c; m, c, I the
target's; L = Σ L_e and c_L the beams' length and length centroid, Δm = m − m0:

    mass              m0 + μ L + m_c = m
    centre of mass    p = c_L + (m / m_c) u,   u = c − (m0 c0 + Δm c_L) / m
    inertia about c   I0(c) + μ S(c) + m_c (|d|² 1 − d dᵀ) + j P + J = I,   d = p − c,

S(c) the inertia about c of a unit μ, P = Σ L_e a_e a_eᵀ (a_e the beam axes).  For a given
m_c (which fixes μ and p) let G(m_c) = I − I0(c) − μ S(c) − m_c (|d|² 1 − d dᵀ): the target
is reached iff G − j P = J ⪰ 0 for an admissible j.  P ⪰ 0, so the lowest j is the most
permissive, and the target is reachable iff φ(m_c) = λ_min(G(m_c) − j_min P) ≥ 0 for some
m_c in (0, Δm].  φ is concave: with e = c_L − c, d = e + (m/m_c) u, and ⟨x, y⟩ = x·y 1 − x yᵀ,
the point mass's inertia m_c ⟨e, e⟩ + m (⟨e, u⟩ + ⟨u, e⟩) + (m²/m_c) ⟨u, u⟩ is convex in m_c
(⟨u, u⟩ ⪰ 0) and μ S(c), j_min P are affine in it, so one scalar search decides.  This
covers every correction made of a uniform μ ≥ 0, such a j, any number of point masses and
rigid items (mass ≥ 0, inertia ⪰ 0) anywhere and massless inertias ⪰ 0: one point mass at
the items' centre of mass has their mass and first moment and an inertia lower by their
inertia about that centre, ⪰ 0.

The choice keeps the simplest correction whenever it reaches the target (the paper's links,
whose principal axes are the link axes, get exactly it):

1. m_c: the point mass at the body's extreme point along u, p = c_L + r û, so m_c = m |u|/r
   (0 when u = 0), if φ(m_c) ≥ 0; else the m_c nearest it with φ ≥ 0 (more of the added
   mass concentrated in the point, which has less inertia than smeared).
2. j: the least-squares axial part j = ⟨G, P⟩_F / ⟨P, P⟩_F if G − j P ⪰ 0, else the largest
   j with G − j P ⪰ 0 (for a straight tube along a, j L = G_aa − g_aᵀ G_tt⁻¹ g_a, the Schur
   complement of the transverse block: products of inertia about the axis need it), never
   below j_min.
3. J = G − j P.

Why the axial part is distributed: a tube of the link's mass already has the axial inertia
m r² of its wall; when the target is below that (link 2 of the paper) j < 0.  Lumped at one
node, a negative inertia makes the mass matrix indefinite as soon as the mesh is fine; spread
along the axis it only lowers the polar inertia per length, which stays positive.

When no admissible correction reaches the target (the link lighter than the beams, an
inertia below what the tube, or the tube and the mass it must carry, already has): mass and
centre of mass first, then the closest inertia in the Frobenius norm, min over (m_c, j) of
‖(G − j P)₋‖_F (X₋ the negative part of X, the distance of X to the cone ⪰ 0, convex here);
J = (G − j P)₊, the tuned body keeps −(G − j P)₋ ⪰ 0 more inertia than the link, and a
`FlexmmWarning` names the link, the residual, its worst axis and what to change.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from flexmm.errors import FlexmmWarning, ModelError
from flexmm.fem.beam import Beam
from flexmm.fem.body import FEBody
from flexmm.fem.lumped import LumpedMass, lumped_mass_matrix
from flexmm.fem.mass_properties import MassProperties
from flexmm.fem.rigid_body import unskew

__all__ = ["MassTuningReport", "NonstructuralParts", "TunedBody", "tune_mass_properties"]

# Eigenvalues of G − j P above −_PSD_TOL ‖I‖_F count as ≥ 0 (round-off of the assembly);
# an inertia residual above _REACHED ‖I‖_F is a target out of reach, and warned about.
_PSD_TOL = 1e-13
_REACHED = 1e-12


@dataclass(frozen=True, eq=False)
class MassTuningReport:
    """What `tune_mass_properties` added, and how close the result is to the target.

    Attributes:
        target: the requested mass properties (body frame).
        initial: the body's before tuning.
        final: the tuned body's (from its assembled mass matrix).
        nonstructural_mass_per_length: μ ≥ 0 added to every beam, kg/m.
        nonstructural_polar_inertia_per_length: j added to every beam, kg·m²/m; negative
            only down to where the nonstructural mass has no polar inertia left.
        com_correction_mass: point mass taken out of the nonstructural mass, kg (0: none),
            to move the centre of mass or to concentrate the added mass where smeared it
            would exceed the link's inertia.
        com_correction_position: where it sits, body frame, m (``None``: none).
        lumped_inertia: inertia correction ⪰ 0 about the target centre of mass, kg·m².
        lumped_inertia_position: the target centre of mass, m.
        negative_corrections: one sentence per negative correction (a negative polar
            inertia per length); each stays within the admissible (physical) range.
        mass_residual: |m − m_target| / m_target.
        com_residual: |c − c_target|, m.
        inertia_residual: ‖I − I_target‖_F / ‖I_target‖_F, about the centre of mass.
        warning: the `FlexmmWarning` issued when no admissible correction reaches the
            target (the residual, its worst axis, what to change), ``None`` when reached.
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
    warning: str | None = None

    @property
    def is_physical(self) -> bool:
        """True when no correction is negative."""
        return not self.negative_corrections

    @property
    def reached(self) -> bool:
        """True when the tuned body has the target's mass, centre of mass and inertia."""
        return self.warning is None

    @property
    def inertia_error(self) -> np.ndarray:
        """I − I_target about the centre of mass, kg·m² (⪰ 0 when out of reach)."""
        return self.final.inertia - self.target.inertia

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
        if self.warning is not None:
            lines.append(f"TARGET NOT REACHED: {self.warning}")
        return "\n".join(lines)


@dataclass(frozen=True, eq=False)
class TunedBody:
    """A new body with tuned mass properties, and the report of what was done."""

    body: FEBody
    report: MassTuningReport


@dataclass(frozen=True, eq=False)
class NonstructuralParts:
    """What a tuning added to a body: μ and j on every beam, and its lumped items.

    Carried over to another body on the same nodes (the same link with another tube), it
    keeps the link's nonstructural part (motors, cables, bolts: the link's mass minus its
    tube) while the tube changes. μ stays smeared like the material (its rotary inertia
    follows the new section, μ I/A), but its polar inertia per length stays the part's own,
    μ r₀² + j (r₀² = I_p/A of the tuned tube): on a tube of I_p/A = r² the beams get
    j(r²) = j + μ (r₀² − r²) (`polar_inertia_on`), so a thinner tube cannot leave the part a
    negative polar inertia.

    Attributes:
        mass_per_length: μ, kg/m; polar_inertia_per_length: j on the tuned tube, kg·m²/m.
        polar_radius_squared: r₀², the tuned tube's I_p/A, m².
        lumped_masses: the items the tuning lumped at nodes.
    """

    mass_per_length: float
    polar_inertia_per_length: float
    polar_radius_squared: float
    lumped_masses: tuple[LumpedMass, ...]

    @classmethod
    def of(cls, tuned: TunedBody, bare: FEBody) -> NonstructuralParts:
        """The parts `tune_mass_properties` added to ``bare`` (a tube: one section) to make
        ``tuned``."""
        report = tuned.report
        return cls(
            report.nonstructural_mass_per_length,
            report.nonstructural_polar_inertia_per_length,
            float(bare.beam_geometry.properties.polar_radius_squared[0]),
            tuned.body.lumped_masses[len(bare.lumped_masses) :],
        )

    def polar_inertia_on(self, polar_radius_squared: Any) -> Any:
        """j on beams of I_p/A = ``polar_radius_squared`` (m²; plain arithmetic, so a complex
        value carries a complex-step derivative, `flexmm.fem.tangent`)."""
        return self.polar_inertia_per_length + self.mass_per_length * (
            self.polar_radius_squared - polar_radius_squared
        )

    def attach(self, body: FEBody) -> FEBody:
        """``body`` carrying these parts (its nodes must have the labels of the tuned one)."""
        polar = iter(self.polar_inertia_on(body.beam_geometry.properties.polar_radius_squared))
        elements = tuple(
            replace(
                element,
                nonstructural_mass_per_length=element.nonstructural_mass_per_length
                + self.mass_per_length,
                nonstructural_polar_inertia_per_length=element.nonstructural_polar_inertia_per_length
                + float(next(polar)),
            )
            if isinstance(element, Beam)
            else element
            for element in body.elements
        )
        return body.with_items(
            elements=elements, lumped_masses=(*body.lumped_masses, *self.lumped_masses)
        )


@dataclass(frozen=True, eq=False)
class _Beams:
    """What the beams of a body offer the tuning."""

    total_length: float
    length_centroid: np.ndarray
    axial_pattern: np.ndarray  # P = Σ L_e a_e a_eᵀ, m
    radius_squared: float  # min_e (I_p/A)_e, m²: j ≥ −μ × this
    straight_axis: np.ndarray | None  # the common axis of the beams, if they have one


def tune_mass_properties(
    body: FEBody, target: MassProperties, name: str | None = None
) -> TunedBody:
    """A copy of ``body`` whose mass, centre of mass and inertia equal ``target``'s.

    ``name`` names the tuned body (default: the body's name + " (mass-tuned)") and the link
    in the warning.  See the module docstring for the corrections and how they are chosen.
    Raises `ModelError` if the body has no beams to carry the nonstructural mass; issues a
    `FlexmmWarning` (and tunes to the closest reachable target) when no admissible
    correction reaches the target.
    """
    if not isinstance(target, MassProperties):
        raise ModelError(f"target must be MassProperties, got {type(target).__name__}")
    geometry = body.beam_geometry
    if geometry.lengths.size == 0:
        raise ModelError(f"mass tuning of {body.name!r} needs beams to carry nonstructural mass")
    initial = body.mass_properties()
    beams = _beams_of(body)
    scale = max(float(np.linalg.norm(target.inertia)), 1e-300)
    size = max(float(np.ptp(body.node_positions, axis=0).max()), 1e-300)
    added_mass = target.mass - initial.mass
    budget = added_mass if added_mass > 1e-12 * target.mass else 0.0

    # Mass and centre of mass: the family p(m_c) of the module docstring.
    if budget > 0.0:
        com_if_smeared = (
            initial.mass * initial.center_of_mass + budget * beams.length_centroid
        ) / target.mass
    else:
        com_if_smeared = initial.center_of_mass
    offset = target.center_of_mass - com_if_smeared
    shift = bool(np.linalg.norm(offset) > 1e-12 * size)
    if not shift:
        offset = np.zeros(3)
    com_reached = budget > 0.0 or not shift
    # The simplest choice: the point mass at the body's extreme point along u.
    preferred, extreme = 0.0, None
    if budget > 0.0 and shift:
        direction = offset / np.linalg.norm(offset)
        reach = float(((body.node_positions - beams.length_centroid) @ direction).max())
        preferred = budget
        if reach > 1e-9 * size and target.mass * float(np.linalg.norm(offset)) / reach <= budget:
            preferred = target.mass * float(np.linalg.norm(offset)) / reach
            extreme = beams.length_centroid + reach * direction
    reference = target.center_of_mass if com_reached else initial.center_of_mass

    def point(com_mass: float) -> np.ndarray:
        if com_mass == preferred and extreme is not None:
            return extreme
        return beams.length_centroid + (target.mass / com_mass) * offset

    def with_mass(com_mass: float) -> tuple[float, list[LumpedMass], np.ndarray]:
        """μ, the lumped masses and G = I − I_body(c) for a point mass m_c."""
        mass_per_length = (budget - com_mass) / beams.total_length
        lumps = list(body.lumped_masses)
        if com_mass:
            lumps.append(_lump_at(body, point(com_mass), com_mass, np.zeros((3, 3))))
        massive = body.with_items(
            elements=_add_to_beams(body, mass_per_length, 0.0), lumped_masses=lumps
        )
        gap = target.inertia - massive.mass_properties().inertia_about(reference)
        return mass_per_length, lumps, gap

    nonstructural_mass, lumps, gap = with_mass(preferred)
    floor = -nonstructural_mass * beams.radius_squared
    if budget > 0.0 and _min_eig(gap - floor * beams.axial_pattern) < -_PSD_TOL * scale:
        com_mass = _search_com_mass(body, beams, target, budget, offset, preferred, scale)
        if com_mass != preferred:
            nonstructural_mass, lumps, gap = with_mass(com_mass)
            floor = -nonstructural_mass * beams.radius_squared
    else:
        com_mass = preferred
    com_position = point(com_mass) if com_mass else None

    polar_inertia = _axial_part(gap, beams.axial_pattern, floor, scale)
    lumped_inertia = gap - polar_inertia * beams.axial_pattern
    lumped_inertia = 0.5 * (lumped_inertia + lumped_inertia.T)
    # J = (G − j P)₊, built from its eigenvalues ≥ 0 (the negative part, round-off when the
    # target is reached, is what the tuned body keeps in excess of the link).
    moments, vectors = np.linalg.eigh(lumped_inertia)
    excess = float(np.linalg.norm(np.minimum(moments, 0.0)))
    if moments[0] < -_PSD_TOL * scale:
        lumped_inertia = (vectors * np.maximum(moments, 0.0)) @ vectors.T
    elif moments[0] < 0.0:  # round-off: lift the negative direction only
        negative = moments < 0.0
        lumped_inertia = (
            lumped_inertia - (vectors[:, negative] * moments[negative]) @ vectors[:, negative].T
        )
    lumped_inertia = 0.5 * (lumped_inertia + lumped_inertia.T)
    if np.abs(lumped_inertia).max() > 1e-14 * max(np.abs(target.inertia).max(), 1e-300):
        lumps.append(_lump_at(body, target.center_of_mass, 0.0, lumped_inertia))
    else:
        lumped_inertia = np.zeros((3, 3))
    tuned = body.with_items(
        elements=_add_to_beams(body, nonstructural_mass, polar_inertia),
        lumped_masses=lumps,
        name=name or f"{body.name} (mass-tuned)",
    )
    final = tuned.mass_properties()
    reached = added_mass >= -1e-12 * target.mass and com_reached and excess <= _REACHED * scale
    message = None
    if not reached:
        message = _out_of_reach(
            name or body.name,
            body,
            beams,
            initial,
            target,
            final,
            added_mass,
            com_reached,
            com_mass,
            com_position,
            reference,
        )
        warnings.warn(message, FlexmmWarning, stacklevel=2)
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
            nonstructural_mass, polar_inertia, beams.radius_squared
        ),
        mass_residual=abs(final.mass - target.mass) / target.mass,
        com_residual=float(np.linalg.norm(final.center_of_mass - target.center_of_mass)),
        inertia_residual=float(np.linalg.norm(final.inertia - target.inertia) / scale),
        warning=message,
    )
    return TunedBody(tuned, report)


def _beams_of(body: FEBody) -> _Beams:
    geometry = body.beam_geometry
    lengths = geometry.lengths
    total_length = float(lengths.sum())
    midpoints = 0.5 * (
        body.node_positions[geometry.node_indices[:, 0]]
        + body.node_positions[geometry.node_indices[:, 1]]
    )
    axes = geometry.rotations[:, 0, :]
    straight = np.abs(axes @ axes[0]).min() > 1.0 - 1e-9
    return _Beams(
        total_length=total_length,
        length_centroid=lengths @ midpoints / total_length,
        axial_pattern=np.einsum("e,ei,ej->ij", lengths, axes, axes),
        radius_squared=float(geometry.properties.polar_radius_squared.min()),
        straight_axis=axes[0] if straight else None,
    )


def _min_eig(matrix: np.ndarray) -> float:
    return float(np.linalg.eigvalsh(0.5 * (matrix + matrix.T))[0])


def _negative_part_norm(matrix: np.ndarray) -> float:
    moments = np.linalg.eigvalsh(0.5 * (matrix + matrix.T))
    return float(np.linalg.norm(np.minimum(moments, 0.0)))


def _rigid_mass(body: FEBody) -> np.ndarray:
    modes = body.rigid_body_modes()
    rigid = modes.T @ (body.mass_matrix() @ modes)
    return 0.5 * (rigid + rigid.T)


def _inertia_about(rigid: np.ndarray, point: np.ndarray) -> np.ndarray:
    """Inertia about ``point`` of the distribution whose 6x6 rigid mass about the origin is
    ``rigid`` (linear in it, so it holds for parts without mass): the second moment about
    the origin S_o = ½ tr(I_o) 1 − I_o moved to the point, S = S_o − h pᵀ − p hᵀ + m p pᵀ
    (h the first moment), and I = tr(S) 1 − S."""
    mass = float(np.trace(rigid[:3, :3]) / 3.0)
    first = unskew(rigid[3:, :3])
    inertia = rigid[3:, 3:]
    second = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    second = second - np.outer(first, point) - np.outer(point, first)
    second = second + mass * np.outer(point, point)
    return np.trace(second) * np.eye(3) - second


def _search_com_mass(
    body: FEBody,
    beams: _Beams,
    target: MassProperties,
    budget: float,
    offset: np.ndarray,
    preferred: float,
    scale: float,
) -> float:
    """The point mass m_c in (0, Δm] nearest ``preferred`` with φ(m_c) ≥ 0, or, when none,
    the one of least ‖(G − j_min P)₋‖_F (module docstring)."""
    base = _rigid_mass(body)
    unit = _rigid_mass(body.with_items(elements=_add_to_beams(body, 1.0, 0.0))) - base
    shift = bool(np.any(offset))

    def floor_gap(com_mass: float) -> np.ndarray:
        mass_per_length = (budget - com_mass) / beams.total_length
        rigid = base + mass_per_length * unit
        if com_mass > 0.0:
            where = beams.length_centroid + (target.mass / com_mass) * offset
            rigid = rigid + lumped_mass_matrix(com_mass, np.zeros((3, 3)), where)
        gap = target.inertia - _inertia_about(rigid, target.center_of_mass)
        return gap + mass_per_length * beams.radius_squared * beams.axial_pattern

    def margin(com_mass: float) -> float:
        return _min_eig(floor_gap(com_mass))

    def distance(com_mass: float) -> float:
        return _negative_part_norm(floor_gap(com_mass))

    low = 1e-9 * budget if shift else 0.0
    best = _best_of(lambda x: -margin(x), low, budget)
    if margin(best) >= -_PSD_TOL * scale:
        if margin(best) < 0.0:
            return best
        return _nearest(lambda x: margin(x) >= 0.0, preferred, best)
    return _best_of(distance, low, budget)


def _best_of(function: Callable[[float], float], low: float, high: float) -> float:
    """Minimiser of a convex ``function`` on [low, high] (bounded Brent, ends included)."""
    from scipy.optimize import minimize_scalar  # (scipy.optimize, 17 MB resident: only where used)

    result = minimize_scalar(
        function, bounds=(low, high), method="bounded", options={"xatol": 1e-12 * high}
    )
    candidates = [float(result.x), low, high]
    return min(candidates, key=function)


def _nearest(accept: Callable[[float], bool], start: float, good: float) -> float:
    """The point nearest ``start`` on the segment to ``good`` (accepted) that ``accept``
    takes, by bisection: the accepted set is an interval (convex function's sublevel set)."""
    if accept(start):
        return start
    bad = start
    for _ in range(200):
        middle = 0.5 * (bad + good)
        if middle in (bad, good):
            break
        if accept(middle):
            good = middle
        else:
            bad = middle
    return good


def _axial_part(gap: np.ndarray, pattern: np.ndarray, floor: float, scale: float) -> float:
    """j: least squares if G − j P ⪰ 0 (and j ≥ j_min), else the largest such j, else (out of
    reach) the largest j of least ‖(G − j P)₋‖_F (module docstring)."""
    least_squares = float(np.sum(gap * pattern) / np.sum(pattern**2))
    if least_squares >= floor and _min_eig(gap - least_squares * pattern) >= -_PSD_TOL * scale:
        return least_squares
    top = max(least_squares, floor)
    at_floor = _min_eig(gap - floor * pattern)
    if at_floor >= -_PSD_TOL * scale:
        if at_floor < 0.0:
            return floor
        return _nearest(lambda j: _min_eig(gap - j * pattern) >= 0.0, top, floor)
    # Out of reach: ‖(G − j P)₋‖_F grows with j; of its minimisers (often a range, when the
    # residual is across the axis) the one nearest the least-squares j.
    level = _negative_part_norm(gap - floor * pattern) * (1.0 + 1e-12) + 1e-14 * scale
    polar = _nearest(lambda j: _negative_part_norm(gap - j * pattern) <= level, top, floor)
    return floor if polar - floor <= 1e-9 * (top - floor) else polar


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
    mass_per_length: float, polar_per_length: float, radius_squared: float
) -> tuple[str, ...]:
    if polar_per_length >= 0.0:
        return ()
    kept = mass_per_length * radius_squared + polar_per_length
    return (
        f"polar inertia per length {polar_per_length:.6g} kg·m²/m < 0: the target axial "
        "inertia is below that of the beams carrying the target mass (m r² of the wall); "
        f"the nonstructural mass keeps a polar inertia of {max(kept, 0.0):.6g} kg·m²/m >= 0 "
        "(it sits nearer the axis than the wall)",
    )


# --- the warning --------------------------------------------------------------------------


def _describe_beams(body: FEBody, beams: _Beams, mass: float) -> str:
    """'the tube (OD 80 mm, wall 4 mm, aluminium 2700 kg/m³, 316 mm, 0.815 kg)' or alike."""
    items = [e for e in body.elements if isinstance(e, Beam)]
    sections = {id(b.section): b.section for b in items}
    materials = {id(b.material): b.material for b in items}
    length = f"{beams.total_length * 1e3:.4g} mm long, {mass:.4g} kg"
    if len(sections) != 1 or len(materials) != 1:
        return f"the {len(items)} beams ({length})"
    section, material = items[0].section, items[0].material
    ratio = section.polar_second_moment / section.area  # I_p / A
    if section.name.startswith("circular tube"):
        # I_p/A = (D² + d²)/8, A = π (D² − d²)/4
        outer = np.sqrt(4.0 * ratio + 2.0 * section.area / np.pi)
        inner = np.sqrt(max(4.0 * ratio - 2.0 * section.area / np.pi, 0.0))
        shape = f"tube of OD {outer * 1e3:.4g} mm, wall {(outer - inner) * 5e2:.4g} mm"
    elif section.name.startswith("thin-walled tube"):
        # I_p/A = r², A = 2π r t
        radius = np.sqrt(ratio)
        wall = section.area / (2.0 * np.pi * radius)
        shape = f"tube of OD {(2.0 * radius + wall) * 1e3:.4g} mm, wall {wall * 1e3:.4g} mm"
    else:
        shape = f"beam of section {section.name or 'without a name'}"
    stuff = f"{material.name + ', ' if material.name else ''}{material.density:g} kg/m³"
    return f"the {shape} ({stuff}, {length})"


def _axis_text(vector: np.ndarray, digits: int = 3) -> str:
    return "(" + ", ".join(f"{v:+.{digits}f}" for v in vector) + ")"


def _out_of_reach(
    label: str,
    body: FEBody,
    beams: _Beams,
    initial: MassProperties,
    target: MassProperties,
    final: MassProperties,
    added_mass: float,
    com_reached: bool,
    com_mass: float,
    com_position: np.ndarray | None,
    reference: np.ndarray,
) -> str:
    """The warning: the link, what is left, its worst axis, and what to change."""
    tube = _describe_beams(body, beams, initial.mass)
    parts = [
        f"mass tuning of {label!r}: no physical correction (masses >= 0, inertias "
        "positive semidefinite) reaches the link's mass properties"
    ]
    advice = "use a thinner or smaller tube, or a lower density"
    if added_mass < -1e-12 * target.mass:
        parts.append(
            f"{tube} weighs {initial.mass:.4g} kg, more than the link's {target.mass:.4g} kg "
            f"(mass residual {abs(final.mass - target.mass) / target.mass:.2e}): {advice}"
        )
        tube, advice = "the tube", ""
    if not com_reached:
        distance = float(np.linalg.norm(final.center_of_mass - target.center_of_mass))
        parts.append(
            f"its centre of mass stays {distance * 1e3:.4g} mm from the link's, with no mass "
            "left to move it"
        )
    error = final.inertia - target.inertia
    norm = float(np.linalg.norm(error))
    scale = max(float(np.linalg.norm(target.inertia)), 1e-300)
    if norm <= _REACHED * scale:
        return "; ".join(parts)
    moments, vectors = np.linalg.eigh(0.5 * (error + error.T))
    worst = int(np.argmax(np.abs(moments)))
    axis = vectors[:, worst] * np.sign(vectors[np.argmax(np.abs(vectors[:, worst])), worst])
    fe, link = float(axis @ final.inertia @ axis), float(axis @ target.inertia @ axis)
    along = beams.straight_axis is not None and abs(axis @ beams.straight_axis) > np.cos(
        np.radians(5.0)
    )
    parts.append(
        "the closest (least squares, Frobenius norm) leaves an inertia residual "
        f"‖I_FE − I_link‖_F = {norm:.4g} kg·m², {norm / scale:.2e} of ‖I_link‖_F, worst "
        f"about the axis {_axis_text(axis)}{', the tube axis,' if along else ''} through the "
        f"centre of mass: {fe:.4g} kg·m² in the FE link, {link:.4g} kg·m² in the link"
    )
    alone = float(axis @ initial.inertia_about(reference) @ axis)
    if alone > link:
        what = "an axial inertia" if along else "an inertia"
        parts.append(
            f"{tube} alone already has {what} of {alone:.4g} kg·m² about it, above the link's "
            f"{link:.4g} kg·m²" + (f": {advice}" if advice else "")
        )
    else:
        where = ""
        if com_position is not None:
            share = "all" if com_mass >= added_mass * (1.0 - 1e-9) else f"{com_mass:.4g} kg"
            where = f", {share} of it at {_axis_text(com_position * 1e3, 1)} mm"
        parts.append(
            f"{tube} alone has {alone:.4g} kg·m² about it, but with the {added_mass:.4g} kg "
            f"the link adds, placed to give the link's centre of mass{where}, no less than "
            f"{fe:.4g} kg·m²: a lighter tube, or one running nearer the link's centre of mass, "
            "leaves less mass to add away from it"
        )
    return "; ".join(parts)

"""3D Timoshenko beam element: stiffness, consistent mass, geometric stiffness, line loads.

Two nodes, six DOFs each (``ux, uy, uz, rx, ry, rz``).  The element frame has x from node a
to node b, y along the reference vector's part normal to x, z = x × y.  Element-frame matrices
follow Przemieniecki, "Theory of Matrix Structural Analysis", McGraw-Hill 1968: the stiffness
of ch. 5 with the shear parameters Φ_y = 12 E I_z/(κ_y G A L²) (bending in the x-y plane) and
Φ_z = 12 E I_y/(κ_z G A L²) (x-z plane); the consistent mass of ch. 11 with shear deformation,
rotary and torsional inertia (the same Φ-dependent terms follow from the interdependent
interpolation of Friedman & Kosmatka, Comput. Struct. 47 (1993) 473-481, which reproduces
rigid motions exactly); the geometric stiffness of ch. 15 for an axial force N (positive in
tension): cubic Euler-Bernoulli shape functions plus the torsional term N I_p/(A L).  Φ = 0
(``shear=False``) is the exact Euler-Bernoulli beam.

Body-frame matrices are Tᵀ K T with T = diag(λ, λ, λ, λ), λ the rows of the element axes in
the body frame.  All functions are vectorised over elements (leading axis) because bodies of
thousands of elements are assembled in one shot.
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from flexmm.errors import ModelError
from flexmm.fem.dofs import DOF_NAMES, DOFS_PER_NODE
from flexmm.fem.material import Material
from flexmm.fem.section import Section
from flexmm.fem.validation import require_finite, require_finite_vector

__all__ = [
    "Beam",
    "BeamFrame",
    "BeamProperties",
    "beam_axial_forces",
    "beam_frames",
    "beam_geometric_stiffness",
    "beam_properties",
    "consistent_line_load",
    "local_to_body",
    "properties_from_values",
    "timoshenko_mass",
    "timoshenko_stiffness",
]

# DOF positions inside the 12-vector (node a: 0..5, node b: 6..11) of each decoupled action.
_AXIAL = np.array([0, 6])
_TORSION = np.array([3, 9])
_BENDING_XY = np.array([1, 5, 7, 11])  # v_a, θz_a, v_b, θz_b
_BENDING_XZ = np.array([2, 4, 8, 10])  # w_a, θy_a, w_b, θy_b
# θy = −dw/dx, so x-z plane matrices are the x-y ones with the rotation signs flipped.
_XZ_SIGNS = np.array([1.0, -1.0, 1.0, -1.0])
# Candidate default reference vectors for local y, in order of preference on ties.
_DEFAULT_REFERENCES = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])


@dataclass(frozen=True, eq=False)
class BeamFrame:
    """Geometry of one beam: ``length`` (m) and ``rotation`` (3x3, rows = local x, y, z axes
    expressed in the body frame, so u_local = rotation @ u_body)."""

    length: float
    rotation: np.ndarray


@dataclass(frozen=True, eq=False)
class BeamProperties:
    """Per-length properties of a set of beams, arrays of shape ``(n,)``, SI units.

    Attributes:
        axial_rigidity: E A, N.
        torsional_rigidity: G J, N·m².
        bending_rigidity_y: E I_y, N·m² (x-z plane bending).
        bending_rigidity_z: E I_z, N·m² (x-y plane bending).
        shear_rigidity_y: κ_y G A, N (``inf`` when shear is neglected).
        shear_rigidity_z: κ_z G A, N.
        mass_per_length: ρ A + μ, kg/m (μ the nonstructural mass).
        rotary_inertia_y: (ρ + μ/A) I_y, kg·m (rotary inertia per length about local y).
        rotary_inertia_z: (ρ + μ/A) I_z, kg·m.
        polar_inertia: (ρ + μ/A) I_p + j_ns, kg·m (torsional inertia per length).
        polar_radius_squared: I_p / A, m² (torsional term of the geometric stiffness).
    """

    axial_rigidity: np.ndarray
    torsional_rigidity: np.ndarray
    bending_rigidity_y: np.ndarray
    bending_rigidity_z: np.ndarray
    shear_rigidity_y: np.ndarray
    shear_rigidity_z: np.ndarray
    mass_per_length: np.ndarray
    rotary_inertia_y: np.ndarray
    rotary_inertia_z: np.ndarray
    polar_inertia: np.ndarray
    polar_radius_squared: np.ndarray

    def shear_parameters(self, length: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """(Φ_y, Φ_z) = (12 E I_z/(κ_y G A L²), 12 E I_y/(κ_z G A L²)) for element lengths."""
        length_sq = np.asarray(length, dtype=float) ** 2
        phi_y = 12.0 * self.bending_rigidity_z / (self.shear_rigidity_y * length_sq)
        phi_z = 12.0 * self.bending_rigidity_y / (self.shear_rigidity_z * length_sq)
        return phi_y, phi_z

    def stiffness(self, length: ArrayLike) -> np.ndarray:
        """Element-frame stiffness matrices ``(n, 12, 12)``, N/m, N, N·m."""
        phi_y, phi_z = self.shear_parameters(length)
        return timoshenko_stiffness(
            length,
            self.axial_rigidity,
            self.torsional_rigidity,
            self.bending_rigidity_y,
            self.bending_rigidity_z,
            phi_y,
            phi_z,
        )

    def mass(self, length: ArrayLike) -> np.ndarray:
        """Element-frame consistent mass matrices ``(n, 12, 12)``, kg, kg·m, kg·m²."""
        phi_y, phi_z = self.shear_parameters(length)
        return timoshenko_mass(
            length,
            self.mass_per_length,
            self.rotary_inertia_y,
            self.rotary_inertia_z,
            self.polar_inertia,
            phi_y,
            phi_z,
        )

    def geometric_stiffness(self, length: ArrayLike, axial_force: ArrayLike) -> np.ndarray:
        """Element-frame geometric stiffness ``(n, 12, 12)`` for axial forces N (tension > 0)."""
        return beam_geometric_stiffness(length, axial_force, self.polar_radius_squared)


@dataclass(frozen=True)
class Beam:
    """3D Timoshenko beam between two nodes of an FE body.

    Attributes:
        nodes: labels of node a (start) and node b (end) in the body.
        section: cross-section in the element frame.
        material: elastic material.
        reference_y: vector (body frame) whose part normal to the axis gives local y;
            ``None`` picks the body axis least aligned with the beam (Y, then Z, then X).
        shear: ``False`` gives the exact Euler-Bernoulli element (Φ = 0).
        rotary_inertia: ``False`` drops the rotary inertia of bending (ρ I terms of the
            mass), the classical Euler-Bernoulli beam theory the textbook frequencies assume;
            the torsional inertia stays.
        nonstructural_mass_per_length: μ, kg/m, smeared over the section like the
            material (it adds μ/A times the section's second moments to the rotary and polar
            inertia), e.g. for a heavier tube wall, paint, cables bonded to the wall.
        nonstructural_polar_inertia_per_length: j_ns, kg·m²/m, added to the torsional
            inertia only (a mass distributed at another radius than the wall).  May be
            negative (mass-property tuning) while the total polar inertia stays positive.
    """

    dof_names: ClassVar[tuple[str, ...]] = DOF_NAMES
    dofs_per_node: ClassVar[int] = DOFS_PER_NODE

    nodes: tuple[Hashable, Hashable]
    section: Section
    material: Material
    reference_y: tuple[float, float, float] | None = None
    shear: bool = True
    rotary_inertia: bool = True
    nonstructural_mass_per_length: float = 0.0
    nonstructural_polar_inertia_per_length: float = 0.0

    def __post_init__(self) -> None:
        if not (isinstance(self.nodes, tuple | list) and len(self.nodes) == 2):
            raise ModelError(f"beam nodes must be two node labels, got {self.nodes!r}")
        object.__setattr__(self, "nodes", tuple(self.nodes))
        if self.nodes[0] == self.nodes[1]:
            raise ModelError(f"beam {self.nodes!r} connects node {self.nodes[0]!r} to itself")
        if not isinstance(self.section, Section):
            raise ModelError(f"beam {self.nodes!r} section must be a Section, got {self.section!r}")
        if not isinstance(self.material, Material):
            raise ModelError(
                f"beam {self.nodes!r} material must be a Material, got {self.material!r}"
            )
        if self.reference_y is not None:
            reference = require_finite_vector(
                self.reference_y, 3, f"beam {self.nodes!r} reference_y"
            )
            if np.linalg.norm(reference) == 0.0:
                raise ModelError(f"beam {self.nodes!r} reference_y must not be the zero vector")
            object.__setattr__(self, "reference_y", tuple(float(c) for c in reference))
        mu = require_finite(
            self.nonstructural_mass_per_length,
            f"beam {self.nodes!r} nonstructural_mass_per_length",
            "kg/m",
        )
        j_ns = require_finite(
            self.nonstructural_polar_inertia_per_length,
            f"beam {self.nodes!r} nonstructural_polar_inertia_per_length",
            "kg·m",
        )
        object.__setattr__(self, "nonstructural_mass_per_length", mu)
        object.__setattr__(self, "nonstructural_polar_inertia_per_length", j_ns)
        # Checked here from scalars: this runs once per element of meshes of 10⁴ beams.
        area = self.section.area
        smeared_density = self.material.density + mu / area
        if smeared_density * area <= 0.0:
            raise ModelError(
                f"beam {self.nodes!r}: mass per length ρA + μ = {smeared_density * area:g} kg/m "
                "must stay positive (nonstructural_mass_per_length too negative)"
            )
        polar = smeared_density * self.section.polar_second_moment + j_ns
        if polar <= 0.0:
            raise ModelError(
                f"beam {self.nodes!r}: polar inertia per length = {polar:g} kg·m "
                "must stay positive (nonstructural_polar_inertia_per_length too negative)"
            )

    def frame(self, start: ArrayLike, end: ArrayLike) -> BeamFrame:
        """Length and element axes for node positions ``start``, ``end`` (body frame, m)."""
        lengths, rotations = beam_frames(
            np.reshape(start, (1, 3)), np.reshape(end, (1, 3)), [self.reference_y], [self.nodes]
        )
        return BeamFrame(float(lengths[0]), rotations[0])

    def local_stiffness(self, length: float) -> np.ndarray:
        """12x12 stiffness in the element frame for a beam of ``length`` (m)."""
        return beam_properties([self]).stiffness(np.array([_length(length, self)]))[0]

    def local_mass(self, length: float) -> np.ndarray:
        """12x12 consistent mass in the element frame."""
        return beam_properties([self]).mass(np.array([_length(length, self)]))[0]

    def local_geometric_stiffness(self, length: float, axial_force: float) -> np.ndarray:
        """12x12 geometric stiffness in the element frame for axial force N (N, tension > 0)."""
        force = require_finite(axial_force, f"beam {self.nodes!r} axial force", "N")
        return beam_properties([self]).geometric_stiffness(
            np.array([_length(length, self)]), np.array([force])
        )[0]

    def stiffness(self, start: ArrayLike, end: ArrayLike) -> np.ndarray:
        """12x12 stiffness in the body frame, Tᵀ K_local T."""
        frame = self.frame(start, end)
        return local_to_body(self.local_stiffness(frame.length), frame.rotation)

    def mass(self, start: ArrayLike, end: ArrayLike) -> np.ndarray:
        """12x12 consistent mass in the body frame."""
        frame = self.frame(start, end)
        return local_to_body(self.local_mass(frame.length), frame.rotation)

    def geometric_stiffness(
        self, start: ArrayLike, end: ArrayLike, axial_force: float
    ) -> np.ndarray:
        """12x12 geometric stiffness in the body frame."""
        frame = self.frame(start, end)
        return local_to_body(
            self.local_geometric_stiffness(frame.length, axial_force), frame.rotation
        )


def beam_properties(beams: Sequence[Beam]) -> BeamProperties:
    """Gather the per-length properties of ``beams`` into arrays (see `BeamProperties`)."""
    sections = [beam.section for beam in beams]
    materials = [beam.material for beam in beams]
    return properties_from_values(
        young=np.array([m.youngs_modulus for m in materials]),
        shear_modulus=np.array([m.shear_modulus for m in materials]),
        density=np.array([m.density for m in materials]),
        area=np.array([s.area for s in sections]),
        second_moment_y=np.array([s.second_moment_y for s in sections]),
        second_moment_z=np.array([s.second_moment_z for s in sections]),
        torsion_constant=np.array([s.torsion_constant for s in sections]),
        polar_moment=np.array([s.polar_second_moment for s in sections]),
        kappa_y=np.array([_shear_coefficient(b, b.section.shear_coefficient_y) for b in beams]),
        kappa_z=np.array([_shear_coefficient(b, b.section.shear_coefficient_z) for b in beams]),
        beams=beams,
    )


def properties_from_values(
    *,
    young: np.ndarray,
    shear_modulus: np.ndarray,
    density: np.ndarray,
    area: np.ndarray,
    second_moment_y: np.ndarray,
    second_moment_z: np.ndarray,
    torsion_constant: np.ndarray,
    polar_moment: np.ndarray,
    kappa_y: np.ndarray,
    kappa_z: np.ndarray,
    beams: Sequence[Beam],
    nonstructural_polar: Any = None,
) -> BeamProperties:
    """`BeamProperties` from material and section values, one per beam (SI), with the
    beams' own nonstructural mass and rotary-inertia flags. Plain arithmetic: complex
    values give the complex-step derivatives of the properties (`flexmm.fem.tangent`);
    κ = 0 flags a shear-rigid plane; ``nonstructural_polar``: j of every beam instead of the
    beams' own (e.g. one that follows the section, `flexmm.fem.tuning.NonstructuralParts`)."""
    mu = np.array([b.nonstructural_mass_per_length for b in beams], dtype=float)
    j_ns = np.array([b.nonstructural_polar_inertia_per_length for b in beams], dtype=float)
    if nonstructural_polar is not None:
        j_ns = nonstructural_polar
    # NSM smeared like the material: density effectively raised by μ/A over the section.
    smeared_density = density + mu / area
    rotary_density = smeared_density * np.array([b.rotary_inertia for b in beams], dtype=float)
    with np.errstate(divide="ignore"):
        shear_y = np.where(np.real(kappa_y) > 0.0, kappa_y * shear_modulus * area, np.inf)
        shear_z = np.where(np.real(kappa_z) > 0.0, kappa_z * shear_modulus * area, np.inf)
    return BeamProperties(
        axial_rigidity=young * area,
        torsional_rigidity=shear_modulus * torsion_constant,
        bending_rigidity_y=young * second_moment_y,
        bending_rigidity_z=young * second_moment_z,
        shear_rigidity_y=shear_y,
        shear_rigidity_z=shear_z,
        mass_per_length=smeared_density * area,
        rotary_inertia_y=rotary_density * second_moment_y,
        rotary_inertia_z=rotary_density * second_moment_z,
        polar_inertia=smeared_density * polar_moment + j_ns,
        polar_radius_squared=polar_moment / area,
    )


def timoshenko_stiffness(
    length: ArrayLike,
    axial_rigidity: ArrayLike,
    torsional_rigidity: ArrayLike,
    bending_rigidity_y: ArrayLike,
    bending_rigidity_z: ArrayLike,
    shear_parameter_y: ArrayLike,
    shear_parameter_z: ArrayLike,
) -> np.ndarray:
    """Element-frame Timoshenko stiffness, Przemieniecki (1968) ch. 5, ``(n, 12, 12)``.

    x-y plane block on (v_a, θz_a, v_b, θz_b), with Φ = Φ_y:
    E I_z/((1 + Φ) L³) [[12, 6L, −12, 6L], [6L, (4+Φ)L², −6L, (2−Φ)L²], ...];
    axial E A/L [[1, −1], [−1, 1]], torsion G J/L [[1, −1], [−1, 1]].
    """
    length = np.atleast_1d(np.asarray(length, dtype=float))
    n = length.shape[0]
    out = np.zeros(
        (n, 12, 12),
        dtype=_dtype(
            axial_rigidity,
            torsional_rigidity,
            bending_rigidity_y,
            bending_rigidity_z,
            shear_parameter_y,
            shear_parameter_z,
        ),
    )
    bar = np.array([[1.0, -1.0], [-1.0, 1.0]])
    _place(out, _AXIAL, (np.asarray(axial_rigidity) / length)[:, None, None] * bar)
    _place(out, _TORSION, (np.asarray(torsional_rigidity) / length)[:, None, None] * bar)
    _place(out, _BENDING_XY, _bending_stiffness(length, bending_rigidity_z, shear_parameter_y))
    _place(
        out,
        _BENDING_XZ,
        _flip_xz(_bending_stiffness(length, bending_rigidity_y, shear_parameter_z)),
    )
    return out


def timoshenko_mass(
    length: ArrayLike,
    mass_per_length: ArrayLike,
    rotary_inertia_y: ArrayLike,
    rotary_inertia_z: ArrayLike,
    polar_inertia: ArrayLike,
    shear_parameter_y: ArrayLike,
    shear_parameter_z: ArrayLike,
) -> np.ndarray:
    """Element-frame consistent mass with rotary and torsional inertia, ``(n, 12, 12)``.

    Przemieniecki (1968) ch. 11: translational part m L/(1+Φ)² [[13/35 + 7Φ/10
    + Φ²/3, ...]], rotary part ρI/((1+Φ)² L) [[6/5, (1/10 − Φ/2) L, ...]]; axial and torsional
    m L/6 [[2, 1], [1, 2]] and ρ I_p L/6 [[2, 1], [1, 2]].
    """
    length = np.atleast_1d(np.asarray(length, dtype=float))
    n = length.shape[0]
    mass_per_length = np.asarray(mass_per_length)
    kinds = (mass_per_length, rotary_inertia_y, rotary_inertia_z, polar_inertia)
    out = np.zeros((n, 12, 12), dtype=_dtype(*kinds, shear_parameter_y, shear_parameter_z))
    bar = np.array([[2.0, 1.0], [1.0, 2.0]]) / 6.0
    _place(out, _AXIAL, (mass_per_length * length)[:, None, None] * bar)
    _place(out, _TORSION, (np.asarray(polar_inertia) * length)[:, None, None] * bar)
    _place(
        out,
        _BENDING_XY,
        _bending_mass(length, mass_per_length, rotary_inertia_z, shear_parameter_y),
    )
    _place(
        out,
        _BENDING_XZ,
        _flip_xz(_bending_mass(length, mass_per_length, rotary_inertia_y, shear_parameter_z)),
    )
    return out


def beam_geometric_stiffness(
    length: ArrayLike, axial_force: ArrayLike, polar_radius_squared: ArrayLike
) -> np.ndarray:
    """Element-frame geometric stiffness for axial force N (tension > 0), ``(n, 12, 12)``.

    Przemieniecki (1968) ch. 15: each bending plane N/(30 L) [[36, 3L, −36, 3L], [3L, 4L²,
    −3L, −L²], [−36, −3L, 36, −3L], [3L, −L², −3L, 4L²]] (cubic shape functions, so the Euler
    load converges from above), torsion N I_p/(A L) [[1, −1], [−1, 1]].  The axial row is zero:
    the axial force's own change is second order in the displacements.
    """
    length = np.atleast_1d(np.asarray(length, dtype=float))
    force = np.broadcast_to(np.asarray(axial_force, dtype=float), length.shape)
    n = length.shape[0]
    out = np.zeros((n, 12, 12), dtype=_dtype(polar_radius_squared))
    bar = np.array([[1.0, -1.0], [-1.0, 1.0]])
    _place(out, _TORSION, (force * np.asarray(polar_radius_squared) / length)[:, None, None] * bar)
    block = _geometric_bending(length, force)
    _place(out, _BENDING_XY, block)
    _place(out, _BENDING_XZ, _flip_xz(block))
    return out


def consistent_line_load(length: ArrayLike, load_per_length: ArrayLike) -> np.ndarray:
    """Consistent nodal loads ``(n, 12)`` of a uniform load (N/m, element frame ``(n, 3)``).

    f = ∫ Nᵀ w dx: axial w_x L/2 at each node; x-y plane (w_y L/2, w_y L²/12, w_y L/2,
    −w_y L²/12) on (v_a, θz_a, v_b, θz_b), the same for the Timoshenko shape functions.
    """
    length = np.atleast_1d(np.asarray(length, dtype=float))
    w = np.reshape(np.asarray(load_per_length, dtype=float), (-1, 3))
    half = 0.5 * length[:, None] * w
    moment = (length**2 / 12.0)[:, None] * w
    out = np.zeros((length.shape[0], 12))
    out[:, [0, 1, 2]] = half
    out[:, [6, 7, 8]] = half
    out[:, 5] = moment[:, 1]
    out[:, 11] = -moment[:, 1]
    out[:, 4] = -moment[:, 2]
    out[:, 10] = moment[:, 2]
    return out


def beam_frames(
    starts: ArrayLike,
    ends: ArrayLike,
    references: Sequence[ArrayLike | None],
    names: Sequence[object],
) -> tuple[np.ndarray, np.ndarray]:
    """Lengths ``(n,)`` and rotations ``(n, 3, 3)`` (rows = local axes in the body frame).

    Local x = (end − start)/L; local y = the reference's part normal to x, normalised;
    z = x × y.  ``names`` label the beams in error messages.
    """
    starts = np.asarray(starts, dtype=float)
    ends = np.asarray(ends, dtype=float)
    axis = ends - starts
    lengths = np.linalg.norm(axis, axis=1)
    if not np.all(np.isfinite(lengths)):
        raise ModelError("beam node positions must be finite")
    size = max(float(np.abs(np.concatenate([starts, ends])).max(initial=0.0)), 1.0)
    short = np.flatnonzero(lengths <= 1e-12 * size)
    if short.size:
        i = int(short[0])
        raise ModelError(
            f"beam {names[i]!r} has length {lengths[i]:g} m: its two nodes coincide, "
            "a beam needs a positive length (use a Spring for coincident nodes)"
        )
    e_x = axis / lengths[:, None]
    default_choice = np.argmin(np.abs(e_x @ _DEFAULT_REFERENCES.T), axis=1)
    reference = _DEFAULT_REFERENCES[default_choice]
    given = [i for i, r in enumerate(references) if r is not None]
    if given:
        reference[given] = np.array([references[i] for i in given], dtype=float)
    normal = reference - np.sum(reference * e_x, axis=1)[:, None] * e_x
    normal_length = np.linalg.norm(normal, axis=1)
    parallel = np.flatnonzero(normal_length <= 1e-6 * np.linalg.norm(reference, axis=1))
    if parallel.size:
        i = int(parallel[0])
        raise ModelError(
            f"beam {names[i]!r}: reference_y {tuple(reference[i])} is parallel to the beam "
            f"axis {tuple(np.round(e_x[i], 12))}; give a reference vector off the axis"
        )
    e_y = normal / normal_length[:, None]
    e_z = np.cross(e_x, e_y)
    return lengths, np.stack([e_x, e_y, e_z], axis=1)


def local_to_body(matrix: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """Tᵀ K T for element-frame matrices ``(..., 12, 12)`` and rotations ``(..., 3, 3)``.

    T = diag(λ, λ, λ, λ) is applied block by block (3x3 products) instead of as a 12x12
    product: 8 times fewer operations, which matters for meshes of 10⁴ elements.
    """
    matrix = np.asarray(matrix)  # real, or complex for a complex-step derivative
    rotation = np.asarray(rotation, dtype=float)
    batch = matrix.shape[:-2]
    flat = matrix.reshape(-1, 12, 12)
    lam = np.broadcast_to(rotation, (*batch, 3, 3)).reshape(-1, 3, 3)
    right = _times_blocks(flat, lam)
    both = _times_blocks(np.swapaxes(right, -1, -2), lam)
    return np.swapaxes(both, -1, -2).reshape(matrix.shape)


def _times_blocks(matrix: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    # (K T)[r, 3b + j] = Σ_l K[r, 3b + l] λ[l, j]: rows (r, b) stacked, one 48x3 @ 3x3 each.
    n = matrix.shape[0]
    return (matrix.reshape(n, 48, 3) @ rotation).reshape(n, 12, 12)


def beam_axial_forces(
    properties: BeamProperties,
    rotations: np.ndarray,
    lengths: np.ndarray,
    displacements: np.ndarray,
) -> np.ndarray:
    """Axial forces N = E A/L · e_x·(u_b − u_a) (N, tension > 0) from body-frame nodal
    displacements ``(n, 12)`` of the beams."""
    elongation = np.sum(
        rotations[:, 0, :] * (displacements[:, 6:9] - displacements[:, 0:3]), axis=1
    )
    return properties.axial_rigidity * elongation / lengths


def _bending_stiffness(length: np.ndarray, rigidity: ArrayLike, phi: ArrayLike) -> np.ndarray:
    L = length
    phi = np.broadcast_to(np.asarray(phi), L.shape)
    c = np.asarray(rigidity) / ((1.0 + phi) * L**3)
    k = np.empty((L.shape[0], 4, 4), dtype=_dtype(phi))
    k[:, 0] = np.stack([12.0 + 0 * L, 6 * L, -12.0 + 0 * L, 6 * L], axis=1)
    k[:, 1] = np.stack([6 * L, (4 + phi) * L**2, -6 * L, (2 - phi) * L**2], axis=1)
    k[:, 2] = -k[:, 0]
    k[:, 3] = np.stack([6 * L, (2 - phi) * L**2, -6 * L, (4 + phi) * L**2], axis=1)
    return c[:, None, None] * k


def _bending_mass(
    length: np.ndarray, mass_per_length: np.ndarray, rotary: ArrayLike, phi: ArrayLike
) -> np.ndarray:
    L = length
    p = np.broadcast_to(np.asarray(phi), L.shape)
    a = 13 / 35 + 7 * p / 10 + p**2 / 3
    b = (11 / 210 + 11 * p / 120 + p**2 / 24) * L
    c = 9 / 70 + 3 * p / 10 + p**2 / 6
    d = (13 / 420 + 3 * p / 40 + p**2 / 24) * L
    e = (1 / 105 + p / 60 + p**2 / 120) * L**2
    f = (1 / 140 + p / 60 + p**2 / 120) * L**2
    translational = _symmetric4(a, b, c, -d, e, d, -f, a, -b, e)
    g = 6 / 5 + 0 * L
    h = (1 / 10 - p / 2) * L
    i = (2 / 15 + p / 6 + p**2 / 3) * L**2
    j = (-1 / 30 - p / 6 + p**2 / 6) * L**2
    rotational = _symmetric4(g, h, -g, h, i, -h, j, g, -h, i)
    scale = (1.0 + p) ** 2
    return (mass_per_length * L / scale)[:, None, None] * translational + (
        np.asarray(rotary) / (scale * L)
    )[:, None, None] * rotational


def _geometric_bending(length: np.ndarray, force: np.ndarray) -> np.ndarray:
    L = length
    c = 36.0 + 0 * L
    block = _symmetric4(c, 3 * L, -c, 3 * L, 4 * L**2, -3 * L, -(L**2), c, -3 * L, 4 * L**2)
    return (force / (30.0 * L))[:, None, None] * block


def _symmetric4(m00, m01, m02, m03, m11, m12, m13, m22, m23, m33) -> np.ndarray:
    rows = [
        [m00, m01, m02, m03],
        [m01, m11, m12, m13],
        [m02, m12, m22, m23],
        [m03, m13, m23, m33],
    ]
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def _flip_xz(block: np.ndarray) -> np.ndarray:
    return _XZ_SIGNS[:, None] * block * _XZ_SIGNS[None, :]


def _place(out: np.ndarray, dofs: np.ndarray, block: np.ndarray) -> None:
    out[:, dofs[:, None], dofs[None, :]] += block


def _dtype(*values: ArrayLike) -> np.dtype:
    """float, or complex when a value is (a complex-step derivative, `flexmm.fem.tangent`)."""
    return np.result_type(float, *(np.asarray(v).dtype for v in values))


def _shear_coefficient(beam: Beam, kappa: float | None) -> float:
    # 0 flags "shear-rigid": either asked for (shear=False) or no coefficient known.
    if not beam.shear or kappa is None:
        return 0.0
    return float(kappa)


def _length(length: float, beam: Beam) -> float:
    value = require_finite(length, f"beam {beam.nodes!r} length", "m")
    if value <= 0.0:
        raise ModelError(f"beam {beam.nodes!r} length must be positive, got {length!r} m")
    return value

"""Flexible links in the perturbation equations (paper eqs. 2–4 for elastic bodies).

A flexible link is an FE tube in its link frame F (the Pinocchio joint frame that moves it),
tuned to the URDF link's mass properties and reduced by Craig-Bampton with the proximal
interface clamped to F and the distal interface kept as boundary. Its reduced coordinates
are η = [distal boundary DOFs (which are the coordinates of the link's elastic joint in the
Pinocchio model, so the deflection moves every downstream body), modal amplitudes], and the
nodal displacements in F are u = Ψ η.

The absolute velocity of the nodes, in F's axes (Ê_j the block-diagonal cross-product
matrix of axis j on every node's translation and rotation, S the rigid-body modes about F's
origin, V = (v, ω) the frame's twist):

    W = S V + Ψ η̇ + Ω̂(ω) Ψ η,        T = ½ Wᵀ M̄ W,    U = ½ ηᵀ K̄_η η − gᵀ(mass · position).

The part ½ (SV)ᵀ M̄ (SV) is the link's rigid kinetic energy, carried by Pinocchio with the
link's URDF inertia (equal to Sᵀ M̄ S after tuning). Everything else is added here, with the
constant invariants

    Γ = Sᵀ M̄ Ψ,  H_j = Sᵀ M̄ Ê_j Ψ,  G_j = Ψᵀ M̄ Ê_j Ψ,  P_jk = Ψᵀ Ê_jᵀ M̄ Ê_k Ψ,

and linearised about the nominal motion (η = 0): the rigid rows receive Jᵀ w with w the
Euler-Poincaré wrench d/dt(∂L/∂V) + V ×* ∂L/∂V of the coupling terms (first order in η, so
no ∂J/∂q term survives), the elastic rows d/dt(∂L/∂η̇) − ∂L/∂η with the frame's twist and
acceleration perturbed through Pinocchio's derivatives (∂V/∂q, ∂A/∂q, ∂A/∂q̇). The
geometric stiffness K′ = Σ_b N_b(t) K_G,b comes from the axial forces N_b that the nominal
inertial loads, gravity and the downstream bodies' reaction put in each beam (quasi-static,
link clamped at its joint).
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np
import pinocchio as pin
import scipy.linalg
import scipy.sparse as sp

from flexmm.errors import ModelError
from flexmm.fem import (
    DOF_NAMES,
    Beam,
    FEBody,
    Material,
    Spring,
    circular_tube,
    craig_bampton,
    straight_link,
    tune_mass_properties,
)
from flexmm.fem import MassProperties as FEMassProperties
from flexmm.fem.beam import BeamProperties
from flexmm.fem.craig_bampton import CraigBamptonBody
from flexmm.fem.tangent import (
    COMPLEX_STEP,
    craig_bampton_tangent,
    imag_part,
    modal_damping_tangent,
    tube_properties,
)
from flexmm.fem.tuning import MassTuningReport, NonstructuralParts
from flexmm.model.flexible_urdf import FlexibleInterface
from flexmm.model.spec import FlexibleLinkSpec
from flexmm.spatial import cross_many, force_cross_many, skew_many

__all__ = [
    "FlexibleLink",
    "LinkKinematics",
    "LinkSeed",
    "LinkTangent",
    "build_flexible_link",
    "flexible_link_terms",
    "link_body",
    "link_mass_properties",
    "link_tangent",
]


@dataclass(frozen=True, eq=False)
class FlexibleLink:
    """The constant invariants of one reduced flexible link (see module docstring).

    Attributes:
        spec: the sidecar entry it was built from.
        interface: its geometry in the link frame.
        body: the tuned FE body; tuning: what the tuning added (None for a link whose
            mass follows its tube, ``urdf_tube``).
        reduced: the Craig-Bampton body.
        psi: Ψ, (n_fe, n_e): full nodal displacements per kept reduced coordinate.
        boundary_dofs: names of the distal boundary DOFs kept (in Ψ's first columns).
        mass, stiffness, damping: M̄_η, K̄_η, structural C_η (n_e x n_e).
        gamma, h_rot, gyro, centrifugal: Γ (6, n_e), H_j (3, 6, n_e), G_j (3, n_e, n_e),
            P_jk (3, 3, n_e, n_e).
        rigid_modes: S (n_fe, 6); mass_full: M̄ (n_fe x n_fe, dense).
        axial_map: Λ (n_beams, n_fe): beam axial forces (N, tension > 0) for a nodal load
            vector on the link clamped at its joint.
        geometric_unit: K_G,b reduced (n_beams, n_e, n_e) for unit tension in beam b.
        end_dofs: FE DOF indices of the distal interface node.
        frequencies_hz: the reduced link's frequencies, clamped at its joint.
        clamped: the FE node clamped to the link frame ("start", or "joint" behind a
            joint spring or offset).
        nonstructural: with ``urdf_tube``, the nonstructural part its tube carries.
    """

    spec: FlexibleLinkSpec
    interface: FlexibleInterface
    body: FEBody
    tuning: MassTuningReport | None
    reduced: CraigBamptonBody
    psi: np.ndarray
    boundary_dofs: tuple[str, ...]
    mass: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    gamma: np.ndarray
    h_rot: np.ndarray
    gyro: np.ndarray
    centrifugal: np.ndarray
    rigid_modes: np.ndarray
    mass_full: np.ndarray
    axial_map: np.ndarray
    geometric_unit: np.ndarray
    end_dofs: np.ndarray
    frequencies_hz: np.ndarray = field(default_factory=lambda: np.zeros(0))
    clamped: str = "start"
    nonstructural: NonstructuralParts | None = None

    @property
    def n_coordinates(self) -> int:
        return cast(int, self.psi.shape[1])

    @property
    def n_modes(self) -> int:
        return self.n_coordinates - len(self.boundary_dofs)

    @property
    def name(self) -> str:
        return self.spec.link


def _rotation_generators(n_nodes: int) -> list[sp.csr_matrix]:
    """Ê_j, j = x, y, z: ẽ_j on the translation and on the rotation of every node."""
    out = []
    for j in range(3):
        e = np.zeros(3)
        e[j] = 1.0
        block = np.zeros((6, 6))
        block[:3, :3] = skew_many(e)
        block[3:, 3:] = skew_many(e)
        out.append(sp.kron(sp.identity(n_nodes), sp.csr_matrix(block), format="csr"))
    return out


# Stiffness of the rigid offsets between a tube's ends and the link's interfaces when the
# tube does not run from joint to joint (an elbow offset): 1e10 N/m and 1e8 N·m/rad, four
# orders above the bending stiffness of the tubes here, far from ill-conditioning.
_OFFSET_STIFFNESS = (1e10, 1e10, 1e10, 1e8, 1e8, 1e8)


def _tube(spec: FlexibleLinkSpec, interface: FlexibleInterface) -> FEBody:
    """The FE tube from ``tube_start`` to ``tube_end`` (link frame; default: the joint at
    the origin and the distal interface). Its end nodes are "start" and, when the tube
    reaches the interface, "end"; otherwise "tube_end" (joined to the interface later)."""
    material = Material.from_poisson_ratio(
        spec.youngs_modulus, spec.poisson_ratio, spec.density, name=f"{spec.link} material"
    )
    section = circular_tube(
        spec.outer_diameter, spec.inner_diameter, poisson_ratio=spec.poisson_ratio
    )
    start = np.zeros(3) if spec.tube_start is None else np.asarray(spec.tube_start, float)
    end = interface.distal if spec.tube_end is None else np.asarray(spec.tube_end, float)
    end_label = "end" if np.allclose(end, interface.distal, atol=1e-9) else "tube_end"
    return straight_link(
        start, end, spec.elements, section, material, end_node=end_label, name=spec.link
    )


def _with_interfaces(
    spec: FlexibleLinkSpec, interface: FlexibleInterface, body: FEBody
) -> tuple[FEBody, str]:
    """Add what holds the tube: at the joint a massless node ``joint`` at the link origin
    (clamped to the link frame) tied to the tube's first node by the shaft/bearing spring,
    or by a rigid offset when the tube starts away from the joint; at the far end an
    interface node ``end`` tied rigidly to ``tube_end`` when the tube stops short of it.
    Returns (body, the clamped proximal node)."""
    labels, positions = list(body.node_labels), [*body.node_positions]
    elements = list(body.elements)
    starts_at_joint = np.allclose(body.node_position("start"), 0.0, atol=1e-9)
    clamped = "start"
    if spec.joint_stiffness is not None or not starts_at_joint:
        stiffness = (
            spec.joint_stiffness if spec.joint_stiffness is not None else (_OFFSET_STIFFNESS)
        )
        labels.insert(0, "joint")
        positions.insert(0, np.zeros(3))
        elements.append(
            Spring(("joint", "start"), np.asarray(stiffness, dtype=float), location=np.zeros(3))
        )
        clamped = "joint"
    if "tube_end" in labels:
        labels.append("end")
        positions.append(np.asarray(interface.distal, dtype=float))
        elements.append(
            Spring(
                ("tube_end", "end"),
                np.asarray(_OFFSET_STIFFNESS),
                location=np.asarray(interface.distal, dtype=float),
            )
        )
    return FEBody(
        tuple(labels), np.array(positions), tuple(elements), body.lumped_masses, spec.link
    ), clamped


def link_body(
    spec: FlexibleLinkSpec, interface: FlexibleInterface, inertia: pin.Inertia
) -> tuple[FEBody, MassTuningReport | None, NonstructuralParts | None]:
    """The FE tube of the link, with what carries the rest of its mass (link frame).

    Without ``spec.urdf_tube`` the tube is tuned to ``inertia`` (the URDF link's): the
    link's mass properties are the URDF's whatever the tube. With it, the tube of
    ``urdf_tube`` is tuned to ``inertia`` and what the tuning added (the link's nonstructural
    part, `NonstructuralParts`) is carried by the spec's own tube: the link's mass
    properties then follow its tube (`link_mass_properties`). Returns (body before the
    joint and interface nodes are added, the tuning report, the parts: one of the last two
    is None)."""
    target = FEMassProperties(
        float(inertia.mass), np.array(inertia.lever), np.array(inertia.inertia)
    )
    if spec.urdf_tube is None:
        tuned = tune_mass_properties(_tube(spec, interface), target, name=spec.link)
        return tuned.body, tuned.report, None
    outer, inner, density = spec.urdf_tube
    reference = _tube(
        dataclasses.replace(spec, outer_diameter=outer, inner_diameter=inner, density=density),
        interface,
    )
    tuned = tune_mass_properties(reference, target, name=f"{spec.link} (with its urdf_tube)")
    parts = NonstructuralParts.of(tuned, reference)
    return parts.attach(_tube(spec, interface)), None, parts


def link_mass_properties(
    spec: FlexibleLinkSpec, interface: FlexibleInterface, inertia: pin.Inertia
) -> FEMassProperties:
    """The link's mass properties as its FE body has them (link frame): ``inertia`` itself
    without ``spec.urdf_tube``, else its nonstructural part plus the spec's tube."""
    return link_body(spec, interface, inertia)[0].mass_properties()


def build_flexible_link(
    spec: FlexibleLinkSpec, interface: FlexibleInterface, inertia: pin.Inertia
) -> FlexibleLink:
    """Build, tune (to ``inertia``, the URDF link's, in the link frame; `link_body`) and
    reduce one link."""
    # tuned before the joint node is added: that node is massless
    tuned_body, report, parts = link_body(spec, interface, inertia)
    body, clamped = _with_interfaces(spec, interface, tuned_body)
    kept = tuple(spec.boundary_dofs)
    reduced = craig_bampton(body, {clamped: DOF_NAMES, "end": kept}, spec.normal_modes)
    columns = [c.index for c in reduced.layout if c.node != clamped]
    psi = np.asarray(reduced.transformation)[:, columns]
    invariants = _invariants(
        body, body.mass_matrix().toarray(), body.stiffness_matrix().toarray(), psi, clamped
    )
    # Structural damping: ζ in every mode of the link clamped at its joint.
    eigval, modes = scipy.linalg.eigh(invariants["stiffness"], invariants["mass"])
    if eigval.min() <= 0:
        raise ModelError(
            f"flexible link '{spec.link}': the reduced link is not held by its "
            "joint (a zero-stiffness mode)"
        )
    omega = np.sqrt(eigval)
    mass = invariants["mass"]
    damping = mass @ modes @ np.diag(2 * spec.damping_ratio * omega) @ modes.T @ mass
    beams = [e for e in body.elements if isinstance(e, Beam)]
    if len(beams) != invariants["axial_map"].shape[0]:
        raise ModelError(f"flexible link '{spec.link}': beam bookkeeping mismatch")
    return FlexibleLink(
        spec=spec,
        interface=interface,
        body=body,
        tuning=report,
        reduced=reduced,
        psi=psi,
        boundary_dofs=kept,
        damping=0.5 * (damping + damping.T),
        rigid_modes=body.rigid_body_modes(np.zeros(3)),
        end_dofs=body.dof_indices("end"),
        frequencies_hz=omega / (2 * np.pi),
        clamped=clamped,
        nonstructural=parts,
        **invariants,
    )


def _invariants(
    body: FEBody,
    mass_full: np.ndarray,
    stiffness_full: np.ndarray,
    psi: np.ndarray,
    clamped: str,
    properties: BeamProperties | None = None,
) -> dict[str, np.ndarray]:
    """The link's invariants (module docstring) from its full matrices and Ψ: products, an
    LU inverse and the beams' axial and geometric matrices, so complex arguments carry
    complex-step derivatives (`link_tangent`); ``properties``: the beams' (default their
    own)."""
    rigid = body.rigid_body_modes(np.zeros(3))
    gens = _rotation_generators(body.n_nodes)
    m_psi = mass_full @ psi
    stiffness = psi.T @ stiffness_full @ psi
    e_psi = [g @ psi for g in gens]
    # Axial forces of the beams under a nodal load, link clamped at its joint.
    fixed = body.dof_indices(clamped)
    free = np.setdiff1d(np.arange(body.n_dof), fixed)
    compliance = np.zeros((body.n_dof, body.n_dof), dtype=stiffness_full.dtype)
    compliance[np.ix_(free, free)] = np.linalg.inv(stiffness_full[np.ix_(free, free)])
    axial_of_u = np.column_stack(
        [body.beam_axial_forces(col, properties) for col in np.eye(body.n_dof)]
    )
    axial_map = axial_of_u @ compliance
    n_beams = axial_map.shape[0]
    geometric_unit = np.array(
        [
            psi.T @ body.geometric_stiffness_matrix(np.eye(n_beams)[b], properties).toarray() @ psi
            for b in range(n_beams)
        ]
    )
    return {
        "mass": psi.T @ m_psi,
        "stiffness": 0.5 * (stiffness + stiffness.T),
        "gamma": rigid.T @ m_psi,
        "h_rot": np.array([rigid.T @ mass_full @ ep for ep in e_psi]),
        "gyro": np.array([psi.T @ mass_full @ ep for ep in e_psi]),
        "centrifugal": np.array([[ei.T @ mass_full @ ek for ek in e_psi] for ei in e_psi]),
        "mass_full": mass_full,
        "axial_map": axial_map,
        "geometric_unit": geometric_unit,
    }


@dataclass(frozen=True)
class LinkSeed:
    """A direction in a flexible link's design parameters (per unit of the parameter).

    Attributes:
        outer_diameter, inner_diameter: m; youngs_modulus: Pa; density: kg/m³ (its tube);
        joint_stiffness: the 6 joint stiffnesses (N/m, N·m/rad; a link with a compliant
            joint only).
    """

    outer_diameter: float = 0.0
    inner_diameter: float = 0.0
    youngs_modulus: float = 0.0
    density: float = 0.0
    joint_stiffness: tuple[float, ...] = (0.0,) * 6


@dataclass(frozen=True, eq=False)
class LinkTangent:
    """A flexible link's derivative along a `LinkSeed`.

    Attributes:
        link: the link with complex invariants x + i h dx/dp (h = `COMPLEX_STEP`), for
            `flexible_link_terms` to carry the derivative of its terms in their imaginary
            part.
        rigid_mass: d(Sᵀ M̄ S)/dp, the derivative of the link's 6x6 rigid-body mass matrix
            about its frame's origin (kg, kg·m, kg·m²): its inertia in the rigid models.
    """

    link: FlexibleLink
    rigid_mass: np.ndarray


def link_tangent(link: FlexibleLink, seed: LinkSeed) -> LinkTangent:
    """The derivative of ``link`` along ``seed``: exact (`flexmm.fem.tangent`). Its
    nonstructural part stays (a link built with ``urdf_tube``); a link tuned to its URDF
    inertia has no such part to keep, and is refused."""
    spec, body = link.spec, link.body
    if link.nonstructural is None and (seed.outer_diameter or seed.inner_diameter or seed.density):
        raise ModelError(
            f"flexible link '{spec.link}': its tube's size and density can be varied only "
            "when the link's mass follows its tube (give the link a urdf_tube)"
        )
    h = COMPLEX_STEP
    properties = tube_properties(
        body,
        spec.outer_diameter + 1j * h * seed.outer_diameter,
        spec.inner_diameter + 1j * h * seed.inner_diameter,
        spec.youngs_modulus + 1j * h * seed.youngs_modulus,
        spec.poisson_ratio,
        spec.density + 1j * h * seed.density,
        link.nonstructural,
    )
    beam_stiffness, beam_mass = body.beam_matrices(properties)
    d_stiffness = imag_part(beam_stiffness).toarray()
    d_mass = imag_part(beam_mass).toarray()
    if any(seed.joint_stiffness):
        if spec.joint_stiffness is None:
            raise ModelError(
                f"flexible link '{spec.link}': a joint stiffness derivative needs a "
                "compliant joint (joint_stiffness)"
            )
        joint = next(e for e in body.elements if isinstance(e, Spring) and "joint" in e.nodes)
        spring = Spring(
            joint.nodes, np.asarray(seed.joint_stiffness, float), location=joint.location
        )
        d_stiffness += (
            body.with_items(elements=[spring], lumped_masses=()).stiffness_matrix().toarray()
        )
    d_t = craig_bampton_tangent(link.reduced, d_stiffness, d_mass)
    columns = [c.index for c in link.reduced.layout if c.node != link.clamped]
    psi = link.psi + 1j * h * d_t[:, columns]
    mass_full = link.mass_full + 1j * h * d_mass
    stiffness_full = body.stiffness_matrix().toarray() + 1j * h * d_stiffness
    invariants = _invariants(body, mass_full, stiffness_full, psi, link.clamped, properties)
    d_damping = modal_damping_tangent(
        link.mass,
        link.stiffness,
        imag_part(invariants["mass"]),
        imag_part(invariants["stiffness"]),
        spec.damping_ratio,
    )
    rigid = link.rigid_modes
    complex_link = dataclasses.replace(
        link, psi=psi, damping=link.damping + 1j * h * d_damping, **cast(dict[str, Any], invariants)
    )
    return LinkTangent(complex_link, rigid.T @ d_mass @ rigid)


@dataclass(frozen=True)
class LinkKinematics:
    """Nominal kinematics of a link frame at a stack of instants (leading axis N; all in
    the link frame).

    Attributes:
        jacobian: J (N, 6, nv): twist per generalised velocity.
        twist: V = (v, ω); acceleration: A = dV/dt (Pinocchio's spatial acceleration), (N, 6).
        twist_dq: ∂V/∂q; accel_dq: ∂A/∂q; accel_dv: ∂A/∂q̇ (N, 6, nv each).
        gravity: gravity vector in the link frame, m/s².
        interface_wrench: wrench the downstream bodies exert on the link at its distal
            interface (force, moment; link axes), N, N·m.
    """

    jacobian: np.ndarray
    twist: np.ndarray
    acceleration: np.ndarray
    twist_dq: np.ndarray
    accel_dq: np.ndarray
    accel_dv: np.ndarray
    gravity: np.ndarray
    interface_wrench: np.ndarray


def nominal_nodal_load(link: FlexibleLink, kin: LinkKinematics) -> np.ndarray:
    """Nodal load vector (instants, n_fe; link axes) of the nominal motion on the link:
    inertial −M̄ a (a = S A + Ω̂ S V, the nodes' absolute acceleration), gravity M̄ S g and
    the downstream reaction at the distal node. ``kin`` holds a stack of instants."""
    s = link.rigid_modes
    omega = kin.twist[:, None, 3:]
    nodal = (kin.twist @ s.T).reshape(len(kin.twist), -1, 6)
    centripetal = np.concatenate(
        [cross_many(omega, nodal[..., :3]), cross_many(omega, nodal[..., 3:])], axis=-1
    ).reshape(len(kin.twist), -1)
    accel = kin.acceleration @ s.T + centripetal
    gravity = kin.gravity @ s[:, :3].T
    load = (gravity - accel) @ link.mass_full  # M̄ is symmetric
    # complex when the link or the wrench carries a complex-step derivative
    load = load.astype(np.result_type(load, kin.interface_wrench), copy=False)
    load[:, link.end_dofs] += kin.interface_wrench
    return cast(np.ndarray, load)


def axial_forces(link: FlexibleLink, kin: LinkKinematics) -> np.ndarray:
    """Quasi-static beam axial forces (N, tension > 0) under the nominal loads
    (`nominal_nodal_load`), link clamped at its joint. ``kin`` holds a stack of instants
    (leading axis); returns (instants, beams)."""
    return cast(np.ndarray, nominal_nodal_load(link, kin) @ link.axial_map.T)


def _runs(index: np.ndarray) -> list[tuple[slice, slice]]:
    """The runs of consecutive entries of ``index`` (distinct): (their positions in
    ``index``, the entries) as slices (a link's η: its interface block and its modes)."""
    index = np.asarray(index)
    breaks = [0, *(np.flatnonzero(np.diff(index) != 1) + 1).tolist(), len(index)]
    return [
        (slice(a, b), slice(int(index[a]), int(index[b - 1]) + 1))
        for a, b in itertools.pairwise(breaks)
        if b > a
    ]


#: Blocks of runs up to which `_add` updates by views (beyond, one indexed update).
_MAX_BLOCKS = 16


def _add(
    total: np.ndarray,
    rows: list[tuple[slice, slice]],
    columns: list[tuple[slice, slice]],
    values: np.ndarray,
) -> None:
    """total[:, R, C] += values (a stack (N, r, c) or one (r, c)) with R, C given as runs
    (`_runs`): by views, block by block (an indexed update of the whole stack costs more
    than the terms), or for many scattered runs by one indexed update."""
    if len(rows) * len(columns) > _MAX_BLOCKS:
        r = np.concatenate([np.arange(full.start, full.stop) for _, full in rows])
        c = np.concatenate([np.arange(full.start, full.stop) for _, full in columns])
        total[:, r[:, None], c] += values
        return
    for r_local, r_full in rows:
        for c_local, c_full in columns:
            total[:, r_full, c_full] += values[..., r_local, c_local]


def flexible_link_terms(
    link: FlexibleLink,
    kin: LinkKinematics,
    eta: np.ndarray,
    n: int,
    geometric_stiffening: bool = True,
    out: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(M, C, K, F) of one flexible link in the full coordinates (size n), for the stack of
    instants in ``kin`` (leading axis): arrays (N, n, n) and (N, n). Without
    ``geometric_stiffening`` the K′ term is left out (a study of what it does: a spinning
    beam then softens under its centrifugal term and runs away above its first frequency).

    ``eta`` holds the indices of the link's reduced coordinates η in the full vector; the
    first nv entries of the full vector are Pinocchio's velocity coordinates (J's columns).
    ``out``: (M, C, K, F) arrays of those shapes the terms are added to (and returned)
    instead of new ones.
    """
    count, _, nv = kin.jacobian.shape
    # J and the twist's and acceleration's derivatives act on the first nv coordinates
    # only (Pinocchio's velocity coordinates): the products below are formed on those
    jac, v_dq, a_dq, a_dv = kin.jacobian, kin.twist_dq, kin.accel_dq, kin.accel_dv
    jac_t = jac.transpose(0, 2, 1)
    twist, accel, g = kin.twist, kin.acceleration, kin.gravity
    omega, omega_dot = twist[:, 3:], accel[:, 3:]
    gamma = link.gamma
    ne = link.n_coordinates
    h_flat = link.h_rot.reshape(3, 6 * ne)
    h_omega = (omega @ h_flat).reshape(count, 6, ne)
    h_eta = h_omega.copy()
    # Σ_k V_k H_jk as one product with H as (6, 3 n_e) (einsum's path search cost more
    # than the product: 0.3 ms a call)
    h_by_twist = link.h_rot.transpose(1, 0, 2).reshape(6, 3 * ne)
    h_eta[:, 3:] += (twist @ h_by_twist).reshape(count, 3, ne)
    h_eta_dot = (omega_dot @ h_flat).reshape(count, 6, ne)
    h_eta_dot[:, 3:] += (accel @ h_by_twist).reshape(count, 3, ne)
    cross = force_cross_many(twist)
    g_skew = skew_many(g)
    gravity_wrench = np.zeros((count, 6, link.n_coordinates), dtype=gamma.dtype)
    gravity_wrench[:, 3:] = g_skew @ gamma[:3]
    gyro = (omega @ link.gyro.reshape(3, -1)).reshape(count, ne, ne)
    gyro_dot = (omega_dot @ link.gyro.reshape(3, -1)).reshape(count, ne, ne)
    spin = (omega[:, :, None] * omega[:, None, :]).reshape(count, 9)
    centrifugal = (spin @ link.centrifugal.reshape(9, -1)).reshape(count, ne, ne)
    if geometric_stiffening:
        geometric = (
            axial_forces(link, kin) @ link.geometric_unit.reshape(link.geometric_unit.shape[0], -1)
        ).reshape(count, ne, ne)
    else:
        geometric = np.zeros((count, ne, ne))

    if out is None:
        # complex for a link of complex invariants (`link_tangent`)
        kind = np.result_type(gamma, link.mass_full, kin.interface_wrench)
        mass = np.zeros((count, n, n), dtype=kind)
        damping = np.zeros((count, n, n), dtype=kind)
        stiffness = np.zeros((count, n, n), dtype=kind)
        force = np.zeros((count, n), dtype=kind)
    else:
        mass, damping, stiffness, force = out
    own = _runs(eta)
    rigid = [(slice(0, nv), slice(0, nv))]
    # rigid rows: Jᵀ w, w = Γ η̈ + (h_η + V×*Γ) η̇ + (ḣ_η + V×* h_η + gravity) η
    # (the rigid rows' η columns, then the elastic rows' first nv columns, then the η block,
    # in that order where they share entries)
    _add(mass, rigid, own, jac_t @ gamma)
    _add(damping, rigid, own, jac_t @ (h_eta + cross @ gamma))
    _add(stiffness, rigid, own, jac_t @ (h_eta_dot + cross @ h_eta + gravity_wrench))
    # elastic rows: d/dt ∂L/∂η̇ − ∂L/∂η
    _add(mass, own, rigid, gamma.T @ jac)
    _add(mass, own, own, link.mass)
    _add(damping, own, rigid, gamma.T @ a_dv - h_eta.transpose(0, 2, 1) @ jac)
    _add(damping, own, own, gyro - gyro.transpose(0, 2, 1) + link.damping)
    _add(
        stiffness,
        own,
        rigid,
        gamma.T @ a_dq - h_eta.transpose(0, 2, 1) @ v_dq - gamma[:3].T @ g_skew @ jac[:, 3:],
    )
    _add(stiffness, own, own, link.stiffness + geometric - centrifugal + gyro_dot)
    generalised = -accel @ gamma + np.einsum("tke,tk->te", h_omega, twist) + g @ gamma[:3]
    for local, full in own:
        force[:, full] += generalised[:, local]
    return mass, damping, stiffness, force

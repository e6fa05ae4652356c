"""FE body: nodes, elements and lumped masses assembled into sparse matrices.

Global DOF ``6 i + k`` is DOF k (``ux, uy, uz, rx, ry, rz``) of the i-th node, body frame,
metres and radians.  Assembly is one COO → CSR conversion over all element blocks
(duplicates summed), vectorised over beams, so bodies of tens of thousands of DOFs assemble
in milliseconds.  A body is immutable: changing it (e.g. `tune_mass_properties`) makes a
new one.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike
from scipy.sparse.csgraph import connected_components

from flexmm.errors import ModelError
from flexmm.fem.beam import Beam, BeamProperties, beam_axial_forces, beam_frames, beam_properties
from flexmm.fem.beam import local_to_body as beam_local_to_body
from flexmm.fem.dofs import DOF_NAMES, DOFS_PER_NODE, dof_offset
from flexmm.fem.lumped import LumpedMass
from flexmm.fem.mass_properties import MassProperties, mass_properties_from_matrix
from flexmm.fem.material import Material
from flexmm.fem.rigid_body import rigid_body_modes
from flexmm.fem.section import Section
from flexmm.fem.spring import Spring
from flexmm.fem.validation import require_finite_vector

__all__ = ["BeamGeometry", "Element", "FEBody", "straight_link"]

Element = Beam | Spring


@dataclass(frozen=True, eq=False)
class BeamGeometry:
    """The beams of a body, vectorised.

    Attributes:
        element_indices: index of each beam in ``FEBody.elements``, shape ``(n,)``.
        node_indices: node indices (a, b) of each beam, ``(n, 2)``.
        lengths: m, ``(n,)``.
        rotations: element axes as rows in the body frame, ``(n, 3, 3)``.
        properties: per-length properties.
    """

    element_indices: np.ndarray
    node_indices: np.ndarray
    lengths: np.ndarray
    rotations: np.ndarray
    properties: BeamProperties

    @property
    def dofs(self) -> np.ndarray:
        """Global DOF indices ``(n, 12)`` of each beam (node a then node b)."""
        return _element_dofs(self.node_indices)


@dataclass(frozen=True, eq=False)
class FEBody:
    """Finite-element body in its own body frame.

    Build it with `FEBody.from_nodes` (or `straight_link`).

    Attributes:
        node_labels: node labels (any hashable: names or indices), in DOF order.
        node_positions: ``(n, 3)`` positions in the body frame, m.
        elements: beams and springs, referring to nodes by label.
        lumped_masses: rigid items attached to nodes.
        name: for messages and reports.
    """

    node_labels: tuple[Hashable, ...]
    node_positions: np.ndarray
    elements: tuple[Element, ...] = ()
    lumped_masses: tuple[LumpedMass, ...] = ()
    name: str = "body"
    _node_index: dict[Hashable, int] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        labels = tuple(self.node_labels)
        if not labels:
            raise ModelError(f"FE body {self.name!r} has no nodes")
        positions = np.array(self.node_positions, dtype=float)
        if positions.shape != (len(labels), 3) or not np.all(np.isfinite(positions)):
            raise ModelError(
                f"FE body {self.name!r}: node positions must be finite, shape ({len(labels)}, 3),"
                f" got shape {positions.shape}"
            )
        positions.setflags(write=False)
        object.__setattr__(self, "node_labels", labels)
        object.__setattr__(self, "node_positions", positions)
        object.__setattr__(self, "elements", tuple(self.elements))
        object.__setattr__(self, "lumped_masses", tuple(self.lumped_masses))
        index: dict[Hashable, int] = {}
        for i, label in enumerate(labels):
            try:
                if label in index:
                    raise ModelError(f"FE body {self.name!r}: node label {label!r} is repeated")
            except TypeError:
                raise ModelError(
                    f"FE body {self.name!r}: node label {label!r} is not hashable"
                ) from None
            index[label] = i
        object.__setattr__(self, "_node_index", index)
        for i, element in enumerate(self.elements):
            if not isinstance(element, Beam | Spring):
                raise ModelError(
                    f"FE body {self.name!r}: element {i} must be a Beam or a Spring, "
                    f"got {element!r}"
                )
            for label in element.nodes:
                self._require_node(label, f"element {i} ({type(element).__name__})")
        for i, item in enumerate(self.lumped_masses):
            if not isinstance(item, LumpedMass):
                raise ModelError(f"FE body {self.name!r}: lumped item {i} must be a LumpedMass")
            self._require_node(item.node, f"lumped mass {i}")
        _ = self.beam_geometry  # lengths and frames are checked now, not at first use

    @classmethod
    def from_nodes(
        cls,
        nodes: Mapping[Hashable, ArrayLike] | Sequence[ArrayLike],
        elements: Iterable[Element] = (),
        lumped_masses: Iterable[LumpedMass] = (),
        name: str = "body",
    ) -> FEBody:
        """Body from ``{label: position}`` (or a list of positions, labelled 0, 1, ...)."""
        if isinstance(nodes, Mapping):
            labels = tuple(nodes.keys())
            raw = list(nodes.values())
        else:
            raw = list(nodes)
            labels = tuple(range(len(raw)))
        positions = [
            require_finite_vector(p, 3, f"FE body {name!r} node {label!r} position", "m")
            for label, p in zip(labels, raw, strict=True)
        ]
        return cls(
            labels, np.array(positions).reshape(-1, 3), tuple(elements), tuple(lumped_masses), name
        )

    # --- nodes and DOFs -------------------------------------------------------------------

    @property
    def n_nodes(self) -> int:
        """Number of nodes."""
        return len(self.node_labels)

    @property
    def n_dof(self) -> int:
        """Number of DOFs, six a node."""
        return DOFS_PER_NODE * self.n_nodes

    def node_index(self, label: Hashable) -> int:
        """Index of the node called ``label``."""
        return self._require_node(label, "lookup")

    def node_position(self, label: Hashable) -> np.ndarray:
        """Position of a node, body frame, m."""
        return self.node_positions[self.node_index(label)]

    def dof_indices(self, label: Hashable, dofs: Iterable[str] | None = None) -> np.ndarray:
        """Global indices of the DOFs ``dofs`` (default: all six) of node ``label``."""
        base = DOFS_PER_NODE * self.node_index(label)
        names = DOF_NAMES if dofs is None else tuple(dofs)
        return np.array([base + dof_offset(name) for name in names], dtype=int)

    def with_items(
        self,
        *,
        elements: Iterable[Element] | None = None,
        lumped_masses: Iterable[LumpedMass] | None = None,
        name: str | None = None,
    ) -> FEBody:
        """A new body with the same nodes and the given elements / lumped masses / name."""
        return replace(
            self,
            elements=self.elements if elements is None else tuple(elements),
            lumped_masses=self.lumped_masses if lumped_masses is None else tuple(lumped_masses),
            name=self.name if name is None else name,
        )

    # --- geometry -------------------------------------------------------------------------

    @cached_property
    def beam_geometry(self) -> BeamGeometry:
        """Vectorised lengths, frames and properties of the beams."""
        indices = [i for i, e in enumerate(self.elements) if isinstance(e, Beam)]
        beams = [e for e in self.elements if isinstance(e, Beam)]
        if not beams:
            return BeamGeometry(
                np.zeros(0, dtype=int),
                np.zeros((0, 2), dtype=int),
                np.zeros(0),
                np.zeros((0, 3, 3)),
                beam_properties([]),
            )
        index = self._node_index
        nodes = np.array([[index[b.nodes[0]], index[b.nodes[1]]] for b in beams], dtype=int)
        lengths, rotations = beam_frames(
            self.node_positions[nodes[:, 0]],
            self.node_positions[nodes[:, 1]],
            [b.reference_y for b in beams],
            [f"element {i} {b.nodes!r}" for i, b in zip(indices, beams, strict=True)],
        )
        return BeamGeometry(np.array(indices), nodes, lengths, rotations, beam_properties(beams))

    @cached_property
    def node_components(self) -> np.ndarray:
        """Connected-component label of each node through beams and (stiff) springs."""
        pairs = [
            (self._node_index[e.nodes[0]], self._node_index[e.nodes[1]])
            for e in self.elements
            if isinstance(e, Spring) and e.connects
        ]
        beam_pairs = self.beam_geometry.node_indices
        edges = np.vstack([beam_pairs, np.array(pairs, dtype=int).reshape(-1, 2)])
        graph = sp.coo_matrix(
            (np.ones(edges.shape[0]), (edges[:, 0], edges[:, 1])), shape=(self.n_nodes,) * 2
        )
        _, labels = connected_components(graph, directed=False)
        return labels

    # --- matrices -------------------------------------------------------------------------

    def mass_matrix(self) -> sp.csr_matrix:
        """Assembled mass matrix (kg, kg·m, kg·m²), sparse CSR, body frame."""
        return self._assembled[0]

    def stiffness_matrix(self) -> sp.csr_matrix:
        """Assembled stiffness matrix (N/m, N, N·m/rad), sparse CSR."""
        return self._assembled[1]

    def damping_matrix(self) -> sp.csr_matrix:
        """Assembled damping matrix of the dashpots (N·s/m, ...), sparse CSR."""
        return self._assembled[2]

    def geometric_stiffness_matrix(
        self, axial_forces: float | ArrayLike, properties: BeamProperties | None = None
    ) -> sp.csr_matrix:
        """Assembled geometric stiffness for beam axial forces N (N, tension > 0).

        ``axial_forces`` is one value for every beam or one per beam, in the order of
        ``beam_geometry.element_indices``; ``properties``: the beams' (default: their own),
        e.g. complex ones for a derivative (`flexmm.fem.tangent`).
        """
        geometry = self.beam_geometry
        properties = geometry.properties if properties is None else properties
        forces = np.asarray(axial_forces, dtype=float)
        if forces.ndim == 0:
            forces = np.full(geometry.lengths.shape, float(forces))
        if forces.shape != geometry.lengths.shape or not np.all(np.isfinite(forces)):
            raise ModelError(
                f"FE body {self.name!r}: axial_forces must be one finite value or "
                f"{geometry.lengths.size} (one per beam), got shape {forces.shape}"
            )
        blocks = beam_local_to_body(
            properties.geometric_stiffness(geometry.lengths, forces), geometry.rotations
        )
        return _assemble(self.n_dof, [(blocks, geometry.dofs)])

    def beam_matrices(self, properties: BeamProperties) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        """(stiffness, mass) of the beams alone with per-length ``properties`` (one per
        beam, in ``beam_geometry`` order; complex ones give complex-step derivatives,
        `flexmm.fem.tangent`), assembled like `stiffness_matrix` and `mass_matrix`."""
        blocks = self._beam_blocks(properties)
        return _assemble(self.n_dof, [blocks[0]]), _assemble(self.n_dof, [blocks[1]])

    def beam_axial_forces(
        self, displacement: ArrayLike, properties: BeamProperties | None = None
    ) -> np.ndarray:
        """Axial force of each beam (N, tension > 0) for a full displacement vector (m, rad);
        ``properties`` as in `geometric_stiffness_matrix`."""
        u = np.asarray(displacement, dtype=float)
        if u.shape != (self.n_dof,):
            raise ModelError(
                f"FE body {self.name!r}: displacement must have {self.n_dof} entries, "
                f"got shape {u.shape}"
            )
        geometry = self.beam_geometry
        properties = geometry.properties if properties is None else properties
        return beam_axial_forces(properties, geometry.rotations, geometry.lengths, u[geometry.dofs])

    # --- rigid body -----------------------------------------------------------------------

    def rigid_body_modes(self, origin: ArrayLike = (0.0, 0.0, 0.0)) -> np.ndarray:
        """Φ_rb ``(n_dof, 6)``: unit translations and rotations about ``origin`` (m)."""
        return rigid_body_modes(self.node_positions, origin)

    def component_rigid_body_modes(self) -> np.ndarray:
        """Rigid modes of each connected part, ``(n_dof, 6 × n_parts)``: the zero-energy
        motions of the stiffness matrix when nothing is fixed."""
        components = self.node_components
        n_parts = int(components.max()) + 1
        full = self.rigid_body_modes()
        modes = np.zeros((self.n_dof, 6 * n_parts))
        dof_part = np.repeat(components, DOFS_PER_NODE)
        for part in range(n_parts):
            rows = dof_part == part
            modes[rows, 6 * part : 6 * part + 6] = full[rows]
        return modes

    def mass_properties(self) -> MassProperties:
        """Mass, centre of mass and inertia about it, from Φ_rbᵀ M Φ_rb (body frame)."""
        return mass_properties_from_matrix(self.mass_matrix(), self.rigid_body_modes())

    # --- internals ------------------------------------------------------------------------

    def _beam_blocks(
        self, properties: BeamProperties
    ) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
        geometry = self.beam_geometry
        lengths, rotations, dofs = geometry.lengths, geometry.rotations, geometry.dofs
        return (
            (beam_local_to_body(properties.stiffness(lengths), rotations), dofs),
            (beam_local_to_body(properties.mass(lengths), rotations), dofs),
        )

    @cached_property
    def _assembled(self) -> tuple[sp.csr_matrix, sp.csr_matrix, sp.csr_matrix]:
        beam_stiffness, beam_mass = self._beam_blocks(self.beam_geometry.properties)
        stiffness_blocks = [beam_stiffness]
        mass_blocks = [beam_mass]
        damping_blocks = []
        for element in self.elements:
            if isinstance(element, Spring):
                a, b = (self._node_index[label] for label in element.nodes)
                start, end = self.node_positions[a], self.node_positions[b]
                dofs = _element_dofs(np.array([[a, b]]))
                stiffness_blocks.append((element.stiffness_matrix(start, end)[None], dofs))
                damping_blocks.append((element.damping_matrix(start, end)[None], dofs))
        for item in self.lumped_masses:
            node = np.array([[self._node_index[item.node]]])
            mass_blocks.append((item.mass_matrix()[None], _element_dofs(node)))
        return (
            _assemble(self.n_dof, mass_blocks),
            _assemble(self.n_dof, stiffness_blocks),
            _assemble(self.n_dof, damping_blocks),
        )

    def _require_node(self, label: Hashable, context: str) -> int:
        try:
            return self._node_index[label]
        except (KeyError, TypeError):
            shown = list(self.node_labels[:6]) + (["..."] if self.n_nodes > 6 else [])
            raise ModelError(
                f"FE body {self.name!r}, {context}: node {label!r} is not in the body "
                f"(nodes: {shown})"
            ) from None


def straight_link(
    start: ArrayLike,
    end: ArrayLike,
    n_elements: int,
    section: Section,
    material: Material,
    *,
    reference_y: ArrayLike | None = None,
    shear: bool = True,
    rotary_inertia: bool = True,
    nonstructural_mass_per_length: float = 0.0,
    start_node: Hashable = "start",
    end_node: Hashable = "end",
    name: str = "link",
) -> FEBody:
    """Straight link of ``n_elements`` equal beams from ``start`` to ``end`` (body frame, m).

    Nodes are labelled ``start_node``, 1, 2, ..., n − 1, ``end_node``: the two interface
    points keep their names, interior node i sits at start + i/n (end − start).
    """
    if (
        isinstance(n_elements, bool)
        or not isinstance(n_elements, int | np.integer)
        or n_elements < 1
    ):
        raise ModelError(f"link {name!r}: n_elements must be an integer >= 1, got {n_elements!r}")
    a = require_finite_vector(start, 3, f"link {name!r} start", "m")
    b = require_finite_vector(end, 3, f"link {name!r} end", "m")
    if (
        start_node in range(1, n_elements)
        or end_node in range(1, n_elements)
        or start_node == end_node
    ):
        raise ModelError(
            f"link {name!r}: start_node {start_node!r} and end_node {end_node!r} must differ "
            f"from each other and from the interior labels 1..{n_elements - 1}"
        )
    labels = (start_node, *range(1, n_elements), end_node)
    fractions = np.linspace(0.0, 1.0, n_elements + 1)
    positions = a[None, :] + fractions[:, None] * (b - a)[None, :]
    reference = None if reference_y is None else tuple(np.asarray(reference_y, dtype=float))
    beams = tuple(
        Beam(
            (labels[i], labels[i + 1]),
            section,
            material,
            reference_y=reference,
            shear=shear,
            rotary_inertia=rotary_inertia,
            nonstructural_mass_per_length=nonstructural_mass_per_length,
        )
        for i in range(n_elements)
    )
    return FEBody(labels, positions, beams, (), name)


def _element_dofs(node_indices: np.ndarray) -> np.ndarray:
    offsets = np.arange(DOFS_PER_NODE)
    dofs = DOFS_PER_NODE * node_indices[:, :, None] + offsets
    return dofs.reshape(node_indices.shape[0], DOFS_PER_NODE * node_indices.shape[1])


def _assemble(n_dof: int, blocks: list[tuple[np.ndarray, np.ndarray]]) -> sp.csr_matrix:
    rows, cols, values = [], [], []
    for matrices, dofs in blocks:
        if matrices.shape[0] == 0:
            continue
        size = dofs.shape[1]
        rows.append(np.broadcast_to(dofs[:, :, None], (dofs.shape[0], size, size)).ravel())
        cols.append(np.broadcast_to(dofs[:, None, :], (dofs.shape[0], size, size)).ravel())
        values.append(matrices.ravel())
    if not values:
        return sp.csr_matrix((n_dof, n_dof))
    matrix = sp.coo_matrix(
        (np.concatenate(values), (np.concatenate(rows), np.concatenate(cols))), shape=(n_dof, n_dof)
    ).tocsr()
    matrix.sum_duplicates()
    return matrix

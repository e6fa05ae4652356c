"""Craig-Bampton component mode synthesis of an FE body.

Craig & Bampton, "Coupling of substructures for dynamic analyses", AIAA J. 6 (1968)
1313-1319.  With the DOFs split into boundary b (kept) and interior i,

    u = T q,   T = [[I, 0], [Ψ, Φ]],   Ψ = −K_ii⁻¹ K_ib,   K_ii Φ = M_ii Φ Λ,

Ψ the static constraint modes (one per boundary DOF: that DOF at 1, the other boundary DOFs
at 0, the interior in static equilibrium) and Φ the first k fixed-interface normal modes
(mass-normalised).  q = (u_b, η): boundary DOFs then modal amplitudes.  Reduced matrices are
Tᵀ M T, Tᵀ K T (= diag(K_bb + K_bi Ψ, Λ)), Tᵀ C T and Tᵀ K_G T.  Because the constraint
modes are static solutions, T reproduces exactly (to round-off) every static response to
loads at the boundary, in particular the rigid-body motions, so mass properties are those of
the full model.  Rayleigh-Ritz on nested subspaces: reduced frequencies lie above the full
model's and decrease monotonically as modes are added.

K_ii is factorised once (SuperLU); the same factor gives Ψ and is ARPACK's shift-invert
operator for Φ (σ = 0), so a link of 60 000 DOFs reduces in a fraction of a second.
"""

from __future__ import annotations

import warnings
from collections.abc import Hashable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from flexmm.errors import FlexmmWarning, ModelError
from flexmm.fem.body import FEBody
from flexmm.fem.constraints import free_dof_indices, require_restrained
from flexmm.fem.dofs import DOF_NAMES
from flexmm.fem.mass_properties import MassProperties, mass_properties_from_matrix
from flexmm.fem.modal import natural_modes
from flexmm.fem.solvers import EigenMethod, EigenPairs, factorize, lowest_eigenpairs, submatrix

__all__ = [
    "CraigBamptonBody",
    "CraigBamptonDiagnostics",
    "ReducedBody",
    "ReducedCoordinate",
    "craig_bampton",
    "craig_bampton_diagnostics",
]


@dataclass(frozen=True)
class ReducedCoordinate:
    """One reduced coordinate of a Craig-Bampton body.

    Attributes:
        index: position in q.
        kind: ``"boundary"`` (a physical DOF of a boundary node) or ``"modal"``.
        node: boundary node label (``None`` for modal coordinates).
        dof: DOF name, e.g. ``"rz"`` (``None`` for modal coordinates).
        mode: 0-based fixed-interface mode number (``None`` for boundary coordinates).
        full_dof: index of the boundary DOF in the body's DOFs (``None`` for modal ones).
    """

    index: int
    kind: Literal["boundary", "modal"]
    node: Hashable | None = None
    dof: str | None = None
    mode: int | None = None
    full_dof: int | None = None


@dataclass(frozen=True, eq=False)
class CraigBamptonBody:
    """A body reduced by Craig-Bampton: q = (boundary DOFs, modal amplitudes), u = T q.

    Attributes:
        body: the full FE body it was reduced from.
        layout: what each reduced coordinate is (boundary DOF of which node, or which mode).
        transformation: T, ``(body.n_dof, n_reduced)``, dense; rows in the body's DOF order.
        reduced_mass: Tᵀ M T.
        reduced_stiffness: Tᵀ K T.
        reduced_damping: Tᵀ C T.
        fixed_interface_frequencies_hz: frequencies of the retained fixed-interface modes.
        name: for messages.
    """

    body: FEBody
    layout: tuple[ReducedCoordinate, ...]
    transformation: np.ndarray
    reduced_mass: np.ndarray
    reduced_stiffness: np.ndarray
    reduced_damping: np.ndarray
    fixed_interface_frequencies_hz: np.ndarray
    name: str

    # --- layout ---------------------------------------------------------------------------

    @property
    def n_dof(self) -> int:
        """Number of reduced coordinates."""
        return len(self.layout)

    @property
    def n_boundary(self) -> int:
        """Number of boundary coordinates (kept physical DOFs)."""
        return sum(1 for c in self.layout if c.kind == "boundary")

    @property
    def n_modes(self) -> int:
        """Number of fixed-interface modal coordinates."""
        return self.n_dof - self.n_boundary

    @property
    def boundary_nodes(self) -> tuple[Hashable, ...]:
        """Boundary node labels in the order their coordinates appear."""
        nodes: list[Hashable] = []
        for c in self.layout:
            if c.kind == "boundary" and c.node not in nodes:
                nodes.append(c.node)
        return tuple(nodes)

    @property
    def boundary_dofs(self) -> np.ndarray:
        """Body DOF index of each boundary coordinate, in reduced order."""
        return np.array([c.full_dof for c in self.layout if c.kind == "boundary"], dtype=int)

    @property
    def modal_coordinates(self) -> slice:
        """Slice of q holding the modal amplitudes."""
        return slice(self.n_boundary, self.n_dof)

    def dof_indices(self, label: Hashable, dofs: Iterable[str] | None = None) -> np.ndarray:
        """Reduced-coordinate indices of boundary node ``label``'s DOFs (default: all kept)."""
        kept = {c.dof: c.index for c in self.layout if c.kind == "boundary" and c.node == label}
        if not kept:
            raise ModelError(
                f"reduced body {self.name!r}: node {label!r} is not a boundary node "
                f"(boundary nodes: {list(self.boundary_nodes)})"
            )
        names = tuple(kept) if dofs is None else tuple(dofs)
        missing = [name for name in names if name not in kept]
        if missing:
            raise ModelError(
                f"reduced body {self.name!r}: DOF(s) {missing} of node {label!r} are not kept "
                f"as boundary coordinates (kept: {list(kept)})"
            )
        return np.array([kept[name] for name in names], dtype=int)

    # --- matrices -------------------------------------------------------------------------

    def mass_matrix(self) -> np.ndarray:
        """Reduced mass Tᵀ M T (dense)."""
        return self.reduced_mass

    def stiffness_matrix(self) -> np.ndarray:
        """Reduced stiffness Tᵀ K T (dense)."""
        return self.reduced_stiffness

    def damping_matrix(self) -> np.ndarray:
        """Reduced damping Tᵀ C T (dense)."""
        return self.reduced_damping

    def geometric_stiffness_matrix(self, axial_forces: float | ArrayLike) -> np.ndarray:
        """Reduced geometric stiffness Tᵀ K_G T for beam axial forces N (tension > 0)."""
        return _project(self.body.geometric_stiffness_matrix(axial_forces), self.transformation)

    def project_load(self, full_load: ArrayLike) -> np.ndarray:
        """Generalised load Tᵀ f of a full load vector f (exact for loads on boundary DOFs)."""
        return self.transformation.T @ np.asarray(full_load, dtype=float)

    # --- rigid body -----------------------------------------------------------------------

    def rigid_body_modes(self, origin: ArrayLike = (0.0, 0.0, 0.0)) -> np.ndarray:
        """Reduced rigid modes ``(n_dof, 6)``: boundary DOFs move rigidly, modal ones rest."""
        return self._from_boundary_rows(self.body.rigid_body_modes(origin))

    def component_rigid_body_modes(self) -> np.ndarray:
        """Rigid modes of each connected part of the body, in reduced coordinates."""
        return self._from_boundary_rows(self.body.component_rigid_body_modes())

    def mass_properties(self) -> MassProperties:
        """Mass properties from the reduced mass matrix (equal to the full body's)."""
        return mass_properties_from_matrix(self.reduced_mass, self.rigid_body_modes())

    # --- recovery -------------------------------------------------------------------------

    def expand(self, reduced: ArrayLike) -> np.ndarray:
        """Full nodal displacements u = T q (body DOF order); q may be ``(n,)`` or ``(n, m)``."""
        return self.transformation @ self._coordinates(reduced)

    def node_motion_matrix(self, label: Hashable) -> np.ndarray:
        """6 x n_reduced rows of T: the motion (u, θ) of any node of the body from q."""
        return self.transformation[self.body.dof_indices(label)]

    def nodal_displacement(self, reduced: ArrayLike, label: Hashable) -> np.ndarray:
        """(ux, uy, uz, rx, ry, rz) of node ``label`` for reduced coordinates q (m, rad)."""
        return self.node_motion_matrix(label) @ self._coordinates(reduced)

    def _coordinates(self, reduced: ArrayLike) -> np.ndarray:
        q = np.asarray(reduced, dtype=float)
        if q.shape[0] != self.n_dof or not np.all(np.isfinite(q)):
            raise ModelError(
                f"reduced body {self.name!r}: coordinates must be {self.n_dof} finite values "
                f"(first axis), got shape {q.shape}"
            )
        return q

    def _from_boundary_rows(self, full_modes: np.ndarray) -> np.ndarray:
        modes = np.zeros((self.n_dof, full_modes.shape[1]))
        modes[: self.n_boundary] = full_modes[self.boundary_dofs]
        return modes


ReducedBody = CraigBamptonBody


@dataclass(frozen=True, eq=False)
class CraigBamptonDiagnostics:
    """How well a reduction represents its body.

    Attributes:
        clamped_nodes: boundary nodes held for the frequency comparison (empty: free-free).
        full_frequencies_hz: lowest frequencies of the full model, same conditions.
        reduced_frequencies_hz: the same of the reduced model (≥ the full ones).
        relative_errors: (reduced − full)/full of the elastic modes (0 for rigid modes).
        n_rigid: number of rigid (zero-frequency) modes at the start of both lists.
        fixed_interface_frequencies_hz: the retained fixed-interface modes.
        effective_modal_masses: ``(n_modes, 6)`` effective mass of each fixed-interface mode
            for a rigid motion of all boundary DOFs: translations x, y, z (kg) and rotations
            about the centre of mass (kg·m²).
        captured_mass_fraction: ``(6,)`` sum of the effective masses over the total rigid
            mass/inertia per direction (the rest is carried by the boundary coordinates).
    """

    clamped_nodes: tuple[Hashable, ...]
    full_frequencies_hz: np.ndarray
    reduced_frequencies_hz: np.ndarray
    relative_errors: np.ndarray
    n_rigid: int
    fixed_interface_frequencies_hz: np.ndarray
    effective_modal_masses: np.ndarray
    captured_mass_fraction: np.ndarray

    def summary(self) -> str:
        """A short table for reports."""
        lines = [
            f"clamped: {list(self.clamped_nodes) or 'none (free-free)'}",
            "mode  full [Hz]      reduced [Hz]   rel. error",
        ]
        for i, (full, red, err) in enumerate(
            zip(
                self.full_frequencies_hz,
                self.reduced_frequencies_hz,
                self.relative_errors,
                strict=True,
            )
        ):
            lines.append(f"{i + 1:4d}  {full:13.6g}  {red:13.6g}  {err:10.3e}")
        captured = ", ".join(f"{x:.3f}" for x in self.captured_mass_fraction)
        lines.append(f"captured effective mass (x, y, z, rx, ry, rz): {captured}")
        return "\n".join(lines)


#: Relative gap in ω² below which two fixed-interface modes count as one degenerate group
#: (a round tube's two bending planes agree to ~1e-12; distinct modes differ by far more).
DEGENERATE_TOLERANCE = 1e-6


def _whole_groups(name, solve, n_modes: int, n_interior: int) -> EigenPairs:
    """``solve(n_modes)``, or more modes when the last one's degenerate group goes on
    beyond it (`craig_bampton`'s rule). Without degeneracy the modes are those of
    ``solve(n_modes)`` itself, bit for bit."""
    pairs = solve(n_modes)
    if n_modes == 0 or n_modes >= n_interior:
        return pairs
    last = pairs.eigenvalues[-1]

    def degenerate(value: float) -> bool:
        return abs(value - last) <= DEGENERATE_TOLERANCE * abs(last)

    count = n_modes
    while True:
        probe = solve(min(count + 2, n_interior))
        kept = n_modes
        while kept < probe.eigenvalues.size and degenerate(probe.eigenvalues[kept]):
            kept += 1
        if kept < probe.eigenvalues.size or probe.eigenvalues.size == n_interior:
            break
        count = kept  # the whole probe is degenerate: the group may go on, look further
    if kept == n_modes:
        return pairs
    warnings.warn(
        f"Craig-Bampton of {name!r}: normal_modes = {n_modes} would split a degenerate group "
        f"of modes at {np.sqrt(last) / (2 * np.pi):.4g} Hz (e.g. a round tube's two bending "
        f"planes); {kept} modes kept, the whole group",
        FlexmmWarning,
        stacklevel=4,
    )
    return EigenPairs(probe.eigenvalues[:kept], probe.vectors[:, :kept])


def craig_bampton(
    body: FEBody,
    boundary_nodes: Sequence[Hashable] | Mapping[Hashable, Iterable[str]],
    n_modes: int,
    *,
    method: EigenMethod = "auto",
) -> CraigBamptonBody:
    """Reduce ``body`` keeping the boundary DOFs and ``n_modes`` fixed-interface modes.

    ``boundary_nodes`` lists boundary nodes (all six DOFs kept) or maps nodes to the DOF names
    kept, e.g. ``{"start": DOF_NAMES, "end": ("ux", "uy", "uz")}``; the others are interior.
    The boundary must hold every rigid-body motion of the body (else K_ii is singular).

    A degenerate group of modes is never split: when mode ``n_modes + 1`` has the frequency
    of mode ``n_modes`` (to `DEGENERATE_TOLERANCE`, e.g. the two bending planes of a round
    tube) the whole group is kept and a `FlexmmWarning` says so. A split pair would keep an
    arbitrary mix of the two planes, which couples them.
    """
    if not isinstance(body, FEBody):
        raise ModelError(f"craig_bampton needs an FEBody, got {type(body).__name__}")
    layout, boundary_dofs = _boundary_layout(body, boundary_nodes)
    interior = free_dof_indices(body.n_dof, np.sort(boundary_dofs))
    if isinstance(n_modes, bool) or not isinstance(n_modes, int | np.integer) or n_modes < 0:
        raise ModelError(f"n_modes must be an integer >= 0, got {n_modes!r}")
    if n_modes > interior.size:
        raise ModelError(
            f"Craig-Bampton of {body.name!r}: asked for {n_modes} fixed-interface modes but the "
            f"interior has only {interior.size} DOFs"
        )
    require_restrained(body, np.sort(boundary_dofs), "Craig-Bampton reduction (boundary DOFs)")
    stiffness = body.stiffness_matrix()
    mass = body.mass_matrix()
    n_boundary = boundary_dofs.size
    if interior.size:
        stiffness_ii = submatrix(stiffness, interior)
        factor = factorize(stiffness_ii, f"interior stiffness K_ii of {body.name!r}")
        coupling = submatrix(stiffness, interior, boundary_dofs).toarray()
        constraint_modes = -factor.solve(coupling)
        pairs = _whole_groups(
            body.name,
            lambda count: lowest_eigenpairs(
                stiffness_ii,
                submatrix(mass, interior),
                count,
                shift=0.0,
                factor=factor,
                method=method,
                description=f"interior stiffness K_ii of {body.name!r}",
            ),
            int(n_modes),
            interior.size,
        )
        n_modes = pairs.eigenvalues.size
    else:  # every DOF is a boundary DOF: T = I
        constraint_modes = np.zeros((0, n_boundary))
        pairs = lowest_eigenpairs(np.zeros((0, 0)), np.zeros((0, 0)), 0)
    if np.any(pairs.eigenvalues <= 0.0):
        raise ModelError(
            f"Craig-Bampton of {body.name!r}: a fixed-interface mode has ω² <= 0, the interior "
            "is not held by the boundary (mechanism)"
        )
    transformation = np.zeros((body.n_dof, n_boundary + int(n_modes)))
    transformation[boundary_dofs, np.arange(n_boundary)] = 1.0
    transformation[interior, :n_boundary] = constraint_modes
    transformation[interior, n_boundary:] = pairs.vectors
    layout += tuple(ReducedCoordinate(n_boundary + j, "modal", mode=j) for j in range(int(n_modes)))
    return CraigBamptonBody(
        body=body,
        layout=layout,
        transformation=transformation,
        reduced_mass=_project(mass, transformation),
        reduced_stiffness=_project(stiffness, transformation),
        reduced_damping=_project(body.damping_matrix(), transformation),
        fixed_interface_frequencies_hz=np.sqrt(pairs.eigenvalues) / (2.0 * np.pi),
        name=f"{body.name} (Craig-Bampton, {n_boundary} boundary DOFs, {n_modes} modes)",
    )


def craig_bampton_diagnostics(
    reduced: CraigBamptonBody,
    n_frequencies: int | None = None,
    *,
    clamped: Iterable[Hashable] = (),
) -> CraigBamptonDiagnostics:
    """Compare the reduced and full models' frequencies with ``clamped`` boundary nodes held,
    and give the fixed-interface modes' effective masses."""
    clamped = tuple((clamped,) if isinstance(clamped, str) else clamped)
    for label in clamped:
        reduced.dof_indices(label)  # a clamped node must be a boundary node of the reduction
    free_reduced = reduced.n_dof - sum(len(reduced.dof_indices(label)) for label in clamped)
    count = min(10, free_reduced) if n_frequencies is None else n_frequencies
    fixed = {
        label: [c.dof for c in reduced.layout if c.node == label and c.dof is not None]
        for label in clamped
    }
    full = natural_modes(reduced.body, count, fixed=fixed)
    red = natural_modes(reduced, count, fixed=fixed)
    errors = np.zeros(count)
    elastic = slice(full.n_rigid, count)
    errors[elastic] = (
        red.frequencies_hz[elastic] - full.frequencies_hz[elastic]
    ) / full.frequencies_hz[elastic]
    com = reduced.mass_properties().center_of_mass
    rigid = reduced.rigid_body_modes(com)[: reduced.n_boundary]
    boundary = slice(0, reduced.n_boundary)
    participation = reduced.reduced_mass[reduced.modal_coordinates, boundary] @ rigid
    total = np.diag(rigid.T @ reduced.reduced_mass[boundary, boundary] @ rigid)
    effective = participation**2
    with np.errstate(invalid="ignore", divide="ignore"):
        captured = np.where(total > 0.0, effective.sum(axis=0) / total, 0.0)
    return CraigBamptonDiagnostics(
        clamped_nodes=clamped,
        full_frequencies_hz=full.frequencies_hz,
        reduced_frequencies_hz=red.frequencies_hz,
        relative_errors=errors,
        n_rigid=full.n_rigid,
        fixed_interface_frequencies_hz=reduced.fixed_interface_frequencies_hz,
        effective_modal_masses=effective,
        captured_mass_fraction=captured,
    )


def _boundary_layout(
    body: FEBody, boundary: Sequence[Hashable] | Mapping[Hashable, Iterable[str]]
) -> tuple[tuple[ReducedCoordinate, ...], np.ndarray]:
    if isinstance(boundary, Mapping):
        items = [
            (label, (dofs,) if isinstance(dofs, str) else tuple(dofs))
            for label, dofs in boundary.items()
        ]
    elif isinstance(boundary, str) or not isinstance(boundary, Iterable):
        items = [(boundary, DOF_NAMES)]
    else:
        items = [(label, DOF_NAMES) for label in boundary]
    if not items:
        raise ModelError(f"Craig-Bampton of {body.name!r}: no boundary node given")
    layout: list[ReducedCoordinate] = []
    seen: set[int] = set()
    for label, dofs in items:
        indices = body.dof_indices(label, dofs)
        for name, full_dof in zip(dofs, indices, strict=True):
            if int(full_dof) in seen:
                raise ModelError(
                    f"Craig-Bampton of {body.name!r}: DOF {name!r} of node {label!r} is listed "
                    "twice in the boundary"
                )
            seen.add(int(full_dof))
            layout.append(
                ReducedCoordinate(
                    len(layout), "boundary", node=label, dof=name, full_dof=int(full_dof)
                )
            )
    return tuple(layout), np.array([c.full_dof for c in layout], dtype=int)


def _project(matrix, transformation: np.ndarray) -> np.ndarray:
    projected = transformation.T @ np.asarray(matrix @ transformation)
    return 0.5 * (projected + projected.T)

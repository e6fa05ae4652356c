"""Fixed DOFs (clamps, supports) of an FE model and the rigid motions they leave free.

A model here is anything with the `LinearStructure` methods: an `FEBody` or a reduced
(Craig-Bampton) body.  The motions its stiffness cannot resist are the rigid-body motions of
each connected part; the fixed DOFs restrain the span of those rows of the rigid-mode matrix,
so the motions left free are its null space (an SVD of a matrix with at most 6 columns per
part: exact and cheap, unlike a numerical rank test of the stiffness itself).
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable, Mapping
from typing import TYPE_CHECKING, Protocol

import numpy as np

from flexmm.errors import ModelError

if TYPE_CHECKING:
    import scipy.sparse as sp

__all__ = [
    "FixedDofs",
    "LinearStructure",
    "fixed_dof_indices",
    "free_dof_indices",
    "require_restrained",
    "unrestrained_rigid_motions",
]

FixedDofs = Mapping[Hashable, Iterable[str]]
_RANK_TOLERANCE = 1e-8  # relative singular value below which a rigid motion counts as free


class LinearStructure(Protocol):
    """What modal, static and buckling analyses need of a model."""

    @property
    def name(self) -> str:
        """For messages."""
        ...

    @property
    def n_dof(self) -> int:
        """Number of coordinates."""
        ...

    def mass_matrix(self) -> sp.spmatrix | np.ndarray:
        """Mass matrix (sparse or dense), ``(n_dof, n_dof)``."""
        ...

    def stiffness_matrix(self) -> sp.spmatrix | np.ndarray:
        """Stiffness matrix (sparse or dense), ``(n_dof, n_dof)``."""
        ...

    def component_rigid_body_modes(self) -> np.ndarray:
        """Rigid modes of each connected part, ``(n_dof, 6 × n_parts)``."""
        ...

    def dof_indices(self, label: Hashable, dofs: Iterable[str] | None = None) -> np.ndarray:
        """Coordinate indices of DOFs ``dofs`` (default all) of node ``label``."""
        ...


def fixed_dof_indices(
    model: LinearStructure, clamped: Iterable[Hashable] = (), fixed: FixedDofs | None = None
) -> np.ndarray:
    """Sorted indices of the DOFs held at zero: all six of each ``clamped`` node plus the
    named DOFs of ``fixed`` (``{node: ("ux", "rz", ...)}``)."""
    if isinstance(clamped, str):
        clamped = (clamped,)
    parts = [model.dof_indices(label) for label in clamped]
    for label, dofs in (fixed or {}).items():
        names = (dofs,) if isinstance(dofs, str) else tuple(dofs)
        parts.append(model.dof_indices(label, names))
    if not parts:
        return np.zeros(0, dtype=int)
    return np.unique(np.concatenate(parts))


def free_dof_indices(n_dof: int, fixed: np.ndarray) -> np.ndarray:
    """Indices of the DOFs not in ``fixed``."""
    mask = np.ones(n_dof, dtype=bool)
    mask[fixed] = False
    return np.flatnonzero(mask)


def unrestrained_rigid_motions(model: LinearStructure, fixed: np.ndarray) -> np.ndarray:
    """Basis ``(n_dof, r)`` of the rigid motions (per connected part) that vanish on ``fixed``.

    These are exact zero-energy modes of the constrained model; r = 0 when it is held.
    """
    modes = model.component_rigid_body_modes()
    scale = np.linalg.norm(modes, axis=0)
    scale[scale == 0.0] = 1.0
    modes = modes / scale
    if fixed.size == 0:
        return modes
    _, singular, right = np.linalg.svd(modes[fixed], full_matrices=True)
    largest = singular.max(initial=0.0)
    rank = int(np.sum(singular > _RANK_TOLERANCE * largest)) if largest > 0.0 else 0
    free = modes @ right[rank:].T
    free[fixed] = 0.0
    return free


def require_restrained(model: LinearStructure, fixed: np.ndarray, purpose: str) -> None:
    """Raise `ModelError` if ``fixed`` leaves a rigid motion (or a free part) of ``model``."""
    free = unrestrained_rigid_motions(model, fixed)
    if free.shape[1] == 0:
        return
    raise ModelError(
        f"{purpose} of {model.name!r}: the stiffness is singular, the fixed DOFs leave "
        f"{free.shape[1]} rigid-body motion(s) free; clamp a node or fix more DOFs so that "
        "every connected part of the body is held"
    )

"""Load vectors: nodal forces and moments, and consistent loads of uniform line loads.

A uniform load w on a beam gives the work-equivalent nodal loads f = ∫ Nᵀ w dx (Przemieniecki
1968, ch. 5): w L/2 per node and ± w L²/12 end moments, exact at the nodes for the cubic beam.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable, Mapping

import numpy as np
from numpy.typing import ArrayLike

from flexmm.fem.beam import consistent_line_load
from flexmm.fem.body import FEBody
from flexmm.fem.constraints import LinearStructure
from flexmm.fem.validation import require_finite_vector

__all__ = ["line_load_vector", "nodal_load_vector"]


def nodal_load_vector(model: LinearStructure, forces: Mapping[Hashable, ArrayLike]) -> np.ndarray:
    """Load vector with ``{node: (fx, fy, fz, mx, my, mz)}`` (N, N·m, body frame) at nodes."""
    load = np.zeros(model.n_dof)
    for label, value in forces.items():
        wrench = require_finite_vector(value, 6, f"load on node {label!r}", "N, N·m")
        load[model.dof_indices(label)] += wrench
    return load


def line_load_vector(
    body: FEBody, force_per_length: ArrayLike, elements: Iterable[int] | None = None
) -> np.ndarray:
    """Consistent load vector of a uniform load (N/m, body frame) on the beams of ``body``.

    ``elements`` are indices into ``body.elements`` (default: every beam).
    """
    w = require_finite_vector(force_per_length, 3, "line load", "N/m")
    geometry = body.beam_geometry
    chosen = np.ones(geometry.element_indices.size, dtype=bool)
    if elements is not None:
        chosen = np.isin(geometry.element_indices, np.fromiter(elements, dtype=int))
    rotations = geometry.rotations[chosen]
    local = consistent_line_load(geometry.lengths[chosen], rotations @ w)
    body_frame = np.einsum("nij,nbi->nbj", rotations, local.reshape(-1, 4, 3)).reshape(-1, 12)
    load = np.zeros(body.n_dof)
    np.add.at(load, geometry.dofs[chosen].ravel(), body_frame.ravel())
    return load

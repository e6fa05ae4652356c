"""Linear buckling: load factors λ with (K + λ K_G) φ = 0 (Przemieniecki 1968, ch. 15).

K_G is the geometric stiffness of a reference set of axial forces; λ K_G then is that of the
forces scaled by λ, and the smallest positive λ is the critical factor (the Euler load for a
column).  Solved as the symmetric-definite problem −K_G φ = μ K φ with μ = 1/λ, K positive
definite on the free DOFs.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable
from dataclasses import dataclass

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from flexmm.errors import ModelError
from flexmm.fem.constraints import (
    FixedDofs,
    LinearStructure,
    fixed_dof_indices,
    free_dof_indices,
    require_restrained,
)
from flexmm.fem.solvers import DENSE_EIGEN_LIMIT, factorize, submatrix

__all__ = ["BucklingModes", "buckling_modes"]


@dataclass(frozen=True, eq=False)
class BucklingModes:
    """Buckling load factors and shapes.

    Attributes:
        load_factors: positive λ, ascending: the reference axial forces times λ buckle.
            Fewer than asked when fewer exist (e.g. forces mostly in tension).
        shapes: ``(n_dof, n)`` buckling shapes, zero on fixed DOFs, unit maximum entry.
        fixed_dofs: indices of the DOFs held at zero.
    """

    load_factors: np.ndarray
    shapes: np.ndarray
    fixed_dofs: np.ndarray


def buckling_modes(
    model: LinearStructure,
    geometric_stiffness,
    n_modes: int = 1,
    *,
    clamped: Iterable[Hashable] = (),
    fixed: FixedDofs | None = None,
) -> BucklingModes:
    """The ``n_modes`` smallest positive buckling factors of K + λ K_G (``geometric_stiffness``
    of the reference axial forces, e.g. ``body.geometric_stiffness_matrix(-1.0)``)."""
    fixed_dofs = fixed_dof_indices(model, clamped, fixed)
    require_restrained(model, fixed_dofs, "buckling analysis")
    free = free_dof_indices(model.n_dof, fixed_dofs)
    if isinstance(n_modes, bool) or not isinstance(n_modes, int | np.integer) or n_modes < 1:
        raise ModelError(f"n_modes must be an integer >= 1, got {n_modes!r}")
    if n_modes > free.size:
        raise ModelError(f"asked for {n_modes} buckling modes but only {free.size} DOFs are free")
    stiffness = submatrix(model.stiffness_matrix(), free)
    negative_geometric = -submatrix(geometric_stiffness, free)
    if free.size <= DENSE_EIGEN_LIMIT or n_modes >= free.size // 2:
        dense_k = stiffness.toarray() if sp.issparse(stiffness) else stiffness
        dense_g = (
            negative_geometric.toarray() if sp.issparse(negative_geometric) else negative_geometric
        )
        try:
            mu, vectors = la.eigh(
                dense_g, dense_k, subset_by_index=[free.size - n_modes, free.size - 1]
            )
        except la.LinAlgError:
            raise ModelError(
                f"stiffness of {model.name!r} is not positive definite on the free DOFs"
            ) from None
    else:
        factor = factorize(stiffness, f"stiffness of {model.name!r} on the free DOFs")
        inverse = spla.LinearOperator(stiffness.shape, matvec=factor.solve, dtype=float)
        mu, vectors = spla.eigsh(
            sp.csc_matrix(negative_geometric),
            n_modes,
            sp.csc_matrix(stiffness),
            which="LA",
            Minv=inverse,
        )
    scale = np.abs(mu).max(initial=0.0)
    positive = mu > 1e-12 * scale if scale > 0.0 else np.zeros(mu.shape, dtype=bool)
    order = np.argsort(-mu[positive])
    factors = 1.0 / mu[positive][order]
    shapes = np.zeros((model.n_dof, factors.size))
    chosen = vectors[:, positive][:, order]
    if chosen.size:
        shapes[free] = chosen / np.abs(chosen).max(axis=0)
    return BucklingModes(factors, shapes, fixed_dofs)

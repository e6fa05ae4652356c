"""Linear static solution K u = f of a full or reduced model under fixed DOFs.

Optionally with a geometric stiffness added, (K + K_G) u = f, for a structure pre-loaded by
axial forces (Przemieniecki 1968, ch. 15).
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from flexmm.errors import ModelError
from flexmm.fem.constraints import (
    FixedDofs,
    LinearStructure,
    fixed_dof_indices,
    free_dof_indices,
    require_restrained,
)
from flexmm.fem.solvers import factorize, submatrix

__all__ = ["StaticSolution", "solve_static"]


@dataclass(frozen=True, eq=False)
class StaticSolution:
    """Static response.

    Attributes:
        displacement: ``(n_dof,)`` in the model's coordinates (m, rad), zero on fixed DOFs.
        reactions: ``(n_dof,)`` support forces on the fixed DOFs (N, N·m), zero elsewhere.
        fixed_dofs: indices of the DOFs held at zero.
    """

    displacement: np.ndarray
    reactions: np.ndarray
    fixed_dofs: np.ndarray


def solve_static(
    model: LinearStructure,
    load: ArrayLike,
    *,
    clamped: Iterable[Hashable] = (),
    fixed: FixedDofs | None = None,
    geometric_stiffness=None,
) -> StaticSolution:
    """Solve (K [+ K_G]) u = f with ``clamped`` nodes and ``fixed`` DOFs held at zero.

    ``load`` is a full load vector in the model's coordinates (see `nodal_load_vector`,
    `line_load_vector`); ``geometric_stiffness`` an optional matrix of the same size.
    """
    f = np.asarray(load, dtype=float)
    if f.shape != (model.n_dof,) or not np.all(np.isfinite(f)):
        raise ModelError(
            f"load on {model.name!r} must be {model.n_dof} finite values, got shape {f.shape}"
        )
    fixed_dofs = fixed_dof_indices(model, clamped, fixed)
    require_restrained(model, fixed_dofs, "static solution")
    stiffness = model.stiffness_matrix()
    if geometric_stiffness is not None:
        if geometric_stiffness.shape != stiffness.shape:
            raise ModelError(
                f"geometric stiffness of shape {geometric_stiffness.shape} does not match the "
                f"model's {stiffness.shape}"
            )
        stiffness = stiffness + geometric_stiffness
    free = free_dof_indices(model.n_dof, fixed_dofs)
    factor = factorize(submatrix(stiffness, free), f"stiffness of {model.name!r} on the free DOFs")
    displacement = np.zeros(model.n_dof)
    displacement[free] = factor.solve(f[free])
    reactions = np.zeros(model.n_dof)
    reactions[fixed_dofs] = (np.asarray(stiffness @ displacement) - f)[fixed_dofs]
    return StaticSolution(displacement, reactions, fixed_dofs)

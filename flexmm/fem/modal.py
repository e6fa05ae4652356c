"""Natural frequencies and mode shapes of a full or reduced model under any fixed DOFs.

Solves K φ = ω² M φ on the free DOFs (Bathe, "Finite Element Procedures", 1996, ch. 10/11).
The rigid-body motions the fixed DOFs leave free (all six, per connected part, for a free-free
body) are returned exactly, with ω = 0 and the shapes of `unrestrained_rigid_motions`
M-orthonormalised; the elastic modes come from a shift-invert solve at a small negative shift
−σ so that (K + σ M) is regular, and are made M-orthogonal to the rigid ones.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable
from dataclasses import dataclass

import numpy as np

from flexmm.errors import ModelError
from flexmm.fem.constraints import (
    FixedDofs,
    LinearStructure,
    fixed_dof_indices,
    free_dof_indices,
    require_restrained,
    unrestrained_rigid_motions,
)
from flexmm.fem.solvers import EigenMethod, lowest_eigenpairs, submatrix

__all__ = ["NaturalModes", "natural_modes"]

# Negative shift, relative to the largest diagonal ratio K_ii/M_ii (≈ the highest ω²): far
# above round-off (ε ≈ 2e-16) so K + σM factorises, far below the elastic ω² of interest.
_SHIFT_FRACTION = 1e-10


@dataclass(frozen=True, eq=False)
class NaturalModes:
    """Natural modes of a model under some fixed DOFs.

    Attributes:
        frequencies_hz: f = ω/2π, ascending, Hz; the first ``n_rigid`` are exactly 0.
        angular_frequencies: ω, rad/s.
        shapes: ``(n_dof, n_modes)`` mass-normalised shapes in the model's coordinates, zero
            on the fixed DOFs.
        n_rigid: number of rigid-body (zero-frequency) modes at the start.
        fixed_dofs: indices of the DOFs held at zero.
    """

    frequencies_hz: np.ndarray
    angular_frequencies: np.ndarray
    shapes: np.ndarray
    n_rigid: int
    fixed_dofs: np.ndarray

    @property
    def elastic_frequencies_hz(self) -> np.ndarray:
        """Frequencies of the elastic (non-rigid) modes, Hz."""
        return self.frequencies_hz[self.n_rigid :]


def natural_modes(
    model: LinearStructure,
    n_modes: int,
    *,
    clamped: Iterable[Hashable] = (),
    fixed: FixedDofs | None = None,
    geometric_stiffness=None,
    method: EigenMethod = "auto",
) -> NaturalModes:
    """The ``n_modes`` lowest natural modes of ``model`` with ``clamped`` nodes (all six DOFs)
    and ``fixed`` DOFs held; nothing held gives the free-free modes, six rigid ones first.

    ``geometric_stiffness`` (a K_G of the model's size) pre-stresses the model: K + K_G.  A
    pre-stressed model must be held, since its rigid rotations are no longer free of energy.
    """
    fixed_dofs = fixed_dof_indices(model, clamped, fixed)
    free = free_dof_indices(model.n_dof, fixed_dofs)
    stiffness = model.stiffness_matrix()
    if geometric_stiffness is not None:
        require_restrained(model, fixed_dofs, "modal analysis with a geometric stiffness")
        if geometric_stiffness.shape != stiffness.shape:
            raise ModelError(
                f"geometric stiffness of shape {geometric_stiffness.shape} does not match the "
                f"model's {stiffness.shape}"
            )
        stiffness = stiffness + geometric_stiffness
    if isinstance(n_modes, bool) or not isinstance(n_modes, int | np.integer) or n_modes < 1:
        raise ModelError(f"n_modes must be an integer >= 1, got {n_modes!r}")
    if n_modes > free.size:
        raise ModelError(
            f"asked for {n_modes} modes of {model.name!r} but it has only {free.size} free DOFs"
        )
    stiffness = submatrix(stiffness, free)
    mass = submatrix(model.mass_matrix(), free)
    rigid = unrestrained_rigid_motions(model, fixed_dofs)[free]
    n_rigid = rigid.shape[1]
    if n_rigid:
        gram = rigid.T @ np.asarray(mass @ rigid)
        try:
            factor = np.linalg.cholesky(0.5 * (gram + gram.T))
        except np.linalg.LinAlgError:
            raise ModelError(
                f"{model.name!r}: the rigid-body motions have no positive mass "
                "(mass matrix not positive definite)"
            ) from None
        rigid = np.linalg.solve(factor, rigid.T).T
    n_elastic = max(n_modes - n_rigid, 0)
    scale = _eigenvalue_scale(stiffness, mass)
    if n_elastic:
        shift = -_SHIFT_FRACTION * scale if n_rigid else 0.0
        n_pairs = min(n_rigid + n_elastic, free.size)
        pairs = lowest_eigenpairs(
            stiffness,
            mass,
            n_pairs,
            shift=shift,
            method=method,
            description=f"stiffness of {model.name!r} on the free DOFs",
        )
        eigenvalues = pairs.eigenvalues[n_rigid:]
        elastic = pairs.vectors[:, n_rigid:]
        if n_rigid:
            elastic = elastic - rigid @ (rigid.T @ np.asarray(mass @ elastic))
            elastic = elastic / np.sqrt(np.einsum("ij,ij->j", elastic, np.asarray(mass @ elastic)))
        tolerance = _SHIFT_FRACTION * scale
        if np.any(eigenvalues < -tolerance):
            raise ModelError(
                f"{model.name!r}: negative eigenvalue {eigenvalues.min():.3g} (rad/s)²: the "
                "stiffness matrix is not positive semi-definite"
            )
        eigenvalues = np.maximum(eigenvalues, 0.0)
    else:
        eigenvalues = np.zeros(0)
        elastic = np.zeros((free.size, 0))
    n_rigid_kept = min(n_rigid, n_modes)
    omega = np.concatenate([np.zeros(n_rigid_kept), np.sqrt(eigenvalues)])
    shapes = np.zeros((model.n_dof, n_modes))
    shapes[free] = np.hstack([rigid[:, :n_rigid_kept], elastic])
    return NaturalModes(omega / (2.0 * np.pi), omega, shapes, n_rigid_kept, fixed_dofs)


def _eigenvalue_scale(stiffness, mass) -> float:
    k = np.asarray(stiffness.diagonal())
    m = np.asarray(mass.diagonal())
    ratios = k[m > 0.0] / m[m > 0.0]
    return float(ratios.max(initial=0.0)) or 1.0

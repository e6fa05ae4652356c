"""Linear solvers of the FE library: factorisation, lowest eigenpairs, definiteness.

Sparse matrices are factorised once with SuperLU (`scipy.sparse.linalg.splu`) and the
factor is reused: for the static solves of Craig-Bampton constraint modes and as the
shift-invert operator (K − σ M)⁻¹ of ARPACK's Lanczos (`scipy.sparse.linalg.eigsh`, mode 3),
which converges to the eigenvalues nearest σ in a few dozen solves.  Problems of a few hundred
DOFs go to dense LAPACK (`scipy.linalg.eigh`), faster there and exact in its subset.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, cast

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from flexmm.errors import ModelError

__all__ = [
    "DENSE_EIGEN_LIMIT",
    "EigenMethod",
    "EigenPairs",
    "Factorization",
    "factorize",
    "is_positive_definite",
    "lowest_eigenpairs",
    "submatrix",
]

EigenMethod = Literal["auto", "dense", "sparse"]
DENSE_EIGEN_LIMIT = 400  # DOFs; LAPACK on all eigenpairs beats ARPACK's overhead below this


@dataclass(frozen=True, eq=False)
class EigenPairs:
    """Eigenpairs of K φ = λ M φ, ascending λ, vectors M-normalised (φᵀ M φ = 1)."""

    eigenvalues: np.ndarray
    vectors: np.ndarray


class Factorization:
    """A factorisation of a square matrix, sparse (SuperLU) or dense (LAPACK LU)."""

    def __init__(self, matrix: sp.spmatrix | np.ndarray, description: str):
        self.description = description
        self.shape = matrix.shape
        if sp.issparse(matrix):
            try:
                self._lu = spla.splu(sp.csc_matrix(matrix))
            except RuntimeError as exc:
                raise ModelError(_singular_message(description, str(exc))) from None
            self._dense = None
        else:
            dense = np.asarray(matrix, dtype=float)
            lu, pivots = la.lu_factor(dense, check_finite=True)
            if np.any(np.diag(lu) == 0.0):
                raise ModelError(_singular_message(description, "zero pivot"))
            self._dense = (lu, pivots)
            self._lu = None

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """x with A x = rhs (rhs of shape (n,) or (n, m))."""
        rhs = np.asarray(rhs, dtype=float)
        if self._lu is not None:
            x = self._lu.solve(rhs)
        else:
            x = la.lu_solve(self._dense, rhs)
        if not np.all(np.isfinite(x)):
            raise ModelError(_singular_message(self.description, "non-finite solution"))
        return x


def factorize(matrix: sp.spmatrix | np.ndarray, description: str) -> Factorization:
    """Factorise ``matrix``; a singular one raises `ModelError` naming ``description``."""
    return Factorization(matrix, description)


def lowest_eigenpairs(
    stiffness: sp.spmatrix | np.ndarray,
    mass: sp.spmatrix | np.ndarray,
    n_pairs: int,
    *,
    shift: float = 0.0,
    factor: Factorization | None = None,
    method: EigenMethod = "auto",
    description: str = "stiffness matrix",
) -> EigenPairs:
    """The ``n_pairs`` eigenpairs of K φ = λ M φ nearest ``shift`` (σ ≤ the lowest λ).

    Sparse path: `eigsh` in shift-invert mode with ``factor`` (of K − σ M, computed if not
    given).  Dense path (small problems or ``method="dense"``): `scipy.linalg.eigh`.
    """
    n = stiffness.shape[0]
    if n_pairs == 0:
        return EigenPairs(np.zeros(0), np.zeros((n, 0)))
    use_dense = method == "dense" or (
        method == "auto" and (n <= DENSE_EIGEN_LIMIT or n_pairs >= n // 2)
    )
    if method == "sparse" and n_pairs >= n - 1:
        raise ModelError(
            f"sparse eigensolver needs fewer than {n - 1} modes for {n} DOFs, asked {n_pairs}"
        )
    if use_dense:
        k = _dense(stiffness)
        m = _dense(mass)
        try:
            values, vectors = la.eigh(k, m, subset_by_index=[0, n_pairs - 1])
        except la.LinAlgError as exc:
            raise ModelError(
                "mass matrix is not positive definite on the free DOFs (a DOF without mass, "
                f"or a negative mass correction): {exc}"
            ) from None
    else:
        k = sp.csc_matrix(stiffness)
        m = sp.csc_matrix(mass)
        if factor is None:
            factor = factorize(k - shift * m if shift else k, description)
        operator = spla.LinearOperator((n, n), matvec=factor.solve, dtype=float)
        try:
            values, vectors = spla.eigsh(k, n_pairs, m, sigma=shift, which="LM", OPinv=operator)
        except spla.ArpackNoConvergence as exc:
            raise ModelError(
                f"eigensolver did not converge for {n_pairs} modes of {description}: {exc}"
            ) from None
    order = np.argsort(values)
    values, vectors = values[order], vectors[:, order]
    if not (np.all(np.isfinite(values)) and np.all(np.isfinite(vectors))):
        raise ModelError(f"eigensolver returned non-finite modes for {description}")
    modal_mass = np.einsum("ij,ij->j", vectors, np.asarray(mass @ vectors))
    if np.any(modal_mass <= 0.0):
        raise ModelError("mass matrix is not positive definite: a mode has modal mass <= 0")
    vectors = vectors / np.sqrt(modal_mass)
    # Deterministic signs: the largest entry of each mode is positive.
    peak = vectors[np.argmax(np.abs(vectors), axis=0), np.arange(vectors.shape[1])]
    return EigenPairs(values, vectors * np.where(peak < 0.0, -1.0, 1.0))


def is_positive_definite(matrix: sp.spmatrix | np.ndarray) -> bool:
    """True when the symmetric ``matrix`` is positive definite.

    Small matrices: dense Cholesky.  Large sparse ones: an LDLᵀ-like SuperLU factorisation
    with diagonal pivots and a symmetric ordering, whose pivot signs give the inertia
    (Sylvester's law); falls back to the lowest eigenvalue if SuperLU permutes asymmetrically.
    """
    n = matrix.shape[0]
    if not sp.issparse(matrix) or n <= 3000:
        try:
            np.linalg.cholesky(_dense(matrix))
        except np.linalg.LinAlgError:
            return False
        return True
    csc = sp.csc_matrix(matrix)
    try:
        lu = spla.splu(
            csc,
            permc_spec="MMD_AT_PLUS_A",
            diag_pivot_thresh=0.0,
            options={"SymmetricMode": True},
        )
    except RuntimeError:
        return False
    if np.array_equal(lu.perm_r, lu.perm_c):
        return bool(np.all(lu.U.diagonal() > 0.0))
    lowest = spla.eigsh(csc, 1, which="SA", return_eigenvectors=False)
    return bool(lowest[0] > 0.0)


def submatrix(matrix: sp.spmatrix | np.ndarray, rows: np.ndarray, cols: np.ndarray | None = None):
    """``matrix[rows][:, cols]`` for a sparse (result CSC) or dense matrix."""
    cols = rows if cols is None else cols
    if sp.issparse(matrix):
        return sp.csr_matrix(matrix)[rows][:, cols].tocsc()
    return np.asarray(matrix)[np.ix_(rows, cols)]


def _dense(matrix: sp.spmatrix | np.ndarray) -> np.ndarray:
    if sp.issparse(matrix):
        return cast("sp.spmatrix", matrix).toarray()
    return np.asarray(matrix, dtype=float)


def _singular_message(description: str, detail: str) -> str:
    return (
        f"{description} is singular ({detail}): the structure can move without strain. "
        "Fix more DOFs (or boundary nodes) so no rigid-body motion or mechanism is left free"
    )

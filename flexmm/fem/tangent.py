"""Exact derivatives of FE matrices and of their Craig-Bampton reduction.

Design sensitivities (`flexmm.dynamics.sensitivity`) need dK/dp and dM/dp of a tube body for
a design parameter p (diameter, wall, modulus, density, joint stiffness) and the derivative
of everything built from them. Three tools, each exact to round-off:

* **Complex step** for closed-form arithmetic (section, beam element matrices, products):
  f(x + i h ẋ) = f(x) + i h f′(x) ẋ + O(h²), so Im f / h with h = `COMPLEX_STEP` (1e-30) is
  the directional derivative with no subtractive cancellation (Squire & Trapp, SIAM Rev. 40
  (1998) 110-112; Martins, Sturdza & Alonso, ACM TOMS 29 (2003) 245-262). LU solves and
  products are analytic, so they carry it; eigen-solvers and Cholesky conjugate, so they are
  differentiated by formula instead:
* **Craig-Bampton** (`craig_bampton_tangent`): Ψ = −K_ii⁻¹ K_ib gives
  dΨ = −K_ii⁻¹ (dK_ib + dK_ii Ψ); the kept fixed-interface modes φ_i (K_ii φ = λ M_ii φ,
  φᵀ M φ = 1) have (Nelson's modal expansion over the full interior basis, e.g. Fox & Kapoor,
  AIAA J. 6 (1968) 2426-2429)

      dφ_i = Σ_{j ∉ G(i)} φ_j φ_jᵀ (dK − λ_i dM) φ_i / (λ_i − λ_j) − ½ Σ_{j ∈ G(i)} φ_j φ_jᵀ dM φ_i,

  G(i) the degenerate group of i (kept whole by `craig_bampton`). Within a group the basis
  is free; this choice keeps ΦᵀMΦ = I to first order, and everything the reduced model
  predicts depends on the span of T only (Rayleigh-Ritz), not on that basis.
* **Modal damping** (`modal_damping_tangent`): C = 2ζ M (M⁻¹K)^½ = 2ζ L A^½ Lᵀ with M = L Lᵀ
  and A = L⁻¹ K L⁻ᵀ = Q Ω² Qᵀ; the square root's derivative is Daleckii-Krein's,
  dA^½ = Q [(Qᵀ dA Q)_ij / (ω_i + ω_j)] Qᵀ, defined for repeated frequencies too, and the
  Cholesky factor's dL = L Φ(L⁻¹ dM L⁻ᵀ) (Φ: lower triangle, half diagonal; Murray 2016).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.linalg
import scipy.sparse as sp

from flexmm.errors import ModelError
from flexmm.fem.beam import Beam, BeamProperties, properties_from_values
from flexmm.fem.body import FEBody
from flexmm.fem.craig_bampton import DEGENERATE_TOLERANCE, CraigBamptonBody
from flexmm.fem.section import tube_section_numbers
from flexmm.fem.tuning import NonstructuralParts

__all__ = [
    "COMPLEX_STEP",
    "craig_bampton_tangent",
    "dense_limit",
    "imag_part",
    "modal_damping_tangent",
    "tube_properties",
]

#: The complex step h: far below round-off of any real part, far above underflow.
COMPLEX_STEP = 1e-30

#: Largest interior (DOFs) whose full eigenbasis the mode derivatives expand over (dense
#: eigh: 2,000 DOFs take about a second and 32 MB).
_DENSE_LIMIT = 2000


def dense_limit() -> int:
    """The largest interior size `craig_bampton_tangent` handles (dense eigenbasis)."""
    return _DENSE_LIMIT


def imag_part(value: Any) -> Any:
    """Im(value) / `COMPLEX_STEP`: the derivative a complex-step evaluation carries."""
    if sp.issparse(value):
        return value.imag / COMPLEX_STEP
    return np.imag(value) / COMPLEX_STEP


def tube_properties(
    body: FEBody,
    outer_diameter: complex | float,
    inner_diameter: complex | float,
    youngs_modulus: complex | float,
    poisson_ratio: float,
    density: complex | float,
    parts: NonstructuralParts | None = None,
) -> BeamProperties:
    """The per-length properties of ``body``'s beams as round tubes of these values (m, Pa,
    kg/m³), with the beams' own nonstructural mass and flags: `circular_tube` and
    `flexmm.fem.Material.from_poisson_ratio` by the same arithmetic, so complex values give
    complex-step derivatives. ``parts``: the nonstructural parts the bare tube carries, whose
    j follows the section (`NonstructuralParts.polar_inertia_on`)."""
    beams = [e for e in body.elements if isinstance(e, Beam)]
    if not beams:
        raise ModelError(f"FE body {body.name!r} has no beams to carry a tube")
    area, second, kappa = tube_section_numbers(outer_diameter, inner_diameter, poisson_ratio)
    ones = np.ones(len(beams))
    shear = np.array([1.0 if b.shear else 0.0 for b in beams])
    young = youngs_modulus * ones
    return properties_from_values(
        young=young,
        shear_modulus=young / (2.0 * (1.0 + poisson_ratio)),
        density=density * ones,
        area=area * ones,
        second_moment_y=second * ones,
        second_moment_z=second * ones,
        torsion_constant=2.0 * second * ones,
        polar_moment=2.0 * second * ones,
        kappa_y=kappa * shear,
        kappa_z=kappa * shear,
        beams=beams,
        nonstructural_polar=None
        if parts is None
        else parts.polar_inertia_on(2.0 * second / area) * ones,
    )


def _interior(reduced: CraigBamptonBody) -> tuple[np.ndarray, np.ndarray]:
    boundary = reduced.boundary_dofs
    interior = np.setdiff1d(np.arange(reduced.body.n_dof), boundary)
    return boundary, interior


def craig_bampton_tangent(reduced: CraigBamptonBody, d_stiffness: Any, d_mass: Any) -> np.ndarray:
    """dT of the Craig-Bampton transformation T of ``reduced`` (dense, body DOFs x reduced
    coordinates) for the derivatives dK, dM of its body's matrices (see module docstring)."""
    body = reduced.body
    boundary, interior = _interior(reduced)
    n_b = reduced.n_boundary
    d_k = (
        sp.csr_matrix(d_stiffness).toarray()
        if sp.issparse(d_stiffness)
        else np.asarray(d_stiffness)
    )
    d_m = sp.csr_matrix(d_mass).toarray() if sp.issparse(d_mass) else np.asarray(d_mass)
    out = np.zeros_like(reduced.transformation)
    if interior.size == 0:
        return out
    if interior.size > _DENSE_LIMIT:
        raise ModelError(
            f"design sensitivities of {body.name!r}: its interior has {interior.size} DOFs, "
            f"more than the {_DENSE_LIMIT} whose full eigenbasis the mode derivatives expand "
            "over; use fewer elements for a design study"
        )
    k = body.stiffness_matrix().toarray()
    m = body.mass_matrix().toarray()
    k_ii, m_ii = k[np.ix_(interior, interior)], m[np.ix_(interior, interior)]
    psi = reduced.transformation[interior, :n_b]
    d_kii = d_k[np.ix_(interior, interior)]
    d_mii = d_m[np.ix_(interior, interior)]
    rhs = d_k[np.ix_(interior, boundary)] + d_kii @ psi
    out[interior, :n_b] = -scipy.linalg.solve(k_ii, rhs, assume_a="sym")
    phi = reduced.transformation[interior, n_b:]
    if phi.shape[1]:
        values, basis = scipy.linalg.eigh(k_ii, m_ii)
        kept = np.einsum("ij,ij->j", phi, k_ii @ phi)  # λ_i = φ_iᵀ K φ_i (φᵀMφ = 1)
        d_phi = np.zeros_like(phi)
        mass_phi = d_mii @ phi
        for i, lam in enumerate(kept):
            gap = lam - values
            outside = np.abs(gap) > DEGENERATE_TOLERANCE * abs(lam)
            group = np.flatnonzero(np.abs(kept - lam) <= DEGENERATE_TOLERANCE * abs(lam))
            residual = d_kii @ phi[:, i] - lam * mass_phi[:, i]
            coefficients = (basis[:, outside].T @ residual) / gap[outside]
            d_phi[:, i] = basis[:, outside] @ coefficients
            d_phi[:, i] -= 0.5 * phi[:, group] @ (phi[:, group].T @ mass_phi[:, i])
        out[interior, n_b:] = d_phi
    return out


def modal_damping_tangent(
    mass: np.ndarray,
    stiffness: np.ndarray,
    d_mass: np.ndarray,
    d_stiffness: np.ndarray,
    zeta: float,
) -> np.ndarray:
    """d C of C = 2ζ M (M⁻¹K)^½ (ζ in every mode of (K, M), both symmetric, M ≻ 0, K ≻ 0) for
    the derivatives dM, dK (see module docstring)."""
    lower = np.linalg.cholesky(mass)
    inv = scipy.linalg.solve_triangular(lower, np.eye(len(mass)), lower=True)
    a = inv @ stiffness @ inv.T
    a = 0.5 * (a + a.T)
    squares, q = np.linalg.eigh(a)
    if squares.min() <= 0.0:
        raise ModelError("modal damping: the stiffness is not positive definite")
    omega = np.sqrt(squares)
    root = (q * omega) @ q.T
    x = inv @ d_mass @ inv.T
    d_lower = lower @ (np.tril(x, -1) + 0.5 * np.diag(np.diag(x)))
    d_inv = -inv @ d_lower @ inv
    d_a = d_inv @ stiffness @ inv.T + inv @ d_stiffness @ inv.T + inv @ stiffness @ d_inv.T
    d_a = 0.5 * (d_a + d_a.T)
    d_root = q @ ((q.T @ d_a @ q) / (omega[:, None] + omega[None, :])) @ q.T
    d_c = d_lower @ root @ lower.T + lower @ d_root @ lower.T + lower @ root @ d_lower.T
    return 2.0 * zeta * 0.5 * (d_c + d_c.T)

"""Fixed-step implicit integration of ``M(t) x'' + C(t) x' + K(t) x = F(t)``.

Newmark's average-acceleration method (β = 1/4, γ = 1/2; Newmark 1959): second-order
accurate, unconditionally stable and free of numerical damping for linear systems — suited to
stiff linear time-varying systems whose stiff modes (joint servo, suspension, link bending)
are far above the manoeuvre's frequencies. Each step solves

    (M + γ h C + β h² K)_{n+1} a_{n+1} = F_{n+1} − C_{n+1} ṽ − K_{n+1} x̃,
    x̃ = x_n + h v_n + (1/2 − β) h² a_n,   ṽ = v_n + (1 − γ) h a_n.

Coordinates listed as ``prescribed`` are held at zero (a joint driven kinematically along
its command); the forces that hold them are returned.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from flexmm.dynamics.perturbation import LinearTerms
from flexmm.errors import DivergenceError

__all__ = ["Trajectory", "integrate_newmark"]


@dataclass(frozen=True)
class Trajectory:
    """Integrated perturbation history.

    Attributes:
        t: (n,) s; x, v, a: (n, size) coordinates, rates, accelerations (SI);
        constraint_force: (n, size) forces holding the prescribed coordinates (zero elsewhere).
    """

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    a: np.ndarray
    constraint_force: np.ndarray


def _solve(matrix: np.ndarray, rhs: np.ndarray, t: float, step: int) -> np.ndarray:
    if matrix.size == 0:  # every coordinate prescribed
        return rhs.copy()
    try:
        with warnings.catch_warnings():
            # singularity is checked below and reported as a DivergenceError
            warnings.simplefilter("ignore", scipy.linalg.LinAlgWarning)
            lu = scipy.linalg.lu_factor(matrix, check_finite=True)
    except (ValueError, scipy.linalg.LinAlgError) as exc:
        raise DivergenceError(
            t, step, "system matrix", float("nan"), "the system matrix is singular or not finite"
        ) from exc
    if np.min(np.abs(np.diag(lu[0]))) <= 1e-14 * np.max(np.abs(np.diag(lu[0]))):
        raise DivergenceError(
            t,
            step,
            "system matrix",
            float("inf"),
            "the system matrix is singular: a coordinate has no mass and no stiffness",
        )
    return scipy.linalg.lu_solve(lu, rhs)


def integrate_newmark(
    terms: Callable[[float], LinearTerms],
    x0: np.ndarray,
    v0: np.ndarray,
    t_end: float,
    step: float,
    *,
    prescribed: np.ndarray | None = None,
    bound: float = 1e6,
    names: tuple[str, ...] | None = None,
    progress: Callable[[float], None] | None = None,
) -> Trajectory:
    """Integrate from t = 0 to ``t_end`` with fixed ``step`` (s).

    Raises:
        DivergenceError: a state becomes non-finite or exceeds ``bound`` in magnitude.
    """
    if not (np.isfinite(step) and step > 0):
        raise ValueError(f"step must be positive, got {step}")
    n_steps = max(1, round(t_end / step))
    times = np.arange(n_steps + 1) * step
    n = len(x0)
    fixed = np.zeros(n, dtype=bool)
    if prescribed is not None:
        fixed[np.asarray(prescribed, dtype=int)] = True
    free = ~fixed
    beta, gamma = 0.25, 0.5
    x = np.zeros((n_steps + 1, n))
    v = np.zeros((n_steps + 1, n))
    acc = np.zeros((n_steps + 1, n))
    reaction = np.zeros((n_steps + 1, n))
    x[0, free] = np.asarray(x0)[free]
    v[0, free] = np.asarray(v0)[free]
    first = terms(0.0)
    rhs = first.F - first.C @ v[0] - first.K @ x[0]
    acc[0, free] = _solve(first.M[np.ix_(free, free)], rhs[free], 0.0, 0)
    reaction[0] = first.M @ acc[0] - rhs
    h = step
    for k in range(n_steps):
        tk = times[k + 1]
        m = terms(tk)
        x_pred = x[k] + h * v[k] + (0.5 - beta) * h * h * acc[k]
        v_pred = v[k] + (1 - gamma) * h * acc[k]
        lhs = m.M + gamma * h * m.C + beta * h * h * m.K
        rhs = m.F - m.C @ v_pred - m.K @ x_pred
        a_new = np.zeros(n)
        a_new[free] = _solve(lhs[np.ix_(free, free)], rhs[free], tk, k + 1)
        acc[k + 1] = a_new
        x[k + 1] = x_pred + beta * h * h * a_new
        v[k + 1] = v_pred + gamma * h * a_new
        reaction[k + 1] = m.M @ a_new + m.C @ v[k + 1] + m.K @ x[k + 1] - m.F
        worst = int(np.argmax(np.abs(x[k + 1])))
        size = float(np.abs(x[k + 1, worst]))
        if not (np.all(np.isfinite(x[k + 1])) and np.all(np.isfinite(v[k + 1]))) or size > bound:
            label = names[worst] if names else worst
            raise DivergenceError(
                tk, k + 1, label, size, "the step may be too large or the controller gains unstable"
            )
        if progress is not None:
            progress((k + 1) / n_steps)
    reaction[:, free] = 0.0
    return Trajectory(times, x, v, acc, reaction)

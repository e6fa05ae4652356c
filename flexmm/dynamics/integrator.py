"""Fixed-step implicit integration of ``M(t) x'' + C(t) x' + K(t) x = F(t)``.

Newmark's average-acceleration method (β = 1/4, γ = 1/2; Newmark 1959): second-order
accurate, unconditionally stable and free of numerical damping for linear systems — suited to
stiff linear time-varying systems whose stiff modes (joint servo, suspension, link bending)
are far above the manoeuvre's frequencies. Each step solves

    (M + γ h C + β h² K)_{n+1} a_{n+1} = F_{n+1} − C_{n+1} ṽ − K_{n+1} x̃,
    x̃ = x_n + h v_n + (1/2 − β) h² a_n,   ṽ = v_n + (1 − γ) h a_n.

Coordinates listed as ``prescribed`` are held at zero (a joint driven kinematically along
its command); the forces that hold them are returned.

With nonlinear terms (`flexmm.dynamics.nonlinear.NonlinearForce`, extra forces f(x, v) on
the right-hand side) the march goes step by step and each step solves

    R(a) = M a + C v + K x − F − Σ f(x, v) = 0,   x = x̃ + β h² a,  v = ṽ + γ h a,

by Newton's method from the previous acceleration, with the Jacobian
M + γh(C − ∂f/∂v) + βh²(K − ∂f/∂x) (the precomputed linear one where the Jacobians of f
are zero), until ‖R‖∞ ≤ tol × the force scale (the largest of ‖M a‖, ‖C v‖, ‖K x‖, ‖F‖,
‖f‖), at most ``max_iter`` iterations.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from flexmm.dynamics.nonlinear import NonlinearForce
from flexmm.dynamics.perturbation import LinearTerms, TermHistory
from flexmm.errors import DivergenceError


class RowTerms(Protocol):
    """Terms whose rows of M, C, K can be taken at every instant (`TermHistory`, the
    streaming engine's `BlockTerms`)."""

    @property
    def F(self) -> np.ndarray: ...

    def rows(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...


__all__ = ["Trajectory", "integrate_history", "integrate_newmark", "prescribed_reaction"]


@dataclass(frozen=True)
class Trajectory:
    """Integrated perturbation history.

    Attributes:
        t: (n,) s; x, v, a: (n, size) coordinates, rates, accelerations (SI);
        constraint_force: (n, size) forces holding the prescribed coordinates (zero elsewhere).
        nonlinear_force: (n, size) Σ f of the nonlinear terms (None without them).
        newton_iterations: (n,) Newton iterations of each step (None without nonlinear
            terms; 0 at t = 0).
    """

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    a: np.ndarray
    constraint_force: np.ndarray
    nonlinear_force: np.ndarray | None = None
    newton_iterations: np.ndarray | None = None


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
    """Integrate from t = 0 to ``t_end`` with fixed ``step`` (s), the terms given by a
    function of time.

    Raises:
        DivergenceError: a state becomes non-finite or exceeds ``bound`` in magnitude.
    """
    times = _grid(t_end, step)
    stacked = [terms(float(t)) for t in times]
    size = len(x0)
    # no controller: its feed-forward and gains are empty (integrate_history reads M, C, K, F)
    history = TermHistory(
        times,
        np.array([m.M for m in stacked]),
        np.array([m.C for m in stacked]),
        np.array([m.K for m in stacked]),
        np.array([m.F for m in stacked]),
        feedforward=np.zeros((len(times), 0)),
        gain_q=np.zeros((len(times), 0, size)),
        gain_v=np.zeros((len(times), 0, size)),
    )
    return integrate_history(
        history, x0, v0, prescribed=prescribed, bound=bound, names=names, progress=progress
    )


def _grid(t_end: float, step: float) -> np.ndarray:
    if not (np.isfinite(step) and step > 0):
        raise ValueError(f"step must be positive, got {step}")
    return np.arange(max(1, round(t_end / step)) + 1) * step


def integrate_history(
    history: TermHistory,
    x0: np.ndarray,
    v0: np.ndarray,
    *,
    prescribed: np.ndarray | None = None,
    bound: float = 1e6,
    names: tuple[str, ...] | None = None,
    progress: Callable[[float], None] | None = None,
    nonlinear: Sequence[NonlinearForce] = (),
    tol: float = 1e-10,
    max_iter: int = 30,
) -> Trajectory:
    """Integrate over the (uniform) times of ``history``.

    The step's matrices do not depend on the state, so every effective matrix
    S_k = (M + γhC + βh²K)⁻¹ is formed at once (batched); the march is then two small
    matrix-vector products a step: a_{k+1} = S_k F − (S_k C) ṽ − (S_k K) x̃. With
    ``nonlinear`` terms each step is Newton-iterated instead (module docstring); ``tol``
    and ``max_iter`` are its relative tolerance and iteration bound.

    Raises:
        DivergenceError: a state becomes non-finite or exceeds ``bound`` in magnitude, a
            system matrix is singular or ill-conditioned, or Newton's method does not
            converge (reported with its time and step).
    """
    times = history.t
    h = float(times[1] - times[0])
    n = len(x0)
    fixed = np.zeros(n, dtype=bool)
    if prescribed is not None:
        fixed[np.asarray(prescribed, dtype=int)] = True
    free = np.flatnonzero(~fixed)
    beta, gamma = 0.25, 0.5
    if fixed.any():
        sel = (slice(None), free[:, None], free)
        m, c, k, f = history.M[sel], history.C[sel], history.K[sel], history.F[:, free]
    else:  # no copies
        m, c, k, f = history.M, history.C, history.K, history.F
    n_steps = len(times) - 1
    x = np.zeros((n_steps + 1, n))
    v = np.zeros((n_steps + 1, n))
    acc = np.zeros((n_steps + 1, n))
    x[0, free] = np.asarray(x0)[free]
    v[0, free] = np.asarray(v0)[free]
    nonlinear = tuple(nonlinear)
    forces: np.ndarray | None = None
    iterations: np.ndarray | None = None
    if nonlinear and free.size:
        effective = m + gamma * h * c + beta * h * h * k
        inverse = _inverse(np.concatenate([m[:1], effective[1:]]), times)
        forces, iterations = _march_newton(
            (m, c, k, f, effective, inverse),
            free,
            (x, v, acc),
            nonlinear,
            times,
            (beta, gamma, tol, max_iter),
            (names, progress),
        )
        _check_divergence(x, v, times, bound, names)
    elif free.size:
        effective = m + gamma * h * c + beta * h * h * k
        effective[0] = m[0]  # the first "step" finds a₀ from M(0) a₀ = F − C v₀ − K x₀
        inverse = _inverse(effective, times)
        nf = free.size
        products = inverse @ np.concatenate([c, k, f[:, :, None]], axis=2)
        s_c, s_k, s_f = products[:, :, :nf], products[:, :, nf : 2 * nf], products[:, :, -1]
        xf, vf = x[0, free], v[0, free]
        acc[0, free] = s_f[0] - s_c[0] @ vf - s_k[0] @ xf
        state = _march(
            s_c[1:],
            s_k[1:],
            s_f[1:],
            np.concatenate([xf, vf, acc[0, free]]),
            h,
            beta,
            gamma,
            progress,
        )
        nf = free.size
        x[:, free], v[:, free], acc[:, free] = (
            state[:, :nf],
            state[:, nf : 2 * nf],
            state[:, 2 * nf :],
        )
        _check_divergence(x, v, times, bound, names)
    elif progress is not None:
        progress(1.0)
    reaction = prescribed_reaction(history, x, v, acc, fixed, forces)
    if nonlinear and forces is None:  # every coordinate prescribed: the forces at rest
        forces = np.zeros_like(x)
        iterations = np.zeros(len(times), dtype=int)
    return Trajectory(times, x, v, acc, reaction, forces, iterations)


def prescribed_reaction(
    terms: RowTerms,
    x: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    fixed: np.ndarray,
    forces: np.ndarray | None,
) -> np.ndarray:
    """(N, n) forces holding the prescribed coordinates (``fixed``, a mask) on their path:
    their equations' rows M a + C v + K x − F − f_nl; zero in the free coordinates."""
    reaction = np.zeros_like(x)
    if fixed.any():
        rows = np.flatnonzero(fixed)
        mass, damping, stiffness = terms.rows(rows)
        reaction[:, rows] = (
            np.einsum("nij,nj->ni", mass, a)
            + np.einsum("nij,nj->ni", damping, v)
            + np.einsum("nij,nj->ni", stiffness, x)
            - terms.F[:, rows]
        )
        if forces is not None:
            reaction[:, rows] -= forces[:, rows]
    return reaction


def _sum_forces(
    nonlinear: Sequence[NonlinearForce], k: int, x: np.ndarray, v: np.ndarray
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """Σ f, Σ ∂f/∂x, Σ ∂f/∂v of the nonlinear terms at step k (None: zero)."""
    total = np.zeros(len(x))
    d_x: np.ndarray | None = None
    d_v: np.ndarray | None = None
    for term in nonlinear:
        f, jx, jv = term.force(k, x, v)
        total += f
        if jx is not None:
            d_x = jx if d_x is None else d_x + jx
        if jv is not None:
            d_v = jv if d_v is None else d_v + jv
    return total, d_x, d_v


def newton_step(
    matrices: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    predicted: tuple[np.ndarray, np.ndarray, np.ndarray],
    free: np.ndarray,
    work: tuple[np.ndarray, np.ndarray],
    nonlinear: Sequence[NonlinearForce],
    where: tuple[int, float, tuple[str, ...] | None],
    options: tuple[float, float, float, int],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """One Newmark step with the nonlinear forces, Newton's method on its acceleration:
    r(a) = M a + C v(a) + K x(a) − F − f(x(a), v(a)) = 0 with x = x̃ + βh² a, v = ṽ + γh a,
    tangent E − γh ∂f/∂v − βh² ∂f/∂x (E = M + γhC + βh²K, whose ``inverse`` serves when
    the forces have no derivative).

    Args:
        matrices: (M, C, K, F, E, E⁻¹) of the step, on the free coordinates.
        predicted: (x̃, ṽ, a₀) the predictors and the first guess of a.
        free: indices of the free coordinates in the full vector.
        work: two full-length work vectors (x, v), overwritten.
        where: (step index, time, coordinate names) for the errors.
        options: (βh², γh, tolerance, largest iteration count).

    Returns:
        (x, v, a, Σ f over the full vector, iterations).

    Raises:
        DivergenceError: a non-finite residual, no convergence, or a singular tangent.
    """
    m, c, k, f, effective, inverse = matrices
    x_pred, v_pred, a = predicted
    full_x, full_v = work
    step, time, names = where
    bh2, gh, tol, max_iter = options
    block = np.ix_(free, free)
    a = a.copy()
    for it in range(int(max_iter) + 1):
        xf = x_pred + bh2 * a
        vf = v_pred + gh * a
        full_x[free], full_v[free] = xf, vf
        total, d_x, d_v = _sum_forces(nonlinear, step, full_x, full_v)
        parts = (m @ a, c @ vf, k @ xf, f, total[free])
        residual = parts[0] + parts[1] + parts[2] - parts[3] - parts[4]
        scale = max(float(np.abs(p).max()) for p in parts)
        error = float(np.abs(residual).max())
        if not np.isfinite(error):
            raise DivergenceError(
                time,
                step,
                _worst(residual, free, names),
                error,
                "the state or a nonlinear force became non-finite",
                what="Newton-Newmark",
            )
        if error <= tol * max(scale, 1e-300):
            return xf, vf, a, total, it
        if it == max_iter:
            raise DivergenceError(
                time,
                step,
                _worst(residual, free, names),
                error,
                f"Newton's method did not converge in {max_iter} iterations (residual "
                f"{error:.3g} against a force scale of {scale:.3g}); a smaller step may help",
                what="Newton-Newmark",
            )
        if d_x is None and d_v is None:
            delta = inverse @ residual
        else:
            jacobian = effective.copy()
            if d_x is not None:
                jacobian -= bh2 * d_x[block]
            if d_v is not None:
                jacobian -= gh * d_v[block]
            try:
                delta = np.linalg.solve(jacobian, residual)
            except np.linalg.LinAlgError:
                raise DivergenceError(
                    time,
                    step,
                    _worst(residual, free, names),
                    error,
                    "the Newton Jacobian M + γh(C − ∂f/∂v) + βh²(K − ∂f/∂x) is singular",
                    what="Newton-Newmark",
                ) from None
        a = a - delta
    raise AssertionError("unreachable: the loop returns or raises")  # pragma: no cover


def _march_newton(
    matrices: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    free: np.ndarray,
    state: tuple[np.ndarray, np.ndarray, np.ndarray],
    nonlinear: Sequence[NonlinearForce],
    times: np.ndarray,
    options: tuple[float, float, float, int],
    report: tuple[tuple[str, ...] | None, Callable[[float], None] | None],
) -> tuple[np.ndarray, np.ndarray]:
    """Step-by-step Newmark with Newton iterations on each step's acceleration; fills
    ``state`` = (x, v, a) in place; returns (Σ f (steps, n), iterations (steps,))."""
    m, c, k, f, effective, inverse = matrices
    x, v, acc = state
    beta, gamma, tol, max_iter = options
    names, progress = report
    h = float(times[1] - times[0])
    n = x.shape[1]
    steps = len(times) - 1
    forces = np.zeros_like(x)
    iterations = np.zeros(len(times), dtype=int)
    gh, bh2 = gamma * h, beta * h * h
    c1, c2 = (0.5 - beta) * h * h, (1 - gamma) * h
    # t = 0: M a₀ = F − C v₀ − K x₀ + f(x₀, v₀)
    total, _, _ = _sum_forces(nonlinear, 0, x[0], v[0])
    forces[0] = total
    xf, vf = x[0, free], v[0, free]
    acc[0, free] = inverse[0] @ (f[0] + total[free] - c[0] @ vf - k[0] @ xf)
    work = (np.zeros(n), np.zeros(n))
    report_every = max(1, steps // 20)
    for step in range(1, steps + 1):
        a_old = acc[step - 1, free]
        x_pred = x[step - 1, free] + h * v[step - 1, free] + c1 * a_old
        v_pred = v[step - 1, free] + c2 * a_old
        xf, vf, a, total, it = newton_step(
            (m[step], c[step], k[step], f[step], effective[step], inverse[step]),
            (x_pred, v_pred, a_old),
            free,
            work,
            nonlinear,
            (step, float(times[step]), names),
            (bh2, gh, tol, max_iter),
        )
        iterations[step] = it
        x[step, free], v[step, free], acc[step, free] = xf, vf, a
        forces[step] = total
        if progress is not None and (step % report_every == 0 or step == steps):
            progress(step / steps)
    return forces, iterations


def _worst(residual: np.ndarray, free: np.ndarray, names: tuple[str, ...] | None) -> str | int:
    index = int(free[int(np.argmax(np.abs(residual)))])
    return names[index] if names else index


def _march(
    s_c: np.ndarray,
    s_k: np.ndarray,
    s_f: np.ndarray,
    z0: np.ndarray,
    h: float,
    beta: float,
    gamma: float,
    progress: Callable[[float], None] | None,
) -> np.ndarray:
    """The Newmark recurrence on z = (x, v, a), one small product a step:
    x̃ = x + h v + (½ − β) h² a, ṽ = v + (1 − γ) h a, a ← S F − [S C | S K] (ṽ, x̃),
    v = ṽ + γ h a, x = x̃ + β h² a."""
    n = len(z0) // 3
    steps = len(s_f)
    combined = np.concatenate([s_c, s_k], axis=2)  # acts on y = (v, x)
    out = np.empty((steps + 1, 3 * n))
    out[0] = z0
    y = np.concatenate([z0[n : 2 * n], z0[:n]])
    v, x = y[:n], y[n:]
    a = z0[2 * n :].copy()
    c1, c2, gh, bh2 = (0.5 - beta) * h * h, (1 - gamma) * h, gamma * h, beta * h * h
    report = max(1, steps // 20)
    with np.errstate(over="ignore", invalid="ignore"):  # divergence is located afterwards
        for k in range(steps):
            x += h * v + c1 * a
            v += c2 * a
            a = s_f[k] - combined[k] @ y
            v += gh * a
            x += bh2 * a
            row = out[k + 1]
            row[:n], row[n : 2 * n], row[2 * n :] = x, v, a
            if progress is not None and ((k + 1) % report == 0 or k + 1 == steps):
                progress((k + 1) / steps)
    return out


def _inverse(effective: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Batched inverse with a condition check (1-norm estimate ‖A‖ ‖A⁻¹‖)."""
    ones = np.ones(effective.shape[-1])
    norm = (ones @ np.abs(effective)).max(axis=1)  # the largest column sum
    if not np.isfinite(norm).all():  # a matrix not finite, or one beyond 1e308
        finite = np.isfinite(effective).all(axis=(1, 2))
        if not finite.all():
            k = int(np.argmin(finite))
            raise DivergenceError(
                float(times[k]), k, "system matrix", float("nan"), "the system matrix is not finite"
            )
    try:
        inverse = np.linalg.inv(effective)
    except np.linalg.LinAlgError:
        inverse = None
    if inverse is not None:
        norm_inv = (ones @ np.abs(inverse)).max(axis=1)
        condition = norm * norm_inv
        bad = ~np.isfinite(condition) | (condition > 1e13)
    if inverse is None or bad.any():
        k = 0 if inverse is None else int(np.argmax(bad))
        raise DivergenceError(
            float(times[k]),
            k,
            "system matrix",
            float("inf"),
            "the system matrix is singular or ill-conditioned: a coordinate "
            "has no mass and no stiffness",
        )
    return inverse


def _check_divergence(
    x: np.ndarray,
    v: np.ndarray,
    times: np.ndarray,
    bound: float,
    names: tuple[str, ...] | None,
) -> None:
    bad = ~(np.isfinite(x).all(axis=1) & np.isfinite(v).all(axis=1))
    with np.errstate(invalid="ignore"):
        bad |= np.nan_to_num(np.abs(x), nan=np.inf).max(axis=1) > bound
    if bad.any():
        k = int(np.argmax(bad))
        row = np.nan_to_num(np.abs(x[k]), nan=np.inf)
        worst = int(np.argmax(row))
        label = names[worst] if names else worst
        raise DivergenceError(
            float(times[k]),
            k,
            label,
            float(row[worst]),
            "the step may be too large or the controller gains unstable",
        )

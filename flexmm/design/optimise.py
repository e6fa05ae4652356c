"""The lightest tubes that meet a case's tip-error bound: SLSQP on exact gradients, from
several starts.

Minimise the tubes' structural mass Σ ρ A L over the design variables, subject to

* the case's tip error: KS(e / M) ≤ 1 (`flexmm.design.evaluate`: max e ≤ M, within
  ln N / ρ of it at an active bound);
* the actuators: KS(±τ / τ_max) ≤ 1;
* manufacturing: the variables' bounds (`flexmm.design.variables.MANUFACTURING_BOUNDS`) and a
  wall at most a quarter of the diameter;
* local buckling of the thin wall: D / t ≤ `SLENDERNESS_LIMIT`, the class-3 limit of EN
  1999-1-1 (aluminium structures) Table 6.2 for a round tube, β = 3 √(D/t) ≤ 22 ε with
  ε = √(250 MPa / f_o): D/t ≤ (22 ε / 3)² = 56 for 6061-T6 (f_o = 240 MPa, its Table 3.2b).
  A class-3 tube reaches its elastic limit before the wall buckles locally (no reduced
  effective section); the paper's tube (D/t = 100) is slender beyond it;

or, for the paper's design rule, the lowest natural frequency (joints clamped, pose B) at
least a given frequency instead of the case's bounds. scipy's SLSQP (Kraft 1988) runs on
variables scaled by their start values; each of its iterates costs one run and one
sensitivity march per variable. The problem is not convex (the tip error is not monotonic
in a tube's size: a stiffer tube is also heavier), so `optimise` runs it from several starts
on any `concurrent.futures.Executor` (a process pool by default; a Dask client's executor
works too) and keeps the lightest design that meets every constraint.

A trial point of the line search whose run cannot be made (the run diverges, or the
corrected command's planner does not converge there: a step far out, e.g. tubes so heavy
the vehicle cannot carry them) is not an error: its tip and torque constraints are set to
`FAILED_CONSTRAINT` and SLSQP steps back. Each start reports how many it met (`failed`).
The start's own run still raises.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import math
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import IO

import numpy as np
import scipy.optimize
from numpy.typing import ArrayLike

from flexmm.design.evaluate import (
    check_controller,
    evaluate,
    lowest_frequency,
    structural_mass,
)
from flexmm.design.variables import DesignVariable
from flexmm.dynamics.system import SystemOptions
from flexmm.errors import FlexmmError
from flexmm.model.spec import RobotSpec
from flexmm.studies.cases import CASES, case_spec

__all__ = [
    "SLENDERNESS_LIMIT",
    "DesignProblem",
    "StartResult",
    "optimise",
    "solve",
    "spec_at",
]

#: Largest D / t of a tube (local buckling: module docstring).
SLENDERNESS_LIMIT = (22.0 * math.sqrt(250.0 / 240.0) / 3.0) ** 2
#: Largest wall of a tube, over its diameter (a tube, not a bar).
MAX_WALL_RATIO = 0.25
# Trial points of the line search beyond the wall bound are evaluated with the wall held
# below this fraction of the diameter (an inner diameter must stay positive); feasible
# designs never reach it.
_WALL_CLAMP = 0.45


@dataclass(frozen=True)
class DesignProblem:
    """What to design.

    Attributes:
        spec: the robot (`flexmm.design.variables.prepared_spec` done).
        case: the case whose run is constrained (a key of `flexmm.studies.cases.CASES`,
            with a locked vehicle).
        variables: the design variables.
        max_tip_error: the bound M on the case's tip error, m (None: the frequency rule).
        min_frequency_hz: the lowest natural frequency at least this (the design rule), or
            None.
        controller: the controller of the constrained run (a name of
            `flexmm.design.evaluate.DIFFERENTIATED_CONTROLLERS`; beyond the PD, on S5).
    """

    spec: RobotSpec
    case: str
    variables: tuple[DesignVariable, ...]
    max_tip_error: float | None = None
    min_frequency_hz: float | None = None
    controller: str = "PD"

    def __post_init__(self) -> None:
        if self.case not in CASES:
            raise ValueError(f"unknown case {self.case!r}: expected one of {', '.join(CASES)}")
        if not CASES[self.case].flexible:
            raise ValueError(f"case {self.case} has rigid links: there are no tubes to design")
        if (self.max_tip_error is None) == (self.min_frequency_hz is None):
            raise ValueError("give exactly one of max_tip_error and min_frequency_hz")
        bound = self.max_tip_error if self.max_tip_error is not None else self.min_frequency_hz
        assert bound is not None
        if not (math.isfinite(bound) and bound > 0):
            raise ValueError(f"the design bound must be positive and finite, got {bound!r}")
        if not self.variables:
            raise ValueError("no design variables")
        check_controller(self.controller, self.case)

    @property
    def options(self) -> SystemOptions:
        return CASES[self.case].options  # a flexible case (checked above)

    @property
    def case_spec(self) -> RobotSpec:
        return case_spec(CASES[self.case], self.spec)

    def start(self) -> np.ndarray:
        """The variables' values in the spec (SI)."""
        return np.array([v.value(self.spec) for v in self.variables])


def spec_at(problem: DesignProblem, values: ArrayLike, *, clamp: bool = False) -> RobotSpec:
    """The problem's spec with the variables at ``values`` (SI); ``clamp``: a wall beyond
    `_WALL_CLAMP` of the diameter held there (trial points only)."""
    spec = problem.case_spec
    for variable, value in zip(problem.variables, np.asarray(values, dtype=float), strict=True):
        spec = variable.apply(spec, float(value))
    if clamp:
        links = []
        for f in spec.flexible:
            if f.inner_diameter < (1 - 2 * _WALL_CLAMP) * f.outer_diameter:
                f = dataclasses.replace(f, inner_diameter=(1 - 2 * _WALL_CLAMP) * f.outer_diameter)
            links.append(f)
        spec = dataclasses.replace(spec, flexible=tuple(links))
    return spec


def _geometry(problem: DesignProblem, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The buckling and wall constraints (≥ 0 when met) and their gradients (P,) each, of
    every flexible link whose tube is designed: λ t − D and D/4 − t, scaled by D."""
    spec = spec_at(problem, values)
    designed = sorted(
        {
            link
            for v in problem.variables
            if v.kind in ("outer_diameter", "wall")
            for link in v.links
        }
    )
    rows, grads = [], []
    for f in spec.flexible:
        if f.link not in designed:
            continue
        d, t = f.outer_diameter, 0.5 * (f.outer_diameter - f.inner_diameter)
        d_d = np.zeros(len(values))
        d_t = np.zeros(len(values))
        for i, v in enumerate(problem.variables):
            seed = v.seeds().links.get(f.link)
            if seed is not None:
                d_d[i] = seed.outer_diameter
                d_t[i] = 0.5 * (seed.outer_diameter - seed.inner_diameter)
        rows += [(SLENDERNESS_LIMIT * t - d) / d, (MAX_WALL_RATIO * d - t) / d]
        # (λt − D)/D = λ t/D − 1 and (D/4 − t)/D = 1/4 − t/D: d(t/D) = (t′D − t D′)/D²
        grads += [
            SLENDERNESS_LIMIT * (d_t * d - t * d_d) / d**2,
            (-d_t * d + t * d_d) / d**2,
        ]
    return np.array(rows), np.array(grads).reshape(len(rows), len(values))


@dataclass(frozen=True)
class StartResult:
    """One start of the optimiser.

    Attributes:
        start: its index; initial: its starting values (SI).
        values: the design found (SI); structural_mass: kg.
        feasible: every constraint met (to 1e-6); constraints: their values (≥ 0 met).
        iterations: SLSQP iterations; evaluations: runs; message: SLSQP's.
        failed: trial points whose run could not be made (a diverging run or corrected
            command, e.g. a line search's step far out), each given `FAILED_CONSTRAINT`.
        history: (iteration, mass kg, worst constraint) per iteration.
    """

    start: int
    initial: tuple[float, ...]
    values: tuple[float, ...]
    structural_mass: float
    feasible: bool
    constraints: tuple[float, ...]
    iterations: int
    evaluations: int
    message: str
    history: tuple[tuple[int, float, float], ...] = field(default=())
    failed: int = 0


class _Objective:
    """The problem's functions at scaled variables z = x / x_ref, one run per new point."""

    def __init__(
        self, problem: DesignProblem, reference: np.ndarray, say: Callable[[str], None] | None
    ):
        self.problem = problem
        self.say = say
        self.reference = reference
        self._cache: dict[tuple[float, ...], tuple[float, np.ndarray, np.ndarray, np.ndarray]] = {}
        self.evaluations = 0
        self.failed = 0
        mass0 = evaluate_point(problem, reference)[0]  # the start's own run: errors raise
        self.mass_scale = max(mass0, 1e-9)

    def __call__(self, z: np.ndarray) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        key = tuple(float(v) for v in z)
        if key not in self._cache:
            self.evaluations += 1
            x = z * self.reference
            try:
                mass, d_mass, g, d_g = evaluate_point(self.problem, x)
            except FlexmmError as exc:
                # a trial point whose run cannot be made (module docstring): the line search
                # sees its constraints violated a thousandfold and steps back
                self.failed += 1
                if self.say is not None:
                    self.say(f"trial point {self.evaluations} not run ({exc})")
                mass, d_mass, g, d_g = _failed_point(self.problem, x)
            # to scaled variables: d/dz = d/dx · x_ref
            self._cache = {
                key: (
                    mass / self.mass_scale,
                    d_mass * self.reference / self.mass_scale,
                    g,
                    d_g * self.reference,
                )
            }
        return self._cache[key]


#: The tip and torque constraints of a trial point whose run could not be made (its run
#: diverged or its corrected command did not converge): a violation a thousand times the
#: bound, with no gradient, so that SLSQP's line search steps back from it.
FAILED_CONSTRAINT = -1e3


def _failed_point(
    problem: DesignProblem, values: np.ndarray
) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """`evaluate_point`'s values at a point whose run failed (`FAILED_CONSTRAINT`)."""
    spec = spec_at(problem, values, clamp=True)
    geometry, d_geometry = _geometry(problem, values)
    mass, d_mass = structural_mass(spec, problem.variables)
    rows = 2 if problem.max_tip_error is not None else 1
    g = np.concatenate([np.full(rows, FAILED_CONSTRAINT), geometry])
    d_g = np.vstack([np.zeros((rows, len(values))), d_geometry])
    return mass, d_mass, g, d_g


def evaluate_point(
    problem: DesignProblem, values: np.ndarray, *, derivatives: bool = True
) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """(mass kg, its gradient, the constraints (≥ 0 met), their gradients (m, P)) at
    ``values`` (SI); without ``derivatives`` the run's gradients are left zero."""
    spec = spec_at(problem, values, clamp=True)
    geometry, d_geometry = _geometry(problem, values)
    if problem.max_tip_error is not None:
        ev = evaluate(
            spec,
            problem.options,
            problem.variables,
            derivatives=derivatives,
            controller=problem.controller,
        )
        tip, d_tip = ev.tip_constraint(problem.max_tip_error)
        torque, d_torque = ev.torque_constraint()
        g = np.concatenate([[-tip, -torque], geometry])
        d_g = np.vstack([-d_tip, -d_torque, d_geometry])
        mass, d_mass = ev.structural_mass, ev.d_structural_mass
    else:
        assert problem.min_frequency_hz is not None
        frequency, d_frequency, _ = lowest_frequency(spec, problem.variables)
        g = np.concatenate([[frequency / problem.min_frequency_hz - 1.0], geometry])
        d_g = np.vstack([d_frequency / problem.min_frequency_hz, d_geometry])
        mass, d_mass = structural_mass(spec, problem.variables)
    return mass, d_mass, g, d_g


def solve(
    problem: DesignProblem,
    initial: ArrayLike | None = None,
    *,
    index: int = 0,
    max_iterations: int = 60,
    progress: IO[str] | None = None,
) -> StartResult:
    """SLSQP from ``initial`` (SI; default the spec's values). ``progress``: a stream for a
    line an iteration."""
    reference = problem.start()
    x0 = reference if initial is None else np.asarray(initial, dtype=float)

    def say(line: str) -> None:
        if progress is not None:
            progress.write(f"design start {index}: {line}\n")
            progress.flush()

    objective = _Objective(problem, reference, say)
    bounds = [(v.lower / r, v.upper / r) for v, r in zip(problem.variables, reference, strict=True)]
    history: list[tuple[int, float, float]] = []

    def callback(z: np.ndarray) -> None:
        mass, _, g, _ = objective(z)
        worst = float(g.min())
        history.append((len(history) + 1, mass * objective.mass_scale, worst))
        if progress is not None:
            progress.write(
                f"design start {index}: iteration {len(history)}, structural mass "
                f"{mass * objective.mass_scale:.3f} kg, worst constraint {worst:+.2e}\n"
            )
            progress.flush()

    result = scipy.optimize.minimize(
        lambda z: objective(z)[0],
        x0 / reference,
        jac=lambda z: objective(z)[1],
        method="SLSQP",
        bounds=bounds,
        constraints=[
            {"type": "ineq", "fun": lambda z: objective(z)[2], "jac": lambda z: objective(z)[3]}
        ],
        options={"maxiter": max_iterations, "ftol": 1e-7},
        callback=callback,
    )
    z = np.clip(result.x, [b[0] for b in bounds], [b[1] for b in bounds])
    mass, _, g, _ = objective(z)
    return StartResult(
        start=index,
        initial=tuple(float(v) for v in x0),
        values=tuple(float(v) for v in z * reference),
        structural_mass=float(mass * objective.mass_scale),
        feasible=bool(g.min() >= -1e-6),
        constraints=tuple(float(v) for v in g),
        iterations=int(result.nit),
        evaluations=objective.evaluations,
        failed=objective.failed,
        message=str(result.message),
        history=tuple(history),
    )


def starting_points(problem: DesignProblem, count: int, seed: int = 0) -> list[np.ndarray]:
    """The spec's values, then ``count − 1`` points drawn log-uniformly within the bounds
    (seeded: the same points every time)."""
    rng = np.random.default_rng(seed)
    points = [problem.start()]
    low = np.log([v.lower for v in problem.variables])
    high = np.log([v.upper for v in problem.variables])
    for _ in range(count - 1):
        points.append(np.exp(rng.uniform(low, high)))
    return points


def _solve_start(args: tuple[DesignProblem, np.ndarray, int, bool]) -> StartResult:
    problem, x0, index, verbose = args
    return solve(problem, x0, index=index, progress=sys.stderr if verbose else None)


def optimise(
    problem: DesignProblem,
    *,
    starts: int = 1,
    executor: concurrent.futures.Executor | None = None,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
) -> tuple[StartResult, list[StartResult]]:
    """The lightest feasible design over ``starts`` starts (`starting_points`), run on
    ``executor`` (default: a process pool of the machine's cores when ``starts`` > 1, this
    process for one). Returns (best, every start by index). ``progress(line)``: a line as
    each start finishes (and each start's iterations go to stderr).

    Raises:
        FlexmmError: no start met every constraint (the lightest violation is named).
    """
    if starts < 1:
        raise ValueError(f"starts must be at least 1, got {starts}")
    points = starting_points(problem, starts, seed)
    verbose = progress is not None
    jobs = [(problem, x0, i, verbose) for i, x0 in enumerate(points)]
    results: list[StartResult] = []
    own = None
    if executor is None and starts > 1:
        own = executor = concurrent.futures.ProcessPoolExecutor(
            max_workers=min(starts, os.cpu_count() or 1)
        )
    try:
        if executor is None:
            for job in jobs:
                results.append(_solve_start(job))
                _report(results[-1], starts, progress)
        else:
            futures = [executor.submit(_solve_start, job) for job in jobs]
            for future in concurrent.futures.as_completed(futures):
                results.append(future.result())
                _report(results[-1], starts, progress)
    finally:
        if own is not None:
            own.shutdown()
    results.sort(key=lambda r: r.start)
    feasible = [r for r in results if r.feasible]
    if not feasible:
        closest = max(results, key=lambda r: min(r.constraints))
        raise FlexmmError(
            f"no design meets every constraint from {starts} start(s): the closest (start "
            f"{closest.start}) misses by {-min(closest.constraints):.3g} (scaled); widen the "
            "bounds, relax the bound, or give more starts"
        )
    # the lightest; of starts that reach one design (masses within 1e-8) the one that meets
    # the constraints with the most room
    lightest = min(r.structural_mass for r in feasible)
    best = min(
        feasible, key=lambda r: (round(r.structural_mass / lightest, 8), -min(r.constraints))
    )
    return best, results


def _report(result: StartResult, total: int, progress: Callable[[str], None] | None) -> None:
    if progress is not None:
        state = "feasible" if result.feasible else "infeasible"
        progress(
            f"design start {result.start + 1}/{total} done: {result.structural_mass:.3f} kg, "
            f"{state}, {result.iterations} iterations ({result.message})"
        )

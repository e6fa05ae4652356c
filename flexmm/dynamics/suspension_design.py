"""Design of the suspension from the paper's targets.

The paper chooses the suspension "to give the rigid-body model, with its 25 kg payload, a
natural frequency of 1.5 Hz in the Z direction and 10 Hz in the X and Y directions" and a
damping ratio of 0.65 in all directions. Here the rigid model is the whole robot (vehicle,
arm locked at the design pose, payload) on its corner springs, linearised about its static
equilibrium — including gravity's tilt (geometric) stiffness and the springs' preload, so
the frequencies are those the simulation will actually show. The three corner stiffnesses
kx, ky, kz are chosen so that the tracked X, Y and Z frequencies defined below hit their
targets; the rotational frequencies then follow from the corner geometry and are reported.

What "10 Hz in X" means
-----------------------
M and K are the 6x6 mass and tangent stiffness of the rigid robot at its rest, in the
vehicle's coordinates (x, y, z, rx, ry, rz: the floating base's twist, vehicle axes), and
(ω_i, φ_i) its six modes, K φ_i = ω_i² M φ_i with φ_iᵀ M φ_i = 1.

1. Modes are tracked by shape, not by order. The kinetic-energy share of coordinate c in
   mode i is s_ci = φ_ci (M φ_i)_c (Σ_c s_ci = 1). Each mode is given one coordinate and
   each coordinate one mode, by the assignment that maximises the total share Σ s_c(i),i
   (`scipy.optimize.linear_sum_assignment`), so a rotation mode below a translation, or
   two modes that mix, still leave each of x, y and z exactly one mode. This assignment is
   `SuspensionDesign.dominant`; where each mode's largest share is in a different
   coordinate it is those coordinates (the per-mode "dominant" one).
2. Translation targets within a factor `CLUSTER_RATIO` (1.1) of one another form one
   cluster — equal X and Y targets, the paper's, are one cluster, X, Y = 10, 12 Hz are two
   — and the cluster's modes C are those assigned to its directions. Such modes may be
   coincident or near-coincident and mix: a light arm set off the vehicle's axes turns
   the two 10 Hz modes of equal X and Y targets into x and y at about 45°, neither of
   them "the X mode". The clusters are fixed by the targets, not by the frequencies met
   on the way, so the tracked frequencies below are continuous in the stiffnesses as
   long as the assignment keeps the cluster's modes.
3. The tracked frequency of direction d (x, y or z) is

       ω_d² = Σ_{i∈C} L_di² ω_i² / Σ_{i∈C} L_di²,   L_di = φ_iᵀ M e_d,

   with e_d the unit velocity of coordinate d — the rigid translation of the whole robot
   (arm locked) along d: L_di² is mode i's effective mass along d (over all six modes
   they add up to the robot's mass). Equivalently ω_d² is the Rayleigh quotient
   uᵀ K u / uᵀ M u of u = Σ_{i∈C} L_di φ_i, the M-orthogonal projection of e_d on the
   cluster's modes — the combination of them most aligned with d: the robot pushed along
   d oscillates, within its cluster, at ω_d. It does not depend on which basis the
   eigensolver returns for coincident modes, nor on which of them is called x and which
   y. A cluster of one mode gives that mode's own frequency (the per-mode definition).

The paper's robot has X and Y in one cluster, but its arm is in the vehicle's x-z plane,
so its x and y modes do not couple (y's mode has no x participation): the tracked X and Y
are the x and y modes' own frequencies and the design is the per-mode one.

The design is Newton's method on log f_d(log k) — three equations, three unknowns, from
k = m (2π f)² / corners — with a backtracking line search on Σ_d log²(f_d/t_d) that refuses
springs on which the vehicle has no stable rest. When it stalls short of the targets (the
corner geometry cannot give them: a tracked mode changes places with a rotation mode on the
way, the vehicle tips over first, …) the nearest reachable targets are sought from there:
as many targets as can be met are met (two, else one), the others moved towards theirs, on
a straight line in log f and keeping every mode's shape, as far as they go; the design of
these nearest the targets is kept. `SuspensionTargetsError` names the targets that cannot
be met and gives the nearest reachable ones with the springs that meet them. "Nearest" is
as found by this local search, not a global optimum over all stiffnesses.

Damping is modal: C = M Φ diag(2 ζ ω_i) Φᵀ M with Φ the mass-normalised modes, which gives
exactly ζ in each of the six rigid-body modes.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin
import scipy.linalg
from numpy.typing import ArrayLike

from flexmm.dynamics.equilibrium import vehicle_equilibrium
from flexmm.errors import FlexmmError
from flexmm.model.robot import RobotModels
from flexmm.model.spec import SuspensionSpec
from flexmm.model.suspension import Suspension

__all__ = [
    "CLUSTER_RATIO",
    "SuspensionDesign",
    "SuspensionTargetsError",
    "design_suspension",
    "rigid_vehicle_modes",
    "target_clusters",
    "tracked_frequencies",
]

_AXES = ("x", "y", "z")
_COORDINATES = ("x", "y", "z", "rx", "ry", "rz")

#: Translation targets within this factor of one another are met as one cluster of modes
#: (module docstring, 2). At the edge (targets 10 % apart) a cluster's tracked frequencies
#: and its modes' own ones differ by at most 0.07 % for the arms of example-robot-data on
#: the paper's vehicle (the UR10 at random poses the most): the definitions meet there.
CLUSTER_RATIO = 1.1

#: Relative error of a target still counted as met in `SuspensionTargetsError`.
_MET = 1e-6
_MAX_ITERATIONS = 60
_FD_STEP = 1e-4  # finite-difference step of the Jacobian, in log k


class SuspensionTargetsError(FlexmmError, ValueError):
    """The corner springs cannot give the rigid robot its frequency targets.

    Attributes:
        targets: the X, Y, Z targets, Hz.
        unmet: the directions ("x", "y", "z") whose targets are not met.
        nearest: the tracked X, Y, Z frequencies of the nearest design found (module
            docstring), Hz: targets the geometry reaches, with ``corner_stiffness`` (None
            when no stable design was found at all).
        corner_stiffness: kx, ky, kz of that design, N/m (None with ``nearest``).
        reason: why the design stops there.
    """

    def __init__(
        self,
        targets: ArrayLike,
        unmet: Sequence[str],
        nearest: ArrayLike | None,
        corner_stiffness: ArrayLike | None,
        reason: str,
    ):
        self.targets = tuple(float(t) for t in np.ravel(targets))
        self.unmet = tuple(unmet)
        self.nearest = None if nearest is None else tuple(float(f) for f in np.ravel(nearest))
        self.corner_stiffness = (
            None
            if corner_stiffness is None
            else tuple(float(k) for k in np.ravel(corner_stiffness))
        )
        self.reason = reason
        wanted = ", ".join(
            f"{a.upper()} {t:.6g} Hz" for a, t in zip(_AXES, self.targets, strict=True)
        )
        if self.nearest is None or self.corner_stiffness is None:
            super().__init__(f"suspension targets {wanted} cannot be met: {reason}")
            return
        missed = ", ".join(
            f"{a.upper()} {_hz(self.targets[i], self.nearest[i])} Hz (nearest "
            f"{_hz(self.nearest[i], self.targets[i])} Hz)"
            for i, a in enumerate(_AXES)
            if a in self.unmet
        )
        nearest_text = ", ".join(
            f"frequency_{a} = {f:.6g}" for a, f in zip(_AXES, self.nearest, strict=True)
        )
        k_text = ", ".join(f"{k:.6g}" for k in self.corner_stiffness)
        super().__init__(
            f"suspension targets {wanted}: the corner springs cannot meet {missed}: {reason}. "
            f"Nearest reachable targets: {nearest_text} Hz (corner stiffness kx, ky, kz = "
            f"{k_text} N/m)"
        )

    def __reduce__(self) -> tuple[type, tuple[object, ...]]:
        # rebuilt from its fields, so that it survives pickling (process pools, sweeps)
        return type(self), (
            self.targets,
            self.unmet,
            self.nearest,
            self.corner_stiffness,
            self.reason,
        )


def _hz(value: float, other: float) -> str:
    """``value`` to 6 digits, or to as many as tell it from ``other``."""
    for digits in (6, 9, 12, 17):
        text = f"{value:.{digits}g}"
        if text != f"{other:.{digits}g}":
            return text
    return text


@dataclass(frozen=True)
class SuspensionDesign:
    """A designed suspension and what it achieves.

    Attributes:
        suspension: the force law.
        equilibrium: floating-base configuration of static equilibrium at the design pose.
        frequencies: the six rigid-body natural frequencies at the design pose, Hz.
        dominant: for each mode, the coordinate it is tracked as ("x", "y", "z", "rx",
            "ry", "rz", each once): the shape assignment of the module docstring.
        iterations: how many Newton steps the targets took.
        tracked: the tracked X, Y, Z frequencies (module docstring), Hz.
        clusters: the translation clusters, e.g. (("x", "y"), ("z",)).
    """

    suspension: Suspension
    equilibrium: np.ndarray
    frequencies: np.ndarray
    dominant: tuple[str, ...]
    iterations: int
    tracked: np.ndarray
    clusters: tuple[tuple[str, ...], ...]

    def frequency_of(self, coordinate: str) -> float:
        """Tracked frequency of a translation ("x", "y", "z"), or the frequency of the mode
        tracked as a rotation ("rx", "ry", "rz"), Hz."""
        if coordinate in _AXES:
            return float(self.tracked[_AXES.index(coordinate)])
        return float(self.frequencies[self.dominant.index(coordinate)])


def rigid_vehicle_modes(
    models: RobotModels, suspension: Suspension, q_equilibrium: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Modes of the rigid robot, arm locked, on its suspension at ``q_equilibrium``.

    Returns (frequencies Hz ascending, mass-normalised mode matrix 6x6, M_bb, K_bb).
    """
    model = models.floating
    data = model.createData()
    mass = pin.crba(model, data, q_equilibrium)[:6, :6]
    mass = np.triu(mass) + np.triu(mass, 1).T
    placement = pin.XYZQUATToSE3(q_equilibrium[:7])
    stiffness = pin.computeGeneralizedGravityDerivatives(model, data, q_equilibrium)[
        :6, :6
    ] + suspension.stiffness_at(placement)
    # A conservative system at equilibrium has a symmetric tangent stiffness; the round-off
    # asymmetry is removed so that the eigenproblem is the symmetric-definite one.
    stiffness = 0.5 * (stiffness + stiffness.T)
    eigval, modes = scipy.linalg.eigh(stiffness, mass)
    if eigval.min() <= 0:
        raise FlexmmError(
            "the vehicle is unstable on its suspension (tilt stiffness below gravity's "
            f"overturning stiffness; eigenvalues {eigval})"
        )
    return np.sqrt(eigval) / (2 * np.pi), modes, mass, stiffness


def _dominant(modes: np.ndarray, mass: np.ndarray) -> tuple[str, ...]:
    """The shape assignment (module docstring, 1): one coordinate per mode."""
    import scipy.optimize  # (scipy.optimize, 17 MB resident: only where used)

    share = modes * (mass @ modes)  # kinetic-energy share, coordinate x mode
    coordinate, mode = scipy.optimize.linear_sum_assignment(share, maximize=True)
    names = [""] * modes.shape[1]
    for c, i in zip(coordinate, mode, strict=True):
        names[int(i)] = _COORDINATES[int(c)]
    return tuple(names)


def target_clusters(targets: ArrayLike) -> tuple[tuple[str, ...], ...]:
    """The X, Y, Z targets grouped into clusters (module docstring, 2): two targets within
    `CLUSTER_RATIO` of each other are in one, and so, chained, are their clusters."""
    targets = np.asarray(targets, dtype=float)
    groups: list[list[int]] = [[a] for a in range(3)]
    for a in range(3):
        for b in range(a + 1, 3):
            if max(targets[a], targets[b]) <= CLUSTER_RATIO * min(targets[a], targets[b]):
                ga = next(g for g in groups if a in g)
                gb = next(g for g in groups if b in g)
                if ga is not gb:
                    ga.extend(gb)
                    groups.remove(gb)
    return tuple(tuple(_AXES[a] for a in sorted(g)) for g in sorted(groups, key=min))


def tracked_frequencies(
    frequencies: np.ndarray,
    modes: np.ndarray,
    mass: np.ndarray,
    clusters: Sequence[Sequence[str]],
    dominant: Sequence[str] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Tracked X, Y, Z frequencies (Hz) and shapes (6x3, M-normalised columns u/|u|) of the
    modes (``frequencies`` Hz, mass-normalised ``modes``) in ``clusters`` (module docstring,
    3); ``dominant``: the shape assignment, computed if None."""
    names = _dominant(modes, mass) if dominant is None else tuple(dominant)
    tracked = np.zeros(3)
    shapes = np.zeros((6, 3))
    for cluster in clusters:
        members = [names.index(axis) for axis in cluster]
        phi = modes[:, members]
        for axis in cluster:
            a = _AXES.index(axis)
            if len(members) == 1:
                tracked[a] = frequencies[members[0]]
                shapes[:, a] = phi[:, 0] * np.sign(phi[:, 0] @ mass[:, a])
                continue
            participation = phi.T @ mass[:, a]  # L_di = φ_iᵀ M e_d
            weight = participation**2
            tracked[a] = np.sqrt(weight @ frequencies[members] ** 2 / weight.sum())
            shapes[:, a] = phi @ participation / np.sqrt(weight.sum())
    return tracked, shapes


@dataclass(frozen=True)
class _Trial:
    """One trial design: corner stiffnesses, their rigid-body modes, tracked frequencies."""

    log_k: np.ndarray
    q_eq: np.ndarray
    frequencies: np.ndarray
    modes: np.ndarray
    mass: np.ndarray
    dominant: tuple[str, ...]
    tracked: np.ndarray
    residual: np.ndarray  # log(tracked / targets)
    shapes: tuple[str, ...]  # per mode: its cluster ("x+y") or rotation ("ry")

    def cost(self, index: list[int]) -> float:
        return float(self.residual[index] @ self.residual[index])

    def aimed_at(self, log_targets: np.ndarray) -> _Trial:
        return replace(self, residual=np.log(self.tracked) - log_targets)


_Evaluate = Callable[[np.ndarray], _Trial]


class _NoRest(Exception):
    """A trial stiffness on which no stable rest of the vehicle is found."""


def design_suspension(
    spec: SuspensionSpec, models: RobotModels, design_joints: np.ndarray, *, tol: float = 1e-9
) -> SuspensionDesign:
    """Suspension meeting ``spec`` for the robot with the arm at ``design_joints`` (rad).

    The tracked X, Y, Z frequencies (module docstring) meet the targets to ``tol`` in
    log f (relative), or to 1e-6 where Newton's method stalls between the two.

    Raises:
        SuspensionTargetsError: the corner geometry cannot meet the targets (the message
            lists the nearest reachable ones).
    """

    if spec.model == "matrices":
        assert spec.damping is not None  # given with the matrices (checked by the spec)
        placeholder = Suspension(damping=spec.damping, stiffness=spec.stiffness)
        q_eq = vehicle_equilibrium(models, placeholder, design_joints)
        freqs, modes, mass, _ = rigid_vehicle_modes(models, placeholder, q_eq)
        dominant = _dominant(modes, mass)
        singletons = tuple((axis,) for axis in _AXES)
        tracked, _ = tracked_frequencies(freqs, modes, mass, singletons, dominant)
        return SuspensionDesign(placeholder, q_eq, freqs, dominant, 0, tracked, singletons)

    corners = np.array(spec.corners, dtype=float)
    targets = np.array([spec.frequency_x, spec.frequency_y, spec.frequency_z])
    log_targets = np.log(targets)
    clusters = target_clusters(targets)
    cluster_of = {axis: "+".join(cluster) for cluster in clusters for axis in cluster}
    data = models.floating.createData()
    total_mass = pin.computeTotalMass(models.floating, data)
    zero_damping = np.zeros((6, 6))

    def evaluate(log_k: np.ndarray) -> _Trial:
        trial = Suspension(damping=zero_damping, corners=corners, corner_stiffness=np.exp(log_k))
        try:
            q_eq = vehicle_equilibrium(models, trial, design_joints)
            freqs, modes, mass, _ = rigid_vehicle_modes(models, trial, q_eq)
        except FlexmmError as exc:  # no rest found (DivergenceError) or an unstable one
            raise _NoRest(str(exc)) from exc
        dominant = _dominant(modes, mass)
        tracked, _ = tracked_frequencies(freqs, modes, mass, clusters, dominant)
        if not np.all(np.isfinite(tracked)) or tracked.min() <= 0:
            raise _NoRest("no tracked frequency")
        shapes = tuple(cluster_of.get(name, name) for name in dominant)
        residual = np.log(tracked) - log_targets
        return _Trial(log_k, q_eq, freqs, modes, mass, dominant, tracked, residual, shapes)

    # First guess: each corner carries its share of the whole mass at the target frequency.
    log_k = np.log(total_mass * (2 * np.pi * targets) ** 2 / len(corners))
    current = None
    for _ in range(40):  # too soft to stand: stiffen every spring until the vehicle does
        try:
            current = evaluate(log_k)
            break
        except _NoRest:
            log_k = log_k + np.log(2.0)
    if current is None:
        raise SuspensionTargetsError(
            targets,
            _AXES,
            None,
            None,
            "no corner stiffness up to 2^40 times the first guess holds the robot up stably",
        )

    # Newton's method on log f(log k): the three targets are nearly decoupled, but not
    # quite (the arm's mass couples X and Y through the tilt), so the Jacobian is formed.
    current, iterations, reason = _descend(evaluate, current, _ALL, tol)
    if np.abs(current.residual).max() >= _MET:  # stalled short of the targets
        current, nearer = _nearest(evaluate, current, log_targets, tol)
        if np.abs(current.residual).max() >= _MET:
            raise _unreachable(targets, current, nearer or reason)

    q_eq, freqs, modes, mass = current.q_eq, current.frequencies, current.modes, current.mass
    omega = 2 * np.pi * freqs
    damping = mass @ modes @ np.diag(2 * spec.damping_ratio * omega) @ modes.T @ mass
    damping = 0.5 * (damping + damping.T)
    k = np.exp(current.log_k)
    suspension = Suspension(damping=damping, corners=corners, corner_stiffness=k)
    return SuspensionDesign(
        suspension, q_eq, freqs, current.dominant, iterations, current.tracked, clusters
    )


#: The targets a Newton step aims at: all three, then those a blocked one leaves.
_ALL = (0, 1, 2)
_SUBSETS = (_ALL, (0, 1), (0, 2), (1, 2), (0,), (1,), (2,))
_BISECTIONS = 10
_POLISH_ITERATIONS = 20


def _descend(
    evaluate: _Evaluate,
    current: _Trial,
    rows: tuple[int, ...],
    tol: float,
    *,
    keep_shapes: bool = False,
    max_iterations: int = _MAX_ITERATIONS,
) -> tuple[_Trial, int, str]:
    """Newton's method on the residuals ``rows`` from ``current`` with a backtracking line
    search on their squares: a step is halved until the vehicle has a stable rest and their
    sum of squares falls. When Newton's step is refused, the least-norm steps for part of
    ``rows`` are tried (the targets a blocked one leaves) — or, with ``keep_shapes``, none:
    then a step must also leave every mode its shape. Returns the last design, the steps
    taken and, when it stops short, what refused Newton's step ("" if nothing did but
    the least-squares minimum)."""
    iteration = 0
    slow = 0
    reason = ""
    index = list(rows)
    parts = [rows] if keep_shapes else [p for p in _SUBSETS if set(p) <= set(rows)]
    while np.abs(current.residual[index]).max() >= tol:
        if iteration >= max_iterations:
            return current, iteration, f"no convergence in {max_iterations} Newton steps"
        iteration += 1
        jacobian = _jacobian(evaluate, current)
        if jacobian is None:
            return current, iteration, _NO_REST
        accepted = None
        for k, part in enumerate(parts):
            step = _step(jacobian, current, part)
            accepted, said = _line_search(evaluate, current, step, index, keep_shapes)
            if k == 0:
                reason = said
            if accepted is not None:
                break
        if accepted is None:
            return current, iteration, reason
        slow = slow + 1 if accepted.cost(index) > 0.99 * current.cost(index) else 0
        current = accepted
        if slow >= 5:  # creeping along an edge of what the geometry reaches
            return current, iteration, reason
    return current, iteration, ""


def _nearest(
    evaluate: _Evaluate, stall: _Trial, log_targets: np.ndarray, tol: float
) -> tuple[_Trial, str]:
    """The nearest reachable design from where Newton's method stalled (``stall``), and
    what stops it nearer.

    As many targets as can still be met are met (two if any two can, else one): for each
    such choice the others are then moved from what they are towards what is asked — on a
    straight line in log f, the met ones held, every mode keeping its shape — as far as
    they go (bisection). Of these designs the one nearest the targets (least Σ log² f/t)
    is returned: the targets themselves if they are reached on the way."""
    for size in (2, 1):
        candidates = []
        for rows in (p for p in _SUBSETS if len(p) == size):
            polished, _, _ = _descend(evaluate, stall, rows, tol, max_iterations=_POLISH_ITERATIONS)
            if np.abs(polished.residual[list(rows)]).max() < tol:
                candidates.append(_approach(evaluate, polished, rows, log_targets, tol))
        if candidates:
            return min(candidates, key=lambda c: c[0].cost(list(_ALL)))
    return stall, ""


def _approach(
    evaluate: _Evaluate,
    anchor: _Trial,
    met: tuple[int, ...],
    log_targets: np.ndarray,
    tol: float,
) -> tuple[_Trial, str]:
    """From ``anchor``, which meets the targets ``met``, the others moved towards theirs as
    far as they go (`_nearest`), and what stops them."""
    start = log_targets + anchor.residual  # the tracked frequencies reached, log
    unmet = [a for a in range(3) if a not in met]
    reached, low, high, reason = anchor, 0.0, 1.0, ""
    for bisection in range(_BISECTIONS + 1):
        s = 1.0 if bisection == 0 else 0.5 * (low + high)  # first the targets themselves
        moved = log_targets.copy()
        moved[unmet] = (1 - s) * start[unmet] + s * log_targets[unmet]

        def shifted(log_k: np.ndarray, moved: np.ndarray = moved) -> _Trial:
            return evaluate(log_k).aimed_at(moved)

        trial, _, said = _descend(
            shifted,
            reached.aimed_at(moved),
            _ALL,
            tol,
            keep_shapes=True,
            max_iterations=_POLISH_ITERATIONS,
        )
        if np.abs(trial.residual).max() < tol:
            reached, low = trial, s
            if s == 1.0:
                break
        else:
            high, reason = s, said
    return reached.aimed_at(log_targets), reason


def _jacobian(evaluate: _Evaluate, current: _Trial) -> np.ndarray | None:
    """∂ log f / ∂ log k by forward differences (backward where the vehicle has no rest)."""
    jacobian = np.zeros((3, 3))
    for c in range(3):
        step = np.zeros(3)
        step[c] = _FD_STEP
        try:
            jacobian[:, c] = (evaluate(current.log_k + step).residual - current.residual) / _FD_STEP
        except _NoRest:
            try:
                jacobian[:, c] = (
                    current.residual - evaluate(current.log_k - step).residual
                ) / _FD_STEP
            except _NoRest:
                return None
    return jacobian


def _step(jacobian: np.ndarray, current: _Trial, rows: tuple[int, ...]) -> np.ndarray:
    """Newton step (log k) for the targets ``rows``: the least-norm one when they are fewer
    than three; at most 1 in each log k."""
    if len(rows) == 3:
        try:
            step = -np.linalg.solve(jacobian, current.residual)
        except np.linalg.LinAlgError:
            step = -np.linalg.lstsq(jacobian, current.residual, rcond=None)[0]
    else:
        index = list(rows)
        step = -np.linalg.lstsq(jacobian[index], current.residual[index], rcond=None)[0]
    return np.clip(step, -1.0, 1.0)


_NO_REST = "no stable rest of the vehicle is found on the springs that would"


def _line_search(
    evaluate: _Evaluate,
    current: _Trial,
    step: np.ndarray,
    index: list[int],
    keep_shapes: bool,
) -> tuple[_Trial | None, str]:
    """The first of step, step/2, step/4, … that is accepted (`_descend`), or None and
    what refused the shortest one ("" when it only failed to improve)."""
    reason = ""
    scale = 1.0
    while scale > 1e-6:
        try:
            trial = evaluate(current.log_k + scale * step)
        except _NoRest:
            reason = _NO_REST
        else:
            swapped = _swapped(current.shapes, trial.shapes)
            if trial.cost(index) < current.cost(index) and not (keep_shapes and swapped):
                return trial, ""
            reason = swapped
        scale /= 2
    return None, reason


def _swapped(before: Sequence[str], after: Sequence[str]) -> str:
    """The shapes (clusters or rotations) whose modes change places between two designs,
    e.g. "rx/y+x"; "" if none do. Within a cluster modes may change places freely."""
    pairs = sorted(
        {"/".join(sorted(pair)) for pair in zip(before, after, strict=True) if pair[0] != pair[1]}
    )
    return ", ".join(pairs)


def _unreachable(targets: np.ndarray, nearest: _Trial, reason: str) -> SuspensionTargetsError:
    """The error for ``targets`` with ``nearest`` the nearest design found.

    The tracked frequencies of ``nearest`` are re-taken with the clusters of their own values
    (`target_clusters`), so that they are targets that design meets: a target moved out of
    its cluster is the frequency of its own mode."""
    tracked = nearest.tracked
    for _ in range(3):
        clusters = target_clusters(tracked)
        tracked, _ = tracked_frequencies(
            nearest.frequencies, nearest.modes, nearest.mass, clusters, nearest.dominant
        )
        if target_clusters(tracked) == clusters:
            break
    miss = np.abs(np.log(tracked / targets))
    unmet = tuple(axis for axis, r in zip(_AXES, miss, strict=True) if r >= _MET)
    if reason == _NO_REST:
        said = "nearer, the vehicle has no stable rest on its springs"
    elif reason.startswith("no convergence"):
        said = reason
    elif reason:
        said = f"nearer, the tracked modes change places with others ({reason} swap shapes)"
    else:
        said = "no nearer design is found from there (a local least-squares minimum)"
    return SuspensionTargetsError(targets, unmet, tracked, np.exp(nearest.log_k), said)

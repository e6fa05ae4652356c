"""Did a run stay where its linear perturbation equations hold? Measured on every run.

The perturbation equations are linear in the perturbation q: a rotation enters as its first
order θ, a beam as linear elasticity. That is a result only while q is small, so each run
measures, over its whole history:

* ``elastic_rotation_rad``: the largest rotation of any FE node of a flexible link, rad;
  warn 0.15, error 0.46. The elastica of an end-loaded cantilever: the linear tip deflection
  is 1 % too large at a tip rotation of 0.15 rad, 10 % at 0.46 rad.
* ``deflection_over_length``: the largest node displacement of a flexible link over the
  link's length; warn 0.10, error 0.30. The same elastica: 1 % at δ/L = 0.10, 10 % at 0.30.
* ``vehicle_rotation_rad``: the largest rotation of the vehicle from its nominal path, rad;
  warn 0.07, error 0.25. Measured (``benchmarks/linearity_vs_aba.py``): the rigid robot on
  the suspension, run ever faster, departs from the nonlinear ABA reference by 5 % of its
  peak tip error at a vehicle rotation of 0.07 rad and by 19 % at 0.25 rad (the neglected
  second-order geometry, r θ²/2 against r θ, grows as θ/2).
* ``joint_deviation_rad``: the largest joint deviation from the command, rad; warn 0.245,
  error 0.775: sin θ ≈ θ, whose relative error θ²/6 is 1 % at 0.245 rad and 10 % at
  0.775 rad. (Measured: the rigid arm, locked, run ever faster, stays within 0.14 % of the
  ABA reference up to a joint deviation of 0.036 rad; the PD keeps it far below.) Revolute
  and continuous joints only: a prismatic joint's deviation moves its child along the axis,
  linearly, and is not thresholded, like the vehicle's translation.

(The elastica numbers: ``docs/reliability.md``, "The linearisation's validity".)

The vehicle's translation from its nominal path (``vehicle_translation_m``) is reported but
not thresholded: it enters the linear springs exactly; only its rotation is linearised.

`linearisation_validity` measures; `check_validity` warns (`FlexmmWarning`) beyond a warn
threshold and raises `ValidityError` beyond an error threshold, naming the quantity, where
and when. Studies that explore beyond the thresholds on purpose pass ``validity="warn"`` or
``"off"`` to `flexmm.simulate`.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from flexmm.dynamics.system import RobotSystem
from flexmm.errors import FlexmmWarning, ValidityError

__all__ = [
    "RUNAWAY_FACTOR",
    "THRESHOLDS",
    "VALIDITY_MODES",
    "Measure",
    "ValidityReport",
    "ValidityTracker",
    "check_validity",
    "first_runaway",
    "linearisation_validity",
]

#: (warn, error) of each measured quantity (module docstring for the reasons).
THRESHOLDS: Mapping[str, tuple[float, float]] = {
    "elastic_rotation_rad": (0.15, 0.46),
    "deflection_over_length": (0.10, 0.30),
    "vehicle_rotation_rad": (0.07, 0.25),
    "joint_deviation_rad": (0.245, 0.775),
}

#: What `check_validity` does beyond the thresholds: "error" (warn, then raise), "warn"
#: (warn only) or "off" (measure and record only).
VALIDITY_MODES = ("error", "warn", "off")


@dataclass(frozen=True)
class Measure:
    """One measured quantity: its largest value, where (a link, joint or "vehicle") and
    when (s)."""

    value: float
    where: str
    time: float

    @property
    def as_dict(self) -> dict[str, float | str]:
        return {"value": self.value, "where": self.where, "time_s": self.time}


@dataclass(frozen=True)
class ValidityReport:
    """The measures of one run (`THRESHOLDS` keys, plus ``vehicle_translation_m``)."""

    measures: Mapping[str, Measure] = field(default_factory=dict)

    def level(self, name: str) -> str:
        """ "ok", "warn" or "error" for ``name``."""
        if name not in THRESHOLDS or name not in self.measures:
            return "ok"
        warn, error = THRESHOLDS[name]
        value = self.measures[name].value
        return "error" if value > error else "warn" if value > warn else "ok"

    @property
    def worst(self) -> str:
        levels = [self.level(name) for name in self.measures]
        return "error" if "error" in levels else "warn" if "warn" in levels else "ok"

    def as_dict(self) -> dict[str, object]:
        """JSON-ready, for the run's metadata."""
        return {
            "level": self.worst,
            **{
                name: {
                    **m.as_dict,
                    "warn": THRESHOLDS.get(name, (None, None))[0],
                    "error": THRESHOLDS.get(name, (None, None))[1],
                    "level": self.level(name),
                }
                for name, m in self.measures.items()
            },
        }

    def lines(self) -> list[str]:
        """One line per quantity, for a run's summary."""
        out = []
        for name, m in self.measures.items():
            bound = THRESHOLDS.get(name)
            limits = "" if bound is None else f" (warn {bound[0]:g}, error {bound[1]:g})"
            out.append(
                f"{name} {m.value:.3g}{limits} at {m.where}, t = {m.time:.3f} s: {self.level(name)}"
            )
        return out


#: A run whose measure passes this multiple of its error threshold has run away: it is
#: stopped at that step as diverged (`first_runaway`), not carried on to absurd numbers.
RUNAWAY_FACTOR = 10.0


def _link_lengths(system: RobotSystem) -> list[float]:
    """Each flexible link's length: the largest distance between two of its FE nodes, m."""
    lengths = []
    for item in system.perturbation.flexible:
        positions = item.link.body.node_positions
        span = np.linalg.norm(positions[:, None, :] - positions[None, :, :], axis=2).max()
        lengths.append(float(span))
    return lengths


def _histories(
    system: RobotSystem, coordinates: np.ndarray, lengths: list[float] | None = None
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Each quantity's value at every step (steps,) and where it is largest at that step;
    ``lengths``: `_link_lengths` (computed if not given)."""
    pert = system.perturbation
    x = np.asarray(coordinates, dtype=float)[:, : pert.size]
    steps = len(x)
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    layout = pert.layout
    if len(layout.vehicle) == 6:
        xi = x[:, layout.vehicle]
        vehicle = np.full(steps, "vehicle", dtype=object)
        out["vehicle_rotation_rad"] = (np.linalg.norm(xi[:, 3:], axis=1), vehicle)
        out["vehicle_translation_m"] = (np.linalg.norm(xi[:, :3], axis=1), vehicle)
    revolute = ~system.models.prismatic
    joints = np.asarray(layout.joints)
    names = np.array(system.models.joint_names, dtype=object)
    if len(joints):
        joints, names = joints[revolute], names[revolute]
    if len(joints):
        deviation = np.abs(x[:, joints])
        worst = np.argmax(deviation, axis=1)
        out["joint_deviation_rad"] = (deviation[np.arange(steps), worst], names[worst])
    if pert.flexible:
        full = np.zeros((steps, pert.n_full))
        full[:, pert.kept] = x
        rotations, deflections, link_names = [], [], []
        lengths = _link_lengths(system) if lengths is None else lengths
        for item, length in zip(pert.flexible, lengths, strict=True):
            link = item.link
            nodes = (full[:, item.eta] @ link.psi.T).reshape(steps, -1, 6)  # nodal displacements
            # the largest norm over the nodes as the root of the largest square: the bits of
            # np.linalg.norm's (x² + y²) + z², its root taken once a step, not once a node
            squares = nodes * nodes
            turned = squares[:, :, 3] + squares[:, :, 4] + squares[:, :, 5]
            moved = squares[:, :, 0] + squares[:, :, 1] + squares[:, :, 2]
            rotations.append(np.sqrt(turned.max(axis=1)))
            deflections.append(np.sqrt(moved.max(axis=1)) / max(length, 1e-300))
            link_names.append(link.name)
        labels = np.array(link_names, dtype=object)
        for key, values in (
            ("elastic_rotation_rad", rotations),
            ("deflection_over_length", deflections),
        ):
            stack = np.column_stack(values)
            worst = np.argmax(stack, axis=1)
            out[key] = (stack[np.arange(steps), worst], labels[worst])
    return out


class ValidityTracker:
    """A run's measures gathered as its coordinates come, block by block: each block is
    checked for a runaway (`add`) and the run's largest values kept, so the report
    (`report`) needs no second pass over the whole history."""

    def __init__(self, system: RobotSystem):
        self.system = system
        self.steps = 0
        self._lengths = _link_lengths(system)
        self._largest: dict[str, Measure] = {}

    def add(self, times: np.ndarray, coordinates: np.ndarray) -> tuple[int, str, str, float] | None:
        """Take the next steps' ``coordinates`` (steps, ≥ n) at ``times`` (s); returns the
        first step among them at which a measure passes `RUNAWAY_FACTOR` × its error
        threshold, as (step index in ``coordinates``, quantity, where, value), or None."""
        t = np.asarray(times, dtype=float)
        first = None
        for name, (values, where) in _histories(self.system, coordinates, self._lengths).items():
            if values.size:
                k = int(np.argmax(values))
                kept = self._largest.get(name)
                if kept is None or values[k] > kept.value:  # the earliest of equal largest
                    self._largest[name] = Measure(float(values[k]), str(where[k]), float(t[k]))
            if name not in THRESHOLDS:
                continue
            beyond = np.flatnonzero(~(values <= RUNAWAY_FACTOR * THRESHOLDS[name][1]))  # NaN
            if beyond.size and (first is None or beyond[0] < first[0]):
                k = int(beyond[0])
                first = (k, name, str(where[k]), float(values[k]))
        self.steps += len(t)
        return first

    def report(self) -> ValidityReport:
        """The measures of the steps taken so far."""
        return ValidityReport(dict(self._largest))


def linearisation_validity(
    system: RobotSystem, times: np.ndarray, coordinates: np.ndarray
) -> ValidityReport:
    """The measures of a run of ``system``: ``coordinates`` (steps, ≥ n) the perturbation
    coordinates at ``times`` (s), any sensor states after them."""
    tracker = ValidityTracker(system)
    tracker.add(times, coordinates)
    return tracker.report()


def first_runaway(
    system: RobotSystem, coordinates: np.ndarray
) -> tuple[int, str, str, float] | None:
    """The first step at which a measure passes `RUNAWAY_FACTOR` × its error threshold, as
    (step index in ``coordinates``, quantity, where, value); None if none does."""
    return ValidityTracker(system).add(np.zeros(len(coordinates)), coordinates)


def check_validity(report: ValidityReport, mode: str = "error", *, source: str = "run") -> None:
    """Act on ``report`` as ``mode`` says (`VALIDITY_MODES`).

    Warns:
        FlexmmWarning: a quantity beyond its warn threshold (modes "error" and "warn").

    Raises:
        ValidityError: a quantity beyond its error threshold (mode "error").
        ValueError: an unknown ``mode``.
    """
    if mode not in VALIDITY_MODES:
        raise ValueError(f"validity must be one of {VALIDITY_MODES}, got {mode!r}")
    if mode == "off":
        return
    errors = []
    for name, m in report.measures.items():
        level = report.level(name)
        if level == "ok":
            continue
        warn, error = THRESHOLDS[name]
        text = (
            f"{source}: {name} reached {m.value:.3g} at {m.where} (t = {m.time:.3f} s), beyond "
            f"the linear model's {'error' if level == 'error' else 'warning'} threshold "
            f"{error if level == 'error' else warn:g}"
        )
        if level == "error" and mode == "error":
            errors.append(text)
        else:
            warnings.warn(text + " (flexmm.dynamics.validity)", FlexmmWarning, stacklevel=3)
    if errors:
        raise ValidityError(
            "; ".join(errors)
            + ": the perturbation equations are linear in small deflections, and this run "
            "left them, so its numbers are not a result (stiffer links, a slower motion or "
            "a stiffer suspension bring it back; simulate(..., validity='warn') to study it "
            "anyway)"
        )

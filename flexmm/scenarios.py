"""The paper's cases as data, and their comparison with the paper's reported values.

| case | links | suspension | gravity | feed-forward | paper |
|---|---|---|---|---|---|
| S1  | rigid | locked | on  | gravity | 0.25 mm; 150 / 900 N·m |
| S2  | rigid | locked | on  | none    | 3.5 mm |
| S5R | rigid | on     | on  | gravity | (not in the paper: S5 with stiff links) |

The flexible cases S3–S5 need the flexible-link dynamics and are not defined here yet.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

from flexmm.dynamics.simulate import simulate
from flexmm.dynamics.system import build_system
from flexmm.errors import SpecError
from flexmm.model.paper_arm import paper_spec_path
from flexmm.model.spec import RobotSpec, load_spec
from flexmm.results import SimulationResult

__all__ = ["CASES", "Case", "ComparisonRow", "PaperValue", "compare_with_paper", "run_case"]


@dataclass(frozen=True)
class PaperValue:
    """A value the paper reports. quantity: a key of `case_quantities`."""

    quantity: str
    unit: str
    value: float


@dataclass(frozen=True)
class Case:
    """One simulated situation of the paper's study.

    Attributes:
        name: short name ("S1").
        title: one-line description.
        locked: suspension locked.
        gravity: gravity on.
        feedforward: "gravity", "none" or "inverse_dynamics".
        paper: values the paper reports for it.
    """

    name: str
    title: str
    locked: bool
    gravity: bool
    feedforward: str
    paper: tuple[PaperValue, ...] = ()


CASES: Mapping[str, Case] = {
    "S1": Case(
        "S1",
        "rigid links, locked suspension, gravity feed-forward",
        True,
        True,
        "gravity",
        (
            PaperValue("max_tip_error", "mm", 0.25),
            PaperValue("peak_torque_joint1", "N·m", 150.0),
            PaperValue("peak_torque_joint2", "N·m", 900.0),
        ),
    ),
    "S2": Case(
        "S2",
        "rigid links, locked suspension, no feed-forward",
        True,
        True,
        "none",
        (PaperValue("max_tip_error", "mm", 3.5),),
    ),
    "S5R": Case(
        "S5R",
        "rigid links on the suspension, gravity feed-forward",
        False,
        True,
        "gravity",
    ),
}

_UNITS = {
    "max_tip_error": ("mm", 1e3),
    "max_tip_error_vehicle_frame": ("mm", 1e3),
    "peak_vehicle_translation": ("mm", 1e3),
    "peak_vehicle_rotation": ("deg", 180 / math.pi),
    "peak_vehicle_yaw": ("deg", 180 / math.pi),
}


def case_quantities(result: SimulationResult) -> dict[str, tuple[str, float]]:
    """The reported quantities of a result: name -> (unit, value in that unit)."""
    out = {
        "max_tip_error": ("mm", 1e3 * result.max_tip_error),
    }
    if "tip_error_vehicle_frame" in result.extra:
        out["max_tip_error_vehicle_frame"] = (
            "mm",
            1e3 * float(result.extra["tip_error_vehicle_frame"].max()),
        )
    for name, peak in zip(result.joint_names, result.peak_joint_torque, strict=False):
        out[f"peak_torque_{name}"] = ("N·m", float(peak))
    if not result.metadata.get("locked", True):
        pose = result.vehicle_pose
        swing = pose.max(axis=0) - pose.min(axis=0)
        out["peak_vehicle_translation"] = ("mm", 1e3 * float(max(swing[:3])))
        out["peak_vehicle_rotation"] = ("deg", math.degrees(float(max(swing[3:5]))))
        out["peak_vehicle_yaw"] = ("deg", math.degrees(float(swing[5])))
    return out


@dataclass(frozen=True)
class ComparisonRow:
    """One line of the comparison table (``paper`` is None where the paper gives nothing)."""

    case: str
    quantity: str
    unit: str
    paper: float | None
    flexmm: float


def compare_with_paper(results: Mapping[str, SimulationResult]) -> list[ComparisonRow]:
    """Rows case × quantity for every quantity of every result, the paper's value beside."""
    rows = []
    for name, result in results.items():
        reported = {p.quantity: p.value for p in CASES[name].paper} if name in CASES else {}
        for quantity, (unit, value) in case_quantities(result).items():
            rows.append(ComparisonRow(name, quantity, unit, reported.get(quantity), value))
    return rows


def run_case(
    name: str,
    spec: RobotSpec | str | Path | None = None,
    *,
    step: float | None = None,
    progress: Callable[[float], None] | None = None,
) -> SimulationResult:
    """Simulate case ``name`` (a key of `CASES`) for ``spec`` (the paper's robot if None)."""
    if name not in CASES:
        raise SpecError("<cases>", "case", "one of " + ", ".join(CASES), name)
    case = CASES[name]
    if spec is None:
        spec = paper_spec_path()
    if not isinstance(spec, RobotSpec):
        spec = load_spec(spec)
    system = build_system(
        spec, locked=case.locked, gravity=case.gravity, feedforward=case.feedforward
    )
    return simulate(system, step=step, progress=progress, name=name)

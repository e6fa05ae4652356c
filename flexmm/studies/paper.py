"""The paper's whole study, computed: every case under both calibrations, the comparison
with the paper's numbers and the convergence in elements and modes. Its figures and the
reproduction report are `flexmm.studies.paper_report`.

Another robot (a spec that `is_paper_robot` rejects) runs the same cases with its flexible
links as its sidecar gives them (calibration ``as_specified``: the paper's two calibrations
are fitted to the paper's robot) and is compared with itself, not with the paper's numbers:
each flexible case with its rigid one, the locked vehicle with the vehicle on its suspension
(`PaperStudy.self_comparison`); its rows carry no paper values (``paper`` None).

Use::

    study = run_paper_study(spec)
    rows = study.rows()                  # case, quantity, unit, paper, flexmm
    pairs = study.self_comparison()      # rigid vs flexible, locked vs suspension
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from flexmm.model.paper_arm import paper_spec_path
from flexmm.model.spec import RobotSpec, load_spec
from flexmm.results import SimulationResult
from flexmm.studies.cases import (
    ComparisonRow,
    calibrated_spec,
    case_quantities,
    compare_with_paper,
    lowest_frequency,
    run_case,
)

__all__ = [
    "ConvergencePoint",
    "PaperStudy",
    "SelfComparisonRow",
    "convergence_study",
    "file_name",
    "is_paper_robot",
    "label",
    "robot_name",
    "run_paper_study",
]

RIGID_CASES = ("S1", "S2", "S5R")
FLEXIBLE_CASES = ("S3", "S4", "S5")
#: The calibrations of the paper's robot's flexible cases, and another robot's one.
PAPER_CALIBRATIONS = ("design_rule", "reported_errors")
#: The calibration of S5's suspension corners (on reported_errors' links): run for S5 only.
CORNER_CALIBRATION = "corner_geometry"
OWN_CALIBRATION = "as_specified"


def _same_file(a: Path, b: Path) -> bool:
    """The same file, or two files with the same bytes."""
    try:
        a, b = Path(a).resolve(), Path(b).resolve()
        return a == b or a.read_bytes() == b.read_bytes()
    except OSError:
        return False


def is_paper_robot(spec: RobotSpec) -> bool:
    """Whether ``spec`` describes the paper's robot, the one of the shipped sidecar
    (`flexmm.model.paper_arm.paper_spec_path`): its URDF is the shipped one (or has the
    same bytes, a copy), no arm is mounted in its place, and its vehicle (suspension),
    controller and flexible links are the shipped sidecar's. Its manoeuvre (``motion``)
    and numerics (``simulation``) may differ: they change the run, not the robot. Only the
    paper's robot is compared with the paper's numbers and runs the paper's calibrations."""
    paper = load_spec(paper_spec_path())
    if spec.model.urdf_text is not None or not _same_file(spec.model.urdf, paper.model.urdf):
        return False
    model = dataclasses.replace(spec.model, urdf=paper.model.urdf)
    return (model, spec.suspension, spec.control, spec.flexible) == (
        paper.model,
        paper.suspension,
        paper.control,
        paper.flexible,
    )


def robot_name(spec: RobotSpec) -> str:
    """The robot's name for a title: the mounted arm's (``model.arm``), else the URDF's file
    name, with the sidecar's file name: "ur5 (ur5_on_vehicle.toml)"."""
    robot = Path(spec.model.arm).stem if spec.model.arm else Path(spec.model.urdf).stem
    return f"{robot} ({Path(spec.file).name})"


def label(case: str, calibration: str | None) -> str:
    """Result label: "S1" for rigid cases, "S4 [reported_errors]" for flexible ones."""
    return case if calibration is None else f"{case} [{calibration}]"


@dataclass(frozen=True)
class ConvergencePoint:
    """S4 with a given mesh: elements per link, fixed-interface modes on links 2 and 3,
    total coordinates, maximum tip error (m) and lowest natural frequency (Hz)."""

    elements: int
    modes: int
    coordinates: int
    max_tip_error: float
    lowest_frequency_hz: float


def convergence_study(
    spec: RobotSpec, calibration: str, meshes=((5, 2), (10, 2), (20, 2), (10, 0), (10, 4), (10, 6))
) -> list[ConvergencePoint]:
    """S4's tip error and the lowest frequency as elements and modes are varied (modes in
    whole bending pairs: Craig-Bampton would round an odd count up)."""
    import dataclasses

    from flexmm.control.system import build_system
    from flexmm.dynamics.simulate import simulate
    from flexmm.dynamics.system import SystemOptions

    base = calibrated_spec(spec, calibration)
    out = []
    for elements, modes in meshes:
        links = tuple(
            dataclasses.replace(
                f, elements=elements, normal_modes=f.normal_modes if f.normal_modes == 0 else modes
            )
            for f in base.flexible
        )
        trial = dataclasses.replace(base, flexible=links)
        system = build_system(trial, SystemOptions(locked=True, flexible=True))
        result = simulate(system)
        out.append(
            ConvergencePoint(
                elements,
                modes,
                system.perturbation.size,
                result.max_tip_error,
                lowest_frequency(trial),
            )
        )
    return out


@dataclass(frozen=True)
class SelfComparisonRow:
    """One quantity of two cases of the same robot that differ in one thing.

    Attributes:
        varied: "links" (``reference_case`` rigid, ``case`` flexible) or "vehicle"
            (``reference_case`` on the locked vehicle, ``case`` on its suspension).
        held: what the two cases share ("locked vehicle", "rigid links", ...).
        reference_case, case: their labels (`label`).
        quantity, unit: a quantity of `flexmm.studies.cases.case_quantities`, its unit.
        reference, value: its value in ``reference_case`` and in ``case``.
    """

    varied: str
    held: str
    reference_case: str
    case: str
    quantity: str
    unit: str
    reference: float
    value: float

    @property
    def difference(self) -> float:
        """``value - reference``: flexible − rigid, or suspension − locked."""
        return self.value - self.reference

    @property
    def ratio(self) -> float:
        """``value / reference`` (NaN where the reference is 0)."""
        return self.value / self.reference if self.reference != 0 else math.nan


@dataclass(frozen=True)
class PaperStudy:
    """Results of every case, labelled as `label` says, and the lowest natural frequency
    (Hz, joints clamped, pose B) of the arm under each calibration (the paper's two for the
    paper's robot, ``as_specified`` for another)."""

    results: dict[str, SimulationResult]
    lowest_frequency_hz: dict[str, float]
    spec: RobotSpec

    @functools.cached_property
    def paper_robot(self) -> bool:
        """The spec is the paper's robot (`is_paper_robot`): compared with the paper."""
        return is_paper_robot(self.spec)

    def rows(self) -> list[ComparisonRow]:
        """The comparison table: every case's quantities, then per calibration the ratios
        S4/S1 and S5/S4 of the maximum tip errors and the lowest natural frequency. For
        another robot than the paper's every row's ``paper`` is None."""
        paper = self.paper_robot
        rows = compare_with_paper(self.results)
        if not paper:
            rows = [dataclasses.replace(row, paper=None) for row in rows]

        def reported(value: float) -> float | None:
            return value if paper else None

        s1 = self.results["S1"].max_tip_error
        for cal, freq in self.lowest_frequency_hz.items():
            s4 = self.results[label("S4", cal)].max_tip_error
            s5 = self.results[label("S5", cal)].max_tip_error
            rows.append(
                ComparisonRow(label("S4/S1", cal), "tip_error_ratio", "-", reported(48.0), s4 / s1)
            )
            rows.append(
                ComparisonRow(
                    label("S5/S4", cal), "tip_error_ratio", "-", reported(250.0 / 12.0), s5 / s4
                )
            )
            rows.append(
                ComparisonRow(
                    label("arm", cal), "lowest_natural_frequency", "Hz", reported(30.0), freq
                )
            )
        return rows

    def self_comparison(self) -> list[SelfComparisonRow]:
        """The robot against itself, per calibration: each flexible case against the rigid
        case of the same vehicle (S3 and S4 against S1, S5 against S5R), then the locked
        vehicle against its suspension (S1 against S5R, S4 against S5); every quantity the
        two share. S3 (no gravity) is compared with S1 in its tip error only: S1's
        feed-forward cancels the rigid arm's weight, so its error is the motion's, which S3
        adds the flexing to, but its torques carry the weight that S3's do not."""
        links, vehicle = [], []
        for cal in self.lowest_frequency_hz:
            s3, s4, s5 = (label(case, cal) for case in FLEXIBLE_CASES)
            tip = ("max_tip_error",)
            links += self._pairs("links", "locked vehicle, no gravity", "S1", s3, tip)
            links += self._pairs("links", "locked vehicle", "S1", s4)
            links += self._pairs("links", "on the suspension", "S5R", s5)
            vehicle += self._pairs("vehicle", "flexible links", s4, s5)
        return links + self._pairs("vehicle", "rigid links", "S1", "S5R") + vehicle

    def _pairs(self, varied, held, reference_case, case, only=None) -> list[SelfComparisonRow]:
        first = case_quantities(self.results[reference_case])
        second = case_quantities(self.results[case])
        return [
            SelfComparisonRow(
                varied, held, reference_case, case, quantity, unit, first[quantity][1], value
            )
            for quantity, (unit, value) in second.items()
            if quantity in first and (only is None or quantity in only)
        ]


def run_paper_study(
    spec: RobotSpec,
    *,
    step: float | None = None,
    progress: Callable[[str], Callable[[float], None] | None] = lambda name: None,
) -> PaperStudy:
    """Run S1, S2, S5R and, for each calibration (the paper's two for the paper's robot,
    ``as_specified`` for another: `is_paper_robot`), S3, S4, S5. ``progress(label)`` gives
    the progress callback of each run (or None)."""
    results = {}
    for case in RIGID_CASES:
        results[case] = run_case(case, spec, step=step, progress=progress(case))
    frequencies = {}
    for cal in PAPER_CALIBRATIONS if is_paper_robot(spec) else (OWN_CALIBRATION,):
        frequencies[cal] = lowest_frequency(calibrated_spec(spec, cal))
        for case in FLEXIBLE_CASES:
            name = label(case, cal)
            results[name] = run_case(
                case, spec, calibration=cal, step=step, progress=progress(name)
            )
    if is_paper_robot(spec):  # the third calibration fits S5 alone (the corners' footprint)
        name = label("S5", CORNER_CALIBRATION)
        results[name] = run_case(
            "S5", spec, calibration=CORNER_CALIBRATION, step=step, progress=progress(name)
        )
    return PaperStudy(results, frequencies, spec)


def file_name(text: str) -> str:
    """A result label as a folder name: "S4 [reported_errors]" -> "S4_reported_errors"."""
    return text.replace(" [", "_").replace("]", "").replace("/", "_")

"""The paper's whole study, computed: every case under both calibrations, the comparison
with the paper's numbers and the convergence in elements and modes. Its figures and the
reproduction report are `flexmm.studies.paper_report`.

Use::

    study = run_paper_study(spec)
    rows = study.rows()                  # case, quantity, unit, paper, flexmm
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from flexmm.model.spec import RobotSpec
from flexmm.results import SimulationResult
from flexmm.studies.cases import (
    ComparisonRow,
    calibrated_spec,
    compare_with_paper,
    lowest_frequency,
    run_case,
)

__all__ = [
    "ConvergencePoint",
    "PaperStudy",
    "convergence_study",
    "file_name",
    "label",
    "run_paper_study",
]

RIGID_CASES = ("S1", "S2", "S5R")
FLEXIBLE_CASES = ("S3", "S4", "S5")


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
class PaperStudy:
    """Results of every case, labelled as `label` says, and the lowest natural frequency
    (Hz, joints clamped, pose B) of the arm under each calibration."""

    results: dict[str, SimulationResult]
    lowest_frequency_hz: dict[str, float]
    spec: RobotSpec

    def rows(self) -> list[ComparisonRow]:
        """The comparison table: every case's quantities, then per calibration the ratios
        S4/S1 and S5/S4 of the maximum tip errors and the lowest natural frequency."""
        rows = compare_with_paper(self.results)
        s1 = self.results["S1"].max_tip_error
        for cal, freq in self.lowest_frequency_hz.items():
            s4 = self.results[label("S4", cal)].max_tip_error
            s5 = self.results[label("S5", cal)].max_tip_error
            rows.append(ComparisonRow(label("S4/S1", cal), "tip_error_ratio", "-", 48.0, s4 / s1))
            rows.append(
                ComparisonRow(label("S5/S4", cal), "tip_error_ratio", "-", 250.0 / 12.0, s5 / s4)
            )
            rows.append(
                ComparisonRow(label("arm", cal), "lowest_natural_frequency", "Hz", 30.0, freq)
            )
        return rows


def run_paper_study(
    spec: RobotSpec,
    *,
    step: float | None = None,
    progress: Callable[[str], Callable[[float], None] | None] = lambda name: None,
) -> PaperStudy:
    """Run S1, S2, S5R and, for each calibration, S3, S4, S5. ``progress(label)`` gives
    the progress callback of each run (or None)."""
    results = {}
    for case in RIGID_CASES:
        results[case] = run_case(case, spec, step=step, progress=progress(case))
    frequencies = {}
    for cal in ("design_rule", "reported_errors"):
        frequencies[cal] = lowest_frequency(calibrated_spec(spec, cal))
        for case in FLEXIBLE_CASES:
            name = label(case, cal)
            results[name] = run_case(
                case, spec, calibration=cal, step=step, progress=progress(name)
            )
    return PaperStudy(results, frequencies, spec)


def file_name(text: str) -> str:
    """A result label as a folder name: "S4 [reported_errors]" -> "S4_reported_errors"."""
    return text.replace(" [", "_").replace("]", "").replace("/", "_")

"""Studies built on flexmm's building blocks: the paper's cases and report, the control
study, sweeps.

* `flexmm.studies.cases`: the paper's cases S1-S5 (and S5R, S5L), its two calibrations,
  the comparison with its numbers (`run_case`, `calibrated_spec`, `compare_with_paper`);
* `flexmm.studies.paper`, `.paper_report`: all cases of both calibrations; their figures and
  the reproduction report;
* `flexmm.studies.control_variants`, `.control`, `.control_report`: S5 under controllers
  beyond the paper, their stability and actuator limits, and their report;
* `flexmm.studies.sweep`: variants of a spec run on any executor.

Their numbers live in ``docs/reproduction/`` (``flexmm report --out docs/reproduction``), not here.
"""

from flexmm.studies.cases import CALIBRATIONS, CASES, calibrated_spec, compare_with_paper, run_case
from flexmm.studies.control import ControlStudy, controlled_system, run_control_study
from flexmm.studies.control_variants import CONTROLLERS, ControllerVariant
from flexmm.studies.paper import PaperStudy, run_paper_study
from flexmm.studies.paper_report import write_report
from flexmm.studies.sweep import Variant, run_sweep

__all__ = [
    "CALIBRATIONS",
    "CASES",
    "CONTROLLERS",
    "ControlStudy",
    "ControllerVariant",
    "PaperStudy",
    "Variant",
    "calibrated_spec",
    "compare_with_paper",
    "controlled_system",
    "run_case",
    "run_control_study",
    "run_paper_study",
    "run_sweep",
    "write_report",
]

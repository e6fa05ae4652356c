"""Print the input campaign's table (docs/reliability.md): run the campaign's property-based
tests themselves (same derandomised examples as in the suite) and every file of the URDF
corpus, and count the outcomes the tests recorded.

    python tests/reliability/campaign_summary.py

Exits 1 if any test failed, i.e. an input ended in an unexplained exception or a non-finite
result.
"""

from __future__ import annotations

import sys
import tempfile
import time
import traceback
import warnings
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

import reliability_campaign as rc
import test_spec_campaign
import test_urdf_corpus
from test_hostile_xml import HOSTILE
from test_urdf_corpus import CORPUS, MALFORMED, VALID, WARNS

from flexmm.errors import FlexmmError, FlexmmWarning
from flexmm.model.urdf_check import check_urdf

COLUMNS = (
    "valid",
    "SpecError",
    "ModelError",
    "DivergenceError",
    "FlexmmError",
    rc.KNOWN_EQUILIBRIUM_DEFECT,
    "unexplained",
)
ROWS = {
    "spec_parse": "sidecar: keys removed, renamed, retyped; NaN/inf, negative, zero, huge "
    "values; wrong shapes; unknown link/joint names (parse)",
    "spec_build": "sidecar: the same on vehicle/control/motion/gravity, parsed and built "
    "(locked and on the suspension)",
    "spec_numbers": "sidecar: numbers of the build tables set to ±1e-12…1e16 or 0, parsed "
    "and built",
    "spec_matrices": "suspension matrices: SPD, indefinite, non-symmetric, zero, NaN, huge, "
    "wrong shape, ragged, scalar; parsed and built",
    "urdf_mutation": "URDF: paper's file with masses, inertias, origins, axes, limits, types, "
    "names set to bad values, elements deleted or duplicated; checked and loaded",
}


class _TempFactory:
    """What the URDF test needs of pytest's tmp_path_factory."""

    def __init__(self, folder: str):
        self.folder = Path(folder)

    def getbasetemp(self) -> Path:
        return self.folder


def _run_tests(folder: str) -> list[str]:
    tests = [
        test_spec_campaign.test_mutated_specs_load_or_raise_a_named_error,
        test_spec_campaign.test_mutated_build_tables_build_a_finite_system_or_raise_a_named_error,
        test_spec_campaign.test_extreme_numbers_build_a_finite_system_or_raise_a_named_error,
        test_spec_campaign.test_suspension_matrices_build_a_finite_system_or_raise_a_named_error,
    ]
    failures = []
    for test in tests:
        try:
            test()
        except Exception:
            failures.append(f"{test.__name__}:\n{traceback.format_exc()}")
    try:
        test_urdf_corpus.test_mutated_paper_urdfs_load_or_raise_a_named_error(
            tmp_path_factory=_TempFactory(folder)
        )
    except Exception:
        failures.append(f"urdf mutations:\n{traceback.format_exc()}")
    return failures


def _corpus() -> tuple[Counter, Counter]:
    corpus, hostile = Counter(), Counter()
    for path in sorted(CORPUS.glob("*.urdf")):
        target = hostile if path.name in HOSTILE else corpus
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", FlexmmWarning)
            try:
                check_urdf(path)
                ok = path.name in VALID or path.name in WARNS
                target["valid" if ok else "unexplained"] += 1
                if path.name in WARNS and not caught:
                    target["unexplained"] += 1
            except FlexmmError as exc:
                named = path.name in MALFORMED and all(f in str(exc) for f in MALFORMED[path.name])
                target[rc.check_named(exc, path) if named else "unexplained"] += 1
    return corpus, hostile


def main() -> int:
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as folder, warnings.catch_warnings():
        warnings.simplefilter("ignore", FlexmmWarning)
        failures = _run_tests(folder)
    corpus, hostile = _corpus()
    rows = [(ROWS[name], rc.OUTCOMES[name]) for name in ROWS]
    rows.append(("URDF corpus: hand-written malformed files (tests/reliability/corpus)", corpus))
    rows.append(("hostile XML: entity expansion, XXE, external DTD, XInclude (corpus)", hostile))
    header = ["input class", "cases", *COLUMNS]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    total: Counter = Counter()
    for label, count in rows:
        total.update(count)
        cells = [label, str(sum(count.values())), *(str(count.get(c, 0)) for c in COLUMNS)]
        print("| " + " | ".join(cells) + " |")
    cells = ["**total**", str(sum(total.values())), *(str(total.get(c, 0)) for c in COLUMNS)]
    print("| " + " | ".join(cells) + " |")
    for failure in failures:
        print(f"\nFAILED {failure}", file=sys.stderr)
    print(f"\n({time.perf_counter() - start:.1f} s)", file=sys.stderr)
    return 1 if failures or total.get("unexplained", 0) else 0


if __name__ == "__main__":
    sys.exit(main())

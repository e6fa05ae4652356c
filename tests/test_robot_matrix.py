"""The robot matrix (issue 12): every serial arm of example-robot-data through ``flexmm
init --flexible all``, then ``flexmm run S5 --html`` on the vehicle and ``flexmm run S4`` on
a fixed base, as a user runs them (new processes); and one robot on its own mobile base.
`docs/robots.md` is the same table, measured."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from flexmm.studies.robot_matrix import MATRIX_ROBOTS, MOBILE_BASE, robot_matrix

DOCS = Path(__file__).resolve().parents[1] / "docs" / "robots.md"


@pytest.fixture(scope="module")
def matrix(tmp_path_factory):
    folder = tmp_path_factory.mktemp("matrix")
    rows = robot_matrix(folder, workers=2)  # two cores: the rows two at a time
    return folder, {(row.robot, row.setup): row for row in rows}


@pytest.mark.parametrize("setup", ["vehicle", "fixed"])
@pytest.mark.parametrize("robot", MATRIX_ROBOTS)
def test_every_arm_runs_first_time(matrix, robot, setup):
    folder, rows = matrix
    row = rows[(robot, setup)]
    assert row.exit_code == 0, row.message
    assert not row.warnings  # a first sidecar runs without a warning
    assert row.max_tip_error_mm is not None and math.isfinite(row.max_tip_error_mm)
    assert 0.0 < row.max_tip_error_mm < 100.0  # mm: a PD at 10 Hz, not a runaway
    if row.flexible:
        assert row.lowest_hz is not None and row.lowest_hz > 1.0
    if setup == "vehicle":
        page = folder / f"{robot}-vehicle" / "S5.html"
        assert page.is_file() and page.stat().st_size < 5e6  # the playback, compact


def test_a_robot_on_its_own_mobile_base_runs(matrix):
    _, rows = matrix
    row = rows[(MOBILE_BASE[0], "own base")]
    assert row.exit_code == 0, row.message
    assert not row.warnings
    assert row.flexible  # its arm's links, flexible
    assert row.max_tip_error_mm is not None and math.isfinite(row.max_tip_error_mm)


def test_most_arms_have_flexible_links(matrix):
    _, rows = matrix
    assert sum(bool(row.flexible) for row in rows.values()) >= len(rows) - 2


def test_the_docs_table_is_the_measured_one(matrix):
    """docs/robots.md's exit codes, tip errors (4 digits) and flexible links are this run's:
    the docs say what the code does."""
    _, rows = matrix
    text = DOCS.read_text()
    documented = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 8 and cells[3].isdigit():
            documented[(cells[0], cells[1])] = cells
    assert set(documented) == set(rows)
    for key, row in rows.items():
        cells = documented[key]
        assert int(cells[3]) == row.exit_code, key
        assert cells[4] == format(row.max_tip_error_mm, ".4g"), key
        assert cells[7] == (", ".join(row.flexible) or "none"), key
    assert re.search(r"python -m flexmm\.studies\.robot_matrix", text)

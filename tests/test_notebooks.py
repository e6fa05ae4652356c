"""The notebooks in notebooks/ run from top to bottom, and their own asserts (their last
cells state what each claims) hold; the committed files carry no outputs."""

from __future__ import annotations

import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

NOTEBOOK_DIR = Path(__file__).resolve().parents[1] / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))
TIMEOUT = 300  # s per cell


def test_the_documented_notebooks_exist():
    names = {path.name for path in NOTEBOOKS}
    assert {
        "01_paper_reproduction.ipynb",
        "02_robot_variants.ipynb",
        "03_design_study.ipynb",
        "04_beyond_the_paper.ipynb",
        "05_design.ipynb",
    } <= names


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.stem)
def test_notebook_is_committed_without_outputs(path):
    notebook = nbformat.read(path, as_version=4)
    nbformat.validate(notebook)
    for index, cell in enumerate(notebook.cells):
        if cell.cell_type == "code":
            assert cell.outputs == [], f"{path.name}: cell {index} has outputs"
            assert cell.execution_count is None, f"{path.name}: cell {index} was executed"


# one notebook executed in a process of its own (its kernel is one more): the output
# notebook is written even when a cell fails, the error on stderr
_EXECUTE = """
import sys
import nbclient, nbformat
source, target, folder, timeout = sys.argv[1:5]
notebook = nbformat.read(source, as_version=4)
client = nbclient.NotebookClient(
    notebook, timeout=int(timeout), kernel_name="python3",
    resources={"metadata": {"path": folder}},  # the kernel's working folder
)
try:
    client.execute()  # raises CellExecutionError (with the cell and traceback) on failure
finally:
    nbformat.write(notebook, target)
"""
# the longest first, so that the two at a time finish together (measured: 65, 61, 42, 24
# and 16 s one at a time)
_ORDER = ("05_design", "02_robot_variants", "04_beyond_the_paper", "01_paper_reproduction")


@pytest.fixture(scope="module")
def executed(tmp_path_factory):
    """Every notebook executed from a copy, two at a time (two cores): {path: (exit code,
    stderr, the executed notebook or None)}."""

    def execute(path: Path):
        folder = tmp_path_factory.mktemp(path.stem)
        copy, target = folder / path.name, folder / f"executed_{path.name}"
        shutil.copyfile(path, copy)
        done = subprocess.run(
            [sys.executable, "-c", _EXECUTE, str(copy), str(target), str(folder), str(TIMEOUT)],
            capture_output=True,
            text=True,
            check=False,
        )
        notebook = nbformat.read(target, as_version=4) if target.is_file() else None
        return path, (done.returncode, done.stderr, notebook)

    rank = {name: k for k, name in enumerate(_ORDER)}
    ordered = sorted(NOTEBOOKS, key=lambda path: rank.get(path.stem, len(rank)))
    with ThreadPoolExecutor(max_workers=2) as pool:  # threads wait on the processes
        return dict(pool.map(execute, ordered))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.stem)
def test_notebook_runs_and_its_claims_hold(path, executed):
    code, stderr, notebook = executed[path]
    assert code == 0, f"{path.name} failed:\n{stderr[-4000:]}"
    last = next(c for c in reversed(notebook.cells) if c.cell_type == "code")
    printed = "".join(o.get("text", "") for o in last.outputs if o.output_type == "stream")
    assert "all claims hold" in printed or path.name not in {
        "01_paper_reproduction.ipynb",
        "02_robot_variants.ipynb",
        "03_design_study.ipynb",
        "04_beyond_the_paper.ipynb",
        "05_design.ipynb",
    }

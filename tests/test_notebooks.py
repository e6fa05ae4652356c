"""The notebooks in notebooks/ run from top to bottom, and their own asserts (their last
cells state what each claims) hold; the committed files carry no outputs."""

from __future__ import annotations

import shutil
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


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.stem)
def test_notebook_runs_and_its_claims_hold(path, tmp_path):
    copy = tmp_path / path.name
    shutil.copyfile(path, copy)
    notebook = nbformat.read(copy, as_version=4)
    client = nbclient.NotebookClient(
        notebook,
        timeout=TIMEOUT,
        kernel_name="python3",
        resources={"metadata": {"path": str(tmp_path)}},  # the kernel's working folder
    )
    client.execute()  # raises CellExecutionError (with the cell and traceback) on failure
    last = next(c for c in reversed(notebook.cells) if c.cell_type == "code")
    printed = "".join(o.get("text", "") for o in last.outputs if o.output_type == "stream")
    assert "all claims hold" in printed or path.name not in {
        "01_paper_reproduction.ipynb",
        "02_robot_variants.ipynb",
        "03_design_study.ipynb",
        "04_beyond_the_paper.ipynb",
        "05_design.ipynb",
    }

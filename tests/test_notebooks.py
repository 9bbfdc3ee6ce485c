"""The notebooks run headless against the installed package and are stored with their figures."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest
from conftest import REPO

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOKS = sorted((REPO / "notebooks").glob("*.ipynb"))


def _images(notebook) -> int:
    return sum(
        "image/png" in output.get("data", {})
        for cell in notebook.cells
        if cell.cell_type == "code"
        for output in cell.get("outputs", [])
    )


def test_the_notebooks_exist():
    names = {path.stem for path in NOTEBOOKS}
    assert names == {
        "01_paper_reproduction",
        "02_velocity_limit_sweep",
        "03_mobile_long_seam",
        "04_regression_testing",
        "05_seams_from_geometry",
        "06_weld_job",
    }


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_is_stored_with_its_figures(path: Path):
    notebook = nbformat.read(path, as_version=4)
    assert _images(notebook) >= 1
    assert all(
        output.get("output_type") != "error"
        for cell in notebook.cells
        for output in cell.get("outputs", [])
    )


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs_headless(path: Path):
    notebook = copy.deepcopy(nbformat.read(path, as_version=4))
    for cell in notebook.cells:
        if cell.cell_type == "code":
            cell.outputs = []
    client = nbclient.NotebookClient(
        notebook,
        timeout=600,
        kernel_name="python3",
        resources={"metadata": {"path": str(path.parent)}},
    )
    client.execute()  # raises CellExecutionError with the cell and traceback on failure
    assert _images(notebook) >= 1

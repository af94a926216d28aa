"""Every notebook runs top to bottom without error (nbclient raises on any failing cell). The
executed copy is kept in build/notebooks for the docs site (``make docs``), which shows it."""

import pathlib

import nbformat
import pytest
from nbclient import NotebookClient

ROOT = pathlib.Path(__file__).parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
EXECUTED = ROOT / "build" / "notebooks"


def test_there_are_notebooks():
    assert NOTEBOOKS


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_executes(path):
    nb = nbformat.read(path, as_version=4)
    NotebookClient(
        nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(path.parent)}}
    ).execute()
    errors = [
        o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.output_type == "error"
    ]
    assert not errors
    EXECUTED.mkdir(parents=True, exist_ok=True)
    partial = EXECUTED / (path.stem + ".partial")
    nbformat.write(nb, partial)
    partial.replace(EXECUTED / path.name)  # atomic: the docs never read half a notebook

"""Every notebook runs top to bottom without error (nbclient raises on any failing cell). The
executed copy is kept in build/notebooks for the docs site (``make docs``), which shows it: both
run a notebook through the docs hooks' ``execute_notebook``."""

import pathlib

import pytest

ROOT = pathlib.Path(__file__).parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))


def test_there_are_notebooks():
    assert NOTEBOOKS


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_executes(path, docs_module):
    nb = docs_module("hooks").execute_notebook(path)
    errors = [
        o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.output_type == "error"
    ]
    assert not errors

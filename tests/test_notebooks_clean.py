"""Committed notebooks are clean sources: no outputs, known nbval tags, balanced exercises."""
from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
KNOWN_TAGS = {"nbval-check-output", "nbval-ignore-output", "nbval-skip",
              "remove-input", "remove-output", "remove-cell", "hide-input", "hide-output",
              "student-template"}


def test_there_are_notebooks():
    assert len(NOTEBOOKS) >= 3


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_committed_without_outputs(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    dirty = [i for i, c in enumerate(nb.cells)
             if c.cell_type == "code" and (c.outputs or c.execution_count is not None)]
    assert not dirty, f"{path.name}: cells {dirty} carry outputs; clear them before committing"
    assert "widgets" not in nb.metadata, f"{path.name} carries saved widget state"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_tags_are_known(path):
    nb = nbformat.read(path, as_version=4)
    for i, c in enumerate(nb.cells):
        unknown = set(c.metadata.get("tags", [])) - KNOWN_TAGS
        assert not unknown, f"{path.name} cell {i}: unknown tags {unknown}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_every_notebook_has_an_exercise_with_a_solution(path):
    nb = nbformat.read(path, as_version=4)
    text = "\n".join(c.source for c in nb.cells if c.cell_type == "markdown")
    assert "{exercise}" in text or "{exercise-start}" in text
    assert text.count("{solution-start}") == text.count("{solution-end}") >= 1

"""Committed notebooks are clean sources: only the compared cells store outputs, known nbval tags,
balanced exercises.

nbval compares a cell's output with the stored one only where the notebook stores one; the
course stores exactly the outputs of the cells tagged ``nbval-check-output`` (text only,
sanitised, with their execution counts) and nothing else, as
``python -m sphcourse refresh-outputs`` writes them (:mod:`sphcourse.course.refresh_outputs`).
"""
from pathlib import Path

import nbformat
import pytest

from sphcourse.course.refresh_outputs import CHECK_TAG, sanitize_patterns, stored_output_problems

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
KNOWN_TAGS = {"nbval-check-output", "nbval-ignore-output", "nbval-skip",
              "remove-input", "remove-output", "remove-cell", "hide-input", "hide-output",
              "student-template"}


def test_there_are_notebooks():
    assert len(NOTEBOOKS) >= 3


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_only_the_compared_cells_store_outputs(path):
    """Tagged cells: an execution count and sanitised stdout / text/plain; every other cell: nothing."""
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    problems = stored_output_problems(nb, path.name)
    assert not problems, "\n".join(problems)
    assert "widgets" not in nb.metadata, f"{path.name} carries saved widget state"


# ------------------------------------------------------------------ the check itself, on planted notebooks


def _cell(source="print(1)", tagged=False, outputs=(), count=None):
    c = nbformat.v4.new_code_cell(source)
    if tagged:
        c.metadata["tags"] = [CHECK_TAG]
    c.outputs = list(outputs)
    c.execution_count = count
    return c


def _problems(*cells):
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_markdown_cell("# t"), *cells]
    return stored_output_problems(nb, "t.ipynb", sanitize_patterns())


def _stdout(text):
    return nbformat.v4.new_output("stream", name="stdout", text=text)


def test_the_check_accepts_what_refresh_outputs_writes():
    result = nbformat.v4.new_output("execute_result", data={"text/plain": "3"}, execution_count=4)
    assert _problems(_cell(), _cell(tagged=True, outputs=[_stdout("1\n")], count=2),
                     _cell(tagged=True, outputs=[result], count=4)) == []


@pytest.mark.parametrize("cell, says", [
    (_cell(tagged=True), "is tagged nbval-check-output but stores no output, so nbval compares nothing"),
    (_cell(tagged=True, outputs=[_stdout("1\n")]), "stores no output"),           # no execution count
    (_cell(outputs=[_stdout("1\n")], count=1), "is not tagged nbval-check-output but stores an output"),
    (_cell(count=1), "is not tagged nbval-check-output but stores an output or execution count"),
    (_cell(tagged=True, count=1, outputs=[nbformat.v4.new_output(
        "display_data", data={"image/png": "iVBOR", "text/plain": "<Figure>"})]),
     "stores a display_data output (image/png, text/plain)"),
    (_cell(tagged=True, count=1, outputs=[nbformat.v4.new_output(
        "execute_result", data={"text/html": "<b>1</b>", "text/plain": "1"}, execution_count=1)]),
     "(text/html, text/plain)"),
    (_cell(tagged=True, count=1, outputs=[nbformat.v4.new_output("stream", name="stderr", text="w\n")]),
     "stores a stream output (stderr)"),
    (_cell(tagged=True, count=1, outputs=[_stdout("<object at 0x7f00aa>\n")]),
     "stores text that tests/sanitize.cfg would change"),
    (_cell("glue('x', 1.0, display=False)\nprint(1)", tagged=True, count=1, outputs=[_stdout("1\n")]),
     "calls glue()"),
], ids=["no-output", "no-count", "untagged-output", "untagged-count", "image", "html", "stderr",
        "unsanitised", "glue"])
def test_the_check_names_the_offending_cell(cell, says):
    problems = _problems(_cell(), cell)
    assert any(says in p and p.startswith("t.ipynb cell 2 (nbval's Cell 1)") for p in problems), problems


def test_the_check_refuses_counts_from_different_runs():
    problems = _problems(_cell(tagged=True, outputs=[_stdout("1\n")], count=5),
                         _cell(tagged=True, outputs=[_stdout("2\n")], count=3))
    assert problems == ["t.ipynb cell 2 (nbval's Cell 1): execution count 3 after 5; the stored outputs are "
                        "not from one run top to bottom (refresh the notebook)"]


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

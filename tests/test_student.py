"""`python -m sphcourse student-notebooks` removes solutions and outputs, and keeps the rest."""
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest

from sphcourse.course.student import SolutionMarkupError, strip_solutions

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))


def split_cells(nb):
    """(solution code sources, sources of cells outside every solution block)."""
    solutions, outside, inside = [], [], False
    for c in nb.cells:
        if c.cell_type == "markdown" and "{solution-start}" in c.source:
            inside = True
        elif c.cell_type == "markdown" and "{solution-end}" in c.source:
            inside = False
        elif inside:
            if c.cell_type == "code":
                solutions.append(c.source)
        else:
            outside.append(c.source)
    return solutions, outside


@pytest.fixture(scope="module")
def student_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("student")
    res = subprocess.run([sys.executable, "-m", "sphcourse", "student-notebooks", str(out),
                          "--source", str(ROOT / "notebooks")],
                         capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    return out


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_student_version(student_dir, path):
    orig = nbformat.read(path, as_version=4)
    stud = nbformat.read(student_dir / path.name, as_version=4)
    nbformat.validate(stud)
    solutions, kept = split_cells(orig)
    assert solutions, "every notebook has at least one solution"
    student_sources = [c.source for c in stud.cells]
    outside_lines = {line.strip() for src in kept for line in src.splitlines()}
    # no solution code survives, not even a distinctive line of it
    for src in solutions:
        assert src not in student_sources
        for line in src.splitlines():
            if len(line.strip()) > 25 and line.strip() not in outside_lines:
                assert not any(line.strip() in s for s in student_sources), line
    assert not any("{solution" in s for s in student_sources)
    # everything outside the solutions is intact and in order
    remaining = [s for s in student_sources if s not in kept]
    assert [s for s in student_sources if s in kept] == kept
    assert all("your solution" in s.lower() for s in remaining)
    assert all(not c.get("outputs") for c in stud.cells if c.cell_type == "code")
    assert {c.id for c in stud.cells}.__len__() == len(stud.cells)   # unique cell ids


def test_unbalanced_markers_refused():
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_markdown_cell("```{solution-start} ex\n```"),
                nbformat.v4.new_code_cell("answer = 42")]
    with pytest.raises(SolutionMarkupError, match="never closed"):
        strip_solutions(nb, "bad.ipynb")
    nb.cells = [nbformat.v4.new_markdown_cell("```{solution-end}\n```")]
    with pytest.raises(SolutionMarkupError, match="never opened"):
        strip_solutions(nb, "bad.ipynb")


def test_outputs_are_cleared():
    nb = nbformat.v4.new_notebook()
    c = nbformat.v4.new_code_cell("print(1)")
    c.outputs = [nbformat.v4.new_output("stream", text="1\n")]
    c.execution_count = 3
    nb.cells = [c]
    out = strip_solutions(nb)
    assert out.cells[0].outputs == [] and out.cells[0].execution_count is None
    assert nb.cells[0].outputs            # the input notebook is not modified


def test_missing_source_gives_exit_code_2(tmp_path):
    res = subprocess.run([sys.executable, "-m", "sphcourse", "student-notebooks", str(tmp_path / "o"),
                          "--source", str(tmp_path / "nowhere")], capture_output=True, text=True)
    assert res.returncode == 2
    assert "no notebooks found" in res.stderr

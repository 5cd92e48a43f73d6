"""The student path: every step's template, solution and ``use_yours`` cell, and the student versions run.

With the solutions in place (the course's notebooks, run by nbval and by the CI build with
``SPHCOURSE_EXPECT_SOLUTIONS=1``) every ``use_yours`` cell raises unless the solution
passed its check. Here the other half: the student version of each notebook — solutions
removed, templates left as they are — executes top to bottom, and every step it reaches
says that the library's version stood in.
"""
from __future__ import annotations

import os
import re
from pathlib import Path

import nbformat
import pytest

from sphcourse.course.steps import STEPS
from sphcourse.course.student import TEMPLATE_TAG, student_notebook

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
#: What a student version must print when it runs outside the course folder (the data it
#: needs come from the installed package; its movies are written beside it).
PRINTS = {"11_planetary_collisions.ipynb": ("relaxed planet: 1035 particles",
                                             "particles per planet, measured")}
WRITES = {"11_planetary_collisions.ipynb": ("_media",)}
_USE = re.compile(r"""use_yours\(\s*["'](\w+)["']\s*,\s*(\w+)""")


def _cells(path):
    return nbformat.read(path, as_version=4).cells


def _uses(cells):
    """``[(step, name)]`` of the ``use_yours(step, name)`` calls, in order."""
    return [m.groups() for c in cells if c.cell_type == "code" for m in _USE.finditer(c.source)]


def _templates(cells):
    return [c for c in cells if c.cell_type == "code" and TEMPLATE_TAG in c.metadata.get("tags", [])]


def test_every_step_is_written_in_its_chapter():
    """Each step of the registry has a template and a use_yours cell in the chapter it names."""
    missing = []
    for name, step in STEPS.items():
        path = ROOT / "notebooks" / f"{step.chapter}.ipynb"
        cells = _cells(path)
        defined = {re.match(r"\s*def (\w+)", c.source).group(1) for c in _templates(cells)
                   if re.match(r"\s*def (\w+)", c.source)}
        uses = [fn for s, fn in _uses(cells) if s == name]
        if not uses or uses[0] not in defined:
            missing.append(f"{name} ({step.chapter}: use_yours {uses}, templates {sorted(defined)})")
    assert not missing, "steps without a template and use_yours cell: " + "; ".join(missing)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_templates_are_well_formed(path):
    """A template is hidden in the book, defines one function that raises NotImplementedError,
    and is followed by its solution."""
    cells = _cells(path)
    for k, c in enumerate(cells):
        if c not in _templates(cells):
            continue
        where = f"{path.name} cell {k}"
        assert "remove-cell" in c.metadata.tags, f"{where}: a template must be tagged remove-cell too"
        assert "raise NotImplementedError" in c.source, f"{where}: a template must raise NotImplementedError"
        assert c.source.lstrip().startswith("def "), f"{where}: a template is one function"
        nxt = cells[k + 1] if k + 1 < len(cells) else None
        assert nxt is not None and "{solution-start}" in nxt.source, \
            f"{where}: a template must be followed by its solution-start"


def _execute(nb, folder: Path):
    from nbclient import NotebookClient
    env = {k: v for k, v in os.environ.items() if k != "SPHCOURSE_EXPECT_SOLUTIONS"}
    env["MPLBACKEND"] = "Agg"
    client = NotebookClient(nb, timeout=900, kernel_name="python3",
                            resources={"metadata": {"path": str(folder)}})
    client.execute(env=env)
    return nb


#: Project 1's chapters (and the accuracy-cost chapter) here; Project 2's in
#: tests/test_student_versions_project2.py, so that pytest-xdist (--dist loadfile) can run
#: the two halves on both cores.
PROJECT1 = [p for p in NOTEBOOKS if p.name < "09"]


@pytest.mark.parametrize("path", PROJECT1, ids=lambda p: p.name)
def test_student_version_runs_with_the_library_standing_in(path, tmp_path):
    """Solutions removed, in a folder outside the course: every notebook still runs, and every
    step it reaches says the library stood in."""
    run_student_version(path, tmp_path)


def run_student_version(path, tmp_path):
    """Execute the student version of ``path`` in ``tmp_path``; check what it said and wrote."""
    nb = student_notebook(nbformat.read(path, as_version=4), path.name, where=path)
    assert len(_templates(nb.cells)) == len(_templates(_cells(path))), \
        f"{path.name}: the student version lost templates"
    _execute(nb, tmp_path)
    said = "\n".join(o.get("text", "") for c in nb.cells if c.cell_type == "code"
                     for o in c.outputs if o.output_type == "stream")
    for step, _ in _uses(nb.cells):
        assert (f"{step}: not written yet" in said or f"{step}: the library's" in said), \
            f"{path.name}: step {step} did not report that the library stood in"
    assert "passed its check; the cells below use yours" not in said
    for text in PRINTS.get(path.name, ()):
        assert text in said, f"{path.name}: {text!r} not printed"
    for folder in WRITES.get(path.name, ()):
        assert (tmp_path / folder).is_dir(), f"{path.name}: nothing written to {folder}/ beside it"

"""Student versions of the course notebooks: solutions removed, outputs cleared.

Solutions in the notebooks use sphinx-exercise's *gated* directives, each
marker in a markdown cell of its own::

    ```{solution-start} ex-label
    :class: dropdown
    ```
    (code and markdown cells of the solution)
    ```{solution-end}
    ```

A single-cell ``{solution}`` directive (prose only) is removed too. Each
removed block is replaced by a markdown cell naming the exercise and an
empty code cell for the student's answer. Later cells must not depend on
solution cells; the course's notebooks keep to that by putting every
exercise after the material it uses.
"""
from __future__ import annotations

import copy
import os
import re
from pathlib import Path

import nbformat

__all__ = ["strip_solutions", "write_student_notebooks", "SolutionMarkupError"]

_START = re.compile(r"^\s*(`{3,}|:{3,})\s*\{solution-start\}\s*(\S*)")
_END = re.compile(r"^\s*(`{3,}|:{3,})\s*\{solution-end\}")
_SINGLE = re.compile(r"^\s*(`{3,}|:{3,})\s*\{solution\}\s*(\S*)")


class SolutionMarkupError(ValueError):
    """A notebook's solution markers do not pair up."""


def _kind(cell):
    if cell.cell_type != "markdown":
        return None, None
    src = cell.source
    m = _START.match(src)
    if m:
        return "start", m.group(2)
    if _END.match(src):
        return "end", None
    m = _SINGLE.match(src)
    if m:
        return "single", m.group(2)
    return None, None


def _placeholder(label):
    ref = f" {{ref}}`{label}`" if label else ""
    return [
        nbformat.v4.new_markdown_cell(f"**Your solution**{ref}: write it in the cell below."),
        nbformat.v4.new_code_cell("# your solution here\n"),
    ]


def strip_solutions(nb: nbformat.NotebookNode, name: str = "notebook") -> nbformat.NotebookNode:
    """Return a copy of ``nb`` without solutions and with all outputs cleared.

    ``name`` labels the notebook in error messages.

    Raises
    ------
    SolutionMarkupError
        If a ``solution-start`` has no matching ``solution-end`` (or the reverse).
    """
    out = copy.deepcopy(nb)
    cells = []
    inside = None
    for idx, cell in enumerate(nb.cells):
        kind, label = _kind(cell)
        if inside is not None:
            if kind == "start":
                raise SolutionMarkupError(f"{name}: cell {idx} opens a solution inside solution {inside!r}")
            if kind == "end":
                cells.extend(_placeholder(inside))
                inside = None
            continue
        if kind == "start":
            inside = label
            continue
        if kind == "end":
            raise SolutionMarkupError(f"{name}: cell {idx} closes a solution that was never opened")
        if kind == "single":
            cells.extend(_placeholder(label))
            continue
        cells.append(copy.deepcopy(cell))
    if inside is not None:
        raise SolutionMarkupError(f"{name}: solution {inside!r} is never closed with solution-end")
    for cell in cells:
        if cell.cell_type == "code":
            cell.outputs = []
            cell.execution_count = None
    out.cells = cells
    out.metadata.pop("widgets", None)
    return out


def write_student_notebooks(outdir: str | os.PathLike, source: str | os.PathLike = "notebooks") -> list[Path]:
    """Write a student version of every ``*.ipynb`` under ``source`` into ``outdir``.

    Returns the list of written paths. Existing files of the same name are replaced;
    nothing else in ``outdir`` is touched.
    """
    source = Path(source)
    outdir = Path(outdir)
    paths = sorted(p for p in source.glob("*.ipynb") if not p.name.startswith("."))
    if not paths:
        raise FileNotFoundError(f"no notebooks found in {source}")
    results = [(p, strip_solutions(nbformat.read(p, as_version=4), p.name)) for p in paths]
    outdir.mkdir(parents=True, exist_ok=True)
    written = []
    for p, nb in results:
        nbformat.validate(nb)
        dest = outdir / p.name
        tmp = dest.with_suffix(".ipynb.tmp")
        nbformat.write(nb, tmp)
        tmp.replace(dest)
        written.append(dest)
    return written

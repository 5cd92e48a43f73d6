"""One placement of the Table 1 particles everywhere: the notebooks' code places them as the library does.

The library's shock-tube scenes (``sphcourse.scenes.shock_tubes.shock_tube``) put the 320
left-hand particles at ``x_min + dx_L * k``, k = 0 ... 319 (so the block runs from -0.6 to
-dx_L), and the 80 right-hand ones at ``dx_R * k``, k = 1 ... 80 (from dx_R to 0.6). Several
chapters write that placement out in numpy for the reader. This test finds every such
placement in every notebook's code (an assignment ``-0.6 + spacing * np.arange(...)``, up
to the ``np.concatenate`` that joins the two blocks), runs those statements on their own
(numpy only) and compares the result, element for element, with the library's particles.
"""
from __future__ import annotations

import ast
import re
from pathlib import Path

import nbformat
import numpy as np
import pytest

from sphcourse.scenes.shock_tubes import TABLE1_LEFT, TABLE1_RIGHT, shock_tube

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
#: the chapters known to write the placement out (more may: every one found is checked)
MUST_PLACE = {"01_kernels.ipynb", "02_neighbour_search.ipynb", "04_sph_equations.ipynb"}


def _numpy_only(node: ast.AST) -> bool:
    """Whether every call in ``node`` is a numpy function (``np.something(...)``)."""
    for call in (n for n in ast.walk(node) if isinstance(n, ast.Call)):
        root = call.func
        while isinstance(root, ast.Attribute):
            root = root.value
        if not (isinstance(root, ast.Name) and root.id == "np"):
            return False
    return True


def _places_left_block(source: str) -> bool:
    """``-0.6 + spacing * np.arange(...)``: the left block of Table 1 written out."""
    return re.search(r"-\s*0\.6\s*\+[^\n]*np\.arange\(", source) is not None


def find_placements(path: Path) -> list[tuple[int, str, str | None, str]]:
    """Each placement in the notebook: (cell index, the statements to run, target name, where)."""
    found = []
    nb = nbformat.read(path, as_version=4)
    for index, cell in enumerate(nb.cells):
        if cell.cell_type != "code":
            continue
        source = "\n".join("" if line.lstrip().startswith(("%", "!")) else line
                           for line in cell.source.splitlines())
        if not _places_left_block(source):
            continue
        kept, target, started = [], None, False
        for stmt in ast.parse(source).body:
            if not (isinstance(stmt, ast.Assign) and _numpy_only(stmt.value)):
                continue
            text = ast.get_source_segment(source, stmt)
            kept.append(text)
            started = started or _places_left_block(text)
            if started and "np.concatenate" in text:
                target = stmt.targets[0].id if isinstance(stmt.targets[0], ast.Name) else None
                break
        if started:
            found.append((index, "\n".join(kept), target, f"{path.name} cell {index}"))
    return found


def library_positions() -> np.ndarray:
    scene = shock_tube(TABLE1_LEFT, TABLE1_RIGHT, n_left=320, x_min=-0.6, x_max=0.6)
    return scene.particles.fields["x"][:, 0]


def test_the_library_places_table1_as_the_manual_says():
    x = library_positions()
    left, right = x[x < 0], x[x > 0]
    assert (left.size, right.size) == (320, 80) and left.size + right.size == x.size
    assert left[0] == -0.6 and left[-1] == pytest.approx(-0.001875, abs=1e-15)
    assert right[0] == pytest.approx(0.0075, abs=1e-15) and right[-1] == pytest.approx(0.6, abs=1e-15)
    np.testing.assert_allclose(np.diff(left), 0.001875, rtol=1e-9)
    np.testing.assert_allclose(np.diff(right), 0.0075, rtol=1e-9)


def test_the_chapters_that_place_table1_particles_are_found():
    where = {path.name for path in NOTEBOOKS if find_placements(path)}
    missing = MUST_PLACE - where
    assert not missing, f"no Table 1 placement found in {sorted(missing)}: has the code changed shape?"


PLACEMENTS = [placement for path in NOTEBOOKS for placement in find_placements(path)]


@pytest.mark.parametrize("statements, target, where", [p[1:] for p in PLACEMENTS],
                         ids=[p[3] for p in PLACEMENTS])
def test_every_notebook_placement_equals_the_librarys(statements, target, where):
    expected = library_positions()
    assert target is not None, (f"{where}: a Table 1 placement that is not joined with "
                                f"np.concatenate; cannot compare it:\n{statements}")
    namespace = {"np": np}
    try:
        exec(compile(statements, where, "exec"), namespace)  # noqa: S102 - the notebook's own code
    except NameError as exc:
        pytest.fail(f"{where}: the placement needs more than numpy and its own constants ({exc})")
    x = np.ravel(namespace[target])
    assert x.shape == expected.shape, f"{where}: {x.size} particles, the library has {expected.size}"
    differ = np.flatnonzero(x != expected)
    assert differ.size == 0, (
        f"{where}: `{target}` is not the library's placement: {differ.size} positions differ, "
        f"e.g. particle {differ[0]} at {x[differ[0]]!r} instead of {expected[differ[0]]!r} "
        f"(the left block of the library ends at -dx_L, the right one starts at dx_R)")

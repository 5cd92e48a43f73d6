"""nbval compares the stored outputs of the tagged cells: a changed printed value fails pytest.

Each test writes small notebooks into a temporary folder, stores their outputs with
``python -m sphcourse refresh-outputs`` and runs ``python -m pytest --nbval-lax`` with the
course's sanitize file on them in a subprocess (its own ``pytest.ini``, so the course's
``pyproject.toml`` options do not apply). The notebooks hold only a few lines, so each
run is a kernel start (about 2 s); the real chapter is a copy of chapter 03 cut down to
its imports and its tagged cell.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest

from sphcourse.__main__ import main
from sphcourse.course.refresh_outputs import (
    CHECK_TAG,
    SANITIZE_FILE,
    RefreshFailed,
    is_compared,
    refresh_notebook,
    sanitize,
    sanitize_patterns,
    stored_output_problems,
)
from sphcourse.course.student import strip_solutions

ROOT = Path(__file__).resolve().parent.parent
CHAPTER = ROOT / "notebooks" / "03_choosing_a_kernel.ipynb"


def _env():
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST_")}
    env["SPHCOURSE_EXPECT_SOLUTIONS"] = "1"          # as tests/conftest.py sets it for the notebooks
    return env


def _notebook(path: Path, *cells) -> Path:
    """Write a notebook of code cells; a cell given as ``(source, True)`` is tagged nbval-check-output."""
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    for cell in cells:
        source, tagged = cell if isinstance(cell, tuple) else (cell, False)
        c = nbformat.v4.new_code_cell(source)
        if tagged:
            c.metadata["tags"] = [CHECK_TAG]
        nb.cells.append(c)
    nbformat.write(nb, path)
    return path


def _refresh(*paths, cwd):
    return subprocess.run([sys.executable, "-m", "sphcourse", "refresh-outputs", *map(str, paths)],
                          cwd=cwd, env=_env(), capture_output=True, text=True, timeout=300)


def _nbval(*paths, cwd):
    """``python -m pytest --nbval-lax`` with the course's sanitize file, in ``cwd`` (its own pytest.ini)."""
    (Path(cwd) / "pytest.ini").write_text("[pytest]\n")
    shutil.copyfile(SANITIZE_FILE, Path(cwd) / "sanitize.cfg")     # an absolute path would move rootdir
    return subprocess.run([sys.executable, "-m", "pytest", "--nbval-lax",
                           "--nbval-sanitize-with=sanitize.cfg", "-p", "no:cacheprovider",
                           "-p", "no:hypothesispytest", "-q", "-rf", *map(str, paths)],
                          cwd=cwd, env=_env(), capture_output=True, text=True, timeout=300)


def _tiny(folder: Path) -> Path:
    return _notebook(folder / "tiny.ipynb",
                     "x = 6 * 7",
                     ("print(f'the answer is {x}')\nprint(object())", True),   # an address, sanitised
                     ("ok = x == 42\nprint('x is 42:', ok)\nassert ok", True),
                     "print('not compared:', id(x))")


@pytest.fixture(scope="module")
def refreshed(tmp_path_factory):
    """The tiny notebook after ``refresh-outputs``, and what the command printed."""
    folder = tmp_path_factory.mktemp("tiny")
    path = _tiny(folder)
    res = _refresh(path.name, cwd=folder)
    assert res.returncode == 0, res.stderr
    return path, res.stdout


def _plant(path: Path, cell: int, old: str, new: str) -> None:
    nb = nbformat.read(path, as_version=4)
    out = nb.cells[cell].outputs[0]
    assert old in out.text
    out.text = out.text.replace(old, new)
    nbformat.write(nb, path)


def test_refresh_stores_sanitised_text_of_the_tagged_cells_only(refreshed):
    path, stdout = refreshed
    assert "stored the output of 2 tagged cell(s), cleared 2 other code cells" in stdout
    assert "cell 1 (nbval's Cell 1): 2 line(s)" in stdout and "cell 2 (nbval's Cell 2): 1 line(s)" in stdout
    nb = nbformat.read(path, as_version=4)
    assert [c.execution_count for c in nb.cells] == [None, 2, 3, None]
    assert [c.outputs for c in nb.cells if not is_compared(c)] == [[], []]
    assert nb.cells[1].outputs[0].text == "the answer is 42\n<object object at <address>>\n"
    assert nb.cells[2].outputs[0].text == "x is 42: True\n"
    assert all("execution" not in c.metadata for c in nb.cells)       # no timing metadata
    assert stored_output_problems(nb, path.name) == []
    student = strip_solutions(nb)          # a student version stores no output, not even these
    assert all(c.outputs == [] and c.execution_count is None for c in student.cells)


def test_nbval_passes_on_the_stored_outputs_and_fails_on_a_planted_value(refreshed, tmp_path):
    path = tmp_path / "tiny.ipynb"
    path.write_bytes(refreshed[0].read_bytes())
    res = _nbval(path.name, cwd=tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "4 passed" in res.stdout          # the address differs between the runs: sanitised on both sides
    _plant(path, 1, "the answer is 42", "the answer is 43")
    res = _nbval(path.name, cwd=tmp_path)
    assert res.returncode == 1, res.stdout
    assert "Cell outputs differ" in res.stdout and "tiny.ipynb::Cell 1" in res.stdout
    assert "the answer is 43" in res.stdout and "1 failed, 3 passed" in res.stdout


def test_a_wrong_verdict_fails_under_nbval_lax_only_with_its_assert(tmp_path):
    """Without a stored output nothing is compared: the print alone passes, the assert fails."""
    _notebook(tmp_path / "print_only.ipynb", "x = 6 * 7 + 1",
              ("ok = x == 42\nprint('x is 42:', ok)", True))
    _notebook(tmp_path / "with_assert.ipynb", "x = 6 * 7 + 1",
              ("ok = x == 42\nprint('x is 42:', ok)\nassert ok, f'x = {x}, not 42'", True))
    res = _nbval("print_only.ipynb", "with_assert.ipynb", cwd=tmp_path)
    assert res.returncode == 1, res.stdout
    assert "FAILED with_assert.ipynb::Cell 1" in res.stdout and "x = 43, not 42" in res.stdout
    assert "print_only.ipynb::Cell 1" not in res.stdout.split("short test summary")[-1]
    assert "1 failed, 3 passed" in res.stdout


def test_a_real_chapter_round_trip(tmp_path):
    """Chapter 03's imports and its tagged cell (the neighbour-count table): refresh, nbval, planted digit."""
    nb = nbformat.read(CHAPTER, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    tagged = [c for c in code if is_compared(c)]
    assert tagged, f"{CHAPTER.name} has no cell tagged {CHECK_TAG}; choose another chapter for this test"
    nb.cells = [code[0], tagged[0]]
    path = tmp_path / CHAPTER.name
    nbformat.write(nb, path)
    res = _refresh(path.name, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    stored = nbformat.read(path, as_version=4).cells[1].outputs[0].text
    assert stored.count("\n") >= 4, stored
    res = _nbval(path.name, cwd=tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    last = stored.splitlines()[-1]
    changed = last[:-1] + str((int(last[-1]) + 1) % 10)            # one printed digit changed
    _plant(path, 1, last, changed)
    res = _nbval(path.name, cwd=tmp_path)
    assert res.returncode == 1 and "Cell outputs differ" in res.stdout, res.stdout


def test_a_failing_notebook_is_not_written_and_the_others_are(tmp_path):
    bad = _notebook(tmp_path / "bad.ipynb", ("print('fine')", True), "raise ValueError('boom')")
    loud = _notebook(tmp_path / "loud.ipynb", ("import sys\nprint('x', file=sys.stderr)", True))
    good = _notebook(tmp_path / "good.ipynb", ("print(1 + 1)", True))
    other = _notebook(tmp_path / "other.ipynb", ("print(3)", True))
    before = {p: p.read_bytes() for p in (bad, loud, other)}
    res = _refresh(bad.name, loud.name, good.name, cwd=tmp_path)
    assert res.returncode == 1
    assert "bad.ipynb: cell 1 (nbval's Cell 1) raised ValueError: boom" in res.stderr
    assert "loud.ipynb cell 0 (nbval's Cell 0) writes to stderr" in res.stderr
    assert "2 notebook(s) not refreshed" in res.stderr
    assert {p: p.read_bytes() for p in before} == before           # failed ones and the one not named
    assert nbformat.read(good, as_version=4).cells[0].outputs[0].text == "2\n"


def test_a_notebook_edited_while_it_runs_is_not_overwritten(tmp_path, monkeypatch):
    import sphcourse.course.refresh_outputs as ro

    path = _notebook(tmp_path / "n.ipynb", ("print(1)", True))

    def edit_meanwhile(nb, folder, timeout, env):
        edited = nbformat.read(path, as_version=4)
        edited.cells[0].source = "print(2)"
        nbformat.write(edited, path)
        nb.cells[0].outputs = [nbformat.v4.new_output("stream", name="stdout", text="1\n")]
        nb.cells[0].execution_count = 1
        return nb

    monkeypatch.setattr(ro, "_execute", edit_meanwhile)
    with pytest.raises(RefreshFailed, match="edited while it ran"):
        refresh_notebook(path)
    kept = nbformat.read(path, as_version=4).cells[0]
    assert kept.source == "print(2)" and kept.outputs == []


def test_unknown_arguments_and_non_notebooks_are_refused(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["refresh-outputs", "--all"])
    assert exc.value.code == 2
    (tmp_path / "notes.txt").write_text("x")
    assert main(["refresh-outputs", str(tmp_path / "notes.txt")]) == 2
    assert main(["refresh-outputs", str(tmp_path / "missing.ipynb")]) == 2
    (tmp_path / "broken.ipynb").write_text("{not json")
    assert main(["refresh-outputs", str(tmp_path / "broken.ipynb")]) == 2
    assert main(["refresh-outputs", "--timeout", "0", str(tmp_path / "notes.txt")]) == 2
    err = capsys.readouterr().err
    assert "not a notebook" in err and "no such notebook" in err and "not readable as a notebook" in err
    assert "--timeout must be a positive" in err


# ------------------------------------------------------------------ the sanitize file


def test_the_sanitize_file_replaces_what_varies_and_keeps_physical_times():
    patterns = sanitize_patterns()
    cases = {
        "<object object at 0x7f3a1c2b9e40>": "<object object at <address>>",
        "took 3.25 s; 12.5 ms per step, 40 µs a pair": "took <time>; <time> per step, <time> a pair",
        "elapsed: 10 s": "elapsed <time>",
        "dt = 0.005 s x 40 steps = 0.20 s": "dt = 0.005 s x 40 steps = 0.20 s",      # physics: compared
        "<Figure size 640x480 with 1 Axes>": "<Figure size 640x480 with 1 Axes>",
        "u* = 0.92745 m/s, L = 4.14e+38 kg m^2/s": "u* = 0.92745 m/s, L = 4.14e+38 kg m^2/s",
        'id="_anim_0123456789abcdef0123456789abcdef"': 'id="_anim_ID"',
    }
    for text, want in cases.items():
        assert sanitize(text, patterns) == want, text
        assert sanitize(want, patterns) == want, want          # sanitising twice changes nothing


def test_a_sanitize_file_whose_replacement_it_would_change_again_is_refused(tmp_path):
    from sphcourse.course.refresh_outputs import RefreshError

    bad = tmp_path / "s.cfg"
    bad.write_text("[addresses]\nregex: 0x[0-9a-fA-F]+\nreplace: 0xADDRESS\n")   # matches "0xADD"
    with pytest.raises(RefreshError, match="sanitised text would change"):
        sanitize_patterns(bad)
    (tmp_path / "empty.cfg").write_text("# nothing\n")
    with pytest.raises(RefreshError, match="no 'regex:'"):
        sanitize_patterns(tmp_path / "empty.cfg")

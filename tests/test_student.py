"""`python -m sphcourse student-notebooks` removes solutions and outputs, rewrites the book's markup
into plain Markdown, and writes notebooks that run from any folder."""
import copy
import json
import os
import re
import shlex
import subprocess
import sys
import zipfile
from pathlib import Path

import nbformat
import pytest

import sphcourse.course.student as student
from sphcourse.course.student import (
    CourseLinks,
    SolutionMarkupError,
    benchmark_result,
    course_links,
    strip_solutions,
    to_plain_markdown,
)

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
#: A MyST role, a directive fence or a ``(label)=`` target: none may reach a student notebook.
MYST = re.compile(r"\{[A-Za-z][\w.:+-]*\}`|^\s*(`{3,}|:{3,})\s*\{|^\s*\([\w.:-]+\)=\s*$", re.M)
#: A string literal that starts with ``../``: a path that only works from one folder.
PARENT_PATH = re.compile(r"""(?<![\w.])[rbfu]?["']\.\./""")


def split_cells(nb):
    """(solution code sources, cells outside every solution block)."""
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
            outside.append(c)
    return solutions, outside


@pytest.fixture(scope="module")
def student_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("student")
    res = subprocess.run([sys.executable, "-m", "sphcourse", "student-notebooks", str(out),
                          "--source", str(ROOT / "notebooks"), "--zip", str(out / "all.zip")],
                         capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    return out


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_student_version(student_dir, path):
    orig = nbformat.read(path, as_version=4)
    stud = nbformat.read(student_dir / path.name, as_version=4)
    nbformat.validate(stud)
    solutions, outside = split_cells(orig)
    assert solutions, "every notebook has at least one solution"
    links = course_links(NOTEBOOKS)
    kept = [c.source if c.cell_type == "code" else to_plain_markdown(c.source, links, path) for c in outside]
    student_sources = [c.source for c in stud.cells]
    outside_lines = {line.strip() for src in kept for line in src.splitlines()}
    # no solution code survives, not even a distinctive line of it
    for src in solutions:
        assert src not in student_sources
        for line in src.splitlines():
            if len(line.strip()) > 25 and line.strip() not in outside_lines:
                assert not any(line.strip() in s for s in student_sources), line
    assert not any("{solution" in s for s in student_sources)
    # everything outside the solutions is there and in order; the code cells unchanged
    remaining = [s for s in student_sources if s not in kept]
    assert [s for s in student_sources if s in kept] == kept
    assert all("your solution" in s.lower() for s in remaining)
    assert all(not c.get("outputs") for c in stud.cells if c.cell_type == "code")
    assert {c.id for c in stud.cells}.__len__() == len(stud.cells)   # unique cell ids


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_no_myst_markup_in_student_notebooks(student_dir, path):
    stud = nbformat.read(student_dir / path.name, as_version=4)
    for i, c in enumerate(stud.cells):
        if c.cell_type == "markdown":
            m = MYST.search(c.source)
            assert m is None, f"{path.name} cell {i}: {m.group(0)!r} left in {c.source[:300]!r}"


def test_links_between_chapters_point_at_the_sibling_files(student_dir):
    """Every Markdown link to an .ipynb of the student set names a file written beside it."""
    names = {p.name for p in NOTEBOOKS}
    found = 0
    for p in NOTEBOOKS:
        for c in nbformat.read(student_dir / p.name, as_version=4).cells:
            if c.cell_type == "markdown":
                for target in re.findall(r"\]\(([^)\s]+\.ipynb)\)", c.source):
                    assert target in names, f"{p.name} links {target}"
                    found += 1
    assert found >= 5
    ch4 = nbformat.read(student_dir / "04_sph_equations.ipynb", as_version=4)
    assert any("](06_viscosity.ipynb)" in c.source for c in ch4.cells)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_no_parent_folder_paths_in_code(path):
    nb = nbformat.read(path, as_version=4)
    for i, c in enumerate(nb.cells):
        if c.cell_type == "code":
            assert not PARENT_PATH.search(c.source), \
                f"{path.name} cell {i} reads through a ../ path; use a sphcourse function (data_file, " \
                "benchmark_result) so that the student version runs from any folder"


def test_zip_holds_every_student_notebook(student_dir):
    with zipfile.ZipFile(student_dir / "all.zip") as zf:
        names = set(zf.namelist())
        for p in NOTEBOOKS:
            member = f"{student.STUDENT_FOLDER}/{p.name}"
            assert zf.read(member) == (student_dir / p.name).read_bytes()
        assert f"{student.STUDENT_FOLDER}/README.md" in names
        assert len(names) == len(NOTEBOOKS) + 1


# ------------------------------------------------------------------ MyST to Markdown


@pytest.fixture
def two_chapters(tmp_path):
    """A folder with two notebooks and a book page, and the links between them."""
    (tmp_path / "book").mkdir()
    (tmp_path / "book" / "perf.md").write_text("# Performance\n\ntext\n")
    nbs = tmp_path / "nbs"
    nbs.mkdir()
    for name, title, extra in (("a", "Kernels", "(sec-w)=\n## The weights\n"), ("b", "Gravity", "")):
        nb = nbformat.v4.new_notebook()
        nb.cells = [nbformat.v4.new_markdown_cell(f"# {title}\n\n{extra}"),
                    nbformat.v4.new_markdown_cell(f"```{{exercise}} Try {name}\n:label: ex-{name}\n\n"
                                                  "Do it.\n```")]
        nbformat.write(nb, nbs / f"{name}.ipynb")
    return nbs, course_links([nbs / "a.ipynb", nbs / "b.ipynb"])


def test_roles_become_links_or_text(two_chapters):
    nbs, links = two_chapters
    a = nbs / "a.ipynb"
    md = to_plain_markdown("See {doc}`b`, {doc}`the other <b>` and {doc}`../book/perf`; "
                           "{ref}`ex-b`, {ref}`sec-w`, {numref}`Exercise %s <ex-a>`, {eq}`eqn-2`, "
                           "{math}`x^2`, {doc}`missing` and {unknown}`plain`.", links, a)
    assert md == ("See [Gravity](b.ipynb), [the other](b.ipynb) and *Performance* (course book); "
                  "[Try b](b.ipynb), The weights, Exercise, (eqn-2), $x^2$, *missing* and plain.")


def test_code_is_left_alone():
    src = "Write `{doc}` for a link, ``a`b``.\n\n```python\nx = '{doc}`y`'\n```\n"
    assert to_plain_markdown(src) == src


def test_directives_become_readable_markdown():
    src = ("(top)=\n# Title\n\n````{exercise} Two steps\n:label: ex-two\n\nFirst:\n\n```python\nx = 1\n```\n"
           "and {ref}`top`.\n````\n\n:::{note}\nMind $h$.\n:::\n\n```{math}\n:label: m\na = b\n```\n"
           "\n```{admonition} Why?\n:class: tip\nBecause.\n```")
    out = to_plain_markdown(src, CourseLinks(labels={"top": ("Title", Path("x.ipynb"))}))
    assert out == ("# Title\n\n**Exercise: Two steps**\n\nFirst:\n\n```python\nx = 1\n```\nand Title.\n\n"
                   "**Note**\n\nMind $h$.\n\n$$\na = b\n$$\n\n**Why?**\n\nBecause.")
    assert not MYST.search(out)


def test_placeholder_names_the_exercise():
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_markdown_cell("```{exercise} Forward Euler\n:label: ex-euler\n\nDo.\n```"),
                nbformat.v4.new_markdown_cell("```{solution-start} ex-euler\n:class: dropdown\n```"),
                nbformat.v4.new_code_cell("answer = 42"),
                nbformat.v4.new_markdown_cell("```{solution-end}\n```")]
    out = strip_solutions(nb)
    assert [c.source for c in out.cells][1:] == [
        "**Your solution** to the exercise *Forward Euler*: write it in the cell below.",
        "# your solution here\n"]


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


def test_same_file_names_refused(tmp_path):
    for sub in ("x", "y"):
        (tmp_path / sub).mkdir()
        nbformat.write(nbformat.v4.new_notebook(), tmp_path / sub / "a.ipynb")
    with pytest.raises(ValueError, match="same name"):
        student.write_student_notebooks(tmp_path / "o", [tmp_path / sub / "a.ipynb" for sub in ("x", "y")])


# ------------------------------------------------------------------ data from any folder


def test_benchmark_result_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    bench = benchmark_result("collision")
    assert bench["particles_per_planet"] > 0 and bench["collision"]["steps"] > 0
    with pytest.raises(ValueError, match="plain word"):
        benchmark_result("../collision")
    monkeypatch.setattr(student, "_COURSE_ROOT", tmp_path)
    with pytest.raises(FileNotFoundError, match=r"python -m benchmarks\.collision"):
        benchmark_result("collision")


def _instructor_execute_command() -> str:
    """The ``jupyter execute`` line that the instructor page names (exactly one)."""
    page = (ROOT / "book" / "instructor.md").read_text(encoding="utf-8")
    lines = re.findall(r"^jupyter execute .+$", page, re.M)
    assert len(lines) == 1, f"book/instructor.md names {len(lines)} jupyter execute lines"
    return lines[0]


@pytest.mark.needs_jit             # (a whole chapter in a subprocess: minutes without the compiler)
def test_instructor_execute_command_runs_a_student_notebook(student_dir, tmp_path):
    """The page's command, verbatim, on the student version of its notebook, outside the course folder."""
    cmd = _instructor_execute_command()
    args = shlex.split(cmd)
    notebook = Path(next(a for a in args if a.endswith(".ipynb")))
    (tmp_path / notebook.parent).mkdir(parents=True)
    (tmp_path / notebook).write_bytes((student_dir / notebook.name).read_bytes())
    env = {k: v for k, v in os.environ.items() if k != "SPHCOURSE_EXPECT_SOLUTIONS"}   # a student's run
    res = subprocess.run(args, cwd=tmp_path, capture_output=True, text=True, timeout=600, env=env)
    assert res.returncode == 0, f"{cmd}\n{res.stderr[-3000:]}"
    out = re.search(r"--output[= ](\S+)", cmd).group(1)
    executed = nbformat.read(tmp_path / notebook.parent / f"{out}.ipynb", as_version=4)
    assert any(c.get("outputs") for c in executed.cells if c.cell_type == "code")
    assert not any(o.output_type == "error" for c in executed.cells if c.cell_type == "code"
                   for o in c.outputs)


# ------------------------------------------------------------------ glued values

#: A glue role of the book's prose, as tests/test_prose_numbers.py reads it.
GLUE_ROLE = re.compile(r"\{glue(?::[\w-]*)?\}`(?P<body>[^`]*)`")
#: The placeholder a glue role becomes when the student version has no value for it.
PLACEHOLDER = re.compile(r"⟨[^⟩\n]+, computed when you run the notebook⟩")


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_no_glue_markup_in_student_notebooks(student_dir, path):
    """Every glue role of the prose kept for the student is a readable placeholder, never markup."""
    _, outside = split_cells(nbformat.read(path, as_version=4))
    roles = [m.group("body") for c in outside if c.cell_type == "markdown"
             for m in GLUE_ROLE.finditer(c.source)]
    stud = nbformat.read(student_dir / path.name, as_version=4)
    text = "\n".join(c.source for c in stud.cells if c.cell_type == "markdown")
    assert "{glue" not in text, f"{path.name}: glue markup left in the student version"
    left = sorted({body for body in roles if body in text})
    assert not left, f"{path.name}: glue roles' name:format left in the student version: {left}"
    assert len(PLACEHOLDER.findall(text)) == len(roles), (path.name, PLACEHOLDER.findall(text), roles)


def test_glue_roles_become_values_or_placeholders():
    src = ("sped up {glue:text}`speedup:.1f`x, {glue:text}`share:.0%` of it, {glue:text}`n_part:d` "
           "particles, {glue:text}`label`, {glue}`raw` and {glue:text}`missing_one:.2f`")
    values = {"speedup": "4.7123", "share": "0.25", "n_part": "5000", "label": "'tree'", "raw": "1.5"}
    later = "computed when you run the notebook"
    assert to_plain_markdown(src, glue=values) == (
        f"sped up 4.7x, 25% of it, 5000 particles, tree, 1.5 and ⟨missing one, {later}⟩")
    assert to_plain_markdown(src) == (
        f"sped up ⟨speedup, {later}⟩x, ⟨share, {later}⟩ of it, ⟨n part, {later}⟩ particles, "
        f"⟨label, {later}⟩, ⟨raw, {later}⟩ and ⟨missing one, {later}⟩")
    # a value the format cannot take (numpy 2's repr of a numpy scalar) is a placeholder, as the
    # book shows nothing for it
    assert to_plain_markdown("{glue:text}`speedup:.1f`", glue={"speedup": "np.float64(4.7)"}) == \
        f"⟨speedup, {later}⟩"
    with pytest.raises(TypeError, match="mapping"):
        to_plain_markdown("{glue:text}`speedup:.1f`", glue={"speedup": 4.7})


def _glued_outputs(monkeypatch, values: dict) -> list:
    """The outputs that myst-nb's glue(name, value, display=False) gives in a notebook cell."""
    import myst_nb.ext.glue as glue_module

    shown = []
    monkeypatch.setattr(glue_module, "ipy_display",
                        lambda data, raw, metadata: shown.append((data, metadata)))
    for name, value in values.items():
        glue_module.glue(name, value, display=False)
    return [nbformat.v4.new_output("display_data", data=data, metadata=metadata) for data, metadata in shown]


def test_glued_values_from_an_executed_notebook_or_the_build(tmp_path, monkeypatch):
    """read_glue reads an executed notebook and myst-nb's .glue.json; the student version shows the values."""
    import logging

    from myst_nb.ext.glue import extract_glue_data

    nb = nbformat.v4.new_notebook()
    code = nbformat.v4.new_code_cell("glue('speedup', t1 / t2, display=False)")
    nb.cells = [nbformat.v4.new_markdown_cell("# Gravity"), code,
                nbformat.v4.new_markdown_cell("The tree was {glue:text}`speedup:.1f` times as fast for "
                                              "{glue:text}`n_part:d` particles."),
                nbformat.v4.new_markdown_cell("```{solution-start} ex\n```"),
                nbformat.v4.new_code_cell("answer = 42"),
                nbformat.v4.new_markdown_cell("```{solution-end}\n```")]
    source = tmp_path / "src"
    source.mkdir()
    nbformat.write(nb, source / "09_gravity.ipynb")            # as committed: no outputs
    code.outputs = _glued_outputs(monkeypatch, {"speedup": 4.7123, "n_part": 5000})
    executed = tmp_path / "executed"
    executed.mkdir()
    nbformat.write(nb, executed / "09_gravity.ipynb")
    assert student.read_glue(executed / "09_gravity.ipynb") == {"speedup": "4.7123", "n_part": "5000"}
    build = tmp_path / "jupyter_execute" / "notebooks"           # what the book build leaves
    build.mkdir(parents=True)
    data = extract_glue_data(copy.deepcopy(nb), [0] * len(nb.cells), logging.getLogger("test"))
    (build / "09_gravity.glue.json").write_text(json.dumps(data), encoding="utf-8")
    assert student.read_glue(build / "09_gravity.glue.json") == {"speedup": "4.7123", "n_part": "5000"}
    for glue in (build, executed, {"09_gravity": {"speedup": "4.7123", "n_part": "5000"}}):
        out = student.write_student_notebooks(tmp_path / "out", [source / "09_gravity.ipynb"], glue=glue)
        prose = nbformat.read(out[0], as_version=4).cells[2].source
        assert prose == "The tree was 4.7 times as fast for 5000 particles.", glue
    bare = student.write_student_notebooks(tmp_path / "bare", [source / "09_gravity.ipynb"])
    assert nbformat.read(bare[0], as_version=4).cells[2].source == (
        "The tree was ⟨speedup, computed when you run the notebook⟩ times as fast for "
        "⟨n part, computed when you run the notebook⟩ particles.")
    with pytest.raises(ValueError, match="not among"):
        student.write_student_notebooks(tmp_path / "o", [source / "09_gravity.ipynb"], glue={"10_x": {}})
    with pytest.raises(NotADirectoryError):
        student.write_student_notebooks(tmp_path / "o", [source / "09_gravity.ipynb"], glue=tmp_path / "none")

"""The built site offers the student version of each chapter, and a zip of all of them.

``book/_ext/student_downloads.py`` writes ``_student/<chapter>.ipynb`` and
``_student/sphcourse-student-notebooks.zip`` into the HTML output and links them from
every notebook page (a box under the title, and first in the theme's download menu).

Two kinds of test:

* the extension on a tiny book of two notebooks, built here with Sphinx (execution
  off, warnings as errors): always runs;
* the course's own site in ``_build/html`` (as ``jupyter-book build .`` leaves it):
  skipped when it has not been built, unless ``SPHCOURSE_REQUIRE_SITE=1`` (as in CI).
"""

from __future__ import annotations

import os
import posixpath
import re
import subprocess
import sys
import textwrap
import zipfile
from html.parser import HTMLParser
from pathlib import Path

import nbformat
import pytest
import yaml

#: reads the built site: runs last and, in CI, waits for the build beside the tests
pytestmark = pytest.mark.site

ROOT = Path(__file__).resolve().parents[1]
SITE = ROOT / "_build" / "html"
EXT = ROOT / "book" / "_ext"
ZIP = "_student/sphcourse-student-notebooks.zip"
ROLE = re.compile(r"\{[A-Za-z][\w.:+-]*\}`|^\s*(`{3,}|:{3,})\s*\{|^\s*\([\w.:-]+\)=\s*$", re.M)


class _Links(HTMLParser):
    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.hrefs: list[str] = []

    def handle_starttag(self, tag, attrs):
        href = dict(attrs).get("href")
        if tag == "a" and href:
            self.hrefs.append(href)


def page_links(site: Path, page: str) -> list[str]:
    """Every ``<a href>`` of ``page`` that is a file of the site, relative to the site root."""
    parser = _Links()
    parser.feed((site / page).read_text(encoding="utf-8"))
    out = []
    for href in parser.hrefs:
        if re.match(r"^[a-z]+:|^#|^//", href):
            continue
        out.append(posixpath.normpath(posixpath.join(posixpath.dirname(page), href.split("#")[0])))
    return out


def check_student_downloads(site: Path, chapters: list[str]) -> None:
    """Each chapter page (docname ``notebooks/NAME``) links its student notebook and the zip; both exist."""
    assert chapters
    for doc in chapters:
        name = Path(doc).name + ".ipynb"
        links = page_links(site, doc + ".html")
        student = f"_student/{name}"
        assert student in links, f"{doc}.html links no student notebook {student}"
        assert ZIP in links, f"{doc}.html links no zip of the student notebooks"
        full = [i for i, link in enumerate(links) if link.startswith("_sources/") and link.endswith(".ipynb")]
        assert not full or links.index(student) < full[0], \
            f"{doc}.html offers the notebook with solutions before the student version"
        nb = nbformat.read(site / student, as_version=4)
        nbformat.validate(nb)
        assert not any(c.get("outputs") for c in nb.cells if c.cell_type == "code"), student
        for c in nb.cells:
            assert "{solution" not in c.source, f"{student} still holds a solution"
            if c.cell_type == "markdown":
                assert not ROLE.search(c.source), f"{student}: MyST markup left: {c.source[:200]!r}"
    with zipfile.ZipFile(site / ZIP) as zf:
        names = set(zf.namelist())
        for doc in chapters:
            member = f"sphcourse-student-notebooks/{Path(doc).name}.ipynb"
            assert member in names, f"the zip lacks {member}"
            assert zf.read(member) == (site / "_student" / f"{Path(doc).name}.ipynb").read_bytes()
        assert "sphcourse-student-notebooks/README.md" in names


# ---------------------------------------------------------------- a tiny book


def _tiny_notebook(title: str, other: str) -> nbformat.NotebookNode:
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nb.cells = [
        nbformat.v4.new_markdown_cell(f"# {title}\n\nSee {{doc}}`{other}` first."),
        nbformat.v4.new_code_cell("x = 1"),
        nbformat.v4.new_markdown_cell(f"```{{exercise}} Add one\n:label: ex-{title.lower()}\n\n"
                                      "Compute x + 1.\n```"),
        nbformat.v4.new_markdown_cell(f"```{{solution-start}} ex-{title.lower()}\n:class: dropdown\n```"),
        nbformat.v4.new_code_cell("answer_" + title.lower() + " = x + 1"),
        nbformat.v4.new_markdown_cell("```{solution-end}\n```"),
    ]
    return nb


def test_extension_on_a_tiny_book(tmp_path):
    src = tmp_path / "src"
    (src / "notebooks").mkdir(parents=True)
    nbformat.write(_tiny_notebook("Alpha", "beta"), src / "notebooks" / "alpha.ipynb")
    nbformat.write(_tiny_notebook("Beta", "alpha"), src / "notebooks" / "beta.ipynb")
    (src / "index.md").write_text("# Tiny\n\n```{toctree}\nnotebooks/alpha\nnotebooks/beta\n```\n")
    (src / "conf.py").write_text(textwrap.dedent(f"""\
        import sys
        sys.path.insert(0, {str(EXT)!r})
        project = "tiny"
        extensions = ["myst_nb", "sphinx_exercise", "student_downloads"]
        html_theme = "sphinx_book_theme"
        nb_execution_mode = "off"
        exclude_patterns = ["_build"]
        """))
    out = tmp_path / "html"
    res = subprocess.run([sys.executable, "-m", "sphinx", "-W", "-n", "--keep-going", "-q", "-b", "html",
                          str(src), str(out)], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    check_student_downloads(out, ["notebooks/alpha", "notebooks/beta"])
    alpha = nbformat.read(out / "_student" / "alpha.ipynb", as_version=4)
    assert "[Beta](beta.ipynb)" in alpha.cells[0].source        # the link to the sibling download
    assert not any("answer_alpha" in c.source for c in alpha.cells)
    page = (out / "notebooks" / "alpha.html").read_text(encoding="utf-8")
    assert ".ipynb with solutions" in page                       # the full version, for instructors


# ---------------------------------------------------------------- the course's site


def toc_notebook_chapters() -> list[str]:
    """Docnames of the chapters in ``_toc.yml`` that are notebooks."""
    toc = yaml.safe_load((ROOT / "_toc.yml").read_text())
    docs = [ch["file"] for part in toc.get("parts", []) for ch in part.get("chapters", [])]
    return [d for d in docs if (ROOT / f"{d}.ipynb").is_file()]


def test_built_site_offers_student_downloads():
    if not (SITE / "index.html").is_file():
        reason = (f"the built site is missing ({SITE}); "
                  "build it first: jupyter-book build . -W -n --keep-going")
        if os.environ.get("SPHCOURSE_REQUIRE_SITE") == "1":
            pytest.fail(f"{reason} (and SPHCOURSE_REQUIRE_SITE=1 requires it)", pytrace=False)
        pytest.skip(reason)
    assert (SITE / "_student").is_dir(), \
        "the site was built without the student_downloads extension (_config.yml); build it again"
    check_student_downloads(SITE, toc_notebook_chapters())

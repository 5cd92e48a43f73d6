"""A chapter built with ``MPLBACKEND=Agg`` in the environment still shows its figures.

``MPLBACKEND=Agg`` is usual on servers and CI runners. In a Jupyter kernel it replaces the
inline backend, so a notebook that does not ask for ``%matplotlib inline`` displays no figure
at all, and the book still builds "successfully". Every chapter therefore starts with
``%matplotlib inline``.

This test builds one chapter as a throwaway book in ``tmp_path`` (Jupyter Book with the
execution and parsing settings of the course's ``_config.yml``, without the site-only
extensions), with ``MPLBACKEND=Agg`` set, and checks the page with the same rules as
``tests/test_site.py``: every cell that draws a figure displayed an image, and the page shows
one ``<img>`` per displayed image. The same build holds a control, the same chapter with its
``%matplotlib inline`` line taken out, which must lose its figures: that shows the
environment really hides figures, so the chapter's passing means something.

The chapter is 03 (Choosing a kernel), the fastest of the chapters to execute: in a Jupyter
Book build on the 2-core development machine it took 6.7 s (chapter 01 9.9 s, 02 9.7 s,
04 11.4 s, the later ones run simulations), and this test, one build of the chapter and its
control, 17 s (with numba's cache filled by an earlier run, as in CI after the book build; a
first run also compiles the kernels). It has three figures, no widgets and no timing loops.
Skipped where Jupyter Book is not installed.
"""
from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest
import yaml

pytestmark = [
    pytest.mark.skipif(importlib.util.find_spec("jupyter_book") is None,
                       reason="jupyter-book is not installed (pip install -r requirements.txt)"),
    # the chapter's kernel inherits NUMBA_DISABLE_JIT: far too slow that way (the coverage run)
    pytest.mark.needs_jit,
]

ROOT = Path(__file__).resolve().parents[1]
CHAPTER = "03_choosing_a_kernel"
CONTROL = "control_without_inline"
INLINE = "%matplotlib inline"
#: site-only extensions of the course's book (offline assets fetch npm packages; downloads)
SITE_ONLY = {"offline_assets", "student_downloads"}
#: a hang guard for the build, not a timing threshold
BUILD_TIMEOUT_S = 600


def mini_config() -> dict:
    """The course's _config.yml, reduced to what executing and rendering a chapter needs."""
    config = yaml.safe_load((ROOT / "_config.yml").read_text(encoding="utf-8"))
    sphinx = config.get("sphinx", {})
    return {
        "title": "MPLBACKEND=Agg check",
        "only_build_toc_files": True,
        "execute": config["execute"],
        "parse": config.get("parse", {}),
        "sphinx": {
            "extra_extensions": [e for e in sphinx.get("extra_extensions", []) if e not in SITE_ONLY],
            "config": sphinx.get("config", {}),
        },
    }


def without_inline(nb):
    """A copy of the notebook with its ``%matplotlib inline`` lines taken out."""
    copy = nbformat.from_dict(nb)
    for cell in copy.cells:
        if cell.cell_type == "code":
            cell.source = "\n".join(line for line in cell.source.splitlines() if line.strip() != INLINE)
    return copy


@pytest.fixture(scope="module")
def agg_build(tmp_path_factory) -> Path:
    book = tmp_path_factory.mktemp("agg-book")
    (book / "notebooks").mkdir()
    nb = nbformat.read(ROOT / "notebooks" / f"{CHAPTER}.ipynb", as_version=4)
    nbformat.write(nb, book / "notebooks" / f"{CHAPTER}.ipynb")
    nbformat.write(without_inline(nb), book / "notebooks" / f"{CONTROL}.ipynb")
    (book / "_config.yml").write_text(yaml.safe_dump(mini_config(), sort_keys=False), encoding="utf-8")
    toc = {"format": "jb-book", "root": f"notebooks/{CHAPTER}",
           "chapters": [{"file": f"notebooks/{CONTROL}"}]}
    (book / "_toc.yml").write_text(yaml.safe_dump(toc, sort_keys=False), encoding="utf-8")
    env = {**os.environ, "MPLBACKEND": "Agg"}
    cmd = [sys.executable, "-c", "from jupyter_book.cli.main import main; main()", "build", str(book)]
    proc = subprocess.run(cmd, cwd=book, env=env, capture_output=True, text=True, timeout=BUILD_TIMEOUT_S)
    assert proc.returncode == 0, f"jupyter-book build failed:\n{(proc.stdout + proc.stderr)[-4000:]}"
    return book / "_build"


def built(build: Path, name: str) -> tuple[Path, Path]:
    executed = build / "jupyter_execute" / "notebooks" / f"{name}.ipynb"
    page = build / "html" / "notebooks" / f"{name}.html"
    assert executed.is_file() and page.is_file(), f"the build did not produce {name}"
    return executed, page


def test_the_chapter_shows_its_figures_with_mplbackend_agg(agg_build):
    from test_site import figure_cells, figure_problems, page_output_images

    executed, page = built(agg_build, CHAPTER)
    problems = figure_problems(executed, page)
    assert not problems, f"{CHAPTER} built with MPLBACKEND=Agg:\n  " + "\n  ".join(problems)
    figures = figure_cells(nbformat.read(executed, as_version=4))
    images = page_output_images(page.read_text(encoding="utf-8"))
    assert len(figures) >= 3 and len(images) >= len(figures), (figures, images)


def test_the_control_without_inline_loses_its_figures(agg_build):
    """Without ``%matplotlib inline`` the same chapter shows nothing: MPLBACKEND=Agg took effect."""
    from test_site import figure_problems, page_output_images

    executed, page = built(agg_build, CONTROL)
    assert page_output_images(page.read_text(encoding="utf-8")) == [], (
        "the control kept its figures: in this environment MPLBACKEND=Agg does not hide figures "
        "(or the build did not pass it to the kernel), so the chapter's test above proves nothing")
    assert any("displayed no image" in problem for problem in figure_problems(executed, page))

"""Offer the student version of every chapter for download, beside the chapter and as one zip.

The theme's download button would hand out the notebook as the book holds it,
solutions included.  This extension writes, into the HTML output,

* ``_student/<chapter>.ipynb``: the student version of each notebook page
  (``sphcourse.course.student``: solutions removed, outputs cleared, the MyST
  markup as plain Markdown, links between chapters pointing at the sibling files);
* ``_student/sphcourse-student-notebooks.zip``: all of them (and a README),

and, on each notebook page, a box under the title linking both; in the theme's
download menu the ``.ipynb`` entry gives the student version, the zip is added,
and the book's own notebook stays available as ".ipynb with solutions"
(for instructors).  Everything is a relative link into the build folder: it
works offline.

A notebook whose solution markers do not pair up is reported as a warning
(so ``jupyter-book build -W`` fails on it).
"""

from __future__ import annotations

import html
from pathlib import Path
from typing import Any

from sphinx.application import Sphinx
from sphinx.util import logging

logger = logging.getLogger(__name__)

#: Folder of the student notebooks in the HTML output.
STUDENT_DIR = "_student"
#: File name of the zip of all student notebooks, inside STUDENT_DIR.
ZIP_NAME = "sphcourse-student-notebooks.zip"


def notebook_sources(app: Sphinx) -> dict[str, Path]:
    """``{docname: source path}`` of every page of the book that is a Jupyter notebook."""
    env = app.env
    found = {}
    for docname in sorted(env.found_docs):
        path = Path(env.doc2path(docname))
        if path.suffix == ".ipynb":
            found[docname] = path
    return found


def _student_url(context: dict[str, Any], name: str) -> str:
    return context["pathto"](f"{STUDENT_DIR}/{name}", 1)


#: The page that explains how to install the course and open a notebook (linked when in the book).
HOW_TO_USE = "book/how_to_use"


def _download_box(student: str, archive: str, help_url: str | None) -> str:
    page = (f'<a class="reference internal" href="{html.escape(help_url)}">How to use this course</a>'
            if help_url else "<em>How to use this course</em>")
    return (
        '<div class="admonition tip student-download">\n'
        '<p class="admonition-title">Work through this chapter in Jupyter</p>\n'
        f'<p>Download the <a class="reference download student-notebook" href="{html.escape(student)}" '
        'download="">student notebook</a> (solutions removed, outputs cleared) or '
        f'<a class="reference download student-zip" href="{html.escape(archive)}" download="">all '
        f'chapters as one zip</a>. They need the course library installed; see {page}.</p>\n</div>\n')


def _adjust_menu(context: dict[str, Any], student: str, archive: str) -> None:
    """Make the theme's download menu offer the student notebook first, then the zip."""
    for group in context.get("header_buttons") or []:
        if group.get("label") != "download-buttons":
            continue
        buttons = group.get("buttons", [])
        for button in buttons:
            if button.get("label") in ("download-source-button", "download-notebook-button"):
                button["text"] = ".ipynb with solutions"
                button["tooltip"] = "Download the book's notebook, solutions included (for instructors)"
        group["buttons"] = [
            {"type": "link", "url": student, "text": ".ipynb (student)", "icon": "fas fa-code",
             "tooltip": "Download the student notebook (solutions removed)",
             "label": "download-student-notebook-button"},
            {"type": "link", "url": archive, "text": ".zip (all chapters)", "icon": "fas fa-file-archive",
             "tooltip": "Download every chapter's student notebook as one zip",
             "label": "download-student-zip-button"},
        ] + buttons


def add_links(app: Sphinx, pagename: str, templatename: str, context: dict[str, Any], doctree: Any) -> None:
    """On a notebook page: the download box under the title, and the student entries in the menu."""
    if app.builder is None or app.builder.format != "html" or pagename not in app.env.found_docs:
        return
    path = Path(app.env.doc2path(pagename))
    if path.suffix != ".ipynb":
        return
    student = _student_url(context, path.name)
    archive = _student_url(context, ZIP_NAME)
    body = context.get("body")
    if isinstance(body, str):
        end = body.find("</h1>")
        cut = end + len("</h1>") if end >= 0 else 0
        help_url = context["pathto"](HOW_TO_USE) if HOW_TO_USE in app.env.found_docs else None
        context["body"] = body[:cut] + "\n" + _download_box(student, archive, help_url) + body[cut:]
    _adjust_menu(context, student, archive)


def _glue_data(app: Sphinx, sources: dict) -> dict:
    """The glued values of each executed notebook (its file name -> {name: value}), so that a
    student version shows the value the book shows where the chapter's prose glues one."""
    from sphcourse.course.student import read_glue

    config = getattr(app.env, "mystnb_config", None)
    if config is None:                      # not built with myst-nb: placeholders
        return {}
    executed = Path(config.output_folder)
    glue = {}
    for docname, path in sources.items():
        for suffix in (".glue.json", ".ipynb"):
            f = executed.joinpath(*docname.split("/")).with_name(docname.split("/")[-1] + suffix)
            if f.is_file():
                glue[Path(path).name] = read_glue(f)
                break
    return glue


def write_downloads(app: Sphinx, exc: Exception | None) -> None:
    """Write the student notebooks and their zip into ``<outdir>/_student``."""
    if exc is not None or app.builder is None or app.builder.format != "html":
        return
    from sphcourse.course.student import SolutionMarkupError, write_student_notebooks, write_student_zip

    sources = notebook_sources(app)
    if not sources:
        return
    out = Path(app.outdir) / STUDENT_DIR
    try:
        written = write_student_notebooks(out, list(sources.values()), glue=_glue_data(app, sources))
    except (SolutionMarkupError, ValueError, OSError) as err:
        logger.warning(f"student_downloads: no student notebooks written: {err}",
                       type="student_downloads", subtype="markup")
        return
    archive = write_student_zip(written, out / ZIP_NAME)
    logger.info(f"student_downloads: {len(written)} student notebooks and {archive.name} -> {STUDENT_DIR}/")


def setup(app: Sphinx) -> dict[str, Any]:
    # After the theme (priority 501) has filled in its header buttons.
    app.connect("html-page-context", add_links, priority=600)
    app.connect("build-finished", write_downloads)
    return {"version": "1.0", "parallel_read_safe": True, "parallel_write_safe": True}

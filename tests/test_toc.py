"""The table of contents: chapters numbered in the order of their files, and project pages that list them.

* ``_toc.yml`` numbers every part that holds chapters (``numbered: true``) and ``_config.yml``
  numbers continuously across parts (``use_multitoc_numbering``), so the sidebar's chapter
  number is a chapter's position among the numbered chapters;
* every notebook in ``notebooks/`` is in the toc once, in the order of its number, and that
  number is its sidebar number (``03_choosing_a_kernel`` is chapter 3);
* ``book/project1.md`` and ``book/project2.md`` link (``{doc}``) every chapter of their part,
  in the toc's order, each under its chapter number.
"""
from __future__ import annotations

import posixpath
import re
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
TOC = yaml.safe_load((ROOT / "_toc.yml").read_text(encoding="utf-8"))
CONFIG = yaml.safe_load((ROOT / "_config.yml").read_text(encoding="utf-8"))
NOTEBOOKS = sorted(p.relative_to(ROOT).with_suffix("").as_posix()
                   for p in (ROOT / "notebooks").glob("*.ipynb"))
#: project overview page -> the caption of the toc part whose chapters it lists
PROJECT_PAGES = {"book/project1.md": "Project 1", "book/project2.md": "Project 2"}
#: an item of a numbered Markdown list whose text starts with a {doc} link
LISTED = re.compile(r"^(\d+)\.\s+\{doc\}`(?:[^`<]*<)?([^`>]+)>?`", re.M)


def parts() -> list[dict]:
    assert TOC.get("format") == "jb-book" and TOC.get("parts"), "_toc.yml is not a jb-book with parts"
    return TOC["parts"]


def files(entries) -> list[str]:
    """The files of a list of toc entries, sections included, in order."""
    out = []
    for entry in entries or []:
        if "file" in entry:
            out.append(str(entry["file"]))
        out += files(entry.get("sections"))
    return out


def numbered_chapters() -> list[str]:
    """The chapters that get a number in the sidebar, in the order they are numbered."""
    return [f for part in parts() if part.get("numbered") for f in files(part.get("chapters"))]


def number(doc: str) -> int:
    match = re.match(r"(\d+)_", Path(doc).name)
    assert match, f"{doc} has no chapter number in its name"
    return int(match.group(1))


def test_every_part_with_chapters_is_numbered_continuously():
    assert CONFIG.get("html", {}).get("use_multitoc_numbering") is True, (
        "_config.yml must number chapters continuously across parts (html: use_multitoc_numbering)")
    for part in parts():
        holds_notebooks = any(f.startswith("notebooks/") for f in files(part.get("chapters")))
        if holds_notebooks:
            assert part.get("numbered") is True, f"part {part.get('caption')!r} is not numbered"
        else:  # the overview and reference pages must not take chapter numbers
            assert not part.get("numbered"), f"part {part.get('caption')!r} has no chapter but is numbered"


def test_notebooks_are_in_the_toc_once_in_the_order_of_their_numbers():
    listed = [f for part in parts() for f in files(part.get("chapters")) if f.startswith("notebooks/")]
    assert sorted(listed) == NOTEBOOKS, (
        f"not in the toc: {sorted(set(NOTEBOOKS) - set(listed))}; "
        f"in the toc but not a notebook: {sorted(set(listed) - set(NOTEBOOKS))}")
    assert len(listed) == len(set(listed)), "a notebook is in the toc twice"
    assert listed == sorted(listed, key=number), f"toc order {listed} is not the files' order"


def test_sidebar_numbers_are_the_file_numbers():
    chapters = numbered_chapters()
    assert chapters, "no numbered chapter"
    for position, doc in enumerate(chapters, start=1):
        assert doc.startswith("notebooks/"), f"numbered entry {doc} is not a chapter notebook"
        assert number(doc) == position, f"{doc} is chapter {position} in the sidebar"


@pytest.mark.parametrize("page, caption", sorted(PROJECT_PAGES.items()))
def test_project_page_lists_every_chapter_of_its_part(page, caption):
    matching = [part for part in parts() if str(part.get("caption", "")).startswith(caption)]
    assert len(matching) == 1, f"no single toc part captioned {caption!r}"
    chapters = files(matching[0].get("chapters"))
    assert chapters, f"part {caption!r} has no chapter"
    text = (ROOT / page).read_text(encoding="utf-8")
    listed = [(int(shown), posixpath.normpath(posixpath.join(posixpath.dirname(page), target)))
              for shown, target in LISTED.findall(text)]
    assert [doc for _, doc in listed] == chapters, (
        f"{page} lists {[doc for _, doc in listed]}; its part in _toc.yml holds {chapters}")
    for shown, doc in listed:
        assert shown == number(doc), f"{page} lists {doc} as chapter {shown}"

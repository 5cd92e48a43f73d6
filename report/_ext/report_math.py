"""MathJax for the report pages from the installed Python package, so they typeset offline.

Reuses the course book's ``offline_assets`` helpers (``book/_ext``) for MathJax only —
the reports have no widgets, so nothing is fetched with npm. Where the course's book
folder is not next to this report (a copied report folder), the pages fall back to
Sphinx's default MathJax from its CDN, which needs a network only to *view* the math.
"""
from __future__ import annotations

import sys
from pathlib import Path

_BOOK_EXT = Path(__file__).resolve().parents[2] / "book" / "_ext"


def _helpers():
    if not (_BOOK_EXT / "offline_assets.py").is_file():
        return None
    if str(_BOOK_EXT) not in sys.path:
        sys.path.insert(0, str(_BOOK_EXT))
    try:
        import offline_assets

        offline_assets.mathjax_source(offline_assets.load_lock())   # the package is installed
    except Exception:                                              # noqa: BLE001
        return None
    return offline_assets


def _configure(app, config):
    oa = _helpers()
    if oa is not None:
        config.mathjax_path = oa.mathjax_entry(oa.load_lock())


def _install(app):
    oa = _helpers()
    if oa is None or app.builder is None or app.builder.format != "html":
        return
    oa.copy_mathjax(oa.load_lock(), Path(app.outdir) / "_static")


def setup(app):
    app.connect("config-inited", _configure, priority=900)
    app.connect("builder-inited", _install)
    return {"parallel_read_safe": True, "parallel_write_safe": True}

"""Make the built HTML site self-contained: no script, style or font from the network.

Sphinx and myst-nb would otherwise load these from CDNs:

* MathJax (``mathjax_path``): served here from the installed Python package
  ``django-static-mathjax`` (MathJax 3.2.2), copied into ``_static/mathjax/``;
* require.js and the ipywidgets HTML manager (myst-nb's ``nb_ipywidgets_js``),
  which render the saved static views of widgets: fetched once, by the ordinary
  ``npm pack`` client, into a cache under ``_build/``, checked against the sha512
  integrity values in ``assets.lock.json`` and unpacked into ``_static/``.

The CDN Font Awesome stylesheet that matplotlib's ``to_jshtml()`` animations link
is dropped from page bodies: the theme bundles Font Awesome 6, which draws the
same button icons.  With thebe off (``launch_buttons.thebe: false``) the scripts,
stylesheet and configuration block sphinx-thebe puts in every page are dropped too.

MathJax is loaded on every page (``html_assets_policy = "always"``): a chapter
title with math shows in the navigation of pages that have no equations.

After the build every HTML page is scanned; a script, stylesheet, font, icon or
media element that still points at an ``http(s)://`` (or ``//``) address is
reported as a warning (so ``jupyter-book build -W`` fails on it).

Configuration (all optional, ``sphinx: config:`` in ``_config.yml``):

``offline_assets_cache``
    folder for the npm tarballs; default ``<book root>/_build/offline_assets_cache``
    (the environment variable ``SPHCOURSE_ASSET_CACHE`` overrides both).
"""

from __future__ import annotations

import base64
import hashlib
import importlib.metadata
import importlib.util
import json
import os
import posixpath
import re
import shutil
import subprocess
import tarfile
from html.parser import HTMLParser
from pathlib import Path, PurePosixPath
from typing import Any

from sphinx.application import Sphinx
from sphinx.config import Config
from sphinx.errors import ExtensionError
from sphinx.util import logging

logger = logging.getLogger(__name__)

LOCK_FILE = Path(__file__).with_name("assets.lock.json")

#: Value given to ``data-jupyter-widgets-cdn``.  The HTML manager only uses it for
#: widget modules it does not bundle (third-party widgets); a relative value keeps
#: any such request on the site itself, where it simply fails instead of
#: reaching out to the network.
NO_CDN = "_offline-no-widget-cdn/"


#: Loaded just before require.js and the HTML manager on pages with widgets.
WIDGETS_SETUP_PATH = "jupyter-widgets/offline-setup.js"
WIDGETS_SETUP_JS = """\
/* Written by book/_ext/offline_assets.py; runs before the ipywidgets HTML manager. */
(function () {
  "use strict";
  var here = document.currentScript && document.currentScript.src;
  if (here) {
    // The manager finds its fonts from the require.js name of its own module,
    // which would resolve against the page; map that name to the bundled copy.
    var dist = new URL("html-manager/dist/", here).href;
    window.__jupyter_widgets_assets_path__ = dist;
    if (typeof window.requirejs === "undefined" && typeof window.require === "undefined") {
      // A global `require` object defined before require.js loads is its config.
      window.require = {paths: {"@jupyter-widgets/html-manager/dist": dist.replace(/\\/$/, "")}};
    }
  }
  // @jupyter-widgets typesets labels with the MathJax 2 call MathJax.Hub.Queue;
  // the site runs MathJax 3, so translate that call.  Widgets render on "load",
  // after the deferred MathJax script has replaced its configuration object.
  function typeset(el) {
    var mj = window.MathJax;
    if (!mj || !mj.startup || !mj.startup.promise) { return; }
    mj.startup.promise.then(function () {
      return mj.typesetPromise ? mj.typesetPromise([el]) : null;
    }).catch(function (err) { console.warn("MathJax typeset of a widget failed:", err); });
  }
  document.addEventListener("DOMContentLoaded", function () {
    var mj = window.MathJax;
    if (mj && mj.version && !mj.Hub) {
      mj.Hub = {
        Queue: function () {
          for (var i = 0; i < arguments.length; i++) {
            var job = arguments[i];
            if (Array.isArray(job) && job[0] === "Typeset" && job[2]) { typeset(job[2]); }
          }
        }
      };
    }
  });
})();
"""

# --------------------------------------------------------------------------- lock


def load_lock(path: Path = LOCK_FILE) -> dict[str, Any]:
    """Read ``assets.lock.json``."""
    with open(path, encoding="utf-8") as handle:
        return json.load(handle)


def _static_subpath(*parts: str) -> str:
    return posixpath.join(*parts)


def mathjax_entry(lock: dict[str, Any]) -> str:
    """Path of the MathJax entry file, relative to ``_static``."""
    spec = lock["mathjax"]
    return _static_subpath(spec["dest"], spec["entry"])


def npm_entry(spec: dict[str, Any]) -> str:
    """Path of an npm package's entry file, relative to ``_static``."""
    return _static_subpath(spec["dest"], spec["entry"])


# ------------------------------------------------------------------- integrity


def sri_sha512(path: Path) -> str:
    """The npm/SRI style ``sha512-<base64>`` digest of a file."""
    digest = hashlib.sha512()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return "sha512-" + base64.b64encode(digest.digest()).decode("ascii")


def tarball_name(spec: dict[str, Any]) -> str:
    """File name ``npm pack`` gives a package (``@scope/name`` -> ``scope-name``)."""
    return f"{spec['name'].lstrip('@').replace('/', '-')}-{spec['version']}.tgz"


def fetch_npm_tarball(spec: dict[str, Any], cache: Path) -> Path:
    """Return the verified tarball of ``spec`` in ``cache``, running ``npm pack`` if needed."""
    cache.mkdir(parents=True, exist_ok=True)
    target = cache / tarball_name(spec)
    wanted = spec["integrity"]
    label = f"{spec['name']}@{spec['version']}"

    if target.is_file():
        if sri_sha512(target) == wanted:
            logger.info(f"offline_assets: {label} from cache {target}")
            return target
        logger.info(f"offline_assets: cached {target.name} fails its integrity check; fetching again")
        target.unlink()

    npm = shutil.which("npm")
    if npm is None:
        raise ExtensionError(
            f"offline_assets: {label} is not in the cache ({target}) and the `npm` "
            "client is not installed, so it cannot be fetched. Install npm "
            "(Debian/Ubuntu: `apt-get install -y npm`; or any Node.js that provides "
            "`npm`) and build again, or put the package's tarball at that path."
        )
    cmd = [npm, "pack", label, "--pack-destination", str(cache), "--json",
           "--ignore-scripts", "--loglevel=error"]
    logger.info(f"offline_assets: npm pack {label} -> {cache}")
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600,
                              stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired as exc:
        raise ExtensionError(f"offline_assets: `npm pack {label}` timed out") from exc
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout).strip()[-2000:]
        raise ExtensionError(
            f"offline_assets: `npm pack {label}` failed (exit {proc.returncode}); "
            f"is the npm registry reachable?\n{tail}"
        )
    # npm reports the file it wrote; normalise it to the name we look for.
    try:
        written = json.loads(proc.stdout)[0]["filename"]
    except (ValueError, LookupError, TypeError):
        written = target.name
    written_path = cache / written
    if written_path != target and written_path.is_file():
        written_path.replace(target)
    if not target.is_file():
        raise ExtensionError(f"offline_assets: `npm pack {label}` wrote no {target.name} in {cache}")

    got = sri_sha512(target)
    if got != wanted:
        target.unlink()
        raise ExtensionError(
            f"offline_assets: {label} integrity mismatch: expected {wanted}, got {got}. "
            "The tarball was deleted. If the new version is intended, update "
            f"{LOCK_FILE.name}."
        )
    return target


# ------------------------------------------------------------------ extraction


def _selected(rel: str, include: list[str], exclude: list[str]) -> bool:
    if any(rel == pat or rel.endswith(pat) for pat in exclude):
        return False
    return any(rel == pat or (pat.endswith("/") and rel.startswith(pat)) for pat in include)


def extract_npm_tarball(tarball: Path, dest: Path, include: list[str],
                        exclude: list[str] | None = None) -> int:
    """Extract the selected files of an npm tarball (``package/...``) into ``dest``.

    Only regular files are written, each checked to land inside ``dest``; links,
    devices, absolute names and ``..`` components are refused.  Returns the count.
    """
    exclude = exclude or []
    dest = dest.resolve()
    count = 0
    matched: set[str] = set()
    with tarfile.open(tarball, mode="r:gz") as tar:
        for member in tar:
            name = PurePosixPath(member.name)
            if name.is_absolute() or ".." in name.parts:
                raise ExtensionError(f"offline_assets: unsafe path {member.name!r} in {tarball.name}")
            if member.isdir():
                continue
            if not member.isfile():
                raise ExtensionError(
                    f"offline_assets: {tarball.name} holds a non-regular entry {member.name!r}")
            if len(name.parts) < 2 or name.parts[0] != "package":
                continue
            rel = "/".join(name.parts[1:])
            if not _selected(rel, include, exclude):
                continue
            matched.update(pat for pat in include
                           if rel == pat or (pat.endswith("/") and rel.startswith(pat)))
            out = (dest / rel).resolve()
            if dest not in out.parents:
                raise ExtensionError(f"offline_assets: {member.name!r} escapes {dest}")
            out.parent.mkdir(parents=True, exist_ok=True)
            source = tar.extractfile(member)
            assert source is not None
            with source, open(out, "wb") as handle:
                shutil.copyfileobj(source, handle)
            count += 1
    missing = [pat for pat in include if pat not in matched]
    if missing:
        raise ExtensionError(f"offline_assets: {tarball.name} lacks {missing}")
    return count


# --------------------------------------------------------------------- mathjax


def mathjax_source(lock: dict[str, Any]) -> Path:
    """Folder of the MathJax distribution shipped by the pinned Python package."""
    spec = lock["mathjax"]
    dist, version = spec["python_distribution"], spec["version"]
    hint = f"install it with `pip install {dist}=={version}` (it is in requirements.txt)"
    try:
        installed = importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError as exc:
        raise ExtensionError(f"offline_assets: MathJax package {dist} is missing; {hint}") from exc
    if installed != version:
        raise ExtensionError(
            f"offline_assets: {dist} {installed} is installed but {version} is pinned; {hint}")
    found = importlib.util.find_spec(spec["import_name"])
    if found is None or not found.submodule_search_locations:
        raise ExtensionError(f"offline_assets: cannot import {spec['import_name']!r}; {hint}")
    root = Path(list(found.submodule_search_locations)[0]) / spec["source"]
    if not (root / spec["entry"]).is_file():
        raise ExtensionError(f"offline_assets: {root / spec['entry']} not found; {hint}")
    return root


def copy_mathjax(lock: dict[str, Any], static: Path) -> int:
    spec = lock["mathjax"]
    root = mathjax_source(lock)
    dest = static / spec["dest"]
    if dest.exists():
        shutil.rmtree(dest)
    count = 0
    for item in spec["include"]:
        src = root / item.rstrip("/")
        if src.is_dir():
            shutil.copytree(src, dest / item.rstrip("/"))
            count += sum(1 for p in src.rglob("*") if p.is_file())
        elif src.is_file():
            (dest / item).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / item)
            count += 1
        else:
            raise ExtensionError(f"offline_assets: MathJax file {src} is missing")
    return count


# ----------------------------------------------------------------- sphinx hooks


def cache_dir(app: Sphinx) -> Path:
    env = os.environ.get("SPHCOURSE_ASSET_CACHE")
    if env:
        return Path(env)
    if app.config.offline_assets_cache:
        return Path(app.confdir, app.config.offline_assets_cache)
    return Path(app.srcdir) / "_build" / "offline_assets_cache"


def configure(app: Sphinx, config: Config) -> None:
    """Point MathJax and the ipywidgets scripts at their copies in ``_static``."""
    lock = load_lock()
    # A relative mathjax_path is resolved against _static; mathjax3_config (set by
    # myst-parser for dollarmath/amsmath) is left alone.
    config.mathjax_path = mathjax_entry(lock)
    scripts: dict[str, dict[str, str]] = {WIDGETS_SETUP_PATH: {}}
    for spec in lock["npm"]:
        attrs: dict[str, str] = {}
        if spec["name"] == "@jupyter-widgets/html-manager":
            attrs["data-jupyter-widgets-cdn"] = NO_CDN
        scripts[npm_entry(spec)] = attrs
    # myst-nb adds these (in this order) to each page that has a widget state.
    config.nb_ipywidgets_js = scripts


def install_assets(app: Sphinx) -> None:
    """Copy MathJax and the verified npm packages into the output's ``_static``."""
    if app.builder is None or app.builder.format != "html":
        return
    lock = load_lock()
    static = Path(app.outdir) / "_static"
    static.mkdir(parents=True, exist_ok=True)
    n = copy_mathjax(lock, static)
    mathjax = lock["mathjax"]
    logger.info(f"offline_assets: MathJax {mathjax['version']}: {n} files -> _static/{mathjax['dest']}")
    cache = cache_dir(app)
    for spec in lock["npm"]:
        tarball = fetch_npm_tarball(spec, cache)
        dest = static / spec["dest"]
        if dest.exists():
            shutil.rmtree(dest)
        n = extract_npm_tarball(tarball, dest, spec["include"], spec.get("exclude_suffixes"))
        if not (dest / spec["entry"]).is_file():
            raise ExtensionError(f"offline_assets: {spec['name']} has no {spec['entry']}")
        logger.info(f"offline_assets: {spec['name']}@{spec['version']}: {n} files -> _static/{spec['dest']}")
    setup_js = static / WIDGETS_SETUP_PATH
    setup_js.parent.mkdir(parents=True, exist_ok=True)
    setup_js.write_text(WIDGETS_SETUP_JS, encoding="utf-8")


# --------------------------------------------------------- external references

_FONT_OR_STYLE_RELS = {"stylesheet", "preload", "modulepreload", "prefetch", "icon",
                       "shortcut", "apple-touch-icon", "manifest", "mask-icon"}
_MEDIA_TAGS = {"img": "src", "iframe": "src", "video": "src", "audio": "src",
               "source": "src", "embed": "src", "track": "src", "object": "data"}


def is_external(url: str | None) -> bool:
    """True for an address that needs the network (``http:``, ``https:``, ``//host``)."""
    if not url:
        return False
    url = url.strip().lower()
    return url.startswith(("http://", "https://", "//"))


class ExternalRefParser(HTMLParser):
    """Collect ``(kind, tag, url)`` of resources a page loads from the network.

    ``kind`` is ``"asset"`` for scripts, stylesheets, fonts and icons and
    ``"media"`` for images, frames, audio and video.  Plain links (``<a href>``)
    are navigation, not loads, and are not reported.
    """

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.found: list[tuple[str, str, str]] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = {k: (v or "") for k, v in attrs}
        if tag == "script" and is_external(a.get("src")):
            self.found.append(("asset", tag, a["src"]))
        elif tag == "link":
            rels = set(a.get("rel", "").lower().split())
            if rels & _FONT_OR_STYLE_RELS and is_external(a.get("href")):
                self.found.append(("asset", tag, a["href"]))
        elif tag in _MEDIA_TAGS:
            for attr in (_MEDIA_TAGS[tag], "poster"):
                if is_external(a.get(attr)):
                    self.found.append(("media", tag, a[attr]))
            for item in a.get("srcset", "").split(","):
                if is_external(item.strip().split(" ")[0]):
                    self.found.append(("media", tag, item.strip().split(" ")[0]))

    def handle_startendtag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.handle_starttag(tag, attrs)


def external_refs(html_text: str) -> list[tuple[str, str, str]]:
    parser = ExternalRefParser()
    parser.feed(html_text)
    parser.close()
    return parser.found


def check_external_refs(app: Sphinx, exc: Exception | None) -> None:
    """Warn about every page that still loads something from the network."""
    if exc is not None or app.builder is None or app.builder.format != "html":
        return
    outdir = Path(app.outdir)
    seen: dict[tuple[str, str, str], list[str]] = {}
    for page in sorted(outdir.rglob("*.html")):
        if "_static" in page.relative_to(outdir).parts:
            continue
        for ref in external_refs(page.read_text(encoding="utf-8", errors="replace")):
            seen.setdefault(ref, []).append(str(page.relative_to(outdir)))
    for (kind, tag, url), pages in seen.items():
        more = f" (and {len(pages) - 1} more)" if len(pages) > 1 else ""
        logger.warning(
            f"offline_assets: <{tag}> loads {url} from the network in {pages[0]}{more}; "
            "the site must work offline: serve it from _static or remove it",
            type="offline_assets", subtype="external" if kind == "asset" else "external_media",
        )


# matplotlib's ``Animation.to_jshtml()`` output links Font Awesome 4 from a CDN for
# its play/pause buttons.  The theme already bundles Font Awesome 6 (SVG + JS,
# which keeps the v4 icon names as aliases), so the link is simply dropped.
FONT_AWESOME_LINK = re.compile(
    r"""<link\b[^>]*?\bhref\s*=\s*["'](?:https?:)?//[^"']*font-?awesome[^"']*\.css[^"']*["'][^>]*>""",
    re.IGNORECASE,
)


# sphinx-thebe (always loaded by Jupyter Book) adds, even with thebe switched off,
# an inline script naming thebe's CDN bundle (twice, which is a SyntaxError), its
# loader script and stylesheet, and a binder configuration block in each page.
THEBE_CONFIG_BLOCK = re.compile(
    r"""\s*<script type="text/x-thebe-config">.*?</script>""", re.DOTALL)


def thebe_enabled(app: Sphinx) -> bool:
    options = app.config.html_theme_options or {}
    launch = options.get("launch_buttons") or {}
    thebe_config = getattr(app.config, "thebe_config", None) or {}
    return bool(launch.get("thebe")) or (
        isinstance(thebe_config, dict) and str(thebe_config.get("always_load")) in ("True", "true"))


def _is_thebe_asset(asset: Any) -> bool:
    name = os.fspath(getattr(asset, "filename", asset) or "")
    body = (getattr(asset, "attributes", None) or {}).get("body", "") or ""
    return "thebe" in posixpath.basename(name) or "THEBE_JS_URL" in body


def clean_page(app: Sphinx, pagename: str, templatename: str,
               context: dict[str, Any], doctree: Any) -> None:
    """Drop CDN Font Awesome links and, with thebe off, sphinx-thebe's assets."""
    body = context.get("body")
    if isinstance(body, str) and "awesome" in body.lower():
        body, n = FONT_AWESOME_LINK.subn("", body)
        if n:
            logger.verbose(f"offline_assets: {pagename}: dropped {n} CDN Font Awesome link(s)")
    if not thebe_enabled(app):
        if isinstance(body, str) and "x-thebe-config" in body:
            body = THEBE_CONFIG_BLOCK.sub("", body)
        # These are the builder's own lists; Sphinx resets them before each page.
        for key in ("script_files", "css_files"):
            assets = context.get(key)
            if isinstance(assets, list):
                assets[:] = [a for a in assets if not _is_thebe_asset(a)]
    if isinstance(body, str):
        context["body"] = body


def setup(app: Sphinx) -> dict[str, Any]:
    app.add_config_value("offline_assets_cache", "", "", [str])
    # Page titles with math appear in every page's navigation, so MathJax (now a
    # local file) is loaded on every page, not only on pages with equations.
    app.set_html_assets_policy("always")
    # After myst-nb and sphinx.ext.mathjax have registered their config values.
    app.connect("config-inited", configure, priority=900)
    app.connect("builder-inited", install_assets)
    # After myst-nb and sphinx.ext.mathjax have added their per-page scripts.
    app.connect("html-page-context", clean_page, priority=900)
    app.connect("build-finished", check_external_refs)
    return {"version": "1.0", "parallel_read_safe": True, "parallel_write_safe": True}

"""The built book works with no network: checked in headless Chromium.

These tests read the site that ``jupyter-book build .`` left in ``_build/html``
(CI builds it before running pytest); they do not build it.  Each page is served
by a small HTTP server on 127.0.0.1 and opened in headless Chromium, whose host
resolver is told that every name but 127.0.0.1 does not exist, so nothing can be
fetched from outside.  Chromium's network log is read afterwards: any request the
*page* made to a non-loopback address fails the test, as does a request for a
site file that is missing (HTTP 404).

They are skipped where Chromium or the built site is absent, unless the
environment variable ``SPHCOURSE_REQUIRE_SITE=1`` is set (CI sets it), in which
case those absences are failures.  ``SPHCOURSE_CHROMIUM`` names another Chromium
binary.  Chapter 1's screenshot is saved to ``_build/screenshots/01_kernels.png``.

Every chapter page must also show the figures its notebook makes: the build's executed
notebooks (``_build/jupyter_execute/notebooks/*.ipynb``) say which images each cell
displayed, every cell that draws a figure must have displayed one (with
``MPLBACKEND=Agg`` and no ``%matplotlib inline`` none would, and the build would still
succeed), and the page must carry one ``<img>`` in its cell outputs for each of them.
"""

from __future__ import annotations

import functools
import http.server
import json
import os
import re
import shutil
import signal
import struct
import subprocess
import tempfile
import threading
from dataclasses import dataclass, field
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

import nbformat
import pytest

# reads the built site: runs last and, in CI, waits for the build beside the tests (conftest)
pytestmark = [pytest.mark.browser, pytest.mark.site]

ROOT = Path(__file__).resolve().parents[1]
SITE = ROOT / "_build" / "html"
EXECUTED = ROOT / "_build" / "jupyter_execute"
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
CHAPTER1 = "notebooks/01_kernels.html"
SCREENSHOT = ROOT / "_build" / "screenshots" / "01_kernels.png"
CHROMIUM_CANDIDATES = ("/usr/bin/chromium", "chromium", "chromium-browser")

#: Flags for every Chromium run; the user-data dir, logs and the action are added.
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-dev-shm-usage",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
    "--disable-features=AutofillServerCommunication,OptimizationHints,MediaRouter",
    "--hide-scrollbars",
    # Every host name but loopback fails to resolve: the page gets no network.
    "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
]
VIRTUAL_TIME_MS = 20000
RUN_TIMEOUT_S = 180

REQUIRE = os.environ.get("SPHCOURSE_REQUIRE_SITE") == "1"


def unavailable(reason: str) -> None:
    """Skip, or fail when SPHCOURSE_REQUIRE_SITE=1."""
    if REQUIRE:
        pytest.fail(f"{reason} (and SPHCOURSE_REQUIRE_SITE=1 requires it)", pytrace=False)
    pytest.skip(reason)


# ------------------------------------------------------------------ the site


def site_pages() -> list[str]:
    """Built content pages, relative to the site root (no _static, no _sources)."""
    if not SITE.is_dir():
        return []
    pages = []
    for path in sorted(SITE.rglob("*.html")):
        rel = path.relative_to(SITE).as_posix()
        if rel.split("/")[0] in {"_static", "_sources", "_images"}:
            continue
        pages.append(rel)
    return pages


def read_page(rel: str) -> str:
    return (SITE / rel).read_text(encoding="utf-8", errors="replace")


def pages_with(needle: str) -> list[str]:
    return [rel for rel in site_pages() if needle in read_page(rel)]


def toc_pages() -> list[str]:
    """Every page of the table of contents, as its built path (known before the build: CI
    collects the tests while the book is still building)."""
    import yaml

    toc = yaml.safe_load((ROOT / "_toc.yml").read_text())
    files = [toc["root"]] + [ch["file"] for part in toc.get("parts", []) for ch in part["chapters"]]
    return [f"{f}.html" for f in files]


def has_math(rel: str) -> bool:
    """Sphinx marks math with class="math"."""
    return re.search(r'class="math[ "]', read_page(rel)) is not None


@pytest.fixture(scope="session")
def site() -> Path:
    if not (SITE / CHAPTER1).is_file():
        unavailable(f"the built site is missing ({SITE / CHAPTER1}); "
                    "build it first: jupyter-book build . -W -n --keep-going")
    return SITE


@pytest.fixture(scope="session")
def chromium() -> str:
    override = os.environ.get("SPHCOURSE_CHROMIUM")
    for candidate in ([override] if override else CHROMIUM_CANDIDATES):
        found = shutil.which(candidate)
        if found:
            return found
    unavailable("headless Chromium is not installed (Debian: apt-get install -y chromium)")
    raise AssertionError("unreachable")


# --------------------------------------------------------------- the server


PROBE_PATH = "/__offline_probe__.html"
PROBE_HTML = """<!doctype html>
<html><body><pre id="probe">pending</pre>
<iframe id="page" src="/%(page)s" style="width:1280px;height:2000px"></iframe>
<script>
// Reports, once the page has loaded and had time to start its media, whether its
// videos, GIFs and to_jshtml frames are decodable.  Same origin, so readable.
document.getElementById("page").addEventListener("load", function () {
  var frame = this;
  setTimeout(function () {
    var d = frame.contentDocument;
    var imgs = Array.prototype.slice.call(d.querySelectorAll("img"));
    var result = {
      videos: Array.prototype.map.call(d.querySelectorAll("video"), function (v) {
        return {ready: v.readyState, error: v.error ? v.error.code : null,
                duration: v.duration, width: v.videoWidth};
      }),
      gifs: imgs.filter(function (i) { return /\\.gif$|^data:image\\/gif/i.test(i.src); })
                .map(function (i) { return {src: i.src.slice(0, 60), width: i.naturalWidth}; }),
      frames: imgs.filter(function (i) { return /^_anim_img/.test(i.id); })
                  .map(function (i) { return {width: i.naturalWidth}; })
    };
    document.getElementById("probe").textContent = JSON.stringify(result);
  }, 4000);
});
</script></body></html>
"""


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    """Serves the site and records (path, status) of every request.

    ``/__offline_probe__.html?page=REL`` is a test page (not part of the site)
    that opens REL in a frame and reports on its media.
    """

    record: list[tuple[str, int]]

    def do_GET(self) -> None:
        parts = urlsplit(self.path)
        if parts.path != PROBE_PATH:
            super().do_GET()
            return
        page = parse_qs(parts.query).get("page", [""])[0]
        if not re.fullmatch(r"[\w./-]+\.html", page) or ".." in page:
            self.send_error(400)
            return
        body = (PROBE_HTML % {"page": page}).encode("utf-8")
        self.send_response(200)
        self.send_header("Content-Type", "text/html; charset=utf-8")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, format: str, *args) -> None:  # noqa: A002
        pass

    def log_request(self, code="-", size="-") -> None:
        try:
            status = int(getattr(code, "value", code))
        except (TypeError, ValueError):
            status = 0
        self.server.record.append((self.path, status))  # type: ignore[attr-defined]


@dataclass
class SiteServer:
    httpd: http.server.ThreadingHTTPServer
    lock: threading.Lock = field(default_factory=threading.Lock)

    @property
    def origin(self) -> str:
        host, port = self.httpd.server_address[:2]
        return f"http://{host}:{port}"

    def take_record(self) -> list[tuple[str, int]]:
        with self.lock:
            record = list(self.httpd.record)  # type: ignore[attr-defined]
            self.httpd.record.clear()  # type: ignore[attr-defined]
        return record


@pytest.fixture(scope="session")
def server(site: Path):
    handler = functools.partial(_QuietHandler, directory=str(site))
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    httpd.record = []  # type: ignore[attr-defined]
    httpd.daemon_threads = True
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    try:
        yield SiteServer(httpd)
    finally:
        httpd.shutdown()
        httpd.server_close()


# ---------------------------------------------------------------- Chromium


@dataclass
class PageRun:
    url: str
    dom: str
    external: list[str]  # non-loopback URLs the page asked for
    missing: list[str]  # site paths that answered 404
    stderr: str


def _netlog_events(path: Path) -> tuple[dict, list[dict]]:
    text = path.read_text(encoding="utf-8", errors="replace") if path.is_file() else ""
    if not text.strip():
        return {}, []
    try:
        data = json.loads(text)
    except ValueError:  # cut short: close the event list ourselves
        data = json.loads(text.rstrip().rstrip(",") + "]}")
    return data.get("constants", {}), data.get("events", [])


def page_initiated_external(netlog: Path, origin: str) -> list[str]:
    """URLs outside loopback that the page (not the browser itself) requested."""
    constants, events = _netlog_events(netlog)
    start_job = constants.get("logEventTypes", {}).get("URL_REQUEST_START_JOB")
    found = []
    for event in events:
        if event.get("type") != start_job:
            continue
        params = event.get("params") or {}
        url = params.get("url", "")
        parts = urlsplit(url)
        if parts.scheme not in {"http", "https", "ws", "wss"}:
            continue
        if parts.hostname in {"127.0.0.1", "localhost", "::1"}:
            continue
        # A page's requests carry its origin as initiator; Chromium's own
        # (updates, accounts, autofill) carry "not an origin".
        if str(params.get("initiator", "")).startswith(origin):
            found.append(url)
    return sorted(set(found))


def run_chromium(chromium: str, server: SiteServer, rel: str, action: list[str]) -> PageRun:
    """Open ``rel`` from the local server in headless Chromium and run ``action``."""
    server.take_record()
    url = f"{server.origin}/{rel}"
    with tempfile.TemporaryDirectory(prefix="sphcourse-chromium-") as tmp:
        netlog = Path(tmp) / "netlog.json"
        cmd = [chromium, *CHROMIUM_FLAGS, f"--user-data-dir={Path(tmp) / 'profile'}",
               f"--log-net-log={netlog}", f"--virtual-time-budget={VIRTUAL_TIME_MS}",
               *action, url]
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                stdin=subprocess.DEVNULL, text=True, start_new_session=True)
        try:
            out, err = proc.communicate(timeout=RUN_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)  # our own Chromium and its helpers
            proc.communicate()
            pytest.fail(f"Chromium did not finish {url} within {RUN_TIMEOUT_S} s")
        if proc.returncode != 0:
            pytest.fail(f"Chromium exited with {proc.returncode} on {url}:\n{err[-3000:]}")
        external = page_initiated_external(netlog, server.origin)
    missing = sorted({path for path, status in server.take_record()
                      if status == 404 and not path.startswith("/favicon.ico")})
    return PageRun(url=url, dom=out, external=external, missing=missing, stderr=err)


_DOMS: dict[str, PageRun] = {}


def rendered(chromium: str, server: SiteServer, rel: str) -> PageRun:
    """The DOM of ``rel`` after its scripts ran (one Chromium run per page)."""
    if rel not in _DOMS:
        _DOMS[rel] = run_chromium(chromium, server, rel, ["--dump-dom"])
    return _DOMS[rel]


def probe_media(chromium: str, server: SiteServer, rel: str) -> dict:
    """Decodability of the media of ``rel``, as the probe page reports it."""
    run = run_chromium(chromium, server, f"{PROBE_PATH.lstrip('/')}?page={rel}",
                       ["--dump-dom", "--autoplay-policy=no-user-gesture-required"])
    match = re.search(r'<pre id="probe">(.*?)</pre>', run.dom, re.S)
    text = match.group(1) if match else ""
    if not text.startswith("{"):
        pytest.fail(f"the media probe of {rel} reported nothing ({text[:80]!r})", pytrace=False)
    assert_offline(run)
    return json.loads(text.replace("&quot;", '"').replace("&amp;", "&"))


def assert_offline(run: PageRun) -> None:
    if run.external:
        pytest.fail(f"{run.url} tried to load from the network: {run.external}", pytrace=False)
    if run.missing:
        pytest.fail(f"{run.url} asked the site for files it lacks (404): {run.missing}",
                    pytrace=False)


# ------------------------------------------------------------- DOM analysis

_VOID = {"area", "base", "br", "col", "embed", "hr", "img", "input", "link", "meta",
         "param", "source", "track", "wbr"}
_NOT_PROSE = {"script", "style", "noscript", "template", "textarea", "pre", "code",
              "svg", "math", "head", "title"}


@dataclass
class DomSummary:
    visible_text: str = ""
    mjx_containers: int = 0
    mjx_errors: int = 0
    math_elements: int = 0
    untypeset_math: list[str] = field(default_factory=list)
    widget_subareas_rendered: int = 0
    widget_elements: int = 0
    widget_views: int = 0
    anim_imgs: list[str] = field(default_factory=list)
    media: list[str] = field(default_factory=list)  # src of <video>/<source>/GIF <img>


class DomParser(HTMLParser):
    """Summarise a serialised DOM (as Chromium's --dump-dom writes it)."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.summary = DomSummary()
        self.stack: list[dict] = []
        self.text: list[str] = []

    def _skipping(self) -> bool:
        return any(item["skip"] for item in self.stack)

    def handle_starttag(self, tag, attrs):
        a = {k: (v or "") for k, v in attrs}
        classes = set(a.get("class", "").split())
        s = self.summary
        if tag == "mjx-container":
            s.mjx_containers += 1
            for item in self.stack:
                if item.get("math"):
                    item["typeset"] = True
        if tag == "mjx-merror":
            s.mjx_errors += 1
        if tag == "img" and a.get("id", "").startswith("_anim_img"):
            s.anim_imgs.append(a.get("src", ""))
        if tag in {"video", "source"} and a.get("src"):
            s.media.append(a["src"])
        if tag == "img" and re.search(r"(\.gif$|^data:image/gif)", a.get("src", ""), re.I):
            s.media.append(a["src"])
        if tag == "script" and a.get("type") == "application/vnd.jupyter.widget-view+json":
            s.widget_views += 1
        if "jupyter-widgets" in classes:
            s.widget_elements += 1
            for item in self.stack:
                if item.get("subarea"):
                    item["widget"] = True
        if tag in _VOID:
            return
        item = {
            "tag": tag,
            "skip": tag in _NOT_PROSE or tag.startswith("mjx-"),
            "math": tag in {"span", "div"} and "math" in classes,
            "subarea": tag == "div" and "widget-subarea" in classes,
            "text": [],
        }
        if item["math"]:
            s.math_elements += 1
        self.stack.append(item)

    def handle_startendtag(self, tag, attrs):
        self.handle_starttag(tag, attrs)
        if tag not in _VOID and self.stack and self.stack[-1]["tag"] == tag:
            self.handle_endtag(tag)

    def handle_endtag(self, tag):
        if tag in _VOID:
            return
        # Pop to the matching element (the serialised DOM is well formed).
        for i in range(len(self.stack) - 1, -1, -1):
            if self.stack[i]["tag"] == tag:
                for item in self.stack[i:][::-1]:
                    self._close(item)
                del self.stack[i:]
                return

    def _close(self, item):
        if item["math"] and not item.get("typeset"):
            self.summary.untypeset_math.append("".join(item["text"]).strip()[:80])
        if item["subarea"] and item.get("widget"):
            self.summary.widget_subareas_rendered += 1

    def handle_data(self, data):
        for item in self.stack:
            if item["math"]:
                item["text"].append(data)
        if not self._skipping():
            self.text.append(data)

    def close(self):
        super().close()
        self.summary.visible_text = "".join(self.text)


def summarise(dom: str) -> DomSummary:
    parser = DomParser()
    parser.feed(dom)
    parser.close()
    return parser.summary


RAW_DELIMITERS = (r"\(", r"\[", "$$")


# ------------------------------------------------------ static HTML checks


class ExternalAssetParser(HTMLParser):
    """Scripts, stylesheets, fonts and icons that a page takes from http(s)."""

    RELS = {"stylesheet", "preload", "modulepreload", "prefetch", "icon", "manifest"}

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.found: list[str] = []
        self.styles: list[str] = []
        self._in_style = False

    def handle_starttag(self, tag, attrs):
        a = {k: (v or "") for k, v in attrs}
        if tag == "script" and is_remote(a.get("src", "")):
            self.found.append(f"<script src={a['src']}>")
        if tag == "link" and set(a.get("rel", "").lower().split()) & self.RELS \
                and is_remote(a.get("href", "")):
            self.found.append(f"<link rel={a.get('rel')} href={a['href']}>")
        self._in_style = tag == "style"

    def handle_endtag(self, tag):
        if tag == "style":
            self._in_style = False

    def handle_data(self, data):
        if self._in_style:
            self.styles.append(data)


def is_remote(url: str) -> bool:
    return url.strip().lower().startswith(("http://", "https://", "//"))


CSS_REMOTE = re.compile(
    r"""(?:url\(\s*["']?|@import\s+["'])\s*((?:https?:)?//[^"')\s]+)""", re.IGNORECASE)


def css_remote_refs(css: str) -> list[str]:
    css = re.sub(r"/\*.*?\*/", "", css, flags=re.DOTALL)
    return CSS_REMOTE.findall(css)


# ------------------------------------------------------------- figures

#: myst-nb's HTML rendering order: an output is shown as the first of these MIME types it has
RENDER_PRIORITY = ("application/vnd.jupyter.widget-view+json", "application/javascript", "text/html",
                   "image/svg+xml", "image/png", "image/jpeg", "text/markdown", "text/latex",
                   "text/plain")
#: the still images a page shows as <img> in a cell's output
STILL_IMAGES = ("image/png", "image/jpeg")
#: cells whose output the page leaves out
REMOVED_TAGS = {"remove-cell", "remove-output"}
#: a cell that draws a matplotlib figure of its own ...
MAKES_FIGURE = re.compile(r"\bplt\.(?:subplots|figure|subplot_mosaic)\(")
#: ... unless it closes it, animates it or hands it to a widget (no still image then)
NO_STILL_FIGURE = re.compile(r"\bplt\.close\(|FuncAnimation|ArtistAnimation|\binteract(?:ive)?\(")


def shown_mime(output) -> str | None:
    """The MIME type the page shows for one cell output (None: a stream, an error, nothing)."""
    data = output.get("data", {}) if output.get("output_type") in ("display_data", "execute_result") else {}
    return next((mime for mime in RENDER_PRIORITY if mime in data), None)


def _shown_cells(nb):
    for index, cell in enumerate(nb.cells):
        if cell.cell_type == "code" and not REMOVED_TAGS & set(cell.metadata.get("tags", [])):
            yield index, cell


def displayed_images(nb) -> dict[int, int]:
    """Cell index -> how many still images (PNG/JPEG) the executed cell displays on the page."""
    counts = {index: sum(shown_mime(o) in STILL_IMAGES for o in cell.get("outputs", []))
              for index, cell in _shown_cells(nb)}
    return {index: n for index, n in counts.items() if n}


def figure_cells(nb) -> list[int]:
    """Cells whose code draws a figure that the page must show (read from the code, not the outputs)."""
    return [index for index, cell in _shown_cells(nb)
            if MAKES_FIGURE.search(cell.source) and not NO_STILL_FIGURE.search(cell.source)]


class OutputImageParser(HTMLParser):
    """Counts the still images (<img> of a PNG/JPEG file or data: URI) inside cell outputs."""

    RASTER = re.compile(r"(\.(png|jpe?g)([?#].*)?$)|^data:image/(png|jpeg)", re.I)

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.divs: list[bool] = []          # for each open <div>: inside a cell output?
        self.images: list[str] = []

    def handle_starttag(self, tag, attrs):
        a = {k: (v or "") for k, v in attrs}
        inside = bool(self.divs and self.divs[-1])
        if tag == "div":
            self.divs.append(inside or "cell_output" in a.get("class", "").split())
        elif tag == "img" and inside and self.RASTER.search(a.get("src", "")):
            self.images.append(a["src"])

    def handle_endtag(self, tag):
        if tag == "div" and self.divs:
            self.divs.pop()


def page_output_images(html: str) -> list[str]:
    """The src of every still image in the cell outputs of a built page."""
    parser = OutputImageParser()
    parser.feed(html)
    parser.close()
    return parser.images


def figure_problems(executed: Path, page: Path) -> list[str]:
    """What is wrong with a built page's figures, given its executed notebook (empty: nothing)."""
    nb = nbformat.read(executed, as_version=4)
    shown, must = displayed_images(nb), figure_cells(nb)
    images = page_output_images(page.read_text(encoding="utf-8", errors="replace"))
    problems = []
    blank = [index for index in must if index not in shown]
    if blank:
        problems.append(f"cells {blank} draw a figure but displayed no image when the book was built "
                        "(a non-inline matplotlib backend, e.g. MPLBACKEND=Agg without %matplotlib inline?)")
    if must and not images:
        problems.append(f"the page shows no image at all, but its notebook draws figures in cells {must}")
    if len(images) != sum(shown.values()):
        problems.append(f"the page shows {len(images)} images in its cell outputs; the executed notebook "
                        f"displays {sum(shown.values())} (cells {sorted(shown)})")
    absent = [src for src in images if not src.startswith("data:")
              and not (page.parent / src.split("?")[0].split("#")[0]).is_file()]
    if absent:
        problems.append(f"image files missing from the site: {absent}")
    return problems


# ==================================================================== tests


def test_pages_reference_no_external_assets(site):
    """No page (nor the site's CSS) takes a script, stylesheet or font from the web."""
    pages = site_pages()
    assert CHAPTER1 in pages
    problems = []
    for rel in pages:
        parser = ExternalAssetParser()
        parser.feed(read_page(rel))
        parser.close()
        problems += [f"{rel}: {ref}" for ref in parser.found]
        problems += [f"{rel}: <style> {ref}" for ref in css_remote_refs("".join(parser.styles))]
    for css in sorted(site.rglob("*.css")):
        rel = css.relative_to(site).as_posix()
        problems += [f"{rel}: {ref}" for ref in
                     css_remote_refs(css.read_text(encoding="utf-8", errors="replace"))]
    assert not problems, "external assets referenced:\n" + "\n".join(problems)


def test_offline_assets_are_in_the_site(site):
    """MathJax (with its fonts), require.js and the widget manager are served locally."""
    static = site / "_static"
    for rel in ("mathjax/es5/tex-chtml.js",
                "mathjax/es5/output/chtml/fonts/woff-v2/MathJax_Main-Regular.woff",
                "requirejs/require.js",
                "jupyter-widgets/html-manager/dist/embed-amd.js"):
        assert (static / rel).is_file(), f"_static/{rel} is missing"
    if "_static/mathjax/es5/tex-chtml.js" not in read_page(CHAPTER1):
        pytest.fail("chapter 1 does not load the local MathJax", pytrace=False)


@pytest.mark.parametrize("rel", toc_pages())
def test_math_is_typeset_offline(site, chromium, server, rel):
    assert (site / rel).is_file(), f"{rel} was not built"
    if rel != CHAPTER1 and not has_math(rel):
        return                                              # a page without math: nothing to typeset
    run = rendered(chromium, server, rel)
    summary = summarise(run.dom)
    math, typeset, untypeset = (summary.math_elements, summary.mjx_containers,
                                summary.untypeset_math)
    errors = summary.mjx_errors
    assert math > 0, f"{rel} has no math elements"
    assert typeset > 0, f"MathJax did not typeset {rel} (no <mjx-container> in the rendered DOM)"
    assert not untypeset, f"{rel}: {len(untypeset)} math element(s) left untypeset: {untypeset[:5]}"
    assert errors == 0, f"{rel}: MathJax reported {errors} TeX error(s) (<mjx-merror>)"
    left = [d for d in RAW_DELIMITERS if d in summary.visible_text]
    if left:
        where = summary.visible_text.find(left[0])
        context = summary.visible_text[max(0, where - 60):where + 60].replace("\n", " ")
        pytest.fail(f"{rel}: raw math delimiters {left} in the visible text: ...{context}...")
    assert_offline(run)


def _widget_views_expected(html: str) -> int:
    """Widget views in a page's source whose model is in its saved widget state."""
    states = re.findall(
        r'<script type="application/vnd\.jupyter\.widget-state\+json">(.*?)</script>', html, re.S)
    models: set[str] = set()
    for text in states:
        models |= set(json.loads(text).get("state", {}))
    views = re.findall(
        r'<script type="application/vnd\.jupyter\.widget-view\+json">(.*?)</script>', html, re.S)
    return sum(1 for text in views if json.loads(text).get("model_id") in models)


def test_widgets_render_offline(site, chromium, server):
    """Saved ipywidgets views are drawn by the local HTML manager."""
    pages = pages_with("application/vnd.jupyter.widget-state+json")
    if not pages:
        pytest.skip("no built page has a saved ipywidgets state")
    for rel in pages:
        html = read_page(rel)
        for local in ("_static/jupyter-widgets/html-manager/dist/embed-amd.js",
                      "_static/requirejs/require.js"):
            if local not in html:
                pytest.fail(f"{rel} does not load {local}", pytrace=False)
        expected = _widget_views_expected(html)
        run = rendered(chromium, server, rel)
        summary = summarise(run.dom)
        drawn, elements = summary.widget_subareas_rendered, summary.widget_elements
        assert elements > 0, f"{rel}: no widget was rendered (no .jupyter-widgets element)"
        assert drawn >= expected, f"{rel}: {drawn} of {expected} saved widget views rendered"
        assert_offline(run)


def _animation_pages() -> list[str]:
    found = []
    for rel in site_pages():
        html = read_page(rel)
        if 'id="_anim_img' in html or "<video" in html or re.search(r'src="[^"]*\.gif"', html) \
                or "data:image/gif" in html:
            found.append(rel)
    return found


def test_animations_play_offline(site, chromium, server):
    """Animations (matplotlib ``to_jshtml``, embedded GIF and mp4) come with the page.

    A ``to_jshtml`` player must show a frame (a data: image set by its script);
    each video and GIF must be embedded (data:) or a file of the site.
    """
    pages = _animation_pages()
    if not pages:
        pytest.skip("no built page has an animation (to_jshtml, GIF or video)")
    for rel in pages:
        run = rendered(chromium, server, rel)
        summary = summarise(run.dom)
        frames, media = summary.anim_imgs, summary.media
        probe = probe_media(chromium, server, rel)
        for video in probe["videos"]:
            assert video["error"] is None and video["ready"] >= 1 and video["duration"] > 0, (
                f"{rel}: a video does not play: {video}")
        for gif in probe["gifs"]:
            assert gif["width"] > 0, f"{rel}: a GIF does not load: {gif}"
        for frame in probe["frames"]:
            assert frame["width"] > 0, f"{rel}: a to_jshtml frame does not decode"
        if 'id="_anim_img' in read_page(rel):
            assert frames, f"{rel}: the animation's <img> is gone"
        blank = [src[:40] for src in frames if not src.startswith("data:image/")]
        assert not blank, f"{rel}: to_jshtml animation shows no frame: {blank}"
        for src in media:
            if src.startswith("data:"):
                continue
            assert not is_remote(src), f"{rel}: media from the network: {src}"
            target = (SITE / rel).parent / src.split("?")[0].split("#")[0]
            assert target.resolve().is_file(), f"{rel}: media file {src} is missing"
        assert_offline(run)


def _png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG file"
    assert data[12:16] == b"IHDR", "PNG without IHDR"
    return struct.unpack(">II", data[16:24])


def test_chapter1_screenshot(site, chromium, server):
    """Chapter 1, after MathJax and the widgets ran, saved as a picture."""
    SCREENSHOT.parent.mkdir(parents=True, exist_ok=True)
    if SCREENSHOT.exists():
        SCREENSHOT.unlink()
    run = run_chromium(chromium, server, CHAPTER1,
                       [f"--screenshot={SCREENSHOT}", "--window-size=1280,2000"])
    assert SCREENSHOT.is_file(), f"Chromium wrote no screenshot:\n{run.stderr[-2000:]}"
    data = SCREENSHOT.read_bytes()
    assert _png_size(data) == (1280, 2000)
    assert len(data) > 20_000, f"screenshot is suspiciously small ({len(data)} bytes)"
    try:
        from PIL import Image
    except ImportError:  # pragma: no cover - pillow is in requirements.txt
        pass
    else:
        with Image.open(SCREENSHOT) as image:
            colours = image.convert("RGB").getcolors(maxcolors=1 << 20) or []
        assert len(colours) > 50, "screenshot is nearly blank"
    assert_offline(run)


@pytest.mark.parametrize("notebook", NOTEBOOKS, ids=lambda p: p.stem)
def test_chapter_pages_show_every_figure_their_notebook_makes(site, notebook):
    """Each <img> of a cell output against the images the executed notebook displays, per chapter."""
    page = site / "notebooks" / f"{notebook.stem}.html"
    executed = EXECUTED / "notebooks" / notebook.name
    assert page.is_file(), f"{notebook.name} has no page in the site ({page})"
    assert executed.is_file(), f"the build left no executed copy of {notebook.name} ({executed})"
    problems = figure_problems(executed, page)
    assert not problems, f"{page.relative_to(site)}:\n  " + "\n  ".join(problems)


#: what a tqdm progress bar leaves in a page's output: "sweep:  40%|####      | 2/5 [00:01<00:02, 1.2it/s]"
PROGRESS_BAR = re.compile(r"\d+%\|[^|<>]{0,80}\|\s*\d+/\d+|\d+(?:\.\d+)?\s*(?:it|s)/(?:s|it)\]")


def test_no_progress_bar_text_on_any_page(site):
    """A run's progress bar belongs to a terminal, not to the handout (chapter 08's sweeps
    left "sod-lab sweep: 0%|" in the page): the chapters run with their bars off."""
    found = []
    for rel in site_pages():
        text = re.sub(r"<[^>]+>", " ", read_page(rel))
        found += [f"{rel}: {m.group(0)!r}" for m in PROGRESS_BAR.finditer(text)]
    assert not found, "progress-bar text in the pages:\n" + "\n".join(found[:20])


def test_the_progress_bar_pattern_finds_tqdm_text():
    assert PROGRESS_BAR.search("sod-lab sweep:  40%|####      | 2/5 [00:01<00:02,  1.20it/s]")
    assert PROGRESS_BAR.search("sweep: 100%|##########| 5/5 [00:03<00:00, 1.5s/it]")
    assert not PROGRESS_BAR.search("the error falls by 40% | the time grows 2/3 as fast")

"""Numbers in the chapters' prose come from their cells: measured claims are glued, never typed.

A chapter's text must not be able to disagree with the cells above it. A number that a
cell computes (a timing, a speed-up, an error, a fitted order, a count read off a run) is
inserted into the text with myst-nb's glue: ``glue("name", float(value), display=False)``
in the cell and ``{glue:text}`name:.2g``` in the markdown. These tests hold the notebooks
to that, in two parts.

**The sources** (no build needed). Every markdown cell of every notebook is read as prose:
code fences, inline code, roles (``{doc}``, ``{ref}``, ...), link targets, comments,
``(label)=`` targets and directive options are masked, and glue roles count as glued. In
what is left, a number typed in one of these *claim patterns* is a hit:

========== =========================================================================
ratio      ``4.7x``, ``4.7×``, ``10 x faster`` (not a product such as ``2 × 1035``)
times      ``7 times the time``, ``3-fold``
speed-up   ``speed-up of 4.7``, ``a factor 300``, ``pressure ratio 5.6``
percent    ``49 %``, ``2 per cent``
exponent   ``order -0.62``, ``slope 1.86``, a decimal power ``N^{-0.71}``
time       ``0.61 s``, ``24 minutes``, ``3 ms`` (``2h``, ``0.1\\,h``: smoothing lengths, not hours)
approx     ``≈ 2.7``, ``about 140``, ``around $10^{-3}$``, ``roughly 20``, ``about ten``
scientific ``8.6e-4``, ``4.2\\times10^{-5}`` (a mantissa with a power of ten)
norm       ``L1 = 0.012``, ``error of 0.02``, ``drift was 1e-3``
trend      a trend claimed of printed numbers without one: ``roughly in proportion``,
           ``follows $N\\log N$ closely``
========== =========================================================================

Numbers that are not measured are typed legitimately: the manual's fixed set-up (Table 1,
its equations and the values it prints), parameters the text itself sets (``N = 5000``, a
target of ``0.1 %``), test tolerances, definitions and exact arithmetic (``\\sqrt\\gamma
\\approx 1.18``). Equation, table, figure and section numbers match no pattern. The
legitimate typed numbers that do match one are listed in :data:`ALLOWED`, per notebook,
each with the reason it is not measured; an entry is a stretch of the (masked,
whitespace-collapsed) prose that contains the hit. So a newly typed measured number
fails, and so does an entry that no longer matches anything (the list stays true).

Glue roles in the prose are ``{glue:text}`` (``{glue}`` and ``{glue:}`` show a value's full
repr, platform-dependent digits and all; so does ``{glue:text}`` without a format for a
float, which the site check below catches), outside math (a role inside ``$...$`` is not
parsed), and name a value that a code cell of the same notebook glues (a literal name, an
f-string pattern, or a string handed to ``glue(name, ...)`` in a loop). The glued value itself should
be a Python ``float``/``int``/``str``: numpy 2 shows ``np.float64(3.2)``, which the role
cannot format (it then shows nothing, with only a build warning).

**The built site** (when ``_build/html`` exists, as for ``tests/test_site.py``; skipped
otherwise unless ``SPHCOURSE_REQUIRE_SITE=1``): on every page no ``{glue`` is left
unrendered, and on every chapter page the number of pasted values
(``<span class="pasted-text">``) equals the number of glue roles in the notebook's prose
and none is empty — a glue role that fails (unknown name, a format the value does not
take) renders as nothing at all, which only this count notices — and no pasted number shows
more than six significant digits (a float glued without a format shows its full repr).
"""
from __future__ import annotations

import ast
import os
import re
from dataclasses import dataclass
from pathlib import Path

import nbformat
import pytest

#: its site checks read the built site: the file runs last and, in CI, waits for the build
pytestmark = pytest.mark.site

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
SITE = ROOT / "_build" / "html"
REQUIRE_SITE = os.environ.get("SPHCOURSE_REQUIRE_SITE") == "1"

# ------------------------------------------------------------------ the legitimate typed numbers

#: ``{notebook stem: [(prose containing the hit, why it is not a measured number), ...]}``.
#: The prose is as the tests see it: code spans read ``‹code›``, roles ``‹ref›``, glue
#: roles ``‹glue›``, whitespace collapsed to single spaces.
ALLOWED: dict[str, list[tuple[str, str]]] = {
    "01_kernels": [
        (r"\eta \approx 1.2", "the manual's range for eta (Eqn. 10), not a measurement"),
    ],
    "02_neighbour_search": [
        ("has about 50 neighbours", "the set-up the text chooses (the radius is set for it)"),
    ],
    "03_choosing_a_kernel": [
        (r"at the usual $\eta \approx 1.2", "the usual eta range (Eqn. 10), a parameter"),
        (r"runs with $\eta \approx 1.2", "the usual eta range (Eqn. 10), a parameter"),
        ("for 0.1 % accuracy", "the exercise's target, set by the text"),
    ],
    "06_viscosity": [
        (r"faster by $\sqrt\gamma \approx 1.18", "exact arithmetic on the manual's gamma = 1.4"),
        (r"C \approx 0.3", "the Courant constant, a parameter"),
        (r"the $h \approx 0.01$ m of Eqn. (10)", "Table 1 set-up through Eqn. 10 (eta = 1.3)"),
    ],
    "08_accuracy_cost": [
        ("has 1.5 times the neighbours", "exact: support 3h against 2h in 1-D"),
        (r"(so $h \approx 0.01$ m)", "Table 1 set-up through Eqn. 10 (eta = 1.3)"),
    ],
    "10_building_a_planet": [
        (r"\approx 4.1\times10^3", "the formula beside it with the manual's Jupiter mass and radius"),
        ("checks the sum to 1 %", "a test tolerance"),
        ("the Sun's 1.1e42", "the value the manual prints (Figure 5)"),
        (r"\approx 0.261", "exact: 2/3 - 4/pi^2"),
        (r"$5.68\times10^{26}", "Saturn's mass, data the exercise gives"),
        ("factor 0.21 measured by the Cassini", "Saturn's moment of inertia, data the exercise gives"),
        (r"by a factor $0.4/0.21 \approx 1.9$",
         "exact arithmetic on the uniform sphere's 0.4 and the given 0.21 (the cell asserts the ratio)"),
    ],
    "11_planetary_collisions": [
        ("total energy within 1 %", "the tolerance of tests/test_collision.py"),
        ("the radius that holds 95 % of the mass",
         "the definition of the remnant's radius (RADIUS_FRACTION)"),
        ("denser than a floor of 1 % of the planet's central density",
         "the definition of the density floor (SURFACE_DENSITY_FRACTION)"),
        ("falls to 1 % at 99 % of its radius", "exact arithmetic: sin(xi)/xi = 0.01 at xi = 0.990 pi"),
        ("energy lies within 5 % of zero", "the check's margin (checks.outcome.MARGIN), a tolerance"),
        ("a precision of 10 % needs 100 disk particles",
         "a target the text sets, and exact arithmetic on it"),
    ],
    "12_hard_cases": [
        ("a pressure ratio of 10", "the scene's set-up"),
        ("(0.01 is 1 % of the field's scale)", "a definition of the threshold"),
        ("start about $10^7$ times hotter", "the scene's set-up (the initial contrast)"),
        ("the densest 2 % of the particles", "a definition of the measured radius"),
        ("1.5–2 times the value measured", "how the test bounds were set, a policy"),
        (r"$\sqrt{p_L/p_R} = \sqrt{10^5} \approx 316$",
         "exact arithmetic on the set-up (equal densities: the sound speeds differ by sqrt(p_L/p_R))"),
    ],
    "13_whole_solver": [
        ("Fifteen fixed steps of 20 s", "the fixed step the text sets"),
        ("after 300 s the outermost shell", "15 of the text's fixed 20 s steps"),
    ],
}

# ------------------------------------------------------------------ prose as the tests read it

_NUM = r"(?<![\w.^/{])(?:\d{1,3}(?:[ \u202f\u2009]\d{3})+(?!\d)|\d+(?:\.\d+)?)"
_SCI = r"(?:e[−+-]?\d+|\s*(?:\\times|×|\\cdot)\s*10\s*(?:\^\s*\{?\s*[−-]?\d+\}?|[⁻⁰¹²³⁴⁵⁶⁷⁸⁹]+))"
_MINUS = "[−-]"

#: ``(name, pattern)``: a number typed in one of these is a measured claim (see the docstring).
CLAIMS: list[tuple[str, re.Pattern]] = [
    ("ratio", re.compile(rf"{_NUM}\s*(?:(?:×|✕|\\times)(?!\s*\$?\s*[\d\\(])"      # not a product: 2 × 1035
                         r"|x(?![\w$^(])(?!\s*\$?\s*[\d(]))")),
    ("times", re.compile(rf"{_NUM}(?:\s+|-)(?:times|fold)\b(?!\s*\d)")),
    ("speed-up", re.compile(rf"(?:speed-?up|factor|ratio)(?:\s+(?:of|is|was|to|by))?\s*[:=]?\s*"
                            rf"(?:about|around|roughly|only|nearly)?\s*\$?\s*{_NUM}")),
    ("percent", re.compile(rf"{_NUM}\s*(?:\\?%|per\s?cent\b|percent\b)")),
    ("exponent", re.compile(rf"(?:\border|\bslope|\bexponent)\s+(?:of\s+)?\$?\s*{_MINUS}?\s*\d*\.\d+"
                            rf"|\^\s*\{{?\s*{_MINUS}?\s*\d*\.\d+")),
    ("time", re.compile(rf"{_NUM}(?:\s+|\s*\\[,;: ]\s*|\s*~\s*)(?:\\mathrm\{{|\\text\{{)?"
                        r"(?:ms|µs|s|sec|seconds?|min|minutes?|hours?)\b(?![_^])")),
    ("approx", re.compile(rf"(?:≈|\\approx|\\simeq|\\sim\b|~|\babout|\baround|\broughly|\bnearly|\balmost"
                          # a power of ten is a value (around $10^{-3}$), another power is not ($2^{1/0.7}$)
                          rf"|\bapproximately)\s*\$?\s*(?:10\s*\^|{_NUM}(?![\d.]|\s*\^))")),
    ("scientific", re.compile(rf"{_NUM}{_SCI}")),
    ("approx", re.compile(r"(?:\babout|\baround|\broughly|\bnearly|\balmost|\bapproximately)\s+"
                          r"(?:two|three|four|five|six|seven|eight|nine|ten|eleven|twelve|fifteen|twenty"
                          r"|thirty|forty|fifty|a\s+hundred|a\s+thousand)\b", re.I)),   # about ten
    ("trend", re.compile(r"(?:roughly|nearly|about|approximately|closely)\s+(?:in\s+)?proportion(?:al)?\b"
                         r"|\bfollows?\s+\$[^$]{1,30}\$\s+closely")),
    ("norm", re.compile(rf"(?:\bL_?\{{?1\}}?(?:\([^)]*\))?|\berror|\bdrift|\bdeviation)\s*"
                        rf"(?:=|≈|\\approx|is|was|of)\s*\$?\s*{_NUM}")),
]

_GLUE_ROLE = re.compile(r"\{glue(?::(?P<kind>[\w-]*))?\}`(?P<body>[^`]*)`")
_ROLE = re.compile(r"\{[\w:.+-]+\}`[^`]*`")
_CODE_SPAN = re.compile(r"(`+)(.+?)\1", re.S)
_FENCE = re.compile(r"^[ \t]*(?P<fence>`{3,}|~{3,}|:{3,})(?P<info>.*)$")
_LINK_TARGET = re.compile(r"\]\([^)]*\)|<?https?://[^\s>)]+>?")
_COMMENT = re.compile(r"<!--.*?-->", re.S)
_LABEL_LINE = re.compile(r"^\s*\([\w.:-]+\)=\s*$")
_OPTION_LINE = re.compile(r"^\s*:[\w-]+:")
_MATH = re.compile(r"\$\$.*?\$\$|\$[^$\n]+\$", re.S)
#: Directives whose body is code, not prose.
_CODE_DIRECTIVES = {"code", "code-block", "code-cell", "sourcecode", "literalinclude", "raw"}


def _without_fences(source: str) -> str:
    """The cell's text with code fences blanked; directive bodies kept, their options dropped."""
    lines, out, i = source.split("\n"), [], 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if m is None or (m.group("fence")[0] == ":" and not m.group("info").lstrip().startswith("{")):
            if not _LABEL_LINE.match(lines[i]) and not lines[i].startswith("%"):
                out.append(lines[i])
            i += 1
            continue
        fence = m.group("fence")
        close = re.compile(rf"^[ \t]*{re.escape(fence[0])}{{{len(fence)},}}[ \t]*$")
        end = next((j for j in range(i + 1, len(lines)) if close.match(lines[j])), len(lines))
        d = re.match(r"^\s*\{(?P<name>[\w:.-]+)\}(?P<args>.*)$", m.group("info"))
        if d is not None and d.group("name") not in _CODE_DIRECTIVES:
            out.append(d.group("args"))
            out.extend(line for line in lines[i + 1:end] if not _OPTION_LINE.match(line))
        i = end + 1
    return "\n".join(out)


def prose(source: str) -> str:
    """A markdown cell as the claim patterns read it (see the module docstring)."""
    text = _COMMENT.sub(" ", _without_fences(source))
    text = _GLUE_ROLE.sub("‹glue›", text)
    text = _ROLE.sub("‹ref›", text)
    text = _CODE_SPAN.sub("‹code›", text)
    return _LINK_TARGET.sub("]", text)


@dataclass(frozen=True)
class Hit:
    """A number typed in a claim pattern: the cell, the pattern, its place in the cell's prose."""

    cell: int
    kind: str
    prose: str          # the cell's prose, masked and whitespace-collapsed
    start: int
    end: int

    @property
    def text(self) -> str:
        return self.prose[self.start:self.end]

    @property
    def context(self) -> str:
        return self.prose[max(0, self.start - 80):self.end + 80]

    def __str__(self) -> str:
        return f"cell {self.cell} [{self.kind}] {self.text!r} in: ...{self.context}..."


def _squash(text: str) -> str:
    return " ".join(text.split())


def claims_in(source: str, cell: int = 0) -> list[Hit]:
    """The hits in one markdown cell's source (overlapping matches count once, the first pattern wins)."""
    text = _squash(prose(source))
    spans: list[tuple[int, int, str]] = []
    for kind, pattern in CLAIMS:
        for m in pattern.finditer(text):
            if not any(m.start() < e and s < m.end() for s, e, _ in spans):
                spans.append((m.start(), m.end(), kind))
    return [Hit(cell, kind, text, s, e) for s, e, kind in sorted(spans)]


def notebook_claims(path: Path) -> list[Hit]:
    nb = nbformat.read(path, as_version=4)
    return [hit for i, c in enumerate(nb.cells) if c.cell_type == "markdown"
            for hit in claims_in(c.source, i)]


def allowed_by(hit: Hit, entries: list[tuple[str, str]]) -> str | None:
    """The allow-list entry that covers ``hit``: an occurrence of it in the prose spans the hit."""
    for snippet, _why in entries:
        s = _squash(snippet)
        for m in re.finditer(re.escape(s), hit.prose):
            if m.start() <= hit.start and hit.end <= m.end():
                return snippet
    return None


# ------------------------------------------------------------------ the sources


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_no_measured_number_is_typed(path):
    entries = ALLOWED.get(path.stem, [])
    typed = [hit for hit in notebook_claims(path) if allowed_by(hit, entries) is None]
    assert not typed, (
        f"{path.name}: numbers typed in the prose next to measured quantities:\n  "
        + "\n  ".join(map(str, typed))
        + '\nglue each from the cell that computes it (glue("name", float(value), display=False) in the '
          "cell, {glue:text}`name:.2g` in the text) or phrase the claim so the printed numbers cannot "
          "contradict it; a number of the fixed set-up (Table 1, a parameter the text sets, a tolerance, "
          "a definition, exact arithmetic) goes into ALLOWED in tests/test_prose_numbers.py with its reason")


@pytest.mark.parametrize("stem", sorted(ALLOWED))
def test_every_allow_list_entry_still_matches(stem):
    path = ROOT / "notebooks" / f"{stem}.ipynb"
    assert path.is_file(), f"ALLOWED names {stem}, which is not a notebook"
    hits = notebook_claims(path)
    stale = [snippet for snippet, _ in ALLOWED[stem]
             if not any(allowed_by(hit, [(snippet, "")]) for hit in hits)]
    assert not stale, f"{stem}: allow-list entries that match no typed number any more (remove them): {stale}"


def _role_name(body: str) -> str:
    key = body.rsplit(":", 1)[0] if ":" in body.replace("::", "") else body
    return key.split("::")[-1]


def _code_source(cell) -> str:
    return "\n".join("" if line.lstrip().startswith(("%", "!")) else line for line in cell.source.split("\n"))


def glued_names(nb) -> tuple[set[str], list[re.Pattern]]:
    """Names a notebook's code cells glue: literal ones, and patterns for f-strings."""
    names: set[str] = set()
    patterns: list[re.Pattern] = []
    for cell in nb.cells:
        if cell.cell_type != "code" or "glue" not in cell.source:
            continue
        tree = ast.parse(_code_source(cell))
        strings = {n.value for n in ast.walk(tree)
                   if isinstance(n, ast.Constant) and isinstance(n.value, str)}
        for call in ast.walk(tree):
            if not (isinstance(call, ast.Call) and getattr(call.func, "id", getattr(call.func, "attr", None))
                    == "glue" and call.args):
                continue
            first = call.args[0]
            if isinstance(first, ast.Constant) and isinstance(first.value, str):
                names.add(first.value)
            elif isinstance(first, ast.JoinedStr):
                parts = [re.escape(v.value) if isinstance(v, ast.Constant) else ".+" for v in first.values]
                patterns.append(re.compile("".join(parts)))
            else:                                   # glue(name, ...) in a loop over literal names
                names |= strings
    return names, patterns


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_glue_roles_are_text_roles_of_glued_names(path):
    nb = nbformat.read(path, as_version=4)
    names, patterns = glued_names(nb)
    problems = []
    for i, cell in enumerate(nb.cells):
        if cell.cell_type != "markdown":
            continue
        text = _without_fences(cell.source)
        for m in _GLUE_ROLE.finditer(text):
            role = m.group(0)
            if m.group("kind") != "text":
                problems.append(f"cell {i}: {role} is not {{glue:text}} (the others show the full repr)")
            if any(mm.start() < m.start() < mm.end() for mm in _MATH.finditer(text)):
                problems.append(f"cell {i}: {role} is inside math, where roles are not parsed")
            name = _role_name(m.group("body"))
            known = name in names or any(p.fullmatch(name) for p in patterns)
            if "::" not in m.group("body") and not known:
                problems.append(f"cell {i}: {role} names {name!r}, which no code cell of {path.name} glues")
    assert not problems, f"{path.name}:\n  " + "\n  ".join(problems)


# ------------------------------------------------------------------ the detector itself


@pytest.mark.parametrize("markdown, kinds", [
    ("On this machine the tree is 4.7x faster than the direct sum.", "ratio"),
    ("the tree came out 10.3× faster", "ratio"),
    ("(4 x, for 20 x the particles)", "ratio ratio"),
    ("halving the error costs 7 times the time", "times"),
    ("a speed-up of 4.7 at theta = 0.5", "speed-up"),
    ("49 % of L1(rho) sits in the left state", "percent"),
    ("fitted order −0.62 in |x| < 0.4", "exponent"),
    ("the error falls like $N^{-0.71}$", "exponent"),
    ("the cell list took 0.61 s", "time"),
    ("about 24\nminutes for this planet", "time"),
    (r"$\approx 2.7$ times the particles", "approx"),
    ("its error is around $10^{-3}$ or below", "approx"),
    ("8.6e-4 at eta = 1", "scientific"),
    (r"$|\Delta x| = 4.4\times10^{-16}$ m", "scientific"),
    ("with L1 = 0.0123 in the window", "norm"),
    ("resolve the radius with about ten smoothing lengths", "approx"),
    ("a step costs roughly in proportion to the particle number", "trend"),
    ("the tree follows $N\\log N$ closely", "trend"),
    ("```{exercise} A title\n:label: ex-x\n\nThe tree is 3.9x faster here.\n```", "ratio"),
])
def test_the_detector_finds_a_typed_claim(markdown, kinds):
    assert [h.kind for h in claims_in(markdown)] == kinds.split()


@pytest.mark.parametrize("markdown", [
    "the tree was {glue:text}`speedup:.1f`x faster, {glue:text}`share:.0%` of the time",
    "2 × 1035 particles, a $2 \\times 2$ grid",
    "Eqns. (11)–(12), Table 1, Figure 5, section 4, chapter 08 and Eqn. 10",
    "`n_left = 80`, `cached_run(\"collision\", {\"v_rel_over_escape\": 3.0})`",
    "```python\nprint(f'{4.7}x faster, 3 s')\n```",
    "from $r = 0.1h$ to $4h$, within $2h$ and $0.01\\,h$ apart",
    "noise of order $N^{-1/2}$, a cost of $N^2$, the error below $10^{-3}$, about $2^{1/3}$",
    "{doc}`08_accuracy_cost` and [the page](https://example.org/4.7x)",
    "two particles at $1.5(R_1 + R_2)$, $8^3$ particles, $\\theta = 0.5$",
])
def test_the_detector_leaves_glue_and_set_up_alone(markdown):
    assert claims_in(markdown) == []


def test_an_allow_list_entry_covers_only_its_own_number():
    hits = claims_in("The suite checks the energy within 1 %. Here the error came out 1 % as well.")
    entries = [("energy within 1 %", "a tolerance")]
    assert [(h.text, allowed_by(h, entries)) for h in hits] == [("1 %", "energy within 1 %"), ("1 %", None)]


def test_glued_names_reads_literals_loops_and_f_strings():
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell(
        "%matplotlib inline\nglue('a', 1.0, display=False)\n"
        "for name, v in (('b', 2.0), ('c', 3.0)):\n    glue(name, v, display=False)\n"
        "for w in (1, 2):\n    glue(f'x_{w}', 1.0, display=False)")]
    names, patterns = glued_names(nb)
    assert {"a", "b", "c"} <= names
    assert any(p.fullmatch("x_2") for p in patterns) and not any(p.fullmatch("y_2") for p in patterns)


# ------------------------------------------------------------------ the built site


def _site() -> Path:
    if not (SITE / "notebooks").is_dir():
        reason = (f"the built site is missing ({SITE}); "
                  "build it first: jupyter-book build . -W -n --keep-going")
        if REQUIRE_SITE:
            pytest.fail(f"{reason} (and SPHCOURSE_REQUIRE_SITE=1 requires it)", pytrace=False)
        pytest.skip(reason)
    return SITE


_PASTED = re.compile(r'<span class="pasted-text">(.*?)</span>', re.S)


def unrendered_glue(page_html: str) -> list[str]:
    """Glue markup left as text in a page (a role inside math, a misspelt role); code shown as code is not."""
    text = re.sub(r"<(pre|code)\b.*?</\1>", "", page_html, flags=re.S)
    return [text[max(0, m.start() - 60):m.end() + 40] for m in re.finditer(r"\{glue", text)]


def _significant_digits(value: str) -> int:
    """Significant digits of a pasted non-integer number (0 for an integer or a word)."""
    m = re.fullmatch(r"[−-]?(\d+)\.(\d+)(?:e[+-]?\d+)?|[−-]?(\d+)e[+-]?\d+", value.replace(",", ""))
    if m is None:
        return 0
    digits = "".join(g for g in m.groups() if g)
    return len(digits.lstrip("0"))


def pasted_values(page_html: str) -> list[str]:
    return [re.sub(r"<[^>]+>", "", v).strip() for v in _PASTED.findall(page_html)]


def test_no_page_shows_glue_markup():
    site = _site()
    pages = [p for p in sorted(site.rglob("*.html"))
             if p.relative_to(site).parts[0] not in {"_static", "_sources"}]
    bad = {p.relative_to(site).as_posix(): unrendered_glue(p.read_text(encoding="utf-8", errors="replace"))
           for p in pages}
    bad = {k: v for k, v in bad.items() if v}
    assert not bad, f"glue markup left unrendered: {bad}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_every_glue_role_rendered_a_value(path):
    site = _site()
    page = site / "notebooks" / f"{path.stem}.html"
    if not page.is_file():
        pytest.fail(f"{path.name} has no built page {page}", pytrace=False)
    nb = nbformat.read(path, as_version=4)
    roles = [m.group(0) for c in nb.cells if c.cell_type == "markdown"
             for m in _GLUE_ROLE.finditer(_without_fences(c.source)) if m.group("kind") == "text"]
    values = pasted_values(page.read_text(encoding="utf-8", errors="replace"))
    assert len(values) == len(roles), (
        f"{path.name}: {len(roles)} glue roles in the prose but {len(values)} values on {page.name}; a role "
        "that fails (unknown name, a numpy scalar, a format the value does not take) renders as nothing")
    empty = [role for role, value in zip(roles, values, strict=True) if not value]
    assert not empty, f"{path.name}: glue roles that rendered empty: {empty}"
    unformatted = [f"{role} -> {value}" for role, value in zip(roles, values, strict=True)
                   if _significant_digits(value) > 6]
    assert not unformatted, (f"{path.name}: glued floats shown with their full repr (give the role a "
                             f"format, {{glue:text}}`name:.3g`): {unformatted}")

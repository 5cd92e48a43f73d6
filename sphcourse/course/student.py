"""Student versions of the course notebooks: solutions removed, outputs cleared, plain Markdown.

Solutions in the notebooks use sphinx-exercise's *gated* directives, each
marker in a markdown cell of its own::

    ```{solution-start} ex-label
    :class: dropdown
    ```
    (code and markdown cells of the solution)
    ```{solution-end}
    ```

A single-cell ``{solution}`` directive (prose only) is removed too. Each
removed block is replaced by a markdown cell naming the exercise and an
empty code cell for the student's answer, except where the solution follows
a *template* cell (tagged ``student-template`` and ``remove-cell``: the step's
signature and docstring with ``raise NotImplementedError``): there the template,
hidden in the book, is where the student writes, and no placeholder is added.
Later cells must not depend on solution cells: a step's solution is followed by
``use_yours(step, fn)`` (:mod:`sphcourse.course.steps`), which stands in the
library's version while the template is not filled in.

The book's markup means nothing to Jupyter, so the student version rewrites
it into plain Markdown (:func:`to_plain_markdown`): a ``{doc}`` link to another
chapter becomes a Markdown link to that chapter's ``.ipynb`` file (written
next to it), a link to a page of the book its title, ``{ref}`` its target's
text; directives (``{exercise}``, ``{admonition}``, ``{note}``, ``{math}``, ...)
become a bold title followed by their body, and ``(label)=`` targets go.

A value the book inserts from a cell with myst-nb's glue (``{glue:text}`name:.2f```) exists
only once the notebook has run. Given the glue data of an executed copy (:func:`read_glue`:
the ``.glue.json`` myst-nb writes beside each executed notebook, or the executed notebook
itself), the student version shows the value formatted as the book shows it; without it, a
placeholder that names the value (its glue name, underscores as spaces) and says where it
comes from, e.g. "⟨tree speedup 05, computed when you run the notebook⟩".

Data the notebooks read from outside the package (the stored benchmark
results) come through :func:`benchmark_result`, so a notebook runs from any
folder.
"""
from __future__ import annotations

import ast
import copy
import json
import os
import re
import zipfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import nbformat

__all__ = ["strip_solutions", "student_notebook", "to_plain_markdown", "course_links", "CourseLinks",
           "write_student_notebooks", "write_student_zip", "benchmark_result", "benchmark_state",
           "SolutionMarkupError",
           "STUDENT_FOLDER", "TEMPLATE_TAG", "NoNotebooksError", "read_glue", "GlueValues"]

_START = re.compile(r"^\s*(`{3,}|:{3,})\s*\{solution-start\}\s*(\S*)")
_END = re.compile(r"^\s*(`{3,}|:{3,})\s*\{solution-end\}")
_SINGLE = re.compile(r"^\s*(`{3,}|:{3,})\s*\{solution\}\s*(\S*)")

#: Name of the folder inside the zip of all student notebooks.
STUDENT_FOLDER = "sphcourse-student-notebooks"

#: The course folder (the git checkout that holds ``benchmarks/`` next to the package).
_COURSE_ROOT = Path(__file__).resolve().parents[2]


class SolutionMarkupError(ValueError):
    """A notebook's solution markers do not pair up."""


class NoNotebooksError(ValueError, FileNotFoundError):
    """The source of the student notebooks holds no notebook (a usage error: exit code 2)."""


def _kind(cell):
    if cell.cell_type != "markdown":
        return None, None
    src = cell.source
    m = _START.match(src)
    if m:
        return "start", m.group(2)
    if _END.match(src):
        return "end", None
    m = _SINGLE.match(src)
    if m:
        return "single", m.group(2)
    return None, None


_EXERCISE = re.compile(r"^\s*(?:`{3,}|:{3,})\s*\{exercise\}[ \t]*(?P<title>[^\n]*)\n"
                       r"(?P<opts>(?:[ \t]*:[\w-]+:[^\n]*\n)*)", re.M)
_LABEL_OPT = re.compile(r":label:\s*(\S+)")


def _exercise_titles(cells) -> dict[str, str]:
    """``{label: title}`` of the ``{exercise}`` directives in ``cells`` (title "" when untitled)."""
    titles = {}
    for cell in cells:
        if cell.cell_type != "markdown":
            continue
        for m in _EXERCISE.finditer(cell.source):
            label = _LABEL_OPT.search(m.group("opts"))
            if label:
                titles[label.group(1)] = m.group("title").strip()
    return titles


def _placeholder(label, titles):
    title = titles.get(label) if label else None
    if title:
        which = f" to the exercise *{title}*"
    elif label:
        which = f" to the exercise {label}"
    else:
        which = ""
    return [
        nbformat.v4.new_markdown_cell(f"**Your solution**{which}: write it in the cell below."),
        nbformat.v4.new_code_cell("# your solution here\n"),
    ]


#: Tag of a code cell that holds the template of a step (signature, docstring and
#: ``raise NotImplementedError``): hidden in the book (it also carries ``remove-cell``), shown
#: in the student version, where it takes the place of the solution that follows it.
TEMPLATE_TAG = "student-template"


def _is_template(cell) -> bool:
    return cell.cell_type == "code" and TEMPLATE_TAG in cell.get("metadata", {}).get("tags", [])


def _student_cell(cell):
    """A copy of ``cell`` for the student version (a template loses the book's ``remove-cell``)."""
    out = copy.deepcopy(cell)
    if _is_template(out):
        out.metadata["tags"] = [t for t in out.metadata["tags"] if t != "remove-cell"]
    return out


def strip_solutions(nb: nbformat.NotebookNode, name: str = "notebook") -> nbformat.NotebookNode:
    """Return a copy of ``nb`` without solutions and with all outputs cleared.

    ``name`` labels the notebook in error messages. The markdown outside the
    solutions is left as it is (:func:`student_notebook` also rewrites it).

    Raises
    ------
    SolutionMarkupError
        If a ``solution-start`` has no matching ``solution-end`` (or the reverse).
    """
    out = copy.deepcopy(nb)
    titles = _exercise_titles(nb.cells)
    cells = []
    inside = None
    templated = False               # the solution being skipped follows a template cell
    for idx, cell in enumerate(nb.cells):
        kind, label = _kind(cell)
        if inside is not None:
            if kind == "start":
                raise SolutionMarkupError(f"{name}: cell {idx} opens a solution inside solution {inside!r}")
            if kind == "end":
                if not templated:
                    cells.extend(_placeholder(inside, titles))
                inside = None
            continue
        if kind == "start":
            inside = label
            templated = bool(cells) and _is_template(cells[-1])
            continue
        if kind == "end":
            raise SolutionMarkupError(f"{name}: cell {idx} closes a solution that was never opened")
        if kind == "single":
            cells.extend(_placeholder(label, titles))
            continue
        cells.append(_student_cell(cell))
    if inside is not None:
        raise SolutionMarkupError(f"{name}: solution {inside!r} is never closed with solution-end")
    for cell in cells:
        if cell.cell_type == "code":
            cell.outputs = []
            cell.execution_count = None
    out.cells = cells
    out.metadata.pop("widgets", None)
    return out


# ------------------------------------------------------------------ links between pages


def _heading(lines: Iterable[str]) -> str | None:
    for line in lines:
        m = re.match(r"^#\s+(.+?)\s*#*\s*$", line)
        if m:
            return m.group(1)
    return None


def _page_title(path: Path) -> str | None:
    """The first level-1 heading of a notebook or a Markdown page (None if it has none)."""
    try:
        if path.suffix == ".ipynb":
            nb = nbformat.read(path, as_version=4)
            return _heading(line for c in nb.cells if c.cell_type == "markdown"
                            for line in c.source.splitlines())
        return _heading(path.read_text(encoding="utf-8").splitlines())
    except (OSError, ValueError):
        return None


@dataclass
class CourseLinks:
    """What the cross-references of a set of student notebooks point at.

    Attributes
    ----------
    notebooks : set of Path
        The notebooks of the set (resolved paths); a ``{doc}`` link to one of them
        becomes a Markdown link to its file name, since the set is written to one folder.
    labels : dict
        ``{label: (text, notebook path)}`` of the exercises and the ``(label)=`` targets.
    """

    notebooks: set[Path] = field(default_factory=set)
    labels: dict[str, tuple[str, Path]] = field(default_factory=dict)

    def doc(self, target: str, where: Path | None, text: str | None = None) -> str:
        """Markdown for ``{doc}`target``` (or ``{doc}`text <target>```) written in ``where``."""
        base = where.parent if where is not None else Path.cwd()
        path = base / target
        found = next((p.resolve() for p in (path, path.with_suffix(".ipynb"), path.with_suffix(".md"))
                      if p.is_file()), None)
        title = text or (_page_title(found) if found else None) or Path(target).name
        if found is not None and found in self.notebooks:
            return f"[{title}]({found.name})"
        return f"*{title}* (course book)" if found is not None else f"*{title}*"

    def ref(self, label: str, where: Path | None, text: str | None = None) -> str:
        """Markdown for ``{ref}`label``` written in ``where``: the target's text, linked if elsewhere."""
        target_text, path = self.labels.get(label, (None, None))
        shown = text or target_text or label
        if path is not None and where is not None and path != where.resolve() and path in self.notebooks:
            return f"[{shown}]({path.name})"
        return shown


def course_links(paths: Iterable[str | os.PathLike]) -> CourseLinks:
    """The :class:`CourseLinks` of the notebooks ``paths`` (their exercises and ``(label)=`` targets)."""
    links = CourseLinks()
    for p in paths:
        p = Path(p).resolve()
        links.notebooks.add(p)
        nb = nbformat.read(p, as_version=4)
        for label, title in _exercise_titles(nb.cells).items():
            links.labels[label] = (title or "the exercise", p)
        for cell in nb.cells:
            if cell.cell_type != "markdown":
                continue
            for m in re.finditer(r"^\s*\(([\w.:-]+)\)=\s*\n(?:\s*\n)*(.*)", cell.source, re.M):
                head = re.match(r"#+\s+(.+?)\s*$", m.group(2))
                links.labels[m.group(1)] = (head.group(1) if head else m.group(1), p)
    return links


# ------------------------------------------------------------------ glued values

#: A notebook's glue data: ``{name: the text/plain of its value}`` (:func:`read_glue`).
GlueValues = Mapping[str, str]


def _text(value) -> str | None:
    """A notebook output's text (nbformat keeps multi-line text as a list of lines on disk)."""
    if isinstance(value, list):
        return "".join(value)
    return value if isinstance(value, str) else None


def read_glue(path: str | os.PathLike) -> dict[str, str]:
    """The glued values of an executed notebook, ``{name: text/plain}``.

    Parameters
    ----------
    path : path-like
        The ``<notebook>.glue.json`` that myst-nb writes for each executed notebook in the
        build's ``jupyter_execute`` folder (``app.env.mystnb_config.output_folder``), or an
        executed notebook (``.ipynb``) whose code cells still hold the outputs of their
        ``glue(...)`` calls (e.g. one run with ``jupyter execute``).

    Returns
    -------
    dict
        Every glued name with the ``text/plain`` of its value (names without one are left out).

    Raises
    ------
    ValueError
        If a ``.json`` file is not a JSON object of glued outputs.
    """
    path = Path(path)
    out: dict[str, str] = {}
    if path.suffix == ".ipynb":
        for cell in nbformat.read(path, as_version=4).cells:
            for output in cell.get("outputs", []) if cell.cell_type == "code" else []:
                record = output.get("metadata", {}).get("scrapbook")
                if isinstance(record, dict) and "name" in record:
                    text = _text(output.get("data", {}).get(record.get("mime_prefix", "") + "text/plain"))
                    if text is not None:
                        out[record["name"]] = text
        return out
    data = json.loads(path.read_text(encoding="utf-8"))
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise ValueError(f"{path} is not a myst-nb glue file (a JSON object: name -> glued output)")
    for name, output in data.items():
        text = _text(output.get("data", {}).get("text/plain"))
        if text is not None:
            out[name] = text
    return out


def _format_glued(text: str, fmt: str) -> str:
    """``text/plain`` formatted as myst-nb's ``{glue:text}`` role does (ValueError/TypeError if it cannot)."""
    try:
        value = ast.literal_eval(text)
    except (SyntaxError, ValueError):
        value = text
    if fmt == "":
        return str(value)
    kind = fmt[-1]
    if kind == "s":
        value = str(value)
    elif kind in "bcdoxX":
        value = int(value)
    elif kind in "eEfFgGn%":
        value = float(value)
    return format(value, fmt)


@dataclass
class _Glue:
    """What the student version knows of a notebook's glued values."""

    values: GlueValues = field(default_factory=dict)

    @classmethod
    def of(cls, glue) -> _Glue:
        if glue is None:
            return cls()
        if isinstance(glue, _Glue):
            return glue
        if isinstance(glue, Mapping) and all(isinstance(k, str) and isinstance(v, str)
                                             for k, v in glue.items()):
            return cls(values=glue)
        raise TypeError("glue must be a mapping {name: text/plain of the value} (see read_glue), "
                        f"got {type(glue).__name__}")

    @staticmethod
    def placeholder(key: str) -> str:
        """The placeholder for a value the student version does not have: its name and its origin."""
        return f"⟨{' '.join(key.split('_')) or key}, computed when you run the notebook⟩"

    def role(self, role: str, content: str) -> str:
        """The value (formatted as the book shows it) or the placeholder for one glue role."""
        kind = role.partition(":")[2]
        key, fmt = content.strip(), ""
        if kind == "text" and ":" in key.replace("::", ""):
            key, fmt = key.rsplit(":", 1)
        elif kind == "text":
            fmt = "s"
        key = key.split("::")[-1]
        mime = self.values.get(key) if kind in ("text", "", "any") else None
        if mime is not None:
            try:
                return _format_glued(mime, fmt)
            except (TypeError, ValueError):
                pass
        return self.placeholder(key)


# ------------------------------------------------------------------ MyST to plain Markdown

_INLINE = re.compile(r"(?:\{(?P<role>[A-Za-z][\w.:+-]*)\})?(?P<ticks>`+)(?P<content>.+?)(?P=ticks)(?!`)",
                     re.S)
_TARGET = re.compile(r"^\s*\([\w.:-]+\)=\s*$")
_FENCE = re.compile(r"^(?P<indent>[ \t]*)(?P<fence>`{3,}|~{3,}|:{3,})(?P<info>.*)$")
_CODE_ROLES = {"code", "command", "file", "envvar", "program", "option", "samp", "literal",
               "func", "class", "meth", "mod", "attr", "data", "obj", "exc", "const"}
_ADMONITIONS = {"note", "tip", "hint", "important", "warning", "caution", "attention", "danger", "error",
                "seealso", "admonition", "dropdown", "card", "topic", "sidebar", "margin", "epigraph",
                "exercise", "solution", "prf:theorem", "prf:proof", "prf:definition", "prf:example"}


def _role(role: str, content: str, links: CourseLinks, where: Path | None, glue: _Glue) -> str:
    """Plain Markdown for one ``{role}`content```."""
    if role == "glue" or role.startswith("glue:"):
        return glue.role(role, content)
    m = re.match(r"^(?P<text>.*?)\s*<(?P<target>[^<>]+)>$", content, re.S)
    text, target = (m.group("text") or None, m.group("target")) if m else (None, content)
    name = role.split(":")[-1] if role.startswith(("py:", "std:")) else role
    if name == "doc":
        return links.doc(target, where, text)
    if name in ("ref", "numref", "term", "any"):
        shown = links.ref(target, where, re.sub(r"\s*(%s|\{number\}|\{name\})\s*", " ", text).strip()
                          if text else None)
        return shown
    if name == "eq":
        return f"({target})"
    if name == "math":
        return f"${content}$"
    if name in ("sub", "sup", "kbd"):
        return f"<{name}>{content}</{name}>"
    if name.startswith("cite"):
        return f"[{content}]"
    if name == "download":
        return text or Path(target).name
    if name in _CODE_ROLES:
        return f"`{text or target}`"
    return text or target


def _inline(text: str, links: CourseLinks, where: Path | None, glue: _Glue) -> str:
    """Rewrite the roles in a stretch of Markdown outside fences; drop ``(label)=`` and ``%`` lines."""
    lines = [line for line in text.split("\n") if not _TARGET.match(line) and not line.startswith("%")]
    text = "\n".join(lines)

    def repl(m):
        if m.group("role") is None:
            return m.group(0)             # an ordinary code span: kept as it is
        return _role(m.group("role"), m.group("content"), links, where, glue)

    return _INLINE.sub(repl, text)


def _directive(name: str, args: str, body: list[str], links: CourseLinks, where: Path | None,
               glue: _Glue) -> list[str]:
    """Plain Markdown lines for one directive with its (fence-free) body lines."""
    while body and re.match(r"^\s*:[\w-]+:", body[0]):          # options: not shown
        body = body[1:]
    inner = to_plain_markdown("\n".join(body), links, where, glue).strip("\n")
    if name == "glue" or name.startswith("glue:"):          # a glued output shown as a block
        shown = glue.role("glue:any", args.strip()) if name in ("glue", "glue:any") else \
            glue.placeholder(args.strip().split("::")[-1])
        return [shown, "", inner] if inner else [shown]
    if name in ("math",):
        return ["$$", inner, "$$"]
    if name in ("code", "code-block", "sourcecode", "code-cell"):
        return ["```" + args.strip(), "\n".join(body), "```"]
    if name in ("figure", "image"):
        return [f"![{inner or args.strip()}]({args.strip()})"]
    if name in ("toctree", "tableofcontents", "bibliography"):
        return []
    if name in _ADMONITIONS or name.startswith("prf:"):
        kind = name.split(":")[-1].replace("-", " ").capitalize()
        if name in ("admonition", "dropdown", "card", "topic", "sidebar", "margin"):
            head = args.strip() or kind
        else:
            head = f"{kind}: {args.strip()}" if args.strip() else kind
        return [f"**{head}**", "", inner] if inner else [f"**{head}**"]
    return ([f"**{args.strip()}**", ""] if args.strip() else []) + [inner]


def _close(lines: list[str], start: int, fence: str) -> int:
    """Index of the line closing the fence opened at ``start`` (``len(lines)`` if never closed)."""
    pattern = re.compile(rf"^[ \t]*{re.escape(fence[0])}{{{len(fence)},}}[ \t]*$")
    return next((j for j in range(start + 1, len(lines)) if pattern.match(lines[j])), len(lines))


def to_plain_markdown(source: str, links: CourseLinks | None = None, where: str | os.PathLike | None = None,
                      glue: GlueValues | None = None) -> str:
    """Rewrite the MyST markup of a markdown cell into Markdown that plain Jupyter shows as meant.

    Parameters
    ----------
    source : str
        The cell's Markdown (MyST).
    links : CourseLinks, optional
        What ``{doc}`` and ``{ref}`` point at (default: nothing known; the target's
        text is shown).
    where : path-like, optional
        The notebook the cell is in; ``{doc}`` targets are relative to its folder.
    glue : mapping, optional
        The notebook's glued values, ``{name: text/plain}`` (:func:`read_glue`): a glue role
        shows its value formatted as the book shows it; without one (or for a name it does
        not hold) a placeholder "⟨name, computed when you run the notebook⟩".

    Returns
    -------
    str
        Markdown with no role (``{doc}`...```, ``{ref}`...```, ``{glue:text}`...```, ...), no
        directive fence and no ``(label)=`` target. Ordinary code spans and code fences are kept.
    """
    links = links if links is not None else CourseLinks()
    glue = _Glue.of(glue)
    where = Path(where) if where is not None else None
    lines = source.split("\n")
    out: list[str] = []
    prose: list[str] = []
    i = 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if m is None or (m.group("fence")[0] == ":" and not m.group("info").lstrip().startswith("{")):
            prose.append(lines[i])
            i += 1
            continue
        if prose:
            out.append(_inline("\n".join(prose), links, where, glue))
            prose = []
        end = _close(lines, i, m.group("fence"))
        d = re.match(r"^\s*\{(?P<name>[\w:.-]+)\}(?P<args>.*)$", m.group("info"))
        if d is None:                                         # a code fence: verbatim
            out.append("\n".join(lines[i:end + 1]))
        else:
            body = lines[i + 1:end]
            out.append("\n".join(_directive(d.group("name"), d.group("args"), body, links, where, glue)))
        i = end + 1
    if prose:
        out.append(_inline("\n".join(prose), links, where, glue))
    return "\n".join(out)


def student_notebook(nb: nbformat.NotebookNode, name: str = "notebook", links: CourseLinks | None = None,
                     where: str | os.PathLike | None = None, glue: GlueValues | None = None
                     ) -> nbformat.NotebookNode:
    """The student version of ``nb``: :func:`strip_solutions`, then every markdown cell in plain Markdown.

    ``links``, ``where`` and ``glue`` (the glued values of an executed copy, :func:`read_glue`)
    are passed on to :func:`to_plain_markdown`.
    """
    out = strip_solutions(nb, name)
    glue = _Glue.of(glue)
    for cell in out.cells:
        if cell.cell_type == "markdown":
            cell.source = to_plain_markdown(cell.source, links, where, glue)
    return out


# ------------------------------------------------------------------ writing them


def _notebook_paths(source) -> list[Path]:
    if isinstance(source, (str, os.PathLike)):
        source = Path(source)
        paths = sorted(p for p in source.glob("*.ipynb") if not p.name.startswith("."))
        if not paths:
            raise NoNotebooksError(f"no notebooks found in {source}")
        return paths
    paths = [Path(p) for p in source]
    if not paths:
        raise NoNotebooksError("no notebooks given")
    names = [p.name for p in paths]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ValueError(f"notebooks of the same name would overwrite each other: {', '.join(twice)}")
    return paths


def _glue_of(paths: list[Path], glue) -> dict[str, dict[str, str]]:
    """``{notebook file name: its glued values}`` from a mapping or a folder (see write_student_notebooks)."""
    if glue is None:
        return {}
    if isinstance(glue, (str, os.PathLike)):
        folder = Path(glue)
        if not folder.is_dir():
            raise NotADirectoryError(f"glue: {folder} is not a folder of executed notebooks or "
                                     ".glue.json files")
        found = {}
        for p in paths:
            for candidate in (folder / f"{p.stem}.glue.json", folder / p.name):
                if candidate.is_file() and candidate.resolve() != p.resolve():
                    found[p.name] = read_glue(candidate)
                    break
        return found
    if not isinstance(glue, Mapping):
        raise TypeError("glue must be a folder or a mapping {notebook name: values}, "
                        f"got {type(glue).__name__}")
    names = {p.name for p in paths} | {p.stem for p in paths}
    unknown = sorted(str(k) for k in glue if str(k) not in names)
    if unknown:
        raise ValueError(f"glue names notebooks that are not among those written: {', '.join(unknown)}")
    return {p.name: dict(_Glue.of(glue.get(p.name, glue.get(p.stem))).values) for p in paths}


def write_student_notebooks(outdir: str | os.PathLike,
                            source: str | os.PathLike | Iterable[str | os.PathLike] = "notebooks",
                            glue: str | os.PathLike | Mapping[str, GlueValues] | None = None) -> list[Path]:
    """Write a student version of every notebook of ``source`` into ``outdir``.

    ``source`` is a folder (every ``*.ipynb`` in it) or a list of notebook paths
    (their file names must differ: all are written into ``outdir``, where their
    links to each other point). ``glue`` gives the glued values of executed copies, so that
    the prose shows them as the book does: a folder holding ``<stem>.glue.json`` files (the
    book build's ``jupyter_execute/notebooks``) or executed notebooks of the same names, or a
    mapping ``{notebook file name or stem: {name: text/plain}}``; without it (or for a
    notebook it does not cover) every glued value is a placeholder. Returns the list of
    written paths. Existing files of the same name are replaced; nothing else in ``outdir``
    is touched. Nothing is written if any notebook fails (:class:`SolutionMarkupError`).
    """
    paths = _notebook_paths(source)
    links = course_links(paths)
    values = _glue_of(paths, glue)
    results = [(p, student_notebook(nbformat.read(p, as_version=4), p.name, links, p, values.get(p.name)))
               for p in paths]
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    written = []
    for p, nb in results:
        nbformat.validate(nb)
        dest = outdir / p.name
        tmp = dest.with_suffix(".ipynb.tmp")
        nbformat.write(nb, tmp)
        tmp.replace(dest)
        written.append(dest)
    return written


_ZIP_README = """\
# sphcourse: the student notebooks

Every chapter of the course with its solutions removed and its outputs cleared.
Each exercise is followed by an empty cell for your solution.

The notebooks import the course library `sphcourse`: install the course first
(`pip install -r requirements.txt` in the course folder). Then, from this folder,

    pip install jupyterlab        # once; any Jupyter front end works
    jupyter lab 01_kernels.ipynb

The notebooks run from any folder; they write their movies into `_media/` and
their planet files into `_planets/` next to themselves.
"""


def write_student_zip(paths: Iterable[str | os.PathLike], zip_path: str | os.PathLike,
                      folder: str = STUDENT_FOLDER) -> Path:
    """Write the notebooks ``paths`` (and a README.md) into the zip ``zip_path``, inside ``folder/``.

    The members carry a fixed date, so the same notebooks give the same zip.
    Returns the path of the zip.
    """
    zip_path = Path(zip_path)
    zip_path.parent.mkdir(parents=True, exist_ok=True)
    tmp = zip_path.with_name(zip_path.name + ".tmp")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        members = [("README.md", _ZIP_README.encode("utf-8"))]
        members += [(Path(p).name, Path(p).read_bytes()) for p in paths]
        for name, data in members:
            info = zipfile.ZipInfo(f"{folder}/{name}", date_time=(2026, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, data)
    tmp.replace(zip_path)
    return zip_path


def benchmark_result(name: str) -> dict:
    """The stored result of the course benchmark ``name`` (``benchmarks/<name>.json`` of the course folder).

    The chapters quote these measurements; reading them through the installed
    package makes a notebook independent of the folder it runs in.

    Raises
    ------
    FileNotFoundError
        If the course folder holds no such result (the package was installed
        from something other than the course's folder, or the benchmark was never run).
    """
    if not re.fullmatch(r"[\w-]+", name):
        raise ValueError(f"a benchmark name is a plain word like 'collision', got {name!r}")
    path = _COURSE_ROOT / "benchmarks" / f"{name}.json"
    if not path.is_file():
        raise FileNotFoundError(
            f"no stored benchmark result {path}: the benchmark results live in the course folder's "
            f"benchmarks/, next to the sphcourse package; install the course from its folder "
            f"(pip install -e .) or measure it there with `python -m benchmarks.{name}`")
    return json.loads(path.read_text(encoding="utf-8"))


def benchmark_state(name: str) -> dict:
    """A particle state a course benchmark stored (``benchmarks/outcome_states/<name>.npz``).

    The 24-h collisions of chapter 11 (``equal``, ``unequal``), written by
    ``python -m benchmarks.outcome_study --book``: a dict of arrays ``x``, ``v`` (N, 3),
    ``m``, ``h``, ``rho``, ``e`` (SI) and the time ``t`` (s, a float).

    Raises
    ------
    FileNotFoundError
        If the course folder holds no such state (see :func:`benchmark_result`).
    """
    if not re.fullmatch(r"[\w-]+", name):
        raise ValueError(f"a stored state's name is a plain word like 'equal', got {name!r}")
    path = _COURSE_ROOT / "benchmarks" / "outcome_states" / f"{name}.npz"
    if not path.is_file():
        raise FileNotFoundError(f"no stored state {path}: `python -m benchmarks.outcome_study --book` in the "
                                "course folder writes it")
    import numpy as np

    with np.load(path) as data:
        out = {k: data[k] for k in data.files}
    out["t"] = float(out["t"])
    return out

"""The stored outputs that nbval compares: ``python -m sphcourse refresh-outputs [NOTEBOOK ...]``.

nbval compares a cell's output with the output stored in the notebook only where the
notebook stores one (a cell without an execution count is "unrun" and never compared).
The course's notebooks therefore store outputs for exactly the cells tagged
``nbval-check-output`` (:data:`CHECK_TAG`), and for no other cell:

* only text: the cell's ``stdout`` (all of it, as one stream) and the ``text/plain`` of
  what it displays; a figure's image is left out (nbval never compares images), and a
  tagged cell that writes to ``stderr`` or displays anything else (HTML, LaTeX, a
  widget, a glued value) is refused, because nbval would compare that too;
* sanitised with the patterns of ``tests/sanitize.cfg`` (memory addresses, wall-clock
  times, animation ids), so the stored text holds none of them and compares equal,
  after nbval's own sanitising, with any later run's;
* with the cell's execution count from the run, and the outputs and counts of every
  other code cell cleared.

:func:`refresh_notebook` executes a notebook the way the tests do (in its own folder,
with ``SPHCOURSE_EXPECT_SOLUTIONS=1`` unless the environment says otherwise, the kernel
its metadata names) and writes it back with the outputs above; a notebook that fails to
execute, or whose tagged cells print what cannot be compared, is left as it was. It
writes the file only when nothing but outputs changed while it ran (someone editing the
notebook meanwhile keeps their edit). :func:`stored_output_problems` is the same rule as
a check of a stored notebook (``tests/test_notebooks_clean.py`` runs it on every chapter).
"""
from __future__ import annotations

import copy
import os
import re
import sys
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import nbformat

__all__ = ["CHECK_TAG", "SANITIZE_FILE", "RefreshError", "RefreshFailed", "UncomparableOutput",
           "RefreshReport", "sanitize_patterns", "sanitize", "is_compared", "compared_outputs",
           "stored_output_problems", "notebook_paths", "refresh_notebook", "refresh_notebooks"]

#: The tag of the cells whose output nbval compares with the stored one.
CHECK_TAG = "nbval-check-output"
#: The course folder (the git checkout holding ``notebooks/`` and ``tests/`` next to the package).
_COURSE_ROOT = Path(__file__).resolve().parents[2]
#: nbval's sanitising patterns, as ``pyproject.toml`` passes them (``--nbval-sanitize-with``).
SANITIZE_FILE = _COURSE_ROOT / "tests" / "sanitize.cfg"
#: The environment of the tests (``tests/conftest.py``): a step falling back to the library fails.
TEST_ENVIRONMENT = {"SPHCOURSE_EXPECT_SOLUTIONS": "1"}
#: MIME types nbval leaves out of its comparison: dropped from the stored output.
_NOT_COMPARED = frozenset({"image/png", "image/jpeg"})
#: Tags that stop nbval from comparing (or running) a cell: contradict ``nbval-check-output``.
_CONFLICTING_TAGS = frozenset({"nbval-ignore-output", "nbval-skip", "raises-exception"})
_GLUE = re.compile(r"(?<!\w)glue\s*\(")
# nbval's reading of a sanitize file (nbval.plugin.get_sanitize_patterns), and its stream merging
_PATTERN_PAIR = re.compile(r"^regex: (.*)$\n^replace: (.*)$", re.M)
_CARRIAGE_RETURN = re.compile(r"^.*\r(?=[^\n])", re.M)


class RefreshError(ValueError):
    """What was asked cannot be done: not a notebook, no such file, a broken sanitize file (exit 2)."""


class RefreshFailed(RuntimeError):
    """A notebook was not refreshed (and not written): it failed to execute, or changed meanwhile."""


class UncomparableOutput(RefreshFailed):
    """A tagged cell shows output that nbval would compare but that cannot be stored as text."""


@dataclass
class RefreshReport:
    """What :func:`refresh_notebook` stored in one notebook.

    Attributes
    ----------
    path : Path
        The notebook.
    stored : list of tuple
        ``(cell index, nbval's code-cell number, lines stored)`` of every tagged cell.
    cleared : int
        The other code cells, whose outputs and execution counts are cleared.
    dropped : list of str
        What a tagged cell showed that is not stored (a figure's image), one line each.
    """

    path: Path
    stored: list[tuple[int, int, int]] = field(default_factory=list)
    cleared: int = 0
    dropped: list[str] = field(default_factory=list)

    def lines(self) -> list[str]:
        """The report as lines of text, one per tagged cell."""
        if not self.stored:
            head = f"{self.path}: no cell tagged {CHECK_TAG}; cleared {self.cleared} code cells"
            return [head] + [f"  note: {d}" for d in self.dropped]
        out = [f"{self.path}: stored the output of {len(self.stored)} tagged cell(s), "
               f"cleared {self.cleared} other code cells"]
        out += [f"  cell {i} (nbval's Cell {k}): {n} line(s)" for i, k, n in self.stored]
        return out + [f"  note: {d}" for d in self.dropped]


# ------------------------------------------------------------------ sanitising


def sanitize_patterns(path: str | os.PathLike | None = None) -> list[tuple[str, str]]:
    """The ``(regex, replacement)`` pairs of an nbval sanitize file, in their order.

    Parameters
    ----------
    path : path-like, optional
        The file (default :data:`SANITIZE_FILE`), read as nbval reads it.

    Returns
    -------
    list of (str, str)

    Raises
    ------
    RefreshError
        If the file is missing, holds no pattern, a regex does not compile, or a
        replacement is itself matched by a pattern (sanitising stored text again
        would change it, and the comparison would fail on every run).
    """
    path = Path(path) if path is not None else SANITIZE_FILE
    try:
        pairs = _PATTERN_PAIR.findall(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise RefreshError(f"cannot read the sanitize file {path}: {exc}") from exc
    if not pairs:
        raise RefreshError(f"{path} holds no 'regex:' / 'replace:' pair")
    for regex, _ in pairs:
        try:
            re.compile(regex)
        except re.error as exc:
            raise RefreshError(f"{path}: the regex {regex!r} does not compile: {exc}") from exc
    for regex, _ in pairs:
        for _, replacement in pairs:
            if re.search(regex, replacement):
                raise RefreshError(f"{path}: the replacement {replacement!r} is matched by {regex!r}; "
                                   "sanitised text would change when nbval sanitises it again")
    return pairs


def sanitize(text: str, patterns: Iterable[tuple[str, str]]) -> str:
    """``text`` with every pattern replaced, in order, as nbval does before comparing."""
    for regex, replacement in patterns:
        text = re.sub(regex, replacement, text)
    return text


# ------------------------------------------------------------------ the compared cells


def is_compared(cell) -> bool:
    """Whether nbval compares ``cell``'s output: a code cell tagged :data:`CHECK_TAG`."""
    return cell.get("cell_type") == "code" and CHECK_TAG in cell.get("metadata", {}).get("tags", [])


def _text(value) -> str:
    return "".join(value) if isinstance(value, list) else str(value)


def _streams(outputs) -> dict[str, str]:
    r"""The text of each stream, merged in order, a line overwritten by ``\r`` replaced, as nbval does.

    (nbval 0.11 also means to cancel backspaces but in effect never does; neither does this.)
    """
    streams: dict[str, str] = {}
    for out in outputs:
        if out.get("output_type") == "stream":
            streams[out["name"]] = streams.get(out["name"], "") + _text(out["text"])
    return {name: _CARRIAGE_RETURN.sub("", text) for name, text in streams.items()}


def compared_outputs(outputs, patterns, where: str = "cell", dropped: list[str] | None = None) -> list:
    """The outputs to store for a tagged cell: its stdout and ``text/plain``, sanitised.

    Parameters
    ----------
    outputs : list
        The cell's outputs from a run (nbformat output nodes).
    patterns : list of (str, str)
        The sanitising patterns (:func:`sanitize_patterns`).
    where : str
        Names the cell in messages.
    dropped : list, optional
        Receives a line for each image left out.

    Returns
    -------
    list
        One ``stdout`` stream (if the cell printed) and each ``execute_result`` or
        ``display_data`` with only its ``text/plain``.

    Raises
    ------
    UncomparableOutput
        For an error output, text on ``stderr``, or a display with another type
        (HTML, LaTeX, SVG, a widget, a glued value): nbval would compare it.
    """
    kept = []
    streams = _streams(outputs)
    if streams.get("stderr", "").strip():
        first = streams["stderr"].strip().splitlines()[0][:200]
        raise UncomparableOutput(f"{where} writes to stderr ({first!r}): a compared cell prints only "
                                 "deterministic text to stdout; move the warning or progress bar to an "
                                 "untagged cell")
    if streams.get("stdout"):
        text = sanitize(streams["stdout"], patterns)
        kept.append(nbformat.v4.new_output("stream", name="stdout", text=text))
    for out in outputs:
        kind = out.get("output_type")
        if kind == "error":
            raise UncomparableOutput(f"{where} raised {out.get('ename')}: {out.get('evalue')}")
        if kind not in ("execute_result", "display_data"):
            continue
        data = dict(out.get("data", {}))
        images = sorted(k for k in data if k in _NOT_COMPARED)
        other = sorted(k for k in data if k not in _NOT_COMPARED and k != "text/plain")
        if other:
            raise UncomparableOutput(f"{where} displays {', '.join(other)}: only text is stored and nbval "
                                     "would compare it; print the result as text (a glue() call belongs "
                                     "in an untagged cell)")
        if images and dropped is not None:
            dropped.append(f"{where}: {', '.join(images)} not stored (nbval does not compare images)")
        if "text/plain" in data:
            text = sanitize(_text(data["text/plain"]), patterns)
            kept.append(nbformat.v4.new_output(kind, data={"text/plain": text}))
    return kept


def _code_numbers(nb) -> dict[int, int]:
    """``{cell index: nbval's number of the cell}`` (nbval counts code cells from 0)."""
    code = [i for i, c in enumerate(nb.cells) if c.cell_type == "code"]
    return {i: k for k, i in enumerate(code)}


def _static_problems(nb, name: str) -> list[str]:
    """What a tagged cell's source or tags already rule out, before anything runs."""
    numbers = _code_numbers(nb)
    problems = []
    for i, cell in enumerate(nb.cells):
        if not is_compared(cell):
            continue
        where = f"{name} cell {i} (nbval's Cell {numbers[i]})"
        clash = sorted(_CONFLICTING_TAGS & set(cell.metadata.get("tags", [])))
        if clash:
            problems.append(f"{where} is tagged {CHECK_TAG} and {', '.join(clash)}: nbval would not "
                            "compare it")
        if _GLUE.search(cell.source):
            problems.append(f"{where} calls glue(): nbval would compare the glued value's full repr "
                            "(platform-dependent digits); glue in an untagged cell")
    return problems


def _stored_cell_problems(cell, where: str, patterns) -> list[str]:
    """What is wrong with the stored output of one tagged cell."""
    if cell.execution_count is None or not cell.outputs:
        return [f"{where} is tagged {CHECK_TAG} but stores no output, so nbval compares nothing: run "
                "`python -m sphcourse refresh-outputs` on the notebook"]
    problems = []
    for out in cell.outputs:
        kind = out.get("output_type")
        if kind == "stream" and out.get("name") == "stdout":
            texts = [_text(out.get("text", ""))]
        elif kind in ("execute_result", "display_data") and set(out.get("data", {})) == {"text/plain"}:
            texts = [_text(out["data"]["text/plain"])]
        else:
            what = out.get("name") if kind == "stream" else ", ".join(sorted(out.get("data", {}))) or kind
            problems.append(f"{where} stores a {kind} output ({what}): only stdout and text/plain are stored")
            continue
        if any(sanitize(t, patterns) != t for t in texts):
            problems.append(f"{where} stores text that tests/sanitize.cfg would change (an address, a "
                            "timing, an id): refresh it with `python -m sphcourse refresh-outputs`")
    return problems


def stored_output_problems(nb, name: str = "notebook", patterns=None) -> list[str]:
    """Everything that breaks the stored-output rule of the module docstring, one line each.

    Parameters
    ----------
    nb : nbformat.NotebookNode
        A notebook as stored.
    name : str
        Names the notebook in the lines.
    patterns : list of (str, str), optional
        The sanitising patterns (default: :func:`sanitize_patterns` of :data:`SANITIZE_FILE`).

    Returns
    -------
    list of str
        Empty if every tagged cell stores an execution count and sanitised text only
        (stdout, text/plain), their counts rise down the notebook (one run), and every
        other code cell stores nothing; otherwise a line naming each offending cell
        (its index in the notebook and nbval's ``Cell N``).
    """
    patterns = sanitize_patterns() if patterns is None else patterns
    numbers = _code_numbers(nb)
    problems = _static_problems(nb, name)
    last = 0
    for i, cell in enumerate(nb.cells):
        if cell.cell_type != "code":
            continue
        where = f"{name} cell {i} (nbval's Cell {numbers[i]})"
        if not is_compared(cell):
            if cell.outputs or cell.execution_count is not None:
                problems.append(f"{where} is not tagged {CHECK_TAG} but stores an output or execution count: "
                                "only the compared cells store outputs; clear it (refresh-outputs does)")
            continue
        problems += _stored_cell_problems(cell, where, patterns)
        if cell.execution_count is not None:
            if cell.execution_count <= last:
                problems.append(f"{where}: execution count {cell.execution_count} after {last}; the stored "
                                "outputs are not from one run top to bottom (refresh the notebook)")
            last = cell.execution_count
    return problems


# ------------------------------------------------------------------ refreshing


def notebook_paths(names: Iterable[str | os.PathLike] = ()) -> list[Path]:
    """The notebooks to refresh: ``names`` (each checked), or every notebook of the course's ``notebooks/``.

    Raises
    ------
    RefreshError
        For a name that is not an existing ``.ipynb`` file readable as a notebook, or
        when no name is given and the course folder has no notebooks.
    """
    names = list(names)
    if not names:
        folder = _COURSE_ROOT / "notebooks"
        paths = sorted(p for p in folder.glob("*.ipynb") if not p.name.startswith("."))
        if not paths:
            raise RefreshError(f"no notebooks in {folder}: name the notebooks to refresh")
        return paths
    paths: list[Path] = []
    for name in names:
        path = Path(name)
        if path.suffix != ".ipynb":
            raise RefreshError(f"{name}: not a notebook (a refresh-outputs argument is an .ipynb file)")
        if not path.is_file():
            raise RefreshError(f"{name}: no such notebook")
        try:
            nbformat.read(path, as_version=4)
        except Exception as exc:     # nbformat raises several unrelated types for an unreadable file
            raise RefreshError(f"{name}: not readable as a notebook ({type(exc).__name__}: {exc})") from exc
        if all(path.resolve() != p.resolve() for p in paths):
            paths.append(path)
    return paths


def _execute(nb, folder: Path, timeout: float, env: dict[str, str]):
    """Execute ``nb`` (in place) in ``folder`` with ``env``; RefreshFailed naming the cell that failed."""
    from nbclient import NotebookClient
    from nbclient.exceptions import CellExecutionError, CellTimeoutError, DeadKernelError

    client = NotebookClient(nb, timeout=timeout, allow_errors=False, record_timing=False,
                            resources={"metadata": {"path": str(folder)}})
    try:
        client.execute(env=env, cwd=str(folder))
    except (CellExecutionError, CellTimeoutError, DeadKernelError) as exc:
        numbers = _code_numbers(nb)
        failed = [(i, o) for i, c in enumerate(nb.cells) if c.cell_type == "code"
                  for o in c.outputs if o.get("output_type") == "error"]
        if failed:
            i, out = failed[0]
            raise RefreshFailed(f"cell {i} (nbval's Cell {numbers[i]}) raised {out.get('ename')}: "
                                f"{out.get('evalue')}") from exc
        lines = [line for line in str(exc).strip().splitlines() if line.strip()]
        raise RefreshFailed(f"{type(exc).__name__}: {lines[-1] if lines else ''}") from exc
    return nb


def _same_sources(a, b) -> bool:
    return [(c.cell_type, c.source, c.metadata.get("tags", [])) for c in a.cells] == \
           [(c.cell_type, c.source, c.metadata.get("tags", [])) for c in b.cells]


def _with_outputs(original, executed, patterns, name: str, report: RefreshReport):
    """A copy of ``original`` with the tagged cells' outputs of ``executed`` and every other cell cleared."""
    numbers = _code_numbers(original)
    out = copy.deepcopy(original)
    for i, (cell, ran) in enumerate(zip(out.cells, executed.cells, strict=True)):
        if cell.cell_type != "code":
            continue
        if not is_compared(cell):
            cell.outputs, cell.execution_count = [], None
            report.cleared += 1
            continue
        where = f"{name} cell {i} (nbval's Cell {numbers[i]})"
        kept = compared_outputs(ran.outputs, patterns, where, report.dropped)
        if not kept:
            raise UncomparableOutput(f"{where} is tagged {CHECK_TAG} but prints nothing: there is nothing to "
                                     "compare; print the result, or remove the tag")
        for o in kept:
            if o.output_type == "execute_result":
                o.execution_count = ran.execution_count
        cell.outputs, cell.execution_count = kept, ran.execution_count
        text = "".join(_text(o.get("text", "")) or _text(o.get("data", {}).get("text/plain", ""))
                       for o in kept)
        report.stored.append((i, numbers[i], len(text.splitlines())))
    out.metadata.pop("widgets", None)
    return out


def refresh_notebook(path: str | os.PathLike, patterns=None, timeout: float = 300.0,
                     env: dict[str, str] | None = None) -> RefreshReport:
    """Execute the notebook ``path`` and write it back storing the compared cells' outputs only.

    Parameters
    ----------
    path : path-like
        The notebook; it runs in its own folder.
    patterns : list of (str, str), optional
        The sanitising patterns (default: :func:`sanitize_patterns`).
    timeout : float
        Seconds a cell may run (the book build allows 300).
    env : dict, optional
        The kernel's environment (default: this process's, with :data:`TEST_ENVIRONMENT`
        added where it is not set, as in the tests).

    Returns
    -------
    RefreshReport

    Raises
    ------
    RefreshFailed
        If a cell raises or times out, a tagged cell's output cannot be stored
        (:class:`UncomparableOutput`), or the notebook changed on disk while it ran;
        the file is then left as it was.
    """
    path = Path(path)
    patterns = sanitize_patterns() if patterns is None else patterns
    original = nbformat.read(path, as_version=4)
    static = _static_problems(original, path.name)
    if static:
        raise UncomparableOutput("; ".join(static))
    if env is None:
        env = {**TEST_ENVIRONMENT, **os.environ}
    executed = _execute(copy.deepcopy(original), path.resolve().parent, timeout, env)
    report = RefreshReport(path)
    result = _with_outputs(original, executed, patterns, path.name, report)
    nbformat.validate(result)
    if not _same_sources(nbformat.read(path, as_version=4), original):
        raise RefreshFailed(f"{path} was edited while it ran; it is left as it is now: refresh it again")
    tmp = path.with_name(f".{path.name}.refresh-tmp")
    try:
        nbformat.write(result, tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return report


def refresh_notebooks(paths: Iterable[str | os.PathLike], timeout: float = 300.0,
                      echo: Callable[..., None] = print) -> list[tuple[Path, str]]:
    """Refresh each notebook of ``paths`` in turn (:func:`refresh_notebook`), reporting as it goes.

    A notebook that fails is reported (on stderr) and left as it was; the others are
    still refreshed. Returns ``(path, why)`` of every notebook that failed.
    """
    patterns = sanitize_patterns()
    failures = []
    for path in map(Path, paths):
        echo(f"executing {path} ...", flush=True)
        try:
            report = refresh_notebook(path, patterns, timeout)
        except RefreshFailed as exc:
            echo(f"error: {path}: {exc}; the notebook is left as it was", file=sys.stderr, flush=True)
            failures.append((path, str(exc)))
            continue
        for line in report.lines():
            echo(line, flush=True)
    if failures:
        echo(f"{len(failures)} notebook(s) not refreshed: " + ", ".join(str(p) for p, _ in failures),
             file=sys.stderr)
    return failures

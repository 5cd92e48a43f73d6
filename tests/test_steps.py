"""The registry of the lab's steps and ``use_yours``: each step's check passes the library's version,
a template falls back to it, a wrong function falls back with the check's report, and the
strict mode of the course's own runs refuses a fallback. Parametrised over :data:`STEPS`, so
a new step is tested as soon as it is registered. Also :func:`check_l1_error`'s planted slips.
"""
from __future__ import annotations

import inspect

import numpy as np
import pytest

from sphcourse.course.checks import check_l1_error
from sphcourse.course.steps import EXPECT_SOLUTIONS, STEPS, StepError, steps_used, use_yours


@pytest.fixture(autouse=True)
def not_strict(monkeypatch):
    """These tests are about the student's side: no solutions are expected."""
    monkeypatch.delenv(EXPECT_SOLUTIONS, raising=False)


def _template(step):
    """A function with the library version's signature that raises NotImplementedError."""
    lib = STEPS[step].library

    def template(*args, **kwargs):
        raise NotImplementedError(f"write {step}")

    template.__signature__ = inspect.signature(lib)
    template.__name__ = lib.__name__
    return template


def _broken(step):
    """The library's version with every float result doubled, a pair lost, a boolean negated."""
    lib = STEPS[step].library

    def wrong(*args, **kwargs):
        out = lib(*args, **kwargs)
        if out is None:                                   # a writer: write garbage instead
            path = args[0] if args else kwargs["path"]
            with open(path, "w", encoding="utf-8") as fh:
                fh.write("1 2 3\n")
            return None
        if isinstance(out, bool):
            return not out
        if isinstance(out, tuple):
            return tuple(2.0 * np.asarray(o) if np.asarray(o).dtype.kind == "f"
                         else np.asarray(o)[:-1] for o in out)      # index arrays: a pair lost
        if hasattr(out, "x"):                              # a Planet from a reader
            return out.x * 0.0
        return 2.0 * np.asarray(out)

    wrong.__signature__ = inspect.signature(lib)
    wrong.__name__ = lib.__name__
    return wrong


@pytest.mark.parametrize("step", list(STEPS))
def test_library_version_passes_its_check(step):
    s = STEPS[step]
    report = s.check(s.library)
    assert report.ok, f"{step}: the library's {s.library_name} fails its own check:\n{report}"


@pytest.mark.parametrize("step", list(STEPS))
def test_template_falls_back_to_the_library(step, capsys):
    fn = use_yours(step, _template(step))
    assert fn is STEPS[step].library
    said = capsys.readouterr().out
    assert f"{step}: not written yet" in said and STEPS[step].library_name in said
    assert steps_used()[step] == "library (not written yet)"


@pytest.mark.parametrize("step", list(STEPS))
def test_a_wrong_function_falls_back_with_the_report(step, capsys):
    wrong = _broken(step)
    fn = use_yours(step, wrong)
    said = capsys.readouterr().out
    assert fn is STEPS[step].library, f"{step}: a wrong function was accepted:\n{said}"
    assert "did not pass its check" in said and "PROBLEM 1." in said
    assert steps_used()[step] == "library (yours did not pass its check)"


@pytest.mark.parametrize("step", list(STEPS))
def test_the_right_function_is_used_and_said(step, capsys):
    mine = STEPS[step].library
    assert use_yours(step, mine) is mine
    said = capsys.readouterr().out.strip()
    assert said == f"{step}: your function passed its check; the cells below use yours."
    assert steps_used()[step] == "yours"


def test_strict_mode_refuses_a_fallback(monkeypatch):
    monkeypatch.setenv(EXPECT_SOLUTIONS, "1")
    with pytest.raises(StepError, match="not written"):
        use_yours("eos", _template("eos"))
    with pytest.raises(StepError, match="did not pass its check"):
        use_yours("eos", _broken("eos"))
    assert use_yours("eos", STEPS["eos"].library) is STEPS["eos"].library


def test_none_is_a_step_of_an_earlier_chapter(capsys):
    assert use_yours("density", None) is STEPS["density"].library
    said = capsys.readouterr().out
    assert "01_kernels" in said and "stands in" in said
    assert steps_used()["density"] == "library (written in an earlier chapter)"


def test_quiet_prints_nothing(capsys):
    use_yours("eos", _template("eos"), quiet=True)
    assert capsys.readouterr().out == ""


def test_unknown_step_and_non_functions_refused():
    with pytest.raises(StepError, match="unknown step 'desnity'.*density"):
        use_yours("desnity", None)
    with pytest.raises(StepError, match="needs your function"):
        use_yours("eos", 1.4)


def test_every_step_names_an_existing_chapter():
    from pathlib import Path
    root = Path(__file__).resolve().parent.parent / "notebooks"
    for name, s in STEPS.items():
        assert (root / f"{s.chapter}.ipynb").is_file(), f"{name}: no notebook {s.chapter}"


# --------------------------------------------------------------------------- check_l1_error
def _l1(q, ex):
    return np.mean(np.abs(q - ex))


SLIPS = {
    "l1-sum": lambda q, ex: np.sum(np.abs(q - ex)),
    "l1-rms": lambda q, ex: np.sqrt(np.mean((q - ex) ** 2)),
    "l1-max": lambda q, ex: np.max(np.abs(q - ex)),
    "l1-relative": lambda q, ex: np.mean(np.abs(q - ex) / np.abs(ex)),
    "l1-no-abs": lambda q, ex: np.mean(q - ex),
    "l1-squared": lambda q, ex: np.mean((q - ex) ** 2),
    "l1-returns": lambda q, ex: np.abs(q - ex),
    "l1-nan": lambda q, ex: np.nan,
    "call-error": lambda q, ex: q.nosuch,
    "l1-value": lambda q, ex: 1.1 * np.mean(np.abs(q - ex)),
}


def test_l1_right_answer_passes():
    rep = check_l1_error(_l1)
    assert rep.ok, str(rep)
    assert len(rep.passed) == 2


@pytest.mark.parametrize("code", list(SLIPS))
def test_l1_planted_mistakes_recognised(code):
    rep = check_l1_error(SLIPS[code])
    assert code in rep.codes, f"{code}: got {rep.codes}\n{rep}"


def test_l1_order_of_the_arguments():
    """Right on both cases, but another number with the arguments swapped: recognised."""
    def ordered(q, ex):                       # the exact values of case 2 are all > 0.4, q's are not
        return np.mean(np.abs(q - ex)) * (2.0 if np.all(q > 0.4) else 1.0)

    rep = check_l1_error(ordered)
    assert rep.codes == {"l1-asymmetric"}, str(rep)


def test_l1_refuses_non_function():
    with pytest.raises(TypeError):
        check_l1_error(0.5)


def test_instructor_page_lists_every_step():
    from pathlib import Path
    page = (Path(__file__).resolve().parent.parent / "book" / "instructor.md").read_text(encoding="utf-8")
    for name, s in STEPS.items():
        row = f"| `{name}` | {{doc}}`../notebooks/{s.chapter}` | `{s.signature}`"
        assert row in page, f"book/instructor.md: no row for step {name!r} ({row})"

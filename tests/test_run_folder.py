"""Run folders (sphcourse.course.run_folder) and the report figures drawn from them, on short runs.

A run saved from Python (``save_run``, here with a student's density as an effect) has the
format ``python -m sphcourse run --output`` writes and reads back bit for bit; the Project 1
figures drawn from saved runs say whose code each run was; a folder that is not a run is
refused in one line with exit code 2; the report templates hold no figure of their own.
The full-length runs, the command line end to end and Project 2 are in
tests/test_report_from_run.py.
"""
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sphcourse.__main__ import main
from sphcourse.course import figures as F
from sphcourse.course.analysis import l1_errors, valid_window
from sphcourse.course.run_folder import FINAL_FIELDS, RunFolderError, find_runs, load_run, save_run
from sphcourse.scenes import make_scene
from sphcourse.solver import naive
from sphcourse.solver.effects import replace_effects, student_effect
from sphcourse.solver.engine import run

ROOT = Path(__file__).resolve().parent.parent
RUN_FILES = ["final.npz", "history.csv", "profiles.png", "snapshots.npz", "summary.json"]
SHORT = {"n_steps": 4, "snapshot_every": 2}          # snapshots at steps 0, 2 and 4


@pytest.fixture(scope="module")
def short_runs(tmp_path_factory):
    """sod-lab by the library, and sod-lab-inviscid with the student's density; both saved."""
    base = tmp_path_factory.mktemp("runs")
    library = run(make_scene("sod-lab", **SHORT))
    density = student_effect(naive.density, needs=("x", "m", "h"), provides="rho")
    mine = run(replace_effects(make_scene("sod-lab-inviscid", **SHORT), {"density_summation": density}))
    save_run(library, base / "viscous", plot=True)
    save_run(mine, base / "mine", author="A. Student", plot=True)
    return base, library, mine


def test_save_run_writes_a_run_folder_that_reads_back_bit_for_bit(short_runs):
    base, _, mine = short_runs
    assert sorted(p.name for p in (base / "mine").iterdir()) == RUN_FILES
    saved = load_run(base / "mine")
    for f in FINAL_FIELDS:
        if f in mine.state:
            np.testing.assert_array_equal(saved.state[f], mine.state[f], err_msg=f)
    assert "phi" not in saved.state                                  # (no gravity in a shock tube)
    for k, v in mine.history.items():
        np.testing.assert_array_equal(saved.history[k], np.asarray(v), err_msg=k)
    assert saved.history["angular_momentum"].shape == (5, 0)         # 1-D: none
    assert [s["t"] for s in saved.snapshots] == [s["t"] for s in mine.snapshots] == pytest.approx(
        [0.0, 0.01, 0.02], abs=1e-15)
    for got, want in zip(saved.snapshots, mine.snapshots, strict=True):
        assert sorted(got) == sorted(want)
        for f in want:
            np.testing.assert_array_equal(got[f], want[f], err_msg=f)
    assert (saved.t, saved.steps) == (mine.t, 4)
    assert saved.scene.name == "sod-lab-inviscid" and saved.scene.particles.n == 400
    assert saved.energy_drift() == mine.energy_drift()
    # the exact solution comes back from the recorded states: the same L1 errors
    assert l1_errors(saved) == pytest.approx(l1_errors(mine), rel=1e-14)
    assert l1_errors(saved) == pytest.approx(saved.summary["l1_errors"], rel=1e-14)
    # over the window where the exact solution holds, found again from the recorded meta data
    assert valid_window(saved) == pytest.approx(valid_window(mine), rel=1e-14)
    assert saved.summary["comparison_window"] == pytest.approx(list(valid_window(mine)), rel=1e-14)
    assert saved.summary["comparison_window_text"].endswith("(where the exact solution holds at t = 0.02 s)")


def test_the_folder_says_whose_code_each_effect_was(short_runs):
    base, _, _ = short_runs
    mine, lib = load_run(base / "mine"), load_run(base / "viscous")
    assert mine.code == {"by": "student and library", "student_effects": ["student_density"],
                         "library_effects": ["ideal_gas", "pressure_force"],
                         "student_functions": {"student_density": "density(x, m, h, kernel='cubic')"},
                         "replaced": {"density_summation": "student_density"}}
    assert mine.summary["code"] == mine.code and mine.author == mine.summary["author"] == "A. Student"
    assert lib.code["by"] == "library" and lib.code["student_effects"] == [] and lib.author is None
    assert lib.code["library_effects"] == ["density_summation", "ideal_gas", "pressure_force",
                                           "monaghan_viscosity"]


def test_the_command_line_writes_the_same_format(short_runs, tmp_path):
    base, _, _ = short_runs
    out = tmp_path / "cli"
    res = subprocess.run([sys.executable, "-m", "sphcourse", "run", "sod-lab", "--set", "n_steps=4",
                          "--set", "snapshot_every=2", "--output", str(out), "--plot"],
                         capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in out.iterdir()) == RUN_FILES
    cli, py = load_run(out), load_run(base / "viscous")
    for f in cli.state:                          # the same scene and settings: the same run
        np.testing.assert_array_equal(cli.state[f], py.state[f], err_msg=f)
    assert cli.summary["settings"] == {"n_steps": "4", "snapshot_every": "2"}
    assert cli.code == py.code and cli.code["by"] == "library"
    assert set(py.summary) - {"author"} <= set(cli.summary)


def test_save_run_refuses_what_it_cannot_save(short_runs, tmp_path):
    _, library, _ = short_runs
    with pytest.raises(TypeError, match="RunResult"):
        save_run({"state": {}}, tmp_path / "a")
    with pytest.raises(ValueError, match="one line"):
        save_run(library, tmp_path / "b", author="A.\nStudent")
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "notes.txt").write_text("mine")
    with pytest.raises(FileExistsError, match="overwrite=True"):
        save_run(library, tmp_path / "c")
    assert (tmp_path / "c" / "notes.txt").read_text() == "mine"
    with pytest.raises(FileExistsError, match="notes.txt"):
        save_run(library, tmp_path / "c", overwrite=True)           # not a previous run's folder
    assert (tmp_path / "c" / "notes.txt").read_text() == "mine"
    save_run(library, tmp_path / "d")
    assert "profiles.png" not in {p.name for p in (tmp_path / "d").iterdir()}   # drawn on request
    save_run(library, tmp_path / "d", overwrite=True, plot=True)    # a previous run's: replaced
    assert sorted(p.name for p in (tmp_path / "d").iterdir()) == RUN_FILES
    assert not list(tmp_path.glob(".*"))                     # no temporary folder left behind


def _bad_folder(tmp_path, kind, good):
    """A --run argument that is not a finished run folder, of the given kind."""
    path = tmp_path / kind
    if kind == "a_file":
        path.write_text("x")
    elif kind != "missing":
        path.mkdir()
    if kind == "unfinished":
        (path / "run.json").write_text("{}")
    elif kind == "unstable":
        (path / "unstable.json").write_text("{}")
    elif kind == "bad_summary":
        (path / "summary.json").write_text('{"scene": {"name": "sod-lab"}}')
    elif kind == "no_final":
        (path / "summary.json").write_text((good / "summary.json").read_text())
    elif kind == "no_history":
        for f in ("summary.json", "final.npz"):
            (path / f).write_bytes((good / f).read_bytes())
    return path


@pytest.mark.parametrize("kind, message", [
    ("missing", "does not exist"), ("a_file", "is a file, not a run folder"),
    ("empty", "is not a run folder (no summary.json and final.npz)"),
    ("unfinished", "has not finished (no summary.json); continue it with: python -m sphcourse run --resume"),
    ("unstable", "went unstable"), ("bad_summary", "is not the summary of a run (no t_final, steps"),
    ("no_final", "holds no final.npz"), ("no_history", "holds no history.csv"),
])
def test_a_folder_that_is_not_a_run_is_refused_in_one_line(short_runs, tmp_path, capsys, kind, message):
    bad = _bad_folder(tmp_path, kind, short_runs[0] / "viscous")
    out = tmp_path / "figures"
    assert main(["figures", "project1", str(out), "--run", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and len(err.strip().splitlines()) == 1, err
    assert message in err
    assert not out.exists()
    with pytest.raises((FileNotFoundError, RunFolderError)):
        load_run(bad)


def test_runs_for_the_other_project_and_quick_are_refused(short_runs, tmp_path, capsys):
    base = short_runs[0]
    out = tmp_path / "figures"
    assert main(["figures", "project2", str(out), "--run", str(base / "viscous")]) == 2
    assert "none of the --run folders is a Project 2 run" in capsys.readouterr().err
    assert main(["figures", "project1", str(out), "--quick", "--run", str(base / "viscous")]) == 2
    assert "leave out --quick" in capsys.readouterr().err
    assert not out.exists()


def test_a_folder_of_run_folders_counts_as_each(short_runs):
    base = short_runs[0]
    assert [r.folder.name for r in find_runs([base])] == ["mine", "viscous"]
    assert [r.folder.name for r in find_runs([base / "viscous", base / "mine"])] == ["viscous", "mine"]


def _png_text(path):
    from PIL import Image

    with Image.open(path) as im:
        return dict(im.text)


def test_project1_figures_from_saved_runs_say_whose_code(short_runs, tmp_path):
    base = short_runs[0]
    out = tmp_path / "report" / "figures" / "project1"
    out.mkdir(parents=True)
    (out / "kernel.png").write_bytes(b"a reference figure from an earlier command")
    (out / "my_notes.md").write_text("mine\n")
    with pytest.raises(FileExistsError):
        F.make_figures("project1", out, runs=[base / "viscous", base / "mine"])
    files = F.make_figures("project1", out, overwrite=True, runs=[base / "viscous", base / "mine"])
    made = ["oscillation_history", "sod_comparison", "sod_inviscid", "sod_viscous", "wave_diagram"]
    expected = sorted([f"{n}.{e}" for n in made for e in ("pdf", "png")]
                      + ["shock_tube.gif", "shock_tube.mp4", "results.md", "manifest.json"])
    assert sorted(p.name for p in files) == expected
    # the reference kernel figure is gone (no reference figure under the student's runs), notes stay
    assert sorted(p.name for p in out.iterdir()) == sorted(expected + ["my_notes.md"])
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["source"] == "saved runs" and "--run" in manifest["command"]
    assert [s["name"] for s in manifest["skipped"]] == ["kernel", "viscosity_settings", "sod_classic"]
    assert "python -m sphcourse run sod --output" in manifest["skipped"][2]["how"]
    prov = {o["name"]: o["provenance"] for o in manifest["outputs"]}
    (student,) = prov["sod_inviscid"]["runs"]
    assert student["code"] == "student and library" and student["student_effects"] == ["student_density"]
    assert student["author"] == "A. Student" and student["run_folder"] == str(base / "mine")
    assert student["scene"] == "sod-lab-inviscid" and student["N"] == 400 and student["steps"] == 4
    (library,) = prov["sod_viscous"]["runs"]
    assert library["code"] == "library" and library["author"] is None
    assert [r["code"] for r in prov["sod_comparison"]["runs"]] == ["library", "student and library"]
    assert prov["wave_diagram"]["runs"] == []                        # the exact solution only
    text = _png_text(out / "sod_inviscid.png")
    assert json.loads(text[F.PROVENANCE_KEY]) == prov["sod_inviscid"]
    assert text["Author"] == "A. Student (saved runs: student and library code)"
    for want in ("code=student and library", "student_effects=student_density", "author=A. Student",
                 "scene=sod-lab-inviscid"):
        assert want in text["Keywords"] and want in text["Description"]
    assert _png_text(out / "sod_viscous.png")["Author"] == "(saved runs: library code)"
    rows = {r["run"]: r for r in manifest["results"]["runs"]}
    assert rows["mine"]["L1_rho"] == pytest.approx(load_run(base / "mine").summary["l1_errors"]["rho"],
                                                   rel=1e-14)
    assert "| mine | sod-lab-inviscid | student and library |" in (out / "results.md").read_text()


# --------------------------------------------------------------------------- the templates
def _outside_literals(text):
    """The template's lines outside literal code (a backtick fence whose info is not ``{directive}``)."""
    kept, open_fences = [], []                       # (fence, literal) of each fence not yet closed
    for line in text.splitlines():
        m = re.match(r"^\s*(`{3,}|~{3,})(.*)$", line)
        top = open_fences[-1][0] if open_fences else ""
        closes = bool(m and top and not m.group(2).strip() and m.group(1)[0] == top[0]
                      and len(m.group(1)) >= len(top))
        if open_fences and open_fences[-1][1]:       # inside literal code: only its end counts
            if closes:
                open_fences.pop()
            continue
        if closes:
            open_fences.pop()
        elif m:
            literal = not m.group(2).strip().startswith("{")
            open_fences.append((m.group(1), literal))
            if literal:
                continue
        kept.append(line)
    assert not open_fences, f"unclosed code fences {open_fences}"
    return kept


@pytest.mark.parametrize("project", ["project1", "project2"])
def test_the_templates_hold_no_reference_figure(project):
    """No figure, include or download outside literal code: only placeholders, each with its command."""
    text = (ROOT / "report" / f"{project}.md").read_text()
    lines = _outside_literals(text)
    directives = [m.group(1) for ln in lines if (m := re.match(r"^\s*(?:`{3,}|:{3,})\{([\w-]+)\}", ln))]
    assert set(directives) == {"admonition"}, directives
    prose = re.sub(r"(`{2,})(.+?)\1", "", "\n".join(lines))         # ``literal`` (roles shown as text)
    assert set(re.findall(r"\{([\w-]+)\}`[^`]+`", prose)) <= {"eq"}    # no numref, download, ...
    prose = re.sub(r"`[^`]+`", "", prose)                              # `literal`
    assert "figures/" not in prose and "reference run" not in prose.lower()
    boxes = re.findall(r"^:::\{admonition\} Your figure: .*?\(`(\w+)`\)\n(.*?)^:::$", text, re.S | re.M)
    assert sorted(name for name, _ in boxes) == sorted(F.FIGURE_SETS[project].figures)   # one box each
    for name, body in boxes:
        assert "**What it shows:**" in body and "**Axes and units:**" in body, name
        if name != "kernel":
            assert f"python -m sphcourse figures {project} report/figures/{project} --overwrite --run" in body
            assert f"```{{figure}} figures/{project}/{name}.png" in body, name


def test_the_templates_python_snippet_saves_a_run_the_figures_take(tmp_path, monkeypatch):
    """The Project 1 template's Python block, with a student's density, writes a usable run folder."""
    text = (ROOT / "report" / "project1.md").read_text()
    (code,) = re.findall(r"```python\n(.*?)```", text, re.S)
    code = code.replace('make_scene("sod-lab", snapshot_every=2)', 'make_scene("sod-lab", n_steps=2)')
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "project1.md", "exec"), {"density": naive.density})   # noqa: S102
    saved = load_run(tmp_path / "runs" / "mine")
    assert saved.code["student_effects"] == ["student_density"] and saved.author == "Your Name"

"""The report from the student's own results, end to end on the command line.

Full-length Table 1 runs (one by the library from ``python -m sphcourse run``, one with the
student's density, EOS and forces as effects, saved with ``save_run``) and small planet
runs (a relaxation; a glancing collision with the student's gravity) go through
``python -m sphcourse figures projectN OUTDIR --run DIR``: the figures the runs can give are
drawn, their provenance names library or student code and the author, the ones the runs
cannot give are skipped with the run that would, and the report templates, with their
placeholder boxes replaced by the snippets they show, build with those figures.
"""
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from test_figures import build_report, mp4_tags, page_text, pdf_info

from sphcourse.course import figures as F
from sphcourse.course.analysis import l1_errors, valid_window
from sphcourse.course.run_folder import load_run, save_run
from sphcourse.io.planet_file import write_planet
from sphcourse.scenes import make_scene
from sphcourse.scenes.initial_conditions import make_planet
from sphcourse.solver import naive
from sphcourse.solver.effects import replace_effects, student_effect
from sphcourse.solver.engine import Snapshots, run
from sphcourse.solver.gravity import gravity_numpy

ROOT = Path(__file__).resolve().parent.parent
#: the student's numpy against the library's compiled code, the same run: relative L1 difference
#: (the states agree to 1e-14, tests/test_student_effect.py; measured here <= 5.3e-14)
ROUND_OFF = 1e-11


def cli(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "sphcourse", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, timeout=900)


def _student_inviscid_scene():
    """sod-lab with the student's density, EOS and forces, the viscosity left out (alpha = beta = 0)."""
    return replace_effects(make_scene("sod-lab", snapshot_every=10), {
        "density_summation": student_effect(naive.density, needs=("x", "m", "h"), provides="rho"),
        "ideal_gas": student_effect(naive.eos, needs=("rho", "e"), provides=("p", "c"),
                                    params={"gamma": 1.4, "sound_speed": "manual"}),
        "pressure_force": student_effect(naive.accelerations, needs=("x", "v", "m", "h", "rho", "p", "c"),
                                         accumulates=("dvdt", "dedt"),
                                         params={"alpha": 0.0, "beta": 0.0, "eps": 0.1}),
        "monaghan_viscosity": None})


@pytest.fixture(scope="module")
def project1(tmp_path_factory):
    """The two saved runs in runs/, and the command's output drawn from the folder holding them."""
    base = tmp_path_factory.mktemp("p1")
    res = cli("run", "sod-lab", "--set", "snapshot_every=10", "--output", base / "runs" / "viscous")
    assert res.returncode == 0, res.stderr
    save_run(run(_student_inviscid_scene()), base / "runs" / "mine", author="A. Student")
    out = base / "report" / "figures" / "project1"
    res = cli("figures", "project1", out, "--run", base / "runs")
    assert res.returncode == 0, res.stderr
    return base, out, res.stdout, json.loads((out / "manifest.json").read_text())


def test_project1_draws_what_the_runs_give_and_says_what_they_cannot(project1):
    base, out, stdout, manifest = project1
    made = ["oscillation_history", "sod_comparison", "sod_inviscid", "sod_viscous", "wave_diagram"]
    listed = sorted(f for o in manifest["outputs"] for f in o["files"])
    assert listed == sorted([f"{n}.{e}" for n in made for e in ("pdf", "png")]
                            + ["shock_tube.gif", "shock_tube.mp4", "results.md"])
    assert sorted(p.name for p in out.iterdir()) == sorted(listed + ["manifest.json"])
    skipped = [ln for ln in stdout.splitlines() if ln.startswith("skipped ")]
    assert [ln.split(":")[0] for ln in skipped] == ["skipped kernel", "skipped viscosity_settings",
                                                    "skipped sod_classic"]
    assert "python -m sphcourse run sod --output runs/classic" in skipped[2]
    assert "python -m sphcourse run sod-lab --set alpha=1 --set beta=0" in skipped[1]


def test_project1_numbers_are_those_of_the_students_run(project1):
    base, out, _, manifest = project1
    rows = {r["run"]: r for r in manifest["results"]["runs"]}
    assert rows["viscous"]["code"] == "library" and rows["viscous"]["L1_rho"] <= 0.02   # as test_sod.py
    assert rows["viscous"]["L1_rho"] == pytest.approx(
        load_run(base / "runs" / "viscous").summary["l1_errors"]["rho"], rel=1e-14)
    # the student's run with Pi = 0 is sorted as the inviscid one and matches the library's
    library = l1_errors(run(make_scene("sod-lab-inviscid")))
    assert rows["mine"]["code"] == "student" and rows["mine"]["scene"] == "sod-lab"
    for k in ("rho", "v", "p", "e"):
        assert rows["mine"][f"L1_{k}"] == pytest.approx(library[k], rel=ROUND_OFF), k
    assert rows["mine"]["OM"] > 5 * rows["viscous"]["OM"]          # the ringing without viscosity
    results = (out / "results.md").read_text()
    assert "| mine | sod-lab | student |" in results
    assert rows["mine"]["window"] == pytest.approx(list(valid_window(run(make_scene("sod-lab-inviscid")))))
    assert "the window where its exact solution holds" in results


def test_project1_provenance_names_whose_code_and_the_author(project1):
    base, out, _, manifest = project1
    prov = {o["name"]: o["provenance"] for o in manifest["outputs"]}
    (mine,) = prov["sod_inviscid"]["runs"]
    assert mine["code"] == "student" and mine["author"] == "A. Student"
    assert mine["student_effects"] == ["student_density", "student_eos", "student_accelerations"]
    assert mine["replaced_effects"] == {"density_summation": "student_density", "ideal_gas": "student_eos",
                                        "pressure_force": "student_accelerations", "monaghan_viscosity": None}
    assert mine["run_folder"] == str(base / "runs" / "mine")
    (viscous,) = prov["sod_viscous"]["runs"]
    assert viscous["code"] == "library" and viscous["settings"] == {"snapshot_every": "10"}
    info = pdf_info(out / "sod_inviscid.pdf")
    assert json.loads(info[F.PROVENANCE_KEY]) == prov["sod_inviscid"]
    assert info["Author"] == "A. Student (saved runs: student code)"
    for want in ("code=student", "student_effects=student_density,student_eos,student_accelerations",
                 "author=A. Student", "scene=sod-lab", "N=400"):
        assert want in info["Subject"] and want in info["Keywords"], want
    assert "--run" in info["Creator"]
    tags = mp4_tags(out / "shock_tube.mp4")
    assert [r["code"] for r in json.loads(tags["description"])["runs"]] == ["library", "student"]
    assert "code=student" in tags["comment"]


def test_a_missing_run_folder_is_refused_by_the_command(tmp_path):
    res = cli("figures", "project1", tmp_path / "out", "--run", tmp_path / "nowhere")
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr.strip() == f"error: run folder {tmp_path / 'nowhere'} does not exist"
    assert not (tmp_path / "out").exists()


@pytest.fixture(scope="module")
def project2(tmp_path_factory):
    """A 200-particle relaxation and a glancing collision with the student's gravity, with snapshots."""
    base = tmp_path_factory.mktemp("p2")
    keep = Snapshots(every=3, fields=("x", "v", "h", "rho", "e"))
    relax = make_scene("planet-relax", n=200, t_end=0.4, stop_after=0.4)
    relax.outputs = keep
    save_run(run(relax), base / "runs" / "relax", author="A. Student")
    write_planet(make_planet(200), base / "planet.dat")

    def gravity(x, m, h):                        # the student's Eqns. 11-12
        acc, phi = gravity_numpy(x, m, h)
        return {"dvdt": acc, "phi": phi}

    glancing = replace_effects(make_scene("collision", file=str(base / "planet.dat"), impact_parameter=0.5,
                                          t_end=0.3), {"self_gravity": student_effect(
                                              gravity, needs=("x", "m", "h"), provides="phi",
                                              accumulates="dvdt")})
    glancing.outputs = keep
    save_run(run(glancing), base / "runs" / "glancing", author="A. Student")
    out = base / "report" / "figures" / "project2"
    res = cli("figures", "project2", out, "--run", base / "runs" / "relax",
              "--run", base / "runs" / "glancing")
    assert res.returncode == 0, res.stderr
    return base, out, res.stdout, json.loads((out / "manifest.json").read_text())


def test_project2_from_a_relaxation_and_a_student_collision(project2):
    base, out, stdout, manifest = project2
    figures = ["planet_profile", "planet_relaxation", "planet_rendering", "collision_geometry",
               "collision_glancing", "collision_conservation", "collision_final"]
    movies = ["collision_glancing_movie", "planet_relaxation_movie"]
    assert [o["name"] for o in manifest["outputs"]] == figures + movies + ["results"]
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [f"{n}.{e}" for n in figures for e in ("pdf", "png")]
        + [f"{n}.{e}" for n in movies for e in ("mp4", "gif")] + ["results.md", "manifest.json"])
    assert [s["name"] for s in manifest["skipped"]] == ["collision_head_on", "collision_head_on_movie"]
    assert stdout.count("skipped collision_head_on") == 2 and "Snapshots(every=4" in stdout
    prov = {o["name"]: o["provenance"] for o in manifest["outputs"]}
    (glancing,) = prov["collision_glancing"]["runs"]
    assert glancing["code"] == "student and library" and glancing["student_effects"] == ["student_gravity"]
    assert glancing["scene"] == "planet-collision" and glancing["N"] == 2 * make_planet(200).n
    assert prov["planet_profile"]["runs"][0]["code"] == "library"
    author = pdf_info(out / "collision_glancing.pdf")["Author"]
    assert author == "A. Student (saved runs: student and library code)"
    (row,) = manifest["results"]["collisions"]
    # measured 4.4e-17 with the student's numpy gravity (2.7e-17 with the library's): round-off
    assert row["code"] == "student and library" and row["momentum_change"] < 1e-14
    assert 0.99 <= row["bound_mass_fraction"] <= 1.0                  # long before the impact
    assert abs(row["energy_drift"]) < 1e-3                           # measured -5.2e-5


def _fill_template(text, project, present):
    """The template with each figure box whose figure exists replaced by the snippet it shows."""
    def box(m):
        name = m.group(1)
        snippet = re.search(r"````markdown\n(.*?)````", m.group(0), re.S)
        return snippet.group(1).replace("Your caption.", f"My {name}.") if name in present else m.group(0)

    text = re.sub(r"^:::\{admonition\} Your figure: .*?\(`(\w+)`\)\n.*?^:::$", box, text, flags=re.S | re.M)
    return re.sub(r"^:::\{admonition\} Your table.*?^:::$",
                  f"```{{include}} figures/{project}/results.md\n```", text, flags=re.S | re.M)


def test_the_templates_build_with_the_students_figures_pasted_in(project1, project2, tmp_path):
    book = tmp_path / "report"
    shutil.copytree(ROOT / "report", book, ignore=shutil.ignore_patterns("_build", "figures"))
    shutil.copytree(ROOT / "book" / "_ext", tmp_path / "book" / "_ext")
    for project, out in (("project1", project1[1]), ("project2", project2[1])):
        shutil.copytree(out, book / "figures" / project)
        present = {p.stem for p in out.glob("*.png")}
        path = book / f"{project}.md"
        path.write_text(_fill_template(path.read_text(), project, present))
    res = build_report(book, tmp_path)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    for project, out in (("project1", project1[1]), ("project2", project2[1])):
        page, text = page_text(book / "_build" / "html" / f"{project}.html")
        shown = sorted(set(re.findall(r'src="_images/(\w+)\.png"', page)))
        assert shown == sorted(p.stem for p in out.glob("*.png")), project
        assert text.count("Your figure:") == len(F.FIGURE_SETS[project].figures) - len(shown)
        assert "student" in text                                          # the included results.md

"""`python -m sphcourse figures`: every file of both projects' reference figures, with its
provenance; the report templates build as a fresh clone has them (without figures). The
figures drawn from a student's saved runs (``--run``) are tested in tests/test_run_folder.py
and tests/test_report_from_run.py.

Project 2 runs in full when the chapters' runs are in the run cache (CI builds the book
first with the same ``SPHCOURSE_CACHE``, so the figures reuse the book's runs) and with
``--quick`` (shortened runs, same files, marked "quick preview") otherwise, so that the test
stays short on a cold cache.
"""
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from sphcourse import __version__
from sphcourse.course import figures as F

ROOT = Path(__file__).resolve().parent.parent


def cli(*args):
    return subprocess.run([sys.executable, "-m", "sphcourse", *args], capture_output=True, text=True,
                          cwd=ROOT)


def _pdf_string(data, i):
    """The PDF string object starting at data[i] (literal '(...)' or hex '<...>')."""
    if data[i:i + 1] == b"<":
        j = data.index(b">", i)
        raw = bytes.fromhex(data[i + 1:j].decode())
        return raw[2:].decode("utf-16-be") if raw[:2] == b"\xfe\xff" else raw.decode("latin-1")
    assert data[i:i + 1] == b"("
    out, depth, k = bytearray(), 1, i + 1
    escapes = {b"n": b"\n", b"r": b"\r", b"t": b"\t", b"b": b"\b", b"f": b"\f"}
    while True:
        c = data[k:k + 1]
        if c == b"\\":
            nxt = data[k + 1:k + 2]
            out += escapes.get(nxt, nxt)
            k += 2
            continue
        if c == b"(":
            depth += 1
        elif c == b")":
            depth -= 1
            if depth == 0:
                return out.decode("latin-1")
        out += c
        k += 1


def pdf_info(path):
    """The document information entries of a PDF that matplotlib wrote."""
    data = Path(path).read_bytes()
    info = {}
    for key in ("Title", "Author", "Subject", "Keywords", "Creator", F.PROVENANCE_KEY):
        m = re.search(rb"/" + key.encode() + rb"\s*([(<])", data)
        if m:
            info[key] = _pdf_string(data, m.start(1))
    return info


def mp4_tags(path):
    import imageio_ffmpeg

    res = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-v", "error", "-i", str(path),
                          "-f", "ffmetadata", "-"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    tags = {}
    for line in res.stdout.splitlines():        # ffmetadata escapes = ; # \ and newlines with "\"
        parts, cur, k = [], "", 0
        while k < len(line):
            if line[k] == "\\" and k + 1 < len(line):
                cur += line[k + 1]
                k += 2
                continue
            if line[k] == "=" and not parts:
                parts.append(cur)
                cur = ""
            else:
                cur += line[k]
            k += 1
        if parts:
            tags[parts[0]] = cur
    return tags


def check_outputs(out, project):
    """Every file of the set is there, and each figure and movie carries its provenance."""
    from PIL import Image

    fs = F.FIGURE_SETS[project]
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["project"] == project
    revision = manifest["git_revision"]           # (the checkout may move on while the test runs)
    assert revision == "unknown" or re.fullmatch(r"[0-9a-f]{12}(\+modified)?", revision)
    if (ROOT / ".git").exists():
        assert revision != "unknown"
    assert manifest["sphcourse_version"] == __version__
    listed = sorted([f for o in manifest["outputs"] for f in o["files"]] + ["manifest.json"])
    assert listed == fs.files()
    kinds = {o["name"]: o["kind"] for o in manifest["outputs"]}
    assert [n for n, k in kinds.items() if k == "figure"] == list(fs.figures)
    assert [n for n, k in kinds.items() if k == "movie"] == list(fs.movies)
    for o in manifest["outputs"]:
        prov = o["provenance"]
        assert prov["figure"] == o["name"] and prov["git_revision"] == revision
        assert o["caption"]
        runs = prov["runs"]
        for r in runs:
            assert {"scene", "kernel", "N", "integrator", "settings", "t_final", "steps"} <= set(r)
        want = [f"sphcourse={__version__}", f"git={revision}"]
        if runs:
            want += [f"scene={runs[0]['scene']}", f"kernel={runs[0]['kernel']}", f"N={runs[0]['N']}",
                     f"integrator={runs[0]['integrator']}"]
        else:
            want += ["scene=n/a", "N=n/a", "integrator=n/a"]
        if o["kind"] == "figure":
            info = pdf_info(out / f"{o['name']}.pdf")
            for w in want:
                assert w in info["Subject"] and w in info["Keywords"], (o["name"], w, info)
            assert json.loads(info[F.PROVENANCE_KEY]) == prov
            assert f"sphcourse {__version__} (git {revision})" in info["Creator"]
            with Image.open(out / f"{o['name']}.png") as im:
                assert im.info["dpi"][0] >= F.PNG_DPI - 1
                assert im.size[0] >= 1500
                for w in want:
                    assert w in im.text["Description"] and w in im.text["Keywords"]
                assert json.loads(im.text[F.PROVENANCE_KEY]) == prov
        elif o["kind"] == "movie":
            tags = mp4_tags(out / f"{o['name']}.mp4")
            assert all(w in tags["comment"] for w in want), tags
            assert json.loads(tags["description"]) == prov
            with Image.open(out / f"{o['name']}.gif") as im:
                assert im.n_frames >= 2
                comment = im.info["comment"].decode()
                assert all(w in comment for w in want)
    return manifest


@pytest.fixture(scope="module")
def figure_dirs(tmp_path_factory):
    """Both commands, started together (they are independent; two cores halve the wait).

    project1 writes into a folder that already holds a student's file: refused without
    --overwrite, and that file is left alone with it.
    """
    base = tmp_path_factory.mktemp("report")
    p1 = base / "figures" / "project1"
    p1.mkdir(parents=True)
    (p1 / "my_notes.md").write_text("mine\n")
    refused = cli("figures", "project1", str(p1))
    assert refused.returncode == 2 and "--overwrite" in refused.stderr
    assert sorted(p.name for p in p1.iterdir()) == ["my_notes.md"]
    full = F.project2_cached()
    p2 = base / "figures" / "project2"
    procs = [subprocess.Popen([sys.executable, "-m", "sphcourse", "figures", *args], cwd=ROOT,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for args in (("project1", str(p1), "--overwrite"),
                          ("project2", str(p2), *([] if full else ["--quick"])))]
    for proc in procs:
        out, err = proc.communicate(timeout=900)
        assert proc.returncode == 0, err
    return p1, p2, full


@pytest.fixture(scope="module")
def project1_dir(figure_dirs):
    return figure_dirs[0]


@pytest.fixture(scope="module")
def project2_dir(figure_dirs):
    return figure_dirs[1], figure_dirs[2]


def test_project1_writes_every_file_with_provenance(project1_dir):
    names = sorted(p.name for p in project1_dir.iterdir())
    assert names == sorted(F.FIGURE_SETS["project1"].files() + ["my_notes.md"])
    assert (project1_dir / "my_notes.md").read_text() == "mine\n"      # --overwrite left it alone
    manifest = check_outputs(project1_dir, "project1")
    assert manifest["quick"] is False
    prov = {o["name"]: o["provenance"] for o in manifest["outputs"]}
    assert [r["scene"] for r in prov["sod_comparison"]["runs"]] == ["sod-lab", "sod-lab-inviscid"]
    assert prov["sod_viscous"]["runs"][0] | {"settings": None} == {
        "label": "viscosity on", "scene": "sod-lab", "settings": None, "kernel": "cubic", "N": 400,
        "dim": 1, "integrator": "leapfrog", "t_final": pytest.approx(0.2), "steps": 40}
    rows = {r["run"]: r for r in manifest["results"]["runs"]}
    assert rows["sod-lab (viscosity on)"]["L1_rho"] <= 0.02                 # as tests/test_sod.py
    results = (project1_dir / "results.md").read_text()
    assert "| sod-lab (viscosity on) |" in results
    # every L1 is taken where the exact solution holds, and the table says where
    assert rows["sod-lab (viscosity on)"]["window"] == pytest.approx([-0.31836, 0.35448], abs=1e-5)
    assert "| -0.318 < x < 0.354 |" in results and "the window where its exact solution holds" in results


def test_project2_writes_every_file_with_provenance(project2_dir):
    out, full = project2_dir
    assert sorted(p.name for p in out.iterdir()) == F.FIGURE_SETS["project2"].files()
    manifest = check_outputs(out, "project2")
    assert manifest["quick"] is (not full)
    prov = {o["name"]: o["provenance"] for o in manifest["outputs"]}
    glancing = prov["collision_glancing"]["runs"][0]
    assert glancing["scene"] == "collision" and glancing["N"] == 2070
    assert glancing["settings"]["impact_parameter"] == 0.5 and glancing["kernel"] == "cubic"
    assert [r["scene"] for r in prov["planet_relaxation"]["runs"]] == ["planet-evolve", "planet-relax"]
    if not full:
        assert "quick preview" in pdf_info(out / "collision_final.pdf")["Subject"]


def test_stamp_is_drawn_under_the_figure_unless_switched_off(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from PIL import Image

    heights = {}
    for stamp in (True, False):
        w = F._Writer(tmp_path, "project1", stamp, False)
        fig, ax = plt.subplots(figsize=(3, 2))
        ax.plot([0, 1], [0, 1])
        ax.set(xlabel="x (m)", ylabel="y (m)")
        w.figure(fig, f"f{stamp}", "A test figure.", [])
        with Image.open(tmp_path / f"f{stamp}.png") as im:
            heights[stamp] = im.size[1]
        assert "scene=n/a" in pdf_info(tmp_path / f"f{stamp}.pdf")["Subject"]
    assert heights[True] > heights[False]            # the stamp is a line below the axes


def test_bad_figure_commands_exit_2(tmp_path):
    res = cli("figures", "project3", str(tmp_path / "x"))
    assert res.returncode == 2 and "invalid choice" in res.stderr
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "a.txt").write_text("x")
    res = cli("figures", "project2", str(tmp_path / "full"))
    assert res.returncode == 2 and "already holds files" in res.stderr
    assert sorted(p.name for p in (tmp_path / "full").iterdir()) == ["a.txt"]


def test_git_revision_outside_a_checkout(tmp_path):
    assert F.git_revision(tmp_path) == "unknown"
    rev = F.git_revision()
    assert rev == "unknown" or re.fullmatch(r"[0-9a-f]{12}(\+modified)?", rev)


def build_report(book, cwd):
    """`jupyter-book build BOOK -W -n --keep-going` (HTML); the completed process."""
    return subprocess.run([sys.executable, "-c", "from jupyter_book.cli.main import main; main()",
                           "build", str(book), "-W", "-n", "--keep-going"],
                          capture_output=True, text=True, cwd=cwd, timeout=300)


def page_text(path):
    """The text of a built HTML page's main part, tags removed."""
    import html

    page = Path(path).read_text()
    return page, html.unescape(re.sub(r"<[^>]+>", "", page[page.index("<main"):page.index("</main>")]))


def test_report_templates_build_from_a_fresh_clone(tmp_path):
    """`jupyter-book build report/` (HTML, warnings as errors) as a fresh clone has it: no figures.

    The templates hold no figure: each figure's place is a box saying what it shows and
    the command that draws it from the student's own run.
    """
    book = tmp_path / "report"
    shutil.copytree(ROOT / "report", book, ignore=shutil.ignore_patterns("_build", "figures"))
    # the report's MathJax helper finds the course's book/_ext two levels up
    shutil.copytree(ROOT / "book" / "_ext", tmp_path / "book" / "_ext")
    res = build_report(book, tmp_path)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    html = book / "_build" / "html"
    for project in ("project1", "project2"):
        page, text = page_text(html / f"{project}.html")
        for section in ("Introduction", "Theory", "Results", "Discussion", "Conclusion", "Appendix"):
            assert f">{section}<" in page
        assert "<img" not in page and "<video" not in page                    # no figure at all
        assert text.count("Your figure:") == len(F.FIGURE_SETS[project].figures)
        assert f"python -m sphcourse figures {project} report/figures/{project} --overwrite --run" in text
    assert (html / "_static" / "mathjax" / "es5" / "tex-chtml.js").is_file()   # math offline

"""The benchmark harness runs (``python -m benchmarks --quick``) and its answers are right.

No timing is asserted here (timing claims live in ``benchmarks/results.md``, measured by
the full run); what is checked is that every section runs and writes its results, that the
library and the numpy reference inside the benchmark agree, and that the tree's accuracy,
which does not depend on the machine, is what the tables claim. The book's Performance
page shows the tables and what they mean, and leaves the development record (commit
hashes, targets, load averages) to the end of ``benchmarks/results.md``.
"""
import html
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

#: the whole file runs with the tests that read the built site (last, after the build in CI):
#: one of its tests reads the built Performance page, and xdist keeps a file's tests together;
#: the benchmarks' parallel regions also measure best with no book build beside them
pytestmark = pytest.mark.site

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    proc = subprocess.run([sys.executable, "-m", "benchmarks", "--quick", "--out", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads((out / "results.json").read_text()), (out / "results.md").read_text()


def test_every_section_runs_and_is_reported(quick):
    res, md = quick
    for key in ("sod_vs_reference", "scaling", "sph_3d", "gravity"):
        assert key in res, key
    for heading in ("library against numpy broadcasting", "Time per step against particle number",
                    "3-D SPH step", "Threads: the same steps", "Brute-force pair rate",
                    "Tree vs brute force", "Parallel speed-up of brute force"):
        assert heading in md, heading


def test_library_and_numpy_reference_agree(quick):
    res, _ = quick
    assert res["sod_vs_reference"]["max_abs_difference"] < 1e-10


def test_thread_table_has_every_statistic(quick):
    res, _ = quick
    threads = res["sph_3d"]["threads"]
    assert threads
    for row in threads.values():
        assert row["steps_timed"] > 0
        for key in ("speedup", "speedup_min", "speedup_median", "reference_speedup"):
            assert row[key] > 0, key
        for q in ("min", "p10", "median"):
            assert row["one_thread_step_s"][q] > 0 and row["all_threads_step_s"][q] > 0
        assert row["one_thread_step_s"]["min"] <= row["one_thread_step_s"]["p10"] <= \
            row["one_thread_step_s"]["median"]


def test_tree_error_falls_with_theta_and_meets_the_target_at_half(quick):
    res, _ = quick
    rows = res["gravity"]["tree"]["rows"]
    errors = [r["median_error"] for r in sorted(rows, key=lambda r: r["theta"])]
    assert errors == sorted(errors)
    half = next(r for r in rows if r["theta"] == 0.5)
    assert half["median_error"] < 1e-3


# --- the Performance page speaks to students (issue 18 item 6) ----------------------------
BOOK_PAGE = ROOT / "book" / "performance.md"
BUILT_PAGE = ROOT / "_build" / "html" / "book" / "performance.html"

#: what belongs in benchmarks/results.md's development record, never on the page
DEVELOPMENT_ONLY = {
    "a commit hash": r"(?<![\w.+-])(?=[0-9a-f]*[a-f])(?=[0-9a-f]*[0-9])[0-9a-f]{7,40}(?![\w+-])",
    "a target": r"(?i)\btargets?\b",
    "a load average": r"(?i)\bload averages?\b",
    "git history": r"(?i)\bcommits?\b|\bgit (show|log|checkout)\b|\bworktree\b",
}

INCLUDE = re.compile(r"^```\{include\}\s+(\S+)\s*\n((?::[\w-]+:.*\n)*)```", re.M)


def _included(path, options):
    """The text an ``{include}`` directive puts on the page, its start-after / end-before applied."""
    text = path.read_text()
    opts = dict(re.findall(r"^:([\w-]+):\s*(.*?)\s*$", options, re.M))
    assert set(opts) <= {"start-after", "end-before"}, opts
    if "start-after" in opts:
        assert opts["start-after"] in text, f"{path.name} lacks {opts['start-after']!r}"
        text = text.split(opts["start-after"], 1)[1]
    if "end-before" in opts:
        assert opts["end-before"] in text, f"{path.name} lacks {opts['end-before']!r}"
        text = text.split(opts["end-before"], 1)[0]
    return text


def page_source_with_includes(page=BOOK_PAGE):
    """The Markdown of the page with every included file's shown part in place."""
    src = page.read_text()
    return INCLUDE.sub(lambda m: _included((page.parent / m.group(1)).resolve(), m.group(2)), src)


def development_history_in(text):
    """The kinds of development history found in ``text``, with the first match of each."""
    found = {}
    for what, pattern in DEVELOPMENT_ONLY.items():
        m = re.search(pattern, text)
        if m:
            found[what] = m.group(0)
    return found


def test_the_history_patterns_catch_what_the_page_used_to_show():
    old = ("(commit `142b310`) ... `git show 8aa7dc2:benchmarks/collision.md` ...\n"
           "Target: all threads >= 1.8x one thread (2 cores) at every N >= 4000: met.\n"
           "Load average 1.04, 1.15, 1.17 at the start")
    assert set(development_history_in(old)) == set(DEVELOPMENT_ONLY)
    assert development_history_in("| 97336 | 167.4 | 5.82e+05 | 2.12e-01 | 1035 | 2026-12-14 |") == {}


def test_performance_page_shows_no_development_history():
    text = page_source_with_includes()
    assert "{include}" not in text                                 # every include resolved
    for shown in ("library against numpy broadcasting", "3-D SPH step", "Threads: the same steps",
                  "Tree vs brute force", "glancing collision", "Smoothing lengths at that time"):
        assert shown in text, shown                                # the tables are on the page
    assert "python -m benchmarks" in text and "ratio" in text
    assert development_history_in(text) == {}


def page_part_end():
    """The line of results.md before which the Performance page includes it."""
    (marker,) = re.findall(r"```\{include\} \.\./benchmarks/results\.md\n:end-before: (.+)\n```",
                           BOOK_PAGE.read_text())
    return marker


def test_a_fresh_run_writes_the_record_after_the_page_part(quick):
    _, md = quick
    shown, record = md.split(page_part_end())
    assert "Tree vs brute force" in shown and development_history_in(shown) == {}
    assert "Target" in record and "Load average" in record and "142b310" in record


def test_results_md_keeps_the_record_after_the_page_part():
    md = (ROOT / "benchmarks" / "results.md").read_text()
    shown, record = md.split(page_part_end())
    assert development_history_in(shown) == {}
    assert set(development_history_in(record)) == set(DEVELOPMENT_ONLY)
    assert record.count("Target") >= 5 and "142b310" in record and "8aa7dc2" in record


def test_results_md_is_rewritten_from_results_json_unchanged(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "benchmarks", "--from-json",
                           str(ROOT / "benchmarks" / "results.json"), "--out", str(tmp_path)],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert (tmp_path / "results.md").read_text() == (ROOT / "benchmarks" / "results.md").read_text()
    assert not (tmp_path / "results.json").exists()                 # nothing measured, nothing else written


def test_built_performance_page_shows_no_development_history():
    if not BUILT_PAGE.is_file():      # checked when the test runs: CI builds the book beside the tests
        if os.environ.get("SPHCOURSE_REQUIRE_SITE") == "1":
            pytest.fail("the book is not built (_build/html) and SPHCOURSE_REQUIRE_SITE=1 requires it")
        pytest.skip("the book is not built (_build/html)")
    page = BUILT_PAGE.read_text()
    article = re.search(r"<article\b.*</article>", page, re.S)    # the page's own text, no sidebar
    body = re.sub(r"<(script|style)\b.*?</\1>", " ", article.group(0) if article else page, flags=re.S)
    text = html.unescape(re.sub(r"<[^>]+>", " ", body))
    assert "Tree vs brute force" in text
    assert development_history_in(text) == {}


def test_planet_step_benchmark_table_and_refusals(tmp_path):
    """The planet-step benchmark's table from a result (with and without SWIFT), and a bad --swift."""
    if str(ROOT) not in sys.path:            # the benchmarks live beside the package, not in it
        sys.path.insert(0, str(ROOT))
    from benchmarks import planet_step

    course = {"particles": 2070, "steps": 257, "t_end_s": 2816.0, "wall_time_s": 7.5, "ms_per_step": 29.2,
              "evaluations": 258, "parts_ms_per_evaluation": {"self_gravity": 13.0, "density_h_solve": 8.0},
              "gravity": {"method_used": "brute"}}
    ind = {**course, "steps": 28, "evaluations": 295, "wall_time_s": 4.0}
    result = {"runs": {"quiet": {"sphcourse": course, "sphcourse_individual": ind,
                                 "swift": {"wall_time_s": 2.5}},
                       "one other busy process": {"sphcourse": course}}}
    text = planet_step._table(result)
    assert "| quiet | 257, 7.50 s | 28 (295), 4.00 s | 2.50 s | 3.00 | 1.60 |" in text
    assert "| one other busy process | 257, 7.50 s | not run | not run | — | — |" in text
    assert "global steps: self_gravity 13.00 ms, density_h_solve 8.00 ms" in text
    assert "gravity by brute" in text
    assert "individual steps: self_gravity 13.00 ms" in text
    with pytest.raises(SystemExit, match="not an executable file"):
        planet_step.main(["--swift", str(tmp_path / "nothing"), "--out", str(tmp_path)])
    for bad in (["--file", str(tmp_path / "p.dat"), "--particles", "500"], ["--particles", "50"]):
        with pytest.raises(SystemExit):                 # argparse's error: exit status 2
            planet_step.main(bad + ["--out", str(tmp_path), "--work", str(tmp_path / "w")])
    assert not (tmp_path / "w").exists() and not list(tmp_path.glob("planet_step*"))
    with planet_step._Busy(True) as busy:            # the busy process runs, and is stopped after
        assert busy.proc.is_alive()
    assert not busy.proc.is_alive()


def test_time_bins_benchmark_on_a_short_collision(tmp_path, monkeypatch):
    """The time-bin benchmark's numbers on a short collision, its table, and its refusals."""
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    from benchmarks import time_bins
    from sphcourse import scenes

    real = scenes.make_scene
    monkeypatch.setattr(scenes, "make_scene", lambda name: real(name, t_end=0.3))    # 0.3 contact times
    res = time_bins.measure("planet-collision", 5)
    rows = res["rows"]
    assert len(rows) >= 3 and rows[0]["t"] == 0.0
    for r in rows:                    # the limiter only shortens steps: more evaluations, never fewer
        assert 0 < r["fraction_raw"] <= r["fraction_limited"] <= 1.0 and r["dt_median_over_min"] >= 1.0
    assert 0 < res["over_the_run"]["fraction_raw"] <= res["over_the_run"]["fraction_limited"] <= 1.0
    text = time_bins.markdown(res)
    assert "`planet-collision` (2070 particles" in text and "with the limiter (factor 4)" in text
    with pytest.raises(SystemExit, match="fixed time step"):
        time_bins.measure("sod-lab", 5)
    with pytest.raises(SystemExit):
        time_bins.main(["--every", "0", "--out", str(tmp_path)])
    assert not list(tmp_path.glob("time_bins*"))


def test_individual_steps_benchmark_on_a_short_collision(tmp_path, monkeypatch):
    """Both ways of stepping a short collision, the table, and the refusal of a fixed step."""
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    from benchmarks import individual_steps
    from sphcourse import scenes

    real = scenes.make_scene
    monkeypatch.setattr(scenes, "make_scene", lambda name: real(name, t_end=0.3))    # 0.3 contact times
    res = individual_steps.measure("planet-collision", 1)
    g, h = res["ways"]["global"], res["ways"]["individual"]
    assert g["updates_fraction"] == 1.0 and 0 < h["updates_fraction"] <= 1.0
    assert h["steps"] <= g["steps"] and len(g["wall_times_s"]) == len(h["wall_times_s"]) == 1
    assert 0 < g["bound_mass_fraction"] <= 1 and res["speed_up"] > 0
    text = individual_steps.markdown(res)
    assert "| global | " in text and " system steps |" in text and "times as fast" in text
    with pytest.raises(SystemExit, match="fixed time step"):
        individual_steps.measure("sod-lab", 1)
    with pytest.raises(SystemExit):
        individual_steps.main(["--repeats", "0", "--out", str(tmp_path)])
    assert not list(tmp_path.glob("individual_steps*"))

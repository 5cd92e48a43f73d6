"""The 24-h outcome study (benchmarks/outcome_study.py), its committed result; the SWIFT cross-check's skip.

A tiny study (planets of 234 particles, 0.2 h) runs here in seconds; the committed
``benchmarks/outcome_study.json`` is checked for what chapter 11 reads from it, and its
stored final states for giving back the stored outcome.
"""
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from sphcourse.course.outcome import outcome_measures

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:            # the benchmarks live beside the package, not in it
    sys.path.insert(0, str(ROOT))
from benchmarks import outcome_study, swift_crosscheck  # noqa: E402

STUDY = ROOT / "benchmarks" / "outcome_study.json"


def test_a_tiny_study_runs_keeps_its_runs_and_continues(tmp_path, capsys):
    args = ["--n", "150", "--hours", "0.2", "--work", str(tmp_path / "work"), "--out", str(tmp_path)]
    assert outcome_study.main(args) == 0
    result = json.loads((tmp_path / "outcome_study.json").read_text())
    run = result["runs"]["n150"]
    assert run["particles"] == 468 and result["hours"] == 0.2
    o = run["outcome"]
    assert o["bound_mass_fraction"] + o["escaping_mass_fraction"] == pytest.approx(1.0, abs=1e-12)
    assert o["n_remnant"] + o["n_disk"] + o["n_escaping"] == 468
    hist = run["outcome_history"]
    assert hist["t"][0] == 0.0 and hist["t"][-1] == pytest.approx(720.0)
    assert set(hist) == {"t", *outcome_study.HISTORY_KEYS}
    assert run["relax"]["target"]["stopped_by"] and run["collision"]["steps"] > 0
    assert run["wall_time_total_s"] > run["collision"]["wall_time_s"] > 0
    assert (tmp_path / "outcome_study.md").read_text().count("| n150 |") == 1
    assert not (tmp_path / "outcome_states").exists()         # only the book's runs keep their state
    capsys.readouterr()
    assert outcome_study.main(args) == 0                       # a finished run is not run again
    assert "n150: done before, kept" in capsys.readouterr().err
    with pytest.raises(SystemExit, match="holds runs to 0.2 h, not 1.0 h"):
        outcome_study.main(["--n", "150", "--hours", "1", "--work", str(tmp_path / "work"),
                            "--out", str(tmp_path)])


@pytest.fixture(scope="module")
def study():
    if not STUDY.exists():
        pytest.fail(f"{STUDY} is missing: python -m benchmarks.outcome_study --book writes it")
    return json.loads(STUDY.read_text())


def test_the_committed_study_has_what_chapter_11_reads(study):
    assert study["hours"] == 24.0 and {"equal", "unequal"} <= set(study["runs"])
    sweep = sorted((r for k, r in study["runs"].items() if k.startswith("n")), key=lambda r: r["particles"])
    assert len(sweep) >= 4                                     # at least four particle numbers
    for r in study["runs"].values():
        o = r["outcome"]
        assert r["collision"]["t_end"] == pytest.approx(86400.0)
        assert o["remnant_mass_fraction"] + o["disk_mass_fraction"] + o["escaping_mass_fraction"] == \
            pytest.approx(1.0, abs=1e-12)
        assert len(r["outcome_history"]["t"]) >= 10 and r["uncommitted_changes"] is False
    unequal = study["runs"]["unequal"]
    assert unequal["n_impactor"] < unequal["n_target"]
    assert unequal["mass_ratio"] == pytest.approx(0.5, rel=1e-12)


@pytest.mark.parametrize("name", ["equal", "unequal"])
def test_the_stored_final_states_give_the_stored_outcome(study, name):
    from sphcourse.course.student import benchmark_state

    st = benchmark_state(name)
    run = study["runs"][name]
    assert st["t"] == pytest.approx(86400.0) and st["m"].size == run["particles"]
    again = outcome_measures(st["x"], st["v"], st["m"], st["h"], rho=st["rho"],
                             rho_surface=run["rho_surface"])
    for key in ("n_remnant", "n_disk", "n_escaping", "iterations"):
        assert again[key] == run["outcome"][key], key
    for key in ("disk_mass_fraction", "remnant_radius", "remnant_oblateness"):
        assert again[key] == pytest.approx(run["outcome"][key], rel=1e-12), key


def test_swift_crosscheck_skips_without_a_binary(capsys, tmp_path):
    assert swift_crosscheck.main(["--out", str(tmp_path / "x.json")]) == 0
    assert "skipped, no SWIFT binary given" in capsys.readouterr().out
    assert not (tmp_path / "x.json").exists()
    with pytest.raises(SystemExit, match="not an executable file"):
        swift_crosscheck.main(["--swift", str(tmp_path / "nothing"), "--out", str(tmp_path / "x.json")])


def test_the_committed_swift_comparison_has_its_provenance():
    path = ROOT / "benchmarks" / "swift_crosscheck.json"
    if not path.exists():
        pytest.fail(f"{path} is missing: python -m benchmarks.swift_crosscheck --swift PATH writes it")
    result = json.loads(path.read_text())
    assert result["swift"]["configure"] and "--with-hydro=planetary" in result["swift"]["configure"]
    for case in ("planet", "collision"):
        c = result["cases"][case]
        n = len(c["course"]["at"])
        assert n >= 5 and all(len(c["swift"][s]["at"]) == n for s in swift_crosscheck.SOFTENINGS)
        times = np.array([row["t"] for row in c["swift"]["median"]["at"]])
        course_times = np.array([row["t"] for row in c["course"]["at"]])
        # the course's state nearest each SWIFT snapshot: within one step (measured at most 27 s)
        assert np.all(np.abs(course_times - times) < 60.0)

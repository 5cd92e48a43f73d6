"""sphcourse.course.study: Pareto front, cache hits and invalidation, unstable settings."""
import json

import numpy as np
import pytest

from sphcourse.course import study
from sphcourse.course.study import pareto_front, sweep

TINY = {"n_left": 40, "dt": 0.02, "n_steps": 3}


def test_pareto_front():
    times = np.array([1.0, 2.0, 3.0, 1.5, 4.0])
    errors = np.array([0.5, 0.2, 0.3, 0.6, 0.1])
    assert pareto_front(times, errors) == [0, 1, 4]


def test_sweep_measures_and_caches(tmp_path, monkeypatch):
    monkeypatch.setenv("SPHCOURSE_CACHE", str(tmp_path))
    s1 = sweep("sod-lab", grid={"alpha": [0.5, 1.0]}, base=TINY, repeats=2, progress=False)
    assert [r["settings"] for r in s1.rows] == [{"alpha": 0.5}, {"alpha": 1.0}]
    for r in s1.rows:
        assert r["error"] > 0 and r["wall_time"] > 0 and len(r["wall_times"]) == 2
        assert r["steps"] == 3 and r["compile_time"] >= 0
    files = sorted((tmp_path / "study").glob("*.json"))
    assert len(files) == 2
    # a second sweep is served from the cache: poison the files and see the poison come back
    for f in files:
        row = json.loads(f.read_text())
        row["error"] = -1.0
        f.write_text(json.dumps(row))
    s2 = sweep("sod-lab", grid={"alpha": [0.5, 1.0]}, base=TINY, repeats=2, progress=False)
    assert all(r["error"] == -1.0 for r in s2.rows)
    # changed settings or changed code: measured again
    s3 = sweep("sod-lab", grid={"alpha": [0.5]}, base={**TINY, "beta": 0.5}, repeats=2, progress=False)
    assert s3.rows[0]["error"] > 0
    monkeypatch.setattr(study, "code_version", lambda: "something-else")
    s4 = sweep("sod-lab", grid={"alpha": [0.5, 1.0]}, base=TINY, repeats=2, progress=False)
    assert all(r["error"] > 0 for r in s4.rows)


def test_unstable_settings_are_recorded_not_fatal(tmp_path, monkeypatch):
    monkeypatch.setenv("SPHCOURSE_CACHE", str(tmp_path))
    s = sweep("sod-lab", settings=[{"eta": 1.3}, {"n_steps": 2}], repeats=1, progress=False)
    bad, good = s.rows
    assert "unstable" in bad and "simulation unstable" in bad["unstable"]
    assert len(s.stable) == 1 and s.stable[0] is good
    assert "unstable" in s.to_markdown()
    assert s.cheapest(1.0) is good and s.cheapest(1e-9) is None


def test_bad_arguments():
    with pytest.raises(ValueError, match="needs a grid"):
        sweep("sod-lab", progress=False)
    with pytest.raises(ValueError, match="unknown metric"):
        sweep("sod-lab", settings=[TINY], metric="L2(rho)", cache=False, progress=False, repeats=1)

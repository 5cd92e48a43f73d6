"""The benchmark harness runs (``python -m benchmarks --quick``) and its answers are right.

No timing is asserted here (timing claims live in ``benchmarks/results.md``, measured by
the full run); what is checked is that every section runs and writes its results, that the
library and the numpy reference inside the benchmark agree, and that the tree's accuracy,
which does not depend on the machine, is what the tables claim.
"""
import json
import subprocess
import sys
from pathlib import Path

import pytest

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

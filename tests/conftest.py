"""Shared test set-up: the thread-count fixture, and the tests left out without numba's compiler."""
from __future__ import annotations

import os
import time
from pathlib import Path

import numba
import pytest
from threadcheck import need_two_threads

#: Test files that need numba's compiled code to finish in reasonable time: with
#: ``NUMBA_DISABLE_JIT=1`` each ran more than 100 s on the 2-core development machine
#: (2026-12-16; they run 3-D scenes, planets, subprocesses or the whole CLI). The coverage
#: run (``.ci/coverage``) runs the other unit tests that way and leaves these out; the normal
#: test run (compiled) runs everything.
NEEDS_JIT_FILES = frozenset({
    "test_benchmarks.py", "test_checkpoint.py", "test_cli.py", "test_collision.py",
    "test_determinism.py", "test_engine.py", "test_figures.py", "test_gravity.py",
    "test_neighbours.py", "test_planet_evolution.py", "test_registries.py", "test_stress.py",
    "test_three_d.py", "test_student_effect.py", "test_whole_solver.py", "test_site.py",
    "test_student_versions.py", "test_student_versions_project2.py", "test_report_from_run.py",
    "test_agg_build.py",
})


#: The course's notebooks hold their solutions: a step of the student path that falls back
#: to the library's version (``sphcourse.course.steps.use_yours``) is an error in the notebook
#: tests (the kernels nbval starts inherit this). tests/test_student_versions.py unsets it
#: for the student versions, where the fallbacks are the point.
os.environ.setdefault("SPHCOURSE_EXPECT_SOLUTIONS", "1")


def pytest_collection_modifyitems(config, items):
    """Run the tests that read the built site last; mark :data:`NEEDS_JIT_FILES` ``needs_jit``.

    CI builds the book while the tests run (``.ci/run``): the tests marked ``site`` go to the
    end of the order (the same on every xdist worker; ``--no-loadscope-reorder`` in
    ``pyproject.toml`` keeps xdist from putting the files with many tests first), so that
    everything else runs beside the build, and each of them waits for it
    (:func:`pytest_runtest_setup`).
    """
    items.sort(key=lambda item: item.get_closest_marker("site") is not None)   # stable
    if not numba.config.DISABLE_JIT:
        return
    mark = pytest.mark.needs_jit
    for item in items:
        if Path(str(item.fspath)).name in NEEDS_JIT_FILES:
            item.add_marker(mark)


#: Set by ``.ci/run`` while the book builds beside the tests: the file the build writes its
#: exit status into when it ends. A test marked ``site`` waits for it (at most
#: ``SPHCOURSE_SITE_WAIT_S`` seconds, default 1800) and fails when the build failed.
SITE_WAIT = os.environ.get("SPHCOURSE_SITE_WAIT")


def pytest_runtest_setup(item):
    """Wait for the book build that CI runs beside the tests before a test that reads the site."""
    if SITE_WAIT is None or item.get_closest_marker("site") is None:
        return
    status = Path(SITE_WAIT)
    deadline = time.monotonic() + float(os.environ.get("SPHCOURSE_SITE_WAIT_S", "1800"))
    while not status.is_file():
        if time.monotonic() > deadline:
            pytest.fail(f"the book build beside the tests did not end ({status} not written)",
                        pytrace=False)
        time.sleep(2)
    rc = status.read_text().strip()
    if rc != "0":
        pytest.fail(f"the book build failed (exit status {rc}): this test reads the built site",
                    pytrace=False)


@pytest.fixture
def two_threads():
    """For a test comparing 1 and 2 threads: skip unless numba can run two; restore the count after."""
    need_two_threads()
    saved = numba.get_num_threads()
    yield
    numba.set_num_threads(saved)

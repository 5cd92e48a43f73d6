"""Shared test set-up: the thread-count fixture, and the tests left out without numba's compiler."""
from __future__ import annotations

import os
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
})


#: The course's notebooks hold their solutions: a step of the student path that falls back
#: to the library's version (``sphcourse.course.steps.use_yours``) is an error in the notebook
#: tests (the kernels nbval starts inherit this). tests/test_student_versions.py unsets it
#: for the student versions, where the fallbacks are the point.
os.environ.setdefault("SPHCOURSE_EXPECT_SOLUTIONS", "1")


def pytest_collection_modifyitems(config, items):
    """Mark the tests of :data:`NEEDS_JIT_FILES` ``needs_jit`` when the compiler is off."""
    if not numba.config.DISABLE_JIT:
        return
    mark = pytest.mark.needs_jit
    for item in items:
        if Path(str(item.fspath)).name in NEEDS_JIT_FILES:
            item.add_marker(mark)


@pytest.fixture
def two_threads():
    """For a test comparing 1 and 2 threads: skip unless numba can run two; restore the count after."""
    need_two_threads()
    saved = numba.get_num_threads()
    yield
    numba.set_num_threads(saved)

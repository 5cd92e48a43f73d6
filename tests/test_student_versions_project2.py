"""The student versions of Project 2's chapters (09-13) run with the library standing in.

The test itself is :func:`test_student_versions.run_student_version`; this file exists so
that pytest-xdist's ``--dist loadfile`` puts the two projects' runs on different workers.
"""
import pytest
from test_student_versions import NOTEBOOKS, PROJECT1, run_student_version

PROJECT2 = [p for p in NOTEBOOKS if p not in PROJECT1]


def test_both_halves_cover_every_notebook():
    assert sorted(PROJECT1 + PROJECT2) == NOTEBOOKS and PROJECT2


@pytest.mark.parametrize("path", PROJECT2, ids=lambda p: p.name)
def test_student_version_runs_with_the_library_standing_in(path, tmp_path):
    """Solutions removed, in a folder outside the course: the chapter still runs."""
    run_student_version(path, tmp_path)

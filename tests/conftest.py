"""Shared test set-up: the thread-count fixture, and the tests left out without numba's compiler."""
from __future__ import annotations

import numba
import pytest
from threadcheck import need_two_threads


@pytest.fixture
def two_threads():
    """For a test comparing 1 and 2 threads: skip unless numba can run two; restore the count after."""
    need_two_threads()
    saved = numba.get_num_threads()
    yield
    numba.set_num_threads(saved)

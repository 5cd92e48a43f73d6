"""Helpers for the tests that compare one thread with two: skip honestly, and prove two ran.

A thread-count test passes vacuously when numba has one thread (a 1-core runner) or
compiles nothing (``NUMBA_DISABLE_JIT=1``): then ``need_two_threads`` skips it, with the
reason. Where it does run, ``threads_used(n)`` sets numba to ``n`` threads and returns how
many distinct threads a ``prange`` loop really ran on, so the test can assert it.
"""
from __future__ import annotations

import numba
import numpy as np
import pytest


def need_two_threads() -> None:
    """Skip the calling test, with the reason, unless numba can run two threads."""
    if numba.config.DISABLE_JIT:
        pytest.skip("NUMBA_DISABLE_JIT=1: prange runs serially, there is no second thread to compare")
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip(f"numba has {numba.config.NUMBA_NUM_THREADS} thread (a 1-core runner?): "
                    "1 and 2 threads cannot be compared")


@numba.njit(parallel=True, cache=False)
def _probe(n):
    ids = np.empty(n, np.int64)
    work = np.empty(n)
    for i in numba.prange(n):
        acc = 0.0
        for k in range(20000):                 # enough work per item that every thread gets some
            acc += np.sqrt(k + i)
        work[i] = acc
        ids[i] = numba.get_thread_id()
    return ids, work


def count_threads() -> int:
    """How many distinct threads a prange runs on now (numba's current thread count).

    The largest count of a few tries: a work-stealing threading layer (tbb) may let one
    thread take every item of a single short loop.
    """
    seen = 0
    for _ in range(5):
        ids, _work = _probe(64)
        seen = max(seen, len(set(ids.tolist())))
        if seen >= numba.get_num_threads():
            break
    return seen


def threads_used(n_threads: int) -> int:
    """Set numba to ``n_threads`` threads; how many distinct threads a prange then runs on."""
    numba.set_num_threads(n_threads)
    assert numba.get_num_threads() == n_threads
    return count_threads()

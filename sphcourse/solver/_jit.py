"""The one place where numba compilation flags are set.

Every compiled kernel in :mod:`sphcourse` is decorated with :func:`jit` or
:func:`jit_parallel`, so the flags below apply to the whole library:

* ``cache=True`` — compiled machine code is stored next to the sources and
  reused by the next Python process (the first call of a session costs a few
  seconds; later sessions start fast);
* ``fastmath=False`` — no reassociation of floating-point sums, so results do
  not depend on compiler whims;
* ``error_model="numpy"`` — a float division by zero gives inf or nan as in numpy
  instead of raising ``ZeroDivisionError``. Python's model puts a test and a branch
  in front of every division, which keeps LLVM from vectorising any loop that
  divides; the results of divisions by non-zero numbers are the same in both models;
* parallel loops (``prange``) only write to per-particle slots, never reduce
  into a shared accumulator, so results are independent of the thread count;
* one exception to ``fastmath=False``, :data:`SUM_FASTMATH` = ``{"reassoc"}``, for the
  pair sums of gravity (the brute force and the tree's node and leaf sums): without
  reassociation LLVM cannot keep a sum over j in several vector registers, and the loop
  runs at scalar speed. (Adding ``contract``, or ``contract``, ``arcp`` and ``afn``, was
  measured too: no gain beyond the machine's noise on ``python -m benchmarks.gravity``.) Only
  reassociation is allowed — no ``nnan``/``ninf`` (the state checks need NaN and inf),
  no ``afn``/``arcp`` (no approximate square roots or reciprocals), no ``contract``.
  Each particle's sum is still done by one thread, by one compiled loop, so the result
  does not depend on the thread count; it can differ in the last bits between machines
  of different vector widths;
* ``OMP_WAIT_POLICY=PASSIVE`` (unless the environment sets it already; it must be set
  before numba starts its OpenMP threads): a thread that waits for the next parallel
  region sleeps instead of spinning. With one core busy with another process, spinning
  threads took that core's time from the thread that had work: the default collision
  (``python -m benchmarks.planet_step``) ran 11.5-13.2 s beside one busy process with
  spinning threads and 7.0-7.5 s with sleeping ones, against 4.1-5.7 s on the quiet
  machine either way (the machine's noise).
"""
from __future__ import annotations

import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numba  # noqa: E402  (after the environment it reads when its threads start)

FASTMATH = False
#: the fast-math flags of the pair sums that need reassociation to vectorise (see above)
SUM_FASTMATH = frozenset({"reassoc"})
CACHE = True
ERROR_MODEL = "numpy"


def jit(func=None, **overrides):
    """Compile ``func`` in nopython mode with the library's flags."""
    opts = dict(cache=CACHE, fastmath=FASTMATH, error_model=ERROR_MODEL, nogil=True)
    opts.update(overrides)
    if func is None:
        return lambda f: numba.njit(**opts)(f)
    return numba.njit(**opts)(func)


def jit_parallel(func=None, **overrides):
    """Like :func:`jit`, with ``parallel=True`` so ``numba.prange`` loops run on all cores."""
    return jit(func, parallel=True, **overrides)


prange = numba.prange

#: below this many particles the serial twin of a parallel kernel is used: starting
#: the thread pool costs more than it saves, and on a busy 2-core machine a parallel
#: region can stall for a scheduler time slice (measured: ~30 ms per call).
PARALLEL_MIN_N = 2000


def serial_and_parallel(func, **overrides):
    """Compile ``func`` (which uses ``prange``) twice: serial and parallel.

    The serial copy gets its own name so numba's on-disk cache keeps the two apart;
    ``overrides`` (e.g. ``fastmath=SUM_FASTMATH``) apply to both.
    Returns ``(serial_dispatcher, parallel_dispatcher)``.
    """
    import types

    clone = types.FunctionType(func.__code__, func.__globals__, func.__name__ + "_serial",
                               func.__defaults__, func.__closure__)
    clone.__qualname__ = func.__qualname__ + "_serial"
    clone.__module__ = func.__module__
    clone.__doc__ = func.__doc__
    return jit(clone, **overrides), jit_parallel(func, **overrides)


#: the same for loops that do little arithmetic per element (copies, updates, checks and
#: totals over the particles): memory-bound, they gain from a second thread only on large
#: arrays, while every parallel region costs ~10 us to start (measured: the per-step checks
#: at 4096 particles were slower in parallel than serial)
PARALLEL_MIN_STREAM = 32768


def pick(serial, parallel, n, min_n=PARALLEL_MIN_N):
    """The parallel dispatcher for ``n >= min_n`` particles, else the serial one."""
    return parallel if n >= min_n else serial

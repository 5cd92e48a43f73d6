"""Resources up front: the memory a scene will need, checked before anything is allocated.

:func:`estimate_memory` adds up what a run (or a planet placement) holds at its peak,
from the particle count alone: the particle fields and their copies, the neighbour
lists from the expected neighbour count, the self-gravity arrays and tree, the
placement's scratch arrays, the history and the kept snapshots. :func:`check_memory`
compares that with the memory the system has available (:func:`available_memory`:
``MemAvailable`` of ``/proc/meminfo``, a cgroup limit if lower, else ``os.sysconf``)
and refuses with both numbers (:class:`MemoryGuardError`) when it does not fit, so
``make_planet(100_000_000_000)`` is refused at once instead of growing until the system
kills it. ``force=True`` (or the :func:`forced` context, which ``make_scene(...,
force=True)`` uses) lets a request through for users who know better.

How good the estimate is: the estimate over the measured peak increase of the resident
memory (``ru_maxrss`` after the run minus the resident memory before it, with imports,
compilation and a small warm-up run of the same scene done; a fresh interpreter per case;
the 2-core development machine, numba compiled with a warm cache, 2026-12; ``python -m
benchmarks.memory`` measures them again):

======================================================  ========  ===========  ========
case                                                    estimate  measured     ratio
======================================================  ========  ===========  ========
``sod-lab``, ``n_left = 100_000`` (125 000 particles)   122 MiB   94 MiB       1.29
``sod-lab``, ``n_left = 200_000`` (250 000 particles)   235 MiB   187-233 MiB  1.0-1.25
``sod-lab``, ``n_left = 1_000_000`` (1.25 M particles)  1.12 GiB  792-825 MiB  1.4
``planet-relax``, ``n = 5000`` (5923 particles, brute)  32 MiB    16-25 MiB    1.3-2.0
``planet-relax``, ``n = 5000``, ``gravity = "tree"``    34 MiB    14-17 MiB    2.0-2.4
``planet-relax``, ``n = 50_000``, tree                  212 MiB   147-161 MiB  1.3-1.45
``planet-relax``, ``n = 200_000``, tree                 588 MiB   400-406 MiB  1.45
``make_planet(5000)``                                   29 MiB    14 MiB       2.1
``make_planet(200_000)``                                447 MiB   292-300 MiB  1.5
======================================================  ========  ===========  ========

(the tubes with ``cfl = 0.3``, 20 steps at ``n_left = 100_000``, 40 for the others; the
planets 5 steps). The estimate
errs on the safe side, by 1.3-1.5 for large runs, where it matters; the spread of the
measured numbers is the allocator's (the same run measured 187 and 233 MiB; with
``MALLOC_MMAP_THRESHOLD_=131072`` it is reproducible, 160 MiB). For the default ``sod-lab``
(400 particles) the run's own memory is below the noise of the interpreter and the fixed
8 MiB of the estimate dominate.

Imports: :mod:`sphcourse.solver.engine` (for :class:`~sphcourse.solver.engine.SceneError`).
"""
from __future__ import annotations

import contextlib
import contextvars
import math
import os
from collections.abc import Iterator
from dataclasses import dataclass, field

from sphcourse.solver.errors import SceneError

__all__ = ["MemoryGuardError", "MemoryEstimate", "expected_neighbours", "estimate_memory",
           "available_memory", "check_memory", "forced", "format_bytes"]

#: float64 fields of the run state per particle: 9 scalars + 3 vectors of ``dim`` components
_SCALAR_FIELDS, _VECTOR_FIELDS = 9, 3

#: bytes per particle of the index arrays a neighbour search keeps besides the lists
#: (offsets, positions, counts, cell of, order, cell starts: int64; the sorted positions and h)
_LIST_BOOKKEEPING = 160

#: candidates per neighbour of evenly spaced particles: the 5^d half-size cells the cell
#: list scans over the volume of the search sphere (1-D 5/4, 2-D 6.25/pi, 3-D 15.6/4.19)
_CANDIDATES = {1: 1.25, 2: 1.99, 3: 3.73}

#: the most list entries per particle the cell-list builder reserves (its stretch cap), the
#: number of blocks it cuts the particles into, and the size of a (transparent) huge page
_STRETCH_CAP, _BLOCKS, _HUGE_PAGE = 512, 32, 2 * 2**20

#: bytes per list entry a pair-based search ("kdtree", "brute") adds: the pairs (int64 i, j),
#: their sorted copy, the squared distances and the int64 lists before their int32 copy
_PAIR_SEARCH_ENTRY = 40

#: rows of the distance matrix the "brute" search holds at once (``brute_pairs``' block)
_BRUTE_BLOCK = 2048

#: scratch bytes per particle of a placement (arrays alive at its peak)
PLACEMENT_BYTES = {"sea": 200, "lattice": 250, "plummer": 250, "cubic": 48}

#: bytes per recorded step of the history (8 lists of floats and momentum vectors, the dts,
#: and their arrays at the end): measured 519 B a step on a 1-D tube (tracemalloc's peak)
_HISTORY_STEP = 600

#: the margin of ``density_and_h``'s gather lists (times the current h) counted: its default
#: is 1.15, and a list that an h outgrows is searched again up to 1.3 times as far
_SOLVE_MARGIN = 1.3

#: what the allocator holds beyond the live arrays of a run (freed blocks it keeps, huge
#: pages partly used): measured +0-25 % on the peak of a run over its first steps
_SLACK = 1.2

#: bytes a run needs whatever its size (the threads' scratch, the compiled kernels' first
#: allocations, page granularity): ~5 MiB measured on planets of 5000 particles
_OVERHEAD = 8 * 2**20

_FORCE: contextvars.ContextVar[bool] = contextvars.ContextVar("sphcourse_force_memory", default=False)


class MemoryGuardError(SceneError):
    """A request would need more memory than is available; ``needed`` and ``available`` in bytes."""

    def __init__(self, message: str, needed: int, available: int):
        super().__init__(message)
        self.needed = needed
        self.available = available


@dataclass(frozen=True)
class MemoryEstimate:
    """The estimated peak memory of a run or placement, in bytes, by part.

    ``parts`` maps "fields", "neighbour lists", "gravity", "placement", "history",
    "snapshots" and "overhead" (a fixed 8 MiB) to bytes (parts of zero bytes are left out).
    """

    n: int
    dim: int
    parts: dict[str, int] = field(default_factory=dict)

    @property
    def total(self) -> int:
        """All parts together (bytes)."""
        return int(sum(self.parts.values()))

    def describe(self) -> str:
        """One line: the total and its largest parts, e.g. ``"1.2 GiB (fields 0.5 GiB, ...)"``."""
        parts = sorted(self.parts.items(), key=lambda kv: -kv[1])
        inner = ", ".join(f"{k} {format_bytes(v)}" for k, v in parts)
        return f"{format_bytes(self.total)} ({inner})" if inner else format_bytes(self.total)


def format_bytes(n: float) -> str:
    """A byte count with a binary unit and three significant digits: ``"10.7 GiB"``."""
    n = float(n)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} EiB"     # pragma: no cover (the loop returns)


def expected_neighbours(dim: int, eta: float, support: float = 2.0) -> float:
    r"""Mean neighbour count of particles at spacing ``h / eta``: the volume of radius ``support * h``.

    In ``dim`` dimensions a particle with :math:`h = \eta\,\Delta x` sees
    :math:`2\,s\,\eta` (1-D), :math:`\pi (s\eta)^2` (2-D) or :math:`\tfrac43\pi (s\eta)^3`
    (3-D) neighbours within :math:`s h` (:math:`s` = ``support``): 57.9 for the planets'
    ``eta = 1.2`` with the cubic spline.
    """
    r = float(support) * float(eta)
    return {1: 2.0 * r, 2: math.pi * r * r}.get(int(dim), 4.0 / 3.0 * math.pi * r ** 3)


def _field_bytes(n, dim, run):
    """The particle fields: the run state, the last good state, the scene's particles, temporaries."""
    if not run:        # a placement's result: positions, velocities, m, rho, p, h and the solve's copies
        return 8 * n * (2 * dim + 10)
    state = _SCALAR_FIELDS + _VECTOR_FIELDS * dim
    # state and last good state; the scene's Particles (x, v, m, h, e); the integrator's
    # half-step v and e; the EOS's and the effects' per-particle temporaries
    return 8 * n * (2 * state + (2 * dim + 3) + (dim + 1) + 4)


def _builder_buffer(n, nb, dim, candidates):
    """Resident bytes of the cell-list builder's buffer for ``n`` particles of ``nb`` neighbours.

    The builder reserves for each of its (at most 32) blocks the block's candidates (half
    of them in 3-D), at most :data:`_STRETCH_CAP` a particle, as int32 slots, and writes
    ``nb`` a particle from the start of the block's stretch: resident are the written
    slots and, the buffer being in huge pages, up to a 2 MiB page more per block.
    """
    reserved = 4.0 * n * min(nb * candidates * (0.5 if dim == 3 else 1.0), _STRETCH_CAP)
    blocks = min(_BLOCKS, -(-n // 64))
    return min(reserved, 4.0 * n * nb + blocks * _HUGE_PAGE)


def _list_bytes(n, dim, nb, run, solve_h, search, skin, candidates):
    """The neighbour lists at their peak (bytes): the larger of a rebuild and an h solve.

    A rebuild of the run's lists holds the old lists, the new ones and the builder's
    buffer; the h solve (``solve_h``) holds the run's lists and its own gather lists
    (searched 1.15 times as far by default, up to 1.3 times after a rebuild: counted at 1.3)
    with their buffer.
    """
    nb_sym = nb * (1.0 + skin) ** dim if run else 0.0
    nb_gather = nb * _SOLVE_MARGIN ** dim if solve_h else 0.0
    if nb_sym == 0 and nb_gather == 0:
        return 0
    cand = _CANDIDATES.get(dim, 3.73) if candidates is None else float(candidates)
    rebuild = n * 8.0 * nb_sym + _builder_buffer(n, nb_sym, dim, cand) if run else 0.0
    solve = (n * (4.0 * (nb_sym + nb_gather) + 40) + _builder_buffer(n, nb_gather, dim, cand)
             if solve_h else 0.0)
    total = max(rebuild, solve) + n * _LIST_BOOKKEEPING
    if search != "cell":
        total += n * _PAIR_SEARCH_ENTRY * max(nb_sym, nb_gather)
    if search == "brute":
        total += min(_BRUTE_BLOCK, n) * n * 17.0      # the block's float64 distances, a temporary, a mask
    return int(total)


def _gravity_bytes(n, gravity):
    """Self-gravity: copies of x, m, h, the accelerations and potential; the tree and its nodes."""
    if gravity is None:
        return 0
    total = 80 * n
    if gravity == "tree":
        # tree order and its scratch (int64), the particles in tree order (5 floats and 4 h^2),
        # at most n/2 nodes of ranges, sides, parents, moments and the walk's table
        total += n * (16 + 48) + (n // 2 + 64) * (32 + 26 * 8 + 16)
    return int(total)


def estimate_memory(n: int, dim: int = 3, *, neighbours: float | None = None, eta: float = 1.3,
                    support: float = 2.0, search: str = "cell", skin: float = 0.0,
                    candidates: float | None = None, run: bool = True,
                    solve_h: bool = False, gravity: str | None = None, placement: str | None = None,
                    steps: int = 0, snapshots: int = 0) -> MemoryEstimate:
    """The peak memory a run of ``n`` particles (or a placement of them) will need.

    Parameters
    ----------
    n : int
        Number of particles (any size: nothing is allocated).
    dim : int
        Dimension of the positions (1, 2 or 3).
    neighbours : float, optional
        Expected mean neighbour count per particle in the run's (symmetric) lists; None:
        :func:`expected_neighbours` of ``dim``, ``eta`` and ``support``.
    eta, support : float
        Smoothing-length factor (h = eta * spacing) and kernel support in units of h.
    search : str
        Neighbour search: "cell", "kdtree" or "brute" (the last two hold the pairs too,
        "brute" a block of the distance matrix).
    skin : float
        Verlet skin of the lists (their radius is ``(1 + skin)`` times larger).
    candidates : float, optional
        Candidates the cell list tests per neighbour found; None: the value for evenly
        spaced particles (:data:`_CANDIDATES`). Cells follow the largest h, so particles
        of very different h (a planet: ~8 in 3-D) test more.
    run : bool
        Count a run: the state, its copies and the run's neighbour lists. False: only the
        particles a placement returns (with ``solve_h``: and its density solve).
    solve_h : bool
        The density and h are solved together (``density_h_solve``, ``make_planet``):
        gather lists of up to 1.3 times the search radius.
    gravity : {None, "brute", "tree"}
        Self-gravity method.
    placement : str, optional
        A placement's scratch arrays: a key of :data:`PLACEMENT_BYTES`.
    steps : int
        Steps the history will record (0 when not known in advance: an adaptive step).
    snapshots : int
        Snapshots the run keeps (each x, v, rho, p, e).

    Returns
    -------
    MemoryEstimate
        Bytes by part; ``.total`` and ``.describe()``.
    """
    n, dim = int(n), int(dim)
    nb = expected_neighbours(dim, eta, support) if neighbours is None else float(neighbours)
    parts = {"overhead": _OVERHEAD,
             "fields": _field_bytes(n, dim, run),
             "neighbour lists": _list_bytes(n, dim, nb, run, solve_h, search, float(skin), candidates),
             "gravity": _gravity_bytes(n, gravity),
             "placement": PLACEMENT_BYTES.get(placement, 0) * n,
             "history": _HISTORY_STEP * max(int(steps), 0),
             "snapshots": 8 * n * (2 * dim + 3) * max(int(snapshots), 0)}
    # the allocator's slack on the arrays that come and go with every step
    return MemoryEstimate(n, dim, {k: int(v if k in ("history", "overhead") else v * _SLACK)
                                   for k, v in parts.items() if v > 0})


def _meminfo_available(path="/proc/meminfo"):
    """MemAvailable in bytes from ``/proc/meminfo``, or None."""
    try:
        with open(path, encoding="ascii", errors="replace") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def _cgroup_available(root="/sys/fs/cgroup"):
    """What a cgroup (v2) memory limit leaves, in bytes, or None without a limit."""
    try:
        with open(os.path.join(root, "memory.max"), encoding="ascii") as fh:
            limit = fh.read().strip()
        if limit == "max":
            return None
        with open(os.path.join(root, "memory.current"), encoding="ascii") as fh:
            current = int(fh.read().strip())
        return max(int(limit) - current, 0)
    except (OSError, ValueError):
        return None


def available_memory() -> tuple[int, str] | None:
    """The memory available to new allocations, in bytes, and where the number came from.

    ``MemAvailable`` of ``/proc/meminfo`` (Linux), lowered to what a cgroup (v2) memory
    limit leaves; else ``os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")``;
    None where neither is known (then nothing is refused).
    """
    found = []
    meminfo = _meminfo_available()
    if meminfo is not None:
        found.append((meminfo, "MemAvailable in /proc/meminfo"))
    cgroup = _cgroup_available()
    if cgroup is not None:
        found.append((cgroup, "the cgroup memory limit"))
    if not found:
        try:
            pages, size = os.sysconf("SC_AVPHYS_PAGES"), os.sysconf("SC_PAGE_SIZE")
            if pages > 0 and size > 0:
                found.append((pages * size, "os.sysconf"))
        except (ValueError, OSError, AttributeError):
            pass
    return min(found) if found else None


@contextlib.contextmanager
def forced(on: bool = True) -> Iterator[None]:
    """Within this context :func:`check_memory` lets every request through (``on=True``).

    ``make_scene(name, ..., force=True)`` builds its scene inside it, so the scene
    factories (and the ``make_planet`` they call) need no ``force`` parameter of their own.
    """
    token = _FORCE.set(bool(on) or _FORCE.get())
    try:
        yield
    finally:
        _FORCE.reset(token)


def check_memory(what: str, n: int, dim: int = 3, *, force: bool = False,
                 **estimate: object) -> MemoryEstimate:
    """Refuse ``what`` (a MemoryGuardError) when its estimated memory exceeds the available memory.

    Parameters
    ----------
    what : str
        What is asked for, as the message names it (``"make_planet(n=100000000000)"``).
    n, dim, **estimate
        Passed to :func:`estimate_memory`.
    force : bool
        Let the request through whatever the estimate (also inside :func:`forced`).

    Returns
    -------
    MemoryEstimate
        The estimate, when the request is let through.

    Raises
    ------
    MemoryGuardError
        With the estimate and the available memory, both in the message and as attributes.
    """
    est = estimate_memory(n, dim, **estimate)
    if force or _FORCE.get():
        return est
    avail = available_memory()
    if avail is None or est.total <= avail[0]:
        return est
    parts = ", ".join(f"{k} {format_bytes(v)}" for k, v in sorted(est.parts.items(), key=lambda kv: -kv[1]))
    raise MemoryGuardError(
        f"{what} needs an estimated {format_bytes(est.total)} of memory ({parts}), but only "
        f"{format_bytes(avail[0])} is available ({avail[1]}); ask for fewer particles (or steps), "
        "or pass force=True (on the command line --force) to try anyway", est.total, avail[0])

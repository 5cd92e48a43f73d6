r"""Neighbour search: every pair of particles closer than a radius.

SPH sums run only over particles inside a kernel's support, so a code needs
the list of pairs :math:`(i, j)` with :math:`|\mathbf{x}_i - \mathbf{x}_j|
\le R`. Three interchangeable methods sit in the registry :data:`SEARCHES`:

``"brute"``
    numpy broadcasting over all :math:`N^2` pairs, as the manual's tip
    suggests. Simple and obviously right, but it needs :math:`O(N^2)` memory
    and time.
``"cell"``
    a compiled cell list (linked-cell method): particles are binned into
    cubes of side :math:`\ge R/2`, and only the :math:`5^d` surrounding cells
    are searched, in one parallel pass. :math:`O(N + \text{pairs})` memory and
    time. The default. For :func:`neighbour_lists` with a few much larger smoothing
    lengths (ejecta in near-vacuum) it searches on two levels: the cell list among the
    particles with h below a cut, and a search around each of the others in a grid sized
    by the cut (see :func:`neighbour_lists`).
``"kdtree"``
    :class:`scipy.spatial.cKDTree` ``query_pairs``.

All methods apply the same test, :math:`\sum_k (x_{ik}-x_{jk})^2 \le R^2`
in float64, so they return identical pairs — also for pairs exactly at the
radius and for particles sitting on top of each other.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from sphcourse.solver._jit import PARALLEL_MIN_N, jit, prange, serial_and_parallel
from sphcourse.solver.kernels import _dist2

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

__all__ = ["Pairs", "Neighbours", "SEARCHES", "find_pairs", "neighbour_lists", "as_positions"]


class Pairs(NamedTuple):
    """Neighbour pairs ``(i[k], j[k])`` with ``i < j``, sorted by ``i`` then ``j``."""

    i: np.ndarray
    j: np.ndarray

    def __len__(self):  # number of pairs, not the tuple length
        return int(self.i.size)

    @property
    def n_pairs(self) -> int:
        """Number of pairs (i, j), i < j."""
        return int(self.i.size)


def as_positions(x: ArrayLike) -> np.ndarray:
    """Return positions as a C-contiguous float64 array of shape (N, d).

    A 1-D array of N coordinates is taken as N particles on a line.
    """
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2 or x.shape[1] not in (1, 2, 3):
        raise ValueError(f"positions must have shape (N,) or (N, d) with d in 1..3, got {x.shape}")
    x = np.ascontiguousarray(x)
    if not _all_finite(x.reshape(-1)):
        raise ValueError("positions contain NaN or inf")
    return x


@jit
def _all_finite(a):
    """Whether no value of the 1-D array ``a`` is NaN or inf (a - a is 0 only for finite a).

    (One compiled pass: numpy's ``isfinite(a).all()`` cost more than a 1-D search's work.)
    """
    ok = True
    for k in range(a.size):
        ok &= (a[k] - a[k]) == 0.0
    return ok


@jit
def _all_positive(a):
    """Whether every value of the 1-D array ``a`` is > 0 (NaN is not)."""
    ok = True
    for k in range(a.size):
        ok &= a[k] > 0.0
    return ok


def _check_radius(radius):
    radius = float(radius)
    if not (radius > 0 and np.isfinite(radius)):
        raise ValueError(f"search radius must be positive and finite, got {radius!r}")
    return radius


def _canonical(i, j):
    order = np.lexsort((j, i))
    return Pairs(np.ascontiguousarray(i[order], dtype=np.int64),
                 np.ascontiguousarray(j[order], dtype=np.int64))


# --- brute force (the naive twin) -------------------------------------------
def brute_pairs(x: ArrayLike, radius: float, block: int = 2048) -> Pairs:
    """All pairs within ``radius`` by numpy broadcasting (O(N^2) work).

    Rows are processed in blocks of ``block`` particles so the temporary
    distance matrix stays at ``block * N`` entries.
    """
    x = as_positions(x)
    radius = _check_radius(radius)
    r2 = radius * radius
    n, d = x.shape
    out_i, out_j = [], []
    for start in range(0, n, block):
        xi = x[start:start + block]
        d2 = (xi[:, None, 0] - x[None, :, 0]) ** 2
        for k in range(1, d):
            d2 += (xi[:, None, k] - x[None, :, k]) ** 2
        ii, jj = np.nonzero(d2 <= r2)
        ii += start
        keep = jj > ii
        out_i.append(ii[keep])
        out_j.append(jj[keep])
    if not out_i:
        return Pairs(np.zeros(0, np.int64), np.zeros(0, np.int64))
    return _canonical(np.concatenate(out_i), np.concatenate(out_j))


# --- cell list ----------------------------------------------------------------
@jit
def _bin_particles(x, radius, max_cells):
    """Bin particles into a grid of cubic cells of side >= radius.

    The grid is always 3-D internally (missing dimensions have one cell).
    Returns the grid origin, the cell side, cells per dimension, the cell of
    each particle and a counting sort: the particles of cell ``c`` are
    ``order[start[c]:start[c+1]]``, in ascending index.
    """
    n, d = x.shape
    lo = np.zeros(3)
    hi = np.zeros(3)
    for k in range(d):
        lo[k] = x[0, k]
        hi[k] = x[0, k]
    for i in range(n):
        for k in range(d):
            v = x[i, k]
            if v < lo[k]:
                lo[k] = v
            if v > hi[k]:
                hi[k] = v
    # cell side >= radius; grow it if the grid would hold far more cells than particles
    side = radius
    while True:
        total = 1.0
        for k in range(d):
            total *= np.floor((hi[k] - lo[k]) / side) + 1.0
        if total <= max_cells:
            break
        side *= 1.26
    nc = np.ones(3, np.int64)
    for k in range(d):
        nc[k] = int((hi[k] - lo[k]) / side) + 1
    ncell = nc[0] * nc[1] * nc[2]
    cell_of = np.empty(n, np.int64)
    for i in range(n):
        c = 0
        for k in range(3):
            ck = 0
            if k < d:
                ck = int((x[i, k] - lo[k]) / side)
                if ck >= nc[k]:
                    ck = nc[k] - 1
            c = c * nc[k] + ck
        cell_of[i] = c
    start = np.zeros(ncell + 1, np.int64)
    for i in range(n):
        start[cell_of[i] + 1] += 1
    for c in range(ncell):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(n, np.int64)
    for i in range(n):
        c = cell_of[i]
        order[fill[c]] = i
        fill[c] += 1
    return lo, side, nc, cell_of, start, order


@jit(inline="always")
def _insertion_sort(a, lo, hi):
    """Sort a[lo:hi] in place; the segments are short and nearly sorted already."""
    for k in range(lo + 1, hi):
        v = a[k]
        m = k - 1
        while m >= lo and a[m] > v:
            a[m + 1] = a[m]
            m -= 1
        a[m + 1] = v


@jit
def _lists_to_pairs(offsets, idx):
    """Pairs i < j, sorted by (i, j), from full neighbour lists."""
    n = offsets.size - 1
    count = 0
    for i in range(n):
        for k in range(offsets[i], offsets[i + 1]):
            if idx[k] > i:
                count += 1
    pi = np.empty(count, np.int64)
    pj = np.empty(count, np.int64)
    c = 0
    for i in range(n):
        b = c
        for k in range(offsets[i], offsets[i + 1]):
            if idx[k] > i:
                pi[c] = i
                pj[c] = idx[k]
                c += 1
        _insertion_sort(pj, b, c)
    return pi, pj


def cell_pairs(x: ArrayLike, radius: float) -> Pairs:
    """All pairs within ``radius`` with a compiled cell list (O(N + pairs))."""
    x = as_positions(x)
    radius = _check_radius(radius)
    if x.shape[0] < 2:
        return Pairs(np.zeros(0, np.int64), np.zeros(0, np.int64))
    # the solver's cell lists with h = radius and support 1: r <= (radius + radius) / 2 exactly
    n = x.shape[0]
    offsets, idx = _cell_lists(x, np.full(n, radius), 1.0, max(64, 2 * n), False)
    pi, pj = _lists_to_pairs(offsets, idx)
    return Pairs(pi, pj)


# --- k-d tree -------------------------------------------------------------------
def kdtree_pairs(x: ArrayLike, radius: float) -> Pairs:
    """All pairs within ``radius`` from :class:`scipy.spatial.cKDTree`.

    The tree is queried with a radius larger by a few ulps and its answer is
    filtered with the same squared-distance test as the other methods, so the
    three agree exactly on boundary cases.
    """
    from scipy.spatial import cKDTree

    x = as_positions(x)
    radius = _check_radius(radius)
    if x.shape[0] < 2:
        return Pairs(np.zeros(0, np.int64), np.zeros(0, np.int64))
    pairs = cKDTree(x).query_pairs(radius * (1 + 1e-12), output_type="ndarray")
    i = pairs[:, 0].astype(np.int64)
    j = pairs[:, 1].astype(np.int64)
    d2 = (x[i, 0] - x[j, 0]) ** 2
    for k in range(1, x.shape[1]):
        d2 += (x[i, k] - x[j, k]) ** 2
    keep = d2 <= radius * radius
    i, j = i[keep], j[keep]
    swap = i > j
    i[swap], j[swap] = j[swap], i[swap].copy()
    return _canonical(i, j)


SEARCHES = {
    "brute": brute_pairs,
    "cell": cell_pairs,
    "kdtree": kdtree_pairs,
}


def find_pairs(x: ArrayLike, radius: float, method: str = "cell") -> Pairs:
    """All pairs of particles closer than (or exactly at) ``radius``.

    Parameters
    ----------
    x : array_like, shape (N,) or (N, d)
        Particle positions.
    radius : float
        Search radius R (for SPH: the kernel support, e.g. 2h for the cubic spline).
    method : {"cell", "kdtree", "brute"}
        Entry of :data:`SEARCHES`.

    Returns
    -------
    Pairs
        Index arrays ``i < j`` sorted by (i, j); identical for every method.
    """
    try:
        search = SEARCHES[method]
    except (KeyError, TypeError):
        raise ValueError(
            f"unknown neighbour search {method!r}; known: {', '.join(sorted(SEARCHES))}"
        ) from None
    return search(x, radius)


# --- full neighbour lists (CSR) for the solver's parallel gather loops ----------------
def index_type(n: int) -> type[np.signedinteger]:
    """The integer type of the neighbour indices for ``n`` particles: int32 below 2**31.

    Every pair loop reads ``idx`` once per pair, so half the bytes is half the memory
    traffic of the largest array of a step (at N = 10^5 with ~58 neighbours: 23 MB instead
    of 45 MB, which also keeps it below the size from which every allocation is a fresh,
    page-faulting mapping).
    """
    return np.int32 if n < 2**31 else np.int64


class Neighbours(NamedTuple):
    """Every neighbour of every particle, as compressed lists (CSR).

    ``idx[offsets[i]:offsets[i+1]]`` are the j != i with ``r_ij <= support * (h_i + h_j) / 2``.

    The order within a list is deterministic (ascending for the "brute" and "kdtree"
    methods, the cell-list's visiting order for "cell" — on two levels, the visiting order
    among the normal particles followed by the big partners in ascending index), so a run
    is bit-for-bit reproducible, whatever the number of threads; different methods give
    the same sets, and sums that agree to round-off.

    ``offsets`` is int64; ``idx`` is int32 (int64 from 2**31 particles on, see
    :func:`index_type`).

    Each pair appears twice (in the lists of i and of j), so a loop over particles can
    gather its sums without writing to other particles' slots — which is what lets the
    effects run in parallel with results independent of the thread count.
    """

    offsets: np.ndarray
    idx: np.ndarray

    @property
    def n_pairs(self) -> int:
        """Number of pairs: each appears in two lists (symmetric mode)."""
        return int(self.idx.size // 2)

    def counts(self) -> np.ndarray:
        """Length of each particle's list."""
        return np.diff(self.offsets)


# The cell-list builder: one pass over the candidates, straight into per-block buffers.
#
# Particles are binned into cells of half the search radius (searched two cells deep: 5^3
# half-size cells hold about 42 % fewer candidates than 3^3 full-size ones) and copied in
# cell order, so the candidates of a particle are 25 contiguous runs of the sorted arrays
# ("rows": 5 cells along the last axis are neighbours in memory). The grid is cut into
# blocks of whole cells; each block writes the lists of its particles one after another
# into its own stretch of a buffer, without a separate counting pass (the old count-then-fill
# scheme tested every candidate twice). A block whose stretch turns out too small (only for
# strongly clustered particles: in 3-D the stretch holds half the block's candidates) is
# redone exactly: counted, then written into a second buffer. A last parallel copy puts the
# lists in particle order. Within a list the neighbours come in the visiting order (rows in
# cell order, each in ascending sorted position), which depends only on the positions, never
# on the number of threads or the blocks: the lists are the same as the old scheme's.

_REACH = 2          # cells of half the search radius, searched two cells deep
_MAX_ROWS = (2 * _REACH + 1) ** 2
_BLOCKS = 32        # blocks of about N / 32 particles: work for every thread, few stretch ends


@jit(inline="always")
def _rows(c, nc, start, t0, t1):
    """The candidate runs of cell c: sorted positions [t0[r], t1[r]); returns their number."""
    c2 = c % nc[2]
    c1 = (c // nc[2]) % nc[1]
    c0 = c // (nc[2] * nc[1])
    nr = 0
    for a0 in range(max(c0 - _REACH, 0), min(c0 + _REACH + 1, nc[0])):
        for a1 in range(max(c1 - _REACH, 0), min(c1 + _REACH + 1, nc[1])):
            cell0 = (a0 * nc[1] + a1) * nc[2]
            # the cells a2 = c2-2 .. c2+2 are contiguous in the sorted arrays
            lo = start[cell0 + max(c2 - _REACH, 0)]
            hi = start[cell0 + min(c2 + _REACH + 1, nc[2])]
            if hi > lo:
                t0[nr] = lo
                t1[nr] = hi
                nr += 1
    return nr


@jit(inline="always")
def _scan(s, nr, t0, t1, xs, hs, support, gather, rc2, out, p, store):
    """Neighbours of sorted particle s among the runs; returns p plus their number.

    With ``store`` their sorted positions go to out[p], out[p+1], ...

    Criterion r <= support (h_s + h_t) / 2, or r <= support h_s when ``gather``; the squared
    distance is summed over the axes in order, as in every other search. ``rc2 > 0`` is the
    squared radius when all h are equal (the same number the general criterion computes).
    """
    xs0 = xs[0]
    xs1 = xs[1]
    xs2 = xs[2]
    xi0 = xs0[s]
    xi1 = xs1[s]
    xi2 = xs2[s]
    h_s = hs[s]
    half = 0.5 * support
    rg = support * h_s
    rg2 = rg * rg
    for r in range(nr):
        for t in range(t0[r], t1[r]):
            e = xi0 - xs0[t]
            acc = e * e
            e = xi1 - xs1[t]          # missing axes are zero: adding 0.0 changes nothing
            acc += e * e
            e = xi2 - xs2[t]
            acc += e * e
            if rc2 > 0.0:
                ok = acc <= rc2
            elif gather:
                ok = acc <= rg2
            else:
                rad = half * (h_s + hs[t])
                ok = acc <= rad * rad
            if store:
                out[p] = t            # written always, kept only if ok: no branch to mispredict
            p += ok & (t != s)
    return p


def _prepare_blocks(x, h, order, nc, start, cstart, xs, hs, bound, most):
    """Per block: copy its particles in cell order and count their candidates.

    The copies are xs[k, s], hs[s] (missing axes stay 0); the count of candidates is an
    upper bound on the block's list entries; ``most`` is the most one particle has.
    """
    d = x.shape[1]
    for b in prange(cstart.size - 1):
        for s in range(start[cstart[b]], start[cstart[b + 1]]):
            i = order[s]
            for k in range(d):
                xs[k, s] = x[i, k]
            hs[s] = h[i]
        t0 = np.empty(_MAX_ROWS, np.int64)
        t1 = np.empty(_MAX_ROWS, np.int64)
        tot = 0
        top = 0
        for c in range(cstart[b], cstart[b + 1]):
            m = start[c + 1] - start[c]
            if m == 0:
                continue
            nr = _rows(c, nc, start, t0, t1)
            one = 0
            for r in range(nr):
                one += t1[r] - t0[r]
            tot += m * one
            top = max(top, one)
        bound[b] = tot
        most[b] = top


@jit
def _fill_block(b, p, end, xs, hs, nc, start, support, gather, rc2, cstart, buf, pos, cnt):
    """Lists of the particles of block b into buf[p:end]; False if that is too small.

    pos[s], cnt[s]: where the list of sorted particle s starts in buf and its length.
    (A function of its own, called from the parallel loop: compiled like serial code.)
    """
    t0 = np.empty(_MAX_ROWS, np.int64)
    t1 = np.empty(_MAX_ROWS, np.int64)
    for c in range(cstart[b], cstart[b + 1]):
        if start[c + 1] == start[c]:
            continue
        nr = _rows(c, nc, start, t0, t1)
        tot = 0
        for r in range(nr):
            tot += t1[r] - t0[r]
        if p + tot * (start[c + 1] - start[c]) > end:
            # the cell might not fit: check particle by particle (each may write tot entries)
            for s in range(start[c], start[c + 1]):
                if p + tot > end:
                    return False
                q = _scan(s, nr, t0, t1, xs, hs, support, gather, rc2, buf, p, True)
                pos[s] = p
                cnt[s] = q - p
                p = q
        else:
            for s in range(start[c], start[c + 1]):
                q = _scan(s, nr, t0, t1, xs, hs, support, gather, rc2, buf, p, True)
                pos[s] = p
                cnt[s] = q - p
                p = q
    return True


@jit
def _count_block(b, xs, hs, nc, start, support, gather, rc2, cstart, cnt):
    """List lengths of the particles of block b (the exact fallback)."""
    t0 = np.empty(_MAX_ROWS, np.int64)
    t1 = np.empty(_MAX_ROWS, np.int64)
    for c in range(cstart[b], cstart[b + 1]):
        if start[c + 1] == start[c]:
            continue
        nr = _rows(c, nc, start, t0, t1)
        for s in range(start[c], start[c + 1]):
            cnt[s] = _scan(s, nr, t0, t1, xs, hs, support, gather, rc2, cnt, 0, False)


def _fill_blocks(xs, hs, nc, start, support, gather, rc2, cstart, which, cap, buf, pos, cnt,
                 over):
    """Lists of the particles of blocks ``which[k]`` into buf[cap[k]:cap[k+1]].

    over[k] is set (and the block left unfinished) if its stretch is too small.
    """
    for k in prange(which.size):
        over[k] = not _fill_block(which[k], cap[k], cap[k + 1], xs, hs, nc, start, support,
                                  gather, rc2, cstart, buf, pos, cnt)


def _count_blocks(xs, hs, nc, start, support, gather, rc2, cstart, which, cnt):
    """List lengths of the particles of blocks ``which[k]``."""
    for k in prange(which.size):
        _count_block(which[k], xs, hs, nc, start, support, gather, rc2, cstart, cnt)


def _assemble(order, pos, cnt, redone, buf, buf2, offsets, idx):
    """Copy every list from its block's buffer to its place in particle order.

    Sorted positions become particle indices on the way.
    """
    for s in prange(order.size):
        src = buf2 if redone[s] else buf
        q = pos[s]
        o = offsets[order[s]]
        for k in range(cnt[s]):
            idx[o + k] = order[src[q + k]]


_prepare_blocks_serial, _prepare_blocks_parallel = serial_and_parallel(_prepare_blocks)
_fill_blocks_serial, _fill_blocks_parallel = serial_and_parallel(_fill_blocks)
_count_blocks_serial, _count_blocks_parallel = serial_and_parallel(_count_blocks)
_assemble_serial, _assemble_parallel = serial_and_parallel(_assemble)


@jit
def _make_blocks(start, per):
    """Cut the cells into blocks of consecutive whole cells holding >= ``per`` particles."""
    ncell = start.size - 1
    cstart = np.empty(start[ncell] // max(per, 1) + 2, np.int64)
    cstart[0] = 0
    nb = 0
    for c in range(ncell):
        if start[c + 1] - start[cstart[nb]] >= per:
            nb += 1
            cstart[nb] = c + 1
    if cstart[nb] < ncell:
        nb += 1
        cstart[nb] = ncell
    return cstart[:nb + 1].copy()


def _cell_lists(x, h, support, max_cells, gather):
    """Full neighbour lists (offsets, idx) by the cell list; see the comment above."""
    n, d = x.shape
    par = n >= PARALLEL_MIN_N
    lo, side, nc, cell_of, start, order = _bin_particles(x, 0.5 * support * float(h.max()),
                                                         max_cells)
    # the large arrays are allocated by numpy, which asks for huge pages: far fewer page
    # faults than numba's allocator when they are first written
    xs = np.zeros((3, n))
    hs = np.empty(n)
    cstart = _make_blocks(start, max(64, -(-n // _BLOCKS)))
    nb = cstart.size - 1
    bound = np.empty(nb, np.int64)
    most = np.empty(nb, np.int64)
    (_prepare_blocks_parallel if par else _prepare_blocks_serial)(x, h, order, nc, start, cstart,
                                                                  xs, hs, bound, most)
    # a block's stretch: all its candidates in 1-D and 2-D (where most candidates are
    # neighbours), half of them in 3-D (uniform particles: 27-34 % are, up to 41 % in a block
    # at the edge of a lattice whose last cell is partly filled; 3/8 made such blocks
    # overflow and be redone), at most 512 a particle. Only the pages a block writes are
    # touched, so a generous stretch costs address space, not time
    members = start[cstart[1:]] - start[cstart[:-1]]
    want = bound // 2 if d == 3 else bound
    cap = np.zeros(nb + 1, np.int64)
    np.cumsum(np.minimum(bound, np.minimum(want, 512 * members) + 256), out=cap[1:])
    pos_type = index_type(n)                              # sorted positions: half the bytes
    buf = np.empty(int(cap[-1]), pos_type)
    pos = np.empty(n, np.int64)
    cnt = np.empty(n, np.int64)
    over = np.zeros(nb, np.bool_)
    fill = _fill_blocks_parallel if par else _fill_blocks_serial
    which = np.arange(nb)
    support = float(support)
    gather = bool(gather)
    rc2 = 0.0
    if not gather and hs[0] == hs.min() == hs.max():       # one h: a fixed radius
        rad = 0.5 * support * (hs[0] + hs[0])
        rc2 = rad * rad
    fill(xs, hs, nc, start, support, gather, rc2, cstart, which, cap, buf, pos, cnt, over)
    redone = np.zeros(n, np.bool_)
    buf2 = np.zeros(0, pos_type)
    if over.any():                      # strongly clustered: count those blocks exactly
        which = np.flatnonzero(over)
        (_count_blocks_parallel if par else _count_blocks_serial)(
            xs, hs, nc, start, support, gather, rc2, cstart, which, cnt)
        cap2 = np.zeros(which.size + 1, np.int64)
        for k, b in enumerate(which):
            s0, s1 = start[cstart[b]], start[cstart[b + 1]]
            cap2[k + 1] = cap2[k] + cnt[s0:s1].sum() + most[b]   # room for the last scan
            redone[s0:s1] = True
        buf2 = np.empty(int(cap2[-1]), pos_type)
        over2 = np.zeros(which.size, np.bool_)
        fill(xs, hs, nc, start, support, gather, rc2, cstart, which, cap2, buf2, pos, cnt, over2)
        assert not over2.any()
    counts = np.empty(n, np.int64)
    counts[order] = cnt
    offsets = np.zeros(n + 1, np.int64)
    np.cumsum(counts, out=offsets[1:])
    idx = np.empty(int(offsets[-1]), index_type(n))
    (_assemble_parallel if par else _assemble_serial)(order, pos, cnt, redone, buf, buf2,
                                                      offsets, idx)
    return offsets, idx


# --- two levels: a cell list for the bulk, a second search for the few with large h ----------
#
# The cell side follows the largest h, so a handful of particles with a much larger h (ejecta
# in near-vacuum after a planetary collision: h_max / h_median ~ 20) make every cell ~20 times
# too wide and every particle scan ~20^d times too many candidates (measured: 5.6 s per step
# instead of ~0.1 s). So when h_max > _H_SPREAD * (98th percentile of h), the particles are
# split at a cut h_cut (chosen by :func:`_h_cut`):
#
# * the "normal" ones (h <= h_cut) get their lists among themselves from the cell list
#   above, run on that subset: cells sized by h_cut, not h_max;
# * every pair with a "big" particle (h > h_cut) is found by searching around each big J,
#   in a second grid of all particles (cells of side >= support * h_cut), the cells within
#   support * h_J of it. That holds every partner of J in both modes: symmetric,
#   r <= support (h_i + h_J) / 2 <= support max(h_i, h_J), a big-big pair being taken by
#   the one of larger h; gather, a normal i sees J only if r <= support h_i <= support h_cut
#   < support h_J, and a big i sees J from its own search. The candidates are tested with
#   the same squared distance (summed over the axes in order) and the same radii as in every
#   other search, so borderline pairs are decided alike.
#
# A list is then the particle's list among the normal ones (if it is normal), followed by its
# big partners in ascending index. Everything depends only on the positions and h, not on
# the number of threads. The cut: the one-level search is kept, bit for bit, unless
# h_max > 1.5 h_98 — any nearly uniform h stays there; above, a cut lower than h_98 pays
# (on the collision state the tail is smooth: h_90 = 1.8, h_98 = 3.7, h_max = 19 times the
# median; the cost is least near h_80, 0.14 s against 0.5 s at h_98 and 4-6 s for one level).

_H_SPREAD = 1.5
_CUT_PERCENTILES = (50.0, 60.0, 70.0, 80.0, 90.0, 95.0, 98.0)
_BIG_COST = 15.0


def _h_cut(h, d):
    """The cut between "normal" and "big" smoothing lengths, or None for the one-level search.

    None (the one-level cell list, unchanged) unless h_max > _H_SPREAD times the 98th
    percentile of h. Else the percentile of :data:`_CUT_PERCENTILES` with the least estimated
    cost: a normal particle scans about (h_cut / h_i)^d times its neighbour volume, a big one
    costs about _BIG_COST such units (measured on a collision state in 3-D).
    """
    h_max = float(h.max())
    if h_max <= _H_SPREAD * float(h.min()):      # h_98 >= h_min: no sort needed (every step
        return None                              # of a nearly uniform run takes this exit)
    cuts = np.percentile(h, _CUT_PERCENTILES)    # the last one is the 98th
    if h_max <= _H_SPREAD * float(cuts[-1]):
        return None
    # cost(cut) = cut^d sum_{h_i <= cut} h_i^-d + _BIG_COST (number above the cut), from
    # prefix sums over the sorted h (one sort instead of a pass over h per cut)
    hs = np.sort(h)
    below = np.cumsum(hs ** (-float(d)))
    k = np.searchsorted(hs, cuts, side="right")            # >= 1: every cut is >= h_min
    cost = cuts ** d * below[k - 1] + _BIG_COST * (h.size - k)
    return float(cuts[int(np.argmin(cost))])


@jit(inline="always")
def _axis_cells(v, r, lo, side, n):
    """Cells [c0, c1] along one axis that hold every point within r of coordinate v.

    A point passing a distance test against r differs from v by at most r (1 + a few ulps)
    along each axis, so it lies in [v - r', v + r'] with r' = r (1 + 1e-9); rounding is
    monotone, so its cell int((p - lo) / side) lies between those of v - r' and v + r'.
    """
    r = r * (1.0 + 1e-9)
    f0 = np.floor((v - r - lo) / side)
    f1 = np.floor((v + r - lo) / side)
    return int(min(max(f0, 0.0), n - 1.0)), int(min(max(f1, 0.0), n - 1.0))


@jit(inline="always")
def _big_scan(q, big, x, h, is_big, lo, side, nc, start, order, support, gather, a, b, p,
              store):
    """List entries of the pairs of big particle J = big[q]; returns p plus their number.

    The entries (a[p], b[p]), (a[p+1], b[p+1]), ... (b in the list of a) come from the
    cells within support * h_J of it; with ``store`` they are written, else only counted.

    Symmetric: a pair of two big particles is taken by the one with the larger h (ties: the
    smaller index), whose search surely holds it; a pair enters both lists. Gather: J sees k
    if r <= support h_J; a normal k sees J if r <= support h_k (a big k sees J from its own
    search). So every entry appears once.
    """
    d = x.shape[1]
    jb = big[q]
    hj = h[jb]
    rg = support * hj
    rg2 = rg * rg
    half = 0.5 * support
    l0, u0 = _axis_cells(x[jb, 0], rg, lo[0], side, nc[0])
    l1, u1 = 0, 0
    l2, u2 = 0, 0
    if d > 1:
        l1, u1 = _axis_cells(x[jb, 1], rg, lo[1], side, nc[1])
    if d > 2:
        l2, u2 = _axis_cells(x[jb, 2], rg, lo[2], side, nc[2])
    for a0 in range(l0, u0 + 1):
        for a1 in range(l1, u1 + 1):
            cell0 = (a0 * nc[1] + a1) * nc[2]
            for t in range(start[cell0 + l2], start[cell0 + u2 + 1]):
                k = order[t]
                if k == jb:
                    continue
                acc = _dist2(x, jb, k)
                hk = h[k]
                if gather:
                    if acc <= rg2:
                        if store:
                            a[p] = jb
                            b[p] = k
                        p += 1
                    if not is_big[k]:
                        rk = support * hk
                        if acc <= rk * rk:
                            if store:
                                a[p] = k
                                b[p] = jb
                            p += 1
                else:
                    if is_big[k] and (hk > hj or (hk == hj and k < jb)):
                        continue              # taken by the search around k
                    rad = half * (hj + hk)
                    if acc <= rad * rad:
                        if store:
                            a[p] = jb
                            b[p] = k
                            a[p + 1] = k
                            b[p + 1] = jb
                        p += 2
    return p


def _big_count(big, x, h, is_big, lo, side, nc, start, order, support, gather, cnt):
    """Number of list entries from the search around each big particle."""
    dummy = np.empty(0, np.int64)
    for q in prange(big.size):
        cnt[q] = _big_scan(q, big, x, h, is_big, lo, side, nc, start, order, support, gather,
                           dummy, dummy, 0, False)


def _big_fill(big, x, h, is_big, lo, side, nc, start, order, support, gather, e_start, ea,
              eb):
    """The list entries from the search around big[q] into ea, eb[e_start[q]:e_start[q+1]]."""
    for q in prange(big.size):
        _big_scan(q, big, x, h, is_big, lo, side, nc, start, order, support, gather, ea, eb,
                  e_start[q], True)


_big_count_serial, _big_count_parallel = serial_and_parallel(_big_count)
_big_fill_serial, _big_fill_parallel = serial_and_parallel(_big_fill)


@jit
def _group_entries(n, ea, eb):
    """The entries grouped by list (a stable counting sort), each list in ascending order.

    The partners of particle i are out[e_off[i]:e_off[i+1]].
    """
    e_off = np.zeros(n + 1, np.int64)
    for k in range(ea.size):
        e_off[ea[k] + 1] += 1
    for i in range(n):
        e_off[i + 1] += e_off[i]
    fill = e_off[:-1].copy()
    out = np.empty(ea.size, np.int64)
    for k in range(ea.size):
        out[fill[ea[k]]] = eb[k]
        fill[ea[k]] += 1
    for i in range(n):
        o0 = e_off[i]
        o1 = e_off[i + 1]
        if o1 - o0 <= 32:
            _insertion_sort(out, o0, o1)
        else:
            out[o0:o1] = np.sort(out[o0:o1])
    return e_off, out


def _merge_lists(sub_of, normal, sub_off, sub_idx, e_off, eb, offsets, idx):
    """Per particle: its list among the normal particles, then its big partners.

    sub_of[i] >= 0 is its place in the subset; the list is written as particle indices,
    followed by eb[e_off[i]:e_off[i+1]].
    """
    for i in prange(offsets.size - 1):
        o = offsets[i]
        s = sub_of[i]
        if s >= 0:
            for k in range(sub_off[s], sub_off[s + 1]):
                idx[o] = normal[sub_idx[k]]
                o += 1
        for k in range(e_off[i], e_off[i + 1]):
            idx[o] = eb[k]
            o += 1


_merge_lists_serial, _merge_lists_parallel = serial_and_parallel(_merge_lists)


def _two_level_lists(x, h, support, gather, h_cut):
    """Full neighbour lists (offsets, idx) for a wide spread of h; see the comment above."""
    n = x.shape[0]
    par = n >= PARALLEL_MIN_N
    is_big = h > h_cut
    normal = np.flatnonzero(~is_big)
    big = np.flatnonzero(is_big)
    m = normal.size
    if m >= 2:
        sub_off, sub_idx = _cell_lists(np.ascontiguousarray(x[normal]),
                                       np.ascontiguousarray(h[normal]), support,
                                       max(64, 2 * m), gather)
    else:
        sub_off, sub_idx = np.zeros(m + 1, np.int64), np.zeros(0, index_type(m))
    # the pairs with a big particle: a grid of all particles, cells of side >= support h_cut
    lo, side, nc, _, start, order = _bin_particles(x, support * h_cut, max(64, 2 * n))
    args = (big, x, h, is_big, lo, side, nc, start, order, support, gather)
    cnt = np.empty(big.size, np.int64)
    (_big_count_parallel if par else _big_count_serial)(*args, cnt)
    e_start = np.zeros(big.size + 1, np.int64)
    np.cumsum(cnt, out=e_start[1:])
    ea = np.empty(int(e_start[-1]), np.int64)
    eb = np.empty(int(e_start[-1]), np.int64)
    (_big_fill_parallel if par else _big_fill_serial)(*args, e_start, ea, eb)
    e_off, eb = _group_entries(n, ea, eb)
    sub_of = np.full(n, -1, np.int64)
    sub_of[normal] = np.arange(m)
    counts = np.diff(e_off)
    counts[normal] += np.diff(sub_off)
    offsets = np.zeros(n + 1, np.int64)
    np.cumsum(counts, out=offsets[1:])
    idx = np.empty(int(offsets[-1]), index_type(n))
    (_merge_lists_parallel if par else _merge_lists_serial)(
        sub_of, normal, sub_off, sub_idx, e_off, eb, offsets, idx)
    return offsets, idx


#: below this many particles the whole one-level search is one compiled call
#: (:func:`_small_cell_lists`): the parallel search's dozen numpy and numba calls cost a fixed
#: ~70 us per search, more than the search itself at the manual's 400 particles
SMALL_SEARCH_N = PARALLEL_MIN_N


@jit(inline="always")
def _accept_1d(xs0, hs, s, t, half, rg2, gather, rc2):
    """:func:`_scan`'s test of the pair (s, t) on a line: the same number (e^2 + 0.0 + 0.0 is e^2)."""
    e = xs0[s] - xs0[t]
    acc = e * e
    if rc2 > 0.0:
        ok = acc <= rc2
    elif gather:
        ok = acc <= rg2
    else:
        rad = half * (hs[s] + hs[t])
        ok = acc <= rad * rad
    return ok & (t != s)


@jit
def _lists_1d(xs0, hs, order, start, support, gather, rc2, idx_like):
    """The lists of :func:`_small_cell_lists` on a line, in one pass over the candidates.

    On a line the five cells around a particle's cell are one contiguous run of the sorted
    particles. The candidates are tested in the order :func:`_scan` visits them and the
    accepted ones written list after list in sorted order (each written always, kept only
    if accepted: no branch); the same lists entry for entry. When the particles' indices
    are already in sorted order (a tube whose particles have not crossed) those lists are
    the result; else they are copied into particle order.
    """
    n = hs.size
    ncell = start.size - 1
    half = 0.5 * support
    bound = 1                           # every candidate of every particle, +1 for the last write
    for c in range(ncell):
        bound += (start[c + 1] - start[c]) * (start[min(c + _REACH + 1, ncell)] - start[max(c - _REACH, 0)])
    buf = np.empty(bound, idx_like.dtype)
    cnt = np.zeros(n, np.int64)         # in sorted order
    p = 0
    c = 0
    for s in range(n):
        while start[c + 1] <= s:        # the cell of sorted particle s
            c += 1
        lo = start[max(c - _REACH, 0)]
        hi = start[min(c + _REACH + 1, ncell)]
        p0 = p
        rg = support * hs[s]
        rg2 = rg * rg
        for t in range(lo, hi):
            buf[p] = order[t]
            p += _accept_1d(xs0, hs, s, t, half, rg2, gather, rc2)
        cnt[s] = p - p0
    offsets = np.zeros(n + 1, np.int64)
    in_order = True
    for s in range(n):
        in_order &= order[s] == s
    if in_order:
        for s in range(n):
            offsets[s + 1] = offsets[s] + cnt[s]
        return offsets, buf[:p]
    for s in range(n):
        offsets[order[s] + 1] = cnt[s]
    for i in range(n):
        offsets[i + 1] += offsets[i]
    idx = np.empty(p, idx_like.dtype)
    q = 0
    for s in range(n):
        o = offsets[order[s]]
        for k in range(cnt[s]):
            idx[o + k] = buf[q + k]
        q += cnt[s]
    return offsets, idx


@jit
def _small_cell_lists(x, h, support, max_cells, gather, idx_like, spread_checked=False):
    """The lists :func:`_cell_lists` gives, in one serial call (for n < :data:`SMALL_SEARCH_N`).

    Returns ``(True, offsets, idx)``; or ``(False, ., .)`` without searching when h_max >
    _H_SPREAD h_min and ``spread_checked`` is False: then :func:`_h_cut` decides whether
    the search needs two levels (the percentile it needs is done by numpy).

    The same cells, the same visiting order and the same test (:func:`_scan`), so the
    lists are identical entry for entry. (The buffer holds every candidate: at most
    n * (5^d cells of candidates), a few MB below :data:`SMALL_SEARCH_N` particles.)
    ``idx_like`` gives the integer type of ``idx``.
    """
    n, d = x.shape
    h_max = h[0]
    h_min = h[0]
    for i in range(n):
        h_max = max(h_max, h[i])
        h_min = min(h_min, h[i])
    if not spread_checked and h_max > _H_SPREAD * h_min:
        return False, np.zeros(1, np.int64), np.empty(0, idx_like.dtype)
    lo, side, nc, cell_of, start, order = _bin_particles(x, 0.5 * support * h_max, max_cells)
    xs = np.zeros((3, n))
    hs = np.empty(n)
    for s in range(n):
        i = order[s]
        for k in range(d):
            xs[k, s] = x[i, k]
        hs[s] = h[i]
    rc2 = 0.0
    if not gather:
        same = True
        for s in range(1, n):
            same = same and hs[s] == hs[0]
        if same:
            rad = 0.5 * support * (hs[0] + hs[0])
            rc2 = rad * rad
    if d == 1:
        offsets, idx = _lists_1d(xs[0], hs, order, start, support, gather, rc2, idx_like)
        return True, offsets, idx
    t0 = np.empty(_MAX_ROWS, np.int64)
    t1 = np.empty(_MAX_ROWS, np.int64)
    ncell = start.size - 1
    bound = 1                           # every candidate of every particle, +1 for _scan's last write
    for c in range(ncell):
        m = start[c + 1] - start[c]
        if m > 0:
            nr = _rows(c, nc, start, t0, t1)
            for r in range(nr):
                bound += m * (t1[r] - t0[r])
    buf = np.empty(bound, np.int64)     # sorted positions, list after list in cell order
    pos = np.empty(n, np.int64)
    cnt = np.zeros(n, np.int64)         # in particle order
    p = 0
    for c in range(ncell):
        if start[c + 1] == start[c]:
            continue
        nr = _rows(c, nc, start, t0, t1)
        for s in range(start[c], start[c + 1]):
            q = _scan(s, nr, t0, t1, xs, hs, support, gather, rc2, buf, p, True)
            pos[s] = p
            cnt[order[s]] = q - p
            p = q
    offsets = np.zeros(n + 1, np.int64)
    for i in range(n):
        offsets[i + 1] = offsets[i] + cnt[i]
    idx = np.empty(offsets[n], idx_like.dtype)
    for s in range(n):
        o = offsets[order[s]]
        q = pos[s]
        for k in range(cnt[order[s]]):
            idx[o + k] = order[buf[q + k]]
    return True, offsets, idx


def _cell_search(x, h, support, gather):
    """The "cell" method: one cell list, or two levels when a few h are much larger."""
    support = float(support)
    gather = bool(gather)
    n = x.shape[0]
    if n < SMALL_SEARCH_N:
        one_level, offsets, idx = _small_cell_lists(x, h, support, max(64, 2 * n), gather,
                                                    np.empty(0, index_type(n)))
        if one_level:
            return offsets, idx
    h_cut = _h_cut(h, x.shape[1])
    if h_cut is None:
        if n < SMALL_SEARCH_N:
            return _small_cell_lists(x, h, support, max(64, 2 * n), gather, np.empty(0, index_type(n)),
                                     True)[1:]
        return _cell_lists(x, h, support, max(64, 2 * n), gather)
    return _two_level_lists(x, h, support, gather, h_cut)


@jit
def _pairs_to_lists(n, pi, pj, x, h, support, gather):
    """CSR lists from i<j pairs, keeping those with r_ij <= support (h_i + h_j) / 2.

    With ``gather``, j is in the list of i if r_ij <= support h_i (not symmetric).
    """
    keep_i = np.zeros(pi.size, np.bool_)     # j enters the list of i
    keep_j = np.zeros(pi.size, np.bool_)     # i enters the list of j
    counts = np.zeros(n, np.int64)
    for k in range(pi.size):
        i = pi[k]
        j = pj[k]
        acc = _dist2(x, i, j)
        if gather:
            keep_i[k] = acc <= (support * h[i]) ** 2
            keep_j[k] = acc <= (support * h[j]) ** 2
        else:
            rad = support * 0.5 * (h[i] + h[j])
            keep_i[k] = acc <= rad * rad
            keep_j[k] = keep_i[k]
        if keep_i[k]:
            counts[i] += 1
        if keep_j[k]:
            counts[j] += 1
    offsets = np.zeros(n + 1, np.int64)
    for i in range(n):
        offsets[i + 1] = offsets[i] + counts[i]
    fill = offsets[:-1].copy()
    idx = np.empty(offsets[n], np.int64)
    for k in range(pi.size):
        i = pi[k]
        j = pj[k]
        if keep_i[k]:
            idx[fill[i]] = j
            fill[i] += 1
        if keep_j[k]:
            idx[fill[j]] = i
            fill[j] += 1
    for i in range(n):
        _insertion_sort(idx, offsets[i], offsets[i + 1])
    return offsets, idx


@jit
def _restrict(offsets, idx, mask):
    n = offsets.size - 1
    off = np.zeros(n + 1, np.int64)
    for i in range(n):
        off[i + 1] = off[i] + (offsets[i + 1] - offsets[i] if mask[i] else 0)
    out = np.empty(off[n], idx.dtype)
    for i in range(n):
        if mask[i]:
            out[off[i]:off[i + 1]] = idx[offsets[i]:offsets[i + 1]]
    return off, out


def restricted(nbrs: Neighbours, rows: np.ndarray) -> Neighbours:
    """The lists of the particles ``rows`` only; every other particle's list is empty.

    A loop over all particles that gathers from each one's list then computes the sums of
    ``rows`` alone (the others get no pairs): how the individual time steps evaluate the
    forces of the particles whose step ends. The lists are not symmetric any more, so a
    loop that takes each pair once for both particles cannot use them.
    """
    mask = np.zeros(nbrs.offsets.size - 1, np.bool_)
    mask[rows] = True
    off, idx = _restrict(nbrs.offsets, nbrs.idx, mask)
    return Neighbours(off, idx)


@jit(inline="always")
def chunk_rows(off: np.ndarray, ch: int, chunk: int) -> tuple[int, int, int]:
    """Work item ``ch`` of a parallel loop over CSR lists: particles [i0, i1) and their longest list.

    The longest list (at least 1) sizes the item's scratch arrays once.
    """
    n = off.size - 1
    i0 = ch * chunk
    i1 = min(n, i0 + chunk)
    most = 1
    for i in range(i0, i1):
        most = max(most, off[i + 1] - off[i])
    return i0, i1, most


def neighbour_lists(x: ArrayLike, h: ArrayLike, support: float = 2.0, method: str = "cell",
                    gather: bool = False) -> Neighbours:
    """Full neighbour lists for the solver: all j != i with r_ij <= support * (h_i + h_j) / 2.

    Parameters
    ----------
    x : array_like, shape (N,) or (N, d)
    h : float or array_like (N,)
        Smoothing lengths; the pair criterion uses their mean h_ij (Eqn. 7), so the
        lists are symmetric.
    support : float
        Kernel support in units of h (``Kernel.support``).
    method : {"cell", "kdtree", "brute"}
        The "cell" method builds the lists directly, in parallel; the others find all
        pairs within ``support * max(h)`` and filter them. All give the same neighbour sets.
    gather : bool
        Use the one-sided criterion r_ij <= support * h_i instead (the neighbours particle
        i itself sees, as the smoothing-length solver needs); the lists are then not symmetric.

    Returns
    -------
    Neighbours

    Notes
    -----
    The "cell" method sizes its cells by the largest h. When a few h are much larger than
    the rest (``h.max() > 1.5 * np.percentile(h, 98)``, as for ejecta in near-vacuum) it
    searches on two levels instead: a cut ``h_cut`` (a percentile of h between the 50th and
    98th, the one of least estimated cost) splits the particles into "normal" (h <= h_cut)
    and "big" ones; the lists among the normal particles come from the cell list on that
    subset, with cells sized by ``h_cut``, and every pair with a big particle from a search
    around each big particle J, over the cells within ``support * h_J`` of a grid of all
    particles. A list is then the particle's list among the normal ones followed by its big
    partners in ascending index. The neighbour sets are the same as on one level (and as
    the other methods'); for nearly uniform h the one-level lists are used unchanged.
    """
    x = as_positions(x)
    n = x.shape[0]
    h = np.asarray(h, dtype=np.float64)
    if h.shape != (n,) or not h.flags.c_contiguous:     # (broadcast_to costs more than the search at n ~ 400)
        h = np.ascontiguousarray(np.broadcast_to(h, (n,)))
    if not _all_positive(h):
        raise ValueError("smoothing lengths must be positive")
    if method not in SEARCHES:
        raise ValueError(f"unknown neighbour search {method!r}; known: {', '.join(sorted(SEARCHES))}")
    if n < 2:
        return Neighbours(np.zeros(n + 1, np.int64), np.zeros(0, index_type(n)))
    if method == "cell":
        offsets, idx = _cell_search(x, h, float(support), bool(gather))
    else:
        pairs = SEARCHES[method](x, float(support) * float(h.max()))
        offsets, idx = _pairs_to_lists(n, pairs.i, pairs.j, x, h, float(support), bool(gather))
        idx = idx.astype(index_type(n))
    return Neighbours(offsets, idx)


# --- symmetric lists from the gather lists of the smoothing-length solve ----------------------
#
# The h-solve (effects.density) finds h_i on gather lists built with a larger search length
# H_i >= h_i (every j with r_ij <= support H_i). The force effects after it need the
# symmetric lists, r_ij <= support (h_i + h_j) / 2 <= support max(h_i, h_j): every such pair
# is in the gather list of the particle with the larger h (and, for equal h, in both). So each
# pair is taken from the list of its "owner" — the larger h, ties to the smaller index — and
# entered in both lists: no second search.
def _owned_pairs(x, h, off, idx, support, keep, own):
    """Mark the symmetric pairs each particle owns in its gather list.

    keep[k]: entry k of the gather lists is a symmetric pair owned by its list's particle;
    own[i]: how many entries i keeps. Branch-free (the owner test is a coin toss for the
    branch predictor).
    """
    n = off.size - 1
    d = x.shape[1]
    half = 0.5 * support
    for i in prange(n):
        hi = h[i]
        c = 0
        for k in range(off[i], off[i + 1]):
            j = idx[k]
            hj = h[j]
            rad = half * (hi + hj)              # the test of _scan, in the same arithmetic
            acc = 0.0
            for a in range(d):
                e = x[i, a] - x[j, a]
                acc += e * e
            ok = ((hi > hj) | ((hi == hj) & (i < j))) & (acc <= rad * rad)
            keep[k] = ok
            c += ok
        own[i] = c


_owned_pairs_serial, _owned_pairs_parallel = serial_and_parallel(_owned_pairs)


def _fill_owned(off, idx, keep, offsets, out):
    """Each particle's owned pairs at the start of its symmetric list, in gather-list order."""
    n = off.size - 1
    for i in prange(n):
        p = offsets[i]
        for k in range(off[i], off[i + 1]):
            if keep[k]:                         # (a write past the owned pairs could land in
                out[p] = idx[k]                 # the next particle's list: no branch-free trick)
                p += 1


_fill_owned_serial, _fill_owned_parallel = serial_and_parallel(_fill_owned)


@jit
def _symmetric_offsets(idx, keep, own, offsets):
    """Write the offsets of the symmetric lists; returns where each one's second part starts.

    List i holds its own[i] owned pairs, then the pairs others own with i.
    """
    n = own.size
    theirs = np.zeros(n, np.int64)
    for k in range(idx.size):
        theirs[idx[k]] += keep[k]
    offsets[0] = 0
    for i in range(n):
        offsets[i + 1] = offsets[i] + own[i] + theirs[i]
    fill = np.empty(n, np.int64)
    for i in range(n):
        fill[i] = offsets[i] + own[i]
    return fill


@jit
def _fill_theirs(offsets, own, fill, out):
    """Then the particles that own a pair with j, in ascending index (serial: a scatter).

    Reads the owned pairs where :func:`_fill_owned` put them, without the gather lists.
    """
    n = own.size
    for i in range(n):
        for p in range(offsets[i], offsets[i] + own[i]):
            j = out[p]
            out[fill[j]] = i
            fill[j] += 1


def symmetric_from_gather(x: ArrayLike, h: ArrayLike, gather_lists: Neighbours, h_search: ArrayLike,
                          support: float = 2.0) -> Neighbours:
    """The symmetric lists of :func:`neighbour_lists` at ``h``, from gather lists at ``h_search``.

    ``gather_lists`` must be ``neighbour_lists(x, h_search, support, gather=True)`` with
    ``h <= h_search`` for every particle (as the smoothing-length solve leaves them). Each
    pair r_ij <= support (h_i + h_j) / 2 lies in the gather list of the particle with the
    larger h, which enters it in both lists. The neighbour sets are those of
    ``neighbour_lists(x, h, support)`` (a test compares them); the order within a list differs.

    Raises
    ------
    ValueError
        If some h exceeds its h_search (the gather lists could then miss pairs).
    """
    x = as_positions(x)
    n = x.shape[0]
    h = np.ascontiguousarray(np.broadcast_to(np.asarray(h, dtype=np.float64), (n,)))
    h_search = np.broadcast_to(np.asarray(h_search, dtype=np.float64), (n,))
    if np.any(h > h_search):
        raise ValueError("symmetric_from_gather: the gather lists must be built with h_search >= h")
    off, idx = gather_lists.offsets, gather_lists.idx
    keep = np.empty(idx.size, np.bool_)
    own = np.empty(n, np.int64)
    par = n >= PARALLEL_MIN_N
    (_owned_pairs_parallel if par else _owned_pairs_serial)(x, h, off, idx, float(support), keep, own)
    offsets = np.empty(n + 1, np.int64)
    fill = _symmetric_offsets(idx, keep, own, offsets)
    out = np.empty(int(offsets[-1]), idx.dtype)
    (_fill_owned_parallel if par else _fill_owned_serial)(off, idx, keep, offsets, out)
    _fill_theirs(offsets, own, fill, out)
    return Neighbours(offsets, out)

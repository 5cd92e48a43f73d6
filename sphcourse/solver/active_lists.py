r"""Neighbour lists of a few particles only: the active ones of the individual time steps.

With individual time steps (:mod:`sphcourse.solver.hierarchy`) only the particles whose
step ends get new densities and forces; searching the neighbours of all the others as
well would cost as much as a global step. :func:`candidate_lists` searches only the
given rows, on a uniform grid of all particles, and finds for each row i every j with

.. math::

    r_{ij} \le s\,\max\!\left(H_i, \tfrac12 (H_i + S_j)\right),

with :math:`s` the kernel support, :math:`H_i` the row's search length of the
smoothing-length solve and :math:`S_j` the largest h that j can have after it (its
search length if j is a row too, its h otherwise). These *candidates* hold the gather
list of the solve (:math:`r_{ij} \le s H_i`) and, once the new h are known, every pair
of the symmetric lists (:math:`r_{ij} \le s (h_i + h_j)/2`), which
:func:`symmetric_rows` filters out. A few particles with a far larger :math:`S_j` than
the rest (ejecta) are tested against every row directly, so that they do not set the
grid's cell size.
"""
from __future__ import annotations

import numpy as np

from sphcourse.solver._jit import PARALLEL_MIN_N, jit, prange, serial_and_parallel
from sphcourse.solver.neighbours import Neighbours, index_type

__all__ = ["candidate_lists", "symmetric_rows"]


@jit
def _bin(xp, S, lo, cell, dims):
    """The particles in cell order: (order, start, xs, ss, rank); cell c holds order[start[c]:start[c+1]].

    ``xs`` (3, N) and ``ss`` are the positions and S in that order (the candidates of a row
    of cells are then contiguous in memory); ``rank[i]`` is particle i's place in it.
    """
    n = xp.shape[0]
    cid = np.empty(n, np.int64)
    for i in range(n):
        c = 0
        for a in range(3):
            k = int((xp[i, a] - lo[a]) / cell)
            k = min(max(k, 0), dims[a] - 1)
            c = c * dims[a] + k
        cid[i] = c
    order = np.argsort(cid, kind="mergesort")
    nc = dims[0] * dims[1] * dims[2]
    start = np.zeros(nc + 1, np.int64)
    for i in range(n):
        start[cid[i] + 1] += 1
    for c in range(nc):
        start[c + 1] += start[c]
    xs = np.empty((3, n))
    ss = np.empty(n)
    rank = np.empty(n, np.int64)
    for t in range(n):
        for a in range(3):
            xs[a, t] = xp[order[t], a]
        ss[t] = S[order[t]]
        rank[order[t]] = t
    return order, start, xs, ss, rank


@jit(inline="always")
def _cell_range(v, reach, lo, cell, top):
    """The cells k0..k1 along one axis within ``reach`` of the coordinate v."""
    return max(int((v - reach - lo) / cell), 0), min(int((v + reach - lo) / cell), top - 1)


@jit(inline="always")
def _bound(i, xp, reach, lo, cell, dims, start):
    """How many particles lie in the cells row i visits (an upper bound on its candidates)."""
    a0, b0 = _cell_range(xp[i, 0], reach, lo[0], cell, dims[0])
    a1, b1 = _cell_range(xp[i, 1], reach, lo[1], cell, dims[1])
    a2, b2 = _cell_range(xp[i, 2], reach, lo[2], cell, dims[2])
    tot = 0
    for c0 in range(a0, b0 + 1):
        for c1 in range(a1, b1 + 1):
            c = (c0 * dims[1] + c1) * dims[2]
            tot += start[c + b2 + 1] - start[c + a2]
    return tot


@jit(inline="always")
def _scan_row(i, ti, xp, Hi, reach, lo, cell, dims, start, xs, ss, s_cut, support, out, p):
    """Write the normal candidates of row i (sorted positions) from out[p] on; returns the new p.

    The cells of one row along the last axis are one contiguous run of the sorted arrays.
    """
    a0, b0 = _cell_range(xp[i, 0], reach, lo[0], cell, dims[0])
    a1, b1 = _cell_range(xp[i, 1], reach, lo[1], cell, dims[1])
    a2, b2 = _cell_range(xp[i, 2], reach, lo[2], cell, dims[2])
    xi0 = xp[i, 0]
    xi1 = xp[i, 1]
    xi2 = xp[i, 2]
    half = 0.5 * support
    for c0 in range(a0, b0 + 1):
        for c1 in range(a1, b1 + 1):
            c = (c0 * dims[1] + c1) * dims[2]
            for t in range(start[c + a2], start[c + b2 + 1]):
                e0 = xi0 - xs[0, t]
                e1 = xi1 - xs[1, t]
                e2 = xi2 - xs[2, t]
                lim = half * (Hi + max(Hi, ss[t]))
                out[p] = t              # written always, kept only if it is a candidate
                p += (e0 * e0 + e1 * e1 + e2 * e2 <= lim * lim) & (ss[t] <= s_cut) & (t != ti)
    return p


@jit(inline="always")
def _scan_big(i, xp, Hi, S, bigs, support, out, p):
    """Write the big particles among row i's candidates (tested directly) from out[p] on."""
    for q in range(bigs.size):
        j = bigs[q]
        r2 = 0.0
        for a in range(3):
            e = xp[i, a] - xp[j, a]
            r2 += e * e
        lim = support * 0.5 * (Hi + max(Hi, S[j]))
        if j != i and r2 <= lim * lim:
            out[p] = -1 - j             # a particle index (the others are sorted positions)
            p += 1
    return p


def _candidates(rows, xp, H, S, bigs, lo, cell, dims, start, xs, ss, rank, s_cut, support, cap, buf, cnt):
    """The candidates of every row q into buf[cap[q]:cap[q] + cnt[q]]."""
    for q in prange(rows.size):
        i = rows[q]
        Hi = H[i]
        reach = support * 0.5 * (Hi + max(Hi, s_cut))
        p = _scan_row(i, rank[i], xp, Hi, reach, lo, cell, dims, start, xs, ss, s_cut, support, buf, cap[q])
        p = _scan_big(i, xp, Hi, S, bigs, support, buf, p)
        cnt[q] = p - cap[q]


def _bounds(rows, xp, H, lo, cell, dims, start, s_cut, support, nbig, bound):
    for q in prange(rows.size):
        i = rows[q]
        Hi = H[i]
        bound[q] = _bound(i, xp, support * 0.5 * (Hi + max(Hi, s_cut)), lo, cell, dims, start) + nbig


@jit
def _collect(rows, order, cap, cnt, buf, offsets, idx):
    """The candidates as particle indices, in the CSR lists (those of the other particles empty)."""
    for q in range(rows.size):
        p = offsets[rows[q]]
        for k in range(cap[q], cap[q] + cnt[q]):
            t = buf[k]
            idx[p] = -1 - t if t < 0 else order[t]
            p += 1


_candidates_serial, _candidates_parallel = serial_and_parallel(_candidates)
_bounds_serial, _bounds_parallel = serial_and_parallel(_bounds)


def candidate_lists(x: np.ndarray, rows: np.ndarray, H: np.ndarray, S: np.ndarray,
                    support: float) -> Neighbours:
    r"""The candidates of the particles ``rows``: every j with r_ij <= support max(H_i, (H_i + S_j)/2).

    Parameters
    ----------
    x : ndarray (N, d)
    rows : ndarray of int (sorted)
        The particles whose lists are wanted; every other list is empty.
    H : ndarray (N,)
        The rows' search lengths (the other entries are not read).
    S : ndarray (N,)
        Every particle's largest h after the solve (H_j for a row, h_j otherwise).
    support : float
        The kernel support in units of h.

    Returns
    -------
    Neighbours
        Lists of all N particles, empty outside ``rows``; within a list the grid's visiting
        order, then the big particles in ascending index (deterministic).
    """
    n, d = x.shape
    xp = np.zeros((n, 3))
    xp[:, :d] = x
    rows = np.ascontiguousarray(rows, dtype=np.int64)
    top = float(np.percentile(S, 98))
    s_cut = float(S.max()) if S.max() <= 1.5 * top else top
    bigs = np.flatnonzero(s_cut < S)
    lo = xp.min(axis=0)
    span = xp.max(axis=0) - lo
    # cells of half the typical search radius: a row scans about 5 along each axis
    cell = max(0.5 * support * float(np.median(S)), 1e-300)
    dims = np.maximum(np.ceil(span / cell).astype(np.int64), 1)
    while int(np.prod(dims)) > 8 * n + 64:            # at most a few cells per particle
        cell *= 1.5
        dims = np.maximum(np.ceil(span / cell).astype(np.int64), 1)
    order, start, xs, ss, rank = _bin(xp, S, lo, float(cell), dims)
    par = rows.size >= PARALLEL_MIN_N // 8
    bound = np.empty(rows.size, np.int64)
    (_bounds_parallel if par else _bounds_serial)(rows, xp, H, lo, float(cell), dims, start, s_cut,
                                                  float(support), bigs.size, bound)
    cap = np.zeros(rows.size + 1, np.int64)
    np.cumsum(bound, out=cap[1:])
    buf = np.empty(int(cap[-1]), np.int64)
    cnt = np.empty(rows.size, np.int64)
    (_candidates_parallel if par else _candidates_serial)(rows, xp, H, S, bigs, lo, float(cell), dims, start,
                                                          xs, ss, rank, s_cut, float(support), cap, buf, cnt)
    counts = np.zeros(n, np.int64)
    counts[rows] = cnt
    offsets = np.zeros(n + 1, np.int64)
    np.cumsum(counts, out=offsets[1:])
    idx = np.empty(int(offsets[-1]), index_type(n))
    _collect(rows, order, cap, cnt, buf, offsets, idx)
    return Neighbours(offsets, idx)


@jit
def _filter(x, h, off, idx, rows, support, keep, counts):
    d = x.shape[1]
    for q in prange(rows.size):
        i = rows[q]
        c = 0
        for p in range(off[i], off[i + 1]):
            j = idx[p]
            r2 = 0.0
            for a in range(d):
                e = x[i, a] - x[j, a]
                r2 += e * e
            lim = support * 0.5 * (h[i] + h[j])
            keep[p] = r2 <= lim * lim
            c += keep[p]
        counts[i + 1] = c


def symmetric_rows(x: np.ndarray, h: np.ndarray, candidates: Neighbours, rows: np.ndarray,
                   support: float) -> Neighbours:
    """The symmetric lists (r_ij <= support (h_i + h_j) / 2) of ``rows`` from their candidates.

    Valid when every row's h is at most its search length H_i and every other particle's
    h at most its S_j of :func:`candidate_lists`; the other lists are empty (as
    :func:`~sphcourse.solver.neighbours.restricted` leaves them).
    """
    n = x.shape[0]
    keep = np.zeros(candidates.idx.size, np.bool_)
    counts = np.zeros(n + 1, np.int64)
    _filter(x, h, candidates.offsets, candidates.idx, np.ascontiguousarray(rows, dtype=np.int64),
            float(support), keep, counts)
    return Neighbours(np.cumsum(counts), candidates.idx[keep])

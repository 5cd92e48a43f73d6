r"""Softened self-gravity for Project 3 (the manual's Eqns. 11 and 12).

Each SPH particle is a smeared-out lump of mass with the shape of the cubic
spline kernel (support :math:`2h`, :math:`R = r/h`), so two particles do not
attract with the point-mass law :math:`1/r^2` when they overlap. The
softened radial derivative of the potential of a unit mass is the manual's
Eqn. (11),

.. math::

    \frac{d\phi}{dr} = \begin{cases}
      h^{-2}\left(\tfrac43 R - \tfrac65 R^3 + \tfrac12 R^4\right), & 0 \le R < 1,\\
      h^{-2}\left(\tfrac83 R - 3R^2 + \tfrac65 R^3 - \tfrac16 R^4
                 - \tfrac{1}{15R^2}\right), & 1 \le R < 2,\\
      1/r^2, & R \ge 2,
    \end{cases}

and the potential whose derivative it is (zero at infinity) is

.. math::

    \phi = \begin{cases}
      h^{-1}\left(\tfrac23 R^2 - \tfrac{3}{10} R^4 + \tfrac{1}{10} R^5 - \tfrac75\right), & 0 \le R < 1,\\
      h^{-1}\left(\tfrac43 R^2 - R^3 + \tfrac{3}{10} R^4 - \tfrac{1}{30} R^5
                 - \tfrac85 + \tfrac{1}{15R}\right), & 1 \le R < 2,\\
      -1/r, & R \ge 2.
    \end{cases}

Both are continuous with a continuous slope at :math:`R = 1` and :math:`R = 2`;
:math:`\phi` is exactly the potential of the 3-D cubic-spline density
:math:`W = f(q)/(\pi h^3)` (:math:`\nabla^2\phi = 4\pi W`). The acceleration
(Eqn. 12) symmetrises over the two smoothing lengths so that Newton's third
law holds exactly for every pair:

.. math::

    \mathbf{a}_i = -\frac{G}{2}\sum_{j} m_j\,
        \bigl[\phi'(r_{ij}, h_i) + \phi'(r_{ij}, h_j)\bigr]\,
        \frac{\mathbf{x}_i - \mathbf{x}_j}{r_{ij}},
    \qquad
    \Phi_i = \frac{G}{2}\sum_{j \ne i} m_j\,
        \bigl[\phi(r_{ij}, h_i) + \phi(r_{ij}, h_j)\bigr].

**Self term.** :math:`\Phi_i` leaves out :math:`j = i` (a particle does not
feel its own potential), so the total potential energy
:math:`E_\mathrm{pot} = \tfrac12\sum_i m_i\Phi_i` is the sum over distinct
pairs and tends to the continuum value as :math:`N` grows. (Keeping the
:math:`j = i` term, :math:`\phi(0, h_i) = -7/(5h_i)`, would add
:math:`-\tfrac{7}{10}\,G m_i^2/h_i` per particle to :math:`E_\mathrm{pot}`.) Particles sitting on top of
each other (:math:`r = 0`, :math:`j \ne i`) exert no force on each other but do
contribute :math:`\phi(0, h) = -7/(5h)` to the potential.

Positions may be 1-, 2- or 3-D (shape ``(N, d)``): the law is always the
3-D one, for particles that happen to lie on a line or in a plane.

Two interchangeable methods sit in :data:`GRAVITY_METHODS`:

``"brute"``
    every pair, :math:`O(N^2)`, compiled with numba and parallel over
    particles. Each particle sums over all others in index order, so the
    result does not depend on the number of threads.
``"tree"``
    a Barnes–Hut tree (octree in 3-D) on flat arrays, :math:`O(N \log N)`.
    A node is replaced by its monopole (total mass at the centre of mass)
    only where *every* pair between it and the particle is in the Newtonian
    regime, so the softened law is always summed exactly. ``theta = 0``
    opens every node and gives the direct sum.

:func:`gravity` is the entry point; :func:`gravity_numpy` is an independent
numpy-broadcasting twin the tests compare against.
"""
from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from sphcourse.constants import G as G_SI
from sphcourse.solver._jit import PARALLEL_MIN_N, SUM_FASTMATH, jit, prange, serial_and_parallel
from sphcourse.solver.neighbours import as_positions

__all__ = ["GRAVITY_METHODS", "gravity", "brute_gravity", "tree_gravity",
           "gravity_numpy", "softened_dphidr", "softened_phi", "potential_energy"]

#: Pair interactions below which the serial twin of a kernel is used. The library's
#: O(N) kernels switch at PARALLEL_MIN_N particles with a few dozen neighbours
#: each; gravity does N (brute) or a few 10^3 (tree) interactions per particle,
#: so the thread pool pays off at far fewer particles. Measured on the 2-core
#: development machine (brute force): idle, 2 threads halve the time already at
#: N = 300; busy, a parallel call has a floor of ~8 ms and breaks even near
#: N = 2500. The switch at 2e6 pairs (N ~ 1400, ~15 ms of serial work) bounds
#: the loss on a busy machine by about the work itself.
_PARALLEL_MIN_WORK = 2_000_000

#: Leaves of the tree hold at most this many particles (unless the depth cap is hit).
_LEAF_SIZE = 8
#: Depth cap of the tree: coincident or nearly coincident particles end up
#: together in one leaf instead of splitting forever.
_MAX_DEPTH = 48
#: Particles of one group share one tree walk.
_GROUP_SIZE = 32


def _use_parallel(n_particles, work):
    return n_particles >= PARALLEL_MIN_N or work >= _PARALLEL_MIN_WORK


# --- the pair law (Eqn. 11), compiled ---------------------------------------------
@jit(inline="always")
def _dphidr_one(r, h):
    """Softened dphi/dr of a unit mass at distance r (compiled, scalar)."""
    R = r / h
    if R >= 2.0:
        return 1.0 / (r * r)
    if R < 1.0:
        R2 = R * R
        return R * (4.0 / 3.0 + R2 * (-1.2 + 0.5 * R)) / (h * h)
    return (R * (8.0 / 3.0 + R * (-3.0 + R * (1.2 - R / 6.0))) - 1.0 / (15.0 * R * R)) / (h * h)


@jit(inline="always")
def _phi_one(r, h):
    """Softened potential phi of a unit mass at distance r (compiled, scalar)."""
    R = r / h
    if R >= 2.0:
        return -1.0 / r
    R2 = R * R
    if R < 1.0:
        return (R2 * (2.0 / 3.0 + R2 * (-0.3 + 0.1 * R)) - 1.4) / h
    return (R2 * (4.0 / 3.0 + R * (-1.0 + R * (0.3 - R / 30.0))) - 1.6 + 1.0 / (15.0 * R)) / h


@jit
def _dphidr_array(r, h, out):
    for k in range(r.size):
        out[k] = _dphidr_one(r[k], h[k])


@jit
def _phi_array(r, h, out):
    for k in range(r.size):
        out[k] = _phi_one(r[k], h[k])


def _radial_args(r, h):
    r = np.asarray(r, dtype=np.float64)
    h = np.asarray(h, dtype=np.float64)
    if np.any(~(h > 0)) or np.any(~np.isfinite(h)):
        raise ValueError("smoothing length h must be positive and finite")
    if np.any(~(r >= 0)):
        raise ValueError("distances r must be non-negative (and not NaN)")
    rb, hb = np.broadcast_arrays(r, h)
    return np.ascontiguousarray(rb).ravel(), np.ascontiguousarray(hb).ravel(), rb.shape


def softened_dphidr(r: ArrayLike, h: ArrayLike) -> np.ndarray:
    r"""Softened radial derivative :math:`d\phi/dr` of a unit point mass, Eqn. (11).

    Cubic-spline softening with support :math:`2h`; equal to :math:`1/r^2`
    for :math:`r \ge 2h` and to 0 at :math:`r = 0`.

    Parameters
    ----------
    r : array_like
        Distances (>= 0).
    h : float or array_like
        Smoothing length(s), broadcast against ``r``.

    Returns
    -------
    numpy.ndarray
        :math:`d\phi/dr` with the broadcast shape of ``r`` and ``h``, in units
        of 1/length² (multiply by :math:`G m` for an acceleration).
    """
    rr, hh, shape = _radial_args(r, h)
    out = np.empty_like(rr)
    _dphidr_array(rr, hh, out)
    return out.reshape(shape)


def softened_phi(r: ArrayLike, h: ArrayLike) -> np.ndarray:
    r"""Softened potential :math:`\phi(r, h)` of a unit point mass, the integral of Eqn. (11).

    Normalised so that :math:`\phi = -1/r` for :math:`r \ge 2h`;
    :math:`\phi(0, h) = -7/(5h)`.

    Parameters
    ----------
    r : array_like
        Distances (>= 0).
    h : float or array_like
        Smoothing length(s), broadcast against ``r``.

    Returns
    -------
    numpy.ndarray
        :math:`\phi` with the broadcast shape of ``r`` and ``h``, in units of
        1/length (multiply by :math:`G m` for a potential).
    """
    rr, hh, shape = _radial_args(r, h)
    out = np.empty_like(rr)
    _phi_array(rr, hh, out)
    return out.reshape(shape)


# --- brute force ---------------------------------------------------------------------
#
# A direct sum over j of the Newtonian law alone vectorises (one square root and one divide
# per pair, four pairs per AVX2 instruction), but only with reassociation allowed
# (SUM_FASTMATH) and with the run passed as array views (_add_far). The softened law of the
# close pairs is written without branches too (_add_near: all forms computed, the right one
# selected), but costs about four times as much per pair. So the particles are put in Morton
# order and cut into blocks of _BRUTE_BLOCK consecutive ones, each with its bounding box and
# largest h. For every block R of particles i, each block C is either far — the boxes are
# farther apart than 2 max(h_R, h_C) (with a margin of 1e-12 for rounding), so every pair is
# Newtonian — or near. Far blocks, merged into runs of consecutive blocks, go to _add_far.
# The near blocks are split again for each particle i of R, by the distance from i to the
# block's box, into far ones (_add_far) and close ones (_add_near). Each sum is in a fixed
# order: the result does not depend on the thread count. 8 was the fastest block size of
# 4, 8 and 16 on the planets and the Plummer sphere of ``python -m benchmarks.gravity``.
_BRUTE_BLOCK = 8
_SUMS = set(SUM_FASTMATH)


def _morton_order(px, py, pz):
    """The permutation that sorts the particles along a Morton (Z-order) curve, 10 bits per axis."""
    lo = np.array([px.min(), py.min(), pz.min()])
    span = float(max(px.max() - lo[0], py.max() - lo[1], pz.max() - lo[2]))
    scale = (1 << 10) / (span * (1 + 1e-9)) if span > 0 else 0.0
    key = np.zeros(px.size, np.int64)
    for axis, col in enumerate((px, py, pz)):
        q = np.minimum(((col - lo[axis]) * scale).astype(np.int64), (1 << 10) - 1)
        for bit in range(10):
            key |= ((q >> bit) & 1) << (3 * bit + axis)
    return np.argsort(key, kind="stable")


@jit
def _block_boxes(xs, ys, zs, h4s, size):
    """Per block of ``size`` consecutive particles: min x, y, z, max x, y, z and max (2 h)^2."""
    n = xs.size
    nb = (n + size - 1) // size
    box = np.empty((nb, 7))
    for b in range(nb):
        s0 = b * size
        box[b, 0] = box[b, 3] = xs[s0]
        box[b, 1] = box[b, 4] = ys[s0]
        box[b, 2] = box[b, 5] = zs[s0]
        box[b, 6] = h4s[s0]
        for s in range(s0 + 1, min(n, s0 + size)):
            box[b, 0] = min(box[b, 0], xs[s])
            box[b, 1] = min(box[b, 1], ys[s])
            box[b, 2] = min(box[b, 2], zs[s])
            box[b, 3] = max(box[b, 3], xs[s])
            box[b, 4] = max(box[b, 4], ys[s])
            box[b, 5] = max(box[b, 5], zs[s])
            box[b, 6] = max(box[b, 6], h4s[s])
    return box


@jit(inline="always")
def _add_run(rs, re, k, start, end):
    """Append [start, end) to the runs rs[:k], re[:k]; returns the new number of runs.

    The new run is merged into the last one when they are adjacent.
    """
    if k > 0 and re[k - 1] == start:
        re[k - 1] = end
        return k
    rs[k] = start
    re[k] = end
    return k + 1


@jit(fastmath=_SUMS)
def _block_plan(R, box, n, runs_s, runs_e, near_s, near_e):
    """The particles of the blocks far from block R and of those near it (R included).

    Both as runs of consecutive particles, [runs_s[q], runs_e[q]) and [near_s[q],
    near_e[q]); returns the numbers of far and near runs.
    """
    size = _BRUTE_BLOCK
    nr = 0
    nn = 0
    for C in range(box.shape[0]):
        ex = max(box[C, 0] - box[R, 3], 0.0, box[R, 0] - box[C, 3])
        ey = max(box[C, 1] - box[R, 4], 0.0, box[R, 1] - box[C, 4])
        ez = max(box[C, 2] - box[R, 5], 0.0, box[R, 2] - box[C, 5])
        d2 = ex * ex + ey * ey + ez * ez
        end = min(n, (C + 1) * size)
        if C != R and d2 * (1.0 - 1e-12) > max(box[R, 6], box[C, 6]):
            nr = _add_run(runs_s, runs_e, nr, C * size, end)
        else:
            nn = _add_run(near_s, near_e, nn, C * size, end)
    return nr, nn


#: constant factors of the branch-free law, multiplied (a divide by a constant is not turned into
#: a multiply without fast-math's ``arcp``, and divides are the slowest vector operation)
_SIXTH = 1.0 / 6.0
_THIRTIETH = 1.0 / 30.0
_FIFTEENTH = 1.0 / 15.0


@jit(fastmath=_SUMS)
def _add_near(xi, yi, zi, ihi, xv, yv, zv, mv, ihv, me, fx, fy, fz, fp):
    """Add the symmetrised softened law (Eqn. 11) of one run to the sums of one particle.

    The run is given as views ``xv, yv, zv, mv`` and ``ihv`` = 1/h; the particle is at
    (xi, yi, zi) with 1/h = ``ihi``; ``me`` is its own index in the run (or -1).

    Branch-free, so that it vectorises: for every pair the Newtonian, inner (r < h) and outer
    (h <= r < 2h) forms are all computed, for h_i and for h_j, and the right one of each is
    selected. The particle itself adds no force (its separation is 0) and its potential is
    masked out; a coincident distinct particle adds the softened potential at r = 0 and no
    force.
    """
    ihi3 = ihi * ihi * ihi
    for t in range(xv.size):
        dx = xi - xv[t]
        dy = yi - yv[t]
        dz = zi - zv[t]
        r2 = dx * dx + dy * dy + dz * dz
        r = math.sqrt(r2)
        inv_r = 1.0 / r                 # inf for r = 0: then only the inner forms are selected
        inv_r3 = inv_r * inv_r * inv_r
        # h_i: force factor (dphi/dr)/r and potential
        R = r * ihi
        R2 = R * R
        g_in = (4.0 / 3.0 + R2 * (-1.2 + 0.5 * R)) * ihi3
        g_out = (8.0 / 3.0 + R * (-3.0 + R * (1.2 - R * _SIXTH))) * ihi3 - inv_r3 * _FIFTEENTH
        p_in = (R2 * (2.0 / 3.0 + R2 * (-0.3 + 0.1 * R)) - 1.4) * ihi
        p_out = (R2 * (4.0 / 3.0 + R * (-1.0 + R * (0.3 - R * _THIRTIETH))) - 1.6) * ihi + inv_r * _FIFTEENTH
        gi = inv_r3 if R >= 2.0 else (g_in if R < 1.0 else g_out)
        pi = -inv_r if R >= 2.0 else (p_in if R < 1.0 else p_out)
        # h_j
        ihj = ihv[t]
        R = r * ihj
        R2 = R * R
        ihj3 = ihj * ihj * ihj
        g_in = (4.0 / 3.0 + R2 * (-1.2 + 0.5 * R)) * ihj3
        g_out = (8.0 / 3.0 + R * (-3.0 + R * (1.2 - R * _SIXTH))) * ihj3 - inv_r3 * _FIFTEENTH
        p_in = (R2 * (2.0 / 3.0 + R2 * (-0.3 + 0.1 * R)) - 1.4) * ihj
        p_out = (R2 * (4.0 / 3.0 + R * (-1.0 + R * (0.3 - R * _THIRTIETH))) - 1.6) * ihj + inv_r * _FIFTEENTH
        gj = inv_r3 if R >= 2.0 else (g_in if R < 1.0 else g_out)
        pj = -inv_r if R >= 2.0 else (p_in if R < 1.0 else p_out)
        f = 0.5 * mv[t] * (gi + gj)
        fx -= f * dx
        fy -= f * dy
        fz -= f * dz
        fp += 0.5 * mv[t] * (pi + pj) if t != me else 0.0
    return fx, fy, fz, fp


@jit(fastmath=_SUMS)
def _add_far(xi, yi, zi, xv, yv, zv, mv, fx, fy, fz, fp):
    """Add the Newtonian law of one run to the sums (fx, fy, fz, fp) of one particle.

    The run is given as views ``xv, yv, zv, mv``; the particle is at (xi, yi, zi).

    The run is passed as array views looped from 0: with a loop that starts at a run-time
    index instead, LLVM vectorised it less well (measured: 1.5x slower).
    """
    for t in range(xv.size):
        dx = xi - xv[t]
        dy = yi - yv[t]
        dz = zi - zv[t]
        inv_r = 1.0 / math.sqrt(dx * dx + dy * dy + dz * dz)
        mr = mv[t] * inv_r
        f = mr * inv_r * inv_r
        fx -= f * dx
        fy -= f * dy
        fz -= f * dz
        fp -= mr
    return fx, fy, fz, fp


@jit
def _particle_plan(xi, yi, zi, h4i, box, n, near_s, near_e, nn, far_s, far_e, close_s, close_e):
    """Split the near runs of a block for one particle at (xi, yi, zi) with (2 h_i)^2 = ``h4i``.

    Each block of a near run whose box is farther from the particle than 2 max(h_i, h_C)
    (margin 1e-12) goes to the particle's far runs [far_s, far_e), the others to its close
    runs [close_s, close_e); returns their numbers. A block near to block R is often far from
    most of R's particles: on the Plummer sphere of ``python -m benchmarks.gravity`` this halves
    the pairs that take the softened law.
    """
    size = _BRUTE_BLOCK
    nf = 0
    nc = 0
    for q in range(nn):
        for C in range(near_s[q] // size, (near_e[q] + size - 1) // size):
            ex = max(box[C, 0] - xi, 0.0, xi - box[C, 3])
            ey = max(box[C, 1] - yi, 0.0, yi - box[C, 4])
            ez = max(box[C, 2] - zi, 0.0, zi - box[C, 5])
            d2 = ex * ex + ey * ey + ez * ez
            start = C * size
            end = min(n, start + size)
            if d2 * (1.0 - 1e-12) > max(h4i, box[C, 6]):
                nf = _add_run(far_s, far_e, nf, start, end)
            else:
                nc = _add_run(close_s, close_e, nc, start, end)
    return nf, nc


@jit(fastmath=_SUMS)
def _brute_block(R, xs, ys, zs, ms, ihs, box, order, want_phi, acc, phi, work, wanted):
    """Acceleration and potential of the particles of block R (see the comment above).

    ``work`` is scratch space, 8 rows of one slot per block. A function of its own, called by
    the serial and the parallel loop: the same compiled code, so both give bitwise the same
    numbers. Only the particles s with ``wanted[s]`` (in Morton order) are summed.
    """
    n = xs.size
    size = _BRUTE_BLOCK                 # a constant of the compiled code
    runs_s, runs_e, near_s, near_e, far_s, far_e, close_s, close_e = work
    nr, nn = _block_plan(R, box, n, runs_s, runs_e, near_s, near_e)
    for s in range(R * size, min(n, (R + 1) * size)):
        if not wanted[s]:
            continue
        xi = xs[s]
        yi = ys[s]
        zi = zs[s]
        hi = 1.0 / ihs[s]
        nf, nc = _particle_plan(xi, yi, zi, 4.0 * hi * hi, box, n, near_s, near_e, nn,
                                far_s, far_e, close_s, close_e)
        fx = 0.0                        # the far runs: Newtonian, no branch (vectorised)
        fy = 0.0
        fz = 0.0
        fp = 0.0
        for q in range(nr):
            a = runs_s[q]
            b = runs_e[q]
            fx, fy, fz, fp = _add_far(xi, yi, zi, xs[a:b], ys[a:b], zs[a:b], ms[a:b], fx, fy, fz, fp)
        for q in range(nf):             # the blocks far from this particle though near to R
            a = far_s[q]
            b = far_e[q]
            fx, fy, fz, fp = _add_far(xi, yi, zi, xs[a:b], ys[a:b], zs[a:b], ms[a:b], fx, fy, fz, fp)
        # the close runs: Newtonian or softened, chosen pair by pair without a branch
        ax = 0.0
        ay = 0.0
        az = 0.0
        ph = 0.0
        for q in range(nc):
            a = close_s[q]
            b = close_e[q]
            ax, ay, az, ph = _add_near(xi, yi, zi, ihs[s], xs[a:b], ys[a:b], zs[a:b], ms[a:b], ihs[a:b],
                                       s - a, ax, ay, az, ph)
        i = order[s]
        acc[i, 0] = fx + ax
        acc[i, 1] = fy + ay
        acc[i, 2] = fz + az
        if want_phi:
            phi[i] = fp + ph


def _brute(xs, ys, zs, ms, ihs, box, order, want_phi, acc, phi, blocks, wanted):
    """Direct sum over all pairs, parallel over the ``blocks`` of particles (in Morton order)."""
    nb = box.shape[0]
    for q in prange(blocks.size):
        work = np.empty((8, nb), np.int64)
        _brute_block(blocks[q], xs, ys, zs, ms, ihs, box, order, want_phi, acc, phi, work, wanted)


_brute_serial, _brute_parallel = serial_and_parallel(_brute, fastmath=_SUMS)


def _brute_sum(px, py, pz, m, h, want_phi, acc, phi, parallel, targets=None):
    """The brute-force sum of particles in any order: sorted, summed, written back in their order.

    With ``targets`` (a boolean mask) only those particles' sums are done; the others' rows
    of ``acc`` and ``phi`` are left as they are.
    """
    order = _morton_order(px, py, pz)
    xs, ys, zs, ms, hs = (np.ascontiguousarray(a[order]) for a in (px, py, pz, m, h))
    box = _block_boxes(xs, ys, zs, 4.0 * hs * hs, _BRUTE_BLOCK)
    nb = box.shape[0]
    if targets is None:
        wanted, blocks = np.ones(px.size, np.bool_), np.arange(nb)
    else:
        wanted = np.ascontiguousarray(targets[order])
        padded = np.zeros(nb * _BRUTE_BLOCK, np.bool_)
        padded[:px.size] = wanted
        blocks = np.flatnonzero(padded.reshape(nb, _BRUTE_BLOCK).any(axis=1))
    (_brute_parallel if parallel else _brute_serial)(xs, ys, zs, ms, 1.0 / hs, box, order, bool(want_phi),
                                                     acc, phi, blocks, wanted)


# --- Barnes–Hut tree -----------------------------------------------------------------
@jit(inline="always")
def _bounding_cube(px, py, pz):
    """Centre and half side of the cube around all particles (a little larger, never 0)."""
    lo = np.array([px.min(), py.min(), pz.min()])
    hi = np.array([px.max(), py.max(), pz.max()])
    half = 0.5 * max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2])
    if half == 0.0:
        half = 1.0
    half *= 1.0 + 1e-12
    return 0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), 0.5 * (lo[2] + hi[2]), half


@jit(inline="always")
def _at_one_point(order, s, e, px, py, pz):
    """True when the particles ``order[s:e]`` all sit at the same point."""
    j0 = order[s]
    for t in range(s + 1, e):
        j = order[t]
        if px[j] != px[j0] or py[j] != py[j0] or pz[j] != pz[j0]:
            return False
    return True


@jit(inline="always")
def _sort_into_octants(order, tmp, s, e, px, py, pz, cx, cy, cz, counts, offs):
    """Counting sort (stable) of ``order[s:e]`` into the 8 octants about (cx, cy, cz).

    Afterwards octant c holds ``order[offs[c]:offs[c + 1]]``.
    """
    for c in range(8):
        counts[c] = 0
    for t in range(s, e):
        j = order[t]
        c = (4 if px[j] > cx else 0) + (2 if py[j] > cy else 0) + (1 if pz[j] > cz else 0)
        counts[c] += 1
    offs[0] = s
    for c in range(8):
        offs[c + 1] = offs[c] + counts[c]
    for c in range(8):
        counts[c] = offs[c]
    for t in range(s, e):
        j = order[t]
        c = (4 if px[j] > cx else 0) + (2 if py[j] > cy else 0) + (1 if pz[j] > cz else 0)
        tmp[counts[c]] = j
        counts[c] += 1
    for t in range(s, e):
        order[t] = tmp[t]


@jit(inline="always")
def _push_children(st_s, st_e, st_d, st_p, st_c, top, offs, depth, k, cx, cy, cz, hf):
    """Push the non-empty octants of node k; returns the new stack height.

    The last octant is pushed first, so octant 0 is created next (pre-order).
    """
    q = 0.5 * hf
    for c in range(7, -1, -1):
        if offs[c + 1] > offs[c]:
            st_s[top] = offs[c]
            st_e[top] = offs[c + 1]
            st_d[top] = depth + 1
            st_p[top] = k
            st_c[top, 0] = cx + (q if c & 4 else -q)
            st_c[top, 1] = cy + (q if c & 2 else -q)
            st_c[top, 2] = cz + (q if c & 1 else -q)
            st_c[top, 3] = q
            top += 1
    return top


@jit(inline="always")
def _skip_pointers(parent, nn):
    """``skip[k]``: the first node after node k's subtree, from the parents (pre-order)."""
    size = np.ones(nn, np.int64)
    for k in range(nn - 1, 0, -1):
        size[parent[k]] += size[k]
    return np.arange(nn) + size


@jit
def _build_tree_capped(px, py, pz, leaf_size, max_depth, cap):
    """Build a 2^d-tree (octree in 3-D) over the particles; flat arrays, pre-order.

    Returns ``order`` (particle indices in tree order: the particles of node k
    are ``order[start[k]:end[k]]``), the node ranges, each node's cube side and
    ``skip``: the index of the next node that is not in node k's subtree (node
    k is a leaf when ``skip[k] == k + 1``; its children follow it directly).
    If more than ``cap`` nodes are needed, ``skip`` comes back empty.
    """
    n = px.size
    order = np.arange(n)
    tmp = np.empty(n, np.int64)
    start = np.empty(cap, np.int64)
    end = np.empty(cap, np.int64)
    side = np.empty(cap)
    parent = np.empty(cap, np.int64)
    # explicit stack of nodes to create: range, depth, parent, cube centre and half side
    st_s = np.empty(8 * (max_depth + 2), np.int64)
    st_e = np.empty_like(st_s)
    st_d = np.empty_like(st_s)
    st_p = np.empty_like(st_s)
    st_c = np.empty((8 * (max_depth + 2), 4))
    st_s[0] = 0
    st_e[0] = n
    st_d[0] = 0
    st_p[0] = -1
    st_c[0, 0], st_c[0, 1], st_c[0, 2], st_c[0, 3] = _bounding_cube(px, py, pz)
    top = 1
    nn = 0
    counts = np.zeros(8, np.int64)
    offs = np.zeros(9, np.int64)
    while top > 0:
        top -= 1
        s = st_s[top]
        e = st_e[top]
        if nn == cap:
            return order, start, end, side, np.zeros(0, np.int64)
        k = nn
        nn += 1
        start[k] = s
        end[k] = e
        side[k] = 2.0 * st_c[top, 3]
        parent[k] = st_p[top]
        if e - s <= leaf_size or st_d[top] >= max_depth:
            continue
        if _at_one_point(order, s, e, px, py, pz):     # a leaf, whatever its size
            continue
        cx = st_c[top, 0]
        cy = st_c[top, 1]
        cz = st_c[top, 2]
        _sort_into_octants(order, tmp, s, e, px, py, pz, cx, cy, cz, counts, offs)
        top = _push_children(st_s, st_e, st_d, st_p, st_c, top, offs, st_d[top], k,
                             cx, cy, cz, st_c[top, 3])
    return order, start[:nn], end[:nn], side[:nn], _skip_pointers(parent, nn)


def _build_tree(px, py, pz, leaf_size, max_depth=_MAX_DEPTH):
    """:func:`_build_tree_capped` with a node budget that doubles until it suffices."""
    cap = 2 * px.size + 64
    while True:
        out = _build_tree_capped(px, py, pz, leaf_size, max_depth, cap)
        if out[4].size:
            return out
        cap *= 2


@jit
def _node_moments(xs, ys, zs, ms, hs, start, end):
    """Moments of every node from its particles (arrays in tree order).

    Returns ``(mass, com, hmax, bmax, quad)``: total mass, centre of mass (nn, 3),
    largest smoothing length, extent (largest distance of a particle from the
    centre of mass) and the traceless quadrupole tensor about the centre of mass,
    Q_ab = sum m (3 y_a y_b - y^2 delta_ab), as (xx, yy, zz, xy, xz, yz).
    """
    nn = start.size
    mass = np.empty(nn)
    com = np.empty((nn, 3))
    hmax = np.empty(nn)
    bmax = np.empty(nn)
    quad = np.empty((nn, 6))
    for k in range(nn):
        mt = 0.0
        sx = 0.0
        sy = 0.0
        sz = 0.0
        hm = 0.0
        for t in range(start[k], end[k]):
            mt += ms[t]
            sx += ms[t] * xs[t]
            sy += ms[t] * ys[t]
            sz += ms[t] * zs[t]
            hm = max(hm, hs[t])
        gx = sx / mt
        gy = sy / mt
        gz = sz / mt
        b2 = 0.0
        qxx = 0.0
        qyy = 0.0
        qzz = 0.0
        qxy = 0.0
        qxz = 0.0
        qyz = 0.0
        for t in range(start[k], end[k]):
            dx = xs[t] - gx
            dy = ys[t] - gy
            dz = zs[t] - gz
            y2 = dx * dx + dy * dy + dz * dz
            b2 = max(b2, y2)
            mk = ms[t]
            qxx += mk * (3.0 * dx * dx - y2)
            qyy += mk * (3.0 * dy * dy - y2)
            qzz += mk * (3.0 * dz * dz - y2)
            qxy += mk * 3.0 * dx * dy
            qxz += mk * 3.0 * dx * dz
            qyz += mk * 3.0 * dy * dz
        mass[k] = mt
        com[k, 0] = gx
        com[k, 1] = gy
        com[k, 2] = gz
        hmax[k] = hm
        bmax[k] = math.sqrt(b2)
        quad[k, 0] = qxx
        quad[k, 1] = qyy
        quad[k, 2] = qzz
        quad[k, 3] = qxy
        quad[k, 4] = qxz
        quad[k, 5] = qyz
    return mass, com, hmax, bmax, quad


@jit
def _groups(start, end, skip, group_size):
    """The largest nodes holding at most ``group_size`` particles (or leaves).

    They partition the particles into contiguous runs of the tree order.
    """
    nn = skip.size
    out = np.empty(nn, np.int64)
    ng = 0
    k = 0
    while k < nn:
        if end[k] - start[k] <= group_size or skip[k] == k + 1:
            out[ng] = k
            ng += 1
            k = skip[k]
        else:
            k += 1
    return out[:ng]


@jit(inline="always")
def _walk_group(gk, node, skip, start, end, quadrupole, lst, rs, re):
    """The tree walk of group ``gk``: accepted nodes into ``lst``, opened leaves into runs.

    A node is accepted for the whole group when it passes the opening test from
    the point of the group's bounding sphere nearest to it, hence for every
    particle of the group. Returns ``(nl, nr)``: the nodes ``lst[:, :nl]`` (centre
    of mass, mass, quadrupole; one row per quantity) and the runs ``rs[:nr]:re[:nr]`` of particles
    (adjacent leaves merged) to sum directly.
    """
    nn = skip.size
    gx = node[gk, 0]
    gy = node[gk, 1]
    gz = node[gk, 2]
    rg = node[gk, 5]
    hg2 = 2.0 * node[gk, 6]
    nl = 0
    nr = 0
    k = 0
    while k < nn:
        dx = gx - node[k, 0]
        dy = gy - node[k, 1]
        dz = gz - node[k, 2]
        d2 = dx * dx + dy * dy + dz * dz
        lim = max(node[k, 4], hg2 + node[k, 5]) + rg
        if d2 > lim * lim:
            for col in range(4):
                lst[col, nl] = node[k, col]
            if quadrupole:
                for col in range(6):
                    lst[4 + col, nl] = node[k, 8 + col]
            nl += 1
            k = skip[k]
        elif skip[k] == k + 1:
            if nr > 0 and re[nr - 1] == start[k]:
                re[nr - 1] = end[k]          # adjacent leaf: extend the run
            else:
                rs[nr] = start[k]
                re[nr] = end[k]
                nr += 1
            k += 1
        else:
            k += 1
    return nl, nr


@jit(fastmath=_SUMS)
def _add_quadrupoles(xi, yi, zi, lst, ax, ay, az, ph):
    """Add monopole and quadrupole of the accepted nodes to the sums of one particle.

    The nodes are the columns of ``lst``; its rows are centre of mass (3), mass, Qxx, Qyy,
    Qzz, Qxy, Qxz, Qyz.
    """
    cx = lst[0]
    cy = lst[1]
    cz = lst[2]
    cm = lst[3]
    qxx = lst[4]
    qyy = lst[5]
    qzz = lst[6]
    qxy = lst[7]
    qxz = lst[8]
    qyz = lst[9]
    for q in range(cx.size):
        dx = xi - cx[q]
        dy = yi - cy[q]
        dz = zi - cz[q]
        inv_r2 = 1.0 / (dx * dx + dy * dy + dz * dz)
        inv_r = math.sqrt(inv_r2)
        mr = cm[q] * inv_r
        qx = qxx[q] * dx + qxy[q] * dy + qxz[q] * dz
        qy = qxy[q] * dx + qyy[q] * dy + qyz[q] * dz
        qz = qxz[q] * dx + qyz[q] * dy + qzz[q] * dz
        inv_r5 = inv_r * inv_r2 * inv_r2
        rqr = (dx * qx + dy * qy + dz * qz) * inv_r5
        f = (mr + 2.5 * rqr) * inv_r2
        ax += qx * inv_r5 - f * dx
        ay += qy * inv_r5 - f * dy
        az += qz * inv_r5 - f * dz
        ph -= mr + 0.5 * rqr
    return ax, ay, az, ph


@jit
def _walk_chunk(c, xs, ys, zs, ms, ihs, order, start, end, skip, node, groups, n_chunks,
                quadrupole, want_phi, acc, phi, wanted):
    """Walk the groups c, c + n_chunks, ... and write acc/phi of their particles.

    ``node[k]`` holds: centre of mass (3), mass, max(side/theta, 2 h_max + b_max),
    b_max, h_max, side, quadrupole (6). Each particle's sum is the multipoles of
    its group's accepted nodes, then the direct sum over the opened leaves, in
    that order; both are the vectorised loops of the brute-force sum (node lists
    and runs passed as array views), the leaves with the branch-free softened law.
    Only the particles s with ``wanted[s]`` (tree order) are summed; ``groups`` holds
    only groups with at least one of them.
    """
    nn = skip.size
    lst = np.empty((10, nn))            # accepted nodes: com, mass, quadrupole (one row each)
    rs = np.empty(nn, np.int64)         # runs of particles to sum directly
    re = np.empty(nn, np.int64)
    for gi in range(c, groups.size, n_chunks):
        gk = groups[gi]
        nl, nr = _walk_group(gk, node, skip, start, end, quadrupole, lst, rs, re)
        for s in range(start[gk], end[gk]):
            if not wanted[s]:
                continue
            xi = xs[s]
            yi = ys[s]
            zi = zs[s]
            if quadrupole:
                ax, ay, az, ph = _add_quadrupoles(xi, yi, zi, lst[:, :nl], 0.0, 0.0, 0.0, 0.0)
            else:
                ax, ay, az, ph = _add_far(xi, yi, zi, lst[0, :nl], lst[1, :nl], lst[2, :nl], lst[3, :nl],
                                          0.0, 0.0, 0.0, 0.0)
            for q in range(nr):
                a = rs[q]
                b = re[q]
                ax, ay, az, ph = _add_near(xi, yi, zi, ihs[s], xs[a:b], ys[a:b], zs[a:b], ms[a:b], ihs[a:b],
                                           s - a, ax, ay, az, ph)
            i = order[s]
            acc[i, 0] = ax
            acc[i, 1] = ay
            acc[i, 2] = az
            if want_phi:
                phi[i] = ph


def _walk(xs, ys, zs, ms, ihs, order, start, end, skip, node, groups, n_chunks,
          quadrupole, want_phi, acc, phi, wanted):
    """Group walk in parallel over chunks of groups.

    Chunk c holds the groups c, c + n_chunks, ..., spread over the tree for balance.
    Each particle's sum is done by one call in a fixed order, so the result does not
    depend on the threads.
    """
    for c in prange(n_chunks):
        _walk_chunk(c, xs, ys, zs, ms, ihs, order, start, end, skip, node, groups,
                    n_chunks, quadrupole, want_phi, acc, phi, wanted)


_walk_serial, _walk_parallel = serial_and_parallel(_walk)


# --- input checks and the public functions ------------------------------------------------
def _per_particle(name, value, n):
    a = np.asarray(value, dtype=np.float64)
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have shape ({n},), got shape {a.shape}")
    if not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise ValueError(f"{name} must be positive and finite")
    return np.ascontiguousarray(a)


def _check_G(G):
    G = float(G)
    if not (G > 0 and math.isfinite(G)):
        raise ValueError(f"G must be positive and finite, got {G!r}")
    return G


def _check_theta(theta):
    try:
        theta = float(theta)
    except (TypeError, ValueError):
        raise ValueError(f"theta must be a number >= 0, got {theta!r}") from None
    if not theta >= 0 or not math.isfinite(theta):
        raise ValueError(f"opening angle theta must be finite and >= 0 (0 = exact direct sum), "
                         f"got {theta!r}")
    return theta


def _prepare(x, m, h, G):
    x = as_positions(x)
    n, d = x.shape
    m = _per_particle("masses m", m, n)
    h = _per_particle("smoothing lengths h", h, n)
    G = _check_G(G)
    cols = [np.ascontiguousarray(x[:, k]) for k in range(d)]
    cols += [np.zeros(n)] * (3 - d)
    return x, m, h, G, cols


def _finish(acc3, phi, d, G, potential):
    acc = np.ascontiguousarray(acc3[:, :d]) * G
    return acc, (phi * G if potential else None)


def _target_mask(targets, n):
    """The boolean mask of the particles ``targets`` (indices) asks for, or None for all."""
    if targets is None:
        return None
    rows = np.asarray(targets)
    if rows.ndim != 1 or not np.issubdtype(rows.dtype, np.integer):
        raise ValueError(f"targets must be a 1-D array of particle indices, got {targets!r}")
    if rows.size and (rows.min() < 0 or rows.max() >= n):
        raise ValueError(f"targets must be indices in [0, {n}), got values from {rows.min()} to {rows.max()}")
    mask = np.zeros(n, np.bool_)
    mask[rows] = True
    return mask


def brute_gravity(x: ArrayLike, m: ArrayLike, h: ArrayLike, G: float = G_SI, potential: bool = True,
                  theta: float | None = None, targets: ArrayLike | None = None
                  ) -> tuple[np.ndarray, np.ndarray | None]:
    """Softened self-gravity by direct summation over all pairs (O(N^2)).

    Same arguments and result as :func:`gravity`; ``theta`` is accepted for a
    uniform call signature and ignored.
    """
    x, m, h, G, (px, py, pz) = _prepare(x, m, h, G)
    n, d = x.shape
    acc = np.zeros((n, 3))
    phi = np.zeros(n)
    mask = _target_mask(targets, n)
    if n:
        work = n * n if mask is None else n * int(mask.sum())
        _brute_sum(px, py, pz, m, h, potential, acc, phi, _use_parallel(n, work), mask)
    return _finish(acc, phi, d, G, potential)


def tree_gravity(x: ArrayLike, m: ArrayLike, h: ArrayLike, G: float = G_SI, potential: bool = True,
                 theta: float = 0.5, leaf_size: int = _LEAF_SIZE, group_size: int = _GROUP_SIZE,
                 quadrupole: bool = False, targets: ArrayLike | None = None
                 ) -> tuple[np.ndarray, np.ndarray | None]:
    r"""Softened self-gravity with a Barnes–Hut tree (O(N log N)).

    **Opening criterion.** A node of cube side :math:`s`, centre of mass
    :math:`\mathbf{c}`, largest smoothing length :math:`h_\mathrm{max}` and
    extent :math:`b_\mathrm{max}` (largest distance of its particles from
    :math:`\mathbf{c}`) may be replaced by its multipole for particle *i* at
    distance :math:`D = |\mathbf{x}_i - \mathbf{c}|` only if

    .. math::

        s / D < \theta \quad\text{and}\quad D > 2\max(h_i, h_\mathrm{max}) + b_\mathrm{max},

    so every pair between *i* and the node is in the Newtonian regime of
    Eqn. (11) and *i* is not inside the node. Otherwise the node is opened;
    the particles of an opened leaf are summed with the exact softened law.

    **Group walk.** Particles are walked in groups of at most ``group_size``
    neighbours in the tree (the largest nodes that small): one walk per group,
    testing the criterion at the point of the group's bounding sphere nearest
    the node, with the group's largest h. A node accepted for the group
    therefore passes the test above for every particle in it; the walk cost is
    shared and the sums become dense loops like the brute-force ones. The
    price is a slightly more conservative test (more accurate at a given
    :math:`\theta`). ``theta = 0`` opens everything: the direct sum, in tree
    order instead of index order (equal up to round-off).

    Parameters
    ----------
    x, m, h, G, potential
        As for :func:`gravity`.
    theta : float
        Opening angle (>= 0).
    leaf_size : int
        Most particles per leaf (leaves of coincident particles and leaves at
        the depth cap of 48 levels may hold more).
    group_size : int
        Most particles sharing one walk.
    quadrupole : bool
        Add the nodes' quadrupole moments. Measured on a 50 000-particle
        Plummer sphere: a median force error of 1.5e-4 costs 0.6x the time of
        the monopole walk (theta 0.5 instead of 0.3), but near 5e-4 - 1e-3 the
        two cost the same (monopole at theta 0.5 ~ quadrupole at 0.65), so the
        default is the monopole.
    targets : array_like of int, optional
        As for :func:`gravity`: only the groups holding a target are walked.

    Returns
    -------
    acc, phi
        As for :func:`gravity`.
    """
    theta = _check_theta(theta)
    leaf_size, group_size = _check_tree_sizes(leaf_size, group_size)
    x, m, h, G, (px, py, pz) = _prepare(x, m, h, G)
    n, d = x.shape
    acc = np.zeros((n, 3))
    phi = np.zeros(n)
    if n == 0:
        return _finish(acc, phi, d, G, potential)
    mask = _target_mask(targets, n)
    order, start, end, side, skip = _build_tree(px, py, pz, leaf_size, _MAX_DEPTH)
    xs, ys, zs, ms, hs = px[order], py[order], pz[order], m[order], h[order]
    node = _node_table(xs, ys, zs, ms, hs, start, end, side, theta)
    groups = _groups(start, end, skip, group_size)
    wanted = np.ones(n, np.bool_) if mask is None else np.ascontiguousarray(mask[order])
    if mask is not None:                # only the groups that hold a target
        count = np.concatenate(([0], np.cumsum(wanted)))
        groups = groups[count[end[groups]] > count[start[groups]]]
    n_chunks = max(min(groups.size, 256), 1)
    # rough work estimate for the serial/parallel choice (measured: ~3000
    # interactions per particle at theta = 0.5, growing like 1/theta^2 or so)
    work = (n if mask is None else int(mask.sum())) * min(n, 1000.0 / max(theta, 0.1) ** 2)
    fn = _walk_parallel if _use_parallel(n, work) else _walk_serial
    fn(xs, ys, zs, ms, 1.0 / hs, order, start, end, skip, node, groups, n_chunks,
       bool(quadrupole), bool(potential), acc, phi, wanted)
    return _finish(acc, phi, d, G, potential)


def _check_tree_sizes(leaf_size, group_size):
    leaf_size = int(leaf_size)
    group_size = int(group_size)
    if leaf_size < 1 or group_size < 1:
        raise ValueError(f"leaf_size and group_size must be >= 1, got {leaf_size!r}, {group_size!r}")
    return leaf_size, group_size


def _node_table(xs, ys, zs, ms, hs, start, end, side, theta):
    """One row per node for the walk.

    Columns: centre of mass (3), mass, opening distance max(side/theta, 2 h_max + b_max),
    b_max, h_max, side, quadrupole (6).
    """
    mass, com, hmax, bmax, quad = _node_moments(xs, ys, zs, ms, hs, start, end)
    node = np.empty((side.size, 14))
    node[:, 0:3] = com
    node[:, 3] = mass
    with np.errstate(divide="ignore"):
        node[:, 4] = np.maximum(side / theta if theta > 0 else np.inf, 2.0 * hmax + bmax)
    node[:, 5] = bmax
    node[:, 6] = hmax
    node[:, 7] = side
    node[:, 8:14] = quad
    return node


#: The interchangeable methods of :func:`gravity`; each is called as
#: ``fn(x, m, h, G=G, potential=potential, theta=theta)``, and with ``targets=`` (the
#: particles whose sums are wanted) by the individual time steps.
GRAVITY_METHODS = {
    "brute": brute_gravity,
    "tree": tree_gravity,
}


def gravity(x: ArrayLike, m: ArrayLike, h: ArrayLike, G: float = G_SI, method: str = "brute",
            theta: float = 0.5, potential: bool = True,
            targets: ArrayLike | None = None) -> tuple[np.ndarray, np.ndarray | None]:
    r"""Softened gravitational acceleration and potential of every particle, Eqn. (12).

    Parameters
    ----------
    x : array_like, shape (N,) or (N, d), d in 1..3
        Positions (m). NaN or inf are refused.
    m : float or array_like, shape (N,)
        Masses (kg), positive.
    h : float or array_like, shape (N,)
        Smoothing lengths (m), positive; the softening of the cubic spline
        reaches to 2h (Eqn. 11).
    G : float
        Newton's constant (SI by default).
    method : {"brute", "tree"}
        Entry of :data:`GRAVITY_METHODS`.
    theta : float
        Opening angle of the tree (>= 0; 0 = exact direct sum). Checked for
        every method, used by ``"tree"`` only.
    potential : bool
        Also return the potential of each particle.
    targets : array_like of int, optional
        Compute only these particles' acceleration and potential (the field of *all*
        particles at them); the other rows are 0. For the individual time steps, which
        update only the particles whose step ends (:mod:`sphcourse.solver.hierarchy`).

    Returns
    -------
    acc : numpy.ndarray, shape (N, d)
        :math:`\mathbf{a}_i = -\frac{G}{2}\sum_j m_j[\phi'(r_{ij},h_i) +
        \phi'(r_{ij},h_j)]\,\mathbf{x}_{ij}/r_{ij}` (m/s²).
    phi : numpy.ndarray, shape (N,), or None
        :math:`\Phi_i = \frac{G}{2}\sum_{j\ne i} m_j[\phi(r_{ij},h_i) +
        \phi(r_{ij},h_j)]` (J/kg), without the self term; the total potential
        energy is :func:`potential_energy` ``(m, phi)`` :math:`= \tfrac12\sum_i m_i\Phi_i`.
        ``None`` when ``potential`` is false.
    """
    try:
        fn = GRAVITY_METHODS[method]
    except (KeyError, TypeError):
        raise ValueError(
            f"unknown gravity method {method!r}; known: {', '.join(sorted(GRAVITY_METHODS))}"
        ) from None
    theta = _check_theta(theta)
    if targets is None:
        return fn(x, m, h, G=G, potential=potential, theta=theta)
    return fn(x, m, h, G=G, potential=potential, theta=theta, targets=targets)


def potential_energy(m: ArrayLike, phi: np.ndarray) -> float:
    r"""Total potential energy :math:`E_\mathrm{pot} = \tfrac12\sum_i m_i \Phi_i` (J)."""
    return 0.5 * float(np.dot(np.asarray(m, dtype=np.float64) * np.ones_like(phi), phi))


# --- numpy twin ------------------------------------------------------------------------
def _dphidr_np(r, h):
    R = r / h
    inner = (4 / 3 * R - 6 / 5 * R**3 + 0.5 * R**4) / h**2
    with np.errstate(divide="ignore", invalid="ignore"):
        outer = (8 / 3 * R - 3 * R**2 + 6 / 5 * R**3 - R**4 / 6 - 1 / (15 * R**2)) / h**2
        newton = 1 / r**2
    return np.where(R < 1, inner, np.where(R < 2, outer, newton))


def _phi_np(r, h):
    R = r / h
    inner = (2 / 3 * R**2 - 3 / 10 * R**4 + R**5 / 10 - 7 / 5) / h
    with np.errstate(divide="ignore", invalid="ignore"):
        outer = (4 / 3 * R**2 - R**3 + 3 / 10 * R**4 - R**5 / 30 - 8 / 5 + 1 / (15 * R)) / h
        newton = -1 / r
    return np.where(R < 1, inner, np.where(R < 2, outer, newton))


def gravity_numpy(x: ArrayLike, m: ArrayLike, h: ArrayLike, G: float = G_SI, potential: bool = True,
                  block: int = 1024) -> tuple[np.ndarray, np.ndarray | None]:
    """numpy-broadcasting twin of :func:`gravity` (all pairs, rows in blocks).

    Written from the formulas independently of the compiled code; O(N^2)
    time and O(block * N) memory. Same results up to round-off.
    """
    x, m, h, G, _ = _prepare(x, m, h, G)
    n, d = x.shape
    acc = np.zeros((n, d))
    phi = np.zeros(n)
    for a in range(0, n, block):
        b = min(a + block, n)
        dx = x[a:b, None, :] - x[None, :, :]
        r = np.sqrt(np.sum(dx * dx, axis=-1))
        hi = h[a:b, None]
        hj = h[None, :]
        dphi = 0.5 * (_dphidr_np(r, hi) + _dphidr_np(r, hj))
        with np.errstate(divide="ignore", invalid="ignore"):
            fac = np.where(r > 0, m[None, :] * dphi / r, 0.0)
        acc[a:b] = -np.sum(fac[..., None] * dx, axis=1)
        if potential:
            pot = 0.5 * m[None, :] * (_phi_np(r, hi) + _phi_np(r, hj))
            pot[np.arange(b - a), np.arange(a, b)] = 0.0       # no self term
            phi[a:b] = np.sum(pot, axis=1)
    return acc * G, (phi * G if potential else None)

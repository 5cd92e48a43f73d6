r"""Density by summation — the first line of the manual's Eqn. (2)."""
from __future__ import annotations

import numpy as np
from numba import literally

from sphcourse.solver._jit import PARALLEL_MIN_N, jit, pick, prange, serial_and_parallel
from sphcourse.solver.effects.base import Context, Effect, Param
from sphcourse.solver.kernels import (
    Kernel,
    _dist2,
    _dshape,
    _for_kernel,
    _ipow,
    _lane_sum,
    _pow_dim,
    _shape,
    compiled_id,
)
from sphcourse.solver.neighbours import Neighbours, chunk_rows

#: particles per work item of the parallel pair loops (each item allocates its scratch once)
CHUNK = 256


@jit
def _density_terms(kernel_id, args):
    """w[k] <- m_j W_ij (without sigma), given r_ij^2, h_j and w[k] = m_j (Eqns. 2 and 7).

    ``args`` is ``(d, nn, r2, hj, w, hi)``. Called through
    :func:`~sphcourse.solver.kernels._for_kernel`: compiled once per kernel, with
    ``kernel_id`` a constant, so that the loop vectorises. (For h_j = h_i,
    2 / (h_i + h_j) is exactly 1 / h_i: one formula serves both.)
    """
    literally(kernel_id)
    d, nn, r2, hj, w, hi = args
    for k in range(nn):
        inv_h = 2.0 / (hi + hj[k])                          # 1 / h_ij (Eqn. 7)
        w[k] = w[k] * _pow_dim(inv_h, d) * _shape(kernel_id, d, np.sqrt(r2[k]) * inv_h)


@jit(inline="always")
def _density_row_1d(i, x, m, h, idx, k0, k1, kernel_id):
    """sum_j m_j W_ij / sigma of particle i's neighbours in 1-D, pair after pair (Eqns. 2 and 7).

    In 1-D the lists are too short for the gather into contiguous arrays to pay (see
    :func:`~sphcourse.solver.effects.pressure._pressure_row_1d`): one scalar loop in list
    order, with r = |x_ij|.
    """
    xi0 = x[i, 0]
    hi = h[i]
    inv_hi = 1.0 / hi
    acc = 0.0
    for k in range(k0, k1):
        j = idx[k]
        hj = h[j]
        inv_h = inv_hi if hj == hi else 2.0 / (hi + hj)     # 1 / h_ij (Eqn. 7; the same number)
        acc += m[j] * inv_h * _shape(kernel_id, 1, abs(xi0 - x[j, 0]) * inv_h)
    return acc


def _density_sum(x, m, h, off, idx, kernel_id, sigma, rho):
    n, d = x.shape
    if d == 1:
        for i in prange(n):
            self_term = m[i] * (1.0 / h[i]) * _shape(kernel_id, 1, 0.0)
            rho[i] = sigma * (self_term + _density_row_1d(i, x, m, h, idx, off[i], off[i + 1], kernel_id))
        return
    for ch in prange((n + CHUNK - 1) // CHUNK):
        i0, i1, most = chunk_rows(off, ch, CHUNK)
        scratch = np.empty((3, most))
        r2 = scratch[0]
        hj = scratch[1]
        w = scratch[2]
        for i in range(i0, i1):
            b0 = off[i]
            nn = off[i + 1] - b0
            hi = h[i]
            inv_hi = 1.0 / hi
            # gather: squared distances, h_j and m_j of the neighbours (scalar loads) ...
            if d == 3:                      # the same sum as _dist2, with x_i in registers
                xi0 = x[i, 0]
                xi1 = x[i, 1]
                xi2 = x[i, 2]
                for k in range(nn):
                    j = idx[b0 + k]
                    e0 = xi0 - x[j, 0]
                    e1 = xi1 - x[j, 1]
                    e2 = xi2 - x[j, 2]
                    r2[k] = e0 * e0 + e1 * e1 + e2 * e2
                    hj[k] = h[j]
                    w[k] = m[j]
            else:
                for k in range(nn):
                    j = idx[b0 + k]
                    r2[k] = _dist2(x, i, j)
                    hj[k] = h[j]
                    w[k] = m[j]
            # ... then m_j W_ij over contiguous arrays: a vectorised loop, compiled once per
            # kernel (a loop that could take any of the kernels' shapes would not vectorise)
            _for_kernel(kernel_id, _density_terms, (d, nn, r2, hj, w, hi))
            self_term = m[i] * _pow_dim(inv_hi, d) * _shape(kernel_id, d, 0.0)
            rho[i] = sigma * (self_term + _lane_sum(w, nn))


_density_serial, _density_parallel = serial_and_parallel(_density_sum)


@jit
def _density_pairs_1d(x, m, h, off, idx, kernel_id, sigma, rho):
    """The density sum of a small 1-D run with each pair's kernel evaluated once.

    The pair (i, j) is taken from the list of its lower index and added to both sums:
    W_ij = W_ji (h_ij is symmetric), so half the kernel evaluations of the gather.
    Serial: the scatter into j's sum would race between threads (the engine uses it below
    PARALLEL_MIN_N particles, where the kernels run on one thread anyway). The same terms as
    :func:`_density_sum`, summed in another order.
    """
    n = x.shape[0]
    s = np.zeros(n)
    for i in range(n):
        xi0 = x[i, 0]
        hi = h[i]
        inv_hi = 1.0 / hi
        mi = m[i]
        acc = 0.0
        for k in range(off[i], off[i + 1]):
            j = idx[k]
            if j <= i:
                continue                # taken from j's list
            hj = h[j]
            inv_h = inv_hi if hj == hi else 2.0 / (hi + hj)     # 1 / h_ij (Eqn. 7; the same number)
            w = inv_h * _shape(kernel_id, 1, abs(xi0 - x[j, 0]) * inv_h)
            acc += m[j] * w
            s[j] += mi * w
        s[i] += acc
    for i in range(n):
        rho[i] = sigma * (m[i] * (1.0 / h[i]) * _shape(kernel_id, 1, 0.0) + s[i])


def density_sum(x: np.ndarray, m: np.ndarray, h: np.ndarray, nbrs: Neighbours, kernel: Kernel, dim: int,
                out: np.ndarray | None = None) -> np.ndarray:
    r"""Density summation :math:`\rho_i = \sum_j m_j W(r_{ij}, h_{ij})` (Eqn. 2, line 1).

    The self-term :math:`m_i W(0, h_i)` is included; pairs use the mean smoothing
    length :math:`h_{ij} = (h_i + h_j)/2` of Eqn. (7), which keeps the sum symmetric.
    Each particle gathers its own sum (in parallel for large N); a small 1-D run evaluates
    each pair's kernel once and adds it to both sums (:func:`_density_pairs_1d`).

    Parameters
    ----------
    x : ndarray (N, d)
    m, h : ndarray (N,)
    nbrs : sphcourse.solver.neighbours.Neighbours
        Full neighbour lists (``neighbour_lists(x, h, kernel.support)``).
    kernel : sphcourse.solver.kernels.Kernel
    dim : int
    out : ndarray (N,), optional

    Returns
    -------
    ndarray (N,)
    """
    kernel_id = compiled_id(kernel)
    rho = np.empty(x.shape[0]) if out is None else out
    if x.shape[1] == 1 and x.shape[0] < PARALLEL_MIN_N:       # each pair once, on one thread
        _density_pairs_1d(x, m, h, nbrs.offsets, nbrs.idx, kernel_id, kernel.norm(dim), rho)
    else:
        pick(_density_serial, _density_parallel, x.shape[0])(
            x, m, h, nbrs.offsets, nbrs.idx, kernel_id, kernel.norm(dim), rho)
    return rho


class DensitySummation(Effect):
    r"""Density from the particle positions, :math:`\rho_i = \sum_j m_j W_{ij}`."""

    name = "density_summation"
    summary = "density by summation over neighbours, rho_i = sum_j m_j W_ij"
    equations = "Eqn. 2 (first line)"
    needs = ("x", "m", "h")
    provides = ("rho",)
    PARAMS = {}

    def compute(self, state: dict, nbrs: Neighbours, ctx: Context) -> None:
        """Sum the density into ``state["rho"]`` (Eqn. 2, first line)."""
        density_sum(state["x"], state["m"], state["h"], nbrs, ctx.kernel, ctx.dim, out=state["rho"])


@jit
def _h_terms(kernel_id, args):
    """The pair terms of the h-solve at one h: w[k] <- m_j W-shape(q_k), dw[k] <- its h-derivative part.

    ``args`` is ``(d, nn, rr, mj, w, dw, hi)`` with q_k = r_k / h_i: w[k] = m_j f(q_k) and
    dw[k] = m_j (d f(q_k) + q_k f'(q_k)), so that sum_j m_j W_ij = sigma h^-d (self +
    sum_k w[k]) and its h-derivative is -sigma h^-(d+1) (d self + sum_k dw[k]). Called
    through :func:`~sphcourse.solver.kernels._for_kernel` (``kernel_id`` a constant) so that
    the loop vectorises.
    """
    literally(kernel_id)
    d, nn, rr, mj, w, dw, hi = args
    inv_h = 1.0 / hi
    for k in range(nn):
        q = rr[k] * inv_h
        f = _shape(kernel_id, d, q)
        w[k] = mj[k] * f
        dw[k] = mj[k] * (d * f + q * _dshape(kernel_id, d, q))


def _h_newton(x, m, h, off, idx, kernel_id, sigma, eta, tol, max_iter, h_limit, rho, iters, ok, solve):
    """Per particle: solve sum_j m_j W(r_ij, h) = m_i (eta / h)^d for h by Newton's method.

    Only neighbours in the particle's (gather) list are used; ``h_limit`` is the
    largest h that list is complete for. ``ok[i]`` is False if the solution would
    need a larger list (the caller then rebuilds the lists and calls again). A particle
    with ``solve[i]`` False keeps its h and gets the density summed at it.
    """
    n, d = x.shape
    for ch in prange((n + CHUNK - 1) // CHUNK):
        i0, i1, most = chunk_rows(off, ch, CHUNK)
        scratch = np.empty((4, most))
        rr = scratch[0]                 # r_ij of i's list, computed once for all iterations
        mj = scratch[1]
        w = scratch[2]
        dw = scratch[3]
        for i in range(i0, i1):
            b0 = off[i]
            nn = off[i + 1] - b0
            for k in range(nn):
                j = idx[b0 + k]
                rr[k] = np.sqrt(_dist2(x, i, j))
                mj[k] = m[j]
            self_f = m[i] * _shape(kernel_id, d, 0.0)
            hi = h[i]
            converged = False
            it = 0
            while solve[i] and it < max_iter:
                it += 1
                _for_kernel(kernel_id, _h_terms, (d, nn, rr, mj, w, dw, hi))
                norm = sigma / _ipow(hi, d)
                s = norm * (self_f + _lane_sum(w, nn))
                ds = -norm / hi * (d * self_f + _lane_sum(dw, nn))    # d/dh of the sum
                target = m[i] * _ipow(eta / hi, d)
                f = s - target
                fp = ds + d * target / hi
                step = f / fp if fp != 0.0 else 0.0
                hn = hi - step
                if hn < 0.7 * hi:                     # damped: at most 30 % per iteration
                    hn = 0.7 * hi
                elif hn > 1.3 * hi:
                    hn = 1.3 * hi
                done = abs(hn - hi) <= tol * hi
                hi = hn
                if hi > h_limit[i]:
                    break
                if done:
                    converged = True
                    break
            iters[i] = it
            ok[i] = (converged or not solve[i]) and hi <= h_limit[i]
            h[i] = min(hi, h_limit[i])
            # density at the final h
            _for_kernel(kernel_id, _h_terms, (d, nn, rr, mj, w, dw, h[i]))
            rho[i] = sigma / _ipow(h[i], d) * (self_f + _lane_sum(w, nn))


_h_newton_serial, _h_newton_parallel = serial_and_parallel(_h_newton)


def density_and_h(x: np.ndarray, m: np.ndarray, h: np.ndarray, kernel: Kernel, dim: int, eta: float = 1.2,
                  tol: float = 1e-6, max_iter: int = 30, margin: float = 1.15, search: str = "cell",
                  max_rebuilds: int = 10) -> tuple[np.ndarray, np.ndarray, dict]:
    r"""Solve density and smoothing length together (manual Eqns. 2 and 10).

    For every particle, find :math:`h_i` with
    :math:`\rho_i = \sum_j m_j W(r_{ij}, h_i) = m_i\,(\eta/h_i)^d`, i.e. Eqn. (10)
    :math:`h_i = \eta (m_i/\rho_i)^{1/d}` with the density of Eqn. (2) evaluated at
    that same :math:`h_i`. Newton's method per particle (steps damped to 30 %),
    to a relative tolerance ``tol`` in at most ``max_iter`` iterations, on
    neighbour lists built with ``margin`` times the current h; particles whose h
    outgrows their list get a new list, searched twice as far beyond h (up to 30 %)
    each time, at most ``max_rebuilds`` times. (:func:`density_and_h_rows` solves a few
    particles only.)

    Returns
    -------
    rho, h : ndarray (N,)
    info : dict
        ``iterations`` (largest per particle), ``rebuilds``, ``unconverged`` (count), and
        the last gather lists ``lists`` with their search lengths ``h_search`` (>= h: what
        :func:`~sphcourse.solver.neighbours.symmetric_from_gather` needs).
    """
    from sphcourse.solver.neighbours import neighbour_lists

    kernel_id = compiled_id(kernel)
    h = np.array(h, dtype=np.float64, copy=True)
    n = x.shape[0]
    rho = np.empty(n)
    iters = np.zeros(n, np.int64)
    ok = np.zeros(n, np.bool_)
    fn = pick(_h_newton_serial, _h_newton_parallel, n)
    solve, todo = np.ones(n, np.bool_), np.arange(n)
    rebuilds = 0
    max_it = 0
    reach = np.full(n, margin - 1.0)    # h_search = (1 + reach) h; doubled for an h that outgrew it
    while True:
        h_search = h * (1.0 + reach)
        nbrs = neighbour_lists(x, h_search, kernel.support, search, gather=True)
        fn(x, m, h, nbrs.offsets, nbrs.idx, kernel_id, kernel.norm(dim), float(eta), float(tol),
           int(max_iter), h_search, rho, iters, ok, solve)
        max_it = max(max_it, int(iters[todo].max())) if todo.size else max_it
        todo = np.flatnonzero(~ok)
        grew = todo[h[todo] >= h_search[todo] * (1 - 1e-12)]
        if grew.size == 0 or rebuilds >= max_rebuilds:
            break
        # searched farther for an h that outgrew its list: twice as far beyond h, but at most 30 %
        # (or margin - 1) per rebuild, as the old fixed margin 1.3 did: an h with no root (too
        # few neighbours ever) grows by at most that much per evaluation
        reach[grew] = np.maximum(margin - 1.0, np.minimum(np.maximum(2.0 * reach[grew], 0.1), 0.3))
        rebuilds += 1
    return rho, h, {"iterations": max_it, "rebuilds": rebuilds, "unconverged": int((~ok).sum()),
                    "lists": nbrs, "h_search": h_search}


def density_and_h_rows(x: np.ndarray, m: np.ndarray, h: np.ndarray, rows: np.ndarray, kernel: Kernel,
                       dim: int, eta: float = 1.2, tol: float = 1e-6, max_iter: int = 30,
                       margin: float = 1.15, max_rebuilds: int = 10) -> tuple[np.ndarray, np.ndarray, dict]:
    """:func:`density_and_h` for the particles ``rows`` alone; every other h is left as it is.

    The neighbours are searched for the rows only
    (:func:`~sphcourse.solver.active_lists.candidate_lists`), with the other particles at
    their present h: what the individual time steps do for the particles whose step ends.

    Returns
    -------
    rho, h : ndarray (N,)
        The rows' density and h (``rho`` is undefined elsewhere, ``h`` the input there).
    info : dict
        As for :func:`density_and_h`, with ``lists`` the rows' candidate lists.
    """
    from sphcourse.solver.active_lists import candidate_lists

    kernel_id = compiled_id(kernel)
    n = x.shape[0]
    h = np.array(h, dtype=np.float64, copy=True)
    rows = np.ascontiguousarray(rows, dtype=np.int64)
    rho = np.empty(n)
    iters = np.zeros(n, np.int64)
    ok = np.ones(n, np.bool_)
    solve = np.zeros(n, np.bool_)
    solve[rows] = True
    fn = pick(_h_newton_serial, _h_newton_parallel, rows.size)
    reach = np.full(n, margin - 1.0)
    rebuilds = 0
    while True:
        H = np.where(solve, h * (1.0 + reach), h)
        lists = candidate_lists(x, rows, H, H, kernel.support)
        fn(x, m, h, lists.offsets, lists.idx, kernel_id, kernel.norm(dim), float(eta), float(tol),
           int(max_iter), H, rho, iters, ok, solve)
        todo = rows[~ok[rows]]
        grew = todo[h[todo] >= H[todo] * (1 - 1e-12)]
        if grew.size == 0 or rebuilds >= max_rebuilds:
            break
        reach[grew] = np.maximum(margin - 1.0, np.minimum(np.maximum(2.0 * reach[grew], 0.1), 0.3))
        rebuilds += 1
    return rho, h, {"iterations": int(iters[rows].max()) if rows.size else 0, "rebuilds": rebuilds,
                    "unconverged": int((~ok[rows]).sum()), "lists": lists, "h_search": H}


class DensityAndSmoothingLength(Effect):
    r"""Density summation with a variable smoothing length solved from Eqn. (10).

    Replaces ``density_summation`` where h should follow the local particle spacing,
    :math:`h_i = \eta (m_i/\rho_i)^{1/d}` with :math:`\rho_i` summed at that same h.
    """

    name = "density_h_solve"
    summary = "density and variable h solved together: rho_i(h_i) = m_i (eta/h_i)^d, Newton"
    equations = "Eqns. 2 (first line) and 10"
    needs = ("x", "m", "h")
    provides = ("rho", "h")
    uses_neighbours = False            # builds its own (gather) lists while it iterates
    #: with ``ctx.active`` only the active particles' h and density are solved (their
    #: neighbours searched alone); the others keep theirs
    partial = True
    PARAMS = {
        "eta": Param(float, 1.2, lambda e: e > 0, "must be > 0", "the fudge factor of Eqn. 10"),
        "tol": Param(float, 1e-6, lambda t: 0 < t < 0.1, "must be in (0, 0.1)", "relative tolerance on h"),
        "max_iter": Param(int, 30, lambda k: k >= 1, "must be >= 1", "Newton iterations per particle"),
        "margin": Param(float, 1.15, lambda g: g >= 1.0, "must be >= 1",
                        "gather lists searched with margin * h; an h that outgrows them is solved "
                        "again on new lists (counted as rebuilds)"),
    }

    def __init__(self, **params):
        super().__init__(**params)
        self.stats = {"evaluations": 0, "iterations_max": 0, "rebuilds": 0, "unconverged_max": 0}
        self._gather = None             # the last evaluation's gather lists, their h_search, support

    def compute(self, state: dict, nbrs: object, ctx: Context) -> None:
        """Solve ``state["rho"]`` and ``state["h"]`` together (Eqns. 2 and 10)."""
        if ctx.active is None:
            rho, h, info = density_and_h(state["x"], state["m"], state["h"], ctx.kernel, ctx.dim,
                                         self.eta, self.tol, self.max_iter, self.margin)
            state["rho"][:] = rho
            state["h"][:] = h
        else:                           # the individual time steps: the active particles only
            rows = ctx.active
            rho, h, info = density_and_h_rows(state["x"], state["m"], state["h"], rows, ctx.kernel, ctx.dim,
                                              self.eta, self.tol, self.max_iter, self.margin)
            state["rho"][rows] = rho[rows]
            state["h"][rows] = h[rows]
        self._gather = (info["lists"], info["h_search"], ctx.kernel.support, ctx.active)
        st = self.stats
        st["evaluations"] += 1
        st["iterations_max"] = max(st["iterations_max"], info["iterations"])
        st["rebuilds"] += info["rebuilds"]
        st["unconverged_max"] = max(st["unconverged_max"], info["unconverged"])

    def lists_after(self, state: dict, support: float):
        """The symmetric lists at the h just solved, derived from this evaluation's gather lists.

        Every pair r_ij <= support (h_i + h_j) / 2 is in the gather list (searched with
        ``margin`` times the previous h, which bounds the new one) of the particle with the
        larger h: :func:`~sphcourse.solver.neighbours.symmetric_from_gather`. After a solve
        of the active rows only, their lists alone
        (:func:`~sphcourse.solver.active_lists.symmetric_rows`). None when the asked radius is
        larger than the kernel support the lists were searched with.
        """
        from sphcourse.solver.neighbours import symmetric_from_gather

        if self._gather is None:
            return None
        lists, h_search, searched, rows = self._gather
        if support > searched or not np.all(state["h"] <= h_search):
            return None                 # (an h changed since, e.g. by a subclass: search)
        if rows is not None:            # the lists of the active rows only
            from sphcourse.solver.active_lists import symmetric_rows

            return symmetric_rows(state["x"], state["h"], lists, rows, support)
        return symmetric_from_gather(state["x"], state["h"], lists, h_search, support)

    def report(self) -> dict:
        """Newton statistics of the run: evaluations, most iterations, rebuilds, unconverged."""
        return dict(self.stats)

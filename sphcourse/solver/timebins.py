r"""Time bins: each particle's own time step, rounded to a power-of-two hierarchy.

With a global step every particle takes the smallest step any particle needs. With
individual steps (SWIFT, Gadget, Phantom) particle i takes
:math:`\Delta t_i = \Delta t_\mathrm{min}\, 2^{k_i}`, the largest step of the hierarchy
within its own limits, so that a few hot or fast particles no longer set the pace of all.
This module holds the pieces that do not depend on the integrator:

* :func:`particle_time_steps` — each particle's own limit, the per-particle form of the
  engine's adaptive step (Courant, acceleration, energy);
* :func:`assign_levels` — the level :math:`k_i` of each step in the hierarchy;
* :func:`limit_levels` — the neighbour limiter of Saitoh & Makino (2009): no particle's step
  more than :math:`2^{\mathrm{gap}}` (default 4) times a neighbour's, so that a shock does
  not run into particles that sleep through it;
* :func:`update_fraction` — what the hierarchy costs in force evaluations, as a fraction of
  the global step's.

``benchmarks/time_bins.py`` measures with them what individual steps could save on the
course's scenes; :mod:`sphcourse.solver.hierarchy` steps the hierarchy
(``TimeControl(individual_steps=True)``).
"""
from __future__ import annotations

import numpy as np

from sphcourse.solver._jit import jit

__all__ = ["particle_time_steps", "assign_levels", "limit_levels", "update_fraction"]


def particle_time_steps(cfl: float, h: np.ndarray, dvdt: np.ndarray, signal_speed: np.ndarray | None = None,
                        e: np.ndarray | None = None, dedt: np.ndarray | None = None) -> np.ndarray:
    r"""Each particle's own limit on its time step.

    .. math::

        \Delta t_i = C \min\left(\frac{h_i}{v_{\mathrm{sig},i}},\
            \sqrt{\frac{h_i}{|\mathbf{a}_i|}},\ \frac{e_i}{|\dot e_i|}\Big|_{\dot e_i < 0}\right),

    the three limits of the engine's adaptive step (``TimeControl(cfl=...)``) per particle:
    the engine's global step is the smallest of these. A limit that does not apply (no
    signal speed, no acceleration, a particle that is not cooling) is infinite.

    Parameters
    ----------
    cfl : float
        The Courant number C.
    h : ndarray (N,)
    dvdt : ndarray (N, d)
    signal_speed : ndarray (N,), optional
        :math:`v_\mathrm{sig}`: the sound speed plus every effect's signal speed.
    e, dedt : ndarray (N,), optional
        Internal energy and its rate of change (the energy limit).

    Returns
    -------
    ndarray (N,)
    """
    h = np.asarray(h, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        dt = np.full(h.shape, np.inf)
        if signal_speed is not None:
            dt = np.where(signal_speed > 0, h / signal_speed, np.inf)
        amag = np.sqrt(np.sum(np.asarray(dvdt) ** 2, axis=1))
        dt = np.minimum(dt, np.where(amag > 0, np.sqrt(h / amag), np.inf))
        if e is not None and dedt is not None:
            dt = np.minimum(dt, np.where(dedt < 0, e / -dedt, np.inf))
    return cfl * dt


@jit
def _levels(dt, dt_min, max_level):
    n = dt.size
    out = np.zeros(n, np.int64)
    for i in range(n):
        k = 0
        while k < max_level and np.ldexp(dt_min, k + 1) <= dt[i]:    # exact: a power of two
            k += 1
        out[i] = k
    return out


def assign_levels(dt: np.ndarray, max_level: int = 20) -> tuple[float, np.ndarray]:
    r"""The hierarchy's finest step and each particle's level in it.

    The finest step is the smallest limit, :math:`\Delta t_\mathrm{min} = \min_i \Delta t_i`;
    particle i gets the largest :math:`k_i \le` ``max_level`` with
    :math:`\Delta t_\mathrm{min} 2^{k_i} \le \Delta t_i`: the longest step of the hierarchy
    within its limit.

    Parameters
    ----------
    dt : ndarray (N,)
        Positive limits (inf where none applies).
    max_level : int
        The largest level: no step longer than :math:`2^{\text{max\_level}}` finest steps.

    Returns
    -------
    dt_min : float
    levels : ndarray of int64 (N,)
    """
    dt = np.asarray(dt, dtype=np.float64)
    if dt.size == 0 or not np.all(dt > 0):
        raise ValueError("time steps must be positive (inf where no limit applies)")
    if isinstance(max_level, bool) or not isinstance(max_level, (int, np.integer)) \
            or not 0 <= max_level <= 60:
        raise ValueError(f"max_level must be an integer in [0, 60], got {max_level!r}")
    dt_min = float(dt.min())
    if not np.isfinite(dt_min):
        return np.inf, np.zeros(dt.size, np.int64)
    return dt_min, _levels(dt, dt_min, int(max_level))


@jit
def _limit(levels, offsets, idx, gap):
    n = levels.size
    out = levels.copy()
    top = 0
    for i in range(n):
        top = max(top, out[i])
    # from the finest steps outwards (Dijkstra's order): when level k is reached, every particle
    # that ends at k is at k already (it was lowered from a neighbour at k - gap, visited before)
    for k in range(top + 1):
        again = True
        while again:                    # once, unless gap = 0 lowers a particle to k itself
            again = False
            for i in range(n):
                if out[i] != k:
                    continue
                for q in range(offsets[i], offsets[i + 1]):
                    j = idx[q]
                    if out[j] > k + gap:
                        out[j] = k + gap
                        again = again or gap == 0
    return out


def limit_levels(levels: np.ndarray, offsets: np.ndarray, idx: np.ndarray, gap: int = 2) -> np.ndarray:
    r"""Lower levels until no particle's level is more than ``gap`` above a neighbour's.

    The time-step limiter of Saitoh & Makino (2009): :math:`k_j \le k_i + \mathrm{gap}` for
    every neighbour j of i, so a particle's step is at most :math:`2^{\mathrm{gap}}` times its
    neighbours' (they recommend 4, ``gap=2``). Steps only get shorter, and each level is the
    largest the constraint allows: the fixed point is taken from the finest level outwards,
    one sweep per level.

    Parameters
    ----------
    levels : ndarray of int (N,)
        From :func:`assign_levels`.
    offsets, idx : ndarray
        Symmetric neighbour lists (:func:`~sphcourse.solver.neighbours.neighbour_lists`).
    gap : int
        The largest difference of level between neighbours.

    Returns
    -------
    ndarray of int64 (N,)
    """
    levels = np.asarray(levels, dtype=np.int64)
    if isinstance(gap, bool) or not isinstance(gap, (int, np.integer)) or gap < 0:
        raise ValueError(f"gap must be an integer >= 0, got {gap!r}")
    if offsets.size != levels.size + 1:
        raise ValueError(f"lists for {offsets.size - 1} particles, levels for {levels.size}")
    return _limit(levels, np.asarray(offsets, np.int64), np.asarray(idx, np.int64), int(gap))


def update_fraction(levels: np.ndarray) -> float:
    r"""Force evaluations of the hierarchy per unit time, as a fraction of the global step's.

    Particle i is evaluated :math:`2^{-k_i}` times per finest step, against once with the
    global step: :math:`\frac1N \sum_i 2^{-k_i}`. This counts the particles whose forces are
    computed; what a step costs besides (a neighbour search or a gravity tree over all
    particles, the drift of all) does not shrink with it.
    """
    levels = np.asarray(levels)
    return float(np.mean(np.ldexp(1.0, -levels))) if levels.size else 0.0

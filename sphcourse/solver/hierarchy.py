r"""Individual time steps: the hierarchical kick–drift–kick leapfrog (block time steps).

With a global step every particle takes the smallest step any particle needs. Here each
particle takes its own step, a power of two times a *tick*, as in SWIFT, Gadget and Phantom.
The engine calls :func:`system_step` once per *system step*: at its start and at its end
every particle is at the same time (snapshots, checkpoints, the history and the state
checks see synchronised states, as with global steps). Inside it:

1. **Levels.** From each particle's own limit :math:`\Delta t_i`
   (:func:`~sphcourse.solver.timebins.particle_time_steps`): the system step is
   :math:`\Delta t_\mathrm{min} 2^K`, the longest particle step at its start (at most
   ``max_level`` levels above the finest, and not beyond ``t_end``; where several levels
   are in use the finest step is :data:`HEADROOM` = 0.9 of the smallest limit), cut into
   :math:`2^{K + 30}` ticks; particle i takes :math:`2^{k_i}` ticks, the longest power of
   two within its limit, lowered by the limiter of Saitoh & Makino (2009): no particle's
   step more than :math:`2^{\text{gap}}` times a neighbour's
   (:func:`~sphcourse.solver.timebins.limit_levels`).
2. **Kick, drift, kick.** Each particle opens its step with a half kick
   :math:`\mathbf{v}_{i,1/2} = \mathbf{v}_i + \tfrac{\Delta t_i}{2}\mathbf{a}_i`; *all*
   particles drift from event to event (:math:`\mathbf{x} \mathrel{+}= \delta t\,
   \mathbf{v}_{1/2}`); at the next tick at which some steps end, those particles (the
   *active* ones) get new forces and close their steps with the second half kick. The
   effects that can (``Effect.partial``: pressure, viscosity, conductivity, gravity)
   compute only the active rows; the others compute every row and the inactive rows keep
   their old derivatives. Neighbours that are in mid-step enter the active particles' forces
   with their predicted velocity and energy
   :math:`\mathbf{v}_j = \mathbf{v}_{j,1/2} + (t - t_{j,\mathrm{mid}})\,\mathbf{a}_j`.
3. **New steps.** An active particle takes its new level from its limit, no longer than
   the time allows (a step of :math:`2^k` ticks starts only at a multiple of :math:`2^k`),
   and at most ``gap`` levels above any neighbour's. A sleeping neighbour whose step is
   more than :math:`2^{\text{gap}}` times the new one is woken (Durier & Dalla Vecchia
   2012): its step is cut to end at the next tick of the level ``k + gap``, and its opening
   kick and the drift since are corrected as if it had taken the shorter step from its start.

When every particle is on one level the system step is exactly one step of
:func:`~sphcourse.solver.integrators.leapfrog_kdk` (the same arithmetic, the same bits).
The forces between two particles on different levels are applied at different times, so
momentum and energy are conserved only to the accuracy of the integration, not to
round-off (the tests state the bounds).
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sphcourse.solver._jit import jit
from sphcourse.solver.timebins import limit_levels

__all__ = ["HierarchyStats", "StepBelowTick", "system_step", "FINER_LEVELS"]

#: levels below the finest step of a system step's start that a particle may still drop to
#: within it (the ticks are 2^-30 of that step)
FINER_LEVELS = 30


class StepBelowTick(FloatingPointError):
    """A particle's own step limit fell below one tick of the system step (the step collapsed)."""

    def __init__(self, particle: int, tick: float):
        super().__init__(f"the time step of particle {particle} fell below the tick {tick:.3g} s of the "
                         "system step")
        self.particle = particle
        self.tick = tick


@dataclass
class HierarchyStats:
    """What the individual time steps did over a run, for its summary."""

    #: evaluations of the effects (one per event: a tick at which some steps end)
    evaluations: int = 0
    #: particles updated, summed over the evaluations (the global step updates all each time)
    particle_updates: int = 0
    #: particles whose step was cut short by the wake-up
    woken: int = 0
    #: the largest number of levels in use at the start of a system step
    levels_max: int = 0

    def summary(self, n_particles: int, system_steps: int) -> dict:
        """Plain numbers for ``RunResult.summary()``."""
        per = self.particle_updates / max(self.evaluations, 1) / max(n_particles, 1)
        return {"system_steps": system_steps, "evaluations": self.evaluations,
                "particle_updates": self.particle_updates,
                "mean_active_fraction": per, "woken": self.woken, "levels_max": self.levels_max}


@jit
def _tick_levels(dt, tick, top):
    """Per particle the largest k <= top with tick * 2**k <= dt[i] (-1 if even one tick is too long)."""
    out = np.empty(dt.size, np.int64)
    for i in range(dt.size):
        if not tick <= dt[i]:
            out[i] = -1
            continue
        k = min(max(int(np.log2(dt[i] / tick)) - 1, 0), top) if dt[i] < np.inf else top
        while k > 0 and np.ldexp(tick, k) > dt[i]:             # exact: powers of two
            k -= 1
        while k < top and np.ldexp(tick, k + 1) <= dt[i]:
            k += 1
        out[i] = k
    return out


@jit
def _kick(rows, v, v_half, a, e, e_half, dedt, beg, end, half_tick, evolve_e, opening):
    """Half kicks of the particles ``rows`` over their own steps (end - beg ticks).

    Opening: v_half = v + dt_i/2 a (and e); closing: v = v_half + dt_i/2 a.
    """
    d = v.shape[1]
    for q in range(rows.size):
        i = rows[q]
        w = (end[i] - beg[i]) * half_tick
        for c in range(d):
            if opening:
                v_half[i, c] = v[i, c] + w * a[i, c]
            else:
                v[i, c] = v_half[i, c] + w * a[i, c]
        if evolve_e:
            if opening:
                e_half[i] = e[i] + w * dedt[i]
            else:
                e[i] = e_half[i] + w * dedt[i]


@jit
def _drift_predict(x, v, v_half, a, e, e_half, dedt, beg, end, s_old, s, half_tick, evolve_e):
    """Drift every particle from tick s_old to s, and predict v and e at s.

    x += (s - s_old) tick v_half; v = v_half + (t - t_mid) a with t_mid the middle of the
    particle's step (for a particle whose step ends at s: v_half + dt_i/2 a, the predicted
    velocity of the global leapfrog); the same for e.
    """
    n, d = x.shape
    dt = (s - s_old) * (2.0 * half_tick)
    for i in range(n):
        w = (2 * s - beg[i] - end[i]) * half_tick
        for c in range(d):
            x[i, c] = x[i, c] + dt * v_half[i, c]
            v[i, c] = v_half[i, c] + w * a[i, c]
        if evolve_e:
            e[i] = e_half[i] + w * dedt[i]


@jit
def _new_levels(rows, want, s, levels, offsets, idx, gap, use_lists):
    """The new levels of the particles ``rows`` whose step ends at tick s.

    At most ``want`` (their limits), aligned (a step of 2^k ticks starts at a multiple of
    2^k), and at most ``gap`` above every neighbour's current level.
    """
    out = np.empty(rows.size, np.int64)
    for q in range(rows.size):
        i = rows[q]
        k = want[q]
        while k > 0 and s % (np.int64(1) << k) != 0:
            k -= 1
        if use_lists:
            for p in range(offsets[i], offsets[i + 1]):
                k = min(k, levels[idx[p]] + gap)
        out[q] = k
    return out


@jit
def _wake(rows, s, levels, beg, end, active, x, v_half, a, e_half, dedt, half_tick, offsets, idx, gap,
          evolve_e):
    """Cut short the steps of sleeping neighbours more than ``gap`` levels above an active particle.

    The sleeping j's step is made to end at the first tick after s of level k_i + gap; its
    opening kick and its drift since its start are corrected as if it had taken that step
    from the start. Returns how many were woken.
    """
    d = x.shape[1]
    woken = 0
    for q in range(rows.size):
        i = rows[q]
        cap = levels[i] + gap
        for p in range(offsets[i], offsets[i + 1]):
            j = idx[p]
            if active[j] or levels[j] <= cap:
                continue
            size = np.int64(1) << cap
            new_end = (s // size + 1) * size
            if new_end >= end[j]:
                continue
            cut = (end[j] - new_end) * half_tick          # half the step it no longer takes
            since = (s - beg[j]) * (2.0 * half_tick)      # how long it has drifted
            for c in range(d):
                v_half[j, c] -= cut * a[j, c]
                x[j, c] -= cut * a[j, c] * since
            if evolve_e:
                e_half[j] -= cut * dedt[j]
            end[j] = new_end
            levels[j] = cap
            woken += 1
    return woken


#: where more than one level is in use, the finest step of a system step is this fraction of the
#: smallest limit: a particle whose limit then shrinks a little keeps its level instead of
#: halving its step for the rest of the system step. Evaluations of ``planet-collision`` (257
#: global steps; measured with level_gap 2 and max_level 8): 412, 300, 294, 309, 321 at 1.0, 0.95,
#: 0.9, 0.85, 0.8 (particle updates 0.53, 0.52, 0.50, 0.50, 0.51 of the global step's)
HEADROOM = 0.9


def _start_levels(dt, dt_min, t_left, max_level, gap, lists):
    """(span, tick, top, levels) of a system step from the particles' limits ``dt``.

    On one level (every limit below twice the smallest) the system step is the global step.
    """
    if float(np.max(dt)) >= 2.0 * dt_min:
        dt_min = HEADROOM * dt_min
    finite = dt[np.isfinite(dt)]
    top_ratio = float(finite.max()) / dt_min if finite.size == dt.size else np.inf
    K = 0
    while max_level > K and top_ratio >= 2.0 ** (K + 1):
        K += 1
    span = dt_min * 2.0 ** K
    if span >= t_left * (1 - 1e-9):
        span = t_left
    top = K + FINER_LEVELS
    tick = span / 2.0 ** top
    levels = _tick_levels(dt, tick, top)
    levels = np.maximum(levels, 0)
    if lists is not None and gap is not None:
        levels = limit_levels(levels, lists.offsets, lists.idx, gap)
    return span, tick, top, levels


def system_step(state: dict, evolve_e: bool, evaluate: Callable[[np.ndarray | None], object],
                limits: Callable[[], np.ndarray], lists: Callable[[], object], dt_min: float, t_left: float,
                max_level: int, gap: int | None, stats: HierarchyStats) -> float:
    """Advance every particle by one system step of individual steps; returns its length.

    Parameters
    ----------
    state : dict of ndarray
        x, v, dvdt and (if ``evolve_e``) e, dedt; on entry the derivatives are valid for
        every particle (as for the integrators of :mod:`sphcourse.solver.integrators`), and
        so they are on exit.
    evaluate : callable
        ``evaluate(rows)`` updates the derivatives of the particles ``rows`` (sorted int64
        indices; None: all) and keeps the others'.
    limits : callable
        ``limits()``: every particle's own step limit (inf where none applies).
    lists : callable
        ``lists()``: the neighbour lists of the last evaluation, or None (no limiter).
    dt_min : float
        The finest step at the start: the global step of this state.
    t_left : float
        Time left to the end of the run: the system step ends there at the latest.
    max_level : int
        The most levels above ``dt_min`` at the start.
    gap : int or None
        The limiter's largest difference of level between neighbours (None: no limiter and no
        wake-up).
    stats : HierarchyStats
        Counts added to.
    """
    x, v, a = state["x"], state["v"], state["dvdt"]
    e = state["e"] if evolve_e else np.empty(0)
    dedt = state["dedt"] if evolve_e else np.empty(0)
    n = x.shape[0]
    nbrs = lists()
    dt = limits()
    dt_min = min(dt_min, float(dt.min()))      # (the same number unless dt_max or t_end cut it)
    span, tick, top, levels = _start_levels(dt, dt_min, t_left, max_level, gap, nbrs)
    stats.levels_max = max(stats.levels_max, int(levels.max() - levels.min()) + 1 if n else 0)
    half_tick = 0.5 * tick
    last = np.int64(1) << top
    beg = np.zeros(n, np.int64)
    end = np.left_shift(np.int64(1), levels)
    v_half, e_half = np.empty_like(v), np.empty_like(e)
    everyone = np.arange(n)
    _kick(everyone, v, v_half, a, e, e_half, dedt, beg, end, half_tick, evolve_e, True)
    active = np.zeros(n, np.bool_)
    s = np.int64(0)
    while s < last:
        s_new = end.min()
        _drift_predict(x, v, v_half, a, e, e_half, dedt, beg, end, s, s_new, half_tick, evolve_e)
        s = s_new
        np.equal(end, s, out=active)
        rows = np.flatnonzero(active)
        evaluate(None if rows.size == n else rows)
        stats.evaluations += 1
        stats.particle_updates += int(rows.size)
        _kick(rows, v, v_half, a, e, e_half, dedt, beg, end, half_tick, evolve_e, False)
        if s == last:
            break
        want = _tick_levels(limits()[rows], tick, top)
        if want.min() < 0:
            raise StepBelowTick(int(rows[np.argmin(want)]), tick)
        nbrs = lists() if gap is not None else None
        use = nbrs is not None
        offsets, idx = (nbrs.offsets, nbrs.idx) if use else (np.zeros(1, np.int64), np.zeros(0, np.int64))
        levels[rows] = _new_levels(rows, want, s, levels, offsets, idx, gap or 0, use)
        beg[rows] = s
        end[rows] = s + np.left_shift(np.int64(1), levels[rows])
        if use:
            stats.woken += _wake(rows, s, levels, beg, end, active, x, v_half, a, e_half, dedt, half_tick,
                                 offsets, idx, gap, evolve_e)
        _kick(rows, v, v_half, a, e, e_half, dedt, beg, end, half_tick, evolve_e, True)
    return span

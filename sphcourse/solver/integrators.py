r"""Time integrators (a registry; each advances x, v and, if evolved, e by one step).

Contract: on entry the derivative fields (``dvdt``, ``dedt``) are valid for the
current state; the integrator calls ``evaluate()`` exactly once, and on exit the
derivatives are valid for the new state. That keeps the cost at one force
evaluation per step for every integrator, so their accuracy can be compared at
equal cost.
"""
from __future__ import annotations

from collections.abc import Callable

import numpy as np

from sphcourse.solver._jit import PARALLEL_MIN_STREAM, pick, prange, serial_and_parallel

__all__ = ["INTEGRATORS", "leapfrog_kdk", "euler", "get_integrator"]

_BLOCK = 4096


def _axpy(out, y, a, x):
    """Set out = y + a * x for 1-D arrays (out may be y), in blocks, in parallel.

    The same numbers as the numpy expression, without its temporaries.
    """
    for b in prange((y.size + _BLOCK - 1) // _BLOCK):
        for k in range(b * _BLOCK, min(y.size, (b + 1) * _BLOCK)):
            out[k] = y[k] + a * x[k]


_axpy_serial, _axpy_parallel = serial_and_parallel(_axpy)


def axpy(out: np.ndarray, y: np.ndarray, a: float, x: np.ndarray) -> np.ndarray:
    """``out[...] = y + a * x`` for arrays of one shape (``out`` may be ``y``); returns out."""
    if out.flags.c_contiguous and y.flags.c_contiguous and x.flags.c_contiguous:
        pick(_axpy_serial, _axpy_parallel, y.shape[0], PARALLEL_MIN_STREAM)(
            out.reshape(-1), y.reshape(-1), float(a), x.reshape(-1))
    else:
        np.add(y, a * x, out=out)
    return out


def _open(x, v, a, v_half, e, dedt, e_half, dt, half, evolve_e):
    """The first half of a leapfrog step on flat arrays, element by element as :func:`axpy` does it.

    v_half = v + dt/2 a; x += dt v_half; v = v_half + dt/2 a (the predicted velocity); and the
    same half kicks for e. One compiled call instead of five: at a few hundred particles
    each call costs more than its arithmetic.
    """
    for b in prange((v.size + _BLOCK - 1) // _BLOCK):
        for k in range(b * _BLOCK, min(v.size, (b + 1) * _BLOCK)):
            vh = v[k] + half * a[k]
            v_half[k] = vh
            x[k] = x[k] + dt * vh
            v[k] = vh + half * a[k]
    if evolve_e:
        for b in prange((e.size + _BLOCK - 1) // _BLOCK):
            for k in range(b * _BLOCK, min(e.size, (b + 1) * _BLOCK)):
                eh = e[k] + half * dedt[k]
                e_half[k] = eh
                e[k] = eh + half * dedt[k]


def _close(v, v_half, a, e, e_half, dedt, half, evolve_e):
    """The closing half kicks: v = v_half + dt/2 a, e = e_half + dt/2 de/dt (flat arrays)."""
    for b in prange((v.size + _BLOCK - 1) // _BLOCK):
        for k in range(b * _BLOCK, min(v.size, (b + 1) * _BLOCK)):
            v[k] = v_half[k] + half * a[k]
    if evolve_e:
        for b in prange((e.size + _BLOCK - 1) // _BLOCK):
            for k in range(b * _BLOCK, min(e.size, (b + 1) * _BLOCK)):
                e[k] = e_half[k] + half * dedt[k]


_open_serial, _open_parallel = serial_and_parallel(_open)
_close_serial, _close_parallel = serial_and_parallel(_close)


def _flat(a):
    """``a`` as a 1-D view if it is a C-contiguous float64 array, else None."""
    return a.reshape(-1) if a.flags.c_contiguous and a.dtype == np.float64 else None


_NONE = np.empty(0)         # the e and de/dt of a run that does not evolve e


def leapfrog_kdk(state: dict, dt: float, evaluate: Callable[[], object], evolve_e: bool) -> None:
    r"""Kick–drift–kick leapfrog, second order (the default).

    .. math::

        \mathbf{v}^{n+1/2} = \mathbf{v}^n + \tfrac{\Delta t}{2}\mathbf{a}^n,\quad
        \mathbf{x}^{n+1} = \mathbf{x}^n + \Delta t\,\mathbf{v}^{n+1/2},\quad
        \mathbf{v}^{n+1} = \mathbf{v}^{n+1/2} + \tfrac{\Delta t}{2}\mathbf{a}^{n+1},

    and the same half kicks for :math:`e`. The forces at :math:`n+1` depend on the
    velocity (viscosity) and on :math:`e` (pressure), which are only known at the half
    step; they are evaluated with the predicted values
    :math:`\mathbf{v}^{n+1/2} + \tfrac{\Delta t}{2}\mathbf{a}^n` (as in GADGET-2).
    """
    x, v, a = state["x"], state["v"], state["dvdt"]
    half = 0.5 * dt
    flat = [_flat(q) for q in (x, v, a)]
    flat_e = [_flat(state["e"]), _flat(state["dedt"])] if evolve_e else [_NONE, _NONE]
    if all(q is not None for q in flat) and all(q is not None for q in flat_e):
        v_half, e_half = np.empty_like(flat[1]), np.empty_like(flat_e[0])
        big = v.shape[0] >= PARALLEL_MIN_STREAM
        (_open_parallel if big else _open_serial)(*flat, v_half, flat_e[0], flat_e[1], e_half, float(dt),
                                                  half, evolve_e)
        evaluate()
        a = _flat(state["dvdt"])
        dedt = _flat(state["dedt"]) if evolve_e else flat_e[1]
        if a is not None and dedt is not None:
            (_close_parallel if big else _close_serial)(flat[1], v_half, a, flat_e[0], e_half, dedt, half,
                                                        evolve_e)
        else:                           # an effect left a derivative in another layout
            axpy(v, v_half.reshape(v.shape), half, state["dvdt"])
            if evolve_e:
                axpy(state["e"], e_half.reshape(state["e"].shape), half, state["dedt"])
        return
    v_half = axpy(np.empty_like(v), v, half, a)     # v_half = v + dt/2 a
    axpy(x, x, dt, v_half)                          # x += dt v_half
    axpy(v, v_half, half, a)                  # predicted velocity for the force evaluation
    if evolve_e:
        e, dedt = state["e"], state["dedt"]
        e_half = axpy(np.empty_like(e), e, half, dedt)
        axpy(e, e_half, half, dedt)
    evaluate()
    axpy(v, v_half, half, state["dvdt"])
    if evolve_e:
        axpy(e, e_half, half, state["dedt"])


def euler(state: dict, dt: float, evaluate: Callable[[], object], evolve_e: bool) -> None:
    r"""Forward (explicit) Euler, first order — the scheme students write first.

    :math:`\mathbf{x}^{n+1} = \mathbf{x}^n + \Delta t\,\mathbf{v}^n`,
    :math:`\mathbf{v}^{n+1} = \mathbf{v}^n + \Delta t\,\mathbf{a}^n`,
    :math:`e^{n+1} = e^n + \Delta t\,\dot e^n`.
    """
    x, v = state["x"], state["v"]
    x += dt * v
    v += dt * state["dvdt"]
    if evolve_e:
        state["e"] += dt * state["dedt"]
    evaluate()


INTEGRATORS = {
    "leapfrog": leapfrog_kdk,
    "euler": euler,
}


def get_integrator(name: str) -> Callable:
    """The integrator registered under ``name`` in :data:`INTEGRATORS`.

    Raises
    ------
    ValueError
        For an unknown name, listing the known ones.
    """
    try:
        return INTEGRATORS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown integrator {name!r}; known integrators: "
                         f"{', '.join(sorted(INTEGRATORS))}") from None

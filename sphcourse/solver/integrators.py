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

r"""Pressure force and the matching energy equation (Eqn. 2, lines 2 and 3, with Pi = 0)."""
from __future__ import annotations

import numpy as np
from numba import literally

from sphcourse.solver._jit import jit, pick, prange, serial_and_parallel
from sphcourse.solver.effects.base import Context, Effect, Param
from sphcourse.solver.kernels import Kernel, _dshape, _for_kernel, _lane_dot, _lane_sum, _pow_dim, compiled_id
from sphcourse.solver.neighbours import Neighbours, chunk_rows

ENERGY_FORMS = ("symmetric", "asymmetric")


#: particles per work item of the parallel pair loop (each item allocates its scratch once)
CHUNK = 256


@jit
def _pressure_terms(kernel_id, args):
    """The pressure terms of Eqn. 2: g[k] <- g[k] F_ij and vdx[k] <- g[k] F_ij v_ij.x_ij / 2.

    ``args`` is ``(d, nn, r2, vdx, hj, g, hi, sigma)``; grad_i W_ij = F_ij x_ij, and a pair
    at r = 0 (particles on top of each other) adds nothing. Called through
    :func:`~sphcourse.solver.kernels._for_kernel`: compiled once per kernel, with
    ``kernel_id`` a constant, so that the loop vectorises. (For h_j = h_i,
    2 / (h_i + h_j) is exactly 1 / h_i: one formula serves both.)
    """
    literally(kernel_id)
    d, nn, r2, vdx, hj, g, hi, sigma = args
    for k in range(nn):
        r = np.sqrt(r2[k])
        inv_h = 2.0 / (hi + hj[k])                          # 1 / h_ij (Eqn. 7)
        F = sigma * (_pow_dim(inv_h, d) * inv_h) * _dshape(kernel_id, d, r * inv_h) / r
        gk = g[k] * F if r2[k] > 0.0 else 0.0
        vdx[k] = 0.5 * gk * vdx[k]
        g[k] = gk


@jit(inline="always")
def _pressure_row_1d(i, x, v, m, h, prho2, idx, k0, k1, kernel_id, sigma, asymmetric):
    """The pressure terms of particle i in 1-D, pair after pair: (dv_i/dt, de_i/dt).

    In 1-D the lists are short (a few tens of neighbours) and the gather into contiguous
    arrays that lets the 3-D loop vectorise costs more than it saves: one scalar loop, with
    r = |x_ij| (which is sqrt(x_ij^2) exactly), sums the pairs in list order.
    """
    xi0 = x[i, 0]
    vi0 = v[i, 0]
    hi = h[i]
    inv_hi = 1.0 / hi
    Pi_i = prho2[i]
    acc = 0.0
    heat = 0.0
    for k in range(k0, k1):
        j = idx[k]
        e0 = xi0 - x[j, 0]
        vdx = (vi0 - v[j, 0]) * e0
        r = abs(e0)
        hj = h[j]
        inv_h = inv_hi if hj == hi else 2.0 / (hi + hj)     # 1 / h_ij (Eqn. 7; the same number)
        F = sigma * (inv_h * inv_h) * _dshape(kernel_id, 1, r * inv_h) / r
        g = m[j] * (Pi_i + prho2[j]) * F if r > 0.0 else 0.0
        acc -= g * e0
        if asymmetric:                  # heating by p_i / rho_i^2 alone: 2 P_i / (P_i + P_j) of it
            heat += 0.5 * g * (vdx * (2.0 * Pi_i / (Pi_i + prho2[j]) if Pi_i > 0.0 else 0.0))
        else:
            heat += 0.5 * g * vdx
    return acc, heat


def _pressure(x, v, m, h, rho, p, off, idx, kernel_id, sigma, dvdt, dedt, asymmetric):
    n, d = x.shape
    prho2 = np.empty(n)                 # p / rho^2 once per particle, not once per pair
    for i in range(n):                  # (a vectorised loop: not worth a parallel region)
        prho2[i] = p[i] / (rho[i] * rho[i])
    if d == 1:
        for i in prange(n):
            acc, heat = _pressure_row_1d(i, x, v, m, h, prho2, idx, off[i], off[i + 1], kernel_id, sigma,
                                         asymmetric)
            dvdt[i, 0] += acc
            dedt[i] += heat
        return
    for ch in prange((n + CHUNK - 1) // CHUNK):
        i0, i1, most = chunk_rows(off, ch, CHUNK)
        scratch = np.empty((7, most))
        dx = scratch[0:3]               # x_i - x_j
        r2 = scratch[3]
        vdx = scratch[4]                # v_ij . x_ij, then the heating terms
        hj = scratch[5]
        g = scratch[6]
        for i in range(i0, i1):
            b0 = off[i]
            nn = off[i + 1] - b0
            Pi_i = prho2[i]
            hi = h[i]
            # gather the pair data of i's neighbours (scalar loads) ...
            if d == 3:                      # the same sums as below, with i's data in registers
                xi0 = x[i, 0]
                xi1 = x[i, 1]
                xi2 = x[i, 2]
                vi0 = v[i, 0]
                vi1 = v[i, 1]
                vi2 = v[i, 2]
                dx0 = dx[0]
                dx1 = dx[1]
                dx2 = dx[2]
                for k in range(nn):
                    j = idx[b0 + k]
                    e0 = xi0 - x[j, 0]
                    e1 = xi1 - x[j, 1]
                    e2 = xi2 - x[j, 2]
                    dx0[k] = e0
                    dx1[k] = e1
                    dx2[k] = e2
                    r2[k] = e0 * e0 + e1 * e1 + e2 * e2
                    vdx[k] = (vi0 - v[j, 0]) * e0 + (vi1 - v[j, 1]) * e1 + (vi2 - v[j, 2]) * e2
                    hj[k] = h[j]
                    g[k] = m[j] * (Pi_i + prho2[j])
                    if asymmetric:          # heating by p_i / rho_i^2 alone: 2 P_i / (P_i + P_j) of it
                        vdx[k] *= 2.0 * Pi_i / (Pi_i + prho2[j]) if Pi_i > 0.0 else 0.0
            else:
                for k in range(nn):
                    j = idx[b0 + k]
                    acc = 0.0
                    vdotx = 0.0
                    for c in range(d):
                        e = x[i, c] - x[j, c]
                        dx[c, k] = e
                        acc += e * e
                        vdotx += (v[i, c] - v[j, c]) * e
                    r2[k] = acc
                    vdx[k] = vdotx
                    hj[k] = h[j]
                    g[k] = m[j] * (Pi_i + prho2[j])
                    if asymmetric:
                        vdx[k] *= 2.0 * Pi_i / (Pi_i + prho2[j]) if Pi_i > 0.0 else 0.0
            # ... then the pair terms over contiguous arrays: a vectorised loop, compiled once
            # per kernel (a loop that could take any of the kernels' shapes would not vectorise)
            _for_kernel(kernel_id, _pressure_terms, (d, nn, r2, vdx, hj, g, hi, sigma))
            for c in range(d):
                dvdt[i, c] -= _lane_dot(g, dx[c], nn)
            dedt[i] += _lane_sum(vdx, nn)


_pressure_serial, _pressure_parallel = serial_and_parallel(_pressure)


def pressure_force(x: np.ndarray, v: np.ndarray, m: np.ndarray, h: np.ndarray, rho: np.ndarray,
                   p: np.ndarray, nbrs: Neighbours, kernel: Kernel, dim: int, dvdt: np.ndarray | None = None,
                   dedt: np.ndarray | None = None,
                   energy_form: str = "symmetric") -> tuple[np.ndarray, np.ndarray]:
    r"""Pressure acceleration and heating (manual Eqn. 2 with :math:`\Pi_{ij} = 0`).

    .. math::

        \frac{\mathrm{d}\mathbf{v}_i}{\mathrm{d}t} = -\sum_j m_j
            \left(\frac{p_i}{\rho_i^2} + \frac{p_j}{\rho_j^2}\right)\nabla_i W_{ij},
        \qquad
        \frac{\mathrm{d}e_i}{\mathrm{d}t} = \frac12 \sum_j m_j
            \left(\frac{p_i}{\rho_i^2} + \frac{p_j}{\rho_j^2}\right)
            \mathbf{v}_{ij}\cdot\nabla_i W_{ij}.

    That heating is the manual's *symmetric* form (``energy_form="symmetric"``, the
    default). With ``energy_form="asymmetric"`` each particle is heated or cooled by
    its own pressure only,

    .. math::

        \frac{\mathrm{d}e_i}{\mathrm{d}t} = \frac{p_i}{\rho_i^2}\sum_j m_j\,
            \mathbf{v}_{ij}\cdot\nabla_i W_{ij}

    (Monaghan 1992, Eqn. 2.23). Summed over all particles both forms give the same
    total (each pair seen from both sides), so total energy is conserved alike; but in
    the symmetric form a cold particle pushed by a hot one pays half the pair's work
    out of its own small internal energy and can be driven below zero — at the edge of
    a blast wave or the surface of a planet after an impact. The asymmetric form
    keeps de/dt proportional to e in adiabatic expansion, so e stays positive.

    Each particle gathers its own terms; the pair force seen from j is bit-for-bit the
    negative of the one seen from i, so total momentum is conserved to round-off.
    Results are added into ``dvdt`` and ``dedt`` if given (else fresh zero arrays).

    Returns
    -------
    dvdt : ndarray (N, d)
    dedt : ndarray (N,)
    """
    if energy_form not in ENERGY_FORMS:
        raise ValueError(f"energy_form must be one of {ENERGY_FORMS}, got {energy_form!r}")
    kernel_id = compiled_id(kernel)
    dvdt = np.zeros_like(x) if dvdt is None else dvdt
    dedt = np.zeros(x.shape[0]) if dedt is None else dedt
    pick(_pressure_serial, _pressure_parallel, x.shape[0])(
        x, v, m, h, rho, p, nbrs.offsets, nbrs.idx, kernel_id, kernel.norm(dim), dvdt, dedt,
        energy_form == "asymmetric")
    return dvdt, dedt


class PressureForce(Effect):
    """The pressure terms of the momentum and energy equations."""

    name = "pressure_force"
    summary = "pressure acceleration and p dV heating (symmetric or asymmetric form)"
    equations = "Eqn. 2 (lines 2-3, pressure terms)"
    needs = ("x", "v", "m", "h", "rho", "p")
    accumulates = ("dvdt", "dedt")
    partial = True                  # a loop over rows: restricted lists give the active rows
    PARAMS = {
        "energy_form": Param(str, "symmetric", lambda s: s in ENERGY_FORMS, f"must be one of {ENERGY_FORMS}",
                             "heating: the manual's symmetric Eqn. 2, or each particle's own pressure"),
    }

    def compute(self, state: dict, nbrs: Neighbours, ctx: Context) -> None:
        """Add the pressure acceleration and heating to ``state["dvdt"]``, ``state["dedt"]`` (Eqn. 2)."""
        pressure_force(state["x"], state["v"], state["m"], state["h"], state["rho"], state["p"],
                       nbrs, ctx.kernel, ctx.dim, state["dvdt"], state["dedt"], self.energy_form)

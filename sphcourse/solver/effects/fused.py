r"""The pressure force and the artificial viscosity in one pair loop (Eqns. 2-7).

Both effects visit the same pairs and need the same kernel gradient
:math:`\nabla_i W_{ij} = F_{ij}\,\mathbf{x}_{ij}`: evaluated one after the other they
gather every neighbour's data twice and compute :math:`F_{ij}` twice. When a scene
declares ``pressure_force`` directly followed by ``monaghan_viscosity``, the engine
runs this loop in their place (:data:`sphcourse.solver.effects.FUSIONS`; a scene
switches it off with ``Scene(fuse_pair_loops=False)``). It computes what the two
effects compute: the same terms, summed per particle in another order, so the
results agree to round-off (``tests/test_fused.py``), and ``mu_max`` is the same number.
The two effects stay the modules that define the physics; this one only shares the
loop, and reports the time under ``"pressure_force+monaghan_viscosity"``.
"""
from __future__ import annotations

import numpy as np
from numba import literally

from sphcourse.solver._jit import PARALLEL_MIN_N, jit, pick, prange, serial_and_parallel
from sphcourse.solver.effects.base import Context, Effect
from sphcourse.solver.effects.pressure import ENERGY_FORMS
from sphcourse.solver.effects.viscosity import _pi_ij
from sphcourse.solver.kernels import Kernel, _dshape, _for_kernel, _lane_dot, _lane_sum, _pow_dim, compiled_id
from sphcourse.solver.neighbours import Neighbours, chunk_rows

#: particles per work item of the parallel pair loop (each item allocates its scratch once)
CHUNK = 256


@jit
def _fused_terms(kernel_id, args):
    """The pressure and viscosity terms of pairs k < nn (Eqns. 2-7), over contiguous arrays.

    ``args`` is ``(d, nn, r2, vdx, hj, gp, wp, mj, cj, rhoj, hi, ci, rhoi, sigma, alpha, beta,
    eps2)``. On entry gp[k] = m_j (P_i + P_j) (P = p / rho^2), wp[k] its share of the heating
    (gp[k], or gp[k] 2 P_i / (P_i + P_j) for the asymmetric form) and mj[k] = m_j. On exit
    gp[k] = (m_j (P_i + P_j) + m_j Pi_ij) F_ij, vdx[k] = the pair's heating and mj[k] = -phi_ij
    of an approaching pair inside the support (else 0). Every pair's viscosity is computed and
    kept only where v_ij.x_ij < 0 (Eqn. 3), so that the loop vectorises; a pair at r = 0 adds
    nothing. Compiled once per kernel through :func:`~sphcourse.solver.kernels._for_kernel`.
    """
    literally(kernel_id)
    d, nn, r2, vdx, hj, gp, wp, mj, cj, rhoj, hi, ci, rhoi, sigma, alpha, beta, eps2 = args
    for k in range(nn):
        r = np.sqrt(r2[k])
        hij = 0.5 * (hi + hj[k])                                    # Eqn. 7
        inv_h = 1.0 / hij
        F = sigma * (_pow_dim(inv_h, d) * inv_h) * _dshape(kernel_id, d, r * inv_h) / r
        near = (vdx[k] < 0.0) & (r2[k] > 0.0)
        Pi, phi = _pi_ij(hij, vdx[k], r2[k], eps2, ci, cj[k], rhoi, rhoj[k], alpha, beta)
        gv = mj[k] * Pi if near else 0.0
        inside = r2[k] > 0.0
        mj[k] = -phi if near and F != 0.0 else 0.0                  # F = 0: outside the support
        vdx[k] = 0.5 * ((wp[k] + gv) * F) * vdx[k] if inside else 0.0
        gp[k] = (gp[k] + gv) * F if inside else 0.0


@jit(inline="always")
def _fused_row_1d(i, x, v, m, h, rho, c, prho2, idx, k0, k1, kernel_id, sigma, alpha, beta, eps2,
                  asymmetric):
    """The pressure and viscosity terms of particle i in 1-D, pair after pair.

    Returns (dv_i/dt, de_i/dt, max -phi_ij). As in the 1-D paths of the two effects, the
    lists are too short for a gather to pay; the viscosity is computed only for the
    approaching pairs.
    """
    xi0 = x[i, 0]
    vi0 = v[i, 0]
    hi = h[i]
    inv_hi = 1.0 / hi
    ci = c[i]
    rhoi = rho[i]
    Pi_i = prho2[i]
    acc = 0.0
    heat = 0.0
    top = 0.0
    for k in range(k0, k1):
        j = idx[k]
        e0 = xi0 - x[j, 0]
        vdx = (vi0 - v[j, 0]) * e0
        r = abs(e0)
        hj = h[j]
        inv_h = inv_hi if hj == hi else 2.0 / (hi + hj)     # 1 / h_ij (Eqn. 7; the same number)
        F = sigma * (inv_h * inv_h) * _dshape(kernel_id, 1, r * inv_h) / r
        gp = m[j] * (Pi_i + prho2[j])
        gv = 0.0
        if vdx < 0.0 and r > 0.0:
            hij = 0.5 * (hi + hj)
            Pi, phi = _pi_ij(hij, vdx, e0 * e0, eps2, ci, c[j], rhoi, rho[j], alpha, beta)
            gv = m[j] * Pi
            if F != 0.0:
                top = max(top, -phi)
        g = (gp + gv) * F if r > 0.0 else 0.0
        acc -= g * e0
        if asymmetric:                  # heating by p_i / rho_i^2 alone: 2 P_i / (P_i + P_j) of it
            wp = gp * (2.0 * Pi_i / (Pi_i + prho2[j]) if Pi_i > 0.0 else 0.0)
            heat += 0.5 * ((wp + gv) * F if r > 0.0 else 0.0) * vdx
        else:
            heat += 0.5 * g * vdx
    return acc, heat, top


@jit(inline="always")
def _gather(i, x, v, m, h, rho, c, prho2, idx, b0, nn, dx, r2, vdx, hj, gp, mj, cj, rhoj):
    """Copy the pair data of i's neighbours idx[b0:b0 + nn] into the scratch rows (scalar loads)."""
    d = x.shape[1]
    Pi_i = prho2[i]
    if d == 3:                  # i's data in registers; missing axes below are zero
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
            mj[k] = m[j]
            gp[k] = m[j] * (Pi_i + prho2[j])
            cj[k] = c[j]
            rhoj[k] = rho[j]
    else:
        for k in range(nn):
            j = idx[b0 + k]
            acc = 0.0
            vdotx = 0.0
            for cc in range(d):
                e = x[i, cc] - x[j, cc]
                dx[cc, k] = e
                acc += e * e
                vdotx += (v[i, cc] - v[j, cc]) * e
            r2[k] = acc
            vdx[k] = vdotx
            hj[k] = h[j]
            mj[k] = m[j]
            gp[k] = m[j] * (Pi_i + prho2[j])
            cj[k] = c[j]
            rhoj[k] = rho[j]


def _pressure_viscosity(x, v, m, h, rho, p, c, off, idx, kernel_id, sigma, alpha, beta, eps, dvdt, dedt,
                        mu_max, asymmetric):
    n, d = x.shape
    eps2 = eps * eps
    prho2 = np.empty(n)                 # p / rho^2 once per particle, not once per pair
    for i in range(n):
        prho2[i] = p[i] / (rho[i] * rho[i])
    if d == 1:
        for i in prange(n):
            acc, heat, top = _fused_row_1d(i, x, v, m, h, rho, c, prho2, idx, off[i], off[i + 1], kernel_id,
                                           sigma, alpha, beta, eps2, asymmetric)
            dvdt[i, 0] += acc
            dedt[i] += heat
            mu_max[i] = top
        return
    for ch in prange((n + CHUNK - 1) // CHUNK):
        i0, i1, most = chunk_rows(off, ch, CHUNK)
        scratch = np.empty((11, most))
        dx = scratch[0:3]               # x_i - x_j
        r2 = scratch[3]
        vdx = scratch[4]                # v_ij . x_ij, then the heating terms
        hj = scratch[5]
        gp = scratch[6]                 # m_j (P_i + P_j), then the acceleration weights
        wp = scratch[7]                 # the pressure's share of the heating
        mj = scratch[8]                 # m_j, then -phi_ij of the pairs that count, else 0
        cj = scratch[9]
        rhoj = scratch[10]
        for i in range(i0, i1):
            b0 = off[i]
            nn = off[i + 1] - b0
            Pi_i = prho2[i]
            _gather(i, x, v, m, h, rho, c, prho2, idx, b0, nn, dx, r2, vdx, hj, gp, mj, cj, rhoj)
            if asymmetric:
                for k in range(nn):
                    j = idx[b0 + k]
                    wp[k] = gp[k] * (2.0 * Pi_i / (Pi_i + prho2[j]) if Pi_i > 0.0 else 0.0)
            else:
                for k in range(nn):
                    wp[k] = gp[k]
            _for_kernel(kernel_id, _fused_terms, (d, nn, r2, vdx, hj, gp, wp, mj, cj, rhoj, h[i], c[i],
                                                  rho[i], sigma, alpha, beta, eps2))
            for cc in range(d):
                dvdt[i, cc] -= _lane_dot(gp, dx[cc], nn)
            dedt[i] += _lane_sum(vdx, nn)
            top = 0.0
            for k in range(nn):
                top = max(top, mj[k])
            mu_max[i] = top


_pv_serial, _pv_parallel = serial_and_parallel(_pressure_viscosity)


@jit
def _pv_pairs_1d(x, v, m, h, rho, p, c, off, idx, kernel_id, sigma, alpha, beta, eps, dvdt, dedt, mu_max,
                 asymmetric):
    """The pressure and viscosity of a small 1-D run with each pair evaluated once.

    The pair (i, j) is taken from the list of its lower index: its factor
    (P_i + P_j + Pi_ij) F_ij is symmetric, so it gives i's terms with m_j and j's with m_i
    (the accelerations exactly equal and opposite). Serial: the scatter into j would race
    between threads (the engine uses it below PARALLEL_MIN_N particles, where the kernels run
    on one thread anyway). The same terms as :func:`_pressure_viscosity`, in another order.
    """
    n = x.shape[0]
    eps2 = eps * eps
    prho2 = np.empty(n)
    for i in range(n):
        prho2[i] = p[i] / (rho[i] * rho[i])
        mu_max[i] = 0.0
    for i in range(n):
        xi0 = x[i, 0]
        vi0 = v[i, 0]
        hi = h[i]
        inv_hi = 1.0 / hi
        ci = c[i]
        rhoi = rho[i]
        Pi_i = prho2[i]
        mi = m[i]
        acc = 0.0
        heat = 0.0
        top = mu_max[i]                 # (the pairs with lower indices are in already)
        for k in range(off[i], off[i + 1]):
            j = idx[k]
            if j <= i:
                continue                # taken from j's list
            e0 = xi0 - x[j, 0]
            vdx = (vi0 - v[j, 0]) * e0
            r = abs(e0)
            hj = h[j]
            inv_h = inv_hi if hj == hi else 2.0 / (hi + hj)     # 1 / h_ij (Eqn. 7; the same number)
            F = sigma * (inv_h * inv_h) * _dshape(kernel_id, 1, r * inv_h) / r
            visc = 0.0
            if vdx < 0.0 and r > 0.0:
                hij = 0.5 * (hi + hj)
                visc, phi = _pi_ij(hij, vdx, e0 * e0, eps2, ci, c[j], rhoi, rho[j], alpha, beta)
                if F != 0.0:
                    top = max(top, -phi)
                    mu_max[j] = max(mu_max[j], -phi)
            if r > 0.0:
                G = (Pi_i + prho2[j] + visc) * F
                acc -= m[j] * G * e0
                dvdt[j, 0] += mi * G * e0
                if asymmetric:          # heating by each one's own p / rho^2: 2 P / (P_i + P_j) of it
                    pp = Pi_i + prho2[j]
                    wi = pp * (2.0 * Pi_i / pp if Pi_i > 0.0 else 0.0)
                    wj = pp * (2.0 * prho2[j] / pp if prho2[j] > 0.0 else 0.0)
                    heat += 0.5 * m[j] * ((wi + visc) * F) * vdx
                    dedt[j] += 0.5 * mi * ((wj + visc) * F) * vdx
                else:
                    heat += 0.5 * m[j] * G * vdx
                    dedt[j] += 0.5 * mi * G * vdx
        dvdt[i, 0] += acc
        dedt[i] += heat
        mu_max[i] = top


def pressure_and_viscosity(x: np.ndarray, v: np.ndarray, m: np.ndarray, h: np.ndarray, rho: np.ndarray,
                           p: np.ndarray, c: np.ndarray, nbrs: Neighbours, kernel: Kernel, dim: int,
                           alpha: float = 1.0, beta: float = 1.0, eps: float = 0.1,
                           energy_form: str = "symmetric", dvdt: np.ndarray | None = None,
                           dedt: np.ndarray | None = None, mu_max: np.ndarray | None = None,
                           pairs_once: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""Pressure and artificial-viscosity acceleration and heating in one pass (Eqns. 2-7).

    .. math::

        \frac{\mathrm{d}\mathbf{v}_i}{\mathrm{d}t} = -\sum_j m_j
            \left(\frac{p_i}{\rho_i^2} + \frac{p_j}{\rho_j^2} + \Pi_{ij}\right)\nabla_i W_{ij},
        \qquad
        \frac{\mathrm{d}e_i}{\mathrm{d}t} = \frac12 \sum_j m_j
            \left(\frac{p_i}{\rho_i^2} + \frac{p_j}{\rho_j^2} + \Pi_{ij}\right)
            \mathbf{v}_{ij}\cdot\nabla_i W_{ij},

    with :math:`\Pi_{ij}` of Eqns. (3)-(7). The same as
    :func:`~sphcourse.solver.effects.pressure.pressure_force` followed by
    :func:`~sphcourse.solver.effects.viscosity.monaghan_viscosity` with the same arguments
    (``energy_form="asymmetric"`` changes the pressure's heating as there), to round-off.
    Results are added into ``dvdt`` and ``dedt`` if given; ``mu_max`` is overwritten. A small
    1-D run evaluates each pair once for both particles (:func:`_pv_pairs_1d`) unless
    ``pairs_once`` is False (lists that are not symmetric: :func:`~sphcourse.solver.neighbours.restricted`).

    Returns
    -------
    dvdt : ndarray (N, d)
    dedt : ndarray (N,)
    mu_max : ndarray (N,)
        Largest :math:`|\phi_{ij}|` over approaching neighbours (for the time step).
    """
    if energy_form not in ENERGY_FORMS:
        raise ValueError(f"energy_form must be one of {ENERGY_FORMS}, got {energy_form!r}")
    kernel_id = compiled_id(kernel)
    n = x.shape[0]
    dvdt = np.zeros_like(x) if dvdt is None else dvdt
    dedt = np.zeros(n) if dedt is None else dedt
    mu_max = np.zeros(n) if mu_max is None else mu_max
    small_line = x.shape[1] == 1 and n < PARALLEL_MIN_N and pairs_once    # each pair once, one thread
    kernel_loop = _pv_pairs_1d if small_line else pick(_pv_serial, _pv_parallel, n)
    kernel_loop(x, v, m, h, rho, p, c, nbrs.offsets, nbrs.idx, kernel_id, kernel.norm(dim), float(alpha),
                float(beta), float(eps), dvdt, dedt, mu_max, energy_form == "asymmetric")
    return dvdt, dedt, mu_max


def pressure_then_viscosity(pressure: Effect, viscosity: Effect, state: dict, nbrs: Neighbours,
                            ctx: Context) -> None:
    """What ``pressure.compute`` then ``viscosity.compute`` do, in one pair loop.

    The fused compute of :data:`~sphcourse.solver.effects.FUSIONS` for a
    :class:`~sphcourse.solver.effects.pressure.PressureForce` directly followed by a
    :class:`~sphcourse.solver.effects.viscosity.MonaghanViscosity`, with their parameters.
    With ``ctx.active`` (the lists then hold only the active rows) it goes row by row.
    """
    pressure_and_viscosity(state["x"], state["v"], state["m"], state["h"], state["rho"], state["p"],
                           state["c"], nbrs, ctx.kernel, ctx.dim, viscosity.alpha, viscosity.beta,
                           viscosity.eps, pressure.energy_form, state["dvdt"], state["dedt"], state["mu_max"],
                           pairs_once=ctx.active is None)

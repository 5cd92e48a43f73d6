r"""Monaghan artificial viscosity (Eqns. 3–7) in the momentum and energy equations."""
from __future__ import annotations

import numpy as np
from numba import literally

from sphcourse.solver._jit import jit, pick, prange, serial_and_parallel
from sphcourse.solver.effects.base import Context, Effect, Param
from sphcourse.solver.kernels import Kernel, _dshape, _for_kernel, _lane_dot, _lane_sum, _pow_dim, compiled_id
from sphcourse.solver.neighbours import Neighbours, chunk_rows

#: particles per work item of the parallel pair loop (each item allocates its scratch once)
CHUNK = 256


@jit(inline="always")
def _pi_ij(hij, vdx, r2, eps2, ci, cj, rhoi, rhoj, alpha, beta):
    """Monaghan's Pi_ij of an approaching pair (Eqn. 3) and its phi_ij (Eqn. 4, varphi = eps h_ij).

    With the pair averages of Eqns. 5 and 6; ``vdx`` = v_ij . x_ij, ``r2`` = |x_ij|^2. The
    one place these equations are written: every viscosity loop (and the fused one) calls it.
    """
    phi = hij * vdx / (r2 + eps2 * hij * hij)                   # Eqn. 4
    cbar = 0.5 * (ci + cj)                                      # Eqn. 6
    rhobar = 0.5 * (rhoi + rhoj)                                # Eqn. 5
    return (-alpha * cbar * phi + beta * phi * phi) / rhobar, phi   # Eqn. 3


@jit
def _viscosity_terms(kernel_id, args):
    """The viscosity terms (Eqns. 3-7) of the approaching pairs k < na.

    ``args`` is ``(d, na, r2, vdx, hj, mj, cj, rhoj, mu, fj, hi, ci, rhoi, fi, sigma, alpha,
    beta, eps2)``. mj[k] <- g = m_j f_ij Pi_ij F_ij (f_ij = (f_i + f_j) / 2, the switch's
    factor; 1 without one), vdx[k] <- g v_ij.x_ij / 2 and mu[k] <- -phi_ij
    (0 outside the kernel support), where grad_i W_ij = F_ij x_ij. Called through
    :func:`~sphcourse.solver.kernels._for_kernel`: compiled once per kernel, with
    ``kernel_id`` a constant, so that the loop vectorises. (For h_j = h_i,
    (h_i + h_j) / 2 is exactly h_i: one formula serves both.)
    """
    literally(kernel_id)
    d, na, r2, vdx, hj, mj, cj, rhoj, mu, fj, hi, ci, rhoi, fi, sigma, alpha, beta, eps2 = args
    for k in range(na):
        r = np.sqrt(r2[k])
        hij = 0.5 * (hi + hj[k])                                    # Eqn. 7
        inv_h = 1.0 / hij
        Pi, phi = _pi_ij(hij, vdx[k], r2[k], eps2, ci, cj[k], rhoi, rhoj[k], alpha, beta)
        F = sigma * (_pow_dim(inv_h, d) * inv_h) * _dshape(kernel_id, d, r * inv_h) / r
        g = mj[k] * (0.5 * (fi + fj[k]) * Pi) * F
        mu[k] = -phi if F != 0.0 else 0.0            # F = 0: outside the support (a skin)
        vdx[k] = 0.5 * g * vdx[k]
        mj[k] = g


@jit(inline="always")
def _gather_approaching(i, x, v, m, h, rho, c, f, idx, k0, k1, dx, r2, vdx, hj, mj, cj, rhoj, fj):
    """Copy the pair data of i's approaching neighbours idx[k0:k1] into the scratch arrays.

    Eqn. 3: Pi_ij = 0 for the others. Each pair is written, and kept by advancing ``na``,
    without a branch. Returns ``na``, the number kept.
    """
    d = x.shape[1]
    na = 0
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
        for k in range(k0, k1):
            j = idx[k]
            e0 = xi0 - x[j, 0]
            e1 = xi1 - x[j, 1]
            e2 = xi2 - x[j, 2]
            acc = e0 * e0 + e1 * e1 + e2 * e2
            vdotx = (vi0 - v[j, 0]) * e0 + (vi1 - v[j, 1]) * e1 + (vi2 - v[j, 2]) * e2
            dx0[na] = e0
            dx1[na] = e1
            dx2[na] = e2
            r2[na] = acc
            vdx[na] = vdotx
            hj[na] = h[j]
            mj[na] = m[j]
            cj[na] = c[j]
            rhoj[na] = rho[j]
            fj[na] = f[j]
            na += (vdotx < 0.0) & (acc != 0.0)
    else:
        for k in range(k0, k1):
            j = idx[k]
            acc = 0.0
            vdotx = 0.0
            for cc in range(d):
                e = x[i, cc] - x[j, cc]
                dx[cc, na] = e
                acc += e * e
                vdotx += (v[i, cc] - v[j, cc]) * e
            r2[na] = acc
            vdx[na] = vdotx
            hj[na] = h[j]
            mj[na] = m[j]
            cj[na] = c[j]
            rhoj[na] = rho[j]
            fj[na] = f[j]
            na += (vdotx < 0.0) & (acc != 0.0)
    return na


@jit(inline="always")
def _viscosity_row_1d(i, x, v, m, h, rho, c, f, idx, k0, k1, kernel_id, sigma, alpha, beta, eps2):
    """The viscosity terms of particle i in 1-D, pair after pair: (dv_i/dt, de_i/dt, max -phi_ij).

    As :func:`~sphcourse.solver.effects.pressure._pressure_row_1d`: the 1-D lists are too
    short for the gather to pay, so one scalar loop over the approaching pairs (Eqn. 3:
    Pi_ij = 0 for the others), with r = |x_ij|.
    """
    xi0 = x[i, 0]
    vi0 = v[i, 0]
    hi = h[i]
    inv_hi = 1.0 / hi
    ci = c[i]
    rhoi = rho[i]
    acc = 0.0
    heat = 0.0
    top = 0.0
    for k in range(k0, k1):
        j = idx[k]
        e0 = xi0 - x[j, 0]
        vdx = (vi0 - v[j, 0]) * e0
        if vdx < 0.0 and e0 != 0.0:
            r = abs(e0)
            hj = h[j]
            hij = 0.5 * (hi + hj)                                   # Eqn. 7
            inv_h = inv_hi if hj == hi else 1.0 / hij               # (the same number)
            Pi, phi = _pi_ij(hij, vdx, e0 * e0, eps2, ci, c[j], rhoi, rho[j], alpha, beta)
            F = sigma * (inv_h * inv_h) * _dshape(kernel_id, 1, r * inv_h) / r
            g = m[j] * (0.5 * (f[i] + f[j]) * Pi) * F
            if F != 0.0:                    # F = 0: outside the support (a skin)
                top = max(top, -phi)
            acc -= g * e0
            heat += 0.5 * g * vdx
    return acc, heat, top


def _monaghan(x, v, m, h, rho, c, f, off, idx, kernel_id, sigma, alpha, beta, eps, dvdt, dedt, mu_max):
    n, d = x.shape
    eps2 = eps * eps
    if d == 1:
        for i in prange(n):
            acc, heat, top = _viscosity_row_1d(i, x, v, m, h, rho, c, f, idx, off[i], off[i + 1], kernel_id,
                                               sigma, alpha, beta, eps2)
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
        mj = scratch[6]                 # m_j, then g = m_j Pi_ij F_ij
        cj = scratch[7]
        rhoj = scratch[8]
        mu = scratch[9]                 # -phi_ij of the pairs that count, else 0
        fj = scratch[10]                # the switch's factor of j
        for i in range(i0, i1):
            # gather the approaching pairs into contiguous arrays ...
            na = _gather_approaching(i, x, v, m, h, rho, c, f, idx, off[i], off[i + 1], dx, r2, vdx, hj, mj,
                                     cj, rhoj, fj)
            # ... then the pair terms over contiguous arrays: a vectorised loop, compiled once
            # per kernel (a loop that could take any of the kernels' shapes would not vectorise)
            _for_kernel(kernel_id, _viscosity_terms, (d, na, r2, vdx, hj, mj, cj, rhoj, mu, fj, h[i], c[i],
                                                      rho[i], f[i], sigma, alpha, beta, eps2))
            for cc in range(d):
                dvdt[i, cc] -= _lane_dot(mj, dx[cc], na)
            dedt[i] += _lane_sum(vdx, na)
            top = 0.0
            for k in range(na):
                top = max(top, mu[k])
            mu_max[i] = top


_monaghan_serial, _monaghan_parallel = serial_and_parallel(_monaghan)


def monaghan_viscosity(x: np.ndarray, v: np.ndarray, m: np.ndarray, h: np.ndarray, rho: np.ndarray,
                       c: np.ndarray, nbrs: Neighbours, kernel: Kernel, dim: int, alpha: float = 1.0,
                       beta: float = 1.0, eps: float = 0.1, dvdt: np.ndarray | None = None,
                       dedt: np.ndarray | None = None, mu_max: np.ndarray | None = None,
                       switch: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""Artificial-viscosity acceleration and heating (manual Eqns. 2–7).

    .. math::

        \Pi_{ij} = \begin{cases}
          \dfrac{-\alpha_\Pi \bar c_{ij}\phi_{ij} + \beta_\Pi \phi_{ij}^2}{\bar\rho_{ij}},
             & \mathbf{v}_{ij}\cdot\mathbf{x}_{ij} < 0,\\
          0, & \text{otherwise},\end{cases}
        \qquad
        \phi_{ij} = \frac{h_{ij}\,\mathbf{v}_{ij}\cdot\mathbf{x}_{ij}}{|\mathbf{x}_{ij}|^2 + \varphi^2},
        \quad \varphi = \epsilon\, h_{ij},

    with the averages :math:`\bar\rho_{ij}`, :math:`\bar c_{ij}`, :math:`h_{ij}` of
    Eqns. (5)–(7). :math:`\Pi_{ij}` enters Eqn. (2) next to the pressure terms.
    Results are added into ``dvdt`` and ``dedt`` if given. With ``switch`` (a factor
    :math:`f_i` per particle, e.g. :func:`balsara_factor`) every :math:`\Pi_{ij}` is
    multiplied by :math:`(f_i + f_j)/2`, symmetric in i and j, so momentum and energy are
    still conserved.

    Returns
    -------
    dvdt : ndarray (N, d)
    dedt : ndarray (N,)
    mu_max : ndarray (N,)
        Largest :math:`|\phi_{ij}|` over approaching neighbours (for the time step).
    """
    kernel_id = compiled_id(kernel)
    n = x.shape[0]
    dvdt = np.zeros_like(x) if dvdt is None else dvdt
    dedt = np.zeros(n) if dedt is None else dedt
    mu_max = np.zeros(n) if mu_max is None else mu_max
    f = np.ones(n) if switch is None else np.ascontiguousarray(switch, dtype=np.float64)
    pick(_monaghan_serial, _monaghan_parallel, n)(
        x, v, m, h, rho, c, f, nbrs.offsets, nbrs.idx, kernel_id, kernel.norm(dim),
        float(alpha), float(beta), float(eps), dvdt, dedt, mu_max)
    return dvdt, dedt, mu_max


def balsara_factor(div_v: np.ndarray, curl_v: np.ndarray, c: np.ndarray, h: np.ndarray) -> np.ndarray:
    r"""Balsara's (1995) switch: the share of compression in the velocity gradient.

    .. math::

        f_i = \frac{|\nabla\cdot\mathbf v|_i}{|\nabla\cdot\mathbf v|_i + |\nabla\times\mathbf v|_i
              + 10^{-4} c_i / h_i},

    near 1 in a shock (compression, little curl) and near 0 in a shear flow (a spinning
    planet), where the viscosity would otherwise act on the shear; the last term keeps it
    finite where the flow is uniform. ``div_v`` and ``curl_v`` from the
    ``velocity_gradients`` effect.
    """
    a = np.abs(div_v)
    return a / (a + np.abs(curl_v) + 1e-4 * c / h)


class MonaghanViscosity(Effect):
    """Monaghan's artificial viscosity with the manual's alpha = beta = 1, varphi = 0.1 h_ij."""

    name = "monaghan_viscosity"
    summary = "Monaghan artificial viscosity Pi_ij (alpha, beta, varphi = eps h_ij)"
    equations = "Eqns. 3-7"
    needs = ("x", "v", "m", "h", "rho", "c")
    provides = ("mu_max",)
    accumulates = ("dvdt", "dedt")
    partial = True                  # a loop over rows: restricted lists give the active rows
    PARAMS = {
        "alpha": Param(float, 1.0, lambda a: a >= 0, "must be >= 0", "linear (bulk) viscosity alpha_Pi"),
        "beta": Param(float, 1.0, lambda b: b >= 0, "must be >= 0",
                      "quadratic (von Neumann-Richtmyer) beta_Pi"),
        "eps": Param(float, 0.1, lambda e: e > 0, "must be > 0", "varphi = eps * h_ij keeps phi finite"),
        "balsara": Param(bool, False, None, "", "Balsara's switch: Pi_ij times (f_i + f_j) / 2, f the share "
                         "of compression (needs 'velocity_gradients' before it)"),
    }

    def __init__(self, **params):
        super().__init__(**params)
        if self.balsara:                # the switch reads the velocity gradients
            self.needs = (*type(self).needs, "div_v", "curl_v")

    @property
    def fusable(self) -> bool:
        """Whether the fused pressure-and-viscosity loop computes this viscosity (not with the switch)."""
        return not self.balsara

    def signal_speed(self, state: dict) -> np.ndarray:
        """Extra signal speed for the time step, 1.2 (alpha c_i + beta max_j |phi_ij|) (Monaghan 1992)."""
        return 1.2 * (self.alpha * state["c"] + self.beta * state["mu_max"])

    def compute(self, state: dict, nbrs: Neighbours, ctx: Context) -> None:
        """Add the viscous acceleration and heating; store max |phi_ij| in ``state["mu_max"]``."""
        switch = balsara_factor(state["div_v"], state["curl_v"], state["c"], state["h"]) if self.balsara \
            else None
        monaghan_viscosity(state["x"], state["v"], state["m"], state["h"], state["rho"], state["c"],
                           nbrs, ctx.kernel, ctx.dim, self.alpha, self.beta, self.eps,
                           state["dvdt"], state["dedt"], state["mu_max"], switch)

r"""The divergence and the curl of the velocity: what the viscosity switches look at.

A viscosity switch tells a shock (strong compression, :math:`\nabla\cdot\mathbf v \ll 0`)
from a shear flow (:math:`\nabla\times\mathbf v` large, as in a spinning planet), where
Monaghan's viscosity (Eqn. 3) acts as well but should not. The SPH estimates are

.. math::

    (\nabla\cdot\mathbf v)_i = -\frac{1}{\rho_i}\sum_j m_j\,\mathbf v_{ij}\cdot\nabla_i W_{ij},
    \qquad
    (\nabla\times\mathbf v)_i = \frac{1}{\rho_i}\sum_j m_j\,\mathbf v_{ij}\times\nabla_i W_{ij},

with :math:`\mathbf v_{ij} = \mathbf v_i - \mathbf v_j` and :math:`h_{ij}` of Eqn. (7):
both exact for a linear velocity field where the kernel's sum is complete. The effect
provides ``div_v`` and the magnitude ``curl_v`` = :math:`|\nabla\times\mathbf v|` (0 in
1-D; the z component in 2-D). Not part of the manual's scheme (its viscosity has no switch).
"""
from __future__ import annotations

import numpy as np

from sphcourse.solver._jit import jit, pick, prange, serial_and_parallel
from sphcourse.solver.effects.base import Context, Effect
from sphcourse.solver.kernels import Kernel, _dist2, _dshape, _pow_dim, compiled_id
from sphcourse.solver.neighbours import Neighbours


@jit(inline="always")
def _gradients_row(i, x, v, m, h, idx, k0, k1, kernel_id, sigma):
    """(sum_j m_j v_ij . grad_i W_ij, and the three components of sum_j m_j v_ij x grad_i W_ij)."""
    d = x.shape[1]
    hi = h[i]
    dot = 0.0
    c0 = 0.0
    c1 = 0.0
    c2 = 0.0
    for k in range(k0, k1):
        j = idx[k]
        r2 = _dist2(x, i, j)
        if r2 == 0.0:
            continue                    # grad W = 0 at r = 0
        r = np.sqrt(r2)
        inv_h = 2.0 / (hi + h[j])                                   # 1 / h_ij (Eqn. 7)
        F = m[j] * sigma * (_pow_dim(inv_h, d) * inv_h) * _dshape(kernel_id, d, r * inv_h) / r
        g0 = F * (x[i, 0] - x[j, 0])                                # m_j grad_i W_ij
        w0 = v[i, 0] - v[j, 0]
        if d == 1:
            dot += w0 * g0
        elif d == 2:
            g1 = F * (x[i, 1] - x[j, 1])
            w1 = v[i, 1] - v[j, 1]
            dot += w0 * g0 + w1 * g1
            c2 += w0 * g1 - w1 * g0
        else:
            g1 = F * (x[i, 1] - x[j, 1])
            g2 = F * (x[i, 2] - x[j, 2])
            w1 = v[i, 1] - v[j, 1]
            w2 = v[i, 2] - v[j, 2]
            dot += w0 * g0 + w1 * g1 + w2 * g2
            c0 += w1 * g2 - w2 * g1
            c1 += w2 * g0 - w0 * g2
            c2 += w0 * g1 - w1 * g0
    return dot, c0, c1, c2


def _gradients(x, v, m, h, rho, off, idx, kernel_id, sigma, div_v, curl_v):
    for i in prange(x.shape[0]):
        dot, c0, c1, c2 = _gradients_row(i, x, v, m, h, idx, off[i], off[i + 1], kernel_id, sigma)
        div_v[i] = -dot / rho[i]
        curl_v[i] = np.sqrt(c0 * c0 + c1 * c1 + c2 * c2) / rho[i]


_gradients_serial, _gradients_parallel = serial_and_parallel(_gradients)


def velocity_gradients(x: np.ndarray, v: np.ndarray, m: np.ndarray, h: np.ndarray, rho: np.ndarray,
                       nbrs: Neighbours, kernel: Kernel, dim: int, div_v: np.ndarray | None = None,
                       curl_v: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    r"""SPH estimates of :math:`\nabla\cdot\mathbf v` and :math:`|\nabla\times\mathbf v|` per particle.

    .. math::

        (\nabla\cdot\mathbf v)_i = -\frac{1}{\rho_i}\sum_j m_j\,\mathbf v_{ij}\cdot\nabla_i W_{ij},
        \qquad
        |\nabla\times\mathbf v|_i = \frac{1}{\rho_i}\Big|\sum_j m_j\,\mathbf v_{ij}\times
            \nabla_i W_{ij}\Big|,

    with :math:`h_{ij}` of Eqn. (7). Each particle gathers its own sums (in parallel for
    large N); ``div_v`` and ``curl_v`` are overwritten if given.

    Returns
    -------
    div_v, curl_v : ndarray (N,)
        In 1/s.
    """
    n = x.shape[0]
    div_v = np.empty(n) if div_v is None else div_v
    curl_v = np.empty(n) if curl_v is None else curl_v
    pick(_gradients_serial, _gradients_parallel, n)(x, v, m, h, rho, nbrs.offsets, nbrs.idx,
                                                    compiled_id(kernel), kernel.norm(dim), div_v, curl_v)
    return div_v, curl_v


class VelocityGradients(Effect):
    """The SPH divergence and curl of the velocity (for the viscosity switches)."""

    name = "velocity_gradients"
    summary = "div v and |curl v| per particle (for the viscosity switches; beyond the manual)"
    equations = "beyond the manual; Eqn. 7 for h_ij"
    needs = ("x", "v", "m", "h", "rho")
    provides = ("div_v", "curl_v")
    partial = True                  # a loop over rows: restricted lists give the active rows
    PARAMS = {}

    def compute(self, state: dict, nbrs: Neighbours, ctx: Context) -> None:
        """Write ``state["div_v"]`` and ``state["curl_v"]``."""
        velocity_gradients(state["x"], state["v"], state["m"], state["h"], state["rho"], nbrs, ctx.kernel,
                           ctx.dim, state["div_v"], state["curl_v"])

r"""Artificial conductivity of the internal energy (Price 2008): heat diffuses across a contact.

At a contact discontinuity the pressure is continuous but the internal energy jumps. SPH
smooths the density across it, not the energy, so the pressure :math:`(\gamma-1)\rho e` gets
a blip there (the "pressure blip" of the Sod tube). Price (2008) adds to the energy equation
a diffusion of :math:`e` whose signal speed is set by the pressure jump itself,

.. math::

    \left(\frac{\mathrm{d}e_i}{\mathrm{d}t}\right)_\mathrm{cond} = \sum_j m_j\,
        \frac{\alpha_u\, v^u_{\mathrm{sig},ij}\,(e_i - e_j)}{\bar\rho_{ij}}\,
        \hat{\mathbf{x}}_{ij}\cdot\nabla_i W_{ij},
    \qquad
    v^u_{\mathrm{sig},ij} = \sqrt{\frac{|p_i - p_j|}{\bar\rho_{ij}}},

with :math:`\bar\rho_{ij}` of Eqn. (5) and :math:`h_{ij}` of Eqn. (7). The pair term is
antisymmetric in i and j, so :math:`\sum_i m_i \dot e_i = 0`: it moves heat, it creates none.
Where the pressure is continuous (a contact once smoothed) the signal speed, and with it
the diffusion, vanishes; at a shock it is large, where the viscosity heats anyway. Not part
of the manual's scheme: switch it on by adding ``"artificial_conductivity"`` after the
equation of state.
"""
from __future__ import annotations

import numpy as np

from sphcourse.solver._jit import jit, pick, prange, serial_and_parallel
from sphcourse.solver.effects.base import Context, Effect, Param
from sphcourse.solver.kernels import Kernel, _dist2, _dshape, _pow_dim, compiled_id
from sphcourse.solver.neighbours import Neighbours


@jit(inline="always")
def _conduction_row(i, x, m, h, rho, p, e, idx, k0, k1, kernel_id, sigma, alpha_u):
    """The conductivity's d e_i / dt: particle i's pairs, one after the other."""
    d = x.shape[1]
    hi = h[i]
    acc = 0.0
    for k in range(k0, k1):
        j = idx[k]
        r2 = _dist2(x, i, j)
        if r2 == 0.0:
            continue                    # x_hat undefined; grad W = 0 there
        r = np.sqrt(r2)
        inv_h = 2.0 / (hi + h[j])                                   # 1 / h_ij (Eqn. 7)
        dwdr = sigma * (_pow_dim(inv_h, d) * inv_h) * _dshape(kernel_id, d, r * inv_h)   # x_hat . grad W
        rhobar = 0.5 * (rho[i] + rho[j])                            # Eqn. 5
        vsig = np.sqrt(abs(p[i] - p[j]) / rhobar)
        acc += m[j] * alpha_u * vsig * (e[i] - e[j]) / rhobar * dwdr
    return acc


def _conduction(x, m, h, rho, p, e, off, idx, kernel_id, sigma, alpha_u, dedt):
    for i in prange(x.shape[0]):
        dedt[i] += _conduction_row(i, x, m, h, rho, p, e, idx, off[i], off[i + 1], kernel_id, sigma, alpha_u)


_conduction_serial, _conduction_parallel = serial_and_parallel(_conduction)


def artificial_conductivity(x: np.ndarray, m: np.ndarray, h: np.ndarray, rho: np.ndarray, p: np.ndarray,
                            e: np.ndarray, nbrs: Neighbours, kernel: Kernel, dim: int, alpha_u: float = 1.0,
                            dedt: np.ndarray | None = None) -> np.ndarray:
    r"""The conductivity term of the energy equation (Price 2008; see the module's docstring).

    .. math::

        \dot e_i \mathrel{+}= \sum_j m_j\, \frac{\alpha_u\, v^u_{\mathrm{sig},ij}(e_i - e_j)}
            {\bar\rho_{ij}}\, \hat{\mathbf{x}}_{ij}\cdot\nabla_i W_{ij},\qquad
        v^u_{\mathrm{sig},ij} = \sqrt{|p_i - p_j| / \bar\rho_{ij}}.

    Each particle gathers its own sum (in parallel for large N); results are added into
    ``dedt`` if given.

    Returns
    -------
    dedt : ndarray (N,)
    """
    kernel_id = compiled_id(kernel)
    dedt = np.zeros(x.shape[0]) if dedt is None else dedt
    pick(_conduction_serial, _conduction_parallel, x.shape[0])(
        x, m, h, rho, p, e, nbrs.offsets, nbrs.idx, kernel_id, kernel.norm(dim), float(alpha_u), dedt)
    return dedt


class ArtificialConductivity(Effect):
    """Price's (2008) artificial conductivity: diffusion of e driven by the pressure jump."""

    name = "artificial_conductivity"
    summary = "artificial conductivity of e (Price 2008): smooths the pressure blip at a contact"
    equations = "beyond the manual (Price 2008); Eqns. 5, 7 for the pair averages"
    needs = ("x", "m", "h", "rho", "p", "e")
    accumulates = ("dedt",)
    partial = True                  # a loop over rows: restricted lists give the active rows
    PARAMS = {
        "alpha_u": Param(float, 1.0, lambda a: a >= 0, "must be >= 0",
                         "strength alpha_u of the conductivity (Price 2008 uses 1)"),
    }

    def compute(self, state: dict, nbrs: Neighbours, ctx: Context) -> None:
        """Add the conductivity's heating and cooling to ``state["dedt"]``."""
        artificial_conductivity(state["x"], state["m"], state["h"], state["rho"], state["p"], state["e"],
                                nbrs, ctx.kernel, ctx.dim, self.alpha_u, state["dedt"])

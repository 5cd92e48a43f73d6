r"""Variable smoothing length from the density, :math:`h_i = \eta\,(m_i/\rho_i)^{1/d}` (Eqn. 10)."""
from __future__ import annotations

from sphcourse.solver._jit import jit
from sphcourse.solver.effects.base import Context, Effect, Param


@jit
def _update_h(m, rho, eta, d, h_max, h):
    for i in range(m.size):
        hi = eta * (m[i] / rho[i]) ** (1.0 / d)
        h[i] = min(hi, h_max) if h_max > 0.0 else hi


class AdaptiveSmoothingLength(Effect):
    r"""Set :math:`h_i = \eta (m_i/\rho_i)^{1/d}` from the density just computed.

    Placed after ``density_summation``, the new h is used from the next evaluation
    on (a one-step lag, the simplest variable-h scheme; the pair averages
    :math:`h_{ij}` keep the forces symmetric, so momentum is still conserved).
    ``h_max > 0`` caps h: at a free surface the density falls and h would grow
    without bound, and with it the neighbour search radius.
    """

    name = "adaptive_h"
    summary = "variable smoothing length h_i = eta (m_i/rho_i)^(1/d), updated each evaluation"
    equations = "Eqn. 10"
    needs = ("m", "rho")
    provides = ("h",)
    uses_neighbours = False
    PARAMS = {
        "eta": Param(float, 1.3, lambda e: e > 0, "must be > 0", "the fudge factor of Eqn. 10"),
        "h_max": Param(float, 0.0, lambda e: e >= 0, "must be >= 0", "upper limit of h (0: none)"),
    }

    def compute(self, state: dict, nbrs: object, ctx: Context) -> None:
        """Overwrite ``h`` from ``m`` and ``rho``."""
        _update_h(state["m"], state["rho"], self.eta, float(ctx.dim), self.h_max, state["h"])

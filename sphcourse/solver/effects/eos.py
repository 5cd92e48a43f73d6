r"""Ideal-gas equation of state (Eqn. 8) and sound speed (Eqn. 9)."""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from sphcourse.solver._jit import jit
from sphcourse.solver.effects.base import Context, Effect, Param

if TYPE_CHECKING:
    from numpy.typing import ArrayLike


@jit
def _ideal_gas(rho, e, gamma, adiabatic, p, c):
    fac = gamma * (gamma - 1.0) if adiabatic else gamma - 1.0
    for i in range(rho.size):
        p[i] = (gamma - 1.0) * rho[i] * e[i]
        c[i] = np.sqrt(fac * e[i]) if e[i] >= 0.0 else np.nan


def ideal_gas(rho: ArrayLike, e: ArrayLike, gamma: float = 1.4,
              sound_speed: str = "manual") -> tuple[np.ndarray, np.ndarray]:
    r"""Pressure :math:`p = (\gamma - 1)\rho e` (Eqn. 8) and the sound speed.

    ``sound_speed="manual"`` is Eqn. (9) as the manual writes it,
    :math:`c = \sqrt{(\gamma - 1) e}` (the isothermal sound speed :math:`\sqrt{p/\rho}`);
    ``"adiabatic"`` is :math:`c = \sqrt{\gamma(\gamma - 1) e} = \sqrt{\gamma p/\rho}`, the
    speed at which small disturbances actually travel in the gas. The two differ by
    :math:`\sqrt\gamma \approx 1.18` for :math:`\gamma = 1.4`.

    Returns
    -------
    p, c : ndarray
    """
    rho = np.ascontiguousarray(rho, dtype=np.float64)
    e = np.ascontiguousarray(e, dtype=np.float64)
    p = np.empty_like(rho)
    c = np.empty_like(rho)
    _ideal_gas(rho, e, float(gamma), sound_speed == "adiabatic", p, c)
    return p, c


class IdealGas(Effect):
    """Ideal gas: pressure from density and internal energy, and the sound speed."""

    name = "ideal_gas"
    summary = "ideal-gas EOS p = (gamma-1) rho e and sound speed c"
    equations = "Eqns. 8, 9"
    needs = ("rho", "e")
    provides = ("p", "c")
    uses_neighbours = False
    PARAMS = {
        "gamma": Param(float, 1.4, lambda g: g > 1.0, "must be > 1", "adiabatic index c_p/c_v"),
        "sound_speed": Param(str, "manual", lambda s: s in ("manual", "adiabatic"),
                             "must be 'manual' (Eqn. 9, sqrt((gamma-1) e)) or 'adiabatic' "
                             "(sqrt(gamma (gamma-1) e))", "which sound speed to use"),
    }

    def compute(self, state: dict, nbrs: object, ctx: Context) -> None:
        """Write ``p`` and ``c`` from ``rho`` and ``e``."""
        _ideal_gas(state["rho"], state["e"], self.gamma, self.sound_speed == "adiabatic",
                   state["p"], state["c"])

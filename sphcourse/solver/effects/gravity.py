r"""Self-gravity as an effect: the manual's softened Eqns. (11)–(12), brute force or a tree."""
from __future__ import annotations

from sphcourse.constants import G
from sphcourse.solver.effects.base import Context, Effect, Param


class SelfGravity(Effect):
    r"""Softened self-gravity, symmetrised over :math:`h_i` and :math:`h_j` (Eqn. 12).

    ``method="brute"`` sums over all pairs (:math:`O(N^2)`, parallel); ``method="tree"``
    uses a Barnes–Hut tree with opening angle ``theta``, built only in scenes that
    ask for it. The effect needs no SPH neighbour list, so an N-body scene (gravity
    without pressure) builds none. It also provides the potential :math:`\Phi_i`
    (J/kg), which the engine adds to the energy diagnostics as
    :math:`E_\mathrm{pot} = \frac12\sum_i m_i \Phi_i`.
    """

    name = "self_gravity"
    summary = "softened self-gravity (Eqns. 11-12), direct sum or Barnes-Hut tree"
    equations = "Eqns. 11, 12"
    needs = ("x", "m", "h")
    provides = ("phi",)
    accumulates = ("dvdt",)
    uses_neighbours = False
    PARAMS = {
        "G": Param(float, G, lambda g: g > 0, "must be > 0", "gravitational constant (SI)"),
        "method": Param(str, "brute", lambda s: s in ("brute", "tree"),
                        "must be 'brute' or 'tree'", "how the sum over pairs is done"),
        "theta": Param(float, 0.5, lambda t: t >= 0, "must be >= 0", "tree opening angle"),
    }

    def compute(self, state: dict, nbrs: object, ctx: Context) -> None:
        """Add the gravitational acceleration into ``dvdt`` and write the potential ``phi``."""
        from sphcourse.solver.gravity import gravity

        acc, phi = gravity(state["x"], state["m"], state["h"], G=self.G, method=self.method,
                           theta=self.theta, potential=True)
        state["dvdt"] += acc
        state["phi"][:] = phi

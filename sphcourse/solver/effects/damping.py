r"""Velocity damping for relaxing a body into equilibrium.

The drag is :math:`\dot{\mathbf v}_i \mathrel{-}= \mathbf v_i/\tau`.
"""
from __future__ import annotations

from sphcourse.solver.effects.base import Context, Effect, Param


class Damping(Effect):
    r"""A drag :math:`-\mathbf{v}_i/\tau` on every particle.

    Used to *relax* a planet whose particles start slightly out of equilibrium: the
    oscillations the manual describes are damped on the time scale ``tau`` (a
    fraction of the dynamical time works well), and the kinetic energy they carry is
    removed instead of ending up as heat. Not a physical effect: leave it out of any
    scene whose dynamics matter.
    """

    name = "damping"
    summary = "velocity damping -v/tau (relaxation only)"
    equations = "(relaxation, not in the manual's equations)"
    needs = ("v",)
    accumulates = ("dvdt",)
    uses_neighbours = False
    PARAMS = {
        "tau": Param(float, 1.0, lambda t: t > 0, "must be > 0", "damping time (s)"),
    }

    def compute(self, state: dict, nbrs: object, ctx: Context) -> None:
        """Add the drag ``-v / tau`` into ``dvdt``."""
        state["dvdt"] -= state["v"] / self.tau

r"""Wall particles at the ends of a tube: particles that hold their state and are not integrated.

A free end of a shock tube is a free surface: the gas there expands into the empty space
beyond it, and the rarefaction this sends into the tube (its head moves at the sound speed,
:math:`x_\mathrm{min} + c_L t`) is in no exact solution of the Riemann problem. Wall
particles replace the empty space by more gas in the end state: a few layers of particles
beyond each end, on the same lattice and with the same mass, internal energy and velocity
as the gas next to them. They enter the density sums and the forces of the gas particles
like any other particle, but their own rates of change are zeroed here, so they keep their
velocity (at rest for the course's tubes) and internal energy: to the gas next to them they
look like an unending tube in the end state, until a wave arrives.
"""
from __future__ import annotations

from sphcourse.solver.effects.base import Context, Effect, Param


def _count(n: int) -> bool:
    return n >= 0


class FixedWalls(Effect):
    r"""Zero the rates of change of the wall particles: the first ``first`` and the last ``last``.

    The wall particles are identified by their index (the engine keeps the order in which
    the scene lists its particles): :func:`sphcourse.scenes.shock_tube` with
    ``boundary="fixed"`` puts the left wall first and the right wall last. For those
    particles :math:`\dot{\mathbf v}_i` and :math:`\dot e_i` are set to zero, i.e. minus
    what the effects before this one added is added; everything the wall particles
    contribute to the other particles (their density, pressure and viscosity terms in
    Eqns. 2-7) is left as it is. It must therefore be the *last* effect of the scene.
    """

    name = "fixed_walls"
    summary = "wall particles at the tube ends: their dv/dt and de/dt zeroed (last effect)"
    equations = "(a boundary condition, not in the manual's equations)"
    needs = ()
    accumulates = ("dvdt", "dedt")
    uses_neighbours = False
    PARAMS = {
        "first": Param(int, 0, _count, "must be >= 0", "number of wall particles at the start of the list"),
        "last": Param(int, 0, _count, "must be >= 0", "number of wall particles at the end of the list"),
    }

    def compute(self, state: dict, nbrs: object, ctx: Context) -> None:
        """Set ``dvdt`` and ``dedt`` of the first ``first`` and the last ``last`` particles to zero."""
        dvdt, dedt = state["dvdt"], state["dedt"]
        n = dvdt.shape[0]
        if self.first + self.last > n:
            raise ValueError(f"effect 'fixed_walls': {self.first} + {self.last} wall particles, but the "
                             f"scene has only {n} particles")
        for rate in (dvdt, dedt):
            rate[: self.first] = 0.0
            rate[n - self.last:] = 0.0

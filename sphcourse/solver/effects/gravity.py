r"""Self-gravity as an effect: the manual's softened Eqns. (11)–(12), brute force or a tree."""
from __future__ import annotations

import numpy as np

from sphcourse.constants import G
from sphcourse.solver.effects.base import Context, Effect, Param


class SelfGravity(Effect):
    r"""Softened self-gravity, symmetrised over :math:`h_i` and :math:`h_j` (Eqn. 12).

    ``method="brute"`` sums over all pairs (:math:`O(N^2)`, parallel); ``method="tree"``
    uses a Barnes–Hut tree with opening angle ``theta``, built only in scenes that
    ask for it; ``method="auto"`` takes the direct sum below :attr:`TREE_FROM_N` particles
    and the tree from there on (the run summary's ``effect_reports`` says which). The
    effect needs no SPH neighbour list, so an N-body scene (gravity
    without pressure) builds none. It also provides the potential :math:`\Phi_i`
    (J/kg), which the engine adds to the energy diagnostics as
    :math:`E_\mathrm{pot} = \frac12\sum_i m_i \Phi_i`. With ``softening`` :math:`h_s > 0`
    every pair is softened with the one length :math:`h_s` instead of the particles' own
    :math:`h` (the kernel's softening reaching to :math:`2h_s`), as N-body codes such as
    SWIFT soften (a Plummer-equivalent :math:`\epsilon` has the same central potential at
    :math:`h_s = 7\epsilon/5`).
    """

    name = "self_gravity"
    summary = "softened self-gravity (Eqns. 11-12), direct sum or Barnes-Hut tree"
    equations = "Eqns. 11, 12"
    needs = ("x", "m", "h")
    provides = ("phi",)
    accumulates = ("dvdt",)
    uses_neighbours = False
    partial = True
    #: "auto" uses the tree from this many particles on. Measured on generated planets
    #: (h from the 58th neighbour) with ``python -m benchmarks.gravity``: the tree at theta
    #: = 0.5 was as fast as the direct sum near 1000 particles and twice as fast near 9000,
    #: with a median force error of about 1e-3; below 4000 the direct sum costs a few ms a
    #: step and is exact
    TREE_FROM_N = 4000
    PARAMS = {
        "G": Param(float, G, lambda g: g > 0, "must be > 0", "gravitational constant (SI)"),
        "method": Param(str, "brute", lambda s: s in ("brute", "tree", "auto"),
                        "must be 'brute', 'tree' or 'auto'",
                        "how the sum over pairs is done ('auto': the tree from TREE_FROM_N particles)"),
        "theta": Param(float, 0.5, lambda t: t >= 0, "must be >= 0", "tree opening angle"),
        "softening": Param(float, 0.0, lambda e: e >= 0, "must be >= 0",
                           "one softening length h_s (m) for every particle; 0: each particle's own h"),
    }

    def chosen_method(self, n: int) -> str:
        """The method used for ``n`` particles: ``method``; for "auto" by :attr:`TREE_FROM_N`."""
        if self.method != "auto":
            return self.method
        return "tree" if n >= self.TREE_FROM_N else "brute"

    def compute(self, state: dict, nbrs: object, ctx: Context) -> None:
        """Add the gravitational acceleration into ``dvdt`` and write the potential ``phi``."""
        from sphcourse.solver.gravity import gravity

        h = state["h"] if self.softening == 0.0 else np.full_like(state["h"], self.softening)
        self._used = self.chosen_method(state["m"].shape[0])
        acc, phi = gravity(state["x"], state["m"], h, G=self.G, method=self._used,
                           theta=self.theta, potential=True, targets=ctx.active)
        state["dvdt"] += acc
        if ctx.active is None:
            state["phi"][:] = phi
        else:                           # the rows of the particles whose step ends
            state["phi"][ctx.active] = phi[ctx.active]

    def report(self) -> dict:
        """The method the run used (for ``method="auto"`` the one chosen by particle number)."""
        used = getattr(self, "_used", None)
        if used is None:
            return {}
        out = {"method_used": used}
        if self.method == "auto":
            out["rule"] = f"auto: the tree from {self.TREE_FROM_N} particles on, else the direct sum"
        return out

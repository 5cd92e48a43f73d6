"""What every physical effect declares: the fields it needs, provides and accumulates.

An *effect* is one piece of physics (density summation, an equation of state,
the pressure force, artificial viscosity, ...). It is a small object holding its
validated parameters and a ``compute`` method that calls a compiled kernel on
explicit arrays. The engine (:mod:`sphcourse.solver.engine`) reads the declarations
to check a scene before the first step, to allocate only the fields that
something asks for, and to build a neighbour list only if an effect needs one.
The optional hooks (:meth:`Effect.signal_speed`, :meth:`Effect.report`) are
declared here with their defaults; the engine calls them on every effect.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sphcourse.solver.errors import did_you_mean

__all__ = ["FIELDS", "Effect", "Param", "Context", "did_you_mean"]


#: Every field the engine knows, with its kind: "vector" fields have shape (N, d),
#: "scalar" fields shape (N,). The unit is SI throughout.
FIELDS = {
    "x": ("vector", "position (m)"),
    "v": ("vector", "velocity (m/s)"),
    "m": ("scalar", "mass (kg)"),
    "h": ("scalar", "smoothing length (m)"),
    "e": ("scalar", "specific internal energy (J/kg)"),
    "rho": ("scalar", "density (kg/m^d)"),
    "p": ("scalar", "pressure (Pa)"),
    "c": ("scalar", "sound speed (m/s)"),
    "dvdt": ("vector", "acceleration (m/s^2)"),
    "dedt": ("scalar", "rate of change of e (W/kg)"),
    "mu_max": ("scalar", "largest viscous approach rate |phi_ij| over neighbours (m/s)"),
    "phi": ("scalar", "gravitational potential (J/kg)"),
    "div_v": ("scalar", "velocity divergence (1/s)"),
    "curl_v": ("scalar", "magnitude of the velocity's curl (1/s)"),
}


@dataclass(frozen=True)
class Param:
    """A declared effect parameter: its type, default and a check."""

    kind: type
    default: Any
    check: Callable[[Any], bool] | None = None
    requirement: str = ""
    help: str = ""

    def coerce(self, owner: str, name: str, value: Any) -> Any:
        """The checked value of parameter ``name`` of ``owner`` (numbers converted to ``kind``).

        Raises
        ------
        TypeError
            If ``value`` is not of the declared kind.
        ValueError
            If it is not finite (floats) or fails the declared check.
        """
        if self.kind is float and isinstance(value, (int, float, np.floating, np.integer)) \
                and not isinstance(value, bool):
            value = float(value)
            if not np.isfinite(value):
                raise ValueError(f"{owner}: parameter {name!r} must be finite, got {value!r}")
        elif self.kind is int and isinstance(value, (int, np.integer)) and not isinstance(value, bool):
            value = int(value)
        elif not isinstance(value, self.kind):
            raise TypeError(f"{owner}: parameter {name!r} must be of type {self.kind.__name__}, "
                            f"got {value!r} ({type(value).__name__})")
        if self.check is not None and not self.check(value):
            raise ValueError(f"{owner}: parameter {name!r} {self.requirement}, got {value!r}")
        return value


@dataclass(frozen=True)
class Context:
    """Scene-wide choices that effects share: the kernel and the dimension.

    ``active`` is None, or, in a step of the individual time steps
    (:mod:`sphcourse.solver.hierarchy`), the rows (sorted indices) whose derivatives are
    wanted: an effect with ``partial = True`` may then compute those rows only.
    """

    kernel: Any         # sphcourse.solver.kernels.Kernel
    dim: int
    active: Any = None  # ndarray of int64, or None: every particle

    @property
    def kernel_id(self) -> int:
        """The kernel's id, as the compiled kernels take it."""
        return self.kernel.kernel_id

    @property
    def kid(self) -> int:
        """The old name of :attr:`kernel_id`."""
        return self.kernel_id

    @property
    def sigma(self) -> float:
        """The kernel's normalisation in this dimension."""
        return self.kernel.norm(self.dim)


class Effect:
    """Base class of all effects.

    Subclasses set the class attributes below and implement :meth:`compute`.
    Parameters are given as keyword arguments and checked against ``PARAMS``:
    an unknown name (a misspelt ``alpah=``) is an error, not silently ignored.

    ``compute`` may read only the fields in ``needs`` (and the output arrays of
    ``provides`` and ``accumulates``, which the engine allocates);
    ``tests/test_effect_contract.py`` runs every registered effect on a state that
    holds nothing else. Two optional hooks have defaults that do nothing:
    :meth:`signal_speed` (an extra limit on the adaptive time step) and
    :meth:`report` (statistics for the run summary).
    """

    #: registry name, e.g. "monaghan_viscosity"
    name: str = ""
    #: one line for listings
    summary: str = ""
    #: equation numbers of the lab manual this effect implements
    equations: str = ""
    #: fields read
    needs: tuple = ()
    #: fields written (overwritten) each evaluation
    provides: tuple = ()
    #: derivative fields added into (the engine zeroes them before each evaluation)
    accumulates: tuple = ()
    #: whether compute() needs the neighbour lists
    uses_neighbours: bool = True
    #: whether compute() may work on the active rows only (individual time steps): it is then
    #: given ``ctx.active`` and lists that hold only those rows' neighbours, and the engine
    #: keeps the other rows of the derivatives (``accumulates``) as they were; what it
    #: provides on the other rows is its own choice (the h-solve sums their density at their
    #: old h; gravity leaves their potential). An effect that leaves it False computes every
    #: row, and the engine keeps the old derivatives of the inactive rows all the same.
    partial: bool = False
    #: declared parameters
    PARAMS: dict = {}

    def __init__(self, **params):
        unknown = sorted(set(params) - set(self.PARAMS))
        if unknown:
            known = ", ".join(sorted(self.PARAMS)) or "none"
            hint = "".join(did_you_mean(u, self.PARAMS).replace("; did", f"; {u!r}: did")
                           for u in unknown) if len(unknown) > 1 else did_you_mean(unknown[0], self.PARAMS)
            raise TypeError(f"effect {self.name!r}: unknown parameter(s) {', '.join(map(repr, unknown))}; "
                            f"known parameters: {known}{hint}")
        self.params = {}
        for key, spec in self.PARAMS.items():
            value = params.get(key, spec.default)
            self.params[key] = spec.coerce(f"effect {self.name!r}", key, value)
        for key, value in self.params.items():
            setattr(self, key, value)

    def compute(self, state: dict, nbrs: Any, ctx: Context) -> None:  # pragma: no cover - abstract
        """Read ``needs`` from ``state``, write ``provides``, add into ``accumulates``.

        Parameters
        ----------
        state : dict of ndarray
            The run's fields; the engine zeroes the ``accumulates`` fields before each
            evaluation.
        nbrs : sphcourse.solver.neighbours.Neighbours or None
            The neighbour lists if ``uses_neighbours``, else None.
        ctx : Context
            The scene's kernel and dimension.
        """
        raise NotImplementedError

    def signal_speed(self, state: dict) -> np.ndarray | None:
        """Extra signal speed for the Courant limit of the adaptive time step.

        The step is ``cfl * min_i h_i / v_sig,i`` with ``v_sig`` the sound speed ``c``
        plus the sum of every effect's signal speed (only in scenes with a sound speed).

        Parameters
        ----------
        state : dict of ndarray
            The run's fields after an evaluation.

        Returns
        -------
        ndarray (N,) or None
            Per particle, the speed (m/s) added to ``c``; None, the default: this effect
            adds nothing.
        """
        return None

    def lists_after(self, state: dict, support: float) -> Any:
        """Neighbour lists at the h this effect has just written, if it has them without a search.

        The engine asks an effect that provides ``h``, before the next effect that uses lists,
        in a scene without a Verlet skin.

        Parameters
        ----------
        state : dict of ndarray
            The run's fields, after this effect's :meth:`compute`.
        support : float
            The lists' radius in units of h: pairs with r_ij <= support (h_i + h_j) / 2.

        Returns
        -------
        sphcourse.solver.neighbours.Neighbours or None
            The symmetric lists of ``neighbour_lists(x, h, support)`` (the same neighbour
            sets); None, the default: the engine searches.
        """
        return None

    def report(self) -> dict:
        """What this effect counted during the run, for the run summary.

        Returns
        -------
        dict
            Plain values, shown under ``effect_reports`` in ``RunResult.summary()``;
            empty, the default: nothing to report (the effect is left out there).
        """
        return {}

    def describe(self) -> dict:
        """A plain dict for run summaries."""
        return {"name": self.name, "params": dict(self.params)}

    def __repr__(self):
        args = ", ".join(f"{k}={v!r}" for k, v in self.params.items())
        return f"{type(self).__name__}({args})"

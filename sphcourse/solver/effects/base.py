"""What every physical effect declares: the fields it needs, provides and accumulates.

An *effect* is one piece of physics (density summation, an equation of state,
the pressure force, artificial viscosity, ...). It is a small object holding its
validated parameters and a ``compute`` method that calls a compiled kernel on
explicit arrays. The engine (:mod:`sphcourse.solver.engine`) reads the declarations
to check a scene before the first step, to allocate only the fields that
something asks for, and to build a neighbour list only if an effect needs one.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

__all__ = ["FIELDS", "Effect", "Param", "Context"]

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
}

#: Fields that integrators evolve in time, with the derivative field that drives them.
EVOLVED = {"x": "v", "v": "dvdt", "e": "dedt"}


@dataclass(frozen=True)
class Param:
    """A declared effect parameter: its type, default and a check."""

    kind: type
    default: Any
    check: Callable[[Any], bool] | None = None
    requirement: str = ""
    help: str = ""

    def coerce(self, owner, name, value):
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
    """Scene-wide choices that effects share: the kernel and the dimension."""

    kernel: Any         # sphcourse.solver.kernels.Kernel
    dim: int

    @property
    def kid(self):
        return self.kernel.kid

    @property
    def sigma(self):
        return self.kernel.norm(self.dim)


class Effect:
    """Base class of all effects.

    Subclasses set the class attributes below and implement :meth:`compute`.
    Parameters are given as keyword arguments and checked against ``PARAMS``:
    an unknown name (a misspelt ``alpah=``) is an error, not silently ignored.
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
    #: declared parameters
    PARAMS: dict = {}

    def __init__(self, **params):
        unknown = sorted(set(params) - set(self.PARAMS))
        if unknown:
            known = ", ".join(sorted(self.PARAMS)) or "none"
            raise TypeError(f"effect {self.name!r}: unknown parameter(s) {', '.join(map(repr, unknown))}; "
                            f"known parameters: {known}")
        self.params = {}
        for key, spec in self.PARAMS.items():
            value = params.get(key, spec.default)
            self.params[key] = spec.coerce(f"effect {self.name!r}", key, value)
        for key, value in self.params.items():
            setattr(self, key, value)

    def compute(self, state, nbrs, ctx):  # pragma: no cover - abstract
        """Read ``needs`` from ``state``, write ``provides``, add into ``accumulates``."""
        raise NotImplementedError

    def describe(self):
        """A plain dict for run summaries."""
        return {"name": self.name, "params": dict(self.params)}

    def __repr__(self):
        args = ", ".join(f"{k}={v!r}" for k, v in self.params.items())
        return f"{type(self).__name__}({args})"

"""Registry of physical effects.

Effects are looked up by name; each module is imported only when a scene
declares its effect, so a scene that does not ask for a piece of physics never
even loads its code.
"""
from __future__ import annotations

import importlib

from sphcourse.solver.effects.base import FIELDS, Context, Effect, Param

#: name -> "module:Class" (imported on first use)
EFFECTS = {
    "density_summation": "sphcourse.solver.effects.density:DensitySummation",
    "ideal_gas": "sphcourse.solver.effects.eos:IdealGas",
    "pressure_force": "sphcourse.solver.effects.pressure:PressureForce",
    "monaghan_viscosity": "sphcourse.solver.effects.viscosity:MonaghanViscosity",
    "adaptive_h": "sphcourse.solver.effects.smoothing:AdaptiveSmoothingLength",
    "density_h_solve": "sphcourse.solver.effects.density:DensityAndSmoothingLength",
    "self_gravity": "sphcourse.solver.effects.gravity:SelfGravity",
    "damping": "sphcourse.solver.effects.damping:Damping",
}

#: which effects provide each field (for suggestions in error messages)
PROVIDERS = {
    "rho": ["density_summation", "density_h_solve"],
    "p": ["ideal_gas"],
    "c": ["ideal_gas"],
    "dvdt": ["pressure_force", "monaghan_viscosity", "self_gravity", "damping"],
    "phi": ["self_gravity"],
    "dedt": ["pressure_force", "monaghan_viscosity"],
    "mu_max": ["monaghan_viscosity"],
    "h": ["adaptive_h", "density_h_solve"],
}


def effect_class(name):
    """The class registered under ``name`` (imports its module)."""
    try:
        target = EFFECTS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown effect {name!r}; known effects: {', '.join(sorted(EFFECTS))}") from None
    module, cls = target.split(":")
    return getattr(importlib.import_module(module), cls)


def make_effect(name, **params):
    """Instantiate the effect ``name`` with validated parameters."""
    return effect_class(name)(**params)


__all__ = ["EFFECTS", "PROVIDERS", "FIELDS", "Context", "Effect", "Param", "effect_class", "make_effect"]

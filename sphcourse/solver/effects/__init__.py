"""Registry of physical effects.

Effects are looked up by name; each module is imported only when a scene
declares its effect, so a scene that does not ask for a piece of physics never
even loads its code. :func:`providers` (which effects write each field, for the
suggestions in error messages) is derived from the classes' own declarations,
and imports them only when it is first asked.
"""
from __future__ import annotations

import importlib
from functools import lru_cache
from types import MappingProxyType

from sphcourse.solver.effects.base import FIELDS, Context, Effect, Param, did_you_mean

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
    "fixed_walls": "sphcourse.solver.effects.boundary:FixedWalls",
    "artificial_conductivity": "sphcourse.solver.effects.conductivity:ArtificialConductivity",
    "velocity_gradients": "sphcourse.solver.effects.velocity_gradients:VelocityGradients",
}


#: (first, second) -> "module:function": one pair loop that the engine runs in place of two
#: effects a scene declares one directly after the other (``Scene(fuse_pair_loops=False)``
#: switches it off). The function, ``f(first, second, state, nbrs, ctx)``, must do what the
#: two effects' ``compute`` do in turn, to round-off (``tests/test_fused.py`` checks every entry).
FUSIONS = {
    ("pressure_force", "monaghan_viscosity"): "sphcourse.solver.effects.fused:pressure_then_viscosity",
}


def fusion_for(first: Effect, second: Effect):
    """The fused compute of :data:`FUSIONS` for the effects ``first`` then ``second``, or None.

    Only the registered classes themselves fuse (a subclass may compute something else), and
    only effects whose ``fusable`` attribute (True where absent) allows it.

    Returns
    -------
    callable or None
        ``f(first, second, state, nbrs, ctx)``.
    """
    target = FUSIONS.get((first.name, second.name))
    if target is None or type(first) is not effect_class(first.name) \
            or type(second) is not effect_class(second.name):
        return None
    if not (getattr(first, "fusable", True) and getattr(second, "fusable", True)):
        return None                     # (parameters the fused loop does not compute: a switch)
    module, func = target.split(":")
    return getattr(importlib.import_module(module), func)


def effect_class(name: str) -> type[Effect]:
    """The class registered under ``name`` (imports its module).

    Parameters
    ----------
    name : str
        A key of :data:`EFFECTS`.

    Returns
    -------
    type
        The :class:`Effect` subclass.
    """
    try:
        target = EFFECTS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown effect {name!r}; known effects: {', '.join(sorted(EFFECTS))}"
                         f"{did_you_mean(name, EFFECTS)}") from None
    module, cls = target.split(":")
    return getattr(importlib.import_module(module), cls)


def make_effect(name: str, **params) -> Effect:
    """Instantiate the effect ``name`` with validated parameters.

    Parameters
    ----------
    name : str
        A key of :data:`EFFECTS`.
    **params
        The effect's parameters (checked against its ``PARAMS``).

    Returns
    -------
    Effect
    """
    return effect_class(name)(**params)


@lru_cache(maxsize=4)
def _providers_of(registry):
    table = {}
    for name, _ in registry:
        cls = effect_class(name)
        for f in cls.provides + cls.accumulates:
            if name not in table.setdefault(f, ()):
                table[f] += (name,)
    return MappingProxyType(table)


def providers() -> MappingProxyType:
    """Which registered effects write each field: provide it or add into it.

    Derived from the ``provides`` and ``accumulates`` declarations of the classes in
    :data:`EFFECTS` (in registry order), so it cannot disagree with them. The first
    call imports every registered effect; the engine asks only when it explains a
    refused scene, so a scene that runs still loads only the effects it declares.

    Returns
    -------
    mapping of str to tuple of str
        Field name -> names of the effects that write it (read-only).
    """
    return _providers_of(tuple(EFFECTS.items()))


#: the public names of :mod:`sphcourse.solver.effects.student` (students' functions as effects),
#: exported here and imported on first use, like the registered effects
_STUDENT_NAMES = ("StudentEffect", "StudentEffectError", "student_effect", "replace_effects")


def __getattr__(name):
    # ``PROVIDERS``, the hand-kept table this replaces, still works: derived on first use
    if name == "PROVIDERS":
        return providers()
    if name in _STUDENT_NAMES:
        from sphcourse.solver.effects import student

        return getattr(student, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["EFFECTS", "FIELDS", "FUSIONS", "Context", "Effect", "Param", "effect_class", "fusion_for",
           "make_effect", "providers",
           *_STUDENT_NAMES]

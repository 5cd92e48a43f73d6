"""Scenes: plain declarations of particles, effects, integrator, time control and outputs.

A scene family is one module; each scene in it is a factory whose keyword parameters
and defaults are the scene's settings (``--set name=value`` on the command line):

:mod:`sphcourse.scenes.shock_tubes`
    Project 1: the manual's Table 1 (``sod-lab``, ``sod-lab-inviscid``) and Sod's
    classic states of Eqn. (1) (``sod``), all built by :func:`shock_tube`.
:mod:`sphcourse.scenes.sound_wave`
    A smooth flow with an exact solution: a small Gaussian sound pulse splitting into
    two (``sound-wave``), the case where SPH converges at its kernel's order.
:mod:`sphcourse.scenes.planets`
    Project 2: relaxing a Planet file, an isolated planet, two planets colliding.
:mod:`sphcourse.scenes.initial_conditions`
    Particle placements the scenes and the tests start from (polytrope planets,
    lattices, a Plummer sphere).

This package sits above :mod:`sphcourse.solver`, :mod:`sphcourse.exact` and
:mod:`sphcourse.io` and may import them; it imports nothing of :mod:`sphcourse.course`.
The registry :data:`SCENES` below names every built-in scene.
"""
from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import TYPE_CHECKING, NamedTuple

from sphcourse.solver.errors import SceneError, did_you_mean

if TYPE_CHECKING:
    from sphcourse.solver.engine import Scene

#: what the package offers at its top, by the scene module that defines it; imported on first
#: use (PEP 562), so listing the scenes loads neither numpy nor a scene module
_EXPORTS = {
    "planets": ("collision_scene", "data_file", "mutual_escape_speed", "planet_collision",
                "planet_collision_24h", "planet_evolve", "planet_relax", "planet_scene", "shipped_planets"),
    "shock_tubes": ("SOD_LEFT", "SOD_RIGHT", "TABLE1_LEFT", "TABLE1_RIGHT", "shock_tube", "sod", "sod_lab",
                    "sod_lab_inviscid"),
    "sound_wave": ("sound_wave",),
}
#: re-exported from the solver, also imported on first use
_SOLVER = {"MemoryGuardError": "sphcourse.solver.resources"}
_HOME = {name: module for module, names in _EXPORTS.items() for name in names}

__all__ = ["SCENES", "SceneEntry", "get_scene", "make_scene", "MemoryGuardError", *_HOME]


def __getattr__(name):
    if name in _HOME or name in _SOLVER:
        home = f"sphcourse.scenes.{_HOME[name]}" if name in _HOME else _SOLVER[name]
        value = getattr(importlib.import_module(home), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'sphcourse.scenes' has no attribute {name!r}")


def __dir__():
    return sorted({*globals(), *_HOME, *_SOLVER})


class SceneEntry(NamedTuple):
    """One registered scene: where its factory is and the one-line description ``list`` prints.

    ``module`` is a module of this package (``"shock_tubes"``) and ``function`` the
    factory's name in it; the module is imported when the factory is first asked for.
    The factory's keyword parameters and their defaults are the scene's settings.
    """

    module: str
    function: str
    description: str

    @property
    def factory(self) -> Callable[..., Scene]:
        """The factory function (its module imported on first use)."""
        return getattr(importlib.import_module(f"sphcourse.scenes.{self.module}"), self.function)

    def parameters(self) -> dict[str, object]:
        """Parameter name -> default value, in the factory's order (read from its signature)."""
        import inspect

        return {k: p.default for k, p in inspect.signature(self.factory).parameters.items()}


#: scene name -> factory and one-line description (``python -m sphcourse list``)
SCENES = {
    "sod-lab": SceneEntry(
        "shock_tubes", "sod_lab", "Sod shock tube exactly as the manual's Table 1, viscosity on"),
    "sod-lab-inviscid": SceneEntry(
        "shock_tubes", "sod_lab_inviscid", "Table 1 set-up with Pi = 0 (no artificial viscosity)"),
    "sod": SceneEntry(
        "shock_tubes", "sod", "classic Sod states of Eqn. (1): rho_R = 0.125, p_R = 0.1"),
    "sound-wave": SceneEntry(
        "sound_wave", "sound_wave",
        "a small Gaussian sound pulse splitting in two: smooth flow, exact linear solution"),
    "planet-relax": SceneEntry(
        "planets", "planet_relax", "relax a shipped (or given) Planet file with damping and self-gravity"),
    "planet-evolve": SceneEntry(
        "planets", "planet_evolve", "a Planet file evolved without damping (it oscillates unless relaxed)"),
    "planet-collision": SceneEntry(
        "planets", "planet_collision",
        "a target and an impactor (Planet files or a generated polytrope; default: two copies of the "
        "relaxed Planet1035) colliding at a multiple of the escape speed"),
    "collision": SceneEntry(
        "planets", "planet_collision", "the same as planet-collision (the lab's name for it)"),
    "collision-24h": SceneEntry(
        "planets", "planet_collision_24h",
        "the manual's Fig. 8: a glancing impact of two spinning planets run to 24 h (tree gravity), "
        "its state kept for the outcome against time"),
}


def get_scene(name: str) -> SceneEntry:
    """The registry entry of scene ``name``; a SceneError listing the known scenes if there is none.

    The message ends with the closest known name (``did you mean 'sod-lab'?``, difflib).
    """
    try:
        return SCENES[name]
    except (KeyError, TypeError):
        raise SceneError(f"unknown scene {name!r}; known scenes: {', '.join(sorted(SCENES))}"
                         f"{did_you_mean(name, sorted(SCENES))}") from None


def _unknown_parameter(name: str, key: object, params: dict[str, object]) -> SceneError:
    """The SceneError for a parameter ``key`` scene ``name`` does not have, with the closest one."""
    return SceneError(f"scene {name!r} has no parameter {key!r}; known parameters: {', '.join(params)}"
                      f"{did_you_mean(key, params)}")


def _parse_value(name: str, text: str, default: object) -> object:
    """Parse ``text`` for parameter ``name`` following the type of its default."""
    low = text.strip().lower()
    if isinstance(default, bool):
        if low in ("true", "1", "yes", "on"):
            return True
        if low in ("false", "0", "no", "off"):
            return False
        raise SceneError(f"parameter {name!r} expects true or false, got {text!r}")
    if default is None:          # optional numbers (t_end, cfl)
        if low in ("none", ""):
            return None
        try:
            return float(text)
        except ValueError:
            raise SceneError(f"parameter {name!r} expects a number or none, got {text!r}") from None
    if isinstance(default, int):
        try:
            return int(text)
        except ValueError:
            raise SceneError(f"parameter {name!r} expects an integer, got {text!r}") from None
    if isinstance(default, float):
        try:
            return float(text)
        except ValueError:
            raise SceneError(f"parameter {name!r} expects a number, got {text!r}") from None
    return text


def make_scene(name: str, settings: dict[str, str] | None = None, *, force: bool = False,
               **overrides: object) -> Scene:
    """Build scene ``name``; ``settings`` maps parameter names to strings (from ``--set``).

    Each string is parsed following the type of the parameter's default;
    ``overrides`` are passed on as they are and win over ``settings``. Unknown
    parameter names are refused with the list of known ones and the closest
    (a SceneError: ``did you mean 'alpha'?``).

    Every scene estimates the memory its particles will need before it allocates them
    (:mod:`sphcourse.solver.resources`) and refuses a scene that does not fit in the
    available memory with a :class:`~sphcourse.solver.resources.MemoryGuardError`
    naming both numbers; ``force=True`` (the command line's ``--force``) builds it anyway.
    """
    entry = get_scene(name)
    params = entry.parameters()
    kwargs = {}
    for key, text in (settings or {}).items():
        if key not in params:
            raise _unknown_parameter(name, key, params)
        kwargs[key] = _parse_value(key, text, params[key])
    for key, value in overrides.items():
        if key not in params:
            raise _unknown_parameter(name, key, params)
        kwargs[key] = value
    from sphcourse.solver.resources import forced

    with forced(force):
        return entry.factory(**kwargs)

"""Checks of scene parameters shared by the scene families."""
from __future__ import annotations

import numpy as np

from sphcourse.solver.errors import SceneError
from sphcourse.solver.errors import did_you_mean as _did_you_mean  # noqa: F401 (used by the scenes)


def _number(name, value):
    """``value`` as a finite float, or a SceneError naming the parameter."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise SceneError(f"{name} must be a number, got {value!r}")
    if not np.isfinite(value):
        raise SceneError(f"{name} must be finite, got {value!r}")
    return float(value)


def _in_units(name, value, unit=None, *, strict=True):
    """``value`` (a number in units of ``unit``) checked finite and > 0 (``strict``) or >= 0.

    The SceneError echoes the value in the unit the user gave it in
    (``tau must be positive and finite, got -0.5 t_dyn``), not in the seconds it
    becomes; ``unit=None``: a pure number.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise SceneError(f"{name} must be a number, got {value!r}")
    if not (np.isfinite(value) and (value > 0 if strict else value >= 0)):
        bound = "positive and finite" if strict else "a number >= 0"
        raise SceneError(f"{name} must be {bound}, got {float(value)!r}" + (f" {unit}" if unit else ""))
    return float(value)

"""Checks of scene parameters shared by the scene families."""
from __future__ import annotations

import numpy as np

from sphcourse.solver.engine import SceneError


def _number(name, value):
    """``value`` as a finite float, or a SceneError naming the parameter."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise SceneError(f"{name} must be a number, got {value!r}")
    if not np.isfinite(value):
        raise SceneError(f"{name} must be finite, got {value!r}")
    return float(value)

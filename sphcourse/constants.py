"""Physical constants and units used across the library, each defined once.

Everything in :mod:`sphcourse` is in SI units (m, kg, s); this module imports nothing
from the rest of the package, so every layer may use it.
"""
from __future__ import annotations

from typing import Final

__all__ = ["G", "G_CGS", "DAY", "JUPITER_MASS", "JUPITER_RADIUS"]

#: Newton's gravitational constant as the lab manual uses it (m^3 kg^-1 s^-2)
G: Final[float] = 6.674e-11
#: the same in cgs units (cm^3 g^-1 s^-2), for SWIFT's parameter files
G_CGS: Final[float] = 6.674e-8
#: one day in seconds (rotation periods, the 24-hour collision)
DAY: Final[float] = 86400.0
#: Jupiter's mass (kg) and equatorial radius (m), the manual's Figure 5 values
JUPITER_MASS: Final[float] = 1.90e27
JUPITER_RADIUS: Final[float] = 7.1492e7

"""Rotational angular momentum of a uniform sphere (manual Eqn. 13) and the manual's Figure 5."""
from __future__ import annotations

import numpy as np

from sphcourse.constants import DAY

__all__ = ["FIGURE5", "rotational_angular_momentum", "figure5_table"]


#: The manual's Figure 5 as printed: body, radius (km), rotation period (days),
#: mass (kg) and the rotational angular momentum L (kg m^2/s) it quotes.
FIGURE5 = (
    ("Sun", 695000.0, 24.6, 1.99e30, 1.1e42),
    ("Earth", 6378.0, 0.99, 5.97e24, 7.1e33),
    ("Jupiter", 71492.0, 0.41, 1.90e27, 6.9e38),
)


def rotational_angular_momentum(m: float, r: float, T: float) -> float:
    r"""Angular momentum of a uniform sphere spinning with period T (manual Eqn. 13).

    .. math:: L = I\omega = \frac25 m r^2 \cdot \frac{2\pi}{T} = \frac{4\pi m r^2}{5T}

    Parameters
    ----------
    m : float
        Mass (kg).
    r : float
        Radius (m).
    T : float
        Rotation period (s).

    Returns
    -------
    float
        L in kg m² s⁻¹.
    """
    if not (m > 0 and r > 0 and T > 0):
        raise ValueError(f"m, r and T must be positive, got m={m!r}, r={r!r}, T={T!r}")
    return 4.0 * np.pi * m * r * r / (5.0 * T)


def figure5_table() -> list[dict[str, str | float]]:
    """The manual's Figure 5 recomputed with Eqn. 13: a list of dicts per body.

    Keys: ``body``, ``radius_km``, ``period_days``, ``mass_kg``, ``L`` (Eqn. 13,
    kg m² s⁻¹), ``L_manual`` (the printed value) and ``ratio`` = L / L_manual.
    """
    rows = []
    for body, r_km, T_d, m, L_printed in FIGURE5:
        L = rotational_angular_momentum(m, r_km * 1e3, T_d * DAY)
        rows.append({"body": body, "radius_km": r_km, "period_days": T_d, "mass_kg": m, "L": L,
                     "L_manual": L_printed, "ratio": L / L_printed})
    return rows

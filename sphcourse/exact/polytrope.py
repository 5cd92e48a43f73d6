r"""The hydrostatic n = 1 polytrope: the course's model of a gas giant (Project 2).

The instructor's Planet files are not public, so the course makes its own planets
from a polytrope :math:`P = K\rho^2`, whose Lane–Emden solution is analytic,

.. math::

    \rho(r) = \rho_c \frac{\sin\xi}{\xi}, \quad \xi = \frac{\pi r}{R}, \qquad
    \rho_c = \frac{\pi M}{4R^3}, \qquad K = \frac{2GR^2}{\pi},

with mass :math:`M(<r) = 4\pi\rho_c (R/\pi)^3(\sin\xi - \xi\cos\xi)`. With Jupiter's
mass and radius (the manual's Figure 5 values) it is a fair model of a gas giant.

An ideal gas with :math:`\gamma = 2` has :math:`P = (\gamma-1)\rho e = K\rho^2` when
:math:`e = K\rho`, and keeps that relation under adiabatic evolution, so the planet
runs with the solver's ``ideal_gas`` effect.
"""
from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from sphcourse.constants import JUPITER_MASS, JUPITER_RADIUS, G

__all__ = ["polytrope_n1"]


def polytrope_n1(r: npt.ArrayLike, M: float = JUPITER_MASS, R: float = JUPITER_RADIUS,
                 G: float = G) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    r"""The :math:`n = 1` polytrope: density, pressure and enclosed mass at radii ``r``.

    Parameters
    ----------
    r : array_like
        Radii (m).
    M, R : float
        Total mass (kg) and radius (m) of the polytrope (default: Jupiter's).
    G : float
        Newton's constant (SI by default; 1.0 for code units).

    Returns
    -------
    rho, P, M_enclosed : ndarray
        Zero density and pressure beyond R; ``M_enclosed`` = M there.
    K : float
        The polytropic constant of :math:`P = K\rho^2`, :math:`K = 2GR^2/\pi`.
    """
    r = np.asarray(r, dtype=np.float64)
    rho_c = math.pi * M / (4.0 * R**3)
    K = 2.0 * G * R**2 / math.pi
    xi = np.pi * np.minimum(r, R) / R
    with np.errstate(invalid="ignore", divide="ignore"):
        sinc = np.where(xi > 1e-8, np.sin(xi) / np.where(xi > 1e-8, xi, 1.0), 1.0 - xi**2 / 6)
    rho = np.where(r < R, rho_c * sinc, 0.0)
    menc = 4.0 * math.pi * rho_c * (R / math.pi) ** 3 * (np.sin(xi) - xi * np.cos(xi))
    return rho, K * rho**2, np.where(r < R, menc, M), K


def _radius_of_mass_fraction(f, M, R):
    """Radius enclosing the mass fraction(s) ``f`` of the polytrope (interpolated on a fine grid)."""
    r = np.linspace(0.0, R, 20001)
    _, _, menc, _ = polytrope_n1(r, M, R)
    return np.interp(f, menc / M, r)

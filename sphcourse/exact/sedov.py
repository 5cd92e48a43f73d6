r"""The Sedov–Taylor blast wave: the self-similar solution of a point explosion.

An energy :math:`E` released at :math:`t = 0` at the centre of a cold gas of uniform
density :math:`\rho_0` (ideal gas, adiabatic index :math:`\gamma`) drives a spherical
shock whose only length scale is :math:`(E t^2/\rho_0)^{1/5}`, so its radius is

.. math::

    R(t) = \xi_0 \left(\frac{E t^2}{\rho_0}\right)^{1/5}, \qquad
    \dot R = \frac25\,\frac{R}{t},

and every profile is a function of :math:`\xi = r/R(t)` only (Sedov 1959; Taylor 1950;
Landau & Lifshitz, *Fluid Mechanics*, §106). With

.. math::

    v = \dot R\,\varphi(\xi), \qquad \rho = \rho_0\,\psi(\xi), \qquad
    p = \rho_0 \dot R^2\,\pi(\xi),

the spherical Euler equations become three ordinary differential equations,

.. math::

    (\varphi - \xi)\,\psi' + \psi\,\varphi' &= -\frac{2\psi\varphi}{\xi},\\
    (\varphi - \xi)\,\varphi' + \frac{\pi'}{\psi} &= -\lambda\,\varphi,\\
    (\varphi - \xi)\left(\pi' - \gamma\frac{\pi}{\psi}\psi'\right) &= -2\lambda\,\pi,

with :math:`\lambda = R\ddot R/\dot R^2 = -3/2`, integrated inwards from the strong-shock
(Rankine–Hugoniot) values at :math:`\xi = 1`,

.. math::

    \psi(1) = \frac{\gamma+1}{\gamma-1}, \qquad
    \varphi(1) = \pi(1) = \frac{2}{\gamma+1}.

Energy conservation fixes :math:`\xi_0`: the energy inside the shock,
:math:`\int_0^R (\tfrac12\rho v^2 + p/(\gamma-1))\,4\pi r^2\,\mathrm dr`, equals
:math:`E` at all times, so

.. math::

    \xi_0 = \left[\frac{16\pi}{25}\int_0^1
        \left(\frac{\psi\varphi^2}{2} + \frac{\pi}{\gamma-1}\right)\xi^2\,\mathrm d\xi
        \right]^{-1/5}.

:func:`sedov_profiles` integrates the ODEs (scipy's adaptive Runge–Kutta);
:func:`sedov_closed_form` evaluates Sedov's closed parametric solution instead
(the form of Kamm & Timmes 2007, LA-UR-07-2849), an independent check of the same
numbers. The course's SPH run of this problem is :func:`sphcourse.course.hard_cases.sedov_blast`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["SedovProfiles", "sedov_profiles", "sedov_xi0", "shock_radius", "sedov_solution",
           "sedov_closed_form"]

#: R R'' / R'^2 for R ~ t^(2/5)
_LAMBDA = -1.5


def _check_gamma(gamma):
    if isinstance(gamma, bool) or not isinstance(gamma, (int, float, np.floating, np.integer)):
        raise ValueError(f"gamma must be a number, got {gamma!r}")
    gamma = float(gamma)
    if not (1.0 < gamma < 7.0):
        raise ValueError(f"gamma must lie in (1, 7) for the standard Sedov solution, got {gamma!r}")
    return gamma


@dataclass(frozen=True)
class SedovProfiles:
    r"""The dimensionless Sedov–Taylor solution for one gamma.

    Attributes
    ----------
    gamma : float
    xi0 : float
        The constant of :math:`R = \xi_0 (E t^2/\rho_0)^{1/5}`.
    xi : ndarray
        :math:`\xi = r/R` from the centre (0) to the shock (1), increasing.
    density, velocity, pressure : ndarray
        :math:`\psi = \rho/\rho_0`, :math:`\varphi = v/\dot R`,
        :math:`\pi = p/(\rho_0\dot R^2)` on ``xi``.
    energy_integral : float
        :math:`\int_0^1 (\psi\varphi^2/2 + \pi/(\gamma-1))\,\xi^2\,d\xi`.
    """

    gamma: float
    xi0: float
    xi: np.ndarray
    density: np.ndarray
    velocity: np.ndarray
    pressure: np.ndarray
    energy_integral: float


def _rhs(xi, y, gamma):
    psi, phi, pi_ = y
    a = phi - xi
    # the linear system A y' = b of the three similarity equations
    A = np.array([[a, psi, 0.0],
                  [0.0, a, 1.0 / psi],
                  [-gamma * pi_ * a / psi, 0.0, a]])
    b = np.array([-2.0 * psi * phi / xi, -_LAMBDA * phi, -2.0 * _LAMBDA * pi_])
    return np.linalg.solve(A, b)


@lru_cache(maxsize=16)
def _profiles(gamma, xi_min, rtol):
    from scipy.integrate import solve_ivp

    y1 = [(gamma + 1.0) / (gamma - 1.0), 2.0 / (gamma + 1.0), 2.0 / (gamma + 1.0)]
    # psi falls off like a high power of xi near the centre: integrate in log xi
    sol = solve_ivp(lambda s, y: _rhs(math.exp(s), y, gamma) * math.exp(s), (0.0, math.log(xi_min)),
                    y1, method="DOP853", rtol=rtol, atol=1e-14, dense_output=True)
    if not sol.success:                                   # pragma: no cover - defensive
        raise RuntimeError(f"Sedov ODE integration failed: {sol.message}")
    s = np.linspace(math.log(xi_min), 0.0, 4001)
    psi, phi, pi_ = sol.sol(s)
    psi = np.maximum(psi, 0.0)                      # ~1e-50 near the centre, never negative
    xi = np.exp(s)
    xi[-1] = 1.0
    # energy integral in log xi (integrand * xi d s), plus the centre's sliver (p ~ const there)
    integrand = (0.5 * psi * phi**2 + pi_ / (gamma - 1.0)) * xi**3
    from scipy.integrate import simpson

    inner = pi_[0] / (gamma - 1.0) * xi_min**3 / 3.0
    J = float(simpson(integrand, x=s)) + inner
    xi0 = (16.0 * math.pi / 25.0 * J) ** -0.2
    for arr in (xi, psi, phi, pi_):
        arr.setflags(write=False)
    return SedovProfiles(gamma=gamma, xi0=xi0, xi=xi, density=psi, velocity=phi, pressure=pi_,
                         energy_integral=J)


def sedov_profiles(gamma: float = 5.0 / 3.0, xi_min: float = 1e-4, rtol: float = 1e-10) -> SedovProfiles:
    r"""Integrate the Sedov–Taylor similarity equations for ``gamma``.

    Parameters
    ----------
    gamma : float
        Adiabatic index, 1 < gamma < 7.
    xi_min : float
        The integration stops at :math:`\xi = ` ``xi_min`` (the centre is a singular point of
        the equations; the energy left inside is added analytically).
    rtol : float
        Relative tolerance of the Runge–Kutta integration.

    Returns
    -------
    SedovProfiles
        The dimensionless profiles and :math:`\xi_0` (cached per argument set).
    """
    return _profiles(_check_gamma(gamma), float(xi_min), float(rtol))


def sedov_xi0(gamma: float = 5.0 / 3.0) -> float:
    r"""The constant :math:`\xi_0(\gamma)` of :math:`R = \xi_0 (E t^2/\rho_0)^{1/5}`.

    Computed from the energy integral of the similarity solution (:func:`sedov_profiles`).

    About 1.033 for :math:`\gamma = 1.4` and 1.152 for :math:`\gamma = 5/3`.
    """
    return sedov_profiles(gamma).xi0


def shock_radius(t: ArrayLike, E: float = 1.0, rho0: float = 1.0, gamma: float = 5.0 / 3.0) -> np.ndarray:
    r"""Sedov–Taylor shock radius :math:`R(t) = \xi_0 (E t^2/\rho_0)^{1/5}`.

    Parameters
    ----------
    t : float or array_like
        Time(s) since the explosion (>= 0).
    E, rho0 : float
        Energy released and ambient density (consistent units, e.g. SI).
    gamma : float
    """
    t = np.asarray(t, dtype=np.float64)
    if np.any(t < 0) or not (E > 0 and rho0 > 0):
        raise ValueError("need t >= 0, E > 0 and rho0 > 0")
    return sedov_xi0(gamma) * (E * t**2 / rho0) ** 0.2


def sedov_solution(r: ArrayLike, t: float, E: float = 1.0, rho0: float = 1.0,
                   gamma: float = 5.0 / 3.0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Density, radial velocity, pressure and internal energy of the blast at radii ``r``, time ``t``.

    Outside the shock the gas is at rest with density ``rho0`` and zero pressure.

    Returns
    -------
    rho, v, p, e : ndarray
        Same shape as ``r``; ``e = p / ((gamma - 1) rho)`` (0 where p = 0).
    """
    prof = sedov_profiles(gamma)
    r = np.asarray(r, dtype=np.float64)
    if not t > 0:
        raise ValueError(f"t must be > 0, got {t!r}")
    R = float(shock_radius(t, E, rho0, gamma))
    Rdot = 0.4 * R / t
    xi = r / R
    inside = xi <= 1.0
    xq = np.clip(xi, prof.xi[0], 1.0)
    rho = np.where(inside, rho0 * np.interp(xq, prof.xi, prof.density), rho0)
    rho = np.where(xi < prof.xi[0], 0.0, rho)
    v = np.where(inside, Rdot * np.interp(xq, prof.xi, prof.velocity), 0.0)
    p = np.where(inside, rho0 * Rdot**2 * np.interp(xq, prof.xi, prof.pressure), 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        e = np.where(rho > 0, p / ((gamma - 1.0) * np.where(rho > 0, rho, 1.0)), 0.0)
    return rho, v, p, e


def sedov_closed_form(gamma: float = 5.0 / 3.0, n: int = 20001) -> dict[str, float | np.ndarray]:
    r"""Sedov's closed-form (parametric) solution, spherical, uniform medium.

    An independent evaluation of the same problem: with the parameter
    :math:`V` running from :math:`2/(5\gamma)` (centre) to :math:`4/(5(\gamma+1))`
    (shock), Sedov's solution gives :math:`\xi(V)` and the profiles as products of
    powers of four linear functions of :math:`V` (as written by Kamm & Timmes 2007, the
    "standard" case :math:`\gamma < 7`, :math:`j = 3`, :math:`w = 0`). Then
    :math:`\xi_0` follows from the energy integral evaluated with the trapezoid rule
    over the shells.

    Returns
    -------
    dict
        ``xi0``, ``xi``, ``density``, ``velocity``, ``pressure`` in the scalings of
        :class:`SedovProfiles` (velocity in units of :math:`\dot R`, pressure of
        :math:`\rho_0\dot R^2`).
    """
    g = _check_gamma(gamma)
    if abs(g - 2.0) < 1e-6:
        raise ValueError("Sedov's closed form is singular at gamma = 2 (a special case); "
                         "use sedov_profiles")
    j = 3.0
    # the exponents of the four factors (uniform medium, spherical)
    a0 = 2.0 / (j + 2.0)
    a2 = (1.0 - g) / (2.0 * (g - 1.0) + j)
    a3 = j / (2.0 * (g - 1.0) + j)
    a5 = 2.0 / (g - 2.0)
    a1 = ((j + 2.0) * g / (2.0 + j * (g - 1.0))) * (2.0 * j * (2.0 - g) / (g * (j + 2.0) ** 2) - a2)
    a4 = a1 * (j + 2.0) / (2.0 - g)
    # V from the centre to the shock, refined towards the centre where xi(V) is steep
    v_lo, v_hi = 2.0 / ((j + 2.0) * g), 4.0 / ((j + 2.0) * (g + 1.0))
    u = np.linspace(0.0, 1.0, n)[1:]
    V = v_lo + (v_hi - v_lo) * u**4
    c = (j + 2.0) * (g + 1.0)
    x1 = c / 4.0 * V                                    # the four linear functions of V
    x2 = (g + 1.0) / (g - 1.0) * ((j + 2.0) * g / 2.0 * V - 1.0)
    d = c - 2.0 * (2.0 + j * (g - 1.0))
    x3 = (j + 2.0) * (g + 1.0) / d * (1.0 - (2.0 + j * (g - 1.0)) / 2.0 * V)
    x4 = (g + 1.0) / (g - 1.0) * (1.0 - (j + 2.0) / 2.0 * V)
    with np.errstate(divide="ignore", invalid="ignore"):
        lx1, lx2, lx3, lx4 = (np.log(np.abs(q)) for q in (x1, x2, x3, x4))
    xi = np.exp(-a0 * lx1 - a2 * lx2 - a1 * lx3)
    psi = (g + 1.0) / (g - 1.0) * np.exp(a3 * lx2 + a5 * lx4 + a4 * lx3)
    phi = 2.0 / (g + 1.0) * x1 * xi                      # v / Rdot
    pi_ = 2.0 / (g + 1.0) * np.exp(j * a0 * lx1 + (a5 + 1.0) * lx4 + (a4 - 2.0 * a1) * lx3)
    # prepend the centre (xi = 0: rho = v = 0, p finite)
    xi = np.concatenate([[0.0], xi])
    psi = np.concatenate([[0.0], psi])
    phi = np.concatenate([[0.0], phi])
    pi_ = np.concatenate([[pi_[0]], pi_])
    dens = 0.5 * psi * phi**2 + pi_ / (g - 1.0)
    shells = np.diff(xi**3) / 3.0                        # int xi^2 dxi over each shell
    J = float(np.sum(0.5 * (dens[1:] + dens[:-1]) * shells))
    xi0 = (16.0 * math.pi / 25.0 * J) ** -0.2
    return {"xi0": xi0, "xi": xi, "density": psi, "velocity": phi, "pressure": pi_,
            "energy_integral": J}

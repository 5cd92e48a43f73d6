r"""A small-amplitude sound wave in a uniform ideal gas: the exact linear solution.

The smooth-flow reference of the course: a Gaussian density and pressure pulse,
initially at rest in a uniform gas :math:`(\rho_0, u = 0, p_0)`, that splits into two
half-height pulses running apart at the sound speed. Unlike the shock tube's, the
solution has no discontinuity, so an SPH run can converge to it at the order of its
kernel approximation.

The linearised Euler equations
------------------------------
Write :math:`\rho = \rho_0 + \delta\rho`, :math:`p = p_0 + \delta p`, :math:`u` small.
Keeping only the terms of first order in the perturbation, mass and momentum
conservation and the isentropic gas law (Eqn. 8 at constant entropy) become

.. math::

    \partial_t \delta\rho + \rho_0\, \partial_x u = 0, \qquad
    \rho_0\, \partial_t u + \partial_x \delta p = 0, \qquad
    \delta p = c^2 \delta\rho, \quad c^2 = \gamma p_0 / \rho_0,

whose solution is d'Alembert's: any profile splits into a right- and a left-running
wave. For the initial condition
:math:`\delta\rho(x, 0) = A \rho_0 f(x - x_0)`, :math:`u(x, 0) = 0`, with the pulse shape
:math:`f(\xi) = \exp(-\xi^2 / 2w^2)`,

.. math::

    \delta\rho = \tfrac{1}{2} A \rho_0 \,[f(\xi_+) + f(\xi_-)], \qquad
    u = \tfrac{1}{2} A c\, [f(\xi_+) - f(\xi_-)], \qquad
    \xi_\pm = x - x_0 \mp c t,

with :math:`\delta p = c^2 \delta\rho` and the internal energy from the first law at
constant entropy, :math:`de = (p/\rho^2)\, d\rho`, so
:math:`\delta e = (p_0/\rho_0^2)\, \delta\rho`. ``c`` is the *adiabatic* sound speed
:math:`\sqrt{\gamma p_0/\rho_0}`: an SPH run that evolves ``e`` by the energy equation
(Eqn. 2) carries its waves at this speed whichever sound-speed form its EOS uses
for the time step (Eqn. 9 is the isothermal one).

The neglected term
------------------
The linear solution drops every term of second order in :math:`A`. One of them
grows with time: in each running pulse a point of density perturbation
:math:`\delta\rho` moves at :math:`c + \frac{\gamma + 1}{2} u` rather than :math:`c`
(a simple wave steepens). To first order in that shift the exact density is the
linear one plus

.. math::

    \delta\rho_2 = -\tfrac{\gamma + 1}{8} A^2 \rho_0\, c\, t\,
                   [(f f')(\xi_+) - (f f')(\xi_-)],

(:func:`neglected_term`), of relative size
:math:`\max|\delta\rho_2| / (A\rho_0) = \frac{\gamma + 1}{8} A\, \frac{c t}{w}\, e^{-1/2} \sqrt{2}/2`:
the linear solution's error relative to the amplitude grows like :math:`A\, c t / w`.
A convergence study must choose :math:`A` so that this stays well below the SPH error
it measures (:mod:`sphcourse.course.smooth_study` measures both: in SPH runs at two
amplitudes the whole neglected part is about 1.5 times this term's). The solution also
neglects the terms of order :math:`A^2` that do not grow with time (of relative size
about :math:`A`, e.g. the difference between :math:`c\,\delta\rho/\rho_0` and the exact
simple-wave velocity); :func:`neglected_term` does not include them.

Public functions
----------------
sound_speed
    :math:`c = \sqrt{\gamma p_0/\rho_0}`.
pulse
    The pulse shape :math:`f` and its derivative.
sound_wave
    Density, velocity, pressure and internal energy of the linear solution at (x, t).
neglected_term
    The growing second-order density term :math:`\delta\rho_2` the linear solution omits.
nonlinear_l1
    Its mean absolute value over an interval, relative to the amplitude.

Imports: numpy only.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["SoundWaveSolution", "sound_speed", "pulse", "sound_wave", "neglected_term", "nonlinear_l1"]


class SoundWaveSolution(NamedTuple):
    """Fields of the linear sound-wave solution at the positions asked for.

    A named tuple with the fields of :class:`~sphcourse.exact.riemann.RiemannSolution`,
    so it unpacks as ``rho, u, p, e = solution`` and serves wherever a shock tube's
    exact solution does.

    Attributes
    ----------
    rho, u, p, e : numpy.ndarray
        Density, velocity, pressure and specific internal energy, shaped like ``x``.
    """

    rho: np.ndarray
    u: np.ndarray
    p: np.ndarray
    e: np.ndarray


def _positive(name: str, value: object) -> float:
    """``value`` as a finite float > 0, or a ValueError naming it."""
    if isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be a positive number, got {value!r}")
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive number, got {value!r}") from None
    if not (math.isfinite(out) and out > 0):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return out


def _gas(rho0: float, p0: float, gamma: float) -> tuple[float, float, float]:
    rho0, p0, gamma = _positive("rho0", rho0), _positive("p0", p0), _positive("gamma", gamma)
    if not gamma > 1:
        raise ValueError(f"gamma must be > 1 for an ideal gas, got {gamma!r}")
    return rho0, p0, gamma


def sound_speed(rho0: float = 1.0, p0: float = 1.0, gamma: float = 1.4) -> float:
    r"""The adiabatic sound speed :math:`c = \sqrt{\gamma p_0 / \rho_0}` of the uniform gas.

    Parameters
    ----------
    rho0, p0 : float
        Density and pressure of the gas at rest.
    gamma : float
        Adiabatic index (> 1).

    Returns
    -------
    float
        The speed at which small disturbances travel.
    """
    rho0, p0, gamma = _gas(rho0, p0, gamma)
    return math.sqrt(gamma * p0 / rho0)


def pulse(xi: ArrayLike, width: float) -> tuple[np.ndarray, np.ndarray]:
    r"""The pulse shape :math:`f(\xi) = e^{-\xi^2/2w^2}` and its derivative :math:`-\xi f / w^2`.

    Parameters
    ----------
    xi : array_like
        Distance from the pulse centre.
    width : float
        The Gaussian's standard deviation :math:`w`.

    Returns
    -------
    f, df : numpy.ndarray
    """
    w = _positive("width", width)
    xi = np.asarray(xi, dtype=float)
    f = np.exp(-0.5 * (xi / w) ** 2)
    return f, -xi / w**2 * f


def _arguments(x, t, x0):
    x = np.asarray(x, dtype=float)
    t = float(t)
    if not (math.isfinite(t) and t >= 0):
        raise ValueError(f"t must be a finite number >= 0, got {t!r}")
    return x, t, float(x0)


def sound_wave(x: ArrayLike, t: float, rho0: float = 1.0, p0: float = 1.0, gamma: float = 1.4,
               amplitude: float = 1e-3, width: float = 0.1, x0: float = 0.0) -> SoundWaveSolution:
    r"""The linear solution of a Gaussian pulse released at rest, at positions ``x`` and time ``t``.

    :math:`\delta\rho = \frac12 A\rho_0 [f(\xi_+) + f(\xi_-)]`,
    :math:`u = \frac12 A c [f(\xi_+) - f(\xi_-)]`, :math:`\delta p = c^2 \delta\rho`,
    :math:`\delta e = (p_0/\rho_0^2)\,\delta\rho`, with :math:`\xi_\pm = x - x_0 \mp c t`
    and :math:`c = \sqrt{\gamma p_0/\rho_0}` (see the module docstring for the
    linearised equations it solves). It is exact for the linearised equations and
    differs from the full Euler solution by terms of order :math:`A^2`
    (:func:`neglected_term`). Defined on the whole line: a finite tube's ends are not
    part of it.

    Parameters
    ----------
    x : array_like
        Positions.
    t : float
        Time since release (>= 0).
    rho0, p0, gamma : float
        The uniform gas at rest.
    amplitude : float
        :math:`A`, the initial peak density perturbation relative to :math:`\rho_0` (any
        sign; :math:`|A| < 1`).
    width : float
        :math:`w`, the standard deviation of the initial Gaussian.
    x0 : float
        Where the pulse starts.

    Returns
    -------
    SoundWaveSolution
        ``rho``, ``u``, ``p``, ``e`` arrays shaped like ``x``.
    """
    rho0, p0, gamma = _gas(rho0, p0, gamma)
    a = float(amplitude)
    if not (math.isfinite(a) and abs(a) < 1):
        raise ValueError(f"amplitude must be a number with |A| < 1, got {amplitude!r}")
    x, t, x0 = _arguments(x, t, x0)
    c = math.sqrt(gamma * p0 / rho0)
    f_right, _ = pulse(x - x0 - c * t, width)
    f_left, _ = pulse(x - x0 + c * t, width)
    drho = 0.5 * a * rho0 * (f_right + f_left)
    u = 0.5 * a * c * (f_right - f_left)
    e0 = p0 / ((gamma - 1.0) * rho0)
    return SoundWaveSolution(rho=rho0 + drho, u=u, p=p0 + c * c * drho, e=e0 + p0 / rho0**2 * drho)


def neglected_term(x: ArrayLike, t: float, rho0: float = 1.0, p0: float = 1.0, gamma: float = 1.4,
                   amplitude: float = 1e-3, width: float = 0.1, x0: float = 0.0) -> np.ndarray:
    r"""The growing second-order density term the linear solution omits (simple-wave steepening).

    .. math::

        \delta\rho_2 = -\tfrac{\gamma + 1}{8} A^2 \rho_0\, c\, t\,
                       [(f f')(\xi_+) - (f f')(\xi_-)],

    the first-order change of each running pulse when its points move at
    :math:`c + \frac{\gamma+1}{2} u` instead of :math:`c`. It estimates the linear
    solution's density error once the two pulses have separated (:math:`ct \gtrsim 2w`);
    it omits the second-order terms that do not grow with time. Same parameters as
    :func:`sound_wave`.

    Returns
    -------
    numpy.ndarray
        :math:`\delta\rho_2` at ``x`` (same units as :math:`\rho_0`), shaped like ``x``.
    """
    rho0, p0, gamma = _gas(rho0, p0, gamma)
    x, t, x0 = _arguments(x, t, x0)
    c = math.sqrt(gamma * p0 / rho0)
    f_r, df_r = pulse(x - x0 - c * t, width)
    f_l, df_l = pulse(x - x0 + c * t, width)
    return -(gamma + 1.0) / 8.0 * float(amplitude) ** 2 * rho0 * c * t * (f_r * df_r - f_l * df_l)


def nonlinear_l1(window: tuple[float, float], t: float, rho0: float = 1.0, p0: float = 1.0,
                 gamma: float = 1.4, amplitude: float = 1e-3, width: float = 0.1, x0: float = 0.0,
                 samples: int = 4001) -> float:
    r"""Mean of :math:`|\delta\rho_2|` over ``window``, relative to the amplitude :math:`A\rho_0`.

    The part of an :math:`L_1` error against :func:`sound_wave`, relative to the
    amplitude, that is the linear solution's own (:func:`neglected_term`): it grows
    like :math:`A\,ct/w`. Over :math:`|x| < 0.5` at :math:`t = 0.2` in the course's gas
    (:math:`\gamma = 1.4`, :math:`p_0 = \rho_0 = 1`, so :math:`c t = 0.237`; :math:`w = 0.1`)
    it is :math:`0.14 A`. SPH runs at two amplitudes measure about 1.5 times this
    (:func:`sphcourse.course.smooth_study.amplitude_check`): the terms that do not grow
    with time make up the rest. The mean is over ``samples`` equally spaced points (the
    SPH :math:`L_1` is a mean over particles, nearly equally spaced).

    Parameters
    ----------
    window : tuple of float
        (x_lo, x_hi) with x_lo < x_hi.
    t, rho0, p0, gamma, amplitude, width, x0
        As for :func:`sound_wave`.
    samples : int
        Number of points of the mean.

    Returns
    -------
    float
        :math:`\langle|\delta\rho_2|\rangle_w / (|A| \rho_0)` (0 for :math:`A = 0`).
    """
    lo, hi = (float(v) for v in window)
    if not lo < hi:
        raise ValueError(f"window must be (lo, hi) with lo < hi, got {window!r}")
    if float(amplitude) == 0.0:
        return 0.0
    x = np.linspace(lo, hi, int(samples))
    d2 = neglected_term(x, t, rho0, p0, gamma, amplitude, width, x0)
    return float(np.mean(np.abs(d2)) / (abs(float(amplitude)) * _positive("rho0", rho0)))

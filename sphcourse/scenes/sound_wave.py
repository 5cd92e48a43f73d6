r"""The sound-wave scene: a smooth flow with an exact solution (chapter 08's converging case).

A Gaussian pulse of density and pressure, at rest in a uniform ideal gas, splits into
two pulses running apart at the sound speed (:mod:`sphcourse.exact.sound_wave`). The
gas fills ``x_min <= x <= x_max`` with free ends, as the shock tube does; the SPH
effects are the tube's (density by summation, ideal-gas EOS, pressure force, and
Monaghan viscosity if asked for).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.special import erf

from sphcourse.exact.sound_wave import sound_speed as adiabatic_sound_speed
from sphcourse.exact.sound_wave import sound_wave as linear_sound_wave
from sphcourse.scenes._params import _number
from sphcourse.scenes.shock_tubes import shock_tube_effects
from sphcourse.solver.engine import Particles, Scene, SceneError, Snapshots, TimeControl
from sphcourse.solver.kernels import get_kernel
from sphcourse.solver.resources import check_memory

__all__ = ["sound_wave", "sound_wave_window", "place_equal_masses"]


def _mass_coordinate(x, x_min, rho0, amplitude, width, x0):
    r""":math:`M(x) = \int_{x_\min}^x \rho\,dx'` of :math:`\rho = \rho_0 (1 + A f(x' - x_0))`."""
    s = width * math.sqrt(2.0)
    return rho0 * ((x - x_min) + amplitude * width * math.sqrt(0.5 * math.pi)
                   * (erf((x - x0) / s) - erf((x_min - x0) / s)))


def place_equal_masses(n: int, x_min: float, x_max: float, rho0: float, amplitude: float,
                       width: float, x0: float = 0.0) -> tuple[np.ndarray, float]:
    r"""``n`` equal masses whose positions follow :math:`\rho_0 (1 + A f(x - x_0))`.

    Particle ``i`` sits where the mass coordinate :math:`M(x) = \int_{x_\min}^x \rho\,dx'`
    (analytic, through ``erf``) equals :math:`(i + \frac12)\, m`, with
    :math:`m = M(x_\max)/n`: the spacing is :math:`m/\rho(x_i)` to second order, so the
    summed density (Eqn. 2, line 1) follows the perturbation without varying the masses.
    Solved by Newton's method from the uniform lattice, to round-off.

    Parameters
    ----------
    n : int
        Number of particles.
    x_min, x_max : float
        The gas's extent.
    rho0, amplitude, width, x0 : float
        The density profile (see :func:`sphcourse.exact.sound_wave.sound_wave`).

    Returns
    -------
    x : numpy.ndarray
        Sorted positions, shape (n,).
    m : float
        The mass of every particle.
    """
    m = _mass_coordinate(x_max, x_min, rho0, amplitude, width, x0) / n
    target = (np.arange(n) + 0.5) * m
    x = x_min + target / rho0
    for _ in range(50):
        rho = rho0 * (1.0 + amplitude * np.exp(-0.5 * ((x - x0) / width) ** 2))
        step = (_mass_coordinate(x, x_min, rho0, amplitude, width, x0) - target) / rho
        x -= step
        if np.max(np.abs(step)) <= 1e-15 * (x_max - x_min):
            break
    return x, m


def sound_wave_window(x_min: float, x_max: float, c: float, t: float, h: float,
                      margin_h: float = 20.0) -> tuple[float, float]:
    r"""Where the linear solution holds in a tube with free ends: ``(x_min + ct + s, x_max - ct - s)``.

    A free end starts a rarefaction at once (its particles have neighbours on one side
    only), whose head runs inward at the sound speed :math:`c`; ``s = margin_h * h``
    keeps the comparison clear of it. SPH spreads the head ahead of :math:`ct`: the
    default of 20 h is where its precursor has fallen below :math:`10^{-10}\rho_0` (see
    :func:`sound_wave`), what a pulse of :math:`A = 10^{-6}` needs; for the O(1) jumps of
    a shock tube 3 h is enough.

    Parameters
    ----------
    x_min, x_max : float
        The initial extent of the gas.
    c : float
        The (adiabatic) sound speed of the undisturbed gas.
    t : float
        Time of the comparison.
    h : float
        Smoothing length.
    margin_h : float
        The margin in units of ``h``.

    Returns
    -------
    tuple of float
        (lo, hi); lo >= hi means no part of the gas is undisturbed by the ends.
    """
    s = margin_h * h
    return (x_min + c * t + s, x_max - c * t - s)


def _time_control(dt, n_steps, t_end, cfl):
    """The scene's TimeControl and the time it ends at (a fixed dt needs ``cfl=None``)."""
    if cfl is not None and (dt is not None or n_steps is not None):
        raise SceneError("time control: give either a fixed dt (with n_steps or t_end, and cfl=None) "
                         f"or a cfl number with t_end, not both (got dt={dt!r}, n_steps={n_steps!r}, "
                         f"cfl={cfl!r})")
    time = TimeControl(dt=dt, n_steps=n_steps, t_end=t_end, cfl=cfl)
    end = time.t_end if time.t_end is not None else time.dt * time.n_steps
    return time, end


def _check_settings(n, x_min, x_max, amplitude, width, x0, eta, margin_h, viscosity):
    """Refuse settings that cannot make a sound-wave scene (SceneError naming the setting)."""
    if not (isinstance(n, (int, np.integer)) and not isinstance(n, bool) and n >= 2):
        raise SceneError(f"n must be an integer >= 2, got {n!r}")
    if not isinstance(viscosity, (bool, np.bool_)):
        raise SceneError(f"viscosity must be True or False, got {viscosity!r}")
    if not x_min < x0 < x_max:
        raise SceneError(f"the pulse centre x0 = {x0!r} must lie inside (x_min, x_max) = "
                         f"({x_min!r}, {x_max!r})")
    if not abs(amplitude) < 1:
        raise SceneError(f"amplitude must satisfy |amplitude| < 1 (a density perturbation), "
                         f"got {amplitude!r}")
    for name, value in (("width", width), ("eta", eta)):
        if not value > 0:
            raise SceneError(f"{name} must be positive, got {value!r}")
    if not margin_h >= 0:
        raise SceneError(f"margin_h must be >= 0, got {margin_h!r}")


def sound_wave(n: int = 600, amplitude: float = 1e-6, width: float = 0.1, x0: float = 0.0,
               x_min: float = -1.5, x_max: float = 1.5, rho0: float = 1.0, p0: float = 1.0,
               gamma: float = 1.4, eta: float = 2.0, viscosity: bool = False, alpha: float = 1.0,
               beta: float = 1.0, eps: float = 0.1, sound_speed: str = "manual",
               kernel: str = "cubic", integrator: str = "leapfrog", neighbours: str = "cell",
               dt: float | None = None, n_steps: int | None = None, t_end: float | None = 0.2,
               cfl: float | None = 0.3, margin_h: float = 20.0, snapshot_every: int = 0) -> Scene:
    r"""A Gaussian sound pulse released at rest in a uniform gas, free ends, equal-mass particles.

    ``n`` equal masses fill ``[x_min, x_max]`` so that their summed density follows
    :math:`\rho_0 (1 + A e^{-(x-x_0)^2/2w^2})` (:func:`place_equal_masses`); the gas is
    at rest and isentropic, :math:`e = e_0 (\rho/\rho_0)^{\gamma-1}` with
    :math:`e_0 = p_0/((\gamma-1)\rho_0)`. The constant smoothing length is Eqn. (10) of
    the undisturbed gas, :math:`h = \eta\, m / \rho_0`. The effects are sod-lab's
    (:func:`~sphcourse.scenes.shock_tubes.shock_tube_effects`, Eqns. 2-9); viscosity
    is off by default: a smooth flow needs none (``viscosity=True`` adds Monaghan's).

    The exact solution is the linear one (:func:`sphcourse.exact.sound_wave.sound_wave`)
    with the adiabatic sound speed :math:`c = \sqrt{\gamma p_0/\rho_0}`, the speed the
    waves run at (``sound_speed`` picks only the EOS's sound speed for the time step and
    the viscosity, ``"manual"`` being Eqn. 9 as in sod-lab). Its window is
    :func:`sound_wave_window` at the end time: the gas the free ends' rarefactions (heads
    :math:`c t` from each end) have not reached, less ``margin_h * h``. SPH spreads those
    heads: in runs with A = 0 (n = 100 ... 3200 on [-1, 1]) the density ahead of them fell
    below :math:`10^{-10}\rho_0` only 12-21 h inside, hence the default of 20 h for a
    pulse of :math:`A = 10^{-6}` (smaller than that, round-off shows; larger, the
    linear solution's own error, :func:`~sphcourse.exact.sound_wave.neglected_term`).

    Parameters
    ----------
    n : int
        Number of particles.
    amplitude, width, x0 : float
        :math:`A` (peak :math:`\delta\rho/\rho_0`), :math:`w` and the centre of the pulse.
    x_min, x_max : float
        The gas's initial extent.
    rho0, p0, gamma : float
        The undisturbed gas (default: the manual's left state, :math:`c = 1.18`).
    eta : float
        Eqn. (10)'s factor.
    viscosity : bool
        Add Monaghan viscosity with ``alpha``, ``beta``, ``eps`` (:math:`\varphi = \varepsilon h`).
    alpha, beta, eps : float
        Its parameters (used only with ``viscosity=True``).
    sound_speed : str
        The EOS's sound speed, ``"manual"`` (Eqn. 9) or ``"adiabatic"``.
    kernel, integrator, neighbours : str
        Registry names, as for every scene.
    dt, n_steps, t_end, cfl : float or int or None
        Time control: ``cfl`` with ``t_end`` (the default, as chapter 08 runs the tube),
        or a fixed ``dt`` (with ``cfl=None``) and ``n_steps`` or ``t_end``.
    margin_h : float
        The window's margin from the rarefaction heads, in smoothing lengths.
    snapshot_every : int
        Keep every k-th step's state (0: only the final one).

    Returns
    -------
    Scene
        With ``exact``, ``window`` and ``meta`` (the gas, ``c_adiabatic``, ``h``, the pulse,
        the extent and ``margin_h``: :func:`sound_wave_window` at other times). The sound
        speed is not called ``c`` in ``meta`` on purpose: then
        :func:`sphcourse.course.analysis.valid_window` (whose margin of 3 h suits the shock
        tubes' O(1) jumps, not a pulse of 1e-6) takes the scene's ``window``.
    """
    amplitude, width, x0, x_min, x_max, rho0, p0, gamma, eta, margin_h = (
        _number(k, v) for k, v in (("amplitude", amplitude), ("width", width), ("x0", x0),
                                   ("x_min", x_min), ("x_max", x_max), ("rho0", rho0), ("p0", p0),
                                   ("gamma", gamma), ("eta", eta), ("margin_h", margin_h)))
    if not (rho0 > 0 and p0 > 0 and gamma > 1):
        raise SceneError(f"the gas needs rho0 > 0, p0 > 0 and gamma > 1, got {rho0!r}, {p0!r}, {gamma!r}")
    _check_settings(n, x_min, x_max, amplitude, width, x0, eta, margin_h, viscosity)
    gas = {"rho0": rho0, "p0": p0, "gamma": gamma, "amplitude": amplitude, "width": width, "x0": x0}
    return _build(int(n), gas, x_min, x_max, eta, margin_h,
                  {"alpha": alpha, "beta": beta, "eps": eps} if viscosity else None, sound_speed,
                  kernel, integrator, neighbours, _time_control(dt, n_steps, t_end, cfl), snapshot_every)


def _build(n, gas, x_min, x_max, eta, margin_h, viscosity, sound_speed, kernel, integrator, neighbours,
           time_and_end, snapshot_every):
    """The scene of :func:`sound_wave` from checked settings (``viscosity``: its parameters or None)."""
    time, end = time_and_end
    rho0, amplitude, width, x0 = gas["rho0"], gas["amplitude"], gas["width"], gas["x0"]
    h = eta * _mass_coordinate(x_max, x_min, rho0, amplitude, width, x0) / (n * rho0)
    c = adiabatic_sound_speed(rho0, gas["p0"], gas["gamma"])
    window = sound_wave_window(x_min, x_max, c, end, h, margin_h)
    if not window[0] < window[1]:
        raise SceneError(f"no part of the gas is undisturbed at t = {end:g}: the free ends' rarefactions "
                         f"(at c = {c:.4g}) and the margin of {margin_h:g} h = {margin_h * h:.3g} cover "
                         f"[{x_min:g}, {x_max:g}]; use more particles, a longer tube, a smaller "
                         "margin_h or an earlier end")
    try:
        support = get_kernel(kernel).support
    except ValueError:                          # the Scene refuses the name itself, below
        support = 2.0
    check_memory(f"scene 'sound-wave' with n = {n}", n, 1, neighbours=2.0 * support * eta,
                 support=support, search=neighbours if isinstance(neighbours, str) else "cell",
                 steps=time.n_steps or 0)
    x, m = place_equal_masses(n, x_min, x_max, rho0, amplitude, width, x0)
    rho_x = rho0 * (1.0 + amplitude * np.exp(-0.5 * ((x - x0) / width) ** 2))
    e = gas["p0"] / ((gas["gamma"] - 1.0) * rho0) * (rho_x / rho0) ** (gas["gamma"] - 1.0)

    def exact(xq, t):
        return linear_sound_wave(xq, t, **gas)

    return Scene("sound-wave", Particles(x=x, m=m, h=h, e=e),
                 shock_tube_effects(gas["gamma"], sound_speed, viscosity=viscosity), time,
                 integrator=integrator, kernel=kernel, neighbours=neighbours,
                 description=f"Gaussian sound pulse, A = {amplitude:g}, w = {width:g}, n = {n}, "
                             f"viscosity {'on' if viscosity else 'off'}",
                 exact=exact, window=window,
                 outputs=Snapshots(every=snapshot_every) if snapshot_every else None,
                 meta={**gas, "c_adiabatic": c, "h": h, "eta": eta, "m": m, "n": n, "x_min": x_min,
                       "x_max": x_max, "margin_h": margin_h, "t_window": end, "window": list(window),
                       "viscosity": viscosity is not None})

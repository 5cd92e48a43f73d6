r"""Exact Riemann solver for the one-dimensional Euler equations of an ideal gas.

The solver follows the method of chapter 4 of E. F. Toro, *Riemann Solvers
and Numerical Methods for Fluid Dynamics* (3rd ed., Springer, 2009).
Equation numbers quoted in the docstrings, e.g. "Toro (4.9)", refer to that
chapter.

The Riemann problem is the initial-value problem

.. math::

    \mathbf U(x, 0) = \begin{cases} \mathbf U_L & x < x_0 \\
                                       \mathbf U_R & x \ge x_0 \end{cases}

for the Euler equations with the ideal-gas law :math:`p = (\gamma - 1)\rho e`.
Its solution is self-similar: it depends on :math:`x` and :math:`t` only
through :math:`S = (x - x_0)/t`.  It consists of a left wave (shock or
rarefaction), a contact discontinuity and a right wave (shock or
rarefaction), which enclose the *star region* of constant pressure
:math:`p_*` and velocity :math:`u_*`.  When the two initial states separate
fast enough, no star region exists and a vacuum opens between two
rarefactions (Toro, section 4.6).

Public functions
----------------
star_state
    Pressure, velocity and densities of the star region and the wave types.
wave_speeds
    Speeds of all waves (shocks, rarefaction heads/tails, contact), e.g. to
    draw the wave diagram in the :math:`x`-:math:`t` plane.
exact_solution
    Density, velocity, pressure and specific internal energy sampled at any
    positions ``x`` and time ``t``.

Examples
--------
Sod's shock tube (Toro's test 1):

>>> import numpy as np
>>> from sphcourse.exact.riemann import exact_solution, star_state
>>> s = star_state((1.0, 0.0, 1.0), (0.125, 0.0, 0.1))
>>> round(s.p_star, 5), round(s.u_star, 5), s.left_wave, s.right_wave
(0.30313, 0.92745, 'rarefaction', 'shock')
>>> x = np.linspace(-0.5, 0.5, 5)
>>> rho, u, p, e = exact_solution(x, 0.2, left=(1, 0, 1), right=(0.125, 0, 0.1))
>>> rho.shape
(5,)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "StarState",
    "RiemannSolution",
    "star_state",
    "wave_speeds",
    "exact_solution",
]

#: Relative tolerance on the change of ``p`` between Newton iterates,
#: Toro (4.45).
PRESSURE_TOLERANCE = 1.0e-12

#: Upper bound on the number of (safeguarded) Newton iterations.
MAX_ITERATIONS = 200


# ---------------------------------------------------------------------------
# Result containers
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class StarState:
    r"""Solution of the Riemann problem in the star region.

    Attributes
    ----------
    p_star : float
        Pressure :math:`p_*` between the two non-linear waves.  ``0.0`` when
        a vacuum is present.
    u_star : float
        Velocity :math:`u_*` of the star region, i.e. the speed of the
        contact discontinuity, Toro (4.9).  It is undefined, and set to
        ``nan``, when a vacuum is present (use :func:`wave_speeds` for the
        speeds of the vacuum fronts).
    rho_star_left, rho_star_right : float
        Densities :math:`\rho_{*L}` and :math:`\rho_{*R}` left and right of
        the contact; ``0.0`` when a vacuum is present.
    left_wave, right_wave : str
        ``'shock'`` or ``'rarefaction'``.  ``'none'`` when the initial state
        on that side is itself vacuum, so that no wave travels into it.
    vacuum : bool
        ``True`` when the solution contains a vacuum region: either one of
        the initial states is vacuum, or the pressure positivity condition,
        Toro (4.40), is violated and a vacuum is generated between two
        rarefactions.
    """

    p_star: float
    u_star: float
    rho_star_left: float
    rho_star_right: float
    left_wave: str
    right_wave: str
    vacuum: bool


class RiemannSolution(NamedTuple):
    r"""Primitive variables of the exact solution sampled at positions ``x``.

    It is a named tuple, so it unpacks as ``rho, u, p, e = solution``.
    Every field is a ``float`` array with the shape of the ``x`` passed to
    :func:`exact_solution` (a 0-d array for scalar ``x``).

    Attributes
    ----------
    rho : numpy.ndarray
        Density (exactly ``0`` in vacuum).
    u : numpy.ndarray
        Velocity.
    p : numpy.ndarray
        Pressure (exactly ``0`` in vacuum).
    e : numpy.ndarray
        Specific internal energy :math:`p / ((\gamma - 1)\rho)`, set to
        ``0`` where :math:`\rho = 0`.
    """

    rho: np.ndarray
    u: np.ndarray
    p: np.ndarray
    e: np.ndarray


# ---------------------------------------------------------------------------
# Input validation
# ---------------------------------------------------------------------------
def _check_gamma(gamma) -> float:
    gamma = _check_scalar(gamma, "gamma")
    if gamma <= 1.0:
        raise ValueError(f"gamma must be > 1 for an ideal gas, got {gamma!r}")
    return gamma


def _check_scalar(value, name: str) -> float:
    """Convert a scalar to float, raising ValueError naming ``name``."""
    if isinstance(value, bool):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if arr.ndim != 0:
        raise ValueError(f"{name} must be a scalar, got an array of shape {arr.shape}")
    out = float(arr)
    if not math.isfinite(out):
        raise ValueError(f"{name} must be finite, got {out!r}")
    return out


def _check_state(state, side: str) -> tuple[float, float, float]:
    """Validate a primitive state ``(rho, u, p)``; ``side`` is 'left'/'right'."""
    try:
        items = tuple(state)
    except TypeError:
        raise ValueError(
            f"{side} state must be a sequence (rho, u, p), got {state!r}"
        ) from None
    if len(items) != 3:
        raise ValueError(
            f"{side} state must have exactly 3 entries (rho, u, p), got {len(items)}"
        )
    rho = _check_scalar(items[0], f"{side} density")
    u = _check_scalar(items[1], f"{side} velocity")
    p = _check_scalar(items[2], f"{side} pressure")
    if rho < 0.0:
        raise ValueError(f"{side} density must be non-negative, got {rho!r}")
    if p < 0.0:
        raise ValueError(f"{side} pressure must be non-negative, got {p!r}")
    if rho == 0.0 and p != 0.0:
        raise ValueError(
            f"{side} pressure must be 0 where the {side} density is 0 (vacuum), "
            f"got pressure {p!r}"
        )
    return rho, u, p


# ---------------------------------------------------------------------------
# Pressure function and its root
# ---------------------------------------------------------------------------
def _sound_speed(rho: float, p: float, gamma: float) -> float:
    r"""Sound speed :math:`c = \sqrt{\gamma p / \rho}` (0 for vacuum)."""
    return math.sqrt(gamma * p / rho) if rho > 0.0 else 0.0


def _pressure_function(p: float, rho_k: float, p_k: float, c_k: float,
                       gamma: float) -> tuple[float, float]:
    """Value and derivative of :math:`f_K(p)`, Toro (4.6)-(4.8) and (4.37).

    Shock branch (``p > p_k``)::

        f_K = (p - p_K) sqrt(A_K / (p + B_K)),
        A_K = 2 / ((gamma + 1) rho_K),  B_K = (gamma - 1) / (gamma + 1) p_K.

    Rarefaction branch (``p <= p_k``)::

        f_K = 2 c_K / (gamma - 1) ((p / p_K)^((gamma - 1) / (2 gamma)) - 1).

    ``p`` must be positive, except that ``p == 0`` is allowed (the
    derivative is then returned as ``inf``).
    """
    if p > p_k:  # shock
        a_k = 2.0 / ((gamma + 1.0) * rho_k)
        b_k = (gamma - 1.0) / (gamma + 1.0) * p_k
        q = math.sqrt(a_k / (p + b_k))
        f = (p - p_k) * q
        df = q * (1.0 - 0.5 * (p - p_k) / (p + b_k))
        return f, df
    # rarefaction (p <= p_k)
    if p_k == 0.0:  # then p == 0 as well: cold gas, c_k == 0
        return 0.0, math.inf
    if p == 0.0:
        return -2.0 * c_k / (gamma - 1.0), math.inf
    ratio = p / p_k
    f = 2.0 * c_k / (gamma - 1.0) * (ratio ** ((gamma - 1.0) / (2.0 * gamma)) - 1.0)
    try:
        df = ratio ** (-(gamma + 1.0) / (2.0 * gamma)) / (rho_k * c_k)
    except OverflowError:  # p many orders of magnitude below p_k
        df = math.inf
    return f, df


def _initial_guess(rho_l, u_l, p_l, c_l, rho_r, u_r, p_r, c_r, gamma) -> float:
    """Starting value for the Newton iteration (Toro, section 4.3.2).

    The two-rarefaction estimate, Toro (4.46), is returned whenever it does
    not exceed the smaller initial pressure: both waves are then
    rarefactions and the estimate is the exact root (possibly 0 after
    underflow in extreme near-vacuum cases).  Otherwise the
    primitive-variable (PVRS) estimate, Toro (4.47), is used when it lies
    between the two initial pressures and these differ by at most a factor
    of 2; the two-rarefaction estimate when PVRS predicts a pressure below
    both initial ones; and the two-shock estimate, Toro (4.48), when it
    predicts one above them.  Apart from the exact two-rarefaction case the
    result is clipped to be positive.
    """
    du = u_r - u_l
    p_min, p_max = min(p_l, p_r), max(p_l, p_r)
    p_pv = 0.5 * (p_l + p_r) - 0.125 * du * (rho_l + rho_r) * (c_l + c_r)
    # Pressure scale for the positivity clip; rho du^2 matters for cold gases.
    floor = PRESSURE_TOLERANCE * max(p_max, 0.5 * (rho_l + rho_r) * du * du, 1e-300)

    p_tr = math.nan
    if p_min > 0.0:
        # Two-rarefaction estimate.  It is the exact root when it does not
        # exceed p_min (both waves are then rarefactions), and may underflow
        # to 0 for near-vacuum data; 0 is returned as is in that case.
        z = (gamma - 1.0) / (2.0 * gamma)
        num = c_l + c_r - 0.5 * (gamma - 1.0) * du  # > 0 by Toro (4.40)
        den = c_l / p_l ** z + c_r / p_r ** z
        try:
            p_tr = (num / den) ** (1.0 / z) if num > 0.0 else 0.0
        except OverflowError:  # far above p_max: the estimate is not used
            p_tr = math.inf
        if p_tr <= p_min:
            return p_tr

    if p_min > 0.0 and p_max / p_min <= 2.0 and p_min <= p_pv <= p_max:
        return max(p_pv, floor)
    if p_pv < p_min and p_min > 0.0:
        return max(p_tr, floor)
    # Two-shock estimate based on the (clipped) PVRS pressure.
    p0 = max(p_pv, floor)
    g_l = math.sqrt(2.0 / ((gamma + 1.0) * rho_l) / (p0 + (gamma - 1.0) / (gamma + 1.0) * p_l))
    g_r = math.sqrt(2.0 / ((gamma + 1.0) * rho_r) / (p0 + (gamma - 1.0) / (gamma + 1.0) * p_r))
    p_ts = (g_l * p_l + g_r * p_r - du) / (g_l + g_r)
    return max(p_ts, floor)


def _solve_pressure(rho_l, u_l, p_l, c_l, rho_r, u_r, p_r, c_r, gamma) -> float:
    r"""Root :math:`p_*` of :math:`f(p) = f_L(p) + f_R(p) + \Delta u`, Toro (4.5).

    Newton-Raphson iteration, Toro (4.44), stopped on the relative pressure
    change of Toro (4.45) with tolerance :data:`PRESSURE_TOLERANCE`.  Because
    :math:`f` is monotone increasing and concave, a bracket
    ``lo < p_* <= hi`` is maintained and a Newton step that leaves it (which
    Toro's plain iteration handles by resetting negative pressures to a small
    positive value) is replaced by a geometric bisection step; this keeps
    every iterate positive and guarantees convergence also for near-vacuum
    and very strong-shock problems.

    Must only be called when the pressure positivity condition, Toro (4.40),
    holds, so that :math:`f(0) < 0`.
    """
    du = u_r - u_l

    def f_and_df(p):
        fl, dfl = _pressure_function(p, rho_l, p_l, c_l, gamma)
        fr, dfr = _pressure_function(p, rho_r, p_r, c_r, gamma)
        return fl + fr + du, dfl + dfr

    p = _initial_guess(rho_l, u_l, p_l, c_l, rho_r, u_r, p_r, c_r, gamma)
    if not math.isfinite(p):  # pragma: no cover - defensive
        p = max(p_l, p_r, 0.5 * (rho_l + rho_r) * du * du)
    if p == 0.0:
        # Two rarefactions whose exact (two-rarefaction) star pressure
        # underflows: a near-vacuum star region, p* = 0 to double precision.
        return 0.0

    # Bracket lo < p* <= hi.  f(0) < 0 by the positivity condition; hi is
    # unknown (inf) until an iterate with f >= 0 is met.  Newton steps taken
    # from the left of the root never overshoot it (f is concave), so the
    # bracket is only needed after a step from the right.
    lo, hi = 0.0, math.inf
    for _ in range(MAX_ITERATIONS):
        f, df = f_and_df(p)
        if f == 0.0:
            return p
        if f < 0.0:
            lo = p
        else:
            hi = p
        p_new = p - f / df if 0.0 < df < math.inf else math.nan
        if not lo <= p_new <= hi:
            # Newton left the bracket (or had no usable slope): bisect
            # geometrically, so that pressures spanning many decades (tiny
            # near-vacuum p*, very strong shocks) are reached in few steps.
            if hi == math.inf:
                p_new = 4.0 * p
            elif lo == 0.0:
                p_new = 1e-3 * hi
            else:
                p_new = math.sqrt(lo) * math.sqrt(hi)
        if p_new == 0.0:  # p* underflows: the star region is a near-vacuum
            return 0.0
        change = 2.0 * abs(p_new - p) / (p_new + p)  # Toro (4.45)
        p = p_new
        if change <= PRESSURE_TOLERANCE or (hi < math.inf and hi - lo <= 4e-16 * hi):
            return p
    raise RuntimeError(  # pragma: no cover - safeguarded Newton always converges
        f"Newton iteration for p* did not converge in {MAX_ITERATIONS} iterations"
    )


# ---------------------------------------------------------------------------
# Star state and wave speeds
# ---------------------------------------------------------------------------
def _star_density(p_star, rho_k, p_k, gamma) -> float:
    """Star density behind the K wave.

    Shock, Toro (4.50)/(4.57), written multiplied through by ``p_K`` so that it
    stays finite for a cold gas (``p_K = 0``)::

        rho_*K = rho_K (p_* + g p_K) / (g p_* + p_K),  g = (gamma-1)/(gamma+1).

    Rarefaction, isentropic law Toro (4.53)/(4.60)::

        rho_*K = rho_K (p_* / p_K)^(1/gamma).
    """
    if p_star > p_k:
        g = (gamma - 1.0) / (gamma + 1.0)
        return rho_k * (p_star + g * p_k) / (g * p_star + p_k)
    if p_k == 0.0:
        return rho_k
    return rho_k * (p_star / p_k) ** (1.0 / gamma)


def _star(left, right, gamma):
    """Validated-input core of :func:`star_state`; returns StarState + extras."""
    rho_l, u_l, p_l = left
    rho_r, u_r, p_r = right
    c_l = _sound_speed(rho_l, p_l, gamma)
    c_r = _sound_speed(rho_r, p_r, gamma)
    nan = math.nan

    if rho_l == 0.0 and rho_r == 0.0:
        return StarState(0.0, nan, 0.0, 0.0, "none", "none", True)
    if rho_r == 0.0:  # rarefaction into a right vacuum, Toro section 4.6
        return StarState(0.0, nan, 0.0, 0.0, "rarefaction", "none", True)
    if rho_l == 0.0:  # rarefaction into a left vacuum, Toro section 4.6
        return StarState(0.0, nan, 0.0, 0.0, "none", "rarefaction", True)

    # Pressure positivity condition, Toro (4.40): a vacuum is generated
    # between two rarefactions if 2 (c_L + c_R)/(gamma - 1) <= u_R - u_L.
    if 2.0 * (c_l + c_r) / (gamma - 1.0) <= u_r - u_l:
        return StarState(0.0, nan, 0.0, 0.0, "rarefaction", "rarefaction", True)

    p_star = _solve_pressure(rho_l, u_l, p_l, c_l, rho_r, u_r, p_r, c_r, gamma)
    f_l, _ = _pressure_function(p_star, rho_l, p_l, c_l, gamma)
    f_r, _ = _pressure_function(p_star, rho_r, p_r, c_r, gamma)
    u_star = 0.5 * (u_l + u_r) + 0.5 * (f_r - f_l)  # Toro (4.9)
    return StarState(
        p_star=p_star,
        u_star=u_star,
        rho_star_left=_star_density(p_star, rho_l, p_l, gamma),
        rho_star_right=_star_density(p_star, rho_r, p_r, gamma),
        left_wave="shock" if p_star > p_l else "rarefaction",
        right_wave="shock" if p_star > p_r else "rarefaction",
        vacuum=False,
    )


def star_state(left: Sequence[float], right: Sequence[float], gamma: float = 1.4) -> StarState:
    r"""Solve the Riemann problem for the star region.

    Parameters
    ----------
    left, right : sequence of 3 floats
        Initial primitive states ``(rho, u, p)`` left and right of the
        discontinuity.  Densities and pressures must be non-negative; a state
        with ``rho == 0`` is vacuum and must have ``p == 0``.
    gamma : float, optional
        Ratio of specific heats, ``gamma > 1``.  Default 1.4.

    Returns
    -------
    StarState
        ``p_star``, ``u_star``, ``rho_star_left``, ``rho_star_right``, the
        wave types ``left_wave`` / ``right_wave`` and the ``vacuum`` flag.

    Raises
    ------
    ValueError
        If a state is malformed, non-finite, has a negative density or
        pressure, or a positive pressure at zero density; or if ``gamma`` is
        not a finite number greater than 1.

    Notes
    -----
    :math:`p_*` is the root of the pressure function, Toro (4.5)-(4.8),

    .. math::

        f(p) = f_L(p; \mathbf W_L) + f_R(p; \mathbf W_R) + (u_R - u_L) = 0,

    found by a bracketed Newton-Raphson iteration, Toro (4.44), started from
    an adaptive PVRS / two-rarefaction / two-shock guess, Toro (4.46)-(4.48),
    and stopped when the relative change of Toro (4.45) is below
    :math:`10^{-12}`.  Then :math:`u_*` follows from Toro (4.9) and the star
    densities from the shock relations, Toro (4.50)/(4.57), or the isentropic
    relations, Toro (4.53)/(4.60).  A wave is a shock when
    :math:`p_* > p_K` and a rarefaction otherwise.

    When the pressure positivity condition, Toro (4.40),
    :math:`2 (c_L + c_R)/(\gamma - 1) > u_R - u_L`, fails, or when one of
    the initial states is vacuum, there is no star region: ``vacuum`` is
    ``True``, ``p_star`` and the star densities are 0, and ``u_star`` is
    ``nan`` (Toro, section 4.6).

    Examples
    --------
    >>> s = star_state((1.0, -2.0, 0.4), (1.0, 2.0, 0.4))  # Toro's test 2
    >>> s.left_wave, s.right_wave, s.vacuum
    ('rarefaction', 'rarefaction', False)
    >>> star_state((1.0, -4.0, 0.4), (1.0, 4.0, 0.4)).vacuum
    True
    """
    gamma = _check_gamma(gamma)
    return _star(_check_state(left, "left"), _check_state(right, "right"), gamma)


def _wave_speeds(left, right, gamma, star: StarState) -> dict[str, float]:
    rho_l, u_l, p_l = left
    rho_r, u_r, p_r = right
    c_l = _sound_speed(rho_l, p_l, gamma)
    c_r = _sound_speed(rho_r, p_r, gamma)
    speeds: dict[str, float] = {}

    if star.vacuum:
        # Toro section 4.6: the rarefaction tail adjacent to the vacuum moves
        # with the escape speed u_L + 2 c_L/(gamma-1) (left) or
        # u_R - 2 c_R/(gamma-1) (right).
        if rho_l > 0.0:
            speeds["left_head"] = u_l - c_l
            speeds["left_tail"] = u_l + 2.0 * c_l / (gamma - 1.0)
        if rho_r > 0.0:
            speeds["right_tail"] = u_r - 2.0 * c_r / (gamma - 1.0)
            speeds["right_head"] = u_r + c_r
        return speeds

    p_s, u_s = star.p_star, star.u_star
    if star.left_wave == "shock":
        # S_L = u_L - Q_L / rho_L with the mass flux Q_L = sqrt((p* + B_L)/A_L),
        # identical to Toro (4.52) but finite for a cold gas.
        speeds["left_shock"] = u_l - math.sqrt(
            0.5 * (gamma + 1.0) * (p_s + (gamma - 1.0) / (gamma + 1.0) * p_l) / rho_l
        )
    else:
        c_star_l = c_l * (p_s / p_l) ** ((gamma - 1.0) / (2.0 * gamma)) if p_l > 0 else 0.0
        speeds["left_head"] = u_l - c_l  # Toro (4.55)
        speeds["left_tail"] = u_s - c_star_l  # Toro (4.54)-(4.55)
    speeds["contact"] = u_s
    if star.right_wave == "shock":
        # Toro (4.59) in mass-flux form.
        speeds["right_shock"] = u_r + math.sqrt(
            0.5 * (gamma + 1.0) * (p_s + (gamma - 1.0) / (gamma + 1.0) * p_r) / rho_r
        )
    else:
        c_star_r = c_r * (p_s / p_r) ** ((gamma - 1.0) / (2.0 * gamma)) if p_r > 0 else 0.0
        speeds["right_tail"] = u_s + c_star_r  # Toro (4.61)-(4.62)
        speeds["right_head"] = u_r + c_r  # Toro (4.62)
    # Exact arithmetic gives non-decreasing speeds; enforce it against
    # round-off (e.g. a vanishingly weak shock into a cold gas), clipping
    # outwards from the contact.
    names = list(speeds)
    k = names.index("contact")
    for i in range(k - 1, -1, -1):
        speeds[names[i]] = min(speeds[names[i]], speeds[names[i + 1]])
    for i in range(k + 1, len(names)):
        speeds[names[i]] = max(speeds[names[i]], speeds[names[i - 1]])
    return speeds


def wave_speeds(left: Sequence[float], right: Sequence[float], gamma: float = 1.4) -> dict[str, float]:
    r"""Speeds of all waves of the Riemann problem, ordered left to right.

    Each wave is the straight line :math:`x = x_0 + s\,t` in the
    :math:`x`-:math:`t` plane, so the wave diagram is drawn by plotting these
    lines.

    Parameters
    ----------
    left, right : sequence of 3 floats
        Initial primitive states ``(rho, u, p)``; see :func:`star_state`.
    gamma : float, optional
        Ratio of specific heats, ``gamma > 1``.  Default 1.4.

    Returns
    -------
    dict of str to float
        Only the waves that are present, inserted from left to right:

        ``'left_shock'``
            Left shock speed :math:`S_L`, Toro (4.52).
        ``'left_head'``, ``'left_tail'``
            Head :math:`S_{HL} = u_L - c_L` and tail
            :math:`S_{TL} = u_* - c_{*L}` of a left rarefaction,
            Toro (4.54)-(4.55).
        ``'contact'``
            Contact discontinuity speed :math:`u_*`, Toro (4.9).
        ``'right_tail'``, ``'right_head'``
            Tail :math:`S_{TR} = u_* + c_{*R}` and head
            :math:`S_{HR} = u_R + c_R` of a right rarefaction,
            Toro (4.61)-(4.62).
        ``'right_shock'``
            Right shock speed :math:`S_R`, Toro (4.59).

        With a vacuum (Toro, section 4.6) there is no contact; the tail of a
        rarefaction that borders the vacuum is the vacuum front,
        ``'left_tail'`` :math:`= u_L + 2c_L/(\gamma-1)` and/or
        ``'right_tail'`` :math:`= u_R - 2c_R/(\gamma-1)`, and a side whose
        initial state is vacuum contributes no entry.

    Raises
    ------
    ValueError
        On invalid input, as :func:`star_state`.

    Examples
    --------
    >>> s = wave_speeds((1.0, 0.0, 1.0), (0.125, 0.0, 0.1))
    >>> list(s)
    ['left_head', 'left_tail', 'contact', 'right_shock']
    """
    gamma = _check_gamma(gamma)
    left = _check_state(left, "left")
    right = _check_state(right, "right")
    return _wave_speeds(left, right, gamma, _star(left, right, gamma))


# ---------------------------------------------------------------------------
# Sampling
# ---------------------------------------------------------------------------
def _left_fan(s, rho_l, u_l, p_l, c_l, gamma):
    """State inside a left rarefaction fan at ``s = x/t``, Toro (4.56)."""
    base = 2.0 / (gamma + 1.0) + (gamma - 1.0) / ((gamma + 1.0) * c_l) * (u_l - s)
    base = np.maximum(base, 0.0)  # round-off guard at a vacuum front
    rho = rho_l * base ** (2.0 / (gamma - 1.0))
    u = 2.0 / (gamma + 1.0) * (c_l + 0.5 * (gamma - 1.0) * u_l + s)
    p = p_l * base ** (2.0 * gamma / (gamma - 1.0))
    return rho, u, p


def _right_fan(s, rho_r, u_r, p_r, c_r, gamma):
    """State inside a right rarefaction fan at ``s = x/t``, Toro (4.63)."""
    base = 2.0 / (gamma + 1.0) - (gamma - 1.0) / ((gamma + 1.0) * c_r) * (u_r - s)
    base = np.maximum(base, 0.0)
    rho = rho_r * base ** (2.0 / (gamma - 1.0))
    u = 2.0 / (gamma + 1.0) * (-c_r + 0.5 * (gamma - 1.0) * u_r + s)
    p = p_r * base ** (2.0 * gamma / (gamma - 1.0))
    return rho, u, p


def _sample(s, left, right, gamma, star: StarState, speeds: dict[str, float]):
    """Sample the self-similar solution at ``s = (x - x0)/t`` (Toro, 4.5)."""
    rho_l, u_l, p_l = left
    rho_r, u_r, p_r = right
    c_l = _sound_speed(rho_l, p_l, gamma)
    c_r = _sound_speed(rho_r, p_r, gamma)

    rho = np.empty_like(s)
    u = np.empty_like(s)
    p = np.empty_like(s)

    def put(mask, r, v, q):
        rho[mask] = r
        u[mask] = v
        p[mask] = q

    def put_fan(mask, fan, state, c):
        if np.any(mask):
            r, v, q = fan(s[mask], *state, c, gamma)
            put(mask, r, v, q)

    if star.vacuum:
        if rho_l == 0.0 and rho_r == 0.0:
            put(s < 0.0, 0.0, u_l, 0.0)
            put(s >= 0.0, 0.0, u_r, 0.0)
            return rho, u, p
        if rho_r == 0.0:  # right vacuum
            s_head, s_front = speeds["left_head"], speeds["left_tail"]
            put(s <= s_head, rho_l, u_l, p_l)
            put_fan((s > s_head) & (s <= s_front), _left_fan, left, c_l)
            put(s > s_front, 0.0, s_front, 0.0)
            return rho, u, p
        if rho_l == 0.0:  # left vacuum
            s_front, s_head = speeds["right_tail"], speeds["right_head"]
            put(s >= s_head, rho_r, u_r, p_r)
            put_fan((s < s_head) & (s >= s_front), _right_fan, right, c_r)
            put(s < s_front, 0.0, s_front, 0.0)
            return rho, u, p
        # generated vacuum between two rarefactions
        shl, s_vl = speeds["left_head"], speeds["left_tail"]
        s_vr, shr = speeds["right_tail"], speeds["right_head"]
        put(s <= shl, rho_l, u_l, p_l)
        put_fan((s > shl) & (s <= s_vl), _left_fan, left, c_l)
        vac = (s > s_vl) & (s < s_vr)
        # Velocity in the vacuum: linear in x/t between the two fronts, which
        # is continuous with the fan velocities at both edges.
        put(vac, 0.0, s[vac], 0.0)
        put_fan((s >= s_vr) & (s < shr), _right_fan, right, c_r)
        put(s >= shr, rho_r, u_r, p_r)
        return rho, u, p

    p_s, u_s = star.p_star, star.u_star
    left_side = s <= u_s
    right_side = ~left_side

    if star.left_wave == "shock":
        outer = left_side & (s < speeds["left_shock"])
        put(outer, rho_l, u_l, p_l)
        put(left_side & ~outer, star.rho_star_left, u_s, p_s)
    else:
        shl, stl = speeds["left_head"], speeds["left_tail"]
        put(left_side & (s <= shl), rho_l, u_l, p_l)
        put(left_side & (s > stl), star.rho_star_left, u_s, p_s)
        put_fan(left_side & (s > shl) & (s <= stl), _left_fan, left, c_l)

    if star.right_wave == "shock":
        outer = right_side & (s > speeds["right_shock"])
        put(outer, rho_r, u_r, p_r)
        put(right_side & ~outer, star.rho_star_right, u_s, p_s)
    else:
        str_, shr = speeds["right_tail"], speeds["right_head"]
        put(right_side & (s >= shr), rho_r, u_r, p_r)
        put(right_side & (s < str_), star.rho_star_right, u_s, p_s)
        put_fan(right_side & (s >= str_) & (s < shr), _right_fan, right, c_r)
    return rho, u, p


def _internal_energy(rho, p, gamma):
    e = np.zeros_like(rho)
    gas = rho > 0.0
    e[gas] = p[gas] / rho[gas] / (gamma - 1.0)  # this order avoids underflow
    return e


def _check_points(x, t, x0):
    """Positions as a float array, time and discontinuity as floats; all finite, ``t >= 0``."""
    t = _check_scalar(t, "t")
    x0 = _check_scalar(x0, "x0")
    if t < 0.0:
        raise ValueError(f"t must be non-negative, got {t!r}")
    try:
        x = np.array(x, dtype=float)
    except (TypeError, ValueError):
        raise ValueError("x must be a real number or an array of real numbers") from None
    if not np.all(np.isfinite(x)):
        raise ValueError("x must contain only finite values")
    return x, t, x0


def _initial_data(x, x0, left, right):
    """The initial states at ``t = 0``: left for ``x < x0``, right for ``x >= x0``."""
    is_left = x < x0
    rho = np.where(is_left, left[0], right[0])
    u = np.where(is_left, left[1], right[1])
    p = np.where(is_left, left[2], right[2])
    return rho, u, p


def exact_solution(x: ArrayLike, t: float, left: Sequence[float] = (1.0, 0.0, 1.0),
                   right: Sequence[float] = (0.125, 0.0, 0.1), gamma: float = 1.4,
                   x0: float = 0.0) -> RiemannSolution:
    r"""Exact solution of the Riemann problem at positions ``x`` and time ``t``.

    Parameters
    ----------
    x : float or array_like
        Positions at which to sample the solution; any shape.
    t : float
        Time, ``t >= 0``.  At ``t == 0`` the initial data are returned
        (left state for ``x < x0``, right state for ``x >= x0``).
    left, right : sequence of 3 floats, optional
        Initial primitive states ``(rho, u, p)`` for ``x < x0`` and
        ``x >= x0``.  Densities and pressures must be non-negative; a state
        with ``rho == 0`` must have ``p == 0`` and is vacuum (its velocity is
        then irrelevant for ``t > 0``).  The defaults are Sod's shock tube,
        Toro's test 1.
    gamma : float, optional
        Ratio of specific heats, ``gamma > 1``.  Default 1.4.
    x0 : float, optional
        Position of the initial discontinuity.  Default 0.

    Returns
    -------
    RiemannSolution
        Named tuple of float arrays ``rho, u, p, e`` with the shape of ``x``;
        ``e`` is the specific internal energy :math:`p/((\gamma-1)\rho)`,
        0 where :math:`\rho = 0`.

    Raises
    ------
    ValueError
        If ``t < 0``; if ``t``, ``x0`` or any ``x`` is not finite; or on
        invalid states or ``gamma`` (see :func:`star_state`).

    Notes
    -----
    The solution is sampled as a function of :math:`S = (x - x_0)/t`
    following Toro, section 4.5: points left of the contact
    (:math:`S \le u_*`) take the left state, the left star state or, inside
    a left rarefaction, the fan solution Toro (4.56); points right of it
    take the right state, the right star state or the fan Toro (4.63).
    Shock and rarefaction speeds are those returned by :func:`wave_speeds`.

    Vacuum (Toro, section 4.6) is sampled with :math:`\rho = p = e = 0`.
    Next to a single vacuum side, the velocity in the vacuum is that of the
    vacuum front (the escape speed :math:`u_L + 2c_L/(\gamma-1)` or
    :math:`u_R - 2c_R/(\gamma-1)`); in a vacuum generated between two
    rarefactions it is :math:`S` itself, which joins continuously the
    velocities at the two fronts.

    Examples
    --------
    >>> import numpy as np
    >>> x = np.array([-0.4, 0.0, 0.4])
    >>> rho, u, p, e = exact_solution(x, 0.2, left=(1, 0, 1),
    ...                               right=(0.125, 0, 0.1), gamma=1.4, x0=0.0)
    >>> np.round(rho, 5)
    array([1.     , 0.42632, 0.125  ])
    """
    gamma = _check_gamma(gamma)
    left = _check_state(left, "left")
    right = _check_state(right, "right")
    x, t, x0 = _check_points(x, t, x0)
    if t == 0.0:
        rho, u, p = _initial_data(x, x0, left, right)
    else:
        star = _star(left, right, gamma)
        speeds = _wave_speeds(left, right, gamma, star)
        rho, u, p = _sample((x - x0) / t, left, right, gamma, star, speeds)
    rho = np.asarray(rho, dtype=float)
    u = np.asarray(u, dtype=float)
    p = np.asarray(p, dtype=float)
    return RiemannSolution(rho, u, p, _internal_energy(rho, p, gamma))

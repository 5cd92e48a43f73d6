"""Shock-tube scenes (Project 1)."""
from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Sequence

import numpy as np

from sphcourse.exact.riemann import exact_solution
from sphcourse.scenes._params import _did_you_mean, _in_units, _number
from sphcourse.solver.engine import Particles, Scene, SceneError, Snapshots, TimeControl
from sphcourse.solver.kernels import get_kernel
from sphcourse.solver.resources import check_memory

__all__ = ["shock_tube", "shock_tube_effects", "BOUNDARIES", "sod_lab", "sod_lab_inviscid", "sod",
           "SOD_LAB_DEFAULTS", "SOD_LAB_INVISCID_DEFAULTS", "SOD_DEFAULTS", "TABLE1_LEFT", "TABLE1_RIGHT",
           "SOD_LEFT", "SOD_RIGHT"]


def _state3(side: str, state: object) -> tuple[float, float, float]:
    """A shock-tube state (rho, u, p) of three finite numbers."""
    try:
        values = tuple(state)
    except TypeError:
        values = ()
    if len(values) != 3:
        raise SceneError(f"the {side} state must be three numbers (rho, u, p), got {state!r}")
    return tuple(_number(f"{side} state {k}", v) for k, v in zip(("rho", "u", "p"), values, strict=True))


def shock_tube_effects(gamma: float, sound_speed: str = "manual", viscosity: dict | None = None,
                       adaptive_h: dict | None = None, walls: dict | None = None,
                       conductivity: dict | None = None) -> list[tuple[str, dict]]:
    """The effect list of a 1-D shock tube, in the order the engine runs them.

    Density by summation, (optionally) the adaptive smoothing length, the ideal-gas
    EOS, the pressure force, (optionally) Monaghan viscosity, (optionally) the artificial
    conductivity and (optionally, last) the wall particles' boundary effect. (The
    conductivity comes after the viscosity so that the pressure force and the viscosity
    stay neighbours, which the engine runs in one pair loop.)

    Parameters
    ----------
    gamma : float
        Adiabatic index of the ideal gas.
    sound_speed : str
        The EOS's sound-speed form (``"manual"`` or ``"adiabatic"``).
    viscosity : dict, optional
        Parameters of ``monaghan_viscosity`` (``alpha``, ``beta``, ``eps``); None: no viscosity.
    adaptive_h : dict, optional
        Parameters of ``adaptive_h`` (``eta``, ``h_max``); None: constant h.
    walls : dict, optional
        Parameters of ``fixed_walls`` (``first``, ``last``: the numbers of wall particles at
        the start and the end of the particle list); None: free ends.
    conductivity : dict, optional
        Parameters of ``artificial_conductivity`` (``alpha_u``); None: none (the manual's scheme).

    Returns
    -------
    list of (str, dict)
        Effect name and parameters, as :class:`~sphcourse.solver.engine.Scene` takes them.
    """
    effects = [("density_summation", {})]
    if adaptive_h is not None:
        effects.append(("adaptive_h", adaptive_h))
    effects += [("ideal_gas", {"gamma": gamma, "sound_speed": sound_speed}), ("pressure_force", {})]
    if viscosity is not None:
        effects.append(("monaghan_viscosity", viscosity))
    if conductivity is not None:
        effects.append(("artificial_conductivity", conductivity))
    if walls is not None:                    # last: it zeroes what the effects before it added
        effects.append(("fixed_walls", walls))
    return effects


#: the tube-end treatments of :func:`shock_tube`
BOUNDARIES = ("free", "fixed")


def _check_boundary(boundary):
    """``boundary`` if it is one of :data:`BOUNDARIES`, else a SceneError naming them."""
    if isinstance(boundary, str) and boundary in BOUNDARIES:
        return boundary
    hint = _did_you_mean(boundary, BOUNDARIES)
    raise SceneError(f"unknown boundary {boundary!r}; known: {', '.join(BOUNDARIES)} (free ends as in the "
                     f"manual, or fixed wall particles){hint}")


def _wall_layers(support, h_reach, dx):
    """Layers of wall particles at spacing ``dx`` for a wall of depth 2 x support x ``h_reach``.

    The gas particle at the end reaches one support into the wall; the wall particles it
    reaches need a full support of wall particles behind them for their summed density
    to be the end state's. ``h_reach`` is the largest h a particle there can take.
    """
    return int(math.ceil(2.0 * support * h_reach / dx * (1.0 - 1e-12)))


def _walls(x_fluid, dx_l, dx_r, k_l, k_r):
    """Positions of ``k_l`` and ``k_r`` wall particles beyond the gas's end particles, on its lattice."""
    return x_fluid[0] - dx_l * np.arange(k_l, 0, -1), x_fluid[-1] + dx_r * np.arange(1, k_r + 1)


def _kernel_support(kernel):
    """The support of ``kernel`` in units of h (2 where the name is unknown: the Scene refuses it)."""
    try:
        return get_kernel(kernel).support
    except ValueError:
        return 2.0


def _check_tube(left, right, x_min, x_max, eta, gamma, n_left, viscosity, variable_h, boundary):
    """The checked states and numbers of :func:`shock_tube` (a SceneError for any that is wrong)."""
    (rho_l, u_l, p_l), (rho_r, u_r, p_r) = _state3("left", left), _state3("right", right)
    x_min, x_max, eta, gamma = (_number(k, v) for k, v in
                                (("x_min", x_min), ("x_max", x_max), ("eta", eta), ("gamma", gamma)))
    if not gamma > 1:
        raise SceneError(f"gamma must be > 1, got {gamma!r}")
    for flag, value in (("viscosity", viscosity), ("variable_h", variable_h)):
        if not isinstance(value, (bool, np.bool_)):
            raise SceneError(f"{flag} must be True or False, got {value!r}")
    if not (isinstance(n_left, (int, np.integer)) and not isinstance(n_left, bool) and n_left > 0):
        raise SceneError(f"n_left must be a positive integer, got {n_left!r}")
    if not (rho_l > 0 and rho_r > 0 and p_l >= 0 and p_r >= 0):
        raise SceneError("shock tube states need positive density and non-negative pressure")
    if not x_min < 0 < x_max:
        raise SceneError("the tube must contain the membrane at x = 0 (x_min < 0 < x_max)")
    if not eta > 0:
        raise SceneError(f"eta must be positive, got {eta!r}")
    _check_boundary(boundary)
    return (rho_l, u_l, p_l), (rho_r, u_r, p_r), x_min, x_max, eta, gamma


def _time_control(dt, n_steps, t_end, cfl):
    """The tube's TimeControl: adaptive with ``cfl``, else fixed ``dt`` to ``t_end`` or for ``n_steps``."""
    if cfl is not None:
        return TimeControl(cfl=cfl, t_end=t_end if t_end is not None else dt * n_steps)
    if t_end is not None:
        return TimeControl(dt=dt, t_end=t_end)
    return TimeControl(dt=dt, n_steps=n_steps)


def _tube_meta(l_state, r_state, gamma, x, n_walls, h, variable_h, eta, dx_l, dx_r, n_left, n_right, m,
               boundary):
    """The scene's meta data: the states, the lattice, and what the comparison window needs.

    ``x_min`` and ``x_max`` are the gas's end particles (the walls lie beyond them),
    ``c_left`` and ``c_right`` the adiabatic sound speeds sqrt(gamma p / rho) of the end
    states (the speed at which the gas learns of its ends), ``h_left`` and ``h_right`` the
    smoothing lengths of the end states.
    """
    k_l, k_r = n_walls
    gas = x[k_l:x.size - k_r]
    return {"left": list(l_state), "right": list(r_state), "gamma": gamma,
            "h": "variable" if variable_h else h, "eta": eta, "dx_left": dx_l, "dx_right": dx_r,
            "n_left": int(n_left), "n_right": n_right, "m": m, "boundary": boundary,
            "x_min": float(gas[0]), "x_max": float(gas[-1]),
            "c_left": math.sqrt(gamma * l_state[2] / l_state[0]),
            "c_right": math.sqrt(gamma * r_state[2] / r_state[0]),
            "h_left": float(eta * dx_l if variable_h else h),
            "h_right": float(eta * dx_r if variable_h else h),
            "n_wall_left": k_l, "n_wall_right": k_r}


def _fixed_steps(dt, n_steps, t_end, cfl):
    """The number of steps of a fixed-dt tube (0 when adaptive or not a valid time control)."""
    if cfl is not None:
        return 0
    if t_end is None:
        return int(n_steps) if isinstance(n_steps, (int, np.integer)) and n_steps > 0 else 0
    try:
        steps = float(t_end) / float(dt)
    except (TypeError, ValueError, ZeroDivisionError):
        return 0
    return int(min(steps, 1e18)) + 1 if np.isfinite(steps) and steps > 0 else 0


def _check_tube_memory(name, n_left, n_right, eta, dx_l, dx_r, variable_h, kernel, neighbours,
                       dt, n_steps, t_end, cfl, snapshot_every, n_walls=0):
    """Refuse a tube whose run would not fit in the available memory (before allocating it).

    ``n_walls`` wall particles are counted with the neighbours of the gas particles' average.
    """
    support = _kernel_support(kernel)
    if variable_h:                          # h = eta dx on each side: 2 support eta neighbours
        entries = 2.0 * support * eta * (n_left + n_right)
    else:                                   # one h = eta max(dx): more neighbours on the denser side
        h = eta * max(dx_l, dx_r)
        entries = 2.0 * support * h * (n_left / dx_l + n_right / dx_r)
    n = n_left + n_right + n_walls
    entries *= n / (n_left + n_right)
    steps = _fixed_steps(dt, n_steps, t_end, cfl)
    every = snapshot_every if isinstance(snapshot_every, (int, np.integer)) and snapshot_every > 0 else 0
    check_memory(f"scene {name!r} with n_left = {n_left} ({n} particles"
                 + (f", {steps} steps)" if steps else ")"), n, 1,
                 neighbours=entries / n, support=support,
                 search=neighbours if isinstance(neighbours, str) else "cell",
                 steps=steps, snapshots=steps // every + 2 if every else 0)


def shock_tube(left: Sequence[float], right: Sequence[float], n_left: int = 320, x_min: float = -0.6,
               x_max: float = 0.6, gamma: float = 1.4, eta: float = 1.3, viscosity: bool = True,
               alpha: float = 1.0, beta: float = 1.0, eps: float = 0.1, sound_speed: str = "manual",
               kernel: str = "cubic", integrator: str = "leapfrog", neighbours: str = "cell",
               dt: float = 0.005, n_steps: int = 40, t_end: float | None = None, cfl: float | None = None,
               name: str = "shock-tube", description: str = "", snapshot_every: int = 0,
               variable_h: bool = False, boundary: str = "free", conductivity: float = 0.0) -> Scene:
    """A 1-D shock tube of equal-mass particles, the membrane at x = 0.

    The left state ``(rho, u, p)`` fills ``x_min <= x < 0`` with ``n_left`` particles
    at spacing ``dx_L = -x_min / n_left`` (the first at ``x_min``); the right state
    fills ``0 < x <= x_max`` with spacing ``dx_R = dx_L rho_L / rho_R``, so all
    particles carry the same mass ``m = rho_L dx_L``. The constant smoothing length
    is Eqn. (10) on the coarser side, ``h = eta * max(dx_L, dx_R)``. Internal energy
    from the EOS, ``e = p / ((gamma - 1) rho)``. ``snapshot_every = k > 0`` keeps the
    state of every k-th step (for animations). ``variable_h=True`` adds the
    ``adaptive_h`` effect: h_i = eta (m_i / rho_i) from the latest density (Eqn. 10
    per particle), starting from each side's own spacing and capped at twice the
    constant h (the free ends of the tube would otherwise grow h without bound).

    ``boundary`` is what lies beyond the ends: ``"free"`` (the manual's: nothing, so each
    end is a free surface whose rarefaction runs into the tube at the sound speed) or
    ``"fixed"``: wall particles, on the same lattice beyond each end, holding the end
    state (its density, internal energy and velocity: at rest for every tube of the
    course), to a depth of twice the kernel support of the largest h a particle there can
    take; the ``fixed_walls`` effect zeroes their rates, so the gas next to them sees an
    unending tube until a wave arrives. The wall particles come first (left) and last
    (right) in the particle list; ``meta`` counts them (``n_wall_left``,
    ``n_wall_right``) and records what :func:`sphcourse.course.analysis.valid_window`
    needs: the gas's extent ``x_min``, ``x_max``, the end states' sound speeds
    ``c_left``, ``c_right``, their smoothing lengths and the ``boundary``.

    ``conductivity = alpha_u > 0`` adds Price's (2008) artificial conductivity of the
    internal energy (``artificial_conductivity``), which smooths the pressure blip at the
    contact; 0, the default, is the manual's scheme.
    """
    l_state, r_state, x_min, x_max, eta, gamma = _check_tube(left, right, x_min, x_max, eta, gamma,
                                                             n_left, viscosity, variable_h, boundary)
    conductivity = _in_units("conductivity", conductivity, strict=False)
    dx_l = -x_min / n_left
    m = l_state[0] * dx_l
    dx_r = m / r_state[0]
    n_right = int(round(x_max / dx_r))
    if n_right < 1:
        raise SceneError("the right-hand side holds no particle")
    h_const = eta * max(dx_l, dx_r)
    h_reach = 2.0 * h_const if variable_h else h_const        # adaptive_h caps h at 2 eta max(dx)
    support = _kernel_support(kernel)
    n_walls = ((_wall_layers(support, h_reach, dx_l), _wall_layers(support, h_reach, dx_r))
               if boundary == "fixed" else (0, 0))
    _check_tube_memory(name, n_left, n_right, eta, dx_l, dx_r, variable_h, kernel, neighbours,
                       dt, n_steps, t_end, cfl, snapshot_every, sum(n_walls))
    x = np.concatenate([x_min + dx_l * np.arange(n_left), dx_r * np.arange(1, n_right + 1)])
    if boundary == "fixed":
        x_wl, x_wr = _walls(x, dx_l, dx_r, *n_walls)
        x = np.concatenate([x_wl, x, x_wr])
    left_side = x < 0
    v = np.where(left_side, l_state[1], r_state[1])
    e = np.where(left_side, l_state[2] / ((gamma - 1) * l_state[0]), r_state[2] / ((gamma - 1) * r_state[0]))
    h = h_const if not variable_h else eta * np.where(left_side, dx_l, dx_r)
    effects = shock_tube_effects(
        gamma, sound_speed,
        viscosity={"alpha": alpha, "beta": beta, "eps": eps} if viscosity else None,
        adaptive_h={"eta": eta, "h_max": h_reach} if variable_h else None,
        walls={"first": n_walls[0], "last": n_walls[1]} if boundary == "fixed" else None,
        conductivity={"alpha_u": conductivity} if conductivity > 0 else None)

    def exact(xq, t):
        return exact_solution(xq, t, left=l_state, right=r_state, gamma=gamma, x0=0.0)

    return Scene(name, Particles(x=x, v=v, m=m, h=h, e=e), effects, _time_control(dt, n_steps, t_end, cfl),
                 integrator=integrator, kernel=kernel, neighbours=neighbours,
                 description=description, exact=exact,
                 outputs=Snapshots(every=snapshot_every) if snapshot_every else None,
                 meta=_tube_meta(l_state, r_state, gamma, x, n_walls, h_const, variable_h, eta, dx_l, dx_r,
                                 n_left, n_right, m, boundary))


TABLE1_LEFT = (1.0, 0.0, 1.0)            # rho, v, p (e = 2.5)


TABLE1_RIGHT = (0.25, 0.0, 0.1795)       # rho, v, p (e = 1.795)


SOD_LEFT = (1.0, 0.0, 1.0)


SOD_RIGHT = (0.125, 0.0, 0.1)


# --- the scenes: one defaults dict each, built by one factory ---------------------------
# The order of the keys is the order ``make_scene`` lists the known parameters in.

#: the artificial-viscosity settings of the viscous tubes (Monaghan, varphi = eps h_ij)
_VISCOSITY_DEFAULTS = {"alpha": 1.0, "beta": 1.0, "eps": 0.1}

#: the numerical settings every shock-tube scene has
_NUMERICS_DEFAULTS = {"sound_speed": "manual", "kernel": "cubic", "integrator": "leapfrog",
                      "neighbours": "cell", "dt": 0.005, "n_steps": 40, "t_end": None, "cfl": None,
                      "snapshot_every": 0, "variable_h": False, "boundary": "free", "conductivity": 0.0}

#: settings of ``sod-lab`` and their defaults
SOD_LAB_DEFAULTS = {"n_left": 320, "gamma": 1.4, "eta": 2.0, **_VISCOSITY_DEFAULTS, **_NUMERICS_DEFAULTS}

#: settings of ``sod-lab-inviscid`` and their defaults (no viscosity parameters)
SOD_LAB_INVISCID_DEFAULTS = {"n_left": 320, "gamma": 1.4, "eta": 2.0, **_NUMERICS_DEFAULTS}

#: settings of ``sod`` and their defaults
SOD_DEFAULTS = {"n_left": 320, "gamma": 1.4, "eta": 1.3, **_VISCOSITY_DEFAULTS, **_NUMERICS_DEFAULTS}


def _annotation(default: object) -> str:
    """The type a setting takes, read off its default (None: an optional number)."""
    return "float | None" if default is None else type(default).__name__


def _parameters_section(defaults: dict[str, object]) -> str:
    """A numpydoc Parameters/Returns section listing ``defaults``."""
    lines = ["Each setting is the :func:`shock_tube` parameter of that name.", "",
             "Parameters", "----------"]
    lines += [f"{key} : {_annotation(default)}, default {default!r}" for key, default in defaults.items()]
    return "\n".join([*lines, "", "Returns", "-------", "Scene", "    The scene, ready for ``run``."])


def _tube_scene(name: str, left: tuple[float, float, float], right: tuple[float, float, float],
                defaults: dict[str, object], *, viscosity: bool, description: str,
                summary: str) -> Callable[..., Scene]:
    """A scene factory: :func:`shock_tube` with the states, name and viscosity switch fixed.

    The factory takes exactly the settings in ``defaults`` (its signature, read by
    the scene registry, lists them with their defaults) and refuses any other
    keyword with a TypeError, as a plain function would.

    Parameters
    ----------
    name : str
        Scene name (``python -m sphcourse run NAME``); the factory's Python name is
        ``name`` with ``-`` replaced by ``_``.
    left, right : tuple of float
        The (rho, u, p) states either side of the membrane.
    defaults : dict
        Setting name -> default value, passed on to :func:`shock_tube`.
    viscosity : bool
        Whether the tube has Monaghan viscosity.
    description, summary : str
        The scene's one-line description, and the docstring's text above the
        generated parameter list.

    Returns
    -------
    callable
        ``factory(**settings) -> Scene``.
    """
    py_name = name.replace("-", "_")
    signature = inspect.Signature(
        [inspect.Parameter(key, inspect.Parameter.POSITIONAL_OR_KEYWORD, default=default,
                           annotation=_annotation(default)) for key, default in defaults.items()],
        return_annotation="Scene")

    def factory(*args: object, **settings: object) -> Scene:
        try:
            bound = signature.bind(*args, **settings)
        except TypeError as exc:
            raise TypeError(f"{py_name}() {exc}") from None
        bound.apply_defaults()
        return shock_tube(left, right, viscosity=viscosity, name=name, description=description,
                          **bound.arguments)

    factory.__name__ = factory.__qualname__ = py_name
    factory.__module__ = __name__
    factory.__signature__ = signature
    factory.__doc__ = summary.rstrip() + "\n\n" + _parameters_section(defaults)
    return factory


sod_lab = _tube_scene(
    "sod-lab", TABLE1_LEFT, TABLE1_RIGHT, SOD_LAB_DEFAULTS, viscosity=True,
    description="manual Table 1: 320+80 particles, dt=0.005 x 40, viscosity on",
    summary="""The manual's Table 1 with Monaghan viscosity (alpha = beta = 1, varphi = 0.1 h_ij).

The constant smoothing length is Eqn. (10) on the coarser (right) side,
h = eta * dx_R, with eta = 2 (h = 0.015 m): with the manual's fixed dt = 0.005
and viscosity on, eta = 1.3 and 1.5 go unstable within 10 steps (the viscous
time-step limit h / (c + 1.2 (alpha c + beta max|phi|)) falls below dt), eta = 2
runs cleanly. Smaller eta needs a smaller dt or ``cfl=0.3``.
""")

sod_lab_inviscid = _tube_scene(
    "sod-lab-inviscid", TABLE1_LEFT, TABLE1_RIGHT, SOD_LAB_INVISCID_DEFAULTS, viscosity=False,
    description="manual Table 1 without artificial viscosity (Pi = 0)",
    summary="The manual's Table 1 with Pi = 0: the unphysical oscillations.")

sod = _tube_scene(
    "sod", SOD_LEFT, SOD_RIGHT, SOD_DEFAULTS, viscosity=True,
    description="classic Sod states of Eqn. (1), equal-mass particles, viscosity on",
    summary="Sod's classic states (manual Eqn. 1): rho_R = 0.125, p_R = 0.1, viscosity on.")

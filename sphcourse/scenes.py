"""Built-in scenes, each a factory with keyword parameters (``--set name=value`` on the CLI).

``sod-lab``
    The manual's Table 1 exactly: 320 + 80 particles of mass 0.001875 on
    -0.6 <= x <= 0.6, gamma = 1.4, dt = 0.005 for 40 steps, constant
    h = 2 dx_R = 0.015 m, cubic spline, Monaghan viscosity on.
``sod-lab-inviscid``
    The same with Pi = 0 (no artificial viscosity).
``sod``
    The classic states of the manual's Eqn. (1), rho_R = 0.125, p_R = 0.1, with
    equal-mass particles (so eight times wider spacing on the right).
"""
from __future__ import annotations

import inspect
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .engine import Particles, Scene, SceneError, Snapshots, TimeControl
from .riemann import exact_solution

__all__ = ["SCENES", "get_scene", "make_scene", "shock_tube", "sod_lab", "sod_lab_inviscid", "sod"]


def _number(name, value):
    """``value`` as a finite float, or a SceneError naming the parameter."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise SceneError(f"{name} must be a number, got {value!r}")
    if not np.isfinite(value):
        raise SceneError(f"{name} must be finite, got {value!r}")
    return float(value)


def _state3(side, state):
    """A shock-tube state (rho, u, p) of three finite numbers."""
    try:
        values = tuple(state)
    except TypeError:
        values = ()
    if len(values) != 3:
        raise SceneError(f"the {side} state must be three numbers (rho, u, p), got {state!r}")
    return tuple(_number(f"{side} state {k}", v) for k, v in zip(("rho", "u", "p"), values))


def shock_tube(left, right, n_left=320, x_min=-0.6, x_max=0.6, gamma=1.4, eta=1.3,
               viscosity=True, alpha=1.0, beta=1.0, eps=0.1, sound_speed="manual",
               kernel="cubic", integrator="leapfrog", neighbours="cell",
               dt=0.005, n_steps=40, t_end=None, cfl=None, name="shock-tube", description="",
               snapshot_every=0, variable_h=False):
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
    """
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
    dx_l = -x_min / n_left
    m = rho_l * dx_l
    dx_r = m / rho_r
    n_right = int(round(x_max / dx_r))
    if n_right < 1:
        raise SceneError("the right-hand side holds no particle")
    x = np.concatenate([x_min + dx_l * np.arange(n_left), dx_r * np.arange(1, n_right + 1)])
    left_side = x < 0
    v = np.where(left_side, u_l, u_r)
    e = np.where(left_side, p_l / ((gamma - 1) * rho_l), p_r / ((gamma - 1) * rho_r))
    h = eta * max(dx_l, dx_r) if not variable_h else eta * np.where(left_side, dx_l, dx_r)
    effects = [("density_summation", {}),
               *([("adaptive_h", {"eta": eta, "h_max": 2.0 * eta * max(dx_l, dx_r)})]
                 if variable_h else []),
               ("ideal_gas", {"gamma": gamma, "sound_speed": sound_speed}),
               ("pressure_force", {})]
    if viscosity:
        effects.append(("monaghan_viscosity", {"alpha": alpha, "beta": beta, "eps": eps}))
    if cfl is not None:
        time = TimeControl(cfl=cfl, t_end=t_end if t_end is not None else dt * n_steps)
    elif t_end is not None:
        time = TimeControl(dt=dt, t_end=t_end)
    else:
        time = TimeControl(dt=dt, n_steps=n_steps)
    l_state, r_state = (rho_l, u_l, p_l), (rho_r, u_r, p_r)

    def exact(xq, t):
        return exact_solution(xq, t, left=l_state, right=r_state, gamma=gamma, x0=0.0)

    return Scene(name, Particles(x=x, v=v, m=m, h=h, e=e), effects, time,
                 integrator=integrator, kernel=kernel, neighbours=neighbours,
                 description=description, exact=exact, window=(-0.4, 0.4),
                 outputs=Snapshots(every=snapshot_every) if snapshot_every else None,
                 meta={"left": list(l_state), "right": list(r_state), "gamma": gamma,
                       "h": "variable" if variable_h else h, "eta": eta, "dx_left": dx_l, "dx_right": dx_r,
                       "n_left": int(n_left), "n_right": n_right, "m": m})


TABLE1_LEFT = (1.0, 0.0, 1.0)            # rho, v, p (e = 2.5)
TABLE1_RIGHT = (0.25, 0.0, 0.1795)       # rho, v, p (e = 1.795)
SOD_LEFT = (1.0, 0.0, 1.0)
SOD_RIGHT = (0.125, 0.0, 0.1)


def sod_lab(n_left=320, gamma=1.4, eta=2.0, alpha=1.0, beta=1.0, eps=0.1, sound_speed="manual",
            kernel="cubic", integrator="leapfrog", neighbours="cell", dt=0.005, n_steps=40,
            t_end=None, cfl=None, snapshot_every=0, variable_h=False):
    """The manual's Table 1 with Monaghan viscosity (alpha = beta = 1, varphi = 0.1 h_ij).

    The constant smoothing length is Eqn. (10) on the coarser (right) side,
    h = eta * dx_R, with eta = 2 (h = 0.015 m): with the manual's fixed dt = 0.005
    and viscosity on, eta = 1.3 and 1.5 go unstable within 10 steps (the viscous
    time-step limit h / (c + 1.2 (alpha c + beta max|phi|)) falls below dt), eta = 2
    runs cleanly. Smaller eta needs a smaller dt or ``cfl=0.3``.
    """
    return shock_tube(TABLE1_LEFT, TABLE1_RIGHT, n_left=n_left, gamma=gamma, eta=eta,
                      viscosity=True, alpha=alpha, beta=beta, eps=eps, sound_speed=sound_speed,
                      kernel=kernel, integrator=integrator, neighbours=neighbours, dt=dt,
                      n_steps=n_steps, t_end=t_end, cfl=cfl, name="sod-lab",
                      snapshot_every=snapshot_every, variable_h=variable_h,
                      description="manual Table 1: 320+80 particles, dt=0.005 x 40, viscosity on")


def sod_lab_inviscid(n_left=320, gamma=1.4, eta=2.0, sound_speed="manual", kernel="cubic",
                     integrator="leapfrog", neighbours="cell", dt=0.005, n_steps=40, t_end=None,
                     cfl=None, snapshot_every=0, variable_h=False):
    """The manual's Table 1 with Pi = 0: the unphysical oscillations."""
    return shock_tube(TABLE1_LEFT, TABLE1_RIGHT, n_left=n_left, gamma=gamma, eta=eta,
                      viscosity=False, sound_speed=sound_speed, kernel=kernel, integrator=integrator,
                      neighbours=neighbours, dt=dt, n_steps=n_steps, t_end=t_end, cfl=cfl,
                      name="sod-lab-inviscid", snapshot_every=snapshot_every, variable_h=variable_h,
                      description="manual Table 1 without artificial viscosity (Pi = 0)")


def sod(n_left=320, gamma=1.4, eta=1.3, alpha=1.0, beta=1.0, eps=0.1, sound_speed="manual",
        kernel="cubic", integrator="leapfrog", neighbours="cell", dt=0.005, n_steps=40,
        t_end=None, cfl=None, snapshot_every=0, variable_h=False):
    """Sod's classic states (manual Eqn. 1): rho_R = 0.125, p_R = 0.1, viscosity on."""
    return shock_tube(SOD_LEFT, SOD_RIGHT, n_left=n_left, gamma=gamma, eta=eta, viscosity=True,
                      alpha=alpha, beta=beta, eps=eps, sound_speed=sound_speed, kernel=kernel,
                      integrator=integrator, neighbours=neighbours, dt=dt, n_steps=n_steps,
                      t_end=t_end, cfl=cfl, name="sod", snapshot_every=snapshot_every,
                      variable_h=variable_h,
                      description="classic Sod states of Eqn. (1), equal-mass particles, viscosity on")


@dataclass(frozen=True)
class SceneEntry:
    factory: Callable
    description: str

    def parameters(self):
        """Parameter name -> default value."""
        return {k: p.default for k, p in inspect.signature(self.factory).parameters.items()}


SCENES = {
    "sod-lab": SceneEntry(sod_lab, "Sod shock tube exactly as the manual's Table 1, viscosity on"),
    "sod-lab-inviscid": SceneEntry(sod_lab_inviscid, "Table 1 set-up with Pi = 0 (no artificial viscosity)"),
    "sod": SceneEntry(sod, "classic Sod states of Eqn. (1): rho_R = 0.125, p_R = 0.1"),
}


def get_scene(name):
    try:
        return SCENES[name]
    except (KeyError, TypeError):
        raise SceneError(f"unknown scene {name!r}; known scenes: {', '.join(sorted(SCENES))}") from None


def _parse_value(name, text, default):
    """Parse ``text`` for parameter ``name`` following the type of its default."""
    low = text.strip().lower()
    if isinstance(default, bool):
        if low in ("true", "1", "yes", "on"):
            return True
        if low in ("false", "0", "no", "off"):
            return False
        raise SceneError(f"parameter {name!r} expects true or false, got {text!r}")
    if default is None:          # optional numbers (t_end, cfl)
        if low in ("none", ""):
            return None
        try:
            return float(text)
        except ValueError:
            raise SceneError(f"parameter {name!r} expects a number or none, got {text!r}") from None
    if isinstance(default, int):
        try:
            return int(text)
        except ValueError:
            raise SceneError(f"parameter {name!r} expects an integer, got {text!r}") from None
    if isinstance(default, float):
        try:
            return float(text)
        except ValueError:
            raise SceneError(f"parameter {name!r} expects a number, got {text!r}") from None
    return text


def make_scene(name, settings=None, **overrides):
    """Build scene ``name``; ``settings`` maps parameter names to strings (from ``--set``).

    Unknown parameter names are refused with the list of known ones.
    """
    entry = get_scene(name)
    params = entry.parameters()
    kwargs = {}
    for key, text in (settings or {}).items():
        if key not in params:
            raise SceneError(f"scene {name!r} has no parameter {key!r}; "
                             f"known parameters: {', '.join(params)}")
        kwargs[key] = _parse_value(key, text, params[key])
    for key, value in overrides.items():
        if key not in params:
            raise SceneError(f"scene {name!r} has no parameter {key!r}; "
                             f"known parameters: {', '.join(params)}")
        kwargs[key] = value
    return entry.factory(**kwargs)


# --- Project 2: planets --------------------------------------------------------------
def _data_file(name):
    from pathlib import Path

    return str(Path(__file__).resolve().parent / "data" / name)


def planet_scene(planet, name, description, relax=False, gamma=2.0, eta=1.2, tau=0.5,
                 t_end=10.0, cfl=0.3, stop_fraction=1e-4, stop_after=3.0, gravity="brute",
                 theta=0.5, alpha=1.0, beta=2.0, energy_form="asymmetric"):
    """An isolated planet: variable h, ideal gas, pressure, viscosity and self-gravity.

    The pressure heating is in the asymmetric form by default (each particle heated
    by its own pressure, see :func:`sphcourse.effects.pressure.pressure_force`): with
    the manual's symmetric form the cold outer particles of a planet that expands
    after an impact are cooled below zero internal energy.

    Times (``tau``, ``t_end``, ``stop_after``) are in units of the dynamical time
    t_dyn = sqrt(R^3 / (G M)) of the planet (R: its outermost particle). With
    ``relax`` a damping effect (time ``tau``) is added and the run stops once
    E_kin < ``stop_fraction`` |E_pot| (not before ``stop_after``).
    """
    from .planets import G

    gamma, eta = _number("gamma", gamma), _number("eta", eta)
    if not (gamma > 1 and eta > 0):
        raise SceneError(f"planet scene needs gamma > 1 and eta > 0, got gamma = {gamma!r}, eta = {eta!r}")
    M = float(planet.m.sum())
    R = planet.radius()
    t_dyn = float(np.sqrt(R**3 / (G * M)))
    effects = [("density_h_solve", {"eta": eta}),
               ("ideal_gas", {"gamma": gamma, "sound_speed": "adiabatic"}),
               ("pressure_force", {"energy_form": energy_form}),
               ("monaghan_viscosity", {"alpha": alpha, "beta": beta}),
               ("self_gravity", {"method": gravity, "theta": theta})]
    if relax:
        effects.append(("damping", {"tau": tau * t_dyn}))
        time = TimeControl(cfl=cfl, t_end=t_end * t_dyn, stop_kinetic_fraction=stop_fraction,
                           stop_after=stop_after * t_dyn)
    else:
        time = TimeControl(cfl=cfl, t_end=t_end * t_dyn)
    return Scene(name, planet.to_particles(gamma, eta), effects, time, description=description,
                 meta={"t_dyn": t_dyn, "M": M, "R": R, "n": planet.n, "gamma": gamma})


def planet_relax(file="Planet1035.dat", gamma=2.0, eta=1.2, tau=0.5, t_end=30.0, cfl=0.3,
                 stop_fraction=1e-4, stop_after=3.0, gravity="brute", theta=0.5,
                 energy_form="asymmetric", n=0):
    """Relax a Planet file with damping until E_kin < stop_fraction |E_pot|.

    ``file`` is a path, or the name of a planet shipped with the course
    (``Planet1035.dat``, ``Planet5923.dat``). With ``n > 0`` a Jupiter-like
    polytrope of about ``n`` particles is generated instead
    (:func:`sphcourse.planets.make_planet`, SEA placement) and ``file`` is ignored.
    """
    from pathlib import Path

    from .planets import make_planet, read_planet

    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise SceneError(f"n must be a non-negative integer (0: use the file), got {n!r}")
    if n > 0:
        if n < 50:
            raise SceneError(f"n = {n} is too few particles for a planet (at least 50)")
        planet = make_planet(int(n))
        label = f"a generated {planet.n}-particle polytrope"
    else:
        path = file if Path(file).exists() else _data_file(file)
        if not Path(path).exists():
            raise SceneError(f"no planet file {file!r} (shipped: {', '.join(shipped_planets())})")
        planet = read_planet(path)
        label = Path(path).name
    return planet_scene(planet, "planet-relax",
                        f"relax {label} with damping (tau = {tau} t_dyn)", relax=True,
                        gamma=gamma, eta=eta, tau=tau, t_end=t_end, cfl=cfl,
                        stop_fraction=stop_fraction, stop_after=stop_after, gravity=gravity, theta=theta,
                        energy_form=energy_form)


SCENES["planet-relax"] = SceneEntry(
    planet_relax, "relax a shipped (or given) Planet file with damping and self-gravity")


def planet_evolve(file="Planet1035.dat", gamma=2.0, eta=1.2, t_end=10.0, cfl=0.3, gravity="brute",
                  theta=0.5, energy_form="asymmetric"):
    """A Planet file left alone (no damping) for ``t_end`` dynamical times.

    ``file`` is a path, or the name of a planet shipped with the course; shipped
    planets are read as generated (use ``relaxed/Planet1035.dat`` for the relaxed one).
    """
    from pathlib import Path

    from .planets import read_planet

    path = file if Path(file).exists() else _data_file(file)
    if not Path(path).exists():
        raise SceneError(f"no planet file {file!r} (shipped: {', '.join(shipped_planets())})")
    return planet_scene(read_planet(path), "planet-evolve", f"{Path(path).name} left alone (no damping)",
                        relax=False, gamma=gamma, eta=eta, t_end=t_end, cfl=cfl, gravity=gravity, theta=theta,
                        energy_form=energy_form)


SCENES["planet-evolve"] = SceneEntry(
    planet_evolve, "a Planet file evolved without damping (it oscillates unless relaxed)")


def shipped_planets():
    """Names of the Planet files that ship with the course (relative to sphcourse/data)."""
    from pathlib import Path

    root = Path(_data_file(""))
    return sorted(str(p.relative_to(root)) for p in root.rglob("Planet*.dat"))


def mutual_escape_speed(M1, R1, M2, R2):
    r"""Mutual escape speed at contact, :math:`v_\mathrm{esc} = \sqrt{2G(M_1+M_2)/(R_1+R_2)}`."""
    from .planets import G

    return float(np.sqrt(2.0 * G * (M1 + M2) / (R1 + R2)))


def collision_scene(planet, v_rel=None, impact_parameter=0.0, separation=1.5, spin_period=None,
                    t_end=3.0, cfl=0.3, gamma=2.0, eta=1.2, gravity="brute", theta=0.5,
                    name="planet-collision", energy_form="asymmetric"):
    r"""Two copies of ``planet`` sent at each other, in their centre-of-mass frame.

    The planets (radius R each, from the outermost particle) start ``separation``
    (R1 + R2) apart along x, offset by ``impact_parameter`` (R1 + R2) along y, and
    approach with relative speed ``v_rel`` (default: their mutual escape speed at
    contact, :func:`mutual_escape_speed`). ``spin_period`` T (s) adds
    :math:`\mathbf v = \boldsymbol\omega\times\mathbf r` with :math:`\boldsymbol\omega = (0, 0, 2\pi/T)`
    about each planet's centre. ``t_end`` is in units of the time to contact at v_rel.
    """
    from .engine import Particles, Scene, TimeControl

    M = float(planet.m.sum())
    com = (planet.m[:, None] * planet.x).sum(axis=0) / M
    x0 = planet.x - com
    v0 = planet.v - (planet.m[:, None] * planet.v).sum(axis=0) / M
    R = float(np.max(np.linalg.norm(x0, axis=1)))
    if not (separation > 0 and impact_parameter >= 0):
        raise SceneError("separation must be > 0 and impact_parameter >= 0")
    v = mutual_escape_speed(M, R, M, R) if v_rel is None else _number("v_rel", v_rel)
    if not v >= 0:
        raise SceneError(f"v_rel must be >= 0, got {v_rel!r}")
    if spin_period is not None:
        if not spin_period > 0:
            raise SceneError(f"spin_period must be > 0, got {spin_period!r}")
        omega = np.array([0.0, 0.0, 2.0 * np.pi / float(spin_period)])
        v0 = v0 + np.cross(omega, x0)
    d = separation * 2 * R
    b = impact_parameter * 2 * R
    shift = np.array([d / 2, b / 2, 0.0])
    kick = np.array([v / 2, 0.0, 0.0])
    x = np.concatenate([x0 - shift, x0 + shift])
    vel = np.concatenate([v0 + kick, v0 - kick])
    m = np.concatenate([planet.m, planet.m])
    rho = np.concatenate([planet.rho, planet.rho])
    p = np.concatenate([planet.p, planet.p])
    particles = Particles(x=x, v=vel, m=m, h=eta * np.cbrt(m / rho), e=p / ((gamma - 1) * rho))
    t_contact = max(d - 2 * R, 0.0) / v if v > 0 else 1.0
    effects = [("density_h_solve", {"eta": eta}),
               ("ideal_gas", {"gamma": gamma, "sound_speed": "adiabatic"}),
               ("pressure_force", {"energy_form": energy_form}),
               ("monaghan_viscosity", {"alpha": 1.0, "beta": 2.0}),
               ("self_gravity", {"method": gravity, "theta": theta})]
    return Scene(name, particles, effects, TimeControl(cfl=cfl, t_end=t_end * t_contact),
                 description=f"two {planet.n}-particle planets, v_rel = {v:.4g} m/s, "
                             f"b = {impact_parameter} (R1+R2)",
                 meta={"v_rel": v, "v_esc": mutual_escape_speed(M, R, M, R), "R": R, "M": M,
                       "impact_parameter": impact_parameter, "t_contact": t_contact,
                       "spin_period": spin_period})


def planet_collision(file="relaxed/Planet1035.dat", v_rel_over_escape=1.0, impact_parameter=0.0,
                     separation=1.5, spin_period=None, t_end=3.0, cfl=0.3, gravity="brute",
                     theta=0.5, energy_form="asymmetric"):
    """Two copies of a Planet file colliding at ``v_rel_over_escape`` times the escape speed.

    The default ``file`` is the relaxed 1035-particle planet that ships with the course
    (``relaxed/Planet1035.dat``, made by ``python -m sphcourse run planet-relax``); a
    path to any Planet file works (relax it first).
    """
    from pathlib import Path

    from .planets import read_planet

    path = file if Path(file).exists() else _data_file(file)
    if not Path(path).exists():
        raise SceneError(f"no planet file {file!r} (shipped: {', '.join(shipped_planets())})")
    planet = read_planet(path)
    M = float(planet.m.sum())
    R = planet.radius()
    v = _number("v_rel_over_escape", v_rel_over_escape) * mutual_escape_speed(M, R, M, R)
    return collision_scene(planet, v_rel=v, impact_parameter=impact_parameter, separation=separation,
                           spin_period=spin_period, t_end=t_end, cfl=cfl, gravity=gravity, theta=theta,
                           energy_form=energy_form)


SCENES["planet-collision"] = SceneEntry(
    planet_collision, "two planets from a Planet file colliding at (a multiple of) the escape speed")
SCENES["collision"] = SceneEntry(planet_collision, "the same as planet-collision (the lab's name for it)")

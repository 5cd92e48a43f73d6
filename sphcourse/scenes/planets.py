"""Planet scenes (Project 2): relaxation, an isolated planet, collisions."""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from sphcourse.constants import G
from sphcourse.io.planet_file import Planet, PlanetEquilibriumWarning, read_planet
from sphcourse.scenes._params import _in_units, _number
from sphcourse.scenes.initial_conditions import PLANET_CANDIDATES, make_planet, sea_count
from sphcourse.solver.engine import Particles, Scene, SceneError, TimeControl
from sphcourse.solver.resources import check_memory

__all__ = ["data_file", "planet_effects", "planet_scene", "planet_relax", "planet_evolve", "shipped_planets",
           "mutual_escape_speed", "collision_scene", "planet_collision"]


# --- Project 2: planets --------------------------------------------------------------
def data_file(name: str) -> str:
    """Path of a Planet file shipped with the course (``name`` relative to ``sphcourse/data``)."""
    return str(Path(__file__).resolve().parent.parent / "data" / name)


def _planet_path(file: str) -> str:
    """``file`` if it exists, else the shipped Planet file of that name; a SceneError if neither."""
    path = file if Path(file).exists() else data_file(file)
    if not Path(path).exists():
        raise SceneError(f"no planet file {file!r} (shipped: {', '.join(shipped_planets())})")
    return path


def planet_effects(gamma: float = 2.0, eta: float = 1.2, gravity: str = "brute", theta: float = 0.5,
                   energy_form: str = "asymmetric", alpha: float = 1.0,
                   beta: float = 2.0) -> list[tuple[str, dict]]:
    """The effect list of a self-gravitating planet (also of two colliding ones).

    Density with the smoothing length solved per particle (Eqn. 10), the ideal-gas
    EOS with the adiabatic sound speed, the pressure force, Monaghan viscosity and
    self-gravity, in the order the engine runs them.

    Parameters
    ----------
    gamma, eta : float
        Adiabatic index; smoothing-length factor of Eqn. (10).
    gravity : str
        Self-gravity method (``"brute"`` or ``"tree"``), with opening angle ``theta``.
    theta : float
        Opening angle of the tree (ignored by ``"brute"``).
    energy_form : str
        Form of the pressure heating (see :func:`sphcourse.solver.effects.pressure.pressure_force`).
    alpha, beta : float
        Monaghan viscosity parameters.

    Returns
    -------
    list of (str, dict)
        Effect name and parameters, as :class:`~sphcourse.solver.engine.Scene` takes them.
    """
    return [("density_h_solve", {"eta": eta}),
            ("ideal_gas", {"gamma": gamma, "sound_speed": "adiabatic"}),
            ("pressure_force", {"energy_form": energy_form}),
            ("monaghan_viscosity", {"alpha": alpha, "beta": beta}),
            ("self_gravity", {"method": gravity, "theta": theta})]


def _check_planet_memory(what: str, n: int, eta: float, gravity: object) -> None:
    """Refuse a planet run of ``n`` particles that would not fit in the available memory."""
    check_memory(what, n, 3, eta=eta, solve_h=True, candidates=PLANET_CANDIDATES,
                 gravity="tree" if gravity == "tree" else "brute")


def planet_scene(planet: Planet, name: str, description: str, relax: bool = False, gamma: float = 2.0,
                 eta: float = 1.2, tau: float = 0.5, t_end: float = 10.0, cfl: float = 0.3,
                 stop_fraction: float = 1e-4, stop_after: float = 3.0, gravity: str = "brute",
                 theta: float = 0.5, alpha: float = 1.0, beta: float = 2.0,
                 energy_form: str = "asymmetric") -> Scene:
    """An isolated planet: variable h, ideal gas, pressure, viscosity and self-gravity.

    The pressure heating is in the asymmetric form by default (each particle heated
    by its own pressure, see :func:`sphcourse.solver.effects.pressure.pressure_force`): with
    the manual's symmetric form the cold outer particles of a planet that expands
    after an impact are cooled below zero internal energy.

    Times (``tau``, ``t_end``, ``stop_after``) are in units of the dynamical time
    t_dyn = sqrt(R^3 / (G M)) of the planet (R: its outermost particle). With
    ``relax`` a damping effect (time ``tau``) is added and the run stops once
    E_kin < ``stop_fraction`` |E_pot| (not before ``stop_after``). A bad time is
    refused in the units it was given in (``tau must be positive and finite, got
    -0.5 t_dyn``), and a planet whose run would not fit in the available
    memory with a :class:`~sphcourse.solver.resources.MemoryGuardError`.
    """
    gamma, eta = _number("gamma", gamma), _number("eta", eta)
    if not (gamma > 1 and eta > 0):
        raise SceneError(f"planet scene needs gamma > 1 and eta > 0, got gamma = {gamma!r}, eta = {eta!r}")
    t_end = _in_units("t_end", t_end, "t_dyn")
    if relax:
        tau = _in_units("tau", tau, "t_dyn")
        stop_after = _in_units("stop_after", stop_after, "t_dyn", strict=False)
    _check_planet_memory(f"scene {name!r} ({planet.n} particles)", planet.n, eta, gravity)
    M = float(planet.m.sum())
    R = planet.radius()
    t_dyn = float(np.sqrt(R**3 / (G * M)))
    effects = planet_effects(gamma, eta, gravity, theta, energy_form, alpha=alpha, beta=beta)
    if relax:
        effects.append(("damping", {"tau": tau * t_dyn}))
        time = TimeControl(cfl=cfl, t_end=t_end * t_dyn, stop_kinetic_fraction=stop_fraction,
                           stop_after=stop_after * t_dyn)
    else:
        time = TimeControl(cfl=cfl, t_end=t_end * t_dyn)
    return Scene(name, planet.to_particles(gamma, eta), effects, time, description=description,
                 meta={"t_dyn": t_dyn, "M": M, "R": R, "n": planet.n, "gamma": gamma})


def planet_relax(file: str = "Planet1035.dat", gamma: float = 2.0, eta: float = 1.2, tau: float = 0.5,
                 t_end: float = 30.0, cfl: float = 0.3, stop_fraction: float = 1e-4, stop_after: float = 3.0,
                 gravity: str = "brute", theta: float = 0.5, energy_form: str = "asymmetric",
                 n: int = 0) -> Scene:
    """Relax a Planet file with damping until E_kin < stop_fraction |E_pot|.

    ``file`` is a path, or the name of a planet shipped with the course
    (``Planet1035.dat``, ``Planet5923.dat``). With ``n > 0`` a Jupiter-like
    polytrope of about ``n`` particles is generated instead
    (:func:`sphcourse.scenes.initial_conditions.make_planet`, SEA placement) and ``file`` is ignored.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise SceneError(f"n must be a non-negative integer (0: use the file), got {n!r}")
    if n > 0:
        if n < 100:            # make_planet's own minimum
            raise SceneError(f"n = {n} is too few particles for a planet (at least 100)")
        eta = _number("eta", eta)
        _check_planet_memory(f"scene 'planet-relax' with n = {n}", sea_count(int(n)), eta, gravity)
        planet = make_planet(int(n))
        label = f"a generated {planet.n}-particle polytrope"
    else:
        path = _planet_path(file)
        with warnings.catch_warnings():      # a planet far from equilibrium is what relaxing is for
            warnings.simplefilter("ignore", PlanetEquilibriumWarning)
            planet = read_planet(path)
        label = Path(path).name
    return planet_scene(planet, "planet-relax",
                        f"relax {label} with damping (tau = {tau} t_dyn)", relax=True,
                        gamma=gamma, eta=eta, tau=tau, t_end=t_end, cfl=cfl,
                        stop_fraction=stop_fraction, stop_after=stop_after, gravity=gravity, theta=theta,
                        energy_form=energy_form)


def planet_evolve(file: str = "Planet1035.dat", gamma: float = 2.0, eta: float = 1.2, t_end: float = 10.0,
                  cfl: float = 0.3, gravity: str = "brute", theta: float = 0.5,
                  energy_form: str = "asymmetric") -> Scene:
    """A Planet file left alone (no damping) for ``t_end`` dynamical times.

    ``file`` is a path, or the name of a planet shipped with the course; shipped
    planets are read as generated (use ``relaxed/Planet1035.dat`` for the relaxed one).
    """
    path = _planet_path(file)
    return planet_scene(read_planet(path), "planet-evolve", f"{Path(path).name} left alone (no damping)",
                        relax=False, gamma=gamma, eta=eta, t_end=t_end, cfl=cfl, gravity=gravity, theta=theta,
                        energy_form=energy_form)


def shipped_planets() -> list[str]:
    """Names of the Planet files that ship with the course (relative to sphcourse/data)."""
    root = Path(data_file(""))
    return sorted(str(p.relative_to(root)) for p in root.rglob("Planet*.dat"))


def mutual_escape_speed(M1: float, R1: float, M2: float, R2: float) -> float:
    r"""Mutual escape speed at contact, :math:`v_\mathrm{esc} = \sqrt{2G(M_1+M_2)/(R_1+R_2)}`."""
    return float(np.sqrt(2.0 * G * (M1 + M2) / (R1 + R2)))


def collision_scene(planet: Planet, v_rel: float | None = None, impact_parameter: float = 0.0,
                    separation: float = 1.5, spin_period: float | None = None, t_end: float = 3.0,
                    cfl: float = 0.3, gamma: float = 2.0, eta: float = 1.2, gravity: str = "brute",
                    theta: float = 0.5, name: str = "planet-collision",
                    energy_form: str = "asymmetric") -> Scene:
    r"""Two copies of ``planet`` sent at each other, in their centre-of-mass frame.

    The planets (radius R each, from the outermost particle) start ``separation``
    (R1 + R2) apart along x, offset by ``impact_parameter`` (R1 + R2) along y, and
    approach with relative speed ``v_rel`` (default: their mutual escape speed at
    contact, :func:`mutual_escape_speed`). ``spin_period`` T (s) adds
    :math:`\mathbf v = \boldsymbol\omega\times\mathbf r` with :math:`\boldsymbol\omega = (0, 0, 2\pi/T)`
    about each planet's centre. ``t_end`` is in units of the time to contact at v_rel.
    """
    separation = _in_units("separation", separation, "(R1+R2)")
    impact_parameter = _in_units("impact_parameter", impact_parameter, "(R1+R2)", strict=False)
    t_end = _in_units("t_end", t_end, "t_contact")     # units of the time to contact
    _check_planet_memory(f"scene {name!r} (2 x {planet.n} particles)", 2 * planet.n, _number("eta", eta),
                         gravity)
    M = float(planet.m.sum())
    com = (planet.m[:, None] * planet.x).sum(axis=0) / M
    x0 = planet.x - com
    v0 = planet.v - (planet.m[:, None] * planet.v).sum(axis=0) / M
    R = float(np.max(np.linalg.norm(x0, axis=1)))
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
    effects = planet_effects(gamma, eta, gravity, theta, energy_form, alpha=1.0, beta=2.0)
    return Scene(name, particles, effects, TimeControl(cfl=cfl, t_end=t_end * t_contact),
                 description=f"two {planet.n}-particle planets, v_rel = {v:.4g} m/s, "
                             f"b = {impact_parameter} (R1+R2)",
                 meta={"v_rel": v, "v_esc": mutual_escape_speed(M, R, M, R), "R": R, "M": M,
                       "impact_parameter": impact_parameter, "t_contact": t_contact,
                       "spin_period": spin_period})


def planet_collision(file: str = "relaxed/Planet1035.dat", v_rel_over_escape: float = 1.0,
                     impact_parameter: float = 0.0, separation: float = 1.5, spin_period: float | None = None,
                     t_end: float = 3.0, cfl: float = 0.3, gravity: str = "brute", theta: float = 0.5,
                     energy_form: str = "asymmetric") -> Scene:
    """Two copies of a Planet file colliding at ``v_rel_over_escape`` times the escape speed.

    The default ``file`` is the relaxed 1035-particle planet that ships with the course
    (``relaxed/Planet1035.dat``, made by ``python -m sphcourse run planet-relax``); a
    path to any Planet file works (relax it first).
    """
    planet = read_planet(_planet_path(file))
    M = float(planet.m.sum())
    R = planet.radius()
    ratio = _number("v_rel_over_escape", v_rel_over_escape)
    if not ratio >= 0:                 # said in the unit it was given in, not in m/s
        raise SceneError(f"v_rel must be >= 0, got v_rel_over_escape = {ratio!r} v_esc")
    v = ratio * mutual_escape_speed(M, R, M, R)
    return collision_scene(planet, v_rel=v, impact_parameter=impact_parameter, separation=separation,
                           spin_period=spin_period, t_end=t_end, cfl=cfl, gravity=gravity, theta=theta,
                           energy_form=energy_form)

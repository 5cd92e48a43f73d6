"""Planet scenes (Project 2): relaxation, an isolated planet, collisions."""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from sphcourse.constants import DAY, JUPITER_MASS, JUPITER_RADIUS, G
from sphcourse.io.planet_file import Planet, PlanetEquilibriumWarning, measure_equilibrium, read_planet
from sphcourse.scenes._params import _in_units, _number
from sphcourse.scenes.initial_conditions import PLANET_CANDIDATES, make_planet, sea_count
from sphcourse.solver.engine import Particles, Scene, SceneError, TimeControl
from sphcourse.solver.resources import check_memory

__all__ = ["data_file", "planet_effects", "planet_scene", "planet_relax", "planet_evolve", "shipped_planets",
           "mutual_escape_speed", "collision_scene", "planet_collision", "planet_collision_24h",
           "SURFACE_DENSITY_FRACTION"]


# --- Project 2: planets --------------------------------------------------------------
#: the remnant's surface (for its radius, spin and shape at the end of a collision) lies where
#: its density has fallen to this fraction of the target's central density: for an n = 1
#: polytrope, rho / rho_c = sin(xi) / xi = 0.01 at 99.0 % of its radius
SURFACE_DENSITY_FRACTION = 0.01
#: Jupiter's rotation period (s): 0.41 d = 9.84 h
JUPITER_SPIN_PERIOD = 0.41 * DAY


def data_file(name: str) -> str:
    """Path of a Planet file shipped with the course (``name`` relative to ``sphcourse/data``)."""
    return str(Path(__file__).resolve().parent.parent / "data" / name)


def _planet_path(file: str) -> str:
    """``file`` if it exists, else the shipped Planet file of that name; a SceneError if neither."""
    path = file if Path(file).exists() else data_file(file)
    if not Path(path).exists():
        raise SceneError(f"no planet file {file!r} (shipped: {', '.join(shipped_planets())})")
    return path


def planet_effects(gamma: float = 2.0, eta: float = 1.2, gravity: str = "auto", theta: float = 0.5,
                   energy_form: str = "asymmetric", alpha: float = 1.0,
                   beta: float = 2.0, balsara: bool = False) -> list[tuple[str, dict]]:
    """The effect list of a self-gravitating planet (also of two colliding ones).

    Density with the smoothing length solved per particle (Eqn. 10), the ideal-gas
    EOS with the adiabatic sound speed, the pressure force, Monaghan viscosity and
    self-gravity, in the order the engine runs them.

    Parameters
    ----------
    gamma, eta : float
        Adiabatic index; smoothing-length factor of Eqn. (10).
    gravity : str
        Self-gravity method (``"brute"``, ``"tree"``, or ``"auto"``: the tree from
        :attr:`~sphcourse.solver.effects.gravity.SelfGravity.TREE_FROM_N` particles on),
        with opening angle ``theta``.
    theta : float
        Opening angle of the tree (ignored by ``"brute"``).
    energy_form : str
        Form of the pressure heating (see :func:`sphcourse.solver.effects.pressure.pressure_force`).
    alpha, beta : float
        Monaghan viscosity parameters.
    balsara : bool
        Balsara's switch on the viscosity (beyond the manual), which spares the shear of a
        spinning planet: adds ``velocity_gradients`` before the pressure force.

    Returns
    -------
    list of (str, dict)
        Effect name and parameters, as :class:`~sphcourse.solver.engine.Scene` takes them.
    """
    return [("density_h_solve", {"eta": eta}),
            ("ideal_gas", {"gamma": gamma, "sound_speed": "adiabatic"}),
            *([("velocity_gradients", {})] if balsara else []),
            ("pressure_force", {"energy_form": energy_form}),
            ("monaghan_viscosity", {"alpha": alpha, "beta": beta, **({"balsara": True} if balsara else {})}),
            ("self_gravity", {"method": gravity, "theta": theta})]


def _check_planet_memory(what: str, n: int, eta: float, gravity: object) -> None:
    """Refuse a planet run of ``n`` particles that would not fit in the available memory."""
    from sphcourse.solver.effects.gravity import SelfGravity

    tree = gravity == "tree" or (gravity == "auto" and n >= SelfGravity.TREE_FROM_N)
    check_memory(what, n, 3, eta=eta, solve_h=True, candidates=PLANET_CANDIDATES,
                 gravity="tree" if tree else "brute")


def planet_scene(planet: Planet, name: str, description: str, relax: bool = False, gamma: float = 2.0,
                 eta: float = 1.2, tau: float = 0.5, t_end: float = 10.0, cfl: float = 0.3,
                 stop_fraction: float = 1e-4, stop_after: float = 3.0, gravity: str = "auto",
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
                 gravity: str = "auto", theta: float = 0.5, energy_form: str = "asymmetric",
                 n: int = 0, mass: float = 1.0) -> Scene:
    """Relax a Planet file with damping until E_kin < stop_fraction |E_pot|.

    ``file`` is a path, or the name of a planet shipped with the course
    (``Planet1035.dat``, ``Planet5923.dat``). With ``n > 0`` a Jupiter-like
    polytrope of about ``n`` particles and ``mass`` Jupiter masses (its radius Jupiter's:
    that of every n = 1 polytrope with the shipped planets' K) is generated instead
    (:func:`sphcourse.scenes.initial_conditions.make_planet`, SEA placement) and ``file`` is
    ignored; ``mass`` is used only then (a relaxed impactor for ``planet-collision``).
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise SceneError(f"n must be a non-negative integer (0: use the file), got {n!r}")
    if n == 0 and mass != 1.0:
        raise SceneError(f"mass (M_J) sets the mass of a generated planet only (n > 0), got mass = {mass!r} "
                         f"with n = 0 (the file {file!r} has its own mass)")
    if n > 0:
        if n < 100:            # make_planet's own minimum
            raise SceneError(f"n = {n} is too few particles for a planet (at least 100)")
        eta = _number("eta", eta)
        _check_planet_memory(f"scene 'planet-relax' with n = {n}", sea_count(int(n)), eta, gravity)
        mass = _in_units("mass", mass, "M_J")
        planet = make_planet(int(n), M=mass * JUPITER_MASS)
        label = f"a generated {planet.n}-particle polytrope" + ("" if mass == 1.0 else f" of {mass:g} M_J")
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
                  cfl: float = 0.3, gravity: str = "auto", theta: float = 0.5,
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


def _centred(planet: Planet) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Positions and velocities about the centre of mass, mass and radius (outermost particle) of a planet."""
    M = float(planet.m.sum())
    x0 = planet.x - (planet.m[:, None] * planet.x).sum(axis=0) / M
    v0 = planet.v - (planet.m[:, None] * planet.v).sum(axis=0) / M
    return x0, v0, M, float(np.max(np.linalg.norm(x0, axis=1)))


def _omega(name: str, period: object) -> np.ndarray | None:
    r"""The angular velocity :math:`(0, 0, 2\pi/T)` (rad/s) of a spin period ``period`` T (s); None: no spin.

    A negative T spins the body the other way (about -z). Zero, a non-number or an
    infinite T is refused, echoed in seconds.
    """
    if period is None:
        return None
    if isinstance(period, (bool, np.bool_)) or not isinstance(period, (int, float, np.integer, np.floating)):
        raise SceneError(f"{name} must be a spin period in s (or None), got {period!r}")
    if not (np.isfinite(period) and period != 0):
        raise SceneError(f"{name} must be a non-zero finite period (negative: spin about -z), "
                         f"got {float(period)!r} s")
    return np.array([0.0, 0.0, 2.0 * np.pi / float(period)])


def _spins(spin_period: object, target_spin: object, impactor_spin: object) -> tuple:
    """The angular velocities of target and impactor from ``spin_period`` (both) or the per-body periods."""
    if spin_period is not None and (target_spin is not None or impactor_spin is not None):
        raise SceneError(f"give either spin_period (both bodies) or target_spin / impactor_spin, not both: "
                         f"got spin_period = {spin_period!r} s, target_spin = {target_spin!r} s, "
                         f"impactor_spin = {impactor_spin!r} s")
    if spin_period is not None:
        omega = _omega("spin_period", spin_period)
        return omega, omega
    return _omega("target_spin", target_spin), _omega("impactor_spin", impactor_spin)


def _describe(target: Planet, impactor: Planet, same: bool, v: float, b: float, spins: tuple) -> str:
    """The scene's one-line description: the bodies, v_rel (m/s), b ((R1+R2)) and per-body spins (s)."""
    if same:
        text = f"two {target.n}-particle planets, v_rel = {v:.4g} m/s, b = {b} (R1+R2)"
    else:
        text = (f"a {target.n}-particle target ({float(target.m.sum()):.4g} kg) and a {impactor.n}-particle "
                f"impactor ({float(impactor.m.sum()):.4g} kg), v_rel = {v:.4g} m/s, b = {b} (R1+R2)")
    for who, period in zip(("target", "impactor"), spins, strict=True):
        if period is not None:
            text += f", {who} spin period {float(period):.4g} s"
    return text


def collision_scene(planet: Planet, v_rel: float | None = None, impact_parameter: float = 0.0,
                    separation: float = 1.5, spin_period: float | None = None, t_end: float = 3.0,
                    cfl: float = 0.3, gamma: float = 2.0, eta: float = 1.2, gravity: str = "auto",
                    theta: float = 0.5, name: str = "planet-collision", energy_form: str = "asymmetric",
                    impactor: Planet | None = None, target_spin: float | None = None,
                    impactor_spin: float | None = None, individual_steps: bool = False,
                    balsara: bool = False) -> Scene:
    r"""A target (``planet``) and an impactor sent at each other, in their centre-of-mass frame.

    The impactor is ``impactor`` (default: a second copy of ``planet``, the manual's
    equal-mass collision). With masses :math:`M_1` (target), :math:`M_2` (impactor)
    and radii :math:`R_1, R_2` (outermost particle from each body's centre of mass),
    the centres start :math:`\mathbf d` = (``separation``, ``impact_parameter``, 0)
    :math:`(R_1 + R_2)` apart (impactor minus target: along x, offset along y) and
    approach along x with relative speed ``v_rel`` (default: their mutual escape speed
    at contact, :func:`mutual_escape_speed`); the target sits at
    :math:`-\mathbf d\,M_2/(M_1+M_2)`, the impactor at :math:`+\mathbf d\,M_1/(M_1+M_2)`,
    and the velocities split the same way, so the centre of mass is at rest at the origin.

    Spins are periods T (s) about z (:math:`\boldsymbol\omega = (0, 0, 2\pi/T)`,
    :math:`\mathbf v = \boldsymbol\omega\times\mathbf r` about each body's centre of mass;
    negative T: about -z, i.e. against the orbit of an impact with ``impact_parameter`` > 0):
    ``spin_period`` gives both bodies the same spin, ``target_spin`` and ``impactor_spin``
    one each (not together with ``spin_period``). ``t_end`` is in units of the time to
    contact at v_rel. The target's particles come first in the scene (``meta["n_target"]``
    of them). ``meta["rho_surface"]``, :data:`SURFACE_DENSITY_FRACTION` of the target's
    largest density, is the density floor of the outcome measures' remnant radius
    (:func:`sphcourse.course.outcome.remnant_and_disk`). ``individual_steps`` gives every
    particle its own time step (``TimeControl(individual_steps=True)``) instead of the
    global one; ``balsara`` switches the viscosity with Balsara's factor (:func:`planet_effects`).
    """
    separation = _in_units("separation", separation, "(R1+R2)")
    impact_parameter = _in_units("impact_parameter", impact_parameter, "(R1+R2)", strict=False)
    t_end = _in_units("t_end", t_end, "t_contact")     # units of the time to contact
    omega1, omega2 = _spins(spin_period, target_spin, impactor_spin)
    same = impactor is None
    impactor = planet if same else impactor
    count = f"2 x {planet.n}" if impactor.n == planet.n else f"{planet.n} + {impactor.n}"
    _check_planet_memory(f"scene {name!r} ({count} particles)", planet.n + impactor.n,
                         _number("eta", eta), gravity)
    (x1, v1, M1, R1), (x2, v2, M2, R2) = _centred(planet), _centred(impactor)
    v_esc = mutual_escape_speed(M1, R1, M2, R2)
    v = v_esc if v_rel is None else _number("v_rel", v_rel)
    if not v >= 0:
        raise SceneError(f"v_rel must be >= 0, got {v_rel!r}")
    v1 = v1 if omega1 is None else v1 + np.cross(omega1, x1)
    v2 = v2 if omega2 is None else v2 + np.cross(omega2, x2)
    d = np.array([separation * (R1 + R2), impact_parameter * (R1 + R2), 0.0])   # impactor minus target
    u = np.array([-v, 0.0, 0.0])                                                # impactor minus target
    f1, f2 = M2 / (M1 + M2), M1 / (M1 + M2)
    x = np.concatenate([x1 - f1 * d, x2 + f2 * d])
    vel = np.concatenate([v1 - f1 * u, v2 + f2 * u])
    m, rho, p = (np.concatenate([getattr(planet, k), getattr(impactor, k)]) for k in ("m", "rho", "p"))
    particles = Particles(x=x, v=vel, m=m, h=eta * np.cbrt(m / rho), e=p / ((gamma - 1) * rho))
    t_contact = max(d[0] - (R1 + R2), 0.0) / v if v > 0 else 1.0
    effects = planet_effects(gamma, eta, gravity, theta, energy_form, alpha=1.0, beta=2.0, balsara=balsara)
    spins = (None, None) if spin_period is not None else (target_spin, impactor_spin)
    time = TimeControl(cfl=cfl, t_end=t_end * t_contact, individual_steps=individual_steps)
    return Scene(name, particles, effects, time,
                 description=_describe(planet, impactor, same, v, impact_parameter, spins),
                 meta={"v_rel": v, "v_esc": v_esc, "R": R1, "M": M1, "impact_parameter": impact_parameter,
                       "t_contact": t_contact, "spin_period": spin_period, "n_target": planet.n,
                       "M_target": M1, "R_target": R1, "target_spin": target_spin if spin_period is None
                       else spin_period, "n_impactor": impactor.n, "M_impactor": M2, "R_impactor": R2,
                       "impactor_spin": impactor_spin if spin_period is None else spin_period,
                       "rho_surface": SURFACE_DENSITY_FRACTION * float(planet.rho.max())})


def _generated_impactor(target: Planet, mass_ratio: float, eta: float, gravity: object) -> Planet:
    """A Jupiter-like n = 1 polytrope of ``mass_ratio`` times the target's mass, not relaxed (with a warning).

    Its particles weigh about what the target's do (``round(mass_ratio * n_target)`` of
    them asked for; SEA shells place a few more or fewer, so the particle masses differ by
    up to some 20 %, said in the warning; :func:`sphcourse.scenes.initial_conditions.make_planet`);
    its radius is Jupiter's, as for every n = 1 polytrope with the shipped planets'
    K = 2 G R_J^2 / pi (the radius of an n = 1 polytrope does not depend on its mass).
    """
    q = _number("mass_ratio", mass_ratio)
    if not 0 < q <= 1:
        raise SceneError(f"mass_ratio (impactor mass / target mass) must be in (0, 1], got {q!r} "
                         "(0: the impactor is a file)")
    n = int(round(q * target.n))
    if n < 100:
        raise SceneError(f"mass_ratio = {q!r} with a {target.n}-particle target gives a {n}-particle "
                         f"impactor, too few for a planet (at least 100: mass_ratio >= {100 / target.n:.3g})")
    _check_planet_memory(f"the generated impactor ({n} particles)", sea_count(n), eta, gravity)
    impactor = make_planet(n, M=q * float(target.m.sum()), R=JUPITER_RADIUS, eta=eta)
    eq = measure_equilibrium(impactor, eta=eta)
    m_ratio = float(impactor.m[0] / np.mean(target.m))
    warnings.warn(f"the generated impactor ({impactor.n} particles, mass_ratio = {q:g}, its particles "
                  f"{m_ratio:.3g} times as heavy as the target's: SEA shells place about n) is a polytrope "
                  f"placed on shells, not relaxed: virial ratio {eq.virial_ratio:.3g} (1 in equilibrium; "
                  "the shipped relaxed planet: 1.001), so it oscillates on its own as it flies in. For a "
                  f"relaxed one: python -m sphcourse run planet-relax --set n={n} --set mass="
                  f"{q * float(target.m.sum()) / JUPITER_MASS:.6g} --output DIR, then impactor=DIR/"
                  f"Planet{impactor.n}.dat", PlanetEquilibriumWarning, stacklevel=3)
    return impactor


def _read_body(file: str) -> Planet:
    """A Planet file (a path or a shipped name) as a collision body."""
    return read_planet(_planet_path(file))


def planet_collision(file: str = "relaxed/Planet1035.dat", v_rel_over_escape: float = 1.0,
                     impact_parameter: float = 0.0, separation: float = 1.5, spin_period: float | None = None,
                     t_end: float = 3.0, cfl: float = 0.3, gravity: str = "auto", theta: float = 0.5,
                     energy_form: str = "asymmetric", target: str = "", impactor: str = "",
                     mass_ratio: float = 0.0, target_spin: float | None = None,
                     impactor_spin: float | None = None, individual_steps: bool = False,
                    balsara: bool = False) -> Scene:
    """A target and an impactor colliding at ``v_rel_over_escape`` times their mutual escape speed.

    Parameters
    ----------
    file : str
        The Planet file (a path, or the name of a planet shipped with the course) used for
        each body not given by ``target`` / ``impactor``. The default is the relaxed
        1035-particle planet that ships with the course (``relaxed/Planet1035.dat``, made by
        ``python -m sphcourse run planet-relax``): with nothing else given, the manual's two
        equal copies of it. A path to any Planet file works (relax it first).
    v_rel_over_escape : float
        Relative speed in units of the mutual escape speed at contact (:func:`mutual_escape_speed`).
    impact_parameter, separation : float
        Offset along y and initial distance along x of the two centres, in units of
        R1 + R2 (each R: the body's outermost particle from its centre of mass).
    spin_period : float or None
        Spin period (s) about z of both bodies (see :func:`collision_scene` for the sense).
    t_end : float
        In units of the time to contact.
    cfl, gravity, theta, energy_form
        As :func:`planet_scene`.
    target, impactor : str
        Planet files of the target and of the impactor ("": ``file``).
    mass_ratio : float
        With 0 < mass_ratio <= 1 the impactor is generated instead: a Jupiter-like n = 1
        polytrope of mass_ratio times the target's mass, its particles as heavy as the
        target's. It is not relaxed (a PlanetEquilibriumWarning says how far off it is);
        not together with ``impactor``.
    target_spin, impactor_spin : float or None
        Spin period (s) about z of each body; negative: about -z. Not with ``spin_period``.
    individual_steps : bool
        Each particle on its own time step (:mod:`sphcourse.solver.hierarchy`); the run's
        steps are then system steps. False (the default): one global step.
    balsara : bool
        Balsara's switch on the viscosity (:func:`planet_effects`; beyond the manual).

    Returns
    -------
    Scene
        Target particles first (``meta["n_target"]``), in the centre-of-mass frame.
    """
    if mass_ratio and impactor:
        raise SceneError(f"give either impactor (a file) or mass_ratio (a generated impactor), not both: "
                         f"got impactor = {impactor!r}, mass_ratio = {mass_ratio!r}")
    body1 = _read_body(target or file)
    if mass_ratio:
        body2 = _generated_impactor(body1, mass_ratio, 1.2, gravity)
    else:
        body2 = body1 if (impactor or file) == (target or file) else _read_body(impactor or file)
    ratio = _number("v_rel_over_escape", v_rel_over_escape)
    if not ratio >= 0:                 # said in the unit it was given in, not in m/s
        raise SceneError(f"v_rel must be >= 0, got v_rel_over_escape = {ratio!r} v_esc")
    M1, M2 = float(body1.m.sum()), float(body2.m.sum())
    v = ratio * mutual_escape_speed(M1, body1.radius(), M2, body2.radius())
    return collision_scene(body1, v_rel=v, impact_parameter=impact_parameter, separation=separation,
                           spin_period=spin_period, t_end=t_end, cfl=cfl, gravity=gravity, theta=theta,
                           energy_form=energy_form, impactor=None if body2 is body1 else body2,
                           target_spin=target_spin, impactor_spin=impactor_spin,
                           individual_steps=individual_steps, balsara=balsara)


def planet_collision_24h(file: str = "relaxed/Planet1035.dat", hours: float = 24.0,
                         impact_parameter: float = 0.5, v_rel_over_escape: float = 1.0,
                         target_spin: float | None = JUPITER_SPIN_PERIOD,
                         impactor_spin: float | None = JUPITER_SPIN_PERIOD, snapshot_every: int = 100,
                         cfl: float = 0.3, theta: float = 0.5, target: str = "", impactor: str = "",
                         mass_ratio: float = 0.0, individual_steps: bool = False,
                         balsara: bool = False) -> Scene:
    """The manual's Fig. 8: a glancing impact of two spinning planets, run to ``hours`` (24 h).

    :func:`planet_collision` with Barnes–Hut gravity (opening angle ``theta``), adaptive
    steps (Courant number ``cfl``) and the end time in hours of simulated time, not in
    times to contact: by default two copies of the relaxed 1035-particle planet at the
    mutual escape speed, ``impact_parameter`` 0.5 (R1+R2), each spinning about z with
    Jupiter's period (9.84 h). The state (``x``, ``v``, ``h``, ``rho``, ``e``) is kept every
    ``snapshot_every`` steps, for the outcome against time (``snapshots.npz``; the
    summary's ``outcome`` and ``outcome_history``). ``target``, ``impactor``,
    ``mass_ratio``, ``target_spin``, ``impactor_spin``, ``individual_steps`` and ``balsara`` as for
    :func:`planet_collision` (with individual steps ``snapshot_every`` counts system steps).
    The ejecta's growing smoothing lengths do not slow the neighbour search
    (:mod:`sphcourse.solver.neighbours` sorts them into levels), and the tree's cost does
    not depend on how far they fly.
    """
    from sphcourse.solver.engine import Snapshots

    hours = _in_units("hours", hours, "h")
    if isinstance(snapshot_every, bool) or not isinstance(snapshot_every, (int, np.integer)) \
            or snapshot_every < 1:
        raise SceneError(f"snapshot_every must be a positive number of steps, got {snapshot_every!r}")
    scene = planet_collision(file=file, v_rel_over_escape=v_rel_over_escape,
                             impact_parameter=impact_parameter, t_end=1.0, cfl=cfl, gravity="tree",
                             theta=theta, target=target, impactor=impactor, mass_ratio=mass_ratio,
                             target_spin=target_spin, impactor_spin=impactor_spin,
                             individual_steps=individual_steps, balsara=balsara)
    scene.name = "collision-24h"
    scene.time.t_end = hours * 3600.0
    scene.outputs = Snapshots(every=int(snapshot_every), fields=("x", "v", "h", "rho", "e"))
    scene.description += f", to {hours:g} h"
    scene.meta["hours"] = hours
    return scene

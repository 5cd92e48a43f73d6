"""Issue 7 item 3: bad scene parameters are refused before any step, with a clear SceneError.

Complements tests/test_engine.py (time-control basics, unknown effects and effect
parameters, particle masses and NaN energies), tests/test_cli.py (the same through
``--set``) and tests/test_planets.py (Planet files): what is here was not checked there.
"""
import numpy as np
import pytest

from sphcourse.scenes import make_scene, shock_tube
from sphcourse.solver.engine import Particles, Scene, SceneError, Snapshots, TimeControl


def two_particles_3d():
    return Particles(x=[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], m=1.0, h=0.1)


@pytest.mark.parametrize("kwargs, message", [
    (dict(dt=0.1, n_steps=0), r"n_steps must be positive and finite, got 0"),
    (dict(dt=0.0, n_steps=3), r"dt must be positive and finite, got 0.0"),
    (dict(dt=float("nan"), n_steps=3), r"dt must be positive and finite, got nan"),
    (dict(cfl=0.3, t_end=-1.0), r"t_end must be positive and finite, got -1.0"),
    (dict(cfl="0.3", t_end=1.0), r"cfl must be a number, got '0.3'"),
    (dict(dt=0.1, n_steps=True), r"n_steps must be a number, got True"),
    (dict(cfl=0.3, t_end=1.0, dt_max=-1.0), r"dt_max must be positive"),
    (dict(cfl=0.3, t_end=1.0, stop_after=True), r"stop_after must be a number >= 0, got True"),
    (dict(cfl=0.3, t_end=1.0, stop_after=float("inf")), r"stop_after must be a number >= 0, got inf"),
])
def test_time_control_refuses(kwargs, message):
    with pytest.raises(SceneError, match=message):
        TimeControl(**kwargs)


@pytest.mark.parametrize("overrides, message", [
    (dict(n_left=0), r"n_left must be a positive integer, got 0"),
    (dict(n_left=320.0), r"n_left must be a positive integer, got 320.0"),
    (dict(n_left="320"), r"n_left must be a positive integer, got '320'"),
    (dict(dt="0.005"), r"time control: dt must be a number, got '0.005'"),
    (dict(dt=-0.005), r"time control: dt must be positive and finite, got -0.005"),
    (dict(n_steps=0), r"time control: n_steps must be positive and finite, got 0"),
    (dict(eta="2"), r"eta must be a number, got '2'"),
    (dict(gamma="1.4"), r"gamma must be a number, got '1.4'"),
    (dict(gamma=1.0), r"gamma must be > 1, got 1.0"),
    (dict(gamma=float("inf")), r"gamma must be finite, got inf"),
    (dict(alpha=float("inf")), r"effect 'monaghan_viscosity': parameter 'alpha' must be finite, got inf"),
    (dict(alpha=-1.0), r"parameter 'alpha' must be >= 0, got -1.0"),
    (dict(variable_h="yes"), r"variable_h must be True or False, got 'yes'"),
    (dict(snapshot_every=1.5), r"snapshots: every must be a positive integer, got 1.5"),
    (dict(neighbours="cel"), r"unknown neighbour search 'cel'; known: brute, cell, kdtree"),
    (dict(alpah=1.0),
     r"scene 'sod-lab' has no parameter 'alpah'; known parameters: n_left, gamma, eta, alpha"),
])
def test_sod_lab_refuses(overrides, message):
    with pytest.raises(SceneError, match=message):
        make_scene("sod-lab", **overrides)


@pytest.mark.parametrize("settings, message", [
    ({"n_left": "0"}, r"n_left must be a positive integer, got 0"),
    ({"dt": "abc"}, r"parameter 'dt' expects a number, got 'abc'"),
    ({"variable_h": "maybe"}, r"parameter 'variable_h' expects true or false, got 'maybe'"),
    ({"alpah": "1"}, r"scene 'sod-lab' has no parameter 'alpah'"),
])
def test_string_settings_refused(settings, message):
    with pytest.raises(SceneError, match=message):
        make_scene("sod-lab", settings)


@pytest.mark.parametrize("name", ["sod-labb", "Sod", None, 3])
def test_unknown_scene_names(name):
    with pytest.raises(SceneError, match=rf"unknown scene {name!r}; known scenes: .*sod-lab"):
        make_scene(name)


@pytest.mark.parametrize("left, right, kwargs, message", [
    ((1.0, 0.0), (0.125, 0.0, 0.1), {},
     r"the left state must be three numbers \(rho, u, p\), got \(1.0, 0.0\)"),
    (1.0, (0.125, 0.0, 0.1), {}, r"the left state must be three numbers"),
    ((1.0, 0.0, 1.0), ("a", 0.0, 0.1), {}, r"right state rho must be a number, got 'a'"),
    ((1.0, float("nan"), 1.0), (0.125, 0.0, 0.1), {}, r"left state u must be finite, got nan"),
    ((-1.0, 0.0, 1.0), (0.125, 0.0, 0.1), {}, r"need positive density and non-negative pressure"),
    ((1.0, 0.0, 1.0), (0.125, 0.0, 0.1), dict(x_min="-0.6"), r"x_min must be a number, got '-0.6'"),
    ((1.0, 0.0, 1.0), (0.125, 0.0, 0.1), dict(x_min=0.0), r"must contain the membrane at x = 0"),
    ((1.0, 0.0, 1.0), (0.125, 0.0, 0.1), dict(viscosity=1), r"viscosity must be True or False, got 1"),
])
def test_shock_tube_states_and_tube_refused(left, right, kwargs, message):
    with pytest.raises(SceneError, match=message):
        shock_tube(left, right, **kwargs)


@pytest.mark.parametrize("params, message", [
    ({"theta": -0.5}, r"effect 'self_gravity': parameter 'theta' must be >= 0, got -0.5"),
    ({"theta": float("nan")}, r"parameter 'theta' must be finite, got nan"),
    ({"theta": "0.5"}, r"parameter 'theta' must be of type float, got '0.5' \(str\)"),
    ({"G": 0.0}, r"parameter 'G' must be > 0, got 0.0"),
    ({"method": "fmm"}, r"parameter 'method' must be 'brute', 'tree' or 'auto', got 'fmm'"),
    ({"thetta": 0.5}, r"unknown parameter\(s\) 'thetta'; known parameters: G, method, softening, theta"),
])
def test_self_gravity_parameters_refused(params, message):
    with pytest.raises(SceneError, match=message):
        Scene("g", two_particles_3d(), [("self_gravity", params)], TimeControl(dt=0.1, n_steps=1))


@pytest.mark.parametrize("scene, overrides, message", [
    ("planet-collision", dict(theta=-0.5), r"parameter 'theta' must be >= 0, got -0.5"),
    ("planet-collision", dict(v_rel_over_escape="2"), r"v_rel_over_escape must be a number, got '2'"),
    ("planet-collision", dict(v_rel_over_escape=-2.0), r"v_rel must be >= 0"),
    ("planet-collision", dict(t_end=0.0), r"t_end must be positive and finite, got 0.0"),
    ("planet-relax", dict(gamma=1.0), r"planet scene needs gamma > 1 and eta > 0, got gamma = 1.0"),
    ("planet-relax", dict(eta=-1.0), r"planet scene needs gamma > 1 and eta > 0, .*eta = -1.0"),
    ("planet-relax", dict(cfl="0.3"), r"time control: cfl must be a number, got '0.3'"),
    ("planet-relax", dict(gravity="tree", theta=-1.0), r"parameter 'theta' must be >= 0, got -1.0"),
    ("planet-relax", dict(stop_fraction=-1.0), r"stop_kinetic_fraction must be positive and finite"),
    ("planet-relax", dict(n=99), r"n = 99 is too few particles for a planet \(at least 100\)"),
    ("planet-relax", dict(n=50), r"n = 50 is too few particles for a planet \(at least 100\)"),
])
def test_planet_scenes_refuse(scene, overrides, message):
    with pytest.raises(SceneError, match=message):
        make_scene(scene, **overrides)


@pytest.mark.parametrize("kwargs, message", [
    (dict(x=[0.0, float("nan")], m=1.0, h=1.0), r"particle positions x: positions contain NaN or inf"),
    (dict(x=np.zeros((3, 4)), m=1.0, h=1.0), r"positions must have shape \(N,\) or \(N, d\) with d in 1..3"),
    (dict(x=[0.0, 1.0], m=1.0, h="a"), r"particle field 'h' must be a number or 2 numbers"),
    (dict(x=[0.0, 1.0, 2.0], m=[1.0, 1.0], h=1.0),
     r"particle field 'm' must be a number or 3 numbers .*\(2,\)"),
    (dict(x=[0.0, 1.0], m=1.0, h=1.0, v=[1.0, 2.0, 3.0]),
     r"velocities have shape \(3,\), positions \(2, 1\)"),
    (dict(x=[0.0, 1.0], m=1.0, h=-1.0), r"particle field 'h' must be positive"),
])
def test_particles_refused(kwargs, message):
    with pytest.raises(SceneError, match=message):
        Particles(**kwargs)


@pytest.mark.parametrize("effects, message", [
    ([42], r"an effect is declared as an Effect, a name or \(name, \{params\}\), got 42"),
    ([("monaghan_viscosity", 1.0)], r"got \('monaghan_viscosity', 1.0\)"),
    ([("density_summation", {}, "extra")], r"an effect is declared as"),
])
def test_malformed_effect_declarations(effects, message):
    with pytest.raises(SceneError, match=message):
        Scene("s", Particles(x=[0.0, 1.0], m=1.0, h=1.0), effects, TimeControl(dt=0.1, n_steps=1))


def test_scene_and_snapshot_containers_refused():
    p = Particles(x=[0.0, 1.0], m=1.0, h=1.0)
    with pytest.raises(SceneError, match="time must be a TimeControl"):
        Scene("s", p, [], 0.1)
    with pytest.raises(SceneError, match="outputs must be a Snapshots declaration"):
        Scene("s", p, [], TimeControl(dt=0.1, n_steps=1), outputs=3)
    with pytest.raises(SceneError, match=r"snapshots: every must be a positive integer, got 0"):
        Snapshots(every=0)
    with pytest.raises(SceneError, match=r"snapshots: unknown field\(s\) \['rhoo'\]"):
        Snapshots(fields=("x", "rhoo"))

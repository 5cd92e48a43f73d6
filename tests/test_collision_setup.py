"""Project 2, issue 19 item 3: the two-body collision set-up, measured from the scene's particles.

Only scenes are built here (nothing runs): centre of mass at rest at the origin, zero
momentum, the relative speed and impact parameter asked for (from the two bodies'
centres of mass and velocities), each body's spin (its angular velocity measured from
its particles, L = I omega), the masses of an unequal pair, and the default (the manual's
two copies of the relaxed Planet1035) unchanged.
"""
import numpy as np
import pytest

from sphcourse.constants import JUPITER_MASS
from sphcourse.io.planet_file import PlanetEquilibriumWarning, read_planet, write_planet
from sphcourse.scenes import data_file, make_scene, mutual_escape_speed
from sphcourse.scenes.initial_conditions import make_planet
from sphcourse.solver.engine import SceneError

DEFAULT = "relaxed/Planet1035.dat"


def _bodies(scene):
    """Per body (target, impactor): x, v, m of its particles (target's first, meta['n_target'] of them)."""
    f, n1 = scene.particles.fields, scene.meta["n_target"]
    assert n1 + scene.meta["n_impactor"] == f["m"].size
    return [(f["x"][sl], f["v"][sl], f["m"][sl]) for sl in (slice(0, n1), slice(n1, None))]


def _centre(x, v, m):
    """Centre of mass and its velocity."""
    return (m[:, None] * x).sum(0) / m.sum(), (m[:, None] * v).sum(0) / m.sum()


def _omega(x, v, m):
    """Angular velocity of a body from its particles: solve L = I omega about its centre of mass."""
    c, w = _centre(x, v, m)
    r, u = x - c, v - w
    L = np.cross(r, m[:, None] * u).sum(0)
    inertia = np.sum(m * np.sum(r * r, axis=1)) * np.eye(3) - np.einsum("i,ij,ik->jk", m, r, r)
    return np.linalg.solve(inertia, L)


def _radius(x, m):
    c = (m[:, None] * x).sum(0) / m.sum()
    return float(np.max(np.linalg.norm(x - c, axis=1)))


@pytest.fixture(scope="module")
def small_file(tmp_path_factory):
    """An unequal impactor: a 0.3 M_J polytrope (about 300 particles, not relaxed: a set-up test only)."""
    path = tmp_path_factory.mktemp("impactor") / "Small.dat"
    write_planet(make_planet(300, M=0.3 * JUPITER_MASS), path)
    return str(path)


def _check_frame(scene, speed, b):
    """Centre of mass at the origin and at rest, zero momentum, relative speed and impact parameter."""
    (x1, v1, m1), (x2, v2, m2) = _bodies(scene)
    f = scene.particles.fields
    M, R12 = f["m"].sum(), _radius(x1, m1) + _radius(x2, m2)
    com, vcom = _centre(f["x"], f["v"], f["m"])
    assert np.abs(com).max() < 1e-12 * R12                       # round-off of 1e8 m positions
    assert np.abs(vcom).max() < 1e-12 * speed
    assert np.abs((f["m"][:, None] * f["v"]).sum(0)).max() < 1e-12 * M * speed     # total momentum
    (c1, w1), (c2, w2) = _centre(x1, v1, m1), _centre(x2, v2, m2)
    d, u = c2 - c1, w2 - w1
    assert np.linalg.norm(u) == pytest.approx(speed, rel=1e-12)
    assert np.dot(d, u) < 0                                       # approaching
    b_measured = np.linalg.norm(np.cross(d, u)) / np.linalg.norm(u) / R12
    assert b_measured == pytest.approx(b, rel=1e-9, abs=1e-12)
    return (c1, w1, m1.sum()), (c2, w2, m2.sum())


def test_default_is_the_manuals_equal_pair_unchanged():
    """The default, file=, and target=impactor= all give the same particles, placed as before the change."""
    default = make_scene("planet-collision", impact_parameter=0.5, spin_period=3.5e4)
    explicit = make_scene("planet-collision", target=DEFAULT, impactor=DEFAULT, impact_parameter=0.5,
                          spin_period=3.5e4)
    by_file = make_scene("planet-collision", {"file": DEFAULT, "impact_parameter": "0.5",
                                              "spin_period": "3.5e4"})
    for other in (explicit, by_file):
        for k, a in default.particles.fields.items():
            assert np.array_equal(a, other.particles.fields[k]), k
        assert other.description == default.description
    # the equal-mass placement the scene had before two bodies: +-(d/2, b/2, 0), +-v/2, spin omega x r
    p = read_planet(data_file(DEFAULT))
    M, R = p.m.sum(), p.radius()
    x0 = p.x - (p.m[:, None] * p.x).sum(0) / M
    v0 = p.v - (p.m[:, None] * p.v).sum(0) / M + np.cross([0.0, 0.0, 2 * np.pi / 3.5e4], x0)
    v = mutual_escape_speed(M, R, M, R)
    shift, kick = np.array([1.5 * 2 * R / 2, 0.5 * 2 * R / 2, 0.0]), np.array([v / 2, 0.0, 0.0])
    f = default.particles.fields
    assert np.array_equal(f["x"], np.concatenate([x0 - shift, x0 + shift]))
    assert np.array_equal(f["v"], np.concatenate([v0 + kick, v0 - kick]))
    assert default.description.startswith("two 1035-particle planets, v_rel = ")
    _check_frame(default, v, 0.5)


@pytest.mark.parametrize("speed, b", [(1.0, 0.0), (1.7, 0.35), (0.6, 0.9)])
def test_unequal_pair_frame_speed_impact_parameter_and_masses(small_file, speed, b):
    scene = make_scene("planet-collision", target=DEFAULT, impactor=small_file, v_rel_over_escape=speed,
                       impact_parameter=b, separation=2.0)
    big, small = read_planet(data_file(DEFAULT)), read_planet(small_file)
    v_esc = mutual_escape_speed(big.m.sum(), big.radius(), small.m.sum(), small.radius())
    (c1, w1, M1), (c2, w2, M2) = _check_frame(scene, speed * v_esc, b)
    assert (scene.meta["n_target"], scene.meta["n_impactor"]) == (1035, small.n)
    assert np.allclose([M1, M2], [JUPITER_MASS, 0.3 * JUPITER_MASS], rtol=1e-12, atol=0)
    assert scene.meta["v_esc"] == pytest.approx(v_esc, rel=1e-12)
    # the separation along the approach, in (R1 + R2), and each body moving in proportion to the other's mass
    R12 = big.radius() + small.radius()
    assert abs(np.dot(c2 - c1, w2 - w1)) / np.linalg.norm(w2 - w1) / R12 == pytest.approx(2.0, rel=1e-9)
    assert np.linalg.norm(c1) / np.linalg.norm(c2) == pytest.approx(M2 / M1, rel=1e-9)
    assert "1035-particle target" in scene.description and f"{small.n}-particle impactor" in scene.description


@pytest.mark.parametrize("T1, T2", [(3.5e4, None), (None, -2.0e4), (5e4, 2.5e4)])
def test_each_body_spins_as_asked(small_file, T1, T2):
    kw = dict(target=DEFAULT, impactor=small_file, impact_parameter=0.5)
    still = _bodies(make_scene("planet-collision", **kw))
    spun = _bodies(make_scene("planet-collision", target_spin=T1, impactor_spin=T2, **kw))
    for (x, v, m), (_, v_still, _), T in zip(spun, still, (T1, T2), strict=True):
        asked = np.zeros(3) if T is None else np.array([0.0, 0.0, 2 * np.pi / T])
        # the added rotation, exactly omega x r: to round-off
        added = _omega(x, v, m) - _omega(x, v_still, m)
        assert np.abs(added - asked).max() < 1e-9 * 2 * np.pi / 2e4
        # the body's whole angular velocity, its file's residual motion included (measured: 6e-14 rad/s
        # for the relaxed Planet1035, 3e-10 of these spins): within 1e-6
        if T is not None:
            assert np.abs(_omega(x, v, m) - asked).max() < 1e-6 * abs(asked[2])


def test_spin_period_spins_both_bodies_alike(small_file):
    both = make_scene("planet-collision", target=DEFAULT, impactor=small_file, spin_period=3e4)
    each = make_scene("planet-collision", target=DEFAULT, impactor=small_file, target_spin=3e4,
                      impactor_spin=3e4)
    assert np.array_equal(both.particles.fields["v"], each.particles.fields["v"])


def test_generated_impactor_has_the_mass_ratio_and_says_it_is_not_relaxed():
    with pytest.warns(PlanetEquilibriumWarning,
                      match=r"not relaxed: virial ratio 0\.9\d.*planet-relax --set n=207 --set mass=0\.2 "):
        scene = make_scene("planet-collision", mass_ratio=0.2, impact_parameter=0.4, v_rel_over_escape=1.5)
    (_, _, M1), (_, _, M2) = _check_frame(scene, 1.5 * scene.meta["v_esc"], 0.4)
    assert abs(M2 / M1 - 0.2) < 1e-12
    assert scene.meta["n_target"] == 1035 and 100 <= scene.meta["n_impactor"] <= 300
    (x2, _, m2) = _bodies(scene)[1]
    assert _radius(x2, m2) < 7.1492e7                      # inside the polytrope's radius (Jupiter's)


def test_planet_relax_makes_the_impactor_the_warning_names():
    scene = make_scene("planet-relax", {"n": "207", "mass": "0.2"})
    assert scene.particles.fields["m"].sum() == pytest.approx(0.2 * JUPITER_MASS, rel=1e-12)
    assert scene.particles.n == 234
    with pytest.raises(SceneError, match=r"mass \(M_J\) sets the mass of a generated planet only"):
        make_scene("planet-relax", mass=0.5)


@pytest.mark.parametrize("kwargs, message", [
    (dict(mass_ratio=0.2, impactor=DEFAULT), r"either impactor \(a file\) or mass_ratio"),
    (dict(mass_ratio=1.5), r"mass_ratio \(impactor mass / target mass\) must be in \(0, 1\], got 1\.5"),
    (dict(mass_ratio=0.05), r"gives a 52-particle impactor, too few .* mass_ratio >= 0\.0966"),
    (dict(spin_period=3e4, target_spin=2e4), r"either spin_period \(both bodies\) or target_spin"),
    (dict(target_spin=0.0), r"target_spin must be a non-zero finite period .*, got 0\.0 s$"),
    (dict(impactor_spin="fast"), r"impactor_spin must be a spin period in s \(or None\), got 'fast'"),
    (dict(impactor="NoSuchPlanet.dat"), r"no planet file 'NoSuchPlanet.dat'"),
    (dict(target_spn=3e4), r"has no parameter 'target_spn'.*; did you mean 'target_spin'\?$"),
    (dict(impacter="x"), r"has no parameter 'impacter'.*; did you mean 'impactor'\?$"),
])
def test_bad_two_body_settings_are_refused_loudly(kwargs, message):
    with pytest.raises(SceneError, match=message):
        make_scene("planet-collision", **kwargs)


def test_command_line_settings_reach_the_two_bodies(small_file):
    """--set strings parse (periods as numbers, files as text) to the same scene as the keywords."""
    text = make_scene("planet-collision", {"impactor": small_file, "target_spin": "3.5e4",
                                           "impactor_spin": "none", "impact_parameter": "0.5"})
    kw = make_scene("planet-collision", impactor=small_file, target_spin=3.5e4, impact_parameter=0.5)
    assert np.array_equal(text.particles.fields["v"], kw.particles.fields["v"])
    assert text.meta["target_spin"] == 3.5e4 and text.meta["impactor_spin"] is None

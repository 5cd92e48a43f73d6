"""Self-gravity through the engine: N-body scenes build no SPH neighbour list; orbits keep energy."""
import numpy as np
import pytest

from sphcourse.solver.engine import Particles, Scene, TimeControl, run

G = 6.674e-11


def two_body(n_orbits=10, steps_per_orbit=400, method="brute"):
    """Two equal masses on a circular orbit, separation a, far outside the softening (2h << a)."""
    M, a = 1e24, 1e7
    omega = np.sqrt(G * 2 * M / a**3)
    v = 0.5 * a * omega
    x = np.array([[-a / 2, 0, 0], [a / 2, 0, 0]])
    vel = np.array([[0, -v, 0], [0, v, 0]])
    period = 2 * np.pi / omega
    scene = Scene("binary", Particles(x=x, v=vel, m=M, h=a / 100),
                  [("self_gravity", {"method": method})],
                  TimeControl(dt=period / steps_per_orbit, n_steps=n_orbits * steps_per_orbit),
                  outputs=None)
    return scene, a


@pytest.mark.parametrize("method", ["brute", "tree"])
def test_circular_orbit_keeps_radius_and_energy_for_10_orbits(method):
    scene, a = two_body(method=method)
    res = run(scene)
    assert "neighbour_search" not in res.timings           # N-body scene: no SPH list at all
    sep = np.linalg.norm(res.state["x"][0] - res.state["x"][1])
    assert abs(sep / a - 1) < 1e-3                          # radius kept to 0.1 % after 10 orbits
    assert abs(res.energy_drift()) < 1e-5                   # leapfrog: bounded energy error
    L = res.history["angular_momentum"]
    assert np.max(np.abs(L - L[0])) < 1e-10 * np.abs(L[0]).max()
    assert res.history["E_potential"][0] == pytest.approx(-G * 1e24**2 / a, rel=1e-12)


def test_gravity_scene_fields():
    scene, _ = two_body(n_orbits=1, steps_per_orbit=10)
    res = run(scene)
    assert set(res.state) == {"x", "v", "m", "h", "phi", "dvdt"}


def test_one_softening_length_for_every_particle():
    """softening=h_s softens every pair with h_s, whatever each particle's own h (as SWIFT does)."""
    from sphcourse.solver.gravity import gravity

    rng = np.random.default_rng(3)
    x = rng.normal(size=(40, 3)) * 1e7
    m = rng.uniform(1.0, 2.0, 40) * 1e24
    h = rng.uniform(0.5, 3.0, 40) * 1e6
    h_s = 2.5e6
    scene = Scene("softened", Particles(x=x, v=np.zeros_like(x), m=m, h=h),
                  [("self_gravity", {"softening": h_s})], TimeControl(dt=1.0, n_steps=1))
    res = run(scene)
    _, phi_fixed = gravity(x, m, np.full(40, h_s))
    _, phi_own = gravity(x, m, h)
    # the potential of the initial positions (the state's phi is that of the last evaluation)
    assert res.history["E_potential"][0] == pytest.approx(0.5 * np.sum(m * phi_fixed), rel=1e-12)
    assert abs(0.5 * np.sum(m * phi_own) / (0.5 * np.sum(m * phi_fixed)) - 1) > 1e-3
    assert np.array_equal(res.state["h"], h)                # the particles' own h untouched
    with pytest.raises(Exception, match="softening"):
        Scene("bad", Particles(x=x, m=m, h=h), [("self_gravity", {"softening": -1.0})],
              TimeControl(dt=1.0, n_steps=1))


@pytest.mark.parametrize("extra", [-1, 0])
def test_auto_gravity_takes_the_tree_from_TREE_FROM_N_particles_and_says_so(extra):
    """method="auto": the direct sum below TREE_FROM_N particles, the tree from there on; the
    run summary names the method used, and the forces are those of that method."""
    from sphcourse.solver.effects.gravity import SelfGravity
    from sphcourse.solver.gravity import gravity

    n = SelfGravity.TREE_FROM_N + extra
    rng = np.random.default_rng(3)
    x = rng.normal(size=(n, 3))
    scene = Scene("auto", Particles(x=x, m=1.0 / n, h=0.05), [("self_gravity", {"G": 1.0, "method": "auto"})],
                  TimeControl(dt=1e-4, n_steps=1))
    res = run(scene)
    want = "tree" if extra >= 0 else "brute"
    report = res.summary()["effect_reports"]["self_gravity"]
    assert report["method_used"] == want and "auto" in report["rule"]
    acc, _ = gravity(x, 1.0 / n, 0.05, G=1.0, method=want)
    v_half = 0.5 * 1e-4 * acc                       # the first half kick of the leapfrog
    np.testing.assert_allclose(res.state["x"], x + 1e-4 * v_half, rtol=0, atol=1e-15)

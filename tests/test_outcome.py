"""The outcome measures of a giant impact (sphcourse.course.outcome) on systems with known answers.

Measured values (relaxed Planet1035, 1035 particles; see each test): the relaxed planet is all
bound, no disk; its solid-body spin comes back to 6e-7 of omega; a ring of test particles on
circular orbits at 1.5 R is the disk to round-off (mass exact, angular momentum 1e-15); escapers
at 1.5 v_esc are the escaping mass exactly; a lattice spheroid's oblateness is within 0.006 of
1 - c/a.
"""
from __future__ import annotations

import numpy as np
import pytest

from sphcourse.constants import G
from sphcourse.course import outcome as oc
from sphcourse.course.analysis import bound_mass_fraction
from sphcourse.io.planet_file import read_planet
from sphcourse.scenes import data_file
from sphcourse.solver.gravity import gravity


@pytest.fixture(scope="module")
def planet():
    """The relaxed planet in its centre-of-mass frame: x, v, m, h, M, R (outermost particle)."""
    p = read_planet(data_file("relaxed/Planet1035.dat"))
    m = p.m
    x = p.x - (m[:, None] * p.x).sum(axis=0) / m.sum()
    v = p.v - (m[:, None] * p.v).sum(axis=0) / m.sum()
    return x, v, m, p.smoothing_length(), float(m.sum()), p.radius()


def _with(planet, x2, v2, m2, h2):
    x, v, m, h, _, _ = planet
    return np.r_[x, x2], np.r_[v, v2], np.r_[m, m2], np.r_[h, h2]


def test_a_relaxed_planet_is_all_bound_with_no_disk(planet):
    x, v, m, h, M, R = planet
    o = oc.outcome_measures(x, v, m, h)
    assert o["bound_mass_fraction"] == 1.0 and o["remnant_mass"] == pytest.approx(M, rel=1e-14)
    assert o["disk_mass"] == 0.0 and o["n_disk"] == 0
    assert o["escaping_mass"] == 0.0 and o["n_escaping"] == 0
    # the radius holding 95 % of the mass: measured 0.992 R (the relaxed planet's outer shell)
    assert 0.9 * R < o["remnant_radius"] <= R
    # residual velocities of a few 100 m/s: a spin period of 2.7 million years, i.e. no spin
    assert o["remnant_spin_period"] > 1e4 * 86400.0
    # measured 0.0016: the particle arrangement, no flattening
    assert o["remnant_oblateness"] < 0.01
    assert all(isinstance(val, (int, float)) for val in o.values())


def test_solid_body_rotation_gives_back_omega(planet):
    x, v, m, h, M, R = planet
    omega = 0.3 * np.sqrt(G * M / R**3)                 # 0.3 of break-up
    o = oc.outcome_measures(x, v + np.cross([0.0, 0.0, omega], x), m, h)
    # measured: omega to 5.5e-7 (the relaxed planet's residual velocities add to the spin)
    assert o["remnant_omega"] == pytest.approx(omega, rel=1e-5)
    assert o["remnant_spin_period"] == pytest.approx(2 * np.pi / omega, rel=1e-5)
    assert o["disk_mass"] == 0.0 and o["remnant_mass_fraction"] == 1.0
    s = oc.spin(x, v + np.cross([0.0, 0.0, omega], x), m)
    assert s["L"][2] == pytest.approx(s["moment_of_inertia"] * omega, rel=1e-5)


@pytest.mark.parametrize("ring_fraction", [0.01, 0.1])
def test_a_ring_on_circular_orbits_is_the_disk(planet, ring_fraction):
    """Also with a ring heavier than the 5 % outside the remnant's radius (the split starts inside)."""
    _, _, _, _, M, R = planet
    n, r = 64, 1.5 * R
    phase = 2 * np.pi * np.arange(n) / n
    vc = np.sqrt(G * M / r)
    xr = np.c_[r * np.cos(phase), r * np.sin(phase), np.zeros(n)]
    vr = np.c_[-vc * np.sin(phase), vc * np.cos(phase), np.zeros(n)]
    mr = np.full(n, ring_fraction * M / n)
    x, v, m, h = _with(planet, xr, vr, mr, np.full(n, 0.05 * R))
    o = oc.outcome_measures(x, v, m, h)
    # measured: the ring's mass exactly, m r v to 1.1e-15
    assert o["n_disk"] == n and o["disk_mass"] == pytest.approx(mr.sum(), rel=1e-12)
    assert o["remnant_mass"] == pytest.approx(M, rel=1e-12)
    assert o["disk_angular_momentum_z"] == pytest.approx(mr.sum() * r * vc, rel=1e-9)
    assert o["disk_angular_momentum"] == pytest.approx(mr.sum() * r * vc, rel=1e-9)
    assert o["escaping_mass"] == 0.0 and o["remnant_radius"] < r


def _radial(planet, speed_over_escape, k=20):
    _, _, _, _, M, R = planet
    d = np.random.default_rng(1).normal(size=(k, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    r = 2.0 * R
    return _with(planet, r * d, speed_over_escape * np.sqrt(2 * G * M / r) * d,
                 np.full(k, 1e-4 * M / k), np.full(k, 0.05 * R))


def test_particles_faster_than_escape_are_escaping(planet):
    _, _, _, _, M, _ = planet
    x, v, m, h = _radial(planet, 1.5)
    o = oc.outcome_measures(x, v, m, h)
    assert o["n_escaping"] == 20 and o["escaping_mass"] == pytest.approx(1e-4 * M, rel=1e-12)
    assert o["remnant_mass"] == pytest.approx(M, rel=1e-12) and o["disk_mass"] == 0.0
    assert oc.escaping_mass(m, oc.bound_particles(x, v, m, h)[0]) == o["escaping_mass"]


def test_bound_ejecta_falling_back_count_to_the_remnant(planet):
    """0.9 v_esc straight out: bound, with no angular momentum (r_c = 0), so not disk."""
    _, _, _, _, M, _ = planet
    x, v, m, h = _radial(planet, 0.9)
    o = oc.outcome_measures(x, v, m, h)
    assert o["escaping_mass"] == 0.0 and o["disk_mass"] == 0.0
    assert o["remnant_mass"] == pytest.approx(M * (1 + 1e-4), rel=1e-12)


def _two_clumps(planet, speed_over_escape):
    """A second body of half the mass 6 R away, receding at a multiple of the mutual escape speed."""
    x, v, m, h, M, R = planet
    d, M2 = 6.0 * R, 0.5 * M
    u = speed_over_escape * np.sqrt(2 * G * (M + M2) / d)
    return (np.r_[x, x + [d, 0.0, 0.0]], np.r_[v - [u * M2 / (M + M2), 0, 0], v + [u * M / (M + M2), 0, 0]],
            np.r_[m, 0.5 * m], np.r_[h, h])


@pytest.mark.parametrize("method", ["brute", "tree"])
def test_the_iteration_drops_an_unbound_second_clump(planet, method):
    x, v, m, h = _two_clumps(planet, 1.5)
    n = planet[0].shape[0]
    bound, iterations = oc.bound_particles(x, v, m, h, method=method)
    assert bound[:n].all() and not bound[n:].any() and iterations >= 2
    # the system-frame criterion counts the second clump as bound (each particle sits in its own
    # clump's potential well): the iteration is needed
    _, phi = gravity(x, m, h)
    assert bound_mass_fraction({"x": x, "v": v, "m": m, "phi": phi}) == 1.0
    o = oc.outcome_measures(x, v, m, h, method=method)
    assert o["escaping_mass"] == pytest.approx(0.5 * planet[4], rel=1e-12)


def test_a_bound_second_clump_stays(planet):
    x, v, m, h = _two_clumps(planet, 0.8)
    bound, _ = oc.bound_particles(x, v, m, h)
    assert bound.all()


@pytest.mark.parametrize("c_over_a", [0.5, 0.8, 1.0])
def test_oblateness_of_a_lattice_spheroid(c_over_a):
    a = 1.0e7
    s = a / 15
    g = np.arange(-a, a, s) + 0.5 * s
    p = np.array(np.meshgrid(g, g, g)).reshape(3, -1).T
    p = p[(p[:, 0] ** 2 + p[:, 1] ** 2) / a**2 + p[:, 2] ** 2 / (c_over_a * a) ** 2 <= 1]
    # measured (spacing a/15): within 0.006 of 1 - c/a
    assert oc.oblateness(p, np.ones(len(p))) == pytest.approx(1 - c_over_a, abs=0.01)
    # along x instead of z: the same
    assert oc.oblateness(p[:, ::-1], np.ones(len(p))) == pytest.approx(1 - c_over_a, abs=0.01)


def test_history_over_snapshots(planet):
    x, v, m, h, M, R = planet
    omega = 0.2 * np.sqrt(G * M / R**3)
    snaps = [{"t": 0.0, "x": x, "v": v}, {"t": 10.0, "x": x, "v": v + np.cross([0, 0, omega], x), "h": h}]
    hist = oc.outcome_history(snaps, m=m, h=h)
    assert list(hist["t"]) == [0.0, 10.0] and list(hist["disk_mass"]) == [0.0, 0.0]
    assert hist["remnant_omega"][1] == pytest.approx(omega, rel=1e-5)
    with pytest.raises(TypeError, match="unknown"):
        oc.outcome_history(snaps, m=m, h=h, tetha=0.3)
    with pytest.raises(KeyError, match="holds no h"):
        oc.outcome_history(snaps[:1], m=m)


def test_bad_arguments_are_refused(planet):
    x, v, m, h, _, _ = planet
    with pytest.raises(ValueError, match="unknown method"):
        oc.bound_particles(x, v, m, h, method="fmm")
    with pytest.raises(ValueError, match="shape"):
        oc.outcome_measures(x[:, :2], v, m, h)
    with pytest.raises(ValueError, match="positive"):
        oc.bound_particles(x, v, m, 0 * h)
    with pytest.raises(ValueError, match="radius_fraction"):
        oc.remnant_and_disk(x, v, m, np.ones(len(m), bool), radius_fraction=1.5)


def test_heat_is_counted_from_the_mechanically_bound_set(planet):
    """u = f |phi| binds every particle for f < 1 and none for f > 1, whatever the seed's potential."""
    x, v, m, h, M, R = planet
    _, phi = gravity(x, m, h, method="brute")
    for f, expect in ((0.5, len(m)), (0.9, len(m)), (1.1, 0)):
        bound, _ = oc.bound_particles(x, v, m, h, u=f * np.abs(phi))
        assert int(bound.sum()) == expect, f


def test_density_floor_keeps_a_falling_halo_out_of_the_radius(planet):
    """A sparse halo on radial orbits (bound, falling back) counts to the remnant but does not set R."""
    x, v, m, h, M, R = planet
    rng = np.random.default_rng(1)
    n = 200                                  # 20 % of the mass, 2-5 R out, falling radially
    r = R * rng.uniform(2.0, 5.0, n)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    xh, vh = r[:, None] * d, -0.3 * np.sqrt(G * M / r)[:, None] * d
    mh = np.full(n, 0.2 * M / n)
    xa, va, ma, ha = _with(planet, xh, vh, mh, np.full(n, 0.5 * R))
    rho_planet = read_planet(data_file("relaxed/Planet1035.dat")).rho
    rho = np.r_[rho_planet, np.full(n, 1e-3 * rho_planet.max())]
    floor = 0.01 * rho_planet.max()
    with_floor = oc.outcome_measures(xa, va, ma, ha, rho=rho, rho_surface=floor)
    without = oc.outcome_measures(xa, va, ma, ha)
    alone = oc.outcome_measures(x, v, m, h)
    for o in (with_floor, without):
        assert o["disk_mass"] == 0.0 and o["remnant_mass"] == pytest.approx(1.2 * M, rel=1e-12)
    # measured: R with the floor = the planet's own 95 % radius; without it 4 R and more
    assert with_floor["remnant_radius"] == pytest.approx(alone["remnant_radius"], rel=1e-12)
    assert without["remnant_radius"] > 3 * R
    assert with_floor["n_body"] == len(m) and with_floor["body_mass"] == pytest.approx(M, rel=1e-12)
    assert with_floor["remnant_oblateness"] == pytest.approx(alone["remnant_oblateness"], rel=1e-12)
    with pytest.raises(ValueError, match="both rho and rho_surface"):
        oc.outcome_measures(xa, va, ma, ha, rho=rho)
    with pytest.raises(ValueError, match="rho_surface must be a positive"):
        oc.outcome_measures(xa, va, ma, ha, rho=rho, rho_surface=-1.0)

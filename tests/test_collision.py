"""Project 2: a head-on collision conserves momentum to round-off and energy within 1 %."""
import numpy as np
import pytest

from sphcourse.scenes import collision_scene, mutual_escape_speed
from sphcourse.scenes.initial_conditions import make_planet
from sphcourse.solver.engine import run


@pytest.fixture(scope="module")
def head_on():
    planet = make_planet(500, method="sea")
    return run(collision_scene(planet, impact_parameter=0.0, t_end=2.0))


def test_head_on_collision_conservation(head_on):
    h = head_on.history
    mom = h["momentum"]
    scale = 0.5 * head_on.scene.particles.fields["m"].sum() * head_on.scene.meta["v_rel"]
    assert np.max(np.abs(mom - mom[0])) < 1e-12 * scale          # round-off (measured ~1e-16)
    assert abs(head_on.energy_drift()) < 0.01                     # default CFL 0.3
    assert head_on.t == pytest.approx(2.0 * head_on.scene.meta["t_contact"])
    # the planets did collide: kinetic energy went into heat
    assert h["E_internal"][-1] > 1.05 * h["E_internal"][0]


def test_setup_is_in_the_centre_of_mass_frame_with_spin():
    planet = make_planet(200, method="lattice")
    s = collision_scene(planet, impact_parameter=0.5, spin_period=3.5e4)
    f = s.particles.fields
    m = f["m"]
    M = m.sum()
    assert np.abs((m[:, None] * f["v"]).sum(0)).max() < 1e-9 * M * s.meta["v_rel"]
    assert np.abs((m[:, None] * f["x"]).sum(0)).max() < 1e-9 * M * s.meta["R"]
    R = s.meta["R"]
    assert s.meta["v_rel"] == pytest.approx(mutual_escape_speed(M / 2, R, M / 2, R))
    # spin: angular momentum about each planet's centre is along +z, L = I omega
    half = len(m) // 2
    x1 = f["x"][:half] - f["x"][:half].mean(0)
    v1 = f["v"][:half] - f["v"][:half].mean(0)
    L = np.cross(x1, m[:half, None] * v1).sum(0)
    I_zz = np.sum(m[:half] * (x1[:, 0] ** 2 + x1[:, 1] ** 2))
    assert L[2] == pytest.approx(I_zz * 2 * np.pi / 3.5e4, rel=1e-9)

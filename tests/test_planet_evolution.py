"""Project 2: a relaxed planet stays put; the relaxation scene stops by its rule."""
import numpy as np
import pytest

from sphcourse.scenes import planet_scene
from sphcourse.scenes.initial_conditions import make_planet
from sphcourse.solver.engine import run


@pytest.fixture(scope="module")
def relaxed():
    planet = make_planet(500, method="sea")
    res = run(planet_scene(planet, "relax", "test", relax=True, t_end=20.0, stop_after=2.0))
    return res


def test_relaxation_stops_by_its_rule(relaxed):
    assert relaxed.stopped_by is not None and "E_kin / |E_pot|" in relaxed.stopped_by
    h = relaxed.history
    assert h["E_kinetic"][-1] < 1e-4 * abs(h["E_potential"][-1])
    assert relaxed.summary()["stopped_by"] == relaxed.stopped_by


def test_shipped_relaxed_planet_is_what_planet_relax_makes():
    """sphcourse/data/relaxed/Planet1035.dat is the planet-relax scene's result (positions to
    1e-6 of the radius: the run is deterministic, the slack is for compiler round-off)."""
    from sphcourse.io.planet_file import read_planet
    from sphcourse.scenes import data_file, make_scene

    res = run(make_scene("planet-relax"))
    shipped = read_planet(data_file("relaxed/Planet1035.dat"))
    R = shipped.radius()
    assert np.max(np.abs(res.state["x"] - shipped.x)) < 1e-6 * R
    np.testing.assert_allclose(res.state["rho"], shipped.rho, rtol=1e-6)


def test_relaxed_planet_is_stable_for_10_dynamical_times():
    """The shipped relaxed planet, left alone (no damping) for 10 t_dyn, stays bound and put.

    Bounds: 90 % radius and core density drift < 5 %, energy drift < 1e-3, momentum to
    round-off. Measured: r90 -2.5 %, core density +0.62 %, energy -1.1e-5 (436 steps).
    """
    from sphcourse.course.analysis import body_measures
    from sphcourse.scenes import make_scene

    res = run(make_scene("planet-evolve", file="relaxed/Planet1035.dat", t_end=10.0))
    assert res.t == pytest.approx(10 * res.scene.meta["t_dyn"])
    st0 = {**res.scene.particles.fields}
    from sphcourse.io.planet_file import read_planet
    from sphcourse.scenes import data_file

    st0["rho"] = read_planet(data_file("relaxed/Planet1035.dat")).rho
    b0, b1 = body_measures(st0), body_measures(res.state)
    assert abs(b1["r90"] / b0["r90"] - 1) < 0.05
    assert abs(b1["rho_core"] / b0["rho_core"] - 1) < 0.05
    assert abs(res.energy_drift()) < 1e-3
    assert res.history["E_total"][-1] < 0                 # bound
    p = res.history["momentum"]
    m = st0["m"]
    assert np.max(np.abs(p - p[0])) < 1e-12 * m.sum() * 1e4   # round-off of a ~10 km/s scale

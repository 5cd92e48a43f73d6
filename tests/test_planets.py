"""Planet files (the manual's format), bad input, and the polytrope planets the course ships."""
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sphcourse.constants import JUPITER_MASS, JUPITER_RADIUS
from sphcourse.exact.polytrope import polytrope_n1
from sphcourse.io.planet_file import Planet, PlanetFileError, read_planet, write_planet
from sphcourse.scenes.initial_conditions import make_planet

DATA = Path(__file__).resolve().parent.parent / "sphcourse" / "data"
GOOD = "0 0 0 0 0 0 1 2 3\n1 0 0 0 1 0 1 2 3\n"


def planet_file(tmp_path, text, name="Planet0002.dat"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(0)
    n = 50
    pl = Planet(x=rng.normal(size=(n, 3)) * 1e7, v=rng.normal(size=(n, 3)), m=rng.uniform(1, 2, n) * 1e24,
                rho=rng.uniform(1, 5, n) * 1e3, p=rng.uniform(1, 5, n) * 1e11)
    path = write_planet(pl, tmp_path / "Planet0050.dat")
    back = read_planet(path)
    for f in ("x", "v", "m", "rho", "p"):
        np.testing.assert_array_equal(getattr(back, f), getattr(pl, f))
    assert oct(path.stat().st_mode & 0o777) == "0o644"


def test_plain_instructor_style_file_loads(tmp_path):
    pl = read_planet(planet_file(tmp_path, "  1.5e6 0 0  0 0 0  1e24 1000 1e11\n"
                                           "\n"
                                           "2e6\t0 0 0 0 0 1e24 900 9e10\n"), min_particles=2)
    assert pl.n == 2 and pl.x[1, 0] == 2e6
    np.testing.assert_allclose(pl.internal_energy(gamma=2.0), pl.p / pl.rho)


@pytest.mark.parametrize("text, message", [
    ("0 0 0 0 0 0 1 2\n", "line 1: expected 9 columns (x y z vx vy vz m rho p), found 8"),
    ("0 0 0 0 0 0 1 2 3\n0 0 1 0 0 0 1 2 3 4\n", "line 2: expected 9 columns"),
    ("0 0 0 0 0 0 1 2 3\n0 1 0 0 abc 0 1 2 3\n", "line 2, column 5 (vy): not a number: 'abc'"),
    ("0 0 0 0 0 0 nan 2 3\n", "line 1: m is NaN or infinite"),
    ("0 0 inf 0 0 0 1 2 3\n", "line 1: z is NaN or infinite"),
    ("0 0 0 0 0 0 1 2 3\n1 0 0 0 0 0 0 2 3\n", "line 2: m must be positive, got 0.0"),
    ("0 0 0 0 0 0 1 -2 3\n", "line 1: rho must be positive"),
    ("0 0 0 0 0 0 1 2 -3\n", "line 1: p must be positive"),
    ("# header only\n", "no particles in the file"),
    ("5 5 5 0 0 0 1 2 3\n0 0 0 0 0 0 1 2 3\n5 5 5 1 0 0 1 2 3\n",
     "line 3: duplicate position, the same as line 1"),
])
def test_bad_planet_files_are_refused_with_the_line(tmp_path, text, message):
    path = planet_file(tmp_path, text)
    with pytest.raises(PlanetFileError) as info:
        read_planet(path)
    assert message in str(info.value)
    assert str(path) in str(info.value)


def test_write_refuses_to_overwrite_and_leaves_no_partial_file(tmp_path):
    path = planet_file(tmp_path, GOOD)
    pl = read_planet(path, min_particles=2)
    with pytest.raises(FileExistsError, match="is kept"):
        write_planet(pl, path)
    assert path.read_text() == GOOD
    bad = Planet(x=pl.x, v=pl.v, m=np.array([1.0, -1.0]), rho=pl.rho, p=pl.p)
    with pytest.raises(PlanetFileError, match="particle 1: m must be positive"):
        write_planet(bad, tmp_path / "new.dat")
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]


def test_polytrope_is_hydrostatic_and_has_the_right_mass():
    r = np.linspace(1e3, JUPITER_RADIUS * (1 - 1e-6), 20001)
    rho, P, menc, K = polytrope_n1(r)
    assert menc[-1] == pytest.approx(JUPITER_MASS, rel=1e-6)
    np.testing.assert_allclose(P, K * rho**2)
    dPdr = np.gradient(P, r)
    G = 6.674e-11
    rhs = -G * menc * rho / r**2
    inner = slice(100, -100)
    np.testing.assert_allclose(dPdr[inner], rhs[inner], rtol=1e-4, atol=1e-6 * np.abs(rhs).max())
    # mass by integrating the density
    assert np.trapezoid(4 * np.pi * r**2 * rho, r) == pytest.approx(JUPITER_MASS, rel=1e-5)


@pytest.mark.parametrize("method", ["sea", "lattice"])
def test_generated_planet(method):
    pl = make_planet(1000, method=method)
    assert pl.m.sum() == pytest.approx(JUPITER_MASS, rel=1e-12)
    assert np.abs((pl.m[:, None] * pl.x).sum(0) / pl.m.sum()).max() < 1e-6 * JUPITER_RADIUS
    assert pl.radius() < JUPITER_RADIUS
    r = np.linalg.norm(pl.x, axis=1)
    rho_true = polytrope_n1(r)[0]
    inner = r < 0.8 * JUPITER_RADIUS
    # measured at N ~ 1000: median 4.1 % (both methods); at N ~ 5000: 1.4 % (sea), 1.7 % (lattice)
    assert np.median(np.abs(pl.rho[inner] / rho_true[inner] - 1)) < 0.06


def test_shipped_planets_load_and_follow_the_profile():
    files = sorted(DATA.glob("Planet*.dat"))
    assert [f.name for f in files] == ["Planet1035.dat", "Planet5923.dat"]
    pl = read_planet(DATA / "Planet5923.dat")
    assert pl.n == 5923
    r = np.linalg.norm(pl.x, axis=1)
    inner = r < 0.8 * JUPITER_RADIUS
    assert np.median(np.abs(pl.rho[inner] / polytrope_n1(r[inner])[0] - 1)) < 0.02
    particles = pl.to_particles(gamma=2.0)
    assert particles.n == 5923


def test_shipped_file_is_reproduced_by_its_command(tmp_path):
    res = subprocess.run([sys.executable, "-m", "sphcourse", "make-planet", "1000", str(tmp_path)],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    new = read_planet(tmp_path / "Planet1035.dat")
    old = read_planet(DATA / "Planet1035.dat")
    np.testing.assert_allclose(new.x, old.x, rtol=1e-12, atol=1e-3)
    np.testing.assert_allclose(new.rho, old.rho, rtol=1e-10)
    res = subprocess.run([sys.executable, "-m", "sphcourse", "make-planet", "1000", str(tmp_path)],
                         capture_output=True, text=True)
    assert res.returncode == 2 and "--overwrite" in res.stderr

"""Column density and slice rendering (sphcourse.course.render): normalisation, twins, mass, sarracen."""
import numpy as np
import pytest

from sphcourse.course import render
from sphcourse.io.planet_file import read_planet
from sphcourse.scenes import data_file
from sphcourse.solver.kernels import KERNELS


def _blobs(n=200, seed=3):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n, 3)), rng.uniform(1.0, 2.0, n), rng.uniform(0.2, 0.5, n)


@pytest.mark.parametrize("name", sorted(KERNELS))
def test_projected_kernel_integrates_to_one(name):
    """The projected kernel F(q) holds the particle's whole mass: int F 2 pi q dq = 1 (to 1e-5)."""
    k = KERNELS[name]
    q = np.linspace(0.0, k.support, 40001)
    F = render.projected_kernel(q, name)
    assert np.trapezoid(F * 2 * np.pi * q, q) == pytest.approx(1.0, abs=1e-5)
    assert F[-1] == 0.0 and np.all(np.diff(F) <= 1e-15)


@pytest.mark.parametrize("name", sorted(KERNELS))
def test_projected_kernel_matches_direct_line_integral(name):
    """F(q) against a midpoint-rule line integral of the 3-D kernel (to 1e-5 of F(0))."""
    k = KERNELS[name]
    for q in (0.0, 0.3, 0.99, 1.5):
        s = (np.arange(200000) + 0.5) * (k.support / 200000)
        direct = 2 * np.sum(k.W_numpy(np.sqrt(q * q + s * s), 1.0, 3)) * (k.support / 200000)
        peak = render.projected_kernel(0, name)
        assert render.projected_kernel(q, name) == pytest.approx(direct, abs=1e-5 * peak)


@pytest.mark.parametrize("name", sorted(KERNELS))
def test_compiled_renderers_match_numpy_twins(name):
    x, m, h = _blobs()
    a = render.column_density(x, m, h, name, resolution=(48, 40), exact_mass=False)
    b = render.column_density_numpy(x, m, h, name, resolution=(48, 40))
    assert a.data.shape == (40, 48)
    np.testing.assert_allclose(a.data, b.data, rtol=0, atol=1e-12 * b.data.max())
    for axis in ("x", "y", "z"):
        s1 = render.slice_density(x, m, h, name, axis=axis, at=0.1, resolution=32)
        s2 = render.slice_density_numpy(x, m, h, name, axis=axis, at=0.1, resolution=32)
        np.testing.assert_allclose(s1.data, s2.data, rtol=0, atol=1e-12 * s2.data.max())


def test_column_density_of_a_planet_holds_its_mass():
    """The manual's Figure 8 picture: the image integrates to the total mass within 1 %.

    Sampled at pixel centres (exact_mass=False) the 1035-particle planet at 200 x 200
    pixels gives the mass to 2.4e-7 (measured; bound 1e-2); with the default
    per-particle normalisation to round-off.
    """
    p = read_planet(data_file("Planet1035.dat"))
    h = p.smoothing_length(1.2)
    for exact, tol in ((False, 1e-2), (True, 1e-12)):
        img = render.column_density(p.x, p.m, h, resolution=200, exact_mass=exact)
        assert img.total() == pytest.approx(p.m.sum(), rel=tol)
        assert img.units == "kg m^-2" and img.axes == ("x", "y")


def test_exact_mass_keeps_particles_smaller_than_a_pixel():
    """At 8 x 8 pixels most particles cover no pixel centre; exact_mass still counts every one."""
    x, m, h = _blobs(n=50)
    h = h * 0.05
    coarse = render.column_density(x, m, h, resolution=8, exact_mass=True)
    assert coarse.total() == pytest.approx(m.sum(), rel=1e-12)
    sampled = render.column_density(x, m, h, resolution=8, exact_mass=False)
    assert abs(sampled.total() / m.sum() - 1) > 0.05      # point sampling misses them


def test_slice_through_a_uniform_lattice_gives_its_density():
    """Mid-plane slice of a unit-density cubic lattice: rho = 1 to 1 % away from the edges."""
    n = 16
    g = (np.arange(n) + 0.5) / n - 0.5
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    m = np.full(len(x), 1.0 / len(x))
    h = 1.3 / n
    img = render.slice_density(x, m, h, at=0.01, extent=(-0.2, 0.2, -0.2, 0.2), resolution=20)
    np.testing.assert_allclose(img.data, 1.0, rtol=1e-2)
    col = render.column_density(x, m, h, extent=(-0.2, 0.2, -0.2, 0.2), resolution=20, exact_mass=False)
    np.testing.assert_allclose(col.data, 1.0, rtol=1e-2)     # column through unit thickness


def test_agrees_with_sarracen():
    """Independent renderer: sarracen's column interpolation (same cubic kernel, support 2h).

    Measured agreement 9.5e-7 of the peak on this set-up; the bound is 1e-5.
    """
    pd = pytest.importorskip("pandas")
    sarracen = pytest.importorskip("sarracen")
    x, m, h = _blobs(n=300, seed=1)
    img = render.column_density(x, m, h, "cubic", resolution=64, exact_mass=False)
    sdf = sarracen.SarracenDataFrame(pd.DataFrame(
        {"x": x[:, 0], "y": x[:, 1], "z": x[:, 2], "m": m, "h": h, "rho": np.ones(len(m))}))
    x0, x1, y0, y1 = img.extent
    theirs = sarracen.interpolate.interpolate_3d_proj(sdf, "rho", x_pixels=64, y_pixels=64, xlim=(x0, x1),
                                                      ylim=(y0, y1), normalize=False)
    assert np.max(np.abs(theirs - img.data)) < 1e-5 * img.data.max()


def test_bad_input_is_refused():
    x, m, h = _blobs(n=10)
    with pytest.raises(ValueError, match=r"3-D positions of shape \(n, 3\)"):
        render.column_density(x[:, :2], m, h)
    with pytest.raises(ValueError, match="axis must be one of"):
        render.slice_density(x, m, h, axis="w")
    with pytest.raises(ValueError, match="smoothing lengths must be positive"):
        render.column_density(x, m, 0.0)
    with pytest.raises(ValueError, match="extent must be"):
        render.column_density(x, m, h, extent=(1, 0, 0, 1))

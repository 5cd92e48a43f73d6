"""Particle approximation: the compiled sums equal their numpy twins and reproduce known fields."""
import numpy as np
import pytest

from sphcourse.solver import approx
from sphcourse.solver.kernels import KERNELS

ALL = sorted(KERNELS)


def scattered(n, dim, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(0, 1, size=(n, dim))


@pytest.mark.parametrize("kernel", ALL)
@pytest.mark.parametrize("dim", (1, 2, 3))
def test_fast_sums_match_numpy_twins(kernel, dim):
    n = 300
    x = scattered(n, dim)
    m = np.random.default_rng(1).uniform(0.5, 1.5, n) / n
    h = {1: 0.02, 2: 0.06, 3: 0.12}[dim]
    rho = approx.density(x, m, h, kernel)
    np.testing.assert_allclose(rho, approx.density_numpy(x, m, h, kernel), rtol=1e-12)
    f = np.cos(4 * x[:, 0]) + x[:, -1] ** 2
    np.testing.assert_allclose(approx.interpolate(x, m, rho, f, h, kernel),
                               approx.interpolate_numpy(x, m, rho, f, h, kernel), rtol=1e-12, atol=1e-14)
    for form in ("standard", "difference"):
        g = approx.gradient(x, m, rho, f, h, kernel, form=form)
        g0 = approx.gradient_numpy(x, m, rho, f, h, kernel, form=form)
        np.testing.assert_allclose(g, g0, rtol=1e-11, atol=1e-11 * np.abs(g0).max())


@pytest.mark.parametrize("kernel", ALL)
def test_uniform_lattice_density_in_interior(kernel):
    """A 2-D square lattice of spacing dx and mass rho0 dx^2 gives rho0 away from the edges.

    With h = 2 dx every kernel is within 0.2 %; at h = 1.3 dx (the course's usual
    choice) within 2 % — Wendland C2 needs more neighbours than the B-splines.
    """
    dx = 0.05
    s = np.arange(0, 1 + 1e-9, dx)
    X, Y = np.meshgrid(s, s, indexing="ij")
    x = np.stack([X.ravel(), Y.ravel()], axis=1)
    rho0 = 3.0
    inner = np.all(np.abs(x - 0.5) < 0.3, axis=1)
    for eta, tol in ((2.0, 2e-3), (1.3, 2e-2)):
        rho = approx.density(x, rho0 * dx * dx, eta * dx, kernel)
        assert np.max(np.abs(rho[inner] / rho0 - 1)) < tol


@pytest.mark.parametrize("kernel", ALL)
def test_difference_gradient_of_linear_field_on_lattice(kernel):
    """Difference-form gradient of f = 2x + 1 on a regular 1-D lattice, interior particles.

    The discrete first moment of the kernel is not exactly -1 on a lattice, so the
    slope comes out within 3 % at h = 1.3 dx (measured: 0.7-1.9 %); the B-spline kernels
    are exact (1e-10) at h = 2 dx, where their lattice sums form a partition of unity.
    """
    dx = 0.01
    x = np.arange(0, 1 + 1e-12, dx)
    m = np.full_like(x, dx)
    inner = (x > 0.1) & (x < 0.9)
    for eta, tol in ((1.3, 3e-2), (2.0, 1e-10 if kernel in ("cubic", "quintic") else 1e-2)):
        h = eta * dx
        rho = approx.density(x, m, h, kernel)
        g = approx.gradient(x, m, rho, 2 * x + 1, h, kernel)[:, 0]
        np.testing.assert_allclose(g[inner], 2.0, rtol=tol)
    # a constant field has zero difference-form gradient everywhere, even at the edges
    assert np.max(np.abs(approx.gradient(x, m, rho, np.full_like(x, 5.0), h, kernel))) == 0.0


def test_bad_input_refused():
    with pytest.raises(ValueError, match="form must be"):
        approx.gradient(np.zeros(3), 1, 1, np.zeros(3), 0.1, form="symmetric")
    with pytest.raises(ValueError, match="f contains NaN"):
        approx.interpolate(np.arange(3.0), 1, 1, [0, np.nan, 1], 0.5)

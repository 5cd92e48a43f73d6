"""Invariants every kernel in the registry must satisfy (a new kernel is tested automatically).

Tolerances: normalisation 1e-6, first moments of the gradient 1e-6, gradient
against central finite differences 1e-6 (relative to max |dW/dr|), compiled vs
numpy twin 1e-13 relative.
"""
import math

import numpy as np
import pytest
from scipy.integrate import quad

from sphcourse.solver.kernels import KERNELS, get_kernel, smoothing_length

ALL = sorted(KERNELS)
DIMS = (1, 2, 3)
SURFACE = {1: 2.0, 2: 2.0 * math.pi, 3: 4.0 * math.pi}   # measure of the unit sphere in d dims


def radial_integral(fn, kern, h, dim):
    """∫ fn(r) dV over the support, exact radial reduction, break points at the spline knots."""
    pts = [h * q for q in (1.0, 2.0) if q < kern.support]
    val, _ = quad(lambda r: fn(r) * r ** (dim - 1), 0.0, kern.support * h,
                  points=pts, epsabs=1e-14, epsrel=1e-12, limit=200)
    return SURFACE[dim] * val


@pytest.mark.parametrize("name", ALL)
@pytest.mark.parametrize("dim", DIMS)
@pytest.mark.parametrize("h", [0.37, 1.0, 2.5])
def test_normalisation(name, dim, h):
    kern = get_kernel(name)
    total = radial_integral(lambda r: float(kern.W(r, h, dim)), kern, h, dim)
    assert abs(total - 1.0) < 1e-6


@pytest.mark.parametrize("name", ALL)
@pytest.mark.parametrize("dim", DIMS)
def test_normalisation_by_cartesian_cubature(name, dim):
    """Independent of the radial reduction: a midpoint sum on a Cartesian grid (1e-3)."""
    kern = get_kernel(name)
    h = 1.0
    n = {1: 4001, 2: 801, 3: 121}[dim]
    s = np.linspace(-kern.support * h, kern.support * h, n)
    dv = (s[1] - s[0]) ** dim
    grids = np.meshgrid(*([s] * dim), indexing="ij")
    r = np.sqrt(sum(g * g for g in grids))
    assert abs(kern.W(r, h, dim).sum() * dv - 1.0) < 1e-3


@pytest.mark.parametrize("name", ALL)
@pytest.mark.parametrize("dim", DIMS)
def test_compact_support_and_positivity(name, dim):
    kern = get_kernel(name)
    h = 0.8
    r_out = kern.support * h * np.array([1.0, 1.0 + 1e-12, 1.5, 10.0])
    assert np.all(kern.W(r_out, h, dim) == 0.0)
    assert np.all(kern.dWdr(r_out, h, dim) == 0.0)
    r_in = np.linspace(0, kern.support * h, 1000, endpoint=False)
    assert np.all(kern.W(r_in, h, dim) > 0.0)
    assert np.all(kern.dWdr(r_in[1:], h, dim) < 0.0)   # monotonically decreasing
    assert kern.dWdr(0.0, h, dim) == 0.0               # smooth at the centre


@pytest.mark.parametrize("name", ALL)
@pytest.mark.parametrize("dim", DIMS)
def test_gradient_matches_finite_differences(name, dim):
    kern = get_kernel(name)
    h = 1.3
    r = np.linspace(0.01, kern.support * h * 1.05, 777)
    eps = 1e-6 * h
    fd = (kern.W(r + eps, h, dim) - kern.W(r - eps, h, dim)) / (2 * eps)
    exact = kern.dWdr(r, h, dim)
    assert np.max(np.abs(fd - exact)) / np.max(np.abs(exact)) < 1e-6


@pytest.mark.parametrize("name", ALL)
@pytest.mark.parametrize("dim", (2, 3))
def test_vector_gradient_matches_finite_differences(name, dim):
    kern = get_kernel(name)
    h = 0.9
    rng = np.random.default_rng(3)
    dx = rng.uniform(-kern.support * h, kern.support * h, size=(200, dim))
    g = kern.gradW(dx, h)
    eps = 1e-6
    for c in range(dim):
        e = np.zeros(dim)
        e[c] = eps
        rp = np.linalg.norm(dx + e, axis=1)
        rm = np.linalg.norm(dx - e, axis=1)
        fd = (kern.W(rp, h, dim) - kern.W(rm, h, dim)) / (2 * eps)
        assert np.max(np.abs(fd - g[:, c])) < 1e-6 * np.max(np.abs(g))


@pytest.mark.parametrize("name", ALL)
@pytest.mark.parametrize("dim", DIMS)
def test_first_moments_of_gradient(name, dim):
    r"""∫ x_a ∂W/∂x_b dV = −δ_ab: diagonal from the radial form (1e-6), off-diagonal by symmetry."""
    kern = get_kernel(name)
    h = 0.7
    # ∫ x_a x_b / r W'(r) dV = δ_ab / d ∫ r W'(r) dV
    diag = radial_integral(lambda r: r * float(kern.dWdr(r, h, dim)), kern, h, dim) / dim
    assert abs(diag + 1.0) < 1e-6


@pytest.mark.parametrize("name", ALL)
def test_first_moments_cartesian_2d(name):
    """The full 2x2 moment matrix by a Cartesian midpoint sum (off-diagonals vanish), 2e-3."""
    kern = get_kernel(name)
    h = 1.0
    s = np.linspace(-kern.support * h, kern.support * h, 1201)
    X, Y = np.meshgrid(s, s, indexing="ij")
    dx = np.stack([X, Y], axis=-1)
    g = kern.gradW(dx, h)
    dv = (s[1] - s[0]) ** 2
    M = np.array([[np.sum(dx[..., a] * g[..., b]) * dv for b in range(2)] for a in range(2)])
    np.testing.assert_allclose(M, -np.eye(2), atol=2e-3)


@pytest.mark.parametrize("name", ALL)
@pytest.mark.parametrize("dim", DIMS)
def test_compiled_matches_numpy_twin(name, dim):
    kern = get_kernel(name)
    r = np.linspace(0, 3.5, 2001)
    for h in (0.5, 1.0, 1.7):
        np.testing.assert_allclose(kern.W(r, h, dim), kern.W_numpy(r, h, dim), rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(kern.dWdr(r, h, dim), kern.dWdr_numpy(r, h, dim), rtol=1e-13, atol=1e-15)


def test_cubic_matches_textbook_constants():
    """The manual's cubic spline: W(0) = sigma_d / h^d with sigma = 2/3, 10/(7 pi), 1/pi."""
    k = get_kernel("cubic")
    assert k.W(0.0, 1.0, 1) == pytest.approx(2 / 3)
    assert k.W(0.0, 1.0, 2) == pytest.approx(10 / (7 * math.pi))
    assert k.W(0.0, 1.0, 3) == pytest.approx(1 / math.pi)
    assert k.W(1.0, 1.0, 1) == pytest.approx(2 / 3 * 0.25)


def test_h_broadcasts_against_r():
    k = get_kernel("cubic")
    r = np.array([[0.0, 0.5], [1.0, 1.5]])
    h = np.array([1.0, 2.0])
    out = k.W(r, h, 1)
    assert out.shape == (2, 2)
    assert out[0, 1] == pytest.approx(float(k.W(0.5, 2.0, 1)))


def test_bad_arguments_are_refused():
    k = get_kernel("cubic")
    with pytest.raises(ValueError, match="dim must be 1, 2 or 3"):
        k.W(0.1, 1.0, 4)
    with pytest.raises(ValueError, match="smoothing length h must be positive"):
        k.W(0.1, 0.0)
    with pytest.raises(ValueError,
                       match="unknown kernel 'cubik'; known kernels: cubic, quintic, wendland_c2"):
        get_kernel("cubik")


def test_smoothing_length_eqn10():
    # Table 1, right-hand side: m = 0.001875, rho = 0.25 -> dx = 0.0075
    assert smoothing_length(0.001875, 0.25, eta=1.3, dim=1) == pytest.approx(1.3 * 0.0075)
    assert smoothing_length(1.0, 1.0 / 8.0, eta=1.2, dim=3) == pytest.approx(2.4)
    with pytest.raises(ValueError):
        smoothing_length(-1.0, 1.0)


# --- lattice sums at integer eta (chapter 03, section 2) -----------------------------------
# The density sum rho = sum_j m W(|x - x_j|, h) of a unit-density lattice of spacing dx, at a
# particle far from its edges, with h = eta dx. In 1-D a B-spline's shifted copies form a
# partition of unity at integer eta: the sum is exact to round-off. The 2-D kernels are radial,
# not products of 1-D splines, and the sum is not exact. Measured (signed rho/rho_0 - 1, the
# square lattice; direct sum and approx.density agree to 1e-11 relative):
LATTICE_2D_ERROR = {("cubic", 1): +8.618328e-04, ("cubic", 2): -4.238713e-05,
                    ("quintic", 1): +6.322459e-05, ("quintic", 2): -7.707703e-07}
#: tolerance on the values above: relative, covering their 7-digit rounding
LATTICE_RTOL = 1e-5
#: "exact to round-off" in 1-D: the sum of about 2 kappa eta terms of order 1
LATTICE_1D_ATOL = 1e-13


def lattice_sum_error(name, eta, dim):
    """rho/rho_0 - 1 at a lattice point: spacing 1, mass 1, h = eta, every offset in the support."""
    kern = get_kernel(name)
    n = int(np.ceil(kern.support * eta)) + 1
    k = np.arange(-n, n + 1, dtype=float)
    r = np.abs(k) if dim == 1 else np.hypot(*np.meshgrid(k, k)).ravel()
    return float(np.sum(kern.W(r, float(eta), dim))) - 1.0


@pytest.mark.parametrize("name, eta", sorted(LATTICE_2D_ERROR))
def test_b_spline_lattice_sums_at_integer_eta(name, eta):
    """Exact in 1-D, not in 2-D: the values chapter 03 quotes (8.6e-4 and 4.2e-5 for the cubic)."""
    assert abs(lattice_sum_error(name, eta, 1)) < LATTICE_1D_ATOL
    measured = lattice_sum_error(name, eta, 2)
    assert measured == pytest.approx(LATTICE_2D_ERROR[name, eta], rel=LATTICE_RTOL)
    # the chapter's own lattice (21 x 21 points of spacing 0.05, its central particles) and
    # the library's density summation give the same number
    from sphcourse.solver import approx

    dx = 0.05
    s = np.arange(21) * dx
    X, Y = np.meshgrid(s, s, indexing="ij")
    points = np.stack([X.ravel(), Y.ravel()], axis=1)
    inner = np.all(np.abs(points - 0.5) < 0.1, axis=1)
    rho = approx.density(points, dx * dx, eta * dx, name)[inner]
    np.testing.assert_allclose(rho - 1.0, measured, rtol=1e-9)


def test_wendland_lattice_sum_is_not_exact_even_in_1d():
    """The partition of unity is a B-spline property: the Wendland kernel misses in 1-D too."""
    assert lattice_sum_error("wendland_c2", 1, 1) == pytest.approx(1.5625e-02, rel=1e-4)
    assert lattice_sum_error("wendland_c2", 2, 1) == pytest.approx(9.765625e-04, rel=1e-4)

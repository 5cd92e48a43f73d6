"""Softened self-gravity (sphcourse.solver.gravity): the pair law, brute force and the tree.

Tolerances (measured values in brackets, on the development machine):

* pair law phi and dphi/dr continuous at R = 1 and R = 2: values at R(1 -+ 1e-13)
  agree to 1e-12 relative [4e-13, the slope times the step];
  dphi/dr = d phi/dr by central differences in all three regimes: 1e-8 relative [1e-10];
* m_i a_i = -dE_pot/dx_i by central differences for a pair in every regime and
  for a softened cluster: 1e-7 of max |m a| [1e-10 - 1.5e-9];
* Newton's third law: |sum m_i a_i| <= 1e-14 sum |m_i a_i| [2e-17];
* compiled brute force vs the numpy twin: 1e-12 relative to max |a|, max |phi| [1e-15];
* serial vs parallel kernels, 1 vs 2 threads: bitwise identical;
* uniform sphere, N = 6000, h = 0.65 (V/N)^(1/3): E_pot = -3GM^2/(5R) within 1 %
  (sampling scatter 0.24 % (1 sigma, 20 seeds) plus a softening bias of -0.14 %),
  and the expectation of the softened pair sum within 1 % [seed 0: -0.33 %, -0.20 %];
* tree vs brute force on a 4000-particle Plummer sphere: median relative force
  error < 1e-3 at theta = 0.5 and decreasing for theta = 0.8, 0.5, 0.3
  [8.5e-4, 5.9e-4, 2.0e-4]; theta = 0 equal to brute force to 1e-12 [7e-15].
"""
import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.spatial import cKDTree
from threadcheck import threads_used

from sphcourse.solver import gravity as grav
from sphcourse.solver.gravity import (
    GRAVITY_METHODS,
    gravity,
    gravity_numpy,
    potential_energy,
    softened_dphidr,
    softened_phi,
    tree_gravity,
)


# --- particle sets ---------------------------------------------------------------------
def plummer(n, seed=0, k_neigh=33):
    """A Plummer sphere (scale radius 1, total mass 1), h = half the distance to the
    32nd neighbour (so the 2h support holds ~32 neighbours)."""
    rng = np.random.default_rng(seed)
    r = 1.0 / np.sqrt(rng.uniform(1e-6, 1.0, n) ** (-2.0 / 3.0) - 1.0)
    r = np.minimum(r, 30.0)
    u = rng.normal(size=(n, 3))
    x = r[:, None] * u / np.linalg.norm(u, axis=1)[:, None]
    d, _ = cKDTree(x).query(x, k=k_neigh)
    return x, np.full(n, 1.0 / n), 0.5 * d[:, -1]


def uniform_ball(n, radius, rng):
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    return u * radius * rng.uniform(0.0, 1.0, n)[:, None] ** (1.0 / 3.0)


def clustered(n, dim, seed):
    """Two Gaussian blobs plus a few duplicated particles, variable h and m."""
    rng = np.random.default_rng(seed)
    x = np.concatenate([rng.normal(0.0, 1.0, (n // 2, dim)),
                        rng.normal(3.0, 0.3, (n - n // 2, dim))])
    x[-5:] = x[:5]                                  # coincident pairs
    m = rng.uniform(0.5, 2.0, n)
    h = rng.uniform(0.05, 0.4, n)
    return x, m, h


def rel_err(a, b):
    return np.linalg.norm(a - b, axis=1) / np.linalg.norm(b, axis=1)


# --- the pair law ------------------------------------------------------------------------
@pytest.mark.parametrize("h", [0.3, 1.0, 7.0])
def test_pair_law_continuous_at_knots(h):
    for R in (1.0, 2.0):
        r = R * h * np.array([1 - 1e-13, 1.0, 1 + 1e-13])
        for fn in (softened_phi, softened_dphidr):
            v = fn(r, h)
            assert np.ptp(v) <= 1e-12 * abs(v[1])
    assert softened_dphidr(0.0, h) == 0.0
    assert softened_phi(0.0, h) == pytest.approx(-1.4 / h, rel=1e-15)
    assert softened_phi(2 * h, h) == pytest.approx(-0.5 / h, rel=1e-14)
    assert softened_dphidr(2 * h, h) == pytest.approx(0.25 / h**2, rel=1e-14)


def test_pair_law_is_newtonian_beyond_2h():
    h = 0.4
    r = np.linspace(2 * h, 50.0, 1001)
    assert np.array_equal(softened_dphidr(r, h), 1.0 / r**2)
    assert np.array_equal(softened_phi(r, h), -1.0 / r)


@pytest.mark.parametrize("R", [0.1, 0.5, 0.9, 1.1, 1.5, 1.9, 2.5, 10.0])
def test_dphidr_is_derivative_of_phi(R):
    h = 0.7
    r = R * h
    eps = 1e-5 * h
    fd = (softened_phi(r + eps, h) - softened_phi(r - eps, h)) / (2 * eps)
    assert abs(fd - softened_dphidr(r, h)) <= 1e-8 * abs(softened_dphidr(r, h))


def test_pair_law_matches_numpy_twin_and_broadcasts():
    r = np.linspace(0.0, 5.0, 701)[:, None]
    h = np.array([0.3, 1.0, 2.2])[None, :]
    assert softened_phi(r, h).shape == (701, 3)
    assert np.allclose(softened_phi(r, h), grav._phi_np(r, h), rtol=1e-13, atol=0)
    d = softened_dphidr(r[1:], h)
    assert np.allclose(d, grav._dphidr_np(r[1:], h), rtol=1e-13, atol=0)


def test_pair_law_rejects_bad_input():
    with pytest.raises(ValueError, match="smoothing length"):
        softened_phi(1.0, 0.0)
    with pytest.raises(ValueError, match="non-negative"):
        softened_dphidr(-1.0, 1.0)


# --- force is minus the gradient of the potential energy --------------------------------
def energy(x, m, h):
    _, phi = gravity(x, m, h, G=1.0)
    return potential_energy(m, phi)


def check_force_is_gradient(x, m, h, eps):
    acc, _ = gravity(x, m, h, G=1.0)
    scale = np.max(np.abs(m[:, None] * acc))
    for i in range(len(x)):
        for k in range(x.shape[1]):
            xp, xm = x.copy(), x.copy()
            xp[i, k] += eps
            xm[i, k] -= eps
            fd = -(energy(xp, m, h) - energy(xm, m, h)) / (2 * eps)
            assert abs(fd - m[i] * acc[i, k]) <= 1e-7 * scale, (i, k)


@pytest.mark.parametrize("r", [0.15, 0.45, 0.8, 1.3, 2.5])
def test_pair_force_is_minus_grad_energy_in_every_regime(r):
    # h_i = 0.2, h_j = 0.5: r/h runs through both inner, mixed, both outer and Newtonian
    direction = np.array([0.6, -0.48, 0.64])
    x = np.array([[0.1, 0.2, -0.3], [0.1, 0.2, -0.3]])
    x[1] += r * direction
    m = np.array([1.5, 0.7])
    h = np.array([0.2, 0.5])
    check_force_is_gradient(x, m, h, eps=1e-6)


def test_cluster_force_is_minus_grad_energy():
    rng = np.random.default_rng(3)
    x = rng.uniform(-1, 1, (12, 3))
    m = rng.uniform(0.5, 1.5, 12)
    h = rng.uniform(0.2, 0.8, 12)
    check_force_is_gradient(x, m, h, eps=1e-6)


def test_far_field_is_point_mass():
    G, mj = 6.674e-11, 3.0e20
    x = np.array([[0.0, 0.0, 0.0], [0.0, 5.0e4, 0.0]])
    acc, phi = gravity(x, np.array([1.0, mj]), 1.0e3, G=G)
    assert acc[0, 1] == pytest.approx(G * mj / 5.0e4**2, rel=1e-14)
    assert phi[0] == pytest.approx(-G * mj / 5.0e4, rel=1e-14)
    # a cluster seen from far away: G M / r^2 and -G M / r up to (size / r)^2
    rng = np.random.default_rng(0)
    xc = rng.normal(0.0, 1.0, (200, 3))
    probe = np.array([[400.0, 0.0, 0.0]])
    m = np.concatenate([np.full(200, 0.01), [1e-9]])
    acc, phi = gravity(np.concatenate([xc, probe]), m, 0.1, G=1.0)
    com = np.sum(m[:200, None] * xc, axis=0) / 2.0
    d = probe[0] - com
    assert np.linalg.norm(acc[-1]) == pytest.approx(2.0 / np.dot(d, d), rel=1e-4)
    assert phi[-1] == pytest.approx(-2.0 / np.linalg.norm(d), rel=1e-4)


def test_coincident_particles_feel_no_force_from_each_other():
    x = np.zeros((3, 3))
    acc, phi = gravity(x, np.array([1.0, 2.0, 3.0]), np.array([0.5, 1.0, 2.0]), G=1.0)
    assert np.all(acc == 0.0)
    # Phi_0 = sum_j m_j (phi(0, h_0) + phi(0, h_j)) / 2, no self term
    expect = 0.5 * (2.0 * (-1.4 / 0.5 - 1.4 / 1.0) + 3.0 * (-1.4 / 0.5 - 1.4 / 2.0))
    assert phi[0] == pytest.approx(expect, rel=1e-14)


# --- brute force -----------------------------------------------------------------------------
@pytest.mark.parametrize("dim", (1, 2, 3))
def test_brute_matches_numpy_twin(dim):
    x, m, h = clustered(600, dim, seed=dim)
    acc, phi = gravity(x, m, h, G=2.5)
    acc_np, phi_np = gravity_numpy(x, m, h, G=2.5, block=100)
    assert acc.shape == (600, dim) and phi.shape == (600,)
    assert np.max(np.abs(acc - acc_np)) <= 1e-12 * np.max(np.abs(acc_np))
    assert np.max(np.abs(phi - phi_np)) <= 1e-12 * np.max(np.abs(phi_np))


def test_newtons_third_law():
    x, m, h = clustered(2000, 3, seed=7)
    acc, _ = gravity(x, m, h, G=1.0)
    f = m[:, None] * acc
    assert np.max(np.abs(f.sum(axis=0))) <= 1e-14 * np.sum(np.abs(f))


def test_serial_and_parallel_brute_are_bitwise_identical():
    x, m, h = clustered(1500, 3, seed=11)
    cols = [np.ascontiguousarray(x[:, k]) for k in range(3)]
    out = []
    for parallel in (False, True):
        acc, phi = np.zeros((1500, 3)), np.zeros(1500)
        grav._brute_sum(*cols, m, h, True, acc, phi, parallel)
        out.append((acc, phi))
    assert np.array_equal(out[0][0], out[1][0]) and np.array_equal(out[0][1], out[1][1])


@pytest.mark.parametrize("method", sorted(GRAVITY_METHODS))
def test_result_independent_of_thread_count(method, two_threads):
    x, m, h = plummer(6000, seed=5)          # above every parallel threshold
    res = []
    for threads in (1, 2):
        assert threads_used(threads) == threads
        res.append(gravity(x, m, h, G=1.0, method=method))
    assert np.array_equal(res[0][0], res[1][0]) and np.array_equal(res[0][1], res[1][1])


def test_uniform_sphere_potential_energy():
    """E_pot of N = 6000 random particles in a ball vs -3 G M^2 / (5 R), within 1 %."""
    n, radius, mass, G = 6000, 2.0, 5.0, 1.0
    x = uniform_ball(n, radius, np.random.default_rng(0))
    h = 0.65 * (4.0 / 3.0 * math.pi * radius**3 / n) ** (1.0 / 3.0)
    m = mass / n
    _, phi = gravity(x, m, h, G=G)
    e = potential_energy(m, phi)
    e0 = -0.6 * G * mass**2 / radius
    assert abs(e / e0 - 1.0) < 0.01
    # the same against the expectation of the softened pair sum (pair-distance law of a ball)
    def p(r):
        return 3 * r**2 / radius**3 - 9 * r**3 / (4 * radius**4) + 3 * r**5 / (16 * radius**6)

    mean_phi, _ = quad(lambda r: float(softened_phi(r, h)) * p(r), 0, 2 * radius,
                       points=[h, 2 * h], limit=200)
    e_expected = 0.5 * G * m * m * n * (n - 1) * mean_phi
    assert abs(e / e_expected - 1.0) < 0.01


# --- the tree ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def plummer_reference():
    x, m, h = plummer(4000, seed=1)
    acc, phi = gravity(x, m, h, G=1.0)
    return x, m, h, acc, phi


def test_tree_theta_zero_is_direct_sum(plummer_reference):
    x, m, h, acc, phi = plummer_reference
    at, pt = gravity(x, m, h, G=1.0, method="tree", theta=0.0)
    assert np.max(np.abs(at - acc)) <= 1e-12 * np.max(np.abs(acc))
    assert np.max(np.abs(pt - phi)) <= 1e-12 * np.max(np.abs(phi))


def test_tree_error_small_and_decreasing_with_theta(plummer_reference):
    x, m, h, acc, phi = plummer_reference
    med = {}
    for theta in (0.8, 0.5, 0.3):
        at, pt = gravity(x, m, h, G=1.0, method="tree", theta=theta)
        med[theta] = np.median(rel_err(at, acc))
        assert np.median(np.abs(pt / phi - 1.0)) < med[theta]    # potential is easier
    assert med[0.5] < 1e-3
    assert med[0.8] > med[0.5] > med[0.3]


def test_tree_quadrupole_is_more_accurate(plummer_reference):
    x, m, h, acc, _ = plummer_reference
    mono, _ = tree_gravity(x, m, h, G=1.0, theta=0.6)
    quad_, _ = tree_gravity(x, m, h, G=1.0, theta=0.6, quadrupole=True)
    assert np.median(rel_err(quad_, acc)) < 0.6 * np.median(rel_err(mono, acc))


def test_tree_newtons_third_law_approximately(plummer_reference):
    x, m, h, _, _ = plummer_reference
    at, _ = gravity(x, m, h, G=1.0, method="tree", theta=0.5)
    f = m[:, None] * at
    assert np.max(np.abs(f.sum(axis=0))) <= 1e-3 * np.sum(np.abs(f))


@pytest.mark.parametrize("dim", (1, 2, 3))
@pytest.mark.parametrize("leaf_size", (1, 8))
def test_tree_in_every_dimension_with_duplicates(dim, leaf_size):
    x, m, h = clustered(700, dim, seed=20 + dim)
    x = np.concatenate([x, np.repeat(x[:1], 40, axis=0)])      # a pile of 41 particles
    m = np.concatenate([m, np.full(40, 1.0)])
    h = np.concatenate([h, np.full(40, 0.1)])
    acc, phi = gravity(x, m, h, G=1.0)
    a0, p0 = tree_gravity(x, m, h, G=1.0, theta=0.0, leaf_size=leaf_size)
    assert a0.shape == (740, dim)
    assert np.max(np.abs(a0 - acc)) <= 1e-12 * np.max(np.abs(acc))
    assert np.max(np.abs(p0 - phi)) <= 1e-12 * np.max(np.abs(phi))
    at, _ = tree_gravity(x, m, h, G=1.0, theta=0.5, leaf_size=leaf_size)
    assert np.median(rel_err(at, acc)) < 1e-2


@pytest.mark.parametrize("method", sorted(GRAVITY_METHODS))
@pytest.mark.parametrize("n", (0, 1, 2, 3))
def test_tiny_and_degenerate_sets(method, n):
    x = np.zeros((n, 3))
    x[:, 0] = np.arange(n)
    acc, phi = gravity(x, 1.0, 0.1, G=1.0, method=method)
    ref_a, ref_p = gravity_numpy(x, 1.0, 0.1, G=1.0)
    assert acc.shape == (n, 3) and phi.shape == (n,)
    assert np.allclose(acc, ref_a, rtol=1e-12, atol=0) and np.allclose(phi, ref_p, rtol=1e-12, atol=0)
    # all particles at one point, far more than a leaf holds: finite, no force
    acc, phi = gravity(np.ones((100, 3)), 1.0, 0.1, G=1.0, method=method)
    assert np.all(acc == 0.0) and np.allclose(phi, -99 * 1.4 / 0.1, rtol=1e-13)


def test_tree_nearly_coincident_particles_hit_depth_cap():
    x = np.zeros((50, 3))
    x[:, 0] = np.arange(50) * 1e-300            # distinct, but far below any cube the tree can split
    x = np.concatenate([x, np.random.default_rng(0).normal(size=(50, 3))])
    acc, phi = gravity(x, 1.0, 0.05, G=1.0)
    at, pt = tree_gravity(x, 1.0, 0.05, G=1.0, theta=0.0, leaf_size=1)
    assert np.max(np.abs(at - acc)) <= 1e-12 * np.max(np.abs(acc))


# --- API and validation -------------------------------------------------------------------
def test_potential_false_and_G_scaling():
    x, m, h = clustered(300, 3, seed=2)
    a1, p1 = gravity(x, m, h, G=1.0)
    a2, p2 = gravity(x, m, h, G=3.0, potential=False)
    assert p2 is None
    assert np.allclose(a2, 3.0 * a1, rtol=1e-15, atol=0)
    _, pt = gravity(x, m, h, method="tree", potential=False)
    assert pt is None


def test_positions_as_1d_array():
    x = np.linspace(0.0, 1.0, 50)
    acc, phi = gravity(x, 1.0, 0.05, G=1.0)
    assert acc.shape == (50, 1)
    assert np.allclose(acc[:, 0], -acc[::-1, 0], rtol=1e-12, atol=1e-12)   # mirror symmetry


def test_unknown_method_lists_known_ones():
    with pytest.raises(ValueError, match=r"unknown gravity method 'fmm'; known: brute, tree"):
        gravity(np.zeros((3, 3)), 1.0, 1.0, method="fmm")


def test_negative_theta_refused():
    with pytest.raises(ValueError, match=r"theta must be finite and >= 0.*-0.1"):
        gravity(np.zeros((3, 3)), 1.0, 1.0, method="tree", theta=-0.1)
    with pytest.raises(ValueError, match="theta"):
        tree_gravity(np.zeros((3, 3)), 1.0, 1.0, theta=float("nan"))


def test_bad_inputs_refused():
    x = np.random.default_rng(0).normal(size=(10, 3))
    bad = x.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        gravity(bad, 1.0, 1.0)
    with pytest.raises(ValueError, match="NaN"):
        gravity(bad, 1.0, 1.0, method="tree")
    with pytest.raises(ValueError, match=r"masses m must be a scalar or have shape \(10,\)"):
        gravity(x, np.ones(9), 1.0)
    with pytest.raises(ValueError, match="smoothing lengths h must be positive"):
        gravity(x, 1.0, np.r_[np.ones(9), 0.0])
    with pytest.raises(ValueError, match="masses m must be positive"):
        gravity(x, -1.0, 1.0)
    with pytest.raises(ValueError, match="G must be positive"):
        gravity(x, 1.0, 1.0, G=0.0)
    with pytest.raises(ValueError, match="positions must have shape"):
        gravity(np.zeros((4, 5)), 1.0, 1.0)

"""Every registered kernel goes through the same tests; a kernel registered at run time is
either computed correctly by every compiled path or refused with a clear error, never wrong.

The tests are parametrised over ``KERNELS`` at collection time, so a kernel registered in
``sphcourse/solver/kernels.py`` is tested without a line added here. Tolerances: normalisation
1e-6 (quadrature), compiled vs numpy twin 1e-13 relative, pair loops vs ``solver/naive.py``
1e-12 (density) and 1e-11 of the largest term (forces, heating).
"""
import math

import numpy as np
import pytest
from scipy.integrate import quad

from sphcourse.course import render
from sphcourse.solver import approx, naive
from sphcourse.solver import kernels as K
from sphcourse.solver.effects import density, pressure, viscosity
from sphcourse.solver.neighbours import find_pairs, neighbour_lists

REGISTERED = sorted(K.KERNELS)
DIMS = (1, 2, 3)
SURFACE = {1: 2.0, 2: 2.0 * math.pi, 3: 4.0 * math.pi}


def particles(dim, seed=0):
    """A jittered lattice with variable h, random velocities and energies."""
    n1 = {1: 40, 2: 10, 3: 6}[dim]
    rng = np.random.default_rng(seed + dim)
    s = (np.arange(n1) + 0.5) / n1
    x = np.stack([g.ravel() for g in np.meshgrid(*([s] * dim), indexing="ij")], axis=1)
    x = x + rng.normal(0, 0.1 / n1, x.shape)
    n = x.shape[0]
    h = 1.3 / n1 * rng.uniform(0.9, 1.1, n)
    return x, rng.normal(0, 1, x.shape), rng.uniform(0.5, 1.5, n) / n, h, rng.uniform(1, 2, n)


def full_lists(x, h, kern):
    return neighbour_lists(x, h, kern.support)


# --- the same tests for every registered kernel ---------------------------------------
@pytest.mark.parametrize("name", REGISTERED)
@pytest.mark.parametrize("dim", DIMS)
def test_normalisation(name, dim):
    kern = K.get_kernel(name)
    h = 0.8
    knots = [h * q for q in range(1, int(math.ceil(kern.support)))]
    val, _ = quad(lambda r: float(kern.W(r, h, dim)) * r ** (dim - 1), 0.0, kern.support * h,
                  points=knots or None, epsabs=1e-14, epsrel=1e-12, limit=200)
    assert abs(SURFACE[dim] * val - 1.0) < 1e-6


@pytest.mark.parametrize("name", REGISTERED)
@pytest.mark.parametrize("dim", DIMS)
def test_compiled_value_and_gradient_match_the_numpy_twin(name, dim):
    kern = K.get_kernel(name)
    r = np.linspace(0.0, 1.2 * kern.support, 1501)
    h = np.linspace(0.6, 1.4, r.size)
    np.testing.assert_allclose(kern.W(r, h, dim), kern.W_numpy(r, h, dim), rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(kern.dWdr(r, h, dim), kern.dWdr_numpy(r, h, dim), rtol=1e-13, atol=1e-15)
    w = kern.W(r, h, dim)
    assert np.all(w[r < kern.support * h] > 0) and np.all(w[r >= kern.support * h] == 0)


@pytest.mark.parametrize("name", REGISTERED)
@pytest.mark.parametrize("dim", DIMS)
def test_pair_loops_match_the_naive_twins(name, dim):
    """density, pressure (both energy forms summed alike) and viscosity against solver/naive.py."""
    kern = K.get_kernel(name)
    x, v, m, h, e = particles(dim)
    nbrs = full_lists(x, h, kern)
    rho = density.density_sum(x, m, h, nbrs, kern, dim)
    np.testing.assert_allclose(rho, naive.density(x, m, h, kern), rtol=1e-12)
    p, c = naive.eos(rho, e, 5 / 3)
    dv, de = pressure.pressure_force(x, v, m, h, rho, p, nbrs, kern, dim)
    dv0, de0 = naive.accelerations(x, v, m, h, rho, p, kernel=kern, viscosity=False)
    np.testing.assert_allclose(dv, dv0, rtol=0, atol=1e-11 * np.abs(dv0).max())
    np.testing.assert_allclose(de, de0, rtol=0, atol=1e-11 * np.abs(de0).max())
    _, de_asym = pressure.pressure_force(x, v, m, h, rho, p, nbrs, kern, dim, energy_form="asymmetric")
    total = (m * de).sum()                  # the same total heating (energy conservation)
    assert (m * de_asym).sum() == pytest.approx(total, rel=1e-10, abs=1e-12 * (m * np.abs(de)).sum())
    dv, de, mu = viscosity.monaghan_viscosity(x, v, m, h, rho, c, nbrs, kern, dim)
    dv0, de0 = naive.accelerations(x, v, m, h, rho, np.zeros_like(rho), c, kernel=kern)
    np.testing.assert_allclose(dv, dv0, rtol=0, atol=1e-11 * np.abs(dv0).max())
    np.testing.assert_allclose(de, de0, rtol=0, atol=1e-11 * np.abs(de0).max())
    assert mu.max() > 0


# --- kernels registered at run time -----------------------------------------------------
def _cubic_shape(q, dim):          # the cubic spline once more, written with np.piecewise
    q = np.asarray(q, dtype=np.float64)
    return np.piecewise(q, [q < 1, (q >= 1) & (q < 2)], [lambda s: 1 - 1.5 * s**2 + 0.75 * s**3,
                                                         lambda s: 0.25 * (2 - s) ** 3, 0.0])


def _cubic_dshape(q, dim):
    q = np.asarray(q, dtype=np.float64)
    return np.piecewise(q, [q < 1, (q >= 1) & (q < 2)], [lambda s: -3 * s + 2.25 * s**2,
                                                         lambda s: -0.75 * (2 - s) ** 2, 0.0])


def cubic_copy(name, kernel_id):
    sigma = {1: 2.0 / 3.0, 2: 10.0 / (7.0 * math.pi), 3: 1.0 / math.pi}
    return K.Kernel(name, kernel_id, 2.0, sigma, _cubic_shape, _cubic_dshape, "a copy of the cubic spline")


@pytest.fixture
def registry():
    """The registry, restored (contents and order) after the test."""
    saved = dict(K.KERNELS)
    yield K.KERNELS
    K.KERNELS.clear()
    K.KERNELS.update(saved)


def dispatch_paths(kern):
    """Every public function that runs compiled code on a kernel, with the values it gives."""
    out = {}
    r = np.array([0.0, 0.5, 1.5, 2.5])
    for dim in DIMS:
        out[f"W{dim}"] = lambda dim=dim: kern.W(r, 1.0, dim)
        out[f"dWdr{dim}"] = lambda dim=dim: kern.dWdr(r, 1.0, dim)
    out["gradW"] = lambda: kern.gradW(np.array([[0.3, 0.4, 0.0]]), 1.0)
    x, v, m, h, e = particles(3)
    rho = naive.density(x, m, h, "wendland_c2")      # any density will do, whatever kern is
    p, c = naive.eos(rho, e, 5 / 3)
    nbrs = neighbour_lists(x, h, kern.support)
    out["approx.density"] = lambda: approx.density(x, m, 0.2, kern)
    out["approx.interpolate"] = lambda: approx.interpolate(x, m, rho, e, 0.2, kern)
    out["approx.gradient"] = lambda: approx.gradient(x, m, rho, e, 0.2, kern)
    out["density_sum"] = lambda: density.density_sum(x, m, h, nbrs, kern, 3)
    out["density_and_h"] = lambda: density.density_and_h(x, m, h, kern, 3)[:2]
    out["pressure_force"] = lambda: pressure.pressure_force(x, v, m, h, rho, p, nbrs, kern, 3)
    out["monaghan_viscosity"] = lambda: viscosity.monaghan_viscosity(x, v, m, h, rho, c, nbrs, kern, 3)
    out["slice_density"] = lambda: render.slice_density(x, m, h, kern, at=0.5, resolution=16).data
    out["column_density"] = lambda: render.column_density(x, m, h, kern, resolution=16,
                                                          exact_mass=False).data
    return out


def test_registering_an_id_without_a_compiled_branch_is_refused(registry):
    before = dict(registry)
    with pytest.raises(ValueError,
                       match=r"kernel_id 3 has no compiled branch .*_shape, _dshape and _for_kernel"):
        K.register_kernel(cubic_copy("cubic_copy", 3))
    assert registry == before


def test_registering_a_taken_id_is_refused(registry):
    before = dict(registry)
    with pytest.raises(ValueError, match="kernel_id 0 is already taken by 'cubic'"):
        K.register_kernel(cubic_copy("cubic_copy", K.CUBIC))
    with pytest.raises(ValueError, match="a kernel named 'quintic' is already registered"):
        K.register_kernel(cubic_copy("quintic", 7))
    assert registry == before


@pytest.mark.parametrize("kernel_id", [3, K.CUBIC, K.QUINTIC])
def test_an_unregistered_kernel_is_refused_by_every_dispatch_path(kernel_id):
    """Id 3 has no compiled branch; ids 0 and 2 would compute the registered cubic or quintic."""
    kern = cubic_copy("cubic_copy", kernel_id)
    for where, call in dispatch_paths(kern).items():
        with pytest.raises(ValueError, match="'cubic_copy' cannot run in compiled code"):
            call()
            pytest.fail(f"{where} accepted an unregistered kernel")


def test_compiled_code_gives_nan_for_an_unknown_id():
    """Behind the checks: the compiled branches compute NaN, never another kernel's numbers."""
    r = np.array([0.0, 0.5, 1.5])
    h = np.ones(3)
    for fn in (K._w_array, K._dwdr_array):
        out = np.zeros(3)
        fn(3, 1, 2.0 / 3.0, r, h, out)
        assert np.all(np.isnan(out)), fn
    x, v, m, h, e = particles(3)
    n = x.shape[0]
    nbrs = neighbour_lists(x, h, 2.0)
    rho = np.zeros(n)
    density._density_serial(x, m, h, nbrs.offsets, nbrs.idx, 3, 1.0, rho)
    assert np.all(np.isnan(rho))
    dv, de = np.zeros_like(x), np.zeros(n)
    pressure._pressure_serial(x, v, m, h, np.ones(n), np.ones(n), nbrs.offsets, nbrs.idx, 3, 1.0, dv, de,
                              False)
    has_nbrs = nbrs.offsets[1:] > nbrs.offsets[:-1]
    assert has_nbrs.all() and np.all(np.isnan(dv)) and np.all(np.isnan(de))
    dv, de, mu = np.zeros_like(x), np.zeros(n), np.zeros(n)
    viscosity._monaghan_serial(x, v, m, h, np.ones(n), np.ones(n), np.ones(n), nbrs.offsets, nbrs.idx, 3,
                               1.0, 1.0, 1.0, 0.1, dv, de, mu)
    assert np.isnan(dv).any()
    assert not np.any(np.isfinite(dv) & (dv != 0)), "a finite viscous force from an unknown kernel"
    out = np.zeros(n)
    pairs = find_pairs(x, 0.4)
    approx._sum_w(x, pairs.i, pairs.j, m, np.ones(n), 0.2, 3, 1.0, out)
    assert np.all(np.isnan(out))


def test_a_kernel_registered_at_run_time_is_correct_in_every_dispatch_path(registry):
    """With the cubic's id free, a kernel registered under it is computed right everywhere."""
    del registry["cubic"]
    kern = K.register_kernel(cubic_copy("cubic_again", K.CUBIC))
    assert K.get_kernel("cubic_again") is kern and K.compiled_id(kern) == K.CUBIC
    got = {where: call() for where, call in dispatch_paths(kern).items()}
    r = np.array([0.0, 0.5, 1.5, 2.5])
    for dim in DIMS:
        np.testing.assert_allclose(got[f"W{dim}"], kern.W_numpy(r, 1.0, dim), rtol=1e-13)
        np.testing.assert_allclose(got[f"dWdr{dim}"], kern.dWdr_numpy(r, 1.0, dim), rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(got["W1"][:3], [2 / 3, 0.47916666666666663, 0.020833333333333332], rtol=1e-13)
    x, v, m, h, e = particles(3)
    rho = naive.density(x, m, h, K.get_kernel("wendland_c2"))
    p, c = naive.eos(rho, e, 5 / 3)
    np.testing.assert_allclose(got["approx.density"], approx.density_numpy(x, m, 0.2, kern), rtol=1e-12)
    np.testing.assert_allclose(got["approx.interpolate"], approx.interpolate_numpy(x, m, rho, e, 0.2, kern),
                               rtol=1e-12)
    grad0 = approx.gradient_numpy(x, m, rho, e, 0.2, kern)
    np.testing.assert_allclose(got["approx.gradient"], grad0, atol=1e-11 * np.abs(grad0).max())
    np.testing.assert_allclose(got["density_sum"], naive.density(x, m, h, kern), rtol=1e-12)
    rho_h, h_h = got["density_and_h"]
    np.testing.assert_allclose(rho_h, m * (1.2 / h_h) ** 3, rtol=1e-5)     # Eqn. 10 at eta = 1.2
    for key, (dv0, de0) in {"pressure_force": naive.accelerations(x, v, m, h, rho, p, kernel=kern,
                                                                  viscosity=False),
                            "monaghan_viscosity": naive.accelerations(x, v, m, h, rho, 0 * p, c,
                                                                      kernel=kern)}.items():
        np.testing.assert_allclose(got[key][0], dv0, atol=1e-11 * np.abs(dv0).max(), err_msg=key)
        np.testing.assert_allclose(got[key][1], de0, atol=1e-11 * np.abs(de0).max(), err_msg=key)
    sl = render.slice_density_numpy(x, m, h, kern, at=0.5, resolution=16).data
    np.testing.assert_allclose(got["slice_density"], sl, rtol=1e-12, atol=1e-12 * sl.max())
    col = render.column_density_numpy(x, m, h, kern, resolution=16).data
    np.testing.assert_allclose(got["column_density"], col, rtol=1e-12, atol=1e-12 * col.max())

"""The velocity's divergence and curl (effect ``velocity_gradients``, beyond the manual).

* A linear velocity field v = A x on a lattice, in 1, 2 and 3-D: div v is A contracted with
  the kernel's own moment tensor sum_j m_j x_ij grad W_ij / rho_i (to 1e-10: the sum is linear
  in v), and away from the edges within 2 % of tr A; |curl v| within 2 % of the exact one.
* The compiled loop equals its numpy twin (``sphcourse.solver.naive.velocity_gradients``) to
  1e-12, on a disordered set with unequal h, for every kernel.
* A pure rotation has no divergence and a pure compression no curl.
* Balsara's switch on the viscosity: equal to its numpy twin, momentum and energy conserved,
  0 in a rotation and 1 in a compression, declared (the scene is refused without the
  gradients) and not fused.
"""
import numpy as np
import pytest

from sphcourse.scenes import make_scene
from sphcourse.solver import naive
from sphcourse.solver.effects import fusion_for, make_effect
from sphcourse.solver.effects.velocity_gradients import velocity_gradients
from sphcourse.solver.effects.viscosity import balsara_factor, monaghan_viscosity
from sphcourse.solver.engine import SceneError
from sphcourse.solver.kernels import KERNELS, get_kernel
from sphcourse.solver.neighbours import neighbour_lists


def _lattice(dim, side=14):
    g = (np.arange(side) + 0.5) / side
    x = np.stack(np.meshgrid(*([g] * dim), indexing="ij"), axis=-1).reshape(-1, dim)
    return x, 1.0 / side


def _interior(x, margin):
    return np.all((x > margin) & (x < 1 - margin), axis=1)


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_a_linear_velocity_field_is_differentiated_exactly(dim):
    x, dx = _lattice(dim, side=40 if dim == 1 else 14)
    n = x.shape[0]
    rng = np.random.default_rng(dim)
    A = rng.normal(size=(dim, dim))
    v = x @ A.T
    h = np.full(n, 1.3 * dx)
    m = np.full(n, dx ** dim)
    kern = get_kernel("cubic")
    rho = naive.density(x, m, h, kern)
    nbrs = neighbour_lists(x, h, kern.support)
    div, curl = velocity_gradients(x, v, m, h, rho, nbrs, kern, dim)
    inner = _interior(x, 2 * kern.support * h[0])
    # sum_j m_j x_ij (x) grad W_ij is -rho_i I on a lattice only approximately: div v is A
    # contracted with it, exactly
    dxij = x[:, None, :] - x[None, :, :]
    _, _, _, _, gradW = naive.pair_geometry(x, h, kern)
    norm = -np.einsum("j,ijb,ija->iab", m, gradW, dxij)          # sum_j m_j x_ij (x) grad W
    want_div = np.einsum("ab,iab->i", A, norm) / rho
    np.testing.assert_allclose(div[inner], want_div[inner], rtol=1e-10, atol=1e-10 * np.abs(A).max())
    np.testing.assert_allclose(div[inner], np.trace(A), rtol=0.02, atol=0.02 * np.abs(A).max())
    if dim == 1:
        assert not np.any(curl)
    else:
        w = A - A.T                                               # curl of A x: the antisymmetric part
        exact = abs(w[1, 0]) if dim == 2 else np.linalg.norm([w[2, 1], w[0, 2], w[1, 0]])
        np.testing.assert_allclose(curl[inner], exact, rtol=0.02, atol=0.02 * np.abs(A).max())


@pytest.mark.parametrize("kernel", sorted(KERNELS))
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_compiled_loop_equals_its_numpy_twin(kernel, dim):
    rng = np.random.default_rng(10 + dim)
    n = 150
    x = rng.uniform(0, 1, (n, dim))
    v = rng.normal(size=(n, dim))
    m = rng.uniform(0.5, 1.5, n) / n
    h = rng.uniform(0.6, 1.4, n) * 1.5 * n ** (-1 / dim)
    kern = get_kernel(kernel)
    rho = naive.density(x, m, h, kern)
    div, curl = velocity_gradients(x, v, m, h, rho, neighbour_lists(x, h, kern.support), kern, dim)
    div_n, curl_n = naive.velocity_gradients(x, v, m, h, rho, kern)
    np.testing.assert_allclose(div, div_n, rtol=1e-12, atol=1e-12 * np.abs(div_n).max())
    np.testing.assert_allclose(curl, curl_n, rtol=1e-12, atol=1e-12 * max(np.abs(curl_n).max(), 1.0))


def _cube():
    """A 12^3 lattice in the unit cube: x, m, h, rho, lists, kernel, interior, a spin and a compression."""
    x, dx = _lattice(3, side=12)
    n = x.shape[0]
    h = np.full(n, 1.3 * dx)
    m = np.full(n, dx ** 3)
    kern = get_kernel("cubic")
    rho = naive.density(x, m, h, kern)
    nbrs = neighbour_lists(x, h, kern.support)
    inner = _interior(x, 2 * kern.support * h[0])
    c = x - 0.5
    spin = np.stack([-c[:, 1], c[:, 0], np.zeros(n)], axis=1)         # rotation about z, omega = 1
    return x, m, h, rho, nbrs, kern, inner, spin, -c


def test_rotation_has_no_divergence_and_compression_no_curl():
    x, m, h, rho, nbrs, kern, inner, spin, squeeze = _cube()
    div, curl = velocity_gradients(x, spin, m, h, rho, nbrs, kern, 3)
    assert np.abs(div[inner]).max() < 1e-10 and curl[inner] == pytest.approx(2.0, rel=0.02)
    div, curl = velocity_gradients(x, squeeze, m, h, rho, nbrs, kern, 3)   # uniform compression
    assert div[inner] == pytest.approx(-3.0, rel=0.02) and np.abs(curl[inner]).max() < 1e-10


# --- Balsara's switch on the viscosity -----------------------------------------------------------


@pytest.mark.parametrize("dim", [1, 3])
def test_switched_viscosity_equals_its_twin_and_conserves(dim):
    rng = np.random.default_rng(40 + dim)
    n = 200
    x = rng.uniform(0, 1, (n, dim))
    v = rng.normal(size=(n, dim))
    m = rng.uniform(0.5, 1.5, n) / n
    h = rng.uniform(0.7, 1.3, n) * 1.6 * n ** (-1 / dim)
    kern = get_kernel("cubic")
    rho = naive.density(x, m, h, kern)
    c = rng.uniform(0.5, 1.5, n)
    f = rng.uniform(0.0, 1.0, n)
    nbrs = neighbour_lists(x, h, kern.support)
    a, de, _ = monaghan_viscosity(x, v, m, h, rho, c, nbrs, kern, dim, 1.0, 2.0, switch=f)
    a_n, de_n = naive.accelerations(x, v, m, h, rho, np.zeros(n), c, kern, 1.0, 2.0, switch=f)
    np.testing.assert_allclose(a, a_n, rtol=1e-11, atol=1e-12 * np.abs(a_n).max())
    np.testing.assert_allclose(de, de_n, rtol=1e-11, atol=1e-12 * np.abs(de_n).max())
    scale = np.sum(m[:, None] * np.abs(a))
    assert np.abs(np.sum(m[:, None] * a, axis=0)).max() < 1e-12 * scale          # Newton's third law
    # the kinetic energy the viscosity removes is the heat it makes (no pressure here)
    assert np.sum(m * de) == pytest.approx(-np.sum(m[:, None] * a * v), rel=1e-10)
    a1, _, _ = monaghan_viscosity(x, v, m, h, rho, c, nbrs, kern, dim, 1.0, 2.0, switch=np.ones(n))
    a0, _, _ = monaghan_viscosity(x, v, m, h, rho, c, nbrs, kern, dim, 1.0, 2.0)
    np.testing.assert_array_equal(a1, a0)                                          # f = 1: no switch


def test_balsara_factor_tells_shear_from_compression():
    x, m, h, rho, nbrs, kern, inner, spin, squeeze = _cube()
    c = np.ones(x.shape[0])
    f_spin = balsara_factor(*velocity_gradients(x, spin, m, h, rho, nbrs, kern, 3), c, h)
    f_comp = balsara_factor(*velocity_gradients(x, squeeze, m, h, rho, nbrs, kern, 3), c, h)
    assert f_spin[inner].max() < 1e-6 and f_comp[inner].min() > 0.999


def test_the_switch_is_declared_and_not_fused():
    visc = make_effect("monaghan_viscosity", balsara=True)
    assert "div_v" in visc.needs and "curl_v" in visc.needs
    assert fusion_for(make_effect("pressure_force"), visc) is None
    assert fusion_for(make_effect("pressure_force"), make_effect("monaghan_viscosity")) is not None
    scene = make_scene("sod-lab")
    k = [e.name for e in scene.effects].index("monaghan_viscosity")
    scene.effects[k] = visc
    with pytest.raises(SceneError, match="velocity_gradients"):
        scene.plan()                     # the switch without the gradients is refused, naming them
    scene.effects.insert(k, make_effect("velocity_gradients"))
    assert scene.plan().fused == {}

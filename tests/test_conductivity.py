"""Price's (2008) artificial conductivity (effects.conductivity): the twin, conservation, the contact.

Tolerances: the compiled sum against the numpy twin to 1e-12 of the largest term; the
total m de/dt to 1e-12 of the sum of |m de/dt| (each pair's two terms cancel); the Sod
contact's pressure blip measured on the final state of the manual's tube.
"""
import numpy as np
import pytest
from threadcheck import threads_used

from sphcourse.solver import naive
from sphcourse.solver.effects import make_effect
from sphcourse.solver.effects.conductivity import artificial_conductivity
from sphcourse.solver.kernels import KERNELS, get_kernel
from sphcourse.solver.neighbours import neighbour_lists


def _gas(n, dim, seed):
    rng = np.random.default_rng(seed)
    x = rng.random((n, dim))
    x[1] = x[0]                                        # coincident: no direction, adds nothing
    h = 1.6 * n ** (-1 / dim) * rng.uniform(0.8, 1.25, n)
    return (x, rng.uniform(0.5, 1.5, n) / n, h, rng.uniform(0.5, 2.0, n), rng.uniform(0.1, 1.0, n),
            rng.uniform(1.0, 3.0, n))


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("kernel", sorted(KERNELS))
def test_the_compiled_sum_is_its_numpy_twin_and_conserves_energy(dim, kernel):
    x, m, h, rho, p, e = _gas({1: 200, 2: 400, 3: 600}[dim], dim, seed=dim)
    kern = get_kernel(kernel)
    nbrs = neighbour_lists(x, h * 1.3, kern.support)     # a skin: pairs beyond the support add 0
    got = artificial_conductivity(x, m, h, rho, p, e, nbrs, kern, dim, alpha_u=0.7)
    want = naive.conductivity(x, m, h, rho, p, e, kern, alpha_u=0.7)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max())
    assert abs(np.sum(m * got)) <= 1e-12 * np.sum(np.abs(m * got))
    start = np.full(x.shape[0], 2.5)                     # added into a given dedt
    assert np.array_equal(artificial_conductivity(x, m, h, rho, p, e, nbrs, kern, dim, 0.7, start.copy()),
                          got + 2.5)


def test_heat_flows_from_hot_to_cold_and_only_across_a_pressure_jump():
    kern = get_kernel("cubic")
    x = np.array([[0.0], [0.1]])
    m, h, rho = np.ones(2), np.full(2, 0.1), np.ones(2)
    nbrs = neighbour_lists(x, h, kern.support)
    p, e = np.array([2.0, 1.0]), np.array([3.0, 1.0])
    hot_left = artificial_conductivity(x, m, h, rho, p, e, nbrs, kern, 1)
    assert hot_left[0] < 0 < hot_left[1] and hot_left[0] == -hot_left[1]
    same_p = artificial_conductivity(x, m, h, rho, np.ones(2), np.array([3.0, 1.0]), nbrs, kern, 1)
    same_e = artificial_conductivity(x, m, h, rho, np.array([2.0, 1.0]), np.ones(2), nbrs, kern, 1)
    assert np.all(same_p == 0) and np.all(same_e == 0)
    with pytest.raises(ValueError, match="alpha_u"):
        make_effect("artificial_conductivity", alpha_u=-1.0)


def test_the_parallel_sum_does_not_depend_on_the_thread_count(two_threads):
    x, m, h, rho, p, e = _gas(2500, 3, seed=9)
    kern = get_kernel("cubic")
    nbrs = neighbour_lists(x, h, kern.support)
    assert threads_used(2) == 2
    two = artificial_conductivity(x, m, h, rho, p, e, nbrs, kern, 3)
    assert threads_used(1) == 1
    assert np.array_equal(artificial_conductivity(x, m, h, rho, p, e, nbrs, kern, 3), two)


def _contact_blip(alpha_u):
    """max |p - p*| / p* within 0.05 of the contact at the end of sod-lab, and the run."""
    from sphcourse.scenes import make_scene
    from sphcourse.solver.engine import run

    scene = make_scene("sod-lab")
    if alpha_u is not None:
        at = [eff.name for eff in scene.effects].index("ideal_gas") + 1
        scene.effects.insert(at, make_effect("artificial_conductivity", alpha_u=alpha_u))
    res = run(scene)
    x = res.state["x"][:, 0]
    _, u_e, p_e, _ = scene.exact(x, res.t)
    moving = u_e > 0.5 * u_e.max()                       # between the rarefaction and the shock
    p_star, u_star = np.median(p_e[moving]), np.median(u_e[moving])
    near = np.abs(x - u_star * res.t) < 0.05
    return float(np.max(np.abs(res.state["p"][near] - p_star)) / p_star), res


def test_the_conductivity_smooths_the_pressure_blip_at_the_sod_contact():
    """Measured (2026-12-24): the blip 0.066 of p* without, 0.012 with alpha_u = 1, energy drift
    2.3e-5 and 5.3e-6."""
    without, _ = _contact_blip(None)
    with_it, res = _contact_blip(1.0)
    assert without > 0.04 and with_it < 0.02
    assert abs(res.energy_drift()) < 1e-4
    assert "artificial_conductivity" in res.timings


def test_the_tube_scenes_take_the_conductivity_as_a_setting():
    """``--set conductivity=ALPHA_U`` on a tube: the effect after the viscosity (the pressure and the
    viscosity still share one pair loop); 0, the default, leaves the manual's scheme."""
    from sphcourse.scenes import make_scene
    from sphcourse.solver.engine import SceneError

    plain = [e.name for e in make_scene("sod-lab").effects]
    assert "artificial_conductivity" not in plain
    scene = make_scene("sod-lab", conductivity=0.5)
    names = [e.name for e in scene.effects]
    assert names == plain + ["artificial_conductivity"] and scene.effects[-1].alpha_u == 0.5
    assert scene.plan().fused.keys() == {names.index("pressure_force")}
    with pytest.raises(SceneError, match="conductivity must be a number >= 0"):
        make_scene("sod", conductivity=-1.0)

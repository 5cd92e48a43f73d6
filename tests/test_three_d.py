"""The same effects in 1, 2 and 3 dimensions; the variable-h solver (Eqn. 10 with Eqn. 2)."""
import numpy as np
import pytest
from scipy.optimize import brentq
from threadcheck import threads_used

from sphcourse.solver.effects.density import density_and_h
from sphcourse.solver.engine import Particles, Scene, TimeControl, run
from sphcourse.solver.kernels import KERNELS, get_kernel


def lattice(n1, dim, jitter=0.0, seed=0):
    s = (np.arange(n1) + 0.5) / n1
    grids = np.meshgrid(*([s] * dim), indexing="ij")
    x = np.stack([g.ravel() for g in grids], axis=1)
    if jitter:
        x = x + np.random.default_rng(seed).normal(0, jitter / n1, x.shape)
    return x


@pytest.mark.parametrize("dim, n1", [(2, 30), (3, 14)])
def test_lattice_density_and_forces_away_from_edges(dim, n1):
    """rho0 on a lattice (0.5 %), no net pressure force in the interior, momentum to round-off."""
    x = lattice(n1, dim)
    dx = 1.0 / n1
    rho0 = 2.0
    scene = Scene("lattice", Particles(x=x, m=rho0 * dx**dim, h=1.3 * dx, e=1.5),
                  ["density_summation", "ideal_gas", "pressure_force", "monaghan_viscosity"],
                  TimeControl(dt=1e-4, n_steps=1))
    res = run(scene)
    interior = np.all(np.abs(x - 0.5) < 0.5 - 3 * dx, axis=1)
    assert interior.sum() > 50
    np.testing.assert_allclose(res.state["rho"][interior], rho0, rtol=5e-3)
    a = res.state["dvdt"]
    p_scale = (1.4 - 1) * rho0 * 1.5 / (rho0 * dx)          # |grad p| / rho at the free edge
    assert np.max(np.abs(a[interior])) < 1e-2 * p_scale
    mom = res.history["momentum"]
    assert np.max(np.abs(mom - mom[0])) < 1e-14 * res.scene.particles.n


@pytest.mark.parametrize("kernel", sorted(KERNELS))
def test_variable_h_solves_eqn10_self_consistently(kernel):
    rng = np.random.default_rng(4)
    x = rng.normal(0, 1, size=(1500, 3))            # a Gaussian blob: density varies by 10^2
    m = np.full(len(x), 1.0 / len(x))
    eta = 1.2
    rho, h, info = density_and_h(x, m, np.full(len(x), 0.3), get_kernel(kernel), 3, eta=eta, tol=1e-8)
    assert info["unconverged"] == 0 and info["iterations"] <= 30
    np.testing.assert_allclose(h, eta * (m / rho) ** (1 / 3), rtol=1e-6)
    assert h.max() / h.min() > 3                   # it really adapted
    kern = get_kernel(kernel)
    # independent check for a few particles: full numpy sum and a bracketing root finder
    for i in (0, 17, 999):
        r = np.linalg.norm(x - x[i], axis=1)

        def f(hh, r=r, i=i):
            return kern.W_numpy(r, hh, 3) @ m - m[i] * (eta / hh) ** 3
        h_ref = brentq(f, 0.01, 5.0, xtol=1e-12)
        assert h[i] == pytest.approx(h_ref, rel=1e-6)


def test_variable_h_in_a_run_and_lists_rebuilt():
    x = lattice(12, 3, jitter=0.05)
    x[:, 0] = x[:, 0] ** 2                         # compressed towards x = 0
    scene = Scene("blob", Particles(x=x, m=1.0 / len(x), h=0.1, e=1.0),
                  [("density_h_solve", {"eta": 1.2}), "ideal_gas", "pressure_force"],
                  TimeControl(dt=1e-4, n_steps=3))
    plan = scene.plan()
    assert plan.first_list_at == 2                 # lists built after h is known
    res = run(scene)
    h, rho, m = res.state["h"], res.state["rho"], res.state["m"]
    np.testing.assert_allclose(h, 1.2 * (m / rho) ** (1 / 3), rtol=1e-5)
    rep = res.summary()["effect_reports"]["density_h_solve"]
    assert rep["evaluations"] == 4 and rep["unconverged_max"] == 0


@pytest.mark.parametrize("margin", (1.0, 1.15, 1.3))
def test_force_lists_come_from_the_h_solve(margin):
    """Without a skin the pressure force gets the h-solve's lists (derived, no search), with the
    same forces as with searched lists (a tiny skin makes the engine search) to round-off;
    margin 1.0 makes every growing h outgrow its gather list: solved again, the same h."""
    x = lattice(12, 3, jitter=0.05)
    x[:, 0] = x[:, 0] ** 2

    def scene(skin):
        return Scene("blob", Particles(x=x, m=1.0 / len(x), h=0.1, e=1.0),
                     [("density_h_solve", {"eta": 1.2, "margin": margin}), "ideal_gas", "pressure_force",
                      "monaghan_viscosity"], TimeControl(dt=1e-4, n_steps=3), neighbour_skin=skin)
    derived, searched = run(scene(0.0)), run(scene(1e-9))
    s0, s1 = derived.summary(), searched.summary()
    assert s0["neighbour_lists_derived"] == 4 and s0["neighbour_lists_built"] == 0
    assert s1["neighbour_lists_derived"] == 0 and s1["neighbour_lists_built"] >= 1
    for f in ("h", "rho", "x", "v", "e", "dvdt", "dedt"):
        np.testing.assert_allclose(derived.state[f], searched.state[f], rtol=1e-11, atol=1e-13, err_msg=f)
    if margin == 1.0:
        assert s0["effect_reports"]["density_h_solve"]["rebuilds"] > 0


def _effects(x, v, m, h, e, nbrs, kernel, dim):
    from sphcourse.solver.effects.density import density_sum
    from sphcourse.solver.effects.eos import ideal_gas
    from sphcourse.solver.effects.pressure import pressure_force
    from sphcourse.solver.effects.viscosity import monaghan_viscosity

    rho = density_sum(x, m, h, nbrs, kernel, dim)
    p, c = ideal_gas(rho, e, 5 / 3)
    a_p, de_p = pressure_force(x, v, m, h, rho, p, nbrs, kernel, dim)
    a_v, de_v, mu = monaghan_viscosity(x, v, m, h, rho, c, nbrs, kernel, dim)
    return {"rho": rho, "a_p": a_p, "de_p": de_p, "a_v": a_v, "de_v": de_v, "mu": mu}


@pytest.mark.parametrize("uniform_h", (True, False))
def test_parallel_effects_do_not_depend_on_the_thread_count(uniform_h, two_threads):
    """Above the parallel threshold: 1 thread, all threads and the serial kernels give the same
    bits (every particle gathers its own sums in a fixed order). The lists carry a skin, so
    pairs outside the kernel support are in them and must add nothing."""
    import numba

    from sphcourse.solver._jit import PARALLEL_MIN_N
    from sphcourse.solver.effects import density, pressure, viscosity
    from sphcourse.solver.neighbours import neighbour_lists

    x = lattice(15, 3, jitter=0.1, seed=2)
    n = len(x)
    assert n >= PARALLEL_MIN_N
    rng = np.random.default_rng(5)
    h = np.full(n, 1.3 / 15) if uniform_h else rng.uniform(0.9, 1.1, n) * 1.3 / 15
    v = rng.normal(0, 1, x.shape)
    m = np.full(n, 1.0 / n)
    e = rng.uniform(1, 2, n)
    kern = get_kernel("cubic")
    nbrs = neighbour_lists(x, h * 1.2, kern.support)
    assert threads_used(2) == 2
    ref = _effects(x, v, m, h, e, nbrs, kern, 3)
    assert threads_used(1) == 1
    one = _effects(x, v, m, h, e, nbrs, kern, 3)
    numba.set_num_threads(2)
    # the serial twins of the parallel kernels (used below PARALLEL_MIN_N)
    swaps = [(density, "_density_parallel", "_density_serial"),
             (pressure, "_pressure_parallel", "_pressure_serial"),
             (viscosity, "_monaghan_parallel", "_monaghan_serial")]
    kept = [getattr(mod, par) for mod, par, _ in swaps]
    try:
        for mod, par, ser in swaps:
            setattr(mod, par, getattr(mod, ser))
        serial = _effects(x, v, m, h, e, nbrs, kern, 3)
    finally:
        for (mod, par, _), fn in zip(swaps, kept, strict=True):
            setattr(mod, par, fn)
    # lists with int64 indices (a user's own, or from before the lists were int32): same bits
    assert nbrs.idx.dtype == np.int32
    wide = _effects(x, v, m, h, e, type(nbrs)(nbrs.offsets, nbrs.idx.astype(np.int64)), kern, 3)
    for key in ref:
        np.testing.assert_array_equal(one[key], ref[key], err_msg=key)
        np.testing.assert_array_equal(serial[key], ref[key], err_msg=key)
        np.testing.assert_array_equal(wide[key], ref[key], err_msg=key)
    assert np.all(ref["mu"] >= 0) and ref["mu"].max() > 0


@pytest.mark.parametrize("kernel", sorted(KERNELS))
@pytest.mark.parametrize("dim", (2, 3))
def test_one_smoothing_length_matches_numpy_twins(kernel, dim):
    """The kernels' fast path for a single h (no division for 1/h_ij) against the numpy twins,
    with two particles on top of each other (r = 0 adds nothing to the forces)."""
    from sphcourse.solver import naive
    from sphcourse.solver.neighbours import neighbour_lists

    rng = np.random.default_rng(dim)
    n = 150
    x = rng.uniform(0, 1, (n, dim))
    x[1] = x[0]
    v = rng.normal(0, 1, (n, dim))
    m = rng.uniform(0.5, 1.5, n) / n
    h = np.full(n, {2: 0.12, 3: 0.25}[dim])
    e = rng.uniform(1, 3, n)
    kern = get_kernel(kernel)
    out = _effects(x, v, m, h, e, neighbour_lists(x, h, kern.support), kern, dim)
    np.testing.assert_allclose(out["rho"], naive.density(x, m, h, kernel), rtol=1e-12)
    p, c = naive.eos(out["rho"], e, 5 / 3)
    a0, de0 = naive.accelerations(x, v, m, h, out["rho"], p, c, kernel)
    np.testing.assert_allclose(out["a_p"] + out["a_v"], a0, atol=1e-11 * np.abs(a0).max())
    np.testing.assert_allclose(out["de_p"] + out["de_v"], de0, atol=1e-11 * np.abs(de0).max())

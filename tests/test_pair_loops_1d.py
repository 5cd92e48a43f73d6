"""The pair loops of small 1-D runs, each pair evaluated once for both particles.

Below PARALLEL_MIN_N particles a 1-D run takes each pair from the list of its lower index
and adds its terms to both particles (``density._density_pairs_1d``,
``fused._pv_pairs_1d``). They must give what the gather loops (the path of large runs, one
particle's sum at a time) give, to round-off: 1e-13 of the largest value, for every kernel,
spread h, lists with a skin, coincident particles and both energy forms.
"""
import numpy as np
import pytest

from sphcourse.solver.effects import density, fused
from sphcourse.solver.kernels import KERNELS, compiled_id, get_kernel
from sphcourse.solver.neighbours import neighbour_lists

RTOL = 1e-13


def _tube(n, seed, spread):
    rng = np.random.default_rng(seed)
    x = np.sort(rng.random(n))[:, None]
    x[1] = x[0]                                         # coincident: r_ij = 0 adds nothing
    x = x[rng.permutation(n)]                           # indices not in the order of x
    h = 2.5 / n * (rng.uniform(0.7, 1.4, n) if spread else np.ones(n))
    state = {"x": x, "h": h, "v": rng.normal(0, 1, (n, 1)), "m": rng.uniform(0.5, 1.5, n) / n,
             "rho": rng.uniform(0.5, 2, n), "p": rng.uniform(0.1, 1, n), "c": rng.uniform(0.5, 1.5, n)}
    state["p"][3] = 0.0                                 # no pressure: the asymmetric form's 0 / 0
    return state


@pytest.mark.parametrize("kernel", sorted(KERNELS))
@pytest.mark.parametrize("spread", [False, True])
@pytest.mark.parametrize("skin", [1.0, 1.3])
def test_each_pair_once_gives_the_gather_sums(kernel, spread, skin):
    st = _tube(400, seed=len(kernel), spread=spread)
    kern = get_kernel(kernel)
    kid, sigma = compiled_id(kern), kern.norm(1)
    nb = neighbour_lists(st["x"], st["h"] * skin, kern.support)
    args = (st["x"], st["m"], st["h"], nb.offsets, nb.idx, kid, sigma)
    rho_gather, rho_pairs = np.zeros(400), np.zeros(400)
    density._density_serial(*args, rho_gather)
    density._density_pairs_1d(*args, rho_pairs)
    np.testing.assert_allclose(rho_pairs, rho_gather, rtol=0, atol=RTOL * rho_gather.max())
    for asymmetric in (False, True):
        out = {}
        for name, loop in (("gather", fused._pv_serial), ("pairs", fused._pv_pairs_1d)):
            # dvdt and dedt are added to, mu_max overwritten
            dv, de, mu = np.full((400, 1), 0.5), np.full(400, 0.25), np.full(400, 7.0)
            loop(st["x"], st["v"], st["m"], st["h"], st["rho"], st["p"], st["c"], nb.offsets, nb.idx, kid,
                 sigma, 1.0, 2.0, 0.1, dv, de, mu, asymmetric)
            out[name] = (dv, de, mu)
        for got, want, what in zip(out["pairs"], out["gather"], ("dvdt", "dedt", "mu_max"), strict=True):
            np.testing.assert_allclose(got, want, rtol=0, atol=RTOL * np.abs(want).max(), err_msg=what)
        assert np.max(out["gather"][2]) > 0                # approaching pairs were there


def test_the_wrappers_take_the_pair_loops_below_the_parallel_threshold(monkeypatch):
    """density_sum and pressure_and_viscosity call the each-pair-once loops for a small 1-D run only."""
    from sphcourse.solver._jit import PARALLEL_MIN_N

    calls = []
    for mod, name in ((density, "_density_pairs_1d"), (fused, "_pv_pairs_1d")):
        real = getattr(mod, name)
        monkeypatch.setattr(mod, name, lambda *a, _r=real, _n=name: (calls.append(_n), _r(*a))[1])
    kern = get_kernel("cubic")
    for n, dim in ((400, 1), (PARALLEL_MIN_N, 1), (400, 3)):
        rng = np.random.default_rng(0)
        x, h = rng.random((n, dim)), np.full(n, 2.0 * n ** (-1 / dim))
        nb = neighbour_lists(x, h, 2.0)
        ones = np.ones(n)
        calls.clear()
        density.density_sum(x, ones / n, h, nb, kern, dim)
        v = rng.normal(0, 1, (n, dim))
        fused.pressure_and_viscosity(x, v, ones / n, h, ones, ones, ones, nb, kern, dim)
        assert calls == (["_density_pairs_1d", "_pv_pairs_1d"] if (n, dim) == (400, 1) else [])

"""Project 1: the Sod scenes against the exact solution, and the compiled kernels against numpy twins."""

import numpy as np
import pytest

from sphcourse.course.analysis import l1_errors, oscillation_measure, valid_window
from sphcourse.scenes import make_scene
from sphcourse.solver import naive
from sphcourse.solver.effects.density import density_sum
from sphcourse.solver.effects.eos import ideal_gas
from sphcourse.solver.effects.pressure import pressure_force
from sphcourse.solver.effects.viscosity import monaghan_viscosity
from sphcourse.solver.engine import run
from sphcourse.solver.kernels import KERNELS, get_kernel
from sphcourse.solver.neighbours import neighbour_lists


@pytest.fixture(scope="module")
def lab_runs():
    return {"viscous": run(make_scene("sod-lab")), "inviscid": run(make_scene("sod-lab-inviscid"))}


def test_table1_setup_exactly():
    s = make_scene("sod-lab")
    x = s.particles.fields["x"][:, 0]
    assert (x < 0).sum() == 320 and (x > 0).sum() == 80
    assert x.min() == pytest.approx(-0.6) and x.max() == pytest.approx(0.6)
    np.testing.assert_allclose(np.diff(x[x < 0]), 0.001875)
    np.testing.assert_allclose(np.diff(x[x > 0]), 0.0075)
    np.testing.assert_allclose(s.particles.fields["m"], 0.001875)
    e = s.particles.fields["e"]
    assert set(np.round(e, 12)) == {2.5, 1.795}
    assert s.time.dt == 0.005 and s.time.n_steps == 40
    assert np.all(s.particles.fields["h"] == 0.015)      # 2 x the coarser spacing


def test_viscous_run_matches_exact_solution(lab_runs):
    """t = 0.2, where the exact solution holds (-0.318 < x < 0.354 m: the free ends' rarefactions
    3 h clear): L1(rho) <= 0.02 (measured 0.0112; 0.0158 in |x| < 0.4, which held the left
    end's rarefaction), and v, p, e within 0.03 (measured 0.0177, 0.0120, 0.0239)."""
    res = lab_runs["viscous"]
    assert res.t == pytest.approx(0.2)
    assert valid_window(res) == pytest.approx((-0.31836, 0.35448), abs=1e-5)
    err = l1_errors(res)
    assert err["rho"] <= 0.02
    assert err["v"] <= 0.03 and err["p"] <= 0.03 and err["e"] <= 0.03


def test_inviscid_run_oscillates_more(lab_runs):
    om_v = oscillation_measure(lab_runs["viscous"])
    om_i = oscillation_measure(lab_runs["inviscid"])
    assert om_v < 0.5              # measured 0.047 (0.20 in |x| < 0.4)
    assert om_i > 10 * om_v        # the inviscid run oscillates many times more than the viscous one
    assert l1_errors(lab_runs["inviscid"])["v"] > 2 * l1_errors(lab_runs["viscous"])["v"]


def test_classic_sod_matches_its_own_exact_solution():
    res = run(make_scene("sod"))
    err = l1_errors(res)
    # measured 0.0137 over -0.305 < x < 0.330 m, where the exact solution holds: the classic
    # shock (at 0.350) and the right end's rarefaction (head at 0.388) are 2 h apart by t = 0.2,
    # so the window stops short of the shock; 0.0198 in |x| < 0.4
    assert err["rho"] <= 0.025
    # and is clearly not the Table 1 problem
    table1 = make_scene("sod-lab").exact(np.array([0.2]), 0.2)
    sod = res.scene.exact(np.array([0.2]), 0.2)
    assert abs(table1.rho[0] - sod.rho[0]) > 0.05


@pytest.mark.parametrize("kernel", sorted(KERNELS))
@pytest.mark.parametrize("dim", (1, 2, 3))
def test_compiled_kernels_match_numpy_twins(kernel, dim):
    rng = np.random.default_rng(dim)
    n = 120
    x = rng.uniform(0, 1, (n, dim))
    v = rng.normal(0, 1, (n, dim))
    m = rng.uniform(0.5, 1.5, n) / n
    h = rng.uniform(0.8, 1.2, n) * {1: 0.03, 2: 0.12, 3: 0.25}[dim]
    e = rng.uniform(1, 3, n)
    kern = get_kernel(kernel)
    pairs = neighbour_lists(x, h, kern.support)
    rho = density_sum(x, m, h, pairs, kern, dim)
    np.testing.assert_allclose(rho, naive.density(x, m, h, kernel), rtol=1e-12)
    p, c = ideal_gas(rho, e, 1.4)
    p0, c0 = naive.eos(rho, e, 1.4)
    np.testing.assert_allclose(p, p0, rtol=1e-14)
    np.testing.assert_allclose(c, c0, rtol=1e-14)
    a_p, de_p = pressure_force(x, v, m, h, rho, p, pairs, kern, dim)
    a_v, de_v, _ = monaghan_viscosity(x, v, m, h, rho, c, pairs, kern, dim)
    a0, de0 = naive.accelerations(x, v, m, h, rho, p, c, kernel)
    scale = np.abs(a0).max()
    np.testing.assert_allclose(a_p + a_v, a0, atol=1e-11 * scale)
    np.testing.assert_allclose(de_p + de_v, de0, atol=1e-11 * np.abs(de0).max())
    a1, de1 = naive.accelerations(x, v, m, h, rho, p, kernel=kernel, viscosity=False)
    np.testing.assert_allclose(a_p, a1, atol=1e-11 * np.abs(a1).max())
    # Newton's third law pair by pair: total force zero to round-off
    assert np.abs((m[:, None] * (a_p + a_v)).sum(axis=0)).max() < 1e-13 * np.abs(m[:, None] * a0).sum()


def test_sound_speed_options():
    rho = np.array([1.0])
    e = np.array([2.5])
    _, c_manual = ideal_gas(rho, e, 1.4, "manual")
    _, c_ad = ideal_gas(rho, e, 1.4, "adiabatic")
    assert c_manual[0] == pytest.approx(np.sqrt(0.4 * 2.5))
    assert c_ad[0] / c_manual[0] == pytest.approx(np.sqrt(1.4))

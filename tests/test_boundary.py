"""Wall particles at the tube ends (issue 18): ``boundary="fixed"`` and the ``fixed_walls`` effect.

Measured (Table 1 tube, CFL 0.3 to t = 0.2 s, n_left = 320): L1(rho) over the whole tube less
3 h at the walls, -0.555 < x < 0.555 m, 0.0069 kg/m; the free-ended tube over the window where
its exact solution holds, -0.318 < x < 0.354 m, 0.0118 kg/m, and in that window the walled tube
0.0117 kg/m: the walls change nothing inside it, they make the rest of the tube comparable.
"""
import math

import numpy as np
import pytest

from sphcourse.course.analysis import l1_errors, valid_window
from sphcourse.scenes import make_scene, shock_tube
from sphcourse.scenes.shock_tubes import BOUNDARIES
from sphcourse.solver.effects import make_effect
from sphcourse.solver.engine import SceneError, run

CFL = {"cfl": 0.3, "t_end": 0.2}


def test_walls_continue_the_lattice_in_the_end_states():
    assert BOUNDARIES == ("free", "fixed") and make_scene("sod-lab").meta["boundary"] == "free"
    sc = make_scene("sod-lab", boundary="fixed")
    m = sc.meta
    h, dx_l, dx_r = 0.015, 0.001875, 0.0075
    # two kernel supports (2 x 2h) of the end state's lattice on each side
    counts = (m["n_wall_left"], m["n_wall_right"])
    assert counts == (math.ceil(4 * h / dx_l), math.ceil(4 * h / dx_r)) == (32, 8)
    f = sc.particles.fields
    x, k_l, k_r = f["x"][:, 0], m["n_wall_left"], m["n_wall_right"]
    assert sc.particles.n == 400 + 40
    np.testing.assert_allclose(np.diff(x[: k_l + 320]), dx_l)
    np.testing.assert_allclose(np.diff(x[-(k_r + 80):]), dx_r)
    assert (m["x_min"], m["x_max"]) == pytest.approx((-0.6, 0.6))        # the gas, not the walls
    np.testing.assert_allclose(f["e"][:k_l], 2.5)
    np.testing.assert_allclose(f["e"][-k_r:], 1.795)
    assert np.all(f["v"][:k_l] == 0) and np.all(f["v"][-k_r:] == 0)
    last = sc.effects[-1]
    assert last.name == "fixed_walls" and last.params == {"first": 32, "last": 8}
    # with variable h the walls are as deep as the largest h (the cap, 2 eta max dx) needs
    vh = make_scene("sod-lab", boundary="fixed", variable_h=True, eta=1.3)
    assert vh.meta["n_wall_right"] == math.ceil(4 * 2 * 1.3 * dx_r / dx_r)


def test_unknown_boundary_is_refused_with_the_closest_name():
    with pytest.raises(SceneError, match="unknown boundary 'fixd'; known: free, fixed.*did you mean 'fixed'"):
        make_scene("sod-lab", {"boundary": "fixd"})
    with pytest.raises(SceneError, match="unknown boundary"):
        shock_tube((1, 0, 1), (0.25, 0, 0.1795), boundary=None)


def test_the_effect_zeroes_only_the_wall_rows():
    eff = make_effect("fixed_walls", first=2, last=3)
    rng = np.random.default_rng(1)
    state = {"dvdt": rng.normal(size=(10, 1)), "dedt": rng.normal(size=10)}
    before = {k: v.copy() for k, v in state.items()}
    eff.compute(state, None, None)
    for k in state:
        assert np.all(state[k][:2] == 0) and np.all(state[k][-3:] == 0)
        np.testing.assert_array_equal(state[k][2:7], before[k][2:7])
    with pytest.raises(ValueError, match="6 \\+ 5 wall particles, but the scene has only 10"):
        make_effect("fixed_walls", first=6, last=5).compute(state, None, None)
    with pytest.raises(ValueError, match="must be >= 0"):
        make_effect("fixed_walls", first=-1)


def test_walls_hold_their_state_and_the_gas_beside_them_stays_at_rest():
    res = run(make_scene("sod-lab", boundary="fixed", n_left=160, cfl=0.3, t_end=0.1))
    m, f0, st = res.scene.meta, res.scene.particles.fields, res.state
    walls = np.r_[: m["n_wall_left"], st["x"].shape[0] - m["n_wall_right"]: st["x"].shape[0]]
    np.testing.assert_array_equal(st["x"][walls], f0["x"][walls])
    np.testing.assert_array_equal(st["v"][walls], 0.0)
    np.testing.assert_array_equal(st["e"][walls], f0["e"][walls])
    # no wave has reached the walls by t = 0.1: the gas within 3 h of them is at rest (measured
    # 2.8e-12 m/s); at a free end it runs out (measured: at least 0.27 m/s there)
    x = st["x"][:, 0]
    near = (np.abs(x - m["x_min"]) < 3 * m["h_left"]) | (np.abs(x - m["x_max"]) < 3 * m["h_right"])
    assert np.abs(st["v"][near]).max() < 1e-9
    free = run(make_scene("sod-lab", n_left=160, cfl=0.3, t_end=0.1))
    x0 = free.scene.particles.fields["x"][:, 0]
    assert np.abs(free.state["v"][(np.abs(x0 + 0.6) < 3 * m["h_left"])]).min() > 0.2


@pytest.mark.needs_jit
def test_with_walls_the_whole_tube_compares_with_the_exact_solution():
    free = run(make_scene("sod-lab", **CFL))
    walled = run(make_scene("sod-lab", boundary="fixed", **CFL))
    whole, inner = valid_window(walled), valid_window(free)
    assert whole == pytest.approx((-0.555, 0.555)) and inner == pytest.approx((-0.31836, 0.35448), abs=1e-5)
    l1_whole, l1_free = l1_errors(walled)["rho"], l1_errors(free)["rho"]
    assert l1_whole == pytest.approx(0.0069, abs=5e-4)              # measured 0.00687
    assert l1_free == pytest.approx(0.0118, abs=5e-4)               # measured 0.01176
    # inside the free tube's window the walls change nothing (measured 0.01172 against 0.01176)
    assert l1_errors(walled, window=inner)["rho"] == pytest.approx(l1_free, rel=0.02)
    # in |x| < 0.4 the free tube's error holds its end's rarefaction; the walled tube's does not
    assert l1_errors(free, window=(-0.4, 0.4))["rho"] > 1.5 * l1_errors(walled, window=(-0.4, 0.4))["rho"]


def test_walls_move_with_end_states_that_move():
    """The walls hold the end state's velocity too: the double rarefaction's ends fly apart at
    u = -+2 m/s with the gas beside them, and the window follows them."""
    sc = shock_tube((1.0, -2.0, 0.4), (1.0, 2.0, 0.4), n_left=80, boundary="fixed", cfl=0.3, t_end=0.05,
                    sound_speed="adiabatic")
    res = run(sc)
    k = sc.meta["n_wall_left"]
    assert np.all(res.state["v"][:k, 0] == -2.0) and np.all(res.state["v"][-k:, 0] == 2.0)
    np.testing.assert_allclose(res.state["x"][:k, 0], sc.particles.fields["x"][:k, 0] - 2.0 * res.t)
    h = sc.meta["h_left"]
    assert valid_window(res) == pytest.approx((-0.6 - 2.0 * res.t + 3 * h, 0.6 + 2.0 * res.t - 3 * h))

"""Error windows from the physics (issue 18): ``analysis.valid_window`` and the norms that use it.

The exact Riemann solution is that of an unending tube. A free end sends a rarefaction into
the tube whose head runs at the end state's sound speed; the norms are taken only where it
has not arrived, 3 h clear of it (the default margin, measured here too). Between wall
particles the whole tube counts until a wave reaches a wall.
"""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from sphcourse.course.analysis import (
    MARGIN_H,
    l1_errors,
    oscillation_measure_details,
    profiles,
    valid_window,
    valid_window_details,
    window_label,
)
from sphcourse.course.study import common_window, sweep
from sphcourse.exact.riemann import star_state, wave_speeds
from sphcourse.scenes import TABLE1_LEFT, TABLE1_RIGHT, make_scene, shock_tube
from sphcourse.solver.engine import run

C_L = math.sqrt(1.4 * TABLE1_LEFT[2] / TABLE1_LEFT[0])        # 1.183 m/s
C_R = math.sqrt(1.4 * TABLE1_RIGHT[2] / TABLE1_RIGHT[0])      # 1.003 m/s


def at(scene, t):
    """A stand-in for a run of ``scene`` at time ``t`` (valid_window needs only the scene and t)."""
    return SimpleNamespace(scene=scene, t=t)


def test_free_ends_window_is_between_the_rarefaction_heads_less_three_h():
    sc = make_scene("sod-lab")                       # h = 0.015 m on both sides
    assert sc.meta["c_left"] == pytest.approx(C_L) and sc.meta["c_right"] == pytest.approx(C_R)
    for t in (0.0, 0.1, 0.2):
        lo, hi = valid_window(at(sc, t))
        assert lo == pytest.approx(-0.6 + C_L * t + 3 * 0.015, rel=1e-12)
        assert hi == pytest.approx(0.6 - C_R * t - 3 * 0.015, rel=1e-12)
    lo, hi = valid_window(at(sc, 0.2), margin_h=1.0)
    assert (lo, hi) == pytest.approx((-0.6 + C_L * 0.2 + 0.015, 0.6 - C_R * 0.2 - 0.015), rel=1e-12)
    assert MARGIN_H == 3.0
    assert window_label(at(sc, 0.2)) == "-0.318 < x < 0.354 m (where the exact solution holds at t = 0.2 s)"
    assert window_label(at(sc, 0.2), window=(-0.4, 0.4)) == "-0.4 < x < 0.4 m (the window given)"
    # the end state's velocity carries the head: the double rarefaction's ends run out at u = -+2
    dr = shock_tube((1.0, -2.0, 0.4), (1.0, 2.0, 0.4), cfl=0.3, t_end=0.15, sound_speed="adiabatic")
    c = math.sqrt(1.4 * 0.4)
    h = dr.meta["h_left"]
    assert valid_window(at(dr, 0.15)) == pytest.approx((-0.6 + (-2 + c) * 0.15 + 3 * h,
                                                        0.6 + (2 - c) * 0.15 - 3 * h), rel=1e-12)


def test_after_the_end_head_meets_the_fan_it_is_bounded_by_the_fastest_characteristic():
    sc = make_scene("sod-lab")
    t_meet = 0.6 / (2 * C_L)                       # x_min + c_L t = -c_L t
    speeds = wave_speeds(TABLE1_LEFT, TABLE1_RIGHT, 1.4)
    assert speeds["left_head"] == pytest.approx(-C_L)
    before = valid_window(at(sc, t_meet * (1 - 1e-9)))[0]
    assert before == pytest.approx(-0.6 + C_L * t_meet + 0.045, rel=1e-6)
    # from then on at the largest u + c of the exact solution, here behind the shock: u* + c*_R
    star = star_state(TABLE1_LEFT, TABLE1_RIGHT, 1.4)
    s_plus = star.u_star + math.sqrt(1.4 * star.p_star / star.rho_star_right)
    later = valid_window(at(sc, t_meet + 0.05))[0]
    assert later == pytest.approx(-0.6 + C_L * t_meet + s_plus * 0.05 + 0.045, rel=1e-9)
    assert later > -0.6 + C_L * (t_meet + 0.05) + 0.045


def test_no_window_left_late_and_the_norms_say_why():
    res = run(make_scene("sod-lab", n_left=40, cfl=0.3, t_end=0.5))
    d = valid_window_details(res)
    assert d["window"] is None and "no part of the tube is left" in d["reason"]
    assert l1_errors(res) is None
    om = oscillation_measure_details(res)
    assert om["value"] is None and om["reason"] == d["reason"]
    # an explicit window still works
    err = l1_errors(res, window=(-0.1, 0.1))
    p = profiles(res)
    inside = (p["x"] >= -0.1) & (p["x"] <= 0.1)
    ex = res.scene.exact(p["x"][inside], res.t)
    assert err["rho"] == pytest.approx(np.mean(np.abs(p["rho"][inside] - ex.rho)), rel=1e-14)


def test_the_default_norm_is_the_mean_over_the_valid_window():
    res = run(make_scene("sod-lab", n_left=80, snapshot_every=5))
    for snap in (None, res.snapshots[3]):
        lo, hi = valid_window(res, snapshot=snap)
        p = profiles(res, snapshot=snap)
        inside = (p["x"] >= lo) & (p["x"] <= hi)
        t = res.t if snap is None else snap["t"]
        ex = res.scene.exact(p["x"][inside], t)
        err = l1_errors(res, snapshot=snap)
        assert err["v"] == pytest.approx(np.mean(np.abs(p["v"][inside] - ex.u)), rel=1e-14)
        assert err == l1_errors(res, window=(lo, hi), snapshot=snap)


def test_walls_the_whole_tube_until_a_wave_reaches_a_wall():
    sc = make_scene("sod-lab", boundary="fixed")
    h = 0.015
    assert valid_window(at(sc, 0.2)) == pytest.approx((-0.6 + 3 * h, 0.6 - 3 * h), rel=1e-12)
    assert "the whole tube less 3 h at the walls" in window_label(at(sc, 0.2))
    shock = wave_speeds(TABLE1_LEFT, TABLE1_RIGHT, 1.4)["right_shock"]
    t_hit = (0.6 - 3 * h) / shock                 # the shock reaches the right wall's margin
    assert valid_window(at(sc, 0.999 * t_hit)) is not None
    d = valid_window_details(at(sc, 1.001 * t_hit))
    assert d["window"] is None and "reached the right wall" in d["reason"]


def test_a_scene_that_does_not_describe_its_tube_keeps_its_own_window():
    sc = SimpleNamespace(name="other", exact=None, window=(-0.45, 0.45), meta={"x_min": -1.0})
    d = valid_window_details(at(sc, 1.0))
    assert d["window"] == (-0.45, 0.45) and d["source"] == "scene"
    assert valid_window(at(SimpleNamespace(window=None, meta={}), 1.0)) == (-np.inf, np.inf)
    with pytest.raises(ValueError, match="margin_h"):
        valid_window(at(make_scene("sod-lab"), 0.2), margin_h=-1)


@pytest.mark.needs_jit
def test_three_h_leaves_out_what_the_free_end_changes():
    """The margin's reason, measured: inside the window, the 1.2 m tube agrees with a tube three
    times as long (whose ends are out of reach) to 1 % of each jump (largest measured: 0.9 %
    for v at n_left = 80; 2.3 h is the furthest 1 % reaches beyond the exact head). Compiled
    only (30 s without numba's compiler)."""
    for n in (80, 160):
        short = run(shock_tube(TABLE1_LEFT, TABLE1_RIGHT, n_left=n, eta=2.0, cfl=0.3, t_end=0.2))
        long = run(shock_tube(TABLE1_LEFT, TABLE1_RIGHT, n_left=3 * n, x_min=-1.8, x_max=1.8, eta=2.0,
                              cfl=0.3, t_end=0.2))
        x0 = long.scene.particles.fields["x"][:, 0]
        same = (x0 >= -0.6 - 1e-9) & (x0 <= 0.6 + 1e-6)             # the short tube's particles
        lo, hi = valid_window(short)
        x = short.state["x"][:, 0]
        inside = (x >= lo) & (x <= hi)
        for f, jump in (("rho", 0.75), ("v", 0.67), ("p", 0.82)):
            d = np.abs(short.state[f] - long.state[f][same]).reshape(-1)[inside]
            assert d.max() < 0.01 * jump, (n, f, d.max() / jump)
        # and the old window |x| < 0.4 holds particles the free end has changed by more
        old = (np.abs(x) <= 0.4) & ~inside
        assert np.abs(short.state["rho"] - long.state["rho"][same])[old].max() > 0.01 * 0.75


def test_a_sweep_measures_in_one_window_where_every_run_holds():
    settings = [{"n_left": n} for n in (40, 80)]
    base = {"dt": 0.02, "n_steps": 3}                  # to t = 0.06
    win = common_window("sod-lab", settings, base)
    coarse = valid_window(at(make_scene("sod-lab", n_left=40, **base), 0.06))
    assert win == pytest.approx(coarse)                # the coarsest run sets it
    assert win == pytest.approx((-0.6 + C_L * 0.06 + 3 * 0.12, 0.6 - C_R * 0.06 - 3 * 0.12))
    st = sweep("sod-lab", settings=settings, base=base, window="common", repeats=1, cache=False,
               progress=False, extra_windows={"|x| < 0.5": (-0.5, 0.5)})
    assert st.window == pytest.approx(win) and all(r["window"] == pytest.approx(list(win)) for r in st.rows)
    assert "over -0.169 < x < 0.18 m (where the exact solution holds for every run)" in st.to_markdown()
    assert "shared settings: dt=0.02, n_steps=3" in st.to_markdown()
    again = run(make_scene("sod-lab", n_left=40, **base))          # the runs are deterministic
    assert st.rows[0]["errors_in"]["|x| < 0.5"] == l1_errors(again, window=(-0.5, 0.5))["rho"]
    assert st.rows[0]["error"] == l1_errors(again, window=win)["rho"] == l1_errors(again)["rho"]
    with pytest.raises(ValueError, match="is not inside the one where the exact solution"):
        sweep("sod-lab", settings=settings[:1], base=base, window=(-0.4, 0.4), repeats=1, cache=False,
              progress=False)

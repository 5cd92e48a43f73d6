"""The sound wave: its exact linear solution, the ``sound-wave`` scene and the smooth-flow study.

The smooth case of chapter 08: where the shock tube's error falls like N^-1 at best, a
Gaussian pulse splitting into two converges at the kernel's second order (without
viscosity) and at first order with Monaghan viscosity (whose alpha c h term is first
order in h). All runs here are small (n <= 600, well under a second each).
"""
from __future__ import annotations

import numpy as np
import pytest

from sphcourse.course.analysis import l1_errors, profiles
from sphcourse.course.smooth_study import amplitude_check, fit_order, smooth_convergence
from sphcourse.course.study import sweep
from sphcourse.exact.sound_wave import neglected_term, nonlinear_l1, sound_speed, sound_wave
from sphcourse.scenes import SCENES, make_scene
from sphcourse.scenes.sound_wave import _mass_coordinate, sound_wave_window
from sphcourse.scenes.sound_wave import sound_wave as sound_wave_scene
from sphcourse.solver.engine import SceneError, run

GAS = {"rho0": 1.3, "p0": 0.7, "gamma": 5.0 / 3.0, "amplitude": 1e-3, "width": 0.1, "x0": 0.2}


@pytest.fixture
def tmp_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("SPHCOURSE_CACHE", str(tmp_path))
    return tmp_path


# --- the exact solution --------------------------------------------------------------------

def test_linear_solution_satisfies_the_linearised_equations():
    """Central differences of the solution (step d = 1e-3 w in x and in c t) leave residuals of
    mass and momentum conservation, the isentropic relation and the first law below 1e-6 of the
    terms' scale A rho0 c / w (the differences' truncation error is (d / w)^2 / 6 ~ 2e-7)."""
    c = sound_speed(GAS["rho0"], GAS["p0"], GAS["gamma"])
    x = np.linspace(-0.6, 1.0, 801)
    d = 1e-3 * GAS["width"]
    rho0, p0 = GAS["rho0"], GAS["p0"]
    for t in (0.02, 0.05, 0.3):
        def at(xx, tt):
            return sound_wave(xx, tt, **GAS)
        dt = d / c
        drho_dt = (at(x, t + dt).rho - at(x, t - dt).rho) / (2 * dt)
        du_dt = (at(x, t + dt).u - at(x, t - dt).u) / (2 * dt)
        du_dx = (at(x + d, t).u - at(x - d, t).u) / (2 * d)
        dp_dx = (at(x + d, t).p - at(x - d, t).p) / (2 * d)
        s = at(x, t)
        scale = GAS["amplitude"] * rho0 * c / GAS["width"]
        assert np.max(np.abs(drho_dt + rho0 * du_dx)) < 1e-6 * scale, t
        assert np.max(np.abs(rho0 * du_dt + dp_dx)) < 1e-6 * scale * c, t
        np.testing.assert_allclose(s.p - p0, c**2 * (s.rho - rho0), rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(s.e - p0 / ((GAS["gamma"] - 1) * rho0), p0 / rho0**2 * (s.rho - rho0),
                                   rtol=1e-12, atol=1e-15)
    assert np.max(np.abs(sound_wave(x, 0.0, **GAS).u)) == 0.0


def test_the_pulse_splits_into_two_half_pulses_running_at_c():
    c = sound_speed(GAS["rho0"], GAS["p0"], GAS["gamma"])
    t = 2.0
    s = sound_wave(np.array([GAS["x0"] - c * t, GAS["x0"] + c * t]), t, **GAS)
    np.testing.assert_allclose(s.rho - GAS["rho0"], 0.5 * GAS["amplitude"] * GAS["rho0"], rtol=1e-12)
    np.testing.assert_allclose(s.u, [-0.5 * GAS["amplitude"] * c, 0.5 * GAS["amplitude"] * c], rtol=1e-12)


def test_exact_solution_conserves_mass():
    """The integral of rho over a range holding both pulses stays the initial one: the pulse's
    A rho0 w sqrt(2 pi) above the background, to 1e-12 of it (trapezoid rule on 60 001 points)."""
    x = np.linspace(-4.0, 4.0, 60001)
    excess = GAS["amplitude"] * GAS["rho0"] * GAS["width"] * np.sqrt(2 * np.pi)
    for t in (0.0, 0.5, 1.5):
        mass = np.trapezoid(sound_wave(x, t, **GAS).rho - GAS["rho0"], x)
        assert abs(mass - excess) < 1e-12 * excess, t


def test_neglected_term_is_second_order_and_grows_with_time():
    x = np.linspace(-1.0, 1.0, 2001)
    base = {k: v for k, v in GAS.items() if k != "amplitude"}
    d1 = neglected_term(x, 0.3, amplitude=1e-3, **base)
    d2 = neglected_term(x, 0.3, amplitude=2e-3, **base)
    np.testing.assert_allclose(d2, 4.0 * d1, rtol=1e-12, atol=1e-30)
    assert np.max(np.abs(neglected_term(x, 0.6, amplitude=1e-3, **base))) > 1.9 * np.max(np.abs(d1))
    assert np.all(neglected_term(x, 0.0, amplitude=1e-3, **base) == 0.0)
    assert nonlinear_l1((-1.0, 1.0), 0.3, amplitude=2e-3, **base) == pytest.approx(
        2.0 * nonlinear_l1((-1.0, 1.0), 0.3, amplitude=1e-3, **base), rel=1e-12)


@pytest.mark.parametrize("bad", [{"gamma": 1.0}, {"width": 0.0}, {"amplitude": 1.5}, {"rho0": -1.0},
                                 {"p0": float("nan")}])
def test_exact_solution_refuses_bad_parameters(bad):
    with pytest.raises(ValueError):
        sound_wave(np.zeros(3), 0.1, **{**GAS, **bad})


def test_exact_solution_refuses_negative_time():
    with pytest.raises(ValueError, match="t must be"):
        sound_wave(np.zeros(3), -0.1)


# --- the scene -------------------------------------------------------------------------------

def test_scene_is_registered_with_its_defaults():
    assert SCENES["sound-wave"].factory is sound_wave_scene
    params = SCENES["sound-wave"].parameters()
    assert params["viscosity"] is False and params["amplitude"] == 1e-6 and params["n"] == 600


def test_scene_refuses_unknown_and_bad_parameters():
    with pytest.raises(SceneError, match="did you mean 'amplitude'"):
        make_scene("sound-wave", {"amplitdue": "1e-6"})
    with pytest.raises(SceneError, match="did you mean 'viscosity'"):
        make_scene("sound-wave", viscosty=True)
    with pytest.raises(TypeError, match="unexpected keyword"):
        sound_wave_scene(n_left=100)
    with pytest.raises(SceneError, match="amplitude"):
        make_scene("sound-wave", amplitude=1.5)
    with pytest.raises(SceneError, match="viscosity must be True or False"):
        make_scene("sound-wave", viscosity="yes")
    with pytest.raises(SceneError, match="n must be an integer"):
        make_scene("sound-wave", n=1)
    with pytest.raises(SceneError, match="x0"):
        make_scene("sound-wave", x0=2.0)
    with pytest.raises(SceneError, match="no part of the gas is undisturbed"):
        make_scene("sound-wave", t_end=1.2)
    with pytest.raises(SceneError, match="either a fixed dt"):
        make_scene("sound-wave", dt=0.001)


def test_equal_masses_placed_on_the_mass_coordinate():
    """Every particle has the same mass; particle i sits where the mass coordinate is (i + 1/2) m
    (to 1e-13 of the total), and the total is the profile's integral over the tube."""
    sc = make_scene("sound-wave", n=300, amplitude=0.05)
    meta, x, m = sc.meta, sc.particles.fields["x"][:, 0], sc.particles.fields["m"]
    assert np.all(m == m[0])
    total = _mass_coordinate(meta["x_max"], meta["x_min"], meta["rho0"], 0.05, meta["width"], meta["x0"])
    assert m.sum() == pytest.approx(total, rel=1e-13)
    coord = _mass_coordinate(x, meta["x_min"], meta["rho0"], 0.05, meta["width"], meta["x0"])
    assert np.max(np.abs(coord - (np.arange(300) + 0.5) * m[0])) < 1e-13 * total


def test_summed_density_follows_the_perturbation_to_second_order():
    """At t = 0 the summed density (Eqn. 2, line 1) of the equal masses matches rho0 (1 + A f) in the
    window to 2e-3 A at n = 600 (measured 1.7e-3 A), and the error falls 4x per doubling of n
    (measured 3.96x): the placement, not a varied mass, carries the perturbation."""
    worst = []
    for n in (300, 600):
        sc = make_scene("sound-wave", n=n, amplitude=1e-3, t_end=0.001, snapshot_every=1)
        first = run(sc).snapshots[0]
        assert first["t"] == 0.0
        x = first["x"][:, 0]
        inside = (x > sc.window[0]) & (x < sc.window[1])
        ex = sound_wave(x[inside], 0.0, amplitude=1e-3)
        worst.append(np.max(np.abs(first["rho"][inside] - ex.rho)) / 1e-3)
    assert worst[1] < 2e-3
    assert 3.5 < worst[0] / worst[1] < 4.5, worst


def test_window_is_where_the_free_ends_have_not_reached():
    """The window is x_min + c t + 20 h ... x_max - c t - 20 h. In a run with no pulse (A = 0) the
    density in it stays rho0 to 1e-12 (measured 3e-14), while 3 h from the heads, where the shock
    tubes' 3 h margin would put the edge, the ends' rarefaction already shows at 1e-4 rho0
    (measured 1.5e-3): for a pulse of A = 1e-6 that margin would be far too small."""
    sc = make_scene("sound-wave", n=600, amplitude=0.0)
    meta = sc.meta
    c = meta["c_adiabatic"]
    assert c == pytest.approx(np.sqrt(1.4))
    expected = sound_wave_window(meta["x_min"], meta["x_max"], c, 0.2, meta["h"], 20.0)
    assert sc.window == pytest.approx(expected)
    assert sc.window[0] == pytest.approx(-1.5 + c * 0.2 + 20 * meta["h"])
    res = run(sc)
    p = profiles(res)
    inside = (p["x"] >= sc.window[0]) & (p["x"] <= sc.window[1])
    assert np.max(np.abs(p["rho"][inside] - 1.0)) < 1e-12
    near = sound_wave_window(meta["x_min"], meta["x_max"], c, res.t, meta["h"], 3.0)
    near_sel = (p["x"] >= near[0]) & (p["x"] <= near[1])
    assert np.max(np.abs(p["rho"][near_sel] - 1.0)) > 1e-4


def test_sph_agrees_with_the_linear_solution():
    """n = 600, no viscosity, A = 1e-6, at t = 0.2 s in the scene's window: L1(rho) <= 3e-4 A rho0
    (measured 1.35e-4), max |rho - rho_exact| <= 1.5e-3 A rho0 (6.2e-4), L1(v) <= 1.5e-4 A c
    (5.5e-5); l1_errors' default window is the scene's; mass is kept exactly (equal masses)."""
    sc = make_scene("sound-wave", n=600)
    res = run(sc)
    a, c = 1e-6, sc.meta["c_adiabatic"]
    errs = l1_errors(res)
    assert errs == l1_errors(res, window=sc.window)
    assert errs["rho"] < 3e-4 * a
    assert errs["v"] < 1.5e-4 * a * c
    p = profiles(res)
    inside = (p["x"] >= sc.window[0]) & (p["x"] <= sc.window[1])
    assert np.max(np.abs(p["rho"][inside] - sc.exact(p["x"][inside], res.t).rho)) < 1.5e-3 * a
    assert res.history["mass"][-1] == res.history["mass"][0]


# --- the study -------------------------------------------------------------------------------

def test_fit_order():
    n = np.array([100.0, 200.0, 400.0])
    assert fit_order(n, 3.0 * n**-2.0) == pytest.approx(-2.0)
    with pytest.raises(ValueError, match="positive"):
        fit_order([1.0, 2.0], [0.0, 1.0])
    with pytest.raises(ValueError, match="same length"):
        fit_order([1.0], [1.0])


def test_smooth_flow_converges_faster_than_the_shock_tube(tmp_cache):
    """Orders over n = 300 -> 600 (one window for both: the n = 300 run's): without viscosity
    below -1.5 (measured -2.00: the kernel's second order), with viscosity between -1.3 and -0.7
    (measured -1.00: alpha c h is first order); the shock tube (sod-lab, CFL 0.3, n_left = 80,
    160, 320) is fitted above -1.2 (discontinuities: N^-1 at best), and the smooth order is at
    least 0.5 below it. No timing is asserted (a noisy 2-core machine)."""
    smooth = smooth_convergence(sizes=(300, 600), repeats=1)
    viscous = smooth_convergence(sizes=(300, 600), viscosity=True, repeats=1)
    assert smooth.window == pytest.approx(make_scene("sound-wave", n=300).window)
    assert smooth.order_n < -1.5, smooth.errors
    assert -1.3 < viscous.order_n < -0.7, viscous.errors
    assert np.all(smooth.wall_times > 0) and np.isfinite(smooth.order_time)
    sod = sweep("sod-lab", grid={"n_left": [80, 160, 320]}, base={"cfl": 0.3, "t_end": 0.2}, repeats=1,
                progress=False)
    sod_order = fit_order(np.array([80, 160, 320]) * 1.25, sod.errors)
    assert sod_order > -1.2, sod.errors
    assert smooth.order_n < sod_order - 0.5
    with pytest.raises(ValueError, match="two different sizes"):
        smooth_convergence(sizes=(300,))


def test_amplitude_check_measures_the_linear_solutions_own_error(tmp_cache):
    """At n = 300 the difference of the runs at A = 1e-6 and A2 is proportional to A2 (the
    coefficient for A2 = 1e-3 and 1e-4 agrees to 3 %; measured 0.6 %): it is the neglected
    nonlinear part. The steepening term alone (nonlinear_l1) is between 1/2 and all of it
    (measured 0.67)."""
    big = amplitude_check(300, (1e-6, 1e-3))
    small = amplitude_check(300, (1e-6, 1e-4))
    assert big["coefficient"] == pytest.approx(small["coefficient"], rel=0.03)
    assert 0.5 < big["estimate"] / big["measured"] < 1.0
    with pytest.raises(ValueError, match="amplitudes"):
        amplitude_check(300, (1e-3, 1e-6))

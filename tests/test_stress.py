"""Issue 7: hard cases stay numerically stable and agree with their exact solutions.

Each case is run afresh (no cache) by :mod:`sphcourse.course.hard_cases`, which only
reports the numbers it measured; this module holds the bound each of them must stay
within (:data:`BOUNDS`) and judges them. The book page "Hard cases" shows the same
measured numbers. Besides the bounds, every case is checked here for finite fields,
positive density and non-negative internal energy in its final state and its whole
history.

Regression data: the bounds were set about 1.5-2 times above the values measured when
they were written, and the measured value is given next to each bound. Every run is
deterministic, so a bound that is exceeded means the code changed, not the weather.
``python tests/test_stress.py`` runs every case and prints its measured values next to
their bounds, to check or regenerate the numbers in the comments.
"""
import math

import numpy as np
import pytest

from sphcourse.course import hard_cases
from sphcourse.exact import sedov
from sphcourse.solver.engine import SimulationUnstable

#: Every case's final state must have none of these (the library counts them).
PHYSICAL_BOUNDS = {"nonfinite_values": 0.0, "nonpositive_density": 0.0, "negative_energy": 0.0}

#: Upper bound of each measured quantity, per case, for the default parameters of the
#: case's function (the value measured when the bound was set is given in the comment).
BOUNDS = {
    # the tubes' L1 errors are over the window where the exact solution holds at the end
    # (analysis.valid_window: between the free ends' rarefaction heads, 3 h clear of each),
    # and every wave of the exact solution lies inside it (waves_outside_window)
    "strong-shock": {
        "L1_rho": 0.04,                     # measured 0.0229 (0.0291 in |x| < 0.4, x_min = -0.9)
        "L1_v": 0.05,                       # measured 0.0314 (0.0382)
        "L1_p": 0.025,                      # measured 0.0138 (0.0183)
        "L1_e": 0.008,                      # measured 0.0041 (0.0050)
        "energy_drift": 2e-6,               # measured 7.5e-7
        "momentum_change": 1e-13,           # measured 1.1e-16
        "waves_outside_window": 0.0,        # measured 0 (the fan's head was outside |x| < 0.4)
    },
    "double-rarefaction": {
        "L1_rho": 0.02,                     # measured 0.0116 (0.0426 in |x| < 0.4: the window now
        "L1_v": 0.015,                      # measured 0.0078 (0.0370)   also holds the undisturbed
        "L1_p": 0.02,                       # measured 0.0110 (0.0381)   gas out to |x| = 0.78,
        "L1_e": 0.015,                      # measured 0.0094 (0.0446)   where SPH is right)
        "mass_in_window_error": 0.002,      # measured 0.00091 (0.0116)
        "energy_drift": 2e-6,               # measured 8.2e-7
        "momentum_change": 1e-13,           # measured 9.8e-17
        "waves_outside_window": 0.0,        # measured 0
    },
    "colliding-shocks": {
        "L1_rho": 0.012,                    # measured 0.0066 (0.0073 in -0.2 < x < 0.6)
        "L1_v": 0.01,                       # measured 0.0052 (0.0058)
        "L1_p": 0.015,                      # measured 0.0088 (0.0098)
        "L1_e": 0.01,                       # measured 0.0050 (0.0056)
        "energy_drift": 1.2e-4,             # measured 6.5e-5
        "momentum_change": 1e-13,           # measured 2.0e-16
        "waves_outside_window": 0.0,        # measured 0
    },
    "density-contrast": {
        "L1_rho": 0.008,                    # measured 0.0044 (0.0048 in -0.35 < x < 0.75)
        "L1_v": 0.005,                      # measured 0.0023 (0.0033)
        "L1_p": 0.01,                       # measured 0.0053 (0.0063)
        "L1_e": 0.002,                      # measured 0.00097 (0.0015)
        "front_position_error": 0.06,       # measured 0.033
        "energy_drift": 7e-6,               # measured 3.6e-6
        "momentum_change": 1e-13,           # measured 2.7e-17
        "waves_outside_window": 0.0,        # measured 0
    },
    "sedov-blast": {
        "radius_error": 0.12,               # measured 0.071 (0.072 with 20^3 particles)
        "radius_exponent_error": 0.15,      # measured 0.080 (0.019 with 20^3 particles)
        "energy_drift": 1e-3,               # measured 4.5e-4
        "momentum_change": 1e-13,           # measured 1.1e-16 (the set-up is symmetric)
        "density_L1": 0.85,                 # measured 0.56 (0.45 with 20^3)
    },
    "close-encounter": {
        "min_separation": 0.01,             # measured 0.0036 (the point of the case)
        "pericentre_error": 5e-5,           # measured 2.5e-5
        "force_ratio": 1.0 + 1e-12,         # measured 0.99988: the softened peak, never above
        "energy_error": 3.5e-3,             # measured 1.85e-3 (during the passage)
        "energy_drift": 1e-7,               # measured 4.0e-8 (after it)
        "momentum_change": 1e-12,           # measured 0 (two equal and opposite kicks)
        "angular_momentum_change": 1e-12,   # measured 3.4e-14
    },
    "planet-collision": {
        "momentum_change": 1e-12,           # measured 8.3e-16: pair forces cancel to round-off
        "energy_drift": 1.5e-3,             # measured 8.7e-4
        "energy_error": 1.5e-3,             # measured 8.7e-4
        "E_int_initial_over_peak": 0.12,    # measured 0.060 (grew 16.7x)
    },
    "isolated-planet": {
        "radius_drift": 0.05,               # measured 0.027
        "core_density_drift": 0.03,         # measured 0.016
        "energy_drift": 3e-5,               # measured 1.6e-5 (at the end)
        "energy_error": 3e-4,               # measured 1.5e-4 (largest, at 4 t_dyn)
        "momentum_change": 1e-12,           # measured 2.9e-17
        "virial_error": 0.006,              # measured 0.0030
    },
}


def bounds_of(case):
    """The bounds of ``case``: its own and the physical ones."""
    return {**BOUNDS[case], **PHYSICAL_BOUNDS}


def violations(case, measured, bounds):
    """Each quantity of ``bounds`` that is missing from ``measured``, not finite or above its bound."""
    out = []
    for key, bound in bounds.items():
        if key not in measured:
            out.append(f"{case}: {key} was not measured")
            continue
        val = measured[key]
        if not (math.isfinite(val) and val <= bound):
            out.append(f"{case}: {key} = {val:.4g} exceeds the bound {bound:.4g}")
    return out


def assert_within_bounds(res):
    """Every quantity ``res`` measured has a bound in :data:`BOUNDS`, and stays within it."""
    bounds = bounds_of(res.case)
    unbounded = sorted(set(res.measured) - set(bounds))
    assert not unbounded, f"{res.case}: measured without a bound in tests/test_stress.py: {unbounded}"
    bad = violations(res.case, res.measured, bounds)
    assert not bad, "; ".join(bad)


def assert_sane(res):
    """No NaN/inf anywhere, rho > 0, e >= 0, and the case's bounds hold."""
    for key, arr in res.state.items():
        assert np.all(np.isfinite(arr)), f"{res.case}: final {key} not finite"
    for key, arr in res.history.items():
        assert np.all(np.isfinite(arr)), f"{res.case}: history {key} not finite"
    if "rho" in res.state:
        assert res.state["rho"].min() > 0
    if "e" in res.state:
        assert res.state["e"].min() >= 0
    assert_within_bounds(res)


def test_every_case_has_bounds():
    assert set(BOUNDS) == set(hard_cases.CASES)


def test_a_bound_exceeded_fails():
    """The judge itself: a value over its bound, a NaN, a missing or an unbounded quantity fail."""
    bounds = {"energy_drift": 1e-3, "L1_rho": 0.05, "radius_error": 0.1}
    measured = {"energy_drift": 2e-3, "L1_rho": float("nan")}
    bad = violations("fake", measured, bounds)
    assert bad == ["fake: energy_drift = 0.002 exceeds the bound 0.001",
                   "fake: L1_rho = nan exceeds the bound 0.05",
                   "fake: radius_error was not measured"]
    assert violations("fake", {"energy_drift": 1e-3, "L1_rho": 0.0, "radius_error": 0.1}, bounds) == []
    res = hard_cases.StressResult(case="sedov-blast", description="", t=0.0, steps=0, wall_time=0.0,
                                  state={}, history={}, measured={})
    res.measured = {key: 0.0 for key in bounds_of("sedov-blast")}
    assert_within_bounds(res)
    res.measured["radius_error"] = 0.13
    with pytest.raises(AssertionError, match="radius_error = 0.13 exceeds the bound 0.12"):
        assert_within_bounds(res)
    res.measured["radius_error"] = 0.0
    res.measured["nonfinite_values"] = 1.0
    with pytest.raises(AssertionError, match="nonfinite_values = 1 exceeds the bound 0"):
        assert_within_bounds(res)
    res.measured["nonfinite_values"] = 0.0
    res.measured["new_quantity"] = 0.0
    with pytest.raises(AssertionError, match="without a bound.*new_quantity"):
        assert_within_bounds(res)


def test_the_table_shows_the_measured_values():
    res = hard_cases.StressResult(case="x", description="", t=0.0, steps=0, wall_time=0.0, state={},
                                  history={}, measured={"L1_rho": 0.0291, "nonfinite_values": 0.0})
    assert res.table().splitlines() == ["| quantity | measured |", "|---|---|", "| L1_rho | 0.0291 |",
                                        "| nonfinite_values | 0 |"]
    assert res.table(physical=False).splitlines()[2:] == ["| L1_rho | 0.0291 |"]


# --- 1-D Riemann problems ---------------------------------------------------------------------
@pytest.mark.parametrize("case", list(hard_cases.RIEMANN_CASES))
def test_riemann_case_matches_exact_solution(case):
    res = hard_cases.riemann_case(case)
    spec = hard_cases.RIEMANN_CASES[case]
    assert res.t == pytest.approx(spec.t_end, abs=1e-12)
    assert_sane(res)
    # the errors are measured where the exact solution holds: between the free ends'
    # rarefaction heads at the end state's u +- c, 3 h clear of each
    lo, hi = res.extra["window"]
    left, right, gamma = spec.left, spec.right, 1.4
    c_l, c_r = math.sqrt(gamma * left[2] / left[0]), math.sqrt(gamma * right[2] / right[0])
    assert lo > spec.x_min + (left[1] + c_l) * res.t
    assert hi < spec.x_max + (right[1] - c_r) * res.t
    assert all(lo < x < hi for x in res.extra["waves"].values())
    if case == "strong-shock":
        # Toro test 3: the shocked shell (exact rho = 5.999) lies between the contact
        # (at 19.597 t) and the shock (at 23.518 t), to within three initial particle
        # spacings (measured: both 0.003 ahead, 1.5 spacings)
        x, rho = res.state["x"][:, 0], res.state["rho"]
        shell = x[rho > 3.5]
        assert shell.min() == pytest.approx(19.597 * res.t, abs=0.006)
        assert shell.max() == pytest.approx(23.518 * res.t, abs=0.006)


# --- Sedov-Taylor ---------------------------------------------------------------------------
@pytest.mark.parametrize("gamma, xi0", [(1.4, 1.033), (5.0 / 3.0, 1.152)])
def test_sedov_xi0_from_the_energy_integral(gamma, xi0):
    """The ODE integration and Sedov's closed form agree, and with the literature's values."""
    ode = sedov.sedov_xi0(gamma)
    closed = sedov.sedov_closed_form(gamma)["xi0"]
    assert ode == pytest.approx(closed, rel=1e-6)
    assert ode == pytest.approx(xi0, abs=6e-4)


@pytest.mark.parametrize("gamma", [1.4, 5.0 / 3.0, 3.0])
def test_sedov_profiles_ode_against_closed_form(gamma):
    prof = sedov.sedov_profiles(gamma)
    closed = sedov.sedov_closed_form(gamma)
    sel = closed["xi"] > 0.05
    for name in ("density", "velocity", "pressure"):
        ode = np.interp(closed["xi"][sel], prof.xi, getattr(prof, name))
        ref = closed[name][sel]
        assert np.max(np.abs(ode - ref)) < 1e-3 * np.max(np.abs(ref)), name
    # strong-shock jump conditions at xi = 1
    assert prof.density[-1] == pytest.approx((gamma + 1) / (gamma - 1), rel=1e-12)
    assert prof.velocity[-1] == pytest.approx(2 / (gamma + 1), rel=1e-12)


def test_sedov_solution_holds_the_energy_and_mass():
    """Integrating the dimensional profiles gives back E, and the swept-up mass."""
    E, rho0, gamma, t = 2.5, 0.7, 1.4, 0.3
    R = float(sedov.shock_radius(t, E, rho0, gamma))
    r = np.linspace(0.0, R, 200001)
    rho, v, p, _ = sedov.sedov_solution(r, t, E, rho0, gamma)
    energy = np.trapezoid((0.5 * rho * v**2 + p / (gamma - 1)) * 4 * np.pi * r**2, r)
    mass = np.trapezoid(rho * 4 * np.pi * r**2, r)
    assert energy == pytest.approx(E, rel=2e-3)
    assert mass == pytest.approx(4 / 3 * np.pi * R**3 * rho0, rel=2e-3)
    assert sedov.sedov_solution(np.array([1.01 * R]), t, E, rho0, gamma)[0][0] == rho0


def test_sedov_blast_against_similarity_solution():
    res = hard_cases.sedov_blast()
    assert res.meta["n"] == 16**3
    assert res.extra["xi0"] == pytest.approx(sedov.sedov_xi0(5.0 / 3.0))
    assert_sane(res)


def test_sedov_blast_with_the_symmetric_energy_equation_stops_cleanly():
    """The manual's symmetric form cools the cold particles at the blast's edge to zero:
    the run stops with a message naming the energy limit, not with NaN."""
    with pytest.raises(SimulationUnstable) as info:
        hard_cases.sedov_blast(n_side=12, energy_form="symmetric")
    assert "energy" in str(info.value) and info.value.particles


def test_asymmetric_energy_form_against_numpy_twin():
    from sphcourse.solver.effects.eos import ideal_gas
    from sphcourse.solver.effects.pressure import pressure_force
    from sphcourse.solver.kernels import get_kernel
    from sphcourse.solver.neighbours import neighbour_lists

    rng = np.random.default_rng(4)
    n = 150
    x = rng.uniform(0, 1, (n, 3))
    v = rng.normal(0, 1, (n, 3))
    m = rng.uniform(0.5, 1.5, n) / n
    h = rng.uniform(0.15, 0.25, n)
    rho = rng.uniform(0.5, 2.0, n)
    e = rng.uniform(0.1, 10.0, n)
    p, _ = ideal_gas(rho, e, 5.0 / 3.0)
    kern = get_kernel("cubic")
    nbrs = neighbour_lists(x, h, kern.support)
    _, de_sym = pressure_force(x, v, m, h, rho, p, nbrs, kern, 3)
    a_asym, de = pressure_force(x, v, m, h, rho, p, nbrs, kern, 3, energy_form="asymmetric")
    a_sym, _ = pressure_force(x, v, m, h, rho, p, nbrs, kern, 3)
    np.testing.assert_array_equal(a_asym, a_sym)          # the force does not change
    # numpy twin: de_i = p_i / rho_i^2 sum_j m_j v_ij . grad_i W(r_ij, h_ij), all pairs
    dx = x[:, None, :] - x[None, :, :]
    r = np.linalg.norm(dx, axis=-1)
    hij = 0.5 * (h[:, None] + h[None, :])
    with np.errstate(invalid="ignore", divide="ignore"):
        grad = np.where(r[..., None] > 0, kern.dWdr_numpy(r, hij, 3)[..., None] * dx / r[..., None], 0.0)
    vdotg = np.einsum("ijc,ijc->ij", v[:, None, :] - v[None, :, :], grad)
    twin = p / rho**2 * (vdotg @ m)
    np.testing.assert_allclose(de, twin, rtol=1e-10, atol=1e-12 * np.abs(twin).max())
    # the total heating (hence energy conservation) is that of the symmetric form
    assert np.sum(m * de) == pytest.approx(np.sum(m * de_sym), rel=1e-10, abs=1e-14 * np.sum(m * np.abs(de)))
    assert np.max(np.abs(de - de_sym)) > 1e-3 * np.abs(de).max()     # and it is not the same form


# --- gravity and planets --------------------------------------------------------------------
def test_close_encounter_force_is_softened_and_energy_bounded():
    res = hard_cases.close_encounter()
    assert res.measured["min_separation"] < 0.01            # they did pass within 0.01 h
    # a point-mass force at that distance would be thousands of times the softened peak
    assert res.extra["point_mass_acceleration"] > 1000 * res.extra["a_soft"]
    assert res.extra["dt_limited_by"]["dt_max"] > 0
    assert_sane(res)


def test_planet_collision_at_five_times_escape_speed():
    res = hard_cases.planet_collision()
    assert res.meta["v_over_escape"] == 5.0 and res.meta["n"] > 2 * 300
    assert res.t == pytest.approx(5.0 * res.extra["t_contact"])
    assert_sane(res)


def test_isolated_planet_for_30_dynamical_times():
    res = hard_cases.isolated_planet()
    assert res.t == pytest.approx(30.0 * res.meta["t_dyn"])
    assert res.extra["t"][-1] == pytest.approx(30.0)
    assert res.history["E_total"][-1] < 0                     # still bound
    assert_sane(res)


# --- clean stops and the cache --------------------------------------------------------------
def test_ten_times_the_cfl_step_stops_with_a_cause():
    out = hard_cases.clean_stop(10.0)
    err = out["error"]
    assert isinstance(err, SimulationUnstable)
    assert out["dt"] == pytest.approx(10 * out["dt_cfl"])
    assert "CFL limit" in str(err) and err.step <= 20
    assert math.isfinite(err.last_good["e"].sum())


def test_cache_returns_the_stored_result(tmp_path, monkeypatch):
    monkeypatch.setenv("SPHCOURSE_CACHE", str(tmp_path))
    first = hard_cases.cached("double-rarefaction")
    files = list((tmp_path / "stress").glob("double-rarefaction-*.pkl"))
    assert len(files) == 1
    again = hard_cases.cached("double-rarefaction")
    assert again.measured == first.measured
    np.testing.assert_array_equal(again.state["x"], first.state["x"])
    with pytest.raises(ValueError, match="unknown hard case 'sedov'"):
        hard_cases.cached("sedov")


if __name__ == "__main__":
    # print every case's measured values next to their bounds (the numbers in the comments)
    for name, run_case in hard_cases.CASES.items():
        result = run_case()
        print(f"## {name} ({result.wall_time:.1f} s)")
        for key, bound in bounds_of(name).items():
            print(f"{key:26s} measured {result.measured.get(key, float('nan')):<10.3g} bound {bound:.3g}")


#: where individual time steps get bounds of their own: the pair forces between neighbours on
#: different levels act at different times, so momentum and energy are conserved only as well
#: as the integration is accurate. Measured (TimeControl defaults, level_gap 1): the 5 v_esc
#: impact's momentum change 3.5e-05, energy drift and largest error 0.0037 (global step:
#: 5e-17, 0.00087); the Sedov blast keeps the global step's bounds (drift 0.00039, radius
#: error 0.060, exponent error 0.093)
INDIVIDUAL_BOUNDS = {"planet-collision": {"momentum_change": 1e-4, "energy_drift": 0.006,
                                          "energy_error": 0.006}}


@pytest.mark.parametrize("case", ["sedov_blast", "planet_collision"])
def test_hard_cases_hold_their_bounds_with_individual_steps(case):
    """The blast (hot particles on short steps, the cold background on long ones, the shock
    running into sleeping particles) and the 5 v_esc impact, each particle on its own step:
    the bounds of the global step, or those of :data:`INDIVIDUAL_BOUNDS`."""
    res = getattr(hard_cases, case)(individual_steps=True)
    for key, arr in res.state.items():
        assert np.all(np.isfinite(arr)), f"{res.case}: final {key} not finite"
    assert res.state["rho"].min() > 0 and res.state["e"].min() >= 0
    bounds = {**bounds_of(res.case), **INDIVIDUAL_BOUNDS.get(res.case, {})}
    assert set(res.measured) <= set(bounds)
    bad = violations(res.case, res.measured, bounds)
    assert not bad, "; ".join(bad)

"""Issue 7: hard cases stay numerically stable and agree with their exact solutions.

Each case is run afresh (no cache) by :mod:`sphcourse.course.hard_cases`, which also holds the
bounds — the book page "Hard cases" shows the same numbers. Besides the bounds, every
case is checked here for finite fields, positive density and non-negative internal
energy in its final state and its whole history.
"""
import math

import numpy as np
import pytest

from sphcourse.exact import sedov
from sphcourse.course import hard_cases
from sphcourse.solver.engine import SimulationUnstable


def assert_sane(res):
    """No NaN/inf anywhere, rho > 0, e >= 0, and the case's own bounds hold."""
    for key, arr in res.state.items():
        assert np.all(np.isfinite(arr)), f"{res.case}: final {key} not finite"
    for key, arr in res.history.items():
        assert np.all(np.isfinite(arr)), f"{res.case}: history {key} not finite"
    if "rho" in res.state:
        assert res.state["rho"].min() > 0
    if "e" in res.state:
        assert res.state["e"].min() >= 0
    assert res.bounds, f"{res.case}: no bounds stated"
    res.check()


# --- 1-D Riemann problems ---------------------------------------------------------------------
@pytest.mark.parametrize("case", list(hard_cases.RIEMANN_CASES))
def test_riemann_case_matches_exact_solution(case):
    res = hard_cases.riemann_case(case)
    spec = hard_cases.RIEMANN_CASES[case]
    assert res.t == pytest.approx(spec.t_end, abs=1e-12)
    assert {"L1_rho", "L1_v", "L1_p", "L1_e", "energy_drift", "momentum_change"} <= set(res.bounds)
    assert_sane(res)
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
    assert {"radius_error", "energy_drift", "momentum_change"} <= set(res.bounds)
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

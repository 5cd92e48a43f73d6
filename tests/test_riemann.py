"""Tests of the exact Riemann solver, :mod:`sphcourse.exact.riemann`.

Reference values are the star-region solutions of Toro's five test
problems, Table 4.2 of E. F. Toro, *Riemann Solvers and Numerical Methods
for Fluid Dynamics* (3rd ed.), for gamma = 1.4.  Besides the table, the
solution is checked against the physics directly: conservation of mass,
momentum and energy, the Rankine-Hugoniot conditions across shocks, the
generalised Riemann invariants across rarefactions, mirror symmetry and the
behaviour with (near-)vacuum.
"""

import math

import numpy as np
import pytest

from sphcourse.exact.riemann import RiemannSolution, StarState, exact_solution, star_state, wave_speeds

GAMMA = 1.4

# Toro, Table 4.2: (left, right, p*, u*, rho*L, rho*R, left wave, right wave).
# Values are given as printed (strings), so that the tolerance can account for
# the number of digits Toro printed.
TORO_TABLE_4_2 = {
    "test1_sod": (
        (1.0, 0.0, 1.0), (0.125, 0.0, 0.1),
        ("0.30313", "0.92745", "0.42632", "0.26557"), ("rarefaction", "shock"),
    ),
    "test2_123": (
        (1.0, -2.0, 0.4), (1.0, 2.0, 0.4),
        ("0.00189", "0.00000", "0.02185", "0.02185"), ("rarefaction", "rarefaction"),
    ),
    "test3_left_blast": (
        (1.0, 0.0, 1000.0), (1.0, 0.0, 0.01),
        ("460.894", "19.5975", "0.57506", "5.99924"), ("rarefaction", "shock"),
    ),
    "test4_right_blast": (
        (1.0, 0.0, 0.01), (1.0, 0.0, 100.0),
        ("46.0950", "-6.19633", "5.99242", "0.57511"), ("shock", "rarefaction"),
    ),
    "test5_shock_collision": (
        (5.99924, 19.5975, 460.894), (5.99242, -6.19633, 46.0950),
        ("1691.64", "8.68975", "14.2823", "31.0426"), ("shock", "shock"),
    ),
}

PROBLEMS = {name: (row[0], row[1]) for name, row in TORO_TABLE_4_2.items()}


def _tolerance(printed: str) -> float:
    """Absolute tolerance: relative 1e-4, or half a unit in the last printed
    digit where Toro printed fewer digits than that (test 2: p* = 0.00189 has
    3 significant figures, u* = 0.00000 none)."""
    value = float(printed)
    decimals = len(printed.split(".")[1]) if "." in printed else 0
    return max(1e-4 * abs(value), 0.5 * 10.0 ** (-decimals))


# ---------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------
def _conserved(sol, gamma):
    rho, u, p, _ = sol
    return np.stack([rho, rho * u, p / (gamma - 1.0) + 0.5 * rho * u**2])


def _flux_of_state(state, gamma):
    rho, u, p = state
    energy = p / (gamma - 1.0) + 0.5 * rho * u**2
    return np.array([rho * u, rho * u**2 + p, u * (energy + p)])


def _conserved_of_state(state, gamma):
    rho, u, p = state
    return np.array([rho, rho * u, p / (gamma - 1.0) + 0.5 * rho * u**2])


def _sound(rho, p, gamma):
    return np.sqrt(gamma * p / rho)


def _independent_pressure_function(p, state, gamma):
    """f_K of Toro (4.6)-(4.8), written independently of the module."""
    rho, _, pk = state
    if p > pk:
        a = 2.0 / ((gamma + 1.0) * rho)
        b = (gamma - 1.0) / (gamma + 1.0) * pk
        return (p - pk) * math.sqrt(a / (p + b))
    c = math.sqrt(gamma * pk / rho)
    return 2.0 * c / (gamma - 1.0) * ((p / pk) ** ((gamma - 1.0) / (2.0 * gamma)) - 1.0)


# ---------------------------------------------------------------------------
# Toro's Table 4.2
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("name", list(TORO_TABLE_4_2))
def test_toro_table_4_2_star_values(name):
    left, right, printed, waves = TORO_TABLE_4_2[name]
    s = star_state(left, right, gamma=GAMMA)
    assert isinstance(s, StarState)
    assert not s.vacuum
    computed = (s.p_star, s.u_star, s.rho_star_left, s.rho_star_right)
    for label, value, ref in zip(("p*", "u*", "rho*L", "rho*R"), computed, printed, strict=True):
        assert value == pytest.approx(float(ref), abs=_tolerance(ref)), (name, label)
    assert (s.left_wave, s.right_wave) == waves


@pytest.mark.parametrize("name", list(TORO_TABLE_4_2))
def test_star_pressure_is_root_of_independent_pressure_function(name):
    left, right = PROBLEMS[name]
    s = star_state(left, right, gamma=GAMMA)
    f = (_independent_pressure_function(s.p_star, left, GAMMA)
         + _independent_pressure_function(s.p_star, right, GAMMA)
         + right[1] - left[1])
    # |f| relative to the size of the terms that cancel in it.
    scale = abs(right[1] - left[1]) + abs(_independent_pressure_function(s.p_star, left, GAMMA))
    assert abs(f) <= 1e-11 * max(scale, 1.0)


def test_random_states_match_bracketing_root_finder():
    """p* agrees with plain bisection on an independent f(p) to ~1e-11."""
    rng = np.random.default_rng(12345)
    checked = 0
    for gamma in (1.1, 1.4, 5.0 / 3.0, 3.0):
        for _ in range(15):
            left = (10 ** rng.uniform(-3, 3), rng.normal() * 3, 10 ** rng.uniform(-4, 4))
            right = (10 ** rng.uniform(-3, 3), rng.normal() * 3, 10 ** rng.uniform(-4, 4))
            s = star_state(left, right, gamma)
            if s.vacuum:
                continue

            def f(p, left=left, right=right, gamma=gamma):
                return (_independent_pressure_function(p, left, gamma)
                        + _independent_pressure_function(p, right, gamma)
                        + right[1] - left[1])

            lo, hi = 0.0, max(left[2], right[2])
            while f(hi) < 0.0:
                lo, hi = hi, 2.0 * hi
            for _ in range(200):
                mid = 0.5 * (lo + hi)
                if mid in (lo, hi):
                    break
                lo, hi = (mid, hi) if f(mid) < 0.0 else (lo, mid)
            assert s.p_star == pytest.approx(0.5 * (lo + hi), rel=1e-11)
            checked += 1
    assert checked > 30


# ---------------------------------------------------------------------------
# Physics of the sampled solution
# ---------------------------------------------------------------------------
CONSERVATION_CASES = {
    **{name: (left, right, GAMMA) for name, (left, right) in PROBLEMS.items()},
    "sod_gamma_5_3": ((1.0, 0.0, 1.0), (0.125, 0.0, 0.1), 5.0 / 3.0),
    "moving_contact": ((1.4, 0.1, 1.0), (1.0, 0.1, 1.0), GAMMA),
    "vacuum_generation": ((1.0, -4.0, 0.4), (1.0, 4.0, 0.4), GAMMA),
    "right_vacuum": ((1.0, 0.5, 1.0), (0.0, 0.0, 0.0), GAMMA),
    "left_vacuum": ((0.0, 0.0, 0.0), (2.0, -0.3, 0.7), GAMMA),
}


@pytest.mark.parametrize("name", list(CONSERVATION_CASES))
def test_conservation_of_mass_momentum_energy(name):
    """∫U(x,t)dx = ∫U(x,0)dx - t [F(U_R) - F(U_L)] on a domain containing the waves."""
    left, right, gamma = CONSERVATION_CASES[name]
    x0, t = 0.3, 0.05
    smax = max(abs(v) for v in wave_speeds(left, right, gamma).values())
    a, b = x0 - 1.5 * smax * t - 0.1, x0 + 1.5 * smax * t + 0.1
    n = 100_000
    dx = (b - a) / n
    x = a + (np.arange(n) + 0.5) * dx  # midpoint rule
    sol = exact_solution(x, t, left=left, right=right, gamma=gamma, x0=x0)
    assert all(np.all(np.isfinite(q)) for q in sol)
    total = _conserved(sol, gamma).sum(axis=1) * dx

    ul = _conserved_of_state(left, gamma)
    ur = _conserved_of_state(right, gamma)
    expected = ul * (x0 - a) + ur * (b - x0) - t * (
        _flux_of_state(right, gamma) - _flux_of_state(left, gamma)
    )
    scale = (b - a) * np.maximum(np.abs(ul), np.abs(ur))
    assert np.all(np.abs(total - expected) <= 1e-3 * np.maximum(np.abs(expected), scale))
    # Mass is a positive quantity: check it on its own, relatively.
    assert total[0] == pytest.approx(expected[0], rel=1e-3)


SHOCK_CASES = [
    ("test1_sod", "right_shock"),
    ("test3_left_blast", "right_shock"),
    ("test4_right_blast", "left_shock"),
    ("test5_shock_collision", "left_shock"),
    ("test5_shock_collision", "right_shock"),
]


@pytest.mark.parametrize("name, shock", SHOCK_CASES)
def test_rankine_hugoniot_across_sampled_shock(name, shock):
    left, right = PROBLEMS[name]
    x0, t = 0.0, 1.0
    speed = wave_speeds(left, right, GAMMA)[shock]
    xs = x0 + speed * t
    eps = 1e-7 * max(1.0, abs(xs))
    before = exact_solution(np.array([xs - eps]), t, left=left, right=right, gamma=GAMMA)
    after = exact_solution(np.array([xs + eps]), t, left=left, right=right, gamma=GAMMA)
    u1 = _conserved(before, GAMMA)[:, 0]
    u2 = _conserved(after, GAMMA)[:, 0]
    f1 = _flux_of_state((before.rho[0], before.u[0], before.p[0]), GAMMA)
    f2 = _flux_of_state((after.rho[0], after.u[0], after.p[0]), GAMMA)
    # F(U2) - F(U1) = S (U2 - U1), component by component.
    jump = f2 - f1 - speed * (u2 - u1)
    scale = np.abs(f1) + np.abs(f2) + abs(speed) * (np.abs(u1) + np.abs(u2))
    assert np.all(np.abs(jump) <= 1e-10 * scale)
    # It is a genuine, compressive discontinuity (entropy condition).
    assert not np.allclose(u1, u2)
    if shock == "right_shock":
        assert before.p[0] > after.p[0] and before.rho[0] > after.rho[0]
    else:
        assert after.p[0] > before.p[0] and after.rho[0] > before.rho[0]


@pytest.mark.parametrize("name", ["test1_sod", "test2_123", "test3_left_blast",
                                  "test4_right_blast"])
def test_rarefaction_fans_keep_riemann_invariants_and_entropy(name):
    """Across a left (right) fan u + 2c/(γ-1) (u - 2c/(γ-1)) and p/ρ^γ are
    constant, and inside it u ∓ c equals x/t (Toro, section 4.4)."""
    left, right = PROBLEMS[name]
    g = GAMMA
    s = star_state(left, right, g)
    speeds = wave_speeds(left, right, g)
    t = 1.0
    for side, state, rho_star in (("left", left, s.rho_star_left),
                                  ("right", right, s.rho_star_right)):
        if f"{side}_head" not in speeds:
            continue
        head, tail = speeds[f"{side}_head"], speeds[f"{side}_tail"]
        x = np.linspace(head, tail, 41)[1:-1] * t
        rho, u, p, _ = exact_solution(x, t, left=left, right=right, gamma=g)
        c = _sound(rho, p, g)
        sign = 1.0 if side == "left" else -1.0
        invariant = state[1] + sign * 2.0 * _sound(state[0], state[2], g) / (g - 1.0)
        np.testing.assert_allclose(u + sign * 2.0 * c / (g - 1.0), invariant, rtol=1e-12,
                                   atol=1e-12)
        np.testing.assert_allclose(p / rho**g, state[2] / state[0] ** g, rtol=1e-10)
        np.testing.assert_allclose(u - sign * c, x / t, rtol=1e-12, atol=1e-12)
        # The star state is the end of the fan.
        assert s.p_star / rho_star**g == pytest.approx(state[2] / state[0] ** g, rel=1e-12)
        c_star = math.sqrt(g * s.p_star / rho_star)
        assert s.u_star + sign * 2.0 * c_star / (g - 1.0) == pytest.approx(invariant, rel=1e-12)


@pytest.mark.parametrize("name", list(PROBLEMS))
def test_contact_and_star_region(name):
    left, right = PROBLEMS[name]
    s = star_state(left, right, GAMMA)
    speeds = wave_speeds(left, right, GAMMA)
    assert speeds["contact"] == s.u_star
    assert list(speeds.values()) == sorted(speeds.values())
    t, eps = 1.0, 1e-9
    sol = exact_solution(np.array([s.u_star - eps, s.u_star + eps]), t,
                         left=left, right=right, gamma=GAMMA)
    np.testing.assert_allclose(sol.p, s.p_star, rtol=1e-14)
    np.testing.assert_allclose(sol.u, s.u_star, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(sol.rho, [s.rho_star_left, s.rho_star_right], rtol=1e-14)


@pytest.mark.parametrize("name", list(PROBLEMS))
def test_mirror_symmetry(name):
    """Mirroring the initial data mirrors the solution: ρ'(x) = ρ(2x0 - x),
    u'(x) = -u(2x0 - x)."""
    left, right = PROBLEMS[name]
    mirrored_left = (right[0], -right[1], right[2])
    mirrored_right = (left[0], -left[1], left[2])
    x0, t = 0.25, 0.02
    x = np.random.default_rng(7).uniform(-1.5, 2.0, 2000)
    sol = exact_solution(x, t, left=left, right=right, gamma=GAMMA, x0=x0)
    mir = exact_solution(2 * x0 - x, t, left=mirrored_left, right=mirrored_right,
                         gamma=GAMMA, x0=x0)
    np.testing.assert_allclose(mir.rho, sol.rho, rtol=1e-12)
    np.testing.assert_allclose(mir.u, -sol.u, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(mir.p, sol.p, rtol=1e-12)
    np.testing.assert_allclose(mir.e, sol.e, rtol=1e-12)
    ms, s = star_state(mirrored_left, mirrored_right), star_state(left, right)
    assert ms.p_star == pytest.approx(s.p_star, rel=1e-12)
    assert ms.u_star == pytest.approx(-s.u_star, rel=1e-12, abs=1e-14)
    assert (ms.left_wave, ms.right_wave) == (s.right_wave, s.left_wave)


# ---------------------------------------------------------------------------
# Vacuum and near-vacuum
# ---------------------------------------------------------------------------
def test_near_vacuum_123_problem_is_positive():
    left, right = PROBLEMS["test2_123"]
    s = star_state(left, right)
    assert 0.0 < s.p_star < 0.01 and not s.vacuum
    x = np.linspace(-1.0, 1.0, 2001)
    rho, u, p, e = exact_solution(x, 0.15, left=left, right=right)
    assert np.all(np.isfinite(np.stack([rho, u, p, e])))
    assert np.all(rho > 0.0) and np.all(p > 0.0)


def test_extreme_near_vacuum_has_no_nan():
    """Just below the vacuum threshold p* is tiny but the solution is sane."""
    g = 1.4
    c = math.sqrt(g * 0.4)
    du = 0.999 * 4.0 * c / (g - 1.0)  # 2 (cL + cR)/(γ - 1) * 0.999
    left, right = (1.0, -0.5 * du, 0.4), (1.0, 0.5 * du, 0.4)
    s = star_state(left, right, g)
    assert not s.vacuum and 0.0 < s.p_star < 1e-15
    sol = exact_solution(np.linspace(-1, 1, 1001), 0.1, left=left, right=right, gamma=g)
    assert all(np.all(np.isfinite(q)) for q in sol)
    assert np.all(sol.rho >= 0.0) and np.all(sol.p >= 0.0)


def test_vacuum_generation():
    left, right = (1.0, -4.0, 0.4), (1.0, 4.0, 0.4)
    g, x0, t = 1.4, 0.1, 0.15
    c = math.sqrt(g * 0.4)
    assert 2 * (c + c) / (g - 1) <= right[1] - left[1]  # Toro (4.40) violated

    s = star_state(left, right, g)
    assert s.vacuum and s.p_star == 0.0
    assert s.rho_star_left == 0.0 and s.rho_star_right == 0.0
    assert math.isnan(s.u_star)
    assert (s.left_wave, s.right_wave) == ("rarefaction", "rarefaction")

    speeds = wave_speeds(left, right, g)
    assert list(speeds) == ["left_head", "left_tail", "right_tail", "right_head"]
    s_left = left[1] + 2 * c / (g - 1)
    s_right = right[1] - 2 * c / (g - 1)
    assert speeds["left_tail"] == pytest.approx(s_left)
    assert speeds["right_tail"] == pytest.approx(s_right)

    x = np.concatenate([np.linspace(x0 - 1.0, x0 + 1.0, 4001), [x0]])
    sol = exact_solution(x, t, left=left, right=right, gamma=g, x0=x0)
    assert all(np.all(np.isfinite(q)) for q in sol)
    assert sol.rho[-1] == 0.0 and sol.p[-1] == 0.0 and sol.e[-1] == 0.0
    inside = (x > x0 + s_left * t) & (x < x0 + s_right * t)
    assert inside.sum() > 100
    assert np.all(sol.rho[inside] == 0.0) and np.all(sol.p[inside] == 0.0)
    assert np.all(sol.e[inside] == 0.0)
    outside = (x < x0 + s_left * t - 1e-9) | (x > x0 + s_right * t + 1e-9)
    assert np.all(sol.rho[outside] > 0.0) and np.all(sol.p[outside] > 0.0)
    # Velocity is bounded by the front speeds and continuous at the fronts.
    assert np.all(sol.u[inside] >= s_left - 1e-12) and np.all(sol.u[inside] <= s_right + 1e-12)
    edge = exact_solution(x0 + np.array([s_left, s_right]) * t, t, left=left, right=right,
                          gamma=g, x0=x0)
    np.testing.assert_allclose(edge.u, [s_left, s_right], rtol=1e-12)
    np.testing.assert_allclose(edge.rho, 0.0, atol=1e-12)


@pytest.mark.parametrize("side", ["right", "left"])
def test_vacuum_on_one_side(side):
    gas = (1.0, 0.5, 1.0)
    g, x0, t = 1.4, 0.0, 0.1
    c = math.sqrt(g * gas[2] / gas[0])
    if side == "right":
        left, right = gas, (0.0, 0.0, 0.0)
        head, front = gas[1] - c, gas[1] + 2 * c / (g - 1)
    else:
        gas = (gas[0], -gas[1], gas[2])
        left, right = (0.0, 0.0, 0.0), gas
        head, front = gas[1] + c, gas[1] - 2 * c / (g - 1)

    s = star_state(left, right, g)
    assert s.vacuum and s.p_star == 0.0
    waves = (s.left_wave, s.right_wave)
    assert waves == (("rarefaction", "none") if side == "right" else ("none", "rarefaction"))
    speeds = wave_speeds(left, right, g)
    assert speeds[f"{'left' if side == 'right' else 'right'}_tail"] == pytest.approx(front)

    x = np.linspace(-2.0, 2.0, 4001)
    sol = exact_solution(x, t, left=left, right=right, gamma=g, x0=x0)
    assert all(np.all(np.isfinite(q)) for q in sol)
    beyond = (x > front * t) if side == "right" else (x < front * t)
    assert np.all(sol.rho[beyond] == 0.0) and np.all(sol.p[beyond] == 0.0)
    assert np.all(sol.e[beyond] == 0.0)
    assert np.all(sol.u[beyond] == pytest.approx(front))  # front speed
    undisturbed = (x < head * t) if side == "right" else (x > head * t)
    np.testing.assert_allclose(sol.rho[undisturbed], gas[0])
    np.testing.assert_allclose(sol.u[undisturbed], gas[1])
    np.testing.assert_allclose(sol.p[undisturbed], gas[2])
    fan = ~beyond & ~undisturbed
    assert fan.sum() > 100
    assert np.all(sol.rho[fan] > 0.0) and np.all(sol.rho[fan] <= gas[0])
    # Same fan as in the mirrored problem.
    if side == "left":
        mirror = exact_solution(-x, t, left=(gas[0], -gas[1], gas[2]), right=(0.0, 0.0, 0.0),
                                gamma=g)
        np.testing.assert_allclose(sol.rho, mirror.rho, rtol=1e-12)
        np.testing.assert_allclose(sol.u, -mirror.u, rtol=1e-12, atol=1e-12)


def test_both_sides_vacuum():
    sol = exact_solution([-1.0, 1.0], 0.5, left=(0, 0, 0), right=(0, 0, 0))
    assert np.all(sol.rho == 0.0) and np.all(sol.p == 0.0) and np.all(sol.e == 0.0)
    assert star_state((0, 0, 0), (0, 0, 0)).vacuum


def test_cold_gas_collision():
    """Two pressureless streams colliding: strong-shock limit ρ* = ρ (γ+1)/(γ-1)."""
    g = 1.4
    s = star_state((1.0, 1.0, 0.0), (1.0, -1.0, 0.0), g)
    assert (s.left_wave, s.right_wave) == ("shock", "shock")
    assert s.u_star == pytest.approx(0.0, abs=1e-14)
    assert s.rho_star_left == pytest.approx((g + 1) / (g - 1), rel=1e-12)
    assert s.p_star == pytest.approx(0.5 * (g + 1), rel=1e-12)  # ρ u (u + S), S = (γ-1)u/2


# ---------------------------------------------------------------------------
# Other problems and the interface
# ---------------------------------------------------------------------------
def test_sod_with_manual_table_1_right_state():
    left, right = (1.0, 0.0, 1.0), (0.25, 0.0, 0.1795)
    s = star_state(left, right, 1.4)
    assert right[2] < s.p_star < left[2]
    assert (s.left_wave, s.right_wave) == ("rarefaction", "shock")
    sol = exact_solution(np.linspace(-0.5, 0.5, 501), 0.1, left=left, right=right)
    assert all(np.all(np.isfinite(q)) for q in sol)


def test_identical_states_give_uniform_solution():
    state = (0.7, 0.3, 2.0)
    sol = exact_solution(np.linspace(-1, 1, 101), 0.4, left=state, right=state, gamma=1.3)
    np.testing.assert_allclose(sol.rho, 0.7)
    np.testing.assert_allclose(sol.u, 0.3)
    np.testing.assert_allclose(sol.p, 2.0)


def test_call_signature_shapes_and_unpacking():
    x = np.linspace(-0.5, 0.5, 11)
    sol = exact_solution(x, 0.2, left=(1, 0, 1), right=(0.125, 0, 0.1), gamma=1.4, x0=0.0)
    assert isinstance(sol, RiemannSolution)
    rho, u, p, e = sol
    for q in (rho, u, p, e):
        assert isinstance(q, np.ndarray) and q.shape == x.shape and q.dtype == float
    np.testing.assert_allclose(e, p / (0.4 * rho))
    with pytest.raises(AttributeError):
        sol.rho = rho

    grid = exact_solution(x.reshape(1, 11), 0.2)
    assert grid.rho.shape == (1, 11)
    np.testing.assert_array_equal(grid.rho[0], rho)

    scalar = exact_solution(0.1, 0.2)  # scalar x, defaults are Sod's problem
    assert scalar.rho.shape == () and float(scalar.rho) == pytest.approx(rho[6])
    fan = exact_solution(-0.1, 0.2)
    assert fan.rho.shape == () and 0.42 < float(fan.rho) < 1.0


def test_t_zero_returns_initial_state_and_negative_t_fails():
    x = np.array([-1.0, -1e-12, 0.5, 0.5 + 1e-12, 2.0])
    sol = exact_solution(x, 0.0, left=(1.0, 0.2, 1.0), right=(0.5, -0.1, 0.3), x0=0.5)
    np.testing.assert_array_equal(sol.rho, [1.0, 1.0, 0.5, 0.5, 0.5])  # x >= x0: right
    np.testing.assert_array_equal(sol.u, [0.2, 0.2, -0.1, -0.1, -0.1])
    np.testing.assert_array_equal(sol.p, [1.0, 1.0, 0.3, 0.3, 0.3])
    with pytest.raises(ValueError, match="t must be non-negative"):
        exact_solution(x, -0.1)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"left": (-1.0, 0.0, 1.0)}, "left density must be non-negative"),
        ({"right": (0.125, 0.0, -0.1)}, "right pressure must be non-negative"),
        ({"left": (float("nan"), 0.0, 1.0)}, "left density must be finite"),
        ({"right": (0.125, float("inf"), 0.1)}, "right velocity must be finite"),
        ({"left": (1.0, 0.0, float("inf"))}, "left pressure must be finite"),
        ({"left": (0.0, 0.0, 1.0)}, "left pressure must be 0 where the left density is 0"),
        ({"right": (1.0, 0.0)}, "right state must have exactly 3 entries"),
        ({"left": 1.0}, "left state must be a sequence"),
        ({"right": (1.0, "fast", 1.0)}, "right velocity must be a real number"),
        ({"gamma": 1.0}, "gamma must be > 1"),
        ({"gamma": 0.5}, "gamma must be > 1"),
        ({"gamma": float("nan")}, "gamma must be finite"),
        ({"gamma": "air"}, "gamma must be a real number"),
        ({"x0": float("inf")}, "x0 must be finite"),
        ({"t": float("nan")}, "t must be finite"),
        ({"t": -1.0}, "t must be non-negative"),
        ({"x": [0.0, float("nan")]}, "x must contain only finite values"),
    ],
)
def test_input_validation_messages(kwargs, message):
    args = {"x": np.linspace(-1, 1, 5), "t": 0.1}
    args.update(kwargs)
    x, t = args.pop("x"), args.pop("t")
    with pytest.raises(ValueError, match=message):
        exact_solution(x, t, **args)


def test_validation_in_star_state_and_wave_speeds():
    with pytest.raises(ValueError, match="right density"):
        star_state((1, 0, 1), (-0.1, 0, 0.1))
    with pytest.raises(ValueError, match="gamma"):
        star_state((1, 0, 1), (0.1, 0, 0.1), gamma=1.0)
    with pytest.raises(ValueError, match="left pressure"):
        wave_speeds((1, 0, -1), (0.1, 0, 0.1))
    with pytest.raises(ValueError, match="gamma"):
        wave_speeds((1, 0, 1), (0.1, 0, 0.1), gamma=float("inf"))


def test_wave_speeds_sod_values():
    g = 1.4
    left, right = (1.0, 0.0, 1.0), (0.125, 0.0, 0.1)
    s = star_state(left, right, g)
    w = wave_speeds(left, right, g)
    assert list(w) == ["left_head", "left_tail", "contact", "right_shock"]
    assert w["left_head"] == pytest.approx(-math.sqrt(g))
    c_star = math.sqrt(g * s.p_star / s.rho_star_left)
    assert w["left_tail"] == pytest.approx(s.u_star - c_star)
    # Shock speed from mass conservation: S = (ρ*R u* - ρR uR)/(ρ*R - ρR).
    assert w["right_shock"] == pytest.approx(
        s.rho_star_right * s.u_star / (s.rho_star_right - right[0]), rel=1e-12
    )

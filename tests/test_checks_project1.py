"""The Project 1 checks (pair search, EOS, forces, time step): the course's own functions pass, each
planted mistake is recognised by its code, and broken functions are reported, not a crash."""
import numpy as np
import pytest

from sphcourse.course.checks.eos import check_eos
from sphcourse.course.checks.forces import check_forces
from sphcourse.course.checks.integrator import check_integrator_step
from sphcourse.course.checks.pairs import check_pairs
from sphcourse.solver.kernels import get_kernel

CUBIC = get_kernel("cubic")


def said(rep, phrase):
    """The phrase is in the report (a message may start with it, capitalised there)."""
    return phrase in str(rep) or any(phrase in f.message for f in rep.findings)


# --- the pair search ------------------------------------------------------------------------
def _dist(x):
    x = np.asarray(x, float)
    xx = x if x.ndim == 2 else x[:, None]
    return np.sqrt(np.sum((xx[:, None, :] - xx[None, :, :]) ** 2, axis=-1))


def _hij(h):
    h = np.asarray(h, float)
    return 0.5 * (h[:, None] + h[None, :]) if h.ndim else h


def pairs_broadcast(x, h):
    """Chapter 2's search: each pair once, i < j."""
    return np.nonzero(np.triu(_dist(x) <= 2 * _hij(h), k=1))


def pairs_mask(x, h):
    mask = _dist(x) < 2 * _hij(h)              # strict: the check has no pair at r = 2 h
    np.fill_diagonal(mask, False)
    return mask


def pairs_lists(x, h):
    mask = pairs_mask(x, h)
    return [np.nonzero(row)[0].tolist() for row in mask]


def pairs_self_included(x, h):
    return np.nonzero(_dist(x) <= 2 * _hij(h))          # the diagonal and both orders


def pairs_twice(x, h):
    return np.nonzero(pairs_mask(x, h))


def pairs_half_lists(x, h):
    mask = np.triu(pairs_mask(x, h))
    return [np.nonzero(row)[0] for row in mask]


def pairs_duplicated(x, h):
    i, j = pairs_broadcast(x, h)
    return np.concatenate([i, i[:3]]), np.concatenate([j, j[:3]])


def pairs_support_h(x, h):
    return np.nonzero(np.triu(_dist(x) <= _hij(h), k=1))


def pairs_support_3h(x, h):
    return np.nonzero(np.triu(_dist(x) <= 3 * _hij(h), k=1))


def pairs_h_i(x, h):
    h = np.broadcast_to(np.asarray(h, float), (len(x),))
    return np.nonzero(np.triu(_dist(x) <= 2 * h[:, None], k=1))


def pairs_h_i_lists(x, h):
    mask = _dist(x) <= 2 * np.broadcast_to(np.asarray(h, float), (len(x),))[:, None]
    np.fill_diagonal(mask, False)
    return mask


def pairs_index_window(x, h):
    k = int(round(2 * h / (x[1] - x[0])))            # neighbours by index, from the first spacing
    i, j = np.triu_indices(len(x), k=1)
    keep = j - i <= k
    return i[keep], j[keep]


def pairs_left_right_apart(x, h):
    mask = pairs_mask(x, h) & ((x[:, None] <= 0) == (x[None, :] <= 0))
    return np.nonzero(np.triu(mask, k=1))


def test_the_course_pair_searches_pass_in_every_form():
    for fn in (pairs_broadcast, pairs_mask, pairs_lists):
        rep = check_pairs(fn)
        assert rep.ok, str(rep)
    text = str(check_pairs(pairs_broadcast))
    assert "all 398 pairs with r <= 2 h_ij found, none beyond, on the Table 1 particles" in text
    assert "no i = j self-pairs" in text and "each pair once" in text
    assert "each pair in both orders" in str(check_pairs(pairs_lists))
    for dim in (2, 3):
        rep = check_pairs(pairs_broadcast, dim=dim, variable_h=True)
        assert rep.ok, str(rep)
    assert check_pairs(pairs_twice, each_pair="both").ok
    assert check_pairs(lambda x, h: np.argwhere(np.triu(pairs_mask(x, h)))).ok


def test_the_self_pair_convention():
    rep = check_pairs(pairs_self_included, each_pair="both")
    assert rep.codes == {"pairs-self-included"}, str(rep)
    assert "np.fill_diagonal" in str(rep) and "self_pairs=True" in str(rep)
    assert check_pairs(lambda x, h: _dist(x) <= 2 * _hij(h), self_pairs=True).ok   # a mask for rho
    rep = check_pairs(pairs_mask, self_pairs=True)
    assert rep.codes == {"pairs-self-missing"} and "loses m_i W(0, h)" in str(rep)


@pytest.mark.parametrize("fn, kwargs, code, phrase", [
    (pairs_twice, {}, "pairs-twice", "Every pair appears twice, as (i, j) and as (j, i)"),
    (pairs_half_lists, {}, "pairs-once", "each pair is listed for one of its two particles only"),
    (pairs_duplicated, {}, "pairs-duplicate", "lists the same pair more than once"),
    (pairs_support_h, {}, "pairs-support-h", "the search radius is R = 2 h"),
    (pairs_support_3h, {}, "pairs-radius", "the cubic spline's support is 2 h"),
    (pairs_h_i, {"variable_h": True}, "pairs-h-not-averaged", "h_ij = (h_i + h_j)/2 (Eqn. 7)"),
    (pairs_h_i_lists, {"variable_h": True}, "pairs-h-not-averaged", "i may see j while j does not see i"),
    (pairs_index_window, {}, "pairs-index-window", "as if the spacing were uniform"),
    (pairs_left_right_apart, {}, "pairs-missing-across-spacing", "one particle on each side of x = 0"),
    (lambda x, h: (np.array([0, 1, 2]), np.array([1, 2, 3])), {}, "pairs-missing",
     "pairs within 2 h_ij are missing"),
    (lambda x, h: (np.zeros(0, int), np.zeros(0, int)), {}, "pairs-none", "your search found no pairs"),
])
def test_pair_mistakes_are_named(fn, kwargs, code, phrase):
    rep = check_pairs(fn, **kwargs)
    assert code in rep.codes, str(rep)
    assert said(rep, phrase), str(rep)


def test_pairs_extra_and_one_way_lists():
    def extra(x, h):
        i, j = pairs_broadcast(x, h)
        far = int(np.argmax(_dist(x)[0]))
        return np.append(i, 0), np.append(j, far)
    rep = check_pairs(extra)
    assert rep.codes == {"pairs-extra"}, str(rep)
    assert "farther apart than 2 h_ij" in str(rep)

    def one_way(x, h):
        mask = pairs_mask(x, h)
        mask[0, :] = False                   # particle 0 sees no one, its neighbours see it
        return mask
    rep = check_pairs(one_way)
    assert rep.codes == {"pairs-asymmetric"}, str(rep)


def test_a_broken_pair_search_is_reported_not_a_crash():
    rep = check_pairs(lambda x, h: x.no_such_thing)
    assert rep.codes == {"call-error"} and "AttributeError" in str(rep)
    rep = check_pairs(lambda x, h: 3.0)
    assert rep.codes == {"pairs-form"} and "a boolean (N, N) matrix" in str(rep)
    rep = check_pairs(lambda x, h: (np.array([0, 1]), np.array([1, 99])))
    assert rep.codes == {"pairs-form"} and "indices outside" in str(rep)
    rep = check_pairs(lambda x, h: np.ones((len(x), len(x))) * 0.5)
    assert rep.codes == {"pairs-form"}
    column = check_pairs(lambda x, h: pairs_broadcast(x[:, 0], h))     # wants x of shape (N, 1)
    assert column.ok and "x-column" in column.note_codes
    with pytest.raises(TypeError, match="check_pairs needs a function"):
        check_pairs([1, 2])
    with pytest.raises(ValueError):
        check_pairs(pairs_broadcast, each_pair="sometimes")


# --- the equation of state --------------------------------------------------------------------
def eos_manual(rho, e, gamma=1.4):
    p = (gamma - 1) * rho * e
    return p, np.sqrt((gamma - 1) * e)


def eos_adiabatic(rho, e, gamma=1.4):
    p = (gamma - 1) * rho * e
    return p, np.sqrt(gamma * p / rho)


def test_both_sound_speeds_pass_and_are_named():
    rep = check_eos(eos_manual)
    assert rep.ok, str(rep)
    assert "c = sqrt((gamma - 1) e) (Eqn. 9" in str(rep) and "uses the gamma it is given" in str(rep)
    assert "1 at the left state of Table 1" in str(rep) and "0.1795 at the right state" in str(rep)
    rep = check_eos(eos_adiabatic)
    assert rep.ok and "the adiabatic sound speed" in str(rep) and "1.183 m/s" in str(rep)
    assert check_eos(eos_adiabatic, sound_speed="adiabatic").ok
    rep = check_eos(eos_adiabatic, sound_speed="manual")
    assert rep.codes == {"eos-c-convention"} and "differ by sqrt(gamma) = 1.183" in str(rep)
    rep = check_eos(lambda rho, e: eos_manual(rho, e))            # gamma built in
    assert rep.ok and "eos-gamma-built-in" in rep.note_codes


@pytest.mark.parametrize("fn, code, phrase", [
    (lambda rho, e, gamma: (gamma * rho * e, np.sqrt((gamma - 1) * e)), "eos-gamma",
     "your pressure is gamma rho e"),
    (lambda rho, e, gamma: ((gamma - 1) * e, np.sqrt((gamma - 1) * e)), "eos-no-rho",
     "the density is missing"),
    (lambda rho, e, gamma: ((gamma - 1) * e / rho, np.sqrt((gamma - 1) * e)), "eos-rho-divided",
     "divides by rho"),
    (lambda rho, e, gamma: (1.1 * (gamma - 1) * rho * e, np.sqrt((gamma - 1) * e)), "eos-p-value",
     "your pressure differs from Eqn. 8"),
    (lambda rho, e, gamma: ((gamma - 1) * rho * e, (gamma - 1) * e), "eos-c-squared", "you returned c^2"),
    (lambda rho, e, gamma: ((gamma - 1) * rho * e, gamma * (gamma - 1) * e), "eos-c-squared",
     "take the square root"),
    (lambda rho, e, gamma: ((gamma - 1) * rho * e, np.sqrt(gamma * e)), "eos-c-gamma",
     "gamma where Eqn. 9 has gamma - 1"),
    (lambda rho, e, gamma: ((gamma - 1) * rho * e, np.sqrt((gamma - 1) * rho * e)), "eos-c-units",
     "the root of a pressure, not a speed"),
    (lambda rho, e, gamma: ((gamma - 1) * rho * e, np.sqrt(gamma * (gamma - 1) * rho * e)), "eos-c-units",
     "divide by rho inside the root"),
    (lambda rho, e, gamma: ((gamma - 1) * rho * e, 2 * np.sqrt(e)), "eos-c-value",
     "your sound speed is neither"),
    (lambda rho, e, gamma: (0.4 * rho * e, np.sqrt(0.4 * e)), "eos-gamma-ignored",
     "right at gamma = 1.4 but not at gamma = 1.667"),
    (lambda rho, e, gamma: eos_manual(rho, e, gamma)[::-1], "eos-order", "return p, c"),
    (lambda rho, e, gamma: (gamma - 1) * rho * e, "eos-returns", "it must return two arrays"),
    (lambda rho, e, gamma: (np.ones(3), np.ones(3)), "eos-returns", "one p and one c per particle"),
    (lambda rho, e, gamma: ((gamma - 1) * rho * e, np.sqrt(e - 1.0)), "eos-nan", "not finite"),
    (lambda rho, e, gamma: rho.nope, "call-error", "AttributeError"),
])
def test_eos_mistakes_are_named(fn, code, phrase):
    rep = check_eos(fn)
    assert code in rep.codes, str(rep)
    assert said(rep, phrase), str(rep)


def test_check_eos_refuses_what_is_not_a_function():
    with pytest.raises(TypeError, match="check_eos needs a function"):
        check_eos(1.4)
    with pytest.raises(ValueError):
        check_eos(eos_manual, sound_speed="isothermal")


# --- the momentum and energy equations --------------------------------------------------------
def rates(x, v, m, h, rho, p, hpair="ij", term="both", mass="j", grad_sign=1.0, half=0.5,
          self_nan=False):
    """Eqn. 2 with Pi = 0 as a student writes it by broadcasting, with switches for the slips."""
    dx = x[:, None] - x[None, :]
    r = np.abs(dx)
    h = np.asarray(h, float)
    hh = {"ij": _hij(h), "i": h[:, None] if h.ndim else h}[hpair]
    with np.errstate(invalid="ignore", divide="ignore"):
        unit = dx / r if self_nan else np.sign(dx)          # 0/0 on the diagonal
    grad = grad_sign * CUBIC.dWdr_numpy(r, hh, 1) * unit
    a = p / rho**2
    t = {"both": a[:, None] + a[None, :], "i": a[:, None] + 0 * a[None, :]}[term]
    mm = m[None, :] if mass == "j" else m[:, None]
    vij = v[:, None] - v[None, :]
    return -np.sum(mm * t * grad, axis=1), half * np.sum(mm * t * vij * grad, axis=1)


def test_the_course_forces_pass_and_say_what_is_conserved():
    rep = check_forces(rates, variable_h=True)
    assert rep.ok, str(rep)
    text = str(rep)
    assert "dv/dt and de/dt equal Eqn. 2 (Pi = 0) on 30 Table 1 particles around x = 0" in text
    assert "a uniform gas at rest feels no force" in text
    assert "momentum conserved, the Table 1 particles: net force sum_i m_i dv_i/dt = " in text
    assert "energy conserved" in text
    column = check_forces(lambda *args: tuple(o[:, None] for o in rates(*args)))     # (N, 1) is fine
    assert column.ok, str(column)


@pytest.mark.parametrize("kwargs, code, phrase", [
    ({"grad_sign": -1.0}, "forces-gradient-sign", "your gradient is grad_j W_ij = -grad_i W_ij"),
    ({"half": 1.0}, "forces-energy-half", "the 1/2 in front of the energy sum is missing"),
    ({"term": "i"}, "forces-p-one-side", "you use only p_i/rho_i^2"),
    ({"mass": "i"}, "forces-mass-i", "you multiply by m_i, the particle's own mass"),
    ({"self_nan": True}, "forces-self-term", "that is the i = j term, where x_ii/|x_ii|"),
])
def test_force_mistakes_are_named(kwargs, code, phrase):
    rep = check_forces(lambda *args: rates(*args, **kwargs))
    assert code in rep.codes, str(rep)
    assert said(rep, phrase), str(rep)


def test_momentum_and_energy_conservation_are_diagnosed():
    rep = check_forces(lambda *args: rates(*args, mass="i"))
    assert {"forces-mass-i", "forces-momentum"} <= rep.codes
    assert said(rep, "the net force sum_i m_i dv_i/dt = ") and "not 0" in str(rep)
    rep = check_forces(lambda *args: rates(*args, term="i"))
    assert "forces-momentum" in rep.codes
    rep = check_forces(lambda *args: rates(*args, half=1.0))
    assert "forces-energy-conservation" in rep.codes and "forces-momentum" not in rep.codes


def test_h_i_instead_of_h_ij_and_one_sided_slips():
    rep = check_forces(lambda *args: rates(*args, hpair="i"), variable_h=True)
    assert "forces-h-not-averaged" in rep.codes and "h_ij = (h_i + h_j)/2 (Eqn. 7)" in str(rep)
    assert check_forces(lambda *args: rates(*args, hpair="i")).ok       # one h for all: the same
    rep = check_forces(lambda *args: (-rates(*args)[0], rates(*args)[1]))
    assert rep.codes == {"forces-momentum-sign", "forces-energy-conservation"}, str(rep)
    rep = check_forces(lambda *args: (rates(*args)[0], -rates(*args)[1]))
    assert rep.codes == {"forces-energy-sign", "forces-energy-conservation"}, str(rep)
    rep = check_forces(lambda *args: (rates(*args)[0], rates(*args, mass="i")[1]))
    assert "forces-mass-i" in rep.codes and "In your de/dt; the other one is right" in str(rep)
    rep = check_forces(lambda *args: (1.5 * rates(*args)[0], rates(*args)[1]))
    assert "forces-factor" in rep.codes and "1.5 times Eqn. 2's" in str(rep)
    rep = check_forces(lambda *args: (rates(*args)[0] + args[0], rates(*args)[1]))
    assert "forces-dvdt-value" in rep.codes


def test_broken_forces_are_reported_not_a_crash():
    rep = check_forces(lambda x, v, m, h, rho, p: 1 / 0)
    assert rep.codes == {"call-error"} and "ZeroDivisionError" in str(rep)
    rep = check_forces(lambda x, v, m, h, rho, p: rates(x, v, m, h, rho, p)[0])
    assert rep.codes == {"forces-returns"}
    rep = check_forces(lambda x, v, m, h, rho, p: (np.ones(3), np.ones(3)))
    assert rep.codes == {"forces-shape"}
    rep = check_forces(lambda x, v, m, h, rho, p: (np.where(x > 0, np.nan, 0.0), 0 * x))
    assert rep.codes == {"forces-nan"}
    with pytest.raises(TypeError, match="check_forces needs a function"):
        check_forces("dvdt")


# --- the time step ----------------------------------------------------------------------------
def euler(x, v, e, dt, derivs):
    a, q = derivs(x, v, e)
    return x + dt * v, v + dt * a, e + dt * q


def leapfrog(x, v, e, dt, derivs):
    a, q = derivs(x, v, e)
    v_half, e_half = v + 0.5 * dt * a, e + 0.5 * dt * q
    x = x + dt * v_half
    a, q = derivs(x, v_half + 0.5 * dt * a, e_half + 0.5 * dt * q)
    return x, v_half + 0.5 * dt * a, e_half + 0.5 * dt * q


def euler_new_velocity(x, v, e, dt, derivs):
    a, q = derivs(x, v, e)
    v = v + dt * a
    return x + dt * v, v, e + dt * q


def leapfrog_old_velocity(x, v, e, dt, derivs):
    a, q = derivs(x, v, e)
    v_half, e_half = v + 0.5 * dt * a, e + 0.5 * dt * q
    x = x + dt * v
    a, q = derivs(x, v_half, e_half)
    return x, v_half + 0.5 * dt * a, e_half + 0.5 * dt * q


def leapfrog_not_reevaluated(x, v, e, dt, derivs):
    a, q = derivs(x, v, e)
    v_half, e_half = v + 0.5 * dt * a, e + 0.5 * dt * q
    x = x + dt * v_half
    return x, v_half + 0.5 * dt * a, e_half + 0.5 * dt * q


def leapfrog_second_half_kick_missing(x, v, e, dt, derivs):
    a, q = derivs(x, v, e)
    v_half, e_half = v + 0.5 * dt * a, e + 0.5 * dt * q
    x = x + dt * v_half
    derivs(x, v_half, e_half)
    return x, v_half, e_half


def leapfrog_full_kicks(x, v, e, dt, derivs):
    a, q = derivs(x, v, e)
    v_half, e_half = v + dt * a, e + dt * q
    x = x + dt * v_half
    a, q = derivs(x, v_half, e_half)
    return x, v_half + dt * a, e_half + dt * q


def leapfrog_energy_frozen(x, v, e, dt, derivs):
    x1, v1, _ = leapfrog(x, v, e, dt, derivs)
    return x1, v1, e


def leapfrog_energy_euler(x, v, e, dt, derivs):
    q0 = derivs(x, v, e)[1]
    x1, v1, _ = leapfrog(x, v, e, dt, derivs)
    return x1, v1, e + dt * q0


def test_both_schemes_pass_with_their_order_measured():
    rep = check_integrator_step(leapfrog)
    assert rep.ok, str(rep)
    text = str(rep)
    assert "one step is kick-drift-kick leapfrog" in text and "exact for a constant acceleration" in text
    assert "order 2: halving dt divides the error in x by 4.00" in text
    rep = check_integrator_step(euler, scheme="euler")
    assert rep.ok, str(rep)
    assert "one step is forward Euler" in str(rep) and "order 1: halving dt divides the error in x by 2.0" \
        in str(rep)
    assert "x lags x0 + v0 t + g t^2/2 by 0.4905 m" in str(rep)
    rep = check_integrator_step(euler, scheme="leapfrog")
    assert rep.codes == {"step-scheme"}


@pytest.mark.parametrize("fn, code, phrase", [
    (euler_new_velocity, "step-order", "semi-implicit (symplectic) Euler"),
    (leapfrog_old_velocity, "step-old-velocity", "your drift moves x with the old velocity"),
    (leapfrog_not_reevaluated, "step-not-reevaluated", "the derivatives are not evaluated again"),
    (leapfrog_second_half_kick_missing, "step-half-kick", "the second half kick is missing"),
    (leapfrog_full_kicks, "step-half-kick", "you kick with dt instead of dt/2"),
    (leapfrog_energy_frozen, "step-energy-not-integrated", "your step returns e unchanged"),
    (leapfrog_energy_euler, "step-energy-scheme", "x and v follow kick-drift-kick leapfrog, but e"),
    (lambda x, v, e, dt, derivs: (x + dt * v, v, e), "step-derivs-not-called", "never calls derivs"),
    (lambda x, v, e, dt, derivs: euler(x, 1.01 * v, e, dt, derivs), "step-value",
     "neither forward Euler nor leapfrog"),
])
def test_step_mistakes_are_named(fn, code, phrase):
    rep = check_integrator_step(fn)
    assert code in rep.codes, str(rep)
    assert said(rep, phrase), str(rep)


def test_a_wrong_step_reports_its_measured_order():
    rep = check_integrator_step(leapfrog_old_velocity)
    assert "step-order-measured" in rep.note_codes
    assert "order 1.0" in str(rep), str(rep)


def test_broken_steps_are_reported_not_a_crash():
    rep = check_integrator_step(lambda x, v, e, dt, derivs: (x, v))
    assert rep.codes == {"step-returns"} and "return x, v, e" in str(rep)

    def unpack_four(x, v, e, dt, derivs):
        rho, p, a, q = derivs(x, v, e)            # chapter 4's derivatives returns four arrays
        return x, v, e
    rep = check_integrator_step(unpack_four)
    assert rep.codes == {"call-error"} and "returns the two arrays dvdt, dedt" in str(rep)
    rep = check_integrator_step(lambda x, v, e, dt, derivs: (x[:2], v, e))
    assert rep.codes == {"step-shape"}
    rep = check_integrator_step(lambda x, v, e, dt, derivs: (x / 0.0 * derivs(x, v, e)[0], v, e))
    assert rep.codes == {"step-nan"}
    with pytest.raises(TypeError, match="check_integrator_step needs a function"):
        check_integrator_step(None)
    with pytest.raises(ValueError):
        check_integrator_step(euler, scheme="rk4")


def test_project1_reports_are_plain_ascii_text():
    """The messages print on any console (no symbols outside ASCII)."""
    for rep in (check_pairs(pairs_twice), check_pairs(pairs_h_i, variable_h=True),
                check_eos(lambda rho, e, gamma: (gamma * rho * e, (gamma - 1) * e)),
                check_forces(lambda *args: rates(*args, mass="i")), check_forces(rates),
                check_integrator_step(leapfrog_old_velocity), check_integrator_step(leapfrog)):
        str(rep).encode("ascii")
        assert repr(rep) == str(rep)

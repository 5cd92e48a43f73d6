"""Individual time steps (``TimeControl(individual_steps=True)``, :mod:`sphcourse.solver.hierarchy`).

* On one level the system step is the global leapfrog step, bit for bit.
* Uncoupled oscillators on several levels, one of them woken by the limiter: each particle's
  trajectory is the leapfrog with its own schedule of steps (to round-off), the wake-up's
  shortened step included.
* Every effect marked ``partial`` gives on the active rows what it gives on all rows, and adds
  nothing to the others (parametrised over the registry); gravity's ``targets`` and the
  active rows' own search likewise.
* A head-on collision with individual steps ends as with the global step within stated
  tolerances (bound mass, internal energy, energy drift, momentum), in fewer particle updates;
  an adaptive Sod tube is unchanged; a resumed run ends bit for bit as the uninterrupted one.
"""
import dataclasses

import numpy as np
import pytest

from sphcourse.course.analysis import bound_mass_fraction
from sphcourse.scenes import collision_scene, make_scene
from sphcourse.scenes.initial_conditions import make_planet
from sphcourse.solver.active_lists import candidate_lists, symmetric_rows
from sphcourse.solver.effects import EFFECTS, Context, effect_class
from sphcourse.solver.effects.density import density_and_h, density_and_h_rows
from sphcourse.solver.engine import Checkpoints, SceneError, TimeControl, latest_checkpoint, run
from sphcourse.solver.gravity import GRAVITY_METHODS, gravity
from sphcourse.solver.hierarchy import HierarchyStats, system_step
from sphcourse.solver.kernels import get_kernel
from sphcourse.solver.neighbours import Neighbours, neighbour_lists, restricted


def _individual(scene, **kw):
    scene.time = dataclasses.replace(scene.time, individual_steps=True, **kw)
    return scene


# --- the integrator on its own -----------------------------------------------------------------
OMEGA = np.array([1.0, 2.3, 4.1, 9.0])        # four oscillators a = -omega^2 x, and a clock


def _oscillators(wake_at=None):
    """State, evaluate, limits, lists and the record of (t, rows) of every evaluation."""
    n = OMEGA.size + 1
    x = np.zeros((n, 1))
    x[:-1, 0] = 1.0
    v = np.zeros((n, 1))
    v[-1, 0] = 1.0                            # the clock: x = t
    state = {"x": x, "v": v, "dvdt": np.zeros((n, 1))}
    record = []

    def evaluate(rows):
        rows = np.arange(n) if rows is None else rows
        osc = rows[rows < n - 1]
        state["dvdt"][osc, 0] = -OMEGA[osc] ** 2 * state["x"][osc, 0]
        record.append((float(state["x"][-1, 0]), rows.copy()))

    def limits():
        dt = np.append(0.05 / OMEGA, 10.0)
        if wake_at is not None and state["x"][-1, 0] > wake_at:
            dt[3] = 0.05 / OMEGA[3] / 16.0           # the fastest one needs 16 times shorter steps
        return dt

    pairs = Neighbours(np.array([0, 2, 3, 5, 6, 6], np.int64), np.array([1, 2, 0, 0, 3, 2], np.int32)) \
        if wake_at is not None else None          # 0-1, 0-2, 2-3 are neighbours (not the clock)
    return state, evaluate, limits, (lambda: pairs), record


def _own_leapfrog(k, record, x0=1.0):
    """Oscillator k stepped by the plain leapfrog over the times at which it was evaluated."""
    times = [0.0] + [t for t, rows in record[1:] if k in rows]
    x, v = x0, 0.0
    a = -OMEGA[k] ** 2 * x
    for t0, t1 in zip(times[:-1], times[1:], strict=True):
        dt = t1 - t0
        vh = v + 0.5 * dt * a
        x += dt * vh
        a = -OMEGA[k] ** 2 * x
        v = vh + 0.5 * dt * a
    return x, v


@pytest.mark.parametrize("wake_at", [None, 0.37])
def test_each_particle_follows_the_leapfrog_with_its_own_steps(wake_at):
    state, evaluate, limits, lists, record = _oscillators(wake_at)
    evaluate(None)
    stats = HierarchyStats()
    t = 0.0
    while t < 2.0 - 1e-12:
        dt_min = float(limits().min())
        t += system_step(state, False, evaluate, limits, lists, dt_min, 2.0 - t, 4, 2, stats)
    assert state["x"][-1, 0] == pytest.approx(2.0, rel=1e-12)
    for k in range(OMEGA.size):
        x, v = _own_leapfrog(k, record)
        assert state["x"][k, 0] == pytest.approx(x, rel=1e-11, abs=1e-12)
        assert state["v"][k, 0] == pytest.approx(v, rel=1e-11, abs=1e-11)
    # the levels were used: the slow oscillator was updated far less often than the fast one
    counts = [sum(k in rows for _, rows in record) for k in range(OMEGA.size)]
    assert counts[0] * 4 <= counts[3]
    if wake_at is None:
        assert stats.woken == 0
    else:
        assert stats.woken >= 1                        # particle 2 was cut short by particle 3
        # after the wake-up no neighbour of 3 took a step more than 4 times 3's
        after = [t for t, rows in record if t > wake_at + 0.01 and 3 in rows]
        step3 = np.diff(after).max()
        starts2 = [t for t, rows in record if t > wake_at + 0.2 and 2 in rows]
        assert np.diff(starts2).max() <= 4 * step3 * (1 + 1e-9)


# --- the partial effects -------------------------------------------------------------------------
def _state3d(n=300, seed=3):
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.0, 1.0, (n, 3))
    m = np.full(n, 1.0 / n)
    h = 1.3 * (1.0 / n) ** (1 / 3) * rng.uniform(0.8, 1.5, n)
    rho = rng.uniform(0.9, 1.1, n)
    e = rng.uniform(1.0, 2.0, n)
    return {"x": x, "v": rng.normal(0.0, 0.3, (n, 3)), "m": m, "h": h, "rho": rho, "e": e,
            "p": 0.4 * rho * e, "c": np.sqrt(0.56 * e), "mu_max": np.zeros(n), "phi": np.zeros(n),
            "div_v": np.zeros(n), "curl_v": np.zeros(n)}


PARTIAL = sorted(name for name in EFFECTS if effect_class(name).partial)


@pytest.mark.parametrize("name", PARTIAL)
def test_a_partial_effect_computes_the_active_rows_as_on_all_rows(name):
    cls = effect_class(name)
    base = _state3d()
    n = base["x"].shape[0]
    rows = np.flatnonzero(np.random.default_rng(5).uniform(size=n) < 0.3)
    out = {}
    for active in (None, rows):
        state = {k: v.copy() for k, v in base.items()}
        state["dvdt"] = np.zeros((n, 3))
        state["dedt"] = np.zeros(n)
        eff = cls()
        ctx = Context(kernel=get_kernel("cubic"), dim=3, active=active)
        lists = neighbour_lists(state["x"], state["h"], 2.0) if cls.uses_neighbours else None
        if cls.uses_neighbours and active is not None:
            lists = restricted(lists, rows)
        eff.compute(state, lists, ctx)
        out[active is None] = state
    full, part = out[True], out[False]
    others = np.setdiff1d(np.arange(n), rows)
    for f in cls.accumulates:
        np.testing.assert_allclose(part[f][rows], full[f][rows], rtol=1e-12,
                                   atol=1e-12 * np.abs(full[f]).max(), err_msg=f)
        assert not np.any(part[f][others]), f"{name} added into the inactive rows of {f}"
    for f in cls.provides:
        tol = 1e-5 if name == "density_h_solve" else 1e-12      # (the h-solve: to its tolerance 1e-6)
        np.testing.assert_allclose(part[f][rows], full[f][rows], rtol=tol, err_msg=f)


@pytest.mark.parametrize("method", sorted(GRAVITY_METHODS))
def test_gravity_at_targets_is_the_full_sum_there(method):
    s = _state3d(500)
    targets = np.arange(3, 500, 7)
    a, phi = gravity(s["x"], s["m"], s["h"], G=1.0, method=method)
    a_t, phi_t = gravity(s["x"], s["m"], s["h"], G=1.0, method=method, targets=targets)
    np.testing.assert_array_equal(a_t[targets], a[targets])
    np.testing.assert_array_equal(phi_t[targets], phi[targets])
    assert not np.any(np.delete(a_t, targets, axis=0))
    with pytest.raises(ValueError, match="indices"):
        gravity(s["x"], s["m"], s["h"], method=method, targets=np.array([0, 500]))


@pytest.mark.parametrize("spread", [1.0, 8.0])
def test_active_rows_search_finds_every_pair(spread):
    """Candidates against a brute-force reference (with a few far larger h: the direct test),
    and the symmetric lists of the rows equal to the full lists restricted to them."""
    s = _state3d(400, seed=7)
    x, h = s["x"], s["h"].copy()
    h[:4] *= spread
    rng = np.random.default_rng(2)
    rows = np.sort(rng.choice(400, 130, replace=False))
    H = h.copy()
    H[rows] *= 1.15
    cand = candidate_lists(x, rows, H, H, 2.0)
    d2 = ((x[:, None, :] - x[None, :, :]) ** 2).sum(-1)
    lim = 2.0 * np.maximum(H[:, None], 0.5 * (H[:, None] + H[None, :]))
    for i in range(400):
        got = cand.idx[cand.offsets[i]:cand.offsets[i + 1]]
        want = set(np.flatnonzero(d2[i] <= lim[i] ** 2)) - {i} if i in rows else set()
        assert len(got) == len(set(got)) and set(got.tolist()) == want
    h_new = h.copy()
    h_new[rows] *= rng.uniform(0.9, 1.15, rows.size)
    sym = symmetric_rows(x, h_new, cand, rows, 2.0)
    ref = restricted(neighbour_lists(x, h_new, 2.0), rows)
    for i in range(400):
        a = sym.idx[sym.offsets[i]:sym.offsets[i + 1]]
        b = ref.idx[ref.offsets[i]:ref.offsets[i + 1]]
        assert set(a.tolist()) == set(b.tolist())


def test_h_solve_of_the_rows_is_the_full_solve_there():
    s = _state3d(400, seed=9)
    kern = get_kernel("cubic")
    rho, h, _ = density_and_h(s["x"], s["m"], s["h"], kern, 3)
    inner = np.flatnonzero(np.all(np.abs(s["x"] - 0.5) < 0.3, axis=1))   # away from the open edges
    rows = inner[::2]
    h_start = h.copy()
    h_start[rows] *= 1.1                      # the rows start away from their solution
    rho_r, h_r, info = density_and_h_rows(s["x"], s["m"], h_start, rows, kern, 3)
    np.testing.assert_allclose(h_r[rows], h[rows], rtol=1e-5)
    np.testing.assert_allclose(rho_r[rows], rho[rows], rtol=1e-5)
    others = np.setdiff1d(np.arange(400), rows)
    np.testing.assert_array_equal(h_r[others], h_start[others])
    assert info["unconverged"] == 0


# --- whole runs ----------------------------------------------------------------------------------
def test_one_level_is_the_global_leapfrog_bit_for_bit():
    make = lambda: make_scene("sod-lab", cfl=0.3, t_end=0.1)      # noqa: E731
    glob = run(make())
    ind = run(_individual(make()))
    assert ind.individual_steps["levels_max"] == 1            # every particle on one level
    assert ind.steps == glob.steps == ind.individual_steps["evaluations"]
    for f in glob.state:
        np.testing.assert_array_equal(ind.state[f], glob.state[f], err_msg=f)


def test_sod_is_unchanged_with_individual_steps():
    """On the adaptive Table 1 tube the hierarchy may use two levels; the profiles stay."""
    make = lambda: make_scene("sod", cfl=0.3, t_end=0.2)      # noqa: E731
    glob, ind = run(make()), run(_individual(make()))
    assert ind.t == pytest.approx(glob.t)
    for f in ("rho", "p", "e"):
        scale = np.abs(glob.state[f]).max()
        assert np.abs(ind.state[f] - glob.state[f]).max() < 0.02 * scale, f
    assert abs(ind.energy_drift()) < 1e-3


@pytest.fixture(scope="module")
def collisions():
    planet = make_planet(400, method="sea")
    make = lambda: collision_scene(planet, impact_parameter=0.3, t_end=2.5)    # noqa: E731
    return run(make()), run(_individual(make()))


def test_collision_with_individual_steps_ends_as_with_the_global_step(collisions):
    glob, ind = collisions
    scale = float((glob.state["m"] * np.linalg.norm(glob.state["v"], axis=1)).sum())
    assert ind.t == pytest.approx(glob.t)
    # measured here: bound fraction 0.9617 both, E_int 0.1 % apart, drift -0.0117 against the
    # global step's -0.0156 (on the default planet-collision: 0.9628 vs 0.9638, 0.04 %, +0.002
    # vs -0.005); these bounds hold with room
    assert abs(bound_mass_fraction(ind.state) - bound_mass_fraction(glob.state)) < 0.01
    e_int = glob.history["E_internal"][-1]
    assert abs(ind.history["E_internal"][-1] - e_int) < 0.01 * e_int
    assert abs(ind.energy_drift()) < abs(glob.energy_drift()) + 0.005
    mom = ind.history["momentum"]
    assert np.abs(mom - mom[0]).max() < 1e-3 * scale        # forces applied at different times
    st = ind.individual_steps
    assert st["levels_max"] >= 2 and st["mean_active_fraction"] < 0.9
    assert st["particle_updates"] < 0.9 * glob.steps * glob.state["m"].size
    assert ind.summary()["individual_steps"] == st


def test_resumed_individual_steps_end_as_the_uninterrupted_run(tmp_path):
    make = lambda: _individual(make_scene("planet-collision", t_end=0.3))      # noqa: E731
    full = run(make())

    def stop(step, t):
        if step == 3:
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        run(make(), checkpoints=Checkpoints(tmp_path, 2), progress=stop)
    resumed = run(make(), resume=latest_checkpoint(tmp_path))
    assert resumed.steps == full.steps and resumed.t == full.t
    for f in full.state:
        np.testing.assert_array_equal(resumed.state[f], full.state[f], err_msg=f)


def test_individual_steps_are_refused_where_they_cannot_run():
    with pytest.raises(SceneError, match="adaptive"):
        TimeControl(dt=0.1, n_steps=3, individual_steps=True)
    for bad in ({"level_gap": -1}, {"max_level": 31}, {"individual_steps": 1}):
        with pytest.raises(SceneError):
            TimeControl(cfl=0.3, t_end=1.0, **bad)
    scene = make_scene("sod-lab", cfl=0.3, t_end=0.1)
    with pytest.raises(SceneError, match="leapfrog"):
        type(scene)("s", scene.particles, scene.effects,
                    dataclasses.replace(scene.time, individual_steps=True), integrator="euler")

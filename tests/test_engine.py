"""The effect engine: validation before any step, only declared effects run, conservation."""
import subprocess
import sys

import numpy as np
import pytest
from threadcheck import need_two_threads, threads_used

from sphcourse.scenes import make_scene
from sphcourse.solver.effects import EFFECTS, effect_class, make_effect
from sphcourse.solver.engine import Particles, Scene, SceneError, SimulationUnstable, TimeControl, run


def tube_particles(n=60):
    x = np.linspace(-0.5, 0.5, n)
    return Particles(x=x, m=1.0 / n, h=2.0 / n, e=np.where(x < 0, 2.5, 1.0))


def test_pressure_without_eos_is_refused_naming_the_missing_piece():
    scene = Scene("bad", tube_particles(), ["density_summation", "pressure_force"],
                  TimeControl(dt=1e-3, n_steps=2))
    with pytest.raises(SceneError, match=r"effect 'pressure_force' needs field 'p' \(pressure \(Pa\)\)"
                                         r".*add 'ideal_gas' before it"):
        scene.plan()


def test_viscosity_without_sound_speed_is_refused():
    scene = Scene("bad", tube_particles(), ["density_summation", "monaghan_viscosity"],
                  TimeControl(dt=1e-3, n_steps=2))
    with pytest.raises(SceneError, match=r"'monaghan_viscosity' needs field 'c'.*'ideal_gas'"):
        run(scene)


def test_eos_before_density_is_refused():
    scene = Scene("bad", tube_particles(), ["ideal_gas", "density_summation", "pressure_force"],
                  TimeControl(dt=1e-3, n_steps=2))
    with pytest.raises(SceneError,
                       match=r"'ideal_gas' needs field 'rho'.*add 'density_summation'.* before it"):
        scene.plan()


def test_no_force_and_missing_energy_refused():
    with pytest.raises(SceneError, match="no effect produces an acceleration"):
        Scene("bad", tube_particles(), ["density_summation"], TimeControl(dt=1e-3, n_steps=1)).plan()
    p = Particles(x=np.linspace(0, 1, 10), m=0.1, h=0.2)          # no internal energy
    with pytest.raises(SceneError,
                       match=r"'ideal_gas' needs field 'e'.*give the particles an internal energy"):
        Scene("bad", p, ["density_summation", "ideal_gas", "pressure_force"],
              TimeControl(dt=1e-3, n_steps=1)).plan()


def test_adaptive_step_without_sound_speed_uses_the_acceleration_limit():
    from sphcourse.solver.effects.base import Effect

    class Push(Effect):            # a force that needs no EOS
        name = "push"
        needs = ("x",)
        accumulates = ("dvdt",)
        uses_neighbours = False

        def compute(self, state, nbrs, ctx):
            state["dvdt"][:] += 4.0

    res = run(Scene("s", Particles(x=[0.0, 1.0], m=1.0, h=0.01), [Push()],
                    TimeControl(cfl=0.5, t_end=1.0)))
    assert res.dts[0] == pytest.approx(0.5 * np.sqrt(0.01 / 4.0))
    assert res.dt_limited_by["acceleration"] == res.steps
    assert res.summary()["dt_limited_by"]["courant"] == 0
    assert res.state["x"][0, 0] == pytest.approx(2.0, rel=1e-12)     # x = a t^2 / 2, exact for leapfrog


def test_unknown_names_and_parameters_refused_loudly():
    known = ", ".join(sorted(EFFECTS))
    with pytest.raises(SceneError, match=f"unknown effect 'magnetism'; known effects: {known}$"):
        Scene("s", tube_particles(), ["magnetism"], TimeControl(dt=1e-3, n_steps=1))
    with pytest.raises(SceneError,
                       match=r"unknown parameter\(s\) 'alpah'; known parameters: alpha, balsara, beta, eps"):
        Scene("s", tube_particles(), [("monaghan_viscosity", {"alpah": 1.0})],
              TimeControl(dt=1e-3, n_steps=1))
    with pytest.raises(TypeError, match="parameter 'gamma' must be of type float"):
        make_effect("ideal_gas", gamma="1.4")
    with pytest.raises(ValueError, match="parameter 'gamma' must be > 1"):
        make_effect("ideal_gas", gamma=1.0)
    with pytest.raises(ValueError, match="'sound_speed' must be 'manual'"):
        make_effect("ideal_gas", sound_speed="isothermal")
    with pytest.raises(SceneError, match="unknown integrator 'rk4'"):
        Scene("s", tube_particles(), [], TimeControl(dt=1e-3, n_steps=1), integrator="rk4")
    with pytest.raises(SceneError, match="declared twice"):
        Scene("s", tube_particles(), ["density_summation", "density_summation"],
              TimeControl(dt=1e-3, n_steps=1)).plan()


@pytest.mark.parametrize("kwargs, message", [
    (dict(dt=-0.1, n_steps=3), "dt must be positive"),
    (dict(dt=0.1), "exactly one of n_steps and t_end"),
    (dict(dt=0.1, n_steps=2.5), "n_steps must be an integer"),
    (dict(cfl=0.3), "needs t_end"),
    (dict(cfl=0.3, dt=0.1, t_end=1.0), "not both"),
    (dict(dt="0.1", n_steps=3), "dt must be a number"),
])
def test_time_control_validation(kwargs, message):
    with pytest.raises(SceneError, match=message):
        TimeControl(**kwargs)


def test_particles_validation():
    with pytest.raises(SceneError, match="N = 0"):
        Particles(x=np.zeros(0), m=1.0, h=1.0)
    with pytest.raises(SceneError, match="'m' must be positive"):
        Particles(x=np.zeros(3), m=0.0, h=1.0)
    with pytest.raises(SceneError, match="'e' contains NaN"):
        Particles(x=np.zeros(3), m=1.0, h=1.0, e=[1.0, np.nan, 1.0])


def test_only_needed_fields_are_allocated():
    inviscid = run(make_scene("sod-lab-inviscid", n_steps=2))
    viscous = run(make_scene("sod-lab", n_steps=2))
    assert set(inviscid.state) == {"x", "v", "m", "h", "e", "rho", "p", "c", "dvdt", "dedt"}
    assert set(viscous.state) == set(inviscid.state) | {"mu_max"}
    assert "monaghan_viscosity" not in inviscid.timings and "pressure_force" in inviscid.timings
    # pressure and viscosity in one pair loop (the default), timed under one name
    assert set(viscous.timings) == {"density_summation", "ideal_gas", "pressure_force+monaghan_viscosity",
                                    "neighbour_search", "integrator"}
    assert viscous.fused_pair_loops == ["pressure_force+monaghan_viscosity"]
    assert inviscid.fused_pair_loops == [] and "fused_pair_loops" not in inviscid.summary()
    apart = make_scene("sod-lab", n_steps=2)
    apart.fuse_pair_loops = False
    separate = run(apart)
    assert set(separate.timings) == {"density_summation", "ideal_gas", "pressure_force",
                                     "monaghan_viscosity", "neighbour_search", "integrator"}
    assert separate.fused_pair_loops == [] and separate.scene.describe()["fuse_pair_loops"] is False


def test_no_neighbour_search_when_no_effect_uses_one():
    from sphcourse.solver.effects.base import Effect

    class Spring(Effect):
        name = "spring"
        needs = ("x",)
        accumulates = ("dvdt",)
        uses_neighbours = False

        def compute(self, state, nbrs, ctx):
            assert nbrs is None
            state["dvdt"][:] -= state["x"]

    res = run(Scene("oscillator", Particles(x=[1.0], m=1.0, h=1.0), [Spring()],
                    TimeControl(dt=0.01, n_steps=628)))
    assert "neighbour_search" not in res.timings
    assert abs(res.state["x"][0, 0] - np.cos(6.28)) < 1e-3      # leapfrog on a harmonic oscillator


def test_sod_scenes_run_only_declared_effects_and_never_load_gravity():
    """Run each Sod scene in a fresh interpreter, record every effect's compute call and
    every module imported: no undeclared effect runs, no gravity code is even loaded."""
    code = r"""
import sys, json
import sphcourse.solver.effects as E
calls = []
orig = E.effect_class
def effect_class(name):
    cls = orig(name)
    if not getattr(cls, "_recorded", False):
        f = cls.compute
        def inner(self, *a, _f=f, _n=name):
            calls.append(_n)
            return _f(self, *a)
        cls.compute = inner
        cls._recorded = True
    return cls
E.effect_class = effect_class
orig_fusion = E.fusion_for
def fusion_for(a, b):               # a pair loop run in place of two effects counts as both
    f = orig_fusion(a, b)
    if f is None:
        return None
    def fused(first, second, *rest, _f=f):
        calls.extend([first.name, second.name])
        return _f(first, second, *rest)
    return fused
E.fusion_for = fusion_for
from sphcourse.solver.engine import run
from sphcourse.scenes import make_scene
out = {}
for scene in sys.argv[1:]:
    calls.clear()
    s = make_scene(scene, n_steps=3)
    run(s)
    out[scene] = {"called": sorted(set(calls)), "declared": sorted(e.name for e in s.effects)}
out["modules"] = sorted(m for m in sys.modules if m.startswith("sphcourse"))
print(json.dumps(out))
"""
    import json
    res = subprocess.run([sys.executable, "-c", code, "sod-lab", "sod-lab-inviscid", "sod"],
                         capture_output=True, text=True, check=True)
    out = json.loads(res.stdout)
    for scene in ("sod-lab", "sod-lab-inviscid", "sod"):
        assert out[scene]["called"] == out[scene]["declared"]
    assert "monaghan_viscosity" not in out["sod-lab-inviscid"]["called"]
    loaded = out["modules"]
    assert "sphcourse.solver.gravity" not in loaded, loaded
    assert "sphcourse.solver.effects.gravity" not in loaded, loaded
    assert "sphcourse.solver.effects.viscosity" in loaded        # the check does see lazily loaded effects


@pytest.mark.parametrize("integrator", ["leapfrog", "euler"])
def test_momentum_conserved_to_round_off(integrator):
    res = run(make_scene("sod-lab", integrator=integrator))
    p = res.history["momentum"]
    # total |m v| is ~0.2 kg m/s; round-off at 1e-16 relative per pair
    assert np.max(np.abs(p - p[0])) < 1e-14
    assert res.history["mass"][-1] == res.history["mass"][0]


def test_leapfrog_conserves_energy_better_than_euler():
    drift = {i: abs(run(make_scene("sod-lab", integrator=i)).energy_drift()) for i in ("leapfrog", "euler")}
    assert drift["leapfrog"] < 1e-4
    assert drift["euler"] > 3 * drift["leapfrog"]


def test_cfl_time_control_reaches_t_end_exactly():
    res = run(make_scene("sod-lab", eta=1.3, cfl=0.3, t_end=0.2))
    assert res.t == pytest.approx(0.2, abs=1e-14)
    assert res.dts.max() < 0.005 and res.steps > 40
    lim = res.summary()["dt_limited_by"]
    assert lim["courant"] + lim["acceleration"] + lim["energy"] == res.steps and lim["courant"] > 0


def test_unstable_run_stops_with_a_cause():
    with pytest.raises(SimulationUnstable) as info:
        run(make_scene("sod-lab", eta=1.3))            # dt = 0.005 is above the viscous CFL limit
    err = info.value
    assert err.step < 40 and err.quantity in ("e", "rho", "v", "x", "p", "c", "dvdt", "dedt")
    assert "CFL limit" in str(err) and err.particles
    assert err.last_good["x"].shape == (400, 1)


def test_results_do_not_depend_on_neighbour_search():
    """Same neighbour sets, sums in a different order: equal to round-off."""
    a = run(make_scene("sod-lab", neighbours="cell"))
    for method in ("kdtree", "brute"):
        b = run(make_scene("sod-lab", neighbours=method))
        np.testing.assert_allclose(a.state["x"], b.state["x"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(a.state["e"], b.state["e"], rtol=1e-12)


def test_runs_are_bitwise_reproducible():
    a = run(make_scene("sod-lab"))
    b = run(make_scene("sod-lab"))
    for k in a.state:
        np.testing.assert_array_equal(a.state[k], b.state[k])


def test_registry_classes_declare_their_fields():
    from sphcourse.solver.effects.base import FIELDS

    for name in EFFECTS:
        cls = effect_class(name)
        assert cls.name == name
        for f in cls.needs + cls.provides + cls.accumulates:
            assert f in FIELDS, (name, f)
        assert cls.equations, name


@pytest.mark.parametrize("scene_kw", [dict(), dict(variable_h=True, eta=1.3, cfl=0.3, t_end=0.05)])
def test_verlet_skin_reuses_lists_and_changes_nothing_but_round_off(scene_kw):
    base = make_scene("sod-lab", **scene_kw)
    ref = run(base)
    skinned = make_scene("sod-lab", **scene_kw)
    skinned.neighbour_skin = 0.3
    res = run(skinned)
    built, used = res.neighbour_builds
    assert built < used                        # lists were reused
    assert ref.neighbour_builds[0] == ref.neighbour_builds[1]
    np.testing.assert_allclose(res.state["x"], ref.state["x"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.state["e"], ref.state["e"], rtol=1e-11)
    np.testing.assert_allclose(res.state["rho"], ref.state["rho"], rtol=1e-11)


def test_skin_is_validated():
    with pytest.raises(SceneError, match="neighbour_skin must be a number in"):
        Scene("s", tube_particles(), [], TimeControl(dt=1e-3, n_steps=1), neighbour_skin=-0.1)


# --- the run's bookkeeping: fast kernels against their numpy/fsum twins -----------------------
_SPECIAL = [np.nan, np.inf, -np.inf, -0.0, 0.0, -1e-310, 1e-310, -5e-324, 5e-324, -1.0, 1.0]


@pytest.mark.parametrize("parallel", [False, True])
@pytest.mark.parametrize("floor", [0, 1, 2])
def test_state_check_matches_numpy_on_special_values(parallel, floor):
    """_all_good (bit tests) says what numpy's isfinite and comparisons say, for NaN, inf,
    signed zeros and denormals, wherever in a multi-block array the value sits."""
    from sphcourse.solver.engine import _BOOK_BLOCK, _all_good_parallel, _all_good_serial

    check = _all_good_parallel if parallel else _all_good_serial
    for n in (1, 7, 3 * _BOOK_BLOCK + 5):
        for where in {0, n // 2, n - 1}:
            for val in _SPECIAL:
                a = np.ones(n)
                a[where] = val
                expect = bool(np.all(np.isfinite(a)) and
                              (floor == 0 or np.all(a > 0 if floor == 1 else a >= 0)))
                assert check(a, floor) == expect, (n, where, val)


@pytest.mark.parametrize("d", [1, 2, 3])
def test_conserved_sums_match_fsum_and_not_the_thread_count(d):
    """The run's totals (grouped, compensated, blockwise) agree with math.fsum of the same
    terms to a few ulp of the sum of their magnitudes; serial and parallel versions (and
    1 and 2 threads, checked to be really used) give the same bits."""
    import math

    import numba

    from sphcourse.solver.engine import _BOOK_BLOCK, _conserved_sums_parallel, _conserved_sums_serial

    need_two_threads()

    rng = np.random.default_rng(d)
    n = 20011
    m = rng.uniform(0.5, 2.0, n)
    x = rng.normal(0, 1e3, (n, d))
    v = rng.normal(0, 1.0, (n, d))
    v -= np.average(v, axis=0, weights=m)          # total momentum ~0: cancellation
    e = rng.uniform(1.0, 3.0, n)
    phi = -rng.uniform(1.0, 2.0, n)
    got = _conserved_sums_serial(m, x, v, e, phi, True, True)
    terms = [m, 0.5 * m * (v**2).sum(1), m * e, 0.5 * m * phi] + [m * v[:, k] for k in range(d)]
    if d == 3:
        terms += [m * (x[:, 1] * v[:, 2] - x[:, 2] * v[:, 1]),
                  m * (x[:, 2] * v[:, 0] - x[:, 0] * v[:, 2]),
                  m * (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0])]
    elif d == 2:
        terms += [m * (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0])]
    for q, t in enumerate(terms):
        scale = float(np.abs(t).sum())
        assert abs(got[q] - math.fsum(t)) <= 8 * np.finfo(float).eps * scale, q
    assert n > 2 * _BOOK_BLOCK                     # at least two blocks: work for two threads
    threads = numba.get_num_threads()
    try:
        for nt in sorted({1, 2, threads}):
            assert threads_used(nt) == nt, f"asked for {nt} threads, a prange ran on a different number"
            assert np.array_equal(_conserved_sums_parallel(m, x, v, e, phi, True, True), got)
    finally:
        numba.set_num_threads(threads)


@pytest.mark.parametrize("shape", [(5,), (3000, 3), (70001,)])
def test_integrator_axpy_gives_numpys_bits(shape):
    """The integrators' fused update is bit-for-bit numpy's ``y + a * x`` (serial below
    the parallel threshold, parallel above, and in place)."""
    from sphcourse.solver.integrators import axpy

    rng = np.random.default_rng(1)
    y = rng.normal(size=shape)
    x = rng.normal(size=shape)
    a = 0.37
    expect = y + a * x
    assert np.array_equal(axpy(np.empty_like(y), y, a, x), expect)
    assert np.array_equal(axpy(y, y, a, x), expect)          # in place
    z = rng.normal(size=(2,) + shape)[:, ...][0]              # a view, still contiguous
    assert np.array_equal(axpy(np.empty_like(z), z, a, x), z + a * x)
    if len(shape) == 2:                                       # not contiguous: numpy path
        yt = rng.normal(size=shape[::-1]).T
        assert np.array_equal(axpy(np.empty(shape), yt, a, x), yt + a * x)

"""Fault suite, engine side (issue 15, items 4, 6 and 8).

Runaway runs stop: a fixed dt far above the Courant limit is refused before the first
step; the total energy may change only so much per step and in total; particles may
not leave a region many times the initial extent; :class:`SimulationUnstable` names
the bound. Resume: an empty, truncated or corrupt newest checkpoint is skipped with a
warning and the one before it is used, giving the uninterrupted run bit for bit;
temporaries are never left behind. Unknown effect, parameter, kernel, integrator and
neighbour-search names get a "did you mean".
"""
import dataclasses
import errno

import numpy as np
import pytest
from test_checkpoint import Interrupt, _interrupt_at  # the interrupted-run helpers, shared

from sphcourse.io import Planet, read_planet, write_planet
from sphcourse.scenes import make_scene
from sphcourse.scenes.planets import data_file, planet_scene
from sphcourse.solver import engine
from sphcourse.solver.engine import (
    CheckpointError,
    Checkpoints,
    CheckpointWarning,
    Particles,
    Scene,
    SceneError,
    SimulationUnstable,
    TimeControl,
    latest_checkpoint,
    load_checkpoint,
    run,
    save_checkpoint,
)


def _with_time(scene, **time):
    scene.time = TimeControl(**time)
    return scene


# --- item 4: runaway runs stop ---------------------------------------------------------------
def _courant_limit(dt):
    """The Courant limit the refusal of sod-lab with ``dt`` prints (3 significant digits)."""
    with pytest.raises(SceneError) as info:
        run(make_scene("sod-lab", dt=dt))
    text = str(info.value)
    return float(text.split("min h/v_sig = ")[1].split(" s")[0]), text


@pytest.mark.parametrize("dt", [1e4, 1e10])
def test_a_huge_fixed_dt_is_refused_before_the_first_step(dt):
    steps = []
    scene = make_scene("sod-lab", dt=dt)
    with pytest.raises(SceneError, match=r"x the Courant \(CFL\) limit min h/v_sig = .* s of the initial "
                                         r"state, more than max_dt_over_cfl = 10"):
        run(scene, progress=lambda step, t: steps.append(step))
    assert steps == []                                       # not a single step was taken
    limit, text = _courant_limit(dt)
    # the particles are at rest: v_sig = c (1 + 1.2 alpha), c = sqrt((gamma - 1) e) (manual Eqn. 9)
    f = scene.particles.fields
    assert limit == pytest.approx(np.min(f["h"] / (np.sqrt(0.4 * f["e"]) * 2.2)), rel=5e-3)
    assert "\n" not in text


def test_the_refusal_starts_above_ten_times_the_courant_limit():
    limit, _ = _courant_limit(1e4)
    # 9.5 x the limit is not refused: it runs, and its first step breaks the energy bound
    with pytest.raises(SimulationUnstable) as info:
        run(make_scene("sod-lab", dt=9.5 * limit, n_steps=1))
    assert info.value.step == 1 and info.value.quantity == "E_total"
    with pytest.raises(SceneError, match="more than max_dt_over_cfl = 10"):
        run(make_scene("sod-lab", dt=10.5 * limit, n_steps=1))
    scene = _with_time(make_scene("sod-lab"), dt=10.5 * limit, n_steps=1, max_dt_over_cfl=20.0)
    with pytest.raises(SimulationUnstable) as info:          # the bound is the time control's
        run(scene)
    assert info.value.step == 1
    assert run(make_scene("sod-lab", dt=limit, n_steps=3)).steps == 3


@pytest.mark.parametrize("dt", [1e4, 1e10])
def test_a_huge_dt_without_the_refusal_stops_on_the_energy_bound_at_the_first_step(dt):
    scene = _with_time(make_scene("sod-lab"), dt=dt, n_steps=40, max_dt_over_cfl=None)
    with pytest.raises(SimulationUnstable) as info:
        run(scene)
    err = info.value
    assert err.step == 1 and err.quantity == "E_total"
    assert "max_energy_step = 1" in err.problem and err.particles
    assert "CFL limit" in err.cause                           # the cause: the step
    assert np.all(np.isfinite(err.last_good["x"]))


def test_particles_flung_far_away_stop_on_the_region_bound():
    scene = _with_time(make_scene("sod-lab"), dt=1e10, n_steps=40, max_dt_over_cfl=None,
                       max_energy_step=None, max_energy_total=None)
    with pytest.raises(SimulationUnstable) as info:
        run(scene)
    err = info.value
    assert err.step == 1 and err.quantity == "x" and "max_extent = 10000" in err.problem
    x = err.last_good["x"]
    assert np.all(np.abs(x) < 1.0)                            # the last good state is the tube's


def _drifting_pair(max_extent):
    """Two particles flying apart at 1 m/s (a negligible drag provides the acceleration)."""
    particles = Particles(x=[[0.0], [1.0]], v=[[0.0], [1.0]], m=1.0, h=0.1)
    return Scene("pair", particles, [("damping", {"tau": 1e300})],
                 TimeControl(dt=0.1, n_steps=100, max_extent=max_extent))


def test_the_region_bound_stops_at_the_first_step_outside():
    # initial half-extent 0.5 about 0.5: with max_extent 10.25 particle 1 (at 1 + 0.1 k)
    # leaves the region |x - 0.5| <= 5.125 at step 47 (x = 5.7), not before
    with pytest.raises(SimulationUnstable) as info:
        run(_drifting_pair(10.25))
    err = info.value
    assert (err.step, err.quantity, err.particles) == (47, "x", [1])
    assert err.last_good["x"][1, 0] == pytest.approx(5.6, abs=1e-9)
    assert run(_drifting_pair(None)).steps == 100             # None switches the bound off
    assert run(_drifting_pair(25.0)).steps == 100             # x = 11 at the end: |x - 0.5| < 12.5


@pytest.mark.needs_jit                       # (three whole runs: minutes without the compiler)
@pytest.mark.parametrize("bound", ["max_energy_step", "max_energy_total"])
def test_the_energy_bounds_stop_at_the_first_step_past_them(bound):
    def euler_tube(**time):
        scene = make_scene("sod-lab-inviscid", integrator="euler")      # forward Euler drifts
        return _with_time(scene, dt=scene.time.dt, n_steps=time.pop("n_steps", scene.time.n_steps),
                          **time)

    free = run(euler_tube())
    e, hist = free.history["E_total"], free.history
    scale = hist["E_kinetic"][0] + hist["E_internal"][0]      # no gravity: S = E_kin + E_int
    change = (np.abs(np.diff(e)) if bound == "max_energy_step" else np.abs(e[1:] - e[0])) / scale
    assert change.max() > 1.2 * change[0]
    limit = 0.5 * float(change[0] + change.max())             # passed after step 1, before the end
    expected = int(np.argmax(change > limit)) + 1
    with pytest.raises(SimulationUnstable) as info:
        run(euler_tube(**{bound: limit}))
    err = info.value
    assert err.step == expected and err.quantity == "E_total" and f"{bound} = " in err.problem
    before = run(euler_tube(n_steps=expected - 1)).state      # the state the bound kept
    for f in ("x", "v", "e"):
        np.testing.assert_array_equal(err.last_good[f], before[f])


def _two_particle_planet(path):
    """The first two particles of the course's Planet1035.dat, as a Planet file of their own."""
    full = read_planet(data_file("Planet1035.dat"), equilibrium=False)
    two = Planet(x=full.x[:2], v=full.v[:2], m=full.m[:2], rho=full.rho[:2], p=full.p[:2])
    return write_planet(two, path)


def _two_particle_relax(tmp_path, **bounds):
    path = _two_particle_planet(tmp_path / "two.dat")
    # the reader refuses so few particles by default (min_particles); planet-relax builds
    # its scene from the planet read with planet_scene(..., relax=True), as here
    planet = read_planet(path, min_particles=2, equilibrium=False)
    scene = planet_scene(planet, "planet-relax", "two particles", relax=True)
    scene.time = dataclasses.replace(scene.time, **bounds)
    return scene


def test_a_two_particle_planet_in_planet_relax_stops_on_the_energy_bound(tmp_path):
    unbounded = run(_two_particle_relax(tmp_path / "a", max_energy_step=None, max_energy_total=None))
    e = unbounded.history["E_total"]
    scale = sum(abs(unbounded.history[k][0]) for k in ("E_kinetic", "E_internal", "E_potential"))
    assert abs(e[-1] - e[0]) > 1.9 * scale                   # without the bound: energy nearly tripled
    scene = _two_particle_relax(tmp_path / "b")
    with pytest.raises(SimulationUnstable) as info:
        run(scene)
    err = info.value
    assert err.quantity == "E_total" and "max_energy_step = 1" in err.problem
    assert err.step == 2 and unbounded.steps == 2            # unbounded, it "finished" normally
    assert sorted(err.particles) == [0, 1]


@pytest.mark.needs_jit
def test_every_registered_scene_passes_its_first_steps():
    """The default bounds do not stop any shipped scene (first 3 steps; the stress suite runs
    the long versions: tests/test_stress.py)."""
    for name in ("sod-lab", "sod-lab-inviscid", "sod", "planet-relax", "planet-evolve",
                 "planet-collision"):
        with pytest.raises(Interrupt):
            run(make_scene(name), progress=_interrupt_at(3))


@pytest.mark.parametrize("bad", [0.0, -1.0, float("inf"), "big", True])
@pytest.mark.parametrize("name", ["max_energy_step", "max_energy_total", "max_extent", "max_dt_over_cfl"])
def test_bounds_must_be_positive_numbers_or_none(name, bad):
    with pytest.raises(SceneError, match=f"time control: {name} must be"):
        TimeControl(dt=1.0, n_steps=1, **{name: bad})
    TimeControl(dt=1.0, n_steps=1, **{name: None})


def test_only_changed_bounds_appear_in_the_summary():
    assert TimeControl(dt=1.0, n_steps=2).describe() == {"dt": 1.0, "n_steps": 2}
    assert TimeControl(dt=1.0, n_steps=2, max_extent=None, max_energy_step=0.2).describe() == {
        "dt": 1.0, "n_steps": 2, "max_energy_step": 0.2, "max_extent": None}


# --- item 6: resume from the newest readable checkpoint ----------------------------------------
def _same(a, b):
    assert a.steps == b.steps and a.t == b.t
    for f in a.state:
        np.testing.assert_array_equal(a.state[f], b.state[f], err_msg=f)
    for f in a.history:
        np.testing.assert_array_equal(a.history[f], b.history[f], err_msg=f)
    np.testing.assert_array_equal(a.dts, b.dts)


def _damage(path, how):
    data = path.read_bytes()
    if how == "empty":
        path.write_bytes(b"")
    elif how == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif how == "garbage":
        path.write_bytes(b"not a checkpoint\n" * 10)
    else:                                                     # "corrupt": bytes flipped mid-file
        mid = len(data) // 2
        path.write_bytes(data[:mid] + bytes(b ^ 0xFF for b in data[mid:mid + 64]) + data[mid + 64:])


def _tube_run(**kw):
    return run(make_scene("sod-lab", n_steps=16), **kw)


def _interrupted(tmp_path, every=5, stop=13):
    with pytest.raises(Interrupt):
        _tube_run(checkpoints=Checkpoints(tmp_path, every), progress=_interrupt_at(stop))
    return sorted(tmp_path.glob("checkpoint_*.npz"))


@pytest.mark.needs_jit                       # (four whole runs: minutes without the compiler)
@pytest.mark.parametrize("how", ["empty", "truncated", "garbage", "corrupt"])
def test_a_bad_newest_checkpoint_is_skipped_and_the_resumed_run_is_bit_identical(tmp_path, how):
    full = _tube_run()
    files = _interrupted(tmp_path)
    assert [f.name for f in files] == ["checkpoint_0000005.npz", "checkpoint_0000010.npz"]
    _damage(files[-1], how)
    with pytest.raises(CheckpointError, match=r"checkpoint_0000010.npz is unreadable \(empty, truncated"):
        load_checkpoint(files[-1])
    with pytest.warns(CheckpointWarning, match=r"checkpoint_0000010.npz is unreadable .*; skipped, trying "
                                               "the checkpoint before it"):
        found = latest_checkpoint(tmp_path)
    assert found == files[0]
    _same(full, _tube_run(resume=found))
    with pytest.warns(CheckpointWarning, match="checkpoint_0000010.npz"):   # a folder: the same
        resumed = _tube_run(resume=tmp_path, checkpoints=Checkpoints(tmp_path, 5))
    _same(full, resumed)
    assert load_checkpoint(files[-1])["step"] == 10           # rewritten by the resumed run


def test_no_readable_checkpoint_at_all(tmp_path):
    for path in _interrupted(tmp_path, every=10, stop=12):
        _damage(path, "truncated")
    with pytest.warns(CheckpointWarning):
        assert latest_checkpoint(tmp_path) is None
    with pytest.warns(CheckpointWarning), pytest.raises(CheckpointError, match="no readable checkpoint in"):
        run(make_scene("sod-lab"), resume=tmp_path)
    with pytest.raises(CheckpointError, match="no checkpoint file"):
        run(make_scene("sod-lab"), resume=tmp_path / "checkpoint_0000099.npz")
    assert issubclass(CheckpointError, ValueError)           # an input error: exit 2 on the CLI


def test_stale_temporaries_are_removed_and_nothing_else(tmp_path):
    stale = tmp_path / ".checkpoint_0000010.npz.tmp"
    stale.write_bytes(b"half a checkpoint")
    mine = [tmp_path / "notes.txt", tmp_path / ".other.tmp", tmp_path / "checkpoint_notes.txt"]
    for f in mine:
        f.write_text("keep me")
    run(make_scene("sod-lab", n_steps=10), checkpoints=Checkpoints(tmp_path, 5))
    assert not stale.exists()
    assert all(f.read_text() == "keep me" for f in mine)
    assert sorted(p.name for p in tmp_path.glob("checkpoint_*.npz")) == ["checkpoint_0000005.npz",
                                                                        "checkpoint_0000010.npz"]


def test_a_failed_write_leaves_no_temporary_and_keeps_the_previous_checkpoint(tmp_path, monkeypatch):
    run(make_scene("sod-lab", n_steps=5), checkpoints=Checkpoints(tmp_path, 5))
    good = tmp_path / "checkpoint_0000005.npz"
    before = good.read_bytes()

    def disk_full(fh, **arrays):
        fh.write(b"PK\x03\x04 the first bytes")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(engine.np, "savez", disk_full)
    with pytest.raises(OSError, match=r"could not write checkpoint .*checkpoint_0000005.npz: No space left"):
        run(make_scene("sod-lab", n_steps=10), checkpoints=Checkpoints(tmp_path, 5))
    monkeypatch.undo()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint_0000005.npz"]
    assert good.read_bytes() == before

    def interrupted(fh, **arrays):
        fh.write(b"PK\x03\x04 the first bytes")
        raise KeyboardInterrupt                               # a signal mid-write: the same

    monkeypatch.setattr(engine.np, "savez", interrupted)
    with pytest.raises(KeyboardInterrupt):
        save_checkpoint(tmp_path / "checkpoint_0000007.npz", make_scene("sod-lab", n_steps=5), step=7,
                        t=0.0, state={}, history={}, dts=[], limiter={})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint_0000005.npz"]


# --- item 8: did you mean ----------------------------------------------------------------------
def _tube():
    return Particles(x=np.linspace(0, 1, 20), m=0.05, h=0.1, e=1.0)


@pytest.mark.parametrize("effects, kw, hint", [
    (["density_summation", "ideal_gas", "presure_force"], {}, "did you mean 'pressure_force'?"),
    (["density_sumation", "ideal_gas", "pressure_force"], {}, "did you mean 'density_summation'?"),
    (["density_summation", ("ideal_gas", {"gama": 1.4}), "pressure_force"], {}, "did you mean 'gamma'?"),
    (["density_summation", "ideal_gas", "pressure_force"], {"kernel": "cubik"}, "did you mean 'cubic'?"),
    (["density_summation", "ideal_gas", "pressure_force"], {"integrator": "leapfrg"},
     "did you mean 'leapfrog'?"),
    (["density_summation", "ideal_gas", "pressure_force"], {"neighbours": "cel"}, "did you mean 'cell'?"),
])
def test_unknown_names_get_a_suggestion(effects, kw, hint):
    with pytest.raises(SceneError) as info:
        Scene("s", _tube(), effects, TimeControl(dt=1e-3, n_steps=1), **kw)
    text = str(info.value)
    assert text.endswith(hint) and "\n" not in text and "known" in text


def test_no_suggestion_for_a_name_like_no_other():
    with pytest.raises(SceneError) as info:
        Scene("s", _tube(), ["magnetism"], TimeControl(dt=1e-3, n_steps=1))
    assert "did you mean" not in str(info.value)

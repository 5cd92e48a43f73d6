"""Issue 15, items 5 and 8 (scene side): resources checked up front, "did you mean", user units.

A scene or planet whose estimated memory exceeds the available memory is refused at once
(:class:`sphcourse.solver.resources.MemoryGuardError`, with both numbers) before anything
is allocated; ``force=True`` lets it through. Unknown scene and parameter names get the
closest known name; times are echoed in the units they were given in. How close the
estimate is to the real peak memory is measured by ``python -m benchmarks.memory`` (a
benchmark, not a test: with a cold numba cache the compiler's memory lands in the peak).
"""
from __future__ import annotations

import re
import resource
import sys
import tracemalloc
from pathlib import Path

import pytest

from sphcourse.scenes import SCENES, MemoryGuardError, initial_conditions, make_scene, planets, shock_tube
from sphcourse.scenes.initial_conditions import make_planet
from sphcourse.solver import resources
from sphcourse.solver.engine import SceneError
from sphcourse.solver.resources import (
    available_memory,
    check_memory,
    estimate_memory,
    forced,
    format_bytes,
)

ROOT = Path(__file__).resolve().parents[1]


def _maxrss_bytes():
    """The process's peak resident memory so far (ru_maxrss is in KiB on Linux)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def _refused_without_allocating(call):
    """Run ``call``; it must raise MemoryGuardError while allocating (almost) nothing.

    Two measures: the Python/numpy allocations traced by tracemalloc during the call
    (peak < 1 MiB; numpy registers its arrays with tracemalloc) and the process's peak
    resident memory, which must not grow by more than 16 MiB (one placement of the
    refused size would take terabytes).
    """
    rss0 = _maxrss_bytes()
    tracemalloc.start()
    try:
        with pytest.raises(MemoryGuardError) as info:
            call()
        _, traced_peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert traced_peak < 2**20, f"{traced_peak} bytes traced while refusing"
    assert _maxrss_bytes() - rss0 < 16 * 2**20
    exc = info.value
    assert isinstance(exc, SceneError) and isinstance(exc, ValueError)
    assert exc.needed > exc.available > 0
    msg = str(exc)
    assert "\n" not in msg
    assert f"needs an estimated {format_bytes(exc.needed)} of memory" in msg
    assert f"only {format_bytes(exc.available)} is available" in msg and "--force" in msg
    return exc


def _no_placement(monkeypatch):
    """Make any particle placement fail loudly: a refusal must come before one starts."""
    def boom(*args, **kwargs):
        raise AssertionError("a placement started before the memory check")
    monkeypatch.setattr(initial_conditions, "_sea_positions", boom)
    monkeypatch.setattr(initial_conditions, "_lattice_positions", boom)
    monkeypatch.setattr(planets, "make_planet", boom)


# --- refused at once: the cases of the issue ----------------------------------------------
def test_make_planet_of_1e11_particles_refused_at_once(monkeypatch):
    _no_placement(monkeypatch)
    exc = _refused_without_allocating(lambda: make_planet(100_000_000_000))
    assert str(exc).startswith("make_planet(n=100000000000, method='sea') needs an estimated ")
    assert exc.needed > 100 * 2**40          # ~130 TiB: far beyond any machine
    assert "neighbour lists" in str(exc) and "placement" in str(exc)


def test_make_planet_lattice_refused_too(monkeypatch):
    _no_placement(monkeypatch)
    exc = _refused_without_allocating(lambda: make_planet(100_000_000_000, method="lattice"))
    assert "method='lattice'" in str(exc)


@pytest.mark.parametrize("how", ["override", "setting"])
def test_sod_lab_with_a_billion_particles_refused(how):
    call = (lambda: make_scene("sod-lab", n_left=1_000_000_000)) if how == "override" else \
        (lambda: make_scene("sod-lab", {"n_left": "1000000000"}))
    exc = _refused_without_allocating(call)
    assert str(exc).startswith("scene 'sod-lab' with n_left = 1000000000 (1250000000 particles, 40 steps) "
                               "needs an estimated ")
    assert exc.needed > 500 * 2**30          # ~800 GiB


@pytest.mark.parametrize("scene", ["sod", "sod-lab-inviscid"])
def test_every_shock_tube_scene_goes_through_the_guard(scene):
    exc = _refused_without_allocating(lambda: make_scene(scene, n_left=10**10))
    assert f"scene {scene!r} with n_left = 10000000000" in str(exc)


def test_planet_relax_with_a_billion_particles_refused(monkeypatch):
    # planet-relax is the one planet scene that takes n (the others read a Planet file)
    assert "n" in SCENES["planet-relax"].parameters()
    for name in ("planet-evolve", "planet-collision", "collision"):
        assert "n" not in SCENES[name].parameters()
    _no_placement(monkeypatch)
    exc = _refused_without_allocating(lambda: make_scene("planet-relax", n=1_000_000_000))
    assert str(exc).startswith("scene 'planet-relax' with n = 1000000000 needs an estimated ")
    assert "gravity" in str(exc)
    _refused_without_allocating(lambda: make_scene("planet-relax", {"n": "1000000000"}))


def test_a_trillion_steps_of_history_refused():
    exc = _refused_without_allocating(lambda: make_scene("sod-lab", n_steps=10**12))
    assert "(400 particles, 1000000000000 steps)" in str(exc) and "history" in str(exc)


def test_a_huge_tube_from_x_max_refused():
    # the particle count follows from x_max too: 1.3e10 particles on the right
    exc = _refused_without_allocating(lambda: shock_tube((1.0, 0.0, 1.0), (0.25, 0.0, 0.1795), x_max=1e8))
    assert "n_left = 320 (13333333653 particles, 40 steps)" in str(exc)


# --- force, and a small available memory -----------------------------------------------------
@pytest.fixture
def little_memory(monkeypatch):
    """Pretend only 100 KiB are available: the default scenes no longer fit."""
    monkeypatch.setattr(resources, "available_memory", lambda: (100 * 1024, "a test's limit"))
    return 100 * 1024


def test_force_overrides_the_guard_for_a_scene(little_memory):
    with pytest.raises(MemoryGuardError, match=r"only 100 KiB is available \(a test's limit\)") as info:
        make_scene("sod-lab")
    assert info.value.needed > little_memory
    scene = make_scene("sod-lab", force=True)                 # the same scene, let through
    assert scene.particles.n == 400
    scene = make_scene("sod-lab", {"n_left": "32"}, force=True)
    assert scene.particles.n == 40
    with pytest.raises(MemoryGuardError):                     # force does not stick
        make_scene("sod-lab")


def test_force_overrides_the_guard_for_make_planet(little_memory):
    with pytest.raises(MemoryGuardError, match=r"make_planet\(n=200, method='lattice'\)"):
        make_planet(200, method="lattice")
    planet = make_planet(200, method="lattice", force=True)
    assert planet.n == 200
    with forced():                                            # the context the scenes use
        assert make_planet(200, method="lattice").n == 200


def test_force_reaches_the_planet_scenes(little_memory):
    for name, kwargs in (("planet-evolve", {}), ("planet-collision", {}), ("planet-relax", {})):
        with pytest.raises(MemoryGuardError, match=rf"scene '{name}' \((2 x )?\d+ particles\)"):
            make_scene(name, **kwargs)
    assert make_scene("planet-evolve", force=True).particles.n == 1035
    assert make_scene("planet-collision", force=True).particles.n == 2 * 1035


def test_check_memory_itself():
    est = check_memory("a tiny run", 10, 1, neighbours=4)
    assert est.total == estimate_memory(10, 1, neighbours=4).total > 0
    with pytest.raises(MemoryGuardError, match=r"^something big needs an estimated .* PiB"):
        check_memory("something big", 10**14, 3)
    assert check_memory("something big", 10**14, 3, force=True).total > 2**50


def test_available_memory_sources(tmp_path):
    meminfo = tmp_path / "meminfo"
    meminfo.write_text("MemTotal:       16000000 kB\nMemFree:  100 kB\nMemAvailable:    8000000 kB\n")
    assert resources._meminfo_available(str(meminfo)) == 8000000 * 1024
    meminfo.write_text("MemTotal: 1 kB\n")                   # an old kernel without MemAvailable
    assert resources._meminfo_available(str(meminfo)) is None
    assert resources._meminfo_available(str(tmp_path / "absent")) is None
    (tmp_path / "memory.max").write_text("max\n")
    assert resources._cgroup_available(str(tmp_path)) is None
    (tmp_path / "memory.max").write_text("1073741824\n")
    (tmp_path / "memory.current").write_text("73741824\n")
    assert resources._cgroup_available(str(tmp_path)) == 1_000_000_000
    avail = available_memory()
    if sys.platform.startswith("linux"):
        assert avail is not None and avail[0] > 0


def test_the_estimate_grows_with_what_a_scene_holds():
    base = estimate_memory(10_000, 3, eta=1.2)
    fixed = base.parts["overhead"]
    assert fixed == estimate_memory(0, 3).total == 8 * 2**20     # the only part of no particles
    twice = estimate_memory(20_000, 3, eta=1.2).total - fixed
    assert twice == pytest.approx(2 * (base.total - fixed), rel=1e-3)
    assert estimate_memory(10_000, 3, eta=1.2, solve_h=True).total > base.total
    assert estimate_memory(10_000, 3, eta=1.2, gravity="tree").parts["gravity"] > \
        estimate_memory(10_000, 3, eta=1.2, gravity="brute").parts["gravity"]
    assert estimate_memory(10_000, 3, eta=1.2, search="brute").total > 10_000 * 2048 * 16
    assert estimate_memory(10_000, 3, eta=1.2, snapshots=10).parts["snapshots"] == \
        pytest.approx(1.2 * 10 * 8 * 10_000 * 9)            # x, v, rho, p, e; the allocator's slack
    assert "history" not in base.parts
    # the expected neighbour counts: 2 s eta (1-D), 4/3 pi (s eta)^3 (3-D)
    assert resources.expected_neighbours(1, 2.0) == 8.0
    assert resources.expected_neighbours(3, 1.2) == pytest.approx(57.9, abs=0.05)
    assert format_bytes(10.7 * 2**30) == "10.7 GiB" and format_bytes(512) == "512 B"


# --- did you mean, and the units the user typed ------------------------------------------------
@pytest.mark.parametrize("name, suggestion", [
    ("sod-lb", "sod-lab"), ("sodlab", "sod-lab"), ("Planet-Relax", "planet-relax"),
    ("planet-colision", "planet-collision"), ("sod-lab-invicid", "sod-lab-inviscid"),
])
def test_unknown_scene_gets_did_you_mean(name, suggestion):
    with pytest.raises(SceneError, match=rf"^unknown scene {name!r}; known scenes: .*; "
                                         rf"did you mean {suggestion!r}\?$"):
        make_scene(name)


def test_unrelated_scene_name_gets_no_suggestion():
    with pytest.raises(SceneError) as info:
        make_scene("xyzzy")
    assert "did you mean" not in str(info.value)


@pytest.mark.parametrize("scene, key, suggestion", [
    ("sod-lab", "n_lfet", "n_left"), ("sod-lab", "alpah", "alpha"), ("sod-lab", "N_LEFT", "n_left"),
    ("planet-relax", "tua", "tau"), ("planet-collision", "impact_paramter", "impact_parameter"),
])
def test_unknown_parameter_gets_did_you_mean(scene, key, suggestion):
    for call in (lambda: make_scene(scene, {key: "1"}), lambda: make_scene(scene, **{key: 1})):
        with pytest.raises(SceneError, match=rf"^scene {scene!r} has no parameter {key!r}; known parameters: "
                                             rf".*; did you mean {suggestion!r}\?$"):
            call()


@pytest.mark.parametrize("scene, setting, message", [
    ("planet-relax", {"tau": "-0.5"}, "tau must be positive and finite, got -0.5 t_dyn"),
    ("planet-relax", {"t_end": "-1"}, "t_end must be positive and finite, got -1.0 t_dyn"),
    ("planet-relax", {"stop_after": "-2"}, "stop_after must be a number >= 0, got -2.0 t_dyn"),
    ("planet-evolve", {"t_end": "0"}, "t_end must be positive and finite, got 0.0 t_dyn"),
    ("planet-collision", {"t_end": "-3"}, "t_end must be positive and finite, got -3.0 t_contact"),
    ("planet-collision", {"v_rel_over_escape": "-2"},
     "v_rel must be >= 0, got v_rel_over_escape = -2.0 v_esc"),
    ("planet-collision", {"separation": "0"}, "separation must be positive and finite, got 0.0 (R1+R2)"),
    ("planet-collision", {"impact_parameter": "-1"},
     "impact_parameter must be a number >= 0, got -1.0 (R1+R2)"),
])
def test_times_and_speeds_echoed_in_the_units_typed(scene, setting, message):
    with pytest.raises(SceneError) as info:
        make_scene(scene, setting)
    msg = str(info.value)
    assert msg == message
    assert not re.search(r"\d{3,}\.\d", msg)      # no -720.67 s, no -64649.1 m/s


def test_tau_in_dynamical_times_not_seconds():
    with pytest.raises(SceneError) as info:
        make_scene("planet-relax", tau=-0.5)
    assert "-0.5 t_dyn" in str(info.value) and "720" not in str(info.value)
    scene = make_scene("planet-relax", tau=0.25)         # a good tau still becomes seconds
    damping = [e for e in scene.effects if e.name == "damping"][0]
    assert damping.tau == pytest.approx(0.25 * scene.meta["t_dyn"])
    assert "tau = 0.25 t_dyn" in scene.description

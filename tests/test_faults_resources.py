"""Issue 15, items 5 and 8 (scene side): resources checked up front, "did you mean", user units.

A scene or planet whose estimated memory exceeds the available memory is refused at once
(:class:`sphcourse.solver.resources.MemoryGuardError`, with both numbers) before anything
is allocated; ``force=True`` lets it through. Unknown scene and parameter names get the
closest known name; times are echoed in the units they were given in. The last tests
measure the estimate against the real peak memory of a run in a subprocess.
"""
from __future__ import annotations

import json
import os
import re
import resource
import subprocess
import sys
import tracemalloc
from pathlib import Path

import numba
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


# --- how good the estimate is: measured in a subprocess ----------------------------------------
MEASURE = r"""
import gc, json, resource, sys
from sphcourse.scenes import make_scene
from sphcourse.scenes.initial_conditions import make_planet
from sphcourse.solver import resources
from sphcourse.solver.engine import run

def rss():
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * resource.getpagesize()

def maxrss():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024

estimates = []
plain = resources.estimate_memory
def recording(*args, **kwargs):          # the estimates the library's own checks make
    est = plain(*args, **kwargs)
    estimates.append(est.total)
    return est
resources.estimate_memory = recording

class Enough(Exception):
    pass

def steps(k):
    def progress(step, t):
        if step >= k:
            raise Enough
    return progress

def run_some(scene, k):
    try:
        run(scene, progress=steps(k))
    except Enough:
        pass

case, n = sys.argv[1], int(sys.argv[2])
if case == "sod-lab":
    # the Table 1 tube at n_left = n, stable at that resolution: an adaptive step, 20 steps
    run_some(make_scene("sod-lab", n_left=4000, cfl=0.3, t_end=0.2), 2)  # compile, start the threads
    gc.collect(); estimates.clear(); base, peak0 = rss(), maxrss()
    run_some(make_scene("sod-lab", n_left=n, cfl=0.3, t_end=0.2), 20)
elif case.startswith("planet"):
    gravity = case.split("-")[1]
    run_some(make_scene("planet-relax", n=2500, gravity=gravity), 2)
    gc.collect(); estimates.clear(); base, peak0 = rss(), maxrss()
    run_some(make_scene("planet-relax", n=n, gravity=gravity), 5)
else:
    make_planet(2500)
    gc.collect(); estimates.clear(); base, peak0 = rss(), maxrss()
    make_planet(n)
print(json.dumps({"base": base, "peak_before": peak0, "peak": maxrss(), "estimate": max(estimates)}))
"""


def measure(case, n):
    """(estimate, measured peak increase, warm-up peak above the base) of ``case`` in a fresh interpreter."""
    res = subprocess.run([sys.executable, "-c", MEASURE, case, str(n)], capture_output=True,
                         text=True, cwd=ROOT, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    m = json.loads(res.stdout.strip().splitlines()[-1])
    return m["estimate"], m["peak"] - m["base"], m["peak_before"] - m["base"]


@pytest.mark.skipif(numba.config.DISABLE_JIT, reason="measures the compiled run's memory "
                    "(with NUMBA_DISABLE_JIT=1 the run is slow and allocates differently)")
@pytest.mark.skipif(not os.path.exists("/proc/self/statm"), reason="needs Linux's /proc/self/statm")
@pytest.mark.parametrize("case, n", [("sod-lab", 100_000), ("planet-brute", 5000)])
def test_estimate_against_measured_peak(case, n):
    """The scene's own estimate is within a factor 0.8-3 of the measured peak memory increase.

    Measured in a fresh interpreter: the resident memory after imports, compilation and a
    small warm-up run of the same scene (``/proc/self/statm``), subtracted from the peak
    (``ru_maxrss``) after the real run (``sod-lab`` with ``cfl = 0.3``: 20 steps; the
    planet: 5 steps of ``planet-relax``). The docstring of :mod:`sphcourse.solver.resources` gives the ratios.
    """
    ratios = []
    for _ in range(3):        # a measurement disturbed by the machine (another process compiling
        estimate, measured, warm = measure(case, n)       # into numba's cache) is measured again
        ratios.append(estimate / measured)
        print(f"{case} n={n}: estimate {format_bytes(estimate)}, measured {format_bytes(measured)}, "
              f"ratio {ratios[-1]:.2f} (warm-up peak above the base: {format_bytes(warm)})")
        if 0.8 <= ratios[-1] <= 3.0:
            break
    assert 0.8 <= ratios[-1] <= 3.0, f"estimate / measured = {ratios} in three fresh interpreters"

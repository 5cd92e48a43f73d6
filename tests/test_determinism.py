"""Issue 7 item 4: the same scene gives the same numbers — run to run, and for any thread count.

Every pair loop gathers per particle in a fixed neighbour order and the direct-sum
gravity sums over j in index order (see ``sphcourse/_jit.py``), so a rerun is
bit-identical, and so — it turns out — is a run with 1 or 2 numba threads; the
thread-count check below allows 1e-12 relative.
"""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sphcourse.scenes import make_scene
from sphcourse.solver.engine import run

ROOT = Path(__file__).resolve().parent.parent


def assert_runs_identical(a, b):
    assert a.steps == b.steps and a.t == b.t
    np.testing.assert_array_equal(a.dts, b.dts)
    assert set(a.state) == set(b.state)
    for key in a.state:
        np.testing.assert_array_equal(a.state[key], b.state[key], err_msg=key)
    for key in a.history:
        np.testing.assert_array_equal(a.history[key], b.history[key], err_msg=key)


def test_sod_lab_adaptive_variable_h_twice_bit_identical():
    """sod-lab with adaptive steps and variable h (the fixed-step case is in test_engine):
    same steps, same state, same history, bit for bit."""
    kw = dict(eta=1.3, cfl=0.3, t_end=0.2, variable_h=True)
    assert_runs_identical(run(make_scene("sod-lab", **kw)), run(make_scene("sod-lab", **kw)))


@pytest.mark.parametrize("gravity", ["brute", "tree"])
def test_small_planet_with_gravity_twice_bit_identical(gravity):
    from sphcourse.scenes import planet_scene
    from sphcourse.scenes.initial_conditions import make_planet

    planet = make_planet(150, method="lattice")
    runs = [run(planet_scene(planet, "det", "determinism", t_end=0.5, gravity=gravity))
            for _ in range(2)]
    assert runs[0].steps > 5
    assert_runs_identical(*runs)


SCRIPT = r"""
import json, sys
import numba
import numpy as np
sys.path.insert(0, "tests")
from threadcheck import count_threads
from sphcourse.solver._jit import PARALLEL_MIN_N
from sphcourse.solver.engine import run
from sphcourse.scenes.initial_conditions import make_planet
from sphcourse.scenes import planet_scene

gravity, out = sys.argv[1], sys.argv[2]
planet = make_planet(2000, method="lattice")
assert planet.n >= PARALLEL_MIN_N
res = run(planet_scene(planet, "threads", "thread count", t_end=0.3, gravity=gravity))
np.savez(out, **{k: v for k, v in res.state.items()}, E=res.history["E_total"], dts=res.dts)
used = count_threads()           # the threads a prange really ran on (tests/threadcheck.py)
print(json.dumps({"threads": numba.get_num_threads(), "used": used, "n": planet.n, "steps": res.steps}))
"""


def run_with_threads(threads, gravity, path):
    env = {**os.environ, "NUMBA_NUM_THREADS": str(threads)}
    res = subprocess.run([sys.executable, "-c", SCRIPT, gravity, str(path)], capture_output=True,
                         text=True, cwd=ROOT, env=env, timeout=600)
    assert res.returncode == 0, res.stderr
    info = json.loads(res.stdout.strip().splitlines()[-1])
    assert info["threads"] == threads and info["n"] >= 2000
    assert info["used"] == threads, f"asked for {threads} threads, a prange ran on {info['used']}"
    return dict(np.load(path)), info


@pytest.mark.parametrize("gravity", ["brute", "tree"])
def test_one_and_two_threads_agree(tmp_path, gravity, two_threads):
    """A 2000-particle planet (parallel kernels from N = 2000) with SPH and self-gravity:
    1 and 2 numba threads agree to 1e-12 relative (measured: bit-identical)."""
    one, info1 = run_with_threads(1, gravity, tmp_path / "one.npz")
    two, info2 = run_with_threads(2, gravity, tmp_path / "two.npz")
    assert info1["steps"] == info2["steps"] > 3
    assert set(one) == set(two)
    for key in one:
        scale = np.max(np.abs(one[key])) or 1.0
        np.testing.assert_allclose(two[key], one[key], rtol=1e-12, atol=1e-12 * scale, err_msg=key)

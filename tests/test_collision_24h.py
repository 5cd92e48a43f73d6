"""The 24-h collision scene (the manual's Fig. 8): a short smoke run, its conservation, its outcome.

The full 24 h take minutes (``python -m benchmarks.outcome_study --book``); here the
same scene runs for half an hour of simulated time (about 100 steps, 4 s).
"""
import json
import subprocess
import sys

import numpy as np
import pytest

from sphcourse.constants import DAY
from sphcourse.io.planet_file import read_planet
from sphcourse.scenes import SCENES, data_file, make_scene
from sphcourse.scenes.planets import JUPITER_SPIN_PERIOD, SURFACE_DENSITY_FRACTION
from sphcourse.solver.engine import SceneError, run


@pytest.fixture(scope="module")
def short_run():
    scene = make_scene("collision-24h", hours=0.5, snapshot_every=20)
    return scene, run(scene)


def test_the_scene_is_the_manuals_fig8_set_up():
    scene = make_scene("collision-24h")
    assert "collision-24h" in SCENES
    assert scene.time.t_end == 24 * 3600.0 and scene.time.cfl == 0.3
    effects = {e.name: e for e in scene.effects}
    assert effects["self_gravity"].method == "tree"
    assert scene.meta["impact_parameter"] == 0.5 and scene.meta["v_rel"] == pytest.approx(scene.meta["v_esc"])
    assert scene.meta["target_spin"] == scene.meta["impactor_spin"] == JUPITER_SPIN_PERIOD == 0.41 * DAY
    planet = read_planet(data_file("relaxed/Planet1035.dat"))
    assert SURFACE_DENSITY_FRACTION == 0.01
    assert scene.meta["rho_surface"] == pytest.approx(0.01 * planet.rho.max(), rel=1e-15)
    assert scene.outputs.every == 100 and set(scene.outputs.fields) >= {"x", "v", "h", "rho"}


@pytest.mark.parametrize("bad, match", [({"hours": -1.0}, "hours must be positive"),
                                        ({"snapshot_every": 0}, "snapshot_every"),
                                        ({"hours": "24"}, "hours must be a number")])
def test_bad_settings_are_refused(bad, match):
    with pytest.raises(SceneError, match=match):
        make_scene("collision-24h", **bad)


def test_unknown_setting_is_refused():
    with pytest.raises(SceneError, match="hour"):
        make_scene("collision-24h", hour=24)


def test_short_run_conserves_momentum_and_angular_momentum(short_run):
    scene, res = short_run
    h = res.history
    M, v = float(res.state["m"].sum()), scene.meta["v_rel"]
    p, L = np.asarray(h["momentum"]), np.asarray(h["angular_momentum"])
    assert res.t == pytest.approx(1800.0) and res.stopped_by is None
    # measured: 4.1e-5 of one planet's momentum M v / 2 (tree forces are not pairwise antisymmetric)
    assert np.max(np.linalg.norm(p - p[0], axis=1)) < 2e-4 * 0.5 * M * v
    # measured: L_z to 4.0e-4 of its initial value, L_x and L_y to 1.7e-4 of it
    assert np.max(np.abs(L[:, 2] - L[0, 2])) < 2e-3 * abs(L[0, 2])
    assert np.max(np.abs(L[:, :2] - L[0, :2])) < 1e-3 * abs(L[0, 2])
    # measured: -2.0e-3
    assert abs(res.energy_drift()) < 1e-2


def test_short_run_keeps_snapshots_for_the_outcome(short_run):
    from sphcourse.course.outcome import outcome_history

    scene, res = short_run
    assert len(res.snapshots) >= 5
    hist = outcome_history(res.snapshots, m=res.state["m"], rho_surface=scene.meta["rho_surface"])
    f = hist["bound_mass_fraction"] + (hist["escaping_mass_fraction"])
    assert np.allclose(f, 1.0, rtol=0, atol=1e-12)
    # before contact the largest body is one planet (half the mass), after it the merged pair
    assert hist["bound_mass_fraction"][0] == pytest.approx(0.5, abs=1e-12)
    assert hist["bound_mass_fraction"][-1] > 0.9


def test_command_line_run_reports_the_outcome(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "sphcourse", "run", "collision-24h", "--set", "hours=0.25",
                           "--set", "snapshot_every=25", "--output", str(out), "--no-progress"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "outcome at t = 0.25 h: bound" in proc.stdout and "(summary.json: outcome)" in proc.stdout
    summary = json.loads((out / "summary.json").read_text())
    o = summary["outcome"]
    assert o["t"] == pytest.approx(900.0) and summary["analysis_errors"] == {}
    assert o["bound_mass_fraction"] + o["escaping_mass_fraction"] == pytest.approx(1.0, abs=1e-12)
    assert o["n_remnant"] + o["n_disk"] + o["n_escaping"] == 2070
    hist = summary["outcome_history"]
    assert hist["t"][-1] == pytest.approx(900.0) and len(hist["t"]) == len(hist["disk_mass_fraction"]) >= 3
    assert (out / "snapshots.npz").exists()

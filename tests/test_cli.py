"""`python -m sphcourse run/list`: outputs, summaries and clean failures."""
import json
import subprocess
import sys

import numpy as np
import pytest


def cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "sphcourse", *args], capture_output=True,
                          text=True, cwd=cwd)


def test_list_names_every_scene_with_a_description():
    from sphcourse.scenes import SCENES

    res = cli("list")
    assert res.returncode == 0
    lines = res.stdout.strip().splitlines()
    assert [ln.split()[0] for ln in lines] == list(SCENES)
    assert all(len(ln.split(None, 1)[1]) > 20 for ln in lines)


def test_run_sod_lab_writes_results(tmp_path):
    out = tmp_path / "out"
    res = cli("run", "sod-lab", "--output", str(out), "--plot")
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in out.iterdir()) == ["final.npz", "history.csv", "profiles.png",
                                                    "summary.json"]
    hist = np.genfromtxt(out / "history.csv", delimiter=",", names=True)
    assert len(hist) == 41 and hist["t"][-1] == pytest.approx(0.2)
    assert set(hist.dtype.names) == {"t", "E_kinetic", "E_internal", "E_potential", "E_total", "mass", "p_x"}
    assert abs(hist["E_total"][-1] / hist["E_total"][0] - 1) < 1e-3
    data = np.load(out / "final.npz")
    for key in ("x", "v", "m", "rho", "p", "e", "h", "t"):
        assert key in data
    assert data["x"].shape == (400, 1) and float(data["t"]) == pytest.approx(0.2)
    s = json.loads((out / "summary.json").read_text())
    assert s["scene"]["name"] == "sod-lab" and s["steps"] == 40
    assert [e["name"] for e in s["scene"]["effects"]] == [
        "density_summation", "ideal_gas", "pressure_force", "monaghan_viscosity"]
    assert s["scene"]["effects"][3]["params"] == {"alpha": 1.0, "beta": 1.0, "eps": 0.1, "balsara": False}
    assert set(s["wall_time_per_part_s"]) >= {"density_summation", "pressure_force+monaghan_viscosity",
                                              "neighbour_search"}
    assert s["fused_pair_loops"] == ["pressure_force+monaghan_viscosity"]
    assert s["l1_errors"]["rho"] <= 0.02
    assert abs(s["diagnostics"]["energy_drift_relative"]) < 1e-3
    assert (out / "profiles.png").stat().st_size > 20000


def test_run_without_plot_writes_the_data_alone(tmp_path):
    out = tmp_path / "out"
    res = cli("run", "sod-lab", "--set", "n_steps=2", "--output", str(out))
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in out.iterdir()) == ["final.npz", "history.csv", "summary.json"]
    assert "profiles.png" not in res.stdout


def test_set_overrides_parameters(tmp_path):
    res = cli("run", "sod-lab", "--set", "n_steps=4", "--set", "integrator=euler",
              "--output", str(tmp_path / "o"))
    assert res.returncode == 0, res.stderr
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["steps"] == 4 and s["scene"]["integrator"] == "euler"


@pytest.mark.parametrize("args, message", [
    (["run", "sodd"], "unknown scene 'sodd'; known scenes: collision, collision-24h, planet-collision, "
                      "planet-evolve, planet-relax, sod, sod-lab, sod-lab-inviscid"),
    (["run", "sod-lab", "--set", "alpah=2"],
     "scene 'sod-lab' has no parameter 'alpah'; known parameters: n_left"),
    (["run", "sod-lab", "--set", "alpha=fast"], "parameter 'alpha' expects a number, got 'fast'"),
    (["run", "sod-lab", "--set", "n_steps=2.5"], "parameter 'n_steps' expects an integer"),
    (["run", "sod-lab", "--set", "alpha"], "--set expects name=value"),
    (["run", "sod-lab", "--set", "kernel=cubik"], "unknown kernel 'cubik'"),
    (["run", "sod-lab", "--set", "dt=-1"], "dt must be positive"),
])
def test_bad_commands_exit_2_and_write_nothing(tmp_path, args, message):
    out = tmp_path / "out"
    res = cli(*args, "--output", str(out))
    assert res.returncode == 2
    assert message in res.stderr
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_existing_output_not_overwritten_without_flag(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("earlier run")
    res = cli("run", "sod-lab", "--set", "n_steps=1", "--output", str(out))
    assert res.returncode == 2 and "--overwrite" in res.stderr
    assert (out / "notes.txt").read_text() == "earlier run"
    res = cli("run", "sod-lab", "--set", "n_steps=1", "--output", str(out), "--overwrite")
    assert res.returncode == 2 and "notes.txt" in res.stderr and "they are kept" in res.stderr
    assert (out / "notes.txt").read_text() == "earlier run"          # --overwrite never deletes it
    (out / "notes.txt").unlink()
    assert cli("run", "sod-lab", "--set", "n_steps=1", "--output", str(out)).returncode == 0
    res = cli("run", "sod-lab", "--set", "n_steps=2", "--output", str(out), "--overwrite")
    assert res.returncode == 0 and json.loads((out / "summary.json").read_text())["steps"] == 2


def test_run_planet_relax_writes_the_settled_planet(tmp_path):
    from sphcourse.io.planet_file import read_planet

    out = tmp_path / "relax"
    res = cli("run", "planet-relax", "--set", "stop_after=0.5", "--output", str(out))
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in out.iterdir()) == ["Planet1035.dat", "final.npz", "history.csv",
                                                    "summary.json"]          # no figure without --plot
    s = json.loads((out / "summary.json").read_text())
    assert s["stopped_by"].startswith("E_kin / |E_pot|")
    assert [e["name"] for e in s["scene"]["effects"]][-2:] == ["self_gravity", "damping"]
    assert read_planet(out / "Planet1035.dat").n == 1035


def _final(out):
    with np.load(out / "final.npz") as z:
        return {k: z[k].copy() for k in z.files}


def test_killed_run_resumes_to_the_uninterrupted_result(tmp_path):
    """A run killed (SIGKILL) after a checkpoint, resumed with --resume, ends bit for bit
    as a run that was never interrupted."""
    import time

    args = ["run", "sod-lab", "--set", "dt=0.0001", "--set", "n_steps=3000"]
    ref = tmp_path / "ref"
    assert cli(*args, "--output", str(ref)).returncode == 0
    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "sphcourse", *args, "--output", str(out),
                             "--checkpoint-every", "200"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    first = out / "checkpoints" / "checkpoint_0000200.npz"
    deadline = time.monotonic() + 300
    while not first.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    proc.kill()
    proc.wait()
    if (out / "summary.json").exists():
        pytest.fail("the run finished before it could be killed; make it longer")
    json.loads((out / "run.json").read_text())
    res = cli("run", "--resume", str(out))
    assert res.returncode == 0, res.stderr
    assert "resuming sod-lab from checkpoint_" in res.stderr
    a, b = _final(ref), _final(out)
    assert sorted(a) == sorted(b)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    s = json.loads((out / "summary.json").read_text())
    assert s["steps"] == 3000 and s["resumed_from"].startswith("checkpoint_")
    res = cli("run", "--resume", str(out))
    assert res.returncode == 2 and "has already finished" in res.stderr


def test_resume_refuses_a_folder_without_a_run(tmp_path):
    res = cli("run", "--resume", str(tmp_path))
    assert res.returncode == 2 and "holds no resumable run (no run.json" in res.stderr
    res = cli("run", "sod-lab", "--resume", str(tmp_path))
    assert res.returncode == 2 and "give no scene, --set, --output" in res.stderr


def test_unstable_run_writes_its_last_good_state(tmp_path):
    """dt = 0.05 is 7.3x the Courant limit of the Table 1 tube (below the 10x refused before the
    first step): the energy bound stops the run at its first step, exit code 1, with the cause,
    and the state before that step on disk."""
    out = tmp_path / "bad"
    res = cli("run", "sod-lab", "--set", "dt=0.05", "--output", str(out))
    assert res.returncode == 1
    assert "simulation unstable at step 1" in res.stderr
    assert "x the CFL limit" in res.stderr and "last_good.npz" in res.stderr
    info = json.loads((out / "unstable.json").read_text())
    assert info["step"] == 1 and info["quantity"] == "E_total" and "max_energy_step" in info["problem"]
    assert "CFL limit" in info["cause"] and info["n_bad_particles"] >= 1
    with np.load(out / "last_good.npz") as z:
        assert int(z["step"]) == 0
        assert np.all(np.isfinite(z["x"])) and np.all(z["rho"] > 0) and z["x"].shape == (400, 1)
    assert not (out / "summary.json").exists()


def test_progress_bar_shows_an_eta(tmp_path):
    res = cli("run", "sod-lab", "--set", "n_steps=40", "--output", str(tmp_path / "o"), "--progress")
    assert res.returncode == 0, res.stderr
    assert "40/40" in res.stderr and "<" in res.stderr      # tqdm's [elapsed<remaining]
    res = cli("run", "sod-lab", "--set", "cfl=0.3", "--set", "eta=1.3", "--set", "t_end=0.05",
              "--output", str(tmp_path / "p"), "--progress")
    assert res.returncode == 0, res.stderr
    assert "t = 0.05/0.05 s" in res.stderr


def test_planet_relax_with_n_generates_the_planet(tmp_path):
    """--set n=300 relaxes a freshly generated polytrope (SEA rounds to whole shells)."""
    out = tmp_path / "r"
    res = cli("run", "planet-relax", "--set", "n=300", "--set", "stop_after=0.2", "--output", str(out))
    assert res.returncode == 0, res.stderr
    planets = sorted(p.name for p in out.glob("Planet*.dat"))
    assert len(planets) == 1 and 250 <= int(planets[0][6:-4]) <= 450     # measured: 418
    s = json.loads((out / "summary.json").read_text())
    assert "generated" in s["scene"]["description"]
    res = cli("run", "planet-relax", "--set", "n=-5", "--output", str(tmp_path / "bad"))
    assert res.returncode == 2 and "n must be a non-negative integer" in res.stderr


def test_old_snapshot_every_flag_still_sets_checkpoints_and_says_it_is_deprecated(tmp_path):
    """``--snapshot-every`` (the old, misleading name) works as ``--checkpoint-every`` with a warning."""
    out = tmp_path / "old"
    res = cli("run", "sod-lab", "--set", "n_steps=4", "--output", str(out), "--snapshot-every", "2")
    assert res.returncode == 0, res.stderr
    assert "--snapshot-every is deprecated" in res.stderr and "--checkpoint-every" in res.stderr
    assert json.loads((out / "run.json").read_text())["checkpoint_every"] == 2
    assert sorted(p.name for p in (out / "checkpoints").glob("checkpoint_*.npz"))
    res = cli("run", "sod-lab", "--output", str(tmp_path / "both"), "--snapshot-every", "2",
              "--checkpoint-every", "3")
    assert res.returncode == 2 and "disagree" in res.stderr


def test_figures_project1_quick_is_refused_and_writes_nothing(tmp_path):
    """--quick shortens Project 2's runs only: for project1 it is refused (exit 2), not ignored."""
    out = tmp_path / "figures"
    res = cli("figures", "project1", str(out), "--quick")
    assert res.returncode == 2, res.stderr
    assert res.stderr.startswith("error: --quick shortens Project 2's runs only")
    assert "leave out --quick" in res.stderr and "Traceback" not in res.stderr
    assert not out.exists() and list(tmp_path.iterdir()) == []

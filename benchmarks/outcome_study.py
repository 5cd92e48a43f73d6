"""What the 24-h collision outcome's accuracy costs: ``python -m benchmarks.outcome_study``.

The manual's Fig. 8 collision (the ``collision-24h`` scene: two planets spinning with
Jupiter's period, b = 0.5, at the mutual escape speed, Barnes–Hut gravity, to 24 h)
at several particle numbers, and the book's two 24-h runs:

* ``n<N>`` (``--n``, default 500, 1000, 2000, 4000, 8000 per planet): a Jupiter-like
  polytrope of about N particles (SEA shells), relaxed by the ``planet-relax`` scene
  (tree gravity), two copies of it collided;
* ``equal`` and ``unequal`` (``--book``): the shipped relaxed 1035-particle planet
  colliding with a copy of itself, and with a relaxed half-mass impactor of about 518
  particles (as heavy each as the target's). Their final states are written to
  ``benchmarks/outcome_states/<name>.npz`` (positions, velocities, masses, h, density,
  internal energy: what chapter 11 draws the 24-h view from; ``--out`` sets the folder).

For every run: the wall time of each stage, steps, energy drift, momentum and angular
momentum changes, the outcome measures at 24 h (:func:`sphcourse.course.outcome.outcome_measures`
with the scene's density floor) and against time (every kept snapshot). Results go to
``benchmarks/outcome_study.json`` after each run (so an interrupted study keeps what it
finished) and a table to ``outcome_study.md``. Each stage writes checkpoints into
``--work`` (default ``benchmarks/_outcome_work``, not in git): run the command again and
an interrupted study continues where it stopped; a finished run is not run again
(``--redo NAME`` runs it again). Before the first step the command checks that the
work folder's disk has room and that each run fits in memory.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import shutil
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from sphcourse import __version__
from sphcourse.constants import JUPITER_MASS
from sphcourse.course.outcome import outcome_history, outcome_measures
from sphcourse.io.planet_file import Planet, read_planet, write_planet
from sphcourse.scenes import data_file, make_scene
from sphcourse.scenes.initial_conditions import make_planet
from sphcourse.solver.engine import Checkpoints, latest_checkpoint, run

HERE = Path(__file__).resolve().parent
#: the columns of each run's outcome history
HISTORY_KEYS = ("bound_mass_fraction", "disk_mass_fraction", "escaping_mass_fraction", "n_disk",
                "remnant_radius", "remnant_spin_period", "remnant_oblateness", "disk_angular_momentum_z")
DEFAULT_N = (500, 1000, 2000, 4000, 8000)
#: about this many snapshots in each run (the step count grows like N^(1/3))
SNAPSHOTS_PER_RUN = 24
#: disk space the study needs at most in its work folder (checkpoints of the largest run)
NEED_BYTES = 2 * 1024**3


def _git(*cmd) -> str | None:
    try:
        out = subprocess.run(["git", "-C", str(HERE), *cmd], capture_output=True, text=True, check=True,
                             timeout=10)
        return out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None


def _snapshot_every(n: int) -> int:
    """Steps between snapshots, for about SNAPSHOTS_PER_RUN (2 x 1035 particles: 2222 steps in 24 h)."""
    return max(10, int(round(2222 / SNAPSHOTS_PER_RUN * (n / 1035) ** (1 / 3))))


def _bar(scene, name):
    from tqdm import tqdm

    bar = tqdm(total=scene.time.t_end, desc=name, unit="s", file=sys.stderr, mininterval=2.0,
               bar_format="{desc}: {percentage:3.0f}% | t = {n:.4g} / {total:.4g} s [{elapsed}<{remaining}]")
    return bar


def _stage(name, scene, folder, every):
    """Run ``scene`` with checkpoints in ``folder`` (resumed from the last); its record and result."""
    folder.mkdir(parents=True, exist_ok=True)
    spent_file = folder / "wall_so_far.json"
    spent = json.loads(spent_file.read_text())["s"] if spent_file.exists() else 0.0
    resume = latest_checkpoint(folder)
    t0, cpu0, load0 = time.perf_counter(), time.process_time(), os.getloadavg()[0]
    bar = _bar(scene, name)

    def progress(step, t):
        bar.update(t - bar.n)
        if step % every == 0:
            spent_file.write_text(json.dumps({"s": spent + time.perf_counter() - t0}))

    try:
        res = run(scene, progress=progress, checkpoints=Checkpoints(folder, every), resume=resume)
    finally:
        bar.close()
    hist = res.history
    L = np.asarray(hist["angular_momentum"])
    p = np.asarray(hist["momentum"])
    info = {"steps": res.steps, "t_end": res.t, "wall_time_s": spent + time.perf_counter() - t0,
            # the CPU time of this part (all threads) and the machine's load when it began and ended:
            # a wall time measured while other work ran is longer than the machine alone would take
            "cpu_time_s_this_part": time.process_time() - cpu0,
            "load_average_1min": [load0, os.getloadavg()[0]],
            "resumed": resume is not None, "stopped_by": res.stopped_by, "energy_drift": res.energy_drift(),
            "dt_limited_by": res.dt_limited_by,
            "momentum_change": float(np.max(np.linalg.norm(p - p[0], axis=1))),
            "angular_momentum_change_z": float(np.max(np.abs(L[:, 2] - L[0, 2]))),
            "angular_momentum_z0": float(L[0, 2])}
    return info, res


def _relaxed(folder, every, n=None, mass=1.0):
    """A relaxed planet of about ``n`` particles and ``mass`` M_J, made and relaxed in ``folder`` (cached)."""
    rfile = folder / "relaxed.dat"
    info_file = folder / "relax.json"
    if rfile.exists() and info_file.exists():
        return rfile, json.loads(info_file.read_text())
    t0 = time.perf_counter()
    pfile = folder / "initial.dat"
    if not pfile.exists():
        folder.mkdir(parents=True, exist_ok=True)
        write_planet(make_planet(int(n), M=mass * JUPITER_MASS), pfile)
    made = time.perf_counter() - t0
    info, res = _stage(f"relax {folder.name}", make_scene("planet-relax", file=str(pfile), gravity="tree"),
                       folder / "relax", every)
    st = res.state
    write_planet(Planet(x=st["x"], v=st["v"], m=st["m"], rho=st["rho"], p=st["p"]), rfile)
    info.update(make_planet_s=made, particles=int(st["m"].size))
    info_file.write_text(json.dumps(info, indent=2, default=float))
    return rfile, info


def _outcome(res, floor):
    """The outcome at the end and against time (the history's columns: HISTORY_KEYS and t)."""
    st = res.state
    final = outcome_measures(st["x"], st["v"], st["m"], st["h"], rho=st["rho"], rho_surface=floor)
    hist = outcome_history(res.snapshots, m=st["m"], rho_surface=floor)
    clean = {k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in final.items()}
    return clean, {k: [float(x) if np.isfinite(x) else None for x in hist[k]] for k in ("t", *HISTORY_KEYS)}


def _collide(name, scene, work, every, relax=None):
    """The 24-h collision of ``scene`` in work/name: its record (stages, outcome), and its result."""
    info, res = _stage(name, scene, work / name / "collision", every)
    final, hist = _outcome(res, scene.meta["rho_surface"])
    total = float(res.state["m"].sum())
    record = {"particles": int(res.state["m"].size), "n_target": scene.meta["n_target"],
              "n_impactor": scene.meta["n_impactor"],
              "mass_ratio": scene.meta["M_impactor"] / scene.meta["M_target"],
              "description": scene.description, "rho_surface": scene.meta["rho_surface"], "relax": relax,
              "collision": info, "wall_time_total_s": info["wall_time_s"] + sum(
                  r["wall_time_s"] + r.get("make_planet_s", 0.0) for r in (relax or {}).values()),
              "outcome": final, "outcome_history": hist,
              "momentum_change_over_Mv": info["momentum_change"] / (0.5 * total * scene.meta["v_rel"])}
    return record, res


def _run_one(name, args, work):
    """One run of the study by name: ``n<N>``, ``equal`` or ``unequal``."""
    snap, hours = _snapshot_every, args.hours
    if name.startswith("n"):
        n = int(name[1:])
        rfile, relax = _relaxed(work / name, args.every, n=n)
        scene = make_scene("collision-24h", file=str(rfile), snapshot_every=snap(n), hours=hours)
        return _collide(name, scene, work, args.every, relax={"target": relax})[0], None
    if name == "equal":
        scene = make_scene("collision-24h", snapshot_every=snap(1035), hours=hours)
        return _collide(name, scene, work, args.every)
    target = read_planet(data_file("relaxed/Planet1035.dat"))
    ratio = 0.5
    rfile, relax = _relaxed(work / "impactor", args.every, n=int(round(ratio * target.n)),
                            mass=ratio * float(target.m.sum()) / JUPITER_MASS)
    scene = make_scene("collision-24h", impactor=str(rfile), snapshot_every=snap(1035), hours=hours)
    return _collide(name, scene, work, args.every, relax={"impactor": relax})


def _save_state(out, name, res):
    (out / "outcome_states").mkdir(exist_ok=True)
    st = res.state
    np.savez_compressed(out / "outcome_states" / f"{name}.npz", t=res.t,
                        **{k: st[k] for k in ("x", "v", "m", "h", "rho", "e")})


def _table(result) -> str:
    rows = ["| run | particles | steps | wall time | bound | disk | escaping | remnant spin | energy drift |",
            "|---|---|---|---|---|---|---|---|---|"]
    for name, r in result["runs"].items():
        o, c = r["outcome"], r["collision"]
        spin = "none" if o["remnant_spin_period"] is None else f"{o['remnant_spin_period'] / 3600:.2f} h"
        rows.append(f"| {name} | {r['particles']} | {c['steps']} | {r['wall_time_total_s'] / 60:.1f} min | "
                    f"{o['bound_mass_fraction']:.4f} | {o['disk_mass_fraction']:.4f} | "
                    f"{o['escaping_mass_fraction']:.4f} | {spin} | {c['energy_drift']:.2e} |")
    return "\n".join(rows)


def _preflight(work, names):
    work.mkdir(parents=True, exist_ok=True)
    free = shutil.disk_usage(work).free
    if free < NEED_BYTES:
        raise SystemExit(f"outcome_study: {work} has {free / 1e9:.1f} GB free, the study's checkpoints "
                         f"need up to {NEED_BYTES / 1e9:.1f} GB")
    from sphcourse.scenes.initial_conditions import PLANET_CANDIDATES
    from sphcourse.solver.resources import check_memory

    for name in names:
        if name.startswith("n"):
            check_memory(f"outcome study run {name}", 2 * int(name[1:]) + 200, 3, eta=1.2, solve_h=True,
                         candidates=PLANET_CANDIDATES, gravity="tree")


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m benchmarks.outcome_study",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=str, default=",".join(map(str, DEFAULT_N)),
                    help="particles per planet, comma-separated (rounded to SEA shells); '' for none")
    ap.add_argument("--book", action="store_true", help="also the book's equal and unequal 24-h runs")
    ap.add_argument("--work", type=Path, default=HERE / "_outcome_work")
    ap.add_argument("--every", type=int, default=200, help="checkpoint interval (steps)")
    ap.add_argument("--redo", action="append", default=[], help="run NAME again (repeatable)")
    ap.add_argument("--hours", type=float, default=24.0, help="simulated time of each collision (h)")
    ap.add_argument("--out", type=Path, default=HERE, help="folder of outcome_study.{json,md}")
    args = ap.parse_args(argv)
    result_file = args.out / "outcome_study.json"
    names = [f"n{int(n)}" for n in args.n.split(",") if n.strip()]
    names += ["equal", "unequal"] if args.book else []
    _preflight(args.work, names)
    given = sys.argv[1:] if argv is None else argv
    command = shlex.join(["python", "-m", "benchmarks.outcome_study", *given])
    code = _git("rev-parse", "HEAD"), bool(_git("status", "--porcelain", "--untracked-files=no", "--",
                                                              "sphcourse", "benchmarks"))
    result = json.loads(result_file.read_text()) if result_file.exists() else {"runs": {}}
    if result.get("hours", args.hours) != args.hours:
        raise SystemExit(f"outcome_study: {result_file} holds runs to {result['hours']} h, "
                         f"not {args.hours} h")
    mine = {}                                   # the runs this process finished
    for k, name in enumerate(names, 1):
        if name in result["runs"] and name not in args.redo:
            print(f"[{k}/{len(names)}] {name}: done before, kept (--redo {name} to run it again)",
                  file=sys.stderr)
            continue
        print(f"[{k}/{len(names)}] {name}", file=sys.stderr)
        if name in args.redo:
            shutil.rmtree(args.work / name, ignore_errors=True)
        record, res = _run_one(name, args, args.work)
        if res is not None:
            _save_state(args.out, name, res)
        record["date"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
        mine[name] = record
        if result_file.exists():          # another study process may have finished runs meanwhile
            result["runs"] = json.loads(result_file.read_text())["runs"]
        result["runs"].update(mine)
        record["commit"], record["uncommitted_changes"] = code     # the code this process imported
        record["command"] = command
        result.update(sphcourse=__version__, hours=args.hours,
                      machine={"node": platform.node(), "cpus": os.cpu_count(),
                               "python": platform.python_version(),
                               "numba_threads": int(__import__("numba").config.NUMBA_NUM_THREADS)})
        result_file.write_text(json.dumps(result, indent=1, default=float) + "\n")     # each run kept at once
    table = _table(result)
    commands = sorted({r.get("command", "python -m benchmarks.outcome_study")
                       for r in result["runs"].values()})
    (args.out / "outcome_study.md").write_text(
        "Measured by " + " and ".join(f"`{c}`" for c in commands) +
        f" ({result.get('machine', {}).get('cpus')} CPUs):\n\n{table}\n")
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""How long a bigger planetary collision takes here: ``python -m benchmarks.collision [--n N]``.

Makes a Jupiter-like planet of about N particles (SEA), relaxes it with the
``planet-relax`` scene and collides two copies with the ``collision`` scene (a
glancing impact, b = 0.5, both spinning with Jupiter's period, at the mutual
escape speed), with Barnes–Hut gravity (theta = 0.5). Each stage writes
checkpoints into ``--work`` (default ``benchmarks/_collision_work``, not in git),
so an interrupted benchmark continues where it stopped when run again. Writes
``collision.json`` and ``collision.md`` next to this file (the book's performance
page includes the latter); wall times of a resumed stage are summed over its parts.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from sphcourse import __version__
from sphcourse.engine import Checkpoints, latest_checkpoint, run
from sphcourse.planets import DAY, make_planet, read_planet, write_planet, Planet
from sphcourse.scenes import make_scene

HERE = Path(__file__).resolve().parent


def _stage(name, scene, work, every, log):
    """Run ``scene`` with checkpoints in work/name, resuming if a checkpoint is there."""
    folder = work / name
    done = folder / "result.json"
    if done.exists():
        return json.loads(done.read_text()), np.load(folder / "final.npz")
    folder.mkdir(parents=True, exist_ok=True)
    spent_file = folder / "wall_so_far.json"
    spent = json.loads(spent_file.read_text())["s"] if spent_file.exists() else 0.0
    resume = latest_checkpoint(folder)
    t0 = time.perf_counter()
    last = [t0]

    def progress(step, t):
        now = time.perf_counter()
        if step % every == 0:
            spent_file.write_text(json.dumps({"s": spent + now - t0}))
        if now - last[0] > 30:
            last[0] = now
            print(f"[{name}] step {step}, t = {t:.5g} / {scene.time.t_end:.5g} s, "
                  f"{spent + now - t0:.0f} s so far", file=log, flush=True)

    res = run(scene, progress=progress, checkpoints=Checkpoints(folder, every), resume=resume)
    wall = spent + time.perf_counter() - t0
    info = {"steps": res.steps, "t_end": res.t, "wall_time_s": wall, "stopped_by": res.stopped_by,
            "energy_drift": res.energy_drift(), "timings_s_resumed_part": res.timings,
            "resumed": resume is not None, "dt_limited_by": res.dt_limited_by,
            "momentum_change": float(np.max(np.abs(res.history["momentum"] - res.history["momentum"][0])))}
    np.savez(folder / "final.npz", **res.state)
    done.write_text(json.dumps(info, indent=2, default=float))
    return info, np.load(folder / "final.npz")


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m benchmarks.collision", description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=20000, help="particles per planet (rounded to SEA shells)")
    ap.add_argument("--work", type=Path, default=HERE / "_collision_work")
    ap.add_argument("--every", type=int, default=25, help="checkpoint interval (steps)")
    ap.add_argument("--out", type=Path, default=HERE)
    args = ap.parse_args(argv)
    work = args.work / f"n{args.n}"
    work.mkdir(parents=True, exist_ok=True)
    log = sys.stderr
    t0 = time.perf_counter()
    pfile = work / "initial.dat"
    if not pfile.exists():
        write_planet(make_planet(args.n), pfile)
    make_time = time.perf_counter() - t0
    relax_info, st = _stage("relax", make_scene("planet-relax", file=str(pfile), gravity="tree"), work,
                            args.every, log)
    rfile = work / "relaxed.dat"
    if not rfile.exists():
        write_planet(Planet(x=st["x"], v=st["v"], m=st["m"], rho=st["rho"], p=st["p"]), rfile)
    n = read_planet(rfile).n
    coll = make_scene("collision", file=str(rfile), impact_parameter=0.5, spin_period=0.41 * DAY,
                      gravity="tree")
    coll_info, _ = _stage("collision", coll, work, args.every, log)
    result = {
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "sphcourse": __version__,
        "machine": {"node": platform.node(), "cpus": os.cpu_count(), "python": platform.python_version(),
                    "numba_threads": int(__import__("numba").config.NUMBA_NUM_THREADS)},
        "particles_per_planet": n,
        "make_planet_s": make_time,
        "relax": relax_info,
        "collision": coll_info,
    }
    (args.out / "collision.json").write_text(json.dumps(result, indent=2, default=float) + "\n")
    md = [f"Measured by `python -m benchmarks.collision --n {args.n}` on {result['date'][:10]} "
          f"({result['machine']['cpus']} CPUs, {result['machine']['numba_threads']} numba threads):", "",
          "| stage | particles | steps | wall time | energy drift |", "|---|---|---|---|---|",
          f"| relaxation (damping, tree gravity) | {n} | {relax_info['steps']} | "
          f"{relax_info['wall_time_s'] / 60:.1f} min | {relax_info['energy_drift']:.2e} |",
          f"| glancing collision, b = 0.5, spinning (tree gravity) | 2 × {n} | {coll_info['steps']} | "
          f"{coll_info['wall_time_s'] / 60:.1f} min | {coll_info['energy_drift']:.2e} |", ""]
    (args.out / "collision.md").write_text("\n".join(md))
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())

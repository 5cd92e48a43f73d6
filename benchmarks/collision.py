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
from sphcourse.constants import DAY
from sphcourse.io.planet_file import Planet, read_planet, write_planet
from sphcourse.scenes import make_scene
from sphcourse.scenes.initial_conditions import make_planet
from sphcourse.solver.engine import Checkpoints, latest_checkpoint, run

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


def replay_last(coll, work, out):
    """Run the end of the collision again, from its last checkpoint to t_end, with today's code.

    The state at the last checkpoint (late in the collision: ejecta with smoothing
    lengths up to ~20 times the median) is run to the collision's end as a scene of its
    own, with the same effects and time control, and the time per step and per effect
    is written to ``collision_late.{json,md}``: the cost of a late step, measured again
    after a change of the code without redoing the whole collision.
    """
    from sphcourse.solver.engine import Particles, Scene, TimeControl, load_checkpoint

    ck = latest_checkpoint(work / "collision")
    saved = load_checkpoint(ck, coll)
    st = saved["state"]
    h = st["h"]
    parts = Particles(x=st["x"], m=st["m"], h=h, v=st["v"], e=st["e"])
    tc = coll.time
    scene = Scene("collision-end", parts, coll.effects, TimeControl(t_end=tc.t_end - saved["t"], cfl=tc.cfl),
                  integrator=coll.integrator, kernel=coll.kernel.name, neighbours=coll.neighbours)
    # compile everything first (numba's cache may be cold), then time the replay
    run(Scene("warm-up", parts, coll.effects, TimeControl(dt=1e-3, n_steps=1), integrator=coll.integrator,
              kernel=coll.kernel.name, neighbours=coll.neighbours), check=False)
    res = run(scene)
    info = {"date": datetime.now(timezone.utc).isoformat(timespec="seconds"), "sphcourse": __version__,
            "checkpoint": ck.name, "from_step": saved["step"], "t_start": saved["t"], "steps": res.steps,
            "wall_time_s": res.wall_time, "per_step_s": res.wall_time / res.steps,
            "timings_s": res.timings,
            "h_percentiles": dict(zip(("min", "median", "99%", "max"),
                                      np.percentile(h, [0, 50, 99, 100]).tolist(), strict=True))}
    (out / "collision_late.json").write_text(json.dumps(info, indent=2, default=float) + "\n")
    top = sorted(res.timings.items(), key=lambda kv: -kv[1])
    md = [f"The end of the collision run again from its checkpoint at step {saved['step']} "
          f"(t = {saved['t']:.0f} s) to t = {tc.t_end:.0f} s by "
          f"`python -m benchmarks.collision --n 20000 --replay-last` on {info['date'][:10]}: "
          f"{res.steps} steps, {res.wall_time / res.steps:.2f} s per step "
          f"(" + ", ".join(f"{k} {v / res.steps:.2f} s" for k, v in top if v / res.steps >= 0.005) +
          f"). Smoothing lengths at that time: median {np.median(h):.3g} m, largest "
          f"{h.max():.3g} m ({h.max() / np.median(h):.0f} times the median, in the ejecta).", ""]
    (out / "collision_late.md").write_text("\n".join(md))
    print("\n".join(md))
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m benchmarks.collision", description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=20000, help="particles per planet (rounded to SEA shells)")
    ap.add_argument("--work", type=Path, default=HERE / "_collision_work")
    ap.add_argument("--every", type=int, default=25, help="checkpoint interval (steps)")
    ap.add_argument("--out", type=Path, default=HERE)
    ap.add_argument("--replay-last", action="store_true",
                    help="after a finished benchmark: run the collision's end again from its last "
                         "checkpoint and write collision_late.{json,md}")
    args = ap.parse_args(argv)
    work = args.work / f"n{args.n}"
    work.mkdir(parents=True, exist_ok=True)
    log = sys.stderr
    t0 = time.perf_counter()
    pfile = work / "initial.dat"
    tfile = work / "make_planet.json"
    if not pfile.exists():
        write_planet(make_planet(args.n), pfile)
        tfile.write_text(json.dumps({"s": time.perf_counter() - t0}))
    make_time = json.loads(tfile.read_text())["s"] if tfile.exists() else None
    relax_info, st = _stage("relax", make_scene("planet-relax", file=str(pfile), gravity="tree"), work,
                            args.every, log)
    rfile = work / "relaxed.dat"
    if not rfile.exists():
        write_planet(Planet(x=st["x"], v=st["v"], m=st["m"], rho=st["rho"], p=st["p"]), rfile)
    n = read_planet(rfile).n
    coll = make_scene("collision", file=str(rfile), impact_parameter=0.5, spin_period=0.41 * DAY,
                      gravity="tree")
    if args.replay_last:
        return replay_last(coll, work, args.out)
    coll_info, _ = _stage("collision", coll, work, args.every, log)
    f = coll.particles.fields
    scale = float(np.sum(f["m"] * np.sqrt(np.sum(f["v"] ** 2, axis=1))))   # sum of m|v| at the start
    result = {
        "momentum_scale": scale,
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
          "| stage | particles | steps | simulated time | wall time | per step | energy drift |",
          "|---|---|---|---|---|---|---|",
          f"| relaxation (damping, tree gravity) | {n} | {relax_info['steps']} | "
          f"{relax_info['t_end']:.0f} s | {relax_info['wall_time_s'] / 60:.1f} min | "
          f"{relax_info['wall_time_s'] / relax_info['steps']:.2f} s | {relax_info['energy_drift']:.2e} |",
          f"| glancing collision, b = 0.5, spinning (tree gravity) | 2 × {n} | {coll_info['steps']} | "
          f"{coll_info['t_end']:.0f} s | {coll_info['wall_time_s'] / 60:.1f} min | "
          f"{coll_info['wall_time_s'] / coll_info['steps']:.2f} s | {coll_info['energy_drift']:.2e} |",
          "",
          f"Total momentum changed by {coll_info['momentum_change'] / scale:.1e} of the sum of m|v| at "
          "the start in the collision (Barnes–Hut forces are not exactly antisymmetric pair by pair, "
          "so the tree does not conserve momentum to round-off as the direct sum does). A stage "
          "that was interrupted and resumed from its checkpoints reports the sum of the wall times "
          "of its parts; the relaxation stops itself once the planet is quiet "
          f"({relax_info['stopped_by'] or 'at t_end'}). Time per effect in the last part of the "
          "collision: " + ", ".join(f"{k} {v / 60:.1f} min" for k, v in sorted(
              coll_info["timings_s_resumed_part"].items(), key=lambda kv: -kv[1]) if v > 1) + ".", ""]
    (args.out / "collision.md").write_text("\n".join(md))
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())

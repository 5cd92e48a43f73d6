"""What individual time steps could save: ``python -m benchmarks.time_bins [--scene NAME]``.

Runs a scene with the engine's global adaptive step (default: the default
``planet-collision``) and keeps its state every ``--every`` steps. For each kept state it
takes every particle's own step limit (:func:`sphcourse.solver.timebins.particle_time_steps`:
the engine's Courant, acceleration and energy limits per particle), puts the steps on a
power-of-two hierarchy (:func:`~sphcourse.solver.timebins.assign_levels`), applies the
neighbour limiter of Saitoh & Makino (2009) with a factor of at most 4 between neighbours
(:func:`~sphcourse.solver.timebins.limit_levels`) and counts the force evaluations the
hierarchy would need per unit time, as a fraction of the global step's
(:func:`~sphcourse.solver.timebins.update_fraction`). Over the run the fractions are
weighted by the global step's evaluations per unit time (N / dt_min) between kept states.

This is the saving in *particle updates* (the particles whose forces are computed). It is
the most individual steps can save on these states: what a step costs besides (a search
or a gravity tree over all particles, the drift of all) does not shrink with it.
``python -m benchmarks.individual_steps`` measures what the engine's individual steps
(``TimeControl(individual_steps=True)``) save in fact.

Writes ``time_bins.json`` and ``time_bins.md`` next to this file (``--out DIR`` elsewhere;
``time_bins_<scene>.*`` for another scene).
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

HERE = Path(__file__).resolve().parent
FIELDS = ("x", "h", "c", "mu_max", "dvdt", "e", "dedt")
#: the limiter's largest difference of level between neighbours: steps within 2^GAP
GAP = 2


def _state_levels(snap, scene, cfl):
    """(dt_min, raw levels, limited levels) of one kept state."""
    from sphcourse.solver.engine import _signal_speed
    from sphcourse.solver.neighbours import neighbour_lists
    from sphcourse.solver.timebins import assign_levels, limit_levels, particle_time_steps

    vsig = _signal_speed(snap, scene) if "c" in snap else None
    dt = particle_time_steps(cfl, snap["h"], snap["dvdt"], vsig, snap.get("e"), snap.get("dedt"))
    dt_min, raw = assign_levels(dt)
    nb = neighbour_lists(snap["x"], snap["h"], scene.kernel.support)
    return dt_min, dt, raw, limit_levels(raw, nb.offsets, nb.idx, GAP)


def measure(scene_name: str, every: int) -> dict:
    """Run ``scene_name`` once, keeping every ``every``-th state, and evaluate the hierarchy on each."""
    from sphcourse.scenes import make_scene
    from sphcourse.solver.engine import Snapshots, run
    from sphcourse.solver.timebins import update_fraction

    scene = make_scene(scene_name)
    if not scene.time.adaptive:
        raise SystemExit(f"scene {scene_name!r} has a fixed time step: nothing to bin")
    plan = scene.plan()
    fields = tuple(f for f in FIELDS if f in plan.fields + plan.derivative_fields)
    scene.outputs = Snapshots(every=every, fields=fields)
    t0 = time.perf_counter()
    res = run(scene)
    wall = time.perf_counter() - t0
    rows = []
    for snap in res.snapshots:
        dt_min, dt, raw, limited = _state_levels(snap, scene, scene.time.cfl)
        rows.append({"t": float(snap["t"]), "dt_min": dt_min,
                     "dt_median_over_min": float(np.median(dt) / dt_min), "level_max": int(limited.max()),
                     "fraction_raw": update_fraction(raw), "fraction_limited": update_fraction(limited)})
    t = np.array([r["t"] for r in rows])
    weight = np.array([1.0 / r["dt_min"] for r in rows])            # global evaluations per unit time
    span = np.diff(t)
    w = 0.5 * (weight[:-1] + weight[1:]) * span                      # between kept states (trapezoid)
    frac = {}
    for k in ("fraction_raw", "fraction_limited"):
        f = np.array([r[k] for r in rows])
        frac[k] = float(np.sum(0.5 * (f[:-1] + f[1:]) * w) / np.sum(w))
    return {"scene": scene_name, "particles": scene.particles.n, "steps": res.steps, "t_end": float(res.t),
            "run_wall_s": wall, "every": every, "gap": GAP, "rows": rows, "over_the_run": frac,
            "date": datetime.now(timezone.utc).strftime("%Y-%m-%d"),
            "machine": {"cpus": os.cpu_count(), "python": platform.python_version()}}


def markdown(res: dict) -> str:
    """The table of the kept states and the run's totals."""
    run_ = res["over_the_run"]
    lines = [f"`{res['scene']}` ({res['particles']} particles, {res['steps']} global steps to t = "
             f"{res['t_end']:.4g}), every {res['every']}th state, measured {res['date']}.", "",
             "| t | finest step dt_min | median step / dt_min | levels used | evaluations, no limiter "
             f"| with the limiter (factor {2 ** res['gap']}) |",
             "|---|---|---|---|---|---|"]
    for r in res["rows"]:
        lines.append(f"| {r['t']:.4g} | {r['dt_min']:.3g} | {r['dt_median_over_min']:.2f} | "
                     f"0-{r['level_max']} | {r['fraction_raw']:.3f} | {r['fraction_limited']:.3f} |")
    lines += ["", "Over the run, weighted by the global step's evaluations: "
                  f"{run_['fraction_raw']:.3f} of the global step's force evaluations without the limiter, "
                  f"{run_['fraction_limited']:.3f} with it.", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.time_bins", description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="planet-collision",
                    help="an adaptive-step scene (default: planet-collision)")
    ap.add_argument("--every", type=int, default=20, help="keep every N-th state (default 20)")
    ap.add_argument("--out", type=Path, default=HERE)
    args = ap.parse_args(argv)
    if args.every < 1:
        ap.error("--every must be >= 1")
    args.out.mkdir(parents=True, exist_ok=True)
    stem = "time_bins" if args.scene == "planet-collision" else f"time_bins_{args.scene}"
    res = measure(args.scene, args.every)
    (args.out / f"{stem}.json").write_text(json.dumps(res, indent=2) + "\n")
    md = markdown(res)
    (args.out / f"{stem}.md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Individual time steps against the global step: ``python -m benchmarks.individual_steps [--scene NAME]``.

Runs a scene (default: the default ``planet-collision``) with the engine's global adaptive
step and with individual steps (``TimeControl(individual_steps=True)``,
:mod:`sphcourse.solver.hierarchy`), alternately, ``--repeats`` times each in this one process
(after an untimed run of each over the first 5 % of the time, so that numba's cache is loaded
and the code warm), and reports for both: the
steps (system steps for the hierarchy), the evaluations of the effects, the particles updated
as a fraction of the global step's, the wall time (the fastest of the repeats) and its ratio,
and what the run ends with — the bound mass fraction (scenes with gravity), the internal
energy and the energy drift — so that the time saved is set beside what it changes.

Writes ``individual_steps.json`` and ``.md`` next to this file (``--out DIR`` elsewhere;
``individual_steps_<scene>.*`` for another scene).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

HERE = Path(__file__).resolve().parent
#: the untimed runs before the timed ones cover this fraction of the scene's time
WARM_UP = 0.05


def _run(scene_name: str, individual: bool, part: float = 1.0):
    from sphcourse.scenes import make_scene
    from sphcourse.solver.engine import run

    scene = make_scene(scene_name)
    scene.time = dataclasses.replace(scene.time, individual_steps=individual, t_end=part * scene.time.t_end)
    t0 = time.perf_counter()
    res = run(scene)
    return res, time.perf_counter() - t0


def _outcome(res) -> dict:
    from sphcourse.course.analysis import bound_mass_fraction

    out = {"energy_drift": res.energy_drift(), "E_internal_final": float(res.history["E_internal"][-1])}
    if "phi" in res.state:
        out["bound_mass_fraction"] = bound_mass_fraction(res.state)
    return out


def measure(scene_name: str, repeats: int) -> dict:
    """Both ways of stepping ``scene_name``, ``repeats`` timed runs each, alternately."""
    from sphcourse.scenes import make_scene

    if not make_scene(scene_name).time.adaptive:
        raise SystemExit(f"scene {scene_name!r} has a fixed time step: individual steps need an adaptive one")
    for individual in (False, True):               # untimed: numba's cache loaded, the code warm
        _run(scene_name, individual, WARM_UP)
    walls = {False: [], True: []}
    last = {}
    for _ in range(repeats):
        for individual in (False, True):
            res, wall = _run(scene_name, individual)
            walls[individual].append(wall)
            last[individual] = res
    g, h = last[False], last[True]
    n = g.state["m"].size
    ist = h.individual_steps
    ways = {
        "global": {"steps": g.steps, "evaluations": g.steps + 1, "updates_fraction": 1.0,
                   "wall_times_s": walls[False], **_outcome(g)},
        "individual": {"steps": h.steps, "evaluations": ist["evaluations"] + 1,
                       "updates_fraction": (ist["particle_updates"] + n) / ((g.steps + 1) * n),
                       "levels_max": ist["levels_max"], "woken": ist["woken"],
                       "wall_times_s": walls[True], **_outcome(h)},
    }
    return {"scene": scene_name, "particles": n, "t_end": float(g.t), "repeats": repeats, "ways": ways,
            "speed_up": min(walls[False]) / min(walls[True]),
            "date": datetime.now(timezone.utc).strftime("%Y-%m-%d"),
            "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                        "load_before": os.getloadavg()[0] if hasattr(os, "getloadavg") else None}}


def markdown(res: dict) -> str:
    """The two ways side by side, and the ratio of their wall times."""
    ways = res["ways"]
    lines = [f"`{res['scene']}` ({res['particles']} particles, to t = {res['t_end']:.4g}), the fastest of "
             f"{res['repeats']} runs each, alternately in one process, measured {res['date']}.", "",
             "| time steps | steps | evaluations | particles updated (of the global step's) | wall time "
             "| energy drift | internal energy at the end | bound mass |",
             "|---|---|---|---|---|---|---|---|"]
    for key, label in (("global", "global"), ("individual", "individual")):
        w = ways[key]
        bound = f"{w['bound_mass_fraction']:.4f}" if "bound_mass_fraction" in w else "—"
        steps = f"{w['steps']}" + (" system steps" if key == "individual" else "")
        lines.append(f"| {label} | {steps} | {w['evaluations']} | {w['updates_fraction']:.3f} | "
                     f"{min(w['wall_times_s']):.2f} s | {w['energy_drift']:+.4f} | "
                     f"{w['E_internal_final']:.5g} J | {bound} |")
    ind = ways["individual"]
    lines += ["", f"Individual steps took {1 / res['speed_up']:.2f} of the global step's wall time "
                  f"({res['speed_up']:.2f} times as fast), with {ind['levels_max']} levels at most and "
                  f"{ind['woken']} particles woken by the limiter.", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.individual_steps",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="planet-collision",
                    help="an adaptive-step scene (default: planet-collision)")
    ap.add_argument("--repeats", type=int, default=3, help="timed runs of each way (default 3)")
    ap.add_argument("--out", type=Path, default=HERE)
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error("--repeats must be >= 1")
    args.out.mkdir(parents=True, exist_ok=True)
    stem = "individual_steps" if args.scene == "planet-collision" else f"individual_steps_{args.scene}"
    res = measure(args.scene, args.repeats)
    (args.out / f"{stem}.json").write_text(json.dumps(res, indent=2) + "\n")
    md = markdown(res)
    (args.out / f"{stem}.md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The planet step, part by part, beside SWIFT: ``python -m benchmarks.planet_step [--swift PATH]``.

Runs the default ``planet-collision`` (two relaxed 1035-particle planets, head on, to 3
dynamical times, 2816 s) with the course's engine and records the steps, the wall time
and the time of each part per step (the h-solve, pressure, viscosity, gravity with the
method ``gravity="auto"`` chose, the neighbour search, the integrator). With ``--swift
PATH`` it also exports the same initial conditions with :mod:`sphcourse.io.swift` and runs
that SWIFT binary on them (planetary hydro, cubic spline, gamma = 2, as
``python -m sphcourse swift-export`` prints; no MPI) to the same time, in the same run,
and reports the ratio of the two wall times. Without ``--swift`` that column is skipped.

Both ways of stepping are run (``--steps both``, the default): the global adaptive step and
individual time steps (``TimeControl(individual_steps=True)``: each particle on its own
power-of-two step, as SWIFT steps them); ``--steps global`` or ``--steps individual`` runs one.

Each measurement is made twice: on a quiet machine and with one other busy process (a
CPU-bound loop that this benchmark starts on one core and stops afterwards), since a
shared core is what a student's laptop often gives. ``--file PLANET.dat`` collides two
copies of another relaxed Planet file instead (e.g. a larger one from
``python -m benchmarks.collision``); ``--particles N`` makes a planet of about N particles
(SEA), relaxes it with ``planet-relax`` (tree gravity) and collides two copies of that (the
relaxed file is kept in ``--work`` and reused by the next run with the same N).

Before the timed runs the collision is run once untimed, so that numba's cache is loaded and
the code warm; from :data:`SHORT_WARM_UP_FROM` particles on, that run covers only the first
2 % of the simulated time (a whole untimed collision would double the benchmark's time).

Writes ``planet_step.json`` and ``planet_step.md`` next to this file (``--out DIR``
elsewhere), ``planet_step_<planet>.json`` and ``.md`` with ``--file`` or ``--particles``;
SWIFT runs in ``--work`` (default ``benchmarks/_planet_step_work``, not in git).
"""
from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import platform
import shutil
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _spin():                             # the busy process: pure CPU, no memory traffic
    x = 0
    while True:
        x += 1


class _Busy:
    """One CPU-bound process on core 0 while the ``with`` block runs (``enabled`` False: none)."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.proc = None

    def __enter__(self):
        if self.enabled:
            self.proc = mp.get_context("fork").Process(target=_spin, daemon=True)
            self.proc.start()
            if hasattr(os, "sched_setaffinity"):
                os.sched_setaffinity(self.proc.pid, {0})
        return self

    def __exit__(self, *exc):
        if self.proc is not None:
            self.proc.terminate()
            self.proc.join(5)
        return False


def _scene(file):
    from sphcourse.scenes import make_scene

    return make_scene("planet-collision", **({"file": str(file)} if file else {}))


#: particles from which the untimed warm-up run covers only the start of the collision
SHORT_WARM_UP_FROM = 10_000


def _course(file, individual: bool = False) -> dict:
    import dataclasses

    from sphcourse.solver.engine import run

    warm = _scene(file)                  # numba's cache loaded, the run's code warm
    warm.time = dataclasses.replace(warm.time, individual_steps=individual)
    if warm.particles.n >= SHORT_WARM_UP_FROM:
        warm.time = dataclasses.replace(warm.time, t_end=0.02 * warm.time.t_end)
    run(warm)
    scene = _scene(file)
    scene.time = dataclasses.replace(scene.time, individual_steps=individual)
    t0 = time.perf_counter()
    res = run(scene)
    wall = time.perf_counter() - t0
    evals = res.individual_steps.get("evaluations", res.steps) + 1
    return {"particles": int(res.state["m"].size), "steps": res.steps, "t_end_s": res.t,
            "wall_time_s": wall, "ms_per_step": 1e3 * wall / res.steps, "evaluations": evals,
            "parts_ms_per_evaluation": {k: 1e3 * v / evals for k, v in res.timings.items()},
            "gravity": res.summary()["effect_reports"].get("self_gravity", {}),
            "energy_drift": res.energy_drift(), **({"individual_steps": res.individual_steps}
                                                   if individual else {})}


def _swift(binary, file, work: Path, threads: int) -> dict:
    from sphcourse.io.swift import swift_commands, swift_parameter_file, write_swift_ics

    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    scene = _scene(file)
    ics = write_swift_ics(scene, work / "collision.hdf5", swift_gamma=2.0)
    swift_parameter_file(ics, work / "collision.yml", scene=scene, n_snapshots=1, swift=binary,
                         threads=threads)
    cmd = swift_commands(ics, "collision.yml", threads=threads, swift=binary)["run"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, shell=True, cwd=work, capture_output=True, text=True, timeout=3600)
    wall = time.perf_counter() - t0
    (work / "swift.log").write_text(proc.stdout + proc.stderr)
    if proc.returncode != 0:
        raise RuntimeError(f"SWIFT failed ({proc.returncode}); see {work / 'swift.log'}")
    steps = sum(1 for ln in proc.stdout.splitlines() if ln.strip()[:1].isdigit())
    return {"wall_time_s": wall, "command": cmd, "steps_in_log": steps}


def _relaxed_planet(n: int, work: Path) -> Path:
    """A relaxed planet of about ``n`` particles, made once and kept in ``work``."""
    from sphcourse.io.planet_file import Planet, write_planet
    from sphcourse.scenes import make_scene
    from sphcourse.scenes.initial_conditions import make_planet
    from sphcourse.solver.engine import run

    path = work / f"relaxed_n{n}.dat"
    if not path.exists():
        initial = work / f"initial_n{n}.dat"
        write_planet(make_planet(n), initial)
        st = run(make_scene("planet-relax", file=str(initial), gravity="tree")).state
        write_planet(Planet(x=st["x"], v=st["v"], m=st["m"], rho=st["rho"], p=st["p"]), path)
    return path


#: the ways of stepping: (key in a run, label)
_WAYS = (("sphcourse", "global steps"), ("sphcourse_individual", "individual steps"))


def _table(result) -> str:
    rows = ["| machine | sphcourse, global steps: steps, wall time | individual steps: system steps "
            "(evaluations), wall time | SWIFT: wall time | global / SWIFT | individual / SWIFT |",
            "|---|---|---|---|---|---|"]
    for label, r in result["runs"].items():
        s = r.get("swift")
        cells = []
        for key, _ in _WAYS:
            c = r.get(key)
            if c is None:
                cells.append("not run")
            elif key == "sphcourse":
                cells.append(f"{c['steps']}, {c['wall_time_s']:.2f} s")
            else:
                cells.append(f"{c['steps']} ({c['evaluations']}), {c['wall_time_s']:.2f} s")
        ratios = [f"{r[k]['wall_time_s'] / s['wall_time_s']:.2f}" if s and k in r else "—" for k, _ in _WAYS]
        sw = f"{s['wall_time_s']:.2f} s" if s else "not run"
        rows.append(f"| {label} | {cells[0]} | {cells[1]} | {sw} | {ratios[0]} | {ratios[1]} |")
    lines = []
    quiet = result["runs"]["quiet"]
    for key, name in _WAYS:
        if key in quiet:
            c = quiet[key]
            parts = ", ".join(f"{k} {v:.2f} ms" for k, v in sorted(c["parts_ms_per_evaluation"].items(),
                                                                   key=lambda kv: -kv[1]))
            lines.append(f"Parts of an evaluation on the quiet machine, {name}: {parts}; gravity by "
                         f"{c['gravity'].get('method_used', '?')} ({c['particles']} particles).")
    return "\n".join(rows) + "\n\n" + "\n\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.planet_step",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--swift", type=Path, default=None, help="a SWIFT binary (planetary hydro, no MPI)")
    ap.add_argument("--file", type=Path, default=None, help="a relaxed Planet file (default: Planet1035)")
    ap.add_argument("--particles", type=int, default=None, metavar="N",
                    help="make and relax a planet of about N particles (kept in --work) instead")
    ap.add_argument("--threads", type=int, default=os.cpu_count() or 2)
    ap.add_argument("--steps", choices=("both", "global", "individual"), default="both",
                    help="the course's runs: global steps, individual steps or both (default)")
    ap.add_argument("--work", type=Path, default=HERE / "_planet_step_work")
    ap.add_argument("--out", type=Path, default=HERE)
    args = ap.parse_args(argv)
    if args.file is not None and args.particles is not None:
        ap.error("give --file or --particles, not both")
    if args.particles is not None and args.particles < 100:
        ap.error("--particles: at least 100")
    if args.swift is not None and not (args.swift.is_file() and os.access(args.swift, os.X_OK)):
        raise SystemExit(f"planet_step: {args.swift} is not an executable file")
    args.out.mkdir(parents=True, exist_ok=True)
    args.work.mkdir(parents=True, exist_ok=True)
    if shutil.disk_usage(args.work).free < 1e9:
        raise SystemExit(f"planet_step: less than 1 GB free in {args.work}")
    given = argv if argv is not None else sys.argv[1:]
    if args.particles is not None:
        args.file = _relaxed_planet(args.particles, args.work)
    stem = "planet_step" if args.file is None else f"planet_step_{Path(args.file).stem}"
    result = {"command": "python -m benchmarks.planet_step " + " ".join(given),
              "date": datetime.now(timezone.utc).isoformat(timespec="seconds"), "cpus": os.cpu_count(),
              "python": platform.python_version(),
              "file": str(args.file) if args.file else "Planet1035 (relaxed)",
              "swift": str(args.swift) if args.swift else None, "runs": {}}
    for label, busy in (("quiet", False), ("one other busy process", True)):
        with _Busy(busy):
            run = {}
            for key, _ in _WAYS:
                individual = key == "sphcourse_individual"
                if args.steps == "both" or (args.steps == "individual") == individual:
                    run[key] = _course(args.file, individual)
            if args.swift is not None:
                folder = args.work / label.replace(" ", "_")
                run["swift"] = _swift(args.swift, args.file, folder, args.threads)
        result["runs"][label] = run
        (args.out / f"{stem}.json").write_text(json.dumps(result, indent=2) + "\n")
    quiet = next(iter(result["runs"]["quiet"].values()))
    md = (f"`planet-collision` ({quiet['particles']} particles) to t = {quiet['t_end_s']:.0f} s, measured "
          f"{result['date'][:10]} on {result['cpus']} CPUs.\n\n" + _table(result))
    (args.out / f"{stem}.md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Command line: ``python -m sphcourse <command> ...``.

Commands
--------
list
    Print every built-in scene with a one-line description.
run SCENE [--set name=value ...] --output DIR [--overwrite] [--checkpoint-every K] [--progress]
    Run a scene; write the run folder DIR (:mod:`sphcourse.course.run_folder`):
    DIR/final.npz, DIR/summary.json, DIR/history.csv (energies, momentum and angular
    momentum at every step) and DIR/profiles.png (3-D: also DIR/PlanetNNNN.dat; a
    scene that keeps snapshots, e.g. ``--set snapshot_every=2``: also DIR/snapshots.npz).
    With --checkpoint-every K a checkpoint of the whole state is written every K steps
    to DIR/checkpoints/ (``--snapshot-every`` is a deprecated name of the same option);
    a run that goes unstable writes its last good state to DIR/last_good.npz and the
    cause to DIR/unstable.json.
run --resume DIR
    Continue an interrupted run from its last checkpoint (same result as an
    uninterrupted run, bit for bit).
student-notebooks OUTDIR [--source DIR] [--zip FILE]
    Write student versions of the notebooks (solutions removed, outputs cleared, the
    book's MyST markup as plain Markdown) into OUTDIR; with --zip also all of them as one zip.
make-planet N OUTDIR [--method sea|lattice] [--overwrite]
    Write a Jupiter-like n = 1 polytrope of about N particles as OUTDIR/PlanetNNNN.dat.
figures project1|project2 OUTDIR [--run DIR ...] [--no-stamp] [--overwrite] [--quick]
    Write a project's report figures (PDF + 300 dpi PNG, provenance in their metadata
    and stamped under each), its movies (mp4 + GIF), results.md and manifest.json: from
    the course's reference runs, or with --run from the saved run folder(s) DIR (yours;
    the figures a saved run cannot give are skipped, each with a line saying which run would).
swift-export SCENE OUTDIR [--set name=value ...] [--threads N] [--overwrite]
    Write a 3-D scene as SWIFT initial conditions (OUTDIR/SCENE.hdf5) and its SWIFT
    parameter file (OUTDIR/SCENE.yml); print the configure and run command lines.
swift-check FILE [--params PARAMS.yml]
    Check a SWIFT initial-conditions file (and, given the parameter file, that it enables
    every material in the file); exit 0 if SWIFT can read it, 1 with a list of problems.

Errors in the command (unknown scene or parameter, malformed value, an output
folder that already holds files) exit with code 2 and write nothing.
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path


def _default_source():
    here = Path(__file__).resolve().parent.parent / "notebooks"
    return here if here.is_dir() else Path("notebooks")


def _cmd_student(args):
    from sphcourse.course.student import write_student_notebooks, write_student_zip

    written = write_student_notebooks(args.outdir, args.source or _default_source())
    for p in written:
        print(p)
    if args.zip is not None:
        print(write_student_zip(written, args.zip))
    return 0


def _cmd_list(args):
    from sphcourse.scenes import SCENES

    width = max(len(n) for n in SCENES)
    for name, entry in SCENES.items():
        print(f"{name:{width}s}  {entry.description}")
    return 0


def _parse_settings(items):
    settings = {}
    for item in items or []:
        if "=" not in item:
            raise ValueError(f"--set expects name=value, got {item!r}")
        key, value = item.split("=", 1)
        key = key.strip()
        if not key:
            raise ValueError(f"--set expects name=value, got {item!r}")
        if key in settings:
            raise ValueError(f"parameter {key!r} is set twice")
        settings[key] = value
    return settings


def _jsonable(obj):
    from sphcourse.course.study import _jsonable as jsonable  # numpy scalars and arrays to JSON types

    return jsonable(obj)


def _progress_bar(scene, enabled):
    """A tqdm bar over simulated time (or steps) with an ETA, on stderr; None if disabled."""
    if not enabled:
        return None, None
    from tqdm import tqdm

    tc = scene.time
    if tc.n_steps is not None:
        bar = tqdm(total=tc.n_steps, unit="step", desc=scene.name, file=sys.stderr, mininterval=0.5)

        def update(step, t):
            bar.update(step - bar.n)
    else:
        bar = tqdm(total=tc.t_end, unit="s", unit_scale=True, desc=scene.name, file=sys.stderr,
                   mininterval=0.5, bar_format="{l_bar}{bar}| t = {n:.4g}/{total:.4g} s "
                                               "[{elapsed}<{remaining}]")

        def update(step, t):
            bar.update(min(t, tc.t_end) - bar.n)
    return bar, update


def _write_unstable(out, exc):
    """Write the last good state of a run that went bad, and why, into ``out``."""
    import numpy as np

    out.mkdir(parents=True, exist_ok=True)
    np.savez(out / "last_good.npz", step=exc.step - 1, **exc.last_good)
    (out / "unstable.json").write_text(json.dumps(_jsonable({
        "step": exc.step, "t": exc.t, "quantity": exc.quantity, "problem": exc.problem,
        "particles": list(exc.particles)[:100], "n_bad_particles": len(exc.particles),
        "cause": exc.cause, "message": str(exc)}), indent=2) + "\n")


def _deprecated_checkpoint_flag(args):
    """Map the old ``--snapshot-every K`` onto ``--checkpoint-every K``, saying so on stderr."""
    old = getattr(args, "snapshot_every", None)
    if old is None:
        return
    if args.checkpoint_every is not None and args.checkpoint_every != old:
        raise ValueError(f"--snapshot-every {old} and --checkpoint-every {args.checkpoint_every} disagree; "
                         "give only --checkpoint-every")
    print("warning: --snapshot-every is deprecated: it sets the checkpoint interval; "
          "use --checkpoint-every", file=sys.stderr)
    args.checkpoint_every = old


def _cmd_run(args):
    import matplotlib

    matplotlib.use("Agg")

    from sphcourse.course.run_folder import run_summary, write_run_folder
    from sphcourse.scenes import make_scene
    from sphcourse.solver.engine import Checkpoints, SimulationUnstable, latest_checkpoint, run

    _deprecated_checkpoint_flag(args)
    resume_from = None
    if args.resume is not None:
        if args.scene or args.set or args.output or args.checkpoint_every:
            raise ValueError("--resume DIR takes the scene, its settings and the checkpoint interval "
                             "from DIR/run.json; give no scene, --set, --output or --checkpoint-every")
        out = Path(args.resume)
        if not (out / "run.json").is_file():
            raise ValueError(f"{out} holds no resumable run "
                             "(no run.json; start runs with --checkpoint-every K)")
        if (out / "summary.json").exists():
            raise ValueError(f"the run in {out} has already finished (summary.json); nothing to resume")
        saved = json.loads((out / "run.json").read_text())
        scene_name, settings = saved["scene"], saved["settings"]
        every = saved.get("checkpoint_every", saved.get("snapshot_every"))   # (the old key)
        scene = make_scene(scene_name, settings)
        resume_from = latest_checkpoint(out / "checkpoints")
    else:
        if not args.scene or not args.output:
            raise ValueError("run needs a SCENE and --output DIR (or --resume DIR)")
        out = Path(args.output)
        if out.exists() and (not out.is_dir() or any(out.iterdir())) and not args.overwrite:
            raise ValueError(f"output folder {out} already holds files; choose another or pass --overwrite")
        settings = _parse_settings(args.set)
        every = args.checkpoint_every
        if every is not None and every < 1:
            raise ValueError(f"--checkpoint-every must be a positive integer, got {every}")
        scene = make_scene(args.scene, settings)
        scene_name = args.scene
        if every:
            if out.exists():
                shutil.rmtree(out) if out.is_dir() else out.unlink()
            out.mkdir(parents=True)
            (out / "run.json").write_text(json.dumps(
                {"scene": scene_name, "settings": settings, "checkpoint_every": every,
                 "sphcourse": __import__("sphcourse").__version__}, indent=2) + "\n")
    checkpoints = Checkpoints(out / "checkpoints", every) if every else None
    show = args.progress if args.progress is not None else sys.stderr.isatty()
    bar, update = _progress_bar(scene, show)
    if resume_from is not None:
        print(f"resuming {scene_name} from {resume_from.name}", file=sys.stderr)
    try:
        result = run(scene, progress=update, checkpoints=checkpoints, resume=resume_from)
    except SimulationUnstable as exc:
        if bar is not None:
            bar.close()
        _write_unstable(out, exc)
        raise SimulationUnstable(exc.step, exc.t, exc.quantity, exc.particles, exc.problem,
                                 exc.cause + f". The last good state (step {exc.step - 1}) is in "
                                 f"{out / 'last_good.npz'}, the details in {out / 'unstable.json'}",
                                 exc.last_good) from None
    finally:
        if bar is not None:
            bar.close()
    summary = run_summary(result, settings=settings)
    if resume_from is not None:
        summary["resumed_from"] = resume_from.name
    write_run_folder(out, result, summary)
    errs = summary["l1_errors"]
    print(f"{scene.name}: {result.steps} steps to t = {result.t:.4g} in {result.wall_time:.3f} s; "
          f"energy drift {result.energy_drift():.2e}")
    if errs:
        print("L1 errors: " + ", ".join(f"{k} {v:.4f}" for k, v in errs.items()))
    print(f"wrote {out}/: " + ", ".join(sorted(p.name for p in out.iterdir())))
    return 0


def _cmd_planet(args):
    from sphcourse.io.planet_file import write_planet
    from sphcourse.scenes.initial_conditions import make_planet

    planet = make_planet(args.n, method=args.method, seed=args.seed)
    out = Path(args.outdir) / f"Planet{planet.n}.dat"
    write_planet(planet, out, overwrite=args.overwrite,
                 comment=f"sphcourse {__import__('sphcourse').__version__}: n=1 polytrope, "
                         f"M = 1.90e27 kg, R = 7.1492e7 m, placement {args.method}, seed {args.seed}")
    print(f"wrote {out} ({planet.n} particles, radius {planet.radius():.4g} m)")
    return 0


def _cmd_figures(args):
    import matplotlib

    matplotlib.use("Agg")

    from sphcourse.course.figures import timed

    files, seconds = timed(args.project, args.outdir, stamp=args.stamp, overwrite=args.overwrite,
                           quick=args.quick, progress=sys.stderr.isatty(), runs=args.run)
    for f in files:
        print(f)
    if args.run is not None:         # what the saved runs could not give, and which run would
        manifest = json.loads((Path(args.outdir) / "manifest.json").read_text())
        for skip in manifest["skipped"]:
            print(f"skipped {skip['name']}: {skip['why']}" + (f"; {skip['how']}" if skip["how"] else ""))
    print(f"{args.project}: {len(files)} files in {seconds:.1f} s", file=sys.stderr)
    return 0


def _cmd_swift_check(args):
    from sphcourse.io.swift import check_swift_file

    problems = check_swift_file(args.file, params=args.params)
    against = f" (with {args.params})" if args.params else ""
    if not problems:
        print(f"{args.file}: OK{against}: SWIFT's planetary reader finds everything it needs")
        return 0
    print(f"{args.file}: {len(problems)} problem(s){against}")
    for p in problems:
        print(f"  {p}")
    return 1


def _cmd_swift_export(args):
    import warnings

    from sphcourse.io.swift import (
        SwiftExportWarning,
        check_swift_file,
        swift_commands,
        swift_parameter_file,
        write_swift_ics,
    )
    from sphcourse.scenes import make_scene

    out = Path(args.outdir)
    if out.exists() and (not out.is_dir() or any(out.iterdir())) and not args.overwrite:
        raise ValueError(f"output folder {out} already holds files; choose another or pass --overwrite")
    if args.threads < 1:
        raise ValueError(f"--threads must be a positive integer, got {args.threads}")
    scene = make_scene(args.scene, _parse_settings(args.set))
    if scene.particles.dim != 3:
        raise ValueError(f"SWIFT export needs a 3-D scene; {args.scene!r} is {scene.particles.dim}-D")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", SwiftExportWarning)
        ics = write_swift_ics(scene, out / f"{args.scene}.hdf5", overwrite=args.overwrite)
    for w in caught:
        print(f"warning: {w.message}", file=sys.stderr)
    params = out / f"{args.scene}.yml"
    swift_parameter_file(ics, params, scene=scene, threads=args.threads, overwrite=args.overwrite)
    problems = check_swift_file(ics.path, params=params)
    if problems:                     # the writer's own output: a bug, not the user's
        print(f"error: {ics.path} fails its own check:", file=sys.stderr)
        for p in problems:
            print(f"  {p}", file=sys.stderr)
        return 1
    cmds = swift_commands(ics, params.name, threads=args.threads)
    print(f"wrote {ics.path} ({ics.n} particles, box {ics.box_size:.4g} m) and {params}")
    print(f"build SWIFT:  {cmds['configure']} && make -j")
    print(f"run (1 node): cd {out} && {cmds['run']}")
    print(f"run (MPI):    cd {out} && {cmds['run_mpi']}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``python -m sphcourse``, one sub-command per command above."""
    parser = argparse.ArgumentParser(prog="python -m sphcourse",
                                     description="sphcourse: the SPH lab course's tools.")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("list", help="list the built-in scenes")
    p.set_defaults(func=_cmd_list)
    p = sub.add_parser("run", help="run a scene and write its results")
    p.add_argument("scene", nargs="?", help="scene name (see: python -m sphcourse list)")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="override a scene parameter (repeatable)")
    p.add_argument("--output", metavar="DIR", help="folder for the results")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output folder")
    p.add_argument("--checkpoint-every", type=int, metavar="K", default=None,
                   help="write a checkpoint of the whole state every K steps to DIR/checkpoints/ "
                        "(and DIR/run.json), so that --resume DIR can continue the run")
    p.add_argument("--snapshot-every", type=int, metavar="K", default=None, dest="snapshot_every",
                   help="deprecated name of --checkpoint-every (it never wrote snapshots)")
    p.add_argument("--resume", metavar="DIR", default=None,
                   help="continue an interrupted run from its last checkpoint in DIR")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="show a progress bar with an ETA on stderr (default: when stderr is a terminal)")
    p.set_defaults(func=_cmd_run)
    p = sub.add_parser("student-notebooks",
                       help="write student versions of the notebooks (solutions removed, outputs cleared)")
    p.add_argument("outdir", type=Path, help="folder to write the student notebooks into")
    p.add_argument("--source", type=Path, default=None,
                   help="folder holding the instructor notebooks (default: the course's notebooks/)")
    p.add_argument("--zip", type=Path, default=None, metavar="FILE",
                   help="also write every student notebook (and a README) into this zip")
    p.set_defaults(func=_cmd_student)
    p = sub.add_parser("make-planet", help="write a Jupiter-like polytrope as a Planet file")
    p.add_argument("n", type=int, help="number of particles wanted (the SEA method may add a few)")
    p.add_argument("outdir", type=Path, help="folder for PlanetNNNN.dat")
    p.add_argument("--method", choices=["sea", "lattice"], default="sea",
                   help="particle placement (default: stretched equal-area shells)")
    p.add_argument("--seed", type=int, default=0, help="random seed of the placement")
    p.add_argument("--overwrite", action="store_true", help="replace an existing file")
    p.set_defaults(func=_cmd_planet)
    p = sub.add_parser("figures", help="write a project's report figures (PDF + PNG) and movies")
    p.add_argument("project", choices=["project1", "project2"], help="which project's figures")
    p.add_argument("outdir", type=Path, help="folder for the figures, movies and manifest.json")
    p.add_argument("--no-stamp", dest="stamp", action="store_false",
                   help="do not draw the provenance line under each figure (it stays in the metadata)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace this set's files in a folder that already holds files")
    p.add_argument("--quick", action="store_true",
                   help="project2: shortened runs, a preview of the layout (not for a report)")
    p.add_argument("--run", action="append", type=Path, metavar="DIR", default=None,
                   help="draw the figures from your saved run folder DIR (from `run --output DIR` or "
                        "save_run; repeatable; a folder of run folders counts as each) instead of the "
                        "course's reference runs")
    p.set_defaults(func=_cmd_figures)
    p = sub.add_parser("swift-export",
                       help="write a 3-D scene as SWIFT initial conditions and a SWIFT parameter file")
    p.add_argument("scene", help="scene name (see: python -m sphcourse list)")
    p.add_argument("outdir", type=Path, help="folder for SCENE.hdf5 and SCENE.yml")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="override a scene parameter (repeatable)")
    p.add_argument("--threads", type=int, default=16,
                   help="threads per node in the printed run commands (default 16)")
    p.add_argument("--overwrite", action="store_true", help="replace files in a folder that holds files")
    p.set_defaults(func=_cmd_swift_export)
    p = sub.add_parser("swift-check", help="check a SWIFT initial-conditions file (exit 1 on problems)")
    p.add_argument("file", type=Path, help="the HDF5 initial-conditions file")
    p.add_argument("--params", type=Path, default=None, metavar="PARAMS.yml",
                   help="the SWIFT parameter file of the run: also check the materials it enables")
    p.set_defaults(func=_cmd_swift_check)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line ``argv`` (default: ``sys.argv[1:]``); return the exit code.

    0 on success; 1 when the simulation went unstable (or ``swift-check`` found problems);
    2 for an error in the command.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    from sphcourse.solver.engine import SimulationUnstable

    try:
        return args.func(args)
    except SimulationUnstable as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except (ValueError, TypeError, FileNotFoundError, FileExistsError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

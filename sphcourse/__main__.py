"""Command line: ``python -m sphcourse <command> ...``.

Commands
--------
list
    Print every built-in scene with a one-line description.
run SCENE [--set name=value ...] --output DIR [--overwrite] [--checkpoint-every K] [--progress] [--plot]
        [--force]
    Run a scene; write the run folder DIR (:mod:`sphcourse.course.run_folder`):
    DIR/final.npz, DIR/summary.json and DIR/history.csv (energies, momentum and angular
    momentum at every step); with --plot also DIR/profiles.png (3-D: also
    DIR/PlanetNNNN.dat; a scene that keeps snapshots, e.g. ``--set snapshot_every=2``:
    also DIR/snapshots.npz). The figure is drawn on request because matplotlib takes
    longer to load than the manual's whole shock-tube run.
    The data (final state, history, summary) are written first; what is derived from
    them (L1 errors, oscillation measure, profiles.png, the Planet file) afterwards, and a
    failure there is reported on stderr and in summary.json's ``analysis_errors``, with
    exit code 0 and the data kept.
    With --checkpoint-every K a checkpoint of the whole state is written every K steps
    to DIR/checkpoints/ (``--snapshot-every`` is a deprecated name of the same option);
    a run that goes unstable writes its last good state to DIR/last_good.npz and the
    cause to DIR/unstable.json.
run --resume DIR
    Continue an interrupted run from its last checkpoint (same result as an
    uninterrupted run, bit for bit).
student-notebooks OUTDIR [--source DIR] [--zip FILE] [--overwrite]
    Write student versions of the notebooks (solutions removed, outputs cleared, the
    book's MyST markup as plain Markdown) into OUTDIR; with --zip also all of them as one
    zip. Notebooks of the same names already in OUTDIR are replaced only with --overwrite.
make-planet N OUTDIR [--method sea|lattice] [--overwrite] [--force]
    Write a Jupiter-like n = 1 polytrope of about N particles as OUTDIR/PlanetNNNN.dat.
figures project1|project2 OUTDIR [--run DIR ...] [--no-stamp] [--overwrite] [--quick (project2)]
    Write a project's report figures (PDF + 300 dpi PNG, provenance in their metadata
    and stamped under each), its movies (mp4 + GIF), results.md and manifest.json: from
    the course's reference runs, or with --run from the saved run folder(s) DIR (yours;
    the figures a saved run cannot give are skipped, each with a line saying which run would).
swift-export SCENE OUTDIR [--set name=value ...] [--threads N] [--swift PATH] [--overwrite] [--force]
    Write a 3-D scene as SWIFT initial conditions (OUTDIR/SCENE.hdf5) and its SWIFT
    parameter file (OUTDIR/SCENE.yml); print the configure and run command lines. The run
    lines call the SWIFT binary PATH (absolute; default: ``swift`` found on PATH, else a
    placeholder to replace, with a line saying that SWIFT was not found).
swift-check FILE [--params PARAMS.yml]
    Check a SWIFT initial-conditions file (and, given the parameter file, that it enables
    every material in the file: for material 0 the only guard, SWIFT itself does not
    check it); exit 0 if SWIFT can read it, 1 with a list of problems.
refresh-outputs [NOTEBOOK ...] [--timeout S]
    Execute each notebook (default: every notebook of the course's notebooks/) in its
    folder as the tests do and write it back storing the sanitised text output and the
    execution count of the cells tagged ``nbval-check-output`` (the ones nbval compares),
    every other cell cleared (:mod:`sphcourse.course.refresh_outputs`); print the cells
    stored. A notebook that fails to execute is left as it was (exit 1).

Output folders
--------------
Every command that writes follows the rules of :mod:`sphcourse.io.output_folder`: it
only ever creates, replaces or deletes files it wrote itself. The current folder, a
folder above it, the home folder and ``/`` are refused as output folders. A run folder
is one run: ``--overwrite`` replaces the files of a previous run (recognised by its
``summary.json``, ``run.json`` or ``unstable.json``) and nothing else; a folder holding
other files is refused with their names. One command per folder at a time (a second is
refused with the first's pid); the folder is created, test-written and its free space
compared with an estimate before anything runs; results are moved in file by file, so
a file added meanwhile is kept; scratch files are removed on every exit (Ctrl-C and
SIGTERM included), and what a killed run left is removed by the next run on the folder.

Memory
------
``run``, ``make-planet`` and ``swift-export`` estimate the memory a scene needs before
allocating it (:mod:`sphcourse.solver.resources`) and refuse, with the estimate and the
available memory, a scene that does not fit; ``--force`` goes ahead anyway.

Exit codes
----------
0 success; 2 an error in the command or its inputs (the library's own input-error
classes: an unknown scene or parameter, a malformed value, a refused output folder, a
bad Planet file or run folder, ...), with a one-line message and nothing written;
1 a run that went unstable, ``swift-check`` finding problems, a failing disk (full,
read-only, permissions) during the work, or an internal error: a bug, printed with its
traceback and a line asking to report it; 130 interrupted (Ctrl-C); 128 + N ended by
signal N (SIGTERM: 143).
"""
from __future__ import annotations

import argparse
import errno
import json
import os
import sys
from pathlib import Path
from types import SimpleNamespace

#: what an internal error (a bug) asks the user to do
BUG_REPORT = ("this is an internal error of sphcourse (a bug), not a problem with your command or your "
              "files: please report it with the command you ran and the traceback above")
#: OSErrors of the disk or the permissions: reported in one line, not as a bug
_ENVIRONMENT_ERRNOS = frozenset(getattr(errno, n) for n in ("ENOSPC", "EDQUOT", "EROFS", "EACCES", "EPERM",
                                                             "EIO", "EFBIG") if hasattr(errno, n))


class UsageError(ValueError):
    """An error in the command line itself: a malformed option, options that contradict each other."""


def is_input_error(exc: BaseException) -> bool:
    """Whether ``exc`` is one of the library's own input errors (exit code 2).

    Those are :class:`UsageError` and every subclass of ValueError that sphcourse
    defines (SceneError, PlanetFileError, RunFolderError, OutputFolderError, ...); a
    plain ValueError, TypeError, KeyError, ... raised anywhere is a bug.

    Parameters
    ----------
    exc : BaseException

    Returns
    -------
    bool
    """
    if isinstance(exc, UsageError):
        return True
    return any(issubclass(c, ValueError) and c is not ValueError
               and c.__module__.split(".")[0] == "sphcourse" for c in type(exc).__mro__)


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split("\n"))


def _default_source():
    here = Path(__file__).resolve().parent.parent / "notebooks"
    return here if here.is_dir() else Path("notebooks")


def _report_folder(folder, opening: bool = True) -> None:
    """Tell the user (stderr) what opening (or writing into) the output folder did besides the obvious."""
    if opening and folder.stale_pid is not None:
        print(f"note: output folder {folder.path} was locked by pid {folder.stale_pid}, which is no longer "
              "running; its lock is taken over", file=sys.stderr)
    if opening and folder.removed_debris:
        print(f"note: removed what an interrupted run left in or beside {folder.path}: "
              + ", ".join(p.name for p in folder.removed_debris), file=sys.stderr)
    if opening and folder.replaced:
        print("note: --overwrite: removed the previous run's " + ", ".join(p.name for p in folder.replaced),
              file=sys.stderr)
    for note in folder.notes:
        print(f"warning: {note}", file=sys.stderr)
    folder.notes = []


def _student_sources(source: Path) -> list[str]:
    """The notebook names of the source folder; a UsageError if it holds none."""
    names = sorted(p.name for p in source.glob("*.ipynb") if not p.name.startswith(".")) \
        if source.is_dir() else []
    if not names:
        raise UsageError(f"no notebooks found in {source}" + ("" if source.is_dir() else " (no such folder)"))
    return names


def _check_zip(path: Path | None, overwrite: bool) -> None:
    from sphcourse.io.output_folder import OutputFolderExists

    if path is None:
        return
    if path.is_dir():
        raise OutputFolderExists(f"--zip {path} is a folder; give the name of the zip file to write")
    if path.exists() and not overwrite:
        raise OutputFolderExists(f"{path} exists; it is kept (pass --overwrite to replace it)")


def _cmd_student(args):
    from sphcourse.course.student import write_student_notebooks, write_student_zip
    from sphcourse.io.output_folder import FolderRules, OutputFolder, OutputFolderExists

    source = Path(args.source or _default_source())
    names = _student_sources(source)
    if Path(os.path.abspath(args.outdir)).resolve() == source.resolve():
        raise UsageError(f"the output folder {args.outdir} is the source folder: the student versions would "
                         "replace the notebooks they are made from; choose another folder")
    _check_zip(args.zip, args.overwrite)
    rules = FolderRules(what="set of student notebooks", own=lambda p: p.is_file() and p.suffix == ".ipynb",
                        empty_unless_overwrite=False,
                        extra_debris=lambda f: [p for p in f.glob("*.ipynb.tmp") if p.is_file()])
    with OutputFolder(args.outdir, rules, overwrite=args.overwrite) as folder:
        _report_folder(folder)
        clash = [n for n in names if (folder.path / n).exists() or (folder.path / n).is_symlink()]
        if clash and not args.overwrite:
            raise OutputFolderExists(f"{folder.path} already holds {', '.join(clash[:5])}"
                                     + (f" and {len(clash) - 5} more" if len(clash) > 5 else "")
                                     + "; they are kept: choose another folder, or pass --overwrite to "
                                       "replace them with fresh student versions (edits in them are lost)")
        written = write_student_notebooks(folder.path, source)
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
    """``--set name=value`` items as {name: value text}; a UsageError for a malformed or repeated one.

    The name is what stands before the first ``=``, without surrounding blanks; the value
    is everything after it, as typed (the scene parses it by its parameter's type).
    """
    settings = {}
    for item in items or []:
        key, eq, value = item.partition("=")
        key = key.strip()
        if not eq or not key:
            raise UsageError(f"--set expects name=value, got {item!r}")
        if key in settings:
            raise UsageError(f"parameter {key!r} is set twice")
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


def _write_unstable(folder, exc):
    """Write the last good state of a run that went bad, and why, into the output folder."""
    import numpy as np

    scratch = folder.scratch()
    np.savez(scratch / "last_good.npz", step=exc.step - 1, **exc.last_good)
    (scratch / "unstable.json").write_text(json.dumps(_jsonable({
        "step": exc.step, "t": exc.t, "quantity": exc.quantity, "problem": exc.problem,
        "particles": list(exc.particles)[:100], "n_bad_particles": len(exc.particles),
        "cause": exc.cause, "message": str(exc)}), indent=2) + "\n")
    folder.commit(scratch, last=("unstable.json",))


def _deprecated_checkpoint_flag(args):
    """Map the old ``--snapshot-every K`` onto ``--checkpoint-every K``, saying so on stderr."""
    old = getattr(args, "snapshot_every", None)
    if old is None:
        return
    if args.checkpoint_every is not None and args.checkpoint_every != old:
        raise UsageError(f"--snapshot-every {old} and --checkpoint-every {args.checkpoint_every} disagree; "
                         "give only --checkpoint-every")
    print("warning: --snapshot-every is deprecated: it sets the checkpoint interval; "
          "use --checkpoint-every", file=sys.stderr)
    args.checkpoint_every = old


def _resume_plan(args):
    """What ``run --resume DIR`` continues: read from DIR/run.json; nothing written."""
    from sphcourse.scenes import make_scene

    if args.scene or args.set or args.output or args.checkpoint_every:
        raise UsageError("--resume DIR takes the scene, its settings and the checkpoint interval "
                         "from DIR/run.json; give no scene, --set, --output or --checkpoint-every")
    out = Path(args.resume)
    if not (out / "run.json").is_file():
        raise UsageError(f"{out} holds no resumable run (no run.json; start runs with --checkpoint-every K)")
    if (out / "summary.json").exists():
        raise UsageError(f"the run in {out} has already finished (summary.json); nothing to resume")
    try:
        saved = json.loads((out / "run.json").read_text(encoding="utf-8"))
        scene_name, settings = saved["scene"], saved["settings"]
        every = saved.get("checkpoint_every", saved.get("snapshot_every"))   # (the old key)
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as exc:
        raise UsageError(f"{out / 'run.json'} cannot be read ({type(exc).__name__}): not the record of a "
                         "sphcourse run") from None
    return SimpleNamespace(out=out, name=scene_name, settings=settings, every=every, resume=True,
                           scene=make_scene(scene_name, settings, force=args.force))


def _run_plan(args):
    """The checked ``run`` command: output folder, scene, settings, checkpoints; nothing written."""
    from sphcourse.scenes import make_scene

    _deprecated_checkpoint_flag(args)
    if args.resume is not None:
        return _resume_plan(args)
    if not args.scene or not args.output:
        raise UsageError("run needs a SCENE and --output DIR (or --resume DIR)")
    settings = _parse_settings(args.set)
    every = args.checkpoint_every
    if every is not None and every < 1:
        raise UsageError(f"--checkpoint-every must be a positive integer, got {every}")
    return SimpleNamespace(out=Path(args.output), name=args.scene, settings=settings, every=every,
                           resume=False, scene=make_scene(args.scene, settings, force=args.force))


def _readable_checkpoint(directory, latest_checkpoint):
    """The newest readable checkpoint; each one skipped, and none at all, said on one line."""
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        found = latest_checkpoint(directory)
    for w in caught:
        print(f"warning: {w.message}", file=sys.stderr)
    if found is None:
        print(f"warning: no readable checkpoint in {directory}: the run starts from the beginning",
              file=sys.stderr)
    return found


def _simulate(plan, folder, progress):
    """Run the scene of ``plan`` (checkpoints into the folder); an unstable run's last good state is kept."""
    from sphcourse.solver.engine import Checkpoints, SimulationUnstable, latest_checkpoint, run

    out = folder.path
    resume_from = _readable_checkpoint(out / "checkpoints", latest_checkpoint) if plan.resume else None
    checkpoints = Checkpoints(out / "checkpoints", plan.every) if plan.every else None
    bar, update = _progress_bar(plan.scene, progress if progress is not None else sys.stderr.isatty())
    if resume_from is not None:
        print(f"resuming {plan.name} from {resume_from.name}", file=sys.stderr)
    try:
        result = run(plan.scene, progress=update, checkpoints=checkpoints, resume=resume_from)
    except SimulationUnstable as exc:
        if bar is not None:
            bar.close()
        _write_unstable(folder, exc)
        raise SimulationUnstable(exc.step, exc.t, exc.quantity, exc.particles, exc.problem,
                                 exc.cause + f". The last good state (step {exc.step - 1}) is in "
                                 f"{out / 'last_good.npz'}, the details in {out / 'unstable.json'}",
                                 exc.last_good) from None
    finally:
        if bar is not None:
            bar.close()
    return result, resume_from


def _outcome_line(out):
    """A collision's outcome (``summary["outcome"]``) in one line."""
    def val(key, scale, fmt, unit):
        return "undefined" if out[key] is None else f"{out[key] / scale:{fmt}}{unit}"

    spin = "none" if out["remnant_spin_period"] is None and out["remnant_radius"] is not None \
        else val("remnant_spin_period", 3600, ".3g", " h")
    return (f"outcome at t = {out['t'] / 3600:.3g} h: bound {out['bound_mass_fraction']:.4f}, disk "
            f"{out['disk_mass_fraction']:.4f}, escaping {out['escaping_mass_fraction']:.4f} of the mass; "
            f"remnant radius {val('remnant_radius', 1e3, '.4g', ' km')}, spin period {spin}, oblateness "
            f"{val('remnant_oblateness', 1, '.3g', '')} (summary.json: outcome)")


def _report_run(plan, result, summary, folder):
    """What a finished run printed: steps, drift, L1 errors, and what could not be derived (stderr)."""
    print(f"{plan.scene.name}: {result.steps} steps to t = {result.t:.4g} in {result.wall_time:.3f} s; "
          f"energy drift {result.energy_drift():.2e}")
    errs = summary.get("l1_errors")
    where = f" over {summary['comparison_window_text']}" if summary.get("comparison_window_text") else ""
    if errs:
        print(f"L1 errors{where}: " + ", ".join(f"{k} {v:.3g}" for k, v in errs.items()))
    elif summary.get("l1_errors_reason"):
        print(f"L1 errors: none ({summary['l1_errors_reason']}); null in summary.json")
    if summary.get("outcome"):
        print(_outcome_line(summary["outcome"]))
    if summary.get("oscillation_measure_v_reason"):
        print(f"oscillation measure: undefined ({summary['oscillation_measure_v_reason']}); null in "
              "summary.json")
    for name, err in summary.get("analysis_errors", {}).items():
        print(f"warning: {name} could not be computed ({err}); the run's data are written, the failure is "
              f"recorded in {folder.path / 'summary.json'} under analysis_errors", file=sys.stderr)
    print(f"wrote {folder.path}/: " + ", ".join(sorted(folder.written)))


def _cmd_run(args):
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
    from sphcourse.course.run_folder import (
        estimate_run_bytes,
        run_folder_rules,
        run_summary,
        write_run_folder,
    )
    from sphcourse.io.output_folder import OutputFolder

    plan = _run_plan(args)
    done = len(list((plan.out / "checkpoints").glob("checkpoint_*.npz"))) if plan.resume else 0
    need, what = estimate_run_bytes(plan.scene, plan.every, done)
    with OutputFolder(plan.out, run_folder_rules(), overwrite=args.overwrite, resume=plan.resume,
                      need_bytes=need, need_what=what) as folder:
        _report_folder(folder)
        if plan.every and not plan.resume:
            folder.write_text("run.json", json.dumps(
                {"scene": plan.name, "settings": plan.settings, "checkpoint_every": plan.every,
                 "sphcourse": __import__("sphcourse").__version__}, indent=2) + "\n")
        result, resume_from = _simulate(plan, folder, args.progress)
        summary = run_summary(result, settings=plan.settings, analysis=False)
        if resume_from is not None:
            summary["resumed_from"] = resume_from.name
        write_run_folder(folder, result, summary, plot=args.plot)
        _report_folder(folder, opening=False)
        _report_run(plan, result, summary, folder)
    return 0


def _planet_rules():
    import re

    from sphcourse.io.output_folder import FolderRules

    name, tmp = re.compile(r"Planet\d+\.dat"), re.compile(r"\.Planet\d+\.dat\.[a-z0-9_]{8}")
    return FolderRules(what="Planet file", own=lambda p: p.is_file() and bool(name.fullmatch(p.name)),
                       empty_unless_overwrite=False,
                       extra_debris=lambda f: [p for p in f.iterdir()
                                               if tmp.fullmatch(p.name) and p.is_file()])


def _cmd_planet(args):
    from sphcourse.io.output_folder import OutputFolder, OutputFolderExists
    from sphcourse.io.planet_file import write_planet
    from sphcourse.scenes.initial_conditions import make_planet

    if args.n < 100:
        raise UsageError(f"n must be an integer >= 100, got {args.n}")
    need = 250 * args.n + 4096
    with OutputFolder(args.outdir, _planet_rules(), overwrite=args.overwrite, need_bytes=need,
                      need_what=f"a Planet file of {args.n} particles (about 230 bytes each)") as folder:
        _report_folder(folder)
        planet = make_planet(args.n, method=args.method, seed=args.seed, force=args.force)
        out = folder.path / f"Planet{planet.n}.dat"
        if out.exists() or out.is_symlink():
            if out.is_symlink() or not out.is_file():
                raise OutputFolderExists(f"{out} exists and is not a file; it is kept")
            if not args.overwrite:
                raise OutputFolderExists(f"{out} exists; it is kept (pass --overwrite to replace it)")
        write_planet(planet, out, overwrite=True,
                     comment=f"sphcourse {__import__('sphcourse').__version__}: n=1 polytrope, "
                             f"M = 1.90e27 kg, R = 7.1492e7 m, placement {args.method}, seed {args.seed}")
    print(f"wrote {out} ({planet.n} particles, radius {planet.radius():.4g} m)")
    return 0


def _figure_rules(outdir: Path):
    """The figure commands' folder rules: their own files are those of the sets and of a manifest there."""
    from sphcourse.course.figures import FIGURE_SETS
    from sphcourse.io.output_folder import FolderRules

    names = {"manifest.json"}.union(*(fs.files() for fs in FIGURE_SETS.values()))
    try:
        manifest = json.loads((outdir / "manifest.json").read_text(encoding="utf-8"))
        names.update(f for o in manifest.get("outputs", []) for f in o.get("files", []) if isinstance(f, str))
    except (OSError, UnicodeDecodeError, ValueError, AttributeError, TypeError):
        pass
    return FolderRules(what="figure set", own=lambda p: p.is_file() and p.name in names)


def _cmd_figures(args):
    import matplotlib

    matplotlib.use("Agg")

    from sphcourse.course.figures import timed
    from sphcourse.io.output_folder import OutputFolder

    if args.quick and args.run is not None:
        raise UsageError("--quick shortens the course's reference runs; with --run the figures come from "
                         "your saved runs as they are: leave out --quick")
    if args.quick and args.project == "project1":
        raise UsageError("--quick shortens Project 2's runs only; Project 1's figures always come from the "
                         "complete runs of the lab, which take seconds: leave out --quick")
    with OutputFolder(args.outdir, _figure_rules(args.outdir), overwrite=args.overwrite) as folder:
        _report_folder(folder)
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

    for path, what in ((args.file, "file"), (args.params, "parameter file")):
        if path is not None and not Path(path).is_file():
            raise UsageError(f"no such {what}: {path}")
    problems = check_swift_file(args.file, params=args.params)
    against = f" (with {args.params})" if args.params else ""
    if not problems:
        print(f"{args.file}: OK{against}: SWIFT's planetary reader finds everything it needs")
    else:
        print(f"{args.file}: {len(problems)} problem(s){against}")
        for p in problems:
            print(f"  {p}")
    if args.params is None:
        print("not checked without --params PARAMS.yml: that the run's parameter file enables every "
              "material in the file (SWIFT does not check material 0, the ideal gas, not even a build "
              "with --enable-debugging-checks: this check is the only guard)")
    return 1 if problems else 0


def _swift_binary(given):
    """The SWIFT binary for the printed run lines, and a line saying where it came from.

    ``--swift PATH`` as an absolute path (a folder is refused; a path that is not an
    executable file here is kept, with a note: SWIFT may run on another machine), else
    ``swift`` found on PATH, else ``None`` (the run lines then show a placeholder).
    """
    import shutil

    from sphcourse.io.swift import SWIFT_PLACEHOLDER

    if given is not None:
        binary = Path(os.path.abspath(Path(given).expanduser()))
        if binary.is_dir():
            hint = f": did you mean {binary / 'swift'}?" if (binary / "swift").is_file() else ""
            raise UsageError(f"--swift must be the SWIFT binary, not a folder: {binary}{hint}")
        if binary.is_file() and os.access(binary, os.X_OK):
            return binary, f"SWIFT: {binary}"
        return binary, (f"SWIFT: {binary} (not an executable file here: fine if SWIFT is built "
                        "there later or runs on another machine)")
    found = shutil.which("swift")
    if found is None:
        return None, (f"SWIFT was not found on PATH: replace {SWIFT_PLACEHOLDER} in the run lines "
                      "by the path of your SWIFT binary, or give --swift PATH")
    binary = Path(os.path.abspath(found))
    return binary, (f"SWIFT: {binary} (found on PATH; check that it is the SPH code SWIFT, not "
                    "another program of that name, or give --swift PATH)")


def _cmd_swift_export(args):
    import shlex
    import warnings

    from sphcourse.io.output_folder import FolderRules, OutputFolder
    from sphcourse.io.swift import (
        SwiftExportWarning,
        check_swift_file,
        swift_commands,
        swift_parameter_file,
        write_swift_ics,
    )
    from sphcourse.scenes import make_scene

    if args.threads < 1:
        raise UsageError(f"--threads must be a positive integer, got {args.threads}")
    binary, where = _swift_binary(args.swift)
    scene = make_scene(args.scene, _parse_settings(args.set), force=args.force)
    if scene.particles.dim != 3:
        raise UsageError(f"SWIFT export needs a 3-D scene; {args.scene!r} is {scene.particles.dim}-D")
    names = {f"{args.scene}.hdf5", f"{args.scene}.yml"}
    rules = FolderRules(what="SWIFT export", own=lambda p: p.is_file() and p.name in names)
    with OutputFolder(args.outdir, rules, overwrite=args.overwrite) as folder:
        _report_folder(folder)
        out = folder.path
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", SwiftExportWarning)
            ics = write_swift_ics(scene, out / f"{args.scene}.hdf5", overwrite=args.overwrite)
        for w in caught:
            print(f"warning: {w.message}", file=sys.stderr)
        params = out / f"{args.scene}.yml"
        swift_parameter_file(ics, params, scene=scene, threads=args.threads, swift=binary,
                             overwrite=args.overwrite)
    problems = check_swift_file(ics.path, params=params)
    if problems:                     # the writer's own output: a bug, not the user's
        print(f"error: {ics.path} fails its own check:", file=sys.stderr)
        for p in problems:
            print(f"  {p}", file=sys.stderr)
        return 1
    gravity = any(e.name == "self_gravity" for e in scene.effects)
    cmds = swift_commands(ics, params.name, threads=args.threads, self_gravity=gravity, swift=binary)
    folder = shlex.quote(os.path.abspath(out))
    print(f"wrote {ics.path} ({ics.n} particles, box {ics.box_size:.4g} m) and {params}")
    print(where)
    print(f"build SWIFT:  {cmds['configure']} && make -j")
    print(f"run (1 node): cd {folder} && {cmds['run']}")
    print(f"run (MPI):    cd {folder} && {cmds['run_mpi']}")
    return 0


def _cmd_refresh_outputs(args):
    from sphcourse.course.refresh_outputs import notebook_paths, refresh_notebooks

    if not args.timeout > 0:
        raise UsageError(f"--timeout must be a positive number of seconds, got {args.timeout}")
    failures = refresh_notebooks(notebook_paths(args.notebooks), timeout=args.timeout)
    return 1 if failures else 0


def _add_refresh_parser(sub):
    """The ``refresh-outputs`` sub-command's arguments."""
    p = sub.add_parser("refresh-outputs",
                       help="execute notebooks and store the output of their nbval-check-output cells only")
    p.add_argument("notebooks", nargs="*", type=Path, metavar="NOTEBOOK",
                   help="notebooks to refresh (default: every notebook of the course's notebooks/)")
    p.add_argument("--timeout", type=float, default=300.0, metavar="S",
                   help="seconds a cell may run (default 300, as the book build)")
    p.set_defaults(func=_cmd_refresh_outputs)


def _add_run_parser(sub):
    """The ``run`` sub-command's arguments."""
    p = sub.add_parser("run", help="run a scene and write its results")
    p.add_argument("--force", action="store_true",
                   help="go ahead even when the estimated memory exceeds the available memory")
    p.add_argument("scene", nargs="?", help="scene name (see: python -m sphcourse list)")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="override a scene parameter (repeatable)")
    p.add_argument("--output", metavar="DIR", help="folder for the results")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the files of a previous run in DIR (never any other file)")
    p.add_argument("--checkpoint-every", type=int, metavar="K", default=None,
                   help="write a checkpoint of the whole state every K steps to DIR/checkpoints/ "
                        "(and DIR/run.json), so that --resume DIR can continue the run")
    p.add_argument("--snapshot-every", type=int, metavar="K", default=None, dest="snapshot_every",
                   help="deprecated name of --checkpoint-every (it never wrote snapshots)")
    p.add_argument("--resume", metavar="DIR", default=None,
                   help="continue an interrupted run from its last checkpoint in DIR")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="show a progress bar with an ETA on stderr (default: when stderr is a terminal)")
    p.add_argument("--plot", action="store_true",
                   help="also draw DIR/profiles.png (matplotlib: longer than the shock tube's whole run)")
    p.set_defaults(func=_cmd_run)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``python -m sphcourse``, one sub-command per command above."""
    parser = argparse.ArgumentParser(prog="python -m sphcourse",
                                     description="sphcourse: the SPH lab course's tools.")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("list", help="list the built-in scenes")
    p.set_defaults(func=_cmd_list)
    _add_run_parser(sub)
    p = sub.add_parser("student-notebooks",
                       help="write student versions of the notebooks (solutions removed, outputs cleared)")
    p.add_argument("outdir", type=Path, help="folder to write the student notebooks into")
    p.add_argument("--source", type=Path, default=None,
                   help="folder holding the instructor notebooks (default: the course's notebooks/)")
    p.add_argument("--zip", type=Path, default=None, metavar="FILE",
                   help="also write every student notebook (and a README) into this zip")
    p.add_argument("--overwrite", action="store_true",
                   help="replace notebooks of the same names (and the zip) already there")
    p.set_defaults(func=_cmd_student)
    p = sub.add_parser("make-planet", help="write a Jupiter-like polytrope as a Planet file")
    p.add_argument("--force", action="store_true",
                   help="go ahead even when the estimated memory exceeds the available memory")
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
                   help="project2 only: shortened runs, a preview of the layout (not for a report); "
                        "refused for project1, whose runs are short already")
    p.add_argument("--run", action="append", type=Path, metavar="DIR", default=None,
                   help="draw the figures from your saved run folder DIR (from `run --output DIR` or "
                        "save_run; repeatable; a folder of run folders counts as each) instead of the "
                        "course's reference runs")
    p.set_defaults(func=_cmd_figures)
    p = sub.add_parser("swift-export",
                       help="write a 3-D scene as SWIFT initial conditions and a SWIFT parameter file")
    p.add_argument("--force", action="store_true",
                   help="go ahead even when the estimated memory exceeds the available memory")
    p.add_argument("scene", help="scene name (see: python -m sphcourse list)")
    p.add_argument("outdir", type=Path, help="folder for SCENE.hdf5 and SCENE.yml")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="override a scene parameter (repeatable)")
    p.add_argument("--threads", type=int, default=16,
                   help="threads per node in the printed run commands (default 16)")
    p.add_argument("--swift", metavar="PATH", default=None,
                   help="the SWIFT binary the printed run commands call (default: swift found on "
                        "PATH; printed as an absolute path)")
    p.add_argument("--overwrite", action="store_true", help="replace files in a folder that holds files")
    p.set_defaults(func=_cmd_swift_export)
    p = sub.add_parser("swift-check", help="check a SWIFT initial-conditions file (exit 1 on problems)")
    p.add_argument("file", type=Path, help="the HDF5 initial-conditions file")
    p.add_argument("--params", type=Path, default=None, metavar="PARAMS.yml",
                   help="the SWIFT parameter file of the run: also check the materials it enables")
    p.set_defaults(func=_cmd_swift_check)
    _add_refresh_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line ``argv`` (default: ``sys.argv[1:]``); return the exit code.

    0 on success; 2 for an error in the command or its inputs (one of the library's own
    input-error classes, :func:`is_input_error`): one line on stderr; 1 when the simulation
    went unstable (or ``swift-check`` found problems), when the disk failed during the work
    (full, read-only, no permission: one line), or for an internal error (a bug): its
    traceback and a line asking to report it; 130 after Ctrl-C. SIGTERM ends a command
    with its scratch files removed and exit code 143.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    from sphcourse.solver.errors import SimulationUnstable

    try:
        return args.func(args)
    except SimulationUnstable as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted: scratch files removed; what was written before is kept", file=sys.stderr)
        return 130
    except Exception as exc:
        return _failed(exc)


def _failed(exc: Exception) -> int:
    """Report an exception that ended a command; its exit code (see :func:`main`)."""
    import traceback

    if is_input_error(exc):
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return 2
    if isinstance(exc, OSError) and exc.errno in _ENVIRONMENT_ERRNOS:
        print(f"error: {_one_line(exc)} (a problem with the disk or the permissions, not with sphcourse; "
              "the files written before are kept)", file=sys.stderr)
        return 1
    traceback.print_exception(type(exc), exc, exc.__traceback__)
    print(f"error: {BUG_REPORT}", file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())

r"""Run folders: a finished run on disk, written by ``python -m sphcourse run`` or :func:`save_run`.

A run folder holds

* ``final.npz``: the time ``t`` and the final fields ``x, v, m, rho, p, e, h`` (and
  ``phi`` when the run has self-gravity);
* ``summary.json``: :meth:`~sphcourse.solver.engine.RunResult.summary` (the scene with
  its effects, steps, timings, conservation diagnostics) and the comparison with the
  exact solution (``l1_errors``, ``oscillation_measure_v``, ``comparison_window``: where
  the exact solution holds at the end of the run, ``comparison_window_text``;
  ``oscillation_measure_v`` is null where it is undefined, with the reason in
  ``oscillation_measure_v_reason``, and ``l1_errors`` null with ``l1_errors_reason``
  where no part of the tube is left), ``analysis_errors`` (each derived quantity or file
  that could not be computed, with its error: the data are written first, so a failed
  analysis loses nothing), ``code`` (whose code the effects are: :func:`whose_code`),
  and ``settings`` and ``author`` where they are known;
* ``history.csv``: energies, mass, momentum and angular momentum at every step;
* ``profiles.png``, when asked for (``run --plot``, ``save_run(..., plot=True)``): the final
  profiles (1-D) or the density against radius (3-D). Drawing it imports matplotlib and
  takes longer than the manual's whole shock-tube run, so it is written on request;
* ``snapshots.npz``, when the run kept snapshots (a scene's ``outputs``, e.g.
  ``--set snapshot_every=2`` for the shock tubes): their times ``t`` and each field
  stacked, one row per snapshot;
* in 3-D, the final state as a Planet file ``PlanetNNNN.dat``;
* with checkpoints, ``run.json`` and ``checkpoints/``; after an unstable run,
  ``last_good.npz`` and ``unstable.json``.

A run folder is one run: it follows the output-folder rules of
:mod:`sphcourse.io.output_folder` (:func:`run_folder_rules`), so writing a run never
touches a file that is not a run's, and replaces a previous run's files only when asked.

A student whose own numpy functions ran as effects of a library scene
(:func:`sphcourse.solver.effects.student_effect`, ``replace_effects``) saves the run
with :func:`save_run`, into the same format the command line writes::

    from sphcourse.course.run_folder import save_run
    from sphcourse.scenes import make_scene
    from sphcourse.solver.effects import replace_effects, student_effect
    from sphcourse.solver.engine import run

    scene = replace_effects(make_scene("sod-lab", snapshot_every=2),
                            {"density_summation": student_effect(density, needs=("x", "m", "h"),
                                                                 provides="rho")})
    save_run(run(scene), "myrun", author="A. Student")

and ``python -m sphcourse figures project1 report/figures/project1 --run myrun`` draws
the report's figures from it (:func:`load_run` reads it back), saying in each figure's
provenance that the run's density was the student's code.
"""
from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import TYPE_CHECKING

import numpy as np

from sphcourse.course.study import RunRecord, _jsonable
from sphcourse.io.output_folder import FolderRules, OutputFolder, format_bytes

if TYPE_CHECKING:
    from sphcourse.solver.engine import RunResult

__all__ = ["RunFolderError", "RunFolderMissing", "SavedRun", "save_run", "load_run", "find_runs",
           "run_summary", "analyse_run", "collision_outcome", "collision_outcome_history",
           "OUTCOME_HISTORY_KEYS", "write_run_folder", "whose_code", "run_folder_rules",
           "estimate_run_bytes", "FINAL_FIELDS", "RUN_FOLDER_FILES", "RUN_MANIFESTS"]

#: the fields of ``final.npz`` (those the state holds), besides the time ``t``
FINAL_FIELDS = ("x", "v", "m", "rho", "p", "e", "h", "phi")


class RunFolderError(ValueError):
    """A folder that is not a finished run folder (the message says what is missing and why)."""


class RunFolderMissing(RunFolderError, FileNotFoundError):
    """A run folder that does not exist (also a FileNotFoundError)."""


# --------------------------------------------------------------------------- whose code
def whose_code(scene: dict) -> dict:
    """Whose code the effects of a run are: the library's, a student's, or both.

    An effect is the student's when :func:`~sphcourse.solver.effects.student_effect` made
    it (its record names the ``student_function``) or when it is not one of the library's
    registered effects; every other effect is the library's.

    Parameters
    ----------
    scene : dict
        The scene's record, :meth:`Scene.describe` (``summary.json``'s ``scene``).

    Returns
    -------
    dict
        ``by`` (``"library"``, ``"student"`` or ``"student and library"``),
        ``student_effects`` and ``library_effects`` (effect names, in the scene's order),
        ``student_functions`` (effect name -> the function's name and signature) and
        ``replaced`` (library effect -> the effect that took its place, from
        ``replace_effects``; None for one removed).
    """
    from sphcourse.solver.effects import EFFECTS

    student, library, functions = [], [], {}
    for eff in scene.get("effects", []):
        name = eff.get("name", "?")
        if "student_function" in eff or name not in EFFECTS:
            student.append(name)
            functions[name] = eff.get("student_function", "(an effect not in the library)")
        else:
            library.append(name)
    by = "student and library" if student and library else ("student" if student else "library")
    return {"by": by, "student_effects": student, "library_effects": library,
            "student_functions": functions,
            "replaced": dict(scene.get("meta", {}).get("replaced_effects", {}))}


# --------------------------------------------------------------------------- the folder rules
#: the files a run folder may hold, besides ``PlanetNNNN.dat`` and ``checkpoints/``
RUN_FOLDER_FILES = ("final.npz", "summary.json", "history.csv", "profiles.png", "snapshots.npz",
                    "run.json", "last_good.npz", "unstable.json")
#: the files that mark a folder as a sphcourse run's (its manifest)
RUN_MANIFESTS = ("summary.json", "run.json", "unstable.json")
_PLANET = re.compile(r"Planet\d+\.dat")
_CHECKPOINT = re.compile(r"checkpoint_\d+\.npz")
_CHECKPOINT_TMP = re.compile(r"\.checkpoint_\d+\.npz\.tmp")       # a checkpoint being written
_PLANET_TMP = re.compile(r"\.Planet\d+\.dat\.[a-z0-9_]{8}")       # a Planet file being written


def _is_run_file(path: Path) -> bool:
    """Whether ``path`` (an entry of a folder) is a file that a run writes into its run folder."""
    if path.is_symlink():
        return False
    if path.name == "checkpoints":
        return path.is_dir() and all(c.is_file() and bool(_CHECKPOINT.fullmatch(c.name)
                                                          or _CHECKPOINT_TMP.fullmatch(c.name))
                                     for c in path.iterdir())
    return path.is_file() and (path.name in RUN_FOLDER_FILES or bool(_PLANET.fullmatch(path.name)))


def _is_run_manifest(path: Path) -> bool:
    """Whether ``path`` is the ``summary.json``, ``run.json`` or ``unstable.json`` of a sphcourse run."""
    if path.name not in RUN_MANIFESTS or not path.is_file() or path.is_symlink():
        return False
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return False
    return isinstance(data, dict) and ("scene" in data or "cause" in data)


def _run_debris(folder: Path) -> list[Path]:
    """A killed run's own leftovers: a checkpoint or a Planet file half written."""
    found = [p for p in folder.iterdir() if _PLANET_TMP.fullmatch(p.name) and p.is_file()]
    ckpt = folder / "checkpoints"
    if ckpt.is_dir() and not ckpt.is_symlink():
        found += [p for p in ckpt.iterdir() if _CHECKPOINT_TMP.fullmatch(p.name) and p.is_file()]
    return found


def run_folder_rules(hint: str = "pass --overwrite") -> FolderRules:
    """The output-folder rules of a run folder (:mod:`sphcourse.io.output_folder`).

    A run folder is one run (exclusive): its own files are :data:`RUN_FOLDER_FILES`,
    ``PlanetNNNN.dat`` and ``checkpoints/``; its manifest :data:`RUN_MANIFESTS`.

    Parameters
    ----------
    hint : str
        How the caller allows replacing a previous run (for the messages).

    Returns
    -------
    FolderRules
    """
    return FolderRules(what="run", own=_is_run_file, is_manifest=_is_run_manifest, manifests=RUN_MANIFESTS,
                       exclusive=True, extra_debris=_run_debris, hint=hint)


def _expected_steps(tc) -> tuple[int, bool]:
    """The number of steps a time control takes, and whether that is only a lower bound."""
    if tc.n_steps is not None:
        return tc.n_steps, False
    span = tc.stop_after if tc.stop_kinetic_fraction is not None else tc.t_end
    dt = tc.dt if not tc.adaptive else tc.dt_max
    if dt is None:
        return 1, True
    steps = max(math.ceil(min(span / dt, 1e18)), 1)
    return steps, tc.adaptive or tc.stop_kinetic_fraction is not None


def estimate_run_bytes(scene, checkpoint_every: int | None = None,
                       done_checkpoints: int = 0) -> tuple[int, str]:
    """About how many bytes a run of ``scene`` writes into its run folder, and how that was counted.

    A checkpoint holds the whole state (every field of the scene's plan, derivatives
    included: particles x components x 8 bytes), the history and time steps so far, the
    snapshots kept so far, the scene's description and the arrays' headers; the results
    are the final state, ``history.csv`` (about 25 bytes a number), ``snapshots.npz``,
    ``profiles.png`` (200 kB allowed) and, in 3-D, the Planet file. A tenth is added.
    Fixed steps give the count of steps; an adaptive time step (or a stop rule) gives a
    lower bound (from ``dt_max`` or ``stop_after`` where given, else one step).

    Parameters
    ----------
    scene : Scene
    checkpoint_every : int, optional
        The checkpoint interval in steps (None: no checkpoints).
    done_checkpoints : int
        Checkpoints already on disk (a resumed run writes only the others).

    Returns
    -------
    int, str
        The bytes, and how they were counted (for the refusal's message).
    """
    from sphcourse.solver.effects import FIELDS

    plan = scene.plan()
    n, d = scene.particles.n, scene.particles.dim

    def size(fields):
        return 8 * n * sum(d if FIELDS[f][0] == "vector" else 1 for f in fields)

    held = plan.fields + plan.derivative_fields
    # a checkpoint's own overhead: the scene's description and ~300 bytes of headers per array
    state = size(held) + len(json.dumps(scene.describe(), default=repr)) + 300 * (len(held) + 10)
    steps, lower = _expected_steps(scene.time)
    cols = 6 + d + (1 if d < 3 else 3)             # t, mass, 4 energies, momentum, angular momentum
    every_snap = scene.outputs.every if scene.outputs is not None else None
    per_snap = size(scene.outputs.fields) + 300 * (len(scene.outputs.fields) + 1) if every_snap else 0
    results = (size([f for f in plan.fields if f in FINAL_FIELDS]) + 25 * cols * (steps + 1)
               + (per_snap * (steps // every_snap + 2) if every_snap else 0)
               + (225 * n if d == 3 else 0) + 200_000 + 16_384)
    total_k = steps // checkpoint_every if checkpoint_every else 0
    done = min(max(int(done_checkpoints), 0), total_k)
    k = total_k - done
    steps_sum = checkpoint_every * (total_k * (total_k + 1) - done * (done + 1)) // 2 if k else 0
    ckpt = k * state + 8 * (cols + 1) * (steps_sum + k) + \
        (per_snap * (steps_sum // every_snap + k) if every_snap else 0)
    need = int(1.1 * (ckpt + results))
    how = (f"the run's files ({'at least ' if lower else ''}{steps} steps of {n} particles: {k} "
           f"checkpoint(s), {format_bytes(ckpt)}, and the results, {format_bytes(results)})")
    return need, how


# --------------------------------------------------------------------------- writing
def _attempt(errors: dict, name: str, fn):
    """``fn()``, or None with the failure recorded as ``errors[name]`` (the run's data are kept)."""
    try:
        return fn()
    except Exception as exc:          # any failure of a derived quantity is reported, not raised
        errors[name] = f"{type(exc).__name__}: {exc}"
        return None


def analyse_run(result: RunResult, summary: dict) -> dict:
    """Add the comparison with the exact solution to ``summary`` (in place; also returned).

    ``l1_errors`` (None without an exact solution) and, for a scene with one,
    ``oscillation_measure_v`` (None where it is undefined, with the reason in
    ``oscillation_measure_v_reason``), ``comparison_window`` (the (lo, hi) both are taken
    over: :func:`sphcourse.course.analysis.valid_window`, where the exact solution holds at
    the end of the run; None where no part of the tube is left, and ``l1_errors`` None with
    the reason in ``l1_errors_reason``) and ``comparison_window_text`` (it in words). A
    quantity that fails is None and its error is recorded in ``summary["analysis_errors"]``
    (name -> message). A collision (a scene with ``meta["n_target"]``) gets ``outcome``,
    :func:`collision_outcome`: bound remnant, disk, escaping mass, spin and shape; with
    snapshots also ``outcome_history`` (:func:`collision_outcome_history`).

    Parameters
    ----------
    result : RunResult
    summary : dict

    Returns
    -------
    dict
        ``summary``.
    """
    from sphcourse.course.analysis import l1_errors, oscillation_measure_details, valid_window_details

    errors = summary.pop("analysis_errors", {})
    summary["l1_errors"] = _attempt(errors, "l1_errors", lambda: l1_errors(result))
    if result.scene.exact is not None:
        where = _attempt(errors, "comparison_window", lambda: valid_window_details(result))
        if where:
            summary["comparison_window"] = list(where["window"]) if where["window"] is not None else None
            summary["comparison_window_text"] = where["text"]
            if summary["l1_errors"] is None and "l1_errors" not in errors:
                summary["l1_errors_reason"] = where["reason"] or "no particle in the window"
        om = _attempt(errors, "oscillation_measure_v", lambda: oscillation_measure_details(result))
        summary["oscillation_measure_v"] = om["value"] if om else None
        if om and om["reason"]:
            summary["oscillation_measure_v_reason"] = om["reason"]
    if "n_target" in result.scene.meta:        # a collision: what it leaves behind
        summary["outcome"] = _attempt(errors, "outcome", lambda: collision_outcome(result))
        if result.snapshots and all(k in result.snapshots[0] for k in ("x", "v", "h", "rho")):
            summary["outcome_history"] = _attempt(errors, "outcome_history",
                                                  lambda: collision_outcome_history(result))
    summary["analysis_errors"] = errors
    return summary


#: the columns of ``summary["outcome_history"]``
OUTCOME_HISTORY_KEYS = ("bound_mass_fraction", "remnant_mass_fraction", "disk_mass_fraction",
                        "escaping_mass_fraction", "n_disk", "remnant_radius", "remnant_spin_period",
                        "remnant_oblateness", "disk_angular_momentum_z")


def _finite_or_none(values) -> list:
    return [float(x) if np.isfinite(x) else None for x in np.asarray(values, dtype=float)]


def collision_outcome_history(result: RunResult) -> dict:
    """The outcome measures of every snapshot of a collision (``summary["outcome_history"]``).

    :func:`sphcourse.course.outcome.outcome_history` with the scene's density floor, kept
    for the columns :data:`OUTCOME_HISTORY_KEYS` and ``t`` (s), as lists (None where a value
    is not finite: a spin period without spin).
    """
    from sphcourse.course.outcome import outcome_history

    floor = result.scene.meta.get("rho_surface")
    hist = outcome_history(result.snapshots, m=result.state["m"],
                           **({"rho_surface": floor} if floor else {}))
    return {k: _finite_or_none(hist[k]) for k in ("t", *OUTCOME_HISTORY_KEYS)}


def collision_outcome(result: RunResult) -> dict:
    """The outcome measures of a collision's final state, JSON-ready (for ``summary.json``).

    :func:`sphcourse.course.outcome.outcome_measures` of the final positions, velocities,
    masses and smoothing lengths (as the softening), with the density floor
    ``meta["rho_surface"]`` of the scene where it has one; a non-finite value (the spin
    period of a body that does not spin: inf) is None, its key listed in ``"not_finite"``,
    and ``"t"`` is the time (s) of the state.
    """
    from sphcourse.course.outcome import outcome_measures

    st, floor = result.state, result.scene.meta.get("rho_surface")
    out = outcome_measures(st["x"], st["v"], st["m"], st["h"], rho=st["rho"] if floor else None,
                           rho_surface=floor or None)
    bad = sorted(k for k, val in out.items() if isinstance(val, float) and not np.isfinite(val))
    out = {k: (None if k in bad else val) for k, val in out.items()}
    out.update(t=float(result.t), rho_surface=floor, not_finite=bad)
    return out


def run_summary(result: RunResult, settings: dict | None = None, author: str | None = None,
                analysis: bool = True) -> dict:
    """The ``summary.json`` of a run: its summary, the exact-solution comparison, whose code it is.

    Parameters
    ----------
    result : RunResult
    settings : dict, optional
        The scene's settings (``--set`` on the command line), recorded as given.
    author : str, optional
        Who wrote the student code of the run (recorded; the report figures name them).
    analysis : bool
        Add the comparison with the exact solution now (:func:`analyse_run`); False
        leaves it to :func:`write_run_folder`, which computes it after the data are written.

    Returns
    -------
    dict
    """
    summary = result.summary()
    summary["code"] = whose_code(summary["scene"])
    if settings is not None:
        summary["settings"] = dict(settings)
    if author is not None:
        summary["author"] = author
    return analyse_run(result, summary) if analysis else summary


def _write_history(path: Path, history: dict) -> None:
    """The conserved quantities against time, one row per step, as CSV (SI units)."""
    cols = [("t", history["t"])]
    cols += [(k, history[k]) for k in ("E_kinetic", "E_internal", "E_potential", "E_total", "mass")]
    p = np.asarray(history["momentum"])
    cols += [(f"p_{'xyz'[c]}", p[:, c]) for c in range(p.shape[1])]
    L = np.asarray(history["angular_momentum"])
    names = ("L_z",) if L.shape[1] == 1 else ("L_x", "L_y", "L_z")[:L.shape[1]]
    cols += [(n, L[:, c]) for c, n in enumerate(names)]
    data = np.column_stack([c for _, c in cols])
    np.savetxt(path, data, delimiter=",", header=",".join(n for n, _ in cols), comments="",
               fmt="%.17g")


def _write_snapshots(path: Path, snapshots: list) -> None:
    """``snapshots.npz``: ``t`` (one per snapshot) and each kept field stacked along a first axis."""
    fields = [f for f in snapshots[0] if f != "t"]
    np.savez(path, t=np.array([s["t"] for s in snapshots], dtype=float),
             **{f: np.stack([s[f] for s in snapshots]) for f in fields})


def _write_summary(path: Path, summary: dict) -> None:
    path.write_text(json.dumps(_jsonable(summary), indent=2) + "\n")


def _write_data(tmp: Path, result: RunResult, summary: dict) -> None:
    """The run's data, into the scratch folder ``tmp``: final state, history, snapshots, summary."""
    st = result.state
    np.savez(tmp / "final.npz", t=result.t, **{k: st[k] for k in FINAL_FIELDS if k in st})
    _write_history(tmp / "history.csv", result.history)
    if result.snapshots:
        _write_snapshots(tmp / "snapshots.npz", result.snapshots)
    _write_summary(tmp / "summary.json", summary)


def _derived_files(result: RunResult, plot: bool) -> list:
    """(file name, writer) of the files drawn (``plot``) or derived from a run's data."""
    scene, st = result.scene, result.state

    def profiles(tmp):
        import matplotlib.pyplot as plt

        from sphcourse.course.plotting import plot_profiles, plot_radial

        fig = plot_profiles(result) if scene.particles.dim == 1 else plot_radial(result)
        try:
            fig.savefig(tmp / "profiles.png", dpi=120)
        finally:
            plt.close(fig)

    def planet(tmp):                 # the settled body, as a Planet file
        from sphcourse.io.planet_file import Planet, write_planet

        write_planet(Planet(x=st["x"], v=st["v"], m=st["m"], rho=st["rho"], p=st["p"]),
                     tmp / f"Planet{scene.particles.n}.dat",
                     comment=f"sphcourse run {scene.name} at t = {result.t:.6g} s")

    out = [("profiles.png", profiles)] if plot else []
    if scene.particles.dim == 3 and "p" in st:
        out.append((f"Planet{scene.particles.n}.dat", planet))
    return out


def _write_phases(folder: OutputFolder, result: RunResult, summary: dict, plot: bool) -> Path:
    """The data first (moved in, ``summary.json`` last), then the derived files and the full summary."""
    scratch = folder.scratch()
    _write_data(scratch, result, summary)
    folder.commit(scratch, last=("summary.json",))
    if "l1_errors" not in summary:
        analyse_run(result, summary)
    errors = summary.setdefault("analysis_errors", {})
    scratch = folder.scratch()
    for name, write in _derived_files(result, plot):
        if _attempt(errors, name, lambda w=write: w(scratch) or True) is None:
            (scratch / name).unlink(missing_ok=True)         # no half-drawn file
    _write_summary(scratch / "summary.json", summary)
    folder.commit(scratch, last=("summary.json",))
    return folder.path


def write_run_folder(out: str | Path | OutputFolder, result: RunResult, summary: dict,
                     tmp_parent: str | Path | None = None, plot: bool = False) -> Path:
    """Write the files of a run folder (see the module docstring) into ``out``: its data first.

    First ``final.npz``, ``history.csv``, ``snapshots.npz`` and ``summary.json`` (as given)
    are written and moved in; then what is derived from them is computed: the comparison
    with the exact solution (when ``summary`` lacks it, :func:`analyse_run`),
    ``profiles.png`` (with ``plot``) and, in 3-D, the Planet file. A failure of any of these is recorded in
    ``summary.json``'s ``analysis_errors`` (name -> the error) and stops none of the others;
    ``summary`` is completed in place. Each part is written into a scratch folder and
    moved in file by file, ``summary.json`` last (:class:`~sphcourse.io.output_folder.OutputFolder`):
    a crash never leaves half a file, and files that are not the run's are never touched.

    Parameters
    ----------
    out : path or OutputFolder
        The run folder; a path is opened under :func:`run_folder_rules`, replacing a
        previous run's files (a folder holding other files is refused).
    result : RunResult
    summary : dict
        The ``summary.json`` (:func:`run_summary`).
    tmp_parent : path, optional
        Ignored (the scratch folder is inside ``out``); kept for older callers.
    plot : bool
        Also draw ``profiles.png`` (matplotlib; the caller chooses the backend).

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    sphcourse.io.output_folder.OutputFolderError
        ``out`` is refused by the rules or cannot be written.
    """
    if isinstance(out, OutputFolder):
        return _write_phases(out, result, summary, plot)
    with OutputFolder(out, run_folder_rules("pass overwrite=True"), overwrite=True) as folder:
        return _write_phases(folder, result, summary, plot)


def save_run(result: RunResult, folder: str | Path, author: str | None = None,
             overwrite: bool = False, plot: bool = False) -> Path:
    """Save a finished run as a run folder, as ``python -m sphcourse run SCENE --output DIR`` does.

    For a run made in Python, e.g. a library scene with the student's own functions as
    effects (:func:`~sphcourse.solver.effects.replace_effects`): the folder records which
    effects were the student's (:func:`whose_code`) and ``author``, and
    ``python -m sphcourse figures project1 OUTDIR --run FOLDER`` draws the report's figures
    from it. Snapshots the run kept (the scene's ``outputs``) are saved too: they give the
    oscillation history and the movies. The folder follows the output-folder rules
    (:mod:`sphcourse.io.output_folder`): only a previous run's files are ever replaced.

    Parameters
    ----------
    result : RunResult
        What :func:`sphcourse.solver.engine.run` returned.
    folder : path
        The run folder to write; created (with its parents) if needed.
    author : str, optional
        Who wrote the student code (one line), named in the report figures' provenance.
    overwrite : bool
        Replace the files of a previous run in ``folder`` (never any other file).
    plot : bool
        Also draw ``profiles.png``.

    Returns
    -------
    Path
        ``folder``.

    Raises
    ------
    TypeError
        ``result`` is not a RunResult, or ``author`` not a string.
    ValueError
        ``author`` is empty or spans several lines.
    sphcourse.io.output_folder.OutputFolderExists
        (a FileExistsError) ``folder`` is a file, holds a previous run and ``overwrite``
        is False, or holds files that are not a run's (their names are given).
    sphcourse.io.output_folder.OutputFolderError
        ``folder`` is the current folder, one above it, the home folder or ``/``, or it
        cannot be written.
    """
    from sphcourse.solver.engine import RunResult

    if not isinstance(result, RunResult):
        raise TypeError(f"save_run needs the RunResult that run() returned, got {type(result).__name__}")
    if author is not None:
        if not isinstance(author, str):
            raise TypeError(f"author must be a string (a name), got {type(author).__name__}")
        author = author.strip()
        if not author or "\n" in author:
            raise ValueError(f"author must be a non-empty name on one line, got {author!r}")
    summary = run_summary(result, author=author, analysis=False)
    with OutputFolder(folder, run_folder_rules("pass overwrite=True"), overwrite=overwrite) as out:
        return write_run_folder(out, result, summary, plot=plot)


# --------------------------------------------------------------------------- reading
@dataclass
class SavedRun(RunRecord):
    """A run read back from its run folder (:func:`load_run`).

    Besides the :class:`~sphcourse.course.study.RunRecord` fields (``state``, ``history``,
    ``snapshots``, ``dts``, ``summary``, ``meta``), a saved run has its ``folder``, a
    ``scene`` standing in for the one it ran (``name``, ``particles.n``, ``particles.dim``,
    ``kernel.name``, ``integrator``, ``window``, the ``exact`` solution of a shock tube,
    ``meta`` and :meth:`describe`), so the course's plots and comparisons take it as
    they take a :class:`~sphcourse.solver.engine.RunResult`, ``code``
    (:func:`whose_code`) and ``author`` (None if not recorded).
    """

    folder: Path = field(default_factory=Path)
    scene: SimpleNamespace = field(default_factory=SimpleNamespace)
    code: dict = field(default_factory=dict)
    author: str | None = None


def _shock_tube_exact(meta: dict):
    """The exact Riemann solution of a shock tube's recorded states, or None for another scene."""
    if not all(k in meta for k in ("left", "right", "gamma")):
        return None
    from sphcourse.exact.riemann import exact_solution

    left, right, gamma = tuple(meta["left"]), tuple(meta["right"]), float(meta["gamma"])

    def exact(xq, t):
        return exact_solution(xq, t, left=left, right=right, gamma=gamma, x0=0.0)

    return exact


def _saved_scene(summary: dict) -> SimpleNamespace:
    """A stand-in for the scene of a saved run, from its recorded description."""
    rec = summary["scene"]
    meta = dict(rec.get("meta", {}))
    exact = _shock_tube_exact(meta) if rec["dim"] == 1 else None
    # a tube whose meta describes it (boundary, extent, ...) gets its window from the physics
    # (analysis.valid_window); the recorded one stands in for runs saved before it was recorded
    window = tuple(summary["comparison_window"]) if summary.get("comparison_window") else None
    if exact is not None and window is None and "boundary" not in meta:
        window = (-0.4, 0.4)
    return SimpleNamespace(name=rec["name"], description=rec.get("description", ""),
                           particles=SimpleNamespace(n=int(rec["n_particles"]), dim=int(rec["dim"])),
                           kernel=SimpleNamespace(name=rec["kernel"]), integrator=rec["integrator"],
                           window=window, exact=exact, meta=meta, effects=list(rec.get("effects", [])),
                           describe=lambda: rec)


def _read_history(path: Path) -> dict:
    """``history.csv`` back as the engine's history: scalars, ``momentum`` and ``angular_momentum``."""
    names = path.read_text().split("\n", 1)[0].strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    cols = {n: data[:, k] for k, n in enumerate(names)}
    out = {k: cols[k] for k in ("t", "E_kinetic", "E_internal", "E_potential", "E_total", "mass")}
    for key, names in (("momentum", ("p_x", "p_y", "p_z")), ("angular_momentum", ("L_x", "L_y", "L_z"))):
        present = [cols[n] for n in names if n in cols]      # (1-D runs have no angular momentum)
        out[key] = np.column_stack(present) if present else np.zeros((data.shape[0], 0))
    return out


def _read_snapshots(path: Path) -> list[dict]:
    if not path.is_file():
        return []
    with np.load(path, allow_pickle=False) as z:
        t = z["t"]
        fields = {f: z[f] for f in z.files if f != "t"}
    return [{"t": float(t[i]), **{f: a[i] for f, a in fields.items()}} for i in range(t.size)]


def _missing_summary(folder: Path) -> RunFolderError:
    """Why a folder without ``summary.json`` holds no finished run, and what to do."""
    if (folder / "unstable.json").is_file():
        return RunFolderError(f"the run in {folder} went unstable (see {folder / 'unstable.json'}): "
                              "it holds no finished run to draw")
    if (folder / "run.json").is_file():
        return RunFolderError(f"the run in {folder} has not finished (no summary.json); continue it "
                              f"with: python -m sphcourse run --resume {folder}")
    return RunFolderError(f"{folder} is not a run folder (no summary.json and final.npz); write one with "
                          f"python -m sphcourse run SCENE --output {folder}, or save_run(result, "
                          f"{str(folder)!r}) from sphcourse.course.run_folder")


def _read_summary(folder: Path) -> dict:
    path = folder / "summary.json"
    try:
        summary = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise RunFolderError(f"{path} cannot be read as JSON ({type(exc).__name__}): not the summary "
                             "of a run") from None
    rec = summary.get("scene") if isinstance(summary, dict) else None
    missing = ([k for k in ("t_final", "steps") if k not in summary] if isinstance(rec, dict) else ["scene"])
    missing += [f"scene.{k}" for k in ("name", "dim", "n_particles", "kernel", "integrator")
                if isinstance(rec, dict) and k not in rec]
    if missing:
        raise RunFolderError(f"{path} is not the summary of a run (no {', '.join(missing)}); was the "
                             "folder written by python -m sphcourse run or save_run?")
    return summary


def _read_final(folder: Path) -> dict:
    path = folder / "final.npz"
    if not path.is_file():
        raise RunFolderError(f"{folder} holds no final.npz, the final state of the run: not a complete "
                             "run folder")
    try:
        with np.load(path, allow_pickle=False) as z:
            state = {k: z[k].copy() for k in z.files if k != "t"}
    except (OSError, ValueError, EOFError) as exc:
        raise RunFolderError(f"{path} cannot be read ({type(exc).__name__}): not a run's final "
                             "state") from None
    missing = [k for k in ("x", "v", "m") if k not in state]
    if missing:
        raise RunFolderError(f"{path} lacks the field(s) {', '.join(missing)}: not a run's final state")
    return state


def load_run(folder: str | Path) -> SavedRun:
    """Read a run folder (written by ``python -m sphcourse run`` or :func:`save_run`).

    Parameters
    ----------
    folder : path

    Returns
    -------
    SavedRun

    Raises
    ------
    RunFolderMissing
        (a RunFolderError and a FileNotFoundError) ``folder`` does not exist.
    RunFolderError
        ``folder`` is not a finished run folder (a file; no ``summary.json``, ``final.npz``
        or ``history.csv``; a run that has not finished or went unstable; an unreadable
        file); the message says which, in one line.
    """
    folder = Path(folder)
    if not folder.exists():
        raise RunFolderMissing(f"run folder {folder} does not exist")
    if not folder.is_dir():
        raise RunFolderError(f"{folder} is a file, not a run folder")
    if not (folder / "summary.json").is_file():
        raise _missing_summary(folder)
    summary = _read_summary(folder)
    state = _read_final(folder)
    if not (folder / "history.csv").is_file():
        raise RunFolderError(f"{folder} holds no history.csv (the conserved quantities against time): "
                             "not a complete run folder")
    try:
        history = _read_history(folder / "history.csv")
        snapshots = _read_snapshots(folder / "snapshots.npz")
    except (OSError, ValueError, KeyError, IndexError) as exc:
        raise RunFolderError(f"{folder}: history.csv or snapshots.npz cannot be read "
                             f"({type(exc).__name__}: {exc})") from None
    scene = _saved_scene(summary)
    return SavedRun(state=state, history=history, snapshots=snapshots, dts=np.diff(history["t"]),
                    summary=summary, meta=scene.meta, wall_time=float(summary.get("wall_time_s", 0.0)),
                    folder=folder, scene=scene, code=whose_code(summary["scene"]),
                    author=summary.get("author"))


def find_runs(paths: list[str | Path]) -> list[SavedRun]:
    """The saved runs in ``paths``: each a run folder, or a folder whose sub-folders are run folders.

    Parameters
    ----------
    paths : list of path

    Returns
    -------
    list of SavedRun
        In the order given (the sub-folders of one path sorted by name).

    Raises
    ------
    FileNotFoundError, RunFolderError
        As :func:`load_run`, for the first path that is not a run folder (nor holds any).
    """
    runs = []
    for path in map(Path, paths):
        subs = sorted(p for p in path.iterdir() if (p / "summary.json").is_file()) \
            if path.is_dir() and not (path / "summary.json").exists() else []
        runs += [load_run(p) for p in subs] if subs else [load_run(path)]
    return runs

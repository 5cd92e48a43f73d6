r"""Run folders: a finished run on disk, written by ``python -m sphcourse run`` or :func:`save_run`.

A run folder holds

* ``final.npz``: the time ``t`` and the final fields ``x, v, m, rho, p, e, h`` (and
  ``phi`` when the run has self-gravity);
* ``summary.json``: :meth:`~sphcourse.solver.engine.RunResult.summary` (the scene with
  its effects, steps, timings, conservation diagnostics) and the comparison with the
  exact solution (``l1_errors``, ``oscillation_measure_v``, ``comparison_window``),
  ``code`` (whose code the effects are: :func:`whose_code`), and ``settings`` and
  ``author`` where they are known;
* ``history.csv``: energies, mass, momentum and angular momentum at every step;
* ``profiles.png``: the final profiles (1-D) or the density against radius (3-D);
* ``snapshots.npz``, when the run kept snapshots (a scene's ``outputs``, e.g.
  ``--set snapshot_every=2`` for the shock tubes): their times ``t`` and each field
  stacked, one row per snapshot;
* in 3-D, the final state as a Planet file ``PlanetNNNN.dat``.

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
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import TYPE_CHECKING

import numpy as np

from sphcourse.course.study import RunRecord, _jsonable

if TYPE_CHECKING:
    from sphcourse.solver.engine import RunResult

__all__ = ["RunFolderError", "SavedRun", "save_run", "load_run", "find_runs", "run_summary",
           "write_run_folder", "whose_code", "FINAL_FIELDS"]

#: the fields of ``final.npz`` (those the state holds), besides the time ``t``
FINAL_FIELDS = ("x", "v", "m", "rho", "p", "e", "h", "phi")


class RunFolderError(ValueError):
    """A folder that is not a finished run folder (the message says what is missing and why)."""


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


# --------------------------------------------------------------------------- writing
def run_summary(result: RunResult, settings: dict | None = None, author: str | None = None) -> dict:
    """The ``summary.json`` of a run: its summary, the exact-solution comparison, whose code it is.

    Parameters
    ----------
    result : RunResult
    settings : dict, optional
        The scene's settings (``--set`` on the command line), recorded as given.
    author : str, optional
        Who wrote the student code of the run (recorded; the report figures name them).

    Returns
    -------
    dict
    """
    from sphcourse.course.analysis import l1_errors, oscillation_measure

    summary = result.summary()
    summary["l1_errors"] = l1_errors(result)
    if result.scene.exact is not None:
        summary["oscillation_measure_v"] = oscillation_measure(result)
        summary["comparison_window"] = list(result.scene.window)
    summary["code"] = whose_code(summary["scene"])
    if settings is not None:
        summary["settings"] = dict(settings)
    if author is not None:
        summary["author"] = author
    return summary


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


def _write_files(tmp: Path, result: RunResult, summary: dict) -> None:
    """Every file of a run folder, into the (temporary) folder ``tmp``."""
    import matplotlib.pyplot as plt

    from sphcourse.course.plotting import plot_profiles, plot_radial

    scene, st = result.scene, result.state
    np.savez(tmp / "final.npz", t=result.t, **{k: st[k] for k in FINAL_FIELDS if k in st})
    (tmp / "summary.json").write_text(json.dumps(_jsonable(summary), indent=2) + "\n")
    _write_history(tmp / "history.csv", result.history)
    if result.snapshots:
        _write_snapshots(tmp / "snapshots.npz", result.snapshots)
    if scene.particles.dim == 3 and "p" in st:     # the settled body, as a Planet file
        from sphcourse.io.planet_file import Planet, write_planet

        write_planet(Planet(x=st["x"], v=st["v"], m=st["m"], rho=st["rho"], p=st["p"]),
                     tmp / f"Planet{scene.particles.n}.dat",
                     comment=f"sphcourse run {scene.name} at t = {result.t:.6g} s")
    fig = plot_profiles(result) if scene.particles.dim == 1 else plot_radial(result)
    fig.savefig(tmp / "profiles.png", dpi=120)
    plt.close(fig)


def write_run_folder(out: str | Path, result: RunResult, summary: dict,
                     tmp_parent: str | Path | None = None) -> Path:
    """Write the files of a run folder (see the module docstring) into ``out``.

    Everything is written into a temporary folder first; then either that folder
    becomes ``out`` (a fresh output; an existing ``out`` is replaced) or each file is
    moved into ``out`` (a run with checkpoints, whose folder already holds ``run.json``)
    — a crash never leaves half a file.

    Parameters
    ----------
    out : path
    result : RunResult
    summary : dict
        The ``summary.json`` (:func:`run_summary`).
    tmp_parent : path, optional
        Where the temporary folder goes (default: ``out``'s parent, created if needed).

    Returns
    -------
    Path
        ``out``.
    """
    out = Path(out)
    tmp_parent = Path(tmp_parent) if tmp_parent is not None else out.parent
    tmp_parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=tmp_parent))
    try:
        _write_files(tmp, result, summary)
        if out.exists() and (out / "run.json").exists():
            for f in tmp.iterdir():
                f.replace(out / f.name)
            tmp.rmdir()
        else:
            if out.exists():
                shutil.rmtree(out) if out.is_dir() else out.unlink()
            tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def save_run(result: RunResult, folder: str | Path, author: str | None = None,
             overwrite: bool = False) -> Path:
    """Save a finished run as a run folder, as ``python -m sphcourse run SCENE --output DIR`` does.

    For a run made in Python, e.g. a library scene with the student's own functions as
    effects (:func:`~sphcourse.solver.effects.replace_effects`): the folder records which
    effects were the student's (:func:`whose_code`) and ``author``, and
    ``python -m sphcourse figures project1 OUTDIR --run FOLDER`` draws the report's figures
    from it. Snapshots the run kept (the scene's ``outputs``) are saved too: they give the
    oscillation history and the movies.

    Parameters
    ----------
    result : RunResult
        What :func:`sphcourse.solver.engine.run` returned.
    folder : path
        The run folder to write; created (with its parents) if needed.
    author : str, optional
        Who wrote the student code (one line), named in the report figures' provenance.
    overwrite : bool
        Replace a folder that already holds files (all of them: a run folder is one run).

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
    FileExistsError
        ``folder`` is a file, or holds files and ``overwrite`` is False.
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
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise FileExistsError(f"{folder} exists and is not a folder")
    if folder.is_dir() and any(folder.iterdir()) and not overwrite:
        raise FileExistsError(f"run folder {folder} already holds files; choose another or pass "
                              "overwrite=True")
    return write_run_folder(folder, result, run_summary(result, author=author))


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
    window = tuple(summary["comparison_window"]) if summary.get("comparison_window") else None
    if exact is not None and window is None:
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
    FileNotFoundError
        ``folder`` does not exist.
    RunFolderError
        ``folder`` is not a finished run folder (a file; no ``summary.json``, ``final.npz``
        or ``history.csv``; a run that has not finished or went unstable; an unreadable
        file); the message says which, in one line.
    """
    folder = Path(folder)
    if not folder.exists():
        raise FileNotFoundError(f"run folder {folder} does not exist")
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

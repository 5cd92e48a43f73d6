r"""Print-quality figures and movies of the two projects, for the lab reports.

::

    python -m sphcourse figures project1 OUTDIR [--no-stamp] [--overwrite]
    python -m sphcourse figures project2 OUTDIR [--no-stamp] [--overwrite] [--quick]
    python -m sphcourse figures project1 OUTDIR --run DIR [--run DIR ...] [--no-stamp] [--overwrite]

Each command runs the course's reference simulations of one project (or, with
``--run``, reads the student's saved run folders: :mod:`sphcourse.course.own_figures`)
and writes into ``OUTDIR``

* every figure twice, ``NAME.pdf`` (vector, for LaTeX) and ``NAME.png`` (300 dpi),
  with labelled axes (quantity and unit);
* the movies as ``NAME.mp4`` (H.264) and ``NAME.gif`` (:func:`sphcourse.course.render.save_animation`);
* ``results.md`` (a Markdown table of the key numbers) and ``manifest.json``, which lists
  every file with its caption and provenance.

**Provenance.** Each figure carries the scene(s), kernel, particle number N,
integrator, the sphcourse version and git revision it was made with (``"unknown"``
outside a git checkout; ``+modified`` when the checkout has uncommitted changes):

* in the PDF's document information (``Subject``: one line, ``Keywords``:
  ``key=value`` pairs, ``Creator``; the full record as JSON under the extra key
  ``SphcourseProvenance``);
* in the PNG's text chunks (``Title``, ``Description``, ``Software``, ``Keywords`` and
  ``SphcourseProvenance``, the JSON record);
* in the mp4's ``comment`` tag and the GIF's comment extension;
* and, unless ``stamp=False`` (``--no-stamp``), as a small grey line under the figure.

The runs are those of the book's chapters: Project 1's take seconds (the whole command
about 16 s, most of it drawing);
Project 2 uses :func:`sphcourse.course.study.cached_run` with the settings of chapters 10
and 11, so after the book has been built (same ``SPHCOURSE_CACHE``) it reuses their
runs, and otherwise computes them (about two minutes on two cores). ``quick=True``
(``--quick``) shortens the Project 2 runs to a fraction of a dynamical time: every
file is written, as a preview of the layout — not for a report (the provenance and
the stamp say "quick preview").

Without ``--run`` the figures are the *reference* results of the course's library:
what a correct code gives, not a student's results. A report shows the student's own,
drawn with ``--run`` from their saved runs; for those, each run's provenance record
also says whose code its effects were (``code``: ``library``, ``student`` or
``student and library``; ``student_effects``; ``author`` where recorded; the
``run_folder``), the stamp names it, the PDF/PNG ``Author`` is the student (where
recorded), and ``manifest.json`` has ``"source": "saved runs"`` and lists under
``skipped`` each figure the runs could not give, with the run that would.
"""
from __future__ import annotations

import datetime as _dt
import json
import shutil
import subprocess
import tempfile
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sphcourse.constants import JUPITER_RADIUS

if TYPE_CHECKING:
    from sphcourse.course.study import RunRecord
    from sphcourse.solver.engine import RunResult

__all__ = ["FIGURE_SETS", "FigureSet", "Written", "project1", "project2", "make_figures",
           "git_revision", "provenance_of", "project2_runs", "project2_cached", "PNG_DPI", "comparison_row",
           "comparison_cells", "oscillation_title", "WINDOW_SENTENCE"]

#: resolution of the PNG files
PNG_DPI = 300
#: the PNG/PDF key holding the full provenance record (JSON)
PROVENANCE_KEY = "SphcourseProvenance"

_ROOT = Path(__file__).resolve().parents[2]


# --------------------------------------------------------------------------- provenance
def git_revision(root: str | Path | None = None) -> str:
    """The git revision of the course checkout, e.g. ``"00ae0be1f2c3"`` or ``"00ae0be1f2c3+modified"``.

    ``"unknown"`` when the library is not in a git checkout (an installed copy) or git
    is not available. Read-only: no git lock is taken.
    """
    root = Path(root) if root is not None else _ROOT
    if not (root / ".git").exists():
        return "unknown"
    try:
        rev = subprocess.run(["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"],
                             capture_output=True, text=True, timeout=10)
        if rev.returncode != 0 or not rev.stdout.strip():
            return "unknown"
        dirty = subprocess.run(["git", "--no-optional-locks", "-C", str(root), "status",
                                "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=20)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    out = rev.stdout.strip()
    if dirty.returncode == 0 and dirty.stdout.strip():
        out += "+modified"
    return out


def _version():
    from sphcourse import __version__

    return __version__


def _run_info(label, scene, settings, summary_scene, t, steps):
    """One run's part of a provenance record (JSON types only)."""
    from sphcourse.course.study import _jsonable

    return {"label": label, "scene": scene, "settings": _jsonable(dict(settings)),
            "kernel": summary_scene["kernel"], "N": int(summary_scene["n_particles"]),
            "dim": int(summary_scene["dim"]), "integrator": summary_scene["integrator"],
            "t_final": float(t), "steps": int(steps)}


def _info_from_result(label, res, settings):
    return _run_info(label, res.scene.name, settings, res.scene.describe(), res.t, res.steps)


def _info_from_record(label, scene, settings, rec):
    return _run_info(label, scene, settings, rec.summary["scene"], rec.t, rec.steps)


def provenance_of(figure: str, project: str, runs: list[dict], context: dict,
                  extra: dict | None = None) -> dict:
    """The provenance record of one output.

    Parameters
    ----------
    figure : str
        Name of the output (file stem).
    project : str
    runs : list of dict
        :func:`_run_info` records of the runs shown; an empty list for a figure that
        shows no simulation (e.g. the kernel), whose scene, N and integrator are "n/a".
    context : dict
        ``sphcourse_version``, ``git_revision``, ``code_hash``, ``created_utc``, ``quick``.
    """
    rec = {"figure": figure, "project": project, "runs": runs, **context}
    if extra:
        rec.update(extra)
    return rec


def _kv_pairs(prov):
    """The provenance as ``key=value`` strings (one run: scene=..., kernel=..., N=..., ...)."""
    runs = prov["runs"] or [{"scene": prov.get("scene", "n/a"), "kernel": prov.get("kernel", "n/a"),
                             "N": "n/a", "integrator": "n/a"}]
    parts = []
    for r in runs:
        parts.append(f"scene={r['scene']}; kernel={r['kernel']}; N={r['N']}; integrator={r['integrator']}"
                     + _code_pairs(r))
    tail = f"sphcourse={prov['sphcourse_version']}; git={prov['git_revision']}"
    if prov.get("quick"):
        tail += "; quick preview (shortened runs)"
    return parts, tail


def _code_pairs(run):
    """``"; code=student; student_effects=a,b; author=..."`` for a saved run, ``""`` for a reference run."""
    if "code" not in run:
        return ""
    text = f"; code={run['code']}"
    if run.get("student_effects"):
        text += f"; student_effects={','.join(run['student_effects'])}"
    if run.get("author"):
        text += f"; author={run['author']}"
    return text


def _whose(run):
    """How the stamp names the code of a run: ``"library code"``, ``"student code (A. Student)"``."""
    if "code" not in run:
        return ""
    if run["code"] == "library":
        return "library code"
    by = f" by {run['author']}" if run.get("author") else ""
    rest = " + library" if run["code"] != "student" else ""
    return f"student code{by}: {', '.join(run['student_effects'])}{rest}"


def _author_of(prov):
    """The PDF/PNG ``Author``: the reference runs, or whose code the saved runs shown are."""
    if prov.get("source") != "saved runs":
        return "sphcourse reference run"
    runs = prov["runs"]
    if not runs:
        return "no run (exact solution or theory only)"
    authors = list(dict.fromkeys(r["author"] for r in runs if r.get("author")))
    codes = list(dict.fromkeys(r["code"] for r in runs))
    return (", ".join(authors) + " " if authors else "") + f"(saved runs: {', '.join(codes)} code)"


def _one_line(prov):
    parts, tail = _kv_pairs(prov)
    return " | ".join(parts + [tail])


def _stamp_text(prov):
    """A short human-readable stamp: runs grouped, then the version."""
    runs = prov["runs"]
    if runs:
        groups = {}
        for r in runs:
            groups.setdefault((r["kernel"], r["N"], r["integrator"], _whose(r)), []).append(r["scene"])
        items = []
        for (kernel, n, integ, whose), scenes in groups.items():
            names = list(dict.fromkeys(scenes))
            items.append(f"{', '.join(names)}: {kernel} kernel, N = {n}, {integ}"
                         + (f", {whose}" if whose else ""))
        what = "; ".join(items)
    else:
        what = f"{prov.get('kernel', 'n/a')} kernel (no simulation)"
    text = f"{what} | sphcourse {prov['sphcourse_version']}, git {prov['git_revision']}"
    if prov.get("quick"):
        text += " | QUICK PREVIEW, not for a report"
    return text


# --------------------------------------------------------------------------- writing
@dataclass
class Written:
    """One output of a figure set: a figure (PDF + PNG), a movie (mp4 + GIF) or a table."""

    name: str
    kind: str
    files: list
    caption: str
    provenance: dict = field(default_factory=dict)


class _Writer:
    def __init__(self, outdir, project, stamp, quick, run_folders=None):
        self.outdir = Path(outdir)
        self.project = project
        self.stamp = stamp
        self.quick = quick
        self.outputs = []
        #: outputs not made from saved runs: {"name", "why", "how"} (see :meth:`skip`)
        self.skipped = []
        own = run_folders is not None
        self.context = {"sphcourse_version": _version(), "git_revision": git_revision(),
                        "code_hash": _code_hash(),
                        "created_utc": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
                        "quick": bool(quick),
                        "source": "saved runs" if own else "course reference runs",
                        "command": f"python -m sphcourse figures {project}"
                                   + (" --quick" if quick else "")
                                   + "".join(f" --run {f}" for f in (run_folders or []))}

    def skip(self, name, why, how):
        """Record that output ``name`` was not made: ``why``, and ``how`` to get it."""
        self.skipped.append({"name": name, "why": why, "how": how})

    def provenance(self, name, runs, extra=None):
        return provenance_of(name, self.project, runs, self.context, extra)

    def figure(self, fig, name, caption, runs, kernel=None):
        """Save ``fig`` as NAME.pdf and NAME.png with the provenance; close it."""
        import matplotlib.pyplot as plt

        prov = self.provenance(name, runs, {"caption": caption, **({"kernel": kernel} if kernel else {})})
        line = _one_line(prov)
        parts, tail = _kv_pairs(prov)
        blob = json.dumps(prov, sort_keys=True)
        title = caption.split(". ")[0].rstrip(".")
        if self.stamp:
            _add_stamp(fig, _stamp_text(prov))
        pdf_meta = {"Title": title, "Author": _author_of(prov),
                    "Subject": line, "Keywords": "; ".join(parts + [tail]),
                    "Creator": f"sphcourse {prov['sphcourse_version']} (git {prov['git_revision']}): "
                               f"{self.context['command']}",
                    PROVENANCE_KEY: blob}
        png_meta = {"Title": title, "Author": _author_of(prov), "Description": line,
                    "Keywords": "; ".join(parts + [tail]),
                    "Software": f"sphcourse {prov['sphcourse_version']} (git {prov['git_revision']})",
                    PROVENANCE_KEY: blob}
        pdf = self.outdir / f"{name}.pdf"
        png = self.outdir / f"{name}.png"
        with warnings.catch_warnings():
            # the extra key is legal PDF, matplotlib only warns that it is not a standard one
            warnings.filterwarnings("ignore", message="Unknown infodict keyword")
            fig.savefig(pdf, metadata=pdf_meta, bbox_inches="tight", pad_inches=0.04)
        fig.savefig(png, dpi=PNG_DPI, metadata=png_meta, bbox_inches="tight", pad_inches=0.04)
        plt.close(fig)
        self.outputs.append(Written(name, "figure", [pdf.name, png.name], caption, prov))

    def movie(self, anim, name, caption, runs, fps=10):
        """Save a matplotlib animation as NAME.mp4 and NAME.gif with the provenance."""
        from sphcourse.course.render import save_animation

        prov = self.provenance(name, runs, {"caption": caption})
        if self.stamp:
            anim._fig.text(0.005, 0.005, _stamp_text(prov), ha="left", va="bottom", fontsize=4.5,
                           color="0.45")
        gif, mp4 = save_animation(anim, self.outdir / name, fps=fps)
        line = _one_line(prov)
        _tag_mp4(mp4, caption.split(". ")[0], line, json.dumps(prov, sort_keys=True))
        _tag_gif(gif, line)
        self.outputs.append(Written(name, "movie", [mp4.name, gif.name], caption, prov))

    def table(self, name, caption, text, runs):
        path = self.outdir / f"{name}.md"
        path.write_text(text)
        self.outputs.append(Written(name, "table", [path.name], caption, self.provenance(name, runs)))

    def manifest(self, results):
        data = {"project": self.project, **self.context, "stamp": self.stamp,
                "outputs": [{"name": o.name, "kind": o.kind, "files": o.files, "caption": o.caption,
                             "provenance": o.provenance} for o in self.outputs],
                "results": results}
        if self.context["source"] == "saved runs":
            data["skipped"] = self.skipped
        (self.outdir / "manifest.json").write_text(json.dumps(data, indent=2) + "\n")


def _add_stamp(fig, text):
    """Write ``text`` in small grey letters just under everything the figure shows."""
    bbox = fig.get_tightbbox(fig.canvas.get_renderer())          # inches
    w_in, h_in = fig.get_size_inches()
    fig.text(bbox.x1 / w_in, (bbox.y0 - 0.03) / h_in, text, ha="right", va="top", fontsize=5.5,
             color="0.45")


def _frame_picks(n_snapshots, n_frames):
    """Indices of about ``n_frames`` snapshots, evenly spread, first and last included.

    (Each movie frame is drawn four times by :func:`sphcourse.course.render.save_animation`, twice
    per format: the frame count sets the cost of a movie.)
    """
    return [int(k) for k in np.unique(np.linspace(0, n_snapshots - 1, n_frames).round())]


def _code_hash():
    from sphcourse.course.study import code_version

    return code_version()


def _tag_mp4(path, title, comment, description):
    """Write title/comment/description tags into an mp4 (stream copy, no re-encoding)."""
    import imageio_ffmpeg

    tmp = path.with_name(f".{path.stem}.tagged.mp4")
    cmd = [imageio_ffmpeg.get_ffmpeg_exe(), "-v", "error", "-y", "-i", str(path), "-map", "0",
           "-c", "copy", "-metadata", f"title={title}", "-metadata", f"comment={comment}",
           "-metadata", f"description={description}", "-movflags", "+faststart", str(tmp)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    if proc.returncode != 0 or not tmp.is_file():
        tmp.unlink(missing_ok=True)
        raise RuntimeError(f"could not tag {path.name} with its provenance: {proc.stderr.strip()[-500:]}")
    tmp.replace(path)


def _tag_gif(path, comment):
    """Add a GIF comment extension (0x21 0xFE) with ``comment`` before the first frame."""
    data = path.read_bytes()
    if data[:6] not in (b"GIF87a", b"GIF89a"):
        raise RuntimeError(f"{path.name} is not a GIF file")
    packed = data[10]
    start = 13 + (3 * 2 ** ((packed & 7) + 1) if packed & 0x80 else 0)   # after the colour table
    raw = comment.encode("ascii", "replace")
    blocks = b"".join(bytes([len(raw[i:i + 255])]) + raw[i:i + 255] for i in range(0, len(raw), 255))
    path.write_bytes(b"GIF89a" + data[6:start] + b"\x21\xfe" + blocks + b"\x00" + data[start:])


# --------------------------------------------------------------------------- project 1
@dataclass
class _SodRuns:
    """Project 1's three reference runs and their provenance records (:func:`_run_info`)."""

    viscous: RunResult
    inviscid: RunResult
    classic: RunResult
    infos: dict


def _run_scene(label: str, scene: str, **settings) -> tuple[RunResult, dict]:
    """Run one built-in scene with ``settings``; the result and its provenance record."""
    from sphcourse.scenes import make_scene
    from sphcourse.solver.engine import run

    res = run(make_scene(scene, **settings))
    return res, _info_from_result(label, res, settings)


def _sod_runs() -> _SodRuns:
    """The Table 1 shock tube with and without viscosity, and the classic Sod states.

    Returns
    -------
    _SodRuns
        ``viscous`` (``sod-lab``), ``inviscid`` (``sod-lab-inviscid``), both with a
        snapshot every second step, and ``classic`` (``sod``); ``infos`` holds their
        provenance records under the same keys.
    """
    viscous, i_visc = _run_scene("viscosity on", "sod-lab", snapshot_every=2)
    inviscid, i_invisc = _run_scene("Pi = 0", "sod-lab-inviscid", snapshot_every=2)
    classic, i_classic = _run_scene("classic Sod", "sod")
    return _SodRuns(viscous, inviscid, classic,
                    {"viscous": i_visc, "inviscid": i_invisc, "classic": i_classic})


def figure_kernel(w: _Writer) -> None:
    """``kernel``: the cubic spline kernel and its radial derivative in 1, 2 and 3 dimensions (theory)."""
    import matplotlib.pyplot as plt

    from sphcourse.solver.kernels import get_kernel

    cubic = get_kernel("cubic")
    q = np.linspace(0, 2.5, 501)
    fig, axes = plt.subplots(1, 2, figsize=(8, 3.2))
    for dim, ls in zip((1, 2, 3), ("-", "--", ":"), strict=True):
        axes[0].plot(q, cubic.W(q, 1.0, dim), ls, label=f"{dim}-D")
        axes[1].plot(q, cubic.dWdr(q, 1.0, dim), ls, label=f"{dim}-D")
    axes[0].set(xlabel="$q = r/h$ (dimensionless)", ylabel=r"$h^d\,W$ (dimensionless)",
                title="cubic spline kernel")
    axes[1].set(xlabel="$q = r/h$ (dimensionless)",
                ylabel=r"$h^{d+1}\,\partial W/\partial r$ (dimensionless)", title="its radial derivative")
    for ax in axes:
        ax.axvline(2, color="grey", lw=0.8)
        ax.legend()
        ax.grid(alpha=0.3)
    fig.tight_layout()
    w.figure(fig, "kernel", "The cubic spline kernel W and its radial derivative in 1, 2 and 3 "
             "dimensions, in units of h; the support ends at r = 2h.", [], kernel="cubic")


def figure_sod_inviscid(w: _Writer, runs: _SodRuns) -> None:
    """``sod_inviscid``: the Table 1 profiles at t = 0.2 s without artificial viscosity."""
    from sphcourse.course.plotting import plot_profiles

    fig = plot_profiles([runs.inviscid], labels=[r"$\Pi_{ij} = 0$"])
    w.figure(fig, "sod_inviscid", "Table 1 shock tube at t = 0.2 s without artificial viscosity "
             "(Pi_ij = 0) against the exact solution: density, velocity, pressure and internal "
             "energy.", [runs.infos["inviscid"]])


def figure_sod_viscous(w: _Writer, runs: _SodRuns) -> None:
    """``sod_viscous``: the Table 1 profiles at t = 0.2 s with Monaghan's viscosity."""
    from sphcourse.course.plotting import plot_profiles

    fig = plot_profiles([runs.viscous], labels=["Monaghan viscosity"])
    w.figure(fig, "sod_viscous", "Table 1 shock tube at t = 0.2 s with Monaghan's artificial "
             "viscosity (alpha = beta = 1, varphi = 0.1 h) against the exact solution.",
             [runs.infos["viscous"]])


def figure_sod_comparison(w: _Writer, runs: _SodRuns) -> None:
    """``sod_comparison``: both Table 1 runs on one plot (the manual's Figure 3)."""
    from sphcourse.course.plotting import plot_profiles

    fig = plot_profiles([runs.viscous, runs.inviscid], labels=["viscosity on", r"$\Pi_{ij} = 0$"])
    w.figure(fig, "sod_comparison", "Both runs of Table 1 at t = 0.2 s on one plot, with the exact "
             "solution (the manual's Figure 3).", [runs.infos["viscous"], runs.infos["inviscid"]])


def figure_oscillation_history(w: _Writer, runs: _SodRuns) -> None:
    """``oscillation_history``: the oscillation measure against time, with and without viscosity."""
    import matplotlib.pyplot as plt

    from sphcourse.course.analysis import oscillation_measure

    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    for name, res in (("$\\Pi_{ij} = 0$", runs.inviscid), ("Monaghan viscosity", runs.viscous)):
        snaps = res.snapshots[1:]
        om = [oscillation_measure(res, snapshot=s) for s in snaps]
        ax.plot([s["t"] for s in snaps], [np.nan if v is None else v for v in om], "o-", ms=3, label=name)
    ax.set(xlabel="time $t$ (s)", ylabel="oscillation measure OM (dimensionless)",
           title=oscillation_title(runs.viscous))
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    w.figure(fig, "oscillation_history", "Oscillation measure OM (excess total variation of the "
             "velocity over the exact solution's) against time, with and without viscosity, at each "
             "time over the window where the exact solution then holds (it shrinks as the free ends' "
             "rarefactions come in).", [runs.infos["inviscid"], runs.infos["viscous"]])


def oscillation_title(res) -> str:
    """The title of an OM-against-time plot: where OM is taken, with the window at the run's end."""
    from sphcourse.course.analysis import window_label

    return ("spurious variation of the velocity, where the exact solution holds\n"
            f"(at the end: {window_label(res)})")


#: the (alpha_Pi, beta_Pi) settings of the viscosity_settings figure; (0, 0) is the inviscid run
_VISCOSITY_SETTINGS = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (0.5, 0.5), (1.0, 1.0)]


def _viscosity_setting_runs(runs: _SodRuns) -> tuple[dict, list]:
    """``sod-lab`` for each of :data:`_VISCOSITY_SETTINGS`: {(alpha, beta): result} and the records."""
    results, infos = {}, []
    for a, b in _VISCOSITY_SETTINGS:
        if (a, b) == (0.0, 0.0):
            res, info = runs.inviscid, runs.infos["inviscid"]
        else:
            res, info = _run_scene(f"alpha = {a}, beta = {b}", "sod-lab", alpha=a, beta=b)
        results[(a, b)] = res
        infos.append(info)
    return results, infos


def figure_viscosity_settings(w: _Writer, runs: _SodRuns) -> None:
    """``viscosity_settings``: contact and shock for five viscosity settings (discussion)."""
    results, infos = _viscosity_setting_runs(runs)
    fig = plot_viscosity_settings([(f"α = {a}, β = {b}", res) for (a, b), res in results.items()],
                                  "contact and shock at t = 0.2 s for five viscosity settings")
    w.figure(fig, "viscosity_settings", "Contact and shock at t = 0.2 s for five settings of the "
             "viscosity parameters (alpha_Pi, beta_Pi), against the exact solution.", infos)


def plot_viscosity_settings(labelled: list, title: str):
    """Density and velocity at the contact and the shock of several Table 1 runs, with the exact solution.

    Parameters
    ----------
    labelled : list of (str, run)
        Legend label and run (a RunResult, or a saved run); the exact solution is the first run's.
    title : str

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    from sphcourse.course.analysis import profiles

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for label, res in labelled:
        prof = profiles(res)
        axes[0].plot(prof["x"], prof["rho"], ".", ms=2, label=label)
        axes[1].plot(prof["x"], prof["v"], ".", ms=2, label=label)
    first = labelled[0][1]
    xs = np.linspace(0.05, 0.4, 701)
    ex = first.scene.exact(xs, first.t)
    axes[0].plot(xs, ex.rho, "k-", lw=1, label="exact")
    axes[1].plot(xs, ex.u, "k-", lw=1, label="exact")
    axes[0].set(xlabel="position $x$ (m)", ylabel=r"density $\rho$ (kg m$^{-1}$)", xlim=(0.05, 0.4),
                ylim=(0.2, 0.6))
    axes[1].set(xlabel="position $x$ (m)", ylabel=r"velocity $v$ (m s$^{-1}$)", xlim=(0.05, 0.4),
                ylim=(-0.05, 0.9))
    axes[1].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def figure_sod_classic(w: _Writer, runs: _SodRuns) -> None:
    """``sod_classic``: the classic Sod states against their exact solution (appendix)."""
    from sphcourse.course.plotting import plot_profiles

    fig = plot_profiles([runs.classic], labels=["classic Sod, Eqn. (1)"])
    w.figure(fig, "sod_classic", "The classic Sod states of the manual's Eqn. (1) "
             "(rho_R = 0.125, p_R = 0.1) at t = 0.2 s against their own exact solution.",
             [runs.infos["classic"]])


def figure_wave_diagram(w: _Writer, states: tuple | None = None, problem: str = "the Table 1 problem",
                        t_end: float = 0.2) -> None:
    """``wave_diagram``: the wave paths of a Riemann problem's exact solution (theory).

    ``states`` is ``(left, right, gamma)``, each state (rho, u, p); default the manual's
    Table 1 with gamma = 1.4.
    """
    import matplotlib.pyplot as plt

    from sphcourse.exact.riemann import wave_speeds
    from sphcourse.scenes import TABLE1_LEFT, TABLE1_RIGHT

    left, right, gamma = states if states is not None else (TABLE1_LEFT, TABLE1_RIGHT, 1.4)
    speeds = wave_speeds(tuple(left), tuple(right), gamma=gamma)
    t = np.linspace(0, t_end, 2)
    fig, ax = plt.subplots(figsize=(6.4, 4))
    for nm, s in speeds.items():
        style = {"contact": "k--", "right_shock": "r-", "left_shock": "r-"}.get(nm, "b-")
        ax.plot(s * t, t, style, label=f"{nm.replace('_', ' ')}: {s:+.3f} m/s")
    for s in np.linspace(speeds["left_head"], speeds["left_tail"], 6)[1:-1]:
        ax.plot(s * t, t, "b-", lw=0.4)
    ax.set(xlabel="position $x$ (m)", ylabel="time $t$ (s)", xlim=(-0.4, 0.4), ylim=(0, t_end),
           title=f"wave diagram of {problem} (exact solution)")
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    w.figure(fig, "wave_diagram", f"Wave diagram of {problem.replace('problem', 'Riemann problem')}: "
             "rarefaction fan, contact and shock paths of the exact solution.", [],
             kernel="n/a (exact solution only)")


def movie_shock_tube(w: _Writer, runs: _SodRuns) -> None:
    """``shock_tube``: movie of both Table 1 runs from t = 0 to 0.2 s against the exact solution."""
    anim = animate_shock_tubes([("SPH, viscosity on", runs.viscous, {"ms": 3}),
                                (r"SPH, $\Pi_{ij} = 0$", runs.inviscid, {"ms": 2, "alpha": 0.6})],
                               "Table 1 shock tube")
    w.movie(anim, "shock_tube", "The Table 1 shock tube from t = 0 to 0.2 s, with and without "
            "viscosity, against the exact solution (density and velocity).",
            [runs.infos["viscous"], runs.infos["inviscid"]], fps=7)


def animate_shock_tubes(labelled: list, title: str, n_frames: int = 14):
    """An animation of shock-tube runs' density and velocity against the exact solution.

    Parameters
    ----------
    labelled : list of (str, run, dict)
        Legend label, run (a RunResult or a saved run, with snapshots) and the marker style;
        the frames are about ``n_frames`` of the first run's snapshots, the other runs show
        their snapshot nearest in time, and the exact solution is the first run's.
    title : str
        Each frame's title is ``title`` and the time.
    n_frames : int

    Returns
    -------
    matplotlib.animation.FuncAnimation
    """
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation

    from sphcourse.course.analysis import profiles

    first = labelled[0][1]
    xs = np.linspace(-0.6, 0.6, 1201)
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4))
    dots = [[ax.plot([], [], ".", label=label, **style)[0] for ax in axes] for label, _, style in labelled]
    lines = [ax.plot([], [], "k-", lw=1, label="exact")[0] for ax in axes]
    axes[0].set(xlim=(-0.6, 0.6), ylim=(0, 1.15), xlabel="position $x$ (m)",
                ylabel=r"density $\rho$ (kg m$^{-1}$)")
    axes[1].set(xlim=(-0.6, 0.6), ylim=(-0.2, 1.0), xlabel="position $x$ (m)",
                ylabel=r"velocity $v$ (m s$^{-1}$)")
    axes[0].legend(loc="upper right", fontsize=7)
    heading = fig.suptitle("")
    fig.tight_layout()

    def frame(k):
        t = first.snapshots[k]["t"]
        ex = first.scene.exact(xs, max(t, 1e-12))
        for (_, res, _), pair in zip(labelled, dots, strict=True):
            snap = min(res.snapshots, key=lambda s: abs(s["t"] - t))
            prof = profiles(res, snapshot=snap)
            for d, f in zip(pair, ("rho", "v"), strict=True):
                d.set_data(prof["x"], prof[f])
        for line, q in zip(lines, (ex.rho, ex.u), strict=True):
            line.set_data(xs, q)
        heading.set_text(f"{title}, t = {t:.3f} s")
        return [d for pair in dots for d in pair] + lines

    return FuncAnimation(fig, frame, frames=_frame_picks(len(first.snapshots), n_frames), blit=False)


def comparison_row(res) -> dict:
    """The L1 errors, the oscillation measure and the window they are taken over, for a table row.

    ``L1_rho`` ... ``L1_e`` and ``OM`` (None where undefined), ``window`` (the (lo, hi) of
    :func:`sphcourse.course.analysis.valid_window`, None where no part of the tube is left)
    and ``window_text`` (it in words, or why there is none).
    """
    from sphcourse.course.analysis import l1_errors, oscillation_measure, valid_window_details

    where = valid_window_details(res)
    err = l1_errors(res) or {}
    return {**{f"L1_{k}": err.get(k) for k in ("rho", "v", "p", "e")}, "OM": oscillation_measure(res),
            "window": list(where["window"]) if where["window"] is not None else None,
            "window_text": where["text"]}


def _cell(value, spec):
    return "n/a" if value is None else format(value, spec)


def comparison_cells(row: dict) -> str:
    """The L1, OM and window cells of a results-table row (``| 0.0118 | ... | -0.318 < x < 0.354 |``)."""
    win = row["window"]
    span = "none" if win is None else f"{win[0]:.3g} < x < {win[1]:.3g}"
    return (" | ".join(_cell(row[f"L1_{k}"], ".4f") for k in ("rho", "v", "p", "e"))
            + f" | {_cell(row['OM'], '.2f')} | {span}")


#: the caption's sentence on where the errors of a results table are taken
WINDOW_SENTENCE = ("Each run's errors are taken over the window where its exact solution holds at its "
                   "end time (the last column: the tube less what its free ends' rarefactions have "
                   "reached, 3 h clear of their heads; between wall particles, the whole tube less 3 h "
                   "at each wall).")


def table_project1_results(w: _Writer, runs: _SodRuns) -> list[dict]:
    """``results.md``: L1 errors, oscillation measure and energy drift of the three runs.

    Each over the window where its exact solution holds (:func:`comparison_row`).

    Returns
    -------
    list of dict
        One row per run (the ``runs`` entry of the manifest's results).
    """
    rows = []
    for label, res in (("sod-lab (viscosity on)", runs.viscous),
                       ("sod-lab-inviscid (Pi = 0)", runs.inviscid),
                       ("sod (classic states, Eqn. 1)", runs.classic)):
        rows.append({"run": label, **comparison_row(res), "energy_drift": res.energy_drift(),
                     "steps": res.steps, "t": res.t})
    text = [WINDOW_SENTENCE, "",
            "| run | L1(ρ) (kg m⁻¹) | L1(v) (m s⁻¹) | L1(p) (Pa) | L1(e) (J kg⁻¹) | OM | window (m) "
            "| energy drift |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        text.append(f"| {r['run']} | {comparison_cells(r)} | {r['energy_drift']:.1e} |")
    w.table("results", "L1 errors against the exact solution at t = 0.2 s, oscillation measure and "
            f"relative energy drift of the reference runs. {WINDOW_SENTENCE}", "\n".join(text) + "\n",
            [runs.infos["viscous"], runs.infos["inviscid"], runs.infos["classic"]])
    return rows


def write_project1(w: _Writer) -> dict:
    """Run Project 1's reference runs and write its figures, movie and table, in the set's order.

    Parameters
    ----------
    w : _Writer
        Where the outputs go (and their provenance context).

    Returns
    -------
    dict
        The key numbers, ``{"runs": rows}``, for the manifest.
    """
    runs = _sod_runs()
    figure_kernel(w)
    figure_sod_inviscid(w, runs)
    figure_sod_viscous(w, runs)
    figure_sod_comparison(w, runs)
    figure_oscillation_history(w, runs)
    figure_viscosity_settings(w, runs)
    figure_sod_classic(w, runs)
    figure_wave_diagram(w)
    movie_shock_tube(w, runs)
    return {"runs": table_project1_results(w, runs)}


# --------------------------------------------------------------------------- project 2
#: the runs of chapters 10 and 11, with the same settings (so the book build's cache serves them)
_F6 = ("x", "v", "h", "rho", "e", "phi")


def _p2_specs():
    from sphcourse.constants import DAY

    return {
        "relax": ("planet-relax", {"stop_after": 3.0}, 4, ("x", "v", "h", "rho", "e")),
        "free": ("planet-evolve", {"t_end": 8.0}, 4, ("x", "v", "h", "rho", "e")),
        "head_on": ("collision", {"impact_parameter": 0.0}, 4, _F6),
        "glancing": ("collision", {"impact_parameter": 0.5, "spin_period": 0.41 * DAY}, 4, _F6),
    }


#: what --quick changes: a fraction of a dynamical time (or of the time to contact)
_QUICK = {"relax": {"t_end": 0.6, "stop_after": 0.6}, "free": {"t_end": 0.6},
          "head_on": {"t_end": 0.25}, "glancing": {"t_end": 0.25}}

_LABELS = {"relax": "relaxation with damping", "free": "planet left alone",
           "head_on": "head-on collision", "glancing": "glancing collision of spinning planets"}


def project2_runs(quick: bool = False, progress: bool = False) -> tuple[dict, dict]:
    """The four Project 2 runs (``cached_run`` records) and their provenance records."""
    from sphcourse.course.study import cached_run

    recs, infos = {}, {}
    for key, (scene, settings, every, fields) in _p2_specs().items():
        settings = {**settings, **(_QUICK[key] if quick else {})}
        rec = cached_run(scene, settings, snapshot_every=every, fields=fields, progress=progress)
        recs[key] = rec
        infos[key] = _info_from_record(_LABELS[key], scene, settings, rec)
    return recs, infos


def project2_cached(quick: bool = False) -> bool:
    """Whether all four Project 2 runs are in the ``cached_run`` disk cache (no run is made).

    Mirrors the key of :func:`sphcourse.course.study.cached_run`; if that changes, this says
    False and the runs are simply made again.
    """
    import hashlib

    from sphcourse.course.study import _cache_dir, _machine, _settings_key, code_version

    version = code_version()
    for key, (scene, settings, every, fields) in _p2_specs().items():
        settings = {**settings, **(_QUICK[key] if quick else {})}
        digest = hashlib.sha256(json.dumps(
            {"kind": "run", "scene": scene, "settings": _settings_key(settings), "every": every,
             "fields": list(fields), "code": version, "machine": _machine()},
            sort_keys=True, default=str).encode()).hexdigest()[:24]
        if not (_cache_dir() / f"run-{digest}.npz").is_file():
            return False
    return True


@dataclass
class _PlanetRuns:
    """Project 2's four runs (``cached_run`` records), their provenance records and the Planet file."""

    relax: RunRecord
    free: RunRecord
    head_on: RunRecord
    glancing: RunRecord
    infos: dict
    planet: object

    @property
    def t_dyn(self) -> float:
        """The planet's dynamical time (s), from the run left alone."""
        return self.free.meta["t_dyn"]


def _planet_runs(quick: bool = False, progress: bool = False) -> _PlanetRuns:
    """:func:`project2_runs` (cached or made now) and the planet as read from ``Planet1035.dat``."""
    from sphcourse.io.planet_file import read_planet
    from sphcourse.scenes import data_file

    recs, infos = project2_runs(quick, progress)
    return _PlanetRuns(recs["relax"], recs["free"], recs["head_on"], recs["glancing"], infos,
                       read_planet(data_file("Planet1035.dat")))


def _square(half_width: float) -> tuple:
    """The extent ``(-a, a, -a, a)`` (m) of an image ``half_width`` Jupiter radii each side of 0."""
    a = half_width * JUPITER_RADIUS
    return (-a, a, -a, a)


#: half widths (Jupiter radii) of the images: one planet, a collision, a collision's end state
_PLANET_VIEW, _COLLISION_VIEW, _WIDE_VIEW = 1.4, 2.6, 3.5


def figure_planet_profile(w: _Writer, runs: _PlanetRuns) -> None:
    """``planet_profile``: density against radius before and after relaxation, with the polytrope."""
    import matplotlib.pyplot as plt

    from sphcourse.course.analysis import body_measures
    from sphcourse.exact.polytrope import polytrope_n1

    planet, st = runs.planet, runs.relax.state
    r0 = np.linalg.norm(planet.x - (planet.m[:, None] * planet.x).sum(0) / planet.m.sum(), axis=1)
    rs = np.linalg.norm(st["x"] - body_measures(st)["com"], axis=1)
    rr = np.linspace(0, JUPITER_RADIUS, 300)
    rho_true = polytrope_n1(rr)[0]
    fig, ax = plt.subplots(figsize=(6.4, 4))
    ax.plot(r0 / JUPITER_RADIUS, planet.rho, ".", ms=2, color="0.65", label="initial (Planet1035.dat)")
    ax.plot(rs / JUPITER_RADIUS, st["rho"], ".", ms=2, label="relaxed")
    ax.plot(rr / JUPITER_RADIUS, rho_true, "k-", lw=1, label=r"$n = 1$ polytrope")
    ax.set(xlabel=r"radius $r$ ($R_J$ = 71 492 km)", ylabel=r"density $\rho$ (kg m$^{-3}$)",
           title="Jupiter-like planet before and after relaxation")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    w.figure(fig, "planet_profile", "Density against radius of the 1035-particle planet as read "
             "from the Planet file and after relaxation with damping, with the n = 1 polytrope.",
             [runs.infos["relax"]])


def figure_planet_relaxation(w: _Writer, runs: _PlanetRuns) -> None:
    """``planet_relaxation``: radius, core density and kinetic/binding energy against time."""
    t_dyn = runs.t_dyn
    fig = plot_planet_relaxation([("left alone", runs.free), ("with damping", runs.relax)], t_dyn)
    w.figure(fig, "planet_relaxation", f"The planet left alone rings; with damping it settles. "
             f"Radius, core density and kinetic/binding energy against time "
             f"(t_dyn = {t_dyn:.0f} s).", [runs.infos["free"], runs.infos["relax"]])


def plot_planet_relaxation(labelled: list, t_dyn: float):
    """Radius holding 90 % of the mass, core density and E_kin / |E_pot| of planet runs against time.

    Parameters
    ----------
    labelled : list of (str, run)
        Legend label and run (a ``cached_run`` record or a saved run, with snapshots).
    t_dyn : float
        The planet's dynamical time (s), the unit of the time axes.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    from sphcourse.course.analysis import body_history

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    for label, rec in labelled:
        bh = body_history(rec.snapshots, rec.state["m"])
        h = rec.history
        axes[0].plot(bh["t"] / t_dyn, bh["r90"] / bh["r90"][0], label=label)
        axes[1].plot(bh["t"] / t_dyn, bh["rho_core"], label=label)
        axes[2].semilogy(h["t"][1:] / t_dyn, h["E_kinetic"][1:] / np.abs(h["E_potential"][1:]),
                         label=label)
    axes[2].axhline(1e-4, color="k", lw=0.8, ls="--", label="stopping rule $10^{-4}$")
    time_label = r"time $t/t_\mathrm{dyn}$ (dimensionless)"
    axes[0].set(xlabel=time_label, ylabel=r"$r_{90}(t)/r_{90}(0)$ (dimensionless)",
                title="radius holding 90 % of the mass")
    axes[1].set(xlabel=time_label, ylabel=r"core density (kg m$^{-3}$)",
                title="mean density of the inner 4 % of the mass")
    axes[2].set(xlabel=time_label, ylabel=r"$E_\mathrm{kin}/|E_\mathrm{pot}|$ (dimensionless)",
                title="kinetic / binding energy")
    for ax in axes:
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def figure_planet_rendering(w: _Writer, runs: _PlanetRuns) -> None:
    """``planet_rendering``: the relaxed planet rendered (the manual's Figure 8 style)."""
    import matplotlib.pyplot as plt

    from sphcourse.course import render

    st = runs.relax.state
    fig, axes = plt.subplots(1, 2, figsize=(9.5, 4))
    render.render_pair(st["x"], st["m"], st["h"], extent=_square(_PLANET_VIEW), resolution=200,
                       length_unit=JUPITER_RADIUS, length_label="$R_J$", axes=axes)
    fig.tight_layout()
    w.figure(fig, "planet_rendering", "The relaxed planet: column density along z and the density "
             "on the mid-plane z = 0.", [runs.infos["relax"]])


def figure_collision_geometry(w: _Writer, runs: _PlanetRuns) -> None:
    """``collision_geometry``: the set-up of both collisions (start, contact, point-mass paths)."""
    import matplotlib.pyplot as plt

    from sphcourse.course.plotting import plot_collision_geometry

    head_on = runs.head_on
    M, R, v_rel = head_on.meta["M"], head_on.meta["R"], head_on.meta["v_rel"]
    fig, axes = plt.subplots(1, 2, figsize=(9, 4))
    for ax, rec in zip(axes, (head_on, runs.glancing), strict=True):
        plot_collision_geometry(M, R, rec.meta["v_rel"], rec.meta["impact_parameter"], ax=ax)
    fig.tight_layout()
    w.figure(fig, "collision_geometry", f"Set-up of the two collisions: the planets at the start "
             f"(filled), at contact (dashed) and the point-mass paths, v_rel = {v_rel / 1e3:.1f} km/s "
             f"(the mutual escape speed).", [runs.infos["head_on"], runs.infos["glancing"]])


def _collision_frames(rec: RunRecord, title: str, k: int = 4):
    """A figure of ``k`` column-density images of a collision, evenly spread in its snapshots."""
    import matplotlib.pyplot as plt

    from sphcourse.course import render

    picks = np.linspace(0, len(rec.snapshots) - 1, k).round().astype(int)
    fig, axes = plt.subplots(1, k, figsize=(4 * k, 3.6))
    m = rec.state["m"]
    top = None
    for ax, i in zip(axes, picks, strict=True):
        s = rec.snapshots[i]
        img = render.column_density(s["x"], m, s["h"], extent=_square(_COLLISION_VIEW), resolution=200)
        top = top or float(img.data.max())
        render.plot_image(img, ax, JUPITER_RADIUS, "$R_J$", vmin=top * 1e-3, vmax=top,
                          colorbar=(ax is axes[-1]), title=f"t = {s['t'] / 3600:.2f} h")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def figure_collision_head_on(w: _Writer, runs: _PlanetRuns) -> None:
    """``collision_head_on``: the head-on collision at four times (column density)."""
    fig = _collision_frames(runs.head_on, "head-on collision at the escape speed: column density along z")
    w.figure(fig, "collision_head_on", "Head-on collision of two relaxed planets at the mutual escape "
             "speed: column density along z at four times.", [runs.infos["head_on"]])


def figure_collision_glancing(w: _Writer, runs: _PlanetRuns) -> None:
    """``collision_glancing``: the glancing collision of spinning planets at four times."""
    fig = _collision_frames(runs.glancing,
                            "glancing collision (b = 0.5) of spinning planets: column density along z")
    w.figure(fig, "collision_glancing", "Glancing collision (impact parameter 0.5 (R1 + R2)) of planets "
             "spinning with Jupiter's period: column density along z at four times.",
             [runs.infos["glancing"]])


def _momentum_scale(rec: RunRecord) -> float:
    """``M v_rel / 2``, the scale of a collision's momentum (kg m/s)."""
    return 0.5 * rec.state["m"].sum() * rec.meta["v_rel"]


def _plot_conservation(rec: RunRecord, label: str, axes) -> None:
    """Energies, momentum change and angular-momentum change of one collision on three axes."""
    h = rec.history
    t = h["t"] / 3600
    scale = _momentum_scale(rec)
    for key, name in (("E_kinetic", "kinetic"), ("E_internal", "thermal"),
                      ("E_potential", "gravitational"), ("E_total", "total")):
        axes[0].plot(t, h[key], label=name, lw=2 if key == "E_total" else 1)
    axes[1].plot(t, np.linalg.norm(h["momentum"] - h["momentum"][0], axis=1) / scale)
    dL = h["angular_momentum"][:, 2] - h["angular_momentum"][0, 2]
    axes[2].plot(t, dL / (scale * rec.meta["R"]))
    axes[0].set(xlabel="time $t$ (h)", ylabel="energy (J)", title=f"{label}: energies")
    axes[1].set(xlabel="time $t$ (h)",
                ylabel=r"$|\mathbf{p}(t) - \mathbf{p}(0)| / (M v / 2)$ (dimensionless)",
                title="linear momentum")
    axes[1].set_yscale("symlog", linthresh=1e-16)
    axes[2].set(xlabel="time $t$ (h)", ylabel=r"$[L_z(t) - L_z(0)] / (M v R / 2)$ (dimensionless)",
                title="angular momentum")
    axes[0].legend(fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)


def figure_collision_conservation(w: _Writer, runs: _PlanetRuns) -> None:
    """``collision_conservation``: energies, momentum and angular momentum of both collisions."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(14, 7))
    _plot_conservation(runs.head_on, "head-on", axes[0])
    _plot_conservation(runs.glancing, "glancing", axes[1])
    fig.tight_layout()
    w.figure(fig, "collision_conservation", "Energies, change of linear momentum and change of "
             "angular momentum against time for both collisions.",
             [runs.infos["head_on"], runs.infos["glancing"]])


def figure_collision_final(w: _Writer, runs: _PlanetRuns) -> None:
    """``collision_final``: the end state of the glancing collision."""
    import matplotlib.pyplot as plt

    from sphcourse.course import render

    glancing = runs.glancing
    s = glancing.state
    fig, axes = plt.subplots(1, 2, figsize=(9.5, 4))
    render.render_pair(s["x"], s["m"], s["h"], extent=_square(_WIDE_VIEW), resolution=200,
                       length_unit=JUPITER_RADIUS, length_label="$R_J$", axes=axes,
                       title=f"glancing collision at t = {glancing.t / 3600:.2f} h")
    fig.tight_layout()
    w.figure(fig, "collision_final", "End of the glancing collision: column density along z and "
             "the density on the mid-plane.", [runs.infos["glancing"]])


def _snapshot_picks(rec: RunRecord, n: int) -> list:
    """About ``n`` of the run's snapshots, evenly spread (:func:`_frame_picks`)."""
    return [rec.snapshots[k] for k in _frame_picks(len(rec.snapshots), n)]


def movie_collision_glancing(w: _Writer, runs: _PlanetRuns) -> None:
    """``collision_glancing_movie``: the glancing collision of spinning planets (column density)."""
    from sphcourse.course import render

    glancing = runs.glancing
    anim = render.animate_snapshots(_snapshot_picks(glancing, 15), glancing.state["m"],
                                    extent=_square(_WIDE_VIEW), resolution=140, length_unit=JUPITER_RADIUS,
                                    length_label="$R_J$", time_unit=3600, time_label="h",
                                    title="b = 0.5, spinning")
    w.movie(anim, "collision_glancing_movie", "Movie of the glancing collision of spinning planets "
            "(column density along z).", [runs.infos["glancing"]], fps=5)


def movie_collision_head_on(w: _Writer, runs: _PlanetRuns) -> None:
    """``collision_head_on_movie``: the head-on collision (column density)."""
    from sphcourse.course import render

    head_on = runs.head_on
    anim = render.animate_snapshots(_snapshot_picks(head_on, 15), head_on.state["m"],
                                    extent=_square(_COLLISION_VIEW), resolution=140,
                                    length_unit=JUPITER_RADIUS, length_label="$R_J$", time_unit=3600,
                                    time_label="h", title="head-on")
    w.movie(anim, "collision_head_on_movie", "Movie of the head-on collision (column density along z).",
            [runs.infos["head_on"]], fps=5)


def movie_planet_relaxation(w: _Writer, runs: _PlanetRuns) -> None:
    """``planet_relaxation_movie``: the planet's relaxation with damping (mid-plane density)."""
    from sphcourse.course import render

    relax = runs.relax
    anim = render.animate_snapshots(_snapshot_picks(relax, 10), relax.state["m"], kind="slice",
                                    extent=_square(_PLANET_VIEW), resolution=120, length_unit=JUPITER_RADIUS,
                                    length_label="$R_J$", time_unit=runs.t_dyn,
                                    time_label=r"$t_\mathrm{dyn}$", title="relaxation")
    w.movie(anim, "planet_relaxation_movie", "Movie of the planet's relaxation with damping "
            "(density on the mid-plane).", [runs.infos["relax"]], fps=4)


def _collision_rows(runs: _PlanetRuns) -> list[dict]:
    """Steps, conservation and bound mass of both collisions, one row each."""
    from sphcourse.course.analysis import bound_mass_fraction

    rows = []
    for label, rec in (("head-on", runs.head_on), ("glancing, spinning", runs.glancing)):
        h = rec.history
        scale = _momentum_scale(rec)
        L = h["angular_momentum"]
        dp = np.linalg.norm(h["momentum"] - h["momentum"][0], axis=1)
        rows.append({"run": label, "steps": rec.steps, "t_end_h": rec.t / 3600,
                     "momentum_change": float(np.max(dp)) / scale,
                     "energy_drift": rec.energy_drift(),
                     "Lz_change": float(np.max(np.abs(L[:, 2] - L[0, 2])) / (scale * rec.meta["R"])),
                     "bound_mass_fraction": bound_mass_fraction(rec.state)})
    return rows


def _planet_rows(runs: _PlanetRuns) -> dict:
    """The planet's numbers: dynamical time, the relaxation, the radius and core density ratios."""
    from sphcourse.course.analysis import body_history

    free, relax, t_dyn = runs.free, runs.relax, runs.t_dyn
    bf, br = body_history(free.snapshots, free.state["m"]), body_history(relax.snapshots, relax.state["m"])
    return {"t_dyn_s": t_dyn, "relax_steps": relax.steps, "relax_stopped_by": relax.summary["stopped_by"],
            "relax_t_over_t_dyn": relax.t / t_dyn,
            "free_r90_min": float(bf["r90"].min() / bf["r90"][0]),
            "free_r90_max": float(bf["r90"].max() / bf["r90"][0]),
            "relaxed_r90_ratio": float(br["r90"][-1] / br["r90"][0]),
            "relaxed_core_density_ratio": float(br["rho_core"][-1] / br["rho_core"][0])}


def table_project2_results(w: _Writer, runs: _PlanetRuns) -> dict:
    """``results.md``: conservation and bound mass of the two collisions; the planet's relaxation.

    Returns
    -------
    dict
        ``{"collisions": rows, "planet": numbers}``, the manifest's results.
    """
    rows, planet_rows = _collision_rows(runs), _planet_rows(runs)
    relax, t_dyn = runs.relax, runs.t_dyn
    text = ["| run | steps | t_end (h) | max \\|Δp\\| / (M v/2) | energy drift "
            "| max \\|ΔL_z\\| / (M v R/2) | bound mass fraction |",
            "|---|---|---|---|---|---|---|"]
    for r in rows:
        text.append(f"| {r['run']} | {r['steps']} | {r['t_end_h']:.2f} | {r['momentum_change']:.1e} | "
                    f"{r['energy_drift']:.1e} | {r['Lz_change']:.1e} | {r['bound_mass_fraction']:.3f} |")
    text += ["", "| planet | value |", "|---|---|",
             f"| dynamical time t_dyn | {t_dyn:.0f} s |",
             f"| relaxation | {relax.steps} steps, stopped at t = {relax.t / t_dyn:.2f} t_dyn "
             f"({relax.summary['stopped_by'].replace('|', '&#124;')}) |",
             f"| left alone: r90 / r90(0) | between {planet_rows['free_r90_min']:.3f} and "
             f"{planet_rows['free_r90_max']:.3f} |",
             f"| relaxed: r90 / r90(0), core density ratio | {planet_rows['relaxed_r90_ratio']:.3f}, "
             f"{planet_rows['relaxed_core_density_ratio']:.3f} |"]
    w.table("results", "Conservation and bound mass of the two collisions; the planet's relaxation.",
            "\n".join(text) + "\n", list(runs.infos.values()))
    return {"collisions": rows, "planet": planet_rows}


def write_project2(w: _Writer, progress: bool = False) -> dict:
    """Make (or reuse) Project 2's runs and write its figures, movies and table, in the set's order.

    Parameters
    ----------
    w : _Writer
        Where the outputs go; ``w.quick`` selects the shortened runs.
    progress : bool
        Progress bars for the runs that are not cached.

    Returns
    -------
    dict
        The key numbers (collisions and planet) for the manifest.
    """
    runs = _planet_runs(w.quick, progress)
    figure_planet_profile(w, runs)
    figure_planet_relaxation(w, runs)
    figure_planet_rendering(w, runs)
    figure_collision_geometry(w, runs)
    figure_collision_head_on(w, runs)
    figure_collision_glancing(w, runs)
    figure_collision_conservation(w, runs)
    figure_collision_final(w, runs)
    movie_collision_glancing(w, runs)
    movie_collision_head_on(w, runs)
    movie_planet_relaxation(w, runs)
    return table_project2_results(w, runs)


# --------------------------------------------------------------------------- registry and entry points
@dataclass(frozen=True)
class FigureSet:
    """A project's figures: the function that makes them and what it writes."""

    name: str
    description: str
    make: object
    figures: tuple
    movies: tuple
    tables: tuple = ("results",)

    def files(self) -> list[str]:
        """Every file the set writes (file names inside OUTDIR)."""
        out = [f"{n}.{ext}" for n in self.figures for ext in ("pdf", "png")]
        out += [f"{n}.{ext}" for n in self.movies for ext in ("mp4", "gif")]
        out += [f"{n}.md" for n in self.tables]
        return sorted(out + ["manifest.json"])


FIGURE_SETS = {
    "project1": FigureSet(
        "project1", "Project 1, the Sod shock tube (chapters 4-8)", write_project1,
        figures=("kernel", "sod_inviscid", "sod_viscous", "sod_comparison", "oscillation_history",
                 "viscosity_settings", "sod_classic", "wave_diagram"),
        movies=("shock_tube",)),
    "project2": FigureSet(
        "project2", "Project 2, planetary collisions (chapters 9-11)", write_project2,
        figures=("planet_profile", "planet_relaxation", "planet_rendering", "collision_geometry",
                 "collision_head_on", "collision_glancing", "collision_conservation", "collision_final"),
        movies=("collision_glancing_movie", "collision_head_on_movie", "planet_relaxation_movie")),
}


def _check_outdir(outdir: Path, overwrite: bool) -> None:
    """Refuse an output path that is a file, or a folder holding files without ``overwrite``."""
    if outdir.exists() and not outdir.is_dir():
        raise FileExistsError(f"{outdir} exists and is not a folder")
    if outdir.is_dir() and any(outdir.iterdir()) and not overwrite:
        raise FileExistsError(f"output folder {outdir} already holds files; "
                              "choose another or pass --overwrite")


def _move_outputs(tmp: Path, outdir: Path, names: list[str]) -> list[Path]:
    """Move the files ``names`` from ``tmp`` into ``outdir``, ``manifest.json`` last."""
    outdir.mkdir(parents=True, exist_ok=True)
    out = []
    for name in names:
        if name != "manifest.json":
            (tmp / name).replace(outdir / name)
            out.append(outdir / name)
    (tmp / "manifest.json").replace(outdir / "manifest.json")
    out.append(outdir / "manifest.json")
    return out


def make_figures(project: str, outdir: str | Path, stamp: bool = True, overwrite: bool = False,
                 quick: bool = False, progress: bool = False,
                 runs: list[str | Path] | None = None) -> list[Path]:
    """Write the figures, movies, ``results.md`` and ``manifest.json`` of ``project`` into ``outdir``.

    Parameters
    ----------
    project : {"project1", "project2"}
    outdir : path
        Created if needed. A folder that already holds files is refused unless
        ``overwrite``; then the files of this set are replaced (a file of the set that
        this call does not write, e.g. a reference figure the saved runs cannot give, is
        removed, so that no earlier figure stays behind) and any other file (e.g. your
        report) is left alone.
    stamp : bool
        Draw the one-line provenance under each figure (and in a corner of each movie).
    quick : bool
        Project 2: shortened runs, a preview of the layout (marked as such). Project 1's
        runs are short anyway and always complete.
    progress : bool
        Progress bars for the Project 2 runs that are not cached.
    runs : list of path, optional
        Saved run folders (``python -m sphcourse run --output``, or
        :func:`sphcourse.course.run_folder.save_run`; a folder of run folders counts as
        each of them): the figures are drawn from them instead of the course's reference
        runs (:mod:`sphcourse.course.own_figures`), each figure's provenance saying whose
        code the run was; the figures those runs cannot give are skipped and listed in the
        manifest's ``skipped``, each with the run that would give it.

    Returns
    -------
    list of Path
        The files written, ``manifest.json`` last.

    Raises
    ------
    ValueError
        Unknown project; ``quick`` for Project 1 or with ``runs``; no run in ``runs`` for this project.
    FileNotFoundError, sphcourse.course.run_folder.RunFolderError
        A path of ``runs`` that does not exist or is not a run folder (nothing is written).
    FileExistsError
        ``outdir`` holds files and ``overwrite`` is False.
    """
    if project not in FIGURE_SETS:
        raise ValueError(f"unknown figure set {project!r}; known: {', '.join(sorted(FIGURE_SETS))}")
    fs = FIGURE_SETS[project]
    if quick and project != "project2":
        raise ValueError(f"quick shortens Project 2's runs only; {project}'s figures always come "
                         "from the complete runs")
    saved = _saved_runs(runs, quick)
    outdir = Path(outdir)
    _check_outdir(outdir, overwrite)
    outdir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{outdir.name}.", dir=outdir.parent))
    try:
        w = _Writer(tmp, project, stamp, quick, run_folders=None if saved is None else list(map(str, runs)))
        results = _make(fs, w, saved, progress)
        w.manifest(results)
        written = sorted(p.name for p in tmp.iterdir())
        expected = fs.files() if saved is None else sorted([f for o in w.outputs for f in o.files]
                                                           + ["manifest.json"])
        if written != expected:
            raise RuntimeError(f"figure set {project} wrote {written}, expected {expected}")
        out = _move_outputs(tmp, outdir, written)
        for stale in set(fs.files()) - set(written):    # an earlier set's file these runs did not give
            (outdir / stale).unlink(missing_ok=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out


def _saved_runs(runs, quick):
    """The saved runs of ``runs`` (None for the reference runs), read before anything is written."""
    if runs is None:
        return None
    from sphcourse.course.run_folder import find_runs

    if quick:
        raise ValueError("--quick shortens the course's reference runs; with --run the figures come from "
                         "your saved runs as they are: leave out --quick")
    if isinstance(runs, (str, Path)) or not runs:
        raise ValueError(f"runs must be a non-empty list of run folders, got {runs!r}")
    return find_runs(runs)


def _make(fs, w, saved, progress):
    """Write a figure set's outputs with ``w``: from the reference runs, or from the saved runs."""
    if saved is not None:
        from sphcourse.course import own_figures

        return own_figures.WRITERS[fs.name](w, saved)
    if fs.name == "project2":
        return fs.make(w, progress=progress)
    return fs.make(w)


def project1(outdir: str | Path, stamp: bool = True, overwrite: bool = False) -> list[Path]:
    """Project 1's figures (Sod shock tube) into ``outdir``; see :func:`make_figures`."""
    return make_figures("project1", outdir, stamp=stamp, overwrite=overwrite)


def project2(outdir: str | Path, stamp: bool = True, overwrite: bool = False, quick: bool = False,
             progress: bool = False) -> list[Path]:
    """Project 2's figures (planets and collisions) into ``outdir``; see :func:`make_figures`."""
    return make_figures("project2", outdir, stamp=stamp, overwrite=overwrite, quick=quick,
                        progress=progress)


def timed(project: str, outdir: str | Path, **kw) -> tuple[list[Path], float]:
    """:func:`make_figures` and its wall time in seconds."""
    t0 = time.perf_counter()
    files = make_figures(project, outdir, **kw)
    return files, time.perf_counter() - t0

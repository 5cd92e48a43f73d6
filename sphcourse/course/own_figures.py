r"""The report figures from the student's own saved runs.

::

    python -m sphcourse run sod-lab --set snapshot_every=2 --output runs/viscous
    python -m sphcourse run sod-lab-inviscid --set snapshot_every=2 --output runs/inviscid
    python -m sphcourse figures project1 report/figures/project1 --run runs/viscous --run runs/inviscid

``--run DIR`` (repeatable; a folder of run folders counts as each of them) names saved
run folders (:mod:`sphcourse.course.run_folder`: written by ``python -m sphcourse run``,
or by :func:`~sphcourse.course.run_folder.save_run` for a scene with the student's own
functions as effects). Each figure of the project that those runs can give is drawn
from them, under the same file name as the course's reference figure (so the report
template's placeholders name it), and its provenance (metadata, stamp, ``manifest.json``)
records, for every run shown, its folder, whose code its effects were (``code``:
``library``, ``student`` or ``student and library``, with the student's effects and
functions), the ``author`` where recorded, the scene, kernel, N and integrator.

A figure the runs cannot give is skipped, with a line (and an entry of the manifest's
``skipped``) saying which run would give it. Runs are sorted by their scene:

* Project 1: ``sod-lab`` (with viscosity; without, when its viscosity is
  alpha = beta = 0), ``sod-lab-inviscid``, ``sod`` (the classic states). The
  oscillation history and the movie need snapshots (``--set snapshot_every=2``);
  the viscosity-settings figure needs Table 1 runs with at least three settings; the
  kernel figure is theory, not a result of a run, and is never drawn from one.
* Project 2: ``planet-relax``, ``planet-evolve``, the collisions (head-on when the
  impact parameter is 0, else glancing); one run of each. The relaxation history, the
  collision sequences and the movies need snapshots with ``x`` and ``h``, which only a
  run saved from Python keeps (``scene.outputs = Snapshots(...)``).
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from sphcourse.constants import JUPITER_RADIUS
from sphcourse.course.figures import (
    _COLLISION_VIEW,
    _PLANET_VIEW,
    _WIDE_VIEW,
    WINDOW_SENTENCE,
    _collision_frames,
    _momentum_scale,
    _plot_conservation,
    _run_info,
    _snapshot_picks,
    _square,
    _Writer,
    animate_shock_tubes,
    comparison_cells,
    comparison_row,
    figure_wave_diagram,
    oscillation_title,
    plot_planet_relaxation,
    plot_viscosity_settings,
)
from sphcourse.course.run_folder import RunFolderError

if TYPE_CHECKING:
    from sphcourse.course.run_folder import SavedRun

__all__ = ["run_record", "write_project1", "write_project2", "WRITERS", "P1_SCENES", "P2_SCENES"]

#: the scenes whose runs Project 1's figures are drawn from
P1_SCENES = ("sod-lab", "sod-lab-inviscid", "sod")
#: the scenes whose runs Project 2's figures are drawn from
P2_SCENES = ("planet-relax", "planet-evolve", "collision", "planet-collision")

#: how to keep snapshots of a planet run, for the skip lines
_PLANET_SNAPSHOTS = ("in Python: scene.outputs = Snapshots(every=4, fields=('x', 'v', 'h', 'rho', 'e')) "
                     "before run(scene), then save_run(result, FOLDER) (sphcourse.course.run_folder)")


# --------------------------------------------------------------------------- whose run
def _name(saved: SavedRun) -> str:
    return saved.folder.name or str(saved.folder)


def _label(saved: SavedRun) -> str:
    """A legend entry: the run folder and whose code, ``"myrun (student code)"``."""
    return f"{_name(saved)} ({'library code' if saved.code['by'] == 'library' else 'student code'})"


def run_record(saved: SavedRun) -> dict:
    """The provenance record of a saved run: the reference runs' keys, and whose code it was.

    Parameters
    ----------
    saved : SavedRun

    Returns
    -------
    dict
        ``label, scene, settings, kernel, N, dim, integrator, t_final, steps`` as for the
        reference runs, and ``code``, ``student_effects``, ``student_functions``,
        ``replaced_effects``, ``author`` (None if not recorded) and ``run_folder``.
    """
    info = _run_info(_label(saved), saved.scene.name, saved.summary.get("settings") or {},
                     saved.summary["scene"], saved.t, saved.steps)
    info.update({"code": saved.code["by"], "student_effects": saved.code["student_effects"],
                 "student_functions": saved.code["student_functions"],
                 "replaced_effects": saved.code["replaced"], "author": saved.author,
                 "run_folder": str(saved.folder)})
    return info


def _code_sentence(runs: list) -> str:
    """The caption's sentence on whose code each run shown is."""
    parts = []
    for s in runs:
        if s.code["by"] == "library":
            whose = "the library's code"
        else:
            whose = (f"student code{f' by {s.author}' if s.author else ''}: "
                     f"{', '.join(s.code['student_effects'])}")
            if s.code["by"] != "student":
                whose += "; the other effects the library's"
        parts.append(f"{_name(s)} ({whose})")
    return f"Saved run{'s' if len(parts) > 1 else ''}: {'; '.join(parts)}."


def _unused(w: _Writer, saved: SavedRun, why: str, how: str) -> None:
    w.skip(f"--run {saved.folder}", why, how)


# --------------------------------------------------------------------------- project 1
def _viscosity_params(saved: SavedRun) -> list[dict]:
    """The parameters of the run's effects that have a viscosity ``alpha`` (library's or student's)."""
    return [e.get("params", {}) for e in saved.scene.effects if "alpha" in e.get("params", {})]


def _tube_role(saved: SavedRun) -> str | None:
    """``viscous``, ``inviscid`` or ``classic`` for a Project 1 run; None for another run."""
    name = saved.scene.name
    if saved.scene.particles.dim != 1 or saved.scene.exact is None or name not in P1_SCENES:
        return None
    if name == "sod":
        return "classic"
    if name == "sod-lab-inviscid":
        return "inviscid"
    visc = _viscosity_params(saved)
    if visc and all(float(p["alpha"]) == 0 and float(p.get("beta", 0)) == 0 for p in visc):
        return "inviscid"
    if not visc and saved.code["by"] == "library":
        return "inviscid"                     # a library sod-lab whose viscosity was removed
    return "viscous"


def _sort_project1(w: _Writer, saved: list) -> dict:
    roles = {"viscous": [], "inviscid": [], "classic": []}
    for s in saved:
        role = _tube_role(s)
        if role is None:
            _unused(w, s, f"scene {s.scene.name!r} ({s.scene.particles.dim}-D) is not a Project 1 run "
                          f"({', '.join(P1_SCENES)})",
                    "give it to figures project2" if s.scene.particles.dim == 3 else "not drawn")
        else:
            roles[role].append(s)
    if not any(roles.values()):
        raise RunFolderError("none of the --run folders is a Project 1 run (scene sod-lab, "
                             "sod-lab-inviscid or sod); write one with: python -m sphcourse run "
                             "sod-lab --output runs/viscous")
    return roles


def _profiles(w: _Writer, name: str, runs: list, what: str, how: str, need: str = "") -> None:
    """Density, velocity, pressure and internal energy of ``runs`` against the exact solution."""
    from sphcourse.course.plotting import plot_profiles

    if not runs:
        w.skip(name, need or f"needs a Table 1 run {what}", how)
        return
    problem = "The classic Sod shock tube" if runs[0].scene.name == "sod" else "Table 1 shock tube"
    fig = plot_profiles(runs, labels=[_label(s) for s in runs])
    w.figure(fig, name, f"{problem} at t = {runs[0].t:.3g} s {what}, against the exact solution: density, "
             f"velocity, pressure and internal energy. {_code_sentence(runs)}", [run_record(s) for s in runs])


def _oscillation_history(w: _Writer, tubes: list) -> None:
    """``oscillation_history``: the oscillation measure of each run with snapshots against time."""
    import matplotlib.pyplot as plt

    from sphcourse.course.analysis import oscillation_measure

    kept = [s for s in tubes if sum(snap["t"] > 0 for snap in s.snapshots) >= 2]
    if not kept:
        w.skip("oscillation_history", "needs a shock-tube run with snapshots",
               "python -m sphcourse run sod-lab --set snapshot_every=2 --output runs/viscous "
               "(in Python: make_scene('sod-lab', snapshot_every=2), run, save_run)")
        return
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    for s in kept:
        snaps = [snap for snap in s.snapshots if snap["t"] > 0]
        om = [oscillation_measure(s, snapshot=snap) for snap in snaps]
        ax.plot([snap["t"] for snap in snaps], [np.nan if v is None else v for v in om],
                "o-", ms=3, label=_label(s))
    ax.set(xlabel="time $t$ (s)", ylabel="oscillation measure OM (dimensionless)",
           title=oscillation_title(kept[0]))
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    w.figure(fig, "oscillation_history", "Oscillation measure OM (excess total variation of the velocity "
             "over the exact solution's) against time, at each time over the window where the exact "
             f"solution then holds. {_code_sentence(kept)}", [run_record(s) for s in kept])


def _viscosity_label(saved: SavedRun) -> str:
    visc = _viscosity_params(saved)
    if not visc:
        return "α = 0, β = 0" if _tube_role(saved) == "inviscid" else "viscosity (parameters not recorded)"
    return f"α = {float(visc[0]['alpha']):g}, β = {float(visc[0].get('beta', 0)):g}"


#: the viscosity of the manual's runs (sod-lab's defaults), and a student's whose parameters are unknown
_MAIN_VISCOSITY = ("α = 1, β = 1", "viscosity (parameters not recorded)")


def _viscosity_settings(w: _Writer, table1: list) -> None:
    """``viscosity_settings``: contact and shock of Table 1 runs with at least three viscosity settings."""
    by_setting = {}
    for s in table1:
        by_setting.setdefault(_viscosity_label(s), s)
    if len(by_setting) < 3:
        w.skip("viscosity_settings", f"needs Table 1 runs with at least three viscosity settings (got "
               f"{len(by_setting)})", "python -m sphcourse run sod-lab --set alpha=1 --set beta=0 --output "
               "runs/a1b0 (and alpha=0 beta=1, alpha=0.5 beta=0.5, ...), each another --run")
        return
    runs = list(by_setting.values())
    fig = plot_viscosity_settings([(f"{k}: {_name(s)}", s) for k, s in by_setting.items()],
                                  f"contact and shock at t = {runs[0].t:.3g} s for "
                                  f"{len(runs)} viscosity settings")
    w.figure(fig, "viscosity_settings", f"Contact and shock at t = {runs[0].t:.3g} s for {len(runs)} "
             f"settings of the viscosity parameters, against the exact solution. {_code_sentence(runs)}",
             [run_record(s) for s in runs])


def _wave_diagram(w: _Writer, tubes: list) -> None:
    """``wave_diagram``: the exact solution's waves for the states of the first shock-tube run."""
    first = tubes[0]
    meta = first.scene.meta
    problem = "the Table 1 problem" if first.scene.name != "sod" else "Sod's classic problem"
    figure_wave_diagram(w, (meta["left"], meta["right"], float(meta["gamma"])), problem, t_end=first.t)


def _shock_tube_movie(w: _Writer, tubes: list) -> None:
    """``shock_tube``: a movie of the Table 1 runs that kept snapshots."""
    kept = [s for s in tubes if len(s.snapshots) >= 2]
    if not kept:
        w.skip("shock_tube", "needs a Table 1 run with snapshots",
               "python -m sphcourse run sod-lab --set snapshot_every=2 --output runs/viscous")
        return
    styles = [{"ms": 3}, {"ms": 2, "alpha": 0.6}]
    anim = animate_shock_tubes([(f"SPH, {_label(s)}", s, styles[min(k, 1)]) for k, s in enumerate(kept)],
                               "Table 1 shock tube")
    w.movie(anim, "shock_tube", f"The Table 1 shock tube from t = 0 to {kept[0].t:.3g} s against the exact "
            f"solution (density and velocity). {_code_sentence(kept)}", [run_record(s) for s in kept], fps=7)


def _table_project1(w: _Writer, used: list) -> list[dict]:
    """``results.md``: L1 errors, oscillation measure and energy drift of every run drawn."""
    rows = []
    for s in used:
        rows.append({"run": _name(s), "scene": s.scene.name, "code": s.code["by"], "author": s.author,
                     **comparison_row(s), "energy_drift": s.energy_drift(), "steps": s.steps, "t": s.t})
    text = [WINDOW_SENTENCE, "",
            "| run | scene | code | L1(ρ) (kg m⁻¹) | L1(v) (m s⁻¹) | L1(p) (Pa) | L1(e) (J kg⁻¹) | OM "
            "| window (m) | energy drift |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        text.append(f"| {r['run']} | {r['scene']} | {r['code']} | {comparison_cells(r)} | "
                    f"{r['energy_drift']:.1e} |")
    w.table("results", "L1 errors against the exact solution, oscillation measure and relative energy "
            f"drift of the saved runs. {WINDOW_SENTENCE}", "\n".join(text) + "\n",
            [run_record(s) for s in used])
    return rows


def write_project1(w: _Writer, saved: list) -> dict:
    """Project 1's figures, movie and table from saved runs (those the runs can give), in the set's order.

    Parameters
    ----------
    w : _Writer
        Where the outputs go; its ``skipped`` collects what the runs cannot give.
    saved : list of SavedRun

    Returns
    -------
    dict
        ``{"runs": rows}`` (the table's numbers) for the manifest.

    Raises
    ------
    ValueError
        No run of a Project 1 scene among ``saved``.
    """
    roles = _sort_project1(w, saved)
    every_tube = roles["viscous"] + roles["inviscid"]
    # runs with other viscosity parameters go into the settings figure and the table only
    main = [s for s in roles["viscous"] if _viscosity_label(s) in _MAIN_VISCOSITY] or roles["viscous"]
    roles["viscous"] = main
    tubes = main + roles["inviscid"]
    w.skip("kernel", "a theory figure (the kernel function), not a result of a run",
           "plot your own kernel function (chapter 01)")
    _profiles(w, "sod_inviscid", roles["inviscid"], "without artificial viscosity (Pi_ij = 0)",
              "python -m sphcourse run sod-lab-inviscid --output runs/inviscid")
    _profiles(w, "sod_viscous", roles["viscous"], "with artificial viscosity",
              "python -m sphcourse run sod-lab --output runs/viscous")
    if roles["viscous"] and roles["inviscid"]:
        _profiles(w, "sod_comparison", tubes, "with and without viscosity", "")
    else:
        w.skip("sod_comparison", "needs a Table 1 run with viscosity and one without",
               "both of the commands above, each another --run")
    _oscillation_history(w, tubes)
    _viscosity_settings(w, every_tube)
    _profiles(w, "sod_classic", roles["classic"], "(the classic states of Eqn. 1)",
              "python -m sphcourse run sod --output runs/classic",
              need="needs a run of the classic Sod states of Eqn. 1 (scene sod)")
    _wave_diagram(w, tubes or roles["classic"])
    _shock_tube_movie(w, tubes)
    return {"runs": _table_project1(w, every_tube + roles["classic"])}


# --------------------------------------------------------------------------- project 2
def _planet_role(saved: SavedRun) -> str | None:
    """``relax``, ``free``, ``head_on`` or ``glancing`` for a Project 2 run; None for another run."""
    name = saved.scene.name
    if saved.scene.particles.dim != 3 or name not in P2_SCENES:
        return None
    if name == "planet-relax":
        return "relax"
    if name == "planet-evolve":
        return "free"
    return "head_on" if float(saved.meta.get("impact_parameter") or 0) == 0 else "glancing"


def _sort_project2(w: _Writer, saved: list) -> dict:
    roles = {}
    for s in saved:
        role = _planet_role(s)
        if role is None:
            _unused(w, s, f"scene {s.scene.name!r} ({s.scene.particles.dim}-D) is not a Project 2 run "
                          f"({', '.join(P2_SCENES)})",
                    "give it to figures project1" if s.scene.particles.dim == 1 else "not drawn")
        elif role in roles:
            _unused(w, s, f"a second {role.replace('_', '-')} run (the figures show one; "
                          f"{roles[role].folder} is drawn)", "give one --run of each kind")
        else:
            roles[role] = s
    if not roles:
        raise RunFolderError("none of the --run folders is a Project 2 run (scene planet-relax, "
                             "planet-evolve or collision); write one with: python -m sphcourse run "
                             "planet-relax --output runs/relax")
    return roles


def _has_snapshots(saved: SavedRun | None) -> bool:
    return (saved is not None and len(saved.snapshots) >= 2
            and all(k in saved.snapshots[0] for k in ("x", "h")))


def _radius(x: np.ndarray, m: np.ndarray) -> np.ndarray:
    return np.linalg.norm(x - (m[:, None] * x).sum(0) / m.sum(), axis=1)


def _planet_profile(w: _Writer, roles: dict) -> None:
    """``planet_profile``: density against radius, relaxed (and at the start when a snapshot shows it)."""
    import matplotlib.pyplot as plt

    from sphcourse.exact.polytrope import polytrope_n1

    rec = roles.get("relax")
    if rec is None:
        w.skip("planet_profile", "needs a relaxation run", "python -m sphcourse run planet-relax --output "
               "runs/relax")
        return
    st, m = rec.state, rec.state["m"]
    first = rec.snapshots[0] if rec.snapshots and "rho" in rec.snapshots[0] else None
    rr = np.linspace(0, JUPITER_RADIUS, 300)
    fig, ax = plt.subplots(figsize=(6.4, 4))
    if first is not None:
        ax.plot(_radius(first["x"], m) / JUPITER_RADIUS, first["rho"], ".", ms=2, color="0.65",
                label=f"t = {first['t']:.3g} s")
    ax.plot(_radius(st["x"], m) / JUPITER_RADIUS, st["rho"], ".", ms=2, label=f"relaxed, t = {rec.t:.3g} s")
    ax.plot(rr / JUPITER_RADIUS, polytrope_n1(rr, rec.meta.get("M", m.sum()))[0], "k-", lw=1,
            label=r"$n = 1$ polytrope")
    ax.set(xlabel=r"radius $r$ ($R_J$ = 71 492 km)", ylabel=r"density $\rho$ (kg m$^{-3}$)",
           title=f"{rec.scene.particles.n}-particle planet, {_label(rec)}")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    w.figure(fig, "planet_profile", f"Density against radius of the {rec.scene.particles.n}-particle planet "
             f"after relaxation{' and at the start' if first is not None else ''}, with the n = 1 polytrope. "
             f"{_code_sentence([rec])}", [run_record(rec)])


def _planet_relaxation(w: _Writer, roles: dict) -> None:
    """``planet_relaxation``: radius, core density and E_kin / |E_pot| of the planet runs with snapshots."""
    kept = [(lab, roles[k]) for k, lab in (("free", "left alone"), ("relax", "with damping"))
            if _has_snapshots(roles.get(k))]
    if not kept:
        w.skip("planet_relaxation", "needs a planet-relax (or planet-evolve) run with snapshots",
               _PLANET_SNAPSHOTS)
        return
    t_dyn = float(kept[0][1].meta["t_dyn"])
    runs = [rec for _, rec in kept]
    fig = plot_planet_relaxation([(f"{lab}: {_label(rec)}", rec) for lab, rec in kept], t_dyn)
    w.figure(fig, "planet_relaxation", f"Radius holding 90 % of the mass, core density and kinetic/binding "
             f"energy against time (t_dyn = {t_dyn:.0f} s). {_code_sentence(runs)}",
             [run_record(r) for r in runs])


def _planet_rendering(w: _Writer, roles: dict) -> None:
    """``planet_rendering``: the relaxed planet, column density and mid-plane density."""
    import matplotlib.pyplot as plt

    from sphcourse.course import render

    rec = roles.get("relax")
    if rec is None:
        w.skip("planet_rendering", "needs a relaxation run", "python -m sphcourse run planet-relax --output "
               "runs/relax")
        return
    st = rec.state
    fig, axes = plt.subplots(1, 2, figsize=(9.5, 4))
    render.render_pair(st["x"], st["m"], st["h"], extent=_square(_PLANET_VIEW), resolution=200,
                       length_unit=JUPITER_RADIUS, length_label="$R_J$", axes=axes)
    fig.tight_layout()
    w.figure(fig, "planet_rendering", "The relaxed planet: column density along z and the density on the "
             f"mid-plane z = 0. {_code_sentence([rec])}", [run_record(rec)])


def _collisions(roles: dict) -> list:
    return [(lab, roles[k]) for k, lab in (("head_on", "head-on"), ("glancing", "glancing")) if k in roles]


_COLLISION_HOW = ("python -m sphcourse run collision --output runs/head_on (and --set impact_parameter=0.5 "
                  "--output runs/glancing)")


def _collision_geometry(w: _Writer, roles: dict) -> None:
    """``collision_geometry``: the set-up of each collision run (start, contact, point-mass paths)."""
    import matplotlib.pyplot as plt

    from sphcourse.course.plotting import plot_collision_geometry

    cols = _collisions(roles)
    if not cols:
        w.skip("collision_geometry", "needs a collision run", _COLLISION_HOW)
        return
    fig, axes = plt.subplots(1, len(cols), figsize=(4.5 * len(cols), 4), squeeze=False)
    for ax, (_, rec) in zip(axes[0], cols, strict=True):
        plot_collision_geometry(rec.meta["M"], rec.meta["R"], rec.meta["v_rel"], rec.meta["impact_parameter"],
                                ax=ax)
    fig.tight_layout()
    runs = [rec for _, rec in cols]
    speeds = ", ".join(f"{lab}: v_rel = {rec.meta['v_rel'] / 1e3:.1f} km/s, "
                       f"b = {rec.meta['impact_parameter']:g}" for lab, rec in cols)
    w.figure(fig, "collision_geometry", f"Set-up of the collisions: the planets at the start (filled), at "
             f"contact (dashed) and the point-mass paths ({speeds}). {_code_sentence(runs)}",
             [run_record(r) for r in runs])


def _collision_sequence(w: _Writer, roles: dict, key: str) -> None:
    """``collision_head_on`` / ``collision_glancing``: four column-density images of a collision."""
    name, rec = f"collision_{key}", roles.get(key)
    what = "head-on" if key == "head_on" else "glancing"
    if not _has_snapshots(rec):
        w.skip(name, f"needs a {what} collision run with snapshots", _PLANET_SNAPSHOTS)
        return
    b = rec.meta["impact_parameter"]
    fig = _collision_frames(rec, f"{what} collision (b = {b:g}): column density along z, {_label(rec)}")
    w.figure(fig, name, f"The {what} collision (impact parameter {b:g} (R1 + R2), v_rel = "
             f"{rec.meta['v_rel'] / 1e3:.1f} km/s): column density along z at four times. "
             f"{_code_sentence([rec])}", [run_record(rec)])


def _collision_conservation(w: _Writer, roles: dict) -> None:
    """``collision_conservation``: energies, momentum and angular momentum of each collision run."""
    import matplotlib.pyplot as plt

    cols = _collisions(roles)
    if not cols:
        w.skip("collision_conservation", "needs a collision run", _COLLISION_HOW)
        return
    fig, axes = plt.subplots(len(cols), 3, figsize=(14, 3.5 * len(cols)), squeeze=False)
    for row, (lab, rec) in zip(axes, cols, strict=True):
        _plot_conservation(rec, lab, row)
    fig.tight_layout()
    runs = [rec for _, rec in cols]
    w.figure(fig, "collision_conservation", "Energies, change of linear momentum and change of angular "
             f"momentum against time. {_code_sentence(runs)}", [run_record(r) for r in runs])


def _collision_final(w: _Writer, roles: dict) -> None:
    """``collision_final``: the end state of the glancing collision (else the head-on one)."""
    import matplotlib.pyplot as plt

    from sphcourse.course import render

    cols = _collisions(roles)
    if not cols:
        w.skip("collision_final", "needs a collision run", _COLLISION_HOW)
        return
    lab, rec = cols[-1]
    s = rec.state
    fig, axes = plt.subplots(1, 2, figsize=(9.5, 4))
    render.render_pair(s["x"], s["m"], s["h"], extent=_square(_WIDE_VIEW), resolution=200,
                       length_unit=JUPITER_RADIUS, length_label="$R_J$", axes=axes,
                       title=f"{lab} collision at t = {rec.t / 3600:.2f} h")
    fig.tight_layout()
    w.figure(fig, "collision_final", f"End of the {lab} collision: column density along z and the density "
             f"on the mid-plane. {_code_sentence([rec])}", [run_record(rec)])


def _planet_movies(w: _Writer, roles: dict) -> None:
    """The three movies, each from its run's snapshots (skipped without them)."""
    from sphcourse.course import render

    specs = (("collision_glancing_movie", "glancing", "column", _WIDE_VIEW, 15, 3600, "h"),
             ("collision_head_on_movie", "head_on", "column", _COLLISION_VIEW, 15, 3600, "h"),
             ("planet_relaxation_movie", "relax", "slice", _PLANET_VIEW, 10, None, r"$t_\mathrm{dyn}$"))
    for name, key, kind, view, frames, unit, unit_label in specs:
        rec = roles.get(key)
        if not _has_snapshots(rec):
            w.skip(name, f"needs a {key.replace('_', '-')} run with snapshots", _PLANET_SNAPSHOTS)
            continue
        anim = render.animate_snapshots(_snapshot_picks(rec, frames), rec.state["m"], kind=kind,
                                        extent=_square(view), resolution=140 if kind == "column" else 120,
                                        length_unit=JUPITER_RADIUS, length_label="$R_J$",
                                        time_unit=unit or float(rec.meta["t_dyn"]), time_label=unit_label,
                                        title=_label(rec))
        what = "column density along z" if kind == "column" else "density on the mid-plane"
        w.movie(anim, name, f"Movie of the {key.replace('_', '-')} run ({what}). {_code_sentence([rec])}",
                [run_record(rec)], fps=5 if kind == "column" else 4)


def _collision_rows(roles: dict) -> list[dict]:
    """Steps, conservation and bound mass (n/a without the potential ``phi``) of each collision run."""
    from sphcourse.course.analysis import bound_mass_fraction

    rows = []
    for lab, rec in _collisions(roles):
        h, scale = rec.history, _momentum_scale(rec)
        dp = np.linalg.norm(h["momentum"] - h["momentum"][0], axis=1)
        dL = np.abs(h["angular_momentum"][:, -1] - h["angular_momentum"][0, -1])
        rows.append({"run": f"{lab}: {_name(rec)}", "code": rec.code["by"], "steps": rec.steps,
                     "t_end_h": rec.t / 3600, "momentum_change": float(np.max(dp)) / scale,
                     "energy_drift": rec.energy_drift(),
                     "Lz_change": float(np.max(dL)) / (scale * rec.meta["R"]),
                     "bound_mass_fraction": bound_mass_fraction(rec.state) if "phi" in rec.state else None})
    return rows


def _table_project2(w: _Writer, roles: dict) -> dict:
    """``results.md``: steps, conservation and bound mass of each collision; the planet runs."""
    rows = _collision_rows(roles)
    planets = [{"run": f"{k}: {_name(rec)}", "code": rec.code["by"], "steps": rec.steps,
                "t_over_t_dyn": rec.t / float(rec.meta["t_dyn"]), "stopped_by": rec.summary.get("stopped_by"),
                "energy_drift": rec.energy_drift()} for k, rec in roles.items() if k in ("relax", "free")]
    text = ["| run | code | steps | t_end (h) | max \\|Δp\\| / (M v/2) | energy drift "
            "| max \\|ΔL_z\\| / (M v R/2) | bound mass fraction |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        bound = "n/a" if r["bound_mass_fraction"] is None else f"{r['bound_mass_fraction']:.3f}"
        text.append(f"| {r['run']} | {r['code']} | {r['steps']} | {r['t_end_h']:.2f} | "
                    f"{r['momentum_change']:.1e} | {r['energy_drift']:.1e} | {r['Lz_change']:.1e} | "
                    f"{bound} |")
    text += ["", "| planet run | code | steps | t_end / t_dyn | stopped by | energy drift |",
             "|---|---|---|---|---|---|"]
    text += [f"| {p['run']} | {p['code']} | {p['steps']} | {p['t_over_t_dyn']:.2f} | "
             f"{str(p['stopped_by']).replace('|', '&#124;')} | {p['energy_drift']:.1e} |" for p in planets]
    w.table("results", "Conservation and bound mass of the saved collision runs; the saved planet runs.",
            "\n".join(text) + "\n", [run_record(r) for r in roles.values()])
    return {"collisions": rows, "planets": planets}


def write_project2(w: _Writer, saved: list) -> dict:
    """Project 2's figures, movies and table from saved runs (those the runs can give), in the set's order.

    Parameters
    ----------
    w : _Writer
        Where the outputs go; its ``skipped`` collects what the runs cannot give.
    saved : list of SavedRun

    Returns
    -------
    dict
        ``{"collisions": rows, "planets": rows}`` for the manifest.

    Raises
    ------
    ValueError
        No run of a Project 2 scene among ``saved``.
    """
    roles = _sort_project2(w, saved)
    _planet_profile(w, roles)
    _planet_relaxation(w, roles)
    _planet_rendering(w, roles)
    _collision_geometry(w, roles)
    _collision_sequence(w, roles, "head_on")
    _collision_sequence(w, roles, "glancing")
    _collision_conservation(w, roles)
    _collision_final(w, roles)
    _planet_movies(w, roles)
    return _table_project2(w, roles)


#: project -> the writer of its figures from saved runs
WRITERS = {"project1": write_project1, "project2": write_project2}

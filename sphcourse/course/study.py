"""What accuracy costs in time: run a scene over a grid of settings, measure error and wall time.

:func:`sweep` runs a built-in scene for every combination of settings, records
the error (L1 against the exact solution where one exists, the relative
energy drift otherwise) and the wall time — the median of several repeats
after a warm-up run, so that numba's compilation is reported separately — and
returns a :class:`Study` table that plots error against time with the Pareto
front marked and answers "what is the cheapest setting that reaches error X".

Results are cached on disk (``$SPHCOURSE_CACHE`` or ``~/.cache/sphcourse``),
keyed by the scene, the settings, the number of repeats, this machine and a
hash of the library's source code, so a notebook rerun is cheap and any change
of the code or the settings invalidates the entry.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import os
import platform
import statistics
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from sphcourse.course.analysis import MARGIN_H, l1_errors, valid_window_details
from sphcourse.scenes import make_scene
from sphcourse.scenes.initial_conditions import plummer_sphere
from sphcourse.solver.engine import SimulationUnstable, run

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = ["sweep", "Study", "code_version", "pareto_front", "gravity_tradeoff",
           "cached_run", "RunRecord", "common_window", "describe_window"]

_PACKAGE = Path(__file__).resolve().parent.parent


def code_version() -> str:
    """SHA-256 of every source file of the library (changes whenever the code does)."""
    h = hashlib.sha256()
    for path in sorted(_PACKAGE.rglob("*.py")):
        h.update(str(path.relative_to(_PACKAGE)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def _cache_dir():
    return Path(os.environ.get("SPHCOURSE_CACHE", Path.home() / ".cache" / "sphcourse")) / "study"


def _machine():
    return {"node": platform.node(), "machine": platform.machine(), "cpus": os.cpu_count(),
            "python": platform.python_version()}


def pareto_front(times: Sequence[float] | np.ndarray, errors: Sequence[float] | np.ndarray) -> list[int]:
    """Indices of the points not beaten in both time and error, sorted by time."""
    order = np.lexsort((np.asarray(errors), np.asarray(times)))
    front, best = [], np.inf
    for k in order:
        if errors[k] < best:
            front.append(int(k))
            best = errors[k]
    return front


@dataclass
class Study:
    """The table of a sweep: one row per setting."""

    scene: str
    metric: str
    rows: list = field(default_factory=list)
    #: the settings every row shares (``sweep``'s ``base``); the rows' ``settings`` are what differs
    base: dict = field(default_factory=dict)
    #: the comparison window of an L1 metric shared by every row, (lo, hi) in m; None: each row's own
    window: tuple | None = None

    @property
    def stable(self) -> list[dict]:
        """Rows of runs that finished (an unstable run has error and time NaN)."""
        return [r for r in self.rows if "unstable" not in r]

    @property
    def times(self) -> np.ndarray:
        """Wall-clock times (s) of the stable rows."""
        return np.array([r["wall_time"] for r in self.stable])

    @property
    def errors(self) -> np.ndarray:
        """Errors (the sweep's metric) of the stable rows."""
        return np.array([r["error"] for r in self.stable])

    def pareto(self) -> list[dict]:
        """Rows on the Pareto front (no other row is both faster and more accurate)."""
        return [self.stable[k] for k in pareto_front(self.times, self.errors)]

    def cheapest(self, target: float) -> dict | None:
        """The fastest row whose error is <= ``target``, or None."""
        ok = [r for r in self.stable if r["error"] <= target]
        return min(ok, key=lambda r: r["wall_time"]) if ok else None

    def label(self, row: dict, base: bool = False) -> str:
        """The settings of ``row`` as ``key=value, ...``; with ``base``, the shared ones first."""
        settings = {**self.base, **row["settings"]} if base else row["settings"]
        return ", ".join(f"{k}={v}" for k, v in settings.items())

    def window_text(self) -> str:
        """Where the metric was measured, in words (empty for a metric without a window).

        ``"L1(rho) over -0.273 < x < 0.309 m (where the exact solution holds for every run)"``
        for a shared window, else ``"L1(rho) over each run's own window"`` (the rows'
        ``window``).
        """
        if not self.metric.startswith("L1("):
            return ""
        if self.window is not None:
            return f"{self.metric} over {describe_window(self.window)}"
        return f"{self.metric} over each run's own window (where its exact solution holds)"

    def to_markdown(self, columns: list[str] | None = None) -> str:
        """A markdown table of all rows: the settings (or ``columns``), error, times and steps.

        The line above the table states the shared settings (``base``) and where the error
        was measured; without a shared window each row's own is a column.
        """
        keys = columns or list(self.rows[0]["settings"]) if self.rows else []
        own = self.window is None and self.metric.startswith("L1(")
        head = "| " + " | ".join(keys + [self.metric, "wall time (s)", "compile (s)", "steps"]
                                 + (["window (m)"] if own else [])) + " |"
        sep = "|" + "---|" * (len(keys) + 4 + own)
        shared = f"shared settings: {self.label({'settings': {}}, base=True)}" if self.base else ""
        notes = [t for t in (shared, self.window_text()) if t]
        lines = ([f"({'; '.join(notes)})", ""] if notes else []) + [head, sep]
        for r in self.rows:
            vals = ([f"{r['error']:.4g}", f"{r['wall_time']:.4f}", f"{r['compile_time']:.2f}",
                     str(r["steps"])] if "unstable" not in r
                    else ["unstable", "-", "-", f"stopped at step {r['steps']}"])
            if own:
                vals.append(_fmt_span(r.get("window")))
            lines.append("| " + " | ".join([str(r["settings"].get(k, "")) for k in keys] + vals) + " |")
        return "\n".join(lines)

    def plot(self, ax: Axes | None = None, label: str | None = None, annotate: bool = False,
             **style: Any) -> Axes:
        """Error against wall time (log-log), Pareto front as a line; the y label names the window."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(6.4, 4.2))
        t, e = self.times, self.errors
        style = {"marker": "o", "linestyle": "none", **style}
        pts = ax.loglog(t, e, label=label, **style)[0]
        front = pareto_front(t, e)
        ax.loglog(t[front], e[front], "-", color=pts.get_color(), lw=1, alpha=0.7)
        if annotate:
            for r in self.stable:
                ax.annotate(self.label(r), (r["wall_time"], r["error"]), fontsize=7,
                            xytext=(3, 3), textcoords="offset points")
        ax.set_xlabel("wall time per run (s), median of repeats")
        where = (f" over {_fmt_span(self.window)} m" if self.window is not None
                 else " (each run's own window)" if self.metric.startswith("L1(") else "")
        ax.set_ylabel(self.metric + where)
        return ax


_METRICS = ("L1(rho)", "L1(v)", "L1(p)", "L1(e)", "|energy drift|")


def _fmt_span(window):
    """``"-0.273 < x < 0.309"`` for a window (lo, hi), ``"-"`` for None."""
    return "-" if window is None else f"{window[0]:.3g} < x < {window[1]:.3g}"


def describe_window(window: tuple[float, float], where: str = "where the exact solution holds for every run"
                    ) -> str:
    """A shared comparison window in words: ``"-0.273 < x < 0.309 m (where ...)"``."""
    return f"{_fmt_span(window)} m ({where})"


def _planned(scene):
    """A stand-in for a run of ``scene`` that has reached its end time (for :func:`valid_window`)."""
    from types import SimpleNamespace

    tc = scene.time
    return SimpleNamespace(scene=scene, t=tc.t_end if tc.t_end is not None else tc.dt * tc.n_steps)


def _run_window(scene_name, settings, margin_h=MARGIN_H):
    """valid_window_details of a run of ``scene_name`` with ``settings`` at its end time (not run)."""
    return valid_window_details(_planned(make_scene(scene_name, **settings)), margin_h=margin_h)


def common_window(scene: str, settings: Iterable[dict], base: dict | None = None,
                  margin_h: float = MARGIN_H) -> tuple[float, float]:
    """The window where the exact solution holds for every one of the runs, at their end times.

    The intersection of :func:`sphcourse.course.analysis.valid_window` of each run of ``scene``
    with ``{**base, **s}`` for ``s`` in ``settings``, found from the scenes without running
    them: for a sweep over resolutions the coarsest run (largest h) sets it.

    Parameters
    ----------
    scene : str
        Built-in scene name.
    settings : iterable of dict
        The runs' settings.
    base : dict, optional
        Settings shared by all of them.
    margin_h : float
        The margin of :func:`~sphcourse.course.analysis.valid_window`, in smoothing lengths.

    Returns
    -------
    tuple of float
        (lo, hi) in m.

    Raises
    ------
    ValueError
        If a run has no such window, or the runs' windows do not overlap.
    """
    lo, hi = -np.inf, np.inf
    for s in settings:
        d = _run_window(scene, {**(base or {}), **s}, margin_h)
        if d["window"] is None:
            raise ValueError(f"{scene} with {s}: {d['reason']}")
        lo, hi = max(lo, d["window"][0]), min(hi, d["window"][1])
    if not lo < hi:
        raise ValueError(f"the windows where the exact solution holds for the runs of {scene} do not overlap")
    return float(lo), float(hi)


def _error(result, metric, window=None):
    if metric.startswith("L1("):
        errs = l1_errors(result, window=window)
        if errs is None:
            why = valid_window_details(result)["reason"] if result.scene.exact is not None else None
            raise ValueError(f"scene {result.scene.name!r} has no exact solution for {metric}"
                             + (f" in a window where it holds: {why}" if why else ""))
        return errs[metric[3:-1]]
    if metric == "|energy drift|":
        return abs(result.energy_drift())
    raise ValueError(f"unknown metric {metric!r}; use 'L1(rho)', 'L1(v)', 'L1(p)', 'L1(e)' "
                     "or '|energy drift|'")


def _row_window(result, metric, window):
    """The window of the row's L1 (a shared one is checked to lie where the exact solution holds)."""
    if not metric.startswith("L1("):
        return None
    own = valid_window_details(result)
    if window is None:
        return own["window"]
    if own["source"] == "physics" and (own["window"] is None or window[0] < own["window"][0] - 1e-12
                                       or window[1] > own["window"][1] + 1e-12):
        raise ValueError(f"the window {_fmt_span(window)} m is not inside the one where the exact solution "
                         f"of {result.scene.name!r} holds: {own['text']}")
    return tuple(window)


def _measure(scene_name, settings, metric, repeats, window=None, extra_windows=None):
    t0 = time.perf_counter()
    try:
        first = run(make_scene(scene_name, **settings))
    except SimulationUnstable as exc:
        return {"settings": settings, "error": float("nan"), "wall_time": float("nan"),
                "wall_times": [], "compile_time": 0.0, "first_run_time": time.perf_counter() - t0,
                "steps": exc.step, "particle_steps_per_s": float("nan"), "timings": {},
                "energy_drift": float("nan"), "unstable": str(exc)}
    first_time = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        res = run(make_scene(scene_name, **settings))
        times.append(res.wall_time)
    wall = statistics.median(times)
    used = _row_window(res, metric, window)
    return {
        "settings": settings,
        "error": float(_error(res, metric, used)),
        "window": list(used) if used is not None else None,
        "errors_in": {name: float(_error(res, metric, tuple(w)))
                      for name, w in (extra_windows or {}).items()},
        "wall_time": wall,
        "wall_times": times,
        "compile_time": max(first.wall_time - wall, 0.0),
        "first_run_time": first_time,
        "steps": res.steps,
        "particle_steps_per_s": res.scene.particles.n * res.steps / wall,
        "timings": res.timings,
        "energy_drift": res.energy_drift(),
    }


def sweep(scene: str, grid: dict[str, Sequence] | None = None, settings: Iterable[dict] | None = None,
          base: dict | None = None, metric: str = "L1(rho)", repeats: int = 3, cache: bool = True,
          progress: bool = True, window: tuple[float, float] | str | None = None,
          extra_windows: dict[str, tuple[float, float]] | None = None) -> Study:
    """Run ``scene`` for every setting and return a :class:`Study`.

    An L1 metric is measured where the exact solution holds: by default each run in its own
    :func:`~sphcourse.course.analysis.valid_window` (which shrinks with the run's h), with
    ``window="common"`` every run in the one window where it holds for all of them
    (:func:`common_window`: the runs' errors are then comparable), or in an explicit
    ``window=(lo, hi)``, which must lie inside every run's valid window (a ValueError
    otherwise).

    Parameters
    ----------
    scene : str
        Built-in scene name (see ``python -m sphcourse list``).
    grid : dict, optional
        Parameter name -> list of values; every combination is run.
    settings : list of dict, optional
        Explicit settings instead of (or in addition to) the grid.
    base : dict, optional
        Parameters shared by all settings.
    metric : str
        ``"L1(rho)"``, ``"L1(v)"``, ``"L1(p)"``, ``"L1(e)"`` or ``"|energy drift|"``.
    repeats : int
        Timed runs per setting after the warm-up run; the median is reported.
    cache : bool
        Reuse and store results on disk.
    progress : bool
        Show a tqdm progress bar (a widget in a notebook, whose text form a built page would
        keep: the book's chapters pass False).
    window : tuple of float or "common", optional
        Where an L1 metric is measured (see above); the rows record it as ``window``.
    extra_windows : dict, optional
        Name -> (lo, hi): the metric also measured there, in each row's ``errors_in``
        (e.g. an older, wrong window, to compare), not checked against the valid window.

    Returns
    -------
    Study
        One row per setting (``settings``: what differs; the study's ``base``: what is shared).
    """
    combos = []
    if grid:
        keys = list(grid)
        combos += [dict(zip(keys, vals, strict=True)) for vals in itertools.product(*(grid[k] for k in keys))]
    combos += list(settings or [])
    if not combos:
        raise ValueError("sweep needs a grid or a list of settings")
    if not (isinstance(repeats, int) and repeats >= 1):
        raise ValueError(f"repeats must be a positive integer, got {repeats!r}")
    if metric not in _METRICS:
        raise ValueError(f"unknown metric {metric!r}; use {', '.join(map(repr, _METRICS))}")
    base = dict(base or {})
    if isinstance(window, str):
        if window != "common":
            raise ValueError(f"window must be (lo, hi), 'common' or None, got {window!r}")
        window = common_window(scene, combos, base) if metric.startswith("L1(") else None
    version = code_version()
    study = Study(scene=scene, metric=metric, base=base,
                  window=tuple(window) if window is not None and metric.startswith("L1(") else None)
    iterator = combos
    if progress:
        from tqdm.auto import tqdm

        iterator = tqdm(combos, desc=f"{scene} sweep", leave=False)
    for combo in iterator:
        full = {**base, **combo}
        key = hashlib.sha256(json.dumps(
            {"scene": scene, "settings": full, "metric": metric, "repeats": repeats,
             "window": study.window, "extra": extra_windows,
             "code": version, "machine": _machine()}, sort_keys=True, default=str).encode()).hexdigest()[:24]
        row = _cached_row(_cache_dir() / f"{key}.json", cache, lambda full=full: _measure(
            scene, full, metric, repeats, study.window, extra_windows))
        row["settings"] = combo
        study.rows.append(row)
    return study


def _cached_row(path, cache, measure):
    """The row stored at ``path`` (with ``cache``), else ``measure()``, stored there (with ``cache``)."""
    if cache and path.exists():
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError):
            pass
    row = measure()
    if cache:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(row, default=float))
        tmp.replace(path)
    return row




def gravity_tradeoff(n: int = 5000, thetas: Iterable[float] = (0.2, 0.3, 0.5, 0.7, 0.9), seed: int = 0,
                     softening: float = 0.01, repeats: int = 3) -> list[dict]:
    """Force error against wall time for the direct sum and the tree at several opening angles.

    A Plummer sphere of ``n`` equal masses (G = 1, total mass 1); the error is the
    median relative difference of the acceleration from the direct sum's. Times are
    medians of ``repeats`` after a warm-up call.

    Returns
    -------
    list of dict
        One row per method/theta: ``method``, ``theta``, ``wall_time``, ``median_error``,
        ``p99_error``.
    """
    from sphcourse.solver.gravity import gravity

    x = plummer_sphere(n, seed)
    m = np.full(n, 1.0 / n)
    h = np.full(n, softening)

    def timed(**kw):
        gravity(x[:64], m[:64], h[:64], G=1.0, potential=False, **kw)
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            acc, _ = gravity(x, m, h, G=1.0, potential=False, **kw)
            times.append(time.perf_counter() - t0)
        return acc, statistics.median(times)

    ref, t_ref = timed(method="brute")
    rows = [{"method": "brute", "theta": None, "wall_time": t_ref, "median_error": 0.0, "p99_error": 0.0}]
    norm = np.linalg.norm(ref, axis=1)
    for th in thetas:
        acc, t = timed(method="tree", theta=float(th))
        rel = np.linalg.norm(acc - ref, axis=1) / norm
        rows.append({"method": "tree", "theta": float(th), "wall_time": t,
                     "median_error": float(np.median(rel)), "p99_error": float(np.percentile(rel, 99))})
    return rows


@dataclass
class RunRecord:
    """A finished run as stored by :func:`cached_run`: arrays and the summary, no objects.

    Attributes: ``state`` (final fields), ``history`` (conserved quantities against
    time), ``snapshots`` (list of dicts with ``t`` and the kept fields), ``dts``,
    ``summary`` (:meth:`RunResult.summary`, JSON types), ``meta`` (the scene's
    meta data), ``wall_time`` (s, of the run that was stored) and ``from_cache``.
    """

    state: dict
    history: dict
    snapshots: list
    dts: np.ndarray
    summary: dict
    meta: dict
    wall_time: float
    from_cache: bool = False

    @property
    def t(self) -> float:
        """Time reached (s)."""
        return self.summary["t_final"]

    @property
    def steps(self) -> int:
        """Number of steps taken."""
        return self.summary["steps"]

    def energy_drift(self) -> float:
        """Relative change of the total energy over the run, (E_end - E_0) / |E_0|."""
        e = self.history["E_total"]
        return float((e[-1] - e[0]) / abs(e[0]))


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    return obj


def _settings_key(settings):
    """Settings for the cache key; a value naming an existing file is keyed by its content."""
    out = {}
    for k, v in settings.items():
        if isinstance(v, (str, os.PathLike)) and len(str(v)) < 4096 and Path(v).is_file():
            out[k] = {"file_sha256": hashlib.sha256(Path(v).read_bytes()).hexdigest()}
        else:
            out[k] = v
    return out


def cached_run(scene: str, settings: dict | None = None, snapshot_every: int | None = None,
               fields: Sequence[str] = ("x", "v", "h", "rho", "e"), cache: bool = True,
               progress: bool = False) -> RunRecord:
    """Run a built-in scene once and keep the result on disk (for the book's longer runs).

    The key is the scene, its settings (a file is keyed by its content), the
    snapshot choice, a hash of the library's code and this machine, as for
    :func:`sweep`; so the book build runs each scene once and the notebook tests
    reuse the stored run.

    Parameters
    ----------
    scene : str
        Built-in scene name.
    settings : dict, optional
        Scene parameters.
    snapshot_every : int, optional
        Keep the state every this many steps (fields ``fields``).
    cache : bool
        Read and write the disk cache.
    progress : bool
        Show a tqdm bar over simulated time.

    Returns
    -------
    RunRecord
    """
    from sphcourse.solver.engine import Snapshots

    settings = dict(settings or {})
    key = hashlib.sha256(json.dumps(
        {"kind": "run", "scene": scene, "settings": _settings_key(settings), "every": snapshot_every,
         "fields": list(fields), "code": code_version(), "machine": _machine()},
        sort_keys=True, default=str).encode()).hexdigest()[:24]
    path = _cache_dir() / f"run-{key}.npz"
    if cache and path.exists():
        try:
            with np.load(path, allow_pickle=False) as z:
                return _record_from(z, from_cache=True)
        except (OSError, ValueError, KeyError):
            pass
    sc = make_scene(scene, **settings)
    if snapshot_every:
        sc.outputs = Snapshots(every=snapshot_every, fields=tuple(fields))
    bar = update = None
    if progress:
        from tqdm.auto import tqdm

        total = sc.time.t_end if sc.time.t_end is not None else sc.time.n_steps
        bar = tqdm(total=total, desc=scene, leave=False)

        def update(step, t):
            bar.update((t if sc.time.t_end is not None else step) - bar.n)
    try:
        res = run(sc, progress=update)
    finally:
        if bar is not None:
            bar.close()
    arrays = {f"state/{k}": v for k, v in res.state.items()}
    arrays.update({f"history/{k}": v for k, v in res.history.items()})
    for i, snap in enumerate(res.snapshots):
        arrays.update({f"snap/{i:05d}/{k}": np.asarray(v) for k, v in snap.items()})
    arrays["dts"] = res.dts
    arrays["summary"] = np.array(json.dumps(_jsonable(res.summary())))
    arrays["meta"] = np.array(json.dumps(_jsonable(sc.meta or {})))
    arrays["wall_time"] = np.array(res.wall_time)
    if cache:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.tmp")
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)
        tmp.replace(path)
    return _record_from(arrays, from_cache=False)


def _record_from(z, from_cache):
    files = list(z.files) if hasattr(z, "files") else list(z)
    state = {k[6:]: np.array(z[k]) for k in files if k.startswith("state/")}
    history = {k[8:]: np.array(z[k]) for k in files if k.startswith("history/")}
    snaps = {}
    for k in files:
        if k.startswith("snap/"):
            _, i, f = k.split("/")
            val = np.array(z[k])
            snaps.setdefault(i, {})[f] = float(val) if f == "t" else val
    return RunRecord(state=state, history=history, snapshots=[snaps[i] for i in sorted(snaps)],
                     dts=np.array(z["dts"]), summary=json.loads(str(z["summary"])),
                     meta=json.loads(str(z["meta"])), wall_time=float(z["wall_time"]),
                     from_cache=from_cache)

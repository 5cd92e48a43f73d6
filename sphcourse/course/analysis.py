"""Comparing a run with its reference solution: L1 errors and an oscillation measure."""
from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from sphcourse.solver.engine import RunResult

__all__ = ["profiles", "valid_window", "valid_window_details", "window_label", "MARGIN_H", "l1_errors",
           "oscillation_measure", "oscillation_measure_details", "body_measures", "body_history",
           "bound_mass_fraction", "spin_angular_momentum"]


def profiles(result: RunResult, snapshot: dict | None = None) -> dict:
    """1-D profiles sorted by x: dict of x, rho, v, p, e (and t).

    The final state of ``result``, or ``snapshot`` (an entry of ``result.snapshots``).
    """
    st = result.state if snapshot is None else snapshot
    x = st["x"][:, 0]
    order = np.argsort(x, kind="stable")
    out = {"x": x[order], "v": st["v"][order, 0]}
    for f in ("rho", "p", "e"):
        if f in st:
            out[f] = st[f][order]
    out["t"] = result.t if snapshot is None else snapshot["t"]
    return out


#: the default margin of :func:`valid_window`, in smoothing lengths of the end states
MARGIN_H = 3.0


def _number_or(meta, keys, default=None):
    """The first of ``meta[k]`` for ``k`` in ``keys`` that is a number, else ``default``."""
    for k in keys:
        v = meta.get(k)
        if isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool):
            return float(v)
    return default


def _tube(scene) -> dict | None:
    """What :func:`valid_window` needs to know of a 1-D tube, read from the scene's meta data.

    The ``boundary`` (``"free"`` or ``"fixed"``: a scene without it is not described); the
    gas's initial extent ``x_min``, ``x_max``; for each end its velocity and adiabatic
    sound speed (``c_left``, ``c_right`` or one ``c``; or from the ``left``/``right`` states
    and ``gamma``) and smoothing length (``h_left``, ``h_right`` or one ``h``); and, with
    ``left``, ``right`` and ``gamma``, the waves of the Riemann problem at ``x0`` (0 unless
    it says otherwise). None for a scene that does not say (then the scene's own
    ``window`` is used).
    """
    meta = getattr(scene, "meta", None) or {}
    if meta.get("boundary") not in ("free", "fixed"):
        return None
    x_min, x_max = _number_or(meta, ("x_min",)), _number_or(meta, ("x_max",))
    states = [meta.get(k) for k in ("left", "right")]
    gamma = _number_or(meta, ("gamma",))
    riemann = all(isinstance(st, (list, tuple)) and len(st) == 3 for st in states) and gamma is not None
    tube = {"x_min": x_min, "x_max": x_max, "boundary": meta.get("boundary", "free"),
            "x0": _number_or(meta, ("x0",), 0.0), "riemann": None}
    for side, st in zip(("left", "right"), states, strict=True):
        c = _number_or(meta, (f"c_{side}", "c"))
        if c is None and riemann:
            c = float(np.sqrt(gamma * st[2] / st[0]))
        tube[f"c_{side}"] = c
        tube[f"u_{side}"] = float(st[1]) if riemann else _number_or(meta, (f"u_{side}",), 0.0)
        tube[f"h_{side}"] = _number_or(meta, (f"h_{side}", "h"))
    if any(tube[k] is None for k in ("x_min", "x_max", "c_left", "c_right", "h_left", "h_right")):
        return None
    if riemann:
        tube["riemann"] = (tuple(map(float, states[0])), tuple(map(float, states[1])), gamma)
    return tube


def _waves(riemann):
    """The Riemann problem's outermost wave speeds and its fastest characteristic speeds.

    Returns ``(s_first, s_last, s_plus, s_minus)``: the speeds of the leftmost and the
    rightmost wave, and the largest ``u + c`` and the smallest ``u - c`` anywhere in the
    exact solution (sampled in x/t across every wave, fans included, where the gas is not
    a vacuum).
    """
    from sphcourse.exact.riemann import exact_solution, wave_speeds

    left, right, gamma = riemann
    speeds = np.array(list(wave_speeds(left, right, gamma).values()))
    span = max(float(speeds[-1] - speeds[0]), 1.0)
    xi = np.concatenate([np.linspace(speeds[0] - span, speeds[-1] + span, 4001),
                         speeds - 1e-9 * span, speeds + 1e-9 * span])
    ex = exact_solution(xi, 1.0, left=left, right=right, gamma=gamma, x0=0.0)
    gas = ex.rho > 0
    c = np.sqrt(gamma * ex.p[gas] / ex.rho[gas])
    return float(speeds[0]), float(speeds[-1]), float(np.max(ex.u[gas] + c)), float(np.min(ex.u[gas] - c))


def _free_ends(tube, t):
    """(lo, hi) not yet reached by the free ends' rarefaction heads at time ``t`` (no margin).

    Each head runs into the undisturbed end state at ``u + c`` (left) or ``u - c`` (right),
    exactly, until it meets the outermost wave from the membrane; from then on it is
    bounded by the fastest characteristic speed of the exact solution.
    """
    a, b = tube["u_left"] + tube["c_left"], tube["u_right"] - tube["c_right"]
    lo, hi = tube["x_min"] + a * t, tube["x_max"] + b * t
    if tube["riemann"] is None:
        return lo, hi, ""
    s_first, s_last, s_plus, s_minus = _waves(tube["riemann"])
    x0, note = tube["x0"], ""
    t_l = (tube["x_min"] - x0) / (s_first - a) if s_first < a else np.inf
    t_r = (tube["x_max"] - x0) / (s_last - b) if s_last > b else np.inf
    if t > t_l:
        lo = tube["x_min"] + a * t_l + s_plus * (t - t_l)
        note = f"; the left end's rarefaction met the waves from the membrane at t = {t_l:.3g} s"
    if t > t_r:
        hi = tube["x_max"] + b * t_r + s_minus * (t - t_r)
        note += f"; the right end's rarefaction met the waves from the membrane at t = {t_r:.3g} s"
    return lo, hi, note


def _walls(tube, t, m_l, m_r):
    """(lo, hi) of a tube between wall particles, or a reason why there is none at ``t``.

    The walls move with their end states (at rest in the course's tubes); the window is
    the gas between them less the margins, until the outermost wave from the membrane
    reaches a margin.
    """
    lo = tube["x_min"] + tube["u_left"] * t + m_l
    hi = tube["x_max"] + tube["u_right"] * t - m_r
    s_first, s_last, _, _ = _waves(tube["riemann"])
    x0 = tube["x0"]
    t_l = (lo - tube["u_left"] * t - x0) / (s_first - tube["u_left"]) if s_first < tube["u_left"] else np.inf
    t_r = (hi - tube["u_right"] * t - x0) / (s_last - tube["u_right"]) if s_last > tube["u_right"] else np.inf
    if t > min(t_l, t_r):
        side, t_hit = ("left", t_l) if t_l <= t_r else ("right", t_r)
        return None, (f"a wave from the membrane reached the {side} wall at t = {t_hit:.3g} s (within the "
                      "margin); its reflection is in no exact solution of the Riemann problem, so no "
                      f"window is computed at t = {t:.4g} s")
    return (lo, hi), None


def valid_window_details(result: RunResult, snapshot: dict | None = None,
                         margin_h: float = MARGIN_H) -> dict:
    """:func:`valid_window` with how it was found and, where there is none, why.

    Parameters
    ----------
    result : RunResult
        A run (or a saved run) of a tube whose scene's ``meta`` describes it (every shock
        tube of :func:`sphcourse.scenes.shock_tube` does: ``boundary``, ``x_min``, ``x_max``,
        the end states, their sound speeds and smoothing lengths); for another scene the
        scene's own ``window`` is returned, or the whole line if it has none. Anything with
        a ``scene`` and a time ``t`` will do (e.g. a scene not yet run and its end time).
    snapshot : dict, optional
        An entry of ``result.snapshots``: the window at its time instead of the final one.
    margin_h : float
        The margin in smoothing lengths of the end states (see :func:`valid_window`).

    Returns
    -------
    dict
        ``window`` ((lo, hi) in m, or None where no part of the tube is left where the exact
        solution holds), ``t`` (s), ``source`` (``"physics"``, ``"scene"`` or ``"none"``),
        ``boundary``, ``reason`` (None, or why there is no window) and ``text`` (the window
        in words, e.g. ``"-0.318 < x < 0.355 m (where the exact solution holds at t = 0.2 s)"``).
    """
    if not (isinstance(margin_h, (int, float)) and not isinstance(margin_h, bool) and margin_h >= 0):
        raise ValueError(f"margin_h must be a number >= 0, got {margin_h!r}")
    t = float(result.t if snapshot is None else snapshot["t"])
    scene = result.scene
    tube = _tube(scene)
    out = {"window": None, "t": t, "source": "physics", "boundary": None, "reason": None, "text": ""}
    if tube is None or (tube["boundary"] == "fixed" and tube["riemann"] is None):
        win = getattr(scene, "window", None)
        out.update(window=tuple(win) if win is not None else (-np.inf, np.inf),
                   source="scene" if win is not None else "none")
        out["text"] = (f"{_fmt_window(out['window'])} (the scene's comparison window)" if win is not None
                       else "the whole line (the scene gives no window)")
        return out
    out["boundary"] = tube["boundary"]
    m_l, m_r = margin_h * tube["h_left"], margin_h * tube["h_right"]
    if tube["boundary"] == "fixed":
        win, why = _walls(tube, t, m_l, m_r)
        where = (f"the whole tube less {margin_h:g} h at the walls, where the exact solution holds at "
                 f"t = {t:.3g} s")
    else:
        lo, hi, note = _free_ends(tube, t)
        win, why = (lo + m_l, hi - m_r), None
        where = f"where the exact solution holds at t = {t:.3g} s"
        if not win[0] < win[1]:
            win, why = None, (f"no part of the tube is left where the exact solution holds at t = {t:.4g} s: "
                              f"the free ends' rarefactions (and a margin of {margin_h:g} h) cover it{note}")
    out.update(window=win, reason=why,
               text=f"{_fmt_window(win)} ({where})" if win is not None else f"none ({why})")
    return out


def _fmt_window(win):
    lo, hi = win
    return f"{lo:.3g} < x < {hi:.3g} m"


def valid_window(result: RunResult, snapshot: dict | None = None,
                 margin_h: float = MARGIN_H) -> tuple[float, float] | None:
    r"""The part of the tube where the exact Riemann solution applies at the run's (or snapshot's) time.

    The exact solution is that of an unending tube. A free end (``boundary="free"``, the
    manual's tube) is a free surface: its gas expands into the empty space beyond, and the
    head of that rarefaction runs into the undisturbed end state at the sound speed,
    :math:`x_\mathrm{min} + (u_L + c_L)\,t` from the left and
    :math:`x_\mathrm{max} - (c_R - u_R)\,t` from the right (:math:`c = \sqrt{\gamma p/\rho}`,
    the adiabatic sound speed of the end state, whatever sound speed the EOS effect uses for
    the time step); the window lies between the two heads, each moved inward by a margin of
    ``margin_h`` smoothing lengths of its end state:

    .. math::

        x_\mathrm{min} + (u_L + c_L) t + m_L < x < x_\mathrm{max} - (c_R - u_R) t - m_R.

    Once a head has met the outermost wave from the membrane it is bounded by the fastest
    characteristic speed of the exact solution instead (max :math:`u + c`, min :math:`u - c`).
    Between wall particles (``boundary="fixed"``) the window is the whole tube less the margin
    at each wall, until a wave from the membrane reaches a margin; after that there is none.

    The default margin, 3 h: SPH spreads the end's rarefaction head over a few h. Measured in
    the Table 1 tube at t = 0.2 s against the same tube three times as long (so its ends are
    out of reach), for n_left = 80 ... 1280: the short tube's density, velocity and pressure
    differ by more than 1 % of their jumps at most 2.3 h ahead of the exact head with the cubic
    spline and the Wendland C2 kernel, 2.9 h with the quintic spline (whose support is 3 h);
    3 h leaves all of it out.

    Parameters
    ----------
    result : RunResult
        A finished run, or a saved run (:func:`sphcourse.course.run_folder.load_run`).
    snapshot : dict, optional
        An entry of ``result.snapshots``; default: the final state.
    margin_h : float
        The margin at each end, in smoothing lengths of the end state (default 3).

    Returns
    -------
    tuple of float or None
        ``(lo, hi)`` in m; None where no part of the tube is left (the reason:
        :func:`valid_window_details`). For a scene that does not describe its tube (no
        ``x_min``, ``x_max``, sound speeds and smoothing lengths in its ``meta``) the scene's
        own ``window``, or ``(-inf, inf)``.
    """
    return valid_window_details(result, snapshot, margin_h)["window"]


def window_label(result: RunResult, snapshot: dict | None = None, window: tuple[float, float] | None = None,
                 margin_h: float = MARGIN_H) -> str:
    """The comparison window in words, for the tables and plots that show a norm.

    ``"-0.318 < x < 0.355 m (where the exact solution holds at t = 0.2 s)"``; with an explicit
    ``window``, ``"-0.4 < x < 0.4 m (the window given)"``.
    """
    if window is not None:
        return f"{_fmt_window(window)} (the window given)"
    return valid_window_details(result, snapshot, margin_h)["text"]


def _window(result, window, snapshot=None, margin_h=MARGIN_H):
    """The profiles inside the comparison window: (fields or None, t, (lo, hi) or None, reason)."""
    prof = profiles(result, snapshot)
    t = prof.pop("t")
    if window is None:
        details = valid_window_details(result, snapshot, margin_h)
        window, reason = details["window"], details["reason"]
        if window is None:
            return None, t, None, reason
    lo, hi = window
    sel = (prof["x"] >= lo) & (prof["x"] <= hi)
    return {k: v[sel] for k, v in prof.items()}, t, (lo, hi), None


def l1_errors(result: RunResult, window: tuple[float, float] | None = None,
              snapshot: dict | None = None, margin_h: float = MARGIN_H) -> dict[str, float] | None:
    r"""L1 errors of rho, v, p, e against the scene's exact solution.

    :math:`L_1(q) = \frac{1}{N_w}\sum_{i \in w} |q_i - q_\mathrm{exact}(x_i, t)|`, the mean
    absolute error over the particles inside the comparison window, for the final state or
    for ``snapshot``. The window is by default :func:`valid_window`'s, where the exact
    solution holds at that time (``margin_h`` is its margin); ``window=(lo, hi)`` sets one.
    Returns None if the scene has no exact solution, or no particle is left in a window where
    it holds (:func:`valid_window_details` says why).
    """
    if result.scene.exact is None:
        return None
    w, t, _, _ = _window(result, window, snapshot, margin_h)
    if w is None or w["x"].size == 0:
        return None
    ex = result.scene.exact(w["x"], t)
    ref = {"rho": ex.rho, "v": ex.u, "p": ex.p, "e": ex.e}
    return {k: float(np.mean(np.abs(w[k] - ref[k]))) for k in ref if k in w}


def oscillation_measure(result: RunResult, field: str = "v", window: tuple[float, float] | None = None,
                        snapshot: dict | None = None, margin_h: float = MARGIN_H) -> float | None:
    r"""Excess total variation of a profile over the exact one, relative.

    .. math::

        \mathrm{OM} = (\mathrm{TV}_\mathrm{SPH} - \mathrm{TV}_\mathrm{exact}) / \mathrm{TV}_\mathrm{exact},

    with :math:`\mathrm{TV} = \sum_i |q_{i+1} - q_i|` along the sorted particles in the
    window (by default :func:`valid_window`'s, where the exact solution holds). A monotone
    profile with the right plateaus scores about 0; every spurious wiggle adds twice its
    amplitude.

    Returns None where the measure is undefined: the exact profile is flat in the window
    (its total variation is zero, e.g. once every wave has left the window; a measure
    relative to zero variation means nothing), the window holds fewer than two
    particles, no part of the tube is left where the exact solution holds, or the scene
    has no exact solution. :func:`oscillation_measure_details` says which.
    """
    return oscillation_measure_details(result, field, window, snapshot, margin_h)["value"]


def oscillation_measure_details(result: RunResult, field: str = "v",
                                window: tuple[float, float] | None = None,
                                snapshot: dict | None = None, margin_h: float = MARGIN_H) -> dict:
    """:func:`oscillation_measure` with its parts, and why it is undefined where it is.

    Parameters
    ----------
    result : RunResult
    field : {"rho", "v", "p", "e"}
    window : tuple of float, optional
        (x_min, x_max); default: :func:`valid_window`, where the exact solution holds.
    snapshot : dict, optional
        An entry of ``result.snapshots`` instead of the final state.
    margin_h : float
        The margin of the default window, in smoothing lengths.

    Returns
    -------
    dict
        ``value`` (float, or None where undefined), ``tv_sph`` and ``tv_exact`` (the total
        variations, None without an exact solution), ``n_particles`` (in the window),
        ``window`` (the (lo, hi) used, None where there is none) and ``reason`` (None, or one
        line saying why the value is undefined).
    """
    out = {"value": None, "tv_sph": None, "tv_exact": None, "n_particles": 0, "window": None, "reason": None}
    if result.scene.exact is None:
        out["reason"] = f"scene {result.scene.name!r} has no exact solution to compare with"
        return out
    w, t, win, why = _window(result, window, snapshot, margin_h)
    if w is None:
        out["reason"] = why
        return out
    out["window"] = win
    lo, hi = win
    q = w[field]
    out["n_particles"] = int(q.size)
    if q.size < 2:
        out["reason"] = (f"the window [{lo:.4g}, {hi:.4g}] holds {q.size} particle(s) at t = {t:.4g}; "
                         "it needs two")
        return out
    ex = result.scene.exact(w["x"], t)
    qe = {"rho": ex.rho, "v": ex.u, "p": ex.p, "e": ex.e}[field]
    tv = float(np.sum(np.abs(np.diff(q))))
    tv_e = float(np.sum(np.abs(np.diff(qe))))
    out["tv_sph"], out["tv_exact"] = tv, tv_e
    if not tv_e > 1e-12 * float(np.max(np.abs(qe))):      # flat (or not a number)
        out["reason"] = (f"the exact {field} is flat in the window [{lo:.4g}, {hi:.4g}] at t = {t:.4g} "
                         f"(total variation {tv_e:.3g}): a measure relative to zero variation is undefined")
        return out
    out["value"] = (tv - tv_e) / tv_e
    return out


def body_measures(state: dict, m: ArrayLike | None = None) -> dict:
    """Size and central density of a self-gravitating body (a planet).

    Returns a dict with the radius holding 50 % and 90 % of the mass around the
    centre of mass (``r50``, ``r90``, m), the mean density of the innermost 4 % of
    the mass (``rho_core``, kg m⁻³) and the centre of mass (``com``). ``m``: the
    masses, if ``state`` (e.g. a snapshot) does not hold them.
    """
    m = state["m"] if m is None else np.asarray(m)
    com = (m[:, None] * state["x"]).sum(axis=0) / m.sum()
    r = np.linalg.norm(state["x"] - com, axis=1)
    order = np.argsort(r, kind="stable")
    cum = np.cumsum(m[order]) / m.sum()
    core = order[: max(int(np.searchsorted(cum, 0.04)) + 1, 8)]
    return {"r50": float(r[order][np.searchsorted(cum, 0.5)]),
            "r90": float(r[order][np.searchsorted(cum, 0.9)]),
            "rho_core": (float(np.sum(m[core] * state["rho"][core]) / np.sum(m[core]))
                         if "rho" in state else float("nan")),
            "com": com}


def body_history(snapshots: Sequence[dict], m: ArrayLike) -> dict[str, np.ndarray]:
    """:func:`body_measures` of every snapshot (masses ``m``).

    Returns a dict of arrays ``t``, ``r50``, ``r90``, ``rho_core``.
    """
    rows = [body_measures(s, m) for s in snapshots]
    out = {k: np.array([r[k] for r in rows]) for k in ("r50", "r90", "rho_core")}
    out["t"] = np.array([s["t"] for s in snapshots])
    return out


def bound_mass_fraction(state: dict) -> float:
    """Fraction of the mass bound to the system: specific energy ½|v - V|² + φ + e < 0.

    ``V`` is the centre-of-mass velocity; ``phi`` (the softened gravitational
    potential per unit mass) must be in ``state`` (the ``self_gravity`` effect
    provides it). Internal energy counts as unbinding (it can be turned into motion
    by expansion); without ``e`` only the kinetic energy does.
    """
    if "phi" not in state:
        raise KeyError("bound_mass_fraction needs the potential 'phi' (from the self_gravity effect)")
    m = state["m"]
    V = (m[:, None] * state["v"]).sum(axis=0) / m.sum()
    spec = 0.5 * np.sum((state["v"] - V) ** 2, axis=1) + state["phi"] + state.get("e", 0.0)
    return float(m[spec < 0].sum() / m.sum())


def spin_angular_momentum(x: np.ndarray, v: np.ndarray, m: np.ndarray, axis: int = 2) -> float:
    """Spin angular momentum of a body about its own centre of mass, component ``axis`` (kg m² s⁻¹).

    ``sum_i m_i [(x_i - X) x (v_i - V)]``: what a planet spun up by v = omega x r
    actually carries, to compare with Eqn. 13's uniform-sphere value.
    """
    M = m.sum()
    X = (m[:, None] * x).sum(axis=0) / M
    V = (m[:, None] * v).sum(axis=0) / M
    return float(np.cross(x - X, m[:, None] * (v - V)).sum(axis=0)[axis])

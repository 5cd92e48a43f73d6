"""Comparing a run with its reference solution: L1 errors and an oscillation measure."""
from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from sphcourse.solver.engine import RunResult

__all__ = ["profiles", "l1_errors", "oscillation_measure", "oscillation_measure_details", "body_measures",
           "body_history", "bound_mass_fraction", "spin_angular_momentum"]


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


def _window(result, window, snapshot=None):
    prof = profiles(result, snapshot)
    t = prof.pop("t")
    lo, hi = window if window is not None else (result.scene.window or (-np.inf, np.inf))
    sel = (prof["x"] >= lo) & (prof["x"] <= hi)
    return {k: v[sel] for k, v in prof.items()}, t


def l1_errors(result: RunResult, window: tuple[float, float] | None = None,
              snapshot: dict | None = None) -> dict[str, float] | None:
    r"""L1 errors of rho, v, p, e against the scene's exact solution.

    :math:`L_1(q) = \frac{1}{N_w}\sum_{i \in w} |q_i - q_\mathrm{exact}(x_i, t)|`, the mean
    absolute error over the particles inside the comparison window (default: the
    scene's, |x| < 0.4 for the shock tubes, away from the untreated tube ends), for
    the final state or for ``snapshot``. Returns None if the scene has no exact solution.
    """
    if result.scene.exact is None:
        return None
    w, t = _window(result, window, snapshot)
    ex = result.scene.exact(w["x"], t)
    ref = {"rho": ex.rho, "v": ex.u, "p": ex.p, "e": ex.e}
    return {k: float(np.mean(np.abs(w[k] - ref[k]))) for k in ref if k in w}


def oscillation_measure(result: RunResult, field: str = "v", window: tuple[float, float] | None = None,
                        snapshot: dict | None = None) -> float | None:
    r"""Excess total variation of a profile over the exact one, relative.

    .. math::

        \mathrm{OM} = (\mathrm{TV}_\mathrm{SPH} - \mathrm{TV}_\mathrm{exact}) / \mathrm{TV}_\mathrm{exact},

    with :math:`\mathrm{TV} = \sum_i |q_{i+1} - q_i|` along the sorted particles in the
    window. A monotone profile with the right plateaus scores about 0; every spurious
    wiggle adds twice its amplitude.

    Returns None where the measure is undefined: the exact profile is flat in the window
    (its total variation is zero, e.g. once every wave has left the window; a measure
    relative to zero variation means nothing), the window holds fewer than two
    particles, or the scene has no exact solution. :func:`oscillation_measure_details`
    says which.
    """
    return oscillation_measure_details(result, field, window, snapshot)["value"]


def oscillation_measure_details(result: RunResult, field: str = "v",
                                window: tuple[float, float] | None = None,
                                snapshot: dict | None = None) -> dict:
    """:func:`oscillation_measure` with its parts, and why it is undefined where it is.

    Parameters
    ----------
    result : RunResult
    field : {"rho", "v", "p", "e"}
    window : tuple of float, optional
        (x_min, x_max); default: the scene's comparison window.
    snapshot : dict, optional
        An entry of ``result.snapshots`` instead of the final state.

    Returns
    -------
    dict
        ``value`` (float, or None where undefined), ``tv_sph`` and ``tv_exact`` (the total
        variations, None without an exact solution), ``n_particles`` (in the window) and
        ``reason`` (None, or one line saying why the value is undefined).
    """
    out = {"value": None, "tv_sph": None, "tv_exact": None, "n_particles": 0, "reason": None}
    if result.scene.exact is None:
        out["reason"] = f"scene {result.scene.name!r} has no exact solution to compare with"
        return out
    w, t = _window(result, window, snapshot)
    q = w[field]
    out["n_particles"] = int(q.size)
    lo, hi = window if window is not None else (result.scene.window or (-np.inf, np.inf))
    if q.size < 2:
        out["reason"] = f"the window [{lo:g}, {hi:g}] holds {q.size} particle(s) at t = {t:.4g}; it needs two"
        return out
    ex = result.scene.exact(w["x"], t)
    qe = {"rho": ex.rho, "v": ex.u, "p": ex.p, "e": ex.e}[field]
    tv = float(np.sum(np.abs(np.diff(q))))
    tv_e = float(np.sum(np.abs(np.diff(qe))))
    out["tv_sph"], out["tv_exact"] = tv, tv_e
    if not tv_e > 1e-12 * float(np.max(np.abs(qe))):      # flat (or not a number)
        out["reason"] = (f"the exact {field} is flat in the window [{lo:g}, {hi:g}] at t = {t:.4g} (total "
                         f"variation {tv_e:.3g}): a measure relative to zero variation is undefined")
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

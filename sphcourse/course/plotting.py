"""Figures shared by the notebooks and the command line."""
from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from sphcourse.course.analysis import profiles

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from sphcourse.solver.engine import RunResult

__all__ = ["plot_profiles", "plot_outcome_view"]

LABELS = {
    "rho": r"density $\rho$ (kg m$^{-1}$)",
    "v": r"velocity $v$ (m s$^{-1}$)",
    "p": r"pressure $p$ (Pa)",
    "e": r"internal energy $e$ (J kg$^{-1}$)",
}


def plot_profiles(results: RunResult | Sequence[RunResult], labels: Sequence[str] | None = None,
                  exact: bool = True, axes: np.ndarray | Sequence[Axes] | None = None,
                  xlim: tuple[float, float] = (-0.4, 0.4), style: dict | None = None) -> Figure:
    """The manual's Figure 3: density, velocity, pressure and internal energy against x.

    Parameters
    ----------
    results : RunResult or list of RunResult
        Runs to overlay (all at the same time for the exact curve).
    labels : list of str, optional
        Legend entries of the runs.
    exact : bool
        Draw the exact Riemann solution of the first run's scene.
    axes : array of 4 matplotlib axes, optional
    xlim : tuple
        x range shown (m).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    if not isinstance(results, (list, tuple)):
        results = [results]
    labels = labels or [r.scene.name for r in results]
    if axes is None:
        fig, axes = plt.subplots(2, 2, figsize=(10, 6.4), sharex=True)
    axes = np.asarray(axes).ravel()
    fig = axes[0].figure
    lo = {f: np.inf for f in LABELS}
    hi = {f: -np.inf for f in LABELS}
    for res, lab in zip(results, labels, strict=False):
        prof = profiles(res)
        inside = (prof["x"] >= xlim[0]) & (prof["x"] <= xlim[1])
        for ax, f in zip(axes, ("rho", "v", "p", "e"), strict=False):
            ax.plot(prof["x"], prof[f], ".", ms=3, label=f"SPH: {lab}", **(style or {}))
            if inside.any():
                lo[f] = min(lo[f], float(np.min(prof[f][inside])))
                hi[f] = max(hi[f], float(np.max(prof[f][inside])))
    first = results[0]
    if exact and first.scene.exact is not None:
        xs = np.linspace(xlim[0], xlim[1], 2001)
        ex = first.scene.exact(xs, first.t)
        for ax, q in zip(axes, (ex.rho, ex.u, ex.p, ex.e), strict=False):
            ax.plot(xs, q, "k-", lw=1.2, label="exact")
    for ax, f in zip(axes, ("rho", "v", "p", "e"), strict=False):
        ax.set_ylabel(LABELS[f])
        ax.set_xlim(*xlim)
        if np.isfinite(lo[f]) and hi[f] > lo[f]:       # scale to what is inside the window
            pad = 0.08 * (hi[f] - lo[f])
            ax.set_ylim(lo[f] - pad, hi[f] + pad)
        ax.grid(alpha=0.3)
    for ax in axes[2:]:
        ax.set_xlabel(r"position $x$ (m)")
    axes[0].legend(fontsize=8)
    fig.suptitle(f"{first.scene.name} at t = {first.t:.3f} s "
                 f"({first.scene.particles.n} particles, {first.scene.kernel.name} kernel, "
                 f"{first.scene.integrator})")
    fig.tight_layout()
    return fig


def plot_radial(result: RunResult, ax: Axes | None = None) -> Figure:
    """Density against radius for a 3-D body (with the n = 1 polytrope for reference)."""
    import matplotlib.pyplot as plt

    from sphcourse.exact.polytrope import polytrope_n1

    st = result.state
    m = st["m"]
    com = (m[:, None] * st["x"]).sum(axis=0) / m.sum()
    r = np.linalg.norm(st["x"] - com, axis=1)
    if ax is None:
        _, ax = plt.subplots(figsize=(6.4, 4.2))
    ax.plot(r / 1e3, st["rho"], ".", ms=2, label="SPH particles")
    meta = result.scene.meta
    if "M" in meta:
        rr = np.linspace(0, 7.1492e7, 400)
        ax.plot(rr / 1e3, polytrope_n1(rr, meta["M"])[0], "k-", lw=1,
                label="n = 1 polytrope (Jupiter mass and radius)")
    ax.set(xlabel="radius $r$ (km)", ylabel=r"density $\rho$ (kg m$^{-3}$)",
           title=f"{result.scene.name} at t = {result.t:.4g} s ({result.scene.particles.n} particles)")
    ax.legend()
    ax.figure.tight_layout()
    return ax.figure


def collision_geometry(M: float, R: float, v_rel: float, impact_parameter: float, separation: float = 1.5,
                       t_max: float | None = None,
                       n: int = 600) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    r"""Point-mass paths of two equal planets sent at each other (the collision scene's set-up).

    The centres start ``separation`` (2R) apart along x, offset by
    ``impact_parameter`` (2R) along y, with relative speed ``v_rel`` along x, in the
    centre-of-mass frame, exactly as :func:`sphcourse.scenes.collision_scene` places
    them. Their relative motion is the two-body problem
    :math:`\ddot{\mathbf r} = -G(2M)\mathbf r/r^3`, integrated until contact
    (:math:`r = 2R`) or ``t_max``.

    Returns
    -------
    t, r1, r2 : ndarray
        Times (s) and the two centres' paths, shape (n, 2) each (m).
    contact : bool
        Whether the centres come within 2R (the planets touch).
    """
    from scipy.integrate import solve_ivp

    from sphcourse.constants import G

    d, b = separation * 2 * R, impact_parameter * 2 * R
    y0 = np.array([d, b, -v_rel, 0.0])            # planet 2 relative to planet 1

    def rhs(t, y):
        r = np.hypot(y[0], y[1])
        a = -G * 2 * M / r**3
        return [y[2], y[3], a * y[0], a * y[1]]

    def touch(t, y):
        return np.hypot(y[0], y[1]) - 2 * R
    touch.terminal = True
    touch.direction = -1
    if t_max is None:
        t_max = 4 * d / max(v_rel, 1e-300)
    sol = solve_ivp(rhs, (0.0, t_max), y0, events=touch, dense_output=True, rtol=1e-9, atol=1e-3)
    t = np.linspace(0.0, sol.t[-1], n)
    rel = sol.sol(t)[:2].T
    return t, -0.5 * rel, 0.5 * rel, bool(sol.t_events[0].size)


def plot_collision_geometry(M: float, R: float, v_rel: float, impact_parameter: float,
                            separation: float = 1.5, ax: Axes | None = None,
                            length_unit: float = 7.1492e7, length_label: str = "$R_J$") -> Axes:
    """Draw the start of a collision: both planets, their velocities and point-mass paths to contact."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    if ax is None:
        _, ax = plt.subplots(figsize=(5, 4))
    t, r1, r2, contact = collision_geometry(M, R, v_rel, impact_parameter, separation)
    u = length_unit
    for path, colour, sign in ((r1, "C0", 1), (r2, "C3", -1)):
        ax.add_patch(Circle(path[0] / u, R / u, fc=colour, alpha=0.35, ec=colour))
        ax.add_patch(Circle(path[-1] / u, R / u, fc="none", ec=colour, ls="--"))
        ax.plot(path[:, 0] / u, path[:, 1] / u, color=colour, lw=1)
        ax.annotate("", xy=(path[0] + sign * np.array([0.5 * R, 0])) / u, xytext=path[0] / u,
                    arrowprops=dict(arrowstyle="->", color=colour))
    lim = (separation + 1.2) * R / u * 1.2
    ax.set(xlim=(-lim, lim), ylim=(-lim, lim), aspect="equal", xlabel=f"$x$ ({length_label})",
           ylabel=f"$y$ ({length_label})")
    ax.set_title(f"b = {impact_parameter:.2f} (R1+R2), v = {v_rel / 1e3:.1f} km/s"
                 + ("" if contact else " — no contact"), fontsize=9)
    return ax


def plot_outcome_view(state: dict, classes: dict, half_width: float, length_unit: float = 1.0,
                      length_label: str = "m", resolution: int = 200, axes: Sequence[Axes] | None = None,
                      title: str | None = None, dynamic_range: float = 1e-4) -> tuple:
    """The manual's Fig. 8 view: column density face-on (along z) and edge-on (along y).

    The remnant's radius is drawn as a circle about its body's centre in both views and
    the disk particles as dots, from ``classes``
    (:func:`sphcourse.course.outcome.classify` of the same state).

    Parameters
    ----------
    state : dict
        ``x`` (N, 3) in m, ``m`` (kg), ``h`` (m).
    classes : dict
        The masks, ``radius`` and ``centre`` of :func:`sphcourse.course.outcome.classify`.
    half_width : float
        Half the side of each image (m), about the body's centre.
    length_unit, length_label : float, str
        Axis unit (e.g. ``JUPITER_RADIUS, "$R_J$"``).
    resolution : int
        Pixels along each side.
    axes : two Axes, optional
    title : str, optional
    dynamic_range : float
        The colour scale's lowest value over its highest (log scale).

    Returns
    -------
    tuple of Image
        The face-on and the edge-on column density (kg m⁻²).
    """
    import matplotlib.pyplot as plt

    from sphcourse.course.render import column_density, plot_image

    if axes is None:
        _, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    x, c = np.asarray(state["x"], dtype=float), np.asarray(classes["centre"], dtype=float)
    images = []
    for ax, (los, (a, b)) in zip(axes, (("z", (0, 1)), ("y", (0, 2))), strict=True):
        ext = (c[a] - half_width, c[a] + half_width, c[b] - half_width, c[b] + half_width)
        img = column_density(x, state["m"], state["h"], axis=los, extent=ext, resolution=resolution)
        vmax = float(img.data.max()) if img.data.max() > 0 else 1.0
        plot_image(img, ax, length_unit, length_label, vmin=dynamic_range * vmax, vmax=vmax,
                   title=f"{'face-on' if los == 'z' else 'edge-on'} (line of sight {los})")
        if np.isfinite(classes["radius"]):
            ax.add_patch(plt.Circle((c[a] / length_unit, c[b] / length_unit), classes["radius"] / length_unit,
                                    fill=False, ls="--", color="w", lw=1.2, label="remnant radius R"))
        d = np.asarray(classes["disk"], dtype=bool)
        ax.plot(x[d, a] / length_unit, x[d, b] / length_unit, ".", ms=3, color="c",
                label=f"disk particles ({int(d.sum())})")
        ax.set_xlim(ext[0] / length_unit, ext[1] / length_unit)
        ax.set_ylim(ext[2] / length_unit, ext[3] / length_unit)
        images.append(img)
    axes[0].legend(loc="upper right", fontsize=8, framealpha=0.6)
    if title:
        axes[0].figure.suptitle(title)
    return tuple(images)

r"""Where SPH converges: the order of the sound wave's error against N and against wall time.

The shock tube's :math:`L_1` error falls slowly with the particle number because the
discontinuities are spread over a few :math:`h`. A smooth flow shows what the method
itself does: :func:`smooth_convergence` runs the ``sound-wave`` scene (a Gaussian
pulse splitting into two, :mod:`sphcourse.scenes.sound_wave`) for a list of particle
numbers, measures

.. math::

    E = \frac{L_1(\rho)}{A \rho_0}
      = \frac{1}{N_w A \rho_0} \sum_{i \in w} |\rho_i - \rho_\mathrm{lin}(x_i, t)|,

the mean density error relative to the pulse's amplitude over one window :math:`w` for
every run (the coarsest run's valid window: the gas the free ends' rarefactions have
not reached, see :func:`~sphcourse.scenes.sound_wave.sound_wave_window`), and the wall
time, and fits the order :math:`E \propto N^{k}` and :math:`E \propto t_\mathrm{wall}^{k_t}`.

Every run goes through :func:`sphcourse.course.study.sweep`, so its timing (the median
of ``repeats`` runs after a warm-up run) and its disk cache are that of the other
studies: a rerun of the book costs nothing. :func:`amplitude_check` measures the
linear solution's own error (the term it neglects) from two runs at two amplitudes.

The sizes: :data:`SMOOTH_N` by default (a few seconds on a 2-core laptop), or
:data:`SMOOTH_N_FULL` when the environment variable ``SPHCOURSE_FULL_SWEEPS=1`` is set
(as for chapter 08's shock-tube sweeps).
"""
from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from sphcourse.course.study import Study, cached_run, sweep
from sphcourse.exact.sound_wave import nonlinear_l1
from sphcourse.exact.sound_wave import sound_wave as linear_sound_wave
from sphcourse.scenes import SCENES, make_scene

__all__ = ["SMOOTH_N", "SMOOTH_N_FULL", "SCENE", "Convergence", "smooth_convergence", "default_sizes",
           "fit_order", "amplitude_check"]

#: the scene the study runs
SCENE = "sound-wave"
#: particle numbers of the default study (h = 0.04 ... 0.005 m on the 3 m tube)
SMOOTH_N = (150, 300, 600, 1200)
#: particle numbers with ``SPHCOURSE_FULL_SWEEPS=1`` (down to h = 0.00125 m)
SMOOTH_N_FULL = (150, 300, 600, 1200, 2400, 4800)


def default_sizes() -> tuple[int, ...]:
    """:data:`SMOOTH_N_FULL` if ``SPHCOURSE_FULL_SWEEPS=1`` is set, else :data:`SMOOTH_N`."""
    return SMOOTH_N_FULL if os.environ.get("SPHCOURSE_FULL_SWEEPS") == "1" else SMOOTH_N


def fit_order(x: Sequence[float], y: Sequence[float]) -> float:
    r"""The slope :math:`k` of the least-squares line :math:`\log y = k \log x + b`.

    Parameters
    ----------
    x, y : sequence of float
        At least two positive values each, of the same length.

    Returns
    -------
    float
        The fitted order.
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if x.shape != y.shape or x.size < 2:
        raise ValueError(f"fit_order needs two sequences of the same length >= 2, got {x.size} and {y.size}")
    if not (np.all(x > 0) and np.all(y > 0)):
        raise ValueError("fit_order needs positive values (it fits their logarithms)")
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


@dataclass
class Convergence:
    r"""The result of :func:`smooth_convergence`: errors and wall times against N, and the fits.

    Attributes
    ----------
    n : numpy.ndarray
        Particle numbers.
    errors : numpy.ndarray
        :math:`L_1(\rho) / (A\rho_0)` in :attr:`window`.
    wall_times : numpy.ndarray
        Median wall time per run (s).
    steps : numpy.ndarray
        Time steps per run.
    window : tuple of float
        The comparison window (m), the same for every run.
    amplitude : float
        :math:`A`.
    viscosity : bool
        Whether the runs had Monaghan viscosity.
    study : Study
        The sweep's table (its ``error`` column is :math:`L_1(\rho)` in kg m⁻¹, not relative).
    """

    n: np.ndarray
    errors: np.ndarray
    wall_times: np.ndarray
    steps: np.ndarray
    window: tuple
    amplitude: float
    viscosity: bool
    study: Study = field(repr=False)

    @property
    def order_n(self) -> float:
        """The fitted order of the error against the particle number (all sizes)."""
        return fit_order(self.n, self.errors)

    @property
    def order_time(self) -> float:
        """The fitted order of the error against the wall time (all sizes)."""
        return fit_order(self.wall_times, self.errors)

    @property
    def local_orders(self) -> np.ndarray:
        """The order between each pair of neighbouring sizes, log(E2/E1) / log(N2/N1)."""
        return np.diff(np.log(self.errors)) / np.diff(np.log(self.n))

    def rows(self) -> list[dict]:
        """One dict per size: ``n``, ``error``, ``wall_time``, ``steps``."""
        return [{"n": int(n), "error": float(e), "wall_time": float(t), "steps": int(s)}
                for n, e, t, s in zip(self.n, self.errors, self.wall_times, self.steps, strict=True)]


def _common_window(sizes, settings):
    """The margin_h of each size that gives all of them the coarsest run's window, and that window."""
    base_margin = settings.get("margin_h", SCENES[SCENE].parameters()["margin_h"])
    n_min = min(sizes)
    margins = {n: base_margin * n / n_min for n in sizes}     # h is proportional to 1 / n
    windows = [make_scene(SCENE, **{**settings, "n": n, "margin_h": margins[n]}).window for n in sizes]
    lo, hi = max(w[0] for w in windows), min(w[1] for w in windows)
    spread = max(max(abs(w[0] - lo), abs(w[1] - hi)) for w in windows)
    if spread > 1e-9 * (hi - lo):
        raise RuntimeError(f"the runs' windows differ by {spread:.3g} m; they should coincide")
    return margins, (lo, hi)


def smooth_convergence(sizes: Sequence[int] | None = None, viscosity: bool = False, amplitude: float = 1e-6,
                       repeats: int = 3, cache: bool = True, progress: bool = False,
                       **settings: object) -> Convergence:
    r"""Run the sound wave for each particle number and measure its error and wall time.

    Each size is run with the scene's defaults (CFL 0.3 to t = 0.2 s, :math:`\eta = 2`,
    the cubic spline, as chapter 08 runs the shock tube) and ``settings``; its margin
    ``margin_h`` is scaled with ``n`` so that every run is compared over the same
    window, the coarsest run's (``margin_h`` smoothing lengths of that run clear of the
    rarefaction heads).

    Parameters
    ----------
    sizes : sequence of int, optional
        Particle numbers; default :func:`default_sizes`.
    viscosity : bool
        Run with Monaghan viscosity (alpha = beta = 1, varphi = 0.1 h) or without.
    amplitude : float
        :math:`A`. The default :math:`10^{-6}` keeps the linear solution's own error
        (about :math:`0.2 A`, :func:`amplitude_check`) and the round-off (about
        :math:`2 \times 10^{-12} / A` at 9600 particles) below the SPH error of every
        size in :data:`SMOOTH_N_FULL`.
    repeats : int
        Timed runs per size after the warm-up run (the median is reported).
    cache : bool
        Reuse and store the results on disk (:func:`sphcourse.course.study.sweep`).
    progress : bool
        Show a progress bar.
    **settings
        Other parameters of the ``sound-wave`` scene, the same for every size.

    Returns
    -------
    Convergence
    """
    sizes = tuple(int(n) for n in (default_sizes() if sizes is None else sizes))
    if len(sizes) < 2 or len(set(sizes)) != len(sizes):
        raise ValueError(f"smooth_convergence needs at least two different sizes, got {sizes!r}")
    if "n" in settings:
        raise ValueError("give the particle numbers as sizes, not as the setting n")
    base = {**settings, "amplitude": float(amplitude), "viscosity": bool(viscosity)}
    margins, window = _common_window(sizes, base)
    st = sweep(SCENE, settings=[{"n": n, "margin_h": margins[n]} for n in sizes], base=base,
               metric="L1(rho)", repeats=repeats, cache=cache, progress=progress)
    if len(st.stable) != len(sizes):
        bad = [r["settings"]["n"] for r in st.rows if "unstable" in r]
        raise RuntimeError(f"the sound wave went unstable at n = {bad}")
    rho0 = float(base.get("rho0", SCENES[SCENE].parameters()["rho0"]))
    return Convergence(n=np.array(sizes), errors=st.errors / (abs(amplitude) * rho0),
                       wall_times=st.times, steps=np.array([r["steps"] for r in st.stable]),
                       window=window, amplitude=float(amplitude), viscosity=bool(viscosity), study=st)


def _relative_perturbation(record, x_grid, amplitude, rho0):
    """The run's density perturbation over the amplitude, interpolated to ``x_grid``."""
    x = record.state["x"][:, 0]
    order = np.argsort(x)
    return np.interp(x_grid, x[order], (record.state["rho"][order] - rho0) / (amplitude * rho0))


def amplitude_check(n: int = 1200, amplitudes: tuple[float, float] = (1e-6, 1e-3),
                    window: tuple[float, float] | None = None, cache: bool = True,
                    **settings: object) -> dict:
    r"""Measure the linear solution's own error: the same run at a small and a large amplitude.

    SPH's discretisation error is, to first order, proportional to the amplitude, so
    the two runs' density perturbations divided by their amplitudes differ only by
    the large amplitude's nonlinear part (less the small one's, :math:`A_1/A_2` of it).
    The mean of that difference over the window estimates the nonlinear error relative
    to :math:`A_2`; divided by :math:`A_2` it is the coefficient ``k`` of the floor
    :math:`k A` the linear solution puts under any :math:`L_1(\rho)/(A\rho_0)`.
    Compared with :func:`sphcourse.exact.sound_wave.nonlinear_l1`, the growing
    steepening term alone.

    Parameters
    ----------
    n : int
        Particle number of both runs.
    amplitudes : tuple of float
        :math:`(A_1, A_2)`, :math:`A_1 \ll A_2`.
    window : tuple of float, optional
        Where to compare (m), e.g. a :class:`Convergence`'s window (the mean depends on
        it: over a wider window it is diluted by more undisturbed gas); default the
        runs' own windows.
    cache : bool
        Reuse and store the runs (:func:`sphcourse.course.study.cached_run`).
    **settings
        Other ``sound-wave`` parameters.

    Returns
    -------
    dict
        ``measured`` (the mean relative difference at :math:`A_2`), ``coefficient``
        (``measured / A_2``), ``estimate`` (:func:`nonlinear_l1` at :math:`A_2`),
        ``sph_error`` (:math:`L_1(\rho)/(A_1\rho_0)` of the small-amplitude run),
        ``window``, ``n``, ``amplitudes``.
    """
    a1, a2 = (float(a) for a in amplitudes)
    if not 0 < abs(a1) < abs(a2):
        raise ValueError(f"amplitudes must be (small, large) with 0 < |A1| < |A2|, got {amplitudes!r}")
    scenes = [make_scene(SCENE, **{**settings, "n": n, "amplitude": a}) for a in (a1, a2)]
    lo, hi = (max(s.window[0] for s in scenes), min(s.window[1] for s in scenes))
    if window is not None:
        if not lo <= window[0] < window[1] <= hi:
            raise ValueError(f"window {window!r} is not inside the runs' valid window ({lo:.4g}, {hi:.4g})")
        lo, hi = (float(v) for v in window)
    meta = scenes[0].meta
    runs = [cached_run(SCENE, {**settings, "n": n, "amplitude": a}, cache=cache) for a in (a1, a2)]
    x = np.linspace(lo, hi, 4 * n)
    d1, d2 = (_relative_perturbation(r, x, a, meta["rho0"]) for r, a in zip(runs, (a1, a2), strict=True))
    measured = float(np.mean(np.abs(d2 - d1)))
    gas = {k: meta[k] for k in ("rho0", "p0", "gamma", "width", "x0")}
    exact1 = (linear_sound_wave(x, runs[0].t, amplitude=a1, **gas).rho - meta["rho0"]) / (a1 * meta["rho0"])
    return {"measured": measured, "coefficient": measured / abs(a2),
            "estimate": nonlinear_l1((lo, hi), runs[1].t, amplitude=a2, **gas),
            "sph_error": float(np.mean(np.abs(d1 - exact1))), "window": (lo, hi), "n": int(n),
            "amplitudes": (a1, a2)}

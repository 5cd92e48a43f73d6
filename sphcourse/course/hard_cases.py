r"""Hard cases (issue 7): runs that push the solver to its limits, and the numbers measured on them.

Every function here runs one hard case and returns a :class:`StressResult`: the final
state, the conservation history, case-specific series for plots and the quantities
*measured* (errors against an exact or similarity solution, conservation errors, counts
of non-finite values, non-positive densities and negative energies). The library only
reports these numbers; the test suite (``tests/test_stress.py``) holds the bound each
of them must stay within and judges them. The book page *Hard cases*
(``notebooks/12_hard_cases.ipynb``) plots the same results, through the disk cache of
:func:`cached`.

Cases
-----
:func:`riemann_case`
    1-D shock tubes beyond Sod against the exact Riemann solver: a pressure jump of
    1e5 (Toro's test 3), the double rarefaction that nearly empties the middle
    (Toro's test 2), two strong shocks colliding (Toro's test 5) and a density jump
    of 1e4.
:func:`sedov_blast`
    A 3-D point explosion against the Sedov–Taylor similarity solution
    (:mod:`sphcourse.exact.sedov`).
:func:`close_encounter`
    Two softened point masses passing within 0.01 h of each other.
:func:`planet_collision`
    Two planets colliding at several times their mutual escape speed.
:func:`isolated_planet`
    A relaxed planet left alone for tens of dynamical times.
:func:`clean_stop`
    A fixed time step ten times the CFL limit: the run stops with
    :class:`~sphcourse.solver.engine.SimulationUnstable` instead of producing garbage.

The energy equation
-------------------
The manual's Eqn. (2) shares the pressure work of a pair equally between the two
particles, :math:`\tfrac12(p_i/\rho_i^2 + p_j/\rho_j^2)`. Where a hot particle pushes
a cold one (the edge of a blast, the surface of a planet hit at high speed) half of
the cold particle's kinetic-energy gain is taken from its own, tiny, internal energy:
it is driven to zero and the run stops (a collapsed time step). The blast and the
fast collision therefore use the *asymmetric* form
:math:`\dot e_i = (p_i/\rho_i^2)\sum_j m_j \mathbf v_{ij}\cdot\nabla_i W_{ij}`
(e.g. Monaghan 1992, with the viscous term unchanged), which conserves the total
energy just as exactly: ``energy_form="asymmetric"`` below. The Riemann problems use
the manual's symmetric form.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import pickle
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from sphcourse.course.analysis import l1_errors
from sphcourse.scenes.initial_conditions import cubic_lattice
from sphcourse.solver.engine import (
    Particles,
    Scene,
    SceneError,
    SimulationUnstable,
    Snapshots,
    TimeControl,
    run,
)

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from numpy.typing import ArrayLike

    from sphcourse.exact.riemann import RiemannSolution

__all__ = ["StressResult", "PHYSICAL_CHECKS", "RIEMANN_CASES", "riemann_case", "riemann_exact", "sedov_blast",
           "close_encounter", "planet_collision", "isolated_planet", "clean_stop",
           "pressure_effects",
           "cached", "CASES", "plot_riemann", "plot_sedov", "plot_encounter", "plot_planets"]


# --- results -----------------------------------------------------------------------------
@dataclass
class StressResult:
    """The outcome of one hard case.

    Attributes
    ----------
    case : str
        Name of the case.
    description : str
        One line: what was run.
    t : float
        Time reached (s).
    steps : int
    wall_time : float
        Wall-clock seconds of the run(s).
    state : dict
        Final particle fields (``x``, ``v``, ``m``, ``h``, ``rho``, ``p``, ``e`` where present).
    history : dict
        The engine's conservation history (``t``, ``E_total``, ``momentum``, ...).
    measured : dict
        Name -> measured value (errors, drifts, ...), dimensionless unless stated.
    extra : dict
        Case-specific series for the plots (e.g. shock radius against time).
    meta : dict
        Parameters of the set-up.
    """

    case: str
    description: str
    t: float
    steps: int
    wall_time: float
    state: dict
    history: dict
    measured: dict
    extra: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)

    def table(self, physical: bool = True) -> str:
        """A markdown table of the measured quantities.

        Parameters
        ----------
        physical : bool
            Include the counts of :data:`PHYSICAL_CHECKS` (0 in a sane state).

        Returns
        -------
        str
            Rows ``| quantity | measured |`` in the order of :attr:`measured`.
        """
        rows = ["| quantity | measured |", "|---|---|"]
        for key, val in self.measured.items():
            if physical or key not in PHYSICAL_CHECKS:
                rows.append(f"| {key} | {val:.4g} |")
        return "\n".join(rows)


def _final_state(state):
    keep = ("x", "v", "m", "h", "rho", "p", "e", "c")
    return {k: np.array(state[k]) for k in keep if k in state}


#: The counts that every case measures on its final state (all 0 when the state is sane).
PHYSICAL_CHECKS = ("nonfinite_values", "nonpositive_density", "negative_energy")


def _physical_checks(state):
    """Counts of non-finite values, non-positive densities and negative energies (all 0 when sane)."""
    bad = sum(int(np.count_nonzero(~np.isfinite(np.asarray(v)))) for v in state.values())
    return {"nonfinite_values": float(bad),
            "nonpositive_density": float(np.count_nonzero(state["rho"] <= 0)) if "rho" in state else 0.0,
            "negative_energy": float(np.count_nonzero(state["e"] < 0)) if "e" in state else 0.0}


def _momentum_change(history, scale):
    p = history["momentum"]
    return float(np.max(np.abs(p - p[0])) / scale)


def _max_energy_error(history):
    E = history["E_total"]
    return float(np.max(np.abs(E - E[0])) / abs(E[0]))


def pressure_effects(energy_form: str = "symmetric") -> list[tuple[str, dict]]:
    """The pressure force with the energy equation in the manual's symmetric or the asymmetric form.

    Returns a list of effect declarations for a :class:`~sphcourse.solver.engine.Scene`:
    ``pressure_force`` with its ``energy_form`` parameter (see
    :func:`sphcourse.solver.effects.pressure.pressure_force`).
    """
    if energy_form not in ("symmetric", "asymmetric"):
        raise SceneError(f"energy_form must be 'symmetric' or 'asymmetric', got {energy_form!r}")
    return [("pressure_force", {"energy_form": energy_form})]


# --- 1-D Riemann problems -------------------------------------------------------------------
@dataclass(frozen=True)
class RiemannSpec:
    """A shock tube beyond Sod: states, tube, resolution.

    Its errors are measured where the exact solution holds at ``t_end``
    (:func:`sphcourse.course.analysis.valid_window`: between the free ends' rarefaction
    heads, 3 h clear of each); the tube is long enough that every wave of the exact
    solution lies inside that window (``waves_outside_window`` counts those that do not).
    """

    left: tuple
    right: tuple
    t_end: float
    x_min: float
    x_max: float
    n_left: int
    variable_h: bool
    description: str


RIEMANN_CASES = {
    # Toro (2009) test 3: p_L/p_R = 1e5. The shock runs at 23.5, the contact at 19.6, the
    # fan's head at -37.4: by t = 0.012 it is at -0.449, and the free left end's rarefaction
    # (at c_L = 37.4 from x_min) has come 0.449 in: x_min = -1.0 keeps them 0.1 apart.
    "strong-shock": RiemannSpec(
        left=(1.0, 0.0, 1000.0), right=(1.0, 0.0, 0.01), t_end=0.012, x_min=-1.0, x_max=0.5,
        n_left=500, variable_h=True,
        description="Toro test 3: pressure ratio 1e5 (left 1000, right 0.01), t = 0.012"),
    # Toro test 2 (the "123 problem"): two rarefactions leave p* = 0.0019, rho* = 0.022 in the
    # middle; SPH's density cannot fall below the self-contribution m W(0, h) ~ 0.26 there.
    "double-rarefaction": RiemannSpec(
        left=(1.0, -2.0, 0.4), right=(1.0, 2.0, 0.4), t_end=0.15, x_min=-0.6, x_max=0.6,
        n_left=320, variable_h=True,
        description="Toro test 2: two rarefactions (u = -2 | +2), a near vacuum in the middle, t = 0.15"),
    # Toro test 5: the two strong shocks of tests 3 and 4 colliding; the whole gas moves right,
    # and the free left end's rarefaction with it (at u_L + c_L = 30).
    "colliding-shocks": RiemannSpec(
        left=(5.99924, 19.5975, 460.894), right=(5.99242, -6.19633, 46.0950), t_end=0.035,
        x_min=-1.4, x_max=1.0, n_left=560, variable_h=False,
        description="Toro test 5: two strong shocks colliding (u = 19.6 | -6.2), t = 0.035"),
    # A density jump of 1e4 at equal temperature: with equal-mass particles the light gas has
    # 1e4 times the spacing (10 particles in 200 m), so it is nearly a vacuum to the heavy gas,
    # whose rarefaction and front are compared with the exact solution.
    "density-contrast": RiemannSpec(
        left=(1.0, 0.0, 1.0), right=(1e-4, 0.0, 1e-4), t_end=0.2, x_min=-0.8, x_max=200.0,
        n_left=400, variable_h=True,
        description="density ratio 1e4 (and pressure ratio 1e4), equal-mass particles, t = 0.2"),
}


def _field_scales(spec, scene, t, window, gamma):
    """The largest |q| of the exact solution in the window (sampled across the waves too) and the waves.

    Returns the scales of rho, v, p, e and the waves' positions at ``t`` (name -> x).
    """
    from sphcourse.exact.riemann import wave_speeds

    waves = {k: s * t for k, s in wave_speeds(spec.left, spec.right, gamma).items()}
    lo, hi = window
    inner = np.clip(np.linspace(min(waves.values()), max(waves.values()), 4001), lo, hi)
    ex = scene.exact(np.concatenate([np.linspace(lo, hi, 4001), inner]), t)
    return ({"rho": np.max(np.abs(ex.rho)), "v": np.max(np.abs(ex.u)), "p": np.max(np.abs(ex.p)),
             "e": np.max(np.abs(ex.e))}, waves)


def _case_measures(name, spec, scene, res, window, gamma):
    """The measures one case adds: the double rarefaction's mass in the window, the contrast's front."""
    x = res.state["x"][:, 0]
    if name == "double-rarefaction":
        lo, hi = window
        inside = (x >= lo) & (x <= hi)
        xs = np.linspace(lo, hi, 8001)
        exact_mass = float(np.trapezoid(scene.exact(xs, res.t).rho, xs))
        return {"mass_in_window_error": abs(float(np.sum(res.state["m"][inside])) / exact_mass - 1)}
    if name == "density-contrast":
        from sphcourse.exact.riemann import star_state

        heavy_front = float(np.max(x[: scene.meta["n_left"]]))
        u_star = star_state(spec.left, spec.right, gamma).u_star
        return {"front_position_error": abs(heavy_front - u_star * res.t) / (u_star * res.t)}
    return {}


def riemann_case(name: str, n_left: int | None = None, cfl: float = 0.3, gamma: float = 1.4,
                 alpha: float = 1.0, beta: float = 1.0) -> StressResult:
    r"""Run one of :data:`RIEMANN_CASES` with SPH and compare it with the exact solution.

    Equal-mass particles (:func:`sphcourse.scenes.shock_tube`, free ends), Monaghan viscosity
    (Eqns. 3–7), the adiabatic sound speed, adaptive CFL steps; variable h (Eqn. 10 per
    particle) where the spec says so. The errors are the L1 norms of
    :func:`sphcourse.course.analysis.l1_errors` over the window where the exact solution
    holds at the end (:func:`~sphcourse.course.analysis.valid_window`), divided by the
    largest value of :math:`|q|` of the exact solution in that window (so 0.01 is 1 % of the
    field's scale).

    Parameters
    ----------
    name : str
        Key of :data:`RIEMANN_CASES`.
    n_left : int, optional
        Particles on the left (default: the spec's).
    cfl : float
        Courant number of the adaptive step.
    gamma, alpha, beta : float
        Adiabatic index and the viscosity's alpha_Pi, beta_Pi.

    Returns
    -------
    StressResult
        ``measured``: ``L1_rho``, ``L1_v``, ``L1_p``, ``L1_e`` (relative), ``energy_drift``
        (relative), ``momentum_change`` (relative to M max|u|), ``waves_outside_window`` (the
        exact solution's waves outside the window: 0 for a fair comparison); the double
        rarefaction adds ``mass_in_window_error`` (SPH mass against the exact mass in the
        window), the density contrast ``front_position_error`` (heavy gas front against the
        exact contact, relative to its distance travelled). ``extra``: ``window``,
        ``window_text``, ``waves``, ``scale``, ``l1_absolute``.
    """
    from sphcourse.course.analysis import valid_window_details
    from sphcourse.scenes import shock_tube

    try:
        spec = RIEMANN_CASES[name]
    except KeyError:
        raise SceneError(f"unknown Riemann case {name!r}; known: {', '.join(RIEMANN_CASES)}") from None
    n = spec.n_left if n_left is None else n_left
    scene = shock_tube(spec.left, spec.right, n_left=n, x_min=spec.x_min, x_max=spec.x_max,
                       gamma=gamma, alpha=alpha, beta=beta, sound_speed="adiabatic", cfl=cfl,
                       t_end=spec.t_end, variable_h=spec.variable_h, name=name,
                       description=spec.description)
    res = run(scene)
    where = valid_window_details(res)
    if where["window"] is None:
        raise SceneError(f"case {name!r}: {where['reason']}")
    window = where["window"]
    err = l1_errors(res)
    scale, waves = _field_scales(spec, scene, res.t, window, gamma)
    measured = {f"L1_{k}": float(err[k] / scale[k]) for k in ("rho", "v", "p", "e")}
    measured["energy_drift"] = abs(res.energy_drift())
    m_tot = float(np.sum(scene.particles.fields["m"]))
    u_max = max(abs(spec.left[1]), abs(spec.right[1]), float(scale["v"]), 1e-300)
    measured["momentum_change"] = _momentum_change(res.history, m_tot * u_max)
    measured["waves_outside_window"] = float(sum(not window[0] < x < window[1] for x in waves.values()))
    measured.update(_case_measures(name, spec, scene, res, window, gamma))
    state = _final_state(res.state)
    measured.update(_physical_checks(state))
    return StressResult(
        case=name, description=spec.description, t=res.t, steps=res.steps, wall_time=res.wall_time,
        state=state, history=res.history, measured=measured,
        extra={"window": window, "window_text": where["text"], "waves": waves,
               "scale": {k: float(v) for k, v in scale.items()}, "l1_absolute": err},
        meta={"left": spec.left, "right": spec.right, "gamma": gamma, "n_left": n,
              "n": scene.particles.n, "x_min": spec.x_min, "x_max": spec.x_max,
              "variable_h": spec.variable_h, "cfl": cfl})


def riemann_exact(result: StressResult, x: ArrayLike) -> RiemannSolution:
    """The exact solution of a :func:`riemann_case` result at positions ``x`` and its final time."""
    from sphcourse.exact.riemann import exact_solution

    m = result.meta
    return exact_solution(x, result.t, left=m["left"], right=m["right"], gamma=m["gamma"], x0=0.0)


# --- Sedov-Taylor blast -----------------------------------------------------------------------


def sedov_blast(n_side: int = 16, gamma: float = 5.0 / 3.0, E: float = 1.0, rho0: float = 1.0,
                t_end: float = 0.05, eta: float = 1.2, cfl: float = 0.3, e_background: float = 1e-5,
                energy_form: str = "asymmetric", snapshot_every: int = 3,
                individual_steps: bool = False) -> StressResult:
    r"""A 3-D point explosion on a lattice cube, against the Sedov–Taylor solution.

    ``n_side**3`` equal-mass particles fill the unit cube at density ``rho0`` (cold,
    specific internal energy ``e_background``); the energy ``E`` is given to the central
    particles with weights :math:`W(r_i, h)` (cubic spline, :math:`h = \eta\,\Delta x`):
    :math:`e_i \mathrel{+}= E\,W_i/(m\sum_j W_j)`. Variable h solved with the density
    (Eqns. 2 and 10), ideal gas (Eqn. 8, adiabatic sound speed), pressure force,
    Monaghan viscosity (:math:`\alpha_\Pi = 1`, :math:`\beta_\Pi = 2`), adaptive steps.
    By ``t_end = 0.05`` the shock has reached :math:`R \approx 0.35`, short of the cube's
    faces (at 0.5, where the density of the outer layer is under-estimated).

    The SPH shock radius is the mean radius of the densest 2 % of the particles (the
    exact density peaks at the shock); it is compared with
    :math:`R(t) = \xi_0 (E t^2/\rho_0)^{1/5}` (:func:`sphcourse.exact.sedov.shock_radius`) over
    the second half of the run, when the shock is several smoothing lengths out.

    Parameters
    ----------
    n_side : int
        Particles per side of the cube.
    energy_form : {"asymmetric", "symmetric"}
        See the module notes: the manual's symmetric form stops (collapsed time step).
    gamma, E, rho0, t_end, eta, cfl, e_background, snapshot_every
        Adiabatic index, blast energy (J), ambient density, end time, h / dx, Courant
        number, background specific internal energy and the snapshot interval (steps).
    individual_steps : bool
        Each particle on its own time step (``TimeControl(individual_steps=True)``): the
        blast's hot particles on short steps, the cold background on long ones, the shock
        running into particles that the limiter must wake.

    Returns
    -------
    StressResult
        ``measured``: ``radius_error`` (largest :math:`|R_\mathrm{SPH}/R - 1|`, second half),
        ``radius_exponent_error`` (:math:`|\alpha - 2/5|` of a fit :math:`R \propto t^\alpha`,
        second half), ``energy_drift``, ``momentum_change`` (relative to
        :math:`\sum m|v|`), ``density_L1`` (mean :math:`|\rho - \rho_\mathrm{Sedov}(r)|/\rho_0`
        at the end, inside 1.2 R). ``extra``: ``t``, ``R_sph``, ``R_exact``, ``xi0``,
        ``alpha_fit``, ``peak_density_ratio`` (highest shell-averaged density over the exact
        post-shock density :math:`(\gamma+1)/(\gamma-1)\,\rho_0`).
    """
    from sphcourse.exact.sedov import sedov_xi0, shock_radius

    scene = _sedov_scene(n_side, gamma, E, rho0, t_end, eta, cfl, e_background, energy_form,
                         snapshot_every, individual_steps)
    n = scene.particles.n
    dx = 1.0 / n_side
    res = run(scene)
    ts, radii = _shock_radii(res.snapshots[1:], max(int(0.02 * n), 1))
    exact = shock_radius(ts, E, rho0, gamma)
    late = ts >= 0.5 * t_end
    alpha_fit = float(np.polyfit(np.log(ts[late]), np.log(radii[late]), 1)[0])
    density_L1, peak = _sedov_density(res.state, res.t, E, rho0, gamma, dx)
    speed_sum = float(np.sum(rho0 / n * np.linalg.norm(res.state["v"], axis=1)))
    state = _final_state(res.state)
    measured = {
        "radius_error": float(np.max(np.abs(radii[late] / exact[late] - 1))),
        "radius_exponent_error": abs(alpha_fit - 0.4),
        "energy_drift": abs(res.energy_drift()),
        "momentum_change": _momentum_change(res.history, speed_sum),
        "density_L1": density_L1,
        **_physical_checks(state),
    }
    return StressResult(
        case="sedov-blast", description=scene.description, t=res.t, steps=res.steps,
        wall_time=res.wall_time, state=state, history=res.history, measured=measured,
        extra={"t": ts, "R_sph": radii, "R_exact": exact, "xi0": sedov_xi0(gamma),
               "alpha_fit": alpha_fit,
               "peak_density_ratio": peak / ((gamma + 1) / (gamma - 1) * rho0)},
        meta={"n": n, "n_side": n_side, "gamma": gamma, "E": E, "rho0": rho0, "eta": eta,
              "energy_form": energy_form, "dx": dx})


def _sedov_scene(n_side, gamma, E, rho0, t_end, eta, cfl, e_background, energy_form, snapshot_every,
                 individual_steps=False):
    """The blast's scene: the lattice, the energy deposited with kernel weights, the effects."""
    from sphcourse.solver.kernels import get_kernel

    if isinstance(n_side, bool) or not isinstance(n_side, (int, np.integer)) or n_side < 6:
        raise SceneError(f"n_side must be an integer >= 6, got {n_side!r}")
    x = cubic_lattice(int(n_side))
    n = x.shape[0]
    dx = 1.0 / n_side
    m = rho0 / n
    r = np.linalg.norm(x, axis=1)
    w = get_kernel("cubic").W(r, eta * dx, 3)
    e = e_background + E * w / (m * w.sum())
    effects = [("density_h_solve", {"eta": eta}),
               ("ideal_gas", {"gamma": gamma, "sound_speed": "adiabatic"}),
               *pressure_effects(energy_form),
               ("monaghan_viscosity", {"alpha": 1.0, "beta": 2.0})]
    return Scene("sedov-blast", Particles(x=x, m=m, h=eta * dx, e=e), effects,
                 TimeControl(cfl=cfl, t_end=t_end, individual_steps=individual_steps),
                 outputs=Snapshots(every=snapshot_every, fields=("x", "v", "rho")),
                 description=f"Sedov-Taylor blast, {n} particles on a lattice, E = {E}")


def _shock_radii(snapshots, k):
    """Times and SPH shock radii: the mean radius of the ``k`` densest particles of each snapshot."""
    ts, radii = [], []
    for s in snapshots:
        top = np.argsort(s["rho"], kind="stable")[-k:]
        ts.append(s["t"])
        radii.append(float(np.mean(np.linalg.norm(s["x"][top], axis=1))))
    return np.array(ts), np.array(radii)


def _sedov_density(state, t, E, rho0, gamma, dx):
    """Mean density error inside 1.2 R (relative to rho0) and the highest shell-averaged density.

    The shells are ``dx/2`` thick; the peak is compared with the exact post-shock value by
    the caller.
    """
    from sphcourse.exact.sedov import sedov_solution, shock_radius

    rf = np.linalg.norm(state["x"], axis=1)
    R_end = float(shock_radius(t, E, rho0, gamma))
    inner = rf < 1.2 * R_end
    rho_ex = sedov_solution(rf[inner], t, E, rho0, gamma)[0]
    shell = np.floor(rf / (0.5 * dx)).astype(np.int64)
    counts = np.bincount(shell)
    peak = float(np.max(np.bincount(shell, weights=state["rho"])[counts > 0] / counts[counts > 0]))
    return float(np.mean(np.abs(state["rho"][inner] - rho_ex)) / rho0), peak


# --- close gravitational encounter -------------------------------------------------------------
def close_encounter(impact_parameter: float = 0.01, speed: float = 2.0, cfl: float = 0.3,
                    dt_cap: float | None = 0.05, m: float = 1e24, h: float = 1e6,
                    start: float = 20.0) -> StressResult:
    r"""Two softened point masses flying past each other through their softening cores.

    Two particles of mass ``m`` and smoothing length ``h`` (the softening length of
    Eqns. 11–12) start ``start`` h apart along x, offset by ``impact_parameter`` h along
    y, approaching with ``speed`` times their mutual escape speed at that distance, and
    fly until they are as far apart again. Only ``self_gravity`` acts (an N-body scene).
    Gravitational focusing pulls the orbit in: the closest approach is
    :math:`\approx b\,v_0/v_p`, under 0.01 h.

    The engine's adaptive step for a scene without a sound speed is the acceleration
    limit ``cfl * sqrt(h/|a|)`` only; far apart the acceleration is tiny, and the
    particles enter the core in steps of several h (measured: an energy error of 80 %
    with ``dt_cap=None``). ``dt_cap`` (in units of h / v_p, with v_p the pericentre speed
    from energy conservation) caps the step through ``TimeControl(dt_max=...)``.

    Parameters
    ----------
    impact_parameter, start : float
        Offset along y and initial separation along x, in units of h.
    speed : float
        Initial relative speed in units of the mutual escape speed at ``start`` h.
    cfl, dt_cap : float
        Courant number of the acceleration limit; largest step in units of h / v_p (None:
        the acceleration limit only).
    m, h : float
        Mass (kg) and smoothing length (m) of each particle.

    Returns
    -------
    StressResult
        ``measured``: ``min_separation`` (closest approach of the piecewise-linear
        leapfrog path, in h), ``pericentre_error`` (against the pericentre from energy and
        angular momentum conservation in the softened potential, relative),
        ``force_ratio`` (largest |a| over the softened maximum
        :math:`G m \max_r \phi'(r, h)`), ``energy_error`` (largest
        :math:`|E(t) - E_0|/|E_0|`), ``energy_drift`` (at the end), ``momentum_change``,
        ``angular_momentum_change`` (relative). ``extra``: ``t``, ``separation``,
        ``acceleration``, ``energy_error``, ``a_soft``, ``point_mass_acceleration``.
    """
    from sphcourse.constants import G

    orbit = _encounter_orbit(impact_parameter, speed, m, h, start)
    v0, v_peri = orbit["v0"], orbit["v_peri"]
    dt_max = dt_cap * h / v_peri if dt_cap is not None else None
    scene = Scene("close-encounter", Particles(x=orbit["x"], v=orbit["v"], m=m, h=h),
                  [("self_gravity", {})],
                  TimeControl(cfl=cfl, t_end=2.0 * (start * h) / v0, dt_max=dt_max),
                  outputs=Snapshots(every=1, fields=("x", "v", "dvdt")),
                  description=f"two masses, impact parameter {impact_parameter} h, "
                              f"{speed} x escape speed")
    res = run(scene)
    ts, rel, acc = _encounter_series(res.snapshots)
    r_min = _closest_approach(rel)
    r_peri = _pericentre(orbit, m, h)
    a_soft = _softened_peak_acceleration(m, h)
    E = res.history["E_total"]
    state = _final_state(res.state)
    Lh = res.history["angular_momentum"]
    measured = {
        "min_separation": r_min / h,
        "pericentre_error": abs(r_min / r_peri - 1),
        "force_ratio": float(acc.max() / a_soft),
        "energy_error": _max_energy_error(res.history),
        "energy_drift": abs(res.energy_drift()),
        "momentum_change": _momentum_change(res.history, m * v0),
        "angular_momentum_change": float(np.max(np.abs(Lh - Lh[0])) / np.max(np.abs(Lh[0]))),
        **_physical_checks(state),
    }
    return StressResult(
        case="close-encounter", description=scene.description, t=res.t, steps=res.steps,
        wall_time=res.wall_time, state=state, history=res.history, measured=measured,
        extra={"t": ts, "separation": np.linalg.norm(rel, axis=1) / h, "acceleration": acc,
               "energy_error": (E - E[0]) / abs(E[0]), "a_soft": a_soft, "r_peri": r_peri / h,
               "point_mass_acceleration": G * m / (r_min**2), "dt_limited_by": res.dt_limited_by},
        meta={"m": m, "h": h, "v0": v0, "v_peri": v_peri, "impact_parameter": impact_parameter,
              "speed": speed, "cfl": cfl, "dt_cap": dt_cap, "dt_max": dt_max})


def _encounter_orbit(impact_parameter, speed, m, h, start):
    """Initial positions and velocities of the encounter and the invariants of its orbit.

    Returns a dict: ``x``, ``v``, ``v0`` (relative speed), ``mu`` (reduced mass),
    ``r_start``, ``E_rel`` (energy of the relative motion in the softened potential),
    ``L`` (angular momentum) and ``v_peri`` (speed at r = 0 from energy conservation).
    """
    from sphcourse.constants import G
    from sphcourse.solver.gravity import softened_phi

    d0 = start * h
    b = impact_parameter * h
    v0 = speed * math.sqrt(2.0 * G * 2.0 * m / d0)
    mu = 0.5 * m
    x = np.array([[-0.5 * d0, -0.5 * b, 0.0], [0.5 * d0, 0.5 * b, 0.0]])
    v = np.array([[0.5 * v0, 0.0, 0.0], [-0.5 * v0, 0.0, 0.0]])
    r_start = math.hypot(d0, b)
    E_rel = 0.5 * mu * v0**2 + G * m * m * float(softened_phi(r_start, h))
    v_peri = math.sqrt(max(2.0 * (E_rel - G * m * m * float(softened_phi(0.0, h))) / mu, 0.0))
    return {"x": x, "v": v, "v0": v0, "mu": mu, "r_start": r_start, "E_rel": E_rel,
            "L": mu * v0 * b, "v_peri": v_peri}


def _encounter_series(snapshots):
    """Times, relative positions (particle 1 - particle 0) and largest |a| of every snapshot."""
    ts = np.array([s["t"] for s in snapshots])
    rel = np.array([s["x"][1] - s["x"][0] for s in snapshots])
    acc = np.array([float(np.max(np.linalg.norm(s["dvdt"], axis=1))) for s in snapshots])
    return ts, rel, acc


def _closest_approach(rel):
    """Smallest separation of the piecewise-linear path through the relative positions ``rel``.

    The leapfrog drift is a straight line: the closest approach of each segment.
    """
    p0, seg = rel[:-1], rel[1:] - rel[:-1]
    s_min = np.clip(-np.sum(p0 * seg, axis=1) / np.maximum(np.sum(seg * seg, axis=1), 1e-300), 0, 1)
    return float(np.min(np.linalg.norm(p0 + s_min[:, None] * seg, axis=1)))


def _pericentre(orbit, m, h):
    """Pericentre of the exact orbit: the root of E = L^2 / (2 mu r^2) + G m^2 phi(r, h)."""
    from scipy.optimize import brentq

    from sphcourse.constants import G
    from sphcourse.solver.gravity import softened_phi

    L, mu, E_rel = orbit["L"], orbit["mu"], orbit["E_rel"]

    def residual(r):
        return L**2 / (2 * mu * r * r) + G * m * m * float(softened_phi(r, h)) - E_rel

    return brentq(residual, 1e-9 * h, orbit["r_start"], xtol=1e-16 * h, rtol=1e-14)


def _softened_peak_acceleration(m, h):
    """The largest acceleration the softened law can give: G m max_r phi'(r, h)."""
    from sphcourse.constants import G
    from sphcourse.solver.gravity import softened_dphidr

    rr = np.linspace(1e-6, 2.0, 200001) * h
    return G * m * float(np.max(softened_dphidr(rr, h)))


# --- planets ---------------------------------------------------------------------------------
def _body(state):
    """90 % radius (m) and the mean density of the innermost 4 % of the mass (kg m^-3)."""
    m = state["m"]
    com = (m[:, None] * state["x"]).sum(axis=0) / m.sum()
    r = np.linalg.norm(state["x"] - com, axis=1)
    order = np.argsort(r, kind="stable")
    cum = np.cumsum(m[order]) / m.sum()
    core = order[: max(int(np.searchsorted(cum, 0.04)) + 1, 8)]
    return float(r[order][np.searchsorted(cum, 0.9)]), float(np.mean(state["rho"][core]))


def planet_collision(n: int = 300, v_over_escape: float = 5.0, impact_parameter: float = 0.0,
                     t_end: float = 5.0, cfl: float = 0.3, energy_form: str = "asymmetric",
                     seed: int = 0, individual_steps: bool = False) -> StressResult:
    r"""Two small planets colliding at several times their mutual escape speed.

    A Jupiter-like :math:`n = 1` polytrope of about ``n`` particles
    (:func:`sphcourse.scenes.initial_conditions.make_planet`, SEA placement; 300 gives 418 particles) is
    copied and the copies sent at each other with ``v_over_escape`` times the mutual
    escape speed (:func:`sphcourse.scenes.collision_scene`), for ``t_end`` times the
    time to contact: at 5 v_esc they pass through each other and fly apart as hot debris.
    The manual's symmetric energy equation stops this run (a cold surface particle is
    cooled to zero next to the shocked gas); ``energy_form="asymmetric"`` runs it.
    ``individual_steps`` gives each particle its own time step.

    Returns
    -------
    StressResult
        ``measured``: ``momentum_change`` (relative to M v_rel / 2), ``energy_drift``,
        ``energy_error`` (largest over the run), ``E_int_initial_over_peak`` (the initial
        internal energy over its peak: the impact must heat the gas, so this is well below 1).
    """
    from sphcourse.scenes import collision_scene, mutual_escape_speed
    from sphcourse.scenes.initial_conditions import make_planet

    planet = make_planet(n, method="sea", seed=seed)
    M = float(planet.m.sum())
    R = planet.radius()
    v_esc = mutual_escape_speed(M, R, M, R)
    scene = collision_scene(planet, v_rel=v_over_escape * v_esc, impact_parameter=impact_parameter,
                            t_end=t_end, cfl=cfl, individual_steps=individual_steps)
    if energy_form != "symmetric":
        k = [e.name for e in scene.effects].index("pressure_force")
        scene.effects[k:k + 1] = [Scene._as_effect(e) for e in pressure_effects(energy_form)]
    res = run(scene)
    h = res.history
    state = _final_state(res.state)
    measured = {
        "momentum_change": _momentum_change(h, 0.5 * 2 * M * v_over_escape * v_esc),
        "energy_drift": abs(res.energy_drift()),
        "energy_error": _max_energy_error(h),
        "E_int_initial_over_peak": float(h["E_internal"][0] / np.max(h["E_internal"])),
        **_physical_checks(state),
    }
    return StressResult(
        case="planet-collision", description=scene.description, t=res.t, steps=res.steps,
        wall_time=res.wall_time, state=state, history=h, measured=measured,
        extra={"t_contact": scene.meta["t_contact"]},
        meta={"n": scene.particles.n, "v_rel": v_over_escape * v_esc, "v_esc": v_esc,
              "v_over_escape": v_over_escape, "R": R, "M": M, "energy_form": energy_form})


def isolated_planet(n: int = 300, t_end: float = 30.0, relax_time: float = 5.0, cfl: float = 0.3,
                    snapshot_every: int = 10, seed: int = 0) -> StressResult:
    r"""A small relaxed planet left alone for ``t_end`` dynamical times.

    The planet (:func:`sphcourse.scenes.initial_conditions.make_planet`, about ``n`` particles) is first
    relaxed with damping (:func:`sphcourse.scenes.planet_scene` with ``relax=True``, for
    at least ``relax_time`` dynamical times), then evolved without damping for
    ``t_end`` dynamical times :math:`t_\mathrm{dyn} = \sqrt{R^3/(GM)}`.

    Returns
    -------
    StressResult
        ``measured``: ``radius_drift`` and ``core_density_drift`` (largest relative change
        of the 90 % radius and of the mean density of the innermost 4 % of the mass over
        the run), ``energy_drift`` (at the end), ``energy_error`` (largest over the run),
        ``momentum_change`` (relative to M sqrt(GM/R)) and ``virial_error``,
        :math:`|E/|E_\mathrm{pot}| + (3\gamma-4)/(3(\gamma-1))|` at the end: a gas sphere
        in equilibrium has :math:`E = \tfrac{3\gamma-4}{3(\gamma-1)}E_\mathrm{pot}` (the
        virial theorem; -2/3 for :math:`\gamma = 2`), so this is 0 in equilibrium and above
        2/3 for an unbound planet. ``extra``: ``t`` (in t_dyn), ``r90``, ``rho_core``.
    """
    from sphcourse.constants import G
    from sphcourse.io.planet_file import Planet
    from sphcourse.scenes import planet_scene
    from sphcourse.scenes.initial_conditions import make_planet

    planet = make_planet(n, method="sea", seed=seed)
    t0 = time.perf_counter()
    relaxed = run(planet_scene(planet, "relax", "relaxation", relax=True, t_end=4 * relax_time,
                               stop_after=relax_time, cfl=cfl))
    st = relaxed.state
    settled = Planet(x=st["x"], v=np.zeros_like(st["x"]), m=st["m"], rho=st["rho"], p=st["p"])
    scene = planet_scene(settled, "isolated-planet", f"relaxed planet alone for {t_end} t_dyn",
                         relax=False, t_end=t_end, cfl=cfl)
    scene.outputs = Snapshots(every=snapshot_every, fields=("x", "rho"))
    res = run(scene)
    wall = time.perf_counter() - t0
    t_dyn = scene.meta["t_dyn"]
    m = st["m"]
    series = [_body({"x": s["x"], "m": m, "rho": s["rho"]}) for s in res.snapshots]
    r90 = np.array([s[0] for s in series])
    core = np.array([s[1] for s in series])
    M = float(m.sum())
    h = res.history
    gamma = scene.meta["gamma"]
    virial = (3 * gamma - 4) / (3 * (gamma - 1))
    state = _final_state(res.state)
    measured = {
        "radius_drift": float(np.max(np.abs(r90 / r90[0] - 1))),
        "core_density_drift": float(np.max(np.abs(core / core[0] - 1))),
        "energy_drift": abs(res.energy_drift()),
        "energy_error": _max_energy_error(h),
        "momentum_change": _momentum_change(h, M * math.sqrt(G * M / scene.meta["R"])),
        "virial_error": abs(float(h["E_total"][-1] / abs(h["E_potential"][-1])) + virial),
        **_physical_checks(state),
    }
    return StressResult(
        case="isolated-planet", description=scene.description, t=res.t, steps=res.steps,
        wall_time=wall, state=state, history=h, measured=measured,
        extra={"t": np.array([s["t"] for s in res.snapshots]) / t_dyn, "r90": r90, "rho_core": core,
               "relax_steps": relaxed.steps},
        meta={"n": scene.particles.n, "t_dyn": t_dyn, "M": M, "t_end": t_end})


# --- a clean stop --------------------------------------------------------------------------------
def clean_stop(factor: float = 10.0, n_steps: int = 20) -> dict:
    r"""Run the manual's Sod set-up (Table 1) with a fixed step ``factor`` times its CFL limit.

    The CFL limit is :math:`h/v_\mathrm{sig}` of the initial state, with
    :math:`v_\mathrm{sig} = c + 1.2\,\alpha_\Pi c` (the particles are at rest, so the
    viscosity's :math:`\beta_\Pi` term is 0), :math:`c = \sqrt{(\gamma-1)e}` (Eqn. 9).

    Returns
    -------
    dict
        ``dt``, ``dt_cfl``, ``error`` (the :class:`~sphcourse.solver.engine.SimulationUnstable`
        raised, or None if the run finished), ``steps_done`` (the step that went bad).
    """
    from sphcourse.scenes import sod_lab

    probe = sod_lab()
    f = probe.particles.fields
    c = np.sqrt(0.4 * f["e"])
    dt_cfl = float(np.min(f["h"] / (c * (1.0 + 1.2 * 1.0))))
    dt = factor * dt_cfl
    try:
        run(sod_lab(dt=dt, n_steps=n_steps))
    except SimulationUnstable as exc:
        return {"dt": dt, "dt_cfl": dt_cfl, "error": exc, "steps_done": exc.step}
    return {"dt": dt, "dt_cfl": dt_cfl, "error": None, "steps_done": n_steps}


# --- the disk cache for the book ----------------------------------------------------------------
CASES = {
    "strong-shock": lambda **kw: riemann_case("strong-shock", **kw),
    "double-rarefaction": lambda **kw: riemann_case("double-rarefaction", **kw),
    "colliding-shocks": lambda **kw: riemann_case("colliding-shocks", **kw),
    "density-contrast": lambda **kw: riemann_case("density-contrast", **kw),
    "sedov-blast": sedov_blast,
    "close-encounter": close_encounter,
    "planet-collision": planet_collision,
    "isolated-planet": isolated_planet,
}


def _cache_dir():
    return Path(os.environ.get("SPHCOURSE_CACHE", Path.home() / ".cache" / "sphcourse")) / "stress"


def cached(case: str, cache: bool = True, **params: Any) -> StressResult:
    """Run hard case ``case`` (a key of :data:`CASES`) with ``params``, through a disk cache.

    The cache (``$SPHCOURSE_CACHE/stress`` or ``~/.cache/sphcourse/stress``) is keyed
    by the case, its parameters and the hash of the library's source code
    (:func:`sphcourse.course.study.code_version`), as :func:`sphcourse.course.study.sweep` does, so any
    change of the code runs the case again. The tests never use it.

    Returns
    -------
    StressResult
    """
    from sphcourse.course.study import code_version

    if case not in CASES:
        raise SceneError(f"unknown hard case {case!r}; known: {', '.join(CASES)}")
    key = hashlib.sha256(json.dumps({"case": case, "params": params, "code": code_version()},
                                    sort_keys=True, default=str).encode()).hexdigest()[:24]
    path = _cache_dir() / f"{case}-{key}.pkl"
    if cache and path.exists():
        try:
            with open(path, "rb") as fh:
                return pickle.load(fh)
        except (OSError, pickle.UnpicklingError, EOFError, AttributeError):
            pass
    result = CASES[case](**params)
    if cache:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".tmp{os.getpid()}")
        with open(tmp, "wb") as fh:
            pickle.dump(result, fh)
        tmp.replace(path)
    return result


# --- figures for the book page --------------------------------------------------------------------
def plot_riemann(result: StressResult, axes=None, title: str | None = None):
    """Density, velocity, pressure and internal energy of a :func:`riemann_case` against the exact solution.

    The comparison window (where the exact solution holds) is shaded; the view spans the
    waves and a quarter of their spread either side, within the window and a margin.
    Returns the 2 x 2 array of axes.
    """
    import matplotlib.pyplot as plt

    from sphcourse.course.plotting import LABELS

    if axes is None:
        _, axes = plt.subplots(2, 2, figsize=(10, 6.4), sharex=True)
    st = result.state
    x = st["x"][:, 0]
    order = np.argsort(x, kind="stable")
    lo, hi = result.extra["window"]
    waves = list(result.extra.get("waves", {}).values()) or [lo, hi]
    span = max(max(waves) - min(waves), 1e-3 * (hi - lo))
    pad = 0.25 * span
    v_lo, v_hi = max(lo, min(waves) - pad) - 0.1 * pad, min(hi, max(waves) + pad) + 0.1 * pad
    xs = np.linspace(v_lo, v_hi, 3000)
    ex = riemann_exact(result, xs)
    fields = {"rho": st["rho"], "v": st["v"][:, 0], "p": st["p"], "e": st["e"]}
    exact = {"rho": ex.rho, "v": ex.u, "p": ex.p, "e": ex.e}
    for ax, key in zip(np.ravel(axes), ("rho", "v", "p", "e"), strict=False):
        ax.axvspan(lo, hi, color="0.93", zorder=0)
        ax.plot(x[order], fields[key][order], ".", ms=2.5, label="SPH particles")
        ax.plot(xs, exact[key], "k-", lw=1.0, label="exact (Toro's solver)")
        ax.set_ylabel(LABELS[key])
        ax.set_xlim(v_lo, v_hi)
        ax.text(0.02, 0.93, f"L1 = {result.measured['L1_' + key]:.3g} (relative, shaded window)",
                transform=ax.transAxes, fontsize=8, va="top")
    for ax in np.ravel(axes)[2:]:
        ax.set_xlabel(r"position $x$ (m)")
    np.ravel(axes)[0].legend(fontsize=8, loc="upper right")
    where = result.extra.get("window_text") or f"{lo:.3g} < x < {hi:.3g} m"
    np.ravel(axes)[0].figure.suptitle(f"{title or result.description}\nL1 over {where}", fontsize=10)
    np.ravel(axes)[0].figure.tight_layout()
    return axes


def plot_sedov(result: StressResult,
               axes: np.ndarray | Sequence[Axes] | None = None) -> np.ndarray | Sequence[Axes]:
    """Shock radius against time, and the final radial density, against the Sedov–Taylor solution."""
    import matplotlib.pyplot as plt

    from sphcourse.exact.sedov import sedov_solution

    if axes is None:
        _, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    m = result.meta
    t = result.extra["t"]
    tt = np.linspace(0, result.t, 200)
    from sphcourse.exact.sedov import shock_radius

    axes[0].plot(tt, shock_radius(tt, m["E"], m["rho0"], m["gamma"]), "k-",
                 label=rf"similarity: $R = \xi_0 (E t^2/\rho_0)^{{1/5}}$, "
                       rf"$\xi_0 = {result.extra['xi0']:.4f}$")
    axes[0].plot(t, result.extra["R_sph"], "o", ms=3, label="SPH: mean radius of the densest 2 %")
    axes[0].axvspan(0.5 * result.t, result.t, color="0.93", zorder=0)
    axes[0].set(xlabel="time $t$ (s)", ylabel="shock radius $R$ (m)", title="shock radius")
    axes[0].legend(fontsize=8, loc="lower right")
    r = np.linalg.norm(result.state["x"], axis=1)
    rr = np.linspace(0, 0.5 * np.sqrt(3), 1000)
    axes[1].plot(r, result.state["rho"], ".", ms=2, label="SPH particles")
    axes[1].plot(rr, sedov_solution(rr, result.t, m["E"], m["rho0"], m["gamma"])[0], "k-",
                 label="Sedov–Taylor")
    axes[1].set(xlabel="radius $r$ (m)", ylabel=r"density $\rho$ (kg m$^{-3}$)",
                title=f"density at t = {result.t:g} s")
    axes[1].legend(fontsize=8)
    axes[0].figure.tight_layout()
    return axes


def plot_encounter(result: StressResult, uncapped: StressResult | None = None,
                   axes: np.ndarray | Sequence[Axes] | None = None) -> np.ndarray | Sequence[Axes]:
    """Separation, largest acceleration and energy error against time (optionally an uncapped run too).

    Time is counted from the closest approach of each run.
    """
    import matplotlib.pyplot as plt

    if axes is None:
        _, axes = plt.subplots(1, 3, figsize=(12, 3.6))
    runs = [(result, f"dt capped at {result.meta['dt_cap']} h/v_p ({result.steps} steps)")]
    if uncapped is not None:
        runs.append((uncapped, f"acceleration limit only ({uncapped.steps} steps)"))
    for res, label in runs:
        ex = res.extra
        t = ex["t"] - ex["t"][int(np.argmin(ex["separation"]))]
        axes[0].semilogy(t, ex["separation"], ".-", ms=2, lw=0.8, label=label)
        axes[1].plot(t, ex["acceleration"] / ex["a_soft"], ".-", ms=2, lw=0.8)
        axes[2].semilogy(t, np.maximum(np.abs(ex["energy_error"]), 1e-12), ".-", ms=2, lw=0.8)
    axes[0].axhline(0.01, color="grey", lw=0.6, ls="--")
    axes[0].set(xlabel="time from closest approach (s)", ylabel="separation $r/h$",
                title="separation (dashed: 0.01 h)")
    axes[1].axhline(1.0, color="k", lw=0.6)
    axes[1].set(xlabel="time from closest approach (s)",
                ylabel=r"$\max_i |\mathbf{a}_i|$ / softened maximum", title="acceleration")
    axes[2].set(xlabel="time from closest approach (s)", ylabel=r"$|E - E_0|/|E_0|$",
                title="energy error", ylim=(1e-10, 2))
    axes[0].legend(fontsize=7)
    axes[0].figure.tight_layout()
    return axes


def plot_planets(collision: StressResult, isolated: StressResult, axes=None):
    """Energies of the collision against time; radius and core density of the isolated planet."""
    import matplotlib.pyplot as plt

    if axes is None:
        _, axes = plt.subplots(1, 3, figsize=(12.5, 3.6))
    h = collision.history
    tc = collision.extra["t_contact"]
    for key, label in (("E_kinetic", "kinetic"), ("E_internal", "internal"),
                       ("E_potential", "potential"), ("E_total", "total")):
        axes[0].plot(h["t"] / tc, h[key], label=label)
    axes[0].set(xlabel="time / time to contact", ylabel="energy (J)",
                title=f"collision at {collision.meta['v_over_escape']:g} v_esc")
    axes[0].legend(fontsize=8)
    ex = isolated.extra
    axes[1].plot(ex["t"], ex["r90"] / ex["r90"][0] - 1, label="90 % radius")
    axes[1].plot(ex["t"], ex["rho_core"] / ex["rho_core"][0] - 1, label="core density")
    axes[1].set(xlabel=r"time ($t_\mathrm{dyn}$)", ylabel="relative change",
                title="isolated planet: size and core")
    axes[1].legend(fontsize=8)
    hi = isolated.history
    axes[2].plot(hi["t"] / isolated.meta["t_dyn"], (hi["E_total"] - hi["E_total"][0]) / abs(hi["E_total"][0]))
    axes[2].set(xlabel=r"time ($t_\mathrm{dyn}$)", ylabel=r"$(E - E_0)/|E_0|$",
                title="isolated planet: energy")
    axes[0].figure.tight_layout()
    return axes

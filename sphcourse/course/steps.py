r"""The steps of the lab: what the student writes, how it is checked, and the library's version.

The two projects are built up in steps (the student path of issue 17): each step is a
function with a fixed signature that the student writes in a chapter, a check from
:mod:`sphcourse.course.checks` that tries it, and the library's version of the same
function (numpy on all pairs, as the student's, or a thin call into the solver).

In a chapter, the cell after an exercise hands the student's function to
:func:`use_yours`::

    density = use_yours("density", density)

which runs the step's check and returns the function the later cells use: the student's
when it passed its check; the library's when the student's is not written yet (it still
raises ``NotImplementedError``, as the template in the student notebook does) or did not
pass (then the check's report is printed first). It prints which one it chose, so a
student who skips an exercise can run the rest of the chapter and sees that the library
stood in. :func:`steps_used` lists what each step of the session used.

The registry :data:`STEPS` maps each step's name to a :class:`Step`; the tests run every
step's check on its library version (it must pass) and on a template (it must fall back).
"""
from __future__ import annotations

import functools
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sphcourse.constants import G
from sphcourse.course import checks
from sphcourse.exact.rotation import rotational_angular_momentum
from sphcourse.io.planet_file import Planet, read_planet, write_planet
from sphcourse.scenes.planets import mutual_escape_speed
from sphcourse.solver import naive
from sphcourse.solver.gravity import gravity_numpy
from sphcourse.solver.kernels import get_kernel

__all__ = ["Step", "STEPS", "use_yours", "steps_used", "StepError"]


class StepError(ValueError):
    """An unknown step name, or something that is not a function handed to a step."""


# --------------------------------------------------------------------------- the library's versions
_CUBIC = get_kernel("cubic")


def kernel(r, h, dim=1):
    """Cubic spline :math:`W(r, h)` in ``dim`` dimensions (manual §1; the library's numpy kernel)."""
    return _CUBIC.W_numpy(np.asarray(r, dtype=float), h, dim)


def kernel_gradient(r, h, dim=1):
    r"""Radial derivative :math:`\partial W/\partial r` of the cubic spline."""
    return _CUBIC.dWdr_numpy(np.asarray(r, dtype=float), h, dim)


def pairs(x, h):
    r"""Every pair :math:`i < j` with :math:`|x_i - x_j| \le 2h`, as a tuple ``(i, j)`` of index arrays."""
    x = np.asarray(x, dtype=float)
    xx = x[:, None] if x.ndim == 1 else x
    r = np.sqrt(np.sum((xx[:, None, :] - xx[None, :, :]) ** 2, axis=-1))
    i, j = np.nonzero(np.triu(r <= 2.0 * h, k=1))
    return i, j


def density(x, m, h):
    r"""Eqn. 2, :math:`\rho_i = \sum_j m_j W(|x_i - x_j|, h)`, the particle itself included."""
    return naive.density(x, m, h)


def eos(rho, e, gamma=1.4):
    r"""Eqns. 8-9: :math:`p = (\gamma - 1)\rho e` and the manual's :math:`c = \sqrt{(\gamma - 1)e}`."""
    return naive.eos(np.asarray(rho, dtype=float), np.asarray(e, dtype=float), gamma)


def forces(x, v, m, h, rho, p):
    r"""Eqn. 2 with :math:`\Pi_{ij} = 0` in 1-D: ``(dvdt, dedt)``, each of shape (N,)."""
    dvdt, dedt = naive.accelerations(x, v, m, h, np.asarray(rho, float), np.asarray(p, float),
                                     viscosity=False)
    return dvdt[:, 0], dedt


def leapfrog_step(x, v, e, dt, derivs):
    r"""One kick-drift-kick leapfrog step; ``derivs(x, v, e)`` returns ``(dvdt, dedt)``.

    The second force evaluation uses the predicted :math:`v^{n+1/2} + \tfrac{\Delta t}{2}a^n`
    (and the same for e), as the library's integrator does. Unlike the engine, which
    evaluates the rates once per step and starts each step with the rates computed after the
    previous drift, this step calls ``derivs`` at its start as well; a ``derivs`` that hands
    back its last answer at unchanged positions (chapter 4's ``reuse_last``) makes a run of
    these steps the engine's to round-off.
    """
    a, dedt = derivs(x, v, e)
    v_half = v + 0.5 * dt * a
    e_half = e + 0.5 * dt * dedt
    x_new = x + dt * v_half
    a, dedt = derivs(x_new, v_half + 0.5 * dt * a, e_half + 0.5 * dt * dedt)
    return x_new, v_half + 0.5 * dt * a, e_half + 0.5 * dt * dedt


def viscosity(x_ij, v_ij, h_ij, c_ij, rho_ij, alpha=1.0, beta=1.0, eps=0.1):
    r"""Monaghan's :math:`\Pi_{ij}` (Eqns. 3-7) for arrays of pairs, from the pair averages."""
    x_ij = np.asarray(x_ij, dtype=float)
    v_ij = np.asarray(v_ij, dtype=float)
    vdotx = x_ij * v_ij if x_ij.ndim == 1 else np.sum(x_ij * v_ij, axis=-1)
    r2 = x_ij**2 if x_ij.ndim == 1 else np.sum(x_ij**2, axis=-1)
    phi = h_ij * vdotx / (r2 + (eps * np.asarray(h_ij)) ** 2)                  # Eqn. 4
    return np.where(vdotx < 0, (-alpha * c_ij * phi + beta * phi**2) / rho_ij, 0.0)   # Eqn. 3


def l1_error(q, q_exact):
    r""":math:`L_1 = \frac1N\sum_i |q_i - q_\mathrm{exact}(x_i)|`, the mean absolute error (chapter 7)."""
    return float(np.mean(np.abs(np.asarray(q, dtype=float) - np.asarray(q_exact, dtype=float))))


def density_3d(x, m, h):
    """Eqn. 2 in 3-D (the 3-D cubic spline, sigma_3 = 1/pi)."""
    return naive.density(x, m, h)


def forces_3d(x, v, m, h, rho, p):
    r"""Eqn. 2 with :math:`\Pi_{ij} = 0` in 3-D: ``(dvdt, dedt)``, shapes (N, 3) and (N,)."""
    return naive.accelerations(x, v, m, h, np.asarray(rho, float), np.asarray(p, float), viscosity=False)


def gravity(x, m, h):
    r"""Softened gravity of Eqns. 11-12: ``(acc, phi)`` in SI (the library's numpy twin)."""
    return gravity_numpy(x, m, h, G=G, potential=True)


def read_planet_file(path):
    """Read a Planet file (the library's reader): a :class:`~sphcourse.io.Planet`.

    Any number of particles, and no equilibrium measure: the check's test files are small.
    """
    return read_planet(path, min_particles=1, equilibrium=False)


def write_planet_file(path, x, v, m, rho, p):
    """Write a Planet file in the manual's format with the library's writer (full precision)."""
    write_planet(Planet(np.asarray(x, float), np.asarray(v, float), np.asarray(m, float),
                        np.asarray(rho, float), np.asarray(p, float)), path, overwrite=True)


def damping(v, dvdt, dedt, tau):
    r"""The relaxation's drag: :math:`-\mathbf v/\tau` added to dv/dt, de/dt unchanged."""
    return dvdt - np.asarray(v, dtype=float) / tau, dedt


def stop_relaxation(E_kin, E_pot, E_int, threshold=1e-4):
    r"""Stop when the kinetic energy is below ``threshold`` :math:`|E_\mathrm{pot}|` (the library's rule)."""
    return bool(E_kin < threshold * abs(E_pot))


def _centred(x, m):
    """Positions relative to the centre of mass, and the radius of the outermost particle."""
    x = np.asarray(x, dtype=float)
    m = np.asarray(m, dtype=float)
    x0 = x - (m[:, None] * x).sum(axis=0) / m.sum()
    return x0, float(np.max(np.linalg.norm(x0, axis=1)))


def collision_setup(x1, m1, x2, m2, speed, b, T, separation=1.5):
    r"""Two planets in their centre-of-mass frame, as :func:`sphcourse.scenes.planets.collision_scene`.

    The centres start ``separation`` (R1 + R2) apart along x with the offset ``b`` (R1 + R2)
    along y and approach along x at ``speed`` times the mutual escape speed; each planet
    spins with :math:`\boldsymbol\omega = (0, 0, 2\pi/T)` about its own centre. Returns
    ``(x, v)``, planet 1's particles first.
    """
    (a, R1), (c, R2) = _centred(x1, m1), _centred(x2, m2)
    M1, M2 = float(np.sum(m1)), float(np.sum(m2))
    v_rel = speed * mutual_escape_speed(M1, R1, M2, R2)
    omega = np.array([0.0, 0.0, 2.0 * np.pi / T])
    d = np.array([separation * (R1 + R2), b * (R1 + R2), 0.0])      # centre 2 minus centre 1
    u = np.array([-v_rel, 0.0, 0.0])                                # velocity 2 minus velocity 1
    f1, f2 = M2 / (M1 + M2), M1 / (M1 + M2)
    x = np.concatenate([a - f1 * d, c + f2 * d])
    v = np.concatenate([np.cross(omega, a) - f1 * u, np.cross(omega, c) + f2 * u])
    return x, v


def angular_momentum(m, r, T):
    r"""Eqn. 13, :math:`L = \frac{2}{5} m r^2 \frac{2\pi}{T}` (SI)."""
    return rotational_angular_momentum(m, r, T)


def bound_mass(x, v, m, h):
    """The bound set by the iterative energy criterion (:func:`sphcourse.course.outcome.bound_particles`)."""
    from sphcourse.course.outcome import bound_particles

    return bound_particles(x, v, m, h, method="brute")[0]


# --------------------------------------------------------------------------- the registry
@dataclass(frozen=True)
class Step:
    """One step of the student path.

    Attributes
    ----------
    name : str
        The registry key, e.g. ``"density"``.
    chapter : str
        The notebook where the student writes it.
    signature : str
        How the student's function is called.
    what : str
        What it computes, with the manual's equation.
    library : callable
        The library's version (same signature).
    check : callable
        ``check(fn) -> CheckReport``.
    """

    name: str
    chapter: str
    signature: str
    what: str
    library: Callable[..., Any]
    check: Callable[[Callable[..., Any]], Any]

    @property
    def library_name(self) -> str:
        """Where the library's version lives, as the messages name it."""
        return f"sphcourse.course.steps.{self.library.__name__}"


def _gradient_check(fn):
    return checks.check_kernel_gradient(fn, W=kernel, dim=3)


def _gravity_check(fn):
    """check_gravity, and the step's form of the answer: the pair (acc, phi) the chapters unpack."""
    report = checks.check_gravity(fn)
    if report.ok:
        x = np.array([[0.0, 0.0, 0.0], [1.0e6, 0.0, 0.0], [0.0, 2.0e6, 0.0]])
        out = fn(x, np.full(3, 1.0e20), np.full(3, 1.0e5))
        if not (isinstance(out, (tuple, list)) and len(out) == 2 and np.shape(out[1]) == (3,)):
            report.problem("gravity-step-returns", "the step needs the pair (acc, phi), phi of shape (N,) "
                           "(J/kg, one potential per particle): the chapters unpack it as "
                           "acc, phi = gravity(x, m, h) and use phi for the energy")
    return report


def _step(name, chapter, signature, what, library, check):
    return name, Step(name, chapter, signature, what, library, check)


#: Every step of the two projects, in the order of the course.
STEPS: dict[str, Step] = dict([
    _step("kernel", "01_kernels", "W(r, h, dim=1)", "the cubic spline kernel", kernel,
          lambda fn: checks.check_kernel(fn, dim=1)),
    _step("kernel_gradient", "01_kernels", "dWdr(r, h, dim=1)", "its radial derivative dW/dr",
          kernel_gradient, _gradient_check),
    _step("density", "01_kernels", "density(x, m, h)", "density summation (Eqn. 2)", density,
          checks.check_density),
    _step("pairs", "02_neighbour_search", "pairs(x, h)", "the pair search by broadcasting", pairs,
          checks.check_pairs),
    _step("eos", "04_sph_equations", "eos(rho, e, gamma) -> (p, c)",
          "the equation of state and sound speed (Eqns. 8-9)", eos, checks.check_eos),
    _step("forces", "04_sph_equations", "forces(x, v, m, h, rho, p) -> (dvdt, dedt)",
          "momentum and energy equations with Pi = 0 (Eqn. 2)", forces, checks.check_forces),
    _step("integrator_step", "04_sph_equations", "step(x, v, e, dt, derivs) -> (x, v, e)",
          "one time step (leapfrog)", leapfrog_step, checks.check_integrator_step),
    _step("viscosity", "06_viscosity", "Pi(x_ij, v_ij, h_ij, c_ij, rho_ij)",
          "the artificial viscosity (Eqns. 3-7)", viscosity, checks.check_viscosity),
    _step("l1_error", "07_exact_solution", "l1_error(q, q_exact)",
          "the L1 error against the exact solution", l1_error, checks.check_l1_error),
    _step("density_3d", "09_gravity", "density_3d(x, m, h)", "density summation in 3-D (Eqn. 2)",
          density_3d, checks.check_density_3d),
    _step("forces_3d", "09_gravity", "forces_3d(x, v, m, h, rho, p) -> (dvdt, dedt)",
          "the pressure force in 3-D (Eqn. 2, Pi = 0)", forces_3d, checks.check_forces_3d),
    _step("gravity", "09_gravity", "gravity(x, m, h) -> (acc, phi)",
          "the softened gravity (Eqns. 11-12)", gravity, _gravity_check),
    _step("read_planet", "10_building_a_planet", "read_planet(path)", "reading a Planet file",
          read_planet_file, lambda fn: checks.check_planet_io(read=fn)),
    _step("write_planet", "10_building_a_planet", "write_planet(path, x, v, m, rho, p)",
          "writing a Planet file", write_planet_file, lambda fn: checks.check_planet_io(write=fn)),
    _step("damping", "10_building_a_planet", "damping(v, dvdt, dedt, tau) -> (dvdt, dedt)",
          "the damping term of the relaxation", damping, lambda fn: checks.check_relaxation(damping=fn)),
    _step("stop_relaxation", "10_building_a_planet", "stop(E_kin, E_pot, E_int) -> bool",
          "the stopping rule of the relaxation", stop_relaxation,
          lambda fn: checks.check_relaxation(stop=fn)),
    _step("collision_setup", "11_planetary_collisions", "setup(x1, m1, x2, m2, speed, b, T) -> (x, v)",
          "the collision set-up (centre of mass, escape speed, impact parameter, spin)",
          collision_setup, checks.check_collision_setup),
    _step("angular_momentum", "11_planetary_collisions", "L(m, r, T)",
          "Eqn. 13 for the Fig. 5 table", angular_momentum, checks.check_angular_momentum),
    _step("bound_mass", "11_planetary_collisions", "bound_mass(x, v, m, h) -> bound",
          "the bound mass by the iterative energy criterion", bound_mass, checks.check_bound_mass),
])


# --------------------------------------------------------------------------- choosing
_USED: dict[str, str] = {}


class _Probe:
    """Call the student's function and remember whether it said "not written yet"."""

    def __init__(self, fn):
        self.fn = fn
        self.not_written = False
        functools.update_wrapper(self, fn)

    def __call__(self, *args, **kwargs):
        try:
            return self.fn(*args, **kwargs)
        except NotImplementedError:
            self.not_written = True
            raise


#: With this environment variable set to 1 (the course's tests and CI build do that) the
#: notebooks hold their solutions, so a step falling back to the library is an error.
EXPECT_SOLUTIONS = "SPHCOURSE_EXPECT_SOLUTIONS"


def use_yours(step: str, fn: Callable[..., Any] | None, quiet: bool = False) -> Callable[..., Any]:
    """The function the later cells of a chapter use for ``step``: yours if it passes, else the library's.

    Parameters
    ----------
    step : str
        A key of :data:`STEPS` (``"kernel"``, ``"density"``, ``"eos"``, ...).
    fn : callable or None
        Your function; a function that raises ``NotImplementedError`` (the template of the
        student notebook) is "not written yet". ``None`` stands for a step written in an
        earlier chapter: the library's version is used, and the message says how to use yours.
    quiet : bool
        Print nothing (the choice is still recorded for :func:`steps_used`).

    Returns
    -------
    callable
        ``fn`` when the step's check passed; the library's version otherwise. Prints
        which one, and the check's report when your function did not pass.

    Raises
    ------
    StepError
        For an unknown step, ``fn`` that is neither a function nor None, or (only with the
        environment variable ``SPHCOURSE_EXPECT_SOLUTIONS=1``) a function that falls back.
    """
    if step not in STEPS:
        raise StepError(f"unknown step {step!r}; the steps are: {', '.join(STEPS)}")
    s = STEPS[step]
    if fn is None:
        _USED[step] = "library (written in an earlier chapter)"
        _say(quiet, f"{step}: the library's {s.library_name} stands in for the function you wrote in "
                    f"{s.chapter}; paste yours above and hand it to use_yours to use it here.")
        return s.library
    if not callable(fn):
        raise StepError(f"use_yours({step!r}, ...) needs your function {s.signature}, "
                        f"got {type(fn).__name__}")
    probe = _Probe(fn)
    report = s.check(probe)
    if report.ok and not probe.not_written:
        _USED[step] = "yours"
        _say(quiet, f"{step}: your function passed its check; the cells below use yours.")
        return fn
    written = not probe.not_written
    _USED[step] = "library (yours did not pass its check)" if written else "library (not written yet)"
    if os.environ.get(EXPECT_SOLUTIONS) == "1":
        raise StepError(f"{step}: {EXPECT_SOLUTIONS}=1 but the function handed in "
                        f"{'did not pass its check' if written else 'is not written'}:\n{report}")
    if written:
        _say(quiet, f"{report}\n{step}: your function did not pass its check (above); the cells below "
                    f"use the library's {s.library_name} until it does. Fix it and run this cell again.")
    else:
        _say(quiet, f"{step}: not written yet (your function raises NotImplementedError); the cells "
                    f"below use the library's {s.library_name}.")
    return s.library


def _say(quiet: bool, text: str) -> None:
    if not quiet:
        print(text)


def steps_used() -> dict[str, str]:
    """``{step: "yours" or "library (...)"}`` for every step handed to :func:`use_yours` so far."""
    return dict(_USED)

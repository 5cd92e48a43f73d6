r"""``check_density_3d``, ``check_forces_3d``: a student's 3-D density and pressure force on a lattice.

The manual's step "convert your 1-D code to 3-D and test it" (Project 2): the density
:math:`\rho_i = \sum_j m_j W_{ij}` and the pressure force
:math:`d\mathbf v_i/dt = -\sum_j m_j (p_i/\rho_i^2 + p_j/\rho_j^2)\nabla_i W_{ij}` of Eqn. 2
(with :math:`\Pi_{ij} = 0`) with the 3-D cubic spline, on a cubic lattice of
:math:`8^3` particles of spacing :math:`\delta x`, :math:`\rho_0 = 1`,
:math:`h = \eta\,\delta x` with :math:`\eta = 1.2` (Eqn. 10). Deep inside the lattice
(further than 2h from the surface) the density is :math:`\rho_0` up to the lattice error
of the kernel, measured with the library: :math:`+8.1\times10^{-4}` for the cubic spline
at :math:`\eta = 1.2`; the check allows twice that. The net force there is zero by
symmetry, and :math:`\sum_i m_i\,d\mathbf v_i/dt = 0` everywhere (each pair's forces are
equal and opposite). On a jittered lattice with a pressure gradient the answers are
compared with the library's (:mod:`sphcourse.solver.naive`) to round-off.

One function per recognised mistake: the self term left out of the density, the power of
h, a wrong constant (the 1-D 2/3 instead of 1/pi), the gradient not multiplied by
:math:`\mathbf x_{ij}/r_{ij}`, the i = j pair giving 0/0, p/rho^2 on one side only,
p/rho instead of p/rho^2, the sign; the ``check_*`` functions only drive them.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sphcourse.course.checks._common import (
    CheckReport,
    call_error,
    fmt,
    need_callable,
    params,
    power_of_h,
    quiet,
    sigma_diagnosis,
)
from sphcourse.scenes.initial_conditions import cubic_lattice
from sphcourse.solver import naive
from sphcourse.solver.kernels import get_kernel

#: particles per side of the test lattice, the fudge factor of Eqn. 10, the density
N_SIDE, ETA, RHO0 = 8, 1.2, 1.0
#: names a student's force function may give its parameters (matched case-insensitively)
_ARG_NAMES = {"x": ("x", "pos", "positions", "position", "xyz", "r"),
              "v": ("v", "vel", "velocity", "velocities"),
              "m": ("m", "mass", "masses"), "h": ("h", "hsml", "smoothing_length"),
              "rho": ("rho", "dens", "density", "densities"),
              "p": ("p", "pres", "pressure", "pressures"), "c": ("c", "cs", "sound_speed")}


@dataclass
class _Lattice:
    """A test set: positions (N, 3), velocities, masses, h, density, pressure."""

    x: np.ndarray
    v: np.ndarray
    m: np.ndarray
    h: float
    rho: np.ndarray
    p: np.ndarray

    @property
    def interior(self) -> np.ndarray:
        """Particles further than 2h from the surface of the lattice cube."""
        half = 0.5 * self.scale
        return np.all(np.abs(self.x) < half - 2 * self.h - 1e-9 * half, axis=1)

    @property
    def scale(self) -> float:
        """Size of the cube (1 or 2)."""
        return self.h / (ETA / N_SIDE)

    def scaled(self, s: float) -> _Lattice:
        """The same lattice s times larger, with the same density (m times s^3)."""
        return _Lattice(s * self.x, self.v, s**3 * self.m, s * self.h, self.rho, self.p)


def _lattice(jitter: float = 0.0, seed: int = 3) -> _Lattice:
    """The 8^3 lattice of size 1 (rho_0 = 1, uniform p = 1); ``jitter``: random shifts, p gradient."""
    dx = 1.0 / N_SIDE
    x = cubic_lattice(N_SIDE, 1.0)
    n = x.shape[0]
    m = np.full(n, RHO0 * dx**3)
    if jitter == 0.0:
        return _Lattice(x, np.zeros((n, 3)), m, ETA * dx, np.full(n, RHO0), np.ones(n))
    rng = np.random.default_rng(seed)
    x = x + rng.uniform(-jitter, jitter, x.shape) * dx
    rho = naive.density(x, m, ETA * dx, "cubic")
    return _Lattice(x, rng.normal(0, 0.3, (n, 3)), m, ETA * dx, rho, 1.0 + 0.5 * (x[:, 0] + 0.5))


# --------------------------------------------------------------------------- calling the student
def _call_style(fn: Callable) -> tuple[list, str]:
    """The order of the arguments (names of :data:`_ARG_NAMES`) and the call as text."""
    info = params(fn)
    default = ["x", "v", "m", "h", "rho", "p"]
    if info is None or info["var"]:
        return default, "forces(x, v, m, h, rho, p)"
    order = []
    for prm in info["required"]:
        key = next((k for k, names in _ARG_NAMES.items() if prm.name.lower() in names), None)
        if key is None or key in order:
            return default, "forces(x, v, m, h, rho, p)"
        order.append(key)
    return order, f"forces({', '.join(order)})"


def _call(fn: Callable, order: list, lat: _Lattice) -> Any:
    """The student's function on a copy of the lattice, arguments in ``order``."""
    vals = {"x": lat.x, "v": lat.v, "m": lat.m, "h": lat.h, "rho": lat.rho, "p": lat.p,
            "c": np.ones(lat.m.size)}
    with quiet():
        return fn(*[np.array(vals[k], copy=True) if k != "h" else vals[k] for k in order])


def _as_rates(out: Any, n: int) -> tuple[np.ndarray | None, np.ndarray | None, int]:
    """(dv/dt of shape (n, 3) or None, de/dt of shape (n,) or None, number of values returned)."""
    dedt = None
    try:
        if isinstance(out, (tuple, list)) and len(out) == 2 and np.size(out[0]) == 3 * n:
            out, dedt = out
            dedt = np.asarray(dedt, dtype=float).reshape(-1) if np.size(dedt) == n else None
        a = np.asarray(out, dtype=float)
    except (TypeError, ValueError):
        return None, None, 0
    if a.size != 3 * n:
        return None, None, a.size
    return a.reshape(n, 3), dedt, a.size


# --------------------------------------------------------------------------- the reference and slips
def _model(lat: _Lattice, variant: str = "manual") -> tuple[np.ndarray, np.ndarray]:
    """dv/dt and de/dt of Eqn. 2 with Pi = 0, and the usual slips (``variant``)."""
    dx, r, _, _, gradW = naive.pair_geometry(lat.x, lat.h, "cubic")
    if variant == "no-unit":                                 # dW/dr x_ij, not dW/dr x_ij / r_ij
        gradW = gradW * r[..., None]
    q = lat.p / lat.rho**2 if variant != "rho-power" else lat.p / lat.rho
    term = q[:, None] + q[None, :] if variant != "one-side" else 2 * q[:, None] + 0 * q[None, :]
    np.fill_diagonal(term, 0.0)
    vij = lat.v[:, None, :] - lat.v[None, :, :]
    dvdt = -np.einsum("j,ij,ijc->ic", lat.m, term, gradW)
    dedt = 0.5 * np.einsum("j,ij,ijc,ijc->i", lat.m, term, vij, gradW)
    return dvdt, dedt


#: variant of :func:`_model` -> (problem code, message)
_FORCE_SLIPS = {
    "no-unit": ("forces3d-direction", "your force uses dW/dr times x_ij: the gradient is "
                "grad_i W_ij = dW/dr (x_ij / r_ij), the radial derivative times the *unit* vector "
                "from j to i. Divide by r_ij (and leave out i = j, where r_ij = 0)."),
    "one-side": ("forces3d-one-side", "your force uses 2 p_i/rho_i^2 for each pair: Eqn. 2 has "
                 "p_i/rho_i^2 + p_j/rho_j^2, both particles' pressures. With one side only the "
                 "forces of a pair are not equal and opposite, and momentum is not conserved."),
    "rho-power": ("forces3d-rho", "your force uses p/rho where Eqn. 2 has p/rho^2 "
                  "(p_i/rho_i^2 + p_j/rho_j^2)."),
}


def _fit(got: np.ndarray, ref: np.ndarray) -> float:
    """The factor c with got = c ref (least squares), or nan when ``ref`` is 0."""
    den = float(np.sum(ref * ref))
    return float(np.sum(got * ref) / den) if den > 0 else float("nan")


def _is(got: np.ndarray, ref: np.ndarray, rel: float = 1e-8) -> bool:
    """``got`` equals ``ref`` to ``rel`` of the largest |ref|."""
    scale = float(np.max(np.abs(ref))) or 1.0
    return bool(np.all(np.abs(got - ref) <= rel * scale))


def _power_and_constant(rep: CheckReport, prefix: str, c: float, k_got: float | None, k_true: int,
                        h: float, thing: str) -> None:
    """Explain a constant factor c = yours/correct by the power of h and the kernel constant."""
    if k_got is not None and abs(k_got - round(k_got)) < 1e-6 and round(k_got) != k_true:
        k = int(round(k_got))
        rep.problem(f"{prefix}-h-power", f"your {thing} goes like 1/h^{k}; in 3-D it must go like "
                    f"1/h^{k_true} (W = sigma_3 / h^3 f(q), dW/dr = sigma_3 / h^4 f'(q))."
                    + (" Did you keep the 1-D power of h?" if k == k_true - 2 else ""))
        c = c / h ** (k_true - k)
    if abs(c - 1) > 1e-6:
        code, msg = sigma_diagnosis(c, get_kernel("cubic"), 3, thing=thing, integral=False)
        rep.problem(f"{prefix}-{code}", msg)


# --------------------------------------------------------------------------- the density
def _density_values(density: Callable, rep: CheckReport, lat: _Lattice) -> np.ndarray | None:
    """The student's densities on ``lat`` (finite, one per particle), or None (reported)."""
    try:
        with quiet():
            got = np.asarray(density(lat.x.copy(), lat.m.copy(), lat.h), dtype=float)
    except Exception as exc:                           # noqa: BLE001 - student code
        call_error(rep, "your density", "(x, m, h)", exc)
        return None
    if got.size != lat.m.size:
        rep.problem("density3d-shape", f"your density returned {got.size} values for {lat.m.size} "
                    "particles: one density per particle (x has shape (N, 3); take the distance "
                    "r_ij = |x_i - x_j| over the last axis, np.linalg.norm(..., axis=-1)).")
        return None
    got = got.reshape(-1)
    if not np.all(np.isfinite(got)):
        rep.problem("density3d-nan", f"your density has {int(np.sum(~np.isfinite(got)))} values that "
                    "are not finite.")
        return None
    return got


def _density_interior(rep: CheckReport, lat: _Lattice, got: np.ndarray, expect: np.ndarray) -> bool:
    """Deep inside the lattice the density is rho_0 to the kernel's lattice error; True if so."""
    inner = lat.interior
    lattice_error = float(np.mean(expect[inner])) / RHO0 - 1.0
    tol = max(2 * abs(lattice_error), 1e-3)
    dev = got[inner] / RHO0 - 1.0
    worst = float(dev[np.argmax(np.abs(dev))])
    if abs(worst) <= tol:
        rep.passed.append(f"interior density ({int(inner.sum())} particles further than 2h from the "
                          f"surface) = rho_0 (1 {worst:+.1e}); the cubic spline's lattice error at "
                          f"eta = {ETA:g} is {lattice_error:+.1e}, allowed {tol:.1e}")
        return True
    rep.problem("density3d-interior", f"deep inside the lattice your density is rho_0 (1 {worst:+.3g}), "
                f"not rho_0 = {RHO0:g} to within {tol:.1e} (the lattice error of the cubic spline "
                f"at eta = {ETA:g} is {lattice_error:+.1e}).")
    return False


def _density_self_left_out(rep: CheckReport, lat: _Lattice, got: np.ndarray, expect: np.ndarray) -> bool:
    """The sum over j != i only: lower by m_i W(0, h) everywhere."""
    self_term = lat.m * get_kernel("cubic").W_numpy(0.0, lat.h, 3)
    if not _is(got, expect - self_term):
        return False
    rep.problem("density3d-self", f"your density is lower by m_i W(0, h) = {fmt(self_term[0])} "
                "everywhere: rho_i = sum_j m_j W_ij includes j = i (a particle contributes to its own "
                f"density; without it the interior density is {fmt(got[lat.interior][0])}, not "
                f"rho_0 = {RHO0:g}).")
    return True


def check_density_3d(density: Callable[..., Any]) -> CheckReport:
    r"""Check a student's 3-D density ``density(x, m, h)`` on a cubic lattice (Eqn. 2).

    Parameters
    ----------
    density : callable
        ``density(x, m, h)`` with ``x`` of shape (N, 3), ``m`` of shape (N,) and a constant
        smoothing length ``h`` (a float), returning :math:`\rho_i = \sum_j m_j W(r_{ij}, h)`
        of shape (N,) with the 3-D cubic spline (sigma_3 = 1/pi), the particle itself included.

    The lattice: 8^3 particles, spacing 1/8, rho_0 = 1, h = 1.2 x spacing (Eqn. 10), and the
    same lattice twice as large (to find the power of h). Checks: the interior density is
    rho_0 within the lattice error; equal to the library's (:func:`sphcourse.solver.naive.density`)
    everywhere. Explained: the self term left out, the power of h (h^1 kept from 1-D), the 1-D
    or 2-D kernel constant.

    Returns
    -------
    CheckReport
    """
    need_callable(density, "check_density_3d", "density(x, m, h)")
    rep = CheckReport("your 3-D density", called_as="density(x, m, h) on an 8^3 lattice, rho_0 = 1, "
                                                   "h = 1.2 x spacing")
    lat = _lattice()
    got = _density_values(density, rep, lat)
    if got is None:
        return rep
    expect = naive.density(lat.x, lat.m, lat.h, "cubic")
    if _is(got, expect):
        _density_interior(rep, lat, got, expect)
        rep.passed.append("equals sum_j m_j W(r_ij, h) with the 3-D cubic spline everywhere, "
                          "also near the surface (where it is lower: fewer neighbours)")
        return rep
    if _density_self_left_out(rep, lat, got, expect):
        return rep
    ratio = got / expect
    if np.max(np.abs(ratio / np.median(ratio) - 1)) < 1e-8:
        big = _density_values(density, CheckReport("again"), lat.scaled(2.0))
        p = None if big is None else power_of_h(float(np.median(big / expect) / np.median(ratio)))
        _power_and_constant(rep, "density3d", float(np.median(ratio)), None if p is None else 3 - p, 3,
                            lat.h, "density")
        return rep
    _density_interior(rep, lat, got, expect)
    k = int(np.argmax(np.abs(got - expect)))
    rep.problem("density3d-value", f"your density differs from sum_j m_j W(r_ij, h): at x = "
                f"{np.round(lat.x[k], 4)} yours is {got[k]:.6g}, it should be {expect[k]:.6g}. "
                "Check the 3-D kernel (check_kernel(W, dim=3)) and that r_ij = |x_i - x_j| is the "
                "length of the 3-D separation.")
    return rep


# --------------------------------------------------------------------------- the pressure force
@dataclass
class _ForceCase:
    """The student's dv/dt (and de/dt) on the uniform and the jittered lattice, and the library's."""

    rep: CheckReport
    fn: Callable
    order: list
    flat: np.ndarray
    got: np.ndarray
    dedt: np.ndarray | None
    lat: _Lattice
    expect: np.ndarray
    expect_e: np.ndarray


def _force_values(c_fn: Callable, order: list, rep: CheckReport, lat: _Lattice) -> tuple | None:
    """(dv/dt, de/dt or None) of the student on ``lat``, or None (reported)."""
    n = lat.m.size
    try:
        a, dedt, size = _as_rates(_call(c_fn, order, lat), n)
    except Exception as exc:                           # noqa: BLE001 - student code
        call_error(rep, "your force", f"({', '.join(order)})", exc)
        return None
    if a is None:
        rep.problem("forces3d-shape", f"your force returned {size} values for {n} particles: in 3-D "
                    "dv_i/dt is a vector, shape (N, 3) - "
                    + ("you returned one number per particle: multiply dW/dr by the unit vector "
                       "x_ij / r_ij to get grad_i W_ij, a vector for each pair." if size == n else
                       "one acceleration vector per particle."))
        return None
    if not np.all(np.isfinite(a)):
        rep.problem("forces3d-self", f"your force is not finite for {int(np.sum(~np.isfinite(a).all(1)))} "
                    "of the particles. No two particles of the lattice coincide, so the 0/0 comes from the "
                    "pair i = j: r_ii = 0 in x_ij / r_ij. Leave that pair out (np.fill_diagonal of the "
                    "pair term, or np.where(r > 0, dWdr / r, 0.0)): it exerts no force.")
        return None
    return a, dedt


def _forces_interior(c: _ForceCase) -> None:
    """On the uniform lattice with uniform p: zero force inside, zero total."""
    inner = _lattice().interior
    scale = float(np.max(np.linalg.norm(c.flat, axis=1))) or 1.0
    worst = float(np.max(np.linalg.norm(c.flat[inner], axis=1))) / scale
    if worst < 1e-8:
        c.rep.passed.append(f"zero net force on the {int(inner.sum())} interior particles of the uniform "
                            f"lattice (largest {worst:.0e} of the force at the surface, which pushes "
                            "outwards)")
    else:
        c.rep.problem("forces3d-interior", f"with uniform density and pressure the force on a particle "
                      f"deep inside a lattice must be zero (its neighbours sit symmetrically); yours is up "
                      f"to {worst:.2g} of the force at the surface.")


def _forces_momentum(c: _ForceCase) -> None:
    """Sum_i m_i dv_i/dt = 0 on the jittered lattice: each pair's forces equal and opposite."""
    m = c.lat.m[:, None]
    total = np.linalg.norm(np.sum(m * c.got, axis=0)) / (np.sum(np.abs(m * c.got)) or 1.0)
    if total < 1e-10:
        c.rep.passed.append(f"sum_i m_i dv_i/dt = 0 (to {total:.0e}): momentum is conserved")
    elif "forces3d-one-side" not in c.rep.codes:
        c.rep.problem("forces3d-momentum", f"sum_i m_i dv_i/dt is {total:.2g} of sum_i |m_i dv_i/dt|, not "
                      "0: the force of j on i must be minus that of i on j (p_i/rho_i^2 + p_j/rho_j^2 is "
                      "symmetric, grad_i W_ij = -grad_j W_ji).")


def _forces_explain(c: _ForceCase) -> None:
    """The jittered lattice differs from Eqn. 2: a recognised slip, a constant factor, or the value."""
    for variant, (code, msg) in _FORCE_SLIPS.items():
        if _is(c.got, _model(c.lat, variant)[0], 1e-7):
            c.rep.problem(code, msg)
            return
    f = _fit(c.got, c.expect)
    if np.isfinite(f) and f != 0 and _is(c.got, f * c.expect, 1e-7):
        if abs(f + 1) < 1e-6:
            c.rep.problem("forces3d-sign", "your force is the negative of Eqn. 2: dv_i/dt = -sum_j m_j "
                          "(p_i/rho_i^2 + p_j/rho_j^2) grad_i W_ij, with grad_i W_ij = dW/dr x_ij / r_ij "
                          "and x_ij = x_i - x_j. Pressure pushes particles apart (outwards at the surface).")
            return
        try:
            big = _as_rates(_call(c.fn, c.order, c.lat.scaled(2.0)), c.lat.m.size)[0]
        except Exception:                              # noqa: BLE001 - student code
            big = None
        p = None if big is None else power_of_h(_fit(big, c.expect) / f)
        _power_and_constant(c.rep, "forces3d", f, None if p is None else 3 - p, 4, c.lat.h, "dW/dr")
        return
    k = int(np.argmax(np.linalg.norm(c.got - c.expect, axis=1)))
    c.rep.problem("forces3d-value", f"your force differs from Eqn. 2 (Pi = 0): for the particle at "
                  f"{np.round(c.lat.x[k], 3)} yours is {np.round(c.got[k], 4)}, it should be "
                  f"{np.round(c.expect[k], 4)}. Check the gradient (check_kernel_gradient(..., dim=3, "
                  "form='gradient')) and p_i/rho_i^2 + p_j/rho_j^2.")


def _forces_energy(c: _ForceCase) -> None:
    """de/dt of Eqn. 2, if the function returns it and dv/dt is right: the 1/2, or the value."""
    if c.dedt is None or c.rep.problems:
        return
    if _is(c.dedt, c.expect_e, 1e-7):
        c.rep.passed.append("de_i/dt = 1/2 sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2) v_ij . grad_i W_ij (Eqn. 2)")
    elif _is(c.dedt, 2 * c.expect_e, 1e-7):
        c.rep.problem("forces3d-energy-half", "your de/dt is twice Eqn. 2: the energy equation has the "
                      "factor 1/2 in front of the sum (each particle gets half of the pair's work).")
    else:
        c.rep.problem("forces3d-energy", "your de/dt (the second value you return) differs from Eqn. 2, "
                      "de_i/dt = 1/2 sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2) v_ij . grad_i W_ij.")


def check_forces_3d(forces: Callable[..., Any]) -> CheckReport:
    r"""Check a student's 3-D pressure force (Eqn. 2 with :math:`\Pi_{ij} = 0`) on cubic lattices.

    Parameters
    ----------
    forces : callable
        ``forces(x, v, m, h, rho, p)`` (or any order of parameters named ``x``, ``v``, ``m``,
        ``h``, ``rho``, ``p``, ``c``), with ``x``, ``v`` of shape (N, 3), ``m``, ``rho``, ``p``
        of shape (N,) and a constant ``h``, returning :math:`d\mathbf v_i/dt` of shape (N, 3),
        or the pair ``(dvdt, dedt)``.

    Checks: zero net force inside a uniform lattice with uniform pressure; on a jittered
    lattice with a pressure gradient, equal to the library's (:func:`sphcourse.solver.naive.accelerations`,
    no viscosity) and :math:`\sum_i m_i\,d\mathbf v_i/dt = 0`; de/dt too if returned.
    Explained: the gradient not multiplied by x_ij/r_ij, the i = j pair (0/0), the power of h,
    the 1-D constant, the sign, p/rho^2 on one side only, p/rho, the 1/2 of the energy equation.

    Returns
    -------
    CheckReport
    """
    need_callable(forces, "check_forces_3d", "forces(x, v, m, h, rho, p)")
    order, text = _call_style(forces)
    rep = CheckReport("your 3-D pressure force", called_as=f"{text} on 8^3 lattices, h = 1.2 x spacing")
    flat_lat, lat = _lattice(), _lattice(jitter=0.1)
    flat = _force_values(forces, order, rep, flat_lat)
    got = None if flat is None else _force_values(forces, order, rep, lat)
    if got is None:
        return rep
    expect, expect_e = _model(lat)
    c = _ForceCase(rep, forces, order, flat[0], got[0], got[1], lat, expect, expect_e)
    _forces_interior(c)
    if _is(c.got, expect, 1e-7):
        rep.passed.append("equals Eqn. 2 (Pi = 0) on a jittered lattice with a pressure gradient")
    else:
        _forces_explain(c)
    _forces_momentum(c)
    _forces_energy(c)
    return rep


def check_lattice_3d(density: Callable[..., Any] | None = None,
                     forces: Callable[..., Any] | None = None) -> CheckReport:
    """Both 3-D checks in one report: :func:`check_density_3d` and :func:`check_forces_3d`.

    Returns
    -------
    CheckReport
        The findings of both, the density's first.
    """
    if density is None and forces is None:
        raise TypeError("check_lattice_3d needs a function: density(x, m, h) and/or "
                        "forces(x, v, m, h, rho, p)")
    parts = [check_density_3d(density) if density is not None else None,
             check_forces_3d(forces) if forces is not None else None]
    rep = CheckReport("your 3-D density and force", called_as="; ".join(p.called_as for p in parts if p))
    for part in parts:
        if part is not None:
            rep.findings += part.findings
            rep.passed += part.passed
    return rep

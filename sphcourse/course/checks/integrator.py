r"""``check_integrator_step``: a student's time step, forward Euler or kick-drift-kick leapfrog.

The student's step is ``step(x, v, e, dt, derivs)`` -> ``(x, v, e)`` one step later, where
``derivs(x, v, e)`` -> ``(dvdt, dedt)`` gives the time derivatives of Eqn. 2 (the step calls
it as often as its scheme needs). The two schemes of the library
(:mod:`sphcourse.solver.integrators`):

forward Euler (first order)
    :math:`x^{n+1} = x^n + \Delta t\,v^n`, :math:`v^{n+1} = v^n + \Delta t\,a^n`,
    :math:`e^{n+1} = e^n + \Delta t\,\dot e^n`.
leapfrog, kick-drift-kick (second order)
    :math:`v^{n+1/2} = v^n + \tfrac{\Delta t}{2} a^n`, :math:`x^{n+1} = x^n + \Delta t\,v^{n+1/2}`,
    the derivatives evaluated again at :math:`x^{n+1}` (with the predicted
    :math:`v^{n+1/2} + \tfrac{\Delta t}{2} a^n`), :math:`v^{n+1} = v^{n+1/2} + \tfrac{\Delta t}{2} a^{n+1}`;
    the same two half kicks for e.

The known answers: one step of three harmonic oscillators (:math:`a = -\omega^2 x`,
:math:`\dot e = x^2`, :math:`\omega = 1`), compared with each scheme and the usual slips;
constant acceleration, which leapfrog integrates exactly; and the order of accuracy,
measured by halving dt (to t = 2): the error in x, in the oscillator energy
:math:`\tfrac12 v^2 + \tfrac12\omega^2 x^2` and in e falls by 2 per halving for Euler, by 4
for leapfrog. One function per finding; :func:`check_integrator_step` only drives them.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sphcourse.course.checks._common import CheckReport, call_error, need_callable, quiet

#: three oscillators: positions, velocities and internal energies at t = 0
X0, V0, E0 = np.array([1.0, -0.5, 0.2]), np.array([0.5, 0.3, -1.0]), np.array([2.0, 1.0, 3.0])
#: the constant acceleration and energy rate of the exactness test
G, Q = -9.81, 0.7
#: the schemes as the messages name them, and their order of accuracy
SCHEMES = {"euler": ("forward Euler", 1), "leapfrog": ("kick-drift-kick leapfrog", 2)}


def _oscillator(x: np.ndarray, v: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """dv/dt = -x and de/dt = x^2 (omega = 1; both independent of v and e)."""
    return -x, x * x


def _constant(x: np.ndarray, v: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """dv/dt = G and de/dt = Q everywhere."""
    return np.full_like(x, G), np.full_like(x, Q)


def _exact(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The oscillators at time t: x, v and e = e0 + int_0^t x^2 dt'."""
    s, c = np.sin(t), np.cos(t)
    x = X0 * c + V0 * s
    e = E0 + X0 ** 2 * (t / 2 + np.sin(2 * t) / 4) + V0 ** 2 * (t / 2 - np.sin(2 * t) / 4) + X0 * V0 * s * s
    return x, -X0 * s + V0 * c, e


def _model(f: Callable, x: np.ndarray, v: np.ndarray, e: np.ndarray, dt: float,
           variant: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One step of a scheme (``"euler"``, ``"leapfrog"``) or of a slip of :data:`_SLIPS`."""
    a0, q0 = f(x, v, e)
    if variant == "euler":
        return x + dt * v, v + dt * a0, e + dt * q0
    if variant == "euler-new-velocity":
        v1 = v + dt * a0
        return x + dt * v1, v1, e + dt * q0
    kick = dt if variant == "full-kicks" else 0.5 * dt
    vh, eh = v + kick * a0, e + kick * q0
    x1 = x + dt * (v if variant == "old-velocity" else vh)
    a1, q1 = (a0, q0) if variant == "not-reevaluated" else f(x1, vh + kick * a0, eh + kick * q0)
    if variant == "half-kick-missing":
        return x1, vh, eh
    return x1, vh + kick * a1, eh + kick * q1


_LEAP = ("leapfrog: v_half = v + dt/2 a(x), x_new = x + dt v_half, then a(x_new), "
         "v_new = v_half + dt/2 a(x_new)")
#: slip: (scheme it is a slip of, code, message)
_SLIPS = {
    "euler-new-velocity": ("euler", "step-order", "you update v first and then move x with the new "
                           "velocity, x + dt v^(n+1): that is the semi-implicit (symplectic) Euler "
                           "scheme, not the course's forward Euler, which moves x with the old velocity "
                           "v^n (x, v = x + dt * v, v + dt * a). For a second-order scheme write "
                           + _LEAP + "."),
    "old-velocity": ("leapfrog", "step-old-velocity", "your drift moves x with the old velocity v^n instead "
                     "of the half-step velocity v^(n+1/2) = v^n + dt/2 a^n: compute the half kick first, "
                     "then x_new = x + dt v_half. With v^n the positions are only first order. "
                     + _LEAP[0].upper() + _LEAP[1:] + "."),
    "not-reevaluated": ("leapfrog", "step-not-reevaluated", "the derivatives are not evaluated again "
                        "after the drift: your second half kick uses a^n, the acceleration at the old "
                        "positions. Call derivs(x_new, ...) after moving x and kick with that. The "
                        "result is exact for a constant acceleration but only first order otherwise."),
    "half-kick-missing": ("leapfrog", "step-half-kick", "the second half kick is missing: your v and e "
                          "end at the half step, v^(n+1/2). Finish the step with v_new = v_half + dt/2 "
                          "a(x_new) (and e likewise)."),
    "full-kicks": ("leapfrog", "step-half-kick", "you kick with dt instead of dt/2: kick-drift-kick has two "
                   "HALF kicks, v_half = v + dt/2 a^n and v_new = v_half + dt/2 a^(n+1); two full ones "
                   "double the force."),
}


# --------------------------------------------------------------------------- calling the student's step
class _Refused(Exception):
    """The student's step could not be used: ``code`` and ``message`` for the report."""

    def __init__(self, code: str, message: str):
        super().__init__(message)
        self.code, self.message = code, message


class _Derivs:
    """The ``derivs(x, v, e)`` handed to the student's step; it counts its calls."""

    def __init__(self, f: Callable):
        self.f, self.calls = f, 0

    def __call__(self, x: Any, v: Any, e: Any) -> tuple[np.ndarray, np.ndarray]:
        """dv/dt and de/dt at (x, v, e)."""
        self.calls += 1
        return self.f(*(np.array(a, dtype=float) for a in (x, v, e)))


def _one_step(step: Callable, f: Callable, x: np.ndarray, v: np.ndarray, e: np.ndarray,
              dt: float) -> tuple[tuple, int]:
    """The student's (x, v, e) one step later and how often it called derivs; _Refused if unusable."""
    derivs = _Derivs(f)
    try:
        with quiet():
            out = step(x.copy(), v.copy(), e.copy(), dt, derivs)
    except Exception as exc:                          # noqa: BLE001 - student code
        rep = call_error(CheckReport(""), "your step", f"(x, v, e, dt={dt:g}, derivs)", exc)
        raise _Refused("call-error", rep.problems[0].message + " Remember: derivs(x, v, e) returns "
                       "the two arrays dvdt, dedt.") from None
    if not isinstance(out, (tuple, list)) or len(out) != 3:
        what = f"{len(out)} values" if isinstance(out, (tuple, list)) else f"one {type(out).__name__}"
        raise _Refused("step-returns", f"your step returned {what}; it must return the new x, v and e: "
                       "return x, v, e.")
    try:
        got = tuple(np.asarray(a, dtype=float) for a in out)
    except (TypeError, ValueError) as exc:
        raise _Refused("step-returns", f"could not read x, v, e as arrays of numbers ({exc}).") from None
    if any(a.size != x.size for a in got):
        raise _Refused("step-shape", f"your step returned arrays of {[a.size for a in got]} values for "
                       f"{x.size} particles: x, v and e keep their shape.")
    got = tuple(a.reshape(x.shape) for a in got)
    if not all(np.all(np.isfinite(a)) for a in got):
        raise _Refused("step-nan", "your step returned values that are not finite (nan or inf).")
    return got, derivs.calls


def _run(step: Callable, f: Callable, dt: float, n_steps: int) -> tuple:
    """The student's step repeated ``n_steps`` times from the oscillators' start."""
    x, v, e = X0.copy(), V0.copy(), E0.copy()
    for _ in range(n_steps):
        (x, v, e), _ = _one_step(step, f, x, v, e, dt)
    return x, v, e


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal to round-off."""
    return bool(np.allclose(a, b, rtol=1e-10, atol=1e-12))


# --------------------------------------------------------------------------- the findings
@dataclass
class _Step:
    """One step of the student's scheme on the oscillators, and what it was recognised as."""

    rep: CheckReport
    step: Callable
    scheme: str | None
    got: tuple
    calls: int
    recognised: str | None = None
    models: dict = field(default_factory=dict)

    @property
    def family(self) -> str | None:
        """"euler" or "leapfrog": the scheme the recognised step is (a slip of)."""
        if self.recognised in SCHEMES:
            return self.recognised
        return _SLIPS[self.recognised][0] if self.recognised else None


def _recognise(s: _Step) -> None:
    """One step against forward Euler, leapfrog and the slips of :data:`_SLIPS`."""
    s.models = {var: _model(_oscillator, X0, V0, E0, 0.1, var) for var in (*SCHEMES, *_SLIPS)}
    if s.calls == 0:
        s.rep.problem("step-derivs-not-called", "your step never calls derivs(x, v, e): the "
                      "accelerations and de/dt must come from it (Eqn. 2), evaluated at the current "
                      "state.")
        return
    s.recognised = next((var for var, (x, v, _) in s.models.items()
                         if _same(s.got[0], x) and _same(s.got[1], v)), None)
    var = s.recognised
    if var is None:
        eu, lf = s.models["euler"], s.models["leapfrog"]
        s.rep.problem("step-value", "your step is neither forward Euler nor leapfrog: one step of dt = 0.1 "
                      f"from x = {X0[0]:g}, v = {V0[0]:g} (a = -x) gives x = {s.got[0][0]:.6g}, "
                      f"v = {s.got[1][0]:.6g}; Euler gives x = {eu[0][0]:.6g}, v = {eu[1][0]:.6g}, "
                      f"leapfrog x = {lf[0][0]:.6g}, v = {lf[1][0]:.6g}.")
    elif var in _SLIPS:
        s.rep.problem(*_SLIPS[var][1:])
    elif s.scheme not in (None, var):
        s.rep.problem("step-scheme", f"your step is {SCHEMES[var][0]}, but you asked for "
                      f"{SCHEMES[s.scheme][0]}.")
    else:
        s.rep.passed.append(f"one step is {SCHEMES[var][0]} (x and v to round-off; derivs called "
                            f"{s.calls} time{'s' if s.calls > 1 else ''})")


def _energy(s: _Step) -> None:
    """The internal energy integrated as v is: not at all, with another scheme, or otherwise wrong."""
    e = s.got[2]
    if s.family is not None:
        own = s.models[s.family][2]
        if _same(e, own) or (s.recognised in _SLIPS and _same(e, s.models[s.recognised][2])):
            if s.recognised in SCHEMES:
                s.rep.passed.append(f"e integrated like v ({SCHEMES[s.family][0]})")
            return
    if _same(e, E0):
        s.rep.problem("step-energy-not-integrated", "your step returns e unchanged: the internal energy "
                      "is integrated too, e + dt de/dt (Euler) or with the same two half kicks as v "
                      "(leapfrog). Without it the gas neither heats in the shock nor cools in the "
                      "rarefaction.")
    elif s.family is not None:
        other = "leapfrog" if s.family == "euler" else "euler"
        if _same(e, s.models[other][2]):
            s.rep.problem("step-energy-scheme", f"x and v follow {SCHEMES[s.family][0]}, but e "
                          f"{SCHEMES[other][0]}: give e the same kicks as v (with de/dt where v has "
                          "dv/dt), or e and v are not of the same order.")
        else:
            s.rep.problem("step-energy-value", f"your e after one step ({e[0]:.6g}) is not "
                          f"{SCHEMES[s.family][0]}'s ({s.models[s.family][2][0]:.6g}): integrate e with "
                          "de/dt as v with dv/dt.")


def _constant_acceleration(s: _Step) -> None:
    """Ten steps under a constant acceleration: leapfrog is exact, Euler lags by g t dt / 2."""
    dt, n = 0.1, 10
    x, v, e = _run(s.step, _constant, dt, n)
    t = dt * n
    err = float(np.max(np.abs(x - (X0 + V0 * t + 0.5 * G * t * t))))
    verr = float(np.max(np.abs(v - (V0 + G * t))))
    if err < 1e-10 and verr < 1e-10 and _same(e, E0 + Q * t):
        s.rep.passed.append(f"exact for a constant acceleration: after {n} steps of dt = {dt:g}, "
                            f"x = x0 + v0 t + g t^2/2 to {err:.0e} m (g = {G:g} m/s^2)")
    elif s.recognised == "euler":
        s.rep.passed.append(f"for a constant acceleration x lags x0 + v0 t + g t^2/2 by {err:.4g} m = "
                            "|g| t dt / 2 after t = 1, as forward Euler does (leapfrog is exact there)")
    else:
        s.rep.note("step-constant-acceleration", f"for a constant acceleration (g = {G:g} m/s^2) your x "
                   f"is off by {err:.3g} m and v by {verr:.3g} m/s after {n} steps of dt = {dt:g} (leapfrog: "
                   f"exact; forward Euler: |g| t dt / 2 = {abs(G) * t * dt / 2:.4g} m in x, exact in v).")


def _errors(step: Callable, dt: float, t_end: float = 2.0) -> np.ndarray:
    """The errors at t_end in x, in the oscillator energy 1/2 v^2 + 1/2 x^2 and in e."""
    x, v, e = _run(step, _oscillator, dt, int(round(t_end / dt)))
    xe, _, ee = _exact(t_end)
    energy = np.sum(0.5 * v ** 2 + 0.5 * x ** 2) - np.sum(0.5 * V0 ** 2 + 0.5 * X0 ** 2)
    return np.array([np.max(np.abs(x - xe)), abs(energy), np.max(np.abs(e - ee))])


def _orders(s: _Step) -> None:
    """The order of accuracy, from the errors at dt = 0.05 and 0.025 (t = 2)."""
    e1, e2 = _errors(s.step, 0.05), _errors(s.step, 0.025)
    with np.errstate(all="ignore"):
        p = np.log2(e1 / e2)
    text = (f"halving dt divides the error in x by {2 ** p[0]:.2f}, in the energy 1/2 v^2 + 1/2 omega^2 x^2 "
            f"by {2 ** p[1]:.2f} and in e by {2 ** p[2]:.2f} (order {p[0]:.2f}, {p[1]:.2f}, {p[2]:.2f}; "
            "forward Euler: 2, order 1; leapfrog: 4, order 2)")
    family = s.recognised if s.recognised in SCHEMES else None
    if family is not None and np.all(p > SCHEMES[family][1] - 0.3):
        s.rep.passed.append(f"order {SCHEMES[family][1]}: " + text)
    else:
        s.rep.note("step-order-measured", "measured on the oscillators to t = 2 with dt = 0.05 and "
                   "0.025: " + text + ".")


# --------------------------------------------------------------------------- the check
def check_integrator_step(step: Callable[..., Any], scheme: str | None = None) -> CheckReport:
    r"""Check a student's time step ``step(x, v, e, dt, derivs)`` -> ``(x, v, e)``.

    Parameters
    ----------
    step : callable
        ``step(x, v, e, dt, derivs)``: advances arrays x, v and e (shape (N,)) by one step dt
        and returns the new ``x, v, e``. ``derivs(x, v, e)`` returns ``(dvdt, dedt)`` (in the
        solver: Eqn. 2 after the density and the EOS); call it as often as the scheme needs:
        once for Euler, at the start and after the drift for leapfrog. The step may change
        its arguments in place; the check hands it copies.
    scheme : {None, "euler", "leapfrog"}
        The scheme you mean; None accepts either and names the one it finds.

    Returns
    -------
    CheckReport
        Recognised mistakes (codes): ``step-order`` (Euler moving x with the new v),
        ``step-old-velocity`` (leapfrog's drift with v^n), ``step-not-reevaluated``,
        ``step-half-kick`` (one missing, or full kicks), ``step-energy-not-integrated``,
        ``step-energy-scheme``, ``step-energy-value``, ``step-scheme``, ``step-value``,
        ``step-derivs-not-called``, ``step-returns``, ``step-shape``, ``step-nan``, ``call-error``;
        note ``step-order-measured`` (the orders of accuracy, when they are not the scheme's).
    """
    need_callable(step, "check_integrator_step", "step(x, v, e, dt, derivs) returning x, v, e")
    if scheme not in (None, *SCHEMES):
        raise ValueError(f"scheme must be None, 'euler' or 'leapfrog', got {scheme!r}")
    rep = CheckReport("your time step", called_as="step(x, v, e, dt, derivs), derivs(x, v, e) -> "
                                                  "(dvdt, dedt)")
    try:
        got, calls = _one_step(step, _oscillator, X0, V0, E0, 0.1)
        s = _Step(rep, step, scheme, got, calls)
        _recognise(s)
        _energy(s)
        if calls:
            _constant_acceleration(s)
            _orders(s)
    except _Refused as refused:
        if refused.code not in rep.codes:
            rep.problem(refused.code, refused.message)
    return rep
